"""libcosim's rows, read back chunk by chunk, are the fmpy master's (jacobi) to the byte, whatever the chunk size."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cosim.libcosim import run_libcosim
from cosim.master import run
from cosim.results import CsvRecorder
from cosim.scenario import load_scenario
from pendubot import scenarios
from pendubot_fmu.fmi import cbuild

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed (scripts/ci-apt-interop.sh)")


@pytest.fixture(scope="module")
def cascade_c_fmus(tmp_path_factory) -> Path:
    """The C twins of the NLC cascade and of the signal source, FMI 2.0, Linux binaries only."""
    folder = tmp_path_factory.mktemp("cfmus")
    cbuild.build(folder, types=["filter", "inner", "nlc", "plant", "signal"], windows=False, versions=("2.0",))
    return folder


@pytest.mark.parametrize(
    ("name", "chunk"),
    [
        ("arm_bound_nlc", 200),  # loss of control at 0.8 s: the chunk is checked row by row up to the row at fault
        ("arm_bound_nlc", 7),
        ("fig6_09_nlc_c3_400ms", 200),  # an outer loop sub-sampled by 80, one tick of delay
        ("fig6_09_nlc_c3_400ms", 7),  # chunks shorter than its period: rows wait for its next sample
        ("nlc_5ms", 1),
    ],
)
def test_libcosim_rows_are_the_fmpy_masters_for_any_chunk(tmp_path, cascade_c_fmus, name, chunk):
    scenario = load_scenario(scenarios.resolve(name))
    scenario.n_ticks = min(scenario.n_ticks, 1700)  # 8.5 s: through the finger touch at 8 s
    theirs = run_libcosim(scenario, tmp_path / "libcosim", cascade_c_fmus, plot=False, chunk=chunk, fmu_kind="c")
    ours = run(scenario, "fmu", tmp_path / "fmpy", cascade_c_fmus, plot=False, progress=False, ordering="jacobi")
    assert (theirs.ok, theirs.message, theirs.rows) == (ours.ok, ours.message, ours.rows)
    assert theirs.csv_path.read_bytes() == ours.csv_path.read_bytes()
    assert theirs.loop_cpu > 0.0 and ours.loop_cpu > 0.0
    if name == "arm_bound_nlc":
        assert not theirs.ok and theirs.message.startswith("loss of control at t = 0.800 s: |plant.psi|")


def test_write_rows_writes_what_write_does(tmp_path):
    rows = [(k / 200, 0.1 * k, -(k**3) * 1e-300, k, float("inf") if k == 3 else 1.0) for k in range(450)]
    with CsvRecorder(tmp_path / "one.csv", ["a", "b", "c", "d"]) as one:
        for row in rows:
            one.write(row)
    with CsvRecorder(tmp_path / "many.csv", ["a", "b", "c", "d"]) as many:
        many.write_rows(rows[:7])
        many.write_rows(iter(rows[7:]))
        assert many.rows == 450
    assert (tmp_path / "many.csv").read_bytes() == (tmp_path / "one.csv").read_bytes()
