"""The report's chapter-6 and appendix-A figures: one shipped scenario each, plotted in the figure's layout.

Every figure of the report plots ``y = phi``, ``yref`` and ``psi`` against time in one
axes (Figs. 6.1-6.13, A.1-A.2); :func:`plot_figure` draws a run the same way. The
scenarios (``cosim/scenarios/fig*.toml``) carry the caption's controller number (Table
5.6) and ``h_sub``; the MPC-2 figures use the report's gradient structure
(``gradient = "report"``), the NLC figures the law with the ``J2 phid`` term (the law
without it, eq. 5.3 as implemented, loses control at eps = 0.05, see
:mod:`pendubot.studies.stability`).
"""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass

from .runs import StudyRun


@dataclass(frozen=True)
class Figure:
    """One figure of the report: its number, caption, scenario and the project's alternative."""

    number: str
    caption: str
    scenario: str
    section: str
    #: Overrides giving the project's correct controller where the report's differs (MPC-2).
    project_variant: str = ""


FIGURES: tuple[Figure, ...] = (
    Figure("6.1", "Plot of y = phi, yref and psi, eps = 0.05 using the NLC controller number 5.", "fig6_01_nlc_c5_5ms", "6.1"),
    Figure("6.2", "Plot of y = phi, yref and psi, eps = 0.05 using MPC controller number 5.", "fig6_02_mpc1_c5_5ms", "6.1"),
    Figure("6.3", "NLC under sub-sampling = 0.025 sec using weighting matrices as in controller 5", "fig6_03_nlc_c5_25ms", "6.1"),
    Figure("6.4", "MPC-1 under sub-sampling = 0.025 sec using weighting matrices as in controller 5", "fig6_04_mpc1_c5_25ms", "6.2"),
    Figure(
        "6.5",
        "MPC-2 under sub-sampling = 0.025 sec using weighting matrices as in controller 5",
        "fig6_05_mpc2_c5_25ms",
        "6.2",
        "mpc2_full",
    ),
    Figure("6.6", "NLC under sub-sampling = 0.2 sec (controller 5)", "fig6_06_nlc_c5_200ms", "6.2"),
    Figure("6.7", "MPC-1 under sub-sampling = 0.2 sec (controller 5)", "fig6_07_mpc1_c5_200ms", "6.3"),
    Figure("6.8", "MPC-2 under sub-sampling = 0.2 sec (controller 8)", "fig6_08_mpc2_c8_200ms", "6.3", "mpc2_full"),
    Figure("6.9", "NLC -controller under sub-sampling = 0.4 sec (controller 3)", "fig6_09_nlc_c3_400ms", "6.3"),
    Figure("6.10", "MPC-1 -controller under sub-sampling = 0.4 sec (controller 3)", "fig6_10_mpc1_c3_400ms", "6.4"),
    Figure("6.11", "MPC-2 under sub-sampling = 0.4 (controller 8)", "fig6_11_mpc2_c8_400ms", "6.4", "mpc2_full"),
    Figure("6.12", "MPC-2 under sub-sampling = 0.6 sec (controller 8)", "fig6_12_mpc2_c8_600ms", "6.4", "mpc2_full"),
    Figure("6.13", "MPC-2 under sub-sampling = 0.6 sec (controller 9)", "fig6_13_mpc2_c9_600ms", "6.5", "mpc2_full"),
    Figure("A.1", "non-linear MPC under sub-sampling = 0.4 sec", "figA_1_nlmpc_c8_400ms", "A.2"),
    Figure("A.2", "non-linear MPC under sub-sampling = 0.6 sec", "figA_2_nlmpc_c8_600ms", "A.2"),
)


def plot_figure(outcome: StudyRun, title: str) -> bytes:
    """PNG of ``plant.phi``, ``outer.yref`` and ``plant.psi`` against time in one axes (the report's layout).

    Parameters
    ----------
    outcome : StudyRun
        A run that recorded those columns.
    title : str
        Axes title.

    Returns
    -------
    bytes
        The PNG file's content.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = outcome.column("time")
    fig, ax = plt.subplots(figsize=(6.4, 2.9))
    ax.plot(t, outcome.column("plant.phi"), "-", linewidth=1.0, label="y = phi")
    if "outer.yref" in outcome.data:
        ax.plot(t, outcome.column("outer.yref"), "--", linewidth=1.0, label="yref")
    ax.plot(t, outcome.column("plant.psi"), "-", linewidth=1.0, label="psi")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[rad]")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize=7)
    status = "" if outcome.ok else f" - {outcome.message}"
    ax.set_title((title + status)[:110], fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=72)
    plt.close(fig)
    return buf.getvalue()


def data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` of a PNG (self-contained pages)."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")
