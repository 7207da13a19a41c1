"""The shipped scenarios (``cosim/scenarios/*.toml``), found through :mod:`importlib.resources`."""

from __future__ import annotations

import logging
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path


def shipped() -> Traversable:
    """The folder of the shipped scenarios."""
    return resources.files("cosim").joinpath("scenarios")


def shipped_paths() -> list[Path]:
    """Every shipped scenario file, sorted by name."""
    return sorted(Path(str(entry)) for entry in shipped().iterdir() if entry.name.endswith(".toml"))


def resolve(name: str) -> Path:
    """A scenario path, or the name of a shipped scenario (``nlc_5ms``).

    A name that is an existing file, or has a suffix, is taken as a path; otherwise the
    shipped scenario of that name, if there is one.
    """
    path = Path(name)
    if path.exists() or path.suffix:
        return path
    entry = shipped().joinpath(f"{name}.toml")
    return Path(str(entry)) if entry.is_file() else path


def warn_if_unstable_under_jacobi(command: str, scenario) -> None:
    """One warning line when ``scenario`` is known to lose control under the jacobi ordering (libcosim's)."""
    if "jacobi" in scenario.unstable_under:
        logging.getLogger("pendubot").warning(
            "%s: %s is known to lose control under the jacobi ordering (libcosim's): a jacobi step adds a "
            "communication delay to every connection of the 5 ms loop; see docs/interop.md",
            command,
            scenario.name,
        )
