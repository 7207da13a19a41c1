"""Constrained MPC: a sequence of lambda moves, |lambda| <= lambda_max and |psi| <= psi_max, solved as a QP.

The report's future work (6.7.1): constraints in the optimisation and a sequence of
inputs instead of one piecewise-constant ``yref``. The prediction model is the reduced
internal dynamics (3.4) of MPC-1/2 with the weights of Table 5.6; the horizon is cut
into ``n_moves`` equal moves, the first of which is applied.

The arm angle is not a state of (3.4), but in quasi-steady state (``phi = yref``) it
is ``psi = yref + asin(eta1 / J)`` exactly (eq. 3.3). Two things move it:

* the slow drift of ``eta1``, which (3.4) predicts;
* a jump at every change of ``yref``: while the inner loop moves ``phi``, the momentum
  ``eta2`` is kept, so ``J cos(psi - phi) d psi = -J2 d phi`` and ``eta1 / J`` drops by
  ``(cos(psi - phi) + J2 / J) d yref`` (the non-minimum-phase dip), which (3.4) ignores.

With ``c0 = cos(psi0 - phi0)`` at the measured angles, ``yref ~ lambda`` and
``sin(psi_max - y) ~ sin(psi_max) - y cos(psi_max)``, the bound ``|psi_k| <= psi_max`` at
every prediction step ``k`` becomes the linear constraint::

    |eta1_k / J + (cos(psi_max) - c0 - J2/J) lambda_{p(k)} + (c0 + J2/J) phi0| <= sin(psi_max)

It keeps the arm away from the IOFL singularity at ``|psi - phi| = pi/2``. It is softened
by one slack variable with an exact (linear) and a quadratic penalty, so the QP stays
feasible when the bound cannot be met; the ``lambda`` bounds are hard. With
``delay = 1`` the bound is linearised at the measured angles while ``eta`` is predicted
one period ahead.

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

from ..blocks import ParameterError, Var, real
from ..model import POSITIVE
from .mpc import MPC_OUTPUTS, MPCBase
from .prediction import LinearPredictor

log = logging.getLogger(__name__)


#: OSQP work allowed per second of the period, in iterations x nonzeros of the constraint matrix. One
#: ADMM iteration costs about 3.9 ns per nonzero (measured with every iteration used, eps = 1e-15, for
#: 100 to 2000 prediction steps, on the 2-core build machine under load): 2.5e8 per second keeps one call
#: within its period. The default problem (10 moves, 100 steps) has 1311 nonzeros, so a 5 ms period
#: allows 953 iterations; the default budget is 800 (the arm_bound_cmpc run needs at most 800 for the
#: same result as with 4000: |psi| peaks at 1.192 rad against 1.194 rad).
OSQP_WORK_PER_SECOND = 2.5e8
#: Most lambda moves (QP unknowns). The dense constraint rows rebuilt at every call grow with it.
MAX_MOVES = 200

_DEFAULTS = {
    "max_iter": (
        800,
        f"OSQP iteration budget per call; max_iter x nonzeros of the constraint matrix (about "
        f"horizon / h_pred x (n_moves + 3)) at most {OSQP_WORK_PER_SECOND:g} per second of the period",
    ),
    "horizon": (1.0, "prediction horizon T (s); at least n_moves * period"),
    "h_pred": (0.01, "prediction step (s); the arm bound is checked at every step"),
}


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
        dataclasses.replace(v, default=_DEFAULTS[v.name][0], description=_DEFAULTS[v.name][1]) if v.name in _DEFAULTS else v
        for v in MPCBase.mpc_parameters(
            1.0,
            extra=(
                Var("n_moves", int, "", "number of lambda moves over the horizon", 10, low=1, high=MAX_MOVES),
                real("psi_max", 1.2, "rad", "bound on |psi| over the prediction", low=0.0, high=math.pi / 2, low_open=True),
                real(
                    "slack_weight",
                    1e3,
                    "",
                    "linear and quadratic penalty on the psi bound's slack (objective scaled to a unit lambda Hessian)",
                    **POSITIVE,
                ),
            ),
        )
        if v.name not in ("solver", "alpha", "tol")
    )
    predictor: LinearPredictor

    def setup(self) -> None:
        self.n_lambda = self.p["n_moves"]
        super().setup()

    def build(self) -> None:
        p = self.p
        A, B = self.design_model()
        pred = LinearPredictor(A, B, self.Q, self.P, self.R, self.horizon, p["h_pred"], self.n_lambda, p["integrator"])
        self.predictor = pred
        n = self.n_lambda
        steps = pred.n_steps
        # The objective is scaled so that the largest diagonal entry of the lambda block is 1:
        # the same minimiser, a better-conditioned problem for the ADMM solver.
        self._scale = 1.0 / float(np.max(np.diag(pred.H)))
        rho = p["slack_weight"]
        hessian = np.zeros((n + 1, n + 1))
        hessian[:n, :n] = pred.H * self._scale
        hessian[n, n] = rho
        J = self.model.J
        self._eta1_rows = pred.L_steps[:, 0, :] / J  # eta1_k / J: lambda part ...
        self._eta1_free = pred.M_steps[:, 0, :] / J  # ... and eta0 part
        #: ``onehot[k, j] = 1`` when move ``j`` acts on prediction step ``k`` (shape ``(steps, n_moves)``)
        self.onehot = np.zeros((steps, n))
        self.onehot[np.arange(steps), pred.pieces] = 1.0
        causal = np.arange(n)[None, :] <= np.asarray(pred.pieces)[:, None]
        pattern = np.vstack([np.hstack([causal, np.ones((steps, 1))])] * 2 + [np.eye(n + 1)])
        self._A = sparse.csc_matrix(pattern.astype(float))
        self._A_rows = self._A.indices
        self._A_cols = np.repeat(np.arange(n + 1), np.diff(self._A.indptr))
        self._steps = steps
        self._lmax = p["lambda_max"]
        self._qp = osqp.OSQP()
        self._qp.setup(
            P=sparse.csc_matrix(np.triu(hessian)),
            q=np.zeros(n + 1),
            A=self._A,
            l=np.full(pattern.shape[0], -np.inf),
            u=np.full(pattern.shape[0], np.inf),
            verbose=False,
            warm_starting=True,
            polishing=True,
            eps_abs=1e-7,
            eps_rel=1e-7,
            max_iter=p["max_iter"],
        )
        self._rho = rho

    def check_budget(self) -> None:
        work = self.p["max_iter"] * self._A.nnz
        allowed = OSQP_WORK_PER_SECOND * self.h_sub
        if work > allowed:
            raise ParameterError(
                "max_iter",
                f"max_iter x constraint nonzeros = {self.p['max_iter']} x {self._A.nnz} "
                f"= {work:.4g} must be <= {allowed:.4g} for a {self.h_sub:g} s period "
                f"(at most {int(allowed // self._A.nnz)} iterations)",
            )

    def arm_rows(self, phi0: float, psi0: float):
        """The linearised arm bound: ``lo_k <= rows_k @ lambda + free_k @ eta0 <= hi_k`` means ``|psi_k| <= psi_max``.

        Returns
        -------
        (rows, free, lo, hi) : arrays of shapes (steps, n), (steps, 2), (), ()
        """
        m = self.model
        a = self.p["psi_max"]
        c0 = max(math.cos(psi0 - phi0), 0.05)
        jump = c0 + m.J2 / m.J  # eta1 / J drops by this per unit step of yref
        rows = self._eta1_rows + (math.cos(a) - jump) * self.onehot
        offset = jump * phi0
        return rows, self._eta1_free, -math.sin(a) - offset, math.sin(a) - offset

    def solve(self, eta0, phi0: float = 0.0, psi0: float | None = None):
        """Optimal moves from the internal state ``eta0``, with the arm bound linearised at the
        measured angles ``phi0``, ``psi0`` (``psi0`` defaults to the arm angle implied by ``eta0``).

        Returns
        -------
        (lam, iterations, slack, status)
        """
        n = self.n_lambda
        eta0 = np.asarray(eta0, dtype=float)
        if psi0 is None:
            psi0 = phi0 + math.asin(max(min(eta0[0] / self.model.J, 1.0), -1.0))
        rows, free_rows, lo, hi = self.arm_rows(phi0, psi0)
        free = free_rows @ eta0
        steps = self._steps
        dense = np.vstack([np.hstack([rows, -np.ones((steps, 1))]), np.hstack([rows, np.ones((steps, 1))]), np.eye(n + 1)])
        inf = np.full(steps, np.inf)
        lower = np.concatenate([-inf, lo - free, np.full(n, -self._lmax), [0.0]])
        upper = np.concatenate([hi - free, inf, np.full(n, self._lmax), [np.inf]])
        q = np.concatenate([self.predictor.F @ eta0 * self._scale, [self._rho]])
        self._qp.update(q=q, l=lower, u=upper, Ax=dense[self._A_rows, self._A_cols])
        result = self._qp.solve(raise_error=False)
        info = result.info
        if info.status_val not in (1, 2):  # solved, solved inaccurate
            log.warning("%s: OSQP status %s; holding the previous moves", self.model_name, info.status)
            return self.lam, int(info.iter), float("nan"), int(info.status_val)
        z = result.x
        return [float(v) for v in z[:n]], int(info.iter), float(max(z[n], 0.0)), int(info.status_val)

    def advance(self, tick: int, u) -> tuple:
        x1, x2 = self.states(u[0], u[1], u[2], u[3])
        start = self.predict((x1, x2), self.applied) if self.p["delay"] else (x1, x2)
        lam, iterations, slack, status = self.solve(start, u[0], u[2])
        self.lam = lam
        applied = min(max(lam[0], -self._lmax), self._lmax)
        self.applied = applied
        self.y = (self.ff * math.asin(applied), applied, x1, x2, iterations, slack, status)
        return self.y
