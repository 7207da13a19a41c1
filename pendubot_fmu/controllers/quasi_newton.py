"""The report's quasi-Newton solver of the predictive outer loops (section 5.4.1, eq. 5.9).

``H0 = I``, search direction ``s = -H g``, step ``alpha s`` (halved while the cost does
not decrease; without a cost, the report's fixed step), symmetric rank-one update of
eq. 5.9, warm start from the previous solution, and an iteration budget per call that
bounds the work even without convergence. Hand-written in scalars: it is the report's
own algorithm and runs on every call of MPC-1 (every 5 ms), on lists of one or two unknowns.
"""

from __future__ import annotations

import math


def quasi_newton(
    grad, cost, lam0: list[float], alpha: float, max_iter: int, tol: float, project=None, max_step: float = math.inf
) -> tuple[list[float], int, float]:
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
