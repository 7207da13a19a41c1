"""Runs of derived scenarios through the public API, cached by their overrides.

A derived scenario is a TOML file that ``extends`` a shipped one and overrides some of
its fields (:func:`cosim.scenario.merge`: tables key by key, other values replace). It is written into the study's work folder, loaded with
:func:`cosim.scenario.load_scenario` and run with :func:`cosim.master.run`: one run at a time
in this process (:meth:`Runner.run`), or many at once on the Dask cluster of the sweep engine
(:meth:`Runner.run_many`, :func:`pendubot.studies.sweep.run_sweep` with the runs' logs kept).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim import graph
from cosim.master import run
from cosim.results import read_csv
from cosim.scenario import load_scenario, merge
from pendubot_fmu.blocks import TICKS_PER_SECOND

from ..scenarios import shipped
from .sweep import Job, Point, run_sweep
from .sweep_results import read_results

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
    scheduler : str, optional
        Address of the Dask scheduler :meth:`run_many` submits to; without one it runs them here, one by one.
    """

    def __init__(self, work_dir: Path, mode: str = "inprocess", fmu_dir: Path | str = "fmus", scheduler: str | None = None):
        self.work_dir = Path(work_dir)
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self.mode = mode
        self.fmu_dir = Path(fmu_dir)
        self.scheduler = scheduler
        self.batches = 0
        self.cache: dict[str, StudyRun] = {}
        self.runs = 0
        self.sim_seconds = 0.0
        self.wall_seconds = 0.0

    @staticmethod
    def _key(base: str | Path, overrides: dict | None) -> tuple[Path, dict, str]:
        base_path = Path(base) if Path(base).suffix else SCENARIO_DIR / f"{base}.toml"
        overrides = overrides or {}
        return base_path, overrides, json.dumps([base_path.as_posix(), overrides], sort_keys=True)

    def _derived(self, base_path: Path, overrides: dict, key: str, label: str) -> tuple[str, Path]:
        """The derived scenario's name and file (written into the work folder)."""
        name = f"{label or base_path.stem}_{hashlib.sha1(key.encode()).hexdigest()[:10]}"
        path = self.work_dir / f"{name}.toml"
        path.write_text(derived_toml(base_path, name, overrides), encoding="utf-8")
        return name, path

    def run(self, base: str | Path, overrides: dict | None = None, label: str = "") -> Outcome:
        """Run ``base`` (a path, or the stem of a shipped scenario) with ``overrides``."""
        base_path, overrides, key = self._key(base, overrides)
        if key in self.cache:
            return self.cache[key]
        name, path = self._derived(base_path, overrides, key, label)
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

    def run_many(self, items: Sequence[tuple[str | Path, dict | None, str, tuple[str, ...] | None]]) -> list[Outcome]:
        """Run every ``(base, overrides, label, columns)`` of ``items`` (cached like :meth:`run`), in parallel on Dask.

        The runs not in the cache go to the scheduler as one sweep of the project's engine
        (:func:`pendubot.studies.sweep.run_sweep`, each run in a worker's supervised runner process,
        its CSV log returned); without a scheduler they run here one by one.

        Parameters
        ----------
        items : list of (str or Path, dict or None, str, tuple of str or None)
            Base scenario, overrides, label of each run, and the recorded columns (besides ``time``) to keep
            of it in memory when it is new (None: all; a run run here keeps all).

        Returns
        -------
        list of Outcome
            In the order of ``items``.

        A run that the cluster reports as an error or a timeout (a node's error, not a loss of control)
        is run again here, so that its outcome is :meth:`run`'s (``ok`` False with the rows before the stop).
        """
        keyed = [(*self._key(base, overrides), label, columns) for base, overrides, label, columns in items]
        todo: dict[str, tuple[Path, dict, str, tuple[str, ...] | None]] = {}
        for base_path, overrides, key, label, columns in keyed:
            if key in todo and columns is None:  # another item wants every column of this run
                todo[key] = (base_path, overrides, label, None)
            elif key not in self.cache:
                todo.setdefault(key, (base_path, overrides, label, columns))
        if todo and self.scheduler is None:
            for base_path, overrides, label, _ in todo.values():
                self.run(base_path, overrides, label)
        elif todo:
            self._sweep(todo)
        return [self.cache[key] for _, _, key, _, _ in keyed]

    def _sweep(self, todo: dict[str, tuple[Path, dict, str, tuple[str, ...] | None]]) -> None:
        bases = {p.as_posix(): f"b{i}" for i, p in enumerate(dict.fromkeys(p for p, _, _, _ in todo.values()))}
        points = {key: Point({}, overrides, bases[p.as_posix()]) for key, (p, overrides, _, _) in todo.items()}
        job = Job(
            scenarios={b: Path(p) for p, b in bases.items()},
            mode=self.mode,
            metrics=["lost"],
            param_types={},
            spec_hash=hashlib.sha1("\n".join(sorted(todo)).encode()).hexdigest()[:16],
            logs=True,
        )
        out = self.work_dir / f"batch-{self.batches:05d}"
        self.batches += 1
        run_sweep(job, lambda: iter(points.values()), out, scheduler=self.scheduler, fmu_dir=self.fmu_dir, progress=False)
        rows = {r["run_id"]: r for r in read_results(out).to_pylist()}
        for key, (base_path, overrides, label, columns) in todo.items():
            row = rows[points[key].run_id]
            if row["status"] != "ok":  # a node's error, not a loss of control: its rows come from a run here
                log.warning("%s: %s on the cluster (%s); run again in this process", label, row["status"], row["message"])
                self.run(base_path, overrides, label)
                continue
            name, path = self._derived(base_path, overrides, key, label)
            csv_path = out / row["log"]
            data = read_csv(csv_path)
            if columns is not None:
                data = {k: v for k, v in data.items() if k == "time" or k in columns}
                csv_path.unlink()
            t_end = float(data["time"][-1]) if len(data["time"]) else 0.0
            stop = graph.Stop.LOSS_OF_CONTROL if row["lost"] else graph.Stop.COMPLETED
            outcome = graph.Outcome(round(t_end * TICKS_PER_SECOND), stop, row["message"])
            self.cache[key] = StudyRun(name, outcome, t_end, data, csv_path, path, row["wall_time"])
            self.runs += 1
            self.sim_seconds += t_end
            self.wall_seconds += row["wall_time"]
            log.info("%s: %s (%.1f s simulated in %.2f s)", name, row["message"], t_end, row["wall_time"])
