"""Butterworth filter: agreement with scipy's sosfilt, eq. 5.2 cut-off, velocities, unwrapping."""

import math

import numpy as np
import pytest
from scipy import signal

from pendubot_fmu.blocks import BASE_STEP, ParameterError
from pendubot_fmu.filters import ButterworthFilter, default_cutoff


def test_default_cutoff_is_eq_5_2():
    f = ButterworthFilter(eps=0.05)
    assert f.f_cut == pytest.approx(5.0 / (2 * math.pi * 0.05))
    assert default_cutoff(0.05) == pytest.approx(15.915494, abs=1e-6)
    assert ButterworthFilter(f_cut=20.0).f_cut == 20.0


def test_matches_scipy_sosfilt_with_persistent_state():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(0.0, 0.01, 2000)) + 0.3
    filt = ButterworthFilter(eps=0.05)
    ours = np.array([filt.step(k, 1, [x[k], -x[k]])[0] for k in range(len(x))])
    sos = signal.butter(3, default_cutoff(0.05), fs=1 / BASE_STEP, output="sos")
    ref, _ = signal.sosfilt(sos, x, zi=signal.sosfilt_zi(sos) * x[0])
    assert np.max(np.abs(ours - ref)) < 1e-12


def test_velocity_of_a_ramp_converges_to_its_slope():
    filt = ButterworthFilter()
    slope = 0.7
    out = [filt.step(k, 1, [slope * k * BASE_STEP, 0.0]) for k in range(400)]
    assert out[-1][1] == pytest.approx(slope, rel=1e-9)
    assert out[-1][3] == 0.0


def test_constant_input_starts_in_steady_state():
    filt = ButterworthFilter()
    for k in range(5):
        phi, phid, psi, psid = filt.step(k, 1, [0.2, -0.1])
        assert phi == pytest.approx(0.2, abs=1e-15) and psi == pytest.approx(-0.1, abs=1e-15)
        assert abs(phid) < 1e-10 and abs(psid) < 1e-10


def test_angles_are_unwrapped():
    filt = ButterworthFilter(bypass=True)
    angles = [3.1, -3.1, -3.0]  # crossing +-pi going forward
    out = [filt.step(k, 1, [a, 0.0]) for k, a in enumerate(angles)]
    assert out[1][0] == pytest.approx(-3.1)  # wrapped output ...
    assert out[1][1] == pytest.approx((2 * math.pi - 6.2) / BASE_STEP)  # ... velocity of the unwrapped angle


def test_attenuates_above_cutoff():
    filt = ButterworthFilter(f_cut=10.0)
    t = np.arange(2000) * BASE_STEP
    x = np.sin(2 * math.pi * 60.0 * t)
    y = np.array([filt.step(k, 1, [x[k], 0.0])[0] for k in range(len(t))])
    assert np.max(np.abs(y[500:])) < 0.01


@pytest.mark.parametrize(
    "params, field", [(dict(eps=0.0), "eps"), (dict(f_cut=150.0), "f_cut"), (dict(order=0), "order"), (dict(f_cut=-1.0), "f_cut")]
)
def test_bad_parameters(params, field):
    with pytest.raises(ParameterError) as err:
        ButterworthFilter(**params)
    assert err.value.field == field
