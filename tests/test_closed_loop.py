"""Closed loop in FMU mode from phi0 = 0.1 rad, psi0 = 0.2 rad at h_sub = 5 ms (PD, NLC, LQR).

Where the thresholds come from: the plant quantises both angles to 14-bit encoder counts
(2 pi / 16384 = 3.8e-4 rad) and, with the report's friction, has stiction, so the loop settles into a
limit cycle whose amplitude changes from one floating-point environment to the next (a perturbation
of phi0 by 1e-7 rad moves it by a factor 2). Each bound below is about twice the largest value
measured over phi0 = 0.1 + k 1e-7 rad, k = 0..7, for the three controllers (the measured worst case
is written beside it), so a different BLAS, CPU or library release does not flip the verdict.
"""

import numpy as np
import pytest
from conftest import derived_scenario, read_columns

from cosim.master import run
from cosim.scenario import load_scenario

CONTROLLERS = ["pd", "nlc", "lqr"]
ENCODER_COUNT = 2 * np.pi / 2**14  # rad, the plant's default 14-bit encoders
NO_TOUCH = "disturbances = []\n"
NO_FRICTION = (
    NO_TOUCH
    + """
[nodes.plant.parameters]
b1 = 0.0
c1 = 0.0
[nodes.inner.parameters]
friction_compensation = false
"""
)


def simulate(tmp_path, fmu_dir, base, extra):
    scenario = load_scenario(derived_scenario(tmp_path, base, f"{base}_test", extra))
    result = run(scenario, "fmu", tmp_path / "out", fmu_dir, plot=False, progress=False)
    assert result.ok, result.message
    return read_columns(result.csv_path)


def tail(data, seconds):
    return data["time"] >= data["time"][-1] - seconds


@pytest.mark.parametrize("outer", CONTROLLERS)
def test_converges_without_friction(tmp_path, fmu_dir, outer):
    data = simulate(tmp_path, fmu_dir, f"{outer}_5ms", NO_FRICTION)
    assert data["time"][-1] == 15.0
    last = tail(data, 0.5)
    # quantisation limit cycle: worst measured 1.09e-3 rad (2.8 counts) in phi, 1.15e-3 rad in psi
    assert np.max(np.abs(data["plant.phi"][last])) < 5 * ENCODER_COUNT
    assert np.max(np.abs(data["plant.psi"][last])) < 1e-2


@pytest.mark.parametrize("outer", CONTROLLERS)
def test_small_limit_cycle_with_friction(tmp_path, fmu_dir, outer):
    data = simulate(tmp_path, fmu_dir, f"{outer}_5ms", NO_TOUCH)
    last = tail(data, 1.0)
    # stiction limit cycle: worst measured 0.0164 rad in phi (PD), 0.106 rad in psi (LQR)
    assert np.max(np.abs(data["plant.phi"][last])) < 0.03
    assert np.max(np.abs(data["plant.psi"][last])) < 0.2


@pytest.mark.parametrize("outer", CONTROLLERS)
def test_recovers_from_finger_touch(tmp_path, fmu_dir, outer):
    data = simulate(tmp_path, fmu_dir, f"{outer}_5ms", "")  # the shipped scenario: 0.1 N m for 0.1 s at 8 s
    t = data["time"]
    before = (t > 7.0) & (t < 8.0)
    after = (t > 8.0) & (t < 10.0)
    # the touch is seen: worst measured ratio 5.1 (LQR)
    assert np.max(np.abs(data["plant.phi"][after])) > 3 * np.max(np.abs(data["plant.phi"][before]))
    last = tail(data, 1.0)
    # back to the limit cycle of the test above: worst measured 0.0178 rad in phi, 0.069 rad in psi
    assert np.max(np.abs(data["plant.phi"][last])) < 0.03
    assert np.max(np.abs(data["plant.psi"][last])) < 0.2
