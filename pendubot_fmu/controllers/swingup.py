"""Swing-up controllers (report Appendix A.3) and the real-time program's supervisor (Fig. 4.2).

Both swing-ups pump the pendulum's own energy ``E = J2 phid^2 / 2 + g2 cos(phi)`` (zero
reference at the pivot height, ``g2`` upright) towards ``E* = g2 + margin``, just above
what it needs to turn over, so that it passes upright slowly enough to be caught, while
keeping the arm at a reference: down (``psi = pi``) while pumping, up (``psi = 0``) once
the energy is within ``margin`` of ``E*``. From eq. 2.1 the pendulum's energy changes as
``dE/dt = -J cos(psi - phi) phid psi_dd + J sin(psi - phi) psid^2 phid``, so an arm
acceleration ``-k_e (E* - E) J cos(psi - phi) phid`` pumps energy in (the
phi-destabilising input of the report); it takes energy out only while the arm is slower
than ``spin_psid``: with the links spinning together it would speed the arm up instead.

* IOFL swing-up (state 5): ``psi`` is the output; the arm acceleration
  ``w = -kp wrap(psi - psi_ref) - kd psid + pump`` is imposed exactly by inverting eq. 2.1
  (the relative degree of ``psi`` is 2 everywhere: no singularity), with the friction
  compensation of eq. 2.2.
* Simple swing-up (state 7): the same arm PD and pumping term, straight in volts (no model).
"""

from __future__ import annotations

import dataclasses
import math
from enum import IntEnum

from ..blocks import BASE_STEP, Block, Var, real
from ..model import FRICTION_PARAMETERS, MODEL_PARAMETERS, POSITIVE, PendubotParameters, arm_torque, clamp_voltage, sign, wrap
from .outer import STATE_INPUTS


def pendulum_energy(p: PendubotParameters, phi: float, phid: float) -> float:
    """The pendulum's own energy ``J2 phid^2 / 2 + g2 cos(phi)`` (J)."""
    return 0.5 * p.J2 * phid * phid + p.g2 * math.cos(phi)


SWINGUP_PARAMETERS = (
    real("margin", 0.03, "J", "energy target E* = g2 + margin (catch speed about sqrt(2 margin / J2))", **POSITIVE),
    real("k_energy", 20000.0, "", "gain of the energy pumping term", low=0.0),
    real("pump_max", 300.0, "rad/s2", "limit of the pumping term (IOFL; for the simple swing-up in V / 10)", **POSITIVE),
    real("kp", 30.0, "1/s2", "arm PD: proportional gain (IOFL: rad/s2 per rad; simple: V per 0.1 rad)", low=0.0),
    real("kd", 6.0, "1/s", "arm PD: derivative gain", low=0.0),
    real("spin_psid", 5.0, "rad/s", "no energy removal while the arm is faster than this (0: never remove energy)", low=0.0),
    real("u_max", 5.0, "V", "voltage clamp", **POSITIVE),
)


class SwingUpBase(Block):
    """Shared logic of the swing-ups: energy error, arm reference, pumping term."""

    feedthrough = True
    inputs = STATE_INPUTS
    outputs = (
        real("u", 0.0, "V", "motor voltage"),
        real("energy", 0.0, "J", "pendulum energy J2 phid^2/2 + g2 cos(phi)"),
        real("psi_ref", 0.0, "rad", "arm reference: pi while pumping, 0 once the energy is reached"),
    )

    def setup(self) -> None:
        self.model = PendubotParameters.from_mapping(self.p)
        self.model.check()
        self.target = self.model.g2 + self.p["margin"]
        self.arm_up = False

    def terms(self, phi, phid, psi, psid) -> tuple[float, float, float]:
        """``(energy, psi_ref, pump)``; the pump term is an arm acceleration (rad/s^2)."""
        m, p = self.model, self.p
        energy = pendulum_energy(m, phi, phid)
        if energy >= self.target - p["margin"]:
            self.arm_up = True
        psi_ref = 0.0 if self.arm_up else math.pi
        # Energy is taken out only while the arm is slow: with the links spinning together this
        # term would speed the arm up instead.
        error = self.target - energy
        if error < 0.0 and abs(psid) > p["spin_psid"]:
            error = 0.0
        pump = -p["k_energy"] * error * m.J * math.cos(psi - phi) * phid
        pump = min(max(pump, -p["pump_max"]), p["pump_max"])
        return energy, psi_ref, pump


class IOFLSwingUp(SwingUpBase):
    """IOFL swing-up: psi as output, exact inversion of eq. 2.1 (report A.3, state 5)."""

    type_name = "iofl_swingup"
    model_name = "PendubotIOFLSwingUp"
    description = "IOFL swing-up: psi as output (eq. 2.1 inverted), energy pumping of the pendulum"
    parameters = (
        MODEL_PARAMETERS
        + FRICTION_PARAMETERS
        + tuple(dataclasses.replace(v, default=0.0) if v.name == "spin_psid" else v for v in SWINGUP_PARAMETERS)
    )

    def advance(self, tick: int, u) -> tuple:
        phi, phid, psi, psid = u
        m, p = self.model, self.p
        energy, psi_ref, pump = self.terms(phi, phid, psi, psid)
        w = -p["kp"] * wrap(psi - psi_ref) - p["kd"] * psid + pump
        torque = arm_torque(m, phi, phid, psi, psid, w) + p["b1"] * psid + p["c1"] * sign(psid)
        volts = clamp_voltage(torque / m.b, p["u_max"])
        self.y = (volts, energy, psi_ref)
        return self.y


class SimpleSwingUp(SwingUpBase):
    """Simple swing-up: arm PD and energy pumping straight in volts (report A.3, state 7)."""

    type_name = "simple_swingup"
    model_name = "PendubotSimpleSwingUp"
    description = "Simple swing-up: swing the arm to pump the pendulum's energy, then hold the arm up"
    parameters = MODEL_PARAMETERS + tuple(dataclasses.replace(v, default=2e5) if v.name == "k_energy" else v for v in SWINGUP_PARAMETERS)

    def advance(self, tick: int, u) -> tuple:
        phi, phid, psi, psid = u
        p = self.p
        energy, psi_ref, pump = self.terms(phi, phid, psi, psid)
        volts = 0.1 * (-p["kp"] * wrap(psi - psi_ref) - p["kd"] * psid + pump)
        volts = clamp_voltage(volts, p["u_max"])
        self.y = (volts, energy, psi_ref)
        return self.y


class SupervisorState(IntEnum):
    """States of Fig. 4.2 (and the safe stop after event 7); the supervisor's ``state`` output."""

    CONFIGURE = 0
    WAIT_SAMPLE = 1
    FAST_MOVE = 2
    SLOW_MOVE = 3
    WAIT = 4
    IOFL_SWINGUP = 5
    BALANCE = 6
    SIMPLE_SWINGUP = 7
    STOPPED = 8


class Supervisor(Block):
    """The real-time program of Fig. 4.2 as a block: it selects which voltage reaches the motor.

    States and events (report chapter 4):

    0 configure I/O -(event 0: next sample)-> 1 wait one sample -(event 1)-> 2 move fast
    clockwise (PI speed control) -(event 2: arm almost straight down)-> 3 move slowly
    clockwise -(event 3: arm past the down position)-> hold the arm down -(event 4: arm
    down and at rest, the pendulum's velocity passing zero)-> 4 wait ``wait_s`` -(event 5)-> 5 IOFL swing-up or 7 simple
    swing-up (``swingup``) -(event 6: |psi| < pi/2 and |phi| < pi/4, and |phid| < 2.5 for
    the simple swing-up; here also for the IOFL swing-up, ``iofl_catch_phid``, and
    |psid| < ``catch_psid`` for both)-> 6 balancing controllers -(event 7: |psi| > pi/2)-> 8 safe stop
    (0 V, latched; with ``recover``, back to the swing-up, state 5 or 7). ``calibrate = false`` starts at
    state 4 (no calibration moves). State 4 holds the arm where it was on entering it.
    """

    type_name = "supervisor"
    model_name = "PendubotSupervisor"
    description = "Real-time program of Fig. 4.2: calibration moves, swing-up, catch, balancing, safe stop"
    feedthrough = True
    parameters = (
        Var("swingup", str, "", "swing-up of state 5 ('iofl') or state 7 ('simple')", "iofl", choices=("iofl", "simple")),
        Var("calibrate", bool, "", "run the calibration moves of states 2-3 first", True),
        real("wait_s", 3.0, "s", "state 4: wait before the swing-up (the report resets the sensors here)", low=0.0),
        real("fast_speed", 3.0, "rad/s", "state 2: arm speed, clockwise", **POSITIVE),
        real("slow_speed", 0.5, "rad/s", "state 3: arm speed, clockwise", **POSITIVE),
        real("speed_kp", 2.0, "V.s/rad", "PI speed controller: proportional gain", **POSITIVE),
        real("speed_ki", 10.0, "V/rad", "PI speed controller: integral gain", low=0.0),
        real("hold_kp", 20.0, "V/rad", "arm hold (states 3-4): proportional gain", **POSITIVE),
        real("hold_kd", 1.0, "V.s/rad", "arm hold: derivative gain", low=0.0),
        real("down_band", 0.3, "rad", "event 2: |psi - pi| below this is 'almost straight down'", **POSITIVE),
        real("rest_speed", 0.05, "rad/s", "event 4: |psid| below this is 'at rest'", **POSITIVE),
        real("catch_phid", 2.5, "rad/s", "event 6 for the simple swing-up: |phid| below this", **POSITIVE),
        real(
            "iofl_catch_phid",
            2.5,
            "rad/s",
            "event 6 for the IOFL swing-up: |phid| below this (the report has no bound here; a large value restores that)",
            **POSITIVE,
        ),
        real("catch_psid", 3.0, "rad/s", "event 6 (both swing-ups): |psid| below this", **POSITIVE),
        real("u_max", 5.0, "V", "voltage clamp", **POSITIVE),
        Var(
            "recover",
            bool,
            "",
            "event 7 goes back to the swing-up instead of the latched safe stop (simulation "
            "studies such as the leaderboard protocol; the rig keeps the safe stop)",
            False,
        ),
    )
    inputs = STATE_INPUTS + (
        real("u_balance", 0.0, "V", "voltage of the balancing controllers (inner loop)"),
        real("u_swingup", 0.0, "V", "voltage of the swing-up controller"),
    )
    outputs = (
        real("u", 0.0, "V", "voltage to the motor"),
        Var("state", int, "", "state of Fig. 4.2 (8: safe stop)", 0),
        Var("event", int, "", "last event of Fig. 4.2 (-1: none yet)", -1),
    )

    def setup(self) -> None:
        self.state = SupervisorState.CONFIGURE if self.p["calibrate"] else SupervisorState.WAIT
        self.event = -1
        self.integral = 0.0
        self.entered = 0
        self.held = False
        self.hold_at: float | None = None
        self.last_phid = 0.0
        self.y = (0.0, int(self.state), self.event)

    def _go(self, state: SupervisorState, event: int, tick: int, psi: float = math.pi) -> None:
        self.state, self.event, self.entered = state, event, tick
        self.integral = 0.0
        self.hold_at = psi

    def _swingup_state(self) -> SupervisorState:
        return SupervisorState.IOFL_SWINGUP if self.p["swingup"] == "iofl" else SupervisorState.SIMPLE_SWINGUP

    def _speed(self, psid: float, speed: float) -> float:
        p = self.p
        error = -speed - psid  # clockwise: psi decreasing
        self.integral += error * self.n_ticks * BASE_STEP
        return p["speed_kp"] * error + p["speed_ki"] * self.integral

    def _hold(self, psi: float, psid: float, target: float = math.pi) -> float:
        return -self.p["hold_kp"] * wrap(psi - target) - self.p["hold_kd"] * psid

    def advance(self, tick: int, u) -> tuple:
        phi, phid, psi, psid, u_balance, u_swingup = u
        p = self.p
        self.last_phid, last_phid = phid, self.last_phid
        s = self.state
        down = wrap(psi - math.pi)
        if s == SupervisorState.CONFIGURE:
            self._go(SupervisorState.WAIT_SAMPLE, 0, tick)
        elif s == SupervisorState.WAIT_SAMPLE:
            self._go(SupervisorState.FAST_MOVE, 1, tick)
        elif s == SupervisorState.FAST_MOVE and abs(down) < p["down_band"]:
            self._go(SupervisorState.SLOW_MOVE, 2, tick)
        elif s == SupervisorState.SLOW_MOVE and not self.held and down < -0.05:
            self.held = True  # event 3: past the down area, hold it
            self.event = 3
        elif (
            s == SupervisorState.SLOW_MOVE
            and self.held
            and abs(down) < 0.1
            and abs(psid) < p["rest_speed"]
            and (phid == 0.0 or phid * last_phid < 0.0)
        ):  # the pendulum's velocity passes zero
            self._go(SupervisorState.WAIT, 4, tick, psi)
        elif s == SupervisorState.WAIT and (tick - self.entered) * BASE_STEP >= p["wait_s"]:
            self._go(self._swingup_state(), 5, tick)
        elif (
            s in (SupervisorState.IOFL_SWINGUP, SupervisorState.SIMPLE_SWINGUP)
            and abs(wrap(psi)) < math.pi / 2
            and abs(wrap(phi)) < math.pi / 4
            and abs(phid) < p["catch_phid" if s == SupervisorState.SIMPLE_SWINGUP else "iofl_catch_phid"]
            and abs(psid) < p["catch_psid"]
        ):
            self._go(SupervisorState.BALANCE, 6, tick)
        elif s == SupervisorState.BALANCE and abs(wrap(psi)) > math.pi / 2:
            self._go(self._swingup_state() if p["recover"] else SupervisorState.STOPPED, 7, tick)
        s = self.state
        if s == SupervisorState.FAST_MOVE:
            volts = self._speed(psid, p["fast_speed"])
        elif s == SupervisorState.SLOW_MOVE:
            volts = self._hold(psi, psid) if self.held else self._speed(psid, p["slow_speed"])
        elif s == SupervisorState.WAIT:
            if self.hold_at is None:
                self.hold_at = psi  # without calibration: hold the arm where it is
            volts = self._hold(psi, psid, self.hold_at)
        elif s in (SupervisorState.IOFL_SWINGUP, SupervisorState.SIMPLE_SWINGUP):
            volts = u_swingup
        elif s == SupervisorState.BALANCE:
            volts = u_balance
        else:
            volts = 0.0
        volts = clamp_voltage(volts, p["u_max"])
        self.y = (volts, int(s), self.event)
        return self.y
