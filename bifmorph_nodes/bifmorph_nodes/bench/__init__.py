"""Benchmarks of the numerical core, runnable as ``python -m bifmorph_nodes.bench.<name>``."""
