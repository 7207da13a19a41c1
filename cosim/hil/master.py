"""The hardware-in-the-loop master: a scenario's controller FMUs against the rig, every 5 ms.

The scenario's plant node is replaced by the rig; every other node (filter, outer loop,
inner loop, supervisor) runs as the same FMU as in simulation, sub-sampled as in
simulation, on the simulation master's kernel (:mod:`cosim.graph`): the nodes are kernel
``Node`` s wired by ``wire``, the rig is the plant node's runtime (:class:`RigRuntime`, a
``Sampler``), and the ticks run in the kernel's algorithms: :class:`HilTicks`, the
kernel's ``RealTime`` pacing (absolute monotonic deadlines) around its ``GaussSeidel``
tick. :class:`HilLoop` opens the nodes, opens the rig's session (rig protocol v2,
``docs/rig_protocol.md``: handshake, latches from an earlier session, the timing relations
of section 9), enables the motor and runs one tick per 5 ms, each in four named steps:

1. the rig node's sample, :meth:`HilLoop.read_and_check`: SAMPLE the rig and check the
   TELEMETRY (status bits, ENABLED, DAC echo, the rig's clock, encoder range, glitch,
   frozen sensor, loss of control); a tick with damaged frames only is *blind*;
2. the due controller nodes step (``GaussSeidel``), then the observer :class:`Plausibility`
   checks the filtered velocities against the scenario's maximum speeds, the limits and
   the supervisor's safe stop;
3. the rig node's step, :meth:`HilLoop.command`: send the voltage as a DAC code;
4. :meth:`HilLoop.log_row` (after the overrun check of :class:`HilTicks`): exactly one row
   per tick in ``<name>.hil.csv`` (flushed at once): the simulation's columns plus
   :data:`HIL_COLUMNS`.

Any fault, an exception in a node, too many consecutive overruns, SIGINT or SIGTERM makes
the master command 0 V without ENABLE in the same tick, CLOSE the session and write that
tick's row with ``hil.command_v = 0``; :meth:`HilLoop.run` does so on every exit path
once the motor may be enabled. In the log the rig node's ``phi``/``psi`` columns hold the
decoded encoder angles and ``phid``/``psid`` their backward differences.
"""

from __future__ import annotations

import gc
import logging
import math
import os
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND
from pendubot_fmu.controllers.swingup import SupervisorState
from pendubot_fmu.model import wrap
from pendubot_fmu.plant import Plant
from pendubot_fmu.plant.encoder import counts_to_angles, dac_code, dac_volts

from ..graph import GaussSeidel, Node, Outcome, RealTime, Stop, wire
from ..results import CsvRecorder
from ..runtime import open_runtime
from ..scenario import HIL_KEYS, Scenario, execution_order
from . import protocol
from .checks import TelemetryChecks, glitch_limits
from .rig import Reading, Rig, RigError, RigSetupError
from .telemetry import TelemetrySender

log = logging.getLogger(__name__)

PERIOD_NS = round(BASE_STEP * 1e9)
HIL_COLUMNS = [
    "hil.read_us",
    "hil.response_us",
    "hil.compute_us",
    "hil.write_us",
    "hil.jitter_us",
    "hil.overruns",
    "hil.status",
    "hil.command_v",
    "hil.blind",
    "hil.foreign",
    "hil.rejected",
]
#: How a stop of a controller node (:attr:`Stop.NODE_FAILED`) is said in the HIL master's messages.
FMU_ERROR = "FMU error"
#: Sensor timeout range accepted by the master (ms): at least the rig's 1 ms deadline, at most half a second.
TIMEOUT_RANGE_MS = (1.0, 500.0)
#: The stops a slow link causes: their messages name the USB-serial adapter's latency timer when it is the cause.
LATENCY_STOPS = (Stop.SENSOR_TIMEOUT, Stop.OVERRUNS)


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived."""


@dataclass
class HilLimits:
    """Safety limits of the HIL loop (the speeds and the loss-of-control limits come from the scenario)."""

    max_overruns: int = 5  # consecutive ticks that end after the next deadline
    max_blind: int = 3  # consecutive ticks without a valid TELEMETRY (damaged frames only)
    freeze_ticks: int = 100  # counts unchanged this long under |u| >= freeze_volts: frozen sensor
    freeze_volts: float = 0.1


@dataclass(frozen=True)
class HilOptions:
    """How a HIL run is set up (everything but the scenario and the rig).

    Attributes
    ----------
    out_dir, fmu_dir : path
        Log folder (``<name>.hil.csv``) and FMU folder.
    mode : {"fmu", "inprocess"}
        Controllers as FMUs (as on the rig) or as plain blocks.
    limits : HilLimits
        Safety limits of the loop.
    realtime : bool
        Ask for real-time scheduling and CPU affinity.
    clear_faults : bool
        Clear RIG_FAULT / ENCODER_FAULT latched in an earlier session (the operator checked the rig).
    telemetry : TelemetrySender, optional
        Where each logged row also goes as a live-view datagram (:mod:`cosim.hil.telemetry`; never blocks).
    """

    out_dir: Path | str = "results"
    fmu_dir: Path | str = "fmus"
    mode: str = "fmu"
    limits: HilLimits = field(default_factory=HilLimits)
    realtime: bool = True
    clear_faults: bool = False
    telemetry: TelemetrySender | None = None


@dataclass(frozen=True)
class LoopOutcome(Outcome):
    """How the tick loop ended (the kernel's :class:`~cosim.graph.Outcome`) and how long it ran (s)."""

    loop_time: float


@dataclass(frozen=True)
class HilResult(LoopOutcome):
    """Outcome of a HIL run: the kernel's :class:`~cosim.graph.Outcome` (``ticks``, the typed ``reason``,
    its ``message``; ``ok`` when it completed) and the run's counters (each tick's jitter and rig
    response time are the log's ``hil.jitter_us`` and ``hil.response_us`` columns)."""

    rows: int
    csv_path: Path
    overruns: int
    blind_ticks: int
    late_responses: int
    foreign: int
    rejected: int
    realtime: str
    warnings: list[str] = field(default_factory=list)


def setup_realtime(enabled: bool = True, cpu: int | None = None, priority: int = 50) -> str:
    """Ask for SCHED_FIFO at ``priority`` and pin the process to ``cpu`` (default: the last one).

    Returns
    -------
    str
        What was granted, e.g. ``"SCHED_FIFO 50, CPU 1"`` or ``"default scheduler, CPU 1"``
        (what was refused is logged at INFO level: the caller reports the string).
    """
    if not enabled:
        return "disabled (--no-rt)"
    granted = []
    try:
        cpus = sorted(os.sched_getaffinity(0))
        chosen = cpus[-1] if cpu is None else cpus[cpu % len(cpus)]
        os.sched_setaffinity(0, {chosen})
        granted.append(f"CPU {chosen}")
    except (AttributeError, OSError) as exc:
        log.info("CPU affinity not set (%s): expect more jitter", exc)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        granted.insert(0, f"SCHED_FIFO {priority}")
    except (AttributeError, OSError) as exc:
        log.info("real-time scheduling not granted (%s): default scheduler, expect more jitter", exc)
        granted.insert(0, "default scheduler")
    return ", ".join(granted)


class RigRuntime:
    """The rig as the plant node's runtime (a :class:`cosim.graph.Sampler`): the plant's outputs, measured.

    :meth:`sample` (at the start of each tick, before the controllers) reads and checks the
    rig through its loop and publishes the TELEMETRY; :meth:`step` (the plant's place in the
    tick: after the controllers and the observers) sends the tick's COMMAND.
    """

    def __init__(self, loop: HilLoop):
        self.loop = loop
        self.outputs = [v.name for v in Plant.outputs]
        self.bits, self.dac_bits, self.u_max = loop.bits, loop.dac_bits, loop.u_max
        self.pub: Sequence[Any] = [0.0] * 7 + [0, 0]
        self._last: tuple[float, float] | None = None

    def update(self, tel: protocol.Frame, ticks_since: int) -> None:
        """Publish a TELEMETRY; velocities are backward differences over ``ticks_since`` ticks."""
        phi, psi = counts_to_angles(tel.count_a, tel.count_b, self.bits)
        if self._last is None:
            phid = psid = 0.0
        else:
            dt = ticks_since * BASE_STEP
            phid = wrap(phi - self._last[0]) / dt
            psid = wrap(psi - self._last[1]) / dt
        self._last = (phi, psi)
        self.pub = [phi, phid, psi, psid, phi, psi, dac_volts(tel.dac, self.dac_bits, self.u_max), tel.count_a, tel.count_b]

    def sample(self, tick: int) -> Sequence[Any]:
        """Step 1 of the tick (:meth:`HilLoop.read_and_check`); the held measurement on a blind tick."""
        self.loop.read_and_check(tick)
        return self.pub

    def step(self, tick: int, n_ticks: int, u: list) -> Sequence[Any]:
        """Step 3 of the tick (:meth:`HilLoop.command`) with the voltage ``u[0]`` the graph computed."""
        self.loop.command(u[0])
        return self.pub

    def close(self) -> None:
        """Nothing to release (the loop closes the rig)."""


class SpeedLimit(NamedTuple):
    """A filter node's velocity output and the scenario's maximum speed for it."""

    node: Node
    position: int  # in the node's published outputs
    bound: float  # rad/s
    name: str  # "node.output"
    source: str  # the scenario key of the bound, e.g. "hil.max_phid"


class LiveView(NamedTuple):
    """What the live view shows: the rig node's ``phi`` and ``psi`` positions, and the ``yref`` output
    (node and position) when a node has one."""

    phi: int
    psi: int
    yref: tuple[Node, int] | None


class Plausibility:
    """Observer (:class:`cosim.graph.Observer`) at the tick's sample point, after the controllers stepped:
    the filtered velocities against the scenario's maximum speeds, the scenario's limits on the
    controllers' outputs (the kernel's ``(node, position, bound, name)``), the supervisors' state
    ``(node, position)``: their safe stop; raises :class:`RigError`."""

    def __init__(self, velocities: list[SpeedLimit], limits: list[tuple[Node, int, float, str]], supervisors: list[tuple[Node, int]]):
        self.velocities, self.limits, self.supervisors = velocities, limits, supervisors

    def observe(self, tick: int) -> None:
        for v in self.velocities:
            value = v.node.pub[v.position]
            if not abs(value) <= v.bound:
                raise RigError(
                    Stop.IMPLAUSIBLE_VELOCITY, f"{v.name} = {value:.4g} rad/s beyond the {v.bound:g} rad/s the links can move ({v.source})"
                )
        for node, pos, bound, name in self.limits:
            if not abs(node.pub[pos]) <= bound:
                raise RigError(Stop.LOSS_OF_CONTROL, f"|{name}| = {abs(node.pub[pos]):.4g} > {bound:.4g}")
        for node, pos in self.supervisors:
            if node.pub[pos] == SupervisorState.STOPPED:
                raise RigError(Stop.SAFE_STOP, f"node '{node.name}' lost the pendulum (event 7)")


@dataclass
class TickState:
    """What the current tick and the run so far have measured (the log's HIL columns)."""

    start_ns: int | None = None  # the tick's start (after its deadline); None before it started
    read_ns: int = 0
    computed_ns: int = 0
    written_ns: int = 0
    jitter_us: float = 0.0
    response_ns: int = 0
    status: int = 0
    foreign: int = 0
    rejected: int = 0
    code: int = 0  # the DAC code this tick sent
    blind_streak: int = 0
    blind_ticks: int = 0
    overruns: int = 0
    consecutive_overruns: int = 0
    logged: int = -1  # the last tick with a row


class HilTicks(RealTime):
    """The HIL master's algorithm: the kernel's :class:`~cosim.graph.RealTime` pacing (absolute deadlines,
    no history kept) around :class:`~cosim.graph.GaussSeidel` (the rig sampled, the controllers, the
    observers, the rig actuated), then the tick's overrun check and its one row."""

    __slots__ = ("loop",)

    def __init__(self, loop: HilLoop):
        super().__init__(GaussSeidel(), PERIOD_NS, keep=False)
        self.loop = loop

    def tick(self, tick: int, final: bool) -> None:
        loop, state = self.loop, self.loop.state
        state.start_ns, state.jitter_us = None, 0.0  # a stop before the tick started logs no jitter
        state.start_ns = self.wait(tick)
        state.jitter_us = self.lateness[-1] / 1000
        try:
            self.inner.tick(tick, False)  # every tick commands, the last one too
        finally:
            self.current = self.inner.current
        if self.overran(tick):
            state.overruns += 1
            state.consecutive_overruns += 1
            if state.consecutive_overruns > loop.limits.max_overruns:
                raise RigError(Stop.OVERRUNS, f"{state.consecutive_overruns} consecutive ticks past their deadline")
        else:
            state.consecutive_overruns = 0
        loop.log_row(tick)


class HilLoop:
    """One HIL run of ``scenario`` against ``rig`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        The graph; its one ``plant`` node is replaced by the rig. Its ``[hil]`` table must
        give ``max_phid`` and ``max_psid`` (rad/s).
    rig : Rig
        An open transport (:func:`cosim.hil.rig.open_rig`); :meth:`run` opens the session and closes it.
    options : HilOptions, optional
        Folders, mode, limits, scheduling, latches, live view (the defaults of :class:`HilOptions`).

    Raises
    ------
    ValueError
        When the scenario cannot run in HIL (no single plant node, no maximum speeds).
    """

    def __init__(self, scenario: Scenario, rig: Rig, options: HilOptions | None = None):
        plants = [n for n in scenario.nodes.values() if n.fmu == "plant"]
        if len(plants) != 1:
            raise ValueError(f"{scenario.path}: a HIL scenario needs exactly one plant node, found {len(plants)}")
        for key in HIL_KEYS:
            if key not in scenario.hil:
                raise ValueError(
                    f"{scenario.path}: hil.{key}: missing: HIL needs the fastest the links physically "
                    f"move in the experiment (rad/s) for its glitch and velocity checks"
                )
        options = options or HilOptions()
        self.scenario, self.rig, self.mode, self.realtime = scenario, rig, options.mode, options.realtime
        self.out_dir, self.fmu_dir = Path(options.out_dir), Path(options.fmu_dir)
        self.limits = options.limits
        self.clear_faults = options.clear_faults
        self.telemetry = options.telemetry
        self.plant = plants[0]
        p = {v.name: v.default for v in Plant.parameters} | self.plant.parameters
        self.bits, self.dac_bits, self.u_max = p["encoder_bits"], p["dac_bits"], p["u_max"]
        self.max_phid, self.max_psid = scenario.hil["max_phid"], scenario.hil["max_psid"]
        self.glitch = glitch_limits(self.max_phid, self.max_psid, self.bits)
        self.csv_path = self.out_dir / f"{scenario.name}.hil.csv"
        self.warnings: list[str] = []
        self._started = False
        self.nodes: dict[str, Node] = {}
        self.rig_node: Node | None = None
        self.rig_runtime = RigRuntime(self)
        self.drive_name = ""  # the node whose output drives the motor
        self.record: list[tuple[Node, int]] = []
        self.rig_limits: list[tuple[int, float, str]] = []
        self.plausibility = Plausibility([], [], [])
        self.view = LiveView(0, 2, None)
        self.recorder: CsvRecorder | None = None
        self.signalled: list[str] = []
        self.state = TickState()
        self.checks = self._new_checks()
        for dist in scenario.disturbances:
            if dist.to.node == self.plant.name:
                self._warn(f"disturbance on {dist.to} is ignored in HIL (the rig has no such input)")

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        if self._started:  # before, run() logs them once the session is open
            log.warning("%s: %s", self.scenario.name, text)

    def _new_checks(self) -> TelemetryChecks:
        return TelemetryChecks(self.bits, self.dac_bits, self.u_max, self.glitch, self.limits.freeze_ticks, self.limits.freeze_volts)

    # -- set-up --------------------------------------------------------------------------------------------

    def open_nodes(self) -> None:
        """The kernel's nodes (:class:`cosim.graph.Node`), the rig (:class:`RigRuntime`) standing in for the
        plant, wired by :func:`cosim.graph.wire` (the plant's disturbances become manipulators of the rig
        node's inputs, which the rig ignores: it has no such input)."""
        scenario = self.scenario
        self.nodes = {}
        for name in execution_order(scenario.nodes, scenario.connections):
            node = scenario.nodes[name]
            if node is self.plant:
                runtime = self.rig_runtime = RigRuntime(self)
            else:
                runtime = open_runtime(node, self.mode, self.fmu_dir, scenario.duration)
            self.nodes[name] = Node(name, runtime, node)
        self.nodes[self.plant.name].n = 1  # the rig is sampled and commanded every tick
        wiring = wire(scenario, self.nodes)
        positions = {name: {o: i for i, o in enumerate(s.runtime.outputs)} for name, s in self.nodes.items()}
        self.rig_node = self.nodes[self.plant.name]
        self.record = wiring.record
        self.rig_limits = [(pos, bound, name) for node, pos, bound, name in wiring.limits if node is self.rig_node]
        self.plausibility = Plausibility(
            [
                SpeedLimit(self.nodes[n.name], positions[n.name][v], bound, f"{n.name}.{v}", f"hil.max_{v}")
                for n in scenario.nodes.values()
                if n.fmu == "filter"
                for v, bound in (("phid", self.max_phid), ("psid", self.max_psid))
            ],
            [limit for limit in wiring.limits if limit[0] is not self.rig_node],
            [(self.nodes[n.name], positions[n.name]["state"]) for n in scenario.nodes.values() if n.fmu == "supervisor"],
        )
        rig_pos = positions[self.plant.name]
        self.view = LiveView(
            rig_pos["phi"],
            rig_pos["psi"],
            next(((node, positions[name]["yref"]) for name, node in self.nodes.items() if "yref" in positions[name]), None),
        )
        drive = next(src for src, dst in scenario.connections if dst.node == self.plant.name and dst.variable == "u")
        self.drive_name = drive.node

    def _open_session(self) -> None:
        """OPEN, then check what the rig said against the scenario and the options (document section 9)."""
        rig = self.rig
        info = rig.open()
        timeout_ms = rig.timeout * 1000
        if timeout_ms < info.deadline_us / 1000:
            raise RigSetupError("--timeout-ms", f"{timeout_ms:g} ms is shorter than the rig's response deadline ({info.deadline_us} us)")
        if timeout_ms + PERIOD_NS / 1e6 >= info.watchdog_ms:
            raise RigSetupError(
                "--timeout-ms",
                f"{timeout_ms:g} ms + the {PERIOD_NS / 1e6:g} ms period must stay "
                f"below the rig's {info.watchdog_ms} ms watchdog (docs/rig_protocol.md, section 9)",
            )
        for what, rig_bits, ours in (("encoder_bits", info.encoder_bits, self.bits), ("dac_bits", info.dac_bits, self.dac_bits)):
            if rig_bits != ours:
                raise RigSetupError(
                    "rig mismatch", f"the rig reports {what} = {rig_bits}, the scenario's nodes.{self.plant.name}.{what} is {ours}"
                )
        prior = info.prior_status
        if prior & ~protocol.STATUS_KNOWN:
            raise RigSetupError(
                "rig status", f"status 0x{prior:04x} at OPEN has bits protocol v2 does not define ({protocol.status_names(prior)})"
            )
        if prior & protocol.STATUS_WATCHDOG:
            self._warn("the rig's watchdog had fired in an earlier session (its master stopped without CLOSE); OPEN cleared the latch")
        faults = prior & (protocol.STATUS_RIG_FAULT | protocol.STATUS_ENCODER_FAULT)
        if faults:
            if not self.clear_faults:
                raise RigSetupError(
                    "rig fault latched",
                    f"{protocol.status_names(faults)} latched since an earlier "
                    f"session (status 0x{prior:04x}); check the rig, then run with --clear-faults",
                )
            rig.command(False, 0, clear_faults=True)
            status = rig.read().frame.status
            if status & protocol.STATUS_LATCHED:
                raise RigSetupError(
                    "rig fault latched",
                    f"still {protocol.status_names(status & protocol.STATUS_LATCHED)} after CLEAR_FAULTS: the cause is present",
                )
            self._warn(f"cleared {protocol.status_names(faults)} latched in an earlier session (--clear-faults)")

    # -- the tick's steps ----------------------------------------------------------------------------------

    def _interrupted(self) -> None:
        if self.signalled:
            raise Interrupted(self.signalled[0])

    def read_and_check(self, tick: int) -> None:
        """Step 1: sample and check the rig; on a tick with damaged frames only (*blind*) the measurement is held."""
        state = self.state
        self._interrupted()
        try:
            reading = self.rig.read()
        except RigError as exc:
            if exc.reason is not Stop.CRC_ERROR:
                raise
            state.blind_streak += 1
            state.blind_ticks += 1
            if state.blind_streak >= self.limits.max_blind:
                raise RigError(Stop.CRC_ERRORS, f"{state.blind_streak} consecutive ticks without a valid TELEMETRY ({exc})") from None
            state.read_ns = time.monotonic_ns()
            return
        state.blind_streak = 0
        state.read_ns = time.monotonic_ns()
        self.check(reading, tick)

    def check(self, reading: Reading, tick: int) -> None:
        """The checks of one TELEMETRY (document section 8, step 3: :class:`~cosim.hil.checks.TelemetryChecks`,
        then the scenario's limits on the measured angles); raises :class:`RigError` on a fault."""
        tel, state = reading.frame, self.state
        state.response_ns = reading.response_ns
        state.status = tel.status
        state.foreign, state.rejected = tel.foreign, tel.rejected
        ticks_since = self.checks.check(reading, tick, self.rig)
        runtime = self.rig_runtime
        runtime.update(tel, ticks_since)
        for pos, bound, name in self.rig_limits:
            value = runtime.pub[pos]
            if not abs(value) <= bound:
                raise RigError(Stop.LOSS_OF_CONTROL, f"|{name}| = {abs(value):.4g} > {bound:.4g}")

    def command(self, volts: float) -> None:
        """Step 3: the tick's voltage as a DAC code (clamped to the DAC range), sent with ENABLE; a blind tick
        re-sends the last code (it keeps the watchdog fed)."""
        state = self.state
        state.computed_ns = time.monotonic_ns()
        self._interrupted()
        if state.blind_streak:
            code = self.rig.dac
        else:
            if not math.isfinite(volts):
                raise RigError(Stop.NODE_FAILED, label=FMU_ERROR, detail=f"non-finite voltage {volts!r} from node '{self.drive_name}'")
            code = dac_code(volts, self.dac_bits, self.u_max)
        self.rig.command(True, code)
        state.code = code
        state.written_ns = time.monotonic_ns()

    def log_row(self, tick: int, stopped: bool = False) -> None:
        """Step 4: the tick's one row, also to the live view."""
        state = self.state
        blind = state.blind_streak > 0
        start = state.start_ns
        read, comp, write = state.read_ns, state.computed_ns, state.written_ns
        code = 0 if stopped else state.code
        if stopped:
            # the stopping tick's read_us spans its start to the stop: a master stalled in it shows
            read = comp = write = time.monotonic_ns()
        start = read if start is None else start
        assert self.recorder is not None  # run() opened it
        row = [tick / TICKS_PER_SECOND]
        row.extend([node.pub[pos] for node, pos in self.record])
        row.extend(
            [
                (read - start) / 1000,
                state.response_ns / 1000 if not blind else math.nan,
                (comp - read) / 1000,
                (write - comp) / 1000,
                state.jitter_us,
                state.overruns,
                state.status,
                dac_volts(code, self.dac_bits, self.u_max),
                int(blind),
                state.foreign,
                state.rejected,
            ]
        )
        self.recorder.write(row)
        state.logged = tick
        if self.telemetry is not None:
            view, pub = self.view, self.rig_runtime.pub
            self.telemetry.send(
                tick,
                pub[view.phi],
                pub[view.psi],
                math.nan if view.yref is None else view.yref[0].pub[view.yref[1]],
                dac_volts(code, self.dac_bits, self.u_max),
                state.status,
                stopped,
            )

    # -- the run -------------------------------------------------------------------------------------------

    def run(self) -> HilResult:
        """Open the nodes and the session, run every tick, stop safely; return the outcome.

        Raises
        ------
        RigSetupError
            When the rig cannot be used (nothing was enabled, no log written).
        """
        enabled = False
        try:
            self.open_nodes()
            granted = setup_realtime(self.realtime)
            gc.collect()  # before OPEN: a collection could outlast the watchdog between OPEN and the loop
            self._open_session()
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._started = True
            for text in self.warnings:
                log.warning("%s: %s", self.scenario.name, text)
            with CsvRecorder(self.csv_path, [str(p) for p in self.scenario.record] + HIL_COLUMNS, flush_every=1) as self.recorder:
                self.signalled = []
                handlers = {
                    sig: signal.signal(sig, lambda signum, frame: self.signalled.append(signal.Signals(signum).name))
                    for sig in (signal.SIGINT, signal.SIGTERM)
                }
                try:
                    enabled = True
                    self.rig.command(True, 0)
                    outcome = self._loop()
                finally:
                    self.rig.stop()
                    enabled = False
                    for sig, handler in handlers.items():
                        signal.signal(sig, handler)
                rows = self.recorder.rows
        finally:
            if enabled:
                self.rig.stop()
            for node in self.nodes.values():
                node.runtime.close()
            self.rig.close()
        state = self.state
        return HilResult(
            ticks=outcome.ticks,
            reason=outcome.reason,
            message=outcome.message,
            loop_time=outcome.loop_time,
            rows=rows,
            csv_path=self.csv_path,
            overruns=state.overruns,
            blind_ticks=state.blind_ticks,
            late_responses=self.checks.late_responses,
            foreign=state.foreign,
            rejected=state.rejected,
            realtime=granted,
            warnings=self.warnings,
        )

    def reset(self) -> None:
        """The per-run state of the checks and counters (before the first tick)."""
        self.state = TickState()
        self.checks = self._new_checks()

    def _loop(self) -> LoopOutcome:
        """Ticks ``0 .. n`` of :class:`HilTicks`; any fault stops in the tick it happened."""
        self.reset()
        n_total = self.scenario.n_ticks
        algorithm = HilTicks(self)
        algorithm.start(list(self.nodes.values()), [self.plausibility])
        tick = 0
        gc.disable()
        try:
            for tick in range(n_total + 1):
                try:
                    algorithm.tick(tick, tick == n_total)
                except (RigError, Interrupted, OSError):
                    raise
                except Exception as exc:
                    node = algorithm.current
                    if node is None or node is self.rig_node:
                        raise
                    raise RigError(Stop.NODE_FAILED, f"node '{node.name}': {exc}", label=FMU_ERROR) from None
            return LoopOutcome(n_total, Stop.COMPLETED, "completed", (time.monotonic_ns() - algorithm.t0) / 1e9)
        except (RigError, Interrupted, OSError) as exc:
            self.rig.stop()  # 0 V without ENABLE within the same tick, before anything else
            if isinstance(exc, RigError):
                reason, message = exc.reason, str(exc)
                if reason in LATENCY_STOPS:
                    message += self.rig.latency_hint()
            elif isinstance(exc, Interrupted):
                reason, message = Stop.INTERRUPTED, f"interrupted: {exc}"
            else:
                reason, message = Stop.LINK_ERROR, f"rig I/O error: {exc}"
            if self.state.logged != tick:
                self.log_row(tick, stopped=True)
            log.error("%s: t = %.3f s: %s", self.scenario.name, tick / TICKS_PER_SECOND, message)
            return LoopOutcome(tick, reason, f"t = {tick / TICKS_PER_SECOND:.3f} s: {message}", (time.monotonic_ns() - algorithm.t0) / 1e9)
        finally:
            gc.enable()


def run_hil(scenario: Scenario, rig: Rig, options: HilOptions | None = None) -> HilResult:
    """Run the scenario's controllers against ``rig`` (:class:`HilLoop`); ``rig`` is closed on every path."""
    try:
        loop = HilLoop(scenario, rig, options)
    except ValueError:
        rig.close()
        raise
    return loop.run()
