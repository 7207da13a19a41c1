"""Predictive outer loops: gradients, quasi-Newton vs exact, step 0, closed loop, bad input."""

import math

import numpy as np
import pytest
from conftest import derived_scenario, read_columns

from cosim.master import run
from cosim.runtime import FMURuntime, NodeError
from cosim.scenario import ScenarioError, load_scenario
from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.controllers.design import candidate_weights, ffgain, lqr_design
from pendubot_fmu.controllers.mpc import MPC1, MPC2, NonlinearMPC
from pendubot_fmu.controllers.prediction import LinearPredictor
from pendubot_fmu.fmi.build import fmu_path

STATES = [(0.003, -0.01), (-0.004, 0.02), (0.0005, 0.0)]


@pytest.mark.parametrize("cls, params", [(MPC1, {}), (MPC2, dict(period=0.025, horizon=0.5)), (MPC2, dict(period=0.2, integrator="rk4"))])
def test_gradient_from_integrated_sensitivities(cls, params):
    pred = cls(**params).predictor
    rng = np.random.default_rng(1)
    for eta0 in STATES:
        lam = rng.normal(0.0, 0.2, pred.n_lambda)
        assert pred.gradient(lam, eta0) == pytest.approx(pred.gradient_by_integration(lam, eta0), rel=1e-12, abs=1e-15)
        eps = 1e-6
        fd = [(pred.cost(lam + eps * e, eta0) - pred.cost(lam - eps * e, eta0)) / (2 * eps) for e in np.eye(pred.n_lambda)]
        assert pred.gradient(lam, eta0) == pytest.approx(fd, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize(
    "cls, params",
    [
        (MPC1, {}),
        (MPC1, dict(period=0.2, integrator="rk4")),
        (MPC2, dict(period=0.025, horizon=0.5)),
        (MPC2, dict(period=0.4, candidate=8)),
    ],
)
def test_quasi_newton_converges_to_the_exact_optimum(cls, params):
    qn = cls(max_iter=200, **params)
    exact = cls(solver="exact", **params)
    for eta0 in STATES:
        qn.lam = [0.0] * qn.n_lambda
        lam, iterations, _ = qn.solve(eta0)
        assert np.max(np.abs(np.array(lam) - exact.solve(eta0)[0])) < 1e-6
        assert iterations <= 200


def test_mpc2_quasi_newton_converges_in_a_few_iterations():
    """With alpha = 1 the rank-one update finds a 2-D quadratic's minimum in n + 1 iterations."""
    block = MPC2(period=0.025, horizon=0.5, max_iter=175)
    _, iterations, gnorm = block.solve(STATES[0])
    assert iterations <= 3 and gnorm < 1e-12


def test_iteration_budget_bounds_the_work_and_warm_start_helps():
    block = MPC1(max_iter=3)
    lam, iterations, gnorm = block.solve(STATES[0])
    assert iterations == 3 and gnorm > 1e-6
    block.lam = lam
    more = MPC1(max_iter=3)
    more.lam = [0.0]
    assert abs(block.solve(STATES[0])[0][0] - more.predictor.exact(STATES[0])[0]) < abs(lam[0] - more.predictor.exact(STATES[0])[0])


def test_mpc1_at_5ms_is_close_to_lqr():
    """With T = h_sub and P from the Riccati equation, MPC-1 at 5 ms is (nearly) the LQR law."""
    K = lqr_design(*candidate_weights(5), 0.36).K
    block = MPC1(solver="exact")
    for eta0 in STATES:
        assert block.solve(eta0)[0][0] == pytest.approx(-K @ np.array(eta0), rel=0.01)


def test_step0_predicts_the_state_at_application():
    block = MPC1(period=0.2, delay=1, solver="exact")
    first = block.step(0, 40, [0.05, 0.1, 0.2, -0.3])
    second = block.step(40, 40, [0.04, 0.0, 0.15, -0.2])
    eta = (second[2], second[3])
    predicted = block.predictor.predict(eta, first[1], 40)
    assert second[1] == pytest.approx(block.predictor.exact(predicted)[0], rel=1e-12)
    assert second[1] != pytest.approx(block.predictor.exact(eta)[0], rel=1e-3)


def test_mpc2_applies_lambda1_with_the_feed_forward_gain():
    block = MPC2(period=0.2, ffgain=0.0, eps=0.05, solver="exact")
    y = block.step_named(0, phi=0.0, phid=0.0, psi=0.1, psid=0.0)
    lam = block.lam
    assert y["lam"] == pytest.approx(lam[0]) and lam[0] != pytest.approx(lam[1])
    assert y["yref"] == pytest.approx(ffgain(0.05, 0.2) * math.asin(lam[0]))
    assert block.ff == pytest.approx(1.1008, abs=5e-5)


def test_nonlinear_mpc_gradient_and_small_signal_agreement():
    block = NonlinearMPC(period=0.4, horizon=0.8, h_pred=0.02, candidate=8, max_iter=200, solver="quasi-newton")
    eta0 = (0.15, 0.01)
    lam = [0.05, -0.02]
    g = block.gradient(lam, eta0)
    eps = 1e-7
    fd = [
        (block.cost([lam[0] + eps, lam[1]], eta0) - block.cost([lam[0] - eps, lam[1]], eta0)) / (2 * eps),
        (block.cost([lam[0], lam[1] + eps], eta0) - block.cost([lam[0], lam[1] - eps], eta0)) / (2 * eps),
    ]
    assert g == pytest.approx(fd, rel=1e-5)
    # near the origin A.10 is its linearisation A.11: the optimum approaches the linear one
    small = (0.002, 0.0005)
    lam_nl, _, gnorm = block.solve(small)
    A, B = block.design_model()
    linear = LinearPredictor(A, B, block.Q, block.P, block.R, 0.8, 0.02, 2, "rk4")
    assert gnorm < 1e-10
    assert lam_nl == pytest.approx(linear.exact(small), rel=2e-2)


def test_outputs_are_plain_python_numbers():
    for block in (MPC1(period=0.2, delay=1), MPC2(period=0.2, ffgain=0.0), NonlinearMPC(period=0.4, horizon=0.8)):
        y = block.step(0, block.n_ticks, [0.05, 0.0, 0.2, 0.0])
        assert all(type(v) in (float, int) for v in y)


def _tail(data, seconds=3.0):
    return data["time"] >= data["time"][-1] - seconds


# Report 6.1-6.5 and A.2: where the report found each MPC stable. With stiction and 14-bit encoders the
# loops settle into limit cycles whose amplitude differs between floating-point environments, so these
# tests assert what the report states (balanced, |psi| < pi/2, oscillation bounded) over 60 s, not an
# amplitude read off one run. Figures quoted are the worst over phi0 = 0.1 + k 1e-7 rad, k = 0..7.
BALANCED_60S = [
    ("mpc1", "5ms"),
    ("mpc1", "25ms"),
    ("mpc1", "200ms"),
    ("mpc1", "400ms"),
    ("mpc2", "25ms"),
    ("mpc2", "200ms"),
    ("mpc2", "400ms"),
    ("nlmpc", "400ms"),
]


def _balance(tmp_path, fmu, h_sub, duration):
    extra = f"duration = {duration}\ndisturbances = []\n"
    scenario = load_scenario(derived_scenario(tmp_path, f"{fmu}_{h_sub}", "stab", extra))
    result = run(scenario, "inprocess", tmp_path / "out", plot=False, progress=False)
    # the shipped scenarios stop the run when |psi| leaves pi/2 (report 5.2: the controllable zone)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    assert data["time"][-1] == duration
    return data


@pytest.mark.slow
@pytest.mark.parametrize("fmu, h_sub", BALANCED_60S)
def test_balanced_for_60_s_where_the_report_found_it_stable(tmp_path, fmu, h_sub):
    data = _balance(tmp_path, fmu, h_sub, 60.0)
    t, psi, phi = data["time"], np.abs(data["plant.psi"]), np.abs(data["plant.phi"])
    # bounded: the oscillation of the last 20 s stays below the initial transient from psi0 = 0.2 rad
    # (worst measured ratio 0.61, MPC-1 at 0.4 s)
    assert np.max(psi[t >= 40.0]) < np.max(psi[t <= 3.0])
    # the pendulum stays near upright once the transient is over (worst measured 0.071 rad, MPC-2 at 0.4 s)
    assert np.max(phi[t >= 12.0]) < 0.15


@pytest.mark.slow
@pytest.mark.parametrize("fmu", ["mpc2", "nlmpc"])
def test_at_600ms_balanced_for_20_s_only(tmp_path, fmu):
    """Report 6.5 / A.2: MPC-2 (controller 9) and the nonlinear MPC at 0.6 s oscillate "quite heavily
    but still stable". With this project's default MPC-2 (gradient = "full", the gradient of J, which
    carries the final-point penalty P into the applied lambda1) that holds for 20 s in every start only:
    MPC-2 loses the arm between 27 and 45 s in all 8 perturbed starts, the nonlinear MPC in 1 of 8 (at
    31 s). The report's MPC-2 (gradient = "report") balances 60 s: tests/test_mpc_report.py."""
    _balance(tmp_path, fmu, "600ms", 20.0)


def test_mpc1_and_nlc_behave_alike_at_5ms(tmp_path):
    """Report 6.1: at h_sub = 5 ms MPC-1 and the NLC (same weights) give close trajectories."""
    extra = "disturbances = []\n[nodes.plant.parameters]\nb1 = 0.0\nc1 = 0.0\n[nodes.inner.parameters]\nfriction_compensation = false\n"
    mpc = read_columns(
        run(
            load_scenario(derived_scenario(tmp_path, "mpc1_5ms", "m", extra)), "inprocess", tmp_path / "m", plot=False, progress=False
        ).csv_path
    )
    nlc_extra = extra + '[nodes.outer.parameters]\ngain_design = "lqr"\ncandidate = 5\n'
    nlc = read_columns(
        run(
            load_scenario(derived_scenario(tmp_path, "nlc_5ms", "n", nlc_extra)), "inprocess", tmp_path / "n", plot=False, progress=False
        ).csv_path
    )
    # worst measured over phi0 = 0.1 + k 1e-7 rad, k = 0..7: 0.0024 rad in psi, 0.0018 rad in phi
    assert np.max(np.abs(mpc["plant.psi"] - nlc["plant.psi"])) < 0.01
    assert np.max(np.abs(mpc["plant.phi"] - nlc["plant.phi"])) < 0.005
    assert np.max(np.abs(mpc["plant.psi"])) > 0.2  # a real transient, not two trajectories at rest


def test_fmu_mode_equals_inprocess_for_mpc2(tmp_path, fmu_dir):
    scenario = load_scenario(derived_scenario(tmp_path, "mpc2_200ms", "eq", "duration = 5.0\n"))
    a = read_columns(run(scenario, "fmu", tmp_path / "a", fmu_dir, plot=False, progress=False).csv_path)
    b = read_columns(run(scenario, "inprocess", tmp_path / "b", plot=False, progress=False).csv_path)
    assert max(np.max(np.abs(a[k] - b[k])) for k in a) <= 1e-12


BAD = {
    "horizon shorter than eq. 5.12": ("mpc2", "period = 0.2\n", "horizon = 0.3", "parameters.horizon: must be >= n_lambda * h_sub"),
    "non-PSD Q": ("mpc1", "", "candidate = 0, q11 = -1.0", "parameters.Q: must be positive semi-definite"),
    "non-PSD P": ("mpc1", "", 'terminal = "explicit", p11 = 1.0, p22 = -2.0', "parameters.P: must be positive semi-definite"),
    "R <= 0": ("mpc1", "", "candidate = 0, r = 0.0", "parameters.R: must be > 0"),
    "lambda_max": ("mpc2", "", "lambda_max = 1.0", "parameters.lambda_max: must be in (0, 1)"),
    "budget": ("mpc1", "", "max_iter = 0", "parameters.max_iter: must be in [1, 1e+06]"),
    "candidate": ("mpc1", "", "candidate = 10", "parameters.candidate: must be one of 1..9"),
    "exact nonlinear": (
        "nlmpc",
        "period = 0.4\n",
        'solver = "exact", horizon = 0.8',
        "parameters.solver: must be one of 'rti', 'quasi-newton' (got 'exact')",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_at_scenario_load(tmp_path, case):
    fmu, node_extra, params, expected = BAD[case]
    extra = f'[nodes.outer]\nfmu = "{fmu}"\n{node_extra}parameters = {{ {params} }}\n'
    path = derived_scenario(tmp_path, "nlc_5ms", "bad", extra)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert f"{path}: nodes.outer.{expected}" in str(err.value)


@pytest.mark.parametrize(
    "fmu, params, expected",
    [
        ("mpc1", dict(max_iter=0), "max_iter: must be in [1, 1e+06]"),
        ("mpc2", dict(period=0.2, horizon=0.3), "horizon: must be >="),
        ("mpc1", dict(candidate=0, r=-1.0), "R: must be > 0"),
    ],
)
def test_bad_input_at_fmu_initialisation(tmp_path, fmu_dir, fmu, params, expected):
    scenario = load_scenario(derived_scenario(tmp_path, "mpc1_5ms", "ok", ""))
    node = scenario.nodes["outer"]
    node.fmu = fmu
    node.block_class = {"mpc1": MPC1, "mpc2": MPC2}[fmu]
    node.parameters = dict(params)
    node.n_ticks = round(params.get("period", 0.005) / 0.005)
    node.parameters.pop("period", None)
    with pytest.raises(NodeError) as err:
        FMURuntime(node, fmu_path(fmu_dir, fmu), 1.0)
    assert expected in str(err.value)


def test_block_level_errors_name_the_field():
    with pytest.raises(ParameterError) as err:
        MPC1(h_pred=0.003)
    assert err.value.field == "h_pred"


def test_constrained_mpc_matches_the_unconstrained_optimum_when_no_bound_is_active():
    from pendubot_fmu.controllers.constrained import ConstrainedMPC

    block = ConstrainedMPC(psi_max=1.5, lambda_max=0.9)
    for eta0 in STATES:
        lam, _, slack, status = block.solve(eta0)
        assert status == 1 and slack < 1e-9
        assert lam == pytest.approx(block.predictor.exact(eta0).tolist(), abs=1e-5)


def test_constrained_mpc_respects_its_bounds_in_the_prediction():
    from pendubot_fmu.controllers.constrained import ConstrainedMPC

    # a cold solve to status 1 needs more OSQP iterations than a 5 ms period's budget allows (800):
    # at 25 ms the budget admits 4000
    block = ConstrainedMPC(psi_max=0.5, lambda_max=0.2, candidate=9, period=0.025, max_iter=4000)
    eta0 = (0.0185 * math.sin(0.35), 0.02)  # arm at 0.35 rad, moving outwards
    lam, _, slack, status = block.solve(eta0, 0.0, 0.35)
    assert status == 1 and max(abs(v) for v in lam) <= 0.2 + 1e-6
    assert max(abs(block.predictor.exact(eta0))) > 0.2  # the lambda bounds are active here
    rows, free, lo, hi = block.arm_rows(0.0, 0.35)
    arm = rows @ np.array(lam) + free @ np.array(eta0)
    assert np.all(arm <= hi + slack + 1e-6) and np.all(arm >= lo - slack - 1e-6)


def test_constrained_mpc_keeps_the_arm_where_nlc_and_mpc1_lose_it(tmp_path):
    """Same weights (candidate 1), same start (psi0 = 0.5 rad, psid0 = 1 rad/s): the NLC and the
    unconstrained MPC-1 let the arm pass pi/2; the constrained MPC keeps |psi| <= psi_max = 1.2 rad."""
    for name in ("arm_bound_nlc", "arm_bound_mpc1"):
        result = run(load_scenario(derived_scenario(tmp_path, name, name)), "inprocess", tmp_path / name, plot=False, progress=False)
        assert not result.ok and "|plant.psi|" in result.message
    result = run(load_scenario(derived_scenario(tmp_path, "arm_bound_cmpc", "c")), "inprocess", tmp_path / "c", plot=False, progress=False)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    # the bound psi_max = 1.2 rad holds up to the linearisation of the arm bound and the moves held
    # where OSQP reaches its iteration budget, and is reached (the NLC and MPC-1 pass pi/2 at 0.735 s):
    # max|psi| 1.179-1.204 rad over phi0 = k 1e-6 rad, k = -8..8, with the locked numerics, 1.187-1.225
    # with the newest (numpy 2.5.5, scipy 1.18.1); 0.05 rad leaves twice the worst overshoot, and
    # 0.32 rad to pi/2
    assert np.max(np.abs(data["plant.psi"])) <= 1.2 + 0.05
    assert np.max(np.abs(data["plant.psi"])) > 1.1
    # back in the stiction limit cycle near upright: worst measured 0.231 rad over the last second
    assert np.max(np.abs(data["plant.psi"][_tail(data, 1.0)])) < 0.4


def test_constrained_mpc_fmu_equals_inprocess(tmp_path, fmu_dir):
    scenario = load_scenario(derived_scenario(tmp_path, "arm_bound_cmpc", "eq", "duration = 1.5\n"))
    a = read_columns(run(scenario, "fmu", tmp_path / "a", fmu_dir, plot=False, progress=False).csv_path)
    b = read_columns(run(scenario, "inprocess", tmp_path / "b", plot=False, progress=False).csv_path)
    assert max(np.max(np.abs(a[k] - b[k])) for k in a) <= 1e-12
