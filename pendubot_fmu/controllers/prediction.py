"""Prediction models of the predictive outer loops: costs and gradients from integrated sensitivities.

Linear (MPC-1, MPC-2, report 3.4.3, 5.4): problem 3.9 on the reduced internal dynamics
(3.4), ``eta' = A eta + B lambda`` with ``A = [[0, 1], [0, 0]]``, ``B = [0, g2]``, is
discretised as in section 5.4.1: the horizon ``T`` is cut into ``N = T / h_pred``
prediction steps (Euler or RK4), ``lambda`` is piecewise constant on ``n_lambda`` equal
pieces, and the cost is::

    J(lambda) = 1/2 eta_N' P eta_N + 1/2 sum_k h_pred (eta_{k+1}' Q eta_{k+1} + R lambda_{p(k)}^2)

Its gradient is computed from the integrated sensitivities ``d eta_k / d lambda``
(:meth:`LinearPredictor.gradient_by_integration` is the report's loop, with the
corrections of docs/report_notes.md item 9: the terminal term uses ``p22``, not ``q22``, and carries
no ``R lambda`` term). Because the sensitivities of this linear problem do not depend
on ``lambda`` or on the initial state, the same integration run once at initialisation
gives the gradient in closed form, ``g = H lambda + F eta0``, which is what the
quasi-Newton solver evaluates on line (an exactly equal, much cheaper gradient).

The report's MPC-2 as implemented (``gradient = "report"``, sections 6.6-6.7: "the
applied lambda is not affected by the final point penalization matrix, hence only the
Q-matrix affect lambda"): the report's loop integrates one pair of sensitivities, those
of the lambda piece acting at the step, restarted at zero when the next piece starts.
So the gradient of piece ``p`` collects only the stage terms of its own interval, and the
terminal term (with ``P``) enters only the last piece's gradient. That map,
``g = Hg lambda + Fg eta0``, is not the gradient of ``J`` (``Hg`` is block-triangular, not
symmetric); the quasi-Newton iteration then takes the report's fixed step ``alpha s``
without the cost check, and the exact solver returns its root. For one lambda (MPC-1)
both structures are the same.

Nonlinear (Appendix A.2, :class:`NonlinearPredictor`): the same cost on the states
``x = (psi, eta2)`` of dynamics A.10, ``psi' = eta2 / (J cos(psi - asin(lambda)))``,
``eta2' = g2 lambda``, integrated with the forward sensitivities ``d x_k / d lambda`` by
the same integrator as the state.
"""

from __future__ import annotations

import math

import numpy as np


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


def lambda_pieces(n_steps: int, n_lambda: int) -> list[int]:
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

    def __init__(self, A, B, Q, P, R: float, horizon: float, h_pred: float, n_lambda: int, integrator: str, gradient: str = "full"):
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float).reshape(2, 1)
        self.Q = np.asarray(Q, dtype=float)
        self.P = np.asarray(P, dtype=float)
        self.R = float(R)
        self.h = h_pred
        self.n_steps = round(horizon / h_pred)
        self.n_lambda = n_lambda
        self.phi, self.gamma = step_matrices(self.A, self.B, h_pred, integrator)
        self.pieces = lambda_pieces(self.n_steps, n_lambda)
        self.gradient_structure = gradient
        self.H, self.F, self.G = self._quadratic_form()
        self.Hg: np.ndarray
        self.Fg: np.ndarray
        self.Hg, self.Fg = (self.H, self.F) if gradient == "full" else self._report_gradient_map()

    def _quadratic_form(self):
        """``J = 1/2 l'Hl + l'F eta0 + 1/2 eta0'G eta0`` from one integration of the sensitivities."""
        n = self.n_lambda
        M = np.eye(2)  # d eta_k / d eta0
        L = np.zeros((2, n))  # d eta_k / d lambda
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


class NonlinearPredictor:
    """The nonlinear MPC's prediction (A.10), its cost and the gradient from forward sensitivities.

    The scalar loops below are hand-written: they run on every solver iteration of every
    call (hot code), and they are the report's own algorithm (Appendix A.2: the state and
    its sensitivities integrated step by step).

    Parameters
    ----------
    J, g2 : float
        Model constants of A.10 (``J`` in m, ``g2`` in m/s^2 per unit lambda).
    cos_min : float
        Floor on ``|cos(psi - asin(lambda))|`` (singularity guard; the guarded model
        holds ``cos`` constant, so it has no dependence on ``psi`` and ``lambda`` there).
    Q, P : array_like
        Stage and terminal weights (2x2) on ``(psi, eta2)``.
    R : float
        Input weight.
    h_pred : float
        Prediction step (s).
    pieces : list of int
        Index of the lambda piece acting on each prediction step (:func:`lambda_pieces`).
    integrator : {"euler", "rk4"}
        Prediction integrator.
    """

    def __init__(self, J: float, g2: float, cos_min: float, Q, P, R: float, h_pred: float, pieces: list[int], integrator: str):
        self.J = J
        self.g2 = g2
        self.cos_min = cos_min
        self.Q = np.asarray(Q, dtype=float)
        self.P = np.asarray(P, dtype=float)
        self.R = float(R)
        self.h = h_pred
        self.pieces = pieces
        self.n_steps = len(pieces)
        self.n_lambda = max(pieces) + 1
        self.integrator = integrator
        self._q = self.Q.tolist()
        self._pm = self.P.tolist()
        #: ``(q11, q12, q22)``, ``(p11, p12, p22)`` and the number of prediction steps of each piece
        self.q_entries = (self._q[0][0], self._q[0][1], self._q[1][1])
        self.p_entries = (self._pm[0][0], self._pm[0][1], self._pm[1][1])
        self.steps_per_piece = tuple(pieces.count(j) for j in range(self.n_lambda))

    def rhs(self, x1: float, x2: float, lam: float):
        """A.10 and its partial derivatives: (f1, f2, df1/dx1, df1/dx2, df1/dlam, df2/dlam)."""
        J = self.J
        y = math.asin(lam)
        d = x1 - y
        c = math.cos(d)
        cos_min = self.cos_min
        if abs(c) < cos_min:  # guarded model: constant cos, so no dependence on x1 and lambda here
            c = math.copysign(cos_min, c)
            df1_dx1 = 0.0
        else:
            df1_dx1 = x2 * math.sin(d) / (J * c * c)
        f1 = x2 / (J * c)
        return f1, self.g2 * lam, df1_dx1, 1.0 / (J * c), -df1_dx1 / math.sqrt(1.0 - lam * lam), self.g2

    def simulate(self, eta0, lam, with_sensitivities: bool):
        """Integrate A.10 over the horizon: ``(cost, gradient, final state)`` (the gradient is zero
        unless ``with_sensitivities``)."""
        h = self.h
        euler = self.integrator == "euler"
        (q11, q12), (_, q22) = self._q
        R = self.R
        n = self.n_lambda
        x1, x2 = eta0
        S = [[0.0] * n, [0.0] * n]
        cost = 0.0
        grad = [0.0] * n
        rhs = self.rhs
        for piece in self.pieces:
            lp = lam[piece]
            if euler:
                f1, f2, a11, a12, b1, b2 = rhs(x1, x2, lp)
                if with_sensitivities:
                    S = [
                        [S[0][j] + h * (a11 * S[0][j] + a12 * S[1][j] + (b1 if j == piece else 0.0)) for j in range(n)],
                        [S[1][j] + h * (b2 if j == piece else 0.0) for j in range(n)],
                    ]
                x1, x2 = x1 + h * f1, x2 + h * f2
            else:
                x1, x2, S = self.rk4(x1, x2, S, lp, piece, h, with_sensitivities)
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

    def rk4(self, x1, x2, S, lp, piece, h, with_sensitivities):
        """One RK4 step of length ``h`` of the state and (optionally) of the sensitivities ``S`` (2 x n)."""
        n = self.n_lambda
        rhs = self.rhs
        hh = 0.5 * h

        def stage(y1, y2, T):
            f1, f2, a11, a12, b1, b2 = rhs(y1, y2, lp)
            if not with_sensitivities:
                return f1, f2, None
            dT = [
                [a11 * T[0][j] + a12 * T[1][j] + (b1 if j == piece else 0.0) for j in range(n)],
                [(b2 if j == piece else 0.0) for j in range(n)],
            ]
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
            S = [
                [S[i][j] + h / 6.0 * (k1[2][i][j] + 2.0 * k2[2][i][j] + 2.0 * k3[2][i][j] + k4[2][i][j]) for j in range(n)]
                for i in range(2)
            ]
        return x1, x2, S

    def cost(self, lam, eta0) -> float:
        """Cost of ``lam`` from ``eta0`` (A.10 integrated over the horizon)."""
        return self.simulate(eta0, lam, False)[0]

    def gradient(self, lam, eta0) -> list[float]:
        """Gradient of :meth:`cost` from the integrated sensitivities."""
        return self.simulate(eta0, lam, True)[1]

    def predict(self, eta, lam: float, n_steps: int, rest: float = 0.0) -> tuple[float, float]:
        """State after ``n_steps`` prediction steps and one step of ``rest`` seconds with ``lambda`` held at ``lam``.

        The integrator of :meth:`simulate` without sensitivities, in the same floating-point operations.
        """
        J, g2, cos_min = self.J, self.g2, self.cos_min
        y = math.asin(lam)
        f2 = g2 * lam
        euler = self.integrator == "euler"
        cos = math.cos

        def f1(y1: float, y2: float) -> float:
            c = cos(y1 - y)
            if abs(c) < cos_min:
                c = math.copysign(cos_min, c)
            return y2 / (J * c)

        x1, x2 = float(eta[0]), float(eta[1])
        for h in [self.h] * n_steps + ([rest] if rest else []):
            if euler:
                x1, x2 = x1 + h * f1(x1, x2), x2 + h * f2
            else:
                hh = 0.5 * h
                k1 = f1(x1, x2)
                k2 = f1(x1 + hh * k1, x2 + hh * f2)
                k3 = f1(x1 + hh * k2, x2 + hh * f2)
                k4 = f1(x1 + h * k3, x2 + h * f2)
                x1 += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                x2 += h / 6.0 * (f2 + 2.0 * f2 + 2.0 * f2 + f2)
        return x1, x2
