"""Scenario files: the co-simulation graph in TOML, checked before anything runs.

A scenario declares nodes (which FMU, its parameters, its period as an integer
multiple of the 5 ms base step, an optional one-activation output delay),
connections ``["node.output", "node.input"]``, disturbances on inputs, the
duration, what to record and the loss-of-control limits. See docs/scenarios.md for the
format. :func:`load_scenario` raises :class:`ScenarioError` with a one-line
message ``<file>: <field>: <problem>`` on any fault.
"""
from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Mapping
from typing import Any, NoReturn, cast

import numpy as np

from pendubot_fmu.blocks import BASE_STEP, Block, ParameterError, ticks_of
from pendubot_fmu.registry import BLOCKS
from pendubot_fmu.signals import KINDS, Breakpoints, breakpoints_of, checked_table, value_at

from .external import ExternalFMUError, interface_of, node_ticks
from .graph import ALGORITHMS, execution_order

#: Longest simulated time (s): one day, 17.28 million rows of 5 ms. The CSV takes about
#: 20 bytes per recorded value and row, so a day of the default record (14 columns) is about 5 GB;
#: the CLI warns from ``CSV_WARNING_BYTES`` on and ``--max-rows`` sets a tighter limit.
MAX_DURATION = 86_400.0
#: Largest scenario file (bytes), ``extends`` bases included: the shipped ones are below 2 KB.
MAX_FILE_BYTES = 1 << 20
#: Longest ``extends`` chain (the shipped scenarios use one level).
MAX_EXTENDS_DEPTH = 16
#: Block type of the plant: the node whose state the limits, metrics and plots read (the rig in HIL).
PLANT = "plant"
#: A scenario name is a plain file name: the results are ``<out>/<name>.csv`` etc.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]{1,100}")
#: A node name: it forms the CSV column names ``<node>.<variable>``.
NODE_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")

_TOP_KEYS = {"extends", "name", "description", "duration", "nodes", "connections", "disturbances", "record", "limits",
             "unstable_under", "hil", "fmu_kind"}
#: ``fmu_kind``: the FMUs a scenario runs in FMU mode: the pythonfmu blocks or their C twins (docs/fmus.md).
FMU_KINDS = ("python", "c")
#: Keys of the ``[hil]`` table: the fastest the links physically move in the experiment (rad/s).
HIL_KEYS = ("max_phid", "max_psid")
_NODE_KEYS = {"fmu", "period", "delay", "parameters"}
_DISTURBANCE_KEYS = {"to", "kind", "start", "duration", "value", "table"}
#: Private key of the merged data: per inherited ``record``/``limits``, the nodes whose ``fmu`` a derived
#: scenario changed (their entries that the new node lacks are dropped, see :func:`_read_toml`).
_REPLACED = "__replaced_nodes__"


class ScenarioError(ValueError):
    """A scenario is invalid; the message names the file and the field.

    The message is always one line: characters that are not printable (a newline in a key or a
    path) are shown as escapes.
    """

    def __init__(self, message: str):
        super().__init__(one_line(message))


def one_line(text: str) -> str:
    """``text`` with every non-printable character as its backslash escape (``\\n``, ``\\x00``)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


@dataclass
class Node:
    """One block instance of the graph."""

    name: str
    fmu: str
    block_class: type[Block]
    parameters: dict[str, Any]
    n_ticks: int
    delay: int
    #: The FMU file of an external node (``fmu = "path/Any.fmu"``); None for a block of ours.
    source: Path | None = None

    @property
    def period(self) -> float:
        """Sample period (s)."""
        return self.n_ticks * BASE_STEP

    def all_parameters(self) -> dict[str, Any]:
        """Parameters to apply, including the period (and, for blocks that declare it, the delay)
        that the master imposes on our blocks (an external FMU gets only its scenario parameters)."""
        if self.source is not None:
            return dict(self.parameters)
        imposed = {"period": self.period}
        if any(v.name == "delay" for v in self.block_class.parameters):
            imposed["delay"] = self.delay
        return {**self.parameters, **imposed}


def plant_names(nodes: Mapping[str, Node]) -> list[str]:
    """Names of the nodes whose block is the plant (:data:`PLANT`), in the order of ``nodes``."""
    return [name for name, node in nodes.items() if node.fmu == PLANT]


@dataclass(frozen=True)
class Port:
    """A variable of a node: ``node.variable``."""

    node: str
    variable: str

    def __str__(self) -> str:
        return f"{self.node}.{self.variable}"


@dataclass(frozen=True)
class Disturbance:
    """A signal driving an unconnected input: ``pulse`` (start, duration, value), ``step`` (start,
    value) or ``table`` (``[[time, value], ...]``), piecewise constant (:mod:`pendubot_fmu.signals`)."""

    to: Port
    kind: str
    breakpoints: Breakpoints

    def value_at(self, tick: int) -> float:
        """Signal value at ``tick`` (0 before its first breakpoint)."""
        return value_at(self.breakpoints, tick)


@dataclass
class Scenario:
    """A validated scenario."""

    path: Path
    name: str
    description: str
    n_ticks: int
    nodes: dict[str, Node]
    connections: list[tuple[Port, Port]]
    disturbances: list[Disturbance]
    record: list[Port]
    limits: dict[Port, float] = field(default_factory=dict)
    #: Orderings under which this scenario is known to lose control (``unstable_under``, measured; not inherited).
    unstable_under: tuple[str, ...] = ()
    hil: dict[str, float] = field(default_factory=dict)
    #: The FMUs of FMU mode: ``"python"`` (pythonfmu) or ``"c"`` (the C twins, every block must have one).
    fmu_kind: str = "python"

    @property
    def duration(self) -> float:
        """Simulated time (s)."""
        return self.n_ticks * BASE_STEP

    @property
    def plant(self) -> str | None:
        """Name of the first plant node (:func:`plant_names`), None when the graph has none."""
        return next(iter(plant_names(self.nodes)), None)

    @property
    def block_types(self) -> list[str]:
        """Sorted block type names of the nodes that are our blocks (the FMUs to build; external FMUs excluded)."""
        return sorted({n.fmu for n in self.nodes.values() if n.source is None})


def check_c_twins(scenario: Scenario) -> None:
    """Refuse a scenario with a block that has no C twin (for ``fmu_kind = "c"`` / ``--fmu-kind c``).

    Raises
    ------
    ScenarioError
        One line naming the first such node and block, and the blocks that have twins.
    """
    from pendubot_fmu.fmi.cbuild import twins

    available = twins()
    for node_name, node in scenario.nodes.items():
        if node.source is None and node.fmu not in available:
            raise ScenarioError(f"node '{node_name}': block '{node.fmu}' has no C twin (C twins: {', '.join(available)})")


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : dict, optional
        Nested values merged onto the file's data after ``extends`` and before
        validation, with the rules of ``extends`` (tables merge key by key, any
        other value replaces): ``{"nodes": {"plant": {"parameters": {"J1": 0.25}}}}``.
        Faults in them are reported like faults in the file.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        On any fault, with a one-line message naming the file and field.
    """
    path = Path(path)
    try:
        data = _read_toml(path, ())
        if "name" not in data:
            data["name"] = path.stem
        if overrides:
            if not isinstance(overrides, dict):
                raise ScenarioError(f"{path}: overrides: expected a table, got {overrides!r}")
            data = _merge_scenario(data, overrides)
        replaced = data.pop(_REPLACED, {})
        return _Parser(path, replaced).parse(data)
    except RecursionError:
        raise ScenarioError(f"{path}: nested too deeply (arrays or tables inside each other)") from None


def _read_text(path: Path, where: str) -> str:
    """The text of the scenario file ``path``: a regular file of at most ``MAX_FILE_BYTES``.

    ``where`` prefixes the messages (the file itself, or the ``extends`` field naming it).
    """
    try:
        info = os.stat(path)
    except ValueError:                       # an embedded NUL byte
        raise ScenarioError(f"{where}: the path contains a NUL byte") from None
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read {path}: {exc.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ScenarioError(f"{where}: {path} is not a regular file")
    if info.st_size > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: {path} has {info.st_size} bytes, at most {MAX_FILE_BYTES} allowed")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read {path}: {exc.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: {path} has more than {MAX_FILE_BYTES} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{where}: {path} is not UTF-8 text") from None


def _read_toml(path: Path, chain: tuple[Path, ...]) -> dict:
    """Read ``path``; when it ``extends`` a base scenario, merge it over the base.

    Tables merge key by key (so a derived scenario can change one parameter of
    one node); any other value, lists included, replaces the base's. A node whose
    ``fmu`` the derived scenario changes keeps none of the base's parameters (nor its
    period when the new ``fmu`` is an external FMU, whose step size then applies), and the
    inherited ``record`` and ``limits`` entries of that node that the new FMU does not
    have are dropped. An ``fmu`` path (ending in ``.fmu``) is relative to the file that
    names it.
    """
    text = _read_text(path, str(path) if not chain else f"{chain[-1]}: extends")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    data.pop(_REPLACED, None)
    if isinstance(data.get("nodes"), dict):
        for node in data["nodes"].values():
            if isinstance(node, dict) and isinstance(node.get("fmu"), str) and node["fmu"].endswith(".fmu") \
                    and "\0" not in node["fmu"]:                 # a NUL byte is refused with the field's name
                node["fmu"] = str((path.parent / node["fmu"]).resolve())
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        raise ScenarioError(f"{path}: extends: expected the path of a .toml scenario, got {base!r}")
    if "\0" in base:
        raise ScenarioError(f"{path}: extends: the path contains a NUL byte")
    if not base.endswith(".toml"):
        raise ScenarioError(f"{path}: extends: expected the path of a .toml scenario, got {base!r}")
    if len(chain) >= MAX_EXTENDS_DEPTH:
        raise ScenarioError(f"{path}: extends: more than {MAX_EXTENDS_DEPTH} levels of extends")
    base_path = (path.parent / base).resolve()
    if base_path in chain or base_path == path.resolve():
        raise ScenarioError(f"{path}: extends: circular reference to {base}")
    if not base_path.exists():
        raise ScenarioError(f"{path}: extends: no such scenario {base}")
    merged = _read_toml(base_path, chain + (path.resolve(),))
    merged.pop("name", None)
    merged.pop("description", None)
    merged.pop("unstable_under", None)
    return _merge_scenario(merged, data)


def _merge_scenario(base: dict, data: dict) -> dict:
    """``data`` merged over the scenario data ``base`` (the rules of :func:`_read_toml`'s ``extends``).

    Records, under ``_REPLACED``, the nodes whose ``fmu`` changed, so that the parser drops their
    inherited ``record`` and ``limits`` entries; ``base`` and ``data`` are not modified.
    """
    inherited = {key: set(nodes) for key, nodes in base.get(_REPLACED, {}).items() if key not in data}
    base = {key: value for key, value in base.items() if key != _REPLACED}
    base_nodes = base.get("nodes")
    if isinstance(base_nodes, dict) and isinstance(data.get("nodes"), dict):
        base_nodes = dict(base_nodes)
        for name, node in data["nodes"].items():
            base_node = base_nodes.get(name)
            if isinstance(node, dict) and isinstance(base_node, dict) and node.get("fmu", base_node.get("fmu")) != base_node.get("fmu"):
                # an external FMU's own step size replaces the base node's period (unless this file sets one)
                dropped = ("fmu", "parameters", "period") if str(node.get("fmu")).endswith(".fmu") else ("fmu", "parameters")
                base_nodes[name] = {k: v for k, v in base_node.items() if k not in dropped}
                for key in ("record", "limits"):
                    if key not in data:
                        inherited.setdefault(key, set()).add(name)
        base = {**base, "nodes": base_nodes}
    result = merge(base, data)
    if inherited:
        result[_REPLACED] = inherited
    return result


def merge(*tables: dict) -> dict:
    """Deep merge of nested dicts, later ones winning: tables key by key, any other value replaces.

    The rule of ``extends`` and of ``overrides`` (:func:`load_scenario`); no argument is modified.
    """
    result: dict = {}
    for table in tables:
        for key, value in table.items():
            if isinstance(value, dict) and isinstance(result.get(key), dict):
                result[key] = merge(result[key], value)
            else:
                result[key] = value
    return result


class _Parser:
    def __init__(self, path: Path, replaced: dict[str, set[str]] | None = None):
        self.path = path
        self.replaced = replaced or {}

    def inherited_entry_lacking(self, key: str, item: Any, nodes: dict[str, Node]) -> bool:
        """True for an inherited ``record``/``limits`` entry of a replaced node that the new node lacks."""
        if not isinstance(item, str) or item.count(".") != 1:
            return False
        node_name, var = item.split(".")
        node = nodes.get(node_name)
        return (node is not None and node_name in self.replaced.get(key, ())
                and var not in _names(node.block_class, "output"))

    def fail(self, field_name: str, message: str) -> NoReturn:
        raise ScenarioError(f"{self.path}: {field_name}: {message}")

    def ticks(self, value: Any, field_name: str, allow_zero: bool = False) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(field_name, f"expected a number of seconds, got {value!r}")
        try:
            return ticks_of(value, field_name, allow_zero)
        except ParameterError as exc:
            self.fail(field_name, exc.message)

    def table(self, value: Any, field_name: str) -> dict:
        if not isinstance(value, dict):
            self.fail(field_name, f"expected a table, got {value!r}")
        return value

    def unknown_keys(self, table: dict, allowed: set, field_name: str) -> None:
        extra = sorted(set(table) - allowed)
        if extra:
            where = f"{field_name}.{extra[0]}" if field_name else extra[0]
            self.fail(where, f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def parse(self, data: dict) -> Scenario:
        self.unknown_keys(data, _TOP_KEYS, "")
        name = data["name"]
        if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or not name.strip("."):
            self.fail("name", f"must be a plain file name of 1 to 100 letters, digits, '_', '-' or '.' (not only dots), "
                              f"got {name!r}")
        description = data.get("description", "")
        if not isinstance(description, str):
            self.fail("description", f"expected a string, got {description!r}")
        if "duration" not in data:
            self.fail("duration", "missing (simulated time in seconds)")
        n_ticks = self.ticks(data["duration"], "duration")
        if n_ticks * BASE_STEP > MAX_DURATION:
            self.fail("duration", f"must be at most {MAX_DURATION:g} s (one day of simulated time), got {data['duration']!r}")
        nodes = self.parse_nodes(data.get("nodes"))
        connections = self.parse_connections(data.get("connections", []), nodes)
        disturbances = self.parse_disturbances(data.get("disturbances", []), nodes, connections)
        self.check_loops(nodes, connections)
        self.check_inputs(nodes, connections, disturbances)
        record = self.parse_record(data.get("record"), nodes)
        limits = self.parse_limits(data.get("limits"), nodes)
        unstable = data.get("unstable_under", [])
        if not isinstance(unstable, list) or any(o not in ALGORITHMS for o in unstable):
            self.fail("unstable_under", f"expected a list of orderings from {', '.join(ALGORITHMS)}, got {unstable!r}")
        hil = self.parse_hil(data.get("hil", {}))
        fmu_kind = data.get("fmu_kind", "python")
        if fmu_kind not in FMU_KINDS:
            self.fail("fmu_kind", f"must be one of {', '.join(FMU_KINDS)}, got {fmu_kind!r}")
        scenario = Scenario(self.path, name, description, n_ticks, nodes, connections, disturbances, record, limits,
                            unstable_under=tuple(unstable), hil=hil, fmu_kind=fmu_kind)
        if fmu_kind == "c":
            try:
                check_c_twins(scenario)
            except ScenarioError as exc:
                self.fail("fmu_kind", str(exc))
        return scenario

    def parse_nodes(self, raw: Any) -> dict[str, Node]:
        if raw is None:
            self.fail("nodes", "missing: declare at least one node")
        raw = self.table(raw, "nodes")
        if not raw:
            self.fail("nodes", "empty: declare at least one node")
        nodes = {}
        for name, spec in raw.items():
            where = f"nodes.{name}"
            spec = self.table(spec, where)
            self.unknown_keys(spec, _NODE_KEYS, where)
            if not NODE_PATTERN.fullmatch(name):
                self.fail(where, "a node name is 1 to 64 letters, digits, '_' or '-' (it names CSV columns)")
            fmu = spec.get("fmu")
            source = None
            if isinstance(fmu, str) and fmu.endswith(".fmu"):
                source = Path(fmu)
                try:
                    interface = interface_of(source)
                except ExternalFMUError as exc:
                    self.fail(f"{where}.fmu", str(exc))
                if "period" in spec:
                    self.ticks(spec["period"], f"{where}.period")
                try:
                    n = node_ticks(interface, spec.get("period"))
                except ParameterError as exc:
                    self.fail(f"{where}.period", exc.message)
                # the interface declares, as class attributes, what the master reads of a block class
                cls = cast("type[Block]", interface)
            elif isinstance(fmu, str) and fmu in BLOCKS:
                cls = BLOCKS[fmu]
                if not cls.scenario_node:
                    self.fail(f"{where}.fmu", f"'{fmu}' is not a scenario node ({cls.description}); drive the "
                                              f"input with [[disturbances]]")
                n = self.ticks(spec.get("period", BASE_STEP), f"{where}.period")
            else:
                known = ", ".join(sorted(t for t, c in BLOCKS.items() if c.scenario_node))
                self.fail(f"{where}.fmu", f"unknown FMU {fmu!r} (known: {known}; or the path of an FMU file ending "
                                          f"in .fmu)")
            delay = spec.get("delay", 0)
            if delay not in (0, 1) or isinstance(delay, bool):
                self.fail(f"{where}.delay", f"must be 0 or 1 (got {delay!r})")
            params = self.table(spec.get("parameters", {}), f"{where}.parameters")
            for imposed in ("period", "delay"):
                if imposed in params and source is None:
                    self.fail(f"{where}.parameters.{imposed}", f"set the node's {imposed} with {where}.{imposed}")
            node = Node(name, fmu, cls, dict(params), n, delay, source)
            self.check_node(node, where)
            nodes[name] = node
        return nodes

    def check_node(self, node: Node, where: str) -> None:
        """Build the node's block once (designs included); any failure names the field."""
        try:
            node.block_class.check_parameters(node.all_parameters())
        except ParameterError as exc:
            imposed = exc.field in ("period", "delay") and exc.field not in node.parameters
            self.fail(f"{where}.{exc.field}" if imposed else f"{where}.parameters.{exc.field}", exc.message)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            self.fail(f"{where}.parameters", f"the design failed: {type(exc).__name__}: {exc}".splitlines()[0])

    def port(self, value: Any, nodes: dict[str, Node], field_name: str, kinds: tuple[str, ...]) -> Port:
        if not isinstance(value, str) or value.count(".") != 1:
            self.fail(field_name, f"expected 'node.variable', got {value!r}")
        node_name, var = value.split(".")
        if node_name not in nodes:
            self.fail(field_name, f"unknown node {node_name!r} (nodes: {', '.join(nodes)})")
        cls = nodes[node_name].block_class
        found = [kind for kind in ("output", "input") if var in _names(cls, kind)]
        if not found:
            self.fail(field_name, f"'{value}': {cls.type_name} has no input or output {var!r} "
                                  f"(inputs: {', '.join(_names(cls, 'input'))}; outputs: {', '.join(_names(cls, 'output'))})")
        if found[0] not in kinds:
            wanted = " or ".join(kinds)
            self.fail(field_name, f"mismatched causality: '{value}' is an {found[0]}, expected an {wanted}")
        return Port(node_name, var)

    def parse_connections(self, raw: Any, nodes: dict[str, Node]) -> list[tuple[Port, Port]]:
        if not isinstance(raw, list):
            self.fail("connections", f"expected a list of [\"node.output\", \"node.input\"] pairs, got {raw!r}")
        connections = []
        targets: dict[Port, int] = {}
        for i, pair in enumerate(raw):
            where = f"connections[{i}]"
            if not isinstance(pair, list) or len(pair) != 2:
                self.fail(where, f"expected [\"node.output\", \"node.input\"], got {pair!r}")
            src = self.port(pair[0], nodes, f"{where}[0]", ("output",))
            dst = self.port(pair[1], nodes, f"{where}[1]", ("input",))
            if dst in targets:
                self.fail(f"{where}[1]", f"input '{dst}' is already driven by connections[{targets[dst]}]")
            src_type = _var(nodes[src.node].block_class, src.variable).type
            dst_type = _var(nodes[dst.node].block_class, dst.variable).type
            if src_type is not dst_type and not (src_type is int and dst_type is float):
                self.fail(where, f"type mismatch: '{src}' is {src_type.__name__}, '{dst}' is {dst_type.__name__}")
            targets[dst] = i
            connections.append((src, dst))
        return connections

    def parse_disturbances(self, raw: Any, nodes, connections) -> list[Disturbance]:
        if not isinstance(raw, list):
            self.fail("disturbances", f"expected an array of tables, got {raw!r}")
        driven = {dst for _, dst in connections}
        result = []
        for i, spec in enumerate(raw):
            where = f"disturbances[{i}]"
            spec = self.table(spec, where)
            self.unknown_keys(spec, _DISTURBANCE_KEYS, where)
            to = self.port(spec.get("to"), nodes, f"{where}.to", ("input",))
            if to in driven:
                self.fail(f"{where}.to", f"input '{to}' is already driven")
            driven.add(to)
            kind = spec.get("kind", "pulse")
            if kind == "table":
                result.append(Disturbance(to, kind, self.signal_table(spec, where)))
                continue
            if kind not in KINDS:
                self.fail(f"{where}.kind", f"must be 'pulse', 'step' or 'table' (got {kind!r})")
            if "table" in spec:
                self.fail(f"{where}.table", f"a {kind} has no table")
            start = self.ticks(spec.get("start", 0.0), f"{where}.start", allow_zero=True)
            value = spec.get("value")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                self.fail(f"{where}.value", f"expected a finite number, got {value!r}")
            if kind == "pulse":
                duration = self.ticks(spec.get("duration"), f"{where}.duration")
            else:
                if "duration" in spec:
                    self.fail(f"{where}.duration", "a step has no duration")
                duration = 0
            result.append(Disturbance(to, kind, breakpoints_of(kind, start, duration, float(value))))
        return result

    def signal_table(self, spec: dict, where: str) -> Breakpoints:
        for key in ("start", "duration", "value"):
            if key in spec:
                self.fail(f"{where}.{key}", f"a table has no {key} (its entries are [time, value] pairs)")
        raw = spec.get("table")
        if not isinstance(raw, list) or not raw or not all(
                isinstance(p, list) and len(p) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in p) for p in raw):
            self.fail(f"{where}.table", f"expected a non-empty list of [time, value] pairs, got {raw!r}")
        try:
            return checked_table([(float(t), float(v)) for t, v in raw], "table")
        except ParameterError as exc:
            self.fail(f"{where}.table", exc.message)

    def check_inputs(self, nodes, connections, disturbances) -> None:
        driven = {dst for _, dst in connections} | {d.to for d in disturbances}
        for node in nodes.values():
            for var in node.block_class.inputs:
                if var.required and Port(node.name, var.name) not in driven:
                    self.fail(f"nodes.{node.name}", f"unconnected input '{node.name}.{var.name}' ({var.description})")

    def check_loops(self, nodes, connections) -> None:
        try:
            execution_order(nodes, connections)
        except ValueError as exc:
            self.fail("connections", str(exc))

    def parse_record(self, raw: Any, nodes) -> list[Port]:
        if raw is None:
            return [Port(n.name, v.name) for n in nodes.values() for v in n.block_class.outputs]
        if not isinstance(raw, list) or not raw:
            self.fail("record", f"expected a non-empty list of 'node.output', got {raw!r}")
        raw = [item for item in raw if not self.inherited_entry_lacking("record", item, nodes)]
        ports = [self.port(item, nodes, f"record[{i}]", ("output",)) for i, item in enumerate(raw)]
        if len(set(ports)) != len(ports):
            self.fail("record", "lists a variable twice")
        return ports

    def parse_limits(self, raw: Any, nodes) -> dict[Port, float]:
        if raw is None:
            return {Port(name, "psi"): math.pi / 2 for name in plant_names(nodes)}
        raw = self.table(raw, "limits")
        limits = {}
        for key, value in raw.items():
            if self.inherited_entry_lacking("limits", key, nodes):
                continue
            port = self.port(key, nodes, f"limits.{key}", ("output",))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                self.fail(f"limits.{key}", f"expected a positive bound on the absolute value, got {value!r}")
            limits[port] = float(value)
        return limits


    def parse_hil(self, raw: Any) -> dict[str, float]:
        raw = self.table(raw, "hil")
        self.unknown_keys(raw, set(HIL_KEYS), "hil")
        for key, value in raw.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
                self.fail(f"hil.{key}", f"expected a positive speed in rad/s, got {value!r}")
        return {key: float(value) for key, value in raw.items()}


def _names(cls: type[Block], kind: str) -> list[str]:
    return [v.name for v in (cls.inputs if kind == "input" else cls.outputs)]


def _var(cls: type[Block], name: str):
    return next(v for v in cls.inputs + cls.outputs if v.name == name)
