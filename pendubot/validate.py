"""``pendubot validate``: fmpy validation of every FMU (zero problems required)."""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path


def register(subparsers) -> None:
    """Add the ``validate`` command."""
    p = subparsers.add_parser("validate", help="validate every FMU with fmpy (zero problems required)")
    p.add_argument("--dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Validate every FMU in ``args.dir``; 1 unless all have zero problems, 2 without FMUs or with a corrupt one."""
    from fmpy.validation import validate_fmu

    paths = sorted(Path(args.dir).glob("*.fmu"))
    if not paths:
        print(f"pendubot validate: no FMUs in {args.dir} (run 'pendubot build')", file=sys.stderr)
        return 2
    unreadable = [path for path in paths if not is_fmu_archive(path)]
    if unreadable:
        print(
            f"pendubot validate: --dir: {unreadable[0]} is not an FMU (not a readable zip archive); rebuild with 'pendubot build --force'",
            file=sys.stderr,
        )
        return 2
    failed = 0
    for path in paths:
        problems = validate_fmu(str(path))
        print(f"{path}: {len(problems)} problem(s)")
        for problem in problems:
            print(f"  - {problem}")
        failed += bool(problems)
    return 1 if failed else 0


def is_fmu_archive(path: Path) -> bool:
    """``path`` is a readable zip archive (every member's CRC checked) holding a ``modelDescription.xml``."""
    try:
        with zipfile.ZipFile(path) as z:
            return z.testzip() is None and "modelDescription.xml" in z.namelist()
    except (OSError, zipfile.BadZipFile, EOFError, ValueError):
        return False
