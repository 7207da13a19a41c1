"""Master semantics: same-tick propagation, zero-order hold of sub-sampled blocks, delay, loss of control, CLI."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import derived_scenario, read_columns

from cosim.master import Stop, run
from cosim.scenario import load_scenario
from pendubot.cli import main
from pendubot_fmu.controllers import InnerLoop
from pendubot_fmu.registry import BLOCKS

OUTER_ONLY = """
duration = 0.5
limits = {{}}
record = ["outer.yref", "outer.eta1"]
disturbances = [
  {{ to = "outer.phi", kind = "step", start = 0.0, value = 0.0 }},
  {{ to = "outer.phid", kind = "step", start = 0.0, value = 0.0 }},
  {{ to = "outer.psi", kind = "step", start = {start}, value = 0.2 }},
  {{ to = "outer.psid", kind = "step", start = 0.0, value = 0.0 }},
]
[nodes.outer]
fmu = "nlc"
period = 0.025
delay = {delay}
"""


def first_change(values):
    return int(np.argmax(values != values[0]))


@pytest.mark.parametrize("start, delay, expected_tick", [(0.1, 0, 20), (0.11, 0, 25), (0.1, 1, 25), (0.11, 1, 30)])
@pytest.mark.parametrize("mode", ["inprocess", "fmu"])
def test_sub_sampled_block_holds_and_delays(tmp_path, fmu_dir, mode, start, delay, expected_tick):
    path = tmp_path / "outer.toml"
    path.write_text(OUTER_ONLY.format(start=start, delay=delay))
    result = run(load_scenario(path), mode, tmp_path / "out", fmu_dir, plot=False, progress=False)
    assert result.ok
    yref = read_columns(result.csv_path)["outer.yref"]
    assert first_change(yref) == expected_tick
    changes = np.nonzero(np.diff(yref))[0] + 1
    assert np.all(changes % 5 == 0)  # outputs change only at activations (zero-order hold)


def test_controllers_act_on_the_samples_of_the_same_tick(tmp_path):
    extra = (
        'record = ["plant.phi_meas", "plant.psi_meas", "filter.phi", "filter.phid", "filter.psi", "filter.psid",'
        ' "outer.yref", "inner.u", "plant.u_applied"]\n'
    )
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "order", extra + "duration = 1.0\n"))
    data = read_columns(run(scenario, "inprocess", tmp_path / "out", plot=False, progress=False).csv_path)
    inner = InnerLoop(eps=0.05)
    for k in (0, 1, 57, 150):
        u = inner.step(
            k, 1, [data["filter.phi"][k], data["filter.phid"][k], data["filter.psi"][k], data["filter.psid"][k], data["outer.yref"][k]]
        )[0]
        assert u == data["inner.u"][k]
    # the voltage the plant reports at tick k+1 is what the inner loop computed at tick k (after the DAC)
    assert np.allclose(data["plant.u_applied"][1:], np.round(data["inner.u"][:-1] / 5 * 2048) * 5 / 2048)


def test_loss_of_control_stops_and_keeps_rows(tmp_path):
    extra = "[nodes.inner.parameters]\neps = 0.05\n[nodes.outer.parameters]\ndrop_phid = true\n"
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "lost", extra))
    result = run(scenario, "inprocess", tmp_path / "out", progress=False)
    assert not result.ok and result.reason is Stop.LOSS_OF_CONTROL
    assert result.message.startswith("loss of control at t = ") and "|plant.psi|" in result.message
    data = read_columns(result.csv_path)
    assert len(data["time"]) == result.ticks + 1 == result.rows
    assert abs(data["plant.psi"][-1]) > np.pi / 2 >= np.max(np.abs(data["plant.psi"][:-1]))
    assert result.png_path.exists()


def test_cli_main_job_writes_results_plot_and_summary(tmp_path, fmu_dir, capsys):
    out = tmp_path / "results"
    code = main(["simulate", "nlc_5ms", "--out", str(out), "--fmu-dir", str(fmu_dir), "-q"])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "nlc_5ms.summary.json").read_text())
    assert summary["ok"] and summary["mode"] == "fmu" and summary["rows"] == 3001
    assert (out / "nlc_5ms.png").stat().st_size > 10_000
    data = read_columns(out / "nlc_5ms.csv")
    for column in ("plant.phi", "plant.phid", "plant.psi", "plant.psid", "outer.yref", "inner.u"):
        assert column in data


def test_cli_reports_loss_of_control_with_nonzero_exit(tmp_path, capsys):
    extra = "[nodes.inner.parameters]\neps = 0.05\n[nodes.outer.parameters]\ndrop_phid = true\n"
    path = derived_scenario(tmp_path, "nlc_5ms", "lost_cli", extra)
    code = main(["simulate", str(path), "--mode", "inprocess", "--out", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "FAILED: loss of control" in err
    assert json.loads((tmp_path / "out" / "lost_cli.summary.json").read_text())["ok"] is False


@pytest.mark.slow
def test_cli_build_and_validate(tmp_path, capsys):
    assert main(["build", "--out", str(tmp_path)]) == 0
    assert main(["validate", "--dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count(": 0 problem(s)") == len(BLOCKS)


def _mappings() -> int:
    with open("/proc/self/maps") as f:
        return sum(1 for line in f if ".so" in line)


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc/self/maps (Linux)")
def test_many_fmu_runs_in_one_process_map_each_fmu_binary_once(tmp_path, fmu_dir):
    """pythonfmu's binaries never unload: a run that unpacked its FMUs anew mapped another copy of each
    (24 mappings and 1.1 MB per run of the 4-FMU cascade, until dlopen fails in a long sweep)."""
    scenario = load_scenario(derived_scenario(tmp_path, "nlc_5ms", "short", "duration = 0.1\n"))
    counts = []
    for _ in range(4):
        assert run(scenario, "fmu", tmp_path / "out", fmu_dir, plot=False, progress=False).ok
        counts.append(_mappings())
    assert counts[1] == counts[2] == counts[3], counts
