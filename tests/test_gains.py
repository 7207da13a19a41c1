"""Least-squares gain estimate of eq. 6.2 and `pendubot estimate-gains` on a simulation CSV and a HIL log."""

import csv

import numpy as np
import pytest
from conftest import derived_scenario

from cosim.master import run
from cosim.scenario import load_scenario
from pendubot.cli import main
from pendubot.studies.gains import estimate_from_log, estimate_gains
from pendubot_fmu.controllers.design import candidate_weights, lqr_design
from pendubot_fmu.model import TABLE_2_1


def test_recovers_a_known_linear_law():
    rng = np.random.default_rng(0)
    eta = rng.normal(0.0, [0.01, 0.02], size=(5000, 2))
    K = np.array([3.16, 5.25])
    est = estimate_gains(-(eta @ K), eta[:, 0], eta[:, 1])
    assert est.K == pytest.approx(K, rel=1e-12) and est.residual_rms < 1e-12 and est.n == 5000
    noisy = estimate_gains(-(eta @ K) + rng.normal(0.0, 1e-3, 5000), eta[:, 0], eta[:, 1])
    assert noisy.K == pytest.approx(K, rel=0.02) and 0.0 < noisy.relative_residual < 0.1


def test_degenerate_regressors_are_an_error():
    with pytest.raises(ValueError, match="rank < 2"):
        estimate_gains([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [2.0, 4.0, 6.0])
    with pytest.raises(ValueError, match="samples"):
        estimate_gains([1.0, 2.0], [1.0, 2.0, 3.0], [2.0, 4.0, 6.0])


@pytest.fixture(scope="module")
def nlc_log(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gains")
    scenario = load_scenario(derived_scenario(tmp, "fig6_01_nlc_c5_5ms", "nlc_gains", "duration = 15.0\n"))
    return run(scenario, "inprocess", tmp, plot=False, progress=False).csv_path


def test_nlc_at_5ms_gives_its_design_gains(nlc_log):
    est, yref, node = estimate_from_log(nlc_log)
    K = lqr_design(*candidate_weights(5), TABLE_2_1["g2"]).K
    # the NLC law is linear in eta up to arcsin(lambda) and sin(psi - phi): measured within 1 % (Table 6.1: [3.18 5.33])
    assert est.K == pytest.approx(K, rel=0.03) and yref == "outer.yref" and node == "filter"


def test_command_on_a_simulation_csv(nlc_log, capsys):
    assert main(["estimate-gains", str(nlc_log)]) == 0
    out = capsys.readouterr().out
    assert "K_hat = [3.1" in out and "residual: rms" in out


def test_command_on_a_hil_log(nlc_log, tmp_path, capsys):
    """A HIL log: the rig node's phi/phid/psi/psid (decoded angles, backward differences), hil.* columns, no filter
    velocities."""
    with open(nlc_log, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    keep = [i for i, name in enumerate(header) if not name.startswith("filter.")]
    log = tmp_path / "run.hil.csv"
    with open(log, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([header[i] for i in keep] + ["hil.read_us", "hil.command_v"])
        for row in rows[1:]:
            w.writerow([row[i] for i in keep] + ["40.0", "0.0"])
    assert main(["estimate-gains", str(log), "--start", "1"]) == 0
    out = capsys.readouterr().out
    assert "states = plant.phi" in out and "K_hat = [" in out


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "cannot read"),
        ("time,outer.lam\n0.0,1.0\n", "no column '*.yref'"),
        ("time,outer.yref,plant.phi\n0.0,1.0,2.0\n", "no node with all four columns"),
        ("not,a\ncsv,file,at all\n", "not a result CSV"),
    ],
)
def test_bad_logs_exit_2_with_one_line(tmp_path, capsys, content, message):
    path = tmp_path / "bad.csv"
    if content is not None:
        path.write_text(content)
    assert main(["estimate-gains", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and str(path) in err
