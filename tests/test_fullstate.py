"""Linear full-state LQR (no IOFL, no cascade): linearisation of eq. 2.1, gains, closed loop."""

import control
import numpy as np
import pytest
from conftest import derived_scenario, read_columns

from cosim.master import run
from cosim.scenario import load_scenario
from pendubot_fmu.controllers.fullstate import FullStateLQR, linearize_upright
from pendubot_fmu.model import PendubotParameters

P = PendubotParameters()


def test_linearisation_matches_the_linearised_mass_matrix():
    """Independent reference: at the upright cos(psi - phi) = 1, sin x = x, no velocity terms, so
    [[J2, J], [J, J1]] [phi_dd, psi_dd] = [g2 phi, g1 psi + b ubar]."""
    A, B = linearize_upright(P)
    Minv = np.linalg.inv([[P.J2, P.J], [P.J, P.J1]])
    stiffness = Minv @ np.diag([P.g2, P.g1])
    A_ref = np.zeros((4, 4))
    A_ref[0, 1] = A_ref[2, 3] = 1.0
    A_ref[1, [0, 2]], A_ref[3, [0, 2]] = stiffness
    B_ref = np.array([[0.0], [(Minv @ [0.0, P.b])[0]], [0.0], [(Minv @ [0.0, P.b])[1]]])
    # central differences of eq. 2.1 with a 1e-6 step: truncation about 1e-11 relative, 1e-8 is a wide margin
    assert A == pytest.approx(A_ref, rel=1e-8, abs=1e-8)
    assert B == pytest.approx(B_ref, rel=1e-12, abs=1e-12)
    # the upright is unstable (two real poles in the right half-plane: pendulum and arm)
    assert np.sum(np.linalg.eigvals(A).real > 0) >= 1


def test_gains_are_python_control_lqr_and_stabilise_the_linearisation():
    block = FullStateLQR(q_phi=50.0, q_psi=5.0)
    A, B = linearize_upright(P)
    K, _, _ = control.lqr(A, B, np.diag([50.0, 1.0, 5.0, 1.0]), [[1.0]])
    assert block.K == pytest.approx(np.asarray(K).ravel(), rel=1e-10)
    assert np.all(np.linalg.eigvals(A - B @ block.K.reshape(1, 4)).real < 0)
    discrete = FullStateLQR(period=0.02)
    assert np.all(np.abs(discrete.poles) < 1)


def test_law_with_friction_compensation_and_clamp():
    block = FullStateLQR()
    y = block.step_named(0, phi=0.01, phid=0.0, psi=0.0, psid=0.2)
    lin = -float(block.K @ np.array([0.01, 0.0, 0.0, 0.2]))
    assert y["u_lqr"] == pytest.approx(lin, rel=1e-12)
    assert y["u"] == pytest.approx(lin + (0.5 * 0.2 + 2.41) / 3.2, rel=1e-12)
    assert abs(block.step_named(0, phi=1.0)["u"]) == 5.0


def test_balances_the_rig_model(tmp_path):
    """lqr4_5ms as shipped: friction, 12-bit DAC, 14-bit encoders, filter, touch at 8 s."""
    result = run(load_scenario("cosim/scenarios/lqr4_5ms.toml"), "inprocess", tmp_path, plot=False, progress=False)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    last = data["time"] >= 10.0
    # the stiction limit cycle: measured over phi0 + k 1e-7, k = 0..7, at most 0.12 rad peak-to-peak in psi and
    # 0.017 rad in |phi| over the last 5 s (about twice that is the bound; a fallen pendulum is > 3 rad)
    assert np.ptp(data["plant.psi"][last]) < 0.25
    assert np.max(np.abs(data["plant.phi"][last])) < 0.035


def test_converges_without_friction_and_quantisation(tmp_path):
    extra = (
        "disturbances = []\n[nodes.plant.parameters]\nb1 = 0.0\nc1 = 0.0\ndac_bits = 0\nencoder_bits = 30\n"
        "[nodes.lqr.parameters]\nfriction_compensation = false\n"
    )
    scenario = load_scenario(derived_scenario(tmp_path, "lqr4_5ms", "lqr4_ideal", extra))
    result = run(scenario, "inprocess", tmp_path, plot=False, progress=False)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    last = data["time"] >= 14.0
    # the linear loop is exponentially stable (slowest pole -2 1/s): from 0.2 rad, 1e-3 after 14 s is a wide margin
    assert np.max(np.abs(data["plant.psi"][last])) < 1e-3 and np.max(np.abs(data["plant.phi"][last])) < 1e-3


@pytest.mark.slow
def test_fmu_mode_equals_inprocess(tmp_path, fmu_dir):
    scenario = load_scenario(derived_scenario(tmp_path, "lqr4_5ms", "lqr4_short", "duration = 10.0\n"))
    fmu = read_columns(run(scenario, "fmu", tmp_path / "fmu", fmu_dir, plot=False, progress=False).csv_path)
    ref = read_columns(run(scenario, "inprocess", tmp_path / "inp", plot=False, progress=False).csv_path)
    for name in ("plant.phi", "plant.psi", "lqr.u"):
        assert np.array_equal(fmu[name], ref[name]), name
