"""Scenario files: every shipped scenario loads; every bad input gets a one-line error naming file and field."""
import math
from pathlib import Path

import pytest

from conftest import SCENARIOS
from cosim.scenario import ScenarioError, execution_order, load_scenario
from pendubot.cli import main

BASE = (SCENARIOS / "nlc_5ms.toml").as_posix()


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    s = load_scenario(path)
    assert s.name == path.stem and s.duration >= 10.0 and s.description
    order = execution_order(s.nodes, s.connections)
    assert order[0] == "filter" and order[-1] == "plant"
    if "inner" in s.nodes:                  # the cascades; the full-state LQR (lqr4_5ms) has no inner loop
        assert order.index("outer") < order.index("inner")
    if "supervisor" in s.nodes:             # the supervisor guards the arm; the scenario sets no limit
        assert s.limits == {}
    elif "exc" in s.nodes:                  # an identification experiment: the arm's distance from hanging
        assert [(str(p), v) for p, v in s.limits.items()] == [("exc.excursion", 1.5)]
    else:
        assert s.limits == {next(p for p in s.limits): math.pi / 2}


def test_extends_merges_tables_and_sub_sampling_is_declared():
    s = load_scenario(SCENARIOS / "lqr_200ms.toml")
    assert s.nodes["outer"].fmu == "lqr" and s.nodes["outer"].n_ticks == 40 and s.nodes["outer"].delay == 1
    assert s.nodes["plant"].parameters == {"phi0": 0.1, "psi0": 0.2}


BAD = {
    "unknown FMU": ('[nodes.outer]\nfmu = "mpc9"\n', "nodes.outer.fmu: unknown FMU 'mpc9'"),
    "unknown node": ('connections = [["plant.phi_meas", "flter.phi_meas"]]\n', "connections[0][1]: unknown node 'flter'"),
    "unknown variable": ('record = ["plant.theta"]\n', "record[0]: 'plant.theta': plant has no input or output 'theta'"),
    "input to input": ('connections = [["filter.phi_meas", "plant.u"]]\n',
                       "connections[0][0]: mismatched causality: 'filter.phi_meas' is an input, expected an output"),
    "output to output": ('connections = [["plant.phi", "filter.phi"]]\n',
                         "connections[0][1]: mismatched causality: 'filter.phi' is an output, expected an input"),
    "unconnected input": ('connections = [["plant.phi_meas", "filter.phi_meas"]]\n',
                          "nodes.plant: unconnected input 'plant.u' (motor voltage command ubar)"),
    "rate not a multiple": ('[nodes.outer]\nperiod = 0.007\n', "nodes.outer.period: must be a positive integer multiple of 5 ms"),
    "rate zero": ('[nodes.outer]\nperiod = 0.0\n', "nodes.outer.period: must be a positive integer multiple of 5 ms"),
    "rate negative": ('[nodes.outer]\nperiod = -0.005\n', "nodes.outer.period: must be a positive"),
    "eps zero": ('[nodes.inner.parameters]\neps = 0.0\n', "nodes.inner.parameters.eps: must be > 0"),
    "eps negative": ('[nodes.inner.parameters]\neps = -0.05\n', "nodes.inner.parameters.eps: must be > 0"),
    "non-PSD Q": ('[nodes.outer]\nfmu = "lqr"\nparameters = { candidate = 0, q11 = 1.0, q12 = 2.0, q22 = 1.0 }\n',
                  "nodes.outer.parameters.Q: must be positive semi-definite"),
    "unknown parameter": ('[nodes.inner.parameters]\nepsilon = 0.05\n', "nodes.inner.parameters.epsilon: unknown parameter"),
    "wrong type": ('[nodes.inner.parameters]\neps = "fast"\n', "nodes.inner.parameters.eps: expected Real"),
    "malformed TOML": ('[nodes.outer\nfmu = "nlc"\n', "malformed TOML"),
    "delay": ('[nodes.outer]\ndelay = 2\n', "nodes.outer.delay: must be 0 or 1"),
    "double drive": ('connections = [["plant.phi_meas", "filter.phi_meas"], ["plant.psi_meas", "filter.phi_meas"]]\n',
                     "connections[1][1]: input 'filter.phi_meas' is already driven by connections[0]"),
    "duration": ('duration = 1.0001\n', "duration: must be a positive integer multiple of 5 ms"),
    "unknown key": ('stop_time = 3.0\n', "stop_time: unknown key"),
    "disturbance on driven input": ('disturbances = [{ to = "plant.u", start = 1.0, duration = 0.1, value = 1.0 }]\n',
                                    "disturbances[0].to: input 'plant.u' is already driven"),
    "limit": ('limits = { "plant.psi" = -1.0 }\n', "limits.plant.psi: expected a positive bound"),
    "period parameter": ('[nodes.inner.parameters]\nperiod = 0.01\n', "nodes.inner.parameters.period: set the node's period"),
}


def _write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(f'extends = "{BASE}"\nname = "bad"\n{body}')
    return path


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_refused_with_file_and_field(tmp_path, case):
    body, expected = BAD[case]
    path = _write(tmp_path, body)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and expected in message, message
    assert "\n" not in message


@pytest.mark.parametrize("case", ["unknown FMU", "eps zero", "malformed TOML", "non-PSD Q"])
def test_cli_refuses_bad_input_before_writing_anything(tmp_path, capsys, case):
    path = _write(tmp_path, BAD[case][0])
    out = tmp_path / "results"
    code = main(["simulate", str(path), "--mode", "inprocess", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and str(path) in err and BAD[case][1] in err
    assert not out.exists()


def test_algebraic_loop_is_refused(tmp_path):
    path = tmp_path / "loop.toml"
    path.write_text("""
duration = 1.0
connections = [["a.yref", "b.phi"], ["b.yref", "a.phi"]]
[nodes.a]
fmu = "nlc"
[nodes.b]
fmu = "nlc"
""")
    with pytest.raises(ScenarioError, match=r"loop.toml: connections: algebraic loop"):
        load_scenario(path)


def test_circular_extends(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\nduration = 1.0\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\nduration = 1.0\n')
    with pytest.raises(ScenarioError, match="extends: circular"):
        load_scenario(tmp_path / "a.toml")


def test_overrides_merge_after_extends_and_before_validation():
    path = SCENARIOS / "lqr_200ms.toml"
    scenario = load_scenario(path, overrides={"duration": 2.0, "nodes": {"plant": {"parameters": {"J1": 0.3}},
                                                                        "outer": {"period": 0.4}}})
    assert scenario.n_ticks == 400
    assert scenario.nodes["plant"].parameters == {"phi0": 0.1, "psi0": 0.2, "J1": 0.3}
    assert scenario.nodes["outer"].n_ticks == 80 and scenario.nodes["outer"].delay == 1
    assert load_scenario(path).nodes["plant"].parameters == {"phi0": 0.1, "psi0": 0.2}


def test_override_changing_a_node_fmu_drops_its_parameters():
    scenario = load_scenario(SCENARIOS / "nlc_5ms.toml", overrides={"nodes": {"outer": {"fmu": "lqr"}}})
    assert scenario.nodes["outer"].fmu == "lqr" and scenario.nodes["outer"].parameters == {}


@pytest.mark.parametrize("overrides, expected", [
    ({"nodes": {"plant": {"parameters": {"J1": -1.0}}}}, "nodes.plant.parameters.J1: must be > 0"),
    ({"nodes": {"plant": {"parameters": {"mass": 1.0}}}}, "nodes.plant.parameters.mass: unknown parameter"),
    ({"duration": 0.003}, "duration: must be a positive integer multiple of 5 ms"),
    ({"bogus": 1}, "bogus: unknown key"),
])
def test_bad_overrides_name_the_file_and_field(overrides, expected):
    path = SCENARIOS / "nlc_5ms.toml"
    with pytest.raises(ScenarioError) as err:
        load_scenario(path, overrides=overrides)
    assert str(err.value).startswith(f"{path}: ") and expected in str(err.value), str(err.value)
