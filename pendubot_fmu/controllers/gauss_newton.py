"""Real-time iteration for the nonlinear MPC: Gauss-Newton steps on the structure of A.10.

The nonlinear MPC's cost is a sum of squares of the predicted states and inputs,
``J = 1/2 sum_k h (x_k' Q x_k + R lambda_p(k)^2) + 1/2 x_N' P x_N`` (:mod:`.prediction`),
so the forward sensitivities ``S_k = d x_k / d lambda`` that give its gradient also give
the Gauss-Newton Hessian in the same pass::

    g = sum_k h (S_k' Q x_k + R lambda_p(k) e_p(k)) + S_N' P x_N
    H = sum_k h (S_k' Q S_k + R e_p(k) e_p(k)') + S_N' P S_N

One pass (:func:`gauss_newton_pass`) integrates the state, its sensitivities to the two
lambdas and, for the preparation, to the initial state ``T_k = d x_k / d x0``, which give
``G = d g / d x0 = sum_k h S_k' Q T_k + S_N' P T_N``. The sensitivities are those of the
RK4 (or Euler) map itself: per step, the scalar ``psi`` update's derivatives
``(m11, m12, m1l)`` with respect to ``(psi, eta2, lambda)`` are carried through the four
stages (this equals RK4 applied to the variational equations), and ``eta2`` and its
sensitivities are linear in time.

The real-time iteration (Diehl's scheme, in the condensed form of two unknowns):

* **preparation**, once the output of a call is out: shift the solution by one period
  (``lambda1 <- (1 - s) lambda1 + s lambda2`` with ``s = h_sub / (T / 2)``, the mean of the
  shifted input over the first piece), predict the next initial state ``x0_bar`` with the
  model, and run one pass there: ``(g, H, G)`` and the steps ``H^-1 g``, ``H^-1 G``;
* **feedback**, when the state ``x0`` arrives: the box-constrained QP
  ``min 1/2 d'H d + (g + G (x0 - x0_bar))' d`` with ``|lambda_bar + d| <= lambda_max``,
  solved exactly (two unknowns: the unconstrained step, or the best of the four edges),
  is the first Gauss-Newton step, in microseconds;
* up to ``newton_steps - 1`` further full Gauss-Newton steps from ``x0`` (one pass each),
  unless the projected gradient is already at most ``tol``.

The work per call is thus fixed: at most ``newton_steps`` passes (the preparation's one
included) over the horizon. The scalar loops are hand-written because they are the hot
code of the block (every call, every prediction step); the linear algebra (the 2x2
solves with ``H``, symmetric positive definite since ``R > 0``) is numpy's.
"""

from __future__ import annotations

import math

import numpy as np

from .prediction import NonlinearPredictor


def gauss_newton_pass(pred: NonlinearPredictor, x0, lam, x0_sensitivities: bool = False):
    """One integration of A.10 over the horizon with the sensitivities, for two lambdas.

    Parameters
    ----------
    pred : NonlinearPredictor
        The problem (``n_lambda = 2``).
    x0 : (float, float)
        Initial state ``(psi [rad], eta2 [m/s])``.
    lam : sequence of 2 float
        The lambda pieces.
    x0_sensitivities : bool
        Also integrate ``d x / d x0`` and return ``G = d g / d x0``.

    Returns
    -------
    cost : float
    g : ndarray, shape (2,)
        Gradient of the cost.
    H : ndarray, shape (2, 2)
        Gauss-Newton Hessian.
    G : ndarray, shape (2, 2) or None
        ``d g / d x0`` of the Gauss-Newton model (with ``x0_sensitivities``).
    """
    h, J, g2, cos_min, R = pred.h, pred.J, pred.g2, pred.cos_min, pred.R
    q11, q12, q22 = pred.q_entries
    p11, p12, p22 = pred.p_entries
    counts = pred.steps_per_piece
    euler = pred.integrator == "euler"
    hh = 0.5 * h
    h6 = h / 6.0
    cos, sin, copysign = math.cos, math.sin, math.copysign
    x1, x2 = float(x0[0]), float(x0[1])
    s10 = s20 = s11 = s21 = 0.0  # d psi / d lambda_j, d eta2 / d lambda_j
    t1, t2 = 1.0, 0.0  # d psi / d psi0, d psi / d eta20 (d eta2 / d eta20 = 1)
    cost = g0 = g1 = H00 = H01 = H11 = 0.0
    G00 = G01 = G10 = G11 = 0.0
    for p in (0, 1):
        lp = float(lam[p])
        y = math.asin(lp)
        r = 1.0 / math.sqrt(1.0 - lp * lp)
        f2 = g2 * lp
        hl = h * R * lp
        hR = h * R
        for _ in range(counts[p]):
            # stage 1 at (x1, x2): a = df1/dpsi, b = df1/deta2, df1/dlambda = -a r
            d = x1 - y
            c = cos(d)
            if -cos_min < c < cos_min:
                c = copysign(cos_min, c)
                a = 0.0
            else:
                a = x2 * sin(d) / (J * c * c)
            b = 1.0 / (J * c)
            k1 = x2 * b
            if euler:
                x1 += h * k1
                m11 = 1.0 + h * a
                m12 = h * b
                m1l = -h * a * r
            else:
                kx, kv, kl = a, b, -a * r
                # stage 2 at (x1 + h/2 k1, x2 + h/2 f2)
                X2 = x2 + hh * f2
                d = x1 + hh * k1 - y
                c = cos(d)
                if -cos_min < c < cos_min:
                    c = copysign(cos_min, c)
                    a = 0.0
                else:
                    a = X2 * sin(d) / (J * c * c)
                b = 1.0 / (J * c)
                k2 = X2 * b
                k2x = a * (1.0 + hh * kx)
                k2v = a * hh * kv + b
                k2l = a * (hh * kl - r) + b * hh * g2
                # stage 3 at (x1 + h/2 k2, x2 + h/2 f2)
                d = x1 + hh * k2 - y
                c = cos(d)
                if -cos_min < c < cos_min:
                    c = copysign(cos_min, c)
                    a = 0.0
                else:
                    a = X2 * sin(d) / (J * c * c)
                b = 1.0 / (J * c)
                k3 = X2 * b
                k3x = a * (1.0 + hh * k2x)
                k3v = a * hh * k2v + b
                k3l = a * (hh * k2l - r) + b * hh * g2
                # stage 4 at (x1 + h k3, x2 + h f2)
                X2 = x2 + h * f2
                d = x1 + h * k3 - y
                c = cos(d)
                if -cos_min < c < cos_min:
                    c = copysign(cos_min, c)
                    a = 0.0
                else:
                    a = X2 * sin(d) / (J * c * c)
                b = 1.0 / (J * c)
                k4 = X2 * b
                k4x = a * (1.0 + h * k3x)
                k4v = a * h * k3v + b
                k4l = a * (h * k3l - r) + b * h * g2
                x1 += h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                m11 = 1.0 + h6 * (kx + 2.0 * k2x + 2.0 * k3x + k4x)
                m12 = h6 * (kv + 2.0 * k2v + 2.0 * k3v + k4v)
                m1l = h6 * (kl + 2.0 * k2l + 2.0 * k3l + k4l)
            x2 += h * f2
            w1 = q11 * x1 + q12 * x2
            w2 = q12 * x1 + q22 * x2
            cost += hh * (x1 * w1 + x2 * w2 + R * lp * lp)
            if p == 0:
                s10 = m11 * s10 + m12 * s20 + m1l
                s20 += h * g2
                g0 += h * (w1 * s10 + w2 * s20) + hl
                u1 = q11 * s10 + q12 * s20
                u2 = q12 * s10 + q22 * s20
                H00 += h * (s10 * u1 + s20 * u2) + hR
            else:
                s10 = m11 * s10 + m12 * s20
                s11 = m11 * s11 + m12 * s21 + m1l
                s21 += h * g2
                g0 += h * (w1 * s10 + w2 * s20)
                g1 += h * (w1 * s11 + w2 * s21) + hl
                u1 = q11 * s10 + q12 * s20
                u2 = q12 * s10 + q22 * s20
                v1 = q11 * s11 + q12 * s21
                v2 = q12 * s11 + q22 * s21
                H00 += h * (s10 * u1 + s20 * u2)
                H01 += h * (s11 * u1 + s21 * u2)
                H11 += h * (s11 * v1 + s21 * v2) + hR
            if x0_sensitivities:
                t1 = m11 * t1
                t2 = m11 * t2 + m12
                G00 += h * (u1 * t1)
                G01 += h * (u1 * t2 + u2)
                if p:
                    G10 += h * (v1 * t1)
                    G11 += h * (v1 * t2 + v2)
    w1 = p11 * x1 + p12 * x2
    w2 = p12 * x1 + p22 * x2
    cost += 0.5 * (x1 * w1 + x2 * w2)
    g0 += w1 * s10 + w2 * s20
    g1 += w1 * s11 + w2 * s21
    u1, u2 = p11 * s10 + p12 * s20, p12 * s10 + p22 * s20
    v1, v2 = p11 * s11 + p12 * s21, p12 * s11 + p22 * s21
    H00 += s10 * u1 + s20 * u2
    H01 += s11 * u1 + s21 * u2
    H11 += s11 * v1 + s21 * v2
    g = np.array([g0, g1])
    H = np.array([[H00, H01], [H01, H11]])
    if not x0_sensitivities:
        return cost, g, H, None
    G00 += u1 * t1
    G01 += u1 * t2 + u2
    G10 += v1 * t1
    G11 += v1 * t2 + v2
    return cost, g, H, np.array([[G00, G01], [G10, G11]])


def box_qp(H: np.ndarray, q: np.ndarray, step: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The minimiser of ``1/2 d'H d + q'd`` over the box ``lo <= d <= hi`` (two unknowns, ``H`` positive definite).

    ``step`` is the unconstrained minimiser ``-H^-1 q``. When it leaves the box, the minimiser
    lies on an edge; on each edge the convex one-dimensional minimum is the clipped
    stationary point, so the best of the four is the exact answer (in scalars: it runs in
    the feedback phase).
    """
    if lo[0] <= step[0] <= hi[0] and lo[1] <= step[1] <= hi[1]:
        return step
    (h00, h01), (_, h11) = H.tolist()
    q0, q1 = float(q[0]), float(q[1])
    best, best_value = (0.0, 0.0), math.inf
    for d0 in (float(lo[0]), float(hi[0])):  # d0 on a bound, d1 free in its range
        d1 = min(max(-(q1 + h01 * d0) / h11, float(lo[1])), float(hi[1]))
        value = 0.5 * (h00 * d0 * d0 + 2.0 * h01 * d0 * d1 + h11 * d1 * d1) + q0 * d0 + q1 * d1
        if value < best_value:
            best, best_value = (d0, d1), value
    for d1 in (float(lo[1]), float(hi[1])):
        d0 = min(max(-(q0 + h01 * d1) / h00, float(lo[0])), float(hi[0]))
        value = 0.5 * (h00 * d0 * d0 + 2.0 * h01 * d0 * d1 + h11 * d1 * d1) + q0 * d0 + q1 * d1
        if value < best_value:
            best, best_value = (d0, d1), value
    return np.array(best)


def projected_norm(g: np.ndarray, lam: np.ndarray, lmax: float) -> float:
    """Norm of the gradient ``g`` without the components that push ``lam`` out of ``|lam| <= lmax``."""
    free = ~(((lam >= lmax) & (g < 0.0)) | ((lam <= -lmax) & (g > 0.0)))
    return float(np.linalg.norm(g[free]))


class RealTimeIteration:
    """The prepared Gauss-Newton real-time iteration of the nonlinear MPC (see the module docstring).

    Parameters
    ----------
    pred : NonlinearPredictor
        The problem (two lambdas).
    lambda_max : float
        Bound on ``|lambda|``.
    shift : float
        ``s = h_sub / (T / 2)`` clipped to 1: the warm start's shift by one period.
    h_sub : float
        The period (s): the preparation predicts the state this far ahead.
    newton_steps : int
        Gauss-Newton steps per call, the prepared one included (the iteration budget).
    tol : float
        No further step once the projected gradient norm is at most this.
    """

    def __init__(self, pred: NonlinearPredictor, lambda_max: float, shift: float, h_sub: float, newton_steps: int, tol: float):
        self.pred = pred
        self.lmax = lambda_max
        self.shift = min(shift, 1.0)
        self.newton_steps = newton_steps
        self.tol = tol
        # the next state is predicted with whole prediction steps and one shorter step for the rest
        self.ahead_steps = math.floor(h_sub / pred.h + 1e-9)
        rest = h_sub - self.ahead_steps * pred.h
        self.ahead_rest = rest if rest > 1e-9 * pred.h else 0.0
        self.x0 = (0.0, 0.0)
        self.lam = np.zeros(2)
        self.prepare(self.x0, self.lam)

    def prepare(self, x0_bar, lam_bar: np.ndarray) -> None:
        """Linearise at ``(x0_bar, lam_bar)``: gradient, Hessian, ``d g / d x0`` and the steps ``H^-1 g``, ``H^-1 G``."""
        self.x0_bar = (float(x0_bar[0]), float(x0_bar[1]))
        self.lam_bar = lam_bar
        _, g, H, G = gauss_newton_pass(self.pred, self.x0_bar, lam_bar, True)
        self.g, self.H, self.G = g, H, G
        # H^-1 [g, G]: the feedback step is then -(d0 + K dx0)
        sol = np.linalg.solve(H, np.column_stack([g, G]))
        self.d0, self.K = sol[:, 0], sol[:, 1:]

    def feedback(self, x0) -> tuple[np.ndarray, float]:
        """The prepared step for the state ``x0``: ``(lambda, projected gradient norm at lam_bar)``."""
        dx = np.array([x0[0] - self.x0_bar[0], x0[1] - self.x0_bar[1]])
        q = self.g + self.G @ dx
        lam = self.lam_bar
        d = box_qp(self.H, q, -(self.d0 + self.K @ dx), -self.lmax - lam, self.lmax - lam)
        return lam + d, projected_norm(q, lam, self.lmax)

    def step(self, x0, lam: np.ndarray) -> tuple[np.ndarray, float]:
        """One full Gauss-Newton step from ``lam`` for ``x0``: ``(new lambda, projected gradient norm at lam)``."""
        _, g, H, _ = gauss_newton_pass(self.pred, x0, lam, False)
        gnorm = projected_norm(g, lam, self.lmax)
        if gnorm <= self.tol:
            return lam, gnorm
        d = box_qp(H, g, -np.linalg.solve(H, g), -self.lmax - lam, self.lmax - lam)
        return lam + d, gnorm

    def solve(self, x0) -> tuple[list[float], int, float]:
        """Feedback and the further steps: ``(lambda, steps taken, projected gradient norm before the last)``."""
        lam, gnorm = self.feedback(x0)
        steps = 1
        while steps < self.newton_steps and gnorm > self.tol:
            new, gnorm = self.step(x0, lam)
            if new is lam:
                break
            lam = new
            steps += 1
        self.x0, self.lam = (float(x0[0]), float(x0[1])), lam
        return lam.tolist(), steps, gnorm

    def prepare_next(self) -> None:
        """Shift the last solution by one period, predict the next initial state and linearise there."""
        lam = self.lam
        s = self.shift
        shifted = np.array([(1.0 - s) * lam[0] + s * lam[1], lam[1]])
        self.prepare(self.pred.predict(self.x0, float(lam[0]), self.ahead_steps, self.ahead_rest), shifted)
