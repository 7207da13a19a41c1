"""``pendubot blocks``: every block's FMU variables as Markdown (the content of docs/blocks.md).

The blocks themselves are :mod:`pendubot_fmu.blocks` (the core) and :mod:`pendubot_fmu.registry`.
"""

from __future__ import annotations


def register(subparsers) -> None:
    """Add the ``blocks`` command."""
    p = subparsers.add_parser("blocks", help="print every block's FMU variables as Markdown")
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the tables."""
    from .docs import interface_markdown

    print(interface_markdown())
    return 0
