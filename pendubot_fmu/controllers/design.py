"""Outer-loop designs with python-control (report 3.4, 5.2, 5.4.3-5.4.4, A.1).

The design model is the reduced internal dynamics (3.4), a double integrator
``eta1_dot = eta2, eta2_dot = g2 lambda``: ``A = [[0, 1], [0, 0]]``,
``B = [[0], [g2]]``. Continuous designs use :func:`control.place` and
:func:`control.lqr`; sub-sampled designs discretise with :func:`control.c2d`
(zero-order hold at ``h_sub``) and use :func:`control.place` with
``z = exp(s h_sub)`` or :func:`control.dlqr` (Table 5.4, section 5.4.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq

from ..blocks import BASE_STEP, ParameterError

#: Table 5.6: candidate number -> q, with Q = diag(q, q) and R = 1.
CANDIDATES: dict[int, float] = {1: 0.5, 2: 1.0, 3: 2.0, 4: 5.0, 5: 10.0, 6: 25.0, 7: 50.0, 8: 75.0, 9: 100.0}


def internal_model(g2: float) -> control.StateSpace:
    """Continuous reduced internal dynamics (3.4) as a state-space system with output eta1."""
    return control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [g2]], [[1.0, 0.0]], [[0.0]])


def discrete_model(g2: float, h_sub: float) -> control.StateSpace:
    """Zero-order-hold discretisation of :func:`internal_model` at ``h_sub`` (s)."""
    return control.c2d(internal_model(g2), h_sub, method="zoh")


@dataclass(frozen=True)
class Design:
    """Result of an outer-loop design.

    Attributes
    ----------
    K : numpy.ndarray
        Feedback gains ``[K1, K2]`` on ``[eta1, eta2]`` (``lambda = -K eta``).
    poles : numpy.ndarray
        Closed-loop poles (continuous: s-plane; discrete: z-plane).
    P : numpy.ndarray or None
        Riccati solution for LQR designs.
    discrete : bool
        Whether the gains are for the discretised model.
    """

    K: np.ndarray
    poles: np.ndarray
    P: np.ndarray | None
    discrete: bool


def place_design(poles, g2: float, h_sub: float | None = None) -> Design:
    """Pole placement on the internal dynamics (:func:`control.place`, :func:`control.acker` for repeated poles).

    Parameters
    ----------
    poles : sequence of float
        Desired continuous poles (rad/s), e.g. ``[-1, -1.5]``.
    g2 : float
        Pendulum gravity torque (N m).
    h_sub : float, optional
        Sub-sampling period (s). When given, the gains are placed on the ZOH
        model at ``z = exp(s h_sub)``.

    Returns
    -------
    Design
    """
    poles = np.asarray(poles, dtype=complex)
    if np.any(poles.real >= 0.0):
        raise ParameterError("poles", f"must be in the open left half-plane (got {poles.tolist()})")
    if h_sub is None:
        sys = internal_model(g2)
        target = poles
    else:
        sys = discrete_model(g2, h_sub)
        target = np.exp(poles * h_sub)
    target = target.real if np.all(target.imag == 0.0) else target
    # place (Tits-Yang) cannot put a single-input pole twice; Ackermann's formula can.
    repeated = len(np.unique(np.round(target, 12))) < len(target)
    K = np.asarray((control.acker if repeated else control.place)(sys.A, sys.B, target)).ravel().real
    cl = np.linalg.eigvals(sys.A - sys.B @ K.reshape(1, 2))
    return Design(K, np.sort_complex(cl), None, h_sub is not None)


def check_weights(Q, R) -> tuple[np.ndarray, float]:
    """Validate LQR weights: ``Q`` 2x2 symmetric positive semi-definite, ``R > 0``.

    Returns
    -------
    (Q, R) : tuple
        ``Q`` as an array, ``R`` as a float.
    """
    Q = np.asarray(Q, dtype=float)
    if Q.shape != (2, 2):
        raise ParameterError("Q", f"must be 2x2 (got shape {Q.shape})")
    if not np.allclose(Q, Q.T, rtol=0.0, atol=1e-12):
        raise ParameterError("Q", f"must be symmetric (got {Q.tolist()})")
    eig = np.linalg.eigvalsh(Q)
    if eig.min() < -1e-12:
        raise ParameterError("Q", f"must be positive semi-definite (eigenvalues {eig.tolist()})")
    R = float(np.asarray(R, dtype=float).reshape(()))
    if not R > 0.0:
        raise ParameterError("R", f"must be > 0 (got {R})")
    return Q, R


def lqr_design(Q, R, g2: float, h_sub: float | None = None) -> Design:
    """LQR on the internal dynamics (Appendix A.1), continuous or discrete (``dlqr``).

    Parameters
    ----------
    Q : array_like
        State weight (2x2, PSD).
    R : float
        Input weight (> 0).
    g2 : float
        Pendulum gravity torque (N m).
    h_sub : float, optional
        Sub-sampling period (s); selects :func:`control.dlqr` on the ZOH model.

    Returns
    -------
    Design
    """
    Q, R = check_weights(Q, R)
    sys = internal_model(g2) if h_sub is None else discrete_model(g2, h_sub)
    try:
        if h_sub is None:
            K, P, poles = control.lqr(sys.A, sys.B, Q, [[R]])
        else:
            K, P, poles = control.dlqr(sys.A, sys.B, Q, [[R]])
    except Exception as exc:  # python-control raises several types for undetectable pairs
        raise ParameterError("Q", f"LQR design failed: {exc}") from exc
    return Design(np.asarray(K).ravel(), np.sort_complex(np.asarray(poles)), np.asarray(P), h_sub is not None)


def weights(p) -> tuple[np.ndarray, float]:
    """The checked weights ``(Q, R)`` of a block's parameters: Table 5.6 candidate ``p["candidate"]``, or
    with ``candidate = 0`` the explicit ``q11, q12, q22, r``."""
    if p["candidate"] == 0:
        return check_weights([[p["q11"], p["q12"]], [p["q12"], p["q22"]]], p["r"])
    return candidate_weights(p["candidate"])


def candidate_weights(number: int) -> tuple[np.ndarray, float]:
    """Weights ``(Q, R)`` of Table 5.6 candidate ``number`` (1-9)."""
    if number not in CANDIDATES:
        raise ParameterError("candidate", f"must be one of 1..9 of Table 5.6 (got {number})")
    return CANDIDATES[number] * np.eye(2), 1.0


def settling_time(eps: float, level: float = 0.98) -> float:
    """Settling time of the inner loop (eq. 5.15): ``1 - (1 + T/eps) exp(-T/eps) = level``.

    Returns
    -------
    float
        ``T_s`` in seconds (5.8339 eps for the 98 % level).
    """
    return float(eps * brentq(lambda r: 1.0 - (1.0 + r) * np.exp(-r) - level, 1e-9, 100.0, xtol=1e-14))


def ffgain(eps: float, h_sub: float) -> float:
    """Feed-forward gain of eq. 5.16: the inverse of the inner-loop step response at ``h_sub``."""
    r = h_sub / eps
    return 1.0 / (1.0 - (1.0 + r) * math.exp(-r))


def timescale_warnings(poles, eps: float, h_sub: float) -> list[str]:
    """Violations of the cascade's time-scale conditions for outer-loop ``poles`` (continuous, rad/s).

    * eq. 5.17: the outer loop at least five times slower than the inner loop, ``|p| <= 1/(5 eps)``;
    * eq. 5.18: ``omega_n h_sub`` within 0.2 .. 0.6 for a sub-sampled outer loop (``h_sub > 5 ms``).

    Returns
    -------
    list of str
        One sentence per violated condition (empty when both hold).
    """
    poles = np.asarray(poles, dtype=complex)
    warnings = []
    fastest = float(np.max(np.abs(poles)))
    if fastest > 1.0 / (5.0 * eps):
        warnings.append(f"eq. 5.17 violated: outer pole magnitude {fastest:.3g} rad/s > 1/(5 eps) = {1 / (5 * eps):.3g} rad/s")
    if h_sub > BASE_STEP + 1e-12:
        omega = fastest * h_sub
        if not 0.2 - 1e-9 <= omega <= 0.6 + 1e-9:
            warnings.append(
                f"eq. 5.18 violated: omega_n h_sub = {omega:.3g} outside 0.2 .. 0.6 (omega_n = {fastest:.3g} rad/s, h_sub = {h_sub:g} s)"
            )
    return warnings


def design_report(g2: float, q_values, h_subs, eps_values, poles, candidate: int) -> str:
    """The design toolbox's text: Tables 5.6, 5.4 and 5.3, settling times and time-scale checks.

    Parameters
    ----------
    g2 : float
        Pendulum gravity torque (N m).
    q_values : sequence of float
        ``Q = q I`` (``R = 1``) for the Table 5.6 section.
    h_subs : sequence of float
        Sub-sampling periods (s) for the discrete gains and the checks.
    eps_values : sequence of float
        Inner-loop parameters (s) for the feed-forward gains, settling times and checks.
    poles : sequence of float
        Continuous outer poles for the pole-placement gains.
    candidate : int
        Table 5.6 candidate for the discrete LQR gains and the checks.

    Returns
    -------
    str
    """
    lines = [
        f"Table 5.6: LQR on eta' = [[0, 1], [0, 0]] eta + [0, {g2:g}] lambda, Q = q I, R = 1",
        f"{'q':>7} {'P11':>9} {'P12':>9} {'P22':>9} {'K1':>8} {'K2':>8}  poles",
    ]
    for q in q_values:
        d = lqr_design(q * np.eye(2), 1.0, g2)
        P = np.asarray(d.P)
        poles_text = ", ".join(f"{p.real:.3f}{p.imag:+.3f}j" if p.imag else f"{p.real:.3f}" for p in d.poles)
        lines.append(f"{q:7g} {P[0, 0]:9.3f} {P[0, 1]:9.3f} {P[1, 1]:9.3f} {d.K[0]:8.3f} {d.K[1]:8.3f}  [{poles_text}]")
    cont = place_design(poles, g2)
    Q, R = candidate_weights(candidate)
    lines += [
        "",
        f"Table 5.4: gains for s-poles {list(poles)} (place) and candidate {candidate} (lqr / dlqr)",
        f"{'h_sub':>7} {'s-gains':>17} {'z-poles':>17} {'z-gains':>17} {'dlqr gains':>17}",
    ]
    for h in h_subs:
        disc = place_design(poles, g2, h)
        dl = lqr_design(Q, R, g2, h)
        zp = ", ".join(f"{abs(p):.3f}" for p in disc.poles)
        lines.append(
            f"{h:7g} [{cont.K[0]:6.3f}, {cont.K[1]:6.3f}] [{zp:>15}] [{disc.K[0]:6.3f}, {disc.K[1]:6.3f}] [{dl.K[0]:6.3f}, {dl.K[1]:6.3f}]"
        )
    lines += [
        "",
        "Table 5.3: feed-forward gain (eq. 5.16) and settling time (eq. 5.15, 98 %)",
        f"{'eps':>7} {'T_s':>8} " + " ".join(f"{'h=' + format(h, 'g'):>9}" for h in h_subs),
    ]
    for eps in eps_values:
        lines.append(f"{eps:7g} {settling_time(eps):8.4f} " + " ".join(f"{ffgain(eps, h):9.4f}" for h in h_subs))
    lqr_poles = lqr_design(Q, R, g2).poles
    lines += ["", f"Time-scale checks (eqs. 5.17-5.18) for poles {list(poles)} and candidate {candidate}"]
    for eps in eps_values:
        for h in h_subs:
            for label, ps in (("place", poles), (f"candidate {candidate}", lqr_poles)):
                issues = timescale_warnings(ps, eps, h)
                status = "ok" if not issues else "WARNING: " + "; ".join(issues)
                lines.append(f"  eps = {eps:g} s, h_sub = {h:g} s, {label}: {status}")
    return "\n".join(lines)
