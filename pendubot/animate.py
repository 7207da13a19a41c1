"""``pendubot animate LOG.csv``: the arm and the pendulum of a simulation or HIL log as MP4 or GIF."""

from __future__ import annotations

import sys
from pathlib import Path


def run(args) -> int:
    """Write the animation; 0 when written, 2 on a bad log or option."""
    from .studies.animate import AnimateError, animate

    prog = "pendubot animate"
    if not args.speed > 0:
        print(f"{prog}: --speed: expected a positive factor, got {args.speed}", file=sys.stderr)
        return 2
    if not 1 <= args.fps <= 120:
        print(f"{prog}: --fps: expected 1 to 120 frames per second, got {args.fps}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path(args.log).with_suffix(".mp4")
    try:
        path = animate(Path(args.log), out, args.speed, args.fps, args.phi, args.psi)
    except AnimateError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


def register(subparsers) -> None:
    """Add ``pendubot animate``."""
    p = subparsers.add_parser("animate", help="animate a simulation or HIL log (MP4 or GIF)")
    p.add_argument("log", help="result CSV of pendubot simulate or a HIL log")
    p.add_argument("--out", help="FILE.mp4 or FILE.gif (default: the log's name with .mp4)")
    p.add_argument("--speed", type=float, default=1.0, help="log seconds per video second (default 1)")
    p.add_argument("--fps", type=int, default=25, help="video frames per second (default 25)")
    p.add_argument("--phi", help="pendulum angle column (default: plant.phi or the first <node>.phi)")
    p.add_argument("--psi", help="arm angle column (default: plant.psi or the first <node>.psi)")
    p.set_defaults(func=run)
