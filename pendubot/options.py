"""Checks of command-line options shared by the commands: one line naming the option, exit 2.

Every check runs before a command writes anything (docs/errors.md lists them with their messages).
"""

from __future__ import annotations

import importlib.metadata
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from pendubot_fmu.blocks import ParameterError, tick_time, ticks_of

if TYPE_CHECKING:
    from cosim.scenario import Scenario

#: Bytes per value of a result CSV (shortest round-trip floats: 18-22 characters and a comma).
CSV_BYTES_PER_VALUE = 20
#: CSV size from which ``simulate`` warns (bytes).
CSV_WARNING_BYTES = 100_000_000
#: The distribution whose version ``pendubot --version`` prints.
PROJECT = "pendubot-fmu"


class OptionError(ValueError):
    """A command-line option is invalid; the message (one line) names the option and what is allowed."""

    def __init__(self, message: str):
        from cosim.scenario import one_line

        super().__init__(one_line(message))


def version() -> str:
    """The installed version of the project (``unknown (not installed)`` when run from a bare tree)."""
    try:
        return importlib.metadata.version(PROJECT)
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def check_output_dir(path: str, option: str) -> None:
    """Raise :class:`OptionError` unless ``path`` is, or can be created as, a writable folder."""
    p = Path(path)
    if "\0" in path:
        raise OptionError(f"{option}: the path contains a NUL byte")
    if p.exists():
        if not p.is_dir():
            raise OptionError(f"{option}: {path} exists and is not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise OptionError(f"{option}: {path} is not writable")
        return
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OptionError(f"{option}: cannot create {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OptionError(f"{option}: cannot create {path}: {parent} is not writable")


def check_duration(value: float, option: str) -> int:
    """Ticks of a run time given on the command line (finite, a multiple of 5 ms, at most one day)."""
    from cosim.scenario import MAX_DURATION

    try:
        n = ticks_of(value, option)
    except ParameterError as exc:
        raise OptionError(str(exc)) from None
    if tick_time(n) > MAX_DURATION:
        raise OptionError(f"{option}: must be at most {MAX_DURATION:g} s (got {value!r})")
    return n


def check_csv_rows(scenario: Scenario, max_rows: int | None, command: str) -> None:
    """Refuse a run writing more than ``max_rows`` rows; warn (one line) when the CSV gets large."""
    rows = scenario.n_ticks + 1
    if max_rows is not None and max_rows < 1:
        raise OptionError(f"--max-rows: must be a positive number of rows (got {max_rows})")
    if max_rows is not None and rows > max_rows:
        raise OptionError(
            f"--max-rows: {scenario.path} writes {rows} rows ({tick_time(scenario.n_ticks):g} s), more than --max-rows {max_rows}"
        )
    size = rows * CSV_BYTES_PER_VALUE * (len(scenario.record) + 1)
    if size > CSV_WARNING_BYTES:
        print(
            f"pendubot {command}: warning: {scenario.name}.csv will have {rows} rows, about {size / 1e6:.0f} MB "
            f"(--max-rows N refuses longer runs)",
            file=sys.stderr,
        )
