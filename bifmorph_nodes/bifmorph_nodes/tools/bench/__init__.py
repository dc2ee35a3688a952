"""Benchmarks of the numerical core, runnable as ``python -m bifmorph_nodes.tools.bench.<name>``."""
