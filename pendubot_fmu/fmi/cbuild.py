"""Build the C twins of the blocks as portable FMI 2.0 and 3.0 co-simulation FMUs (no Python at run time).

A block has a C twin when ``pendubot_fmu/c/blocks/<type>.h`` and ``<type>.c`` exist (the block
convention of docs/fmus.md, "C twins"). For each twin this module generates, from the block's ``Var``
declarations (:func:`pendubot_fmu.blocks.variable_layout`, the same as the Python FMU's):

* ``sources/blocks/<type>_defaults.h`` (:func:`defaults_header`): ``<type>_default_params``, every
  parameter's ``Var.default``, so the twins hold no default of their own;
* the adapter ``sources/<Model>.c``: the variable table (value reference = layout index, the
  parameter fields by ``offsetof``, bounds and choices of each ``Var``), the block macros, then the
  shared layer ``sources/fmi/pb_layer.h`` and the FMI 2.0 or 3.0 layer (``pb_fmi2.h``, ``pb_fmi3.h``);
* ``modelDescription.xml`` (:func:`model_description`, :func:`model_description3`): names, value
  references, units, starts, min/max, causality, variability, dependencies, InitialUnknowns,
  DefaultExperiment, and the sources that rebuild the binary (FMI 2.0 ``SourceFiles``; FMI 3.0
  ``sources/buildDescription.xml``);

and compiles the binaries: ``binaries/linux64`` (FMI 3.0: ``x86_64-linux``) with gcc and, when the
mingw-w64 cross compiler is installed, ``binaries/win64`` (``x86_64-windows``). :func:`check_interface`
refuses a twin whose parameter struct does not have exactly the block's parameters (names, C types,
String choice codes): the build fails naming them.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

from ..blocks import Block, Var, variable_layout
from ..registry import BLOCKS

PACKAGE_DIR = Path(__file__).resolve().parents[1]
C_DIR = PACKAGE_DIR / "c"
BLOCKS_DIR = C_DIR / "blocks"
LAYER_DIR = C_DIR / "fmi"
#: The eq. 2.1 integrator of the plant's C twin, which the rig firmware (``firmware/``) compiles too.
SIM_DIR = C_DIR / "sim"
#: The eq. 2.1 plant's defaults for the firmware (:func:`plant_defaults_header`), generated and committed so
#: that ``make -C firmware`` needs no Python.
PLANT_DEFAULTS = SIM_DIR / "plant_defaults.h"
#: The fields of the firmware plant's ``eq21_params`` (``sim/plant.h``): parameters of the plant block.
EQ21_FIELDS = ("J1", "J2", "J", "g1", "g2", "b", "b1", "c1", "c2", "substeps")
#: Compiler flags of every binary: C99, no fused multiply-add (C rounds like Python), warnings are errors (but
#: the layer's unused static helpers and its truncated, bounded messages).
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-Wno-unused-function", "-Wno-format-truncation"]
MINGW = "x86_64-w64-mingw32-gcc"
#: The C type of each Var type in a ``NAME_params`` struct (a String with choices: the choice's index; without
#: choices: ``char name[N]``, the text with its terminating NUL).
C_TYPES = {float: "double", int: "int", bool: "int", str: "int"}
_PB_TYPES = {float: "PB_REAL", int: "PB_INTEGER", bool: "PB_BOOLEAN", str: "PB_STRING"}
_CAUSALITY = {"parameter": "PB_PARAMETER", "input": "PB_INPUT", "output": "PB_OUTPUT"}
_FMI3_TYPES = {float: "Float64", int: "Int32", bool: "Boolean", str: "String"}


class CTwinError(RuntimeError):
    """A C twin does not match its block's declaration, or its build failed."""


def module_of(type_name: str) -> tuple[Path, Path]:
    """The header and the C file of the twin of ``type_name`` (code shared by twins is header-only)."""
    return BLOCKS_DIR / f"{type_name}.h", BLOCKS_DIR / f"{type_name}.c"


def twins() -> list[str]:
    """Block types with a C twin (their header and C file exist, :func:`module_of`), sorted."""
    return sorted(t for t in BLOCKS if all(p.is_file() for p in module_of(t)))


def fmu_path(out_dir: Path | str, type_name: str, fmi_version: str = "2.0") -> Path:
    """Where the C FMU of block ``type_name`` is built: ``<out_dir>/<Model>.fmu`` (the file name of the Python FMU)
    for FMI 2.0, ``<out_dir>/fmi3/<Model>.fmu`` for FMI 3.0."""
    folder = Path(out_dir) if fmi_version == "2.0" else Path(out_dir) / "fmi3"
    return folder / f"{BLOCKS[type_name].model_name}.fmu"


def _struct_fields(header: str, struct: str) -> list[tuple[str, str]]:
    match = re.search(r"typedef\s+struct\s*\{(.*?)\}\s*" + re.escape(struct) + r"\s*;", header, re.S)
    if match is None:
        raise CTwinError(f"no 'typedef struct {{...}} {struct};' in the block's header")
    body = re.sub(r"/\*.*?\*/", "", match.group(1), flags=re.S)
    fields = []
    for declaration in body.split(";"):
        words = declaration.split()
        if not words:
            continue
        ctype = words[0]
        for name in " ".join(words[1:]).split(","):
            name = name.strip()
            if "[" in name:  # char name[N]: a free String parameter
                name, ctype = name.split("[")[0].strip(), f"{words[0]}[]"
            fields.append((name, ctype))
    return fields


def check_interface(type_name: str) -> None:
    """Refuse a C twin whose ``<type>_params`` is not exactly the block's parameters.

    Raises
    ------
    CTwinError
        Naming the missing and the extra fields, a field of the wrong C type, or a String
        choice without its ``#define <TYPE>_<PARAM>_<CHOICE> <index>`` (upper case, every character
        but letters and digits as ``_``).
    """
    cls = BLOCKS[type_name]
    header_path = module_of(type_name)[0]
    header = header_path.read_text(encoding="utf-8")
    try:
        fields = dict(_struct_fields(header, f"{type_name}_params"))
    except CTwinError as exc:
        raise CTwinError(f"{header_path}: {exc}") from None
    params = cls.all_parameters()
    missing = [v.name for v in params if v.name not in fields]
    extra = sorted(set(fields) - {v.name for v in params})
    if missing or extra:
        raise CTwinError(
            f"C twin of '{type_name}' ({header_path.name}) does not match the block's parameters: "
            f"missing {', '.join(missing) or 'none'}; not parameters of the block: {', '.join(extra) or 'none'}"
        )
    for var in params:
        ctype = "char[]" if var.type is str and not var.choices else C_TYPES[var.type]
        if fields[var.name] != ctype:
            raise CTwinError(
                f"C twin of '{type_name}': field '{var.name}' is {fields[var.name]}, the block's {var.fmi_type} parameter needs {ctype}"
            )
        for code, choice in enumerate(var.choices):
            macro = _choice_macro(type_name, var, choice)
            if not re.search(rf"#define\s+{re.escape(macro)}\s+{code}\b", header):
                raise CTwinError(f"C twin of '{type_name}': {header_path.name} lacks '#define {macro} {code}'")


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(value: float) -> str:
    return repr(float(value))


def _choice_macro(type_name: str, var: Var, choice: str) -> str:
    return f"{type_name}_{var.name}_{re.sub(r'[^0-9A-Za-z]', '_', choice)}".upper()


def _c_default(type_name: str, var: Var) -> str:
    """The C value of ``var.default`` in a ``NAME_params`` field (a String choice: its code macro)."""
    if var.type is str:
        return _choice_macro(type_name, var, var.default)
    if var.type in (bool, int):
        return str(int(var.default))
    if not math.isfinite(var.default):
        raise CTwinError(f"C twin of '{type_name}': the default of '{var.name}' is not finite")
    return _c_double(var.default)


def defaults_header(type_name: str) -> str:
    """``blocks/<type>_defaults.h``: the definition of ``<type>_default_params``, which sets every parameter
    to its ``Var.default`` (the one source of the defaults; the adapter includes it)."""
    params = f"{type_name}_params"
    guard = f"PB_{type_name.upper()}_DEFAULTS_H"
    body = []
    for var in BLOCKS[type_name].all_parameters():
        if var.type is str and not var.choices:
            body.append(f"    memcpy(p->{var.name}, {_c_string(var.default)}, sizeof {_c_string(var.default)});")
        else:
            body.append(f"    p->{var.name} = {_c_default(type_name, var)};")
    return "\n".join(
        [
            f"/* The declared defaults of block '{type_name}' (its Var declarations), generated by pendubot_fmu/fmi/cbuild.py. */",
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            "#include <string.h>",
            "",
            f'#include "{module_of(type_name)[0].name}"',
            "",
            f"void {type_name}_default_params({params} *p);",
            "",
            f"void {type_name}_default_params({params} *p)",
            "{",
            *body,
            "}",
            "",
            "#endif",
            "",
        ]
    )


def plant_defaults_header() -> str:
    """The text of :data:`PLANT_DEFAULTS`: ``EQ21_DEFAULT_<FIELD>``, the plant block's ``Var`` defaults of the
    fields of the firmware plant's ``eq21_params`` (Tables 2.1 and 5.1)."""
    declared = {v.name: v for v in BLOCKS["plant"].all_parameters()}
    lines = [
        "/* The eq. 2.1 plant's defaults (Tables 2.1 and 5.1): the plant block's Var defaults, generated by",
        " * pendubot_fmu/fmi/cbuild.py (plant_defaults_header); tests/test_c_blocks.py checks that it is current. */",
        "#ifndef PLANT_DEFAULTS_H",
        "#define PLANT_DEFAULTS_H",
        "",
        *(f"#define EQ21_DEFAULT_{name} {_c_default('plant', declared[name])}" for name in EQ21_FIELDS),
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def _must_be(var: Var) -> str:
    interval = not var.choices and var.low is not None and var.high is not None
    return f"must be {'in ' if interval else ''}{var.range_text}" if var.range_text else ""


def token(type_name: str) -> str:
    """The GUID / instantiation token: a UUID from the hash of the twin's sources and interface."""
    digest = hashlib.sha256()
    for path in sorted(source_files(type_name).values()):
        digest.update(path.read_bytes())
    digest.update(repr([(v.name, v.type.__name__, v.default, c) for v, c in variable_layout(BLOCKS[type_name])]).encode())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"


def source_files(type_name: str) -> dict[str, Path]:
    """The files of ``sources/`` besides the generated ones (adapter, defaults): archive name -> file of
    the package (``pendubot_fmu/c/``)."""
    files = {f"fmi/{p.name}": p for p in sorted(LAYER_DIR.glob("*.h"))}
    files.update({f"blocks/{p.name}": p for p in sorted(BLOCKS_DIR.glob("*.h"))})
    source = module_of(type_name)[1]
    files[f"blocks/{source.name}"] = source
    if type_name == "plant":
        files.update({f"sim/{p.name}": p for p in sorted(SIM_DIR.glob("*.h"))})
        files["sim/plant.c"] = SIM_DIR / "plant.c"
    return files


def compiled_sources(type_name: str) -> list[str]:
    """The translation units of the binary (``sources/`` relative), the adapter first."""
    units = [f"{BLOCKS[type_name].model_name}.c", f"blocks/{module_of(type_name)[1].name}"]
    if type_name == "plant":
        units.append("sim/plant.c")
    return units


def adapter(type_name: str, fmi_version: str = "2.0") -> str:
    """The generated C adapter of block ``type_name``: macros, variable table, then the FMI layer."""
    cls = BLOCKS[type_name]
    layout = variable_layout(cls)
    n_par, n_in = len(cls.all_parameters()), len(cls.inputs)
    lines = [
        f"/* FMI {fmi_version} adapter of the C twin of block '{type_name}' ({cls.model_name}), generated by "
        f"pendubot_fmu/fmi/cbuild.py from the block's Var declarations. */",
        f'#include "blocks/{module_of(type_name)[0].name}"',
        f'#include "blocks/{type_name}_defaults.h"',
        "",
        f'#define PB_TYPE_NAME "{type_name}"',
        f'#define PB_TOKEN "{token(type_name)}"',
        f"#define PB_PARAMS {type_name}_params",
        f"#define PB_STATE {type_name}_state",
        f"#define PB_DEFAULT {type_name}_default_params",
        f"#define PB_SETUP {type_name}_setup",
        f"#define PB_STEP {type_name}_step",
        f"#define PB_N_VARS {len(layout)}",
        f"#define PB_N_PARAMS {n_par}",
        f"#define PB_N_INPUTS {n_in}",
        f"#define PB_N_OUTPUTS {len(cls.outputs)}",
        "#define PB_PERIOD_FIELD period",
        "",
        '#include "fmi/pb_vars.h"',
        "",
    ]
    for var in cls.parameters:
        if var.choices:
            lines.append(f"static const char *const PB_CHOICES_{var.name}[] = {{{', '.join(_c_string(c) for c in var.choices)}}};")
    starts = [_c_double(v.default) for v in cls.inputs] or ["0.0"]
    lines.append(f"static const double PB_INPUT_START[] = {{{', '.join(starts)}}};")
    lines.append("static const pb_var PB_VARS[PB_N_VARS] = {")
    index = {"input": 0, "output": 0}
    for var, causality in layout:
        if causality == "parameter":
            offset = f"offsetof({type_name}_params, {var.name})"
        else:
            offset = str(index[causality])
            index[causality] += 1
        bounds = [var.low is not None, var.low_open, var.high is not None, var.high_open]
        choices = f"{len(var.choices)}, PB_CHOICES_{var.name}" if var.choices else "0, NULL"
        size = f"sizeof((({type_name}_params *)0)->{var.name})" if causality == "parameter" and var.type is str and not var.choices else "0"
        must_be = _c_string(_must_be(var)) if _must_be(var) else "NULL"
        lines.append(
            f"    {{{_c_string(var.name)}, {_PB_TYPES[var.type]}, {_CAUSALITY[causality]}, {offset}, "
            f"{', '.join(str(int(b)) for b in bounds)}, {_c_double(var.low or 0.0)}, "
            f"{_c_double(var.high or 0.0)}, {must_be}, {choices}, {size}}},"
        )
    lines += ["};", "", '#include "fmi/pb_layer.h"', f'#include "fmi/pb_fmi{fmi_version[0]}.h"', ""]
    return "\n".join(lines)


def bounds(var: Var) -> dict[str, str]:
    """The ``min`` / ``max`` attributes of a numeric variable: its closed bounds (FMI bounds are inclusive)."""
    out = {}
    if var.type in (float, int) and not var.choices:
        if var.low is not None and not var.low_open:
            out["min"] = _fmi_number(var, var.low)
        if var.high is not None and not var.high_open:
            out["max"] = _fmi_number(var, var.high)
    return out


def _fmi_number(var: Var, value) -> str:
    return str(int(value)) if var.type is int else repr(float(value))


def _start(var: Var) -> str:
    if var.type is bool:
        return "true" if var.default else "false"
    if var.type is str:
        return var.default
    return _fmi_number(var, var.default)


def _description_root(type_name: str, fmi_version: str) -> tuple[type[Block], list[tuple[Var, str]], Element]:
    """The block class, its variable layout and the ``fmiModelDescription`` element of either version (FMI 2.0:
    ``guid``; FMI 3.0: ``instantiationToken``, both :func:`token`)."""
    cls: type[Block] = BLOCKS[type_name]
    key = "guid" if fmi_version == "2.0" else "instantiationToken"
    attrs = {"fmiVersion": fmi_version, "modelName": cls.model_name, key: token(type_name), "description": cls.description}
    attrs.update(generationTool="pendubot-fmu (C twin)", variableNamingConvention="structured")
    if fmi_version == "2.0":
        attrs["numberOfEventIndicators"] = "0"
    return cls, variable_layout(cls), Element("fmiModelDescription", attrs)


def _units_logs_experiment(root: Element, cls: type[Block], layout: list[tuple[Var, str]], fmi_version: str) -> None:
    """``UnitDefinitions`` (FMI 3.0: with the time's ``s``), ``LogCategories`` and ``DefaultExperiment`` (step:
    the default period)."""
    period = next(v for v in cls.all_parameters() if v.name == "period").default
    units = {var.unit for var, _ in layout if var.type is float and var.unit} | ({"s"} if fmi_version == "3.0" else set())
    if units:
        unit_defs = SubElement(root, "UnitDefinitions")
        for unit in sorted(units):
            SubElement(unit_defs, "Unit", name=unit)
    categories = SubElement(root, "LogCategories")
    status = f"fmi{fmi_version[0]}Error"
    SubElement(categories, "Category", name="logStatusError", description=f"Log messages with {status} status.")
    SubElement(categories, "Category", name="logAll", description="Log all messages.")
    SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="10.0", stepSize=repr(period))


def _variables(root: Element, layout: list[tuple[Var, str]], fmi_version: str) -> Element:
    """``ModelVariables``: one variable per ``Var`` of the layout (value reference = index). FMI 2.0 puts the
    typed attributes (start, unit, min/max) on a child ``Real`` / ``Integer`` / ... of a ``ScalarVariable``;
    FMI 3.0 on the typed element itself, a String's start as a ``Start`` child."""
    variables = SubElement(root, "ModelVariables")
    for vr, (var, causality) in enumerate(layout):
        attrs = {
            "name": var.name,
            "valueReference": str(vr),
            "description": f"{var.description} [{var.unit}]" if var.unit else var.description,
            "causality": causality,
        }
        if causality == "parameter":
            attrs["variability"] = "fixed"
        elif var.type is not float:
            attrs["variability"] = "discrete"
        start = {"start": _start(var)} if causality != "output" else {}
        typed = {"unit": var.unit} if var.type is float and var.unit else {}
        typed.update(bounds(var))
        if fmi_version == "2.0":
            SubElement(SubElement(variables, "ScalarVariable", attrs), var.fmi_type, {**start, **typed})
        elif var.type is str:
            element = SubElement(variables, _FMI3_TYPES[var.type], {**attrs, **typed})
            if start:
                SubElement(element, "Start", value=start["start"])
        else:
            SubElement(variables, _FMI3_TYPES[var.type], {**attrs, **typed, **start})
    return variables


def model_description(type_name: str) -> str:
    """``modelDescription.xml`` of the C FMU of ``type_name`` from the block's declarations (FMI 2.0)."""
    cls, layout, root = _description_root(type_name, "2.0")
    cs = SubElement(
        root,
        "CoSimulation",
        modelIdentifier=cls.model_name,
        needsExecutionTool="false",
        canHandleVariableCommunicationStepSize="true",
        canInterpolateInputs="false",
        maxOutputDerivativeOrder="0",
        canRunAsynchronuously="false",
        canBeInstantiatedOnlyOncePerProcess="false",
        canNotUseMemoryManagementFunctions="false",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
        providesDirectionalDerivative="false",
    )
    files = SubElement(cs, "SourceFiles")
    for unit in compiled_sources(type_name):
        SubElement(files, "File", name=unit)
    _units_logs_experiment(root, cls, layout, "2.0")
    _variables(root, layout, "2.0")
    structure = SubElement(root, "ModelStructure")
    inputs = [str(i + 1) for i, (_, c) in enumerate(layout) if c == "input"]
    dependencies = " ".join(inputs) if cls.feedthrough else ""
    outputs = SubElement(structure, "Outputs")
    initial = SubElement(structure, "InitialUnknowns")
    for i, (_, causality) in enumerate(layout):
        if causality == "output":
            SubElement(outputs, "Unknown", index=str(i + 1), dependencies=dependencies)
            SubElement(initial, "Unknown", index=str(i + 1), dependencies=dependencies)
    indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


#: Binary folders of each FMI version: (Linux, Windows).
PLATFORMS = {"2.0": ("linux64", "win64"), "3.0": ("x86_64-linux", "x86_64-windows")}


def model_description3(type_name: str) -> str:
    """``modelDescription.xml`` of the FMI 3.0 C FMU of ``type_name``: the same variables as the FMI 2.0 one
    (:func:`model_description`) in FMI 3.0's types (Float64, Int32, Boolean, String), and the independent
    variable ``time`` (value reference: the number of block variables)."""
    cls, layout, root = _description_root(type_name, "3.0")
    SubElement(
        root,
        "CoSimulation",
        modelIdentifier=cls.model_name,
        needsExecutionTool="false",
        canBeInstantiatedOnlyOncePerProcess="false",
        canGetAndSetFMUState="true",
        canSerializeFMUState="true",
        providesDirectionalDerivatives="false",
        providesAdjointDerivatives="false",
        providesPerElementDependencies="false",
        canHandleVariableCommunicationStepSize="true",
        maxOutputDerivativeOrder="0",
        providesIntermediateUpdate="false",
        mightReturnEarlyFromDoStep="false",
        canReturnEarlyAfterIntermediateUpdate="false",
        hasEventMode="false",
        providesEvaluateDiscreteStates="false",
    )
    _units_logs_experiment(root, cls, layout, "3.0")
    variables = _variables(root, layout, "3.0")
    SubElement(
        variables,
        "Float64",
        name="time",
        valueReference=str(len(layout)),
        causality="independent",
        variability="continuous",
        description="simulation time [s]",
        unit="s",
    )
    structure = SubElement(root, "ModelStructure")
    inputs = " ".join(str(i) for i, (_, c) in enumerate(layout) if c == "input")
    dependencies = inputs if cls.feedthrough else ""
    for tag in ("Output", "InitialUnknown"):
        for i, (_, causality) in enumerate(layout):
            if causality == "output":
                SubElement(structure, tag, valueReference=str(i), dependencies=dependencies)
    indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


def build_description(type_name: str) -> str:
    """``sources/buildDescription.xml`` of the FMI 3.0 C FMU: the translation units, C99."""
    root = Element("fmiBuildDescription", fmiVersion="3.0")
    config = SubElement(root, "BuildConfiguration", modelIdentifier=BLOCKS[type_name].model_name)
    files = SubElement(config, "SourceFileSet", language="C99")
    for unit in compiled_sources(type_name):
        SubElement(files, "SourceFile", name=unit)
    indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="unicode") + "\n"


def _fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def compile_binary(sources: Path, units: list[str], out: Path, compiler: str = "gcc") -> Path:
    """Compile the translation units ``units`` of ``sources/`` into the shared library ``out``.

    Raises
    ------
    CTwinError
        When the compiler is missing or fails (with its first error line).
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, *CFLAGS, "-shared", f"-I{sources}", f"-I{_fmi_headers()}", *(str(sources / u) for u in units), "-o", str(out)]
    if compiler == MINGW:
        command += ["-static-libgcc"]
    else:
        command[1:1] = ["-fPIC"]
        command.append("-lm")
    try:
        subprocess.run(command, check=True, capture_output=True, text=True)
    except FileNotFoundError:
        raise CTwinError(f"building the C FMUs needs {compiler}") from None
    except subprocess.CalledProcessError as exc:
        errors = [line for line in (exc.stderr or "").splitlines() if "error" in line] or [exc.stderr.strip()[:200]]
        raise CTwinError(f"{compiler} failed on the C twin: {errors[0].strip()}") from None
    return out


def has_mingw() -> bool:
    """True when the mingw-w64 cross compiler for the win64 binaries is installed."""
    return shutil.which(MINGW) is not None


def is_current(path: Path, type_name: str, windows: bool, fmi_version: str = "2.0") -> bool:
    """True when the C FMU at ``path`` was built from the current sources (its GUID / instantiation token is
    :func:`token`), with a Windows binary if ``windows``."""
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            current = f'"{token(type_name)}"' in z.read("modelDescription.xml").decode()
    except (OSError, KeyError, zipfile.BadZipFile):
        return False
    dll = f"binaries/{PLATFORMS[fmi_version][1]}/{BLOCKS[type_name].model_name}.dll"
    return current and (not windows or dll in names)


def build(
    out_dir: Path | str = "fmus/c", types=None, windows: bool | None = None, force: bool = False, versions: tuple[str, ...] = ("2.0", "3.0")
) -> list[Path]:
    """Build the C FMUs of ``types`` (default: every twin) into ``out_dir`` (FMI 3.0 into ``out_dir/fmi3``).

    Parameters
    ----------
    out_dir : path
        Destination folder (the Python FMUs live in ``fmus/``; the C ones, with the same file names, here).
    types : iterable of str, optional
        Block types; every type with a C twin when omitted.
    windows : bool, optional
        Also compile ``binaries/win64`` with mingw-w64; by default when the cross compiler is installed.
    force : bool
        Rebuild even when an FMU is current (:func:`is_current`).
    versions : tuple of str
        The FMI versions to build ("2.0", "3.0").

    Returns
    -------
    list of Path

    Raises
    ------
    CTwinError
        For a type without a C twin, a twin that does not match its block, or a failed compilation.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    available = twins()
    types = list(types) if types is not None else available
    missing = [t for t in types if t not in available]
    if missing:
        raise CTwinError(f"no C twin of block(s) {', '.join(missing)} (C twins: {', '.join(available)})")
    windows = has_mingw() if windows is None else windows
    paths, jobs = [], []
    for type_name in types:
        check_interface(type_name)
        for version in versions:
            path = fmu_path(out_dir, type_name, version)
            if force or not is_current(path, type_name, windows, version):
                path.parent.mkdir(parents=True, exist_ok=True)
                jobs.append((type_name, path, windows, version))
            paths.append(path)
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:  # one compiler process per core
        for future in [pool.submit(_build_one, *job) for job in jobs]:
            future.result()
    return paths


def _build_one(type_name: str, dest: Path, windows: bool, fmi_version: str) -> None:
    model = BLOCKS[type_name].model_name
    with tempfile.TemporaryDirectory(prefix="pendubot_cfmu_") as tmp_name:
        root = Path(tmp_name) / "fmu"
        sources = root / "sources"
        for name, path in source_files(type_name).items():
            target = sources / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
        (sources / f"{model}.c").write_text(adapter(type_name, fmi_version))
        (sources / "blocks" / f"{type_name}_defaults.h").write_text(defaults_header(type_name))
        if fmi_version == "2.0":
            (root / "modelDescription.xml").write_text(model_description(type_name))
        else:
            (root / "modelDescription.xml").write_text(model_description3(type_name))
            (sources / "buildDescription.xml").write_text(build_description(type_name))
        units = compiled_sources(type_name)
        linux, win = PLATFORMS[fmi_version]
        compile_binary(sources, units, root / "binaries" / linux / f"{model}.so")
        if windows:
            compile_binary(sources, units, root / "binaries" / win / f"{model}.dll", MINGW)
        part = dest.with_suffix(".fmu.part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    z.write(path, path.relative_to(root).as_posix())
        part.replace(dest)
