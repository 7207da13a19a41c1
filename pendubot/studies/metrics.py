"""Measures of a closed-loop run used by the claims (all on the true plant state, SI units).

The shipped scenarios touch the pendulum at ``TOUCH = 8 s`` (0.1 N m for 0.1 s, the report's
finger). A run that lost control gives ``inf`` for every amplitude measure, so a comparison
with a run that did not always goes the right way.
"""

from __future__ import annotations

import math

import numpy as np

from pendubot_fmu.blocks import BASE_STEP

from .runs import StudyRun

#: Start of the finger touch in the shipped scenarios (s).
TOUCH = 8.0


def balanced(o: StudyRun, duration: float) -> bool:
    """The run completed ``duration`` seconds within its limits."""
    return o.ok and o.t_end >= duration - 1e-9


def p2p(o: StudyRun, duration: float, last: float = 10.0, column: str = "plant.psi") -> float:
    """Peak-to-peak of ``column`` over the last ``last`` seconds (rad); ``inf`` if control was lost."""
    if not balanced(o, duration):
        return math.inf
    return float(np.ptp(o.window(column, duration - last)))


def rms_after_touch(o: StudyRun, duration: float, column: str = "plant.psi") -> float:
    """RMS of ``column`` from the touch to the end (rad); ``inf`` if control was lost."""
    if not balanced(o, duration):
        return math.inf
    x = o.window(column, TOUCH)
    return float(np.sqrt(np.mean(x * x)))


def rms(o: StudyRun, duration: float, start: float = 0.0, column: str = "plant.psi") -> float:
    """RMS of ``column`` over ``[start, end]``; ``inf`` if control was lost."""
    if not balanced(o, duration):
        return math.inf
    x = o.window(column, start)
    return float(np.sqrt(np.mean(x * x)))


def touch_excursion(o: StudyRun, window: float = 5.0) -> float:
    """Largest ``|psi|`` in the ``window`` seconds after the touch minus the largest in the 5 s before (rad).

    ``inf`` when control was lost before the end of the window.
    """
    if o.t_end < TOUCH + window:
        return math.inf
    after = float(np.abs(o.window("plant.psi", TOUCH, TOUCH + window)).max())
    before = float(np.abs(o.window("plant.psi", TOUCH - 5.0, TOUCH)).max())
    return after - before


def dominant_frequency(o: StudyRun, duration: float, last: float = 20.0, column: str = "plant.psi") -> float:
    """Frequency (Hz) of the largest spectral peak of ``column`` over the last ``last`` seconds (mean removed)."""
    if not balanced(o, duration):
        return math.nan
    x = o.window(column, duration - last)
    x = x - x.mean()
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    freqs = np.fft.rfftfreq(len(x), d=BASE_STEP)
    return float(freqs[1:][np.argmax(spectrum[1:])])


def voltage_roughness(o: StudyRun, duration: float, column: str = "inner.u") -> float:
    """RMS of the 5 ms increments of the motor command after the first second (V); ``inf`` if lost."""
    if not balanced(o, duration):
        return math.inf
    u = o.window(column, 1.0)
    return float(np.sqrt(np.mean(np.diff(u) ** 2)))


def describe(o: StudyRun, duration: float) -> str:
    """``balanced 60 s`` or ``lost control at 4.5 s``."""
    return f"balanced {duration:g} s" if balanced(o, duration) else f"lost control at {o.t_end:.2f} s"
