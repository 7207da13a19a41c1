"""Every shipped scenario gives the same CSV as before the architecture change (issue 9), bit for bit.

The references in ``tests/data/reference/`` were recorded from the tree before issue 9
(commit 1131ebe) with ``python tests/test_reference_csv.py record``: for every shipped
scenario, in both modes with the default ordering (and in-process with the jacobi ordering
where the scenario allows it), a derived scenario with the duration capped at :data:`CAP`
seconds. ``sha256.json`` holds the SHA-256 of every whole CSV (both modes gave the same
CSV for every scenario) and ``<scenario>.csv.gz`` every :data:`STRIDE`-th row of it (all
columns, for a readable difference): the test compares the whole file through the hash
and, on a mismatch, names the first differing kept row.

The scenarios of issue 10 (``fig6_*``, ``figA_*``, ``lqr4_5ms``, ``nlc_c3_600ms``) were added
when the ``repro`` branch merged issue 9, recorded from the merged tree: every recorded value is
the same as on the branch before the merge (commit 6fc239f), except ``lqr.u`` / ``lqr.u_lqr`` of
``lqr4_5ms``, up to 1.9e-12 V (its gains now come from the Jacobian of ``model.dynamics``, the
same to 1e-11; the 12-bit DAC code, hence the plant, is unchanged).

``arm_bound_cmpc`` alone was re-recorded (``python tests/test_reference_csv.py record
arm_bound_cmpc``) when issue 15 lowered the constrained MPC's default OSQP budget ``max_iter``
from 4000 to 800 iterations per call (the work bound of one 5 ms call); with ``max_iter = 4000``
the tree still gives the recorded-before-issue-9 CSV bit for bit.

Bit for bit holds for the numerical libraries the references were recorded with,
``numerics.json`` (the versions of requirements.lock on Python 3.11). With others (the lock's
numpy 2.5.5 / scipy 1.18.1 on Python >= 3.12, or the newest releases) the last bits differ and a
marginal closed loop then drifts, so this refactoring guard skips there, naming both sets of
versions; the behaviour tests judge those environments.
"""
from __future__ import annotations

import gzip
import hashlib
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "cosim" / "scenarios"
DATA = Path(__file__).resolve().parent / "data" / "reference"
#: Simulated seconds at most per scenario (keeps the suite short; covers nlc_5ms's finger touch at 8 s).
CAP = 10.0
#: Every STRIDE-th CSV row is kept in the reference file (0.1 s apart).
STRIDE = 20
MODES = ("inprocess", "fmu")
NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml"))


#: The libraries whose arithmetic the recorded CSVs depend on.
NUMERIC_PACKAGES = ("numpy", "scipy", "control", "osqp")


def installed_numerics() -> dict[str, str]:
    """The installed versions of :data:`NUMERIC_PACKAGES`."""
    from importlib.metadata import version

    return {name: version(name) for name in NUMERIC_PACKAGES}


def _recorded_numerics() -> dict[str, str]:
    path = DATA / "numerics.json"
    return json.loads(path.read_text()) if path.exists() else {}


pytestmark = pytest.mark.skipif(
    _recorded_numerics() != installed_numerics(),
    reason=f"the references are bit for bit for {_recorded_numerics()} (tests/data/reference/numerics.json); "
           f"this environment has {installed_numerics()}")


def capped_scenario(tmp: Path, name: str):
    """The shipped scenario ``name`` with its duration capped at :data:`CAP` (a derived file in ``tmp``)."""
    from cosim.scenario import load_scenario

    duration = load_scenario(SCENARIOS / f"{name}.toml").duration
    path = Path(tmp) / f"{name}.toml"
    path.write_text(f'extends = "{(SCENARIOS / name).as_posix()}.toml"\nname = "{name}"\n'
                    f"duration = {min(duration, CAP)!r}\n")
    return load_scenario(path)


def run_csv(tmp: Path, name: str, mode: str, fmu_dir: Path, ordering: str = "gauss-seidel") -> str:
    """The CSV text of the capped scenario ``name`` in ``mode`` with ``ordering``."""
    from cosim.master import run

    scenario = capped_scenario(tmp, name)
    result = run(scenario, mode, Path(tmp) / mode, fmu_dir, plot=False, progress=False, ordering=ordering)
    return result.csv_path.read_text(encoding="utf-8")


def jacobi_names() -> list[str]:
    """The shipped scenarios that the jacobi ordering runs (no node with ``delay = 1``)."""
    from cosim.scenario import load_scenario

    return [n for n in NAMES if not any(node.delay for node in load_scenario(SCENARIOS / f"{n}.toml").nodes.values())]


def kept_rows(text: str) -> list[str]:
    """Header and every STRIDE-th row of a CSV text."""
    lines = text.splitlines()
    return lines[:1] + lines[1::STRIDE]


def record(fmu_dir: Path, tmp: Path, names: list[str] | None = None) -> None:
    """Write the reference files of ``names`` (default: every shipped scenario) from the current tree."""
    DATA.mkdir(parents=True, exist_ok=True)
    hashes_path = DATA / "sha256.json"
    hashes = json.loads(hashes_path.read_text()) if names and hashes_path.exists() else {}
    names = names or NAMES
    for name in names:
        for mode in MODES:
            text = run_csv(tmp, name, mode, fmu_dir)
            hashes[f"{name}.{mode}"] = hashlib.sha256(text.encode()).hexdigest()
            if mode == MODES[0]:
                with gzip.GzipFile(DATA / f"{name}.csv.gz", "wb", mtime=0) as f:
                    f.write(("\n".join(kept_rows(text)) + "\n").encode())
    for name in [n for n in jacobi_names() if n in names]:
        text = run_csv(tmp, name, "inprocess", fmu_dir, "jacobi")
        hashes[f"{name}.inprocess.jacobi"] = hashlib.sha256(text.encode()).hexdigest()
    hashes_path.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
    (DATA / "numerics.json").write_text(json.dumps(installed_numerics(), indent=1, sort_keys=True) + "\n")


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", NAMES)
def test_same_csv_as_before(name, mode, fmu_dir, tmp_path):
    text = run_csv(tmp_path, name, mode, fmu_dir)
    expected = json.loads((DATA / "sha256.json").read_text())[f"{name}.{mode}"]
    if hashlib.sha256(text.encode()).hexdigest() == expected:
        return
    with gzip.open(DATA / f"{name}.csv.gz", "rt") as f:
        reference = f.read().splitlines()
    got = kept_rows(text)
    for i, (a, b) in enumerate(zip(reference, got)):
        assert a == b, f"kept row {i} differs:\n reference {a}\n now       {b}"
    pytest.fail(f"{name} ({mode}): the CSV differs from the reference ({len(got)} kept rows now, "
                f"{len(reference)} in the reference)")


@pytest.mark.slow
@pytest.mark.parametrize("name", jacobi_names())
def test_same_csv_as_before_jacobi(name, tmp_path):
    text = run_csv(tmp_path, name, "inprocess", None, "jacobi")
    expected = json.loads((DATA / "sha256.json").read_text())[f"{name}.inprocess.jacobi"]
    assert hashlib.sha256(text.encode()).hexdigest() == expected, f"{name} (jacobi): the CSV differs from the reference"


if __name__ == "__main__":
    import tempfile

    if sys.argv[1:2] != ["record"] or not set(sys.argv[2:]) <= set(NAMES):
        sys.exit("usage: python tests/test_reference_csv.py record [SCENARIO ...]  (default: every shipped scenario)")
    sys.path.insert(0, str(ROOT))
    from pendubot_fmu.fmi.build import build

    with tempfile.TemporaryDirectory() as tmp:
        fmus = Path(tmp) / "fmus"
        build(fmus)
        record(fmus, Path(tmp), sys.argv[2:] or None)
