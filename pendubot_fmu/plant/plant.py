"""The Pendubot plant block (eqs. 2.1 / 2.3-2.5, Tables 2.1 and 5.1).

Arm friction ``b1 psid + c1 sign(psid)`` is modelled with stiction: when the
arm velocity is exactly zero at the start of an integration sub-step, the arm
stays stuck (``psid = 0``, ``psi_dd = 0``) as long as the torque needed to
hold it does not exceed ``c1``; otherwise it breaks away in the direction of
that torque. A sliding arm whose velocity crosses zero inside a sub-step is
stopped at zero, so the next sub-step decides stick or slip again. This
avoids the chattering of a plain ``sign`` in a fixed-step integrator.
Each sub-step is one classical RK4 step with the friction mode frozen.
"""

from __future__ import annotations

import math
import random

from ..blocks import BASE_STEP, Block, ParameterError, Var, real
from ..model import FRICTION_PARAMETERS, MODEL_PARAMETERS, NON_NEGATIVE, POSITIVE, PendubotParameters, dynamics, sign
from .encoder import RIG_DAC_BITS, RIG_ENCODER_BITS, RIG_U_MAX, counts_to_angles, dac_code, dac_volts, encoder_counts

#: Most RK4 sub-steps per step. One sub-step costs about 2.6 us (measured on the 2-core build machine
#: under load, benchmarks/cosim_speed.py's machine), so 1000 take 2.6 ms: about half of the 5 ms base
#: period, the budget of one plant doStep in a real-time run. Physically, 1000 sub-steps of a 5 ms step
#: are 5 us, far below the rig's fastest time constant (the arm's b1 / J1, tens of ms).
MAX_SUBSTEPS = 1000


class Plant(Block):
    """Pendubot rig model: dynamics, stiction, actuator saturation, DAC, encoders, noise."""

    type_name = "plant"
    model_name = "PendubotPlant"
    description = "Pendubot two-link arm (report eq. 2.1) with friction, actuator and 14-bit encoders"
    feedthrough = False
    parameters = (
        MODEL_PARAMETERS
        + FRICTION_PARAMETERS
        + (
            real("c2", 0.0, "N.m", "Coulomb pendulum friction c2 (neglected by the controller)", **NON_NEGATIVE),
            real("phi0", 0.0, "rad", "initial pendulum angle (0 upright)"),
            real("phid0", 0.0, "rad/s", "initial pendulum velocity"),
            real("psi0", 0.0, "rad", "initial arm angle (0 upright)"),
            real("psid0", 0.0, "rad/s", "initial arm velocity"),
            Var("substeps", int, "", "RK4 sub-steps per step; also the time resolution of stick/slip events", 2, low=1, high=MAX_SUBSTEPS),
            Var("saturation", bool, "", "clamp the voltage to +-u_max", True),
            real("u_max", RIG_U_MAX, "V", "actuator limit", **POSITIVE),
            Var("dac_bits", int, "", "DAC resolution in bits over +-u_max (0: no quantisation)", RIG_DAC_BITS),
            Var("encoder_bits", int, "", "encoder resolution in bits per turn (report: 14)", RIG_ENCODER_BITS, low=4, high=30),
            real("noise_std", 0.0, "rad", "standard deviation of Gaussian noise added to both measured angles", **NON_NEGATIVE),
            Var("seed", int, "", "seed of the measurement-noise generator", 0),
        )
    )
    inputs = (
        real("u", 0.0, "V", "motor voltage command ubar"),
        real("tau_d", 0.0, "N.m", "disturbance torque on the pendulum coordinate (finger touch)", required=False),
        real("tau_arm", 0.0, "N.m", "disturbance torque on the arm coordinate, added to the motor's b*u", required=False),
    )
    outputs = (
        real("phi", 0.0, "rad", "pendulum angle (true state)"),
        real("phid", 0.0, "rad/s", "pendulum velocity (true state)"),
        real("psi", 0.0, "rad", "arm angle (true state)"),
        real("psid", 0.0, "rad/s", "arm velocity (true state)"),
        real("phi_meas", 0.0, "rad", "pendulum angle decoded from the encoders, in [-pi, pi)"),
        real("psi_meas", 0.0, "rad", "arm angle decoded from the encoders, in [-pi, pi)"),
        real("u_applied", 0.0, "V", "voltage reaching the motor after saturation and DAC"),
        Var("enc_a", int, "", "arm encoder count GetA (0: arm down)", 0),
        Var("enc_b", int, "", "relative encoder count GetB (0: links aligned)", 0),
    )

    def setup(self) -> None:
        p = self.p
        self.model = PendubotParameters.from_mapping(p)
        self.model.check()
        if not (p["dac_bits"] == 0 or 2 <= p["dac_bits"] <= 24):
            raise ParameterError("dac_bits", f"must be 0 or in [2, 24] (got {p['dac_bits']})")
        m = self.model
        self._constants = (p["c1"], p["c2"], m.J, m.J2, m.g1, m.g2)
        self._acc = dynamics(m, p["b1"], p["c2"])
        self.x = (p["phi0"], p["phid0"], p["psi0"], p["psid0"])
        self._rng = random.Random(p["seed"])
        self.y = self._measure(0.0)

    @property
    def state(self) -> tuple[float, float, float, float]:
        """Current state ``(phi, phid, psi, psid)``."""
        return self.x

    def actuate(self, volts: float) -> float:
        """Voltage reaching the motor for a command ``volts`` (saturation, then DAC quantisation)."""
        p = self.p
        u_max = p["u_max"]
        if p["saturation"]:
            volts = min(max(volts, -u_max), u_max)
        if p["dac_bits"]:
            code = dac_code(volts, p["dac_bits"], u_max, clip=p["saturation"])
            volts = dac_volts(code, p["dac_bits"], u_max)
        return volts

    def advance(self, tick: int, u) -> tuple:
        volts = self.actuate(u[0])
        tau_d = u[1]
        torque = self.model.b * volts + u[2]
        nsub = self.p["substeps"]
        h = self.n_ticks * BASE_STEP / nsub
        x = self.x
        for _ in range(nsub):
            x = self._substep(x, torque, tau_d, h)
        self.x = x
        self.y = self._measure(volts)
        return self.y

    def _measure(self, volts: float) -> tuple:
        phi, phid, psi, psid = self.x
        bits = self.p["encoder_bits"]
        sigma = self.p["noise_std"]
        if sigma > 0.0:
            gauss = self._rng.gauss
            count_a, count_b = encoder_counts(phi + gauss(0.0, sigma), psi + gauss(0.0, sigma), bits)
        else:
            count_a, count_b = encoder_counts(phi, psi, bits)
        phi_m, psi_m = counts_to_angles(count_a, count_b, bits)
        return (phi, phid, psi, psid, phi_m, psi_m, volts, count_a, count_b)

    def _substep(self, x, torque: float, tau_d: float, h: float):
        """One RK4 sub-step of length ``h`` with the friction mode decided at its start."""
        c1, c2, J, J2, g1, g2 = self._constants
        sin, cos = math.sin, math.cos
        phi, phid, psi, psid = x

        if c1 > 0.0 and psid == 0.0:
            phi_dd = (tau_d - c2 * sign(phid) + g2 * sin(phi)) / J2
            hold = torque + g1 * sin(psi) - J * sin(psi - phi) * phid * phid - J * cos(psi - phi) * phi_dd
            if abs(hold) <= c1:
                return self._stuck_substep(x, tau_d, h)
            coulomb = math.copysign(c1, hold)
        else:
            coulomb = math.copysign(c1, psid)
        acc = self._acc
        arm = torque - coulomb

        hh = 0.5 * h
        k1a, k1b = acc(phi, phid, psi, psid, arm, tau_d)
        phid2, psid2 = phid + hh * k1a, psid + hh * k1b
        k2a, k2b = acc(phi + hh * phid, phid2, psi + hh * psid, psid2, arm, tau_d)
        phid3, psid3 = phid + hh * k2a, psid + hh * k2b
        k3a, k3b = acc(phi + hh * phid2, phid3, psi + hh * psid2, psid3, arm, tau_d)
        phid4, psid4 = phid + h * k3a, psid + h * k3b
        k4a, k4b = acc(phi + h * phid3, phid4, psi + h * psid3, psid4, arm, tau_d)
        h6 = h / 6.0
        phi_n = phi + h6 * (phid + 2.0 * phid2 + 2.0 * phid3 + phid4)
        phid_n = phid + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
        psi_n = psi + h6 * (psid + 2.0 * psid2 + 2.0 * psid3 + psid4)
        psid_n = psid + h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
        if c1 > 0.0 and psid_n * coulomb < 0.0:
            psid_n = 0.0
        return (phi_n, phid_n, psi_n, psid_n)

    def _stuck_substep(self, x, tau_d: float, h: float):
        """RK4 sub-step of the pendulum alone while the arm is held by static friction."""
        c2 = self.p["c2"]
        J2, g2 = self.model.J2, self.model.g2
        phi, phid, psi, _ = x

        def acc(ph, phd):
            return (tau_d - c2 * sign(phd) + g2 * math.sin(ph)) / J2

        hh = 0.5 * h
        k1 = acc(phi, phid)
        v2 = phid + hh * k1
        k2 = acc(phi + hh * phid, v2)
        v3 = phid + hh * k2
        k3 = acc(phi + hh * v2, v3)
        v4 = phid + h * k3
        k4 = acc(phi + h * v3, v4)
        return (phi + h / 6.0 * (phid + 2.0 * v2 + 2.0 * v3 + v4), phid + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), psi, 0.0)
