"""Region of attraction: success over a grid of initial (phi, phid), per controller and (psi, psid) slice.

Every grid point is one run of the controller's scenario (controllers.toml) from
that initial state, without disturbance, for :data:`DURATION` s; it succeeds with
the ``success`` metric of :mod:`pendubot.studies.sweep_metrics` (not lost, balanced over
the final second). The heat maps show success per point; the boundary figure
overlays the 0.5 contour (the catch boundary) of each controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.scenario import merge

from .robustness import Config, study_job
from .sweep_spec import Job, Point

DURATION = 10.0
PARAM_TYPES = {"controller": "string", "h_sub": "float64", "phi0": "float64", "phid0": "float64", "psi0": "float64", "psid0": "float64"}


@dataclass(frozen=True)
class Grid:
    """The initial states: ``n_phi`` x ``n_phid`` points over ``[-phi_max, phi_max] x [-phid_max, phid_max]``
    for each (psi0, psid0) slice."""

    phi_max: float = 0.6
    phid_max: float = 3.0
    n_phi: int = 21
    n_phid: int = 21
    psi: tuple[float, ...] = (0.0,)
    psid: tuple[float, ...] = (0.0,)

    def phi_values(self) -> np.ndarray:
        """Initial pendulum angles (rad), shape (n_phi,)."""
        return np.round(np.linspace(-self.phi_max, self.phi_max, self.n_phi), 12)

    def phid_values(self) -> np.ndarray:
        """Initial pendulum velocities (rad/s), shape (n_phid,)."""
        return np.round(np.linspace(-self.phid_max, self.phid_max, self.n_phid), 12)


def points(configs: list[Config], grid: Grid) -> list[Point]:
    """One point per configuration, slice and initial (phi, phid)."""
    result = []
    for config in configs:
        base = merge(config.overrides, {"duration": DURATION, "disturbances": []})
        for psi0 in grid.psi:
            for psid0 in grid.psid:
                for phi0 in grid.phi_values():
                    for phid0 in grid.phid_values():
                        state = {"phi0": float(phi0), "phid0": float(phid0), "psi0": float(psi0), "psid0": float(psid0)}
                        overrides = merge(base, {"nodes": {"plant": {"parameters": state}}})
                        params = {"controller": config.controller, "h_sub": config.h_sub, **state}
                        result.append(Point(params, overrides, f"{config.controller}@{config.h_sub:g}"))
    return result


def job(configs: list[Config], grid: Grid, mode: str, timeout: float, fmu_kind: str = "python") -> Job:
    """The sweep job of the study.

    Raises
    ------
    RobustnessError
        With ``fmu_kind = "c"`` in ``fmu`` mode, for a configuration with a block that has no C twin.
    """
    return study_job(configs, [grid.__dict__], mode, fmu_kind, timeout, ["success", "lost", "max_abs_psi"], PARAM_TYPES, DURATION)


def success_maps(table, configs: list[Config], grid: Grid) -> dict[tuple, np.ndarray]:
    """``(controller, h_sub, psi0, psid0) -> success array of shape (n_phid, n_phi)`` (NaN where no row)."""
    phi, phid = list(grid.phi_values()), list(grid.phid_values())
    maps = {}
    for config in configs:
        for psi0 in grid.psi:
            for psid0 in grid.psid:
                maps[(config.controller, config.h_sub, psi0, psid0)] = np.full((len(phid), len(phi)), math.nan)
    for r in table.to_pylist():
        key = (r["controller"], r["h_sub"], r["psi0"], r["psid0"])
        if key in maps:
            ok = r["status"] == "ok" and bool(r["success"])
            maps[key][phid.index(r["phid0"]), phi.index(r["phi0"])] = float(ok)
    return maps


def plot(maps: dict, configs: list[Config], grid: Grid, out_dir: Path) -> list[Path]:
    """A heat map per configuration and slice, and per slice the catch boundaries of all configurations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phi, phid = grid.phi_values(), grid.phid_values()
    extent = (phi[0], phi[-1], phid[0], phid[-1])
    paths = []
    for (controller, h, psi0, psid0), values in maps.items():
        label = next(c.label for c in configs if c.controller == controller)
        fig, ax = plt.subplots(figsize=(5.0, 4.0))
        image = ax.imshow(values, origin="lower", extent=extent, aspect="auto", cmap="RdYlGn", vmin=0, vmax=1, interpolation="nearest")
        fig.colorbar(image, ax=ax, label="success")
        ax.set_xlabel("initial phi [rad]")
        ax.set_ylabel("initial phid [rad/s]")
        ax.set_title(f"{label}, h_sub = {h:g} s, psi0 = {psi0:g} rad, psid0 = {psid0:g} rad/s", fontsize=9)
        fig.tight_layout()
        path = out_dir / f"roa_{controller}_{h:g}_psi{psi0:g}_psid{psid0:g}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    for psi0 in grid.psi:
        for psid0 in grid.psid:
            fig, ax = plt.subplots(figsize=(5.5, 4.0))
            for i, config in enumerate(configs):
                values = maps[(config.controller, config.h_sub, psi0, psid0)]
                if np.all(np.isnan(values)) or np.nanmin(values) == np.nanmax(values):
                    continue
                ax.contour(phi, phid, values, levels=[0.5], colors=[f"C{i}"])
                ax.plot([], [], color=f"C{i}", label=f"{config.label} ({config.h_sub:g} s)")
            ax.set_xlabel("initial phi [rad]")
            ax.set_ylabel("initial phid [rad/s]")
            ax.set_title(f"Catch boundary, psi0 = {psi0:g} rad, psid0 = {psid0:g} rad/s", fontsize=9)
            ax.grid(True, alpha=0.4)
            ax.legend(fontsize=8)
            fig.tight_layout()
            path = out_dir / f"boundary_psi{psi0:g}_psid{psid0:g}.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            paths.append(path)
    return paths


def summary_markdown(maps: dict, configs: list[Config]) -> str:
    """Fraction of the grid each configuration catches, per slice, as a Markdown table."""
    lines = ["| Controller | h_sub [s] | psi0 [rad] | psid0 [rad/s] | caught [%] |", "|---|---|---|---|---|"]
    for (controller, h, psi0, psid0), values in maps.items():
        label = next(c.label for c in configs if c.controller == controller)
        lines.append(f"| {label} | {h:g} | {psi0:g} | {psid0:g} | {100 * np.nanmean(values):.1f} |")
    return "\n".join(lines)
