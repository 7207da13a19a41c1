"""Signal channel block: transport delay in whole periods, first-order response, seeded noise, errors."""

import numpy as np
import pytest
from scipy import signal

from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.channel import Channel


def _run(channel: Channel, u) -> np.ndarray:
    return np.array([channel.step(k * channel.n_ticks, channel.n_ticks, [x])[0] for k, x in enumerate(u)])


def test_default_passes_the_signal_through():
    u = np.sin(np.arange(50) * 0.1)
    assert np.array_equal(_run(Channel(), u), u)


def test_transport_delay_holds_the_first_value_then_shifts_by_whole_periods():
    u = np.arange(1.0, 11.0)
    y = _run(Channel(transport_delay=0.015), u)  # 3 periods of 5 ms
    assert np.array_equal(y, np.concatenate([[1.0, 1.0, 1.0], u[:-3]]))
    y = _run(Channel(transport_delay=0.02, period=0.01), u)  # 2 periods of 10 ms
    assert np.array_equal(y, np.concatenate([[1.0, 1.0], u[:-2]]))


def test_response_is_the_first_order_recursion_of_scipy_lfilter():
    rng = np.random.default_rng(1)
    u = rng.normal(size=200)
    for k in (0.3, 1.0, 1.7):
        y = _run(Channel(k_resp=k), u)
        ref, _ = signal.lfilter([k], [1.0, -(1.0 - k)], u[1:], zi=[(1.0 - k) * u[0]])
        assert y[0] == u[0]
        assert np.max(np.abs(y[1:] - ref)) < 1e-12


def test_noise_is_seeded_and_has_the_requested_deviation():
    u = np.zeros(20000)
    a = _run(Channel(noise_std=0.5, seed=7), u)
    assert np.array_equal(a, _run(Channel(noise_std=0.5, seed=7), u))
    assert not np.array_equal(a, _run(Channel(noise_std=0.5, seed=8), u))
    assert np.std(a) == pytest.approx(0.5, rel=0.03)  # 20000 samples: standard error of the std 0.5 %


@pytest.mark.parametrize(
    "params, field",
    [
        ({"transport_delay": 0.012}, "transport_delay"),
        ({"transport_delay": -0.005}, "transport_delay"),
        ({"transport_delay": 0.015, "period": 0.01}, "transport_delay"),  # a multiple of 5 ms, not of the period
        ({"k_resp": 0.0}, "k_resp"),
        ({"k_resp": 2.0}, "k_resp"),
        ({"noise_std": -1.0}, "noise_std"),
    ],
)
def test_bad_parameters_name_the_field(params, field):
    with pytest.raises(ParameterError) as err:
        Channel(**params)
    assert err.value.field == field
