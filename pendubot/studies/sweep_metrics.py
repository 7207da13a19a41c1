"""Metrics of one run, computed from its recorded columns (docs/sweeps.md, "Metrics").

Every built-in metric is a function ``f(columns, scenario, outcome, criteria) -> float | bool``
of the result columns (``time`` and ``<node>.<variable>``, as :func:`cosim.results.read_csv`
returns them), the :class:`cosim.scenario.Scenario` that ran, the run's :class:`cosim.graph.Outcome` and
the :class:`Criteria` bands. Built-in metrics find the plant node (the node whose FMU is
``plant``) and use its recorded ``phi``, ``phid``, ``psi``, ``psid`` and
``u_applied``; a metric whose column is not recorded is NaN.

User metrics are named ``"module:function"`` in a sweep spec and are called as
``function(columns, scenario)``; they return a float.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cosim.graph import Outcome
from cosim.scenario import plant_names
from cosim.summary import settling_time
from pendubot_fmu.model import wrap


@dataclass(frozen=True)
class Criteria:
    """Bands of the ``success`` and ``settling_time`` metrics.

    Parameters
    ----------
    window : float
        Final window (s) over which ``success`` checks the bands.
    phi, phid, psid : float
        Bands on ``|phi|`` (rad), ``|phid|`` and ``|psid|`` (rad/s) over the final window
        (0.1 rad, 0.5 rad/s: the commented-out alternative ``epsilon`` of the leaderboard's
        robustness_v2 scripts, tighter than ``goal``).
    settle : float
        Band on ``|phi|`` (rad) of ``settling_time``.
    goal : (float, float, float, float)
        Bands of ``goal_success`` on the final state in the double_pendulum project's joint
        coordinates: shoulder ``psi`` and elbow ``phi - psi`` angles (rad, wrapped), their velocities
        ``psid`` and ``phid - psid`` (rad/s): the leaderboard's ``epsilon`` (robustness_v2).
    """

    window: float = 1.0
    phi: float = 0.1
    phid: float = 0.5
    psid: float = 0.5
    settle: float = 0.02
    goal: tuple[float, float, float, float] = (0.35, 0.35, 1.0, 1.0)


def plant_column(columns: dict[str, np.ndarray], scenario, variable: str) -> np.ndarray | None:
    """The recorded column ``<plant>.<variable>`` of the scenario's plant node, or None."""
    for name in plant_names(scenario.nodes):
        if f"{name}.{variable}" in columns:
            return columns[f"{name}.{variable}"]
    return None


def _max_abs(variable: str) -> Callable:
    def metric(columns, scenario, outcome, criteria):
        x = plant_column(columns, scenario, variable)
        return float(np.max(np.abs(x))) if x is not None and x.size else math.nan

    return metric


def _lost(columns, scenario, outcome, criteria) -> bool:
    return outcome.lost


def _t_lost(columns, scenario, outcome, criteria) -> float:
    return outcome.t_end if outcome.lost else math.nan


def _settling_time(columns, scenario, outcome, criteria) -> float:
    """Earliest time from which ``|phi|`` (wrapped) stays within ``criteria.settle`` to the end
    (:func:`cosim.summary.settling_time`; NaN if lost or never)."""
    phi = plant_column(columns, scenario, "phi")
    if outcome.lost or phi is None or not phi.size:
        return math.nan
    settled = settling_time(columns["time"], phi, criteria.settle)
    return math.nan if settled is None else settled


def _rms_u(columns, scenario, outcome, criteria) -> float:
    u = plant_column(columns, scenario, "u_applied")
    return float(np.sqrt(np.mean(u * u))) if u is not None and u.size else math.nan


def _time_at_u_limit(columns, scenario, outcome, criteria) -> float:
    """Time (s) with the applied voltage at the actuator limit (within 0.1 %: the DAC's top code is below it)."""
    u = plant_column(columns, scenario, "u_applied")
    if u is None or scenario.plant is None or u.size < 2:
        return math.nan
    plant = scenario.nodes[scenario.plant]
    u_max = plant.block_class.resolve_parameters(plant.all_parameters())["u_max"]
    dt = float(columns["time"][1] - columns["time"][0])
    return float(np.count_nonzero(np.abs(u) >= 0.999 * u_max) * dt)


def _success(columns, scenario, outcome, criteria) -> bool:
    """Not lost, and over the final window ``|phi|``, ``|phid|``, ``|psid|`` within their bands."""
    if outcome.lost:
        return False
    t = columns["time"]
    final = t >= t[-1] - criteria.window
    for variable, band in (("phi", criteria.phi), ("phid", criteria.phid), ("psid", criteria.psid)):
        x = plant_column(columns, scenario, variable)
        if x is None or not np.all(np.abs(x[final]) <= band):
            return False
    return True


def _goal_success(columns, scenario, outcome, criteria) -> bool:
    """Not lost, and the final state within ``criteria.goal`` of upright in the double_pendulum
    project's joint coordinates (its ``check_only_final_state``; angles wrapped, so a turn more counts)."""
    if outcome.lost:
        return False
    x = [plant_column(columns, scenario, v) for v in ("phi", "phid", "psi", "psid")]
    final = [float(c[-1]) for c in x if c is not None and c.size]
    if len(final) < len(x):
        return False
    phi, phid, psi, psid = final
    joints = (wrap(psi), wrap(phi - psi), psid, phid - psid)
    return all(abs(value) < band for value, band in zip(joints, criteria.goal))


#: Built-in metrics by name, with the Arrow type of their column.
BUILTIN: dict[str, tuple[Callable, str]] = {
    "lost": (_lost, "bool"),
    "t_lost": (_t_lost, "float64"),
    "max_abs_phi": (_max_abs("phi"), "float64"),
    "max_abs_psi": (_max_abs("psi"), "float64"),
    "settling_time": (_settling_time, "float64"),
    "rms_u": (_rms_u, "float64"),
    "time_at_u_limit": (_time_at_u_limit, "float64"),
    "success": (_success, "bool"),
    "goal_success": (_goal_success, "bool"),
}


def metric_column(name: str) -> str:
    """Column name of metric ``name`` (a user metric ``module:function`` gets the function's name)."""
    return name.rsplit(":", 1)[-1] if ":" in name else name


def metric_type(name: str) -> str:
    """Arrow type name of metric ``name``'s column."""
    return BUILTIN[name][1] if name in BUILTIN else "float64"


def resolve_user_metric(name: str) -> Callable:
    """Import the user metric ``module:function``.

    Raises
    ------
    ValueError
        When the module cannot be imported or has no such callable.
    """
    module_name, _, function = name.partition(":")
    if not module_name or not function:
        raise ValueError(f"expected 'module:function', got {name!r}")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:
        raise ValueError(f"cannot import module {module_name!r}: {exc}") from None
    func = getattr(module, function, None)
    if not callable(func):
        raise ValueError(f"module {module_name!r} has no function {function!r}")
    return func


def compute(names: list[str], columns: dict[str, np.ndarray], scenario, outcome: Outcome, criteria: Criteria) -> dict[str, float | bool]:
    """Every metric of ``names`` for one run, by column name.

    Raises
    ------
    ValueError
        When a user metric fails or returns something that is not a number; the message names it.
    """
    values: dict[str, float | bool] = {}
    for name in names:
        if name in BUILTIN:
            values[name] = BUILTIN[name][0](columns, scenario, outcome, criteria)
            continue
        func = resolve_user_metric(name)
        try:
            value = func(columns, scenario)
        except Exception as exc:
            raise ValueError(f"metric {name}: {type(exc).__name__}: {exc}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ValueError(f"metric {name}: returned {value!r}, expected a number")
        values[metric_column(name)] = float(value)
    return values
