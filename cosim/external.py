"""External FMUs as scenario nodes: the interface of any FMI 2.0 or 3.0 co-simulation FMU.

A node ``fmu = "path/to/Any.fmu"`` (a value ending in ``.fmu``, relative to the scenario
file that names it) is described by :func:`interface_of`, which reads the FMU's
``modelDescription.xml`` and returns a class with the same interface declaration as a
:class:`~pendubot_fmu.blocks.Block` (``parameters``, ``inputs``, ``outputs``,
``feedthrough``, ``all_parameters``, ``check_parameters``), so the scenario checks, the
master and the SSP export treat it like one of ours. It cannot run in-process: an external
node always runs as an FMU (in either ``--mode``). See docs/byo_controller.md.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pendubot_fmu.blocks import BASE_STEP, ParameterError, Var

#: FMI 2.0 and 3.0 variable types and the Python type that holds their values.
_TYPES = {
    "Real": float,
    "Integer": int,
    "Enumeration": int,
    "Boolean": bool,
    "String": str,
    "Float64": float,
    "Float32": float,
    "Int8": int,
    "UInt8": int,
    "Int16": int,
    "UInt16": int,
    "Int32": int,
    "UInt32": int,
    "Int64": int,
    "UInt64": int,
}
#: The FMI versions an external node may have.
FMI_VERSIONS = ("2.0", "3.0")
#: Largest external FMU file (bytes): a compiled controller FMU is a few hundred KB, one that
#: bundles a Python runtime a few tens of MB; larger archives are refused before unzipping.
MAX_FMU_BYTES = 256 << 20


class ExternalFMUError(ValueError):
    """An FMU cannot be a node (unreadable, not co-simulation, unsupported variables)."""


@dataclass(frozen=True)
class FMUInfo:
    """What the scenario checks need beyond the variables.

    Parameters
    ----------
    path : Path
        The FMU file.
    fmi_version : str
        ``"2.0"`` or ``"3.0"``.
    model_identifier : str
        Co-simulation model identifier (the binary's name).
    step_size : float or None
        ``DefaultExperiment stepSize`` (s), if declared.
    variable_step : bool
        ``canHandleVariableCommunicationStepSize``.
    """

    path: Path
    fmi_version: str
    model_identifier: str
    step_size: float | None
    variable_step: bool


class ExternalInterface:
    """Interface declaration of an external FMU (subclassed per FMU by :func:`interface_of`)."""

    type_name = ""
    model_name = ""
    description = ""
    parameters: tuple[Var, ...] = ()
    inputs: tuple[Var, ...] = ()
    outputs: tuple[Var, ...] = ()
    feedthrough = True
    info: FMUInfo

    @classmethod
    def all_parameters(cls) -> tuple[Var, ...]:
        """The FMU's parameters (an external FMU gets no imposed ``period`` parameter)."""
        return cls.parameters

    @classmethod
    def check_parameters(cls, params: Mapping[str, Any]) -> None:
        """Check names, types, finiteness and the declared ``min``/``max`` of ``params``.

        Raises
        ------
        ParameterError
            Naming the parameter.
        """
        spec = {v.name: v for v in cls.parameters}
        for name, value in params.items():
            if name not in spec:
                raise ParameterError(name, f"not a parameter of {cls.info.path.name} (parameters: {', '.join(spec) or 'none'})")
            value = spec[name].coerce(value)
            if isinstance(value, float) and not math.isfinite(value):
                raise ParameterError(name, f"must be finite (got {value})")
            spec[name].check(value)


def fmu_info(interface: type) -> FMUInfo:
    """The :class:`FMUInfo` of an external node's interface class (the ``block_class`` of a :class:`cosim.scenario.Node`
    when its ``source`` is set).

    Raises
    ------
    TypeError
        When ``interface`` is not an external FMU's interface (:func:`interface_of`).
    """
    if not issubclass(interface, ExternalInterface):
        raise TypeError(f"{interface.__name__} is not the interface of an external FMU")
    return interface.info


def interface_of(path: Path) -> type[ExternalInterface]:
    """The interface class of the FMU at ``path``.

    Raises
    ------
    ExternalFMUError
        With one line saying what is wrong.
    """
    from fmpy import read_model_description

    path = Path(path)
    try:
        file_stat = os.stat(path)
    except ValueError:  # an embedded NUL byte
        raise ExternalFMUError("the path contains a NUL byte") from None
    except OSError as exc:
        raise ExternalFMUError(f"no such FMU {path} ({exc.strerror})") from None
    if not stat.S_ISREG(file_stat.st_mode):
        raise ExternalFMUError(f"{path} is not a regular file")
    if file_stat.st_size > MAX_FMU_BYTES:
        raise ExternalFMUError(f"{path} has {file_stat.st_size} bytes, at most {MAX_FMU_BYTES} allowed")
    try:
        md = read_model_description(str(path))
    except Exception as exc:  # fmpy raises plain Exceptions for bad archives and XML
        raise ExternalFMUError(f"{path.name}: not a readable FMU ({_first_line(exc)})") from None
    if md.fmiVersion not in FMI_VERSIONS:
        raise ExternalFMUError(f"{path.name}: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 co-simulation)")
    if md.coSimulation is None:
        raise ExternalFMUError(f"{path.name}: not a co-simulation FMU (model exchange only)")
    groups: dict[str, list[Var]] = {"parameter": [], "input": [], "output": []}
    for v in md.modelVariables:
        if v.causality not in groups:
            continue
        if v.type not in _TYPES:
            raise ExternalFMUError(f"{path.name}: variable '{v.name}' has unsupported type {v.type}")
        if getattr(v, "dimensions", None):
            raise ExternalFMUError(f"{path.name}: variable '{v.name}' is an array (scalar variables only)")
        if "." in v.name or "[" in v.name:
            raise ExternalFMUError(f"{path.name}: variable '{v.name}': names with '.' or '[' cannot be addressed as 'node.variable'")
        if v.causality == "input" and _TYPES[v.type] not in (float, int):
            raise ExternalFMUError(f"{path.name}: input '{v.name}' is {v.type}: the master exchanges Real and Integer inputs only")
        groups[v.causality].append(_var(v))
    inputs = {v.name for v in groups["input"]}
    feedthrough = any(u.dependencies is None or any(d.name in inputs for d in u.dependencies) for u in md.outputs) if inputs else False
    experiment = md.defaultExperiment
    step = float(experiment.stepSize) if experiment is not None and experiment.stepSize else None
    info = FMUInfo(path, md.fmiVersion, md.coSimulation.modelIdentifier, step, bool(md.coSimulation.canHandleVariableCommunicationStepSize))
    return type(
        f"External_{md.coSimulation.modelIdentifier}",
        (ExternalInterface,),
        {
            "type_name": path.name,
            "model_name": md.modelName,
            "description": md.description or "",
            "parameters": tuple(groups["parameter"]),
            "inputs": tuple(groups["input"]),
            "outputs": tuple(groups["output"]),
            "feedthrough": feedthrough,
            "info": info,
        },
    )


def node_ticks(cls: type[ExternalInterface], period: float | None) -> int:
    """The node's period in base ticks: the scenario's ``period`` when given, else the FMU's step size.

    Raises
    ------
    ParameterError
        ``period`` when the period is not a positive multiple of the base step, or when the
        scenario's period is not a whole number of the FMU's declared step size.
    """
    info = cls.info
    if period is None:
        if info.step_size is None:
            return 1
        return _ticks(info.step_size, f"the FMU's DefaultExperiment stepSize ({info.step_size!r} s)")
    n = _ticks(period, f"{period!r} s")
    if info.step_size is not None:
        k = period / info.step_size
        if abs(k - round(k)) > 1e-9 or round(k) < 1:
            raise ParameterError("period", f"{period!r} s is not a whole number of {info.path.name}'s step size {info.step_size!r} s")
    return n


def _ticks(seconds: float, what: str) -> int:
    n = round(seconds / BASE_STEP)
    if n < 1 or abs(n * BASE_STEP - seconds) > 1e-9:
        raise ParameterError("period", f"{what} is not a positive integer multiple of {BASE_STEP * 1000:g} ms")
    return n


def _var(v) -> Var:
    kind = _TYPES[v.type]
    default = _start(v, kind)
    bounds: dict[str, Any] = {}
    if kind in (float, int) and v.type != "Enumeration":
        if v.min is not None:
            bounds["low"] = float(v.min)
        if v.max is not None:
            bounds["high"] = float(v.max)
    return Var(v.name, kind, v.unit or "", v.description or "", default, False, **bounds)


def _start(v, kind: type):
    if v.start is None:
        return kind()
    if kind is bool:
        return v.start in ("true", "1", True)
    if kind is str:
        return str(v.start)
    return kind(float(v.start)) if kind is int else float(v.start)


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
