"""Least-squares identification of eq. 2.1's parameters from logged angles and voltages.

Eq. 2.1 with its friction (``docs/identification.md``) is linear in the parameter vector
``theta = [J1, J2, J, g1, g2, b, b1, c1, c2]`` (:data:`NAMES`). With ``c = cos(psi - phi)``,
``s = sin(psi - phi)``, each sample gives two rows of the regressor ``Y`` with ``Y theta = 0``::

    arm:      [psi_dd, 0, c phi_dd + s phid^2, -sin psi, 0,        -ubar, psid, sign(psid), 0]
    pendulum: [0, phi_dd, c psi_dd - s psid^2, 0,        -sin phi,  0,    0,    0,          sign(phid - psid)]

Both rows are homogeneous (no disturbance torque during an experiment), so ``theta`` is
identifiable only up to a common scale: at least one parameter is fixed and its column
moves to the right-hand side (by default the motor gain ``b`` of Table 2.1, the one constant
that can be measured without moving the links). ``J`` appears in both rows and carries the
scale from the arm row, which the voltage drives, to the pendulum row, which has no input.

Velocities and accelerations come from a zero-phase Savitzky-Golay differentiator
(:func:`scipy.signal.savgol_filter`) of the unwrapped angles; the voltage is smoothed with the
same filter, so every column of ``Y`` sees the same frequency response. A row whose Coulomb
term may change sign inside the filter window (an arm that rests in static friction, a
velocity reversal) is left out of the fit: there the filtered ``sign`` is not the plant's.
The fit is weighted least squares, each row kind (arm, pendulum) weighted by the inverse RMS
of its residual after a first unweighted pass.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage, signal

from .blocks import BASE_STEP
from .model import PendubotParameters

#: The parameters of eq. 2.1 in the column order of the regressor.
NAMES = ("J1", "J2", "J", "g1", "g2", "b", "b1", "c1", "c2")
#: Units of :data:`NAMES`.
UNITS = ("kg.m2", "kg.m2", "kg.m2", "N.m", "N.m", "N.m/V", "N.m.s/rad", "N.m", "N.m")
#: Parameters that must come out positive (the rest, the friction terms, non-negative).
POSITIVE_NAMES = ("J1", "J2", "J", "g1", "g2", "b")


class IdentificationError(ValueError):
    """The data cannot identify the free parameters (the message says which and why)."""


def regressor(phi, phid, phidd, psi, psid, psidd, ubar) -> tuple[np.ndarray, np.ndarray]:
    """The arm and pendulum rows of eq. 2.1 written linear in :data:`NAMES`.

    Parameters
    ----------
    phi, phid, phidd : array_like, shape (N,)
        Pendulum angle, velocity and acceleration (rad, rad/s, rad/s^2).
    psi, psid, psidd : array_like, shape (N,)
        Arm angle, velocity and acceleration (rad, rad/s, rad/s^2).
    ubar : array_like, shape (N,)
        Motor voltage (V).

    Returns
    -------
    (arm, pendulum) : tuple of numpy.ndarray, shape (N, 9) each
        ``arm @ theta`` is the arm row of eq. 2.1 minus its right-hand side (N m), ``pendulum @ theta``
        the pendulum row (N m); both are 0 for the true ``theta`` without disturbance torques.
    """
    phi, phid, phidd, psi, psid, psidd, ubar = (np.asarray(v, dtype=float) for v in
                                                (phi, phid, phidd, psi, psid, psidd, ubar))
    d = psi - phi
    c, s = np.cos(d), np.sin(d)
    zero = np.zeros_like(phi)
    arm = np.column_stack([psidd, zero, c * phidd + s * phid * phid, -np.sin(psi), zero, -ubar, psid, np.sign(psid),
                           zero])
    pendulum = np.column_stack([zero, phidd, c * psidd - s * psid * psid, zero, -np.sin(phi), zero, zero, zero,
                                np.sign(phid - psid)])
    return arm, pendulum


def parameter_vector(p: PendubotParameters, b1: float, c1: float, c2: float) -> np.ndarray:
    """``theta`` (:data:`NAMES` order) of the model ``p`` with the friction ``b1``, ``c1``, ``c2``."""
    return np.array([p.J1, p.J2, p.J, p.g1, p.g2, p.b, b1, c1, c2])


@dataclass(frozen=True)
class Samples:
    """One log's signals, differentiated, on a common time base (every array of shape (N,)).

    Attributes
    ----------
    t : numpy.ndarray
        Time (s).
    phi, phid, phidd, psi, psid, psidd : numpy.ndarray
        Unwrapped angles and their filtered derivatives (rad, rad/s, rad/s^2).
    ubar : numpy.ndarray
        Voltage at each sample time (V), smoothed like the angles.
    """

    t: np.ndarray
    phi: np.ndarray
    phid: np.ndarray
    phidd: np.ndarray
    psi: np.ndarray
    psid: np.ndarray
    psidd: np.ndarray
    ubar: np.ndarray


def differentiate(t, phi, psi, u_before, window: int = 21, polyorder: int = 4) -> Samples:
    """Zero-phase derivatives of logged angles, and the voltage centred on the sample times.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, 5 ms apart (s).
    phi, psi : array_like, shape (N,)
        Measured angles, possibly wrapped to [-pi, pi) (rad); they are unwrapped here.
    u_before : array_like, shape (N,)
        ``u_before[k]``: the voltage applied over ``[t[k-1], t[k])`` (V), as the plant's
        ``u_applied`` (and the rig's DAC echo) reports it.
    window, polyorder : int
        Savitzky-Golay window (samples, odd) and polynomial order.

    Returns
    -------
    Samples
        ``N - 1`` samples: the last one lacks the voltage after it. The voltage at ``t[k]``
        is the mean of the voltages before and after it (the zero-order hold's value at the
        middle of its step is its value; the sample lies between two steps).
    """
    t = np.asarray(t, dtype=float)
    u_before = np.asarray(u_before, dtype=float)
    phi_u = np.unwrap(np.asarray(phi, dtype=float))
    psi_u = np.unwrap(np.asarray(psi, dtype=float))
    u_mid = 0.5 * (u_before[:-1] + u_before[1:])

    def sg(x, deriv):
        return signal.savgol_filter(x, window, polyorder, deriv=deriv, delta=BASE_STEP, mode="interp")

    n = len(t) - 1
    return Samples(t[:n], sg(phi_u, 0)[:n], sg(phi_u, 1)[:n], sg(phi_u, 2)[:n], sg(psi_u, 0)[:n], sg(psi_u, 1)[:n],
                   sg(psi_u, 2)[:n], sg(u_mid, 0))


def away_from_reversals(velocity: np.ndarray, v_min: float, margin: int) -> np.ndarray:
    """Samples whose ``velocity`` exceeds ``v_min`` in magnitude throughout ``margin`` samples either side.

    Parameters
    ----------
    velocity : numpy.ndarray, shape (N,)
        A filtered velocity (rad/s).
    v_min : float
        Smallest magnitude accepted (rad/s).
    margin : int
        Half-width of the neighbourhood (samples): the filter's half window.

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
    """
    moving = np.abs(velocity) > v_min
    same_sign = np.concatenate([[True], np.sign(velocity[1:]) == np.sign(velocity[:-1])])
    ok = moving & same_sign
    if margin > 0:
        ok = ndimage.binary_erosion(ok, structure=np.ones(2 * margin + 1, dtype=bool), border_value=0)
    return ok


def at_rest(velocity: np.ndarray, v_min: float, margin: int) -> np.ndarray:
    """Samples whose ``velocity`` stays below ``v_min`` in magnitude throughout ``margin`` samples either side.

    The arm's acceleration jumps where it sticks or breaks away; the pendulum row, which holds it,
    is used only where the arm keeps moving (:func:`away_from_reversals`) or keeps resting.
    """
    still = np.abs(velocity) < v_min
    if margin > 0:
        still = ndimage.binary_erosion(still, structure=np.ones(2 * margin + 1, dtype=bool), border_value=0)
    return still


@dataclass(frozen=True)
class Fit:
    """Result of :func:`fit`.

    Attributes
    ----------
    values : dict of str to float
        Every parameter of :data:`NAMES`: the estimate, or the fixed value.
    stderr : dict of str to float
        Standard error of each estimate (0 for a fixed parameter).
    fixed : dict of str to float
        The fixed parameters.
    condition : float
        Condition number of the weighted regressor of the free parameters, its columns scaled to unit norm.
    rows_arm, rows_pendulum : int
        Rows of each kind used.
    residual_arm, residual_pendulum : float
        RMS residual of each row kind (N m).
    """

    values: dict
    stderr: dict
    fixed: dict
    condition: float
    rows_arm: int
    rows_pendulum: int
    residual_arm: float
    residual_pendulum: float

    def model(self) -> PendubotParameters:
        """The identified model parameters."""
        return PendubotParameters.from_mapping(self.values)


def check_fixed(fixed: dict) -> None:
    """Raise :class:`IdentificationError` unless ``fixed`` names known parameters with usable values."""
    if not fixed:
        raise IdentificationError("--fix: eq. 2.1 is homogeneous in its parameters: fix at least one "
                                  "(b, or an inertia) to set the scale")
    for name, value in fixed.items():
        if name not in NAMES:
            raise IdentificationError(f"--fix {name}: unknown parameter (known: {', '.join(NAMES)})")
        if not math.isfinite(value) or value < 0.0 or (name in POSITIVE_NAMES and value == 0.0):
            raise IdentificationError(f"--fix {name}: must be {'> 0' if name in POSITIVE_NAMES else '>= 0'} "
                                      f"(got {value!r})")


def fit(logs: list[Samples], fixed: dict, v_min: float = 0.05, margin: int = 10) -> Fit:
    """Weighted least squares of eq. 2.1 over the rows of every log away from velocity reversals.

    Parameters
    ----------
    logs : list of Samples
        One or more experiments (their rows are stacked).
    fixed : dict of str to float
        Parameters held at a value (at least one: the scale).
    v_min : float
        Smallest arm (and relative pendulum) speed of a row used (rad/s).
    margin : int
        Samples either side of a row that must not reverse (the differentiator's half window).

    Returns
    -------
    Fit

    Raises
    ------
    IdentificationError
        On a bad ``fixed``, too few usable rows, or a regressor that does not determine
        every free parameter (named in the message).
    """
    check_fixed(fixed)
    free = [i for i, name in enumerate(NAMES) if name not in fixed]
    fixed_idx = [i for i, name in enumerate(NAMES) if name in fixed]
    theta_fixed = np.array([fixed[NAMES[i]] for i in fixed_idx])
    blocks_arm, blocks_pend = [], []
    for s in logs:
        arm, pend = regressor(s.phi, s.phid, s.phidd, s.psi, s.psid, s.psidd, s.ubar)
        blocks_arm.append(arm[away_from_reversals(s.psid, v_min, margin)])
        blocks_pend.append(pend[away_from_reversals(s.phid - s.psid, v_min, margin)
                                & (away_from_reversals(s.psid, v_min, margin) | at_rest(s.psid, v_min, margin))])
    arm, pend = np.vstack(blocks_arm), np.vstack(blocks_pend)
    if len(arm) + len(pend) <= 2 * len(free):
        raise IdentificationError(f"only {len(arm)} arm and {len(pend)} pendulum rows away from velocity reversals "
                                  f"for {len(free)} free parameters: the logs are too short or the links hardly move")
    # first pass unweighted, then each row kind weighted by 1 / its residual RMS
    weights = (1.0, 1.0)
    for _ in range(2):
        A = np.vstack([weights[0] * arm, weights[1] * pend])
        y = -A[:, fixed_idx] @ theta_fixed
        Af = A[:, free]
        scale = np.linalg.norm(Af, axis=0)
        if np.any(scale == 0.0):
            missing = [NAMES[free[i]] for i in np.flatnonzero(scale == 0.0)]
            raise IdentificationError(f"the logs do not excite {', '.join(missing)}: fix it with --fix NAME=VALUE "
                                      f"or add an experiment that moves it")
        As = Af / scale
        _, sv, vt = np.linalg.svd(As, full_matrices=False)
        rank = int(np.sum(sv > sv[0] * max(As.shape) * np.finfo(float).eps * 1e3))
        if rank < len(free):
            null = vt[-1]
            worst = [NAMES[free[i]] for i in np.argsort(-np.abs(null))[:2]]
            raise IdentificationError(f"the regressor has rank {rank} < {len(free)} free parameters: the logs do not "
                                      f"separate {' and '.join(worst)} (fix one with --fix, or add an experiment)")
        coef, *_ = np.linalg.lstsq(As, y, rcond=None)
        theta_free = coef / scale
        theta = np.empty(len(NAMES))
        theta[free], theta[fixed_idx] = theta_free, theta_fixed
        r_arm, r_pend = arm @ theta, pend @ theta
        rms_arm = float(np.sqrt(np.mean(r_arm**2))) if len(r_arm) else 0.0
        rms_pend = float(np.sqrt(np.mean(r_pend**2))) if len(r_pend) else 0.0
        weights = (1.0 / rms_arm if rms_arm > 0 else 1.0, 1.0 / rms_pend if rms_pend > 0 else 1.0)
    residual = y - As @ coef
    dof = max(len(y) - len(free), 1)
    sigma2 = float(residual @ residual) / dof
    cov = sigma2 * np.linalg.inv(As.T @ As)
    se = np.sqrt(np.diag(cov)) / scale
    values = {name: float(theta[i]) for i, name in enumerate(NAMES)}
    stderr = {name: 0.0 for name in NAMES}
    for k, i in enumerate(free):
        stderr[NAMES[i]] = float(se[k])
    return Fit(values, stderr, dict(fixed), float(sv[0] / sv[-1]), len(arm), len(pend), rms_arm, rms_pend)


def nrmse(measured, simulated) -> float:
    """``||measured - simulated|| / ||measured - mean(measured)||`` (0: a perfect fit; 1: no better than the mean)."""
    measured, simulated = np.asarray(measured, dtype=float), np.asarray(simulated, dtype=float)
    spread = float(np.linalg.norm(measured - measured.mean()))
    return float(np.linalg.norm(measured - simulated)) / spread if spread > 0 else math.inf


def resimulate(values: dict, u_before, x0) -> tuple[np.ndarray, np.ndarray]:
    """The angles of the plant with the parameters ``values`` driven by a log's voltages.

    Parameters
    ----------
    values : dict of str to float
        Every parameter of :data:`NAMES` (friction terms below 0 are taken as 0).
    u_before : array_like, shape (N,)
        The log's applied voltages (``u_before[k]`` over ``[t[k-1], t[k])``, V).
    x0 : sequence of float
        State ``[phi, phid, psi, psid]`` at the first sample (rad, rad/s).

    Returns
    -------
    (phi, psi) : tuple of numpy.ndarray, shape (N,)
        Unwrapped true angles of the re-simulated plant at the log's sample times (no quantisation,
        no noise, the voltage as logged).
    """
    from .plant import Plant

    params = {name: max(float(values[name]), 0.0) for name in NAMES}
    plant = Plant(**params, phi0=float(x0[0]), phid0=float(x0[1]), psi0=float(x0[2]), psid0=float(x0[3]),
                  saturation=False, dac_bits=0, encoder_bits=30)
    u = np.asarray(u_before, dtype=float)
    phi, psi = np.empty(len(u)), np.empty(len(u))
    phi[0], psi[0] = x0[0], x0[2]
    for k in range(1, len(u)):
        x = plant.step(k - 1, 1, [float(u[k]), 0.0, 0.0])
        phi[k], psi[k] = x[0], x[2]
    return phi, psi
