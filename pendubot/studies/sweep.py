"""Parameter sweeps on Dask distributed: spec, points, per-run seeds, streaming results, resumption.

A sweep is a base scenario, a set of points (each a nested ``overrides`` dict for
:func:`cosim.scenario.load_scenario` plus the parameter values recorded for it),
and the metrics computed per run. The engine (:func:`run_sweep`) submits the
points to a Dask cluster with a bounded number of tasks in flight, writes each
result as it arrives (Parquet part files and a CSV, flushed together) and skips
the points whose rows are already on disk. The spec file format is documented in
docs/sweeps.md; :func:`load_spec` reads it, :func:`spec_points` enumerates its
points lazily.
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
import tomllib
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.scenario import ScenarioError, load_scenario

from .. import scenarios
from . import sweep_metrics as metric_defs
from .runner import execute


log = logging.getLogger(__name__)

MODES = ("fmu", "inprocess")
DEFAULT_TIMEOUT = 600.0
#: Rows buffered before a Parquet part and the CSV are written (and at most this many seconds).
FLUSH_ROWS = 500
FLUSH_SECONDS = 10.0
#: Short runs go to the workers in batches of up to this many, each batch filling about TASK_SECONDS
#: (s): Dask's own cost per task (scheduler, worker, client, the result's trip back) is paid once per
#: batch; on 2 cores it was 20-45 ms of CPU per task against runs of 0.25 s (docs/benchmarks.md).
MAX_BATCH = 32
TASK_SECONDS = 1.0

_SPEC_KEYS = {"base", "mode", "timeout", "seed", "repeat", "metrics", "seed_fields", "logs", "overrides", "success",
              "sampling", "axes"}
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


@dataclass
class Summary:
    """Outcome of :func:`run_sweep`."""

    total: int
    skipped: int
    new: int
    counts: dict[str, int]
    wall_time: float
    out_dir: Path
    parquet: Path
    csv: Path
    tasks: int = 0                     # Dask tasks the new runs went in (batches of short runs)


# --------------------------------------------------------------------------------------------------- spec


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
    grid_axes: list[tuple[str, str, list]]           # (column, field, values)
    sampled_axes: list[tuple[str, str, float, float, str, bool]]   # (column, field, low, high, scale, integer)
    method: str
    n: int
    repeat: int
    overrides: dict

    @property
    def n_points(self) -> int:
        """Number of runs."""
        grid = math.prod(len(v) for _, _, v in self.grid_axes) if self.grid_axes else 1
        return grid * (self.n if self.sampled_axes else 1) * self.repeat


def _fail(path: Path, where: str, message: str):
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


def load_spec(path: str | Path, mode: str | None = None, timeout: float | None = None,
              logs: bool | None = None) -> Spec:
    """Read and check a sweep spec; apply each axis value once to the base scenario to catch bad fields.

    Parameters
    ----------
    path : path
        The spec (TOML).
    mode, timeout, logs : optional
        Command-line values that replace the spec's ``mode``, ``timeout`` and ``logs``.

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
    mode = mode or data.get("mode", "fmu")
    if mode not in MODES:
        _fail(path, "mode", f"must be one of {', '.join(MODES)} (got {mode!r})")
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
    clash = {c for c in columns if columns.count(c) > 1} | (set(columns) & (
        set(_FIXED_COLUMNS) | set(_STATUS_COLUMNS) | set(_TRAILING_COLUMNS) |
        {metric_defs.metric_column(m) for m in metric_names}))
    if clash:
        _fail(path, "axes", f"column name {sorted(clash)[0]!r} is used twice (set the axis 'name')")

    def check(where: str, extra_overrides: dict) -> None:
        try:
            load_scenario(base, overrides=merge_overrides(overrides, extra_overrides))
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
    job = Job(scenarios={"base": base}, mode=mode, metrics=metric_names, param_types=param_types, spec_hash="",
              timeout=float(timeout), seed=seed, seed_fields=seed_fields, criteria=criteria, logs=logs,
              modules=modules, fmu_types=fmu_types)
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


def merge_overrides(base: dict, override: dict) -> dict:
    """``override`` merged onto ``base`` by load_scenario's rules (tables key by key, anything else replaces)."""
    result = dict(base)
    for key, value in override.items():
        nested = isinstance(value, dict) and isinstance(result.get(key), dict)
        result[key] = merge_overrides(result[key], value) if nested else value
    return result


def _criteria(raw, path: Path) -> metric_defs.Criteria:
    if not isinstance(raw, dict):
        _fail(path, "success", f"expected a table, got {raw!r}")
    allowed = {f for f in metric_defs.Criteria.__dataclass_fields__}
    extra = sorted(set(raw) - allowed)
    if extra:
        _fail(path, f"success.{extra[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    values = {}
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
            _fail(path, f"metrics[{i}]", f"unknown metric {name!r} (built-in: {', '.join(metric_defs.BUILTIN)}; "
                                         f"or 'module:function')")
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
            _fail(path, f"{where}.field", f"expected a dotted scenario field such as "
                                          f"'nodes.plant.parameters.J1', got {fld!r}")
        column = axis.get("name", fld)
        if not isinstance(column, str) or not column:
            _fail(path, f"{where}.name", f"expected a non-empty string, got {column!r}")
        scale = axis.get("scale", "linear")
        if scale not in ("linear", "log"):
            _fail(path, f"{where}.scale", f"must be 'linear' or 'log' (got {scale!r})")
        integer = axis.get("integer", False)
        if not isinstance(integer, bool):
            _fail(path, f"{where}.integer", f"expected true or false, got {integer!r}")
        kinds = [k for k, keys in (("values", ("values",)), ("range", ("start", "stop", "num")),
                                   ("sampled", ("low", "high"))) if any(key in axis for key in keys)]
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
                    _fail(path, f"{where}.{key}", f"expected a {'positive ' if scale == 'log' else ''}number, "
                                                  f"got {value!r}")
            if not isinstance(num, int) or isinstance(num, bool) or num < 1:
                _fail(path, f"{where}.num", f"expected a positive integer, got {num!r}")
            values = (np.geomspace(start, stop, num) if scale == "log" else np.linspace(start, stop, num)).tolist()
            if integer:
                values = sorted({int(round(v)) for v in values})
            grid.append((column, fld, values))
        else:
            low, high = axis.get("low"), axis.get("high")
            for key, value in (("low", low), ("high", high)):
                if not _number(value) or (scale == "log" and value <= 0):
                    _fail(path, f"{where}.{key}", f"expected a {'positive ' if scale == 'log' else ''}number, "
                                                  f"got {value!r}")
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
        "grid": spec.grid_axes, "sampled": spec.sampled_axes, "method": spec.method, "n": spec.n,
        "repeat": spec.repeat, "overrides": spec.overrides, "mode": job.mode, "metrics": job.metrics,
        "seed": job.seed, "seed_fields": job.seed_fields, "criteria": job.criteria.__dict__, "logs": job.logs,
    }
    digest.update(json.dumps(payload, sort_keys=True, default=str).encode())
    for name, text in sorted(_scenario_files(job.scenarios)[0].items()):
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
            value = math.exp(math.log(low) + x * (math.log(high) - math.log(low))) if scale == "log" \
                else low + x * (high - low)
            row.append(int(round(value)) if integer else float(value))
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------------- bundle


def _chain(paths: Iterable[Path]) -> list[Path]:
    """The scenario files ``paths`` and every file their ``extends`` chains name."""
    found: list[Path] = []
    stack = [Path(p).resolve() for p in paths]
    while stack:
        current = stack.pop()
        if current in found or not current.exists():
            continue
        found.append(current)
        try:
            parent = tomllib.loads(current.read_text(encoding="utf-8")).get("extends")
        except (tomllib.TOMLDecodeError, UnicodeDecodeError):
            parent = None
        if isinstance(parent, str):
            stack.append((current.parent / parent).resolve())
    return found


def _scenario_files(scenarios: dict[str, Path]) -> tuple[dict[str, str], dict[str, str]]:
    """Text of every scenario file the bases read, by path relative to their common folder, and each base's path."""
    files = _chain(scenarios.values())
    root = Path(os.path.commonpath([str(p.parent) for p in files]))
    texts = {p.relative_to(root).as_posix(): p.read_text(encoding="utf-8") for p in files}
    bases = {key: Path(p).resolve().relative_to(root).as_posix() for key, p in scenarios.items()}
    return texts, bases


def make_bundle(job: Job, fmu_dir: Path | None) -> dict:
    """What every worker needs, as bytes (no shared file system): scenario files, user metric modules, FMUs.

    In ``fmu`` mode the FMUs of the bases' nodes and of :attr:`Job.fmu_types` are built here (when not
    current) and shipped; the bundle's ``hash`` keys the workers' local copies.
    """
    files, bases = _scenario_files(job.scenarios)
    bundle = {"scenario_files": files, "bases": bases,
              "modules": {name: p.read_bytes() for name, p in job.modules.items()}, "fmus": {}}
    if job.mode == "fmu":
        from pendubot_fmu.fmi.build import build

        types = set(job.fmu_types)
        for path in job.scenarios.values():
            types |= {n.fmu for n in load_scenario(path).nodes.values()}
        for path in build(fmu_dir, types=sorted(types)):
            bundle["fmus"][path.name] = path.read_bytes()
    digest = hashlib.sha256(json.dumps([files, bases], sort_keys=True).encode())
    for kind in ("fmus", "modules"):
        for name in sorted(bundle[kind]):
            digest.update(f"{kind}/{name}".encode() + b"\0" + bundle[kind][name])
    bundle["hash"] = digest.hexdigest()[:16]
    return bundle


# --------------------------------------------------------------------------------------------------- results


class ResultStore:
    """The results folder of one sweep: ``sweep.json``, ``runs/part-*.parquet``, ``results.csv``,
    ``results.parquet`` and ``logs/``.

    Rows are buffered and written in batches, a Parquet part and the same rows appended to the CSV
    together, so the two always hold the same runs; ``results.parquet`` is the parts consolidated
    at the end of each call.
    """

    def __init__(self, out_dir: Path, job: Job):
        self.out_dir = Path(out_dir)
        self.job = job
        self.columns = job.columns()
        self._rows: list[dict] = []
        self._last_flush = time.monotonic()

    @property
    def manifest(self) -> Path:
        """``sweep.json``."""
        return self.out_dir / "sweep.json"

    @property
    def parts(self) -> Path:
        """The folder of the Parquet parts."""
        return self.out_dir / "runs"

    @property
    def csv_path(self) -> Path:
        """``results.csv``."""
        return self.out_dir / "results.csv"

    @property
    def parquet_path(self) -> Path:
        """``results.parquet``."""
        return self.out_dir / "results.parquet"

    def check(self) -> None:
        """Raise :class:`SpecError` when the folder holds the results of another spec."""
        if not self.manifest.exists():
            if self.out_dir.exists() and any(self.out_dir.iterdir()):
                raise SpecError(f"{self.out_dir}: --out: folder exists and is not a sweep's results folder")
            return
        try:
            found = json.loads(self.manifest.read_text())["spec_hash"]
        except (OSError, ValueError, KeyError):
            raise SpecError(f"{self.manifest}: unreadable sweep manifest") from None
        if found != self.job.spec_hash:
            raise SpecError(f"{self.out_dir}: --out: holds the results of another spec (hash {found}, this spec "
                            f"{self.job.spec_hash}); choose another folder")

    def done(self) -> set[str]:
        """Run ids already written."""
        import pyarrow.parquet as pq

        ids: set[str] = set()
        for part in sorted(self.parts.glob("part-*.parquet")) if self.parts.exists() else []:
            ids.update(pq.read_table(part, columns=["run_id"]).column("run_id").to_pylist())
        return ids

    def open(self, description: dict) -> None:
        """Create the folder and the manifest (first call) before any run starts."""
        self.parts.mkdir(parents=True, exist_ok=True)
        if not self.manifest.exists():
            self.manifest.write_text(json.dumps({"spec_hash": self.job.spec_hash, **description,
                                                 "columns": self.columns}, indent=2) + "\n")
        if not self.csv_path.exists():
            with open(self.csv_path, "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(self.columns)

    def add(self, row: dict, log_data: bytes | None) -> None:
        """Buffer one row (and write its log); flush when the batch is full or old."""
        if log_data is not None:
            import gzip

            logs = self.out_dir / "logs"
            logs.mkdir(exist_ok=True)
            target = logs / f"{row['run_id']}.csv"
            target.write_bytes(gzip.decompress(log_data))
            row["log"] = str(target.relative_to(self.out_dir))
        self._rows.append(row)
        if len(self._rows) >= FLUSH_ROWS or time.monotonic() - self._last_flush > FLUSH_SECONDS:
            self.flush()

    def _schema(self):
        import pyarrow as pa

        types = {"float64": pa.float64(), "int64": pa.int64(), "string": pa.string(), "bool": pa.bool_()}
        return pa.schema([(name, types[kind]) for name, kind in self.columns.items()])

    def flush(self) -> None:
        """Write the buffered rows as one Parquet part and append them to the CSV."""
        self._last_flush = time.monotonic()
        if not self._rows:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows, self._rows = self._rows, []
        schema = self._schema()
        table = pa.Table.from_pylist([{c: r.get(c) for c in self.columns} for r in rows], schema=schema)
        existing = sorted(self.parts.glob("part-*.parquet"))
        number = int(existing[-1].stem.split("-")[1]) + 1 if existing else 0
        target = self.parts / f"part-{number:06d}.parquet"
        tmp = target.with_suffix(".tmp")
        pq.write_table(table, tmp)
        with open(self.csv_path, "a", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            for r in rows:
                writer.writerow(["" if r.get(c) is None else _csv_value(r.get(c)) for c in self.columns])
        tmp.replace(target)

    def consolidate(self) -> None:
        """Rewrite ``results.parquet`` from the parts, one part in memory at a time."""
        import pyarrow.parquet as pq

        parts = sorted(self.parts.glob("part-*.parquet")) if self.parts.exists() else []
        if not parts:
            return
        tmp = self.parquet_path.with_suffix(".tmp")
        schema = self._schema()
        with pq.ParquetWriter(tmp, schema) as writer:
            for part in parts:
                writer.write_table(pq.read_table(part, schema=schema))
        tmp.replace(self.parquet_path)


def _csv_value(value):
    return repr(value) if isinstance(value, float) else value


# --------------------------------------------------------------------------------------------------- engine


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached."""


#: Dask configuration of the LocalCluster's worker processes. Dask's statistical profiler samples every
#: worker thread's stack every 10 ms; a sweep task spends its time blocked on its runner process's pipe,
#: so the samples say nothing, and on 2 cores they cost: per worker 0.8 s of CPU in a 10 s sweep of
#: 64 runs with the profiler, 0.47 s without (benchmarks/sweep_scaling.py, docs/benchmarks.md).
LOCAL_WORKER_CONFIG = {"distributed": {"worker": {"profile": {"enabled": False}}}}


def connect(scheduler: str | None, workers: int | None, connect_timeout: float = 10.0):
    """A Dask client: on the scheduler at ``scheduler``, or on a new LocalCluster of ``workers`` processes.

    Returns
    -------
    (client, cluster)
        ``cluster`` is None for an existing scheduler.

    Raises
    ------
    SchedulerError
        When the scheduler does not answer within ``connect_timeout`` seconds.
    """
    import dask.config
    from distributed import Client, LocalCluster

    # Dask's own INFO messages (scheduler and worker start, connections) are not the sweep's news.
    logging.getLogger("distributed").setLevel(max(logging.WARNING, logging.getLogger().getEffectiveLevel()))
    if scheduler:
        try:
            return Client(scheduler, timeout=connect_timeout), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"--scheduler {scheduler}: cannot connect within {connect_timeout:g} s "
                                 f"({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    n = workers or os.cpu_count() or 1
    # Everything listens on 127.0.0.1; the scheduler's HTTP endpoints take a free port (not 8787, which
    # another cluster on the machine may hold).
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                           config=dask.config.merge(dask.config.config, LOCAL_WORKER_CONFIG))  # Nanny merges shallowly
    return Client(cluster), cluster


def run_sweep(job: Job, points: Callable[[], Iterable[Point]], out_dir: Path | str, scheduler: str | None = None,
              workers: int | None = None, fmu_dir: Path | str | None = None, progress: bool | None = None,
              window: int | None = None, connect_timeout: float = 10.0, description: dict | None = None,
              on_row: Callable[[dict], None] | None = None) -> Summary:
    """Run every point not yet in ``out_dir`` on Dask and stream the rows to disk.

    Parameters
    ----------
    job : Job
        What the runs share.
    points : callable
        Returns a fresh iterator over the points (called twice: to count, then to submit).
    out_dir : path
        Results folder (see :class:`ResultStore`).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); default a LocalCluster.
    workers : int, optional
        LocalCluster worker processes (default one per core).
    fmu_dir : path, optional
        Where the FMUs are built on this machine before they are shipped (``fmu`` mode; default a temporary folder).
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal).
    window : int, optional
        Tasks in flight at most (default four per worker thread).
    connect_timeout : float
        Seconds to wait for the scheduler.
    description : dict, optional
        Written into ``sweep.json``.
    on_row : callable, optional
        Called with every new row.

    Returns
    -------
    Summary

    Raises
    ------
    SpecError
        When ``out_dir`` holds another spec's results.
    SchedulerError
        When the scheduler cannot be reached (nothing is written then).
    """
    start = time.perf_counter()
    store = ResultStore(Path(out_dir), job)
    store.check()
    done = store.done()
    total = 0
    todo_ids: set[str] = set()           # a point given twice (same run id) runs once
    for point in points():
        total += 1
        if point.run_id not in done:
            todo_ids.add(point.run_id)
    pending = len(todo_ids)
    counts = {"ok": 0, "error": 0, "timeout": 0, "lost": 0, "success": 0}
    if pending == 0:
        if store.parts.exists():
            store.consolidate()
        return Summary(total, total, 0, counts, time.perf_counter() - start, store.out_dir, store.parquet_path,
                       store.csv_path)
    client, cluster = connect(scheduler, workers, connect_timeout)
    tmp_fmus = None
    try:
        if job.mode == "fmu" and fmu_dir is None:
            tmp_fmus = tempfile.mkdtemp(prefix="pendubot_sweep_fmus_")
        bundle = make_bundle(job, Path(fmu_dir or tmp_fmus) if job.mode == "fmu" else None)
        store.open({**(description or {}), "points": total, "mode": job.mode})
        remote_bundle = client.scatter(bundle, broadcast=True, hash=False)
        threads = sum(client.nthreads().values()) or 1
        window = window or 4 * threads
        tasks = _drive(client, job, store, remote_bundle, points, todo_ids, window, threads, progress, counts, on_row)
    finally:
        store.flush()
        client.close()
        if cluster is not None:
            cluster.close()
        if tmp_fmus:
            shutil.rmtree(tmp_fmus, ignore_errors=True)
    store.consolidate()
    return Summary(total, total - pending, pending, counts, time.perf_counter() - start, store.out_dir,
                   store.parquet_path, store.csv_path, tasks)


def batch_size(remaining: int, threads: int, run_seconds: float | None) -> int:
    """Runs per Dask task: one until runs have been timed, then as many as fill :data:`TASK_SECONDS`,
    at most :data:`MAX_BATCH` and at most ``remaining / (4 threads)`` (rounded up), so that batches
    shrink to single runs towards the end and no worker waits on another's last long batch.

    Examples
    --------
    >>> batch_size(64, 2, None), batch_size(64, 2, 0.25), batch_size(6, 2, 0.25), batch_size(64, 2, 30.0)
    (1, 4, 1, 1)
    """
    if run_seconds is None or not run_seconds > 0:
        return 1
    return max(1, min(MAX_BATCH, int(TASK_SECONDS / run_seconds), -(-remaining // (4 * threads))))


def _drive(client, job: Job, store: ResultStore, remote_bundle, points, todo_ids: set[str], window: int,
           threads: int, progress, counts: dict, on_row) -> int:
    """Submit with at most ``window`` tasks in flight (each one run or a batch of short runs,
    :func:`batch_size`); write each row as its task completes. Returns the number of tasks."""
    from distributed import as_completed

    if progress is None:
        progress = sys.stderr.isatty()
    from tqdm import tqdm

    bar = tqdm(total=len(todo_ids), unit="run", disable=not progress, file=sys.stderr, mininterval=0.5)
    index_of: dict[str, list[tuple[int, Point, int]]] = {}
    recent: deque[float] = deque(maxlen=16)        # the last runs' own times (s), for the batch size

    def pending():                     # discards each id it yields: len(todo_ids) is what remains to submit
        for i, point in enumerate(points()):
            if point.run_id in todo_ids:
                todo_ids.discard(point.run_id)
                yield i, point

    todo = pending()
    ac = as_completed()
    submitted = 0

    def submit_next() -> bool:
        nonlocal submitted
        size = batch_size(len(todo_ids), threads, statistics.median(recent) if recent else None)
        batch, tasks = [], []
        for i, point in itertools.islice(todo, size):
            seed = job.run_seed(point)
            overrides = point.overrides
            for k, fld in enumerate(job.seed_fields):
                overrides = set_field(overrides, fld, seed + k)
            batch.append((i, point, seed))
            tasks.append({"base": point.base, "overrides": overrides, "mode": job.mode, "metrics": job.metrics,
                          "criteria": job.criteria.__dict__, "log": job.logs, "timeout": job.timeout})
        if not batch:
            return False
        future = client.submit(execute, remote_bundle, tasks, key=f"pendubot-run-{batch[0][1].run_id}", pure=False,
                               retries=0)
        index_of[future.key] = batch
        ac.add(future)
        submitted += 1
        return True

    for _ in range(window):
        if not submit_next():
            break
    try:
        for future in ac:
            batch = index_of.pop(future.key)
            try:
                results = future.result()
            except Exception as exc:         # the task itself failed (worker lost, ...): an error row per run
                results = [{"status": "error", "message": f"{type(exc).__name__}: {exc}", "metrics": {},
                            "log": None, "wall_time": math.nan}] * len(batch)
            future.release()
            for (i, point, seed), result in zip(batch, results):
                row = {"run_id": point.run_id, "index": i, "replicate": point.replicate, "seed": seed,
                       **point.params, "status": result["status"], "message": str(result["message"])[:2000],
                       **result["metrics"], "wall_time": result.get("wall_time", math.nan),
                       "spec_hash": job.spec_hash, "log": None}
                counts[result["status"]] = counts.get(result["status"], 0) + 1
                counts["lost"] += bool(result["metrics"].get("lost"))
                counts["success"] += bool(result["metrics"].get("success"))
                if result["status"] == "ok":
                    recent.append(row["wall_time"])
                store.add(row, result.get("log"))
                if on_row is not None:
                    on_row(row)
            bar.update(len(batch))
            submit_next()
    finally:
        bar.close()
    return submitted


def read_results(out_dir: Path | str):
    """The results of a sweep folder as a pyarrow Table (from ``results.parquet``)."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out_dir) / "results.parquet")
