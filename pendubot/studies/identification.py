"""Plant identification from logs: the column mapping, the fit over several logs, the re-simulation.

Column mapping (the same for a simulation result CSV and a HIL log, docs/identification.md):

* ``time``: the sample times, 5 ms apart;
* ``<node>.phi_meas``, ``<node>.psi_meas``: the angles decoded from the encoders, in [-pi, pi)
  (the plant's outputs in simulation; on the rig the rig node's, the decoded TELEMETRY counts);
* ``<node>.u_applied``: the voltage that reached the motor over the 5 ms before the row's time
  (the plant's after saturation and DAC; on the rig the DAC code the TELEMETRY echoes).

``<node>`` is the one node that has all three columns. In a HIL log (it has the column
``hil.command_v``) the rig node's ``phi``, ``psi`` are the same decoded angles, and are used when
the scenario did not record ``phi_meas``, ``psi_meas``; in a simulation CSV they are the plant's
true state and are not used. Rows before ``start`` are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.results import read_result
from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.identification import NAMES, Fit, IdentificationError, Samples, check_fixed, differentiate, fit, nrmse, resimulate

#: The columns read from a log, by suffix.
COLUMNS = ("phi_meas", "psi_meas", "u_applied")
#: A HIL log's rig node: ``phi``, ``psi`` are the decoded encoder angles too.
HIL_COLUMNS = ("phi", "psi", "u_applied")
#: The column that marks a HIL log (cosim.hil.master.HIL_COLUMNS).
HIL_MARKER = "hil.command_v"


class LogError(ValueError):
    """A log cannot be used (the message names the file and what is wrong)."""


@dataclass(frozen=True)
class Log:
    """One log's raw columns after ``start`` (arrays of shape (N,)) and where they came from."""

    path: Path
    node: str
    t: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    u_before: np.ndarray


def read_log(path: Path | str, start: float = 0.0, min_rows: int = 200) -> Log:
    """The columns of :data:`COLUMNS` of one log from ``start`` on.

    Raises
    ------
    LogError
        When the file cannot be read, lacks a column, is not sampled every 5 ms, holds non-finite
        values or has fewer than ``min_rows`` rows after ``start``.
    """
    path = Path(path)
    data = read_result(path, LogError)
    if "time" not in data:
        raise LogError(f"{path}: no column 'time'")
    nodes = sorted({c.split(".", 1)[0] for c in data if "." in c})
    columns = COLUMNS
    complete = [n for n in nodes if all(f"{n}.{c}" in data for c in columns)]
    if not complete and HIL_MARKER in data:
        columns = HIL_COLUMNS
        complete = [n for n in nodes if all(f"{n}.{c}" in data for c in columns)]
    if not complete:
        near = max(nodes, key=lambda n: sum(f"{n}.{c}" in data for c in COLUMNS), default=None)
        missing = [f"{near}.{c}" if near else f"*.{c}" for c in COLUMNS if not near or f"{near}.{c}" not in data]
        raise LogError(
            f"{path}: no column {', '.join(missing)} (identification needs <node>.phi_meas, "
            f"<node>.psi_meas and <node>.u_applied of one node)"
        )
    node = complete[0]
    keep = data["time"] >= start - 1e-9
    t = data["time"][keep]
    cols = [data[f"{node}.{c}"][keep] for c in columns]
    if len(t) < min_rows:
        raise LogError(
            f"{path}: only {len(t)} rows from t = {start:g} s: identification needs at least {min_rows} ({min_rows * BASE_STEP:g} s)"
        )
    for name, column in zip(("time",) + tuple(f"{node}.{c}" for c in columns), [t] + cols):
        if not np.all(np.isfinite(column)):
            raise LogError(f"{path}: column '{name}' has non-finite values")
    steps = np.diff(t)
    if np.any(np.abs(steps - BASE_STEP) > 1e-9):
        i = int(np.argmax(np.abs(steps - BASE_STEP) > 1e-9))
        raise LogError(f"{path}: rows must be {BASE_STEP * 1000:g} ms apart (t = {t[i]:g} s to {t[i + 1]:g} s)")
    return Log(path, node, t, cols[0], cols[1], cols[2])


@dataclass(frozen=True)
class Validation:
    """One log re-simulated through the identified plant: NRMSE of phi and psi, and the traces (unwrapped, rad)."""

    log: Log
    nrmse_phi: float
    nrmse_psi: float
    phi_meas: np.ndarray
    psi_meas: np.ndarray
    phi_sim: np.ndarray
    psi_sim: np.ndarray


def identify(
    paths, fixed: dict, start: float = 0.0, window: int = 21, v_min: float = 0.05, horizon: float = 5.0
) -> tuple[Fit, list[Validation]]:
    """Read the logs, fit eq. 2.1 (:func:`pendubot_fmu.identification.fit`), re-simulate each log.

    Parameters
    ----------
    paths : sequence of path
        Simulation CSVs or HIL logs.
    fixed : dict of str to float
        Parameters held at a value (the scale).
    start : float
        Rows before this time are dropped (s).
    window : int
        Savitzky-Golay window (odd number of samples).
    v_min : float
        Smallest speed of a row used (rad/s).
    horizon : float
        The re-simulation restarts from the log's (filtered) state every ``horizon`` seconds; 0: one
        free run over the whole log. An excitation that turns the pendulum over is chaotic: a free run
        drifts away from the log after some seconds even with nearly exact parameters.

    Raises
    ------
    LogError, IdentificationError
        With one line naming the file, option or parameter at fault.
    """
    if not (math.isfinite(horizon) and horizon >= 0.0):
        raise IdentificationError(f"--horizon: must be a time >= 0 in s (got {horizon})")
    if window < 7 or window % 2 == 0:
        raise IdentificationError(f"--window: must be an odd number of samples >= 7 (got {window})")
    check_fixed(fixed)
    logs = [read_log(p, start, min_rows=max(200, 3 * window)) for p in paths]
    samples: list[Samples] = [differentiate(lg.t, lg.phi, lg.psi, lg.u_before, window) for lg in logs]
    result = fit(samples, fixed, v_min, window // 2)
    bad = [n for n in ("J1", "J2", "J", "g1", "g2", "b") if not result.values[n] > 0.0]
    if bad:
        raise IdentificationError(
            f"the estimate of {', '.join(bad)} is not positive: the logs do not excite the "
            f"arm and the pendulum enough (docs/identification.md, experiments)"
        )
    if result.values["J1"] * result.values["J2"] <= result.values["J"] ** 2:
        raise IdentificationError(
            "the estimated mass matrix is not positive definite (J1 J2 <= J^2): the logs do not separate the inertias"
        )
    checks = []
    step = round(horizon / BASE_STEP) if horizon > 0 else 0
    for lg, smp in zip(logs, samples):
        phi_m, psi_m = np.unwrap(lg.phi), np.unwrap(lg.psi)
        n = len(smp.t)
        phi_sim, psi_sim = np.empty(n), np.empty(n)
        for a in range(0, n, step or n):
            b = min(a + (step or n), n)
            x0 = (float(smp.phi[a]), float(smp.phid[a]), float(smp.psi[a]), float(smp.psid[a]))
            phi_s, psi_s = resimulate(result.values, lg.u_before[a:b], x0)
            phi_sim[a:b] = phi_s + (phi_m[a] - phi_s[0])
            psi_sim[a:b] = psi_s + (psi_m[a] - psi_s[0])
        phi_m, psi_m = phi_m[:n], psi_m[:n]
        checks.append(Validation(lg, nrmse(phi_m, phi_sim), nrmse(psi_m, psi_sim), phi_m, psi_m, phi_sim, psi_sim))
    return result, checks


def fragment(result: Fit, sources, extends: str | None = None) -> str:
    """The TOML text of the identified parameters for a scenario's controller nodes.

    ``[nodes.inner.parameters]`` gets the model and the arm friction (eq. 2.2 compensates the
    identified ``b1``, ``c1``), ``[nodes.outer.parameters]`` the model; ``c2`` (which no
    controller uses) is a comment. With ``extends`` the text is a complete derived scenario.
    """
    model = ("J1", "J2", "J", "g1", "g2", "b")
    v = {n: max(result.values[n], 0.0) for n in NAMES}
    lines = [
        f"# pendubot identify {' '.join(str(s) for s in sources)}",
        f"# fixed: {', '.join(f'{k} = {val!r}' for k, val in result.fixed.items())}; condition number {result.condition:.3g}",
        f"# c2 = {v['c2']!r} N.m (pendulum Coulomb friction, not used by the controllers)",
    ]
    if extends is not None:
        lines.append(f"extends = {_toml_string(extends)}")
    lines.append("")
    lines.append("[nodes.inner.parameters]")
    lines += [f"{n} = {v[n]!r}" for n in model + ("b1", "c1")]
    lines.append("")
    lines.append("[nodes.outer.parameters]")
    lines += [f"{n} = {v[n]!r}" for n in model]
    return "\n".join(lines) + "\n"


def _toml_string(text: str) -> str:
    import json

    return json.dumps(text)


def plot(checks: list[Validation], png_path: Path) -> None:
    """Measured against re-simulated angles, one row of axes per log."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(checks), 1, figsize=(9, 3.2 * len(checks)), squeeze=False)
    for ax, c in zip(axes[:, 0], checks):
        t = c.log.t[: len(c.phi_meas)]
        ax.plot(t, c.phi_meas, label="phi measured", linewidth=1.0)
        ax.plot(t, c.phi_sim, "--", label=f"phi re-simulated (NRMSE {c.nrmse_phi:.3f})", linewidth=1.0)
        ax.plot(t, c.psi_meas, label="psi measured", linewidth=1.0)
        ax.plot(t, c.psi_sim, "--", label=f"psi re-simulated (NRMSE {c.nrmse_psi:.3f})", linewidth=1.0)
        ax.set_title(str(c.log.path.name))
        ax.set_ylabel("angle (unwrapped) [rad]")
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    tmp = Path(png_path).with_suffix(".part.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(png_path)


def parse_fix(items) -> dict:
    """``{"NAME": value}`` from ``NAME=VALUE`` strings; raises :class:`IdentificationError` naming the bad item."""
    fixed = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep:
            raise IdentificationError(f"--fix {item}: expected NAME=VALUE")
        if name not in NAMES:
            raise IdentificationError(f"--fix {name}: unknown parameter (known: {', '.join(NAMES)})")
        try:
            value = float(text)
        except ValueError:
            raise IdentificationError(f"--fix {name}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise IdentificationError(f"--fix {name}: must be finite (got {text!r})")
        fixed[name] = value
    return fixed
