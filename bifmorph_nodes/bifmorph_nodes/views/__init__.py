"""Views of a run: the monitor's Rerun recording and the paper's figures.

:mod:`.monitor_views` draws the run one message at a time; :mod:`.entities` says
where (paths, timeline, colours, scales), :mod:`.recording` opens the sinks and
the blueprint, :mod:`.buffers` keeps what spans messages, :mod:`.axes` draws
axes in 2D views, :mod:`.boundary_jobs` computes predicted boundaries in a
child process. :mod:`.figures` renders the paper's figures with matplotlib.
"""
