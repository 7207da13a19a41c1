"""The bring-up check of a new or rewired rig (``pendubot rig-check``, docs/lab.md), in three stages.

1. **link** (:meth:`BringUp.link`): the OPEN handshake (session, version), the rig's
   declared configuration against the scenario's plant and the HIL master's timing
   relations, the response time of 2 s of SAMPLEs every 5 ms against the rig's 1 ms
   deadline and the 5 ms period, and on a USB-serial adapter its ``latency_timer``;
2. **sensors**, motor disabled (:meth:`BringUp.sensors`): noise and the hanging zero of
   both encoders at rest; with an operator, the direction of each angle and the counts
   per turn while the operator turns each link by hand;
3. **motor**, pendulum hanging (:meth:`BringUp.motor`): a slow voltage ramp each way
   (the dead band, where the arm breaks away), a pulse each way 0.5 V above it (the
   motor's sign, both encoders' directions, the arm's initial acceleration), each
   against the same sequence run on the scenario's plant model, with an arm-angle limit
   that stops the stage; then the watchdog: commanding stops and the rig must disable
   within ``watchdog_ms`` on its own clock.

Every tick of stages 1-3 runs the HIL master's TELEMETRY checks
(:class:`~cosim.hil.checks.TelemetryChecks`); any fault, the arm limit, or SIGINT ends
the stage at once with the master's stop (0 V without ENABLE, CLOSE). A failed stage
ends the check: the later stages are not run (``skip``). Each :class:`Verdict` is
``pass``, ``warn``, ``fail`` (with a one-line fix) or ``skip``.
"""

from __future__ import annotations

import math
import select
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.model import TWO_PI
from pendubot_fmu.plant import Plant
from pendubot_fmu.plant.encoder import dac_code, dac_volts, wrap_counts

from ..graph import Stop, sleep_until
from . import protocol
from .checks import TelemetryChecks
from .rig import OpenInfo, Rig, RigError, RigSetupError, latency_timer_path, read_latency_timer

PERIOD_NS = round(BASE_STEP * 1e9)
#: Length of the link stage's response-time histogram (s) and the wait for each answer there (s): longer
#: than an FTDI adapter's default 16 ms latency timer, so the histogram shows it instead of timeouts.
LINK_SECONDS = 2.0
LINK_WAIT_S = 0.025
#: Median response (us) above which the link alone takes the 5 ms period: the loop cannot keep it.
LINK_FAIL_US = 5000.0
#: Share of the link stage's SAMPLEs without an answer within LINK_WAIT_S that fails the link.
LINK_FAIL_TIMEOUTS = 0.05
#: Time at rest for the noise and zero checks (s).
REST_SECONDS = 1.0
#: The hanging zero: both counts within this angle of 0 at rest (rad, 2 degrees).
ZERO_TOLERANCE = math.radians(2.0)
#: Encoder noise at rest: standard deviation of the counts (counts) that passes, and that warns.
NOISE_PASS, NOISE_WARN = 1.0, 3.0
#: The arm limit of the motor stage (rad from where it started): beyond it the stage stops at 0 V.
ARM_LIMIT = 0.35
#: The ramp (V/s), its end (V), and the arm's motion (counts of GetA) that is a breakaway.
RAMP_RATE, RAMP_MAX, BREAKAWAY_COUNTS = 1.0, 3.0, 3
#: Each pulse: this far above the dead band (V), this long (s); then at 0 V this long (s).
PULSE_ABOVE, PULSE_S, REST_S = 0.5, 0.1, 0.4
#: Measured over modelled: the arm's initial acceleration and the dead band pass within PASS_RATIO, warn
#: within WARN_RATIO (a factor either way).
PASS_RATIO, WARN_RATIO = 1.3, 2.0
#: The watchdog must fire within this much (us) after ``watchdog_ms`` on the rig's clock (its own check's
#: resolution and one 5 ms SAMPLE period), and before 3 * ``watchdog_ms``.
WATCHDOG_SLACK_US = 10_000
#: The timing relations checked against the HIL master's default sensor timeout (ms).
HIL_TIMEOUT_MS = 10.0

#: One-line fixes of the stops of a stage (their typed reason, :class:`cosim.graph.Stop`).
STOP_FIXES = {
    Stop.SENSOR_TIMEOUT: "check the cable, the port and the rig's power; on a USB-serial adapter set its latency_timer to 1 ms",
    Stop.CRC_ERROR: "check the cable, the baud rate (921600 on both sides) and the ground between rig and PC",
    Stop.CRC_ERRORS: "check the cable, the baud rate (921600 on both sides) and the ground between rig and PC",
    Stop.RIG_FAULT: "check the motor driver, its supply and the limit switches, then clear with pendubot hil --clear-faults",
    Stop.DAC_CLAMPED: "the firmware's DAC range differs from the scenario's dac_bits: rebuild the firmware for the rig",
    Stop.DAC_ECHO: "the firmware does not apply the commanded code: flash the current firmware (docs/firmware.md)",
    Stop.DRIVER_DISABLED: "check the driver's enable line and the emergency stop (released?)",
    Stop.COMMANDS_LOST: "another program talks to the rig or the link drops frames: close it, check the cable",
    Stop.RIG_CLOCK: "the rig's microsecond clock is frozen or another rig answers: flash the current firmware",
    Stop.ENCODER_FAULT: "the rig sends counts outside the encoder range: check encoder_bits in the firmware",
    Stop.ENCODER_GLITCH: "an encoder count jumped: check the encoder cable, its shielding and connector",
    Stop.FROZEN_SENSOR: "the counts do not change under load: check the encoder cable and the motor coupling",
    Stop.UNKNOWN_STATUS: "the firmware is of another protocol revision: flash the current firmware",
    Stop.ARM_LIMIT: "the arm moved further than expected: check the motor sign and the driver's gain before anything else",
    Stop.OVERRUNS: "run with real-time priority (docs/lab.md, permissions) on a PC with nothing else running",
    Stop.INTERRUPTED: "run rig-check again when ready",
    Stop.WATCHDOG: "the rig went without a COMMAND past its watchdog: run with real-time priority on a PC with nothing else running",
    Stop.LINK_ERROR: "check the cable, the port (unplugged?) and the rig's power",
    Stop.WRITE_TIMEOUT: "check the cable and the port; run with real-time priority (docs/lab.md, permissions)",
}


@dataclass
class Verdict:
    """The outcome of one check: ``verdict`` is pass, warn, fail or skip; ``fix`` one line (warn and fail)."""

    stage: str
    name: str
    verdict: str
    detail: str
    fix: str = ""
    values: dict = field(default_factory=dict)

    def line(self) -> str:
        """``FAIL motor.sign: detail -> fix`` (the fix on warn and fail only)."""
        text = f"{self.verdict.upper():4} {self.stage}.{self.name}: {self.detail}"
        return f"{text} -> fix: {self.fix}" if self.fix and self.verdict in ("warn", "fail") else text


class Operator:
    """Who confirms each stage and moves the links: a person at a terminal, or nobody (``yes``).

    Parameters
    ----------
    yes : bool
        Confirm everything, move nothing (scripted runs against the emulator, rig-sim, QEMU).
    out : file
        Where prompts and live angles go (stderr).
    """

    def __init__(self, yes: bool, out=sys.stderr, stdin=sys.stdin):
        self.yes, self.out, self.stdin = yes, out, stdin

    def say(self, text: str) -> None:
        """One line for the operator."""
        print(text, file=self.out, flush=True)

    def ready(self) -> str | None:
        """The operator's answer when a line is waiting on stdin (never blocks), else None; EOF is ``"q"``."""
        if self.yes:
            return "y"
        if not select.select([self.stdin], [], [], 0)[0]:
            return None
        line = self.stdin.readline()
        return line.strip().lower() if line else "q"


def _ratio_verdict(ratio: float) -> str:
    if not math.isfinite(ratio) or ratio <= 0:
        return "fail"
    spread = max(ratio, 1 / ratio)
    return "pass" if spread <= PASS_RATIO else "warn" if spread <= WARN_RATIO else "fail"


class BringUp:
    """The staged check of ``rig`` (see the module docstring).

    Parameters
    ----------
    rig : Rig
        An open transport (:func:`cosim.hil.rig.open_rig`); :meth:`run` opens its session and closes it.
    plant_parameters : dict
        The scenario's plant (model parameters, ``encoder_bits``, ``dac_bits``, ``u_max``).
    max_speeds : tuple of float
        The scenario's ``hil.max_phid``, ``hil.max_psid`` (rad/s): the glitch limits.
    operator : Operator
        Confirmations and hand moves.
    fix_latency : bool
        Write 1 to the USB-serial adapter's latency_timer when it is above 1 ms (where permitted).
    max_overruns : int
        Consecutive ticks whose COMMAND left after the next deadline that stop a stage (as ``pendubot hil``).
    """

    def __init__(
        self,
        rig: Rig,
        plant_parameters: dict,
        max_speeds: tuple[float, float],
        operator: Operator,
        fix_latency: bool = False,
        max_overruns: int = 5,
    ):
        from .checks import glitch_limits

        self.rig, self.operator, self.fix_latency = rig, operator, fix_latency
        self.max_overruns = max_overruns
        self.overruns = 0
        self.params = {v.name: v.default for v in Plant.parameters} | dict(plant_parameters)
        self.bits, self.dac_bits, self.u_max = self.params["encoder_bits"], self.params["dac_bits"], self.params["u_max"]
        self.glitch = glitch_limits(*max_speeds, self.bits)
        self.verdicts: list[Verdict] = []
        #: Every tick: stage, host time (s), rig time (us), GetA, GetB, commanded V, response (us), status.
        self.trace: list[tuple] = []
        self.response_us: list[float] = []
        self.link_timeouts = 0
        self.info: OpenInfo | None = None
        self._signalled: list[str] = []
        self._tick = 0
        self._t0 = 0
        self.checks = self._new_checks()
        self.rest = np.empty((0, 2))  # the counts at rest of the sensors stage

    # -- helpers -------------------------------------------------------------------------------------------

    def _add(self, stage: str, name: str, verdict: str, detail: str, fix: str = "", /, **values: Any) -> Verdict:
        v = Verdict(stage, name, verdict, detail, fix, values)
        self.verdicts.append(v)
        self.operator.say(v.line())
        return v

    def _start_clock(self) -> None:
        self._t0 = time.monotonic_ns() + PERIOD_NS
        self._tick = 0
        self.checks = self._new_checks()

    def _new_checks(self) -> TelemetryChecks:
        # the ramp holds volts on a stuck arm by design; it reports an arm that never moves itself
        return TelemetryChecks(self.bits, self.dac_bits, self.u_max, self.glitch, freeze_ticks=round(RAMP_MAX / RAMP_RATE / BASE_STEP) + 1)

    def _step(self, stage: str, volts: float, enable: bool, checked: bool = True):
        """One 5 ms tick: SAMPLE, check, COMMAND ``volts`` (ENABLE when ``enable``); returns the TELEMETRY."""
        target = self._t0 + self._tick * PERIOD_NS
        if time.monotonic_ns() > target + PERIOD_NS:
            self._t0 = time.monotonic_ns() - self._tick * PERIOD_NS  # behind (an operator's pause): go on from now
            target = self._t0 + self._tick * PERIOD_NS
        sleep_until(target)
        if self._signalled:
            raise RigError(Stop.INTERRUPTED, self._signalled[0])
        try:
            reading = self.rig.read()
            if checked:
                self.checks.check(reading, self._tick, self.rig)
        except OSError as exc:
            raise RigError(Stop.LINK_ERROR, str(exc)) from None
        tel = reading.frame
        code = dac_code(volts, self.dac_bits, self.u_max) if enable else 0
        self.rig.command(enable, code)
        if checked and time.monotonic_ns() > target + PERIOD_NS:
            self.overruns += 1
            if self.overruns > self.max_overruns:
                raise RigError(Stop.OVERRUNS, f"{self.overruns} consecutive ticks past their deadline")
        else:
            self.overruns = 0
        self.trace.append(
            (
                stage,
                (target - self._t0) / 1e9,
                tel.rig_time_us,
                tel.count_a,
                tel.count_b,
                dac_volts(code, self.dac_bits, self.u_max),
                reading.response_ns / 1000,
                tel.status,
            )
        )
        self._tick += 1
        return tel

    def _wait_operator(self, stage: str, prompt: str, live: bool = False) -> str:
        """Tick (motor disabled, the watchdog fed) until the operator answers; with ``live`` show the angles."""
        self.operator.say(prompt + ("" if self.operator.yes else " [Enter: go on, q: stop]"))
        shown = 0.0
        while (answer := self.operator.ready()) is None:
            tel = self._step(stage, 0.0, False)
            now = time.monotonic()
            if live and now - shown >= 0.1:
                res = 360.0 / (1 << self.bits)
                print(
                    f"\r  GetA {tel.count_a:6d} ({tel.count_a * res:7.1f} deg)   GetB {tel.count_b:6d} ({tel.count_b * res:7.1f} deg)",
                    end="",
                    file=self.operator.out,
                    flush=True,
                )
                shown = now
        if live and not self.operator.yes:
            print(file=self.operator.out)
        if answer.startswith("q"):
            raise RigError(Stop.INTERRUPTED, "the operator stopped the check")
        return answer

    def _counts(self, stage: str, seconds: float) -> np.ndarray:
        rows = [self._step(stage, 0.0, False) for _ in range(round(seconds / BASE_STEP))]
        return np.array([(t.count_a, t.count_b) for t in rows], dtype=float)

    # -- the stages ----------------------------------------------------------------------------------------

    def link(self) -> bool:
        """Stage 1; False when it failed."""
        rig = self.rig
        try:
            info = self.info = rig.open()
        except RigSetupError as exc:
            self._add(
                "link",
                "session",
                "fail",
                str(exc),
                "check the cable, the port (--rig), the baud rate and the rig's power; flash the current firmware (docs/firmware.md)",
            )
            return False
        self._add("link", "session", "pass", f"opened, session id 0x{info.session:08x}, rig protocol v{protocol.VERSION}")
        ok = True
        problems = []
        for what, theirs, ours in (("encoder_bits", info.encoder_bits, self.bits), ("dac_bits", info.dac_bits, self.dac_bits)):
            if theirs != ours:
                problems.append(f"{what} = {theirs}, the scenario's plant has {ours}")
        if info.deadline_us > protocol.DEADLINE_US:
            problems.append(f"deadline_us = {info.deadline_us} above the protocol's {protocol.DEADLINE_US}")
        if not HIL_TIMEOUT_MS + BASE_STEP * 1000 < info.watchdog_ms:
            problems.append(f"watchdog_ms = {info.watchdog_ms} is not above the master's {HIL_TIMEOUT_MS:g} ms timeout + the 5 ms period")
        config = dict(
            watchdog_ms=info.watchdog_ms,
            deadline_us=info.deadline_us,
            encoder_bits=info.encoder_bits,
            dac_bits=info.dac_bits,
            prior_status=info.prior_status,
        )
        detail = ", ".join(f"{k} {v}" for k, v in config.items())
        if problems:
            ok = False
            self._add(
                "link",
                "configuration",
                "fail",
                "; ".join(problems),
                "build the firmware for this rig or use the scenario matching it (nodes.plant encoder_bits / dac_bits)",
                **config,
            )
        elif info.prior_status & (protocol.STATUS_RIG_FAULT | protocol.STATUS_ENCODER_FAULT):
            ok = False
            self._add(
                "link",
                "configuration",
                "fail",
                f"{protocol.status_names(info.prior_status)} latched since an earlier session",
                STOP_FIXES[Stop.RIG_FAULT],
                **config,
            )
        else:
            self._add("link", "configuration", "pass", detail, **config)
        path = getattr(rig.transport, "path", None)
        timer = read_latency_timer(path) if path else None
        if path and timer is not None:
            where = latency_timer_path(path)
            if timer > 1 and self.fix_latency:
                try:
                    where.write_text("1\n")
                    timer = read_latency_timer(path)
                except OSError as exc:
                    self.operator.say(f"--fix-latency: cannot write {where}: {exc.strerror}")
            if timer is not None and timer > 1:
                ok = False
                self._add(
                    "link",
                    "latency_timer",
                    "fail",
                    f"{where} is {timer} ms: the adapter holds each answer up to {timer} ms, the 5 ms loop overruns on every tick",
                    f"echo 1 | sudo tee {where} (or pendubot rig-check --fix-latency as root; a udev rule makes it permanent, docs/lab.md)",
                    latency_timer_ms=timer,
                )
            else:
                self._add("link", "latency_timer", "pass", f"{where} is {timer} ms", latency_timer_ms=timer)
        else:
            self._add("link", "latency_timer", "skip", "no USB-serial adapter (UDP, a pty or a native UART)")
        ok = self._responses() and ok
        return ok

    def _responses(self) -> bool:
        rig = self.rig
        timeout, rig.timeout = rig.timeout, LINK_WAIT_S
        self._start_clock()
        try:
            for _ in range(round(LINK_SECONDS / BASE_STEP)):
                try:
                    self._step("link", 0.0, False, checked=False)
                    self.response_us.append(self.trace[-1][6])
                except RigError as exc:
                    if exc.reason is not Stop.SENSOR_TIMEOUT:
                        raise
                    self.link_timeouts += 1
                    self._tick += 1
        finally:
            rig.timeout = timeout
        r = np.array(self.response_us) if self.response_us else np.array([math.inf])
        median, p99 = float(np.median(r)), float(np.percentile(r, 99))
        n = len(self.response_us) + self.link_timeouts
        values = dict(samples=n, timeouts=self.link_timeouts, median_us=median, p99_us=p99, max_us=float(np.max(r)))
        detail = (
            f"{n} SAMPLEs: median {median / 1000:.2f} ms, p99 {p99 / 1000:.2f} ms, max {np.max(r) / 1000:.2f} ms"
            f", {self.link_timeouts} without an answer within {LINK_WAIT_S * 1000:g} ms (deadline 1 ms, "
            f"period 5 ms)"
        )
        latency_fix = (
            "the link holds the answers: on a USB-serial adapter set its latency_timer to 1 ms (echo 1 | "
            "sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer), docs/lab.md"
        )
        if median > LINK_FAIL_US or self.link_timeouts > LINK_FAIL_TIMEOUTS * n:
            self._add("link", "response_time", "fail", detail, latency_fix, **values)
            return False
        if median > protocol.DEADLINE_US:
            self._add(
                "link",
                "response_time",
                "warn",
                detail,
                "most answers come past the 1 ms deadline, expect "
                "overruns: a slow link (an emulated UART, a latency timer above 1 ms) or a loaded PC",
                **values,
            )
        elif p99 > protocol.DEADLINE_US or self.link_timeouts:
            self._add(
                "link",
                "response_time",
                "warn",
                detail,
                "some answers come past the 1 ms deadline: a loaded PC (run with real-time priority, docs/lab.md) or a noisy link",
                **values,
            )
        else:
            self._add("link", "response_time", "pass", detail, **values)
        return True

    def sensors(self) -> bool:
        """Stage 2 (motor disabled); False when it failed."""
        self._start_clock()
        self._wait_operator("sensors", "sensors: let both links hang still, hands off")
        rest = self._counts("sensors", REST_SECONDS)
        self.rest = rest
        ok = True
        noise = rest.std(axis=0)
        spread = rest.max(axis=0) - rest.min(axis=0)
        detail = f"std GetA {noise[0]:.2f}, GetB {noise[1]:.2f} counts over {REST_SECONDS:g} s"
        worst = float(noise.max())
        if worst <= NOISE_PASS:
            self._add("sensors", "noise", "pass", detail, std_counts=noise.tolist())
        elif worst <= NOISE_WARN:
            self._add("sensors", "noise", "warn", detail, "check the encoder cables' shielding and ground", std_counts=noise.tolist())
        else:
            ok = False
            self._add(
                "sensors",
                "noise",
                "fail",
                detail + f" (a range of {spread.max():.0f}: moving or noisy)",
                "let the links come to rest; if they are still, check the encoder cables and ground",
                std_counts=noise.tolist(),
            )
        zero = rest.mean(axis=0)
        tol = ZERO_TOLERANCE * (1 << self.bits) / TWO_PI
        detail = f"at rest GetA {zero[0]:.1f}, GetB {zero[1]:.1f} counts (0 with both links hanging, +-{tol:.0f})"
        if np.all(np.abs(zero) <= tol):
            self._add("sensors", "hanging_zero", "pass", detail, mean_counts=zero.tolist())
        else:
            ok = False
            self._add(
                "sensors",
                "hanging_zero",
                "fail",
                detail,
                "the counts are zeroed where the links were at "
                "power-on: let both hang still, reset or power-cycle the rig, run rig-check again",
                mean_counts=zero.tolist(),
            )
        if self.operator.yes:
            for name in ("direction_a", "direction_b", "counts_per_turn"):
                self._add("sensors", name, "skip", "--yes: nobody turns the links (the motor stage checks the directions)")
            return ok
        for name, index, link in (("direction_a", 0, "the ARM"), ("direction_b", 1, "the PENDULUM (the arm held still)")):
            before = self._counts("sensors", 0.1).mean(axis=0)
            self._wait_operator(
                "sensors",
                f"sensors: turn {link} by hand about a quarter turn counterclockwise "
                "(seen from the front; clockwise is negative), hold it, then press Enter",
                live=True,
            )
            moved = self._counts("sensors", 0.1).mean(axis=0) - before
            quarter = (1 << self.bits) / 4
            detail = f"{'GetA' if index == 0 else 'GetB'} moved {moved[index]:+.0f} counts (a quarter turn: {quarter:+.0f})"
            if moved[index] > quarter / 4:
                self._add("sensors", name, "pass", detail, delta_counts=float(moved[index]))
            else:
                ok = False
                self._add(
                    "sensors",
                    name,
                    "fail",
                    detail,
                    _direction_fix(index)
                    if moved[index] < -quarter / 4
                    else "the count hardly moved: check the encoder's cable and supply",
                    delta_counts=float(moved[index]),
                )
            self._wait_operator("sensors", "sensors: let the links hang still again, then press Enter", live=True)
        total = 0.0
        last = self._step("sensors", 0.0, False).count_b
        self.operator.say("sensors: turn the PENDULUM one full turn counterclockwise and let it hang again, then press Enter")
        while (answer := self.operator.ready()) is None:
            b = self._step("sensors", 0.0, False).count_b
            total += wrap_counts(b - last, self.bits)
            last = b
        if answer.startswith("q"):
            raise RigError(Stop.INTERRUPTED, "the operator stopped the check")
        turn = 1 << self.bits
        detail = f"a full turn of the pendulum counted {total:+.0f} (expected {turn:+d}, {self.bits}-bit encoder)"
        if abs(total - turn) <= 0.05 * turn:
            self._add("sensors", "counts_per_turn", "pass", detail, counts=total)
        else:
            ok = False
            backwards = abs(total + turn) <= 0.05 * turn
            self._add(
                "sensors",
                "counts_per_turn",
                "fail",
                detail,
                _direction_fix(1)
                if backwards
                else "the encoder's counts per turn differ from encoder_bits: check the encoder's resolution and the firmware's wrap",
                counts=total,
            )
        return ok

    def _pulse_train(self, u_db: float) -> list[float]:
        u = u_db + PULSE_ABOVE
        on, off = round(PULSE_S / BASE_STEP), round(REST_S / BASE_STEP)
        return [u] * on + [0.0] * off + [-u] * on + [0.0] * off

    def _model_ramp(self, sign: float) -> float:
        """The breakaway voltage of the ramp on the model (the same detection as on the rig)."""
        plant = Plant(**(self.params | dict(phi0=math.pi, psi0=math.pi, phid0=0.0, psid0=0.0)))
        a0 = plant.outputs_named()["enc_a"]
        for k in range(round(RAMP_MAX / RAMP_RATE / BASE_STEP)):
            u = sign * RAMP_RATE * k * BASE_STEP
            y = plant.step(k, 1, [u, 0.0, 0.0])
            if abs(y[7] - a0) >= BREAKAWAY_COUNTS:
                return abs(u)
        return math.inf

    def _model_pulses(self, volts: list[float]) -> np.ndarray:
        """GetA, GetB of the model before the first pulse step and after each step, relative to the first."""
        plant = Plant(**(self.params | dict(phi0=math.pi, psi0=math.pi, phid0=0.0, psid0=0.0)))
        y0 = plant.outputs_named()
        rows = [(y0["enc_a"], y0["enc_b"])] + [tuple(plant.step(k, 1, [u, 0.0, 0.0])[7:9]) for k, u in enumerate(volts)]
        return np.array([[wrap_counts(a - rows[0][0], self.bits), wrap_counts(b - rows[0][1], self.bits)] for a, b in rows], dtype=float)

    def motor(self) -> bool:
        """Stage 3 (the motor, bounded; the watchdog); False when it failed."""
        self._start_clock()
        self._wait_operator(
            "motor",
            f"motor: the pendulum hangs still, hands and tools clear of the arm; the stage "
            f"drives at most {RAMP_MAX:g} V and stops at {math.degrees(ARM_LIMIT):.0f} deg of arm "
            f"motion; Ctrl-C stops it at once",
        )
        start = self._step("motor", 0.0, False)
        a0 = start.count_a
        limit = ARM_LIMIT * (1 << self.bits) / TWO_PI

        def drive(volts: float):
            tel = self._step("motor", volts, True)
            if abs(wrap_counts(tel.count_a - a0, self.bits)) > limit:
                raise RigError(
                    Stop.ARM_LIMIT,
                    f"GetA moved {wrap_counts(tel.count_a - a0, self.bits)} counts from its start "
                    f"(limit {limit:.0f}, {math.degrees(ARM_LIMIT):.0f} deg)",
                )
            return tel

        breakaway = []
        for sign in (1.0, -1.0):
            ref = drive(0.0).count_a
            u = 0.0
            for k in range(round(RAMP_MAX / RAMP_RATE / BASE_STEP)):
                u = sign * RAMP_RATE * k * BASE_STEP
                if abs(wrap_counts(drive(u).count_a - ref, self.bits)) >= BREAKAWAY_COUNTS:
                    break
            else:
                u = math.inf
            breakaway.append(abs(u))
            for _ in range(round(REST_S / BASE_STEP)):
                drive(0.0)
        model_db = self._model_ramp(1.0)
        measured_db = float(np.mean(breakaway))
        if not math.isfinite(measured_db):
            self._add(
                "motor",
                "dead_band",
                "fail",
                f"the arm did not move up to +-{RAMP_MAX:g} V",
                "check the driver's supply and enable line, the motor cable and the emergency stop",
                breakaway_v=breakaway,
            )
            return False
        verdict = _ratio_verdict(measured_db / model_db)
        self._add(
            "motor",
            "dead_band",
            verdict,
            f"the arm breaks away at +{breakaway[0]:.3f} / -{breakaway[1]:.3f} V "
            f"(model: {model_db:.3f} V from c1 / b at a {RAMP_RATE:g} V/s ramp)",
            ""
            if verdict == "pass"
            else "the arm's Coulomb friction c1 differs from the scenario's: check the "
            "bearings and the coupling, re-identify c1 (docs/lab.md)",
            breakaway_v=breakaway,
            model_v=model_db,
        )
        volts = self._pulse_train(measured_db)
        first = len(self.trace)
        for u in volts:
            drive(u)
        rows = np.array([r[3:5] for r in self.trace[first:]], dtype=float)
        rows = np.array(
            [[wrap_counts(int(a - rows[0, 0]), self.bits), wrap_counts(int(b - rows[0, 1]), self.bits)] for a, b in rows], dtype=float
        )
        model = self._model_pulses(volts)
        on = round(PULSE_S / BASE_STEP)
        # row j of the rig was read before COMMAND j: it shows the commands before it, as row j of the model
        d_rig, d_model = rows[on], model[on]
        flip_a, flip_b = np.sign(d_rig) != np.sign(d_model)
        values = dict(delta_counts=d_rig.tolist(), model_delta_counts=d_model.tolist())
        detail = (
            f"+{volts[0]:.2f} V for {PULSE_S * 1000:g} ms moved GetA {d_rig[0]:+.0f}, GetB {d_rig[1]:+.0f} counts "
            f"(model {d_model[0]:+.0f}, {d_model[1]:+.0f})"
        )
        ok = True
        if flip_a and flip_b:
            ok = False
            self._add(
                "motor",
                "sign",
                "fail",
                detail + ": the motor turns backwards",
                "swap the two motor leads at the driver's output (or invert the driver's input), then run rig-check again",
                **values,
            )
        else:
            self._add("motor", "sign", "pass", detail, **values)
        for index, flipped in ((0, flip_a and not flip_b), (1, flip_b and not flip_a)):
            name = "direction_a" if index == 0 else "direction_b"
            if flipped:
                ok = False
                self._add(
                    "motor",
                    name,
                    "fail",
                    f"{'GetA' if index == 0 else 'GetB'} moved against the model ({d_rig[index]:+.0f}, model {d_model[index]:+.0f})",
                    _direction_fix(index),
                    **values,
                )
            else:
                self._add(
                    "motor",
                    name,
                    "pass",
                    f"{'GetA' if index == 0 else 'GetB'} moves as the model ({d_rig[index]:+.0f}, model {d_model[index]:+.0f})",
                )
        # the arm's angle over the first pulse, whatever its sign: 0.5 a t^2 fitted by least squares
        t = np.arange(on + 1) * BASE_STEP
        per_count = TWO_PI / (1 << self.bits)
        acc_rig = 2 * np.polyfit(t, np.abs(rows[: on + 1, 0]) * per_count, 2)[0]
        acc_model = 2 * np.polyfit(t, np.abs(model[: on + 1, 0]) * per_count, 2)[0]
        b_over_j1 = self.params["b"] / self.params["J1"]
        ratio = acc_rig / acc_model if acc_model else math.nan
        verdict = _ratio_verdict(ratio)
        self._add(
            "motor",
            "acceleration",
            verdict,
            f"the arm's initial acceleration {acc_rig:.2f} rad/s^2 at "
            f"{volts[0] - measured_db:.2f} V above the dead band, model {acc_model:.2f} (b / J1 = "
            f"{b_over_j1:.2f} rad/s^2/V)",
            ""
            if verdict == "pass"
            else "the torque per volt differs from the "
            "scenario's b / J1: check the driver's gain (V/V), its current limit and supply, then re-identify b",
            measured=float(acc_rig),
            model=float(acc_model),
            ratio=float(ratio),
        )
        return self.watchdog() and ok

    def watchdog(self) -> bool:
        """Enable at 0 V, stop commanding, and see the rig disable within ``watchdog_ms`` on its clock."""
        rig, info = self.rig, self.info
        assert info is not None  # the link stage opened the session
        tel = self._step("watchdog", 0.0, True)
        tel = self._step("watchdog", 0.0, True)  # its ENABLED shows the COMMAND before
        r0 = tel.rig_time_us
        last_on = r0
        fired = None
        end = time.monotonic() + 3 * info.watchdog_ms / 1000
        while time.monotonic() < end:
            sleep_until(time.monotonic_ns() + PERIOD_NS)
            reading = rig.read()
            tel = reading.frame
            self.trace.append(
                (
                    "watchdog",
                    (time.monotonic_ns() - self._t0) / 1e9,
                    tel.rig_time_us,
                    tel.count_a,
                    tel.count_b,
                    0.0,
                    reading.response_ns / 1000,
                    tel.status,
                )
            )
            if tel.status & protocol.STATUS_WATCHDOG:
                fired = tel
                break
            if tel.status & protocol.STATUS_ENABLED:
                last_on = tel.rig_time_us
        wd_us = info.watchdog_ms * 1000
        try:
            rig.open()  # a new session clears the WATCHDOG latch for the next master
        except RigSetupError as exc:  # the rig stopped answering between the sessions
            raise RigError(Stop.LINK_ERROR, exc.detail, label=exc.what) from None
        if fired is None:
            self._add(
                "watchdog",
                "watchdog",
                "fail",
                f"the rig stayed enabled {3 * info.watchdog_ms} ms after the last COMMAND (watchdog_ms {info.watchdog_ms})",
                "the firmware's watchdog does not fire: flash the current firmware (docs/firmware.md); do not run pendubot hil on this rig",
            )
            return False
        seen = (fired.rig_time_us - r0) & 0xFFFFFFFF
        on = (last_on - r0) & 0xFFFFFFFF
        values = dict(watchdog_ms=info.watchdog_ms, enabled_until_us=on, disabled_by_us=seen)
        detail = (
            f"ENABLED until {on / 1000:.1f} ms, WATCHDOG and 0 V by {seen / 1000:.1f} ms after the last COMMAND "
            f"(watchdog_ms {info.watchdog_ms}, rig clock)"
        )
        if fired.dac != 0 or fired.status & protocol.STATUS_ENABLED:
            self._add(
                "watchdog",
                "watchdog",
                "fail",
                detail + f", but dac {fired.dac}, status 0x{fired.status:04x}",
                "the watchdog latches but does not cut the driver: flash the current firmware",
                **values,
            )
            return False
        if seen < wd_us - 1000 - PERIOD_NS / 1000 and on < wd_us - 1000:
            self._add(
                "watchdog",
                "watchdog",
                "fail",
                detail + ": too early",
                "the firmware's watchdog fires before watchdog_ms: flash the current firmware",
                **values,
            )
            return False
        if on > wd_us + WATCHDOG_SLACK_US:
            self._add(
                "watchdog",
                "watchdog",
                "warn",
                detail + ": late",
                "a loaded host (rig-sim, QEMU) or a slow firmware main loop: check the firmware's watchdog period",
                **values,
            )
            return True
        self._add("watchdog", "watchdog", "pass", detail, **values)
        return True

    # -- the run -------------------------------------------------------------------------------------------

    def run(self) -> list[Verdict]:
        """The three stages in order; every exit path leaves the rig at 0 V, disabled and closed."""
        handlers = {
            sig: signal.signal(sig, lambda signum, frame: self._signalled.append(signal.Signals(signum).name))
            for sig in (signal.SIGINT, signal.SIGTERM)
        }
        stages = (("link", self.link), ("sensors", self.sensors), ("motor", self.motor))
        failed = None
        try:
            for name, stage in stages:
                if failed is not None:
                    self._add(name, "stage", "skip", f"not run after the {failed} stage failed")
                    continue
                try:
                    if not stage():
                        failed = name
                except RigError as exc:
                    self.rig.stop()
                    failed = name
                    self._add(name, "stop", "fail", f"stopped at 0 V: {exc}", STOP_FIXES.get(exc.reason, ""), reason=exc.reason.value)
        finally:
            self.rig.stop()
            self.rig.close()
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
        return self.verdicts

    def report(self) -> dict:
        """What ``rig_check.json`` holds."""
        failed = any(v.verdict == "fail" for v in self.verdicts)
        return dict(
            verdict="fail" if failed else "pass",
            checks=[asdict(v) for v in self.verdicts],
            open=None if self.info is None else asdict(self.info),
            response_us=self.response_us,
            link_timeouts=self.link_timeouts,
        )


def _direction_fix(index: int) -> str:
    if index == 0:
        return "GetA (the arm encoder) counts backwards: swap its A and B channels at the connector"
    return "GetB (the pendulum encoder) counts backwards: swap its A and B channels at the connector"
