"""Constrained MPC: a sequence of lambda moves, |lambda| <= lambda_max and |psi| <= psi_max, solved as a QP.

The report's future work (6.7.1): constraints in the optimisation and a sequence of
inputs instead of one piecewise-constant ``yref``. The prediction model is the reduced
internal dynamics (3.4) of MPC-1/2 with the weights of Table 5.6; the horizon is cut
into ``n_moves`` equal moves, the first of which is applied.

The arm angle is not a state of (3.4): with ``phi = yref`` it is
``psi = asin(lambda) + asin(eta1 / J)``. The bound ``|psi| <= psi_max`` (which keeps the
arm away from the IOFL singularity at ``|psi| = pi/2``) is imposed at every prediction
step through secant bounds of both arcsines, ``asin(x) <= x * t / sin(t)`` for
``|x| <= sin(t)``: ``|(psi_max / sin(psi_max)) eta1 / J + (asin(lambda_max) / lambda_max) lambda| <= psi_max``.
It is exact for ``lambda = 0`` at the bound and conservative otherwise, and it sees the
jump of the arm that a change of ``yref`` causes (the non-minimum-phase dip). It is
softened by one slack variable with an exact (linear) and a quadratic penalty, so the QP
stays feasible when the bound cannot be met; the ``lambda`` bounds are hard.

The QP is solved by OSQP; its matrices are built once and only the linear term and
the bounds change from call to call (warm-started).
"""
from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import osqp
from scipy import sparse

from ..blocks import Var, real
from ..model import POSITIVE
from .mpc import MPC_OUTPUTS, MPCBase, LinearPredictor

log = logging.getLogger(__name__)


class ConstrainedMPC(MPCBase):
    """Constrained linear MPC on (psi, eta2) with a QP (OSQP)."""

    type_name = "cmpc"
    model_name = "PendubotConstrainedMPC"
    description = "Outer loop constrained MPC: n_moves lambda moves, |lambda| <= lambda_max, |psi| <= psi_max (QP, OSQP)"
    outputs = MPC_OUTPUTS[:4] + (
        Var("iterations", int, "", "OSQP iterations of the last solve", 0),
        real("slack", 0.0, "rad", "amount by which the solution exceeds psi_max in the prediction (0 when met)"),
        Var("status", int, "", "OSQP status value of the last solve (1: solved)", 0),
    )
    parameters = tuple(
        dataclasses.replace(v, default=4000, description="OSQP iteration budget per call") if v.name == "max_iter" else v
        for v in MPCBase.mpc_parameters(1.0, extra=(
        Var("n_moves", int, "", "number of lambda moves over the horizon", 10, low=1),
        real("psi_max", 1.2, "rad", "bound on |psi| over the prediction", low=0.0, high=math.pi / 2, low_open=True),
        real("slack_weight", 1e3, "", "linear and quadratic penalty on the psi bound's slack (objective scaled to a unit "
                                      "lambda Hessian)", **POSITIVE),
        )) if v.name not in ("solver", "alpha", "tol"))

    def setup(self) -> None:
        self.n_lambda = self.p["n_moves"]
        super().setup()

    def build(self) -> None:
        p = self.p
        A, B = self.design_model()
        pred = LinearPredictor(A, B, self.Q, self.P, self.R, self.horizon, p["h_pred"], self.n_lambda,
                               p["integrator"])
        self.predictor = pred
        n = self.n_lambda
        # The objective is scaled so that the largest diagonal entry of the lambda block is 1:
        # the same minimiser, a better-conditioned problem for the ADMM solver.
        self._scale = 1.0 / float(np.max(np.diag(pred.H)))
        rho = p["slack_weight"]
        hessian = np.zeros((n + 1, n + 1))
        hessian[:n, :n] = pred.H * self._scale
        hessian[n, n] = rho
        psi_max, lmax = p["psi_max"], p["lambda_max"]
        arm = psi_max / math.sin(psi_max) / self.model.J     # secant of asin(eta1 / J)
        tilt = math.asin(lmax) / lmax                        # secant of asin(lambda)
        psi_rows = arm * pred.L_steps[:, 0, :]               # d psi_k / d lambda ...
        psi_rows[np.arange(pred.n_steps), pred.pieces] += tilt   # ... including the move acting at step k
        self._psi_free = arm * pred.M_steps[:, 0, :]         # d psi_k / d eta0
        steps = psi_rows.shape[0]
        rows = np.vstack([
            np.hstack([psi_rows, -np.ones((steps, 1))]),     # psi_k - s <= psi_max
            np.hstack([psi_rows, np.ones((steps, 1))]),      # psi_k + s >= -psi_max
            np.eye(n + 1),                                   # |lambda_i| <= lambda_max, s >= 0
        ])
        self._steps = steps
        self._lmax = p["lambda_max"]
        self._qp = osqp.OSQP()
        self._qp.setup(P=sparse.csc_matrix(np.triu(hessian)), q=np.zeros(n + 1), A=sparse.csc_matrix(rows),
                       l=np.full(rows.shape[0], -np.inf), u=np.full(rows.shape[0], np.inf),
                       verbose=False, warm_starting=True, polishing=True, eps_abs=1e-7, eps_rel=1e-7,
                       max_iter=p["max_iter"])
        self._rho = rho

    def solve(self, x0):
        n = self.n_lambda
        x0 = np.asarray(x0, dtype=float)
        psi_max = self.p["psi_max"]
        free = self._psi_free @ x0
        inf = np.full(self._steps, np.inf)
        lower = np.concatenate([-inf, -psi_max - free, np.full(n, -self._lmax), [0.0]])
        upper = np.concatenate([psi_max - free, inf, np.full(n, self._lmax), [np.inf]])
        q = np.concatenate([self.predictor.F @ x0 * self._scale, [self._rho]])
        self._qp.update(q=q, l=lower, u=upper)
        result = self._qp.solve(raise_error=False)
        info = result.info
        if info.status_val not in (1, 2):          # solved, solved inaccurate
            log.warning("%s: OSQP status %s; holding the previous moves", self.model_name, info.status)
            return self.lam, int(info.iter), float("nan"), int(info.status_val)
        z = result.x
        return [float(v) for v in z[:n]], int(info.iter), float(max(z[n], 0.0)), int(info.status_val)

    def step(self, tick: int, n_ticks: int, u) -> tuple:
        self.check_step(n_ticks)
        x1, x2 = self.states(u[0], u[1], u[2], u[3])
        start = self.predict((x1, x2), self.applied) if self.p["delay"] else (x1, x2)
        lam, iterations, slack, status = self.solve(start)
        self.lam = lam
        applied = min(max(lam[0], -self._lmax), self._lmax)
        self.applied = applied
        self.y = (self.ff * math.asin(applied), applied, x1, x2, iterations, slack, status)
        return self.y
