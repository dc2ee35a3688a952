"""bifmorph nodes: ROS 2 adapters around the ROS-free core ``bifmorph_nodes.core``."""
