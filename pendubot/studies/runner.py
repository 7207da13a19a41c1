"""One sweep run in a supervised child process, so that a hanging or crashing run cannot take its worker down.

A Dask task cannot be interrupted once its thread runs, and an FMU that crashes
(a segfault in native code) would kill the Dask worker with it. Each worker
thread therefore keeps one child process (``python -m pendubot.studies.runner``)
that imports the project once and runs one point at a time; the worker waits
for its answer at most the run's timeout, and on a timeout or a crash kills the
child and starts a fresh one for the next run. This is a per-thread sandbox,
not a pool: Dask distributes the runs.

The protocol on the child's stdin/stdout is a sequence of frames, each an
8-byte little-endian length and a pickle: the child's ``{"ready": True}`` once it
has imported the project, then a task dict in, a result dict out, per run.

:func:`execute` is the Dask task: it unpacks the sweep's bundle (scenario files,
user metric modules, FMUs) into a worker-local cache once per host and hands the
task's runs (one, or a batch of short ones) to the thread's child, one after the
other. This module imports only the standard library, so the Dask worker itself
never imports the project.
"""

from __future__ import annotations

import gzip
import logging
import os
import pickle
import select
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

log = logging.getLogger(__name__)

_HEADER = struct.Struct("<Q")
#: Seconds a new runner process may take to import the project and report ready.
START_TIMEOUT = 300.0


def _write_frame(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _read_exact(stream, n: int) -> bytes | None:
    chunks = []
    while n:
        chunk = stream.read(n)
        if not chunk:
            return None
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def _read_frame(stream):
    header = _read_exact(stream, _HEADER.size)
    if header is None:
        return None
    data = _read_exact(stream, _HEADER.unpack(header)[0])
    return None if data is None else pickle.loads(data)


def run_task(task: dict) -> dict:
    """Run one point in this process and compute its metrics.

    Parameters
    ----------
    task : dict
        ``scenario`` (path), ``overrides`` (nested dict), ``mode``, ``fmu_dir``, ``metrics`` (names),
        ``criteria`` (:class:`~pendubot.studies.sweep_metrics.Criteria` fields), ``log`` (bool: return the CSV),
        ``sys_path`` (folders to import user metrics from).

    Returns
    -------
    dict
        ``status`` ("ok" or "error"), ``message``, ``metrics`` (by column), ``log`` (gzip of the CSV or None).
    """
    from cosim.master import run
    from cosim.results import read_csv
    from cosim.scenario import ScenarioError, load_scenario

    from .sweep_metrics import Criteria, compute

    for folder in task.get("sys_path", []):
        if folder not in sys.path:
            sys.path.insert(0, folder)
    try:
        scenario = load_scenario(task["scenario"], overrides=task["overrides"])
    except ScenarioError as exc:
        return {"status": "error", "message": str(exc), "metrics": {}, "log": None}
    with tempfile.TemporaryDirectory(prefix="pendubot_run_") as tmp:
        try:
            result = run(scenario, task["mode"], tmp, task["fmu_dir"], plot=False, progress=False)
        except Exception as exc:
            return {"status": "error", "message": f"{type(exc).__name__}: {exc}", "metrics": {}, "log": None}
        if not result.ok and not result.lost:
            return {"status": "error", "message": result.message, "metrics": {}, "log": None}
        try:
            columns = read_csv(result.csv_path)
            values = compute(task["metrics"], columns, scenario, result, Criteria(**task["criteria"]))
        except ValueError as exc:
            return {"status": "error", "message": str(exc), "metrics": {}, "log": None}
        data = gzip.compress(Path(result.csv_path).read_bytes(), 6) if task.get("log") else None
    return {"status": "ok", "message": result.message, "metrics": values, "log": data}


class ChildProcess:
    """The supervised child process of one worker thread (started on first use, replaced after a failure)."""

    def __init__(self):
        self._proc: subprocess.Popen | None = None

    def _start(self) -> subprocess.Popen | str:
        """A ready child, or the reason why none started (its imports are not part of any run's timeout)."""
        proc = subprocess.Popen(
            [sys.executable, "-m", "pendubot.studies.runner"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=None,
            close_fds=True,
            bufsize=0,
        )
        assert proc.stdout is not None  # stdout=PIPE
        ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT)
        hello = _read_frame(proc.stdout) if ready else None
        if hello != {"ready": True}:
            proc.kill()
            proc.wait()
            return f"runner process did not start within {START_TIMEOUT:g} s (exit code {proc.returncode})"
        return proc

    def run(self, task: dict, timeout: float) -> dict:
        """Run ``task`` in the child; a timeout or a dead child gives an ``error``/``timeout`` result."""
        if self._proc is None or self._proc.poll() is not None:
            started = self._start()
            if isinstance(started, str):
                return {"status": "error", "message": started, "metrics": {}, "log": None}
            self._proc = started
        proc = self._proc
        start = time.monotonic()
        try:
            _write_frame(proc.stdin, task)
        except (BrokenPipeError, OSError) as exc:
            self.kill()
            return {"status": "error", "message": f"runner process unavailable: {exc}", "metrics": {}, "log": None}
        assert proc.stdout is not None  # stdout=PIPE
        ready, _, _ = select.select([proc.stdout], [], [], timeout)
        if not ready:
            self.kill()
            return {"status": "timeout", "message": f"no result within the per-run timeout of {timeout:g} s", "metrics": {}, "log": None}
        result = _read_frame(proc.stdout)
        if result is None:
            code = proc.wait()
            self._proc = None
            return {
                "status": "error",
                "message": f"runner process died (exit code {code}) after {time.monotonic() - start:.1f} s",
                "metrics": {},
                "log": None,
            }
        return result

    def kill(self) -> None:
        """Stop the child (if any)."""
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait()
            self._proc = None


def materialise(bundle: dict) -> Path:
    """The worker-local copy of a bundle, keyed by its hash (written once per host, atomically)."""
    root = Path(tempfile.gettempdir()) / "pendubot-sweep-cache" / bundle["hash"]
    if (root / ".complete").exists():
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"{bundle['hash']}.", dir=root.parent))
    for rel, text in bundle["scenario_files"].items():
        target = tmp / "scenarios" / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    (tmp / "modules").mkdir()
    for name, data in bundle["modules"].items():
        (tmp / "modules" / f"{name}.py").write_bytes(data)
    (tmp / "fmus").mkdir()
    for name, data in bundle["fmus"].items():
        (tmp / "fmus" / name).write_bytes(data)
    (tmp / ".complete").touch()
    try:
        tmp.rename(root)
    except OSError:  # another worker of this host was first
        shutil.rmtree(tmp, ignore_errors=True)
    return root


_LOCAL = threading.local()


def execute(bundle: dict, tasks: list[dict]) -> list[dict]:
    """Dask task: run one or more points, one after the other, in this worker thread's supervised child process.

    Several points per task when runs are short (the sweep's driver decides, see
    :func:`pendubot.studies.sweep.batch_size`): each still has its own timeout, and a run that times out
    or crashes its child is replaced by a fresh child for the next point of the batch.

    This module imports only the standard library at module level, so a worker that runs the
    task does not import the project itself: the child does.
    """
    root = materialise(bundle)
    runner = getattr(_LOCAL, "runner", None)
    if runner is None:
        runner = _LOCAL.runner = ChildProcess()
    results = []
    for task in tasks:
        child_task = {
            "scenario": str(root / "scenarios" / bundle["bases"][task["base"]]),
            "overrides": task["overrides"],
            "mode": task["mode"],
            "fmu_dir": str(root / "fmus"),
            "metrics": task["metrics"],
            "criteria": task["criteria"],
            "log": task["log"],
            "sys_path": [str(root / "modules")],
        }
        start = time.perf_counter()
        result = runner.run(child_task, task["timeout"])
        result["wall_time"] = time.perf_counter() - start
        results.append(result)
    return results


def main() -> int:
    """Child side: answer task frames on stdin with result frames on stdout until stdin closes."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed by a block goes to stderr, never into the protocol
    # A lost run is an expected outcome of a sweep (its row says so): only critical messages reach the worker's log.
    logging.basicConfig(level=logging.CRITICAL, format="%(levelname)s %(name)s: %(message)s")
    import cosim.master  # noqa: F401  (imported before the first task, outside its timeout)
    import cosim.results  # noqa: F401

    _write_frame(out, {"ready": True})
    while True:
        task = _read_frame(sys.stdin.buffer)
        if task is None:
            return 0
        try:
            result = run_task(task)
        except Exception as exc:  # the answer must always come back: a failure is an error row
            result = {"status": "error", "message": f"{type(exc).__name__}: {exc}", "metrics": {}, "log": None}
        _write_frame(out, result)


if __name__ == "__main__":
    sys.exit(main())
