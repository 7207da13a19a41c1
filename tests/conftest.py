"""Shared fixtures: FMUs built once per session into a temporary folder, scenario helpers."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "cosim" / "scenarios"
LOCK = ROOT / "requirements.lock"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Every FMU, built from the current sources."""
    from pendubot_fmu.fmi.build import build

    out = tmp_path_factory.mktemp("fmus")
    build(out)
    return out


@pytest.fixture(scope="module")
def unpacked_fmus(fmu_dir):
    """Each FMU unpacked once per module: ``{type: (model_description, directory)}``."""
    from fmpy import extract, read_model_description

    from pendubot_fmu.fmi.build import fmu_path
    from pendubot_fmu.registry import BLOCKS

    found = {}
    for type_name in BLOCKS:
        path = fmu_path(fmu_dir, type_name)
        found[type_name] = (read_model_description(str(path)), extract(str(path)))
    yield found
    for _, directory in found.values():
        shutil.rmtree(directory, ignore_errors=True)


def derived_scenario(tmp_path: Path, base: str, name: str, extra: str = "") -> Path:
    """Write a scenario that extends a shipped one (``base`` without .toml) with ``extra`` TOML."""
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{(SCENARIOS / base).as_posix()}.toml"\nname = "{name}"\n{extra}')
    return path


def read_columns(path: Path) -> dict[str, np.ndarray]:
    """Result CSV as float columns."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def longest_silence(data: dict[str, np.ndarray]) -> tuple[float, float]:
    """The longest time (us) a HIL master went without finishing a COMMAND, and the time (s) of the
    tick that ended it, from the log's columns (docs/hil.md): a tick's COMMAND is written at its
    deadline plus ``hil.jitter_us + hil.read_us + hil.compute_us + hil.write_us``; the stopping
    tick's ``hil.read_us`` runs up to the stop, so a master stalled in that tick shows too."""
    if len(data.get("time", ())) < 2:
        return 0.0, 0.0
    from pendubot_fmu.blocks import BASE_STEP, TICKS_PER_SECOND

    ends = (
        np.round(data["time"] * TICKS_PER_SECOND) * BASE_STEP * 1e6
        + data["hil.jitter_us"]
        + data["hil.read_us"]
        + data["hil.compute_us"]
        + data["hil.write_us"]
    )
    gaps = np.diff(ends)
    i = int(np.argmax(gaps))
    return float(gaps[i]), float(data["time"][i + 1])


def lock_constraints(folder: Path) -> Path:
    """requirements.lock as a pip constraints file (pins without hashes), for venvs that install a subset."""
    lines = []
    for line in LOCK.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith(("#", "--hash")):
            lines.append(line.rstrip(" \\"))
    path = folder / "constraints.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


#: Every skip that a stall of the loaded machine causes starts its reason with this.
STALL = "machine stall: "
#: More real-time cases than this fraction skipped: the run says the HIL path was not judged.
STALL_WARNING_FRACTION = 0.25


def skip_for_stall(reason: str) -> None:
    """Skip a real-time case that a stall of the machine made inconclusive, counted in the run's summary."""
    pytest.skip(STALL + reason)


def _skip_reason(report) -> str:
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) else str(longrepr)
    return reason.removeprefix("Skipped: ")


def pytest_terminal_summary(terminalreporter):
    """How many real-time cases ran and how many were skipped, and a warning when too many were."""
    outcomes: dict[str, tuple[str, str]] = {}
    for reports in terminalreporter.stats.values():
        for report in reports:
            if getattr(report, "when", None) is None or "realtime" not in report.keywords:
                continue
            if report.skipped:
                outcomes[report.nodeid] = ("skipped", _skip_reason(report))
            elif report.failed:
                outcomes[report.nodeid] = ("failed", "")
            elif report.when == "call":
                outcomes.setdefault(report.nodeid, ("passed", ""))
    if not outcomes:
        return
    count = {kind: sum(1 for k, _ in outcomes.values() if k == kind) for kind in ("passed", "failed", "skipped")}
    stalls = sum(1 for k, reason in outcomes.values() if k == "skipped" and reason.startswith(STALL))
    total = len(outcomes)
    terminalreporter.write_line(
        f"real-time cases: {count['passed'] + count['failed']} run ({count['passed']} passed, {count['failed']} "
        f"failed), {count['skipped']} skipped ({stalls} for a stall of the machine) of {total}"
    )
    if count["skipped"] > STALL_WARNING_FRACTION * total:
        cause = (
            "the machine was too loaded to judge the HIL path"
            if stalls * 2 >= count["skipped"]
            else "the HIL path was not judged (see the skip reasons above)"
        )
        terminalreporter.write_line(
            f"WARNING: {count['skipped']} of {total} real-time cases skipped "
            f"({100 * count['skipped'] / total:.0f} %, more than {STALL_WARNING_FRACTION:.0%}): {cause}"
        )


#: The modules whose verdicts rest on closed-loop runs, so on the last bits of the arithmetic: the
#: ``numerics`` tier, which ``make test`` runs again as on other CPUs (tests/numerics_variants.py).
#: The reference guard (test_reference_csv.py) runs in a pinned child whose numerics no setting changes.
NUMERICS_MODULES = frozenset(
    {
        "test_closed_loop.py",
        "test_orderings.py",
        "test_mpc.py",
        "test_mpc_report.py",
        "test_swingup.py",
        "test_fullstate.py",
        "test_c_blocks.py",
        "test_cfmu.py",
    }
)


def pytest_collection_modifyitems(items):
    """Mark the tests of :data:`NUMERICS_MODULES` ``numerics``."""
    for item in items:
        if item.path.name in NUMERICS_MODULES:
            item.add_marker(pytest.mark.numerics)
