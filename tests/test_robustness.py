"""Robustness benchmark: controllers table, channel wiring, grids, scores; the --quick table (slow)."""
import math

import pyarrow as pa
import pytest

from cosim.scenario import load_scenario
from pendubot.studies import robustness as rb
from pendubot.cli import main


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
    assert per_criterion == {"model": 8 * len(g.model_factors), "vel_noise": len(g.vel_noise) * g.noise_repeats,
                             "volt_noise": len(g.volt_noise) * g.noise_repeats,
                             "volt_response": len(g.volt_response), "delay": len(g.delay),
                             "perturbation": g.perturbations}
    assert len({p.run_id for p in points}) == len(points)
    for p in points:
        scenario = load_scenario(configs[0].scenario, overrides=p.overrides)
        assert scenario.duration == rb.DURATION


def test_errors_apply_to_the_plant_only_and_channels_sit_on_the_right_signals():
    configs = rb.select(rb.load_controllers(), ["nlc"], [0.005])
    points = {(p.params["criterion"], p.params["parameter"], p.params["value"]): p
              for p in rb.points(configs, rb.QUICK_GRIDS)}
    s = load_scenario(configs[0].scenario, overrides=points[("model", "J1", 1.5)].overrides)
    assert s.nodes["plant"].parameters["J1"] == pytest.approx(0.33)
    assert all("J1" not in n.parameters for name, n in s.nodes.items() if name != "plant")
    s = load_scenario(configs[0].scenario, overrides=points[("delay", "", 0.02)].overrides)
    edges = {(str(a), str(b)) for a, b in s.connections}
    assert {("plant.phi_meas", "meas_phi.u"), ("meas_phi.y", "filter.phi_meas"),
            ("plant.psi_meas", "meas_psi.u"), ("meas_psi.y", "filter.psi_meas")} <= edges
    assert s.nodes["meas_phi"].parameters["transport_delay"] == 0.02
    s = load_scenario(configs[0].scenario, overrides=points[("vel_noise", "", 0.5)].overrides)
    edges = {(str(a), str(b)) for a, b in s.connections}
    assert {("filter.phid", "vel_phi.u"), ("vel_phi.y", "outer.phid"), ("vel_phi.y", "inner.phid"),
            ("vel_psi.y", "outer.psid"), ("filter.phi", "outer.phi")} <= edges
    assert s.nodes["vel_phi"].parameters["seed"] != s.nodes["vel_psi"].parameters["seed"]
    s = load_scenario(configs[0].scenario, overrides=points[("volt_response", "", 0.1)].overrides)
    edges = {(str(a), str(b)) for a, b in s.connections}
    assert {("inner.u", "volt.u"), ("volt.y", "plant.u")} <= edges and ("inner.u", "plant.u") not in edges


def test_noise_levels_pass_on_a_majority_and_the_score_is_the_mean():
    configs = rb.select(rb.load_controllers(), ["nlc"], [0.2])
    rows = []

    def row(criterion, value, success, status="ok"):
        rows.append({"controller": "nlc", "h_sub": 0.2, "criterion": criterion, "value": value, "success": success,
                     "status": status})

    for s in (True, True, False):
        row("vel_noise", 0.1, s)             # 2 of 3: the level passes
    for s in (True, False, False):
        row("vel_noise", 0.2, s)             # 1 of 3: fails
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
        assert line.split(",")[-1] == "0"                  # no error or timeout rows
        # Factor 1.0 is the nominal plant for each of the 8 parameters, and every nominal run of these
        # eight configurations balances (measured, docs/robustness.md): at least 8 of the 40 model runs pass.
        assert fractions[0] >= 8 / 40
    assert all((out / f"{c}.png").stat().st_size > 0 for c in (*rb.CRITERIA, "score"))


@pytest.mark.slow
def test_channel_points_run_in_fmu_mode_like_in_process(tmp_path):
    from pendubot.studies.sweep import read_results, run_sweep

    configs = rb.select(rb.load_controllers(), ["nlc"], [0.005])
    chosen = [p for p in rb.points(configs, rb.QUICK_GRIDS)
              if (p.params["criterion"], p.params["value"]) in (("delay", 0.02), ("volt_response", 0.55))]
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
