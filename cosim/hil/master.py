"""The hardware-in-the-loop master: a scenario's controller FMUs against the rig, every 5 ms.

The scenario's plant node is replaced by the rig; every other node (filter, outer loop,
inner loop) runs as the same FMU as in simulation, sub-sampled as in simulation. Each
tick, paced on absolute monotonic deadlines:

1. sample the rig (encoders, status), check it: sensor timeout, CRC errors, the rig's
   fault flags, encoder glitches, a frozen sensor, ``|psi|`` beyond its limit;
2. step the due controller nodes (sample, compute, actuate in one tick);
3. command the voltage (clamped to +-5 V) and log the tick: the simulation's columns
   plus ``hil.read_us``, ``hil.compute_us``, ``hil.write_us``, ``hil.jitter_us``,
   ``hil.overruns``, ``hil.status`` and ``hil.command_v`` (the voltage sent), flushed at
   every tick. A tick that stops the run is logged too, with ``hil.command_v = 0``.

Any fault, an exception in a node, too many consecutive overruns, SIGINT or SIGTERM
makes the master command 0 V in the same tick, disable the motor and stop with a
one-line reason; :class:`SafeRig` guarantees 0 V and a disabled motor on every exit path.
In the log the rig node's ``phi``/``psi`` columns hold the decoded encoder angles and
``phid``/``psid`` their backward differences (the rig has no other measurement).
"""
from __future__ import annotations

import gc
import logging
import math
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND
from pendubot_fmu.plant import Plant
from pendubot_fmu.plant.encoder import counts_to_angles

from ..graph import Node, activate, wire
from ..results import CsvRecorder
from ..runtime import open_runtime
from ..scenario import Scenario, execution_order
from . import protocol
from .rig import Rig, RigError

log = logging.getLogger(__name__)

PERIOD_NS = round(BASE_STEP * 1e9)
SUPERVISOR_STOPPED = 8
HIL_COLUMNS = ["hil.read_us", "hil.compute_us", "hil.write_us", "hil.jitter_us", "hil.overruns", "hil.status",
               "hil.command_v"]


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived."""


@dataclass
class HilLimits:
    """Safety limits of the HIL loop."""

    psi_max: float = math.pi / 2          # rad
    max_overruns: int = 5                 # consecutive ticks that end after the next deadline
    max_crc_errors: int = 3               # consecutive samples lost to CRC errors
    max_jump_counts: int = 400            # encoder change in one tick that counts as a glitch
    freeze_ticks: int = 100               # counts unchanged this long under |u| >= freeze_volts: frozen sensor
    freeze_volts: float = 0.1


@dataclass
class HilResult:
    """Outcome of a HIL run (each tick's start-time error is the log's ``hil.jitter_us`` column)."""

    ok: bool
    reason: str
    message: str
    ticks: int
    rows: int
    csv_path: Path
    overruns: int
    loop_time: float
    realtime: str


class RigRuntime:
    """Stands in for the plant node: the plant's outputs, measured on the rig."""

    def __init__(self, node):
        self.outputs = [v.name for v in Plant.outputs]
        self.bits = node.parameters.get("encoder_bits", 14)
        self.pub = [0.0] * 7 + [0, 0]
        self._last = None

    def update(self, tel: protocol.Telemetry) -> None:
        phi, psi = counts_to_angles(tel.count_a, tel.count_b, self.bits)
        if self._last is None:
            phid = psid = 0.0
        else:
            phid = math.remainder(phi - self._last[0], 2 * math.pi) / BASE_STEP
            psid = math.remainder(psi - self._last[1], 2 * math.pi) / BASE_STEP
        self._last = (phi, psi)
        self.pub = [phi, phid, psi, psid, phi, psi, tel.dac * 5.0 / 2048, tel.count_a, tel.count_b]

    def close(self) -> None:
        """Nothing to release (the rig is closed by :class:`SafeRig`)."""


class SafeRig:
    """Context manager: enable the motor on entry; on every exit command 0 V, disable, close.

    While it is active, SIGINT and SIGTERM set ``signalled``; the loop checks it twice a
    tick (a handler that raised could interrupt the Python code running inside an FMU,
    which would then report an FMU error instead).
    """

    def __init__(self, rig: Rig):
        self.rig = rig
        self.signalled = None
        self._handlers = {}

    def __enter__(self) -> "SafeRig":
        def interrupt(signum, frame):
            self.signalled = signal.Signals(signum).name

        for sig in (signal.SIGINT, signal.SIGTERM):
            self._handlers[sig] = signal.signal(sig, interrupt)
        self.rig.enable()
        return self

    def __exit__(self, *exc) -> None:
        try:
            for _ in range(3):                # the link may be lossy: say it more than once
                self.rig.write(0.0)
                self.rig.disable()
        except OSError as error:
            log.error("could not command 0 V on exit: %s", error)
        finally:
            self.rig.close()
            for sig, handler in self._handlers.items():
                signal.signal(sig, handler)


def setup_realtime(enabled: bool = True, cpu: int | None = None, priority: int = 50) -> str:
    """Ask for SCHED_FIFO at ``priority`` and pin the process to ``cpu`` (default: the last one).

    Returns
    -------
    str
        What was granted, e.g. ``"SCHED_FIFO 50, CPU 1"``; what could not be had is also
        logged as a warning.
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
        log.warning("CPU affinity not set (%s): expect more jitter", exc)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        granted.insert(0, f"SCHED_FIFO {priority}")
    except (AttributeError, OSError) as exc:
        log.warning("real-time scheduling not granted (%s): running with the default scheduler, expect more jitter", exc)
        granted.insert(0, "default scheduler")
    return ", ".join(granted)


def _sleep_until(target_ns: int) -> None:
    remaining = target_ns - time.monotonic_ns()
    if remaining > 300_000:
        time.sleep((remaining - 200_000) / 1e9)
    while time.monotonic_ns() < target_ns:
        pass


def run_hil(scenario: Scenario, rig: Rig, out_dir: Path | str = "results", fmu_dir: Path | str = "fmus",
            mode: str = "fmu", limits: HilLimits | None = None, realtime: bool = True) -> HilResult:
    """Run the scenario's controllers against ``rig`` for the scenario's duration.

    Parameters
    ----------
    scenario : Scenario
        The graph; its ``plant`` node is replaced by the rig.
    rig : Rig
        An open rig (see :func:`cosim.hil.rig.open_rig`); it is closed on return.
    out_dir, fmu_dir : path
        Log folder (``<name>.hil.csv``) and FMU folder.
    mode : {"fmu", "inprocess"}
        Controllers as FMUs (the default, as on the rig) or as plain blocks.
    limits : HilLimits, optional
        Safety limits; by default the scenario's limit on the plant's ``psi`` (none when the
        scenario sets ``limits = {}``, e.g. for a swing-up: its supervisor then stops the run).
    realtime : bool
        Ask for real-time scheduling and CPU affinity.

    Returns
    -------
    HilResult
    """
    plant_nodes = [n for n in scenario.nodes.values() if n.fmu == "plant"]
    if len(plant_nodes) != 1:
        rig.close()
        raise ValueError(f"{scenario.path}: a HIL scenario needs exactly one plant node, found {len(plant_nodes)}")
    plant = plant_nodes[0]
    if limits is None:
        from ..scenario import Port

        limits = HilLimits(psi_max=scenario.limits.get(Port(plant.name, "psi"), math.inf))
    drives_u = [src for src, dst in scenario.connections if dst.node == plant.name and dst.variable == "u"]
    for dist in scenario.disturbances:
        if dist.to.node == plant.name:
            log.warning("disturbance on %s is ignored in HIL (the rig has no such input)", dist.to)
    slots = {}
    try:
        for name in execution_order(scenario.nodes, scenario.connections):
            node = scenario.nodes[name]
            if node is plant:
                runtime = RigRuntime(node)
            else:
                runtime = open_runtime(node, mode, fmu_dir, scenario.duration)
            slots[name] = Node(name, runtime, node)
        record = wire(scenario, slots).record
        u_slot = slots[drives_u[0].node]
        u_pos = u_slot.runtime.outputs.index(drives_u[0].variable)
        rig_slot = slots[plant.name]
        feed = [s for s in slots.values() if s.feedthrough]
        supervisors = [(slots[n.name], slots[n.name].runtime.outputs.index("state"))
                       for n in scenario.nodes.values() if n.fmu == "supervisor"]
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        csv_path = out_dir / f"{scenario.name}.hil.csv"
        granted = setup_realtime(realtime)
        gc.collect()                     # before the motor is enabled: a collection takes longer than the watchdog
        with SafeRig(rig) as safe, CsvRecorder(csv_path, [str(p) for p in scenario.record] + HIL_COLUMNS,
                                               flush_every=1) as recorder:
            ok, reason, message, ticks, overruns, _, loop_time = _loop(
                scenario, safe, rig_slot, feed, record, u_slot, u_pos, recorder, limits, supervisors)
            rows = recorder.rows
    finally:
        for slot in slots.values():
            slot.runtime.close()
    return HilResult(ok, reason, message, ticks, rows, csv_path, overruns, loop_time, granted)


def _loop(scenario, safe, rig_slot, feed, record, u_slot, u_pos, recorder, limits, supervisors):
    rig = safe.rig
    n_total = scenario.n_ticks
    overruns = consecutive_overruns = crc_streak = frozen_for = 0
    jitter = []
    last_counts = None
    status = 0
    tick = 0
    gc.disable()
    start = time.monotonic_ns() + PERIOD_NS
    try:
        for tick in range(n_total + 1):
            target = start + tick * PERIOD_NS
            _sleep_until(target)
            if safe.signalled:
                raise Interrupted(safe.signalled)
            t_start = time.monotonic_ns()
            jitter.append((t_start - target) / 1000)
            try:
                tel = rig.read()
                crc_streak = 0
            except RigError as exc:
                if exc.reason != "CRC error":
                    raise
                crc_streak += 1
                if crc_streak >= limits.max_crc_errors:
                    raise RigError("too many CRC errors", f"{crc_streak} consecutive samples lost ({exc})") from None
                rig.write(rig.dac * 5.0 / 2048)            # hold the last voltage; keep the watchdog fed
                continue
            t_read = time.monotonic_ns()
            status = tel.status
            if status & protocol.FAULT_MASK:
                names = [n for bit, n in ((protocol.STATUS_WATCHDOG, "watchdog"), (protocol.STATUS_RIG_FAULT, "rig fault"),
                                          (protocol.STATUS_ENCODER_FAULT, "encoder fault")) if status & bit]
                raise RigError("rig fault flag", f"status 0x{status:04x} ({', '.join(names)})")
            counts = (tel.count_a, tel.count_b)
            if last_counts is not None:
                jump = max(abs((counts[i] - last_counts[i] + 8192) % 16384 - 8192) for i in (0, 1))
                if jump > limits.max_jump_counts:
                    raise RigError("encoder glitch", f"{jump} counts in one tick (limit {limits.max_jump_counts})")
                if counts == last_counts and abs(rig.dac * 5.0 / 2048) >= limits.freeze_volts:
                    frozen_for += 1
                    if frozen_for >= limits.freeze_ticks:
                        raise RigError("frozen sensor", f"counts unchanged for {frozen_for} ticks under load")
                else:
                    frozen_for = 0
            last_counts = counts
            rig_slot.runtime.update(tel)
            rig_slot.pub = rig_slot.runtime.pub
            psi = rig_slot.pub[2]
            if abs(psi) > limits.psi_max:
                raise RigError("loss of control", f"|psi| = {abs(psi):.4g} rad > {limits.psi_max:.4g} rad")
            for slot in feed:
                if tick % slot.n == 0:
                    try:
                        activate(slot, tick)
                    except Exception as exc:
                        raise RigError("FMU error", f"node '{slot.name}': {exc}") from None
            for slot, pos in supervisors:
                if slot.pub[pos] == SUPERVISOR_STOPPED:
                    raise RigError("supervisor safe stop", f"node '{slot.name}' lost the pendulum (event 7)")
            t_comp = time.monotonic_ns()
            if safe.signalled:
                raise Interrupted(safe.signalled)
            volts = u_slot.pub[u_pos]
            if not math.isfinite(volts):
                raise RigError("FMU error", f"non-finite voltage {volts!r} from node '{u_slot.name}'")
            code = rig.write(volts)
            t_write = time.monotonic_ns()
            row = [tick / TICKS_PER_SECOND]
            row.extend([slot.pub[pos] for slot, pos in record])
            row.extend([(t_read - t_start) / 1000, (t_comp - t_read) / 1000, (t_write - t_comp) / 1000,
                        jitter[-1], overruns, status, code * 5.0 / 2048])
            recorder.write(row)
            if time.monotonic_ns() > target + PERIOD_NS:
                overruns += 1
                consecutive_overruns += 1
                if consecutive_overruns > limits.max_overruns:
                    raise RigError("overruns", f"{consecutive_overruns} consecutive ticks past their deadline")
            else:
                consecutive_overruns = 0
        return True, "completed", "completed", n_total, overruns, jitter, (time.monotonic_ns() - start) / 1e9
    except (RigError, Interrupted, OSError) as exc:
        try:
            rig.write(0.0)                 # 0 V within the same tick, before anything else
            rig.disable()
        except OSError:
            pass
        if isinstance(exc, RigError):
            reason, message = exc.reason, str(exc)
        elif isinstance(exc, Interrupted):
            reason, message = "interrupted", f"interrupted: {exc}"
        else:
            reason, message = "rig I/O error", f"rig I/O error: {exc}"
        row = [tick / TICKS_PER_SECOND] + [slot.pub[pos] for slot, pos in record] + [0.0, 0.0, 0.0,
                                                                                      jitter[-1] if jitter else 0.0,
                                                                                      overruns, status, 0.0]
        recorder.write(row)
        return False, reason, f"t = {tick / TICKS_PER_SECOND:.3f} s: {message}", tick, overruns, jitter, \
            (time.monotonic_ns() - start) / 1e9
    finally:
        gc.enable()
