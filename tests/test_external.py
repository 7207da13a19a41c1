"""External FMUs as scenario nodes: a C controller FMU (not pythonfmu) in the NLC cascade (docs/byo_controller.md)."""

from __future__ import annotations

import importlib.util
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import derived_scenario, read_columns
from fmpy.validation import validate_fmu

from cosim.master import run
from cosim.runtime import NodeError
from cosim.scenario import ScenarioError, load_scenario
from pendubot_fmu.controllers import NLCOuter

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "byo_controller"
pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def _build_module():
    spec = importlib.util.spec_from_file_location("byo_build_fmu", EXAMPLE / "build_fmu.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def c_fmu(tmp_path_factory) -> Path:
    """NlcOuterC.fmu compiled from examples/byo_controller/nlc_outer.c with gcc."""
    return _build_module().build_fmu(tmp_path_factory.mktemp("cfmu") / "NlcOuterC.fmu")


def example(tmp_path: Path, c_fmu: Path, name: str, extra: str = "") -> Path:
    """The shipped example scenario with its FMU taken from ``c_fmu`` (relative to the derived file)."""
    if c_fmu != tmp_path / "NlcOuterC.fmu":
        shutil.copy(c_fmu, tmp_path / "NlcOuterC.fmu")
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{(EXAMPLE / "nlc_c.toml").as_posix()}"\nname = "{name}"\n[nodes.outer]\nfmu = "NlcOuterC.fmu"\n{extra}')
    return path


def test_the_c_fmu_validates_with_zero_problems(c_fmu):
    assert validate_fmu(str(c_fmu)) == []
    with zipfile.ZipFile(c_fmu) as z:
        assert "resources/pendubot_build.json" not in z.namelist()  # not one of ours


def test_c_outer_loop_balances_the_cascade_like_our_nlc(tmp_path, c_fmu, fmu_dir):
    scenario = load_scenario(example(tmp_path, c_fmu, "c_nlc"))
    outer = scenario.nodes["outer"]
    assert outer.source == tmp_path / "NlcOuterC.fmu" and outer.n_ticks == 1  # its DefaultExperiment step
    assert [v.name for v in outer.block_class.inputs] == ["phi", "phid", "psi", "psid"] and outer.block_class.feedthrough
    theirs = run(scenario, "fmu", tmp_path / "c", fmu_dir, plot=False, progress=False)
    ours = run(load_scenario(derived_scenario(tmp_path, "nlc_5ms", "py_nlc")), "fmu", tmp_path / "py", fmu_dir, plot=False, progress=False)
    assert theirs.ok and ours.ok, (theirs.message, ours.message)
    a, b = read_columns(theirs.csv_path), read_columns(ours.csv_path)
    assert list(a) == list(b) and len(a["time"]) == 3001
    # balanced after the 8 s touch: the NLC cascade's settling (report 5.2) leaves |phi| < 0.01 rad by 15 s
    assert abs(a["plant.phi"][-1]) < 0.01 and abs(a["plant.psi"][-1]) < 0.05
    # the same law with gains to the last digit of ours (python-control's place): only rounding differs
    gains = NLCOuter()
    exact = load_scenario(example(tmp_path, c_fmu, "c_exact", f"parameters = {{ K1 = {gains.K1!r}, K2 = {gains.K2!r} }}\n"))
    c = read_columns(run(exact, "fmu", tmp_path / "e", fmu_dir, plot=False, progress=False).csv_path)
    assert max(np.max(np.abs(c[k] - b[k])) for k in b) <= 1e-12
    assert max(np.max(np.abs(a[k] - b[k])) for k in b) <= 1e-6


def test_an_external_node_runs_as_an_fmu_in_inprocess_mode(tmp_path, c_fmu):
    scenario = load_scenario(example(tmp_path, c_fmu, "c_inproc", "period = 0.025\n"))
    assert scenario.nodes["outer"].n_ticks == 5
    result = run(scenario, "inprocess", tmp_path / "o", plot=False, progress=False)
    assert result.ok


@pytest.mark.parametrize(
    "extra, message",
    [
        (
            "parameters = { gain = 1.0 }\n",
            r"nodes.outer.parameters.gain: not a parameter of NlcOuterC.fmu \(parameters: K1, K2, J, J2, lambda_max\)",
        ),
        ('parameters = { K1 = "big" }\n', r"nodes.outer.parameters.K1: expected Real, got 'big'"),
        ("parameters = { J = -1.0 }\n", r"nodes.outer.parameters.J: must be >= 0 \(got -1.0\)"),
        ("period = 0.0075\n", r"nodes.outer.period: must be a positive integer multiple of 5 ms"),
    ],
)
def test_bad_parameters_and_periods_are_one_line_errors(tmp_path, c_fmu, extra, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(example(tmp_path, c_fmu, "bad", extra))


def test_connections_are_checked_against_the_fmus_causalities(tmp_path, c_fmu):
    path = example(tmp_path, c_fmu, "causality")
    path.write_text(path.read_text().replace("[nodes.outer]", 'connections = [["outer.phi", "inner.yref"]]\n[nodes.outer]'))
    with pytest.raises(ScenarioError, match=r"connections\[0\]\[0\]: mismatched causality: 'outer.phi' is an input"):
        load_scenario(path)
    path.write_text(path.read_text().replace('"outer.phi"', '"outer.eta1"'))
    with pytest.raises(ScenarioError, match=r"'outer.eta1': NlcOuterC.fmu has no input or output 'eta1'"):
        load_scenario(path)


def test_the_fmus_step_size_is_the_nodes_period(tmp_path, c_fmu):
    slow = tmp_path / "slow" / "NlcOuterC.fmu"
    slow.parent.mkdir()
    with zipfile.ZipFile(c_fmu) as zin, zipfile.ZipFile(slow, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'stepSize="0.005"', b'stepSize="0.025"')
            zout.writestr(item, data)
    assert load_scenario(example(slow.parent, slow, "slow")).nodes["outer"].n_ticks == 5
    assert load_scenario(example(slow.parent, slow, "slower", "period = 0.05\n")).nodes["outer"].n_ticks == 10
    with pytest.raises(
        ScenarioError,
        match=r"nodes.outer.period: 0.03 s is not a whole number of NlcOuterC.fmu's "
        r"step size 0.025 s",
    ):
        load_scenario(example(slow.parent, slow, "odd", "period = 0.03\n"))


def test_an_fmu_error_carries_the_fmus_log_line(tmp_path, c_fmu, fmu_dir):
    scenario = load_scenario(example(tmp_path, c_fmu, "loud", "parameters = { lambda_max = 1.5 }\n"))
    with pytest.raises(NodeError, match=r"NlcOuterC.fmu: .*NlcOuterC: lambda_max must be in \(0, 1\) \(got 1.5\)"):
        run(scenario, "fmu", tmp_path / "o", fmu_dir, plot=False, progress=False)


def test_missing_and_unreadable_fmus(tmp_path, c_fmu):
    path = tmp_path / "missing.toml"
    path.write_text(f'extends = "{(EXAMPLE / "nlc_c.toml").as_posix()}"\n[nodes.outer]\nfmu = "nowhere/X.fmu"\n')
    with pytest.raises(ScenarioError, match=r"nodes.outer.fmu: no such FMU .*nowhere/X.fmu"):
        load_scenario(path)
    (tmp_path / "nowhere").mkdir()
    (tmp_path / "nowhere" / "X.fmu").write_bytes(b"not a zip")
    with pytest.raises(ScenarioError, match=r"nodes.outer.fmu: X.fmu: not a readable FMU"):
        load_scenario(path)


def test_inherited_record_entries_the_new_node_lacks_are_dropped(tmp_path, c_fmu):
    derived_scenario(
        tmp_path,
        "nlc_5ms",
        "base",
        'record = ["plant.phi", "outer.yref", "outer.eta1"]\nlimits = { "plant.psi" = 1.5, "outer.eta2" = 1.0 }\n',
    )
    shutil.copy(c_fmu, tmp_path / "NlcOuterC.fmu")
    derived = tmp_path / "derived.toml"
    derived.write_text('extends = "base.toml"\n[nodes.outer]\nfmu = "NlcOuterC.fmu"\n')
    scenario = load_scenario(derived)
    assert [str(p) for p in scenario.record] == ["plant.phi", "outer.yref"]
    assert [str(p) for p in scenario.limits] == ["plant.psi"]
    # a derived scenario's own record is checked as written
    derived.write_text('record = ["outer.eta1"]\n' + derived.read_text())
    with pytest.raises(ScenarioError, match=r"record\[0\]: 'outer.eta1': NlcOuterC.fmu has no input or output"):
        load_scenario(derived)


@pytest.mark.slow
def test_an_external_fmu_is_carried_into_the_ssp_and_runs_in_libcosim(tmp_path, c_fmu, fmu_dir):
    from cosim.libcosim import run_libcosim
    from cosim.ssp import check_ssp, export_ssp

    scenario = load_scenario(example(tmp_path, c_fmu, "c_ssp"))
    path = export_ssp(scenario, tmp_path / "c.ssp", fmu_dir)
    check_ssp(path)
    with zipfile.ZipFile(path) as z:
        assert z.read("resources/outer/NlcOuterC.fmu") == c_fmu.read_bytes()
    scenario.n_ticks = 2000  # 10 s: through the touch at 8 s
    ours = run(scenario, "fmu", tmp_path / "fmpy", fmu_dir, plot=False, progress=False, ordering="jacobi")
    theirs = run_libcosim(scenario, tmp_path / "libcosim", fmu_dir, plot=False)
    assert ours.ok and theirs.ok
    a, b = read_columns(ours.csv_path), read_columns(theirs.csv_path)
    assert max(np.max(np.abs(a[k] - b[k])) for k in a) <= 1e-12


@pytest.fixture(scope="module")
def c_fmu3(tmp_path_factory) -> Path:
    """NlcOuterC3.fmu: the same controller as an FMI 3.0 FMU (examples/byo_controller/nlc_outer_fmi3.c)."""
    return _build_module().build_fmu(tmp_path_factory.mktemp("cfmu3") / "NlcOuterC3.fmu", "3.0")


def test_an_fmi3_controller_balances_the_cascade_like_the_fmi2_one(tmp_path, c_fmu, c_fmu3, fmu_dir):
    assert validate_fmu(str(c_fmu3)) == []
    fmi2 = load_scenario(example(tmp_path, c_fmu, "c2"))
    (tmp_path / "three").mkdir()
    shutil.copy(c_fmu3, tmp_path / "three" / "NlcOuterC3.fmu")
    path = tmp_path / "three" / "c3.toml"
    path.write_text(f'extends = "{(EXAMPLE / "nlc_c.toml").as_posix()}"\nname = "c3"\n[nodes.outer]\nfmu = "NlcOuterC3.fmu"\n')
    fmi3 = load_scenario(path)
    assert fmi3.nodes["outer"].block_class.info.fmi_version == "3.0" and fmi3.nodes["outer"].n_ticks == 1
    a = run(fmi3, "fmu", tmp_path / "a", fmu_dir, plot=False, progress=False)
    b = run(fmi2, "fmu", tmp_path / "b", fmu_dir, plot=False, progress=False)
    assert a.ok and b.ok
    x, y = read_columns(a.csv_path), read_columns(b.csv_path)
    assert max(np.max(np.abs(x[k] - y[k])) for k in x) == 0.0  # the same C law (nlc_law.h) behind both APIs
    fmi3.nodes["outer"].parameters["lambda_max"] = 1.5
    with pytest.raises(NodeError, match=r"NlcOuterC3.fmu: .*NlcOuterC3: lambda_max must be in \(0, 1\) \(got 1.5\)"):
        run(fmi3, "fmu", tmp_path / "c", fmu_dir, plot=False, progress=False)
    from cosim.libcosim import run_libcosim
    from cosim.ssp import SspError

    with pytest.raises(SspError, match=r"nodes.outer.fmu: NlcOuterC3.fmu is FMI 3.0; libcosim runs FMI 2.0 FMUs only"):
        run_libcosim(fmi3, tmp_path / "d", fmu_dir, plot=False)
