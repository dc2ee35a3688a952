"""Bags in rosbag2's MCAP format, written and read without rosbag2 (NOTES.md).

ROS-free except :mod:`.ros_qos` (used by the nodes only), so ``bifmorph bag``
works without a sourced ROS environment. The recorder and replay nodes
adapt these modules.
"""
