"""Robustness benchmark: controllers table, channel wiring, grids, scores; the --quick table (slow)."""

import math

import numpy as np
import pyarrow as pa
import pytest

from cosim.scenario import load_scenario
from pendubot.cli import main
from pendubot.studies import robustness as rb


def test_every_controller_of_the_table_loads_at_every_h_sub():
    controllers = rb.load_controllers()
    assert {"pd", "nlc", "lqr", "mpc1", "mpc2", "nlmpc", "cmpc"} <= set(controllers)
    for config in rb.select(controllers, None, list(rb.H_SUB)):
        scenario = load_scenario(config.scenario, overrides=config.overrides)
        outer = next(n for n in scenario.nodes.values() if n.fmu not in ("plant", "filter", "inner"))
        assert outer.period == pytest.approx(config.h_sub)


def test_h_sub_is_matched_in_whole_ticks_and_a_non_multiple_of_5_ms_is_refused():
    controllers = rb.load_controllers()
    assert [c.h_sub for c in rb.select(controllers, ["nlc"], [0.2 + 1e-12])] == [0.2]
    with pytest.raises(rb.RobustnessError, match="--h-sub: must be a positive integer multiple of 5 ms"):
        rb.select(controllers, ["nlc"], [0.003])


def test_points_cover_the_grids_and_every_point_is_a_valid_scenario():
    configs = rb.select(rb.load_controllers(), ["nlc"], [0.2])
    g = rb.QUICK_GRIDS
    points = rb.points(configs, g)
    per_criterion = {c: sum(p.params["criterion"] == c for p in points) for c in rb.CRITERIA}
    assert per_criterion == {
        "model": sum(len(values) for _, values in g.model),
        "vel_noise": len(g.vel_noise) * g.noise_repeats,
        "volt_noise": len(g.volt_noise) * g.noise_repeats,
        "volt_response": len(g.volt_response),
        "delay": len(g.delay),
        "perturbation": g.perturbations,
    }
    assert len({p.run_id for p in points}) == len(points)
    for p in points:
        scenario = load_scenario(configs[0].scenario, overrides=p.overrides)
        assert scenario.duration == rb.DURATION


def test_errors_apply_to_the_plant_only_and_channels_sit_on_the_right_signals():
    configs = rb.select(rb.load_controllers(), ["nlc"], [0.005])
    points = {(p.params["criterion"], p.params["parameter"], p.params["value"]): p for p in rb.points(configs, rb.QUICK_GRIDS)}
    s = load_scenario(configs[0].scenario, overrides=points[("model", "J1", 1.5)].overrides)
    assert s.nodes["plant"].parameters["J1"] == pytest.approx(0.33)
    assert all("J1" not in n.parameters for name, n in s.nodes.items() if name != "plant")
    s = load_scenario(configs[0].scenario, overrides=points[("delay", "", 0.02)].overrides)
    edges = {(str(a), str(b)) for a, b in s.connections}
    assert {
        ("plant.phi_meas", "meas_phi.u"),
        ("meas_phi.y", "filter.phi_meas"),
        ("plant.psi_meas", "meas_psi.u"),
        ("meas_psi.y", "filter.psi_meas"),
    } <= edges
    assert s.nodes["meas_phi"].parameters["transport_delay"] == 0.02
    s = load_scenario(configs[0].scenario, overrides=points[("vel_noise", "", 0.5)].overrides)
    edges = {(str(a), str(b)) for a, b in s.connections}
    assert {
        ("filter.phid", "vel_phi.u"),
        ("vel_phi.y", "outer.phid"),
        ("vel_phi.y", "inner.phid"),
        ("vel_psi.y", "outer.psid"),
        ("filter.phi", "outer.phi"),
    } <= edges
    assert s.nodes["vel_phi"].parameters["seed"] != s.nodes["vel_psi"].parameters["seed"]
    s = load_scenario(configs[0].scenario, overrides=points[("volt_response", "", 0.1)].overrides)
    edges = {(str(a), str(b)) for a, b in s.connections}
    assert {("inner.u", "volt.u"), ("volt.y", "plant.u")} <= edges and ("inner.u", "plant.u") not in edges


def test_noise_levels_pass_on_a_majority_and_the_score_is_the_mean():
    configs = rb.select(rb.load_controllers(), ["nlc"], [0.2])
    rows = []

    def row(criterion, value, success, status="ok"):
        rows.append({"controller": "nlc", "h_sub": 0.2, "criterion": criterion, "value": value, "success": success, "status": status})

    for s in (True, True, False):
        row("vel_noise", 0.1, s)  # 2 of 3: the level passes
    for s in (True, False, False):
        row("vel_noise", 0.2, s)  # 1 of 3: fails
    row("model", 1.0, True)
    row("model", 1.5, None, status="timeout")  # a timeout counts as a failure
    for c in ("volt_noise", "volt_response", "delay", "perturbation"):
        row(c, 0.0, True)
    result = rb.scores(pa.Table.from_pylist(rows), configs, rb.QUICK_GRIDS)[0]
    assert result["vel_noise"] == 0.5 and result["model"] == 0.5 and result["failed_runs"] == 1
    assert result["score"] == pytest.approx((0.5 + 0.5 + 4) / 6)


def test_unknown_controller_is_one_line_exit_2(capsys, tmp_path):
    assert main(["robustness", "nope", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown controller 'nope'" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_quick_prints_the_score_table_of_four_controllers_at_two_h_sub(tmp_path, capsys):
    out = tmp_path / "rq"
    assert main(["robustness", "--quick", "--out", str(out), "--workers", "2"]) == 0
    text = capsys.readouterr().out
    for label in ("NLC", "LQR", "MPC-1", "MPC-2"):
        for h in ("0.005", "0.2"):
            assert f"| {label} | {h} |" in text
    lines = (out / "scores.csv").read_text().splitlines()
    assert len(lines) == 1 + 8
    for line in lines[1:]:
        fractions = [float(x) for x in line.split(",")[2:9]]
        assert all(0.0 <= f <= 1.0 for f in fractions) and not any(math.isnan(f) for f in fractions)
        assert line.split(",")[-1] == "0"  # no error or timeout rows
        # Factor 1.0 is the nominal plant for each of the 8 parameters, and every nominal run of these
        # eight configurations balances (measured, docs/robustness.md): at least 8 of the 40 model runs pass.
        assert fractions[0] >= 8 / 40
    assert all((out / f"{c}.png").stat().st_size > 0 for c in (*rb.CRITERIA, "score"))


@pytest.mark.slow
def test_channel_points_run_in_fmu_mode_like_in_process(tmp_path):
    from pendubot.studies.sweep import run_sweep
    from pendubot.studies.sweep_results import read_results

    configs = rb.select(rb.load_controllers(), ["nlc"], [0.005])
    chosen = [
        p
        for p in rb.points(configs, rb.QUICK_GRIDS)
        if (p.params["criterion"], p.params["value"]) in (("delay", 0.02), ("volt_response", 0.55))
    ]
    assert len(chosen) == 2
    tables = {}
    for mode in ("fmu", "inprocess"):
        job = rb.job(configs, rb.QUICK_GRIDS, mode, timeout=300)
        summary = run_sweep(job, lambda: iter(chosen), tmp_path / mode, workers=1, progress=False)
        assert summary.counts["ok"] == 2, summary
        rows = read_results(summary.out_dir).to_pylist()
        tables[mode] = sorted((r["criterion"], r["success"], r["max_abs_psi"]) for r in rows)
    # The FMUs run the same block code as the in-process mode (tests/test_fmu.py checks equality run by run).
    assert tables["fmu"] == tables["inprocess"]


def test_perturbations_follow_the_leaderboards_draw_and_reach_both_joints():
    """3 Gaussian pulses per joint, centres at least `spacing` apart (and from t = 0), the last by
    T - spacing; sigma and |amplitude| in their ranges; the same pulses for every controller."""
    g = rb.QUICK_GRIDS
    by_controller = {}
    for name in ("nlc", "lqr"):
        configs = rb.select(rb.load_controllers(), [name], [0.005])
        by_controller[name] = [p for p in rb.points(configs, g) if p.params["criterion"] == "perturbation"]
    assert [p.params["pulses"] for p in by_controller["nlc"]] == [p.params["pulses"] for p in by_controller["lqr"]]
    rng = np.random.default_rng(7)
    for _ in range(200):
        pulses = rb.pulse_train(rng, g, rb.DURATION)
        assert sorted(p.joint for p in pulses) == [1, 1, 1, 2, 2, 2]
        centres = sorted(p.centre for p in pulses)
        assert centres[0] >= g.spacing and centres[-1] <= rb.DURATION - g.spacing + 1e-12
        assert min(np.diff(centres)) >= g.spacing - 1e-12
        assert all(g.sigma[0] <= p.sigma <= g.sigma[1] for p in pulses)
        assert all(g.amplitude[0] <= abs(p.amplitude) <= g.amplitude[1] for p in pulses)


def test_pulse_tables_map_the_joint_torques_onto_the_arm_and_pendulum_coordinates():
    pulses = [rb.Pulse(1, 2.0, 0.05, 1.5), rb.Pulse(2, 2.1, 0.08, -0.7), rb.Pulse(2, 6.0, 0.1, 0.4)]
    tables = rb.pulse_tables(pulses, rb.DURATION)

    def gauss(p, t):
        return p.amplitude * np.exp(-((t - p.centre) ** 2) / (2 * p.sigma**2))

    for name, signs in (("tau_arm", (1, -1, -1)), ("tau_d", (0, 1, 1))):
        table = dict((round(t / 0.005), v) for t, v in tables[name])
        for k in (400, 410, 420, 1200, 1190):
            t = k * 0.005
            assert table[k] == pytest.approx(sum(s * gauss(p, t) for s, p in zip(signs, pulses)), abs=1e-12)
        times = [t for t, _ in tables[name]]
        assert times == sorted(times) and tables[name][-1][1] == 0.0
        assert min(times) >= 2.1 - 5 * 0.08 - 0.005 and max(times) <= 6.0 + 5 * 0.1 + 0.01
    # Between the two groups of pulses both inputs are exactly zero.
    zero_from = max(t for t, _ in tables["tau_d"] if t < 4.0)
    assert dict(map(tuple, tables["tau_d"]))[zero_from] == 0.0


def test_leaderboard_protocol_runs_the_double_pendulum_pendubot_everywhere_and_leaves_out_what_eq21_cannot_hold():
    lb = rb.PROTOCOLS["leaderboard"]
    configs = rb.select(rb.load_controllers(lb.controllers_file), ["su_nlc"], None)
    points = rb.points(configs, lb.grids, lb)
    model = {}
    for p in points:
        if p.params["criterion"] == "model":
            model.setdefault(p.params["parameter"], []).append(p.params["value"])
    # Ir, b2 and cf2 only at 0 (eq. 2.1 has no such terms); negative friction is refused by the plant.
    assert model["Ir"] == [0.0] and model["b2"] == [0.0] and model["cf2"] == [0.0]
    assert model["b1"] == pytest.approx(np.linspace(0.0, 0.1, 11)) and len(model["cf1"]) == 11
    assert all(len(model[k]) == 21 for k in ("m1r1", "I1", "m2r2", "m2", "I2"))
    delays = [p.params["value"] for p in points if p.params["criterion"] == "delay"]
    assert delays == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])  # whole 5 ms ticks of 0-40 ms
    assert max(p.params["value"] for p in points if p.params["criterion"] == "volt_response") < 2.0
    assert sum(p.params["criterion"] == "vel_noise" for p in points) == 21 * 10
    s = load_scenario(
        configs[0].scenario, overrides=next(p for p in points if p.params["parameter"] == "m2r2" and p.params["value"] < 0.15).overrides
    )
    dp = rb.eq21_parameters(rb.LEADERBOARD_PENDUBOT)
    for name, node in s.nodes.items():
        if name != "plant" and "J1" in node.parameters:
            assert node.parameters["J"] == pytest.approx(dp["J"])  # controllers keep the nominal model
    assert s.nodes["plant"].parameters["J"] == pytest.approx(0.2 * 0.119964991432)
    assert s.nodes["plant"].parameters["g2"] == pytest.approx(9.81 * 0.119964991432)
    assert s.nodes["plant"].parameters["b"] == pytest.approx(6.0 / 5.0)


def test_protocol_names_of_the_cli_are_the_protocols():
    from pendubot.robustness import PROTOCOL_NAMES

    assert set(PROTOCOL_NAMES) == set(rb.PROTOCOLS)


@pytest.mark.slow
def test_leaderboard_quick_scores_the_swing_up_cascade(tmp_path, capsys):
    out = tmp_path / "lb"
    assert main(["robustness", "--protocol", "leaderboard", "--quick", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    assert "| Swing-up + NLC | 0.005 |" in capsys.readouterr().out
    row = (out / "scores.csv").read_text().splitlines()[1].split(",")
    assert row[-1] == "0"  # no error or timeout rows
    # The nominal swing-up and balance reaches the goal (from 11 starts phi0 = pi + k 1e-6, k = -5..5,
    # for su_nlc and su_lqr alike: caught at 0.72 s); the model runs at Ir = b2 = cf2 = 0 are nominal.
    from pendubot.studies.sweep_results import read_results

    rows = read_results(out / "runs").to_pylist()
    nominal = [r for r in rows if r["criterion"] == "model" and r["parameter"] in ("Ir", "b2", "cf2")]
    assert len(nominal) == 3 and all(r["goal_success"] for r in nominal)
    assert float(row[2]) >= 3 / 34


@pytest.mark.parametrize(
    "final, expected",
    [
        ((2 * math.pi + 0.1, 0.5, 2 * math.pi, 0.2), True),  # a turn more of both links is upright
        ((0.3, 0.0, -0.1, 0.0), False),  # elbow angle phi - psi = 0.4 > 0.35
        ((0.0, 1.5, 0.0, 0.6), True),  # elbow velocity 0.9 < 1
        ((0.0, 1.7, 0.0, 0.6), False),  # elbow velocity 1.1
        ((0.0, 0.0, 0.0, -1.05), False),  # shoulder velocity
    ],
)
def test_goal_success_is_the_leaderboards_final_state_check_in_its_joint_coordinates(final, expected):
    from cosim.graph import Outcome, Stop
    from pendubot.studies.sweep_metrics import Criteria, compute

    scenario = load_scenario("cosim/scenarios/nlc_5ms.toml")
    columns = {"time": np.array([0.0, 0.005])}
    for name, value in zip(("phi", "phid", "psi", "psid"), final):
        columns[f"plant.{name}"] = np.array([3.0, value])
    assert compute(["goal_success"], columns, scenario, Outcome(1, Stop.COMPLETED, "completed"), Criteria()) == {"goal_success": expected}
    assert (
        compute(["goal_success"], columns, scenario, Outcome(1, Stop.LOSS_OF_CONTROL, "loss of control"), Criteria())["goal_success"]
        is False
    )
