"""``pendubot hil-report``: draw the report of a HIL run again from its log (:mod:`cosim.hil.report`)."""
from __future__ import annotations

import sys
from pathlib import Path


def register(subparsers) -> None:
    """Add the ``hil-report`` command."""
    p = subparsers.add_parser("hil-report", help="draw the report of a HIL run (angles, voltage, jitter, times, "
                              "events, the stop) from its log")
    p.add_argument("log", help="a <name>.hil.csv of pendubot hil (its <name>.hil.json beside it gives the outcome)")
    p.add_argument("--out", help="the image (default: <name>.hil.png beside the log)")
    p.set_defaults(func=run)


def run(args) -> int:
    """0 when the image was written, 2 on a file that is not a HIL log (one line, nothing written)."""
    from cosim.hil.report import render

    out = Path(args.out) if args.out else None
    if out is not None and (out.suffix != ".png" or not out.parent.is_dir()):
        print(f"pendubot hil-report: --out: expected a .png in an existing folder, got {args.out!r}", file=sys.stderr)
        return 2
    try:
        path = render(Path(args.log), out)
    except ValueError as exc:
        print(f"pendubot hil-report: {exc}", file=sys.stderr)
        return 2
    print(f"report: {path}")
    return 0
