"""Swing-up controllers and the Fig. 4.2 supervisor: from hanging down to balanced, and the safe stop."""

import math

import numpy as np
import pytest
from conftest import derived_scenario, read_columns

from cosim.master import run
from cosim.scenario import load_scenario
from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.controllers.swingup import IOFLSwingUp, Supervisor, pendulum_energy
from pendubot_fmu.controllers.swingup import SupervisorState as S
from pendubot_fmu.model import accelerations, wrap


def wrapped(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


def test_iofl_swingup_imposes_the_arm_acceleration():
    block = IOFLSwingUp(u_max=1e9, pump_max=1e9)
    m = block.model
    for state in [(3.0, 0.4, 3.1, -0.2), (0.5, -2.0, -0.3, 1.0), (2.0, 1.0, 1.0, 0.5)]:
        volts = block.step(0, 1, list(state))[0]
        _, psi_ref, pump = block.terms(*state)
        w = -block.p["kp"] * wrap(state[2] - psi_ref) - block.p["kd"] * state[3] + pump
        friction = 0.5 * state[3] + 2.41 * math.copysign(1.0, state[3])
        _, psi_dd = accelerations(m, *state, m.b * volts - friction)
        assert psi_dd == pytest.approx(w, rel=1e-9, abs=1e-9)


def test_pumping_raises_the_pendulum_energy():
    block = IOFLSwingUp()
    state = (math.pi - 0.3, 1.0, math.pi, 0.0)
    energy, _, pump = block.terms(*state)
    m = block.model
    de_dt = -m.J * math.cos(state[2] - state[0]) * state[1] * pump
    assert energy < block.target and de_dt > 0.0
    assert pendulum_energy(m, 0.0, 0.0) == pytest.approx(m.g2)


def _states_in_order(states):
    order = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    return order


def _program(data, swing_state):
    """The Fig. 4.2 program up to the catch: states in order, started hanging down, caught in event 6's zone."""
    states = data["supervisor.state"].astype(int).tolist()
    assert abs(wrapped(data["plant.phi"][0])) > 3.0 and abs(wrapped(data["plant.psi"][0])) > 3.0  # hanging down
    assert _states_in_order(states)[:6] == [S.WAIT_SAMPLE, S.FAST_MOVE, S.SLOW_MOVE, S.WAIT, swing_state, S.BALANCE]
    catch = states.index(S.BALANCE)
    assert abs(data["filter.psi"][catch]) < math.pi / 2 and abs(data["filter.phi"][catch]) < math.pi / 4
    return states


@pytest.mark.slow
def test_iofl_swingup_from_hanging_down_to_balanced(tmp_path, fmu_dir):
    """Measured over phi0 = 3.1 + k 1e-7 rad, k = 0..7: caught at 16.9-17.0 s and balanced in 8 of 8."""
    result = run(load_scenario(derived_scenario(tmp_path, "swingup_nlc", "s")), "fmu", tmp_path / "o", fmu_dir, plot=False, progress=False)
    assert result.ok, result.message
    data = read_columns(result.csv_path)
    states = _program(data, S.IOFL_SWINGUP)
    assert _states_in_order(states) == [S.WAIT_SAMPLE, S.FAST_MOVE, S.SLOW_MOVE, S.WAIT, S.IOFL_SWINGUP, S.BALANCE]
    last = data["time"] >= data["time"][-1] - 2.0
    # NLC limit cycle after the catch: worst measured 0.016 rad in phi, 0.10 rad in psi
    assert np.max(np.abs(wrapped(data["plant.phi"][last]))) < 0.05
    assert np.max(np.abs(wrapped(data["plant.psi"][last]))) < 0.2


@pytest.mark.slow
def test_simple_swingup_catches_and_then_balances_or_stops_safely(tmp_path):
    """The simple swing-up's catch is a sensitive event: over phi0 = 3.1 + k 1e-7 rad, k = 0..7, every start
    is caught (event 6 at 6.4-6.9 s) but the NLC keeps only 2 of 8 (a catch at |phi| ~ 0.37 rad with
    |phid| ~ 1.1 rad/s drives the arm past pi/2 within 0.2 s). So the verdict rests on what must hold in
    every start: the program reaches the catch, and then either balances or ends in the safe stop (event 7,
    0 V from the stop on)."""
    for k in range(8):
        extra = f"[nodes.plant.parameters]\nphi0 = {3.1 + k * 1e-7!r}\n"
        result = run(
            load_scenario(derived_scenario(tmp_path, "swingup_simple_nlc", f"s{k}", extra)),
            "inprocess",
            tmp_path / "o",
            plot=False,
            progress=False,
        )
        assert result.ok, result.message
        data = read_columns(result.csv_path)
        states = _program(data, S.SIMPLE_SWINGUP)
        if states[-1] == S.STOPPED:
            stopped = np.asarray(states) == S.STOPPED
            assert np.all(data["supervisor.u"][stopped] == 0.0) and data["supervisor.event"][-1] == 7
        else:
            assert _states_in_order(states)[-1] == S.BALANCE
            last = data["time"] >= data["time"][-1] - 2.0
            assert np.max(np.abs(wrapped(data["plant.phi"][last]))) < 0.05


def test_losing_the_pendulum_ends_in_the_safe_stop(tmp_path):
    """An unstable balancing controller (NLC without the J2 phid term at eps = 0.05): event 7, then 0 V."""
    extra = "[nodes.outer.parameters]\ndrop_phid = true\n"
    result = run(
        load_scenario(derived_scenario(tmp_path, "supervised_nlc", "lose", extra)), "inprocess", tmp_path / "o", plot=False, progress=False
    )
    data = read_columns(result.csv_path)
    states = data["supervisor.state"].astype(int)
    assert S.BALANCE in states and states[-1] == S.STOPPED
    stopped = states == S.STOPPED
    assert np.all(data["supervisor.u"][stopped] == 0.0)
    assert data["supervisor.event"][-1] == 7


def test_supervisor_catches_at_once_when_started_upright(tmp_path):
    result = run(load_scenario(derived_scenario(tmp_path, "supervised_nlc", "up")), "inprocess", tmp_path / "o", plot=False, progress=False)
    data = read_columns(result.csv_path)
    states = data["supervisor.state"].astype(int).tolist()
    assert _states_in_order(states) == [S.WAIT, S.IOFL_SWINGUP, S.BALANCE]
    assert states.index(S.BALANCE) <= 0.5 / BASE_STEP + 2
    assert abs(data["plant.phi"][-1]) < 0.05


def test_supervisor_selects_the_voltage():
    sup = Supervisor(calibrate=False, wait_s=0.0)
    upright = [0.0, 0.0, 0.1, 0.0]
    assert sup.step(0, 1, upright + [1.5, -2.0])[1] == S.IOFL_SWINGUP  # event 5 at once
    y = sup.step(1, 1, upright + [1.5, -2.0])
    assert y[1] == S.BALANCE and y[0] == 1.5  # event 6: the balancing voltage
    y = sup.step(2, 1, [0.0, 0.0, 2.0, 0.0, 1.5, -2.0])
    assert y[1] == S.STOPPED and y[0] == 0.0  # event 7: 0 V, latched
    assert sup.step(3, 1, upright + [1.5, -2.0])[0] == 0.0


@pytest.mark.parametrize("swingup, state", [("iofl", S.IOFL_SWINGUP), ("simple", S.SIMPLE_SWINGUP)])
def test_recover_goes_back_to_the_swing_up_after_event_7_and_catches_again(swingup, state):
    sup = Supervisor(calibrate=False, wait_s=0.0, recover=True, swingup=swingup)
    upright = [0.0, 0.0, 0.1, 0.0]
    sup.step(0, 1, upright + [1.5, -2.0])
    assert sup.step(1, 1, upright + [1.5, -2.0])[1] == S.BALANCE
    y = sup.step(2, 1, [0.0, 0.0, 2.0, 0.0, 1.5, -2.0])
    assert y[1] == state and y[2] == 7 and y[0] == -2.0  # event 7: the swing-up's voltage
    y = sup.step(3, 1, upright + [1.5, -2.0])
    assert y[1] == S.BALANCE and y[2] == 6 and y[0] == 1.5  # caught again
