"""``pendubot build``: every block as a self-contained FMU."""
from __future__ import annotations


def register(subparsers) -> None:
    """Add the ``build`` command."""
    p = subparsers.add_parser("build", help="build every block as an FMU")
    p.add_argument("--out", default="fmus", help="destination folder (default: fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if the FMUs are current")
    p.set_defaults(func=run)


def run(args) -> int:
    """Build the FMUs and print their paths."""
    from pendubot_fmu.fmi.build import build

    for path in build(args.out, force=args.force):
        print(path)
    return 0
