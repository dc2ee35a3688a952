"""Run a campaign's pending scenarios: serially, or on Dask distributed.

Every scenario is a pure function of its spec entry (its noise seed comes
from ``(campaign seed, index)``, the worker's identifier is warmed on the
whole b grid), so the records do not depend on where or in which order the
scenarios run; only ``cpu_time`` does. Records stream into the
:class:`.store.ResultStore` as they finish.
"""
from __future__ import annotations

import os
import sys
import time

from ...core.validation import ParameterError, require_int
from .scenario import run_scenario
from .spec import CampaignSpec
from .store import ResultStore


def run_campaign(spec: CampaignSpec, output, *, workers: int | None = None,
                 scheduler: str | None = None, progress: bool = True,
                 limit: int | None = None) -> dict:
    """Run the scenarios of ``spec`` not yet in ``output``; returns a short account.

    Parameters
    ----------
    spec : CampaignSpec
    output : path
        The campaign directory (``results.jsonl``); an existing one is resumed.
    workers : int, optional
        0: serial, in this process (debugging). N >= 1: a Dask ``LocalCluster``
        of N processes with one thread each. Default: one per core.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:8786``); overrides ``workers``.
    progress : bool
        A progress bar on stderr.
    limit : int, optional
        Run at most this many pending scenarios (then stop, resumable).

    Returns
    -------
    dict
        ``ran``, ``skipped``, ``total``, ``wall_time`` (s), ``cpu_time`` (s, summed
        over the scenarios run), ``workers`` (str).
    """
    store = ResultStore(output, spec)
    scenarios = spec.scenarios()
    todo = store.pending(scenarios)
    if limit is not None:
        todo = todo[: require_int("limit", limit, minimum=0)]
    if workers is not None:
        workers = require_int("workers", workers, minimum=0)
    started = time.monotonic()
    bar = _progress_bar(len(scenarios), len(scenarios) - len(store.pending(scenarios)),
                        progress)
    cpu = 0.0
    try:
        if scheduler is None and workers == 0:
            where = "serial"
            for scenario in todo:
                record = run_scenario(scenario, spec.b_grid, spec.max_time)
                cpu += _finish(store, record, bar)
        else:
            where, cpu = _run_dask(spec, todo, store, bar, workers, scheduler)
    finally:
        bar.close()
    return {"ran": len(todo), "skipped": len(scenarios) - len(todo), "total": len(scenarios),
            "wall_time": time.monotonic() - started, "cpu_time": cpu, "workers": where}


def _finish(store: ResultStore, record: dict, bar) -> float:
    store.append(record)
    bar.update(1)
    return record["cpu_time"]


def _run_dask(spec, todo, store, bar, workers, scheduler) -> tuple[str, float]:
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        workers = workers or os.cpu_count() or 1
        # processes with one thread each: the sweep is pure Python + numba, GIL-bound
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client, where = Client(cluster), f"LocalCluster({workers} processes)"
    else:
        if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ParameterError(f"--scheduler must be an address like tcp://HOST:8786, "
                                 f"got {scheduler!r}")
        client, where = Client(scheduler), f"scheduler {scheduler}"
    cpu = 0.0
    try:
        # the dearest first: a noisy scenario costs up to 7 cheap ones, and one
        # left for last keeps one worker busy while the others idle
        futures = [client.submit(run_scenario, scenario, spec.b_grid, spec.max_time,
                                 key=f"bifmorph-scenario-{spec.digest[:12]}-{scenario.index}",
                                 priority=scenario.expected_cost, pure=False)
                   for scenario in todo]
        for future in as_completed(futures):
            cpu += _finish(store, future.result(), bar)
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return where, cpu


def _progress_bar(total: int, done: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="scenario", file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, desc="campaign")
