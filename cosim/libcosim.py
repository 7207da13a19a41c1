"""Running a scenario in libcosim (libcosimpy), a second master, on its exported SSP.

libcosim's fixed-step algorithm steps every component on the values of the previous
exchange: the fmpy master's ``ordering = "jacobi"`` (:class:`cosim.graph.Jacobi`) does
the same, and the two give the same CSV. The loss-of-control limits are checked on every
row: a block of rows at once (every value finite, the watched ones within their bounds), and
a block that fails row by row by the kernel's :class:`cosim.graph.LimitCheck`, which names the
row and the value at fault.
"""

from __future__ import annotations

import re
import tempfile
import time
from pathlib import Path

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND, tick_time

from .external import fmu_info
from .graph import LimitCheck, LossOfControl, Outcome, Stop
from .master import RunResult
from .results import CsvRecorder, plot_run
from .scenario import Scenario
from .ssp import SspError, check_ssp, export_ssp


class _Row:
    """The current row, as the values (``pub``) a :class:`~cosim.graph.LimitCheck` reads and checks."""

    __slots__ = ("pub", "row")

    def __init__(self) -> None:
        self.pub: tuple = ()
        self.row: tuple = ()


class _Series:
    """One observed variable of a component stepping every ``n`` base steps, read chunk by chunk.

    ``values[i]`` is the sample of step ``first + i * n``: the samples a row still needs (the last
    one at or before the next row, and every later one read).
    """

    __slots__ = ("fetch", "slave", "ref", "n", "first", "values")

    def __init__(self, fetch, slave: int, ref: int, n: int) -> None:
        self.fetch = fetch
        self.slave = slave
        self.ref = ref
        self.n = n
        self.first = 0
        self.values: list = []

    def read(self, stepped: int) -> None:
        """Append the samples recorded up to step ``stepped`` (libcosim's observer must still hold all of them)."""
        start = self.first + len(self.values) * self.n
        if start > stepped:
            return
        _, steps, values = self.fetch(slave_index=self.slave, value_reference=self.ref, from_step=start, sample_count=stepped - start + 1)
        if steps and steps != list(range(start, start + len(steps) * self.n, self.n)):
            raise RuntimeError(
                f"libcosim's samples of component {self.slave} are steps {steps[0]}..{steps[-1]}, expected {start}, every {self.n}"
            )
        self.values.extend(values)

    def column(self, begin: int, end: int) -> list:
        """The variable's value in rows ``begin`` to ``end - 1``."""
        n, values, offset = self.n, self.values, self.first // self.n
        if n == 1:
            return values[begin - self.first : end - self.first]
        return [values[k // n - offset] for k in range(begin, end)]

    def drop(self, row: int) -> None:
        """Forget the samples no row from ``row`` on needs."""
        keep = row // self.n - self.first // self.n
        if keep > 0:
            del self.values[:keep]
            self.first += keep * self.n


def run_libcosim(
    scenario: Scenario,
    out_dir: Path | str = "results",
    fmu_dir: Path | str = "fmus",
    plot: bool = True,
    chunk: int = 200,
    fmu_kind: str = "python",
) -> RunResult:
    """Run ``scenario`` in libcosim (exported as an SSP) and write the same result files as the fmpy master.

    libcosim's fixed-step algorithm steps every component on the values of the previous
    exchange (the fmpy master's ``ordering = "jacobi"``). A time-series observer records
    the variables; row ``k`` holds the values after ``k`` base steps (a component stepping
    every ``n`` base steps shows each step's result from its end on). The simulation advances
    ``chunk`` steps at a time; after each chunk the observer's new samples are read once and
    the limits are checked on every row they complete: a violation ends the run there (the
    CSV stops at the violating row). ``loop_cpu`` of the result includes libcosim's worker
    thread.

    Raises
    ------
    SspError
        When the scenario cannot be exported, or has an external FMI 3.0 node (libcosim runs
        FMI 2.0 FMUs only).
    """
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    for node in scenario.nodes.values():
        if node.source is not None and fmu_info(node.block_class).fmi_version != "2.0":
            raise SspError(
                f"{scenario.path}: nodes.{node.name}.fmu: {node.source.name} is FMI "
                f"{fmu_info(node.block_class).fmi_version}; libcosim runs FMI 2.0 FMUs only (export-ssp carries it)"
            )
    log_output_level(CosimLogLevel.ERROR)
    out_dir = Path(out_dir)
    n_total = scenario.n_ticks
    with tempfile.TemporaryDirectory(prefix="pendubot_ssp_") as tmp:
        archive = export_ssp(scenario, Path(tmp) / f"{scenario.name}.ssp", fmu_dir, fmu_kind)
        check_ssp(archive)
        start = time.perf_counter()
        execution = CosimExecution.from_ssp_file(str(archive), step_size=round(BASE_STEP * 1e9))
        # the observer keeps the last ``chunk + 2`` samples of each variable: every one read is read once,
        # right after the chunk that made it (libcosim copies a component's whole buffer of sample times on
        # every read, so a buffer of the whole run makes the reads quadratic in its length)
        observer = CosimObserver.create_time_series(buffer_size=chunk + 2)
        execution.add_observer(observer=observer)
        index = {info.name.decode(): info.index for info in execution.slave_infos()}
        refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(slave_index=i)} for name, i in index.items()}
        columns = [str(p) for p in scenario.record]
        ports = list(scenario.record) + [p for p in scenario.limits if p not in scenario.record]
        series = []
        for port in ports:
            var = next(v for v in scenario.nodes[port.node].block_class.outputs if v.name == port.variable)
            kind = CosimVariableType.REAL if var.type is float else CosimVariableType.INTEGER
            slave, ref = index[port.node], refs[port.node][port.variable]
            observer.start_time_series(slave_index=slave, value_reference=ref, variable_type=kind)
            fetch = observer.time_series_real_samples if var.type is float else observer.time_series_integer_samples
            series.append(_Series(fetch, slave, ref, scenario.nodes[port.node].n_ticks))
        current = _Row()
        check = LimitCheck([(current, 1 + ports.index(p), bound, str(p)) for p, bound in scenario.limits.items()], current)
        limits = [(ports.index(p), bound) for p, bound in scenario.limits.items()]
        out_dir.mkdir(parents=True, exist_ok=True)
        csv_path = out_dir / f"{scenario.name}.csv"
        png_path = out_dir / f"{scenario.name}.png"
        png_path.unlink(missing_ok=True)
        outcome = Outcome(n_total, Stop.COMPLETED, "completed")
        recorded = len(columns) + 1  # time and the recorded columns; the limit-only values follow
        with CsvRecorder(csv_path, columns) as recorder:
            loop_start, loop_cpu_start = time.perf_counter(), time.process_time()
            cursor = 0  # next row to write
            stepped = 0  # steps taken
            ended = None  # (reason, message) when a component ended the run
            while cursor <= n_total and outcome.ok and ended is None:
                # the observer delivers a call's last step with the next call: allow one step past the end
                target = min(stepped + chunk, n_total + 1)
                if target == stepped:
                    raise RuntimeError(f"libcosim recorded no sample for step {cursor}")
                if execution.step(step_count=target - stepped):
                    stepped = target
                else:
                    stepped = execution.status().current_time // round(BASE_STEP * 1e9)
                    ended = _ended(get_last_error_message(), stepped)
                for s in series:
                    s.read(stepped)
                # a row needs every variable's sample at or before it: a component sub-sampled by n holds
                # its value between its samples at multiples of n
                end = min(n_total + 1, min(s.first + len(s.values) * s.n for s in series))
                if end <= cursor:
                    continue
                times = [k / TICKS_PER_SECOND for k in range(cursor, end)]
                values = [s.column(cursor, end) for s in series]
                if _within(values, limits):
                    recorder.write_rows(zip(times, *values[: len(columns)]))
                    cursor = end
                else:  # the rows one by one, as the fmpy master checks them, up to the one at fault
                    for row in zip(times, *values):
                        recorder.write(row[:recorded])
                        current.pub = current.row = row
                        try:
                            check.observe(cursor)
                        except LossOfControl as exc:
                            outcome = Outcome(cursor, Stop.LOSS_OF_CONTROL, str(exc))
                            break
                        cursor += 1
                if outcome.ok:
                    for s in series:
                        s.drop(cursor)
            if ended is not None and outcome.ok:
                outcome = Outcome(stepped, *ended)
            loop_time, loop_cpu = time.perf_counter() - loop_start, time.process_time() - loop_cpu_start
            written = recorder.rows
        wall = time.perf_counter() - start
    plotted = bool(plot and written)
    if plotted:
        plot_run(
            csv_path,
            png_path,
            _first(columns, ".phi"),
            _first(columns, ".psi"),
            _first(columns, ".yref"),
            _first(columns, "inner.u") or _first(columns, ".u"),
            f"{scenario.name} (libcosim)",
        )
    return RunResult(
        outcome.ticks,
        outcome.reason,
        outcome.message,
        written,
        csv_path,
        png_path if plotted else None,
        wall,
        "libcosim",
        loop_time,
        loop_cpu,
    )


#: libcosim's error when a component's fmi2DoStep returned fmi2Discard (it does not ask fmi2Terminated).
_DISCARD = re.compile(r"Simulation error: (.+): Step not complete")


def _within(values: list[list], limits: list[tuple[int, float]]) -> bool:
    """True when every value of ``values`` (one list per variable) is finite and every watched one within its bound.

    The test of a whole block of rows at once, in C loops (``sum``, ``min``, ``max``); when it fails the
    rows are checked one by one by :class:`~cosim.graph.LimitCheck`, which finds the row and the message.
    """
    total = sum(map(sum, values))
    if total - total != 0.0:  # NaN or +-inf somewhere (or an overflow of the sum)
        return False
    return all(-bound <= min(values[i]) and max(values[i]) <= bound for i, bound in limits if values[i])


def _ended(error: str, stepped: int) -> tuple[Stop, str]:
    """The outcome of a run libcosim stopped after ``stepped`` steps with ``error``.

    A component whose step returned ``fmi2Discard`` (libcosim: "Step not complete") ended the run:
    libcosim cannot ask it whether it wants to terminate (``fmi2Terminated``), and it retries no step,
    so the run ends there in order, as a termination. Any other error is a failure.
    """
    found = _DISCARD.search(error)
    if found:
        return Stop.TERMINATED, f"terminated by node '{found.group(1)}' at t = {tick_time(stepped):.3f} s"
    first_line = error.strip().splitlines()[0] if error.strip() else "?"
    return Stop.NODE_FAILED, f"libcosim stopped at t = {tick_time(stepped):.3f} s: {first_line}"


def _first(columns, suffix):
    return next((c for c in columns if c.endswith(suffix)), None)
