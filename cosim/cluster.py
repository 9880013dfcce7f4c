"""Many independent runs on dask.distributed: a local cluster, or an existing one by address.

Every piece of work that runs many simulations (campaigns, the parallel identification
experiments, the validation runs) goes through :func:`map_completed` (or
:func:`sprayboom.cosim.parallel.run_parallel` for an ordered list): one engine.

* **Where it runs.** :func:`cluster_client` gives a dask ``Client``: on a ``LocalCluster`` of
  ``workers`` processes with one thread each (FMUs are native code; processes keep them apart
  and use every core), or on an existing scheduler (``tcp://host:port``). It closes only what it
  opened. With ``workers == 1`` and no scheduler it gives None: the work then runs serially in
  this process, with the same results bit for bit (the same function on the same arguments).
* **Self-contained tasks.** Files every task needs (the FMUs) travel inside each task as bytes
  (:class:`FileSet`, ``files=``), so the workers need no shared file system. Each worker writes
  a set once into its own dask scratch folder (``Worker.local_directory``, which dask removes
  with the worker), under the SHA-256 of the set's content, FMUs extracted, and every later task
  finds it there and runs the FMUs in place.
  At most about two tasks per worker thread are in flight, so the scheduler never holds the
  bytes of a whole campaign.
* **Faults.** A task whose worker process dies (killed, out of memory, a crash in native code)
  is rescheduled by the dask scheduler on another worker; after
  ``distributed.scheduler.allowed-failures`` deaths (dask's default: 3) it fails with
  ``KilledWorker``. dask's ``retries=`` would also re-run tasks that raised, which for a
  deterministic simulation only repeats the error, so it is not used. Ctrl-C cancels what is
  still queued.
* **Progress.** A tqdm bar on stderr: done, failed (``failed=``), elapsed and ETA.
"""

from __future__ import annotations

import hashlib
import io
import logging
import os
import shutil
import sys
import tempfile
import uuid
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator, Mapping, Sequence, TypeVar

from tqdm import tqdm

from sprayboom.common.errors import InputError

if TYPE_CHECKING:
    from distributed import Client

R = TypeVar("R")

#: Folder inside a worker's scratch space that holds the file sets.
CACHE_FOLDER = "sprayboom-files"
#: Tasks in flight per worker thread: one running, one queued behind it.
TASKS_PER_THREAD = 2
#: Seconds to wait for a scheduler given by address.
CONNECT_TIMEOUT_S = 10.0


class ClusterError(InputError):
    """The dask scheduler given cannot be reached, or the cluster cannot be started."""


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class FileSet:
    """Files (relative path -> bytes) that travel with every task and are cached per worker.

    ``unpack``: the entries that are zip archives (FMUs) to be written extracted, as a folder of
    that name, so that the runs use them in place rather than extract them each time.
    ``digest`` is the SHA-256 of the set (names, content, what is unpacked); it names the folder
    the set is written to, so a worker writes each set once.
    """

    files: Mapping[str, bytes]
    unpack: frozenset[str]
    digest: str

    @classmethod
    def of(cls, files: Mapping[str, bytes], unpack: Iterable[str] = ()) -> "FileSet":
        unpack = frozenset(unpack)
        for name in files:
            path = Path(name)
            if path.is_absolute() or ".." in path.parts or not path.parts:
                raise InputError(f"file set entry {name!r} must be a relative path inside the set")
        if unpack - set(files):
            raise InputError(f"file set: {sorted(unpack - set(files))} to unpack are not in the set")
        summary = "\n".join(f"{name}\0{_digest(data)}\0{name in unpack}" for name, data in sorted(files.items()))
        return cls(dict(files), unpack, _digest(summary.encode()))

    def materialize(self, cache: str | Path) -> Path:
        """The folder under ``cache`` that holds the set, written on first use; returns it.

        The set is written to a temporary folder and renamed into place, so a task never sees
        half a set (tasks of several threads may race: the first rename wins).
        """
        root = Path(cache) / self.digest
        if root.is_dir():
            return root
        Path(cache).mkdir(parents=True, exist_ok=True)
        partial = Path(tempfile.mkdtemp(prefix=f"{self.digest[:12]}.", suffix=".part", dir=cache))
        try:
            for name, data in self.files.items():
                target = partial / name
                target.parent.mkdir(parents=True, exist_ok=True)
                if name in self.unpack:
                    with zipfile.ZipFile(io.BytesIO(data)) as archive:
                        archive.extractall(target)  # member names are kept inside target
                else:
                    target.write_bytes(data)
            try:
                os.rename(partial, root)
            except OSError:
                if not root.is_dir():
                    raise
        finally:
            shutil.rmtree(partial, ignore_errors=True)
        return root


def _run_task(function: Callable[..., R], files: FileSet | None, job: Sequence[Any]) -> R:
    """The body of one dask task: ``function(*job)``, or ``function(set_folder, *job)``."""
    if files is None:
        return function(*job)
    from distributed import get_worker

    return function(files.materialize(Path(get_worker().local_directory) / CACHE_FOLDER), *job)


@contextmanager
def cluster_client(scheduler: str | None = None, workers: int | None = None, *,
                   serial_for_one: bool = True) -> Iterator["Client | None"]:
    """A dask Client for the duration of the ``with`` block.

    Parameters
    ----------
    scheduler : address of a running dask scheduler (``tcp://host:port``); None starts a
        ``LocalCluster``
    workers : worker processes of the local cluster, one thread each (default: the CPU count);
        ignored with a scheduler
    serial_for_one : with 1 worker and no scheduler, yield None (run serially in this process)
        rather than start a cluster of one worker

    Raises
    ------
    ClusterError
        when the scheduler cannot be reached or the local cluster does not start.
    """
    if workers is not None and workers < 1:
        raise InputError(f"workers = {workers!r} must be at least 1")
    if serial_for_one and scheduler is None and (workers or os.cpu_count() or 1) == 1:
        yield None
        return
    from distributed import Client, LocalCluster

    cluster = None
    try:
        if scheduler is not None:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        else:
            # the scheduler's HTTP server on a free port: a cluster already on dask's 8787 is left alone
            # silence_logs: the workers' own log lines stay quiet (a failing task reaches the caller
            # as its exception or error row); under load a worker's last heartbeat may meet the
            # scheduler already closing, and its traceback on the user's terminal means nothing
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
            client = Client(cluster)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        if cluster is not None:
            cluster.close()
        where = f"the dask scheduler at {scheduler!r}" if scheduler else "a local dask cluster"
        raise ClusterError(f"cannot connect to {where}: {exc}") from exc
    except RuntimeError as exc:  # the workers did not start
        raise ClusterError(f"cannot start a local dask cluster of {workers or os.cpu_count()} workers: {exc} (a "
                           "script that starts one must do so under `if __name__ == \"__main__\":`, as its worker "
                           "processes import it)") from exc
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _threads(client: "Client") -> int:
    return sum(client.nthreads().values())


def map_completed(function: Callable[..., R], jobs: Sequence[Sequence[Any]], client: "Client | None" = None, *,
                  files: FileSet | None = None, progress: bool | None = False, unit: str = "task",
                  failed: Callable[[Any], bool] | None = None, errors: str = "raise") -> Iterator[tuple[int, Any]]:
    """``function(*job)`` for every job, yielded as ``(index in jobs, result)`` when done.

    Parameters
    ----------
    function : a module-level function (the workers import it by name)
    jobs : argument tuples, picklable
    client : where to run; None runs the jobs one after the other in this process, in order
    files : files the function needs: written once per worker (or once into a temporary folder
        for the serial path) and passed as the function's first argument (the set's folder)
    progress : a progress bar on stderr (None: only on a terminal)
    unit : what the bar counts
    failed : tells a result that counts as failed (shown on the bar); exceptions always count
    errors : ``"raise"``: the first exception of a job is raised here (the other jobs are
        cancelled); ``"return"``: it is yielded in place of the result (``KilledWorker`` for a job
        whose workers kept dying)

    Yields
    ------
    (int, object)
        the job's index and its result (or exception, with ``errors="return"``)
    """
    if errors not in ("raise", "return"):
        raise ValueError(f"errors must be 'raise' or 'return', not {errors!r}")
    bar = tqdm(total=len(jobs), unit=unit, disable=(None if progress is None else not progress), file=sys.stderr)
    n_failed = 0

    def count(result: Any) -> None:
        nonlocal n_failed
        if isinstance(result, BaseException) or (failed is not None and failed(result)):
            n_failed += 1
            bar.set_postfix_str(f"{n_failed} failed", refresh=False)
        bar.update()

    try:
        if client is None:
            with tempfile.TemporaryDirectory(prefix="sprayboom-files-") as cache:
                for index, job in enumerate(jobs):
                    try:
                        result = function(files.materialize(cache), *job) if files else function(*job)
                    except Exception as exc:
                        if errors == "raise":
                            raise
                        result = exc
                    count(result)
                    yield index, result
            return
        yield from _map_on_client(function, jobs, client, files, errors, count)
    finally:
        bar.close()


def _map_on_client(function: Callable[..., R], jobs: Sequence[Sequence[Any]], client: "Client",
                   files: FileSet | None, errors: str, count: Callable[[Any], None]) -> Iterator[tuple[int, Any]]:
    from distributed import as_completed

    label = f"{getattr(function, '__name__', 'task')}-{uuid.uuid4().hex[:8]}"
    queue = iter(enumerate(jobs))
    index_of: dict[Any, int] = {}
    done = as_completed()

    def submit_more() -> None:
        window = TASKS_PER_THREAD * max(_threads(client), 1)
        while len(index_of) < window:
            item = next(queue, None)
            if item is None:
                return
            future = client.submit(_run_task, function, files, item[1], key=f"{label}-{item[0]}", pure=False)
            index_of[future] = item[0]
            done.add(future)

    try:
        submit_more()
        for future in done:
            index = index_of.pop(future)
            if future.status == "finished":
                result = future.result()
            else:
                try:
                    exc = future.exception()
                except Exception as cancelled:  # a cancelled future has no exception to give
                    exc = cancelled
                if errors == "raise":
                    raise exc
                result = exc
            future.release()
            submit_more()
            count(result)
            yield index, result
    finally:
        if index_of:
            client.cancel(list(index_of))
