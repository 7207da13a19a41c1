"""Animation of a simulation or HIL log: the arm and the pendulum, with the angle traces beside them.

The drawing is schematic: both angles are 0 upwards and positive counter-clockwise,
the arm (length 1) turns about the origin by ``psi``, the pendulum (length 0.8) hangs
from the arm's tip at the absolute angle ``phi``. Frames are sampled from the log at
``fps`` frames per second of video, ``speed`` seconds of log per second of video,
with linear interpolation between log rows. MP4 is written with the ffmpeg binary of
imageio-ffmpeg, GIF with pillow.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

ARM = 1.0
PENDULUM = 0.8
FORMATS = (".mp4", ".gif")


class AnimateError(ValueError):
    """A bad log or option; the message names it."""


def angle_columns(columns: dict[str, np.ndarray], phi: str | None = None, psi: str | None = None) -> tuple[str, str]:
    """The phi and psi columns to draw: the given ones, else ``plant.phi``/``plant.psi``, else the first
    ``<node>.phi``/``<node>.psi`` pair of the log.

    Raises
    ------
    AnimateError
        When a column is missing.
    """
    for given in (phi, psi):
        if given is not None and given not in columns:
            raise AnimateError(f"no column {given!r} (columns: {', '.join(columns)})")
    if phi is None or psi is None:
        nodes = [c[:-4] for c in columns if c.endswith(".phi") and f"{c[:-4]}.psi" in columns]
        if not nodes:
            raise AnimateError("no <node>.phi and <node>.psi columns (name them with --phi and --psi)")
        node = "plant" if "plant" in nodes else nodes[0]
        phi = phi or f"{node}.phi"
        psi = psi or f"{node}.psi"
    return phi, psi


def animate(csv_path: Path, out: Path, speed: float = 1.0, fps: int = 25, phi: str | None = None, psi: str | None = None) -> Path:
    """Write the animation of the log ``csv_path`` to ``out`` (.mp4 or .gif).

    Parameters
    ----------
    csv_path : Path
        A result CSV of ``pendubot simulate`` or a HIL log (``time`` column first).
    out : Path
        The video; its suffix chooses the format.
    speed : float
        Log seconds per video second.
    fps : int
        Video frames per second.
    phi, psi : str, optional
        Columns of the angles (rad); found automatically when omitted.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    AnimateError
        On an unreadable log, a missing column or an unknown format; nothing is written then.
    """
    from cosim.results import read_csv

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise AnimateError(f"--out: {out}: the format must be one of {', '.join(FORMATS)}")
    try:
        columns = read_csv(Path(csv_path))
    except OSError as exc:
        raise AnimateError(f"{csv_path}: cannot read: {exc.strerror}") from None
    except ValueError as exc:
        text = str(exc)
        raise AnimateError(text if text.startswith(str(csv_path)) else f"{csv_path}: {text}") from None
    if "time" not in columns or len(columns["time"]) < 2:
        raise AnimateError(f"{csv_path}: needs a time column and at least two rows")
    phi_col, psi_col = angle_columns(columns, phi, psi)
    t = columns["time"]
    phi_v, psi_v = columns[phi_col], columns[psi_col]
    if not (np.all(np.isfinite(phi_v)) and np.all(np.isfinite(psi_v))):
        finite = np.isfinite(phi_v) & np.isfinite(psi_v)
        t, phi_v, psi_v = t[finite], phi_v[finite], psi_v[finite]
    n_frames = max(2, int(math.floor((t[-1] - t[0]) / speed * fps)) + 1)
    times = t[0] + np.arange(n_frames) * speed / fps
    times = times[times <= t[-1]]
    frame_phi = np.interp(times, t, phi_v)
    frame_psi = np.interp(times, t, psi_v)
    _write(out, t, phi_v, psi_v, times, frame_phi, frame_psi, fps, phi_col, psi_col, Path(csv_path).name)
    return out


def _write(out, t, phi_v, psi_v, times, frame_phi, frame_psi, fps, phi_col, psi_col, title) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    fig, (ax_rig, ax_trace) = plt.subplots(1, 2, figsize=(9.0, 4.0), gridspec_kw={"width_ratios": [1, 1.4]})
    reach = ARM + PENDULUM
    ax_rig.set_xlim(-reach * 1.1, reach * 1.1)
    ax_rig.set_ylim(-reach * 1.1, reach * 1.1)
    ax_rig.set_aspect("equal")
    ax_rig.set_xticks([])
    ax_rig.set_yticks([])
    ax_rig.plot([0], [0], "ks", markersize=8)
    (arm_line,) = ax_rig.plot([], [], "-", color="tab:blue", linewidth=5, solid_capstyle="round")
    (pend_line,) = ax_rig.plot([], [], "-o", color="tab:red", linewidth=3, markersize=5)
    clock = ax_rig.text(0.02, 0.95, "", transform=ax_rig.transAxes)
    ax_trace.plot(t, phi_v, color="tab:red", linewidth=1, label=phi_col)
    ax_trace.plot(t, psi_v, color="tab:blue", linewidth=1, label=psi_col)
    cursor = ax_trace.axvline(t[0], color="k", linewidth=0.8)
    ax_trace.set_xlabel("time [s]")
    ax_trace.set_ylabel("angle [rad]")
    ax_trace.grid(True, alpha=0.4)
    ax_trace.legend(loc="upper right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()

    def draw(i):
        psi, phi = frame_psi[i], frame_phi[i]
        x1, y1 = -ARM * math.sin(psi), ARM * math.cos(psi)
        x2, y2 = x1 - PENDULUM * math.sin(phi), y1 + PENDULUM * math.cos(phi)
        arm_line.set_data([0.0, x1], [0.0, y1])
        pend_line.set_data([x1, x2], [y1, y2])
        cursor.set_xdata([times[i], times[i]])
        clock.set_text(f"t = {times[i]:.2f} s")
        return arm_line, pend_line, cursor, clock

    anim = animation.FuncAnimation(fig, draw, frames=len(times), blit=False)
    if out.suffix.lower() == ".mp4":
        import imageio_ffmpeg

        matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer: animation.AbstractMovieWriter = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    tmp = out.with_name(f".{out.stem}.part{out.suffix}")
    try:
        anim.save(str(tmp), writer=writer, dpi=80)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
