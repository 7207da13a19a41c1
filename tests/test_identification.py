"""Plant identification (docs/identification.md): the regressor against eq. 2.1, the excitation block,
the accuracy on an altered plant, the cascade designed on the result, and ``pendubot identify``'s bad input."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cosim.master import run
from cosim.results import read_csv
from cosim.scenario import load_scenario
from pendubot.cli import main
from pendubot.studies.identification import identify
from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.controllers.excitation import Excitation
from pendubot_fmu.identification import NAMES, IdentificationError, parameter_vector, regressor
from pendubot_fmu.model import PendubotParameters, dynamics, sign
from pendubot_fmu.signals import chirp, multisine

SCENARIOS = Path(__file__).resolve().parents[1] / "cosim" / "scenarios"
EXPERIMENTS = ("ident_arm_multisine", "ident_free_swing")
#: The altered plant of the verification: J1 +15 %, b1 -30 %, c1 -20 %, g2 +10 % from Tables 2.1 and 5.1.
ALTERED = {"J1": 0.22 * 1.15, "b1": 0.5 * 0.7, "c1": 2.41 * 0.8, "g2": 0.36 * 1.1}
TRUTH = {"J1": ALTERED["J1"], "J2": 0.019, "J": 0.0185, "g1": 1.7, "g2": ALTERED["g2"], "b": 3.2,
         "b1": ALTERED["b1"], "c1": ALTERED["c1"], "c2": 0.0}
#: Measurement noise of the rig-like logs (rad): about half a 14-bit encoder count (3.8e-4 rad).
NOISE = 2e-4


def test_regressor_times_true_parameters_is_eq_2_1():
    """At random states and voltages, the accelerations of model.dynamics (eq. 2.1 solved) make both rows 0."""
    rng = np.random.default_rng(4)
    p = PendubotParameters(J1=0.25, J2=0.02, J=0.018, g1=1.6, g2=0.4, b=3.1)
    b1, c1, c2 = 0.45, 2.2, 0.03
    acc = dynamics(p, b1, c2)
    rows = []
    for _ in range(50):
        phi, psi = rng.uniform(-math.pi, math.pi, 2)
        phid, psid = rng.uniform(-5.0, 5.0, 2)
        u = rng.uniform(-5.0, 5.0)
        phidd, psidd = acc(phi, phid, psi, psid, p.b * u - c1 * sign(psid), 0.0)
        rows.append((phi, phid, phidd, psi, psid, psidd, u))
    arm, pend = regressor(*np.array(rows).T)
    theta = parameter_vector(p, b1, c1, c2)
    assert np.max(np.abs(arm @ theta)) < 1e-12
    assert np.max(np.abs(pend @ theta)) < 1e-12


def test_excitation_signals_and_guard():
    t = np.arange(0, 5.0, 0.005)
    ms = np.array([multisine(x, 1.2, 0.6, 3.0, 0.2) for x in t])
    assert np.sqrt(np.mean(ms**2)) == pytest.approx(1.2, rel=1e-9)      # 5 s is one common period (1 / 0.2 Hz)
    assert chirp(0.0, 2.0, 1.0, 3.0, 10.0) == 0.0 and chirp(10.5, 2.0, 1.0, 3.0, 10.0) == 0.0
    # instantaneous frequency f_low + (f_high - f_low) t / sweep: a quarter period after t = 0 at 1 Hz
    assert chirp(0.25, 2.0, 1.0, 1.0, 10.0) == pytest.approx(2.0)
    exc = Excitation(kind="pulse", amplitude=1.5, length=0.3, psi_bound=1.0)
    assert exc.step(0, 1, [math.pi])[0] == 1.5
    assert exc.step(1, 1, [math.pi - 1.1]) == (0.0, pytest.approx(1.1))   # out of bounds: 0 V
    assert exc.step(60, 1, [math.pi])[0] == 0.0                             # after the pulse
    with pytest.raises(ParameterError, match="f_low"):
        Excitation(f_low=4.0, f_high=3.0)


def experiment_logs(tmp: Path, quantised: bool) -> list[Path]:
    """The shipped experiments run on the altered plant; with or without the rig's quantisation and noise."""
    plant = dict(ALTERED, noise_std=NOISE, seed=7) if quantised else dict(ALTERED, dac_bits=0, encoder_bits=30)
    paths = []
    for name in EXPERIMENTS:
        sc = load_scenario(SCENARIOS / f"{name}.toml", {"nodes": {"plant": {"parameters": plant}}})
        result = run(sc, "inprocess", tmp, plot=False, progress=False)
        assert result.ok, result.message
        paths.append(result.csv_path)
    return paths


def relative_errors(values: dict) -> dict:
    return {n: abs(values[n] - TRUTH[n]) / TRUTH[n] for n in NAMES if TRUTH[n] and n != "b"}


def test_identified_within_one_percent_without_quantisation(tmp_path):
    """Exact angles and voltages: the error left is the differentiator's (a 21-sample Savitzky-Golay window
    smooths the stick-slip corners of the arm's motion; measured 0.4 % at most, on J2/g2)."""
    fit, checks = identify(experiment_logs(tmp_path, False), {"b": 3.2})
    errors = relative_errors(fit.values)
    assert max(errors.values()) < 0.01, errors
    assert abs(fit.values["c2"]) < 1e-3                                # the plant has no pendulum friction
    # re-simulated in 5 s pieces: measured NRMSE 0.023 / 0.073 (multisine phi / psi), 0.013 / 0.068 (free swing);
    # psi's is the larger because the arm rests most of the time, so psi's spread, the denominator, is small
    assert all(c.nrmse_phi < 0.05 and c.nrmse_psi < 0.15 for c in checks)


def test_identified_within_five_percent_with_quantisation_and_noise(tmp_path):
    """14-bit encoders, 12-bit DAC and 2e-4 rad noise: the acceleration noise enters the regressor's
    columns and biases the inertias low (errors in variables; measured 1.9 % at most, on g2, and 1.9-2.3 %
    over noise seeds 1-5 and perturbed starts); 5 % is about twice the worst of those."""
    fit, _ = identify(experiment_logs(tmp_path, True), {"b": 3.2})
    errors = relative_errors(fit.values)
    assert max(errors.values()) < 0.05, errors
    out = tmp_path / "identified.toml"
    assert main(["identify", *(str(p) for p in experiment_logs(tmp_path / "cli", True)), "--out", str(out)]) == 0
    assert (tmp_path / "identified.png").is_file()
    table = tomllib.loads(out.read_text())["nodes"]
    assert table["inner"]["parameters"]["c1"] == pytest.approx(TRUTH["c1"], rel=0.05)


def psi_cycle(tmp: Path, inner: dict, outer: dict, seed: int, k: int) -> float:
    """Peak-to-peak of psi over 20-60 s of nlc_5ms on the altered plant (noise seed ``seed``, start
    phi0 = 0.1 + k 1e-7 rad) with the given designs of the inner and the outer loop."""
    sc = load_scenario(SCENARIOS / "nlc_5ms.toml", {
        "duration": 60.0,
        "nodes": {"plant": {"parameters": dict(ALTERED, noise_std=NOISE, seed=seed, phi0=0.1 + k * 1e-7)},
                  "inner": {"parameters": inner}, "outer": {"parameters": outer}}})
    result = run(sc, "inprocess", tmp, plot=False, progress=False)
    assert result.ok, result.message
    d = read_csv(result.csv_path)
    return float(np.ptp(d["plant.psi"][d["time"] >= 20.0]))


@pytest.mark.slow
def test_cascade_on_identified_parameters_balances_the_altered_plant(tmp_path):
    """The NLC cascade designed on the identified parameters against the one designed on the truth, both on the
    altered plant with noise. The stick-slip limit cycle is chaotic (docs/testing.md): one run's psi peak-to-peak
    moves by 20 % with a 1e-7 rad change of the start, and the ratio of the two designs' ranges over 0.82-1.17
    across eight such starts. So the means over 12 runs (4 starts x 3 noise seeds) are compared: measured ratio
    0.88 (0.93 over 8 starts); the bound 1.05 is 'no larger' within three standard errors of that mean (0.05)."""
    fit, _ = identify(experiment_logs(tmp_path, True), {"b": 3.2})
    model = ("J1", "J2", "J", "g1", "g2", "b")
    ident_outer = {n: fit.values[n] for n in model}
    ident_inner = dict(ident_outer, b1=fit.values["b1"], c1=fit.values["c1"])
    true_outer = {n: TRUTH[n] for n in model}
    true_inner = dict(true_outer, b1=TRUTH["b1"], c1=TRUTH["c1"])
    runs = [(seed, k) for seed in (1, 2, 7) for k in range(4)]
    ident = np.mean([psi_cycle(tmp_path, ident_inner, ident_outer, s, k) for s, k in runs])
    matched = np.mean([psi_cycle(tmp_path, true_inner, true_outer, s, k) for s, k in runs])
    assert ident <= 1.05 * matched, (ident, matched)


def test_a_hil_log_without_phi_meas_is_read_from_the_rig_nodes_angles(tmp_path):
    """A HIL log's rig node phi, psi are the decoded angles: the same fit as from phi_meas, psi_meas."""
    paths = experiment_logs(tmp_path, False)
    hil_paths = []
    for path in paths:
        d = read_csv(path)
        columns = {"time": d["time"], "plant.phi": d["plant.phi_meas"], "plant.psi": d["plant.psi_meas"],
                   "plant.u_applied": d["plant.u_applied"], "hil.command_v": d["exc.u"]}
        out = tmp_path / f"{path.stem}.hil.csv"
        rows = zip(*columns.values())
        out.write_text(",".join(columns) + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
        hil_paths.append(out)
    assert identify(hil_paths, {"b": 3.2})[0].values == identify(paths, {"b": 3.2})[0].values
    sim_like = tmp_path / "sim_like.csv"                      # without hil.* the true-state columns are not used
    sim_like.write_text("\n".join(",".join(line.split(",")[:4]) for line in hil_paths[0].read_text().splitlines()))
    with pytest.raises(ValueError, match="no column plant.phi_meas"):
        identify([sim_like], {"b": 3.2})


def test_free_swing_alone_cannot_identify_the_arm(tmp_path):
    """The arm rests in static friction during the free swing: no arm rows, so J1, g1, b1, c1 are not excited."""
    path = experiment_logs(tmp_path, False)[1]
    with pytest.raises(IdentificationError, match="do not excite|rank"):
        identify([path], {"b": 3.2})


@pytest.fixture
def short_log(tmp_path) -> Path:
    path = tmp_path / "short.csv"
    rows = ["time,plant.phi_meas,plant.psi_meas,plant.u_applied"]
    rows += [f"{k * 0.005!r},3.0,3.1,0.0" for k in range(50)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("args, message", [
    (["{missing}"], "cannot read"),
    (["{nocol}"], "no column plant.u_applied"),
    (["{short}"], "only 50 rows"),
    (["{short}", "--fix", "Q=1"], "--fix Q: unknown parameter"),
    (["{short}", "--fix", "b"], "--fix b: expected NAME=VALUE"),
    (["{short}", "--fix", "J1=-1"], "--fix J1: must be > 0"),
    (["{short}", "--window", "20"], "--window: must be an odd number"),
    (["{short}", "--horizon", "-1"], "--horizon: must be a time >= 0"),
    (["{short}", "--out", "{out}", "--extends", "no_such_scenario"], "--extends: no such scenario"),
])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, short_log, capsys, args, message):
    nocol = tmp_path / "nocol.csv"
    nocol.write_text("time,plant.phi_meas,plant.psi_meas\n0.0,1.0,2.0\n")
    out = tmp_path / "out" / "x.toml"
    args = [a.format(missing=tmp_path / "missing.csv", nocol=nocol, short=short_log, out=out) for a in args]
    assert main(["identify", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not out.parent.exists()
