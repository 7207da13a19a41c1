"""Command line ``pendubot``: one module per command, each with ``register(subparsers)``."""
from __future__ import annotations

import argparse
import logging
import sys

from . import (animate, build, design, estimate_gains, export_ssp, hil, hil_report, identify, list_blocks, monitor,
               reproduce, rig_check, rig_emulator, roa, robustness, simulate, sweep, validate)
from .options import version

#: The command modules, in the order of ``pendubot --help``.
COMMANDS = (build, validate, simulate, export_ssp, hil, hil_report, monitor, rig_check, rig_emulator, design,
            list_blocks, estimate_gains, reproduce, sweep, robustness, roa, animate, identify)


def parser() -> argparse.ArgumentParser:
    """The argument parser with every command registered."""
    p = argparse.ArgumentParser(prog="pendubot", description="Pendubot cascade control as FMI 2.0 FMUs")
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level, with tracebacks")
    p.add_argument("--version", action="version", version=f"pendubot {version()}")
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return p


def main(argv=None) -> int:
    """Entry point of the ``pendubot`` console script."""
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    return args.func(args)


def console(argv=None) -> None:
    """The ``pendubot`` console script: :func:`main`, its result as the exit code."""
    sys.exit(main(argv))


if __name__ == "__main__":
    console()
