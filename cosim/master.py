"""The co-simulation master: steps a scenario graph on integer ticks of 5 ms.

Tick ``k`` (``t = k * 5 ms``), default ordering *sample, compute, actuate*:

1. every feedthrough node that is due (``k % n == 0`` for a node of period
   ``n`` ticks) reads the latest published outputs of its sources and steps
   with ``doStep(t, n * 5 ms)``, in topological order (filter, outer loop,
   inner loop); a node that is not due holds its outputs (zero-order hold);
   a node with ``delay = 1`` publishes an activation's result only at its
   next activation (computation during one sub-sampling period, NOTES.md 12);
2. the row of tick ``k`` is recorded (plant state at ``t``, the controller
   outputs applied over ``[t, t + 5 ms)``) and the limits are checked;
3. the nodes without feedthrough (the plant) step from ``t`` to ``t + 5 ms``.

After the last tick, step 1 and 2 run once more so the result ends at the
scenario's duration. The same loop drives in-process blocks and FMUs.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND, tick_time

from .results import CsvRecorder, plot_run
from .runtime import open_runtime
from .scenario import ORDERINGS, Scenario, execution_order

log = logging.getLogger(__name__)

MODES = ("fmu", "inprocess")


@dataclass
class RunResult:
    """Outcome of a co-simulation run (``wall_time`` includes loading the nodes, ``loop_time`` is the tick loop)."""

    ok: bool
    message: str
    ticks: int
    rows: int
    csv_path: Path
    png_path: Path | None
    wall_time: float
    mode: str
    loop_time: float = 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated time divided by wall time."""
        return self.ticks * BASE_STEP / self.wall_time if self.wall_time > 0 else math.inf


class _Slot:
    """Per-node state of the tick loop."""

    __slots__ = ("name", "runtime", "n", "delay", "u", "links", "signals", "pub", "pending", "feedthrough")

    def __init__(self, name, runtime, node):
        self.name = name
        self.runtime = runtime
        self.n = node.n_ticks
        self.delay = node.delay
        self.u = [v.default for v in node.block_class.inputs]
        self.links = []
        self.signals = []
        self.pub = runtime.pub
        self.pending = runtime.pub
        self.feedthrough = node.block_class.feedthrough


class LossOfControl(RuntimeError):
    """A recorded variable left its limit or became NaN."""


def run(scenario: Scenario, mode: str = "fmu", out_dir: Path | str = "results", fmu_dir: Path | str = "fmus",
        plot: bool = True, progress: bool = True, ordering: str = "gauss-seidel") -> RunResult:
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
        Show a progress bar on runs longer than two seconds.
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
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
    out_dir = Path(out_dir)
    csv_path = out_dir / f"{scenario.name}.csv"
    png_path = out_dir / f"{scenario.name}.png"
    slots: dict[str, _Slot] = {}
    needed = {name: set() for name in scenario.nodes}
    for port in [src for src, _ in scenario.connections] + scenario.record + list(scenario.limits):
        needed[port.node].add(port.variable)
    start = time.perf_counter()
    try:
        for name in execution_order(scenario.nodes, scenario.connections):
            node = scenario.nodes[name]
            slots[name] = _Slot(name, open_runtime(node, mode, fmu_dir, scenario.duration, needed[name]), node)
        out_dir.mkdir(parents=True, exist_ok=True)
        png_path.unlink(missing_ok=True)      # never leave the plot of an earlier run beside new results
        with CsvRecorder(csv_path, [str(p) for p in scenario.record]) as recorder:
            loop_start = time.perf_counter()
            loop = _loop if ordering == "gauss-seidel" else _loop_jacobi
            ticks, message, ok = loop(scenario, slots, recorder, progress)
            loop_time = time.perf_counter() - loop_start
            rows = recorder.rows
    finally:
        for slot in slots.values():
            slot.runtime.close()
    wall = time.perf_counter() - start
    if plot and rows:
        _plot(scenario, csv_path, png_path, ok, message)
    else:
        png_path = None
    return RunResult(ok, message, ticks, rows, csv_path, png_path, wall, mode, loop_time)


def _wire(scenario: Scenario, slots: dict[str, _Slot]):
    positions = {name: {o: i for i, o in enumerate(s.runtime.outputs)} for name, s in slots.items()}
    for src, dst in scenario.connections:
        slot = slots[dst.node]
        j = [v.name for v in scenario.nodes[dst.node].block_class.inputs].index(dst.variable)
        slot.links.append((j, slots[src.node], positions[src.node][src.variable]))
    for dist in scenario.disturbances:
        slot = slots[dist.to.node]
        j = [v.name for v in scenario.nodes[dist.to.node].block_class.inputs].index(dist.to.variable)
        slot.signals.append((j, dist))
    record = [(slots[p.node], positions[p.node][p.variable]) for p in scenario.record]
    limits = [(None, slots[p.node], positions[p.node][p.variable], bound, str(p)) for p, bound in scenario.limits.items()]
    return record, limits


def _activate(slot: _Slot, tick: int) -> None:
    u = slot.u
    for j, src, pos in slot.links:
        u[j] = src.pub[pos]
    for j, dist in slot.signals:
        u[j] = dist.value_at(tick)
    y = slot.runtime.step(tick, slot.n, u)
    if slot.delay:
        slot.pub, slot.pending = slot.pending, y
    else:
        slot.pub = y


def _loop(scenario: Scenario, slots: dict[str, _Slot], recorder: CsvRecorder, progress: bool):
    """Sample, compute, actuate: feedthrough nodes in order, record, then the plant."""
    record, limits = _wire(scenario, slots)
    feed = [s for s in slots.values() if s.feedthrough]
    lagged = [s for s in slots.values() if not s.feedthrough]
    n_total = scenario.n_ticks

    def one_tick(tick: int, ctx) -> None:
        for slot in feed:
            ctx.current = slot
            if tick % slot.n == 0:
                _activate(slot, tick)
        ctx.current = None
        _record(recorder, record, limits, tick)
        if tick < n_total:
            for slot in lagged:
                ctx.current = slot
                if tick % slot.n == 0:
                    _activate(slot, tick)
            ctx.current = None

    return _drive(scenario, progress, one_tick)


def _loop_jacobi(scenario: Scenario, slots: dict[str, _Slot], recorder: CsvRecorder, progress: bool):
    """libcosim's fixed-step ordering: record, every due node steps, then exchange."""
    record, limits = _wire(scenario, slots)
    order = list(slots.values())
    n_total = scenario.n_ticks

    def exchange(counter: int) -> None:
        for slot in order:
            for j, src, pos in slot.links:
                if counter % math.lcm(src.n, slot.n) == 0:
                    slot.u[j] = src.pub[pos]

    def one_tick(tick: int, ctx) -> None:
        _record(recorder, record, limits, tick)
        if tick == n_total:
            return
        for slot in order:
            ctx.current = slot
            if tick % slot.n == 0:
                for j, dist in slot.signals:
                    slot.u[j] = dist.value_at(tick)
                slot.pending = slot.runtime.step(tick, slot.n, slot.u)
        ctx.current = None
        for slot in order:                   # a step's outputs belong to its end
            if (tick + 1) % slot.n == 0:
                slot.pub = slot.pending
        exchange(tick + 1)

    exchange(0)
    return _drive(scenario, progress, one_tick)


class _Context:
    __slots__ = ("current",)

    def __init__(self):
        self.current = None


def _drive(scenario: Scenario, progress: bool, one_tick):
    """Run ``one_tick`` for ticks 0 .. n; turn a stop into ``(ticks, message, ok)``."""
    n_total = scenario.n_ticks
    bar = _progress_bar(n_total, progress, scenario.name)
    ctx = _Context()
    tick = 0
    try:
        for tick in range(n_total + 1):
            one_tick(tick, ctx)
            if bar is not None and tick % 200 == 199:
                bar.update(200)
        return n_total, "completed", True
    except LossOfControl as exc:
        log.error("%s: %s", scenario.name, exc)
        return tick, str(exc), False
    except Exception as exc:
        where = f"node '{ctx.current.name}'" if ctx.current is not None else "master"
        message = f"{where} failed at t = {tick_time(tick):.3f} s: {exc}"
        log.error("%s: %s", scenario.name, message)
        return tick, message, False
    finally:
        if bar is not None:
            bar.close()


def _record(recorder: CsvRecorder, record, limits, tick: int) -> None:
    row = [tick / TICKS_PER_SECOND]
    row.extend([slot.pub[pos] for slot, pos in record])
    recorder.write(row)
    problem = _check_limits_row(row, limits, tick)
    if problem:
        raise LossOfControl(problem)


def _check_limits_row(row, limits, tick: int):
    """The loss-of-control message for a result row, or None.

    ``limits`` holds ``(column, slot, pos, bound, name)``: the value is ``row[column]`` when
    ``column`` is given, else ``slot.pub[pos]``.
    """
    for column, slot, pos, bound, name in limits:
        value = row[column] if column is not None else slot.pub[pos]
        if not abs(value) <= bound:
            return f"loss of control at t = {tick_time(tick):.3f} s: |{name}| = {abs(value):.4g} > {bound:.4g}"
    total = sum(row)
    if total != total:
        return f"loss of control at t = {tick_time(tick):.3f} s: a recorded value is NaN or infinite"
    return None


def _progress_bar(n_total: int, enabled: bool, name: str):
    if not enabled:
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
    motor = [str(src) for src, dst in scenario.connections
             if scenario.nodes[dst.node].fmu == "plant" and dst.variable == "u" and str(src) in columns]
    title = f"{scenario.name}" + ("" if ok else f" - FAILED: {message}")
    plot_run(csv_path, png_path, first(("plant",), "phi"), first(("plant",), "psi"), yref,
             motor[0] if motor else first(("inner",), "u"), title)
