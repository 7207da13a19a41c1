"""SSP export of a scenario graph, its check, and running it in libcosim.

``export_ssp`` writes a System Structure and Parameterization package (SSP 1.0): a zip
with ``SystemStructure.ssd`` (components, connectors, parameter values, connections, and
each component's step size as the ``osp:StepSizeHint`` annotation that libcosim reads, the
base step as ``osp:FixedStepAlgorithm``) and the FMUs under ``resources/``. The document
is validated against the SSP 1.0 schema that fmpy ships (no network). Scenario features
that an SSP cannot express are refused: disturbances (time-varying inputs) and output
delays (``delay = 1``); loss-of-control limits are the master's and are kept by
``run_libcosim``.
"""
from __future__ import annotations

import tempfile
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND
from pendubot_fmu.fmi.build import fmu_path

from .master import RunResult, _check_limits_row
from .results import CsvRecorder, plot_run
from .scenario import Scenario

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
for _prefix, _uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP)):
    ET.register_namespace(_prefix, _uri)

_TYPE = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}


class SspError(ValueError):
    """An SSP cannot be written or is not usable; the message names the file and the item."""


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def system_structure(scenario: Scenario) -> bytes:
    """The ``SystemStructure.ssd`` document of ``scenario``.

    Raises
    ------
    SspError
        For features an SSP cannot express.
    """
    if scenario.disturbances:
        d = scenario.disturbances[0]
        raise SspError(f"{scenario.path}: disturbances[0]: a time-varying input ('{d.to}') cannot be expressed in "
                       f"SSP; remove the disturbances to export")
    for node in scenario.nodes.values():
        if node.delay:
            raise SspError(f"{scenario.path}: nodes.{node.name}.delay: an output delay cannot be expressed in SSP "
                           f"(libcosim has no such option); use delay = 0 to export")
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"version": "1.0", "name": scenario.name})
    system = ET.SubElement(root, _q(SSD, "System"), {"name": scenario.name,
                                                      "description": scenario.description or scenario.name})
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    for node in scenario.nodes.values():
        cls = node.block_class
        comp = ET.SubElement(elements, _q(SSD, "Component"), {
            "name": node.name, "source": f"resources/{cls.model_name}.fmu",
            "type": "application/x-fmu-sharedlibrary"})
        connectors = ET.SubElement(comp, _q(SSD, "Connectors"))
        for kind, group in (("input", cls.inputs), ("output", cls.outputs)):
            for var in group:
                c = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": var.name, "kind": kind})
                ET.SubElement(c, _q(SSC, _TYPE[var.type]))
        params = node.all_parameters()
        if params:
            bindings = ET.SubElement(comp, _q(SSD, "ParameterBindings"))
            binding = ET.SubElement(bindings, _q(SSD, "ParameterBinding"))
            values = ET.SubElement(binding, _q(SSD, "ParameterValues"))
            pset = ET.SubElement(values, _q(SSV, "ParameterSet"), {"version": "1.0", "name": f"{node.name}_parameters"})
            plist = ET.SubElement(pset, _q(SSV, "Parameters"))
            spec = {v.name: v for v in cls.all_parameters()}
            for name, value in params.items():
                p = ET.SubElement(plist, _q(SSV, "Parameter"), {"name": name})
                kind = _TYPE[spec[name].type]
                text = ("true" if value else "false") if kind == "Boolean" else (repr(float(value)) if kind == "Real"
                                                                                  else str(value))
                ET.SubElement(p, _q(SSV, kind), {"value": text})
        annotations = ET.SubElement(comp, _q(SSD, "Annotations"))
        annotation = ET.SubElement(annotations, _q(SSC, "Annotation"), {"type": "com.opensimulationplatform"})
        ET.SubElement(annotation, _q(OSP, "StepSizeHint"), {"value": repr(node.period)})
    connections = ET.SubElement(system, _q(SSD, "Connections"))
    for src, dst in scenario.connections:
        ET.SubElement(connections, _q(SSD, "Connection"), {
            "startElement": src.node, "startConnector": src.variable,
            "endElement": dst.node, "endConnector": dst.variable})
    experiment = ET.SubElement(root, _q(SSD, "DefaultExperiment"), {"startTime": "0.0",
                                                                    "stopTime": repr(scenario.duration)})
    annotations = ET.SubElement(experiment, _q(SSD, "Annotations"))
    annotation = ET.SubElement(annotations, _q(SSC, "Annotation"), {"type": "com.opensimulationplatform"})
    algorithm = ET.SubElement(annotation, _q(OSP, "Algorithm"))
    ET.SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), {"baseStepSize": repr(BASE_STEP)})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def schema_problems(ssd: bytes) -> list[str]:
    """Problems of ``ssd`` against the SSP 1.0 SystemStructureDescription schema shipped with fmpy."""
    from lxml import etree
    import fmpy

    xsd = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    document = etree.fromstring(ssd)
    if schema.validate(document):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


def export_ssp(scenario: Scenario, out: Path | str, fmu_dir: Path | str = "fmus") -> Path:
    """Write ``scenario`` as an SSP archive with its FMUs (built when missing or stale).

    Returns
    -------
    Path
        The archive.

    Raises
    ------
    SspError
        For features an SSP cannot express, or a document that does not validate.
    """
    from pendubot_fmu.fmi.build import build

    ssd = system_structure(scenario)
    problems = schema_problems(ssd)
    if problems:
        raise SspError(f"{scenario.path}: the SystemStructure.ssd does not validate: {problems[0]}")
    types = sorted({n.fmu for n in scenario.nodes.values()})
    build(fmu_dir, types=types)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_suffix(out.suffix + ".part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for type_name in types:
            path = fmu_path(Path(fmu_dir), type_name)
            z.write(path, f"resources/{path.name}")
    part.replace(out)
    return out


def check_ssp(path: Path | str) -> None:
    """Check an SSP archive before running it: every component's FMU present, every connection's
    connectors declared by the component and its FMU.

    Raises
    ------
    SspError
        With a one-line message naming the archive and the item.
    """
    from fmpy import read_model_description

    path = Path(path)
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise SspError(f"{path}: not an SSP archive ({exc})") from None
    with archive, tempfile.TemporaryDirectory() as tmp:
        try:
            root = ET.fromstring(archive.read("SystemStructure.ssd"))
        except KeyError:
            raise SspError(f"{path}: no SystemStructure.ssd in the archive") from None
        except ET.ParseError as exc:
            raise SspError(f"{path}: SystemStructure.ssd is not XML ({exc})") from None
        names = set(archive.namelist())
        variables = {}
        for comp in root.iter(_q(SSD, "Component")):
            name, source = comp.get("name"), comp.get("source")
            if source not in names:
                raise SspError(f"{path}: component '{name}': FMU '{source}' is missing from the archive")
            archive.extract(source, tmp)
            md = read_model_description(str(Path(tmp) / source))
            variables[name] = {v.name for v in md.modelVariables}
        for i, conn in enumerate(root.iter(_q(SSD, "Connection"))):
            for end in ("start", "end"):
                element, connector = conn.get(f"{end}Element"), conn.get(f"{end}Connector")
                if element not in variables:
                    raise SspError(f"{path}: connection {i}: unknown component '{element}'")
                if connector not in variables[element]:
                    raise SspError(f"{path}: connection {i}: component '{element}' has no variable '{connector}'")


def run_libcosim(scenario: Scenario, out_dir: Path | str = "results", fmu_dir: Path | str = "fmus",
                 plot: bool = True, chunk: int = 200) -> RunResult:
    """Run ``scenario`` in libcosim (exported as an SSP) and write the same result files as the fmpy master.

    libcosim's fixed-step algorithm steps every component on the values of the previous
    exchange (the fmpy master's ``ordering = "jacobi"``). A time-series observer records
    the variables; row ``k`` holds the values after ``k`` base steps (a component stepping
    every ``n`` base steps shows each step's result from its end on). The simulation advances
    ``chunk`` steps at a time, and the limits are checked on every row of a chunk: a
    violation ends the run there (the CSV stops at the violating row).
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    out_dir = Path(out_dir)
    n_total = scenario.n_ticks
    with tempfile.TemporaryDirectory(prefix="pendubot_ssp_") as tmp:
        archive = export_ssp(scenario, Path(tmp) / f"{scenario.name}.ssp", fmu_dir)
        check_ssp(archive)
        start = time.perf_counter()
        execution = CosimExecution.from_ssp_file(str(archive), step_size=round(BASE_STEP * 1e9))
        observer = CosimObserver.create_time_series(buffer_size=n_total + 2)
        execution.add_observer(observer=observer)
        index = {info.name.decode(): info.index for info in execution.slave_infos()}
        refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(slave_index=i)}
                for name, i in index.items()}
        columns = [str(p) for p in scenario.record]
        ports = list(scenario.record) + [p for p in scenario.limits if p not in scenario.record]
        series = []
        for port in ports:
            var = next(v for v in scenario.nodes[port.node].block_class.outputs if v.name == port.variable)
            kind = CosimVariableType.REAL if var.type is float else CosimVariableType.INTEGER
            slave, ref = index[port.node], refs[port.node][port.variable]
            observer.start_time_series(slave_index=slave, value_reference=ref, variable_type=kind)
            fetch = observer.time_series_real_samples if var.type is float else observer.time_series_integer_samples
            series.append((fetch, slave, ref, scenario.nodes[port.node].n_ticks))
        limits = [(1 + ports.index(p), None, None, bound, str(p)) for p, bound in scenario.limits.items()]
        out_dir.mkdir(parents=True, exist_ok=True)
        csv_path = out_dir / f"{scenario.name}.csv"
        png_path = out_dir / f"{scenario.name}.png"
        png_path.unlink(missing_ok=True)
        ok, message, ticks = True, "completed", n_total
        with CsvRecorder(csv_path, columns) as recorder:
            loop_start = time.perf_counter()
            got = [{} for _ in series]                # per variable: step number -> value
            cursor = 0                                # next row to write
            stepped = 0                               # steps taken
            while cursor <= n_total and ok:
                # the observer delivers a call's last step with the next call: allow one step past the end
                target = min(stepped + chunk, n_total + 1)
                if target == stepped:
                    raise RuntimeError(f"libcosim recorded no sample for step {cursor}")
                execution.step(step_count=target - stepped)
                stepped = target
                for known, (fetch, slave, ref, _) in zip(got, series):
                    first = max(known) + 1 if known else 0
                    _, steps, values = fetch(slave_index=slave, value_reference=ref, from_step=first,
                                             sample_count=stepped - first + 1)
                    known.update(zip(steps, values))
                while cursor <= n_total and ok:
                    # a component sub-sampled by n holds its value between its samples at multiples of n
                    keys = [(cursor // n) * n for *_, n in series]
                    if not all(k in known for k, known in zip(keys, got)):
                        break
                    row = [cursor / TICKS_PER_SECOND] + [known[k] for k, known in zip(keys, got)]
                    recorder.write(row[:1 + len(columns)])
                    problem = _check_limits_row(row, limits, cursor)
                    if problem:
                        ok, message, ticks = False, problem, cursor
                    cursor += 1
            loop_time = time.perf_counter() - loop_start
            rows = recorder.rows
        wall = time.perf_counter() - start
    if plot and rows:
        plot_run(csv_path, png_path, _first(columns, ".phi"), _first(columns, ".psi"), _first(columns, ".yref"),
                 _first(columns, "inner.u") or _first(columns, ".u"), f"{scenario.name} (libcosim)")
    else:
        png_path = None
    return RunResult(ok, message, ticks, rows, csv_path, png_path, wall, "libcosim", loop_time)


def _first(columns, suffix):
    return next((c for c in columns if c.endswith(suffix)), None)


