"""Ecos (PyPI ``ecospy``, a third co-simulation engine) runs the SSP archives of ``pendubot export-ssp``
(docs/interop.md, "Ecos"): the whole system's parameters from the one parameter set name, the rows of the
fmpy master in jacobi ordering, through Ecos's Python API (to the last bit) and its command line (to its
6 printed decimals)."""

from __future__ import annotations

import csv
import shutil
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import read_columns

from cosim.master import run
from cosim.scenario import load_scenario
from cosim.ssp import PARAMETER_SET, export_ssp
from pendubot import scenarios

try:
    import ecospy  # loads the wheel's libecosc.so at import

    ECOS_MISSING = ""
except ImportError:
    ECOS_MISSING = "ecospy is not installed (the test extra of pyproject.toml)"
except OSError as exc:
    ECOS_MISSING = f"ecospy cannot load libecosc.so ({exc}); scripts/ci-apt-ecos.sh installs libtbb12"

pytestmark = pytest.mark.skipif(bool(ECOS_MISSING), reason=ECOS_MISSING)

#: Half a unit of the 6th decimal: the resolution of the values in Ecos's CSV (``%f``).
PRINTED = 5e-7
#: An all-5 ms scenario (every node steps at the base step): Ecos's exchanges are the fmpy master's jacobi ones.
SCENARIO = "nlc_5ms"


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory) -> Path:
    """The folder the C twins are built into by the first export."""
    return tmp_path_factory.mktemp("ecos_cfmus")


def exported(kind: str, folder: Path, fmus: Path):
    """``(scenario, archive, fmpy master's jacobi result)`` of :data:`SCENARIO` with the ``kind`` FMUs."""
    scenario = load_scenario(scenarios.resolve(SCENARIO))
    archive = export_ssp(scenario, folder / f"{SCENARIO}_{kind}.ssp", fmus, kind)
    ours = run(scenario, "fmu", folder / "fmpy", fmus, plot=False, progress=False, ordering="jacobi")
    assert ours.ok and ours.rows == scenario.n_ticks + 1
    return scenario, archive, ours


def ecos_columns(path: Path) -> dict[str, np.ndarray]:
    """Ecos's CSV (``iterations, time, <instance>::<variable>[TYPE], ...``): its time and Real columns as floats,
    named ``node.var``."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    wanted = {i: h.removesuffix("[REAL]").replace("::", ".") for i, h in enumerate(rows[0]) if h == "time" or h.endswith("[REAL]")}
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in wanted.items()}


def assert_printed_rows_agree(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray]) -> None:
    """Same number of rows; every recorded column to Ecos's printed precision."""
    for column, values in ours.items():
        assert len(theirs[column]) == len(values), column
        np.testing.assert_allclose(theirs[column], values, rtol=0, atol=PRINTED * (1 + 1e-9), err_msg=column)


@pytest.mark.parametrize("kind", ["c", "python"])
def test_ecos_runs_the_exported_ssp_with_the_fmpy_masters_rows(kind, c_fmus, tmp_path, request):
    """Ecos's Python API loads the archive (the C twins, or the pythonfmu FMUs in this Python process), applies
    the parameter set ``scenario`` to every component and steps 5 ms: every recorded value equals the fmpy
    master's in jacobi ordering to the last bit (``get_real`` after each step), and its own CSV to 6 decimals."""
    from ecospy import EcosLib, EcosSimulation

    fmus = c_fmus if kind == "c" else request.getfixturevalue("fmu_dir")
    scenario, archive, ours = exported(kind, tmp_path, fmus)
    columns = [str(p) for p in scenario.record]
    EcosLib.set_log_level("warn")
    rows = []
    with EcosSimulation(step_size=0.005, ssp_path=str(archive)) as sim:
        sim.add_csv_writer(str(tmp_path / "ecos.csv"))
        sim.init(parameter_set=PARAMETER_SET)
        read = [c.replace(".", "::") for c in columns]
        rows.append([sim.get_real(v) for v in read])
        for _ in range(scenario.n_ticks):
            sim.step(1)
            rows.append([sim.get_real(v) for v in read])
        sim.terminate()
    expected = read_columns(ours.csv_path)
    found = np.array(rows)
    assert found.shape == (scenario.n_ticks + 1, len(columns))
    for j, column in enumerate(columns):
        assert np.array_equal(found[:, j], expected[column]), column
    assert_printed_rows_agree(expected, ecos_columns(tmp_path / "ecos.csv"))


def test_without_the_parameter_set_ecos_runs_the_defaults(c_fmus, tmp_path):
    """The bindings apply only under their set's name: without it the plant starts at rest (phi0 = 0), not at the
    scenario's phi0 = 0.1 rad."""
    from ecospy import EcosSimulation

    scenario = load_scenario(scenarios.resolve(SCENARIO))
    archive = export_ssp(scenario, tmp_path / "x.ssp", c_fmus, "c")
    assert scenario.nodes["plant"].parameters["phi0"] == 0.1
    for name, phi0 in ((None, 0.0), (PARAMETER_SET, 0.1)):
        with EcosSimulation(step_size=0.005, ssp_path=str(archive)) as sim:
            sim.init(parameter_set=name)
            assert sim.get_real("plant::phi0") == sim.get_real("plant::phi") == phi0, name
            sim.terminate()


def test_ecos_command_line_runs_the_c_ssp_without_python(c_fmus, tmp_path):
    """``ecos simulate --parameterSet scenario`` (the wheel's binary, with an empty environment) on the SSP of C
    FMUs: the fmpy master's jacobi rows to the 6 decimals Ecos prints."""
    scenario, archive, ours = exported("c", tmp_path, c_fmus)
    ecos = tmp_path / "ecos"
    shutil.copy(Path(ecospy.__file__).parent / "binaries" / "ecos", ecos)
    ecos.chmod(ecos.stat().st_mode | stat.S_IXUSR)  # the wheel installs it without the execute bit
    # --stopTime half a step past the end: Ecos steps while time + step < stopTime, in accumulated floats
    done = subprocess.run(
        [str(ecos), "simulate", "--path", str(archive), "--stepSize", "0.005", "--stopTime", repr(scenario.duration + 0.0025)]
        + ["--parameterSet", PARAMETER_SET, "--logLevel", "warn"],
        cwd=tmp_path,
        env={},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    theirs = ecos_columns(tmp_path / f"{archive.stem}.csv")
    assert theirs["plant.phi0"][0] == 0.1 and theirs["inner.eps"][0] == 0.05
    assert_printed_rows_agree(read_columns(ours.csv_path), theirs)
