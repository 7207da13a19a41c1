"""Measurement filter: 3rd-order digital Butterworth on both angles (report 5.1.3).

The low-pass is designed by :func:`scipy.signal.butter` in second-order
sections and started in steady state (:func:`scipy.signal.sosfilt_zi`) at the
first sample, so no start-up transient enters the loop. Each tick advances the
sections' persistent state by one sample with the transposed direct form II
recursion that :func:`scipy.signal.sosfilt` uses (the tests check both agree
to 1e-12); a per-sample call to ``sosfilt`` would cost more than the whole
controller. The velocity estimates are the backward difference of the
filtered angles (for a linear filter, the same as filtering the difference
quotient of the raw angles). The angles are unwrapped before filtering, so a
pendulum turning full circles gives no velocity spike, and wrapped to [-pi, pi)
after it, as the controllers expect.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from .blocks import BASE_STEP, Block, ParameterError, Var, real
from .model import NON_NEGATIVE, POSITIVE, TWO_PI, wrap


def default_cutoff(eps: float) -> float:
    """Cut-off of eq. 5.2, ``f_cut = 5 / (2 pi eps)`` (Hz), five times the inner-loop bandwidth."""
    return 5.0 / (2.0 * math.pi * eps)


def design_sos(order: int, f_cut: float, period: float) -> np.ndarray:
    """Digital Butterworth low-pass in SOS form.

    Parameters
    ----------
    order : int
        Filter order.
    f_cut : float
        Cut-off frequency (Hz), below the Nyquist frequency ``0.5 / period``.
    period : float
        Sample period (s).

    Returns
    -------
    numpy.ndarray
        Second-order sections, shape ``(n_sections, 6)``.
    """
    return signal.butter(order, f_cut, btype="low", fs=1.0 / period, output="sos")


class SosState:
    """One channel of an SOS filter with persistent state (transposed direct form II).

    Parameters
    ----------
    sos : numpy.ndarray
        Second-order sections.
    zi_unit : numpy.ndarray
        ``scipy.signal.sosfilt_zi(sos)``: the steady state for a unit input.
    x0 : float
        First sample; the state starts in steady state for it.
    """

    def __init__(self, sos: np.ndarray, zi_unit: np.ndarray, x0: float):
        self.sections = [tuple(float(c) for c in row) for row in sos]
        self.z = [[float(a) * x0, float(b) * x0] for a, b in zi_unit]

    def __call__(self, x: float) -> float:
        """Filter one sample."""
        for (b0, b1, b2, _a0, a1, a2), z in zip(self.sections, self.z):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x


class ButterworthFilter(Block):
    """Filtered angles and velocity estimates from the measured angles."""

    type_name = "filter"
    model_name = "PendubotFilter"
    description = "3rd-order Butterworth filter (SOS) of the measured angles with velocity estimates"
    feedthrough = True
    parameters = (
        Var("order", int, "", "Butterworth order (report: 3)", 3, low=1, high=8),
        real("f_cut", 0.0, "Hz", "cut-off frequency, below the Nyquist frequency; 0 selects eq. 5.2, 5/(2 pi eps)", **NON_NEGATIVE),
        real("eps", 0.05, "s", "inner-loop parameter eps used by eq. 5.2", **POSITIVE),
        Var("bypass", bool, "", "pass the angles through unfiltered (velocities by backward difference)", False),
    )
    inputs = (
        real("phi_meas", 0.0, "rad", "measured pendulum angle"),
        real("psi_meas", 0.0, "rad", "measured arm angle"),
    )
    outputs = (
        real("phi", 0.0, "rad", "filtered pendulum angle, in [-pi, pi)"),
        real("phid", 0.0, "rad/s", "pendulum velocity estimate"),
        real("psi", 0.0, "rad", "filtered arm angle, in [-pi, pi)"),
        real("psid", 0.0, "rad/s", "arm velocity estimate"),
    )

    def setup(self) -> None:
        p = self.p
        self.period = self.n_ticks * BASE_STEP
        self.f_cut = p["f_cut"] if p["f_cut"] > 0.0 else default_cutoff(p["eps"])
        nyquist = 0.5 / self.period
        if self.f_cut >= nyquist:
            raise ParameterError("f_cut", f"must be in (0, {nyquist:g}) Hz for a {self.period:g} s period (got {self.f_cut:g})")
        self.sos = design_sos(p["order"], self.f_cut, self.period)
        self.zi_unit = signal.sosfilt_zi(self.sos)  # here, not at the first sample: no work in the loop
        self._channels: list[SosState] = []  # started at the first sample

    def _start(self, phi: float, psi: float) -> None:
        self._raw = [phi, psi]
        self._prev = [phi, psi]
        self._channels = [SosState(self.sos, self.zi_unit, phi), SosState(self.sos, self.zi_unit, psi)]

    def advance(self, tick: int, u) -> tuple:
        if not self._channels:
            self._start(u[0], u[1])
        out = []
        for i in (0, 1):
            prev_raw = self._raw[i]
            x = u[i] + TWO_PI * round((prev_raw - u[i]) / TWO_PI)
            self._raw[i] = x
            yf = x if self.p["bypass"] else self._channels[i](x)
            out.append(wrap(yf))
            out.append((yf - self._prev[i]) / self.period)
            self._prev[i] = yf
        self.y = tuple(out)
        return self.y
