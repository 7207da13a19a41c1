"""Pendubot model of the report (eqs. 2.1, 2.3-2.5, Table 2.1, Table 5.1).

State order everywhere: ``x = [phi, phid, psi, psid]``; ``phi`` is the absolute
pendulum angle, ``psi`` the arm angle, both 0 when pointing upwards (rad).
The input torque on the arm is ``b * ubar`` with ``ubar`` the motor voltage.

Equations (2.1), with ``c = cos(psi - phi)`` and ``s = sin(psi - phi)``::

    J1 psi_dd + J c phi_dd + J s phid^2 - g1 sin(psi) + F_arm = b ubar
    J2 phi_dd + J c psi_dd - J s psid^2 - g2 sin(phi) + c2 sign(phid - psid) = tau_d

where ``F_arm = b1 psid + c1 sign(psid)`` is the arm friction and ``tau_d`` a
disturbance torque on the pendulum coordinate (the report's finger touch).
The functions here are written with plain floats: they are called in the
inner loop of the co-simulation. This module holds the one implementation of each
model equation (eq. 2.1 forwards in :func:`dynamics`, inverted for the arm in
:func:`arm_torque`, the internal states of eq. 3.3) and of the angle wrap.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, overload

from .blocks import ParameterError, Var, real

TWO_PI = 2.0 * math.pi

#: Bounds of the model parameters.
POSITIVE: dict = dict(low=0.0, low_open=True)
NON_NEGATIVE: dict = dict(low=0.0)

#: Table 2.1 (b: the motor gain, docs/report_notes.md item 5).
TABLE_2_1 = {"J1": 0.22, "J2": 0.019, "J": 0.0185, "g1": 1.7, "g2": 0.36, "b": 3.2}

#: Model parameters shared by the plant and by the controllers' internal models.
MODEL_PARAMETERS: tuple[Var, ...] = (
    real("J1", TABLE_2_1["J1"], "kg.m2", "arm inertia J1 (Table 2.1)", **POSITIVE),
    real("J2", TABLE_2_1["J2"], "kg.m2", "pendulum inertia J2 (Table 2.1)", **POSITIVE),
    real("J", TABLE_2_1["J"], "kg.m2", "coupling inertia J (Table 2.1)", **POSITIVE),
    real("g1", TABLE_2_1["g1"], "N.m", "arm gravity torque g1 = (m_arm l_arm/2 + m_pend l_arm) g (Table 2.1)", **POSITIVE),
    real("g2", TABLE_2_1["g2"], "N.m", "pendulum gravity torque g2 = m_pend l_pend/2 g (Table 2.1)", **POSITIVE),
    real("b", TABLE_2_1["b"], "N.m/V", "motor gain b (Table 2.1)", **POSITIVE),
)

#: Arm friction of Table 5.1, used by the plant and by the compensation of eq. 2.2.
FRICTION_PARAMETERS: tuple[Var, ...] = (
    real("b1", 0.5, "N.m.s/rad", "viscous arm friction b1 (Table 5.1)", **NON_NEGATIVE),
    real("c1", 2.41, "N.m", "Coulomb arm friction c1 (Table 5.1)", **NON_NEGATIVE),
)


@dataclass(frozen=True, slots=True)
class PendubotParameters:
    """Physical parameters of the Pendubot (defaults: Table 2.1)."""

    J1: float = TABLE_2_1["J1"]
    J2: float = TABLE_2_1["J2"]
    J: float = TABLE_2_1["J"]
    g1: float = TABLE_2_1["g1"]
    g2: float = TABLE_2_1["g2"]
    b: float = TABLE_2_1["b"]

    @classmethod
    def from_mapping(cls, values) -> PendubotParameters:
        """Build from any mapping that holds (at least) the model parameter names."""
        return cls(**{f.name: float(values[f.name]) for f in fields(cls)})

    def check(self) -> None:
        """Raise :class:`~pendubot_fmu.blocks.ParameterError` unless the mass matrix is positive definite.

        (The sign of each parameter is checked by its declaration in :data:`MODEL_PARAMETERS`.)
        """
        if self.J1 * self.J2 - self.J**2 <= 0.0:
            raise ParameterError("J", f"mass matrix not positive definite: J1*J2 - J^2 = {self.J1 * self.J2 - self.J**2:g} <= 0")


def dynamics(
    p: PendubotParameters, b1: float = 0.0, c2: float = 0.0
) -> Callable[[float, float, float, float, float, float], tuple[float, float]]:
    """Eq. 2.1 solved for the accelerations, as a function of the state and the torques
    (built once per plant; its RK4 calls it four times a sub-step).

    Parameters
    ----------
    p : PendubotParameters
        Model parameters.
    b1 : float
        Viscous arm friction (N m s/rad): ``-b1 psid`` is added to the arm torque.
    c2 : float
        Coulomb pendulum friction (N m): ``-c2 sign(phid - psid)`` is added to the pendulum torque.

    Returns
    -------
    callable
        ``(phi, phid, psi, psid, arm_torque, pend_torque) -> (phi_dd, psi_dd)`` (rad, rad/s,
        N m -> rad/s^2). ``arm_torque``: the generalised torque on the arm coordinate besides
        gravity, coupling and viscous friction (``b*ubar`` minus the Coulomb friction);
        ``pend_torque``: on the pendulum coordinate besides gravity, coupling and ``c2``
        (``tau_d``).
    """
    J, J1, J2, g1, g2 = p.J, p.J1, p.J2, p.g1, p.g2
    j1j2 = J1 * J2
    sin, cos = math.sin, math.cos

    def acc(phi: float, phid: float, psi: float, psid: float, arm_torque: float, pend_torque: float) -> tuple[float, float]:
        d = psi - phi
        jc = J * cos(d)
        js = J * sin(d)
        r_arm = arm_torque - b1 * psid + g1 * sin(psi) - js * phid * phid
        r_pend = pend_torque + g2 * sin(phi) + js * psid * psid
        if c2:
            r_pend -= c2 * sign(phid - psid)
        a = j1j2 - jc * jc
        return (J1 * r_pend - jc * r_arm) / a, (J2 * r_arm - jc * r_pend) / a

    return acc


def accelerations(
    p: PendubotParameters, phi: float, phid: float, psi: float, psid: float, arm_torque: float, pend_torque: float = 0.0
) -> tuple[float, float]:
    """Eq. 2.1 solved for the accelerations at one state (:func:`dynamics` without friction terms).

    Parameters
    ----------
    p : PendubotParameters
        Model parameters.
    phi, phid, psi, psid : float
        State (rad, rad/s).
    arm_torque : float
        Net generalised torque on the arm coordinate besides gravity and
        coupling (N m): ``b*ubar - F_arm``.
    pend_torque : float
        Net generalised torque on the pendulum coordinate (N m):
        ``tau_d - c2 sign(phid - psid)``.

    Returns
    -------
    (phi_dd, psi_dd) : tuple of float
        Angular accelerations (rad/s^2).
    """
    return dynamics(p)(phi, phid, psi, psid, arm_torque, pend_torque)


def arm_torque(p: PendubotParameters, phi: float, phid: float, psi: float, psid: float, psi_dd: float) -> float:
    """Eq. 2.1 inverted for the arm: the torque (N m) besides friction that gives the arm acceleration ``psi_dd``.

    The pendulum row of eq. 2.1 (without ``c2`` and ``tau_d``) gives ``phi_dd`` for that
    ``psi_dd``; the arm row then gives the torque.
    """
    d = psi - phi
    jc, js = p.J * math.cos(d), p.J * math.sin(d)
    r_arm = p.g1 * math.sin(psi) - js * phid * phid
    r_pend = p.g2 * math.sin(phi) + js * psid * psid
    phi_dd = (r_pend - jc * psi_dd) / p.J2
    return p.J1 * psi_dd + jc * phi_dd - r_arm


def lie_terms(p: PendubotParameters, phi: float, phid: float, psi: float, psid: float) -> tuple[float, float, float]:
    """Lie derivatives of the output ``y = phi`` used by the IOFL (eq. 3.1, docs/report_notes.md item 2).

    Returns
    -------
    (Lf2h, LgLfh, cos_d) : tuple of float
        ``L_f^2 h = -J1 alpha - J cos(psi-phi) beta`` (rad/s^2),
        ``L_g L_f h = -J cos(psi-phi) / a`` (rad/s^2 per N m) and ``cos(psi-phi)``.
    """
    d = psi - phi
    c = math.cos(d)
    s = math.sin(d)
    a = p.J1 * p.J2 - (p.J * c) ** 2
    alpha = (-p.g2 * math.sin(phi) - p.J * s * psid * psid) / a
    beta = (p.g1 * math.sin(psi) - p.J * s * phid * phid) / a
    return -p.J1 * alpha - p.J * c * beta, -p.J * c / a, c


def energy(p: PendubotParameters, phi: float, phid: float, psi: float, psid: float) -> float:
    """Total mechanical energy (J) of eq. 2.1: kinetic plus ``g1 cos(psi) + g2 cos(phi)``."""
    c = math.cos(psi - phi)
    kinetic = 0.5 * p.J1 * psid * psid + p.J * c * psid * phid + 0.5 * p.J2 * phid * phid
    return kinetic + p.g1 * math.cos(psi) + p.g2 * math.cos(phi)


def internal_states(p: PendubotParameters, phi: float, phid: float, psi: float, psid: float, momentum: bool = True) -> tuple[float, float]:
    """Reduced internal states of eq. 3.3 (docs/report_notes.md item 4).

    Parameters
    ----------
    momentum : bool
        Include the ``J2 phid`` term of ``eta2``; without it, eq. 5.3 (the report's implementation).

    Returns
    -------
    (eta1, eta2) : tuple of float
        ``eta1 = J sin(psi - phi)`` (kg m^2), ``eta2 = J psid cos(psi - phi) + J2 phid`` (kg m^2/s).
    """
    d = psi - phi
    eta2 = p.J * psid * math.cos(d)
    if momentum:
        eta2 += p.J2 * phid
    return p.J * math.sin(d), eta2


def clamp_voltage(volts: float, u_max: float) -> float:
    """``volts`` clamped to [-u_max, u_max] (V); NaN gives 0 V, the rig's safe output.

    The masters and the FMU adapter refuse non-finite inputs before a block computes
    (docs/errors.md); this is the last guard of the blocks that drive the motor, so that no
    arithmetic accident (inf - inf inside a law) can ever command a NaN voltage.
    """
    if volts != volts:
        return 0.0
    return min(max(volts, -u_max), u_max)


def sign(value: float) -> float:
    """Sign of ``value`` as a float: 1.0, -1.0, or 0.0 at zero (also for NumPy scalars)."""
    return 1.0 if value > 0.0 else (-1.0 if value < 0.0 else 0.0)


def arm_friction(b1: float, c1: float, psid: float) -> float:
    """Arm friction ``F_arm = b1 psid + c1 sign(psid)`` (N m) of eq. 2.1, as eq. 2.2 compensates it.

    Parameters
    ----------
    b1 : float
        Viscous arm friction (N m s/rad).
    c1 : float
        Coulomb arm friction (N m).
    psid : float
        Arm velocity (rad/s).
    """
    return b1 * psid + c1 * sign(psid)


@overload
def wrap(angle: float, from_down: bool = False) -> float: ...


@overload
def wrap(angle: Any, from_down: bool = False) -> Any: ...  # a numpy array (this module imports no numpy)


def wrap(angle, from_down=False):
    """An angle wrapped to [-pi, pi) (rad, 0 upright), element-wise for an array.

    With ``from_down`` the angle is measured from the downward direction (as the arm
    encoder counts) and is returned measured from upright.

    Parameters
    ----------
    angle : float or ndarray
        Angle(s) (rad).
    from_down : bool
        ``angle`` is measured from the downward direction.

    Returns
    -------
    float or ndarray
        Same type and shape as ``angle`` (rad).
    """
    return (angle if from_down else angle + math.pi) % TWO_PI - math.pi
