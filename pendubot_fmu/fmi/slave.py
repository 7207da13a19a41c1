"""The one generic adapter from a :class:`~pendubot_fmu.blocks.Block` to a pythonfmu slave.

An FMU entry script only names its block class::

    class PendubotNLC(BlockSlave):
        block_class = NLCOuter

Value references follow :func:`~pendubot_fmu.blocks.variable_layout`: the parameters, then the
inputs, then the outputs of the block, in declaration order. All values live in
one flat list indexed by value reference, so ``fmi2Get*``/``fmi2Set*`` are a
list comprehension. The block object itself is built in
``exitInitializationMode`` from the parameter values; an invalid parameter then
raises, which pythonfmu reports as fmi2Error with the message in the FMU log.
"""
from __future__ import annotations

import ctypes
import functools
from typing import ClassVar

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment

from ..blocks import BASE_STEP, TICKS_PER_SECOND, Block, variable_layout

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
        except BaseException:
            _keep_alive(self)
            raise
    return wrapper


def _keep_alive(slave) -> None:
    for obj in (slave, type(slave), slave.log_queue):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


class BlockSlave(Fmi2Slave):
    """pythonfmu co-simulation slave wrapping one block class (set ``block_class`` in a subclass)."""

    block_class: ClassVar[type[Block]]

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = self.block_class
        # Hosts with default settings step at the DefaultExperiment step size: the default period.
        period = next(v for v in cls.all_parameters() if v.name == "period").default
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=period)
        self.modelName = cls.model_name
        self.description = cls.description
        self.block: Block | None = None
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
            self.register_variable(_PY_VARS[var.type](
                var.name, causality=getattr(Fmi2Causality, causality), variability=variability,
                description=f"{var.description} [{var.unit}]" if var.unit else var.description,
                getter=lambda: None, setter=lambda value: None))

    def to_xml(self, model_options=None):
        """pythonfmu's modelDescription completed for the block (called by pythonfmu's builder only)."""
        from .build import complete_model_description

        return complete_model_description(super().to_xml(model_options or {}), self.block_class)

    @_survive_pythonfmu_error
    def exit_initialization_mode(self):
        values = self._values
        cls = self.block_class
        params = {var.name: values[vr] for vr, var in zip(self._params, cls.all_parameters())}
        self.block = cls(**params)
        self.block.u = values[self._in]
        values[self._out] = self.block.y
        for kind in self._settable:                       # parameters are fixed from now on
            self._settable[kind].difference_update(self._params)
        self._step = self.block.step
        self._step_size = None
        self._period = self.block.n_ticks
        self._n_ticks = 0
        self._repeat = 1

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance by ``step_size``: ``k`` steps of the block's period with the inputs held.

        A communication step that is not a whole number ``k >= 1`` of the period is refused
        (fmi2Error) with a message naming both.
        """
        try:
            if step_size != self._step_size:
                self._set_step_size(step_size)
            t = current_time * TICKS_PER_SECOND
            tick = round(t)
            if not -1e-6 < tick - t < 1e-6:
                raise ValueError(f"{self.block_class.model_name}: time {current_time!r} s is not on the "
                                 f"{BASE_STEP * 1000:g} ms grid")
            values = self._values
            n = self._n_ticks
            if self._repeat == 1:
                values[self._out] = self._step(tick, n, values[self._in])
            else:
                u = values[self._in]
                for i in range(self._repeat):
                    values[self._out] = self._step(tick + i * n, n, u)
            return True
        except BaseException:
            _keep_alive(self)
            raise

    def _set_step_size(self, step_size: float) -> None:
        period = self._period
        n = step_size * TICKS_PER_SECOND
        total = round(n)
        if not -1e-6 < total - n < 1e-6 or total < period or total % period:
            raise ValueError(f"{self.block_class.model_name}: communication step {step_size!r} s is not a whole "
                             f"number of its period {period * BASE_STEP:g} s")
        self._n_ticks = period
        self._repeat = total // period
        self._step_size = step_size

    def _get(self, vrs, kind: type):
        if not self._by_type[kind].issuperset(vrs):
            raise TypeError(f"{self.block_class.model_name}: value references {list(vrs)} are not all {kind.__name__}")
        values = self._values
        return [values[vr] for vr in vrs]

    def _set(self, vrs, new_values, kind: type, convert):
        if not self._settable[kind].issuperset(vrs):
            raise TypeError(f"{self.block_class.model_name}: value references {list(vrs)} are not all settable "
                            f"{kind.__name__} variables (parameters are fixed after initialisation)")
        values = self._values
        for vr, value in zip(vrs, new_values):
            values[vr] = convert(value)

    def get_real(self, vrs):
        if vrs == self._fast_out:
            return self._values[self._fast_out_slice]
        try:
            return self._get(vrs, float)
        except BaseException:
            _keep_alive(self)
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
        except BaseException:
            _keep_alive(self)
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
