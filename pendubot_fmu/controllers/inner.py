"""Inner loop: input-output feedback linearisation of ``y = phi`` plus a linear PD.

* Linear controller, eq. 5.1: ``v = -(phi - yref)/eps^2 - 2 phid/eps`` (double pole at -1/eps).
* IOFL, eq. 3.1 with docs/report_notes.md item 2: ``tau = (v - Lf2h) / LgLfh`` with
  ``Lf2h = -J1 alpha - J cos(psi-phi) beta`` and ``LgLfh = -J cos(psi-phi)/a``.
* Friction compensation, eq. 2.2: ``ubar = (tau + b1 psid + c1 sign(psid)) / b``.
* The voltage is clamped to +-u_max (a NaN, which the input guard keeps out, would give 0 V).

Adaptive friction (``adapt_friction``, off by default): a recursive least-squares estimate of
``b1`` and ``c1`` replaces the constants of eq. 2.2 (docs/identification.md). At each tick it
takes the arm row of eq. 2.1 one tick back, at ``t_(k-1)``: the observed friction torque
``y = b ubar_f - arm_torque(x, psi_dd)`` with ``psi_dd`` the difference of the filtered arm
velocities, ``x`` the filtered state (velocities averaged over the two ticks) and ``ubar_f``
the block's own voltage around ``t_(k-1)``, ``(u_(k-2) + u_(k-1)) / 2``, delayed by
``adapt_delay`` ticks, so that the torque lags as the filtered states do: the low-frequency
group delay of the measurement filter, ``2 / omega_c = 0.4 eps`` for eq. 5.2's 3rd-order
Butterworth (20 ms, 4 ticks, at eps = 0.05). The regressor is
``[psid, sign(psid)]`` (:func:`rls_friction_update`, forgetting factor ``adapt_forgetting``).
A row is used only when the arm has moved one way (``|psid| >= adapt_v_dead``, no change of
sign, no singularity guard) for ``adapt_hold`` ticks before it and ``adapt_hold`` ticks after it:
the update runs ``adapt_hold`` ticks late and is frozen while the arm rests in the dead band of
static friction, reverses, or has just stuck or broken away (where the filtered velocity is not
the plant's and the torque holding the arm is not ``c1``). Each estimate is then clipped to
``[(1 - adapt_range) x, (1 + adapt_range) x]`` of its nominal parameter ``x``. With adaptation
off the block computes exactly as without it, and the outputs ``b1_hat``, ``c1_hat`` are the
compensated constants.

Singularity ``cos(psi - phi) = 0``: ``LgLfh`` vanishes there and the exact law
needs infinite torque. The block divides by ``-J c_eff / a`` with
``|c_eff| = max(|cos(psi - phi)|, cos_min)`` and the sign of ``cos(psi - phi)``
(positive at exactly 0), so the torque stays finite and the voltage then
saturates; the output ``singular`` is 1 whenever the floor is active. Outside
the band ``|cos(psi - phi)| < cos_min`` the law is exact.
"""
from __future__ import annotations

import math
from collections import deque

from ..blocks import BASE_STEP, Block, Var, real
from ..model import (FRICTION_PARAMETERS, MODEL_PARAMETERS, NON_NEGATIVE, POSITIVE, PendubotParameters, arm_friction,
                     arm_torque, clamp_voltage, lie_terms, sign)

def rls_friction_update(b1: float, c1: float, p11: float, p12: float, p22: float, x1: float, x2: float, y: float,
                        lam: float) -> tuple[float, float, float, float, float]:
    """One recursive least-squares step of ``y = b1 x1 + c1 x2`` with forgetting factor ``lam``.

    Plain arithmetic in a fixed order (a C twin mirrors it operation by operation)::

        q1 = p11 x1 + p12 x2;  q2 = p12 x1 + p22 x2          (P x)
        d = lam + x1 q1 + x2 q2;  k1 = q1 / d;  k2 = q2 / d     (gain)
        e = y - (b1 x1 + c1 x2)                                (prediction error)
        b1 += k1 e;  c1 += k2 e
        p11 = (p11 - k1 q1) / lam;  p12 = (p12 - k1 q2) / lam;  p22 = (p22 - k2 q2) / lam

    Parameters
    ----------
    b1, c1 : float
        Current estimates (N m s/rad, N m).
    p11, p12, p22 : float
        The symmetric covariance ``P`` (its upper triangle).
    x1, x2 : float
        Regressor: the arm velocity (rad/s) and its sign.
    y : float
        Observed friction torque (N m).
    lam : float
        Forgetting factor in (0, 1].

    Returns
    -------
    (b1, c1, p11, p12, p22) : tuple of float
    """
    q1 = p11 * x1 + p12 * x2
    q2 = p12 * x1 + p22 * x2
    d = lam + x1 * q1 + x2 * q2
    k1 = q1 / d
    k2 = q2 / d
    e = y - (b1 * x1 + c1 * x2)
    b1 = b1 + k1 * e
    c1 = c1 + k2 * e
    p11 = (p11 - k1 * q1) / lam
    p12 = (p12 - k1 * q2) / lam
    p22 = (p22 - k2 * q2) / lam
    return b1, c1, p11, p12, p22


class InnerLoop(Block):
    """IOFL + PD on phi with friction compensation (report 3.1, 3.3, 5.1)."""

    type_name = "inner"
    model_name = "PendubotInnerLoop"
    description = "Inner loop: IOFL (eq. 3.1) + linear PD (eq. 5.1) with friction compensation (eq. 2.2)"
    feedthrough = True
    parameters = MODEL_PARAMETERS + FRICTION_PARAMETERS + (
        real("eps", 0.05, "s", "inner-loop time constant: both poles at -1/eps (eq. 5.1)", **POSITIVE),
        Var("friction_compensation", bool, "", "add b1 psid + c1 sign(psid) (eq. 2.2)", True),
        real("u_max", 5.0, "V", "voltage clamp", **POSITIVE),
        real("cos_min", 0.05, "", "floor on |cos(psi - phi)| in the IOFL denominator (singularity guard)",
             low=0.0, high=1.0, low_open=True, high_open=True),
        Var("adapt_friction", bool, "", "estimate b1 and c1 online by recursive least squares (needs "
                                        "friction_compensation)", False),
        real("adapt_forgetting", 0.999, "", "forgetting factor of the estimate per tick (0.999: a 5 s memory at 5 ms)",
             low=0.9, high=1.0),
        real("adapt_p0", 1.0, "", "initial covariance of both estimates, also the bound on its trace / 2",
             **POSITIVE),
        real("adapt_range", 0.5, "", "each estimate stays within (1 -+ adapt_range) times its nominal b1, c1",
             low=0.0, high=1.0),
        real("adapt_v_dead", 0.05, "rad/s", "the update is frozen while |psid| is below this (dead band)",
             **NON_NEGATIVE),
        Var("adapt_hold", int, "", "a row is used only when the arm moved one way for this many ticks before and "
                                   "after it (at most 1000)", 20, low=0, high=1000),
        Var("adapt_delay", int, "", "ticks the torque is delayed to lag as the filtered states (the filter's "
                                    "group delay, 0.4 eps for eq. 5.2's Butterworth)", 4, low=0, high=200),
    )
    inputs = (
        real("phi", 0.0, "rad", "pendulum angle"),
        real("phid", 0.0, "rad/s", "pendulum velocity"),
        real("psi", 0.0, "rad", "arm angle"),
        real("psid", 0.0, "rad/s", "arm velocity"),
        real("yref", 0.0, "rad", "reference of the pendulum angle from the outer loop"),
    )
    outputs = (
        real("u", 0.0, "V", "motor voltage, clamped to +-u_max"),
        real("v", 0.0, "rad/s2", "linear-controller output: the requested phi acceleration"),
        real("tau", 0.0, "N.m", "IOFL torque before friction compensation"),
        real("singular", 0.0, "", "1 when the singularity guard limited the IOFL gain, else 0"),
        real("b1_hat", 0.0, "N.m.s/rad", "viscous arm friction compensated (the estimate with adapt_friction)"),
        real("c1_hat", 0.0, "N.m", "Coulomb arm friction compensated (the estimate with adapt_friction)"),
    )

    def setup(self) -> None:
        p = self.p
        self.model = PendubotParameters.from_mapping(p)
        self.model.check()
        eps = p["eps"]
        self.k_phi = 1.0 / (eps * eps)
        self.k_phid = 2.0 / eps
        self.b1 = p["b1"] if p["friction_compensation"] else 0.0
        self.c1 = p["c1"] if p["friction_compensation"] else 0.0
        self.adapt = p["adapt_friction"] and p["friction_compensation"]
        if self.adapt:
            self._torques: deque = deque()           # the last adapt_delay torques, oldest first
            self._p = (p["adapt_p0"], 0.0, p["adapt_p0"])
            r = p["adapt_range"]
            self._bounds = ((1.0 - r) * self.b1, (1.0 + r) * self.b1, (1.0 - r) * self.c1, (1.0 + r) * self.c1)
            self._prev: tuple | None = None          # (phi, phid, psi, psid) of the previous tick
            self._u_prev = (0.0, 0.0)                # the voltages of the two previous ticks (u_(k-2), u_(k-1))
            self._moving = 0                         # ticks the arm has moved in one direction
            self._pending: deque = deque()           # rows waiting for adapt_hold more ticks of motion

    def torque(self, phi: float, phid: float, psi: float, psid: float, v: float) -> tuple[float, bool]:
        """IOFL torque (N m) that makes ``phi_dd = v``, and whether the singularity guard acted."""
        m = self.model
        lf2h, lglfh, c = lie_terms(m, phi, phid, psi, psid)
        cos_min = self.p["cos_min"]
        singular = abs(c) < cos_min
        if singular:
            a = m.J1 * m.J2 - (m.J * c) ** 2
            lglfh = -m.J * math.copysign(cos_min, c) / a
        return (v - lf2h) / lglfh, singular

    def advance(self, tick: int, u) -> tuple:
        phi, phid, psi, psid, yref = u
        v = -self.k_phi * (phi - yref) - self.k_phid * phid
        tau, singular = self.torque(phi, phid, psi, psid, v)
        if self.adapt:
            self.adapt_step(phi, phid, psi, psid, singular)
        friction = arm_friction(self.b1, self.c1, psid)
        u_max = self.p["u_max"]
        volts = clamp_voltage((tau + friction) / self.model.b, u_max)
        if self.adapt:
            self._u_prev = (self._u_prev[1], volts)
        self.y = (volts, v, tau, 1.0 if singular else 0.0, self.b1, self.c1)
        return self.y

    def adapt_step(self, phi: float, phid: float, psi: float, psid: float, singular: bool) -> None:
        """One tick of the friction estimate: a new row of the arm equation at the previous tick, and the
        update by the row ``adapt_hold`` ticks older once the arm has kept moving since."""
        p = self.p
        m = self.model
        self._torques.append(m.b * 0.5 * (self._u_prev[0] + self._u_prev[1]))
        if len(self._torques) <= p["adapt_delay"]:
            return
        torque_f = self._torques.popleft()
        prev = self._prev
        self._prev = (phi, phid, psi, psid)
        if prev is None:
            return
        psid_mid = 0.5 * (psid + prev[3])
        if singular or abs(psid_mid) < p["adapt_v_dead"] or sign(psid) != sign(prev[3]):
            self._moving = 0
            self._pending.clear()
            return
        self._moving += 1
        if self._moving <= p["adapt_hold"]:
            return
        psi_dd = (psid - prev[3]) / (self.n_ticks * BASE_STEP)
        y = torque_f - arm_torque(m, prev[0], 0.5 * (phid + prev[1]), prev[2], psid_mid, psi_dd)
        self._pending.append((psid_mid, sign(psid_mid), y))
        if len(self._pending) <= p["adapt_hold"]:
            return
        x1, x2, y = self._pending.popleft()
        p11, p12, p22 = self._p
        b1, c1, p11, p12, p22 = rls_friction_update(self.b1, self.c1, p11, p12, p22, x1, x2, y,
                                                    p["adapt_forgetting"])
        trace = p11 + p22
        if trace > 2.0 * p["adapt_p0"]:
            scale = 2.0 * p["adapt_p0"] / trace
            p11, p12, p22 = p11 * scale, p12 * scale, p22 * scale
        self._p = (p11, p12, p22)
        lo_b, hi_b, lo_c, hi_c = self._bounds
        self.b1 = min(max(b1, lo_b), hi_b)
        self.c1 = min(max(c1, lo_c), hi_c)
