"""``<name>.summary.json``: what a run was (scenario, versions), what it gave (metrics) and the CSV's units.

The CSV stays a plain file with one header line; everything about it that is not a value is here:

* ``scenario``: the file, the name, the description and the duration, every node with its FMU,
  period, delay and *all* its parameters (defaults resolved; an external FMU's as set), the
  connections, the disturbances (each its ``kind`` and its ``breakpoints``, ``[time_s, value]``
  pairs of the piecewise-constant signal), recorded variables and limits;
* ``versions``: Python, the project and each of its run-time dependencies (``importlib.metadata``);
* ``columns``: the unit of every CSV column (SI, ``""`` for dimensionless);
* ``metrics``: ``max_abs_phi`` and ``max_abs_psi`` (rad, of the plant's true angles wrapped to
  [-pi, pi)), ``settling_time_s`` (the first time from which ``|phi|`` stays within
  ``SETTLING_BAND`` rad to the end of a completed run), ``rms_voltage`` (V, of the voltage
  reaching the motor) and, for scenarios with a swing-up, ``caught`` (the supervisor ends in its
  balancing state 6, or without a supervisor the pendulum ends within ``CATCH_BAND`` of upright).
  A metric whose column was not recorded is ``null``.
"""

from __future__ import annotations

import importlib.metadata
import math
import platform
import re
from pathlib import Path
from typing import Any

import numpy as np

from pendubot_fmu.blocks import tick_time
from pendubot_fmu.model import wrap

from .results import read_csv
from .scenario import Scenario

#: Band of the settling time: 0.02 rad is about 52 counts of the 14-bit encoder, well above its
#: 0.38 mrad resolution and the filter's noise, and below the 0.05-0.1 rad touches of the scenarios.
SETTLING_BAND = 0.02
#: A swing-up without a supervisor counts as caught when |phi| ends below this (rad), the supervisor's
#: own catch condition |phi| < pi/4 (report Fig. 4.2, event 6).
CATCH_BAND = math.pi / 4
#: The supervisor's balancing state (report Fig. 4.2).
BALANCE_STATE = 6
PROJECT = "pendubot-fmu"
_SWINGUPS = ("iofl_swingup", "simple_swingup", "supervisor")


def versions() -> dict[str, str | None]:
    """Versions of Python, the project and each run-time dependency (``None`` when not installed)."""
    found: dict[str, str | None] = {"python": platform.python_version()}
    try:
        found[PROJECT] = importlib.metadata.version(PROJECT)
        requires = importlib.metadata.requires(PROJECT) or []
    except importlib.metadata.PackageNotFoundError:
        found[PROJECT] = None
        requires = []
    for requirement in requires:
        if "extra ==" in requirement:
            continue
        name = re.split(r"[^A-Za-z0-9_.-]", requirement, maxsplit=1)[0]
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = None
    return found


def column_units(scenario: Scenario) -> dict[str, str]:
    """The unit of every CSV column, in column order."""
    units = {"time": "s"}
    for port in scenario.record:
        cls = scenario.nodes[port.node].block_class
        var = next(v for v in cls.outputs if v.name == port.variable)
        units[str(port)] = var.unit
    return units


def scenario_record(scenario: Scenario) -> dict[str, Any]:
    """The scenario as data: every node with all its parameters, the graph, the signals and limits."""
    nodes = {}
    for name, node in scenario.nodes.items():
        nodes[name] = {
            "fmu": node.fmu,
            "period_s": node.period,
            "delay": node.delay,
            "parameters": dict(node.parameters)
            if node.source is not None  # an external FMU
            else node.block_class.resolve_parameters(node.all_parameters()),
        }
    disturbances = [
        {"to": str(d.to), "kind": d.kind, "breakpoints": [[tick_time(tick), value] for tick, value in d.breakpoints]}
        for d in scenario.disturbances
    ]
    return {
        "path": str(scenario.path),
        "name": scenario.name,
        "description": scenario.description,
        "duration_s": scenario.duration,
        "nodes": nodes,
        "connections": [[str(a), str(b)] for a, b in scenario.connections],
        "disturbances": disturbances,
        "record": [str(p) for p in scenario.record],
        "limits": {str(p): bound for p, bound in scenario.limits.items()},
    }


def settling_time(t: np.ndarray, phi: np.ndarray, band: float) -> float | None:
    """The earliest time from which ``|phi|`` (wrapped to [-pi, pi)) stays within ``band`` to the end.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s).
    phi : ndarray, shape (n,)
        Pendulum angle (rad) at ``t``.
    band : float
        Bound on ``|phi|`` (rad).

    Returns
    -------
    float or None
        ``t[0]`` when every sample is within the band, None when the last one is not (or there is none).
    """
    outside = np.flatnonzero(np.abs(wrap(phi)) > band)
    if not outside.size:
        return float(t[0]) if len(t) else None
    if outside[-1] + 1 < len(t):
        return float(t[outside[-1] + 1])
    return None


def metrics(scenario: Scenario, csv_path: Path, completed: bool) -> dict[str, Any]:
    """Metrics of a run from its CSV (see the module docstring)."""
    plant = scenario.plant
    try:
        data = read_csv(csv_path)
    except (OSError, ValueError):
        data = {}
    if not data or not len(data.get("time", ())):
        return {"max_abs_phi": None, "max_abs_psi": None, "settling_time_s": None, "rms_voltage": None, "caught": None}
    t = data["time"]

    def column(variable):
        return data.get(f"{plant}.{variable}") if plant else None

    phi, psi = column("phi"), column("psi")
    voltage = column("u_applied")
    if voltage is None:
        source = next((str(src) for src, dst in scenario.connections if dst.node == plant and dst.variable == "u"), None)
        voltage = data.get(source) if source else None
    result: dict[str, Any] = {
        "max_abs_phi": float(np.max(np.abs(wrap(phi)))) if phi is not None else None,
        "max_abs_psi": float(np.max(np.abs(wrap(psi)))) if psi is not None else None,
        "settling_time_s": None,
        "rms_voltage": float(np.sqrt(np.mean(voltage**2))) if voltage is not None else None,
        "caught": None,
    }
    if phi is not None and completed:
        result["settling_time_s"] = settling_time(t, phi, SETTLING_BAND)
    if any(node.fmu in _SWINGUPS for node in scenario.nodes.values()):
        supervisor = next((n for n, node in scenario.nodes.items() if node.fmu == "supervisor"), None)
        state = data.get(f"{supervisor}.state") if supervisor else None
        if state is not None:
            result["caught"] = bool(completed and state[-1] == BALANCE_STATE)
        elif phi is not None:
            result["caught"] = bool(completed and abs(wrap(phi[-1:]))[0] < CATCH_BAND)
    return result


def build_summary(scenario: Scenario, result) -> dict[str, Any]:
    """The content of ``<name>.summary.json`` for the :class:`~cosim.master.RunResult` ``result``."""
    return {
        "scenario": scenario_record(scenario),
        "mode": result.mode,
        "ok": result.ok,
        "message": result.message,
        "simulated_s": tick_time(result.ticks),
        "rows": result.rows,
        "wall_time_s": round(result.wall_time, 4),
        "csv": str(result.csv_path),
        "png": str(result.png_path) if result.png_path else None,
        "columns": column_units(scenario),
        "metrics": metrics(scenario, result.csv_path, result.ok),
        "versions": versions(),
    }
