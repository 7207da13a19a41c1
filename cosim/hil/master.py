"""The hardware-in-the-loop master: a scenario's controller FMUs against the rig, every 5 ms.

The scenario's plant node is replaced by the rig; every other node (filter, outer loop,
inner loop, supervisor) runs as the same FMU as in simulation, sub-sampled as in
simulation, as nodes of the simulation master's kernel (:mod:`cosim.graph`: ``Node``,
``wire``, ``activate``, the ticks paced by ``sleep_until``). :class:`HilLoop` opens the
nodes, opens the rig's session (rig protocol v2, ``docs/rig_protocol.md``: handshake,
latches from an earlier session, the timing relations of section 9), enables the motor
and runs one tick per 5 ms on absolute monotonic deadlines, each tick in four named steps:

1. :meth:`HilLoop.read_and_check`: SAMPLE the rig and check the TELEMETRY (status bits,
   ENABLED, DAC echo, the rig's clock, encoder range, glitch, frozen sensor, loss of
   control); a tick with damaged frames only is *blind*;
2. :meth:`HilLoop.step_nodes`: step the due controller nodes, check the filtered
   velocities against the scenario's maximum speeds;
3. :meth:`HilLoop.command`: send the voltage as a DAC code;
4. :meth:`HilLoop.log_row`: exactly one row per tick in ``<name>.hil.csv`` (flushed at
   once): the simulation's columns plus :data:`HIL_COLUMNS`.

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
from dataclasses import dataclass, field
from pathlib import Path

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND
from pendubot_fmu.plant import Plant
from pendubot_fmu.controllers.swingup import SupervisorState
from pendubot_fmu.model import wrap
from pendubot_fmu.plant.encoder import counts_to_angles, dac_code, dac_volts

from ..graph import Node, activate, sleep_until, wire
from ..results import CsvRecorder
from ..runtime import open_runtime
from ..scenario import HIL_KEYS, Scenario, execution_order
from . import protocol
from .checks import TelemetryChecks, glitch_limits
from .rig import Reading, Rig, RigError, RigSetupError
from .telemetry import TelemetrySender

log = logging.getLogger(__name__)

PERIOD_NS = round(BASE_STEP * 1e9)
HIL_COLUMNS = ["hil.read_us", "hil.response_us", "hil.compute_us", "hil.write_us", "hil.jitter_us", "hil.overruns",
               "hil.status", "hil.command_v", "hil.blind", "hil.foreign", "hil.rejected"]
#: Sensor timeout range accepted by the master (ms): at least the rig's 1 ms deadline, at most half a second.
TIMEOUT_RANGE_MS = (1.0, 500.0)
#: The stops a slow link causes: their messages name the USB-serial adapter's latency timer when it is the cause.
LATENCY_STOPS = ("sensor timeout", "overruns")


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived."""


@dataclass
class HilLimits:
    """Safety limits of the HIL loop (the speeds and the loss-of-control limits come from the scenario)."""

    max_overruns: int = 5                 # consecutive ticks that end after the next deadline
    max_blind: int = 3                    # consecutive ticks without a valid TELEMETRY (damaged frames only)
    freeze_ticks: int = 100               # counts unchanged this long under |u| >= freeze_volts: frozen sensor
    freeze_volts: float = 0.1


@dataclass
class HilResult:
    """Outcome of a HIL run (each tick's jitter and rig response time are the log's ``hil.jitter_us`` and
    ``hil.response_us`` columns)."""

    ok: bool
    reason: str
    message: str
    ticks: int
    rows: int
    csv_path: Path
    overruns: int
    blind_ticks: int
    late_responses: int
    foreign: int
    rejected: int
    loop_time: float
    realtime: str
    warnings: list = field(default_factory=list)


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
    """Stands in for the plant node: the plant's outputs, measured on the rig."""

    def __init__(self, bits: int, dac_bits: int, u_max: float):
        self.outputs = [v.name for v in Plant.outputs]
        self.bits, self.dac_bits, self.u_max = bits, dac_bits, u_max
        self.pub = [0.0] * 7 + [0, 0]
        self._last = None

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
        self.pub = [phi, phid, psi, psid, phi, psi, dac_volts(tel.dac, self.dac_bits, self.u_max), tel.count_a,
                    tel.count_b]

    def close(self) -> None:
        """Nothing to release (the loop closes the rig)."""


class HilLoop:
    """One HIL run of ``scenario`` against ``rig`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        The graph; its one ``plant`` node is replaced by the rig. Its ``[hil]`` table must
        give ``max_phid`` and ``max_psid`` (rad/s).
    rig : Rig
        An open transport (:func:`cosim.hil.rig.open_rig`); :meth:`run` opens the session and closes it.
    out_dir, fmu_dir : path
        Log folder (``<name>.hil.csv``) and FMU folder.
    mode : {"fmu", "inprocess"}
        Controllers as FMUs (as on the rig) or as plain blocks.
    limits : HilLimits, optional
        Safety limits of the loop.
    realtime : bool
        Ask for real-time scheduling and CPU affinity.
    clear_faults : bool
        Clear RIG_FAULT / ENCODER_FAULT latched in an earlier session (the operator checked the rig).
    telemetry : TelemetrySender, optional
        Where each logged row also goes as a live-view datagram (:mod:`cosim.hil.telemetry`; never blocks).

    Raises
    ------
    ValueError
        When the scenario cannot run in HIL (no single plant node, no maximum speeds).
    """

    def __init__(self, scenario: Scenario, rig: Rig, out_dir: Path | str = "results", fmu_dir: Path | str = "fmus",
                 mode: str = "fmu", limits: HilLimits | None = None, realtime: bool = True,
                 clear_faults: bool = False, telemetry: TelemetrySender | None = None):
        plants = [n for n in scenario.nodes.values() if n.fmu == "plant"]
        if len(plants) != 1:
            raise ValueError(f"{scenario.path}: a HIL scenario needs exactly one plant node, found {len(plants)}")
        for key in HIL_KEYS:
            if key not in scenario.hil:
                raise ValueError(f"{scenario.path}: hil.{key}: missing: HIL needs the fastest the links physically "
                                 f"move in the experiment (rad/s) for its glitch and velocity checks")
        self.scenario, self.rig, self.mode, self.realtime = scenario, rig, mode, realtime
        self.out_dir, self.fmu_dir = Path(out_dir), Path(fmu_dir)
        self.limits = limits or HilLimits()
        self.clear_faults = clear_faults
        self.telemetry = telemetry
        self.plant = plants[0]
        p = {v.name: v.default for v in Plant.parameters} | self.plant.parameters
        self.bits, self.dac_bits, self.u_max = p["encoder_bits"], p["dac_bits"], p["u_max"]
        self.max_phid, self.max_psid = scenario.hil["max_phid"], scenario.hil["max_psid"]
        self.glitch = glitch_limits(self.max_phid, self.max_psid, self.bits)
        self.csv_path = self.out_dir / f"{scenario.name}.hil.csv"
        self.warnings: list[str] = []
        self._started = False
        for dist in scenario.disturbances:
            if dist.to.node == self.plant.name:
                self._warn(f"disturbance on {dist.to} is ignored in HIL (the rig has no such input)")

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        if self._started:                   # before, run() logs them once the session is open
            log.warning("%s: %s", self.scenario.name, text)

    # -- set-up --------------------------------------------------------------------------------------------

    def open_nodes(self) -> None:
        """The kernel's nodes (:class:`cosim.graph.Node`), the rig standing in for the plant, wired by
        :func:`cosim.graph.wire` (the plant's disturbances become manipulators of the rig node, which
        the kernel never activates: the rig has no such input)."""
        scenario = self.scenario
        self.nodes: dict[str, Node] = {}
        for name in execution_order(scenario.nodes, scenario.connections):
            node = scenario.nodes[name]
            runtime = RigRuntime(self.bits, self.dac_bits, self.u_max) if node is self.plant else \
                open_runtime(node, self.mode, self.fmu_dir, scenario.duration)
            self.nodes[name] = Node(name, runtime, node)
        wiring = wire(scenario, self.nodes)
        positions = {name: {o: i for i, o in enumerate(s.runtime.outputs)} for name, s in self.nodes.items()}
        self.rig_node = self.nodes[self.plant.name]
        self.controllers = [s for s in self.nodes.values() if s is not self.rig_node]
        drive = next(src for src, dst in scenario.connections if dst.node == self.plant.name and dst.variable == "u")
        self.u_node, self.u_pos = self.nodes[drive.node], positions[drive.node][drive.variable]
        self.record = wiring.record
        self.rig_limits = [(pos, bound, name) for node, pos, bound, name in wiring.limits if node is self.rig_node]
        self.node_limits = [limit for limit in wiring.limits if limit[0] is not self.rig_node]
        self.velocities = [(self.nodes[n.name], positions[n.name][v], bound, f"{n.name}.{v}", f"hil.max_{v}")
                           for n in scenario.nodes.values() if n.fmu == "filter"
                           for v, bound in (("phid", self.max_phid), ("psid", self.max_psid))]
        self.supervisors = [(self.nodes[n.name], positions[n.name]["state"]) for n in scenario.nodes.values()
                            if n.fmu == "supervisor"]
        rig_pos = positions[self.plant.name]
        self.view = (rig_pos["phi"], rig_pos["psi"],
                     next(((node, positions[name]["yref"]) for name, node in self.nodes.items()
                           if "yref" in positions[name]), None))

    def _open_session(self) -> None:
        """OPEN, then check what the rig said against the scenario and the options (document section 9)."""
        rig = self.rig
        info = rig.open()
        timeout_ms = rig.timeout * 1000
        if timeout_ms < info.deadline_us / 1000:
            raise RigSetupError("--timeout-ms", f"{timeout_ms:g} ms is shorter than the rig's response deadline "
                                f"({info.deadline_us} us)")
        if timeout_ms + PERIOD_NS / 1e6 >= info.watchdog_ms:
            raise RigSetupError("--timeout-ms", f"{timeout_ms:g} ms + the {PERIOD_NS / 1e6:g} ms period must stay "
                                f"below the rig's {info.watchdog_ms} ms watchdog (docs/rig_protocol.md, section 9)")
        for what, rig_bits, ours in (("encoder_bits", info.encoder_bits, self.bits),
                                     ("dac_bits", info.dac_bits, self.dac_bits)):
            if rig_bits != ours:
                raise RigSetupError("rig mismatch", f"the rig reports {what} = {rig_bits}, the scenario's "
                                    f"nodes.{self.plant.name}.{what} is {ours}")
        prior = info.prior_status
        if prior & ~protocol.STATUS_KNOWN:
            raise RigSetupError("rig status", f"status 0x{prior:04x} at OPEN has bits protocol v2 does not define "
                                f"({protocol.status_names(prior)})")
        if prior & protocol.STATUS_WATCHDOG:
            self._warn("the rig's watchdog had fired in an earlier session (its master stopped without CLOSE); "
                       "OPEN cleared the latch")
        faults = prior & (protocol.STATUS_RIG_FAULT | protocol.STATUS_ENCODER_FAULT)
        if faults:
            if not self.clear_faults:
                raise RigSetupError("rig fault latched", f"{protocol.status_names(faults)} latched since an earlier "
                                    f"session (status 0x{prior:04x}); check the rig, then run with --clear-faults")
            rig.command(False, 0, clear_faults=True)
            status = rig.read().frame.status
            if status & protocol.STATUS_LATCHED:
                raise RigSetupError("rig fault latched", f"still {protocol.status_names(status & protocol.STATUS_LATCHED)}"
                                    f" after CLEAR_FAULTS: the cause is present")
            self._warn(f"cleared {protocol.status_names(faults)} latched in an earlier session (--clear-faults)")

    # -- the tick's steps ----------------------------------------------------------------------------------

    def read_and_check(self, tick: int) -> bool:
        """Step 1: sample and check the rig; False for a blind tick (damaged frames only)."""
        try:
            reading = self.rig.read()
        except RigError as exc:
            if exc.reason != "CRC error":
                raise
            self.blind_streak += 1
            self.blind_ticks += 1
            if self.blind_streak >= self.limits.max_blind:
                raise RigError("too many CRC errors", f"{self.blind_streak} consecutive ticks without a valid "
                               f"TELEMETRY ({exc})") from None
            return False
        self.blind_streak = 0
        self.t_read = time.monotonic_ns()
        self.check(reading, tick)
        return True

    def check(self, reading: Reading, tick: int) -> None:
        """The checks of one TELEMETRY (document section 8, step 3: :class:`~cosim.hil.checks.TelemetryChecks`,
        then the scenario's limits on the measured angles); raises :class:`RigError` on a fault."""
        tel = reading.frame
        self.response_ns = reading.response_ns
        self.status = tel.status
        self.foreign, self.rejected = tel.foreign, tel.rejected
        ticks_since = self.checks.check(reading, tick, self.rig)
        self.rig_node.runtime.update(tel, ticks_since)
        self.rig_node.pub = self.rig_node.runtime.pub
        for pos, bound, name in self.rig_limits:
            value = self.rig_node.pub[pos]
            if not abs(value) <= bound:
                raise RigError("loss of control", f"|{name}| = {abs(value):.4g} > {bound:.4g}")

    def step_nodes(self, tick: int) -> None:
        """Step 2: the due controller nodes, then the plausibility of what they computed."""
        for node in self.controllers:
            if tick % node.n == 0:
                try:
                    activate(node, tick)
                except Exception as exc:
                    raise RigError("FMU error", f"node '{node.name}': {exc}") from None
        for node, pos, bound, name, source in self.velocities:
            if not abs(node.pub[pos]) <= bound:
                raise RigError("implausible velocity", f"{name} = {node.pub[pos]:.4g} rad/s beyond the "
                               f"{bound:g} rad/s the links can move ({source})")
        for node, pos, bound, name in self.node_limits:
            if not abs(node.pub[pos]) <= bound:
                raise RigError("loss of control", f"|{name}| = {abs(node.pub[pos]):.4g} > {bound:.4g}")
        for node, pos in self.supervisors:
            if node.pub[pos] == SupervisorState.STOPPED:
                raise RigError("supervisor safe stop", f"node '{node.name}' lost the pendulum (event 7)")

    def command(self) -> int:
        """Step 3: the voltage of this tick as a DAC code (clamped to the DAC range), sent with ENABLE."""
        volts = self.u_node.pub[self.u_pos]
        if not math.isfinite(volts):
            raise RigError("FMU error", f"non-finite voltage {volts!r} from node '{self.u_node.name}'")
        code = dac_code(volts, self.dac_bits, self.u_max)
        self.rig.command(True, code)
        return code

    def log_row(self, tick: int, blind: bool, times_ns: tuple[int, int, int, int], code: int,
                stopped: bool = False) -> None:
        """Step 4: the tick's one row (``times_ns``: start, read, computed, written), also to the live view."""
        start, read, comp, write = times_ns
        row = [tick / TICKS_PER_SECOND]
        row.extend([node.pub[pos] for node, pos in self.record])
        row.extend([(read - start) / 1000, self.response_ns / 1000 if not blind else math.nan, (comp - read) / 1000,
                    (write - comp) / 1000, self.jitter_us, self.overruns, self.status,
                    dac_volts(code, self.dac_bits, self.u_max), int(blind), self.foreign, self.rejected])
        self.recorder.write(row)
        self.logged = tick
        if self.telemetry is not None:
            phi, psi, yref = self.view
            pub = self.rig_node.pub
            self.telemetry.send(tick, pub[phi], pub[psi], math.nan if yref is None else yref[0].pub[yref[1]],
                                dac_volts(code, self.dac_bits, self.u_max), self.status, stopped)

    # -- the run -------------------------------------------------------------------------------------------

    def run(self) -> HilResult:
        """Open the nodes and the session, run every tick, stop safely; return the outcome.

        Raises
        ------
        RigSetupError
            When the rig cannot be used (nothing was enabled, no log written).
        """
        self.nodes = {}
        enabled = False
        try:
            self.open_nodes()
            granted = setup_realtime(self.realtime)
            gc.collect()         # before OPEN: a collection could outlast the watchdog between OPEN and the loop
            self._open_session()
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._started = True
            for text in self.warnings:
                log.warning("%s: %s", self.scenario.name, text)
            with CsvRecorder(self.csv_path, [str(p) for p in self.scenario.record] + HIL_COLUMNS,
                             flush_every=1) as self.recorder:
                signalled = []
                handlers = {sig: signal.signal(sig, lambda signum, frame: signalled.append(signal.Signals(signum).name))
                            for sig in (signal.SIGINT, signal.SIGTERM)}
                try:
                    enabled = True
                    self.rig.command(True, 0)
                    ok, reason, message, ticks, loop_time = self._loop(signalled)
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
        return HilResult(ok, reason, message, ticks, rows, self.csv_path, self.overruns, self.blind_ticks,
                         self.checks.late_responses, self.foreign, self.rejected, loop_time, granted, self.warnings)

    def reset(self) -> None:
        """The per-run state of the checks and counters (before the first tick)."""
        self.overruns = self.blind_ticks = self.blind_streak = 0
        self.foreign = self.rejected = self.status = 0
        self.checks = TelemetryChecks(self.bits, self.dac_bits, self.u_max, self.glitch, self.limits.freeze_ticks,
                                      self.limits.freeze_volts)
        self.response_ns = 0
        self.jitter_us = 0.0
        self.logged = -1

    def _loop(self, signalled: list):
        self.reset()
        consecutive = 0
        n_total = self.scenario.n_ticks
        tick = 0
        code = 0
        t_start = None
        gc.disable()
        start = time.monotonic_ns() + PERIOD_NS
        try:
            for tick in range(n_total + 1):
                target = start + tick * PERIOD_NS
                self.jitter_us = 0.0                 # a stop before the tick started logs no jitter
                t_start = None
                sleep_until(target)
                if signalled:
                    raise Interrupted(signalled[0])
                t_start = time.monotonic_ns()
                self.jitter_us = (t_start - target) / 1000
                if self.read_and_check(tick):
                    self.step_nodes(tick)
                    t_comp = time.monotonic_ns()
                    if signalled:
                        raise Interrupted(signalled[0])
                    code = self.command()
                    t_read = self.t_read
                else:
                    # Blind: the controllers still step, on the held measurement, so that every FMU's
                    # time stays continuous; the last code is re-sent, which keeps the watchdog fed.
                    t_read = time.monotonic_ns()
                    self.step_nodes(tick)
                    t_comp = time.monotonic_ns()
                    self.rig.command(True, self.rig.dac)
                    code = self.rig.dac
                t_write = time.monotonic_ns()
                if t_write > target + PERIOD_NS:
                    self.overruns += 1
                    consecutive += 1
                    if consecutive > self.limits.max_overruns:
                        raise RigError("overruns", f"{consecutive} consecutive ticks past their deadline")
                else:
                    consecutive = 0
                self.log_row(tick, self.blind_streak > 0, (t_start, t_read, t_comp, t_write), code)
            return True, "completed", "completed", n_total, (time.monotonic_ns() - start) / 1e9
        except (RigError, Interrupted, OSError) as exc:
            self.rig.stop()                      # 0 V without ENABLE within the same tick, before anything else
            if isinstance(exc, RigError):
                reason, message = exc.reason, str(exc)
                if reason in LATENCY_STOPS:
                    message += self.rig.latency_hint()
            elif isinstance(exc, Interrupted):
                reason, message = "interrupted", f"interrupted: {exc}"
            else:
                reason, message = "rig I/O error", f"rig I/O error: {exc}"
            if self.logged != tick:
                # the stopping tick's read_us spans its start to the stop: a master stalled in it shows
                now = time.monotonic_ns()
                self.log_row(tick, self.blind_streak > 0, (now if t_start is None else t_start, now, now, now), 0,
                             stopped=True)
            log.error("%s: t = %.3f s: %s", self.scenario.name, tick / TICKS_PER_SECOND, message)
            return False, reason, f"t = {tick / TICKS_PER_SECOND:.3f} s: {message}", tick, \
                (time.monotonic_ns() - start) / 1e9
        finally:
            gc.enable()


def run_hil(scenario: Scenario, rig: Rig, out_dir: Path | str = "results", fmu_dir: Path | str = "fmus",
            mode: str = "fmu", limits: HilLimits | None = None, realtime: bool = True,
            clear_faults: bool = False, telemetry: TelemetrySender | None = None) -> HilResult:
    """Run the scenario's controllers against ``rig`` (see :class:`HilLoop`, which takes the same arguments)."""
    try:
        loop = HilLoop(scenario, rig, out_dir, fmu_dir, mode, limits, realtime, clear_faults, telemetry)
    except ValueError:
        rig.close()
        raise
    return loop.run()
