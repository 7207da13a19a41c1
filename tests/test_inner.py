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
