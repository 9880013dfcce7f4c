"""Independent jobs run in parallel, results in the order of the jobs.

The simple form of the dask engine (:mod:`sprayboom.cosim.cluster`) for the identification's experiments
and the validation runs: a local cluster started for the jobs (or a client given), the jobs
mapped over it, the results returned as a list. FMU runs hold no shared state, so worker
processes use every core; the results are those of a serial run, bit for bit.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from typing import TYPE_CHECKING, Any, Callable, Sequence, TypeVar

from sprayboom.cosim.cluster import cluster_client, map_completed

if TYPE_CHECKING:
    from distributed import Client

R = TypeVar("R")


def run_parallel(function: Callable[..., R], jobs: Sequence[tuple[Any, ...]], workers: int | None = None,
                 progress: bool | None = False, unit: str = "job", client: "Client | None" = None) -> list[R]:
    """``[function(*job) for job in jobs]`` on dask, in the order of ``jobs``.

    Parameters
    ----------
    function : a module-level function (the workers import it by name)
    jobs : argument tuples, picklable
    workers : processes of the local cluster started for these jobs (default: the CPU count,
        at most one per job); 1 runs them in this process. Ignored with ``client``
    progress : progress bar of finished jobs on stderr (None: only on a terminal)
    unit : what the bar counts
    client : an open dask Client to run on instead of a new local cluster

    The first job that raises stops the others and its exception is raised here.
    """
    results: list[Any] = [None] * len(jobs)
    where_to_run = (nullcontext(client) if client is not None
                    else cluster_client(None, min(workers or os.cpu_count() or 1, max(len(jobs), 1))))
    with where_to_run as where:
        for index, result in map_completed(function, jobs, where, progress=progress, unit=unit):
            results[index] = result
    return results
