"""The nonlinear MPC's real-time Gauss-Newton iteration: derivatives, QP, preparation, answers, closed loops."""

import numpy as np
import pytest
from conftest import derived_scenario, read_columns
from scipy.optimize import minimize

from cosim.master import run
from cosim.scenario import load_scenario
from pendubot_fmu.controllers.gauss_newton import box_qp, gauss_newton_pass
from pendubot_fmu.controllers.mpc import NonlinearMPC

FIG_A1 = dict(period=0.4, horizon=0.8, h_pred=0.02, candidate=8)
BASE_RATE = dict(period=0.005, horizon=0.5, h_pred=0.025, candidate=8)
STATES = [(0.15, 0.01), (-0.05, 0.002), (0.3, -0.004)]


def _trajectory(pred, x0, lam):
    """States after every prediction step, with the block's own integrator."""
    x = tuple(x0)
    out = []
    for piece in pred.pieces:
        x = pred.predict(x, lam[piece], 1)
        out.append(x)
    return np.array(out)


def _gauss_newton_by_differences(pred, x0, lam, eps=1e-6):
    """``(H, G)`` of the Gauss-Newton model from central differences of the trajectory."""
    lam = np.asarray(lam, dtype=float)
    S = np.stack([(_trajectory(pred, x0, lam + eps * e) - _trajectory(pred, x0, lam - eps * e)) / (2 * eps) for e in np.eye(2)], axis=-1)
    T = np.stack(
        [(_trajectory(pred, np.add(x0, eps * e), lam) - _trajectory(pred, np.subtract(x0, eps * e), lam)) / (2 * eps) for e in np.eye(2)],
        axis=-1,
    )
    W = [pred.h * pred.Q] * (len(S) - 1) + [pred.h * pred.Q + pred.P]
    H = sum(s.T @ w @ s for s, w in zip(S, W)) + pred.h * pred.R * np.diag(pred.steps_per_piece)
    G = sum(s.T @ w @ t for s, t, w in zip(S, T, W))
    return H, G


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_one_pass_gives_the_cost_the_gradient_and_the_gauss_newton_hessian(integrator):
    pred = NonlinearMPC(integrator=integrator, **FIG_A1).predictor
    rng = np.random.default_rng(3)
    for x0 in STATES:
        lam = rng.uniform(-0.2, 0.2, 2)
        cost, g, H, G = gauss_newton_pass(pred, x0, lam, True)
        assert cost == pytest.approx(pred.cost(lam, x0), rel=1e-12)
        assert g == pytest.approx(pred.gradient(lam, x0), rel=1e-10, abs=1e-14)
        H_fd, G_fd = _gauss_newton_by_differences(pred, x0, lam)
        assert H == pytest.approx(H_fd, rel=1e-6)
        assert G == pytest.approx(G_fd, rel=1e-6)
        assert gauss_newton_pass(pred, x0, lam)[3] is None


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_predict_is_the_simulation_step_by_step(integrator):
    pred = NonlinearMPC(integrator=integrator, **FIG_A1).predictor
    x1, x2 = 0.2, 0.01
    for _ in range(7):
        x1, x2, _ = (
            pred.rk4(x1, x2, None, 0.1, 0, pred.h, False)
            if integrator == "rk4"
            else (x1 + pred.h * pred.rhs(x1, x2, 0.1)[0], x2 + pred.h * pred.rhs(x1, x2, 0.1)[1], None)
        )
    assert pred.predict((0.2, 0.01), 0.1, 7) == (x1, x2)  # bit for bit: the step-0 prediction


def test_box_qp_is_the_exact_minimiser():
    rng = np.random.default_rng(4)
    for _ in range(60):
        A = rng.normal(size=(2, 2))
        H = A @ A.T + 0.1 * np.eye(2)
        q = rng.normal(size=2) * 3.0
        lo, hi = -rng.uniform(0.0, 1.0, 2), rng.uniform(0.0, 1.0, 2)
        d = box_qp(H, q, -np.linalg.solve(H, q), lo, hi)
        ref = minimize(
            lambda x, H=H, q=q: 0.5 * x @ H @ x + q @ x,
            np.zeros(2),
            jac=lambda x, H=H, q=q: H @ x + q,
            method="L-BFGS-B",
            bounds=list(zip(lo, hi)),
            options=dict(ftol=1e-15, gtol=1e-12),
        )
        assert np.all(d >= lo) and np.all(d <= hi)
        assert 0.5 * d @ H @ d + q @ d <= ref.fun + 1e-12


def test_preparation_shifts_the_solution_and_linearises_at_the_predicted_state():
    block = NonlinearMPC(**BASE_RATE)
    block.step_named(0, phi=0.05, phid=0.0, psi=0.2, psid=0.1)
    rti = block.rti
    lam, x0 = rti.lam, rti.x0
    s = 0.005 / 0.25
    assert rti.lam_bar == pytest.approx([(1 - s) * lam[0] + s * lam[1], lam[1]], rel=1e-15)
    assert rti.x0_bar == block.predictor.predict(x0, lam[0], 0, 0.005)
    # at the prepared state the feedback is the full Gauss-Newton step from (x0_bar, lam_bar)
    assert rti.feedback(rti.x0_bar)[0] == pytest.approx(rti.step(rti.x0_bar, rti.lam_bar)[0], rel=1e-12)
    fig = NonlinearMPC(**FIG_A1)
    fig.step_named(0, phi=0.05, phid=0.0, psi=0.2, psid=0.1)
    assert list(fig.rti.lam_bar) == [fig.rti.lam[1], fig.rti.lam[1]]  # one period is one whole piece


def test_the_iteration_budget_is_fixed():
    block = NonlinearMPC(newton_steps=4, tol=1e-15, **BASE_RATE)
    for k, (psi, psid) in enumerate([(0.2, 0.0), (-0.3, 0.5), (0.25, -0.5), (0.4, 1.0)]):
        y = block.step_named(k, phi=0.0, phid=0.0, psi=psi, psid=psid)
        assert y["iterations"] == 4 and y["grad_norm"] > 0.0
    # at the optimum already (upright, at rest): no step beyond the prepared one
    assert block.step_named(4, phi=0.0, phid=0.0, psi=0.0, psid=0.0)["iterations"] < 4


@pytest.fixture(scope="module")
def recorded_states(tmp_path_factory):
    """Filtered states of nlc_5ms over 10 s (finger touch at 8 s), one row per 5 ms."""
    tmp_path = tmp_path_factory.mktemp("rec")
    extra = 'duration = 10.0\nrecord = ["filter.phi", "filter.phid", "filter.psi", "filter.psid"]\n'
    result = run(
        load_scenario(derived_scenario(tmp_path, "nlc_5ms", "rec", extra)), "inprocess", tmp_path / "rec", plot=False, progress=False
    )
    data = read_columns(result.csv_path)
    return np.column_stack([data[f"filter.{v}"] for v in ("phi", "phid", "psi", "psid")])


def _optimum(block, eta, start):
    """The minimum of the block's cost over the lambda box by L-BFGS-B (tight), from two starts."""
    lmax = block.p["lambda_max"]
    best = np.inf
    for x in (np.asarray(start, dtype=float), np.zeros(2)):
        r = minimize(
            lambda lam: block.cost(lam, eta),
            x,
            jac=lambda lam: np.array(block.gradient(lam, eta)),
            method="L-BFGS-B",
            bounds=[(-lmax, lmax)] * 2,
            options=dict(ftol=1e-16, gtol=1e-13, maxiter=500),
        )
        best = min(best, r.fun)
    return best


@pytest.mark.parametrize("params, every", [(FIG_A1, 1), (BASE_RATE, 80)])
def test_two_steps_per_call_reach_the_optimum_on_recorded_states(recorded_states, params, every):
    """In closed-loop order (warm starts as in a run), every call's cost is within 1e-6 (relative) of
    the optimum of the same problem (the benchmark, over 15 s of states: at most 1.3e-9 at 0.4 s,
    1.5e-11 at 5 ms)."""
    states = recorded_states
    block = NonlinearMPC(**params)
    gaps = []
    for k, u in enumerate(states[:: block.n_ticks].tolist()):
        block.step(k * block.n_ticks, block.n_ticks, u)
        if k % every == 0:
            eta = block.states(*u)
            best = _optimum(block, eta, block.lam)
            gaps.append((block.cost(block.lam, eta) - best) / best)
    assert max(gaps) <= 1e-6
    assert len(gaps) >= 25


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, bounds",
    [
        # worst measured over phi0 = 0.1 + k 1e-6 rad, k = -5..5 (locked numerics), all 11 balanced:
        # |psi| 0.751 rad after the touch (8-12 s), 0.199 rad from 12 s on, |phi| 0.114 rad after 3 s
        ("figA_1_nlmpc_c8_400ms", dict(psi_touch=0.85, psi_after=0.3, phi=0.15)),
        # 0.926, 0.273, 0.101 rad, all 11 balanced (the report's quasi-Newton solver: 8 of the 11)
        ("figA_2_nlmpc_c8_600ms", dict(psi_touch=1.1, psi_after=0.4, phi=0.15)),
    ],
)
def test_fig_a_closed_loops_balance_with_the_real_time_iteration(tmp_path, name, bounds):
    extra = '[nodes.outer.parameters]\nsolver = "rti"\nnewton_steps = 2\n'
    result = run(load_scenario(derived_scenario(tmp_path, name, "rti", extra)), "inprocess", tmp_path / "o", plot=False, progress=False)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    t, psi, phi = data["time"], np.abs(data["plant.psi"]), np.abs(data["plant.phi"])
    assert t[-1] == 30.0
    assert np.max(psi[(t >= 8.0) & (t <= 12.0)]) < bounds["psi_touch"]
    assert np.max(psi[t > 12.0]) < bounds["psi_after"]
    assert np.max(phi[t >= 3.0]) < bounds["phi"]


@pytest.mark.slow
def test_nonlinear_mpc_at_the_base_rate_balances_through_the_finger_touch(tmp_path):
    """nlmpc_5ms: worst measured over phi0 = 0.1 + k 1e-6 rad, k = -5..5, both orderings (locked
    numerics), all 22 balanced: |psi| 0.361 rad in the first transient, 0.189-0.305 rad after the touch
    at 8 s (8-12 s), 0.126 rad over the last 3 s; |phi| 0.108 rad after 3 s."""
    result = run(load_scenario(derived_scenario(tmp_path, "nlmpc_5ms", "x")), "inprocess", tmp_path / "o", plot=False, progress=False)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    t, psi, phi = data["time"], np.abs(data["plant.psi"]), np.abs(data["plant.phi"])
    assert t[-1] == 15.0
    assert 0.1 < np.max(psi[(t >= 8.0) & (t <= 12.0)]) < 0.4  # the touch throws the arm, and it comes back
    assert np.max(psi[t >= 12.0]) < 0.2
    assert np.max(phi[t >= 3.0]) < 0.15


def test_fmu_mode_equals_inprocess_for_the_base_rate_nonlinear_mpc(tmp_path, fmu_dir):
    scenario = load_scenario(derived_scenario(tmp_path, "nlmpc_5ms", "eq", "duration = 2.0\n"))
    a = read_columns(run(scenario, "fmu", tmp_path / "a", fmu_dir, plot=False, progress=False).csv_path)
    b = read_columns(run(scenario, "inprocess", tmp_path / "b", plot=False, progress=False).csv_path)
    assert list(a) == list(b)
    assert all(np.array_equal(a[k], b[k]) for k in a)
