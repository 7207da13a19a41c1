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

from ..blocks import ParameterError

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
