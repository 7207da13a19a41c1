"""``pendubot build``: every block as a self-contained FMU."""

from __future__ import annotations


def register(subparsers) -> None:
    """Add the ``build`` command."""
    p = subparsers.add_parser("build", help="build every block as an FMU")
    p.add_argument(
        "--kind",
        choices=("python", "c"),
        default="python",
        help="pythonfmu FMUs of every block (default), or the portable C twins (FMI 2.0, and FMI 3.0 in "
        "fmus/c/fmi3; linux64 and, with mingw-w64, win64 binaries; sources/)",
    )
    p.add_argument("--out", help="destination folder (default: fmus, with --kind c fmus/c)")
    p.add_argument("--force", action="store_true", help="rebuild even if the FMUs are current")
    p.set_defaults(func=run)


def run(args) -> int:
    """Build the FMUs and print their paths; exit 2 with one line when a C twin cannot be built."""
    import sys

    if args.kind == "c":
        from pendubot_fmu.fmi.cbuild import MINGW, CTwinError, has_mingw
        from pendubot_fmu.fmi.cbuild import build as build_c

        try:
            paths = build_c(args.out or "fmus/c", force=args.force)
        except (CTwinError, OSError) as exc:
            print(f"pendubot build: --kind c: {exc}", file=sys.stderr)
            return 2
        if not has_mingw():
            note = f"no {MINGW} on PATH: linux64 binaries only (mingw-w64: scripts/ci-apt-cfmu.sh)"
            print(f"pendubot build: --kind c: {note}", file=sys.stderr)
    else:
        from pendubot_fmu.fmi.build import build

        paths = build(args.out or "fmus", force=args.force)
    for path in paths:
        print(path)
    return 0
