"""The functional core's block abstraction.

Every element of the control loop (plant, filter, inner loop, outer-loop
controllers) is a :class:`Block`: a plain Python object with a declared
interface (parameters, inputs, outputs, all SI) and one method,
:meth:`Block.step`, that advances it by an integer number of base ticks.
The same declaration drives the in-process master, the generic FMU adapter
(:mod:`pendubot_fmu.fmi.slave`) and the generated ``modelDescription.xml``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

#: Base step of every master, in seconds. Time is counted in integer ticks of it.
BASE_STEP = 0.005
#: Ticks per second (exact: 1 / BASE_STEP).
TICKS_PER_SECOND = 200
#: Longest sample period of a block (s). The slowest outer loop of the report runs at 0.6 s and the
#: pendulum's upright time constant sqrt(J2 / g2) is about 0.1 s: a block sampled more slowly than
#: this can balance nothing, and the work budgets of the predictive blocks scale with the period.
MAX_PERIOD = 10.0


def tick_time(tick: int) -> float:
    """Time (s) of base tick ``tick``, correctly rounded (no accumulated floats)."""
    return tick / TICKS_PER_SECOND


_TYPES = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}


class ParameterError(ValueError):
    """A block parameter is invalid.

    Parameters
    ----------
    field : str
        Name of the offending parameter (or parameter group).
    message : str
        What is wrong, in one line.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class InputError(ValueError):
    """An input value is NaN or infinite.

    Parameters
    ----------
    name : str
        Name of the offending input.
    message : str
        One line naming the block, the input and the value.
    """

    def __init__(self, name: str, message: str):
        super().__init__(message)
        self.name = name


@dataclass(frozen=True)
class Var:
    """Declaration of one interface variable of a block.

    Parameters
    ----------
    name : str
        Variable name (FMU variable name).
    type : type
        ``float``, ``int``, ``bool`` or ``str``.
    unit : str
        SI unit, ``""`` for dimensionless.
    description : str
        One-line description.
    default : Any
        Start value (parameters and inputs).
    required : bool
        For inputs: the scenario must connect it (or drive it with a signal).
    low, high : float, optional
        Bounds of a numeric parameter; ``low_open``/``high_open`` exclude them.
    choices : tuple of str
        The allowed values of a String parameter.
    """

    name: str
    type: type = float
    unit: str = ""
    description: str = ""
    default: Any = 0.0
    required: bool = True
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    @property
    def range_text(self) -> str:
        """The declared constraint in words (``> 0``, ``(0, 1)``, ``one of 'a', 'b'``), or ``""``."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.low is not None and self.high is not None:
            return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return ""

    def check(self, value: Any) -> None:
        """Raise :class:`ParameterError` if ``value`` violates the declared constraint."""
        if self.choices:
            ok = value in self.choices
        else:
            ok = True
            if self.low is not None:
                ok = value > self.low if self.low_open else value >= self.low
            if ok and self.high is not None:
                ok = value < self.high if self.high_open else value <= self.high
        if not ok:
            interval = not self.choices and self.low is not None and self.high is not None
            raise ParameterError(self.name, f"must be {'in ' if interval else ''}{self.range_text} (got {value!r})")

    @property
    def fmi_type(self) -> str:
        """FMI 2.0 type name (``Real``, ``Integer``, ``Boolean``, ``String``)."""
        return _TYPES[self.type]

    def coerce(self, value: Any) -> Any:
        """Convert ``value`` to this variable's type or raise :class:`ParameterError`."""
        if self.type is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, int) and value in (0, 1):
                return bool(value)
        elif self.type is int:
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            if isinstance(value, float) and value.is_integer():
                return int(value)
        elif self.type is float:
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return float(value)
        elif self.type is str:
            if isinstance(value, str):
                return value
        raise ParameterError(self.name, f"expected {self.fmi_type}, got {value!r}")


def real(name: str, default: float = 0.0, unit: str = "", description: str = "", required: bool = True, **bounds) -> Var:
    """Shorthand for a Real :class:`Var`; ``bounds`` are ``low``, ``high``, ``low_open``, ``high_open``."""
    return Var(name, float, unit, description, float(default), required, **bounds)


class Block(ABC):
    """Base class of every control-loop block.

    Subclasses declare ``type_name`` (registry key), ``model_name`` (FMU model
    name), ``parameters``, ``inputs``, ``outputs`` and ``feedthrough``, and
    implement :meth:`setup` and :meth:`advance` (:meth:`step`, a template method,
    checks the step against the period and calls it).

    Parameters
    ----------
    **params
        Parameter values by name; missing ones take their declared default.

    Raises
    ------
    ParameterError
        On an unknown parameter name, a wrong type or an invalid value.
    """

    type_name: ClassVar[str] = ""
    model_name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    parameters: ClassVar[tuple[Var, ...]] = ()
    inputs: ClassVar[tuple[Var, ...]] = ()
    outputs: ClassVar[tuple[Var, ...]] = ()
    #: True when the outputs of a tick depend on the inputs of the same tick.
    feedthrough: ClassVar[bool] = True
    #: False for blocks that only exist as FMUs for other hosts (the SSP's signal source).
    scenario_node: ClassVar[bool] = True

    #: Every block is told its own sample period by the master.
    PERIOD = real(
        "period", BASE_STEP, "s", "sample period of this block (integer multiple of 5 ms)", low=0.0, high=MAX_PERIOD, low_open=True
    )

    def __init__(self, **params: Any):
        self.p = self.resolve_parameters(params)
        period = self.p["period"]
        self.n_ticks = ticks_of(period, "period")
        self.u = [v.default for v in self.inputs]
        self.y: tuple = tuple(v.type() for v in self.outputs)  # zeros of each output's type
        self.setup()

    @classmethod
    def all_parameters(cls) -> tuple[Var, ...]:
        """Declared parameters plus the common ``period`` parameter."""
        return cls.parameters + (cls.PERIOD,)

    @classmethod
    def resolve_parameters(cls, params: Mapping[str, Any]) -> dict[str, Any]:
        """Merge ``params`` with the defaults, checking names and types.

        Parameters
        ----------
        params : Mapping[str, Any]
            Values by parameter name.

        Returns
        -------
        dict
            Complete, type-coerced parameter values.
        """
        spec = {v.name: v for v in cls.all_parameters()}
        unknown = sorted(set(params) - set(spec))
        if unknown:
            raise ParameterError(unknown[0], f"unknown parameter of '{cls.type_name}' (known: {', '.join(sorted(spec))})")
        values = {name: var.default for name, var in spec.items()}
        for name, value in params.items():
            values[name] = spec[name].coerce(value)
        for name, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ParameterError(name, f"must be finite (got {value})")
            spec[name].check(value)
        return values

    @classmethod
    def check_parameters(cls, params: Mapping[str, Any]) -> None:
        """Validate ``params`` fully (including the design) without running anything."""
        cls(**params)

    def setup(self) -> None:
        """Validate parameters, compute designs and the initial outputs."""

    def step(self, tick: int, n_ticks: int, u: Sequence[Any]) -> tuple:
        """Advance the block from tick ``tick`` by ``n_ticks`` base steps.

        The common contract is checked here, once for every block (the step must be the
        block's period, every input finite); :meth:`advance` computes the step.

        Parameters
        ----------
        tick : int
            Index of the base tick at the start of the step (t = tick * 5 ms).
        n_ticks : int
            Step length in base ticks; must equal the block's period.
        u : sequence
            Input values in the order of :attr:`inputs`.

        Returns
        -------
        tuple
            Output values in the order of :attr:`outputs`; also stored in ``self.y``.

        Raises
        ------
        ValueError
            When ``n_ticks`` is not the block's period.
        InputError
            When an input is NaN or infinite (:meth:`check_inputs`).
        """
        if n_ticks != self.n_ticks:
            raise ValueError(
                f"{self.type_name}: step of {n_ticks * BASE_STEP:g} s does not match its period {self.n_ticks * BASE_STEP:g} s"
            )
        self.check_inputs(u)
        return self.advance(tick, u)

    def check_inputs(self, u: Sequence[Any]) -> None:
        """Raise :class:`InputError` naming the first input of ``u`` that is NaN or infinite.

        The sum is finite for finite inputs (unless they are near the float limit, when the scan finds
        nothing and the inputs pass): one addition per input on the hot path, the scan only on a fault.
        """
        total = sum(u)
        if total - total != 0.0:
            for var, value in zip(self.inputs, u):
                if not math.isfinite(value):
                    raise InputError(var.name, f"{self.type_name}: input '{var.name}' is {value} (inputs must be finite)")

    @abstractmethod
    def advance(self, tick: int, u: Sequence[Any]) -> tuple:
        """Compute one step of the block's period from tick ``tick`` with inputs ``u``.

        Returns the outputs (in the order of :attr:`outputs`) and stores them in ``self.y``.
        """

    def step_named(self, tick: int, **inputs: Any) -> dict[str, Any]:
        """Convenience wrapper of :meth:`step` with named inputs and outputs (for tests and notebooks)."""
        names = [v.name for v in self.inputs]
        unknown = set(inputs) - set(names)
        if unknown:
            raise KeyError(f"unknown input(s) {sorted(unknown)} of '{self.type_name}'")
        for i, name in enumerate(names):
            if name in inputs:
                self.u[i] = inputs[name]
        y = self.step(tick, self.n_ticks, self.u)
        return dict(zip((v.name for v in self.outputs), y))

    def outputs_named(self) -> dict[str, Any]:
        """Current outputs by name."""
        return dict(zip((v.name for v in self.outputs), self.y))


def variable_layout(block_class: type[Block]) -> list[tuple[Var, str]]:
    """FMU variables of a block in value-reference order, as ``(var, causality)`` pairs.

    The parameters (with ``period``), then the inputs, then the outputs, in declaration
    order: the FMU adapter, the modelDescription and the masters all index by it.
    """
    return (
        [(v, "parameter") for v in block_class.all_parameters()]
        + [(v, "input") for v in block_class.inputs]
        + [(v, "output") for v in block_class.outputs]
    )


def ticks_of(period: float, field: str, allow_zero: bool = False) -> int:
    """Convert a time in seconds to a whole number of base ticks: the one check of "a multiple of 5 ms".

    Parameters
    ----------
    period : float
        Period (or time) in seconds.
    field : str
        Name used in the error message.
    allow_zero : bool
        Accept 0 (a start time) besides positive multiples.

    Returns
    -------
    int
        Number of 5 ms ticks.

    Raises
    ------
    ParameterError
        If ``period`` is not a positive (or, with ``allow_zero``, non-negative) integer multiple of 5 ms.
    """
    if isinstance(period, bool) or not isinstance(period, (int, float)) or not math.isfinite(period):
        raise ParameterError(field, f"must be a finite number of seconds (got {period!r})")
    ticks = period / BASE_STEP
    if not math.isfinite(ticks):  # a finite period near the float limit (fuzzed: 9e305 s)
        raise ParameterError(field, f"is too large to count in {BASE_STEP * 1000:g} ms ticks (got {period!r} s)")
    n = round(ticks)
    if n < (0 if allow_zero else 1) or abs(n * BASE_STEP - period) > 1e-9:
        qualifier = "non-negative" if allow_zero else "positive"
        raise ParameterError(field, f"must be a {qualifier} integer multiple of {BASE_STEP * 1000:g} ms (got {period!r} s)")
    return n
