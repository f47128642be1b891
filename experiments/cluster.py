"""Run a study's jobs: in this process, on a Dask ``LocalCluster``, or on an existing cluster.

``run_jobs(fn, jobs, scheduler)`` calls ``fn(*job)`` for every job and returns the results in the
jobs' order whatever order they finish in, with a progress bar (tqdm, on stderr). ``scheduler``:
``None`` or ``"inprocess"`` runs them here one after another; ``"local"`` starts a
``LocalCluster`` of ``workers`` single-threaded worker processes for the call; anything else is
the address of a running scheduler (``tcp://host:8786``). Every job draws from its own seeded
generator, so the results do not depend on where or in which order they run.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["run_jobs"]


def run_jobs(fn: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
             scheduler: str | None = "local", workers: int = 2, desc: str = "jobs",
             progress: bool = True) -> list[Any]:
    """``[fn(*job) for job in jobs]``, where ``scheduler`` says (see the module docstring)."""
    from tqdm import tqdm

    if scheduler in (None, "inprocess"):
        return [fn(*j) for j in tqdm(jobs, desc=desc, file=sys.stderr, disable=not progress)]
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ValueError("a Dask scheduler needs dask[distributed] (pip install "
                         "'g2tr-belief[cluster]')") from None
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            futs = [client.submit(fn, *j, pure=False) for j in jobs]
            index = {f.key: i for i, f in enumerate(futs)}
            out: list[Any] = [None] * len(futs)
            for f in tqdm(as_completed(futs), total=len(futs), desc=desc, file=sys.stderr,
                          disable=not progress):
                out[index[f.key]] = f.result()
            return out
    finally:
        if cluster is not None:
            cluster.close()
