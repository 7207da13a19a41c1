"""The double_pendulum project's pendubot on eq. 2.1 (docs/double_pendulum.md).

The double_pendulum project (DFKI RIC underactuated lab) models its pendubot with point
parameters: masses ``m1, m2`` (kg), link length ``l1`` (m), centre-of-mass distances ``r1, r2``
(m), inertias ``I1, I2`` about the joint axes (kg m^2), joint 1 the shoulder (absolute angle
``q1``, 0 hanging down), joint 2 the elbow (relative angle ``q2``). With the upright as 0,
``psi = q1 - pi`` and ``phi = q1 + q2 - pi`` (both turning the same way), its kinetic and potential
energy are those of eq. 2.1 with

    J1 = I1 + m2 l1^2,   J = m2 l1 r2,   J2 = I2,   g1 = g (m1 r1 + m2 l1),   g2 = g m2 r2

and the shoulder torque ``tau1 = b ubar``: ``b = torque_limit / u_max`` so that the rig's voltage
range +-u_max spans the torque limit. Its shoulder friction ``b1 q1d + cf1 arctan(100 q1d)`` (a
smoothed Coulomb term that tends to ``+-pi/2 cf1``) becomes eq. 2.1's ``b1 psid + c1 sign(psid)`` with
``c1 = pi/2 cf1``, the same sliding friction (eq. 2.1 adds stiction below it). A generalised
torque ``(tau1, tau2)`` on ``(q1, q2)`` does the virtual work ``tau1 dq1 + tau2 (dphi - dpsi)``:
``tau1 - tau2`` on the arm coordinate, ``tau2`` on the pendulum coordinate
(:func:`joint_torques_on_eq21`).

Terms eq. 2.1 cannot hold are refused rather than dropped: a motor inertia ``Ir`` (its rotors add
``(gr^2 + 1) Ir`` to ``M00``, ``-gr Ir`` to ``M01`` and ``gr^2 Ir`` to ``M11``: in ``(psi, phi)`` a constant
coupling inertia ``-gr (gr + 1) Ir``, not a ``cos(psi - phi)`` one) and elbow friction
(eq. 2.1's ``c2`` has no reaction on the arm). The leaderboard's robustness simulations set all
three to zero (:data:`LEADERBOARD_PENDUBOT`).
"""

from __future__ import annotations

import math

from .blocks import ParameterError
from .plant.encoder import RIG_U_MAX

#: ``data/system_identification/identified_parameters/design_C.1/model_1.0/model_parameters.yml``
#: of the double_pendulum project (vendored in docs/double_pendulum.md).
DESIGN_C1_MODEL_1_0 = {
    "m1": 0.5234602302310271,
    "m2": 0.6255677234174437,
    "l1": 0.2,
    "l2": 0.3,
    "r1": 0.2,
    "r2": 0.25569305436052964,
    "I1": 0.031887199591513114,
    "I2": 0.05086984812807257,
    "Ir": 6.287203962819607e-05,
    "gr": 6.0,
    "b1": 0.001,
    "b2": 0.001,
    "cf1": 0.16,
    "cf2": 0.12,
    "g": 9.81,
}

#: The pendubot of the leaderboard's robustness scripts (``leaderboard/pendubot/robustness_v2/sim_parameters.py``):
#: design C.1, model 1.0, torque limit 6 N m on the shoulder, no motor inertia, no friction.
LEADERBOARD_PENDUBOT = {**DESIGN_C1_MODEL_1_0, "Ir": 0.0, "b1": 0.0, "b2": 0.0, "cf1": 0.0, "cf2": 0.0, "torque_limit": 6.0}


def eq21_parameters(dp: dict, u_max: float = RIG_U_MAX) -> dict[str, float]:
    """The eq. 2.1 parameters (``J1, J2, J, g1, g2, b``, friction ``b1, c1, c2`` and ``u_max``) of a
    double_pendulum parameter set.

    Parameters
    ----------
    dp : dict
        ``m1, m2`` (kg), ``l1, r1, r2`` (m), ``I1, I2`` (kg m^2), ``Ir`` (kg m^2), ``b1, b2`` (N m s/rad),
        ``cf1, cf2`` (N m), ``g`` (m/s^2) and ``torque_limit`` (N m, the shoulder's).
    u_max : float
        Voltage range (V) the torque limit is mapped onto (default: the rig's, 5 V).

    Returns
    -------
    dict
        Parameter name -> value, for the plant and the controllers' models.

    Raises
    ------
    ParameterError
        Naming the first field that eq. 2.1 cannot represent (``Ir``, ``b2``, ``cf2`` not zero) or that
        is missing or not a positive number.

    Examples
    --------
    >>> p = eq21_parameters(LEADERBOARD_PENDUBOT)
    >>> round(p["J1"], 5), round(p["g2"], 4), p["b"]
    (0.05691, 1.5691, 1.2)
    """
    for name in ("m1", "m2", "l1", "r1", "r2", "I1", "I2", "g", "torque_limit"):
        value = dp.get(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or not math.isfinite(value):
            raise ParameterError(name, f"expected a positive number, got {value!r}")
    for name, why in (
        ("Ir", "its gear coupling is a constant coupling inertia, not J cos(psi - phi)"),
        ("b2", "eq. 2.1 has no elbow viscous friction"),
        ("cf2", "eq. 2.1's pendulum friction c2 has no reaction on the arm"),
    ):
        if dp.get(name, 0.0) != 0.0:
            raise ParameterError(name, f"must be 0 to map onto eq. 2.1 ({why}); got {dp[name]!r}")
    m2, l1, r2, g = dp["m2"], dp["l1"], dp["r2"], dp["g"]
    return {
        "J1": dp["I1"] + m2 * l1 * l1,
        "J2": dp["I2"],
        "J": m2 * l1 * r2,
        "g1": g * (dp["m1"] * dp["r1"] + m2 * l1),
        "g2": g * m2 * r2,
        "b": dp["torque_limit"] / u_max,
        "b1": float(dp.get("b1", 0.0)),
        "c1": 0.5 * math.pi * float(dp.get("cf1", 0.0)),
        "c2": 0.0,
        "u_max": u_max,
    }


def joint_torques_on_eq21(tau1: float, tau2: float) -> tuple[float, float]:
    """Generalised torques ``(tau1, tau2)`` on the double_pendulum's ``(q1, q2)`` as ``(arm, pendulum)``
    torques on eq. 2.1's ``(psi, phi)`` (N m): ``(tau1 - tau2, tau2)``."""
    return tau1 - tau2, tau2
