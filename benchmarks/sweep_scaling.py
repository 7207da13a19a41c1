"""Sweep scaling on Dask: two workers against one, the Dask path against a plain loop, memory of a long queue.

1. ``--runs`` runs (default 64) of the NLC cascade for ``--duration`` s (default 10) in FMU mode,
   as a sweep over the initial pendulum angle, on a LocalCluster of 1 and one of 2 worker processes:
   the speed-up (target >= 1.8x on two free cores).
2. The same runs as a plain loop in a fresh process (load_scenario, run, read_csv, metrics, one
   after the other) against the Dask path on one worker: the overhead of Dask, the supervised child
   process and the result files (target <= 10 %). The clusters' start-up is a figure of its own.
3. ``--queued`` runs (default 10 000) of a trivial scenario (a plant alone, 5 ms, in-process), all
   queued through the bounded window: the peak resident memory of this process (the client, target
   under 300 MB and flat) and of the workers with their runner processes, sampled every second.

Every figure is printed side by side with the machine (CPU, cores, load average at the start).

Parts 1 and 2 run Dask on 1 worker, Dask on 2 workers and the plain loop in turn, ``--rounds``
times (default 3) with the order rotated each round, and report the median of the per-round ratios.

Usage: ``python benchmarks/sweep_scaling.py [--runs 64] [--duration 10] [--rounds 3] [--queued 10000]``
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import psutil  # noqa: E402  (a dependency of distributed)

from cosim.master import run  # noqa: E402
from cosim.results import read_csv  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from pendubot.studies.sweep import connect, run_sweep  # noqa: E402
from pendubot.studies.sweep_metrics import Criteria, compute  # noqa: E402
from pendubot.studies.sweep_spec import load_spec, spec_points  # noqa: E402
from pendubot_fmu.fmi.build import build  # noqa: E402

CASCADE_SPEC = """base = "{base}"
mode = "fmu"
metrics = ["lost", "max_abs_phi", "max_abs_psi", "settling_time", "rms_u", "time_at_u_limit", "success"]
[overrides]
duration = {duration}
[[axes]]
field = "nodes.plant.parameters.phi0"
start = -0.2
stop = 0.2
num = {runs}
"""

TRIVIAL_SCENARIO = """name = "trivial"
duration = 0.005
[nodes.plant]
fmu = "plant"
[[disturbances]]
to = "plant.u"
kind = "step"
value = 0.0
"""

TRIVIAL_SPEC = """base = "trivial.toml"
mode = "inprocess"
metrics = ["lost", "max_abs_phi"]
[[axes]]
field = "nodes.plant.parameters.phi0"
start = -0.5
stop = 0.5
num = {queued}
"""


def machine() -> str:
    """CPU model, cores and load average."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return (
        f"{model}, {os.cpu_count()} cores, {psutil.virtual_memory().total / 2**30:.0f} GiB, Python "
        f"{platform.python_version()}, load average at start {load}"
    )


def plain_loop(spec, fmu_dir: Path) -> float:
    """The spec's runs one after the other in this process; wall time (s)."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="pendubot_loop_") as tmp:
        for point in spec_points(spec):
            scenario = load_scenario(spec.job.scenarios["base"], overrides=point.overrides)
            result = run(scenario, "fmu", tmp, fmu_dir, plot=False, progress=False)
            compute(spec.job.metrics, read_csv(result.csv_path), scenario, result, Criteria())
    return time.perf_counter() - start


def plain_loop_apart(spec_path: Path, fmu_dir: Path) -> float:
    """:func:`plain_loop` in a fresh process, as each Dask block runs in fresh runner processes (this
    one has run the Dask blocks' clients and schedulers); the loop's own wall time (s), imports
    excluded."""
    out = subprocess.run(
        [sys.executable, __file__, "--plain-loop", str(spec_path), str(fmu_dir)], check=True, capture_output=True, text=True
    ).stdout
    return float(out.split()[-1])


class MemorySampler:
    """Peak and per-second RSS of this process and, through the client, of the workers and their children."""

    def __init__(self):
        self.client_mb: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self) -> None:
        me = psutil.Process()
        while not self._stop.wait(1.0):
            self.client_mb.append(me.memory_info().rss / 2**20)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def worker_memory_mb(pid_root: int) -> tuple[float, float]:
    """RSS (MB) of the largest worker process and of the largest runner child under this process tree."""
    workers, runners = [0.0], [0.0]
    for proc in psutil.Process(pid_root).children(recursive=True):
        try:
            cmd = " ".join(proc.cmdline())
            rss = proc.memory_info().rss / 2**20
        except psutil.Error:
            continue
        (runners if "pendubot.studies.runner" in cmd else workers).append(rss)
    return max(workers), max(runners)


def scaling(spec, fmu_dir: Path, tmp: Path, args) -> list[str]:
    """Parts 1 and 2: Dask on 1 worker, Dask on 2 workers and the plain loop, in turn.

    This machine's speed drifts by up to 30 % within a minute (the same 10 s run: 0.19-0.33 s), so the
    configurations alternate block by block, the order rotated each round, and every ratio is taken
    within a round. Each Dask block starts its own LocalCluster (timed: the start-up is a figure of its
    own), warms its runner processes with a sweep of two runs per worker (untimed), runs the timed
    sweep through the scheduler's address (client, bundle, rows, results files) and closes the
    cluster: a cluster left up would tick, heartbeat and monitor on the cores the other one needs."""
    configs = ["dask1", "dask2", "loop"]
    wall: dict[str, list[float]] = {c: [] for c in configs}
    steady: dict[str, list[float]] = {c: [] for c in configs}
    inside: dict[str, list[float]] = {"dask1": [], "dask2": []}  # the runner's own time per run (rows' wall_time)
    startups: dict[str, list[float]] = {"dask1": [], "dask2": []}
    for r in range(args.rounds):
        for config in configs[r % 3 :] + configs[: r % 3]:
            if config == "loop":
                seconds = plain_loop_apart(spec.path, fmu_dir)
                wall[config].append(seconds)
                steady[config].append(seconds / args.runs)
                continue
            n = int(config[-1])
            t0 = time.perf_counter()
            client, cluster = connect(None, n)
            try:
                client.wait_for_workers(n)
                startups[config].append(time.perf_counter() - t0)
                address = cluster.scheduler_address
                run_sweep(
                    spec.job,
                    lambda n=n: itertools.islice(spec_points(spec), 2 * n),
                    tmp / f"warm-{config}-{r}",
                    scheduler=address,
                    fmu_dir=fmu_dir,
                    progress=False,
                )
                stamps: list[float] = []
                times: list[float] = []

                def on_row(row, stamps=stamps, times=times):
                    stamps.append(time.perf_counter())
                    times.append(row["wall_time"])

                summary = run_sweep(
                    spec.job,
                    lambda: spec_points(spec),
                    tmp / f"out-{config}-{r}",
                    scheduler=address,
                    fmu_dir=fmu_dir,
                    progress=False,
                    on_row=on_row,
                )
            finally:
                client.close()
                cluster.close()
            assert summary.new == args.runs and summary.counts["ok"] == args.runs, summary
            wall[config].append(summary.wall_time)
            steady[config].append((stamps[-1] - stamps[0]) / (len(stamps) - 1))  # s per run once started
            inside[config].append(statistics.median(times))

    def ratio(figures, a, b):
        return statistics.median(x / y for x, y in zip(figures[a], figures[b]))

    simulated = args.runs * args.duration
    med = {c: statistics.median(wall[c]) for c in configs}
    startup = {c: statistics.median(v) for c, v in startups.items()}
    dispatch = statistics.median(s / i for s, i in zip(steady["dask1"], inside["dask1"]))
    own = {c: statistics.median(inside[c]) for c in inside}
    return [
        f"{args.runs} runs x {args.duration:g} s, FMU mode (NLC cascade, 4 FMUs), {args.rounds} rounds "
        f"(medians; ratios: median of the per-round ratios):",
        f"  speed-up 2 workers / 1 worker, whole sweep:      {ratio(wall, 'dask1', 'dask2'):.2f}x  (target >= 1.8x)",
        f"  speed-up 2 workers / 1 worker, once running:     {ratio(steady, 'dask1', 'dask2'):.2f}x",
        f"  Dask 1 worker / plain loop, whole sweep:         {ratio(wall, 'dask1', 'loop'):.3f}  (target <= 1.10; "
        f"a running cluster: client, bundle, first run in a new runner, results files)",
        f"  Dask 1 worker / plain loop, per run once running: {ratio(steady, 'dask1', 'loop'):.3f}",
        f"  Dask 1 worker: row interval / the runner's own time per run: {dispatch:.3f}  (dispatch, same runs)",
        f"  the runner's own time per run: 1 worker {own['dask1']:.3f} s, 2 workers {own['dask2']:.3f} s",
        f"  LocalCluster start-up: 1 worker {startup['dask1']:.1f} s, 2 workers {startup['dask2']:.1f} s, once per "
        f"sweep command; with it, Dask 1 worker / plain loop: {(med['dask1'] + startup['dask1']) / med['loop']:.3f}, "
        f"speed-up 2 / 1: {(med['dask1'] + startup['dask1']) / (med['dask2'] + startup['dask2']):.2f}x for this sweep",
        f"  Dask, 1 worker   {med['dask1']:8.1f} s   ({simulated / med['dask1']:6.1f} s simulated per s)",
        f"  Dask, 2 workers  {med['dask2']:8.1f} s   ({simulated / med['dask2']:6.1f} s simulated per s)",
        f"  plain loop       {med['loop']:8.1f} s   ({simulated / med['loop']:6.1f} s simulated per s)",
        "  per round, s (dask1 / dask2 / loop): "
        + "; ".join(f"{a:.1f} / {b:.1f} / {c:.1f}" for a, b, c in zip(wall["dask1"], wall["dask2"], wall["loop"])),
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--queued", type=int, default=10_000)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the three scaling configurations")
    parser.add_argument("--skip-scaling", action="store_true")
    parser.add_argument("--skip-memory", action="store_true")
    parser.add_argument("--plain-loop", nargs=2, metavar=("SPEC", "FMU_DIR"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.plain_loop:  # the child of plain_loop_apart
        print(f"{plain_loop(load_spec(Path(args.plain_loop[0])), Path(args.plain_loop[1])):.6f}")
        return 0
    print(f"machine: {machine()}")
    lines = []
    with tempfile.TemporaryDirectory(prefix="pendubot_sweep_bench_") as tmp:
        tmp = Path(tmp)
        fmu_dir = tmp / "fmus"
        base = (ROOT / "cosim" / "scenarios" / "nlc_5ms.toml").as_posix()
        if not args.skip_scaling:
            build(fmu_dir, types=["filter", "inner", "nlc", "plant"])
            spec_path = tmp / "cascade.toml"
            spec_path.write_text(CASCADE_SPEC.format(base=base, duration=args.duration, runs=args.runs))
            spec = load_spec(spec_path)
            lines += scaling(spec, fmu_dir, tmp, args)
            print("\n".join(lines))
        if not args.skip_memory:
            (tmp / "trivial.toml").write_text(TRIVIAL_SCENARIO)
            spec_path = tmp / "trivial_sweep.toml"
            spec_path.write_text(TRIVIAL_SPEC.format(queued=args.queued))
            spec = load_spec(spec_path)
            peaks = {"worker": 0.0, "runner": 0.0}
            rows = [0]
            me = os.getpid()

            def on_row(row):
                rows[0] += 1
                if rows[0] % 500 == 0:
                    w, r = worker_memory_mb(me)
                    peaks["worker"] = max(peaks["worker"], w)
                    peaks["runner"] = max(peaks["runner"], r)

            with MemorySampler() as sampler:
                summary = run_sweep(spec.job, lambda: spec_points(spec), tmp / "trivial_out", workers=2, progress=False, on_row=on_row)
            mb = sampler.client_mb
            tenth = max(1, len(mb) // 10)
            memory = [
                f"{args.queued} queued runs of a trivial scenario (plant alone, 5 ms, in-process), 2 workers, {summary.wall_time:.0f} s:",
                f"  client RSS: first 10 % of the run {max(mb[:tenth]):.0f} MB, last 10 % {max(mb[-tenth:]):.0f} MB, "
                f"peak {max(mb):.0f} MB  (target < 300 MB, flat)",
                f"  worker RSS peak {peaks['worker']:.0f} MB, runner process RSS peak {peaks['runner']:.0f} MB",
                f"  rows written {summary.new}, {summary.new / summary.wall_time:.0f} runs/s",
            ]
            print("\n".join(memory))
    return 0


if __name__ == "__main__":
    sys.exit(main())
