"""The report of a HIL run: ``<name>.hil.json`` (the outcome) and ``<name>.hil.png`` beside the log.

The figure has the layout of the simulation's plot (:func:`cosim.results.plot_run`: phi,
yref and psi against time as in the report's Fig. 6.1, the motor voltage below) and, on
the right, the histogram of the period jitter, the read / response / compute / write times
of every tick, and the summary: the stop reason, overruns, blind ticks, late answers,
foreign and rejected frames, and the events found in the log (:func:`events`).
:func:`render` draws it from the log and the outcome file alone, so ``pendubot
hil-report LOG.csv`` draws it again for any run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..results import read_csv

#: The log's timing columns (us) drawn as time series, with their labels.
TIMES = (
    ("hil.read_us", "read (SAMPLE to TELEMETRY checked)"),
    ("hil.response_us", "rig response"),
    ("hil.compute_us", "compute"),
    ("hil.write_us", "write"),
)
#: The period (us): the budget of read + compute + write.
PERIOD_US = 5000.0


def summary_path(csv_path: Path) -> Path:
    """``<name>.hil.json`` beside ``<name>.hil.csv``."""
    return Path(csv_path).with_suffix(".json")


def png_path(csv_path: Path) -> Path:
    """``<name>.hil.png`` beside ``<name>.hil.csv``."""
    return Path(csv_path).with_suffix(".png")


def write_summary(result, path: Path) -> Path:
    """The outcome of a run (:class:`cosim.hil.master.HilResult`) as JSON; ``reason`` is the value of its typed
    reason (:class:`cosim.graph.Stop`, e.g. ``"sensor timeout"``)."""
    fields = dict(
        ok=result.ok,
        reason=result.reason.value,
        message=result.message,
        ticks=result.ticks,
        rows=result.rows,
        overruns=result.overruns,
        blind_ticks=result.blind_ticks,
        late_responses=result.late_responses,
        foreign=result.foreign,
        rejected=result.rejected,
        loop_time_s=result.loop_time,
        realtime=result.realtime,
        warnings=list(result.warnings),
    )
    Path(path).write_text(json.dumps(fields, indent=1) + "\n")
    return Path(path)


def read_log(csv_path: Path) -> dict[str, np.ndarray]:
    """The columns of a HIL log.

    Raises
    ------
    ValueError
        Naming the file: unreadable, empty, or without the HIL columns.
    """
    try:
        data = read_csv(Path(csv_path))
    except OSError as exc:
        raise ValueError(f"{csv_path}: {exc.strerror}") from None
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if text.startswith(str(csv_path)) else f"{csv_path}: not a HIL log ({text})") from None
    missing = [c for c in ("time", "hil.jitter_us", "hil.command_v", "hil.overruns", "hil.blind") if c not in data]
    if missing:
        raise ValueError(f"{csv_path}: not a HIL log (no column {missing[0]})")
    if not len(data["time"]):
        raise ValueError(f"{csv_path}: the log has no rows")
    return data


def events(data: dict[str, np.ndarray]) -> list[tuple[float, str]]:
    """What happened in a run, from its log: overruns, blind ticks, new foreign or rejected frames (each streak
    of consecutive ticks one event), a change of a ``.state`` column (the supervisor); ``(time s, text)`` in time
    order."""
    t = data["time"]
    found: list[tuple[float, str]] = []

    def rising(column: str, text: str) -> None:
        if column not in data or len(t) < 2:
            return
        values = data[column]
        ticks = np.flatnonzero((np.diff(values) > 0) if column != "hil.blind" else (values[1:] > 0)) + 1
        for streak in np.split(ticks, np.flatnonzero(np.diff(ticks) > 1) + 1) if len(ticks) else ():
            first, last = streak[0], streak[-1]
            span = f" to {t[last]:.3f} s, {len(streak)} ticks" if len(streak) > 1 else ""
            total = f"; {values[last]:g} in all" if column != "hil.blind" else ""
            found.append((float(t[first]), f"{text}{span}{total}"))

    rising("hil.overruns", "overrun")
    rising("hil.blind", "blind tick")
    rising("hil.foreign", "foreign frame")
    rising("hil.rejected", "rejected COMMAND")
    for column in (c for c in data if c.endswith(".state")):
        values = data[column]
        for i in np.flatnonzero(np.diff(values) != 0) + 1:
            found.append((float(t[i]), f"{column} {values[i - 1]:g} -> {values[i]:g}"))
    found.sort()
    return found


def _first(columns, suffix: str) -> str | None:
    return next((c for c in columns if c.endswith(suffix)), None)


def render(csv_path: Path, out: Path | None = None, summary: dict | None = None, title: str = "") -> Path:
    """Draw the report of the log ``csv_path`` into ``out`` (default :func:`png_path`).

    Parameters
    ----------
    csv_path : Path
        A ``<name>.hil.csv`` of ``pendubot hil``.
    out : Path, optional
        The image.
    summary : dict, optional
        The outcome (:func:`write_summary`); by default read from :func:`summary_path` when it exists.
    title : str
        Figure title (default: the log's name and its outcome).

    Returns
    -------
    Path
        The image written.

    Raises
    ------
    ValueError
        When ``csv_path`` is not a HIL log or the outcome file is not valid JSON (naming the file).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_log(csv_path)
    out = Path(out) if out is not None else png_path(csv_path)
    if summary is None and summary_path(csv_path).exists():
        try:
            summary = json.loads(summary_path(csv_path).read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{summary_path(csv_path)}: not a HIL outcome file ({exc})") from None
    t = data["time"]
    fig = plt.figure(figsize=(15, 8))
    grid = fig.add_gridspec(3, 2, width_ratios=[3, 2], height_ratios=[2, 1, 1.3])
    ax_angles = fig.add_subplot(grid[0, 0])
    ax_volts = fig.add_subplot(grid[1, 0], sharex=ax_angles)
    ax_times = fig.add_subplot(grid[2, 0], sharex=ax_angles)
    ax_jitter = fig.add_subplot(grid[0, 1])
    ax_text = fig.add_subplot(grid[1:, 1])
    columns = list(data)
    for column, label, style in (
        (_first(columns, ".phi"), "y = phi", "-"),
        (_first(columns, ".yref"), "yref", "--"),
        (_first(columns, ".psi"), "psi", "-"),
    ):
        if column:
            ax_angles.plot(t, data[column], style, label=f"{label} ({column})", linewidth=1.2)
    ax_angles.set_ylabel("angle [rad]")
    ax_angles.grid(True, alpha=0.4)
    ax_angles.legend(loc="upper right")
    ax_volts.plot(t, data["hil.command_v"], color="tab:red", linewidth=0.8, label="hil.command_v")
    ax_volts.set_ylabel("voltage [V]")
    ax_volts.grid(True, alpha=0.4)
    ax_volts.legend(loc="upper right")
    for column, label in TIMES:
        if column in data:
            ax_times.plot(t, data[column] / 1000, linewidth=0.6, label=label)
    ax_times.axhline(PERIOD_US / 1000, color="k", ls="--", linewidth=0.8, label="period")
    ax_times.set(ylabel="ms (clipped at 3 periods)", xlabel="time [s]", ylim=(0, 3 * PERIOD_US / 1000))
    ax_times.grid(True, alpha=0.4)
    ax_times.legend(loc="upper right", fontsize=7, ncol=3)
    jitter = data["hil.jitter_us"][np.isfinite(data["hil.jitter_us"])]
    p50, p99 = (np.percentile(jitter, q) for q in (50, 99))
    ax_jitter.hist(jitter, bins=80, color="tab:blue", log=True)
    ax_jitter.set(
        title=f"tick start jitter: median {p50:.0f} us, p99 {p99:.0f} us, max {jitter.max():.0f} us",
        xlabel="us after the deadline",
        ylabel="ticks",
    )
    ax_text.axis("off")
    lines = [f"{len(t)} rows, {t[-1]:.3f} s"]
    if summary:
        lines.insert(0, "completed" if summary.get("ok") else f"STOPPED: {summary.get('message', '?')}")
        lines += [
            f"overruns {summary.get('overruns')}, blind ticks {summary.get('blind_ticks')}, rig answers past "
            f"1 ms {summary.get('late_responses')}",
            f"foreign frames {summary.get('foreign')}, rejected COMMANDs {summary.get('rejected')}",
            f"scheduling: {summary.get('realtime')}",
        ]
        lines += [f"warning: {w}" for w in summary.get("warnings", [])]
    else:
        lines.insert(0, f"outcome not recorded ({summary_path(csv_path).name} missing)")
    for column, label in TIMES:
        if column in data:
            values = data[column][np.isfinite(data[column])]
            if len(values):
                lines.append(f"{label}: median {np.median(values):.0f} us, p99 {np.percentile(values, 99):.0f} us")
    found = events(data)
    lines.append(f"events: {len(found)}" + (" (the first 12)" if len(found) > 12 else ""))
    lines += [f"  t = {when:.3f} s: {text}" for when, text in found[:12]]
    if data["hil.command_v"][-1] == 0 and summary and not summary.get("ok"):
        lines.append(f"  t = {t[-1]:.3f} s: stop, 0 V, motor disabled")
    ax_text.text(0, 1, "\n".join(_wrap(line) for line in lines), va="top", family="monospace", fontsize=8, transform=ax_text.transAxes)
    outcome = "" if not summary else " - completed" if summary.get("ok") else f" - STOPPED ({summary.get('reason')})"
    ax_angles.set_title(title or f"{Path(csv_path).name}{outcome}")
    fig.tight_layout()
    tmp = out.with_suffix(".part.png")
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    tmp.replace(out)
    return out


def _wrap(line: str, width: int = 80) -> str:
    if len(line) <= width:
        return line
    parts = [line[i : i + width] for i in range(0, len(line), width)]
    return "\n    ".join(parts)
