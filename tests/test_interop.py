"""Our FMUs in other hosts: fmpy with default settings (DefaultExperiment, whole-period communication steps)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.runtime import fmi2_callbacks, release_callbacks
from pendubot_fmu.fmi.build import fmu_path
from pendubot_fmu.registry import BLOCKS

HOSTS = Path(__file__).resolve().parent / "hosts"


class Instance:
    """One FMU instance through fmpy, with its log messages kept."""

    def __init__(self, path, **params):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.fmu = FMU2Slave(
            guid=self.md.guid, unzipDirectory=extract(str(path)), modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="x"
        )
        self.callbacks = fmi2_callbacks(lambda status, text: self.messages.append(text))
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        for name, value in params.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        self.fmu.freeInstance()
        release_callbacks(self.callbacks)


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_simulate_fmu_with_default_settings(fmu_dir, type_name):
    """fmpy.simulate_fmu(fmu) with no arguments: the DefaultExperiment's 10 s, fmpy's output interval
    (the step size doubled until at most 1000 steps: 10 ms, two periods of 5 ms per doStep)."""
    path = fmu_path(fmu_dir, type_name)
    with zipfile.ZipFile(path) as z:
        experiment = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
    period = next(v for v in BLOCKS[type_name].all_parameters() if v.name == "period").default
    assert float(experiment.get("stepSize")) == period
    result = fmpy.simulate_fmu(str(path))
    assert len(result) == 1001 and result["time"][-1] == pytest.approx(10.0)


def test_a_communication_step_of_k_periods_is_k_steps_with_held_inputs(fmu_dir):
    path = fmu_path(fmu_dir, "plant")
    one, many = Instance(path, phi0=0.1, psi0=0.2), Instance(path, phi0=0.1, psi0=0.2)
    try:
        for f in (one, many):
            f.fmu.setReal([f.vr["u"]], [0.3])
        one.fmu.doStep(0.0, 0.02)
        for k in range(4):
            many.fmu.doStep(k * 0.005, 0.005)
        names = ("phi", "phid", "psi", "psid")
        assert one.get(*names) == many.get(*names) and one.get("phi") != [0.1]
    finally:
        one.close()
        many.close()


@pytest.mark.parametrize("period, step", [(0.005, 0.0075), (0.025, 0.005), (0.025, 0.03)])
def test_other_communication_steps_are_refused_naming_both(fmu_dir, period, step):
    f = Instance(fmu_path(fmu_dir, "nlc"), period=period)
    try:
        with pytest.raises(Exception, match="fmi2DoStep"):
            f.fmu.doStep(0.0, step)
        assert any(f"communication step {step!r} s is not a whole number of its period {period:g} s" in m for m in f.messages), f.messages
    finally:
        f.close()


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    """tests/hosts/fmi2_host.c compiled with gcc: a host without Python."""
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    out = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run(
        [
            "gcc",
            "-O2",
            "-Wall",
            "-Werror",
            f"-I{Path(fmpy.__file__).parent / 'c-code'}",
            str(HOSTS / "fmi2_host.c"),
            "-o",
            str(out),
            "-ldl",
        ],
        check=True,
    )
    linked = subprocess.run(["ldd", str(out)], check=True, capture_output=True, text=True).stdout
    assert "libpython" not in linked
    return out


def _run_host(host: Path, unzipped: Path, md, steps: int, step: float, vrs, env=None):
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return subprocess.run(
        [str(host), str(binary), md.guid, str(unzipped / "resources"), str(steps), repr(step), *map(str, vrs)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
        env=env or {"PATH": "/usr/bin:/bin"},
    )


@pytest.mark.slow
@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_a_c_host_without_python_runs_every_fmu(fmu_dir, c_host, tmp_path, type_name):
    """dlopen, instantiate, 20 communication steps of 10 ms, outputs, terminate, free: the same outputs
    as fmpy in this Python process."""
    path = fmu_path(fmu_dir, type_name)
    md = read_model_description(str(path))
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    unzipped = Path(extract(str(path), unzipdir=str(tmp_path / "fmu")))
    result = _run_host(c_host, unzipped, md, 20, 0.01, outputs)
    assert result.returncode == 0, (result.stdout, result.stderr[-2000:])
    theirs = [float(x) for x in result.stdout.split()[1:]]
    ours = Instance(path)
    try:
        for k in range(20):
            ours.fmu.doStep(k * 0.01, 0.01)
        assert theirs == ours.fmu.getReal(outputs)
    finally:
        ours.close()


@pytest.mark.slow
def test_a_c_host_with_an_fmu_loaded_makes_no_memory_error_under_valgrind(fmu_dir, c_host, tmp_path):
    """The C host with the plant FMU (Python started by the loader shim), 5 steps, free, exit, under
    valgrind: zero errors. pythonfmu 0.7 alone touches freed memory at exit (its static state is
    destroyed before its destructor function resets it: 3 errors in finalizePythonInterpreter,
    heap corruption in Python hosts); the shim releases that state first (host_shim.c)."""
    if shutil.which("valgrind") is None:
        pytest.skip("needs valgrind (make sysdeps installs it)")
    path = fmu_path(fmu_dir, "plant")
    md = read_model_description(str(path))
    unzipped = Path(extract(str(path), unzipdir=str(tmp_path / "fmu")))
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    result = subprocess.run(
        [
            "valgrind",
            "--error-exitcode=99",
            "--num-callers=20",
            str(c_host),
            str(binary),
            md.guid,
            str(unzipped / "resources"),
            "5",
            "0.005",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env={"PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 0 and result.stdout.startswith("values"), result.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in result.stderr, result.stderr[-3000:]


def test_a_c_host_is_told_why_python_cannot_be_loaded(fmu_dir, c_host, tmp_path):
    path = fmu_path(fmu_dir, "filter")
    md = read_model_description(str(path))
    unzipped = Path(extract(str(path), unzipdir=str(tmp_path / "fmu")))
    (unzipped / "resources" / "pendubot_python.cfg").write_text("libpython=/nowhere/libpython.so\nsoname=libnope.so\n")
    result = _run_host(c_host, unzipped, md, 1, 0.005, [])
    assert result.returncode == 1 and "failed fmi2Instantiate" in result.stdout
    assert "no Python in this process and libpython cannot be loaded ('/nowhere/libpython.so'" in result.stderr
    assert "set PENDUBOT_FMU_LIBPYTHON" in result.stderr


MISSING_SCIPY = """
import sys
sys.modules["scipy"] = None          # this Python 'lacks' scipy: importing it raises ModuleNotFoundError
import fmpy
try:
    fmpy.simulate_fmu(sys.argv[1])
except Exception as exc:
    print("host:", exc)
"""


def test_a_missing_package_is_reported_through_the_fmi_logger_with_default_logging(fmu_dir, tmp_path):
    """fmpy.simulate_fmu with defaults (loggingOn = false) still shows the error: the package and the
    requirements file."""
    result = subprocess.run(
        [sys.executable, "-c", MISSING_SCIPY, str(fmu_path(fmu_dir, "filter"))],
        check=False,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = result.stdout + result.stderr
    assert "host: Failed to instantiate model" in out
    line = next(line for line in out.splitlines() if "is missing from" in line)
    assert "PendubotFilter: the Python package 'scipy' is missing from" in line
    assert line.endswith('/resources/requirements.txt")')
