"""SSP export, the libcosim engine against the fmpy master, and FMUs in an interpreter without the project."""

import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from conftest import SCENARIOS, derived_scenario, lock_constraints, read_columns
from scenario_cover import covering

from cosim.libcosim import run_libcosim
from cosim.master import run
from cosim.scenario import load_scenario
from cosim.ssp import SSD, SspError, check_ssp, export_ssp, schema_problems, system_structure
from pendubot.cli import main

#: The NLC cascade with the outer loop sub-sampled at 25 ms, without disturbance and delay.
EXPORTABLE = "duration = 10.0\ndisturbances = []\n[nodes.outer]\ndelay = 0\n"


@pytest.fixture
def exportable(tmp_path):
    return load_scenario(derived_scenario(tmp_path, "nlc_25ms", "cascade25", EXPORTABLE))


def test_exported_ssp_validates_and_holds_the_fmus(tmp_path, fmu_dir, exportable):
    assert schema_problems(system_structure(exportable)) == []
    path = export_ssp(exportable, tmp_path / "cascade.ssp", fmu_dir)
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert {"SystemStructure.ssd", "resources/PendubotPlant.fmu", "resources/PendubotNLC.fmu"} <= names
    hints = {
        c.get("name"): c.find(".//{http://opensimulationplatform.com/SSP/OSPAnnotations}StepSizeHint").get("value")
        for c in root.iter(f"{{{SSD}}}Component")
    }
    assert hints == {"plant": "0.005", "filter": "0.005", "outer": "0.025", "inner": "0.005"}
    params = {
        p.get("name"): p[0].get("value")
        for c in root.iter(f"{{{SSD}}}Component")
        if c.get("name") == "plant"
        for p in c.iter("{http://ssp-standard.org/SSP1/SystemStructureParameterValues}Parameter")
    }
    assert params["phi0"] == "0.1" and params["psi0"] == "0.2"
    check_ssp(path)


def test_disturbances_become_signal_source_components(tmp_path, fmu_dir):
    table = 'disturbances = [{ to = "plant.tau_d", kind = "table", table = [[1.0, 0.05], [1.5, -0.05], [2.0, 0]] }]\n'
    step = 'disturbances = [{ to = "plant.tau_d", kind = "step", start = 0.5, value = 0.01 }]\n'
    scenarios = [
        load_scenario(SCENARIOS / "nlc_5ms.toml"),
        load_scenario(derived_scenario(tmp_path, "nlc_5ms", "t", table)),
        load_scenario(derived_scenario(tmp_path, "nlc_5ms", "s", step)),
    ]
    expected = [
        {"signal_plant_tau_d": {"kind": "pulse", "start": "8.0", "value": "0.1", "duration": "0.1", "period": "0.005"}},
        {"signal_plant_tau_d": {"kind": "table", "table": "1.0 0.05; 1.5 -0.05; 2.0 0.0", "period": "0.005"}},
        {"signal_plant_tau_d": {"kind": "step", "start": "0.5", "value": "0.01", "period": "0.005"}},
    ]
    for scenario, signals in zip(scenarios, expected):
        path = export_ssp(scenario, tmp_path / f"{scenario.name}.ssp", fmu_dir)
        check_ssp(path)
        with zipfile.ZipFile(path) as z:
            assert "resources/PendubotSignal.fmu" in z.namelist()
            root = ET.fromstring(z.read("SystemStructure.ssd"))
        params = {
            c.get("name"): {
                p.get("name"): p[0].get("value") for p in c.iter("{http://ssp-standard.org/SSP1/SystemStructureParameterValues}Parameter")
            }
            for c in root.iter(f"{{{SSD}}}Component")
            if c.get("name").startswith("signal_")
        }
        assert params == signals
        links = {
            (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            for c in root.iter(f"{{{SSD}}}Connection")
        }
        assert {(name, "y", "plant", name.split("_", 2)[2]) for name in signals} <= links
    assert main(["export-ssp", "nlc_5ms", "--out", str(tmp_path / "x.ssp"), "--fmu-dir", str(fmu_dir)]) == 0


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_exports_a_valid_ssp(path):
    assert schema_problems(system_structure(load_scenario(path))) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", covering(sorted(p.stem for p in SCENARIOS.glob("*.toml")), "jacobi"))
def test_libcosim_runs_the_scenarios_as_the_jacobi_master(tmp_path, fmu_dir, name):
    """libcosim gives the CSV of the master's in-process jacobi run, bit for bit, up to 10 s of each shipped
    scenario of one per feature of the FMU path (tests/scenario_cover.py: every block, parameter, period,
    sub-sampling, delay, disturbance kind, and the stop of a scenario that loses control under jacobi).
    The in-process jacobi run is the fmpy master's in FMU mode (the FMU path is the in-process path,
    tests/test_reference_csv.py), and for every scenario without a delay the recorded one (the same module)."""
    scenario = load_scenario(derived_scenario(tmp_path, name, name, ""))
    scenario.n_ticks = min(scenario.n_ticks, 2000)
    ours = run(scenario, "inprocess", tmp_path / "inprocess", plot=False, progress=False, ordering="jacobi")
    theirs = run_libcosim(scenario, tmp_path / "libcosim", fmu_dir, plot=False)
    assert (ours.ok, ours.message, ours.rows) == (theirs.ok, theirs.message, theirs.rows)
    assert theirs.csv_path.read_text() == ours.csv_path.read_text()


def _rewrite(src: Path, dst: Path, drop=None, edit=None):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename == drop:
                continue
            data = zin.read(item.filename)
            if item.filename == "SystemStructure.ssd" and edit:
                data = edit(data)
            zout.writestr(item, data)


def test_bad_ssp_archives_are_one_line_errors(tmp_path, fmu_dir, exportable):
    good = export_ssp(exportable, tmp_path / "good.ssp", fmu_dir)
    missing = tmp_path / "missing.ssp"
    _rewrite(good, missing, drop="resources/PendubotFilter.fmu")
    with pytest.raises(SspError) as err:
        check_ssp(missing)
    assert str(err.value) == f"{missing}: component 'filter': FMU 'resources/PendubotFilter.fmu' is missing from the archive"
    unknown = tmp_path / "unknown.ssp"
    _rewrite(good, unknown, edit=lambda d: d.replace(b'endConnector="yref"', b'endConnector="y_ref"'))
    with pytest.raises(SspError, match=r"unknown.ssp: connection \d+: component 'inner' has no variable 'y_ref'"):
        check_ssp(unknown)


def test_libcosim_agrees_with_the_fmpy_master_in_jacobi_ordering(tmp_path, fmu_dir, exportable):
    ours = run(exportable, "fmu", tmp_path / "fmpy", fmu_dir, plot=False, progress=False, ordering="jacobi")
    theirs = run_libcosim(exportable, tmp_path / "libcosim", fmu_dir, plot=False)
    assert ours.ok and theirs.ok
    a, b = read_columns(ours.csv_path), read_columns(theirs.csv_path)
    assert list(a) == list(b) and len(a["time"]) == 2001
    assert max(np.max(np.abs(a[k] - b[k])) for k in a) <= 1e-9
    # the orderings differ (one tick of delay per block): the comparison is not trivially satisfied
    seidel = read_columns(run(exportable, "inprocess", tmp_path / "gs", plot=False, progress=False).csv_path)
    assert np.max(np.abs(seidel["plant.psi"] - a["plant.psi"])) > 1e-4
    assert np.max(np.abs(a["outer.yref"])) > 0.01


def test_simulate_with_the_libcosim_engine(tmp_path, fmu_dir):
    path = derived_scenario(tmp_path, "nlc_25ms", "cli25", EXPORTABLE.replace("10.0", "2.0"))
    assert (
        main(["simulate", str(path), "--engine", "libcosim", "--out", str(tmp_path / "o"), "--fmu-dir", str(fmu_dir), "--no-plot", "-q"])
        == 0
    )
    data = read_columns(tmp_path / "o" / "cli25.csv")
    assert data["time"][-1] == 2.0 and "plant.phi" in data
    assert main(["simulate", "nowhere.toml", "--engine", "libcosim", "--out", str(tmp_path / "p"), "--fmu-dir", str(fmu_dir), "-q"]) == 2


def test_jacobi_ordering_already_delays_a_sub_sampled_node_by_one_period(tmp_path):
    delayed = run(
        load_scenario(derived_scenario(tmp_path, "nlc_25ms", "j1")), "inprocess", tmp_path, plot=False, progress=False, ordering="jacobi"
    )
    prompt = run(
        load_scenario(derived_scenario(tmp_path, "nlc_25ms", "j0", "[nodes.outer]\ndelay = 0\n")),
        "inprocess",
        tmp_path,
        plot=False,
        progress=False,
        ordering="jacobi",
    )
    assert delayed.ok and prompt.ok
    a, b = read_columns(delayed.csv_path), read_columns(prompt.csv_path)
    assert all(np.array_equal(a[k], b[k]) for k in a)


ISOLATED_SCRIPT = textwrap.dedent("""
    import importlib.util, json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    assert importlib.util.find_spec("pendubot_fmu") is None and importlib.util.find_spec("pythonfmu") is None
    paths = json.loads(sys.argv[1])
    fmus = {}
    for name, path in paths.items():
        md = read_model_description(path)
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        f.instantiate()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        if name == "plant":
            f.setReal([vr["phi0"], vr["psi0"]], [0.1, 0.2])
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus[name] = (f, vr)
    def get(name, *names):
        f, vr = fmus[name]
        return f.getReal([vr[n] for n in names])
    def step(name, k, inputs):
        f, vr = fmus[name]
        f.setReal([vr[n] for n in inputs], list(inputs.values()))
        f.doStep(k * 0.005, 0.005)
    for k in range(600):
        step("filter", k, dict(zip(("phi_meas", "psi_meas"), get("plant", "phi_meas", "psi_meas"))))
        state = dict(zip(("phi", "phid", "psi", "psid"), get("filter", "phi", "phid", "psi", "psid")))
        step("outer", k, state)
        step("inner", k, {**state, "yref": get("outer", "yref")[0]})
        step("plant", k, {"u": get("inner", "u")[0]})
    modules = {m: sys.modules[m].__file__ for m in ("pendubot_fmu.blocks", "pendubot_fmu.filters", "pythonfmu")}
    print(json.dumps({"phi": get("plant", "phi")[0], "psi": get("plant", "psi")[0], "modules": modules}))
    for f, _ in fmus.values():
        f.terminate()
        f.freeInstance()
""")


@pytest.fixture(scope="session")
def isolated_python(tmp_path_factory):
    """A virtual environment with numpy, scipy, control, osqp and fmpy, without the project or pythonfmu.

    The versions are the lock's (requirements.lock as constraints), not whatever the registry has today.
    """
    root = tmp_path_factory.mktemp("isolated")
    venv = root / "venv"
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run(
        [str(python), "-m", "pip", "install", "--quiet", "-c", str(lock_constraints(root)), "numpy", "scipy", "control", "osqp", "fmpy"],
        check=True,
    )
    return python


@pytest.mark.network
@pytest.mark.slow
def test_fmus_run_in_an_interpreter_without_the_project(tmp_path, fmu_dir, isolated_python):
    import json

    paths = {
        name: str(fmu_dir / f"Pendubot{kind}.fmu")
        for name, kind in (("plant", "Plant"), ("filter", "Filter"), ("outer", "NLC"), ("inner", "InnerLoop"))
    }
    workdir = tmp_path / "elsewhere"
    workdir.mkdir()
    result = subprocess.run(
        [str(isolated_python), "-c", ISOLATED_SCRIPT, json.dumps(paths)],
        cwd=workdir,
        capture_output=True,
        text=True,
        timeout=300,
        env={"PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert abs(report["phi"]) < 0.05 and abs(report["psi"]) < 0.3  # 3 s of the cascade: balanced
    for module, file in report["modules"].items():
        assert "/resources/" in file, (module, file)  # loaded from the FMU's own resources
