"""ROS-free numerical core of bifmorph; nothing here imports rclpy."""
