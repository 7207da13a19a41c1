"""The double_pendulum project's pendubot on eq. 2.1: the mapping of docs/double_pendulum.md."""

import math

import pytest

from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.double_pendulum import LEADERBOARD_PENDUBOT, eq21_parameters, joint_torques_on_eq21
from pendubot_fmu.model import PendubotParameters, energy


def double_pendulum_energy(dp, q1, q2, q1d, q2d):
    """Its kinetic energy from its mass matrix (UnderactuatedLecture formulas, Ir = 0) plus its potential."""
    m1, m2, l1, r1, r2, I1, I2, g = (dp[k] for k in ("m1", "m2", "l1", "r1", "r2", "I1", "I2", "g"))
    m00 = I1 + I2 + m2 * l1**2 + 2 * m2 * l1 * r2 * math.cos(q2)
    m01 = I2 + m2 * l1 * r2 * math.cos(q2)
    kinetic = 0.5 * (m00 * q1d**2 + 2 * m01 * q1d * q2d + I2 * q2d**2)
    potential = -m1 * g * r1 * math.cos(q1) - m2 * g * (l1 * math.cos(q1) + r2 * math.cos(q1 + q2))
    return kinetic + potential


@pytest.mark.parametrize("q", [(0.3, -1.2, 2.0, -0.7), (3.0, 0.1, -4.0, 5.5), (math.pi, 0.0, 0.0, 0.0)])
def test_eq21_energy_is_the_double_pendulums_in_its_coordinates(q):
    q1, q2, q1d, q2d = q
    p = eq21_parameters(LEADERBOARD_PENDUBOT)
    psi, phi = q1 - math.pi, q1 + q2 - math.pi
    ours = energy(PendubotParameters.from_mapping(p), phi, q1d + q2d, psi, q1d)
    assert ours == pytest.approx(double_pendulum_energy(LEADERBOARD_PENDUBOT, q1, q2, q1d, q2d), abs=1e-12)


def test_the_torque_limit_spans_the_voltage_range_and_joint_torques_map_by_virtual_work():
    p = eq21_parameters(LEADERBOARD_PENDUBOT)
    assert p["b"] * p["u_max"] == pytest.approx(6.0)
    tau1, tau2, dpsi, dphi = 0.7, -0.3, 0.011, -0.023
    arm, pend = joint_torques_on_eq21(tau1, tau2)
    assert arm * dpsi + pend * dphi == pytest.approx(tau1 * dpsi + tau2 * (dphi - dpsi))


@pytest.mark.parametrize("field, value", [("Ir", 1e-5), ("b2", 0.01), ("cf2", 0.1), ("m2", -1.0), ("I1", None)])
def test_what_eq21_cannot_hold_is_refused_naming_the_field(field, value):
    with pytest.raises(ParameterError) as err:
        eq21_parameters({**LEADERBOARD_PENDUBOT, field: value})
    assert err.value.field == field


def test_coulomb_friction_maps_onto_the_same_sliding_level():
    """Its shoulder friction cf1 arctan(100 q1d) tends to pi/2 cf1: eq. 2.1's c1 sign(psid) at that level."""
    p = eq21_parameters({**LEADERBOARD_PENDUBOT, "b1": 0.01, "cf1": 0.2})
    assert p["b1"] == 0.01
    assert p["c1"] == pytest.approx(0.2 * math.atan(100 * 1e9))
