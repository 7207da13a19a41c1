"""Inner loop: exact linearisation, settling time of eq. 5.15, singularity guard, clamping."""
import math

import numpy as np
import pytest

from pendubot_fmu.blocks import BASE_STEP, ParameterError
from pendubot_fmu.controllers import InnerLoop
from pendubot_fmu.controllers.design import settling_time
from pendubot_fmu.model import accelerations
from pendubot_fmu.plant import Plant


@pytest.mark.parametrize("state", [(0.1, -0.3, 0.2, 0.5), (-0.4, 1.0, 0.6, -0.8), (0.02, 0.0, -1.0, 2.0)])
@pytest.mark.parametrize("yref", [0.0, 0.15])
def test_iofl_makes_phi_dd_equal_v(state, yref):
    inner = InnerLoop(u_max=1e9)
    y = inner.step_named(0, phi=state[0], phid=state[1], psi=state[2], psid=state[3], yref=yref)
    m = inner.model
    psid = state[3]
    arm = m.b * y["u"] - (0.5 * psid + 2.41 * math.copysign(1.0, psid))   # plant friction of Table 5.1
    phi_dd, _ = accelerations(m, *state, arm)
    assert phi_dd == pytest.approx(y["v"], rel=1e-12, abs=1e-12)
    assert y["v"] == pytest.approx(-(state[0] - yref) / 0.05**2 - 2 * state[1] / 0.05)


@pytest.mark.parametrize("eps", [0.05, 0.1])
def test_step_response_settles_in_eq_5_15_time(eps):
    """Closed inner loop on the plant (true states, no saturation, no friction mismatch) tracks a yref step."""
    plant = Plant(phi0=0.0, psi0=0.0, b1=0.0, c1=0.0, saturation=False, dac_bits=0, substeps=8)
    inner = InnerLoop(eps=eps, u_max=1e9, friction_compensation=False)
    step = 0.02
    phi = []
    for k in range(int(1.5 * 5.8339 * eps / BASE_STEP) + 40):
        x = plant.state
        u = inner.step(k, 1, [x[0], x[1], x[2], x[3], step])[0]
        plant.step(k, 1, [u, 0.0, 0.0])
        phi.append(plant.state[0])
    phi = np.array(phi)
    outside = np.nonzero(np.abs(phi - step) > 0.02 * step)[0]
    t_settle = (outside[-1] + 1) * BASE_STEP
    assert t_settle == pytest.approx(settling_time(eps), rel=0.10)
    assert settling_time(eps) == pytest.approx(5.8339 * eps, rel=1e-4)


def test_singularity_gives_finite_saturated_voltage():
    inner = InnerLoop()
    for psi in (math.pi / 2, math.pi / 2 + 1e-9, -math.pi / 2, math.pi / 2 - 0.01):
        y = inner.step_named(0, phi=0.0, phid=0.0, psi=psi, psid=0.0, yref=0.3)
        assert all(math.isfinite(v) for v in y.values())
        assert y["singular"] == 1.0 and abs(y["u"]) <= 5.0
    far = inner.step_named(0, phi=0.0, phid=0.0, psi=0.3, psid=0.0, yref=0.0)
    assert far["singular"] == 0.0


def test_voltage_is_clamped():
    inner = InnerLoop(u_max=5.0)
    y = inner.step_named(0, phi=0.5, phid=3.0, psi=0.0, psid=0.0, yref=-0.5)
    assert y["u"] in (-5.0, 5.0)


def test_friction_compensation_switch():
    on = InnerLoop().step_named(0, phi=0.0, phid=0.0, psi=0.0, psid=0.2, yref=0.0)
    off = InnerLoop(friction_compensation=False).step_named(0, phi=0.0, phid=0.0, psi=0.0, psid=0.2, yref=0.0)
    assert on["u"] - off["u"] == pytest.approx((0.5 * 0.2 + 2.41) / 3.2)


@pytest.mark.parametrize("params, field", [(dict(eps=0.0), "eps"), (dict(eps=-0.1), "eps"),
                                           (dict(cos_min=0.0), "cos_min"), (dict(u_max=0.0), "u_max")])
def test_bad_parameters(params, field):
    with pytest.raises(ParameterError) as err:
        InnerLoop(**params)
    assert err.value.field == field


def test_rls_friction_update_is_least_squares():
    """Without forgetting and from a large initial covariance, the recursion gives the batch least-squares fit."""
    from pendubot_fmu.controllers.inner import rls_friction_update

    rng = np.random.default_rng(3)
    x1 = rng.uniform(-2.0, 2.0, 400)
    x2 = np.sign(x1)
    y = 0.42 * x1 + 2.1 * x2 + rng.normal(0.0, 0.05, 400)
    b1, c1, p11, p12, p22 = 0.0, 0.0, 1e8, 0.0, 1e8
    for a, b, c in zip(x1, x2, y):
        b1, c1, p11, p12, p22 = rls_friction_update(b1, c1, p11, p12, p22, float(a), float(b), float(c), 1.0)
    batch = np.linalg.lstsq(np.column_stack([x1, x2]), y, rcond=None)[0]
    assert (b1, c1) == (pytest.approx(batch[0], rel=1e-6), pytest.approx(batch[1], rel=1e-6))
    assert p12 == pytest.approx(np.linalg.inv(np.column_stack([x1, x2]).T @ np.column_stack([x1, x2]))[0, 1],
                                rel=1e-4)


def test_adaptation_off_reports_the_compensated_constants_and_on_is_frozen_at_rest():
    off = InnerLoop(b1=0.45, c1=2.2)
    y = off.step_named(0, phi=0.05, phid=0.1, psi=0.1, psid=0.3, yref=0.0)
    assert (y["b1_hat"], y["c1_hat"]) == (0.45, 2.2)
    assert InnerLoop(friction_compensation=False).step_named(0, psid=0.3)["c1_hat"] == 0.0
    on = InnerLoop(adapt_friction=True)
    for k in range(200):                              # the arm rests: the update stays frozen
        y = on.step(k, 1, [0.02, 0.0, 0.05, 0.0, 0.0])
    assert (y[4], y[5]) == (0.5, 2.41)


@pytest.mark.parametrize("case, b1, c1", [("friction_under", 0.6, 1.2 * 2.41), ("friction_drift", 0.4, 0.8 * 2.41)])
def test_adaptive_friction_reaches_the_plants_friction(tmp_path, case, b1, c1):
    """nlc_5ms with the plant's friction 20 % off what eq. 2.2 compensates: after 30 s (a touch at 8 s) the
    estimates are the plant's (measured within 0.1 % for c1 and 1 % for b1; the bounds allow for the small
    arm velocities of the limit cycle, which excite the viscous term little)."""
    from pendubot.studies.adaptive import measure

    m = measure(case, True, 8.0, 30.0, tmp_path)
    assert m.c1_hat == pytest.approx(c1, rel=0.01) and m.b1_hat == pytest.approx(b1, rel=0.05)
    assert measure(case, False, 8.0, 30.0, tmp_path).c1_hat == 2.41


@pytest.mark.slow
def test_adaptive_friction_brings_the_limit_cycle_to_the_matched_run(tmp_path):
    """friction_under (plant friction 20 % above the compensation): the psi limit cycle is 2.3 times the matched
    run's without adaptation and within 20 % of it with (the goal; measured 1.17). Means over the ten touch
    times of pendubot.studies.adaptive, since one run's limit cycle depends on where the touch lands."""
    from pendubot.studies.adaptive import TOUCHES, measure

    def mean_p2p(case, adapt):
        return np.mean([measure(case, adapt, t, 40.0, tmp_path).p2p for t in TOUCHES])

    matched = mean_p2p("model", False)
    assert mean_p2p("friction_under", False) > 1.5 * matched
    assert mean_p2p("friction_under", True) < 1.2 * matched
