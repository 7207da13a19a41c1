"""Linear full-state LQR about the upright: no IOFL, no cascade (the report's "linear controller", 6.7).

Eq. 2.1 linearised about the upright ``x = 0``, ``ubar = 0`` (frictionless: the arm friction
is cancelled by the compensation of eq. 2.2, the same law as the inner loop). The Jacobian
is taken of :func:`pendubot_fmu.model.dynamics` itself (the plant's equation, not a second
copy of it): ``B`` exactly (the accelerations are affine in the arm torque), ``A`` by central
differences, so ``x' = A x + B ubar`` with ``x = [phi, phid, psi, psid]``. The gains come from
:func:`control.lqr` (block at the 5 ms base step, ``discretization = "auto"``) or from
:func:`control.dlqr` on the zero-order-hold model at the block's period, with
``Q = diag(q_phi, q_phid, q_psi, q_psid)`` and ``R = r``. The law is
``ubar = -K x + (b1 psid + c1 sign(psid)) / b``, clamped to ``+-u_max``.
"""

from __future__ import annotations

import math

import control
import numpy as np

from ..blocks import BASE_STEP, Block, Var, real
from ..model import FRICTION_PARAMETERS, MODEL_PARAMETERS, NON_NEGATIVE, POSITIVE, PendubotParameters, arm_friction, dynamics
from .outer import DISCRETIZATION, STATE_INPUTS


def linearize_upright(p: PendubotParameters, step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Linearisation of eq. 2.1 (frictionless, :func:`~pendubot_fmu.model.dynamics`) about the upright.

    Parameters
    ----------
    p : PendubotParameters
        Model parameters (Table 2.1).
    step : float
        Central-difference step (rad, rad/s). The accelerations vanish at the upright, so the
        rounding error is relative to values of size ``step`` and the truncation error is
        ``O(step^2)``: about 1e-11 relative at 1e-6.

    Returns
    -------
    A : numpy.ndarray, shape (4, 4)
        State matrix for ``x = [phi, phid, psi, psid]`` (1/s, 1/s^2).
    B : numpy.ndarray, shape (4, 1)
        Input matrix for the motor voltage ``ubar`` (rad/s^2 per V).
    """
    acc = dynamics(p)

    def field(x: np.ndarray, arm_torque: float = 0.0) -> np.ndarray:
        phi_dd, psi_dd = acc(float(x[0]), float(x[1]), float(x[2]), float(x[3]), arm_torque, 0.0)
        return np.array([x[1], phi_dd, x[3], psi_dd])

    A = np.column_stack([(field(step * e) - field(-step * e)) / (2.0 * step) for e in np.eye(4)])
    B = (field(np.zeros(4), p.b) - field(np.zeros(4))).reshape(4, 1)
    return A, B


class FullStateLQR(Block):
    """Linear state feedback ``ubar = -K x`` on the 4-state linearisation, gains by LQR."""

    type_name = "lqr4"
    model_name = "PendubotFullStateLQR"
    description = "Linear full-state LQR on the 4-state linearisation of eq. 2.1 about the upright (no IOFL, no cascade)"
    feedthrough = True
    parameters = (
        MODEL_PARAMETERS
        + FRICTION_PARAMETERS
        + (
            real("q_phi", 100.0, "1/rad2", "Q[0,0], weight of phi", **NON_NEGATIVE),
            real("q_phid", 1.0, "s2/rad2", "Q[1,1], weight of phid", **NON_NEGATIVE),
            real("q_psi", 10.0, "1/rad2", "Q[2,2], weight of psi", **NON_NEGATIVE),
            real("q_psid", 1.0, "s2/rad2", "Q[3,3], weight of psid", **NON_NEGATIVE),
            real("r", 1.0, "1/V2", "R, weight of the voltage", **POSITIVE),
            DISCRETIZATION,
            Var("friction_compensation", bool, "", "add (b1 psid + c1 sign(psid)) / b (eq. 2.2)", True),
            real("u_max", 5.0, "V", "voltage clamp", **POSITIVE),
        )
    )
    inputs = STATE_INPUTS
    outputs = (
        real("u", 0.0, "V", "motor voltage, clamped to +-u_max"),
        real("u_lqr", 0.0, "V", "the linear law -K x before friction compensation and clamp"),
    )

    def setup(self) -> None:
        p = self.p
        self.model = PendubotParameters.from_mapping(p)
        self.model.check()
        A, B = linearize_upright(self.model)
        Q = np.diag([p["q_phi"], p["q_phid"], p["q_psi"], p["q_psid"]])
        R = np.array([[p["r"]]])
        mode = p["discretization"]
        period = self.n_ticks * BASE_STEP
        if mode == "discrete" or (mode == "auto" and self.n_ticks > 1):
            sysd = control.c2d(control.ss(A, B, np.eye(4), np.zeros((4, 1))), period, method="zoh")
            K, _, poles = control.dlqr(sysd.A, sysd.B, Q, R)
        else:
            K, _, poles = control.lqr(A, B, Q, R)
        self.K = np.asarray(K, dtype=float).ravel()
        self.poles = np.asarray(poles)
        self._k = self.K.tolist()
        comp = p["friction_compensation"]
        self._b1 = p["b1"] if comp else 0.0
        self._c1 = p["c1"] if comp else 0.0

    def advance(self, tick: int, u) -> tuple:
        k0, k1, k2, k3 = self._k
        phi, phid, psi, psid = u
        u_lqr = -(k0 * phi + k1 * phid + k2 * psi + k3 * psid)
        volts = u_lqr + arm_friction(self._b1, self._c1, psid) / self.model.b
        u_max = self.p["u_max"]
        volts = min(max(volts, -u_max), u_max)
        if not math.isfinite(volts):
            raise ValueError(f"lqr4: non-finite voltage from state {list(u)}")
        self.y = (volts, u_lqr)
        return self.y
