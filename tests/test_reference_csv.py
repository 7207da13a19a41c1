"""Every shipped scenario gives the recorded CSV, bit for bit, on any x86-64 CPU: the refactoring guard.

For every shipped scenario, capped at :data:`CAP` seconds, in both modes with the default ordering
and in-process with the jacobi ordering where the scenario allows it, ``sha256.json`` holds the
SHA-256 of the whole CSV (both modes give the same CSV for every scenario: the FMU path is the
in-process path bit for bit) and ``<scenario>.csv.gz`` every :data:`STRIDE`-th row of it (all
columns, for a readable difference). A change that alters any result by one bit is noticed, and the
first differing kept row is named.

The guard runs every scenario in-process, under both orderings, against the recorded hashes. It runs
FMU mode on :data:`FMU_NAMES` only, one scenario per feature of the FMU path
(:func:`scenario_cover.covering`: every block, every parameter a scenario sets, every period,
sub-sampling, delay, disturbance kind and the loss-of-control stop), against the recorded FMU hash,
which equals the in-process one for every scenario (:func:`test_recorded_fmu_hashes_are_the_inprocess_ones`;
recording runs both modes for every scenario). Where FMU mode could differ from in-process is the FMI
boundary, and every feature of it that the other scenarios use is run here; the rest of an FMU run is
the in-process run, which every scenario checks.

The cases run in a child interpreter with the pinned numerics of :mod:`pinned_numerics` (OpenBLAS's
SSE3 kernels, numpy without its SIMD dispatch, libm without its FMA variants), so the bits do not
depend on the CPU's instruction set: the same references hold on an AVX-512 Xeon, an AVX2-only EPYC
and a CPU with neither. What the pin cannot cover is recorded in ``numerics.json``
(:func:`pinned_numerics.fingerprint`: the numerical packages, Python's minor version, the C library,
the architecture); in another such environment (the lock's numpy 2.5.5 on Python >= 3.12, the
newest releases, another glibc) the guard skips in one line naming the difference, and the
behaviour tests judge that environment.

Record (after a change that is meant to alter results): ``python tests/test_reference_csv.py record
[SCENARIO ...]`` (it pins the numerics itself).
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

import pytest
from pinned_numerics import PinnedWorker, digest, fingerprint, fingerprint_difference, pinned_env
from scenario_cover import covering, features, shipped

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "cosim" / "scenarios"
DATA = Path(__file__).resolve().parent / "data" / "reference"
#: Simulated seconds at most per scenario (keeps the suite short; covers nlc_5ms's finger touch at 8 s).
CAP = 10.0
#: Every STRIDE-th CSV row is kept in the reference file (0.1 s apart).
STRIDE = 20
MODES = ("inprocess", "fmu")
NAMES = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
#: The scenarios run in FMU mode: one per feature of the FMU path (module docstring).
FMU_NAMES = covering(NAMES, "gauss-seidel")


def _recorded_fingerprint() -> dict:
    """``numerics.json`` without its ``pinned_env`` (the pin itself is in :mod:`pinned_numerics`)."""
    path = DATA / "numerics.json"
    recorded = json.loads(path.read_text()) if path.exists() else {}
    recorded.pop("pinned_env", None)
    return recorded


_DIFFERENCE = fingerprint_difference(_recorded_fingerprint(), fingerprint())

#: The mark of the cases compared with the recorded hashes (the data and coverage tests run everywhere).
pinned_environment = pytest.mark.skipif(
    bool(_DIFFERENCE),
    reason=f"the references are bit for bit for the environment of tests/data/reference/numerics.json; here: {_DIFFERENCE}",
)


def capped_scenario(tmp: Path, name: str):
    """The shipped scenario ``name`` with its duration capped at :data:`CAP` (a derived file in ``tmp``)."""
    from cosim.scenario import load_scenario

    duration = load_scenario(SCENARIOS / f"{name}.toml").duration
    path = Path(tmp) / f"{name}.toml"
    path.write_text(f'extends = "{(SCENARIOS / name).as_posix()}.toml"\nname = "{name}"\nduration = {min(duration, CAP)!r}\n')
    return load_scenario(path)


def run_csv(tmp: Path, name: str, mode: str, fmu_dir: Path | None, ordering: str = "gauss-seidel") -> str:
    """The CSV text of the capped scenario ``name`` in ``mode`` with ``ordering``, in this process."""
    from cosim.master import run

    scenario = capped_scenario(tmp, name)
    result = run(scenario, mode, Path(tmp) / mode, fmu_dir, plot=False, progress=False, ordering=ordering)
    return result.csv_path.read_text(encoding="utf-8")


def jacobi_names() -> list[str]:
    """The shipped scenarios that the jacobi ordering runs (no node with ``delay = 1``)."""
    return [n for n in NAMES if not any(node.delay for node in shipped(n).nodes.values())]


def kept_rows(text: str) -> list[str]:
    """Header and every STRIDE-th row of a CSV text."""
    lines = text.splitlines()
    return lines[:1] + lines[1::STRIDE]


@pytest.fixture(scope="module")
def pinned(fmu_dir):
    """The child interpreter with the pinned numerics."""
    worker = PinnedWorker(fmu_dir)
    yield worker
    worker.close()


def check_case(pinned: PinnedWorker, name: str, mode: str, ordering: str = "gauss-seidel") -> None:
    key = f"{name}.{mode}" + (f".{ordering}" if ordering != "gauss-seidel" else "")
    got = pinned.case(name, mode, ordering)
    expected = json.loads((DATA / "sha256.json").read_text())[key]
    if got["sha256"] == expected:
        return
    with gzip.open(DATA / f"{name}.csv.gz", "rt") as f:
        reference = f.read().splitlines()
    for i, (a, b) in enumerate(zip(reference, got["kept"])):
        assert a == b, f"{key}: kept row {i} differs:\n reference {a}\n now       {b}"
    pytest.fail(f"{key}: the CSV differs from the reference ({len(got['kept'])} kept rows now, {len(reference)} in the reference)")


@pinned_environment
@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_same_csv_as_recorded(name, pinned):
    check_case(pinned, name, "inprocess")


@pinned_environment
@pytest.mark.slow
@pytest.mark.parametrize("name", jacobi_names())
def test_same_csv_as_recorded_jacobi(name, pinned):
    check_case(pinned, name, "inprocess", "jacobi")


@pinned_environment
@pytest.mark.slow
@pytest.mark.parametrize("name", FMU_NAMES)
def test_same_csv_as_recorded_through_the_fmus(name, pinned):
    check_case(pinned, name, "fmu")


def test_recorded_fmu_hashes_are_the_inprocess_ones():
    """Recording runs both modes of every scenario: FMU mode gave the in-process CSV for each."""
    hashes = json.loads((DATA / "sha256.json").read_text())
    assert {n: hashes[f"{n}.fmu"] for n in NAMES} == {n: hashes[f"{n}.inprocess"] for n in NAMES}


def test_the_pinned_child_computes_alike_in_every_numerics_setting():
    """The child's environment is the same whatever numerics setting the suite runs in (every numerics
    variable is replaced by the pin), so one run of the guard stands for every setting of
    tests/numerics_variants.py, and the guard is not in the ``numerics`` tier."""
    from numerics_variants import SETTINGS, variant_env

    here = pinned_env()
    assert [name for name in SETTINGS if pinned_env(variant_env(name)) != here] == []


def test_the_fmu_cases_cover_every_feature_of_the_fmu_path():
    """FMU_NAMES exercise every feature of the FMU path that any shipped scenario has, and are fewer."""
    every = {name: features(shipped(name), "gauss-seidel") for name in NAMES}
    covered = set().union(*(every[name] for name in FMU_NAMES))
    assert {f for name in NAMES for f in every[name] if f not in covered} == set()
    assert len(FMU_NAMES) < len(NAMES)
    nlc_25ms = every["nlc_25ms"]
    assert {("block", "nlc"), ("parameter", "nlc", "pole1"), ("period", 5), ("sub-sampled", "nlc"), ("delay", "nlc")} <= nlc_25ms
    assert ("disturbance", "pulse") in nlc_25ms and ("loses control", "gauss-seidel") in every["arm_bound_nlc"]


def serve() -> None:
    """The pinned child's loop: one JSON request per stdin line, one JSON answer per stdout line."""
    import tempfile

    for line in sys.stdin:
        request = json.loads(line)
        try:
            with tempfile.TemporaryDirectory() as tmp:
                fmu_dir = Path(request["fmu_dir"]) if request["fmu_dir"] else None
                text = run_csv(Path(tmp), request["name"], request["mode"], fmu_dir, request["ordering"])
            answer = {"sha256": digest(text), "kept": kept_rows(text)}
        except Exception as exc:  # noqa: BLE001 - reported to the parent test, which fails naming it
            answer = {"error": f"{type(exc).__name__}: {exc}"}
        sys.stdout.write(json.dumps(answer) + "\n")
        sys.stdout.flush()


def record(names: list[str]) -> None:
    """Write the reference files of ``names`` (all shipped scenarios when empty) with the pinned numerics."""
    import tempfile

    from pendubot_fmu.fmi.build import build

    DATA.mkdir(parents=True, exist_ok=True)
    hashes_path = DATA / "sha256.json"
    hashes = json.loads(hashes_path.read_text()) if names and hashes_path.exists() else {}
    names = names or NAMES
    with tempfile.TemporaryDirectory() as tmp:
        fmus = Path(tmp) / "fmus"
        build(fmus)
        worker = PinnedWorker(fmus)
        try:
            for name in names:
                for mode in MODES:
                    got = worker.case(name, mode)
                    hashes[f"{name}.{mode}"] = got["sha256"]
                    if mode == MODES[0]:
                        with gzip.GzipFile(DATA / f"{name}.csv.gz", "wb", mtime=0) as f:
                            f.write(("\n".join(got["kept"]) + "\n").encode())
            for name in [n for n in jacobi_names() if n in names]:
                hashes[f"{name}.inprocess.jacobi"] = worker.case(name, "inprocess", "jacobi")["sha256"]
        finally:
            worker.close()
    hashes_path.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
    recorded = fingerprint()
    recorded["pinned_env"] = {k: v for k, v in pinned_env().items() if k.startswith(("OPENBLAS", "OMP", "GLIBC"))}
    (DATA / "numerics.json").write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    if sys.argv[1:] == ["serve"]:
        serve()
    elif sys.argv[1:2] == ["record"] and set(sys.argv[2:]) <= set(NAMES):
        record(sys.argv[2:])
    else:
        sys.exit("usage: python tests/test_reference_csv.py record [SCENARIO ...]  (default: every shipped scenario)")
