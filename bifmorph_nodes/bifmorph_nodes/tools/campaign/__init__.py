"""Campaigns: many ROS-free interrogations, their statistics and POD (``bifmorph campaign``).

:mod:`.spec` (the YAML spec, random scenarios), :mod:`.scenario` (one
interrogation: sweep, prediction, estimate), :mod:`.store` (the JSON-lines
results file and resuming), :mod:`.runner` (serial or Dask), :mod:`.pod`
(hit/miss POD in MIL-HDBK-1823A style), :mod:`.summary` (the campaign's
figures) and :mod:`.plots`.
"""
