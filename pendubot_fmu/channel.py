"""A signal channel between two blocks: transport delay, actuator response and additive noise.

The channel models the imperfections of the robustness study (docs/robustness.md)
as a block of its own, so that any connection of a scenario can carry them: a
measurement that arrives late, a velocity estimate with noise, a motor voltage
that responds sluggishly or with overshoot and carries noise. With the default
parameters it passes its input through unchanged.

At each activation ``k`` (every ``period``) with input ``u_k``::

    d_k = u_{k - D}                      transport delay of D = transport_delay / period activations
    r_k = r_{k-1} + k_resp (d_k - r_{k-1})   response (k_resp = 1: none)
    y_k = r_k + w_k,  w_k ~ N(0, noise_std^2)   noise from a seeded generator

Before ``D`` activations have passed, ``d_k`` is the first input (the signal is
taken as constant before the start), and ``r`` starts at the first ``d``. The
response law is the torque-responsiveness model of the double_pendulum project's
robustness benchmark (``tau = tau_prev + k_resp (tau_des - tau_prev)``).
"""

from __future__ import annotations

import collections
import random
from collections.abc import Sequence
from typing import Any

from .blocks import BASE_STEP, Block, ParameterError, Var, real, ticks_of
from .model import NON_NEGATIVE


class Channel(Block):
    """Transport delay, first-order response and Gaussian noise on one signal."""

    type_name = "channel"
    model_name = "SignalChannel"
    description = "Signal channel: transport delay, first-order response and seeded Gaussian noise on one signal"
    feedthrough = True
    parameters = (
        real("transport_delay", 0.0, "s", "delay of the signal, a whole number of periods", **NON_NEGATIVE),
        real(
            "k_resp",
            1.0,
            "",
            "response factor: r = r_prev + k_resp (u_delayed - r_prev); 1 passes the signal",
            low=0.0,
            high=2.0,
            low_open=True,
            high_open=True,
        ),
        real("noise_std", 0.0, "", "standard deviation of the Gaussian noise added to the output, in the signal's unit", **NON_NEGATIVE),
        Var("seed", int, "", "seed of the noise generator", 0),
    )
    inputs = (real("u", 0.0, "", "signal in"),)
    outputs = (real("y", 0.0, "", "signal out: delayed, responded, noisy"),)

    def setup(self) -> None:
        p = self.p
        delay_ticks = ticks_of(p["transport_delay"], "transport_delay", allow_zero=True)
        n, rest = divmod(delay_ticks, self.n_ticks)
        if rest:
            raise ParameterError(
                "transport_delay", f"must be a whole number of periods of {self.n_ticks * BASE_STEP:g} s (got {p['transport_delay']!r} s)"
            )
        self.n_delay = n
        self._buffer: collections.deque[float] = collections.deque(maxlen=n + 1)
        self._r: float | None = None
        self._rng = random.Random(p["seed"])
        self.y = (0.0,)

    def advance(self, tick: int, u: Sequence[Any]) -> tuple:
        value = float(u[0])
        buffer = self._buffer
        if not buffer:
            buffer.extend([value] * self.n_delay)
        buffer.append(value)
        delayed = buffer[0]
        k_resp = self.p["k_resp"]
        self._r = delayed if self._r is None else self._r + k_resp * (delayed - self._r)
        sigma = self.p["noise_std"]
        y = self._r + self._rng.gauss(0.0, sigma) if sigma > 0.0 else self._r
        self.y = (y,)
        return self.y
