"""Test helpers for the C twins of the controller blocks (pendubot_fmu/c/blocks, docs/c_blocks.md).

The C sources are compiled with ``gcc -std=c99 -ffp-contract=off`` into one shared library per
test session and called through ctypes. The ctypes mirror of each ``NAME_params`` struct is built
from the Python block's ``Var`` declarations (:func:`params_struct`) and :func:`header_fields`
reads the struct from the C header, so a test can check that the two cannot drift.
:func:`twin_class` makes a :class:`~pendubot_fmu.blocks.Block` subclass that runs the C twin
behind the Python block's interface, for whole-scenario runs in the in-process master.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

from pendubot_fmu.blocks import Block, ParameterError, Var
from pendubot_fmu.fmi import cbuild
from pendubot_fmu.registry import block_class

ROOT = Path(__file__).resolve().parents[1]
C_BLOCKS = ROOT / "pendubot_fmu" / "c" / "blocks"
#: The C twins these tests cover (type names): each is ``<type>.c`` with its ``<type>.h``, the shared
#: code header-only.
TWINS = ("lqr", "lqr4", "mpc1", "mpc2", "nlmpc", "excitation", "supervisor", "simple_swingup", "iofl_swingup", "signal", "channel")
#: Bytes reserved for a C state struct (larger than every NAME_state).
STATE_BYTES = 1 << 16
#: Length of a free String parameter's char array (signal's table), as in the C headers.
STRING_LENGTHS = {("signal", "table"): 4096}


def c_source(type_name: str) -> Path:
    """The C file of a twin."""
    return C_BLOCKS / f"{type_name}.c"


def c_header(type_name: str) -> Path:
    """The C header that declares ``<type_name>_params``."""
    return C_BLOCKS / f"{type_name}.h"


def compile_twins(out_dir: Path) -> dict[str, ctypes.CDLL]:
    """Compile each twin on its own (its ``<type>.c``, as an FMU binary holds it, with the generated
    ``<type>_defaults.h`` of :func:`pendubot_fmu.fmi.cbuild.defaults_header`) into
    ``out_dir/c_twin_<type>.so`` and load them: ``{type: library}``."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError("gcc not found")
    libs = {}
    for type_name in TWINS:
        lib = out_dir / f"c_twin_{type_name}.so"  # not <type>.so: never an importable module name
        (out_dir / f"{type_name}_defaults.h").write_text(cbuild.defaults_header(type_name))
        defaults = out_dir / f"c_twin_{type_name}_defaults.c"
        defaults.write_text(f'#include "{type_name}_defaults.h"\n')
        done = subprocess.run(
            [
                gcc,
                "-std=c99",
                "-O2",
                "-ffp-contract=off",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-shared",
                "-fPIC",
                f"-I{C_BLOCKS}",
                "-o",
                str(lib),
                str(c_source(type_name)),
                str(defaults),
                "-lm",
            ],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            raise RuntimeError(f"gcc failed on {c_source(type_name).name}:\n{done.stderr}")
        libs[type_name] = ctypes.CDLL(str(lib))
    return libs


def c_field(type_name: str, var: Var) -> tuple[str, Any]:
    """The ctypes field of one parameter: Real as double; Integer, Boolean and String choices as int;
    a free String as a char array."""
    if var.type is float:
        return var.name, ctypes.c_double
    if var.type is str and not var.choices:
        return var.name, ctypes.c_char * STRING_LENGTHS[(type_name, var.name)]
    return var.name, ctypes.c_int


def params_struct(type_name: str) -> type[ctypes.Structure]:
    """The ctypes mirror of ``<type_name>_params``, generated from the block's declarations."""
    cls = block_class(type_name)
    return type(f"{type_name}_params", (ctypes.Structure,), {"_fields_": [c_field(type_name, v) for v in cls.all_parameters()]})


def header_fields(type_name: str) -> list[tuple[str, str]]:
    """``(c_type, name)`` of each field of ``<type_name>_params`` as the C header declares it
    (``char[N]`` for an array), and the String codes as ``{PARAM: [CHOICE, ...]}`` in code order."""
    text = c_header(type_name).read_text()
    body = re.search(r"typedef struct \{([^{}]*)\}\s*" + type_name + r"_params;", text)
    if body is None:
        raise AssertionError(f"{c_header(type_name).name}: no {type_name}_params struct")
    fields = []
    for decl in body.group(1).split(";"):
        decl = re.sub(r"/\*.*?\*/", "", decl, flags=re.S).strip()
        if not decl:
            continue
        ctype, names = decl.split(None, 1)
        for name in (n.strip() for n in names.split(",")):
            array = re.fullmatch(r"(\w+)\[(\w+)\]", name)
            if array:
                size = re.search(r"#define\s+" + array.group(2) + r"\s+(\d+)", text)
                fields.append((f"{ctype}[{size.group(1) if size else array.group(2)}]", array.group(1)))
            else:
                fields.append((ctype, name))
    return fields


def header_codes(type_name: str) -> dict[str, int]:
    """The ``#define <TYPE>_<PARAM>_<CHOICE> <code>`` constants of a header."""
    text = c_header(type_name).read_text()
    prefix = type_name.upper() + "_"
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"#define\s+(" + prefix + r"\w+)\s+(-?\d+)\s*$", text, re.M)}


def choice_macro(type_name: str, var: Var, choice: str) -> str:
    """The C name of the code of ``choice`` of String parameter ``var``."""
    return f"{type_name}_{var.name}_{re.sub(r'[^0-9A-Za-z]', '_', choice)}".upper()


def fill_params(type_name: str, values: dict[str, Any]) -> ctypes.Structure:
    """A params struct holding a block's resolved parameter values."""
    struct = params_struct(type_name)()
    for var in block_class(type_name).all_parameters():
        value = values[var.name]
        if var.type is str:
            value = var.choices.index(value) if var.choices else value.encode()
        elif var.type is bool:
            value = int(value)
        setattr(struct, var.name, value)
    return struct


class CTwin:
    """One instance of a C twin: ``setup`` then ``step``, outputs as doubles."""

    def __init__(self, libs: dict[str, ctypes.CDLL], type_name: str, values: dict[str, Any]):
        lib = libs[type_name]
        self.type_name = type_name
        self.n_out = len(block_class(type_name).outputs)
        self.n_in = len(block_class(type_name).inputs)
        self.params = fill_params(type_name, values)
        self.state = ctypes.create_string_buffer(STATE_BYTES)
        self.y = (ctypes.c_double * max(self.n_out, 1))()
        self.u = (ctypes.c_double * max(self.n_in, 1))()
        self._step = getattr(lib, f"{type_name}_step")
        self._step.restype = None
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p, ctypes.c_void_p]
        msg = ctypes.create_string_buffer(512)
        setup = getattr(lib, f"{type_name}_setup")
        setup.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]
        if setup(ctypes.byref(self.params), self.state, self.y, msg, len(msg)) != 0:
            text = msg.value.decode()
            field, _, message = text.partition(": ")
            raise ParameterError(field, message)

    def outputs(self) -> tuple[float, ...]:
        """The current outputs."""
        return tuple(self.y[i] for i in range(self.n_out))

    def step(self, tick: int, u) -> tuple[float, ...]:
        """One period from base tick ``tick`` with inputs ``u`` (Integer and Boolean as floats)."""
        for i, value in enumerate(u):
            self.u[i] = float(value)
        self._step(ctypes.byref(self.params), self.state, tick, self.u, self.y)
        return self.outputs()

    def state_doubles(self, n: int) -> list[float]:
        """The first ``n`` doubles of the state struct (the designs the twins keep first)."""
        return list((ctypes.c_double * n).from_buffer(self.state))


def default_params(libs: dict[str, ctypes.CDLL], type_name: str) -> ctypes.Structure:
    """The struct that ``<type_name>_default_params`` fills."""
    struct = params_struct(type_name)()
    getattr(libs[type_name], f"{type_name}_default_params")(ctypes.byref(struct))
    return struct


def twin_class(libs: dict[str, ctypes.CDLL], type_name: str) -> type[Block]:
    """A subclass of the Python block that computes with the C twin (same interface and checks)."""
    base = block_class(type_name)
    out_types = [v.type for v in base.outputs]

    def setup(self) -> None:
        self.twin = CTwin(libs, type_name, self.p)
        self.y = tuple(t(v) for t, v in zip(out_types, self.twin.outputs()))

    def advance(self, tick: int, u) -> tuple:
        self.y = tuple(t(v) for t, v in zip(out_types, self.twin.step(tick, u)))
        return self.y

    return type(f"C{base.__name__}", (base,), {"setup": setup, "advance": advance})


def recording_class(type_name: str, log: list) -> type[Block]:
    """A subclass of the Python block that appends ``(tick, inputs, outputs)`` of every step to ``log``."""
    base = block_class(type_name)

    def advance(self, tick: int, u) -> tuple:
        y = base.advance(self, tick, u)
        log.append((tick, tuple(u), tuple(y)))
        return y

    return type(f"Recording{base.__name__}", (base,), {"advance": advance})


def run_scenario(
    path: Path, out_dir: Path, replace: dict[str, type[Block]] | None = None, overrides: dict | None = None
) -> tuple[list[str], list[list[float]], bool]:
    """Run a scenario in-process with some nodes' block classes replaced; ``(header, rows, ok)`` of its CSV."""
    import csv
    import dataclasses

    from cosim.master import run
    from cosim.scenario import load_scenario

    scenario = load_scenario(path, overrides)
    for name, cls in (replace or {}).items():
        scenario.nodes[name] = dataclasses.replace(scenario.nodes[name], block_class=cls)
    result = run(scenario, mode="inprocess", out_dir=out_dir, plot=False, progress=False)
    with open(Path(out_dir) / f"{scenario.name}.csv", newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(x) for x in row] for row in rows[1:]], result.ok
