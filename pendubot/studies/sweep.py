"""The sweep engine on Dask distributed: bounded tasks in flight, batches of short runs, rows streamed to disk.

:func:`run_sweep` submits a :class:`~pendubot.studies.sweep_spec.Job`'s points to a Dask
cluster with a bounded number of tasks in flight, hands each row to the results folder
(:class:`~pendubot.studies.sweep_results.ResultStore`) as it arrives and skips the points
whose rows are already on disk. The spec is :mod:`pendubot.studies.sweep_spec`, what the
workers receive :mod:`pendubot.studies.sweep_bundle`, one run on a worker
:mod:`pendubot.studies.runner`.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from .runner import execute
from .sweep_bundle import make_bundle
from .sweep_results import ResultStore
from .sweep_spec import Job, Point, set_field

log = logging.getLogger(__name__)

#: Short runs go to the workers in batches of up to this many, each batch filling about TASK_SECONDS
#: (s): Dask's own cost per task (scheduler, worker, client, the result's trip back) is paid once per
#: batch; on 2 cores it is 20-45 ms of CPU per task against runs of 0.25 s (docs/benchmarks.md).
MAX_BATCH = 32
TASK_SECONDS = 1.0


@dataclass
class Summary:
    """Outcome of :func:`run_sweep`."""

    total: int
    skipped: int
    new: int
    counts: dict[str, int]
    wall_time: float
    out_dir: Path
    parquet: Path
    csv: Path
    tasks: int = 0  # Dask tasks the new runs went in (batches of short runs)


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached."""


#: Dask configuration of the LocalCluster's worker processes. Dask's statistical profiler samples every
#: worker thread's stack every 10 ms; a sweep task spends its time blocked on its runner process's pipe,
#: so the samples say nothing, and on 2 cores they cost: per worker 0.8 s of CPU in a 10 s sweep of
#: 64 runs with the profiler, 0.47 s without (benchmarks/sweep_scaling.py, docs/benchmarks.md).
LOCAL_WORKER_CONFIG = {"distributed": {"worker": {"profile": {"enabled": False}}}}


def connect(scheduler: str | None, workers: int | None, connect_timeout: float = 10.0):
    """A Dask client: on the scheduler at ``scheduler``, or on a new LocalCluster of ``workers`` processes.

    Returns
    -------
    (client, cluster)
        ``cluster`` is None for an existing scheduler.

    Raises
    ------
    SchedulerError
        When the scheduler does not answer within ``connect_timeout`` seconds.
    """
    import dask.config
    from distributed import Client, LocalCluster

    # Dask's own INFO messages (scheduler and worker start, connections) are not the sweep's news.
    logging.getLogger("distributed").setLevel(max(logging.WARNING, logging.getLogger().getEffectiveLevel()))
    if scheduler:
        try:
            return Client(scheduler, timeout=connect_timeout), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(
                f"--scheduler {scheduler}: cannot connect within {connect_timeout:g} s ({type(exc).__name__}: {exc})".replace("\n", " ")
            ) from None
    n = workers or os.cpu_count() or 1
    # Everything listens on 127.0.0.1; the scheduler's HTTP endpoints take a free port (not 8787, which
    # another cluster on the machine may hold).
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.ERROR,
        config=dask.config.merge(dask.config.config, LOCAL_WORKER_CONFIG),
    )  # Nanny merges shallowly
    return Client(cluster), cluster


def run_sweep(
    job: Job,
    points: Callable[[], Iterable[Point]],
    out_dir: Path | str,
    scheduler: str | None = None,
    workers: int | None = None,
    fmu_dir: Path | str | None = None,
    progress: bool | None = None,
    window: int | None = None,
    connect_timeout: float = 10.0,
    description: dict | None = None,
    on_row: Callable[[dict], None] | None = None,
) -> Summary:
    """Run every point not yet in ``out_dir`` on Dask and stream the rows to disk.

    Parameters
    ----------
    job : Job
        What the runs share.
    points : callable
        Returns a fresh iterator over the points (called twice: to count, then to submit).
    out_dir : path
        Results folder (see :class:`ResultStore`).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); default a LocalCluster.
    workers : int, optional
        LocalCluster worker processes (default one per core).
    fmu_dir : path, optional
        Where the FMUs (of :attr:`Job.fmu_kind`) are built on this machine before they are shipped (``fmu``
        mode; default a temporary folder); current ones are reused.
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal).
    window : int, optional
        Tasks in flight at most (default four per worker thread).
    connect_timeout : float
        Seconds to wait for the scheduler.
    description : dict, optional
        Written into ``sweep.json``.
    on_row : callable, optional
        Called with every new row.

    Returns
    -------
    Summary

    Raises
    ------
    SpecError
        When ``out_dir`` holds another spec's results.
    SchedulerError
        When the scheduler cannot be reached (nothing is written then).
    pendubot_fmu.fmi.cbuild.CTwinError
        When the C FMUs of ``fmu_kind = "c"`` cannot be built (no gcc; nothing is written then).
    """
    start = time.perf_counter()
    store = ResultStore(Path(out_dir), job)
    store.check()
    done = store.done()
    total = 0
    todo_ids: set[str] = set()  # a point given twice (same run id) runs once
    for point in points():
        total += 1
        if point.run_id not in done:
            todo_ids.add(point.run_id)
    pending = len(todo_ids)
    counts = {"ok": 0, "error": 0, "timeout": 0, "lost": 0, "success": 0}
    if pending == 0:
        if store.parts.exists():
            store.consolidate()
        return Summary(total, total, 0, counts, time.perf_counter() - start, store.out_dir, store.parquet_path, store.csv_path)
    client, cluster = connect(scheduler, workers, connect_timeout)
    tmp_fmus = None
    try:
        if job.mode == "fmu" and fmu_dir is None:
            tmp_fmus = tempfile.mkdtemp(prefix="pendubot_sweep_fmus_")
        fmu_root = Path(tmp_fmus) if tmp_fmus else Path(fmu_dir) if fmu_dir is not None else None
        bundle = make_bundle(job, fmu_root if job.mode == "fmu" else None)
        store.open({**(description or {}), "points": total, "mode": job.mode, "fmu_kind": job.fmu_kind if job.mode == "fmu" else None})
        remote_bundle = client.scatter(bundle, broadcast=True, hash=False)
        threads = sum(client.nthreads().values()) or 1
        window = window or 4 * threads
        dispatch = _Dispatch(client, job, remote_bundle, _pending(points, todo_ids), pending, threads)
        _drive(dispatch, store, window, progress, counts, on_row)
        tasks = dispatch.submitted
    finally:
        store.flush()
        client.close()
        if cluster is not None:
            cluster.close()
        if tmp_fmus:
            shutil.rmtree(tmp_fmus, ignore_errors=True)
    store.consolidate()
    return Summary(
        total, total - pending, pending, counts, time.perf_counter() - start, store.out_dir, store.parquet_path, store.csv_path, tasks
    )


def batch_size(remaining: int, threads: int, run_seconds: float | None) -> int:
    """Runs per Dask task: one until runs have been timed, then as many as fill :data:`TASK_SECONDS`,
    at most :data:`MAX_BATCH` and at most ``remaining / (4 threads)`` (rounded up), so that batches
    shrink to single runs towards the end and no worker waits on another's last long batch.

    Examples
    --------
    >>> batch_size(64, 2, None), batch_size(64, 2, 0.25), batch_size(6, 2, 0.25), batch_size(64, 2, 30.0)
    (1, 4, 1, 1)
    """
    if run_seconds is None or not run_seconds > 0:
        return 1
    return max(1, min(MAX_BATCH, int(TASK_SECONDS / run_seconds), -(-remaining // (4 * threads))))


class _Dispatch:
    """Submits a sweep's pending points with at most ``window`` tasks in flight and turns each finished
    task into rows (one task is one run or a batch of short runs, :func:`batch_size`).

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.
    job : Job
        What the runs share.
    remote_bundle : distributed.Future
        The scattered bundle (:func:`~pendubot.studies.sweep_bundle.make_bundle`).
    points : iterator of (int, Point)
        The points still to submit, with their index in the spec.
    remaining : int
        How many ``points`` yields.
    threads : int
        Worker threads of the cluster (for the batch size).
    """

    def __init__(self, client, job: Job, remote_bundle, points: Iterator[tuple[int, Point]], remaining: int, threads: int):
        from distributed import as_completed

        self.client = client
        self.job = job
        self.remote_bundle = remote_bundle
        self.points = points
        self.remaining = remaining
        self.threads = threads
        self.completed = as_completed()
        self.batches: dict[str, list[tuple[int, Point, int]]] = {}
        #: The last runs' own times (s), for the batch size.
        self.recent: deque[float] = deque(maxlen=16)
        #: Tasks submitted so far.
        self.submitted = 0

    def submit_next(self) -> bool:
        """Submit the next batch; False when no point is left."""
        job = self.job
        size = batch_size(self.remaining, self.threads, statistics.median(self.recent) if self.recent else None)
        batch, tasks = [], []
        for i, point in itertools.islice(self.points, size):
            seed = job.run_seed(point)
            overrides = point.overrides
            for k, fld in enumerate(job.seed_fields):
                overrides = set_field(overrides, fld, seed + k)
            batch.append((i, point, seed))
            tasks.append(
                {
                    "base": point.base,
                    "overrides": overrides,
                    "mode": job.mode,
                    "metrics": job.metrics,
                    "criteria": job.criteria.__dict__,
                    "log": job.logs,
                    "timeout": job.timeout,
                }
            )
        if not batch:
            return False
        self.remaining -= len(batch)
        future = self.client.submit(execute, self.remote_bundle, tasks, key=f"pendubot-run-{batch[0][1].run_id}", pure=False, retries=0)
        self.batches[future.key] = batch
        self.completed.add(future)
        self.submitted += 1
        return True

    def finished(self) -> Iterator[tuple[list[tuple[int, Point, int]], list[dict]]]:
        """Each finished task's batch ``(index, point, seed)`` with its results, as the tasks complete."""
        for future in self.completed:
            batch = self.batches.pop(future.key)
            try:
                results = future.result()
            except Exception as exc:  # the task itself failed (worker lost, ...): an error row per run
                results = [
                    {"status": "error", "message": f"{type(exc).__name__}: {exc}", "metrics": {}, "log": None, "wall_time": math.nan}
                ] * len(batch)
            future.release()
            yield batch, results


def _drive(
    dispatch: _Dispatch,
    store: ResultStore,
    window: int,
    progress: bool | None,
    counts: dict[str, int],
    on_row: Callable[[dict], None] | None,
) -> None:
    """Keep ``window`` tasks of ``dispatch`` in flight; write each row (and count it in ``counts``) as its
    task completes."""
    from tqdm import tqdm

    if progress is None:
        progress = sys.stderr.isatty()
    job = dispatch.job
    bar = tqdm(total=dispatch.remaining, unit="run", disable=not progress, file=sys.stderr, mininterval=0.5)
    for _ in range(window):
        if not dispatch.submit_next():
            break
    try:
        for batch, results in dispatch.finished():
            for (i, point, seed), result in zip(batch, results):
                row = {
                    "run_id": point.run_id,
                    "index": i,
                    "replicate": point.replicate,
                    "seed": seed,
                    **point.params,
                    "status": result["status"],
                    "message": str(result["message"])[:2000],
                    **result["metrics"],
                    "wall_time": result.get("wall_time", math.nan),
                    "spec_hash": job.spec_hash,
                    "log": None,
                }
                counts[result["status"]] = counts.get(result["status"], 0) + 1
                counts["lost"] += bool(result["metrics"].get("lost"))
                counts["success"] += bool(result["metrics"].get("success"))
                if result["status"] == "ok":
                    dispatch.recent.append(row["wall_time"])
                store.add(row, result.get("log"))
                if on_row is not None:
                    on_row(row)
            bar.update(len(batch))
            dispatch.submit_next()
    finally:
        bar.close()


def _pending(points: Callable[[], Iterable[Point]], todo_ids: set[str]) -> Iterator[tuple[int, Point]]:
    """The points whose run id is in ``todo_ids``, with their index, each id once."""
    todo = set(todo_ids)
    for i, point in enumerate(points()):
        if point.run_id in todo:
            todo.discard(point.run_id)
            yield i, point
