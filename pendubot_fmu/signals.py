"""Piecewise-constant test signals (pulse, step, table), the signal-source block, and the
excitation waveforms of the identification experiments (:func:`multisine`, :func:`chirp`).

One definition serves the scenario's ``[[disturbances]]`` (the master sets the input to
:func:`value_at` of the activation tick) and the signal-source FMU that the SSP export
writes for each disturbance (``PendubotSignal.fmu``, docs/interop.md). A signal is a
tuple of breakpoints ``(tick, value)`` with increasing ticks: its value at tick ``k`` is
the value of the last breakpoint at or before ``k``, 0 before the first.
"""
from __future__ import annotations

import bisect
import math

from .blocks import BASE_STEP, Block, ParameterError, Var, real
from .model import TWO_PI

KINDS = ("pulse", "step", "table")
Breakpoints = tuple[tuple[int, float], ...]


def value_at(breakpoints: Breakpoints, tick: int) -> float:
    """Value of the piecewise-constant signal ``breakpoints`` at base tick ``tick``."""
    i = bisect.bisect_right(breakpoints, tick, key=lambda point: point[0])
    return breakpoints[i - 1][1] if i else 0.0


def breakpoints_of(kind: str, start_tick: int = 0, duration_ticks: int = 0, value: float = 0.0,
                   table: Breakpoints = ()) -> Breakpoints:
    """The breakpoints of a ``pulse`` (``value`` from ``start_tick`` for ``duration_ticks``), a
    ``step`` (``value`` from ``start_tick`` on) or a ``table`` (the given breakpoints)."""
    if kind == "pulse":
        return ((start_tick, value), (start_tick + duration_ticks, 0.0))
    if kind == "step":
        return ((start_tick, value),)
    return tuple(table)


def format_table(breakpoints: Breakpoints) -> str:
    """The ``table`` parameter text of ``breakpoints``: ``"t0 v0; t1 v1; ..."`` (seconds, values)."""
    return "; ".join(f"{tick * BASE_STEP!r} {value!r}" for tick, value in breakpoints)


def parse_table(text: str, field: str = "table") -> Breakpoints:
    """Breakpoints from ``"t0 v0; t1 v1; ..."``: times multiples of 5 ms, strictly increasing.

    Raises
    ------
    ParameterError
        Naming ``field``.
    """
    points = []
    for i, item in enumerate(p for p in text.split(";") if p.strip()):
        try:
            t, v = (float(x) for x in item.split())
        except ValueError:
            raise ParameterError(field, f"entry {i}: expected 'time value', got {item.strip()!r}") from None
        points.append((t, v))
    return checked_table(points, field)


def checked_table(points, field: str) -> Breakpoints:
    """Breakpoints in ticks from ``(time_s, value)`` pairs, checked.

    Raises
    ------
    ParameterError
        When a time is not a non-negative multiple of 5 ms, the times do not increase, or a value
        is not finite.
    """
    result: list[tuple[int, float]] = []
    for i, (t, v) in enumerate(points):
        n = round(t / BASE_STEP)
        if not math.isfinite(t) or n < 0 or abs(n * BASE_STEP - t) > 1e-9:
            raise ParameterError(field, f"entry {i}: time must be a non-negative multiple of "
                                        f"{BASE_STEP * 1000:g} ms (got {t!r} s)")
        if not math.isfinite(v):
            raise ParameterError(field, f"entry {i}: value must be finite (got {v!r})")
        if result and n <= result[-1][0]:
            raise ParameterError(field, f"entry {i}: times must increase (got {t!r} s after "
                                        f"{result[-1][0] * BASE_STEP!r} s)")
        result.append((n, float(v)))
    return tuple(result)


def multisine(t: float, rms: float, f_low: float, f_high: float, f_step: float) -> float:
    """A multi-sine with Schroeder phases: equal sines at ``f_low, f_low + f_step, ... <= f_high`` (Hz).

    Sine ``k`` (of ``n``) has the phase ``-pi k (k - 1) / n``, which keeps the crest factor low
    (Schroeder, 1970); each has the amplitude ``rms * sqrt(2 / n)``, so the sum's RMS over a
    common period ``1 / f_step`` is ``rms``.

    Parameters
    ----------
    t : float
        Time (s).
    rms : float
        RMS of the sum (the unit of the signal).
    f_low, f_high, f_step : float
        Lowest and highest frequency and the spacing (Hz, ``f_step > 0``).
    """
    n = int(math.floor((f_high - f_low) / f_step + 1e-9)) + 1
    amplitude = rms * math.sqrt(2.0 / n)
    total = 0.0
    for k in range(1, n + 1):
        total += math.sin(TWO_PI * (f_low + (k - 1) * f_step) * t - math.pi * k * (k - 1) / n)
    return amplitude * total


def chirp(t: float, amplitude: float, f_low: float, f_high: float, sweep: float) -> float:
    """A linear chirp ``amplitude sin(2 pi (f_low t + (f_high - f_low) t^2 / (2 sweep)))`` for ``0 <= t <= sweep``.

    The instantaneous frequency rises from ``f_low`` at 0 to ``f_high`` at ``sweep`` (Hz, s); 0 outside.
    """
    if not 0.0 <= t <= sweep:
        return 0.0
    return amplitude * math.sin(TWO_PI * (f_low * t + 0.5 * (f_high - f_low) / sweep * t * t))


class SignalSource(Block):
    """A piecewise-constant signal as an FMU: the SSP form of a scenario disturbance.

    The output at a communication point ``t`` is the signal's value at ``t``: after
    ``fmi2DoStep(t, h)`` it is the value at ``t + h``, after initialisation the value at 0.
    An importer that exchanges values at the end of each step (libcosim) therefore hands the
    value at ``t_k`` to a node stepping from ``t_k``, as the fmpy master does with a disturbance.
    Not a scenario node: drive an input with ``[[disturbances]]`` instead.
    """

    type_name = "signal"
    model_name = "PendubotSignal"
    description = "Piecewise-constant signal source (pulse, step or table), the SSP form of a disturbance"
    feedthrough = False
    scenario_node = False
    parameters = (
        Var("kind", str, "", "'pulse' (value from start for duration), 'step' (value from start on) or 'table'",
            "step", choices=KINDS),
        real("start", 0.0, "s", "start time of a pulse or step (multiple of 5 ms)", low=0.0),
        real("duration", 0.0, "s", "duration of a pulse (multiple of 5 ms)", low=0.0),
        real("value", 0.0, "", "value of a pulse or step (the unit of the driven input)"),
        Var("table", str, "", "for 'table': 'time value; time value; ...', times multiples of 5 ms, increasing; "
                              "the value holds until the next time, 0 before the first", ""),
    )
    inputs = ()
    outputs = (real("y", 0.0, "", "the signal's value at the communication point"),)

    def setup(self) -> None:
        p = self.p
        start = _ticks(p["start"], "start")
        duration = _ticks(p["duration"], "duration")
        if p["kind"] == "pulse" and duration == 0:
            raise ParameterError("duration", "a pulse needs a duration > 0")
        table = parse_table(p["table"]) if p["kind"] == "table" else ()
        self.breakpoints = breakpoints_of(p["kind"], start, duration, p["value"], table)
        self.y = (value_at(self.breakpoints, 0),)

    def advance(self, tick: int, u) -> tuple:
        self.y = (value_at(self.breakpoints, tick + self.n_ticks),)
        return self.y


def _ticks(seconds: float, field: str) -> int:
    n = round(seconds / BASE_STEP)
    if abs(n * BASE_STEP - seconds) > 1e-9:
        raise ParameterError(field, f"must be a multiple of {BASE_STEP * 1000:g} ms (got {seconds!r} s)")
    return n
