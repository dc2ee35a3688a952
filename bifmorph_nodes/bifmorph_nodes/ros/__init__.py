"""ROS glue: parameters, the node main loop, message conversions, wire layouts, topic names."""
