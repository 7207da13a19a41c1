"""MPC-2 as the report implemented it (gradient = "report", sections 6.6-6.7) beside the gradient of J."""

import numpy as np
import pytest
from conftest import derived_scenario

from cosim.master import run
from cosim.scenario import load_scenario
from pendubot_fmu.controllers.mpc import MPC1, MPC2

ETA = (0.01, -0.02)


@pytest.mark.parametrize("params", [dict(period=0.025, horizon=0.5), dict(period=0.2, integrator="rk4")])
def test_report_gradient_loop_equals_its_linear_map(params):
    pred = MPC2(gradient="report", **params).predictor
    rng = np.random.default_rng(2)
    for _ in range(3):
        lam = rng.normal(0.0, 0.2, 2)
        assert pred.gradient(lam, ETA) == pytest.approx(pred.gradient_by_integration(lam, ETA), rel=1e-12, abs=1e-15)
    assert not np.allclose(pred.Hg, pred.Hg.T)  # not the gradient of a cost


def _lambda1(gradient, scale):
    base = MPC2(period=0.2, candidate=8, gradient=gradient, solver="exact")
    P = scale * base.P
    block = MPC2(period=0.2, candidate=8, gradient=gradient, solver="exact", terminal="explicit", p11=P[0, 0], p12=P[0, 1], p22=P[1, 1])
    return block.solve(ETA)[0][0]


def test_applied_lambda_sees_only_q_with_the_report_structure():
    assert _lambda1("report", 10.0) == pytest.approx(_lambda1("report", 1.0), rel=1e-12)
    assert abs(_lambda1("full", 10.0) / _lambda1("full", 1.0) - 1.0) > 0.1


def test_fixed_step_quasi_newton_finds_the_root_and_mpc1_is_unchanged():
    qn, exact = MPC2(period=0.6, candidate=9, gradient="report"), MPC2(period=0.6, candidate=9, gradient="report", solver="exact")
    lam, iterations, gnorm = qn.solve(ETA)
    assert lam == pytest.approx(exact.solve(ETA)[0], rel=1e-9) and gnorm < 1e-12 and iterations <= 20
    one = MPC1()
    assert one.predictor.Hg is one.predictor.H


def _run(tmp_path, base, name, extra):
    scenario = load_scenario(derived_scenario(tmp_path, base, name, extra))
    return run(scenario, "inprocess", tmp_path, plot=False, progress=False)


def _starts(k):
    """Start k of the perturbed ensemble phi0 = 0.1 + k 1e-7 rad (docs/testing.md, closed-loop thresholds)."""
    return f"[nodes.plant.parameters]\nphi0 = {0.1 + k * 1e-7!r}\npsi0 = 0.2\n"


@pytest.mark.slow
def test_report_mpc2_at_5ms_is_worse_than_mpc1(tmp_path):
    """Report 6.7: 'MPC-2 is not able to work good with no sub-sampling'."""
    for k in range(4):
        mpc2 = _run(tmp_path, "mpc2_5ms", f"m2_{k}", '[nodes.outer]\nparameters = { gradient = "report" }\n' + _starts(k))
        mpc1 = _run(tmp_path, "mpc1_5ms", f"m1_{k}", _starts(k))
        # measured over phi0 + k 1e-7, k = 0..7: the report's MPC-2 loses the arm (|psi| > pi/2) at 4.50-4.51 s in
        # 8 of 8 starts (lambda1 minimises only 5 ms of stage cost), MPC-1 balances the 15 s in 8 of 8
        assert not mpc2.ok and mpc1.ok, (k, mpc2.message, mpc1.message)


@pytest.mark.slow
def test_report_mpc2_at_600ms_balances_60_s(tmp_path):
    """Report 6.5 / Figs. 6.12-6.13: MPC-2 (controllers 8 and 9) at h_sub = 0.6 s 'still stable'."""
    for base in ("fig6_12_mpc2_c8_600ms", "fig6_13_mpc2_c9_600ms"):
        for k in range(4):
            result = _run(tmp_path, base, f"{base}_{k}", "duration = 60.0\n" + _starts(k))
            # measured: balanced 60 s in 8 of 8 starts for both, with the report's gradient structure (with the
            # gradient of J, controller 9 loses the arm between 40.6 and 57.9 s in 8 of 8 starts)
            assert result.ok, (base, k, result.message)
