"""The simulation master: runs a scenario on the kernel (:mod:`cosim.graph`) at 5 ms ticks.

Tick ``k`` (``t = k * 5 ms``), default ordering *sample, compute, actuate*
(:class:`cosim.graph.GaussSeidel`):

1. every feedthrough node that is due (``k % n == 0`` for a node of period
   ``n`` ticks) reads the latest published outputs of its sources and steps
   with ``doStep(t, n * 5 ms)``, in topological order (filter, outer loop,
   inner loop); a node that is not due holds its outputs (zero-order hold);
   a node with ``delay = 1`` publishes an activation's result only at its
   next activation (computation during one sub-sampling period, docs/report_notes.md item 12);
2. the observers see tick ``k``: the row is recorded (plant state at ``t``, the
   controller outputs applied over ``[t, t + 5 ms)``) and the limits are checked;
3. the nodes without feedthrough (the plant) step from ``t`` to ``t + 5 ms``.

After the last tick, step 1 and 2 run once more so the result ends at the
scenario's duration. The same loop drives in-process blocks and FMUs; see
``docs/master.md``.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pendubot_fmu.blocks import BASE_STEP

from . import MODES
from .graph import ALGORITHMS, LimitCheck, LossOfControl, Node, Observer, Outcome, Recorder, Stop, execute, execution_order, wire
from .results import CsvRecorder, plot_run
from .runtime import open_runtime
from .scenario import NAME_PATTERN, Scenario, ScenarioError

log = logging.getLogger(__name__)

ORDERINGS = tuple(ALGORITHMS)
__all__ = ["MODES", "ORDERINGS", "LossOfControl", "Outcome", "RunResult", "Stop", "run"]


@dataclass(frozen=True)
class RunResult(Outcome):
    """A co-simulation run: how it ended (the :class:`~cosim.graph.Outcome`), what it wrote and how long
    it took (``wall_time`` includes loading the nodes, ``loop_time`` is the tick loop, ``loop_cpu`` the tick
    loop's CPU time summed over the process's threads: a figure the load of other jobs barely changes)."""

    rows: int
    csv_path: Path
    png_path: Path | None
    wall_time: float
    mode: str
    loop_time: float = 0.0
    loop_cpu: float = 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated time divided by wall time."""
        return self.ticks * BASE_STEP / self.wall_time if self.wall_time > 0 else math.inf


def run(
    scenario: Scenario,
    mode: str = "fmu",
    out_dir: Path | str = "results",
    fmu_dir: Path | str = "fmus",
    plot: bool = True,
    progress: bool = True,
    ordering: str = "gauss-seidel",
) -> RunResult:
    """Co-simulate a scenario and write ``<out_dir>/<name>.csv`` (and ``.png``).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`cosim.scenario.load_scenario`).
    mode : {"fmu", "inprocess"}
        Step the FMUs through fmpy, or the plain blocks in this process.
    out_dir : path
        Folder of the result files.
    fmu_dir : path
        Folder of the built FMUs (``fmu`` mode).
    plot : bool
        Write the PNG plot.
    progress : bool
        Show a progress bar on runs longer than two seconds (only when stderr is a terminal).
    ordering : {"gauss-seidel", "jacobi"}
        ``gauss-seidel``: sample, compute, actuate in one tick (the default, see above).
        ``jacobi``: libcosim's fixed-step algorithm: every due node steps on the inputs of
        the last exchange, then outputs are exchanged (a connection between nodes of
        periods ``n`` and ``m`` ticks at every ``lcm(n, m)`` ticks); row ``k`` holds the
        outputs after ``k`` base steps, a node's step result from the end of its step on.
        A node's ``delay = 1`` is what this ordering does anyway (an activation's result is
        published one period later), so it changes nothing here (blocks that declare a
        ``delay`` parameter still receive it).

    Returns
    -------
    RunResult
        ``ok`` is False when the run stopped early (loss of control, NaN,
        a node error); the CSV then holds every row completed before the stop.

    Raises
    ------
    Exception
        An error that is not a node's (writing the CSV, for instance) propagates.
    """
    check_run_options(scenario, mode, ordering)
    out_dir = Path(out_dir)
    csv_path = result_path(out_dir, scenario, ".csv")
    png_path = result_path(out_dir, scenario, ".png")
    nodes: dict[str, Node] = {}
    needed: dict[str, set[str]] = {name: set() for name in scenario.nodes}
    for port in [src for src, _ in scenario.connections] + scenario.record + list(scenario.limits):
        needed[port.node].add(port.variable)
    start = time.perf_counter()
    try:
        for name in execution_order(scenario.nodes, scenario.connections):
            spec = scenario.nodes[name]
            nodes[name] = Node(name, open_runtime(spec, mode, fmu_dir, scenario.duration, needed[name]), spec)
        out_dir.mkdir(parents=True, exist_ok=True)
        png_path.unlink(missing_ok=True)  # never leave the plot of an earlier run beside new results
        with CsvRecorder(csv_path, [str(p) for p in scenario.record]) as sink:
            wiring = wire(scenario, nodes)
            recorder = Recorder(sink, wiring.record)
            observers: list[Observer] = [recorder, LimitCheck(wiring.limits, recorder)]
            bar = _progress_bar(scenario.n_ticks, progress, scenario.name)
            loop_start, loop_cpu_start = time.perf_counter(), time.process_time()
            try:
                outcome = execute(
                    list(nodes.values()), ALGORITHMS[ordering](), observers, scenario.n_ticks, bar.update if bar is not None else None
                )
            finally:
                if bar is not None:
                    bar.close()
            loop_time, loop_cpu = time.perf_counter() - loop_start, time.process_time() - loop_cpu_start
            rows = sink.rows
    finally:
        for node in nodes.values():
            node.runtime.close()
    wall = time.perf_counter() - start
    if not outcome.ok:
        log.info("%s: %s", scenario.name, outcome.message)  # the result carries it; the caller reports it
    plotted = bool(plot and rows)
    if plotted:
        _plot(scenario, csv_path, png_path, outcome.ok, outcome.message)
    return RunResult(
        outcome.ticks, outcome.reason, outcome.message, rows, csv_path, png_path if plotted else None, wall, mode, loop_time, loop_cpu
    )


def check_run_options(scenario: Scenario, mode: str, ordering: str) -> None:
    """Refuse a mode or ordering :func:`run` cannot honour for ``scenario``, before anything runs.

    Raises
    ------
    ScenarioError
        One line naming the option (``--mode: ...``, ``--ordering: ...``).
    """
    if mode not in MODES:
        raise ScenarioError(f"--mode: must be one of {', '.join(MODES)}, got {mode!r}")
    if ordering not in ORDERINGS:
        raise ScenarioError(f"--ordering: must be one of {', '.join(ORDERINGS)}, got {ordering!r}")


def result_path(out_dir: Path | str, scenario: Scenario, suffix: str) -> Path:
    """``<out_dir>/<scenario name><suffix>``; refuses a name that would leave ``out_dir``.

    :func:`~cosim.scenario.load_scenario` admits only plain file names; this guards scenarios
    built in code.
    """
    out_dir = Path(out_dir)
    path = out_dir / f"{scenario.name}{suffix}"
    if not NAME_PATTERN.fullmatch(scenario.name) or not scenario.name.strip(".") or path.parent != out_dir:
        raise ScenarioError(f"{scenario.path}: name: must be a plain file name, got {scenario.name!r}")
    return path


def _progress_bar(n_total: int, enabled: bool, name: str):
    if not enabled or not sys.stderr.isatty():  # no bar in logs and pipes
        return None
    from tqdm import tqdm

    return tqdm(total=n_total, delay=2.0, unit="tick", desc=name, mininterval=0.5, leave=False)


def _plot(scenario: Scenario, csv_path: Path, png_path: Path, ok: bool, message: str) -> None:
    columns = [str(p) for p in scenario.record]

    def first(fmu_types, variable):
        for name, node in scenario.nodes.items():
            if node.fmu in fmu_types and f"{name}.{variable}" in columns:
                return f"{name}.{variable}"
        return None

    yref = next((c for c in columns if c.endswith(".yref")), None)
    motor = [str(src) for src, dst in scenario.connections if dst.node == scenario.plant and dst.variable == "u" and str(src) in columns]
    title = f"{scenario.name}" + ("" if ok else f" - FAILED: {message}")
    plot_run(
        csv_path, png_path, first(("plant",), "phi"), first(("plant",), "psi"), yref, motor[0] if motor else first(("inner",), "u"), title
    )
