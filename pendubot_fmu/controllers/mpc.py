"""Predictive outer loops: MPC-1, MPC-2 (report 3.4.3, 5.4) and the nonlinear MPC (Appendix A.2).

Problem 3.9 on the reduced internal dynamics (3.4), ``eta' = A eta + B lambda`` with
``A = [[0, 1], [0, 0]]``, ``B = [0, g2]``, is discretised as in section 5.4.1: the
horizon ``T`` is cut into ``N = T / h_pred`` prediction steps (Euler or RK4), ``lambda``
is piecewise constant on ``n_lambda`` equal pieces, and the cost is::

    J(lambda) = 1/2 eta_N' P eta_N + 1/2 sum_k h_pred (eta_{k+1}' Q eta_{k+1} + R lambda_{p(k)}^2)

Its gradient is computed from the integrated sensitivities ``d eta_k / d lambda``
(:meth:`LinearPredictor.gradient_by_integration` is the report's loop, with the
corrections of docs/report_notes.md item 9: the terminal term uses ``p22``, not ``q22``, and carries
no ``R lambda`` term). Because the sensitivities of this linear problem do not depend
on ``lambda`` or on the initial state, the same integration run once at initialisation
gives the gradient in closed form, ``g = H lambda + F eta0``, which is what the
quasi-Newton solver evaluates on line (an exactly equal, much cheaper gradient).

The solver is the report's quasi-Newton method: ``H0 = I``, search direction
``s = -H g``, step ``alpha s`` (halved while the cost does not decrease), symmetric
rank-one update of eq. 5.9, warm start from the previous solution, and an iteration
budget per call that bounds the work even without convergence. ``solver = "exact"``
solves ``H lambda = -F eta0`` instead (the linear-quadratic optimum).

The report's MPC-2 as implemented (``gradient = "report"``, sections 6.6-6.7: "the
applied lambda is not affected by the final point penalization matrix, hence only the
Q-matrix affect lambda"): the report's loop integrates one pair of sensitivities, those
of the lambda piece acting at the step, restarted at zero when the next piece starts.
So the gradient of piece ``p`` collects only the stage terms of its own interval, and the
terminal term (with ``P``) enters only the last piece's gradient. That map,
``g = Hg lambda + Fg eta0``, is not the gradient of ``J`` (``Hg`` is block-triangular, not
symmetric); the quasi-Newton iteration then takes the report's fixed step ``alpha s``
without the cost check, and ``solver = "exact"`` returns its root. For one lambda
(MPC-1) both structures are the same.

Step 0: the prediction starts from the state at the moment the result is applied:
the current state, or, with ``delay = 1``, the state one sub-sampling period ahead
predicted with the ``lambda`` applied meanwhile (docs/report_notes.md item 12).
"""
from __future__ import annotations

import dataclasses
import math
from abc import abstractmethod

import control
import numpy as np

from ..blocks import BASE_STEP, Block, ParameterError, Var, real
from ..model import MODEL_PARAMETERS, POSITIVE, PendubotParameters, internal_states
from . import design
from .outer import OUTER_OUTPUTS, SATURATION_PARAMETERS, STATE_INPUTS, WEIGHT_PARAMETERS

MPC_WEIGHT_PARAMETERS = WEIGHT_PARAMETERS + (
    Var("terminal", str, "", "terminal weight P: 'riccati' (continuous ARE, eq. 3.10) or 'explicit' (p11, p12, p22)",
        "riccati", choices=("riccati", "explicit")),
    real("p11", 0.0, "", "P[0,0] when terminal = 'explicit'"),
    real("p12", 0.0, "", "P[0,1] = P[1,0] when terminal = 'explicit'"),
    real("p22", 0.0, "", "P[1,1] when terminal = 'explicit'"),
)

#: Most prediction steps ``horizon / h_pred``. Initialisation integrates the sensitivities once per step
#: (about 5 us each: 10 ms for 2000) and keeps 2000 x 2 x (2 + n_lambda) doubles; the nonlinear MPC and the
#: constrained MPC work per step on every call, bounded below. The report's longest prediction is
#: 2 x 0.6 s / 5 ms = 240 steps.
MAX_PREDICTION_STEPS = 2000
#: Linear MPC (MPC-1, MPC-2): most quasi-Newton iterations per 5 ms tick of the period. One MPC-2
#: iteration costs about 4.8 us (two lambdas; MPC-1 about 0.6 us), measured with every iteration used
#: (tol = 1e-300) on the 2-core build machine under load: 500 iterations take 2.4 ms, half of one tick.
LINEAR_ITERATIONS_PER_TICK = 500
#: Nonlinear MPC: most ``max_iter * horizon / h_pred`` per second of the period. One iteration costs
#: about 40 us per prediction step (gradient with sensitivities plus the line-search costs, RK4), measured
#: like the above: 25000 per second fills the period. The shipped nlmpc scenarios use 8000 per 0.4 s and
#: 14400 per 0.6 s.
NLMPC_WORK_PER_SECOND = 25_000
#: Static cap on every ``max_iter`` (the per-period rules of each block are tighter).
MAX_ITER = 1_000_000

HORIZON_PARAMETERS = (
    real("horizon", 0.0, "s", "prediction horizon T; 0 selects n_lambda * period (MPC-1: h_sub, MPC-2: 2 h_sub)",
         low=0.0),
    real("h_pred", BASE_STEP, "s", f"prediction step; horizon / h_pred at most {MAX_PREDICTION_STEPS} steps",
         low=0.0, low_open=True),
    Var("integrator", str, "", "prediction integrator (section 5.4.2)", "euler", choices=("euler", "rk4")),
    Var("solver", str, "", "'quasi-newton' (section 5.4.1) or 'exact' (closed-form optimum)", "quasi-newton",
        choices=("quasi-newton", "exact")),
    Var("max_iter", int, "", f"iteration budget per call (report: 20 per 5 ms, 175 per 25 ms); at most "
                             f"{LINEAR_ITERATIONS_PER_TICK} per 5 ms of the period", 20, low=1, high=MAX_ITER),
    real("tol", 1e-12, "", "stop when the gradient norm is below this (>= 1e-15: the rounding of the gradient)",
         low=1e-15),
    Var("delay", int, "", "1 when the result is applied one period later (set by the master from the node)", 0,
        low=0, high=1),
)

FFGAIN_PARAMETERS = (
    real("ffgain", 1.0, "", "feed-forward gain on yref (eq. 5.16); 0 computes it from eps and the period", low=0.0),
    real("eps", 0.05, "s", "inner-loop eps used by eq. 5.16 when ffgain = 0", **POSITIVE),
)

MPC_OUTPUTS: tuple[Var, ...] = OUTER_OUTPUTS + (
    Var("iterations", int, "", "quasi-Newton iterations used by the last solve", 0),
    real("grad_norm", 0.0, "", "gradient norm at the returned solution"),
)


def step_matrices(A: np.ndarray, B: np.ndarray, h: float, integrator: str) -> tuple[np.ndarray, np.ndarray]:
    """One prediction step ``x+ = Phi x + Gamma u`` of ``x' = A x + B u`` with ``u`` held over ``h``.

    Euler gives ``Phi = I + h A``, ``Gamma = h B``; RK4 gives the fourth-order Taylor
    polynomials of the exact (zero-order-hold) map.
    """
    n = A.shape[0]
    eye = np.eye(n)
    if integrator == "euler":
        return eye + h * A, h * B
    ha = h * A
    phi = eye + ha + ha @ ha / 2 + ha @ ha @ ha / 6 + ha @ ha @ ha @ ha / 24
    gamma = h * (eye + ha / 2 + ha @ ha / 6 + ha @ ha @ ha / 24) @ B
    return phi, gamma


def _pieces(n_steps: int, n_lambda: int) -> list[int]:
    """Index of the lambda piece acting on each prediction step."""
    return [k * n_lambda // n_steps for k in range(n_steps)]


class LinearPredictor:
    """The discretised linear-quadratic problem 3.9 and its gradient.

    After construction, ``M_steps[k]`` and ``L_steps[k]`` give the predicted state after
    step ``k + 1`` as ``M_steps[k] @ eta0 + L_steps[k] @ lambda``.

    Parameters
    ----------
    A, B : array_like
        Continuous model ``eta' = A eta + B lambda`` (2 states, 1 input).
    Q, P : array_like
        Stage and terminal weights (2x2).
    R : float
        Input weight.
    horizon, h_pred : float
        Horizon and prediction step (s); ``horizon / h_pred`` must be a whole
        multiple of ``n_lambda``.
    n_lambda : int
        Number of lambda pieces.
    integrator : {"euler", "rk4"}
        Prediction integrator.
    gradient : {"full", "report"}
        ``"full"``: the gradient of ``J``; ``"report"``: the report's per-piece sensitivities
        (see the module docstring). ``Hg, Fg`` hold the gradient map ``g = Hg lambda + Fg eta0``.
    """

    def __init__(self, A, B, Q, P, R: float, horizon: float, h_pred: float, n_lambda: int, integrator: str,
                 gradient: str = "full"):
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float).reshape(2, 1)
        self.Q = np.asarray(Q, dtype=float)
        self.P = np.asarray(P, dtype=float)
        self.R = float(R)
        self.h = h_pred
        self.n_steps = round(horizon / h_pred)
        self.n_lambda = n_lambda
        self.phi, self.gamma = step_matrices(self.A, self.B, h_pred, integrator)
        self.pieces = _pieces(self.n_steps, n_lambda)
        self.gradient_structure = gradient
        self.H, self.F, self.G = self._quadratic_form()
        self.Hg: np.ndarray
        self.Fg: np.ndarray
        self.Hg, self.Fg = (self.H, self.F) if gradient == "full" else self._report_gradient_map()

    def _quadratic_form(self):
        """``J = 1/2 l'Hl + l'F eta0 + 1/2 eta0'G eta0`` from one integration of the sensitivities."""
        n = self.n_lambda
        M = np.eye(2)                 # d eta_k / d eta0
        L = np.zeros((2, n))          # d eta_k / d lambda
        H = np.zeros((n, n))
        F = np.zeros((n, 2))
        G = np.zeros((2, 2))
        h = self.h
        self.M_steps = np.zeros((self.n_steps, 2, 2))
        self.L_steps = np.zeros((self.n_steps, 2, n))
        for k, piece in enumerate(self.pieces):
            M = self.phi @ M
            L = self.phi @ L
            L[:, piece] += self.gamma[:, 0]
            self.M_steps[k], self.L_steps[k] = M, L
            H += h * (L.T @ self.Q @ L)
            H[piece, piece] += h * self.R
            F += h * (L.T @ self.Q @ M)
            G += h * (M.T @ self.Q @ M)
        H += L.T @ self.P @ L
        F += L.T @ self.P @ M
        G += M.T @ self.P @ M
        return H, F, G

    def _report_gradient_map(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Hg, Fg)`` of the report's gradient: row ``i`` sees only the steps of piece ``i``
        (with the sensitivity of that piece) and, for the last piece, the terminal term."""
        n = self.n_lambda
        Hg = np.zeros((n, n))
        Fg = np.zeros((n, 2))
        h = self.h
        for k, piece in enumerate(self.pieces):
            own = self.L_steps[k][:, piece]
            Hg[piece] += h * (own @ self.Q @ self.L_steps[k])
            Hg[piece, piece] += h * self.R
            Fg[piece] += h * (own @ self.Q @ self.M_steps[k])
        last = self.pieces[-1]
        own = self.L_steps[-1][:, last]
        Hg[last] += own @ self.P @ self.L_steps[-1]
        Fg[last] += own @ self.P @ self.M_steps[-1]
        return Hg, Fg

    def cost(self, lam, eta0) -> float:
        """Cost of the piecewise-constant input ``lam`` from ``eta0``."""
        lam = np.asarray(lam, dtype=float)
        eta0 = np.asarray(eta0, dtype=float)
        return float(0.5 * lam @ self.H @ lam + lam @ self.F @ eta0 + 0.5 * eta0 @ self.G @ eta0)

    def gradient(self, lam, eta0) -> np.ndarray:
        """Gradient ``Hg lam + Fg eta0`` (equal to :meth:`gradient_by_integration`)."""
        return self.Hg @ np.asarray(lam, dtype=float) + self.Fg @ np.asarray(eta0, dtype=float)

    def gradient_by_integration(self, lam, eta0) -> np.ndarray:
        """The report's gradient loop (section 5.4.1, docs/report_notes.md item 9): integrate the
        state, the sensitivities and the gradient step by step, then add the terminal term. With
        the report's structure only the acting piece's sensitivity is integrated (restarted at
        zero when its piece starts) and only its gradient component accumulates."""
        lam = np.asarray(lam, dtype=float)
        eta = np.asarray(eta0, dtype=float).copy()
        sens = np.zeros((2, self.n_lambda))
        g = np.zeros(self.n_lambda)
        report = self.gradient_structure == "report"
        for piece in self.pieces:
            eta = self.phi @ eta + self.gamma[:, 0] * lam[piece]
            sens = self.phi @ sens
            sens[:, piece] += self.gamma[:, 0]
            if report:
                g[piece] += self.h * (sens[:, piece] @ self.Q @ eta)
            else:
                g += self.h * (sens.T @ self.Q @ eta)
            g[piece] += self.h * self.R * lam[piece]
        if report:
            last = self.pieces[-1]
            g[last] += sens[:, last] @ self.P @ eta
            return g
        return g + sens.T @ self.P @ eta

    def exact(self, eta0) -> np.ndarray:
        """The root of the gradient, ``-Hg^-1 Fg eta0`` (the minimiser of ``J`` for ``"full"``)."""
        return -np.linalg.solve(self.Hg, self.Fg @ np.asarray(eta0, dtype=float))

    def predict(self, eta0, lam: float, n_steps: int) -> tuple[float, float]:
        """State after ``n_steps`` prediction steps with ``lambda`` held at ``lam``."""
        e1, e2 = float(eta0[0]), float(eta0[1])
        (a, b), (c, d) = self.phi.tolist()
        g1, g2 = self.gamma[:, 0].tolist()
        for _ in range(n_steps):
            e1, e2 = a * e1 + b * e2 + g1 * lam, c * e1 + d * e2 + g2 * lam
        return e1, e2


def quasi_newton(grad, cost, lam0: list[float], alpha: float, max_iter: int, tol: float,
                 project=None, max_step: float = math.inf) -> tuple[list[float], int, float]:
    """The report's quasi-Newton method with the rank-one update of eq. 5.9.

    Parameters
    ----------
    grad, cost : callable
        ``grad(lam) -> list`` and ``cost(lam) -> float`` for a list of floats. ``cost = None``
        takes the fixed step ``alpha s`` without the cost check (the report's MPC-2, whose
        gradient is not the gradient of a cost).
    lam0 : list of float
        Starting point (warm start).
    alpha : float
        Step length along ``s = -H g``; halved (up to 20 times) while the cost does not decrease.
    max_iter : int
        Iteration budget.
    tol : float
        Stop when the gradient norm is at most ``tol``.
    project : callable, optional
        Maps an iterate into the feasible box.
    max_step : float
        Longest step (Euclidean norm) tried; a longer search direction is scaled down first,
        so that the halving line search explores the feasible box.

    Returns
    -------
    (lam, iterations, grad_norm)
    """
    n = len(lam0)
    if n == 1 and project is None and cost is not None:
        return _quasi_newton_1d(grad, cost, lam0[0], alpha, max_iter, tol)
    Hinv = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    lam = list(lam0)
    g = grad(lam)
    f = cost(lam) if cost is not None else 0.0
    it = 0
    gnorm = math.sqrt(sum(x * x for x in g))
    while it < max_iter and gnorm > tol:
        it += 1
        s = [-sum(Hinv[i][j] * g[j] for j in range(n)) for i in range(n)]
        s_norm = math.sqrt(sum(x * x for x in s))
        a = alpha if alpha * s_norm <= max_step else max_step / s_norm
        for _ in range(20):
            trial = [lam[i] + a * s[i] for i in range(n)]
            if project is not None:
                trial = project(trial)
            f_trial = cost(trial) if cost is not None else f
            if f_trial <= f:
                break
            a *= 0.5
        else:
            break
        g_new = grad(trial)
        delta = [trial[i] - lam[i] for i in range(n)]
        gamma = [g_new[i] - g[i] for i in range(n)]
        v = [delta[i] - sum(Hinv[i][j] * gamma[j] for j in range(n)) for i in range(n)]
        den = sum(v[i] * gamma[i] for i in range(n))
        if abs(den) > 1e-14 * (math.sqrt(sum(x * x for x in v)) * math.sqrt(sum(x * x for x in gamma)) + 1e-300):
            for i in range(n):
                for j in range(n):
                    Hinv[i][j] += v[i] * v[j] / den
        lam, g, f = trial, g_new, f_trial
        gnorm = math.sqrt(sum(x * x for x in g))
    return lam, it, gnorm


def _quasi_newton_1d(grad, cost, lam: float, alpha: float, max_iter: int, tol: float):
    """:func:`quasi_newton` for one unknown, in scalars (MPC-1 runs it every 5 ms)."""
    hinv = 1.0
    g = grad([lam])[0]
    f = cost([lam])
    it = 0
    while it < max_iter and abs(g) > tol:
        it += 1
        step = -alpha * hinv * g
        for _ in range(20):
            f_trial = cost([lam + step])
            if f_trial <= f:
                break
            step *= 0.5
        else:
            break
        trial = lam + step
        g_new = grad([trial])[0]
        gamma = g_new - g
        v = step - hinv * gamma
        den = v * gamma
        if abs(den) > 1e-14 * abs(v) * abs(gamma) + 1e-300:
            hinv += v * v / den
        lam, g, f = trial, g_new, f_trial
    return [lam], it, abs(g)


class MPCBase(Block):
    """Parameters, weights and step-0 logic shared by the predictive outer loops."""

    feedthrough = True
    inputs = STATE_INPUTS
    outputs = MPC_OUTPUTS
    n_lambda = 1
    #: The linear prediction model (built by :meth:`build` of the linear MPCs).
    predictor: LinearPredictor

    @classmethod
    def mpc_parameters(cls, alpha: float, extra=()) -> tuple[Var, ...]:
        """The parameter declarations of an MPC block with step length ``alpha`` by default."""
        return (MODEL_PARAMETERS + MPC_WEIGHT_PARAMETERS + HORIZON_PARAMETERS
                + (real("alpha", alpha, "", "quasi-Newton step length (report: 0.5 MPC-1, 1 MPC-2)",
                        low=0.0, high=1.0, low_open=True),)
                + SATURATION_PARAMETERS + FFGAIN_PARAMETERS + tuple(extra))

    def setup(self) -> None:
        p = self.p
        self.model = PendubotParameters.from_mapping(p)
        self.model.check()
        self.h_sub = self.n_ticks * BASE_STEP
        self.horizon = p["horizon"] if p["horizon"] > 0.0 else self.n_lambda * self.h_sub
        if self.horizon < self.n_lambda * self.h_sub - 1e-12:
            raise ParameterError("horizon", f"must be >= n_lambda * h_sub = {self.n_lambda} * {self.h_sub:g} s "
                                            f"(eq. 5.12; got {self.horizon:g} s)")
        steps = self.horizon / p["h_pred"]
        if steps > MAX_PREDICTION_STEPS + 1e-9:
            raise ParameterError("h_pred", f"horizon / h_pred = {self.horizon:g} s / {p['h_pred']:g} s = {steps:.6g} "
                                           f"prediction steps, at most {MAX_PREDICTION_STEPS} allowed")
        if abs(steps - round(steps)) > 1e-9 or round(steps) % self.n_lambda:
            raise ParameterError("h_pred", f"the horizon {self.horizon:g} s must be a whole number of "
                                           f"{self.n_lambda} x h_pred = {self.n_lambda * p['h_pred']:g} s")
        sub_steps = self.h_sub / p["h_pred"]
        if p["delay"] and abs(sub_steps - round(sub_steps)) > 1e-9:
            raise ParameterError("h_pred", f"with delay = 1 the period {self.h_sub:g} s must be a whole number of "
                                           f"h_pred = {p['h_pred']:g} s (step-0 prediction)")
        self.sub_steps = round(sub_steps)
        self.Q, self.R = self.weights()
        self.P = self.terminal_weight()
        self.ff = p["ffgain"] if p["ffgain"] > 0.0 else design.ffgain(p["eps"], self.h_sub)
        self.lam = [0.0] * self.n_lambda
        self.applied = 0.0
        self.build()
        self.check_budget()

    def check_budget(self) -> None:
        """Raise :class:`ParameterError` when one call could outlast the period (default: the linear MPC rule)."""
        allowed = LINEAR_ITERATIONS_PER_TICK * self.n_ticks
        if self.p["max_iter"] > allowed:
            raise ParameterError("max_iter", f"must be <= {allowed} for a {self.h_sub:g} s period "
                                             f"({LINEAR_ITERATIONS_PER_TICK} per 5 ms; got {self.p['max_iter']})")

    def weights(self) -> tuple[np.ndarray, float]:
        """Stage weights ``(Q, R)`` of the design model."""
        return design.weights(self.p)

    def design_model(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the model the weights refer to."""
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [self.model.g2]])

    def terminal_weight(self) -> np.ndarray:
        """P: the continuous Riccati solution (eq. 3.10) or the explicit ``p11, p12, p22``."""
        p = self.p
        if p["terminal"] == "explicit":
            P = np.array([[p["p11"], p["p12"]], [p["p12"], p["p22"]]])
            eig = np.linalg.eigvalsh(P)
            if eig.min() < -1e-12:
                raise ParameterError("P", f"must be positive semi-definite (eigenvalues {eig.tolist()})")
            return P
        A, B = self.design_model()
        P, _, _ = control.care(A, B, self.Q, [[self.R]])
        return np.asarray(P)

    def build(self) -> None:
        """Prepare the solver (called once at the end of :meth:`setup`)."""

    def states(self, phi: float, phid: float, psi: float, psid: float) -> tuple[float, float]:
        """The internal states of the design model (default: eq. 3.3)."""
        return internal_states(self.model, phi, phid, psi, psid)

    def advance(self, tick: int, u) -> tuple:
        eta1, eta2 = self.states(u[0], u[1], u[2], u[3])
        start = self.predict((eta1, eta2), self.applied) if self.p["delay"] else (eta1, eta2)
        lam, iterations, gnorm = self.solve(start)
        self.lam = lam
        lmax = self.p["lambda_max"]
        applied = min(max(lam[0], -lmax), lmax)
        self.applied = applied
        yref = self.ff * math.asin(applied)
        self.y = (yref, applied, eta1, eta2, iterations, gnorm)
        return self.y

    def predict(self, eta, lam: float) -> tuple[float, float]:
        """The state one period ahead with ``lambda = lam`` held (step 0 with ``delay = 1``)."""
        return self.predictor.predict(eta, lam, self.sub_steps)

    @abstractmethod
    def solve(self, eta0) -> tuple[list[float], int, float]:
        """Optimal lambda pieces from ``eta0``, iterations used and final gradient norm."""


class LinearMPC(MPCBase):
    """Linear MPC on the reduced internal dynamics (3.4) with ``n_lambda`` pieces."""

    def build(self) -> None:
        A, B = self.design_model()
        self.gradient_structure = self.p.get("gradient", "full")
        self.predictor = LinearPredictor(A, B, self.Q, self.P, self.R, self.horizon, self.p["h_pred"],
                                         self.n_lambda, self.p["integrator"], self.gradient_structure)
        self._H = self.predictor.Hg.tolist()
        self._F = self.predictor.Fg.tolist()

    def solve(self, eta0):
        if self.p["solver"] == "exact":
            lam = self.predictor.exact(eta0).tolist()
            return lam, 0, 0.0
        n = self.n_lambda
        H, F = self._H, self._F
        e1, e2 = eta0
        f = [F[i][0] * e1 + F[i][1] * e2 for i in range(n)]
        p = self.p
        if n == 1:
            h11, f1 = H[0][0], f[0]
            return quasi_newton(lambda lam: [h11 * lam[0] + f1], lambda lam: lam[0] * (0.5 * h11 * lam[0] + f1),
                                self.lam, p["alpha"], p["max_iter"], p["tol"])

        def grad(lam):
            return [sum(H[i][j] * lam[j] for j in range(n)) + f[i] for i in range(n)]

        def cost(lam):
            return sum(lam[i] * (0.5 * sum(H[i][j] * lam[j] for j in range(n)) + f[i]) for i in range(n))

        report = self.gradient_structure == "report"
        return quasi_newton(grad, None if report else cost, self.lam, p["alpha"], p["max_iter"], p["tol"])


class MPC1(LinearMPC):
    """MPC-1: one lambda over the horizon (T = h_sub by default), alpha = 0.5."""

    type_name = "mpc1"
    model_name = "PendubotMPC1"
    description = "Outer loop MPC-1: problem 3.9 with one lambda, quasi-Newton (section 5.4.1)"
    n_lambda = 1
    parameters = MPCBase.mpc_parameters(0.5)


class MPC2(LinearMPC):
    """MPC-2: lambda1 over the first half of the horizon, lambda2 over the second (T = 2 h_sub by default)."""

    type_name = "mpc2"
    model_name = "PendubotMPC2"
    description = "Outer loop MPC-2: problem 3.9 with two lambdas (only lambda1 applied), feed-forward gain eq. 5.16"
    n_lambda = 2
    parameters = MPCBase.mpc_parameters(1.0, extra=(
        Var("gradient", str, "", "'full' (the gradient of J) or 'report' (the report's per-piece sensitivities: "
            "lambda1 sees only Q, sections 6.6-6.7)", "full", choices=("full", "report")),))


class NonlinearMPC(MPCBase):
    """Nonlinear MPC of Appendix A.2: states (psi, eta2), dynamics A.10, RK4, two lambdas, Q of A.12.

    The weights of Table 5.6 refer to the linear model; A.12 maps them to
    ``Q_nl = diag(J^2, 1) Q``, and P is the Riccati solution of the linearisation A.11
    with ``Q_nl``. The gradient integrates the forward sensitivities of A.10 with the
    same integrator as the state; iterates are kept in ``|lambda| <= lambda_max``.
    """

    type_name = "nlmpc"
    model_name = "PendubotNLMPC"
    description = "Outer loop nonlinear MPC (Appendix A.2): dynamics A.10, RK4, two lambdas"
    n_lambda = 2
    parameters = tuple(
        dataclasses.replace(v, default="rk4") if v.name == "integrator" else
        dataclasses.replace(v, description=f"iteration budget per call; max_iter * horizon / h_pred at most "
                                           f"{NLMPC_WORK_PER_SECOND} per second of the period") if v.name == "max_iter"
        else v
        for v in MPCBase.mpc_parameters(1.0, extra=(
            real("cos_min", 0.05, "", "floor on |cos(psi - yref)| in A.10 (singularity guard)",
                 low=0.0, high=1.0, low_open=True, high_open=True),)))

    def check_budget(self) -> None:
        work = self.p["max_iter"] * self.n_steps
        allowed = NLMPC_WORK_PER_SECOND * self.h_sub
        if work > allowed + 1e-9:
            raise ParameterError("max_iter", f"max_iter * horizon / h_pred = {self.p['max_iter']} * {self.n_steps} = "
                                             f"{work} must be <= {allowed:g} for a {self.h_sub:g} s period "
                                             f"({NLMPC_WORK_PER_SECOND} per second)")

    def weights(self):
        Q, R = super().weights()
        J = self.model.J
        return np.diag([J * J, 1.0]) @ Q, R

    def design_model(self):
        return np.array([[0.0, 1.0 / self.model.J], [0.0, 0.0]]), np.array([[0.0], [self.model.g2]])

    def build(self) -> None:
        if self.p["solver"] == "exact":
            raise ParameterError("solver", "the nonlinear MPC has no closed-form optimum; use 'quasi-newton'")
        self.n_steps = round(self.horizon / self.p["h_pred"])
        self.pieces = _pieces(self.n_steps, self.n_lambda)
        self._q = self.Q.tolist()
        self._pm = self.P.tolist()

    def states(self, phi, phid, psi, psid):
        return psi, internal_states(self.model, phi, phid, psi, psid)[1]

    def _rhs(self, x1: float, x2: float, lam: float):
        """A.10 and its partial derivatives: (f1, f2, df1/dx1, df1/dx2, df1/dlam, df2/dlam)."""
        J = self.model.J
        y = math.asin(lam)
        d = x1 - y
        c = math.cos(d)
        cos_min = self.p["cos_min"]
        if abs(c) < cos_min:           # guarded model: constant cos, so no dependence on x1 and lambda here
            c = math.copysign(cos_min, c)
            df1_dx1 = 0.0
        else:
            df1_dx1 = x2 * math.sin(d) / (J * c * c)
        f1 = x2 / (J * c)
        return f1, self.model.g2 * lam, df1_dx1, 1.0 / (J * c), -df1_dx1 / math.sqrt(1.0 - lam * lam), self.model.g2

    def _simulate(self, eta0, lam, with_sensitivities: bool):
        """Integrate A.10 over the horizon; return the cost and (optionally) its gradient."""
        h = self.p["h_pred"]
        euler = self.p["integrator"] == "euler"
        (q11, q12), (_, q22) = self._q
        R = self.R
        n = self.n_lambda
        x1, x2 = eta0
        S = [[0.0] * n, [0.0] * n]
        cost = 0.0
        grad = [0.0] * n
        rhs = self._rhs
        for piece in self.pieces:
            lp = lam[piece]
            if euler:
                f1, f2, a11, a12, b1, b2 = rhs(x1, x2, lp)
                if with_sensitivities:
                    S = [[S[0][j] + h * (a11 * S[0][j] + a12 * S[1][j] + (b1 if j == piece else 0.0)) for j in range(n)],
                         [S[1][j] + h * (b2 if j == piece else 0.0) for j in range(n)]]
                x1, x2 = x1 + h * f1, x2 + h * f2
            else:
                x1, x2, S = self._rk4(x1, x2, S, lp, piece, h, with_sensitivities)
            cost += 0.5 * h * (q11 * x1 * x1 + 2.0 * q12 * x1 * x2 + q22 * x2 * x2 + R * lp * lp)
            if with_sensitivities:
                for j in range(n):
                    grad[j] += h * ((q11 * x1 + q12 * x2) * S[0][j] + (q12 * x1 + q22 * x2) * S[1][j])
                grad[piece] += h * R * lp
        (p11, p12), (_, p22) = self._pm
        cost += 0.5 * (p11 * x1 * x1 + 2.0 * p12 * x1 * x2 + p22 * x2 * x2)
        if with_sensitivities:
            for j in range(n):
                grad[j] += (p11 * x1 + p12 * x2) * S[0][j] + (p12 * x1 + p22 * x2) * S[1][j]
        return cost, grad, (x1, x2)

    def _rk4(self, x1, x2, S, lp, piece, h, with_sensitivities):
        n = self.n_lambda
        rhs = self._rhs
        hh = 0.5 * h

        def stage(y1, y2, T):
            f1, f2, a11, a12, b1, b2 = rhs(y1, y2, lp)
            if not with_sensitivities:
                return f1, f2, None
            dT = [[a11 * T[0][j] + a12 * T[1][j] + (b1 if j == piece else 0.0) for j in range(n)],
                  [(b2 if j == piece else 0.0) for j in range(n)]]
            return f1, f2, dT

        def add(T, dT, a):
            if dT is None:
                return T
            return [[T[i][j] + a * dT[i][j] for j in range(n)] for i in range(2)]

        k1 = stage(x1, x2, S)
        k2 = stage(x1 + hh * k1[0], x2 + hh * k1[1], add(S, k1[2], hh))
        k3 = stage(x1 + hh * k2[0], x2 + hh * k2[1], add(S, k2[2], hh))
        k4 = stage(x1 + h * k3[0], x2 + h * k3[1], add(S, k3[2], h))
        x1 += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        x2 += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        if with_sensitivities:
            S = [[S[i][j] + h / 6.0 * (k1[2][i][j] + 2.0 * k2[2][i][j] + 2.0 * k3[2][i][j] + k4[2][i][j])
                  for j in range(n)] for i in range(2)]
        return x1, x2, S

    def cost(self, lam, eta0) -> float:
        """Cost of ``lam`` from ``eta0`` (A.10 integrated over the horizon)."""
        return self._simulate(eta0, lam, False)[0]

    def gradient(self, lam, eta0) -> list[float]:
        """Gradient of :meth:`cost` from the integrated sensitivities."""
        return self._simulate(eta0, lam, True)[1]

    def predict(self, eta, lam):
        x1, x2 = eta
        h = self.p["h_pred"]
        S = [[0.0] * self.n_lambda, [0.0] * self.n_lambda]
        for _ in range(self.sub_steps):
            if self.p["integrator"] == "euler":
                f1, f2 = self._rhs(x1, x2, lam)[:2]
                x1, x2 = x1 + h * f1, x2 + h * f2
            else:
                x1, x2, _ = self._rk4(x1, x2, S, lam, 0, h, False)
        return x1, x2

    def solve(self, eta0):
        p = self.p
        lmax = p["lambda_max"]

        def project(lam):
            return [min(max(x, -lmax), lmax) for x in lam]

        start = project(self.lam)
        return quasi_newton(lambda lam: self.gradient(lam, eta0), lambda lam: self.cost(lam, eta0), start,
                            p["alpha"], p["max_iter"], p["tol"], project, max_step=2.0 * lmax)
