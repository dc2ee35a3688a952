"""The seven nodes, thin adapters over the core (``ros2 run bifmorph_nodes <name>``)."""
