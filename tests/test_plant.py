"""Plant: equilibria, energy, agreement with an independent integration, stiction, sensors, actuator."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pendubot_fmu.blocks import BASE_STEP, ParameterError
from pendubot_fmu.model import PendubotParameters, accelerations, energy
from pendubot_fmu.plant import Plant
from pendubot_fmu.plant.encoder import counts_to_angles, dac_code, encoder_counts

NO_FRICTION = dict(b1=0.0, c1=0.0, c2=0.0)
IDEAL_ACTUATOR = dict(saturation=False, dac_bits=0)


def run(plant, ticks, volts=0.0, tau_d=0.0, tau_arm=0.0):
    for k in range(ticks):
        plant.step(k, 1, [volts(k) if callable(volts) else volts, tau_d, tau_arm])
    return plant.state


@pytest.mark.parametrize("x0", [(0.0, 0.0, 0.0, 0.0), (math.pi, 0.0, math.pi, 0.0), (math.pi, 0.0, 0.0, 0.0), (0.0, 0.0, math.pi, 0.0)])
def test_equilibria_have_zero_acceleration(x0):
    plant = Plant(phi0=x0[0], phid0=x0[1], psi0=x0[2], psid0=x0[3], **NO_FRICTION)
    assert np.allclose(accelerations(plant.model, *x0, 0.0), 0.0, atol=1e-14)


@pytest.mark.parametrize("x0", [(0.0, 0.0, 0.0, 0.0), (math.pi, 0.0, math.pi, 0.0)])
def test_upright_and_hanging_equilibria_stay_put(x0):
    plant = Plant(phi0=x0[0], phid0=x0[1], psi0=x0[2], psid0=x0[3])
    x = run(plant, 1000)
    assert np.allclose(x, x0, atol=1e-12)


def test_upright_is_unstable_hanging_is_stable():
    up = Plant(phi0=1e-4, **NO_FRICTION)
    assert abs(run(up, 400)[0]) > 0.1
    down = Plant(phi0=math.pi + 0.05, psi0=math.pi, **NO_FRICTION)
    assert max(abs(down.step(k, 1, [0.0, 0.0, 0.0])[0] - math.pi) for k in range(2000)) < 0.06


def test_energy_conserved_without_friction_and_input():
    plant = Plant(phi0=2.0, phid0=1.0, psi0=2.8, psid0=-0.5, substeps=10, **NO_FRICTION)
    m = plant.model
    e0 = energy(m, *plant.state)
    worst = 0.0
    for k in range(int(10.0 / BASE_STEP)):
        plant.step(k, 1, [0.0, 0.0, 0.0])
        worst = max(worst, abs(energy(m, *plant.state) - e0))
    assert worst / abs(e0) < 1e-8, worst / abs(e0)


def test_friction_dissipates_energy():
    plant = Plant(phi0=2.0, psi0=2.8, psid0=1.0)
    m = plant.model
    e0 = energy(m, *plant.state)
    run(plant, 2000)
    assert energy(m, *plant.state) < e0 - 0.1


def _reference_rhs(p: PendubotParameters, volts_of_t, b1):
    """Eq. 2.1 written independently: mass matrix and right-hand side, solved with numpy."""

    def rhs(t, x):
        phi, phid, psi, psid = x
        c, s = math.cos(psi - phi), math.sin(psi - phi)
        mass = np.array([[p.J1, p.J * c], [p.J * c, p.J2]])
        forcing = np.array(
            [p.b * volts_of_t(t) - b1 * psid + p.g1 * math.sin(psi) - p.J * s * phid**2, p.g2 * math.sin(phi) + p.J * s * psid**2]
        )
        psi_dd, phi_dd = np.linalg.solve(mass, forcing)
        return [phid, phi_dd, psid, psi_dd]

    return rhs


def test_trajectory_matches_solve_ivp():
    b1 = 0.5
    x0 = [math.pi - 0.6, 0.3, math.pi + 0.4, -0.2]
    plant = Plant(phi0=x0[0], phid0=x0[1], psi0=x0[2], psid0=x0[3], b1=b1, c1=0.0, substeps=8, **IDEAL_ACTUATOR)

    def volts(tick):
        return 0.8 * math.sin(2.0 * tick * BASE_STEP)

    ticks = int(5.0 / BASE_STEP)
    ours = [plant.state]
    for k in range(ticks):
        plant.step(k, 1, [volts(k), 0.0, 0.0])
        ours.append(plant.state)
    x = np.array(x0)
    worst = 0.0
    for k in range(ticks):
        held = volts(k)
        rhs = _reference_rhs(plant.model, lambda t, v=held: v, b1)
        sol = solve_ivp(rhs, (0.0, BASE_STEP), x, method="DOP853", rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        worst = max(worst, abs(x[0] - ours[k + 1][0]), abs(x[2] - ours[k + 1][2]))
    assert worst < 1e-6, worst


def test_arm_sticks_under_small_torque_and_breaks_away_under_large():
    stuck = Plant(phi0=math.pi, psi0=math.pi, dac_bits=0)
    run(stuck, 400, volts=0.5)  # 1.6 N m < c1 = 2.41 N m
    assert stuck.state[3] == 0.0 and stuck.state[2] == math.pi
    moving = Plant(phi0=math.pi, psi0=math.pi, dac_bits=0)
    run(moving, 100, volts=1.5)  # 4.8 N m > c1
    assert moving.state[3] > 0.1


def test_sliding_arm_comes_to_rest_without_chattering():
    plant = Plant(phi0=math.pi, psi0=math.pi, psid0=2.0, dac_bits=0)
    velocities = [plant.step(k, 1, [0.0, 0.0, 0.0])[3] for k in range(600)]
    stopped = velocities.index(0.0)
    assert all(v == 0.0 for v in velocities[stopped:])
    assert all(v > 0.0 for v in velocities[:stopped])


def test_encoder_conventions():
    assert encoder_counts(math.pi, math.pi, 14) == (0, 0)  # arm down, links aligned
    a, b = encoder_counts(0.0, 0.0, 14)  # upright: the arm counter wraps here
    assert (a, b) == (-8192, 0)
    assert encoder_counts(math.pi / 2 + 0.1, math.pi / 2, 14)[1] == round(0.1 * 16384 / (2 * math.pi))
    for phi, psi in [(0.1, -0.2), (-3.0, 3.1), (2.0, 0.5)]:
        a, b = encoder_counts(phi, psi, 14)
        assert -8192 <= a <= 8191 and -8192 <= b <= 8191
        phi_m, psi_m = counts_to_angles(a, b, 14)
        res = 2 * math.pi / 16384
        assert abs(math.remainder(phi_m - phi, 2 * math.pi)) <= res + 1e-12
        assert abs(math.remainder(psi_m - psi, 2 * math.pi)) <= 0.5 * res + 1e-12


def test_measurements_are_quantised_and_noise_is_seeded():
    plant = Plant(phi0=0.01234, psi0=-0.0321)
    y = plant.outputs_named()
    res = 2 * math.pi / 16384
    assert abs(y["psi_meas"] - -0.0321) <= res / 2 and y["psi_meas"] != -0.0321
    noisy = [Plant(phi0=0.1, noise_std=0.01, seed=7).outputs_named()["phi_meas"] for _ in range(2)]
    other = Plant(phi0=0.1, noise_std=0.01, seed=8).outputs_named()["phi_meas"]
    assert noisy[0] == noisy[1] != other


def test_actuator_saturates_and_quantises():
    plant = Plant()
    assert plant.actuate(7.0) == dac_code(5.0, 12, 5.0) * 5.0 / 2048 == 2047 * 5.0 / 2048
    assert plant.actuate(-9.0) == -5.0
    assert plant.actuate(1.0) == round(1.0 / 5.0 * 2048) * 5.0 / 2048
    assert Plant(**IDEAL_ACTUATOR).actuate(7.3) == 7.3


def test_disturbance_torque_pushes_the_pendulum():
    plant = Plant(**NO_FRICTION)
    run(plant, 20, tau_d=0.1)
    assert plant.state[1] > 0.0


def test_arm_disturbance_torque_acts_as_the_same_torque_from_the_motor():
    """tau_arm adds to b*u on the arm coordinate (friction and stiction see their sum)."""
    by_motor, by_disturbance = Plant(**IDEAL_ACTUATOR), Plant(**IDEAL_ACTUATOR)
    b = by_motor.model.b
    for k in range(200):
        torque = 3.0 + 0.5 * math.sin(0.05 * k)
        by_motor.step(k, 1, [torque / b, 0.0, 0.0])
        by_disturbance.step(k, 1, [0.0, 0.0, torque])
    assert by_disturbance.state == pytest.approx(by_motor.state, abs=1e-12)
    assert by_motor.state[3] != 0.0


@pytest.mark.parametrize(
    "params, field",
    [
        (dict(J1=-1.0), "J1"),
        (dict(J=0.1), "J"),
        (dict(substeps=0), "substeps"),
        (dict(c1=-1.0), "c1"),
        (dict(encoder_bits=2), "encoder_bits"),
        (dict(bogus=1.0), "bogus"),
        (dict(phi0="x"), "phi0"),
        (dict(period=0.007), "period"),
    ],
)
def test_bad_parameters(params, field):
    with pytest.raises(ParameterError) as err:
        Plant(**params)
    assert err.value.field == field
