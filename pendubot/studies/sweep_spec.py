"""Sweep specs: the spec file (docs/sweeps.md), its checks, the points it enumerates and their seeds.

A sweep is a base scenario, a set of points (each a nested ``overrides`` dict for
:func:`cosim.scenario.load_scenario` plus the parameter values recorded for it),
and the metrics computed per run. :func:`load_spec` reads and checks a spec file,
:func:`spec_points` enumerates its points lazily; :class:`Job` is what the runs share
(the engine, :func:`pendubot.studies.sweep.run_sweep`, takes it).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import sys
import tomllib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from cosim import MODES
from cosim.scenario import FMU_KINDS, Scenario, ScenarioError, check_c_twins, load_scenario, merge

from .. import scenarios
from . import sweep_metrics as metric_defs
from .sweep_bundle import scenario_files

DEFAULT_TIMEOUT = 600.0

_SPEC_KEYS = {
    "base",
    "mode",
    "fmu_kind",
    "timeout",
    "seed",
    "repeat",
    "metrics",
    "seed_fields",
    "logs",
    "overrides",
    "success",
    "sampling",
    "axes",
}
_AXIS_KEYS = {"field", "name", "values", "start", "stop", "num", "low", "high", "scale", "integer"}
_SAMPLING_KEYS = {"method", "n"}
_FIXED_COLUMNS = ("run_id", "index", "replicate", "seed")
_STATUS_COLUMNS = ("status", "message")
_TRAILING_COLUMNS = ("wall_time", "spec_hash", "log")


def seed_from(text: str) -> int:
    """A deterministic 31-bit seed from ``text``: the first 4 bytes (little-endian) of its SHA-256.

    Every seed a study derives (a run's seed from the spec's seed and the run id, the
    robustness criteria's common random numbers) comes from here.
    """
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little") & 0x7FFFFFFF


class SpecError(ValueError):
    """A sweep spec (or the options given with it) is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class Point:
    """One run of a sweep.

    Parameters
    ----------
    params : dict
        Column name -> scalar value recorded in the run's row.
    overrides : dict
        Nested values merged onto the base scenario (:func:`cosim.scenario.load_scenario`).
    base : str
        Key of the base scenario in :attr:`Job.scenarios`.
    replicate : int
        Repetition index of an otherwise identical point (its seed differs).
    seed : int, optional
        The run's seed when the point fixes it itself (already written into ``overrides``);
        otherwise it derives from the job's seed and the run id.
    """

    params: dict
    overrides: dict
    base: str = "base"
    replicate: int = 0
    seed: int | None = None

    @property
    def run_id(self) -> str:
        """Content hash of the point: the key of its row (stable across calls and orderings)."""
        text = json.dumps([self.base, self.params, self.overrides, self.replicate], sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass
class Job:
    """Everything a sweep's runs share.

    Parameters
    ----------
    scenarios : dict of str to Path
        Base scenarios by key (a spec has one, ``"base"``).
    mode : {"fmu", "inprocess"}
        How the blocks run.
    metrics : list of str
        Metric names (:data:`pendubot.studies.sweep_metrics.BUILTIN` or ``module:function``).
    param_types : dict of str to str
        Arrow type (``float64``, ``int64``, ``string``, ``bool``) of each parameter column, in column order.
    spec_hash : str
        Hash of everything that determines the results; a results folder belongs to one hash.
    timeout : float
        Per-run timeout (s).
    seed : int
        Master seed: each run's seed derives from it and the run's id.
    seed_fields : list of str
        Scenario fields (dotted paths) set to the run's seed (the i-th field to ``seed + i``).
    criteria : Criteria
        Bands of the ``success`` and ``settling_time`` metrics.
    logs : bool
        Keep each run's CSV under ``<out>/logs/<run_id>.csv``.
    modules : dict of str to Path
        User metric modules found beside the spec, shipped to the workers.
    fmu_types : set of str
        Block types the points' overrides add to the bases' nodes (built and shipped in ``fmu`` mode).
    fmu_kind : {"python", "c"}
        The FMUs of ``fmu`` mode: pythonfmu or the C twins (:mod:`pendubot_fmu.fmi.cbuild`).
    """

    scenarios: dict[str, Path]
    mode: str
    metrics: list[str]
    param_types: dict[str, str]
    spec_hash: str
    timeout: float = DEFAULT_TIMEOUT
    seed: int = 0
    seed_fields: list[str] = field(default_factory=list)
    criteria: metric_defs.Criteria = field(default_factory=metric_defs.Criteria)
    logs: bool = False
    modules: dict[str, Path] = field(default_factory=dict)
    fmu_types: set[str] = field(default_factory=set)
    fmu_kind: str = "python"

    @property
    def hashed_mode(self) -> str:
        """The mode as the results' hashes see it (:func:`effective_mode`)."""
        return effective_mode(self.mode, self.fmu_kind)

    def run_seed(self, point: Point) -> int:
        """The deterministic seed of ``point``'s run (31 bits)."""
        if point.seed is not None:
            return point.seed
        return seed_from(f"{self.seed}:{point.run_id}")

    def metric_columns(self) -> dict[str, str]:
        """Metric column name -> Arrow type."""
        return {metric_defs.metric_column(m): metric_defs.metric_type(m) for m in self.metrics}

    def columns(self) -> dict[str, str]:
        """Every column of a row with its Arrow type, in order."""
        cols = {"run_id": "string", "index": "int64", "replicate": "int64", "seed": "int64"}
        cols.update(self.param_types)
        cols.update({"status": "string", "message": "string"})
        cols.update(self.metric_columns())
        cols.update({"wall_time": "float64", "spec_hash": "string", "log": "string"})
        return cols


def effective_mode(mode: str, fmu_kind: str) -> str:
    """``inprocess``, ``fmu`` (the pythonfmu FMUs) or ``fmu-c`` (the C twins): how the runs' blocks run.

    Examples
    --------
    >>> effective_mode("fmu", "c"), effective_mode("fmu", "python"), effective_mode("inprocess", "c")
    ('fmu-c', 'fmu', 'inprocess')
    """
    return "fmu-c" if mode == "fmu" and fmu_kind == "c" else mode


def c_twin_fault(scenario: Scenario, extra_types: Iterable[str] = ()) -> str | None:
    """None when every block of ``scenario`` and each of ``extra_types`` has a C twin; else one line
    naming the first node and block without one (:func:`cosim.scenario.check_c_twins`)."""
    from pendubot_fmu.fmi.cbuild import twins

    try:
        check_c_twins(scenario)
    except ScenarioError as exc:
        return str(exc)
    available = twins()
    missing = sorted(set(extra_types) - set(available))
    if missing:
        return f"block '{missing[0]}' has no C twin (C twins: {', '.join(available)})"
    return None


def resolve_scenario(name: str, relative_to: Path | None = None) -> Path:
    """A scenario path: a file (relative to ``relative_to`` first, when given) or a shipped scenario's name."""
    path = Path(name)
    if relative_to is not None and not path.is_absolute():
        candidate = relative_to / path
        if candidate.exists():
            return candidate
    return scenarios.resolve(name)


def set_field(tree: dict, path: str, value: Any) -> dict:
    """A copy of the nested dict ``tree`` with the dotted ``path`` set to ``value``."""
    keys = path.split(".")
    result = dict(tree)
    node = result
    for key in keys[:-1]:
        child = node.get(key)
        node[key] = dict(child) if isinstance(child, dict) else {}
        node = node[key]
    node[keys[-1]] = value
    return result


@dataclass
class Spec:
    """A parsed sweep spec (see docs/sweeps.md)."""

    path: Path
    job: Job
    grid_axes: list[tuple[str, str, list]]  # (column, field, values)
    sampled_axes: list[tuple[str, str, float, float, str, bool]]  # (column, field, low, high, scale, integer)
    method: str
    n: int
    repeat: int
    overrides: dict

    @property
    def n_points(self) -> int:
        """Number of runs."""
        grid = math.prod(len(v) for _, _, v in self.grid_axes) if self.grid_axes else 1
        return grid * (self.n if self.sampled_axes else 1) * self.repeat


def _fail(path: Path, where: str, message: str) -> NoReturn:
    raise SpecError(f"{path}: {where}: {message}")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _arrow_type(values: list, path: Path, where: str) -> str:
    if all(isinstance(v, bool) for v in values):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int64"
    if all(_number(v) for v in values):
        return "float64"
    if all(isinstance(v, str) for v in values):
        return "string"
    _fail(path, where, f"values must all be numbers, all strings or all booleans (got {values!r})")


def load_spec(
    path: str | Path, mode: str | None = None, timeout: float | None = None, logs: bool | None = None, fmu_kind: str | None = None
) -> Spec:
    """Read and check a sweep spec; apply each axis value once to the base scenario to catch bad fields.

    Parameters
    ----------
    path : path
        The spec (TOML).
    mode, timeout, logs, fmu_kind : optional
        Command-line values that replace the spec's ``mode``, ``timeout``, ``logs`` and ``fmu_kind``; an
        ``fmu_kind`` given here without a ``mode`` means ``mode = "fmu"``.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        With a one-line message naming the file and the field.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SpecError(f"{path}: cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not UTF-8 text") from None
    extra = sorted(set(data) - _SPEC_KEYS)
    if extra:
        _fail(path, extra[0], f"unknown key (allowed: {', '.join(sorted(_SPEC_KEYS))})")
    if "base" not in data:
        _fail(path, "base", "missing (a scenario file or the name of a shipped scenario)")
    if not isinstance(data["base"], str):
        _fail(path, "base", f"expected a scenario path or name, got {data['base']!r}")
    base = resolve_scenario(data["base"], path.parent)
    if not base.exists():
        _fail(path, "base", f"no such scenario {data['base']!r}")
    spec_kind = data.get("fmu_kind")
    if spec_kind is not None and spec_kind not in FMU_KINDS:
        _fail(path, "fmu_kind", f"must be one of {', '.join(FMU_KINDS)} (got {spec_kind!r})")
    mode = mode or ("fmu" if fmu_kind else data.get("mode", "fmu"))
    if mode not in MODES:
        _fail(path, "mode", f"must be one of {', '.join(MODES)} (got {mode!r})")
    kind_field = "--fmu-kind" if fmu_kind else "fmu_kind"
    fmu_kind = fmu_kind or spec_kind
    if fmu_kind == "c" and mode != "fmu":
        _fail(path, kind_field, f"the C twins run in mode 'fmu' only (mode is {mode!r})")
    timeout = data.get("timeout", DEFAULT_TIMEOUT) if timeout is None else timeout
    if not _number(timeout) or timeout <= 0:
        _fail(path, "timeout", f"expected a positive number of seconds, got {timeout!r}")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        _fail(path, "seed", f"expected a non-negative integer, got {seed!r}")
    repeat = data.get("repeat", 1)
    if not isinstance(repeat, int) or isinstance(repeat, bool) or repeat < 1:
        _fail(path, "repeat", f"expected a positive integer, got {repeat!r}")
    logs = data.get("logs", False) if logs is None else logs
    if not isinstance(logs, bool):
        _fail(path, "logs", f"expected true or false, got {logs!r}")
    overrides = data.get("overrides", {})
    if not isinstance(overrides, dict):
        _fail(path, "overrides", f"expected a table, got {overrides!r}")
    criteria = _criteria(data.get("success", {}), path)
    modules, metric_names = _metrics(data.get("metrics", list(metric_defs.BUILTIN)), path)
    seed_fields = data.get("seed_fields", [])
    if not isinstance(seed_fields, list) or not all(isinstance(f, str) and f for f in seed_fields):
        _fail(path, "seed_fields", f"expected a list of scenario fields, got {seed_fields!r}")
    grid_axes, sampled_axes = _axes(data.get("axes", []), path)
    method, n = _sampling(data.get("sampling"), bool(sampled_axes), path)

    columns = [c for c, *_ in grid_axes] + [c for c, *_ in sampled_axes]
    clash = {c for c in columns if columns.count(c) > 1} | (
        set(columns)
        & (set(_FIXED_COLUMNS) | set(_STATUS_COLUMNS) | set(_TRAILING_COLUMNS) | {metric_defs.metric_column(m) for m in metric_names})
    )
    if clash:
        _fail(path, "axes", f"column name {sorted(clash)[0]!r} is used twice (set the axis 'name')")

    def check(where: str, extra_overrides: dict) -> None:
        try:
            load_scenario(base, overrides=merge(overrides, extra_overrides))
        except ScenarioError as exc:
            raise SpecError(f"{path}: {where}: {exc}") from None

    check("overrides", {})
    for i, (_, fld, values) in enumerate(grid_axes):
        for value in values:
            check(f"axes[{i}] ({fld} = {value!r})", set_field({}, fld, value))
    for i, (_, fld, low, high, _, integer) in enumerate(sampled_axes):
        for value in (low, high):
            value = int(round(value)) if integer else value
            check(f"axes[{len(grid_axes) + i}] ({fld} = {value!r})", set_field({}, fld, value))
    for i, fld in enumerate(seed_fields):
        check(f"seed_fields[{i}]", set_field({}, fld, seed + i))

    param_types = {c: _arrow_type(v, path, f"axes[{i}].values") for i, (c, _, v) in enumerate(grid_axes)}
    param_types.update({c: "int64" if integer else "float64" for c, _, _, _, _, integer in sampled_axes})
    fmu_types = _fmu_values(overrides) | {v for _, fld, values in grid_axes if fld.endswith(".fmu") for v in values}
    base_scenario = load_scenario(base, overrides=overrides)
    fmu_kind = fmu_kind or base_scenario.fmu_kind
    if mode == "fmu" and fmu_kind == "c":
        fault = c_twin_fault(base_scenario, fmu_types)
        if fault:
            _fail(path, kind_field, fault)
    job = Job(
        scenarios={"base": base},
        mode=mode,
        metrics=metric_names,
        param_types=param_types,
        spec_hash="",
        timeout=float(timeout),
        seed=seed,
        seed_fields=seed_fields,
        criteria=criteria,
        logs=logs,
        modules=modules,
        fmu_types=fmu_types,
        fmu_kind=fmu_kind,
    )
    spec = Spec(path, job, grid_axes, sampled_axes, method, n, repeat, overrides)
    job.spec_hash = _spec_hash(spec)
    return spec


def _fmu_values(tree: dict) -> set[str]:
    """Every ``fmu = "..."`` value in a nested overrides dict."""
    found = set()
    for key, value in tree.items():
        if isinstance(value, dict):
            found |= _fmu_values(value)
        elif key == "fmu" and isinstance(value, str):
            found.add(value)
    return found


def _criteria(raw, path: Path) -> metric_defs.Criteria:
    if not isinstance(raw, dict):
        _fail(path, "success", f"expected a table, got {raw!r}")
    allowed = {f for f in metric_defs.Criteria.__dataclass_fields__}
    extra = sorted(set(raw) - allowed)
    if extra:
        _fail(path, f"success.{extra[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    values: dict[str, Any] = {}
    for key, value in raw.items():
        if key == "goal":
            if not (isinstance(value, list) and len(value) == 4 and all(_number(v) and v > 0 for v in value)):
                _fail(path, "success.goal", f"expected 4 positive numbers (rad, rad, rad/s, rad/s), got {value!r}")
            values[key] = tuple(float(v) for v in value)
        elif not _number(value) or value <= 0:
            _fail(path, f"success.{key}", f"expected a positive number, got {value!r}")
        else:
            values[key] = float(value)
    return metric_defs.Criteria(**values)


def _metrics(raw, path: Path) -> tuple[dict[str, Path], list[str]]:
    """Check the metric names; return the user modules found beside the spec (shipped to the workers)."""
    if not isinstance(raw, list) or not raw or not all(isinstance(m, str) for m in raw):
        _fail(path, "metrics", f"expected a non-empty list of metric names, got {raw!r}")
    if len(set(raw)) != len(raw):
        _fail(path, "metrics", "lists a metric twice")
    modules: dict[str, Path] = {}
    for i, name in enumerate(raw):
        if name in metric_defs.BUILTIN:
            continue
        if ":" not in name:
            _fail(path, f"metrics[{i}]", f"unknown metric {name!r} (built-in: {', '.join(metric_defs.BUILTIN)}; or 'module:function')")
        module = name.partition(":")[0]
        local = path.parent.joinpath(*module.split(".")).with_suffix(".py")
        if local.exists() and "." not in module:
            modules[module] = local
        sys.path.insert(0, str(path.parent))
        try:
            metric_defs.resolve_user_metric(name)
        except ValueError as exc:
            _fail(path, f"metrics[{i}]", str(exc))
        finally:
            sys.path.remove(str(path.parent))
    return modules, list(raw)


def _axes(raw, path: Path):
    if not isinstance(raw, list):
        _fail(path, "axes", f"expected an array of tables [[axes]], got {raw!r}")
    grid, sampled = [], []
    for i, axis in enumerate(raw):
        where = f"axes[{i}]"
        if not isinstance(axis, dict):
            _fail(path, where, f"expected a table, got {axis!r}")
        extra = sorted(set(axis) - _AXIS_KEYS)
        if extra:
            _fail(path, f"{where}.{extra[0]}", f"unknown key (allowed: {', '.join(sorted(_AXIS_KEYS))})")
        fld = axis.get("field")
        if not isinstance(fld, str) or not fld or any(not part for part in fld.split(".")):
            _fail(path, f"{where}.field", f"expected a dotted scenario field such as 'nodes.plant.parameters.J1', got {fld!r}")
        column = axis.get("name", fld)
        if not isinstance(column, str) or not column:
            _fail(path, f"{where}.name", f"expected a non-empty string, got {column!r}")
        scale = axis.get("scale", "linear")
        if scale not in ("linear", "log"):
            _fail(path, f"{where}.scale", f"must be 'linear' or 'log' (got {scale!r})")
        integer = axis.get("integer", False)
        if not isinstance(integer, bool):
            _fail(path, f"{where}.integer", f"expected true or false, got {integer!r}")
        kinds = [
            k
            for k, keys in (("values", ("values",)), ("range", ("start", "stop", "num")), ("sampled", ("low", "high")))
            if any(key in axis for key in keys)
        ]
        if len(kinds) != 1:
            _fail(path, where, "give exactly one of: values = [...]; start, stop, num (a grid); low, high (sampled)")
        if kinds[0] == "values":
            values = axis["values"]
            if not isinstance(values, list) or not values:
                _fail(path, f"{where}.values", f"expected a non-empty list, got {values!r}")
            if any(isinstance(v, (dict, list)) for v in values):
                _fail(path, f"{where}.values", "values must be numbers, strings or booleans")
            if len({json.dumps(v) for v in values}) != len(values):
                _fail(path, f"{where}.values", f"lists a value twice (got {values!r})")
            grid.append((column, fld, values))
        elif kinds[0] == "range":
            for key in ("start", "stop", "num"):
                if key not in axis:
                    _fail(path, f"{where}.{key}", "missing (a grid range needs start, stop and num)")
            start, stop, num = axis["start"], axis["stop"], axis["num"]
            for key, value in (("start", start), ("stop", stop)):
                if not _number(value) or (scale == "log" and value <= 0):
                    _fail(path, f"{where}.{key}", f"expected a {'positive ' if scale == 'log' else ''}number, got {value!r}")
            if not isinstance(num, int) or isinstance(num, bool) or num < 1:
                _fail(path, f"{where}.num", f"expected a positive integer, got {num!r}")
            values = (np.geomspace(start, stop, num) if scale == "log" else np.linspace(start, stop, num)).tolist()
            if integer:
                values = sorted({int(round(v)) for v in values})
            grid.append((column, fld, values))
        else:
            low: Any = axis.get("low")
            high: Any = axis.get("high")
            for key, value in (("low", low), ("high", high)):
                if not _number(value) or (scale == "log" and value <= 0):
                    _fail(path, f"{where}.{key}", f"expected a {'positive ' if scale == 'log' else ''}number, got {value!r}")
            if not high > low:
                _fail(path, f"{where}.high", f"must be greater than low ({low!r}), got {high!r}")
            sampled.append((column, fld, float(low), float(high), scale, integer))
    return grid, sampled


def _sampling(raw, has_sampled: bool, path: Path) -> tuple[str, int]:
    if raw is None:
        if has_sampled:
            _fail(path, "sampling", "missing: axes with low/high need [sampling] method ('random' or 'lhs') and n")
        return "grid", 1
    if not isinstance(raw, dict):
        _fail(path, "sampling", f"expected a table, got {raw!r}")
    extra = sorted(set(raw) - _SAMPLING_KEYS)
    if extra:
        _fail(path, f"sampling.{extra[0]}", f"unknown key (allowed: {', '.join(sorted(_SAMPLING_KEYS))})")
    if not has_sampled:
        _fail(path, "sampling", "no axis has low/high: a grid needs no [sampling]")
    method = raw.get("method")
    if method not in ("random", "lhs"):
        _fail(path, "sampling.method", f"must be 'random' or 'lhs' (got {method!r})")
    n = raw.get("n")
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        _fail(path, "sampling.n", f"expected a positive integer, got {n!r}")
    return method, n


def _spec_hash(spec: Spec) -> str:
    """Hash of the parsed spec, the effective mode and the text of every file the runs read."""
    job = spec.job
    digest = hashlib.sha256()
    payload = {
        "grid": spec.grid_axes,
        "sampled": spec.sampled_axes,
        "method": spec.method,
        "n": spec.n,
        "repeat": spec.repeat,
        "overrides": spec.overrides,
        "mode": job.hashed_mode,
        "metrics": job.metrics,
        "seed": job.seed,
        "seed_fields": job.seed_fields,
        "criteria": job.criteria.__dict__,
        "logs": job.logs,
    }
    digest.update(json.dumps(payload, sort_keys=True, default=str).encode())
    for name, text in sorted(scenario_files(job.scenarios)[0].items()):
        digest.update(name.encode() + b"\0" + text.encode())
    for name, module in sorted(job.modules.items()):
        digest.update(name.encode() + b"\0" + module.read_bytes())
    return digest.hexdigest()[:16]


def spec_points(spec: Spec) -> Iterator[Point]:
    """The spec's points, lazily: the grid axes' product crossed with the samples, ``repeat`` times each.

    The samples (uniform ``random`` or Latin hypercube ``lhs`` over ``[low, high]``, in log space for
    ``scale = "log"``) come from a generator seeded with the spec's ``seed``, so a spec always gives the
    same points.
    """
    samples = _samples(spec)
    grid_values = [values for _, _, values in spec.grid_axes]
    for combo in itertools.product(*grid_values):
        for row in samples:
            params, overrides = {}, dict(spec.overrides)
            for (column, fld, _), value in zip(spec.grid_axes, combo):
                params[column] = value
                overrides = set_field(overrides, fld, value)
            for (column, fld, *_), value in zip(spec.sampled_axes, row):
                params[column] = value
                overrides = set_field(overrides, fld, value)
            for replicate in range(spec.repeat):
                yield Point(params, overrides, "base", replicate)


def _samples(spec: Spec) -> list[list]:
    axes = spec.sampled_axes
    if not axes:
        return [[]]
    rng = np.random.default_rng(spec.job.seed)
    if spec.method == "lhs":
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(axes), rng=rng).random(spec.n)
    else:
        unit = rng.random((spec.n, len(axes)))
    rows = []
    for u in unit:
        row = []
        for (_, _, low, high, scale, integer), x in zip(axes, u):
            value = math.exp(math.log(low) + x * (math.log(high) - math.log(low))) if scale == "log" else low + x * (high - low)
            row.append(int(round(value)) if integer else float(value))
        rows.append(row)
    return rows
