"""Closed loop in FMU mode from phi0 = 0.1 rad, psi0 = 0.2 rad at h_sub = 5 ms (PD, NLC, LQR)."""
import numpy as np
import pytest

from conftest import derived_scenario, read_columns
from cosim.master import run
from cosim.scenario import load_scenario

CONTROLLERS = ["pd", "nlc", "lqr"]
NO_TOUCH = "disturbances = []\n"
NO_FRICTION = NO_TOUCH + """
[nodes.plant.parameters]
b1 = 0.0
c1 = 0.0
[nodes.inner.parameters]
friction_compensation = false
"""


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
    assert np.max(np.abs(data["plant.phi"][last])) < 1e-3
    assert np.max(np.abs(data["plant.psi"][last])) < 1e-2


@pytest.mark.parametrize("outer", CONTROLLERS)
def test_small_limit_cycle_with_friction(tmp_path, fmu_dir, outer):
    data = simulate(tmp_path, fmu_dir, f"{outer}_5ms", NO_TOUCH)
    last = tail(data, 1.0)
    assert np.max(np.abs(data["plant.phi"][last])) < 0.03
    assert np.max(np.abs(data["plant.psi"][last])) < 0.1


@pytest.mark.parametrize("outer", CONTROLLERS)
def test_recovers_from_finger_touch(tmp_path, fmu_dir, outer):
    data = simulate(tmp_path, fmu_dir, f"{outer}_5ms", "")   # the shipped scenario: 0.1 N m for 0.1 s at 8 s
    t = data["time"]
    before = (t > 7.0) & (t < 8.0)
    after = (t > 8.0) & (t < 10.0)
    assert np.max(np.abs(data["plant.phi"][after])) > 3 * np.max(np.abs(data["plant.phi"][before]))
    last = tail(data, 1.0)
    assert np.max(np.abs(data["plant.phi"][last])) < 0.03
    assert np.max(np.abs(data["plant.psi"][last])) < 0.1
