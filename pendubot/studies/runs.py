"""Runs of derived scenarios through the public API, cached by their overrides.

A derived scenario is a TOML file that ``extends`` a shipped one and overrides some of
its fields (:func:`cosim.scenario.merge`: tables key by key, other values replace). It is
written into the study's work folder, loaded with :func:`cosim.scenario.load_scenario` and run
with :func:`cosim.master.run`.
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim import graph
from cosim.master import run
from cosim.results import read_csv
from cosim.scenario import load_scenario, merge

from ..scenarios import shipped

log = logging.getLogger(__name__)

__all__ = ["SCENARIO_DIR", "Outcome", "Runner", "StudyRun", "derived_toml", "merge", "toml_value"]

#: The shipped scenarios' folder (derived scenarios extend its files by absolute path).
SCENARIO_DIR = Path(str(shipped()))


def toml_value(value: Any) -> str:
    """``value`` (bool, int, float, str, list or dict of those) as a TOML value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write the non-finite value {value!r} to TOML")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def derived_toml(base: Path, name: str, overrides: dict) -> str:
    """TOML text of a scenario that extends ``base`` with ``overrides``.

    ``overrides`` is the nested dict merged onto the base's data; ``nodes.<n>`` tables
    become ``[nodes.<n>]`` sections whose ``parameters`` are inline tables.
    """
    lines = [f"extends = {toml_value(Path(base).resolve().as_posix())}", f"name = {toml_value(name)}"]
    nodes = {}
    for key, value in overrides.items():
        if key == "nodes":
            nodes = value
        else:
            lines.append(f"{key} = {toml_value(value)}")
    for node, spec in nodes.items():
        lines.append(f"\n[nodes.{node}]")
        lines.extend(f"{k} = {toml_value(v)}" for k, v in spec.items())
    return "\n".join(lines) + "\n"


@dataclass
class StudyRun:
    """One run of a study: its :class:`cosim.graph.Outcome`, where it stopped, its columns and files."""

    name: str
    outcome: graph.Outcome
    #: Time (s) of the last recorded row (0 without rows).
    t_end: float
    data: dict[str, np.ndarray] = field(repr=False)
    csv_path: Path
    scenario_path: Path
    wall_time: float

    @property
    def ok(self) -> bool:
        """True when the run completed."""
        return self.outcome.ok

    @property
    def message(self) -> str:
        """``completed``, or why the run stopped early."""
        return self.outcome.message

    def column(self, name: str) -> np.ndarray:
        """A recorded column."""
        return self.data[name]

    def window(self, name: str, start: float, stop: float = math.inf) -> np.ndarray:
        """Column values with ``start <= time < stop``."""
        t = self.data["time"]
        return self.data[name][(t >= start) & (t < stop)]


#: :class:`StudyRun` under the name :mod:`pendubot.studies.claims` imports (with :func:`merge`).
Outcome = StudyRun


class Runner:
    """Runs derived scenarios in ``work_dir`` and caches them by (base, overrides).

    Parameters
    ----------
    work_dir : Path
        Folder of the derived scenario files and result CSVs.
    mode : {"inprocess", "fmu"}
        Passed to :func:`cosim.master.run`.
    fmu_dir : Path
        Built FMUs (``fmu`` mode).
    """

    def __init__(self, work_dir: Path, mode: str = "inprocess", fmu_dir: Path | str = "fmus"):
        self.work_dir = Path(work_dir)
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.mode = mode
        self.fmu_dir = Path(fmu_dir)
        self.cache: dict[str, StudyRun] = {}
        self.runs = 0
        self.sim_seconds = 0.0
        self.wall_seconds = 0.0

    def run(self, base: str | Path, overrides: dict | None = None, label: str = "") -> StudyRun:
        """Run ``base`` (a path, or the stem of a shipped scenario) with ``overrides``."""
        base_path = Path(base) if Path(base).suffix else SCENARIO_DIR / f"{base}.toml"
        overrides = overrides or {}
        key = json.dumps([base_path.as_posix(), overrides], sort_keys=True)
        if key in self.cache:
            return self.cache[key]
        digest = hashlib.sha1(key.encode()).hexdigest()[:10]
        name = f"{label or base_path.stem}_{digest}"
        path = self.work_dir / f"{name}.toml"
        path.write_text(derived_toml(base_path, name, overrides), encoding="utf-8")
        scenario = load_scenario(path)
        start = time.perf_counter()
        result = run(scenario, self.mode, self.work_dir, self.fmu_dir, plot=False, progress=False)
        wall = time.perf_counter() - start
        data = read_csv(result.csv_path)
        t_end = float(data["time"][-1]) if len(data["time"]) else 0.0
        outcome = StudyRun(name, result, t_end, data, result.csv_path, path, wall)
        self.cache[key] = outcome
        self.runs += 1
        self.sim_seconds += t_end
        self.wall_seconds += wall
        log.info("%s: %s (%.1f s simulated in %.2f s)", name, result.message, t_end, wall)
        return outcome
