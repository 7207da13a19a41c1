"""SSP export of a scenario graph and its check (libcosim runs it: :mod:`cosim.libcosim`).

``export_ssp`` writes a System Structure and Parameterization package (SSP 1.0): a zip
with ``SystemStructure.ssd`` (components, connectors, parameter values, connections, and
each component's step size as the ``osp:StepSizeHint`` annotation that libcosim reads, the
base step as ``osp:FixedStepAlgorithm``) and the FMUs under ``resources/``: ours as
``resources/<Model>.fmu``, an external node's file as ``resources/<node>/<file>.fmu``, and
each disturbance as a signal-source component ``signal_<node>_<input>``
(``PendubotSignal.fmu``, :class:`pendubot_fmu.signals.SignalSource`) connected to the input it
drives. The document is validated against the SSP 1.0 schema that fmpy ships (no network).
An importer with libcosim's fixed-step algorithm publishes a step's result at its end, so a
node's ``delay = 1`` needs no expression (it is the jacobi ordering's behaviour, and blocks
that declare a ``delay`` parameter receive it); loss-of-control limits are the master's and
are kept by :func:`cosim.libcosim.run_libcosim`. See docs/interop.md.
"""
from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.fmi.build import fmu_path
from pendubot_fmu.signals import SignalSource, format_table

from .scenario import Port, Scenario

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
for _prefix, _uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP)):
    ET.register_namespace(_prefix, _uri)

_TYPE = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}

#: The name of every component's parameter set: importers that apply a ParameterBinding only when its set is
#: named (Ecos: ``--parameterSet``) apply the whole system's with this one name.
PARAMETER_SET = "scenario"


class SspError(ValueError):
    """An SSP cannot be written or is not usable; the message names the file and the item."""


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


@dataclass(frozen=True)
class Component:
    """One component of the SSP: a scenario node, or the signal source of a disturbance."""

    name: str
    source: str                     # the FMU's path inside the archive
    block_class: Any                # a Block class or an external FMU's interface
    parameters: dict[str, Any]
    period: float
    external: Path | None = None    # an external FMU's file


def components(scenario: Scenario) -> tuple[list[Component], list[tuple[Port, Port]]]:
    """The SSP's components and connections: the nodes, plus one ``PendubotSignal.fmu`` per
    disturbance (``signal_<node>_<input>``) connected to the input it drives."""
    result = []
    for node in scenario.nodes.values():
        cls = node.block_class
        source = f"resources/{node.name}/{node.source.name}" if node.source else f"resources/{cls.model_name}.fmu"
        result.append(Component(node.name, source, cls, node.all_parameters(), node.period, node.source))
    connections = list(scenario.connections)
    taken = set(scenario.nodes)
    for d in scenario.disturbances:
        name = f"signal_{d.to.node}_{d.to.variable}"
        while name in taken:
            name += "_"
        taken.add(name)
        params: dict[str, Any]
        if d.kind == "table":
            params = {"kind": "table", "table": format_table(d.breakpoints)}
        else:
            (start, value), *rest = d.breakpoints
            params = {"kind": d.kind, "start": start * BASE_STEP, "value": value}
            if rest:
                params["duration"] = (rest[0][0] - start) * BASE_STEP
        params["period"] = BASE_STEP
        result.append(Component(name, f"resources/{SignalSource.model_name}.fmu", SignalSource, params, BASE_STEP))
        connections.append((Port(name, "y"), d.to))
    return result, connections


def system_structure(scenario: Scenario) -> bytes:
    """The ``SystemStructure.ssd`` document of ``scenario`` (see :func:`components`)."""
    comps, links = components(scenario)
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"version": "1.0", "name": scenario.name})
    system = ET.SubElement(root, _q(SSD, "System"), {"name": scenario.name,
                                                      "description": scenario.description or scenario.name})
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    for component in comps:
        cls = component.block_class
        comp = ET.SubElement(elements, _q(SSD, "Component"), {
            "name": component.name, "source": component.source, "type": "application/x-fmu-sharedlibrary"})
        connectors = ET.SubElement(comp, _q(SSD, "Connectors"))
        for kind, group in (("input", cls.inputs), ("output", cls.outputs)):
            for var in group:
                c = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": var.name, "kind": kind})
                ET.SubElement(c, _q(SSC, _TYPE[var.type]))
        params = component.parameters
        if params:
            bindings = ET.SubElement(comp, _q(SSD, "ParameterBindings"))
            binding = ET.SubElement(bindings, _q(SSD, "ParameterBinding"))
            values = ET.SubElement(binding, _q(SSD, "ParameterValues"))
            pset = ET.SubElement(values, _q(SSV, "ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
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
        ET.SubElement(annotation, _q(OSP, "StepSizeHint"), {"value": repr(component.period)})
    connections = ET.SubElement(system, _q(SSD, "Connections"))
    for src, dst in links:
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
    """Problems of ``ssd`` against the SSP 1.0 SystemStructureDescription schema (fmpy's validation)."""
    from fmpy.ssp.ssd import validate_tree
    from lxml import etree

    try:
        validate_tree(etree.fromstring(ssd), "SystemStructureDescription.xsd")
    except Exception as exc:                  # fmpy raises a bare Exception, one line per problem after the first
        return [line.strip() for line in str(exc).splitlines()[1:]] or [str(exc)]
    return []


def export_ssp(scenario: Scenario, out: Path | str, fmu_dir: Path | str = "fmus", fmu_kind: str = "python") -> Path:
    """Write ``scenario`` as an SSP archive with its FMUs (built when missing or stale).

    Parameters
    ----------
    fmu_kind : {"python", "c"}
        Pack the pythonfmu FMUs of ``fmu_dir`` or the C twins (FMI 2.0, with the win64 binaries when
        mingw-w64 is installed; an SSP that runs with no Python on the machine).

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

    if fmu_kind == "c":
        from .scenario import ScenarioError, check_c_twins

        try:
            check_c_twins(scenario)
        except ScenarioError as exc:
            raise SspError(f"{scenario.path}: {exc}") from None
    ssd = system_structure(scenario)
    problems = schema_problems(ssd)
    if problems:
        raise SspError(f"{scenario.path}: the SystemStructure.ssd does not validate: {problems[0]}")
    comps, _ = components(scenario)
    types = sorted({c.block_class.type_name for c in comps if c.external is None})
    if fmu_kind == "c":
        from pendubot_fmu.fmi.cbuild import CTwinError
        from pendubot_fmu.fmi.cbuild import build as build_c

        try:
            build_c(fmu_dir, types=types, versions=("2.0",))
        except CTwinError as exc:
            raise SspError(f"{scenario.path}: {exc}") from None
    else:
        build(fmu_dir, types=types)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_suffix(out.suffix + ".part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for source in sorted({c.source: c for c in comps}.values(), key=lambda c: c.source):
            z.write(source.external or fmu_path(Path(fmu_dir), source.block_class.type_name), source.source)
    part.replace(out)
    return out


def check_ssp(path: Path | str) -> None:
    """Check an SSP archive before running it: the document read and validated by fmpy
    (:func:`fmpy.ssp.ssd.read_ssd`), every component's FMU present, every connection's
    connectors declared by the component's FMU.

    Raises
    ------
    SspError
        With a one-line message naming the archive and the item.
    """
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    path = Path(path)
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise SspError(f"{path}: not an SSP archive ({exc})") from None
    with archive, tempfile.TemporaryDirectory() as tmp:
        if "SystemStructure.ssd" not in archive.namelist():
            raise SspError(f"{path}: no SystemStructure.ssd in the archive")
        try:
            ssd = read_ssd(str(path), validate=True)
        except Exception as exc:              # lxml's XMLSyntaxError or fmpy's bare Exception on a schema problem
            raise SspError(f"{path}: SystemStructure.ssd: {' '.join(str(exc).split())}") from None
        names = set(archive.namelist())
        variables = {}
        for comp in ssd.system.elements:
            name, source = comp.name, comp.source
            if source not in names:
                raise SspError(f"{path}: component '{name}': FMU '{source}' is missing from the archive")
            archive.extract(source, tmp)
            md = read_model_description(str(Path(tmp) / source))
            variables[name] = {v.name for v in md.modelVariables}
        for i, conn in enumerate(ssd.system.connections):
            for element, connector in ((conn.startElement, conn.startConnector), (conn.endElement, conn.endConnector)):
                if element not in variables:
                    raise SspError(f"{path}: connection {i}: unknown component '{element}'")
                if connector not in variables[element]:
                    raise SspError(f"{path}: connection {i}: component '{element}' has no variable '{connector}'")
