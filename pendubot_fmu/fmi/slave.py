"""The one generic adapter from a :class:`~pendubot_fmu.blocks.Block` to a pythonfmu slave.

An FMU entry script only names its block class::

    class PendubotNLC(BlockSlave):
        block_class = NLCOuter

Value references follow :func:`~pendubot_fmu.blocks.variable_layout`: the parameters, then the
inputs, then the outputs of the block, in declaration order. All values live in
one flat list indexed by value reference, so ``fmi2Get*``/``fmi2Set*`` are a
list comprehension. The block object itself is built in
``exitInitializationMode`` from the parameter values; an invalid parameter then
raises, which pythonfmu 0.7 reports as ``fmi2Fatal`` with the message in the FMU log
(it maps every exception of the slave to ``fmi2Fatal``).

The adapter enforces the FMI 2.0 calling sequence (docs/errors.md): ``doStep`` only
between ``fmi2ExitInitializationMode`` and ``fmi2Terminate``, on the communication point
where the previous step ended, with a finite step that is a multiple of 5 ms; inputs
must be finite (the error names the input); parameters are fixed after initialisation.
The first failed call latches the instance: every later call fails too, with a message
naming the call that failed first. ``canGetAndSetFMUstate`` is false, so the FMU-state
functions fail (and latch) instead of returning a state that would not be restored.
"""

from __future__ import annotations

import ctypes
import functools
import math
import weakref
from typing import ClassVar

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment

from ..blocks import BASE_STEP, MAX_PERIOD, TICKS_PER_SECOND, Block, ticks_of, variable_layout

_PY_VARS = {float: Real, int: Integer, bool: Boolean, str: String}


def _survive_pythonfmu_error(method):
    """Keep the objects pythonfmu releases twice after an exception alive until it is done.

    When a slave method raises, pythonfmu 0.7 releases its references to the slave
    instance, its class and its log queue at once, and again when the instance is freed.
    One extra reference on each, taken here before the exception leaves the slave, balances
    the second release (without it the class is freed after two failed instantiations in a
    process and the next FMI call crashes).
    """

    @functools.wraps(method)
    def wrapper(self, *args):
        try:
            return method(self, *args)
        except BaseException as exc:
            self._fail(method.__name__, exc)
            raise

    return wrapper


def _keep_alive(slave) -> None:
    for obj in (slave, type(slave), slave.log_queue):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


class BlockSlave(Fmi2Slave):
    """pythonfmu co-simulation slave wrapping one block class (set ``block_class`` in a subclass)."""

    block_class: ClassVar[type[Block]]
    #: Every FMI entry point a latched instance refuses (pythonfmu looks them up on the instance).
    _ENTRY_POINTS = (
        "setup_experiment",
        "enter_initialization_mode",
        "exit_initialization_mode",
        "do_step",
        "terminate",
        "get_real",
        "get_integer",
        "get_boolean",
        "get_string",
        "set_real",
        "set_integer",
        "set_boolean",
        "set_string",
        "_get_fmu_state",
        "_set_fmu_state",
    )
    _live: ClassVar[weakref.WeakSet] = weakref.WeakSet()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = self.block_class
        # Hosts with default settings step at the DefaultExperiment step size: the default period.
        period = next(v for v in cls.all_parameters() if v.name == "period").default
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=period)
        self.modelName = cls.model_name
        self.description = cls.description
        self.block: Block | None = None
        self._phase = "instantiated"
        self._step = self._not_stepping
        self._step_size = None
        self._n_ticks = 0
        self._next_tick = None
        BlockSlave._live.add(self)
        layout = variable_layout(cls)
        self._values = [var.default for var, _ in layout]
        n_par = len(cls.all_parameters())
        n_in = len(cls.inputs)
        self._params = range(0, n_par)
        self._in = slice(n_par, n_par + n_in)
        self._out = slice(n_par + n_in, len(layout))
        self._by_type: dict[type, set[int]] = {t: set() for t in _PY_VARS}
        self._settable: dict[type, set[int]] = {t: set() for t in _PY_VARS}
        # Fast paths for the master's batched calls: all Real inputs / all Real outputs in VR order.
        real_in = [vr for vr in range(self._in.start, self._in.stop) if layout[vr][0].type is float]
        real_out = [vr for vr in range(self._out.start, self._out.stop) if layout[vr][0].type is float]
        self._fast_in = real_in if len(real_in) == n_in else None
        self._fast_out = real_out if real_out == list(range(self._out.start, self._out.start + len(real_out))) else None
        self._fast_out_slice = slice(self._out.start, self._out.start + len(real_out))
        for vr, (var, causality) in enumerate(layout):
            self._by_type[var.type].add(vr)
            if causality != "output":
                self._settable[var.type].add(vr)
            variability = None
            if causality == "parameter":
                variability = Fmi2Variability.fixed
            elif var.type is not float:
                variability = Fmi2Variability.discrete
            self.register_variable(
                _PY_VARS[var.type](
                    var.name,
                    causality=getattr(Fmi2Causality, causality),
                    variability=variability,
                    description=f"{var.description} [{var.unit}]" if var.unit else var.description,
                    getter=lambda: None,
                    setter=lambda value: None,
                )
            )

    def _fail(self, call: str, exc: BaseException) -> None:
        """Latch the instance after the exception ``exc`` in ``call`` (pythonfmu turns it into fmi2Fatal)."""
        _keep_alive(self)
        if self._phase == "failed":
            return
        self._phase = "failed"
        reason = f"{_FMI_NAMES.get(call, call)} failed: {exc}"
        model = self.block_class.model_name

        def refuse(*args):
            _keep_alive(self)
            raise RuntimeError(f"{model}: refused after an earlier fatal error ({reason}); only fmi2FreeInstance is allowed")

        for name in self._ENTRY_POINTS:
            setattr(self, name, refuse)

    def _not_stepping(self, tick, n_ticks, u):
        model = self.block_class.model_name
        if self._phase == "terminated":
            raise RuntimeError(f"{model}: fmi2DoStep after fmi2Terminate (only fmi2Get*, fmi2Reset and fmi2FreeInstance are allowed)")
        raise RuntimeError(
            f"{model}: fmi2DoStep before initialisation (call fmi2EnterInitializationMode and fmi2ExitInitializationMode first)"
        )

    def _require(self, call: str, *phases: str) -> None:
        if self._phase not in phases:
            raise RuntimeError(f"{self.block_class.model_name}: {_FMI_NAMES[call]} is not allowed {_PHASE_TEXT[self._phase]}")

    @_survive_pythonfmu_error
    def setup_experiment(self, *args):
        self._require("setup_experiment", "instantiated")

    @_survive_pythonfmu_error
    def enter_initialization_mode(self):
        self._require("enter_initialization_mode", "instantiated")
        self._phase = "initialising"

    def to_xml(self, model_options=None):
        """pythonfmu's modelDescription completed for the block (called by pythonfmu's builder only)."""
        from .build import complete_model_description

        return complete_model_description(super().to_xml(model_options or {}), self.block_class)

    @_survive_pythonfmu_error
    def exit_initialization_mode(self):
        self._require("exit_initialization_mode", "initialising")
        values = self._values
        cls = self.block_class
        params = {var.name: values[vr] for vr, var in zip(self._params, cls.all_parameters())}
        self.block = cls(**params)
        self.block.check_inputs(values[self._in])
        self.block.u = values[self._in]
        values[self._out] = self.block.y
        for kind in self._settable:  # parameters are fixed from now on
            self._settable[kind].difference_update(self._params)
        self._step = self.block.step
        self._step_size = None
        self._period = self.block.n_ticks
        self._n_ticks = 0
        self._repeat = 1
        self._phase = "stepping"

    @_survive_pythonfmu_error
    def terminate(self):
        self._require("terminate", "stepping", "initialising", "instantiated")
        self._phase = "terminated"
        self._step = self._not_stepping
        self._fast_in = None
        for kind in self._settable:
            self._settable[kind].clear()

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance by ``step_size``: ``k`` steps of the block's period with the inputs held.

        A communication step that is not a whole number ``k >= 1`` of the period, or that is
        longer than ``MAX_PERIOD``, is refused (fmi2Error) with a message naming both.
        """
        try:
            if self._phase != "stepping":
                self._not_stepping(0, 0, None)
            if step_size != self._step_size:
                self._set_step_size(step_size)
            t = current_time * TICKS_PER_SECOND
            if not math.isfinite(t):
                raise ValueError(f"{self.block_class.model_name}: communication point {current_time!r} s is not finite")
            tick = round(t)
            if not -1e-6 < tick - t < 1e-6:
                raise ValueError(f"{self.block_class.model_name}: time {current_time!r} s is not on the {BASE_STEP * 1000:g} ms grid")
            if tick != self._next_tick and self._next_tick is not None:
                raise ValueError(
                    f"{self.block_class.model_name}: fmi2DoStep at t = {current_time!r} s, but the "
                    f"previous step ended at {self._next_tick / TICKS_PER_SECOND!r} s (the FMU cannot "
                    f"go back or skip time: canGetAndSetFMUstate is false)"
                )
            values = self._values
            n = self._n_ticks
            if self._repeat == 1:
                values[self._out] = self._step(tick, n, values[self._in])
            else:
                u = values[self._in]
                for i in range(self._repeat):
                    values[self._out] = self._step(tick + i * n, n, u)
            self._next_tick = tick + n * self._repeat
            return True
        except BaseException as exc:
            self._fail("do_step", exc)
            raise

    def _set_step_size(self, step_size: float) -> None:
        """Check a new communication step: finite, on the grid, at most ``MAX_PERIOD``, ``k`` periods.

        The bound keeps one ``doStep`` within the work of ``MAX_PERIOD`` seconds of steps
        (the longest period a block may declare), whatever step a host asks for.
        """
        period = self._period
        model = self.block_class.model_name
        if not (isinstance(step_size, float) and math.isfinite(step_size) and step_size > 0.0):
            ticks_of(step_size, f"{model}: communication step")  # raises: not finite, zero or negative
        n = step_size * TICKS_PER_SECOND
        total = round(n)
        if total > round(MAX_PERIOD * TICKS_PER_SECOND):
            raise ValueError(
                f"{model}: communication step {step_size!r} s exceeds the bound of {MAX_PERIOD:g} s "
                f"(MAX_PERIOD: one fmi2DoStep does at most that many seconds of steps)"
            )
        if not -1e-6 < total - n < 1e-6 or total < period or total % period:
            raise ValueError(
                f"{self.block_class.model_name}: communication step {step_size!r} s is not a whole "
                f"number of its period {period * BASE_STEP:g} s"
            )
        self._n_ticks = period
        self._repeat = total // period
        self._step_size = step_size

    def _get(self, vrs, kind: type):
        if not self._by_type[kind].issuperset(vrs):
            raise TypeError(f"{self.block_class.model_name}: value references {list(vrs)} are not all {kind.__name__}")
        values = self._values
        return [values[vr] for vr in vrs]

    def _set(self, vrs, new_values, kind: type, convert):
        if self._phase == "terminated":
            raise RuntimeError(f"{self.block_class.model_name}: fmi2Set{_PY_VARS[kind].__name__} after fmi2Terminate")
        if not self._settable[kind].issuperset(vrs):
            raise TypeError(
                f"{self.block_class.model_name}: value references {list(vrs)} are not all settable "
                f"{kind.__name__} variables (parameters are fixed after initialisation)"
            )
        values = self._values
        for vr, value in zip(vrs, new_values):
            values[vr] = convert(value)

    def get_real(self, vrs):
        if vrs == self._fast_out:
            return self._values[self._fast_out_slice]
        try:
            return self._get(vrs, float)
        except BaseException as exc:
            self._fail("get_real", exc)
            raise

    @_survive_pythonfmu_error
    def get_integer(self, vrs):
        return self._get(vrs, int)

    @_survive_pythonfmu_error
    def get_boolean(self, vrs):
        return self._get(vrs, bool)

    @_survive_pythonfmu_error
    def get_string(self, vrs):
        return self._get(vrs, str)

    def set_real(self, vrs, values):
        if vrs == self._fast_in:
            self._values[self._in] = values
            return
        try:
            self._set(vrs, values, float, float)
        except BaseException as exc:
            self._fail("set_real", exc)
            raise

    @_survive_pythonfmu_error
    def set_integer(self, vrs, values):
        self._set(vrs, values, int, int)

    @_survive_pythonfmu_error
    def set_boolean(self, vrs, values):
        self._set(vrs, values, bool, bool)

    @_survive_pythonfmu_error
    def set_string(self, vrs, values):
        self._set(vrs, values, str, str)

    @_survive_pythonfmu_error
    def _get_fmu_state(self):
        raise RuntimeError(f"{self.block_class.model_name}: fmi2GetFMUstate is not supported (canGetAndSetFMUstate is false)")

    @_survive_pythonfmu_error
    def _set_fmu_state(self, state):
        raise RuntimeError(f"{self.block_class.model_name}: fmi2SetFMUstate is not supported (canGetAndSetFMUstate is false)")

    @classmethod
    def _refuse_on_class(cls, call: str):
        # Called on the class, so the failing instance is unknown: every live instance of the class gets the
        # extra references that pythonfmu's release after the exception takes (a leak, never a crash).
        for slave in list(cls._live):
            if isinstance(slave, cls):
                _keep_alive(slave)
        raise RuntimeError(f"{cls.block_class.model_name}: {call} is not supported (canSerializeFMUstate is false)")

    @classmethod
    def _fmu_state_from_bytes(cls, state):
        cls._refuse_on_class("fmi2DeSerializeFMUstate")

    @classmethod
    def _fmu_state_to_bytes(cls, state):
        cls._refuse_on_class("fmi2SerializeFMUstate")


_FMI_NAMES = {
    "setup_experiment": "fmi2SetupExperiment",
    "enter_initialization_mode": "fmi2EnterInitializationMode",
    "exit_initialization_mode": "fmi2ExitInitializationMode",
    "do_step": "fmi2DoStep",
    "terminate": "fmi2Terminate",
    "get_real": "fmi2GetReal",
    "get_integer": "fmi2GetInteger",
    "get_boolean": "fmi2GetBoolean",
    "get_string": "fmi2GetString",
    "set_real": "fmi2SetReal",
    "set_integer": "fmi2SetInteger",
    "set_boolean": "fmi2SetBoolean",
    "set_string": "fmi2SetString",
    "_get_fmu_state": "fmi2GetFMUstate",
    "_set_fmu_state": "fmi2SetFMUstate",
}
_PHASE_TEXT = {
    "instantiated": "before fmi2EnterInitializationMode",
    "initialising": "in initialisation mode",
    "stepping": "after initialisation",
    "terminated": "after fmi2Terminate",
}
