"""Inner loop: input-output feedback linearisation of ``y = phi`` plus a linear PD.

* Linear controller, eq. 5.1: ``v = -(phi - yref)/eps^2 - 2 phid/eps`` (double pole at -1/eps).
* IOFL, eq. 3.1 with docs/report_notes.md item 2: ``tau = (v - Lf2h) / LgLfh`` with
  ``Lf2h = -J1 alpha - J cos(psi-phi) beta`` and ``LgLfh = -J cos(psi-phi)/a``.
* Friction compensation, eq. 2.2: ``ubar = (tau + b1 psid + c1 sign(psid)) / b``.
* The voltage is clamped to +-u_max (a NaN, which the input guard keeps out, would give 0 V).

Singularity ``cos(psi - phi) = 0``: ``LgLfh`` vanishes there and the exact law
needs infinite torque. The block divides by ``-J c_eff / a`` with
``|c_eff| = max(|cos(psi - phi)|, cos_min)`` and the sign of ``cos(psi - phi)``
(positive at exactly 0), so the torque stays finite and the voltage then
saturates; the output ``singular`` is 1 whenever the floor is active. Outside
the band ``|cos(psi - phi)| < cos_min`` the law is exact.
"""
from __future__ import annotations

import math

from ..blocks import Block, Var, real
from ..model import (FRICTION_PARAMETERS, MODEL_PARAMETERS, POSITIVE, PendubotParameters, arm_friction, clamp_voltage,
                     lie_terms)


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
        friction = arm_friction(self.b1, self.c1, psid)
        u_max = self.p["u_max"]
        volts = clamp_voltage((tau + friction) / self.model.b, u_max)
        self.y = (volts, v, tau, 1.0 if singular else 0.0)
        return self.y
