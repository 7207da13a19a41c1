"""Outer loops: control laws of eqs. 3.7, 3.8/5.3 and A.1, saturation, discrete designs."""

import math

import pytest

from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.controllers import LQROuter, NLCOuter, PDOuter
from pendubot_fmu.controllers.design import candidate_weights, lqr_design, place_design

J, J2 = 0.0185, 0.019
STATE = dict(phi=0.05, phid=-0.2, psi=0.3, psid=0.4)


def test_pd_is_the_report_law():
    y = PDOuter().step_named(0, **STATE)
    assert y["yref"] == pytest.approx(-0.0771 * 0.3 - 0.1285 * 0.4, abs=5e-5)
    k = place_design([-1, -1.5], 0.36).K
    assert y["yref"] == pytest.approx(-k[0] * J * 0.3 - k[1] * J * 0.4, rel=1e-12)


@pytest.mark.parametrize("drop_phid", [False, True])
def test_nlc_law(drop_phid):
    y = NLCOuter(drop_phid=drop_phid).step_named(0, **STATE)
    k = place_design([-1, -1.5], 0.36).K
    d = STATE["psi"] - STATE["phi"]
    eta2 = J * STATE["psid"] * math.cos(d) + (0.0 if drop_phid else J2 * STATE["phid"])
    lam = -k[0] * J * math.sin(d) - k[1] * eta2
    assert y["lam"] == pytest.approx(lam, rel=1e-12)
    assert y["yref"] == pytest.approx(math.asin(lam), rel=1e-12)


def test_lambda_is_saturated_before_arcsin():
    y = NLCOuter(lambda_max=0.5).step_named(0, phi=0.0, phid=0.0, psi=1.2, psid=20.0)
    assert y["lam"] == -0.5 and y["yref"] == pytest.approx(math.asin(-0.5))


def test_lqr_defaults_to_candidate_5():
    y = LQROuter().step_named(0, **STATE)
    k = lqr_design(*candidate_weights(5), 0.36).K
    d = STATE["psi"] - STATE["phi"]
    lam = -k[0] * J * math.sin(d) - k[1] * (J * STATE["psid"] * math.cos(d) + J2 * STATE["phid"])
    assert y["lam"] == pytest.approx(lam, rel=1e-12)


def test_explicit_weights_and_place_for_lqr_block():
    a = LQROuter(candidate=0, q11=10.0, q22=10.0, r=1.0)
    b = LQROuter(candidate=5)
    assert (a.K1, a.K2) == pytest.approx((b.K1, b.K2))
    c = LQROuter(gain_design="place", pole1=-2.0, pole2=-3.0)
    assert (c.K1, c.K2) == pytest.approx(tuple(place_design([-2, -3], 0.36).K))


def test_subsampled_blocks_use_the_discrete_design():
    slow = NLCOuter(period=0.2)
    assert slow.design.discrete
    assert (slow.K1, slow.K2) == pytest.approx(tuple(place_design([-1, -1.5], 0.36, 0.2).K))
    assert not NLCOuter(period=0.2, discretization="continuous").design.discrete
    assert NLCOuter(period=0.005, discretization="discrete").design.discrete
    lqr = LQROuter(period=0.025)
    assert (lqr.K1, lqr.K2) == pytest.approx(tuple(lqr_design(*candidate_weights(5), 0.36, 0.025).K))


def test_step_length_must_match_period():
    block = NLCOuter(period=0.025)
    with pytest.raises(ValueError, match="period"):
        block.step(0, 1, [0.0] * 4)


@pytest.mark.parametrize(
    "cls, params, field",
    [
        (NLCOuter, dict(lambda_max=1.0), "lambda_max"),
        (NLCOuter, dict(gain_design="magic"), "gain_design"),
        (LQROuter, dict(candidate=12), "candidate"),
        (LQROuter, dict(candidate=0, q11=-1.0), "Q"),
        (LQROuter, dict(candidate=0, r=0.0), "R"),
        (PDOuter, dict(pole1=0.5), "poles"),
        (NLCOuter, dict(discretization="tustin"), "discretization"),
        (PDOuter, dict(period=0.0), "period"),
    ],
)
def test_bad_parameters(cls, params, field):
    with pytest.raises(ParameterError) as err:
        cls(**params)
    assert err.value.field == field
