"""Node runtimes: how the master steps one node, in-process or as an FMU.

Both kinds expose the same small protocol used by the master's tick loop:
``outputs`` (names, in the order of the published values), ``pub`` (the
current published output values), ``step(tick, n_ticks, u)`` returning the new
output values, and ``close()``.
"""
from __future__ import annotations

import atexit
import collections
import ctypes
import functools
import itertools
import logging
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

from pendubot_fmu.blocks import TICKS_PER_SECOND, variable_layout

from .external import fmu_info
from .graph import Terminated
from .scenario import Node

log = logging.getLogger(__name__)


class NodeError(RuntimeError):
    """A node failed (exception in a block, or an FMI call that returned an error)."""


class InProcessRuntime:
    """Runs the plain block object of a node (no FMI)."""

    def __init__(self, node: Node):
        self.node = node
        self.block = node.block_class(**node.all_parameters())
        self.outputs = [v.name for v in node.block_class.outputs]
        self.pub = self.block.y
        self.step = self.block.step

    def close(self) -> None:
        """Nothing to release."""


#: fmi2Status fmi2Discard and fmi2StatusKind fmi2Terminated (fmi2FunctionTypes.h).
_FMI2_DISCARD = 2
_FMI2_TERMINATED = 3
_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR, 4: logging.CRITICAL}

#: Message sinks of the live FMI 2.0 instances of this process, by their componentEnvironment key.
_SINKS: dict[int, Callable[[int, str], None]] = {}
_KEYS = itertools.count(1)


def _route(environment, instance, status, category, message) -> None:
    text = message.decode("utf-8", "replace").strip() if message else ""
    sink = _SINKS.get(environment or 0)
    if sink is not None:
        sink(status, text)
    else:                                       # an instance of this process that is not ours
        log.log(_LEVELS.get(status, logging.INFO), "[%s] %s", (instance or b"?").decode("utf-8", "replace"), text)


# fmpy's logger proxy (fmpy/logging, needed because ctypes cannot read a printf-style message's
# arguments) formats the message and then calls ONE Python logger per process: the one of the
# last addLoggerProxy call, for every instance whose callbacks went through addLoggerProxy (fmpy's
# default callbacks included). A logger per instance would thus receive every instance's messages
# and leave the proxy calling freed memory once that instance is gone. Every instance of this
# module therefore logs through this one callback, never freed, which routes each message by the
# instance's componentEnvironment.
_ROUTER = fmi2CallbackLoggerTYPE(_route)


def fmi2_callbacks(sink: Callable[[int, str], None]) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks that deliver the messages of the instance created with them to ``sink``.

    Parameters
    ----------
    sink : callable(status: int, message: str)
        Called with the fmi2Status and the formatted message of each log message.

    Returns
    -------
    fmi2CallbackFunctions
        Pass to ``FMU2Slave.instantiate(callbacks=...)``; keep it while the instance lives and
        give it to :func:`release_callbacks` after ``fmi2FreeInstance``.
    """
    key = next(_KEYS)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _ROUTER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = key
    _SINKS[key] = sink
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks


def release_callbacks(callbacks: fmi2CallbackFunctions) -> None:
    """Stop delivering messages to the sink of ``callbacks`` (call after ``fmi2FreeInstance``)."""
    _SINKS.pop(callbacks.componentEnvironment or 0, None)


class FMURuntime:
    """Runs a node as an FMU through fmpy's FMI 2.0 co-simulation interface.

    The hot path calls the FMU's ``fmi2SetReal``, ``fmi2DoStep`` and
    ``fmi2GetReal`` (``fmi2GetInteger`` when integer outputs are used) through
    ctypes with value-reference and value buffers allocated once.

    Parameters
    ----------
    node : Node
        The scenario node.
    path : Path
        The FMU file.
    stop_time : float
        Passed to ``fmi2SetupExperiment`` (s).
    needed : set of str, optional
        Outputs the master uses; Integer and Boolean outputs outside it are not read
        (saves one FMI call per step). All outputs are read when omitted.
    """

    def __init__(self, node: Node, path: Path, stop_time: float, needed: set[str] | None = None):
        self._needed = needed
        self.node = node
        self.path = Path(path)
        self.messages: collections.deque[str] = collections.deque(maxlen=50)
        self._fmu = None
        self._failed = False
        try:
            self._open(stop_time)
        except Exception:
            self.close()
            raise

    def _open(self, stop_time: float) -> None:
        node = self.node
        md = read_model_description(str(self.path))
        by_name = {v.name: v for v in md.modelVariables}
        layout = variable_layout(node.block_class) if node.source is None else []   # an external FMU: as read
        for var, causality in layout:
            fv = by_name.get(var.name)
            if fv is None or fv.causality != causality or fv.type != var.fmi_type:
                raise NodeError(f"{self.path.name}: variable '{var.name}' does not match block '{node.fmu}'; "
                                f"rebuild the FMUs (pendubot build --force)")
        folder = unpacked(self.path)
        if "pythonfmu" in (md.generationTool or "").lower():     # C FMUs (C twins, external ones) need no slave module
            check_unpacked(self.path, Path(folder))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=node.name)
        self._callbacks = fmi2_callbacks(self._log)
        try:
            fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            release_callbacks(self._callbacks)
            raise NodeError(self._describe(str(exc))) from None
        self._fmu = fmu
        params = node.all_parameters()
        for var in node.block_class.all_parameters():
            if var.name in params:
                setter = {"Real": fmu.setReal, "Integer": fmu.setInteger,
                          "Boolean": fmu.setBoolean, "String": fmu.setString}[var.fmi_type]
                self._guard(setter, [by_name[var.name].valueReference], [params[var.name]])
        self._guard(fmu.setupExperiment, startTime=0.0, stopTime=stop_time)
        self._guard(fmu.enterInitializationMode)
        self._guard(fmu.exitInitializationMode)

        inputs = node.block_class.inputs
        for var in inputs:
            if var.type not in (float, int):
                raise NodeError(f"{self.path.name}: input '{var.name}' of type {var.fmi_type} is not supported by the master")
        self._in_real = [j for j, v in enumerate(inputs) if v.type is float]
        self._in_int = [j for j, v in enumerate(inputs) if v.type is int]
        outputs = node.block_class.outputs
        real_out = [v for v in outputs if v.type is float]
        int_out = [v for v in outputs if v.type in (int, bool) and (self._needed is None or v.name in self._needed)]
        self.outputs = [v.name for v in real_out + int_out]
        vr = {name: by_name[name].valueReference for name in by_name}

        def array(ctype, values):
            return (ctype * len(values))(*values)

        self._in_vr = array(ctypes.c_uint, [vr[inputs[j].name] for j in self._in_real])
        self._in_val = (ctypes.c_double * len(self._in_real))()
        self._in_int_vr = array(ctypes.c_uint, [vr[inputs[j].name] for j in self._in_int])
        self._in_int_val = (ctypes.c_int * len(self._in_int))()
        self._out_vr = array(ctypes.c_uint, [vr[v.name] for v in real_out])
        self._out_val = (ctypes.c_double * len(real_out))()
        self._out_int_vr = array(ctypes.c_uint, [vr[v.name] for v in int_out])
        self._out_int_val = (ctypes.c_int * len(int_out))()
        self._all_real_in_order = self._in_real == list(range(len(inputs)))
        # Hot path: the same C functions without argument conversion and without releasing the GIL
        # (fmpy's CDLL calls release it; the pythonfmu FMU then takes it back at once), called with
        # ctypes arguments built once.
        dll = ctypes.PyDLL(None, handle=fmu.dll._handle)
        for name in ("fmi2SetReal", "fmi2SetInteger", "fmi2DoStep", "fmi2GetReal", "fmi2GetInteger"):
            getattr(dll, name).restype = ctypes.c_int
        self._c_get_boolean_status = getattr(dll, "fmi2GetBooleanStatus", None)     # an FMU may lack it
        self._c_set_real, self._c_set_int = dll.fmi2SetReal, dll.fmi2SetInteger
        self._c_do_step, self._c_get_real, self._c_get_int = dll.fmi2DoStep, dll.fmi2GetReal, dll.fmi2GetInteger
        self._component = ctypes.c_void_p(fmu.component)
        self._n_in, self._n_in_int = ctypes.c_size_t(len(self._in_vr)), ctypes.c_size_t(len(self._in_int_vr))
        self._n_out, self._n_out_int = ctypes.c_size_t(len(self._out_vr)), ctypes.c_size_t(len(self._out_int_vr))
        self._has_int_in, self._has_int_out = bool(self._in_int), bool(int_out)
        self._t = ctypes.c_double(0.0)
        self._h = ctypes.c_double(0.0)
        self._true = ctypes.c_int(1)
        self.pub = self._read()

    def _log(self, status: int, text: str) -> None:
        """Message sink: keep the message (the last one explains an error) and pass it to ``logging``."""
        self.messages.append(text)
        log.log(_LEVELS.get(status, logging.INFO), "[%s] %s", self.node.name, text)

    def _guard(self, call, *args, **kwargs):
        try:
            return call(*args, **kwargs)
        except Exception as exc:
            self._failed = True
            raise NodeError(self._describe(str(exc))) from None

    def _describe(self, what: str) -> str:
        detail = _last_line(self.messages)
        return f"{self.path.name}: {what}" + (f": {detail}" if detail else "")

    def _fail(self, function: str, status: int):
        self._failed = True
        raise NodeError(self._describe(f"{function} returned status {status}"))

    def _read(self):
        c = self._component
        status = self._c_get_real(c, self._out_vr, self._n_out, self._out_val)
        if status > 1:
            self._fail("fmi2GetReal", status)
        y = self._out_val[:]
        if self._has_int_out:
            status = self._c_get_int(c, self._out_int_vr, self._n_out_int, self._out_int_val)
            if status > 1:
                self._fail("fmi2GetInteger", status)
            y += self._out_int_val[:]
        return y

    def step(self, tick: int, n_ticks: int, u):
        """Set the inputs, call ``fmi2DoStep`` for ``n_ticks`` base steps and read the outputs."""
        c = self._component
        in_val = self._in_val
        if self._all_real_in_order:
            in_val[:] = u
        else:
            in_val[:] = [u[j] for j in self._in_real]
        status = self._c_set_real(c, self._in_vr, self._n_in, in_val)
        if status > 1:
            self._fail("fmi2SetReal", status)
        if self._has_int_in:
            self._in_int_val[:] = [int(u[j]) for j in self._in_int]
            status = self._c_set_int(c, self._in_int_vr, self._n_in_int, self._in_int_val)
            if status > 1:
                self._fail("fmi2SetInteger", status)
        self._t.value = tick / TICKS_PER_SECOND
        self._h.value = n_ticks / TICKS_PER_SECOND
        status = self._c_do_step(c, self._t, self._h, self._true)
        if status > 1:
            if status == _FMI2_DISCARD and self._asks_to_terminate():
                raise Terminated(f"{self.path.name}: fmi2DoStep asked to terminate the simulation")
            self._fail("fmi2DoStep", status)
        if self._has_int_out:
            return self._read()
        status = self._c_get_real(c, self._out_vr, self._n_out, self._out_val)
        if status > 1:
            self._fail("fmi2GetReal", status)
        return self._out_val[:]

    def _asks_to_terminate(self) -> bool:
        """After ``fmi2Discard``: whether ``fmi2GetBooleanStatus(fmi2Terminated)`` says the FMU wants to end the run."""
        if self._c_get_boolean_status is None:
            return False
        value = ctypes.c_int(0)
        self._c_get_boolean_status.restype = ctypes.c_int
        status = self._c_get_boolean_status(self._component, _FMI2_TERMINATED, ctypes.byref(value))
        return status == 0 and bool(value.value)

    def close(self) -> None:
        """Terminate (unless an FMI call failed) and free the instance (the unpacked FMU stays: :func:`unpacked`).

        After fmi2Error the FMI 2.0 standard allows only fmi2Reset and fmi2FreeInstance, so a failed
        instance is freed without fmi2Terminate.
        """
        if self._fmu is not None:
            fmu, self._fmu = self._fmu, None
            if not self._failed:
                try:
                    fmu.terminate()
                except Exception as exc:
                    log.warning("%s: fmi2Terminate failed: %s", self.path.name, exc)
            fmu.freeInstance()
            release_callbacks(self._callbacks)


class FMU3Runtime:
    """Runs an external FMI 3.0 co-simulation FMU through fmpy's ``FMU3Slave`` (no event mode).

    Same protocol as :class:`FMURuntime`: ``outputs``, ``pub``, ``step(tick, n_ticks, u)``,
    ``close()``; the FMU's log messages go to ``logging`` and end the message of a failed call.
    """

    def __init__(self, node: Node, path: Path, stop_time: float, needed: set[str] | None = None):
        from fmpy.fmi3 import FMU3Slave

        self.node = node
        self.path = Path(path)
        self.messages: collections.deque[str] = collections.deque(maxlen=50)
        self._fmu: FMU3Slave | None = None
        self._failed = False
        md = read_model_description(str(self.path))
        self._types = {v.name: v.type for v in md.modelVariables}
        self._vr = {v.name: v.valueReference for v in md.modelVariables}
        folder = unpacked(self.path)
        try:
            fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=node.name)
            self._call(fmu.instantiate, loggingOn=True, logMessage=self._log)
            self._fmu = fmu
            for name, value in node.all_parameters().items():
                self._set([name], [value])
            self._call(fmu.enterInitializationMode, startTime=0.0, stopTime=stop_time)
            self._call(fmu.exitInitializationMode)
            self._inputs = [v.name for v in node.block_class.inputs]
            self.outputs = [v.name for v in node.block_class.outputs]
            self.pub = self._get(self.outputs)
        except Exception:
            self.close()
            raise

    def _log(self, environment, status, category, message):
        text = message.decode("utf-8", "replace").strip() if message else ""
        self.messages.append(text)
        log.log(_LEVELS.get(status, logging.INFO), "[%s] %s", self.node.name, text)

    def _call(self, call, *args, **kwargs):
        try:
            return call(*args, **kwargs)
        except Exception as exc:                      # fmpy raises FMICallException, or Exception at instantiate
            self._failed = True
            detail = _last_line(self.messages)
            raise NodeError(f"{self.path.name}: {exc}" + (f": {detail}" if detail else "")) from None

    def _set(self, names, values) -> None:
        for name, value in zip(names, values):
            self._call(getattr(self._fmu, f"set{self._types[name]}"), [self._vr[name]], [value])

    def _get(self, names) -> list:
        return [self._call(getattr(self._fmu, f"get{self._types[name]}"), [self._vr[name]])[0] for name in names]

    def step(self, tick: int, n_ticks: int, u):
        """Set the inputs, call ``fmi3DoStep`` for ``n_ticks`` base steps and read the outputs."""
        self._set(self._inputs, u)
        if self._fmu is None:
            raise NodeError(f"{self.path.name}: fmi3DoStep after the instance was freed")
        _, terminate, _, _ = self._call(self._fmu.doStep, tick / TICKS_PER_SECOND, n_ticks / TICKS_PER_SECOND)
        if terminate:
            raise Terminated(f"{self.path.name}: fmi3DoStep asked to terminate the simulation")
        return self._get(self.outputs)

    def close(self) -> None:
        """Terminate (unless a call failed) and free the instance (the unpacked FMU stays: :func:`unpacked`)."""
        if self._fmu is not None:
            fmu, self._fmu = self._fmu, None
            if not self._failed:
                try:
                    fmu.terminate()
                except Exception as exc:              # fmpy's FMICallException
                    log.warning("%s: fmi3Terminate failed: %s", self.path.name, exc)
            fmu.freeInstance()


def open_runtime(node: Node, mode: str, fmu_dir: Path | str, stop_time: float, needed: set[str] | None = None):
    """The runtime of ``node``: its FMU in ``fmu_dir`` (``mode = "fmu"``) or its plain block; an external
    node (``node.source``) always runs its FMU (FMI 2.0 or 3.0)."""
    if node.source is not None:
        if fmu_info(node.block_class).fmi_version == "3.0":
            return FMU3Runtime(node, node.source, stop_time, needed)
        return FMURuntime(node, node.source, stop_time, needed)
    if mode == "fmu":
        from pendubot_fmu.fmi.build import fmu_path

        return FMURuntime(node, fmu_path(Path(fmu_dir), node.fmu), stop_time, needed)
    return InProcessRuntime(node)


#: Each FMU file this process has unpacked: (resolved path, size, mtime in ns) -> its folder.
_UNPACKED: dict[tuple[str, int, int], str] = {}


@functools.cache
def _unpack_root() -> str:
    """This process's folder of unpacked FMUs, deleted when it exits."""
    root = tempfile.mkdtemp(prefix="pendubot_fmus_")
    atexit.register(shutil.rmtree, root, True)
    return root


def unpacked(path: Path) -> str:
    """The folder ``path`` is unpacked into, once per process and FMU file (a rebuilt file is unpacked anew).

    pythonfmu 0.7's binaries cannot be unloaded (``STB_GNU_UNIQUE`` symbols), so unpacking every run
    anew mapped another copy of each binary per run: in one process, 1.1 MB of RSS and 24 more
    mappings per run of the 4-FMU cascade, and ``dlopen`` would fail once the kernel's 65 530 mappings
    are used (after some 2 700 runs in a sweep's runner process). Loading the same file again reuses
    its mapping. The folders are deleted when the process exits.
    """
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    folder = _UNPACKED.get(key)
    if folder is None or not Path(folder).is_dir():
        folder = _UNPACKED[key] = extract(str(path), unzipdir=tempfile.mkdtemp(dir=_unpack_root()))
    return folder


def check_unpacked(path: Path, directory: Path) -> None:
    """Refuse an unpacked pythonfmu FMU whose resources cannot start its slave.

    pythonfmu 0.7's ``fmi2Instantiate`` reads ``resources/slavemodule.txt`` and imports the module
    it names; with the file or the module missing it releases objects it never created and the
    host process dies (heap corruption), so the host checks before it instantiates.

    Raises
    ------
    NodeError
        Naming the FMU and the missing file.
    """
    resources = directory / "resources"
    module_file = resources / "slavemodule.txt"
    if not module_file.is_file():
        raise NodeError(f"{path.name}: resources/slavemodule.txt is missing: not a complete pythonfmu FMU "
                        f"(rebuild it: pendubot build --force)")
    module = module_file.read_text(encoding="utf-8", errors="replace").strip()
    if not module.isidentifier() or not (resources / f"{module}.py").is_file():
        raise NodeError(f"{path.name}: resources/{module or '<empty>'}.py named by resources/slavemodule.txt is "
                        f"missing (rebuild it: pendubot build --force)")


def _last_line(messages) -> str:
    for text in reversed(messages):
        for line in reversed(text.splitlines()):
            if line.strip():
                return line.strip()
    return ""
