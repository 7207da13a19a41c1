"""The C twins (pendubot_fmu/c, docs/fmus.md "C twins"): one declaration with the Python blocks, rows
against the in-process Python blocks, fmpy validation, the rebuild from sources/, a host without Python,
the win64 binaries under Wine, and the CLI's refusals."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from conftest import read_columns
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.libcosim import run_libcosim
from cosim.master import run
from cosim.scenario import load_scenario
from pendubot import scenarios
from pendubot.cli import main
from pendubot_fmu.blocks import Var, variable_layout
from pendubot_fmu.fmi import cbuild
from pendubot_fmu.registry import BLOCKS

ROOT = Path(__file__).resolve().parents[1]
HOST_SOURCE = ROOT / "tests" / "hosts" / "fmi2_host.c"
#: Largest difference of a controller's output between the C twins and the Python blocks in a shipped scenario
#: under the pinned numerics (rad, V): "gain" for the place / LQR designs (measured 1.47e-13, lqr4_5ms), "mpc"
#: for the MPC twins, whose quasi-Newton iterations carry the ulps of their designs (measured 1.27e-6 V, mpc2_5ms;
#: the nonlinear MPC 9.8e-7 V, figA_2_nlmpc_c8_600ms).
CONTROLLER_ATOL = {"gain": 3e-13, "mpc": 3e-6}
CASCADE = ("plant", "filter", "nlc", "inner")


@pytest.fixture(scope="module")
def c_fmu_dir(tmp_path_factory) -> Path:
    """Every C twin as an FMI 2.0 FMU (with win64 binaries when mingw-w64 is installed), and the FMI 3.0 FMUs
    of the NLC cascade."""
    folder = tmp_path_factory.mktemp("cfmus")
    cbuild.build(folder, versions=("2.0",))
    cbuild.build(folder, types=CASCADE, versions=("3.0",))
    return folder


def c_scenarios() -> list[str]:
    """Every shipped scenario whose blocks all have C twins (more as twins are added)."""
    available = set(cbuild.twins())
    names = []
    for path in sorted((ROOT / "cosim" / "scenarios").glob("*.toml")):
        scenario = load_scenario(path)
        if all(n.source is None and n.fmu in available for n in scenario.nodes.values()):
            names.append(scenario.name)
    return names


def test_the_core_cascade_has_twins():
    assert {"plant", "filter", "inner", "pd", "nlc"} <= set(cbuild.twins())
    assert "nlc_5ms" in c_scenarios()


def run_both(c_fmu_dir: Path, out_dir: Path) -> dict[str, dict]:
    """Every scenario of :func:`c_scenarios` in-process on the Python blocks and in FMU mode on the C FMUs:
    ``{name: {"python": [ok, rows, message, csv], "c": [...]}}``."""
    found = {}
    for name in c_scenarios():
        scenario = load_scenario(scenarios.resolve(name))
        found[name] = {}
        for side, mode, fmus in (("python", "inprocess", "fmus"), ("c", "fmu", c_fmu_dir)):
            result = run(scenario, mode, out_dir / name / side, fmus, plot=False, progress=False)
            found[name][side] = [result.ok, result.rows, result.message, str(result.csv_path)]
    return found


@pytest.fixture(scope="module")
def pinned_runs(c_fmu_dir, tmp_path_factory) -> dict[str, dict]:
    """:func:`run_both` in one child process with the pinned numerics (tests/pinned_numerics.py), so that the
    Python blocks' last bits are the same on every x86-64 CPU."""
    from pinned_numerics import pinned_env

    out = tmp_path_factory.mktemp("pinned_runs")
    done = subprocess.run(
        [sys.executable, __file__, "rows", str(c_fmu_dir), str(out)], env=pinned_env(), capture_output=True, text=True, timeout=3000
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads((out / "runs.json").read_text())


@pytest.mark.parametrize("name", c_scenarios())
def test_c_fmus_give_the_rows_of_the_python_blocks(name, pinned_runs):
    """The same outcome and rows; the plant's and the filter's columns bit-identical; the controllers' outputs
    within CONTROLLER_ATOL: their gains and MPC designs are C algorithms for what python-control and SciPy
    solve with LAPACK, a few ulps apart (docs/fmus.md, "Agreement with the Python blocks"). Both run under
    the pinned numerics: elsewhere the Python blocks' last bits are the CPU's BLAS kernels', and a
    rounding residue's sign (the inner loop's ``c1 sign(psid)`` at rest, 0.75 V) can differ from the first
    tick, on the Python side alone."""
    scenario = load_scenario(scenarios.resolve(name))
    python, c = pinned_runs[name]["python"], pinned_runs[name]["c"]
    assert python[:3] == c[:3]
    a, b = read_columns(Path(python[3])), read_columns(Path(c[3]))
    exact = {n for n, node in scenario.nodes.items() if node.fmu in ("plant", "filter")}
    atol = CONTROLLER_ATOL["mpc" if any(n.fmu in ("mpc1", "mpc2", "nlmpc") for n in scenario.nodes.values()) else "gain"]
    for column in a:
        if column == "time" or column.split(".")[0] in exact:
            assert np.array_equal(a[column], b[column]), column
        else:
            np.testing.assert_allclose(b[column], a[column], rtol=0, atol=atol, err_msg=column)


def test_blocks_bit_identical_through_fmi(c_fmu_dir):
    """Plant (stiction, DAC, noise, both disturbance inputs, 3 substeps), filter and inner loop (also with its
    friction estimate) over a varied input sequence through the FMU: every output bit-identical to the
    Python block."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    rng = np.random.default_rng(3)
    cases = [
        (
            "plant",
            {"phi0": 0.3, "psi0": -0.2, "noise_std": 0.01, "seed": 7, "substeps": 3, "c2": 0.01},
            lambda k: [4.0 * np.sin(k / 30.0) + rng.normal(0, 0.5), 0.05 * (k % 50 < 5), rng.normal(0, 0.1)],
        ),
        ("filter", {"f_cut": 20.0, "order": 5}, lambda k: [np.pi * np.sin(k / 9.0) + rng.normal(0, 0.01), 2.5 * np.cos(k / 13.0)]),
        ("inner", {"eps": 0.07, "cos_min": 0.1}, lambda k: list(rng.normal(0, [0.5, 2.0, 1.5, 3.0, 0.2]))),
        # the friction estimate: the arm keeps turning one way for stretches of 0.5-1 s, reversing between
        # them, so rows enter, wait adapt_hold ticks and update the estimate, and the dead band resets it
        (
            "inner",
            {"adapt_friction": True, "adapt_hold": 5, "adapt_delay": 3, "adapt_forgetting": 0.99},
            lambda k: [
                0.05 * np.sin(k / 7.0),
                0.3 * np.cos(k / 7.0),
                0.4 * np.sin(k / 25.0),
                1.5 * np.cos(k / 25.0) + rng.normal(0, 0.05),
                0.0,
            ],
        ),
    ]
    for type_name, params, inputs in cases:
        cls = BLOCKS[type_name]
        block = cls(**params)
        path = cbuild.fmu_path(c_fmu_dir, type_name)
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=cls.model_name)
        fmu.instantiate()
        for name, value in params.items():
            setter = fmu.setBoolean if isinstance(value, bool) else fmu.setInteger if isinstance(value, int) else fmu.setReal
            setter([vr[name]], [value])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        real_out = [v for v in cls.outputs if v.type is float]
        int_out = [v for v in cls.outputs if v.type is not float]
        for k in range(400):
            u = [float(x) for x in inputs(k)]
            fmu.setReal([vr[v.name] for v in cls.inputs], u)
            fmu.doStep(k * 0.005, 0.005)
            y = block.step(k, 1, u)
            got = fmu.getReal([vr[v.name] for v in real_out]) + (fmu.getInteger([vr[v.name] for v in int_out]) if int_out else [])
            want = [y[cls.outputs.index(v)] for v in real_out + int_out]
            assert got == want, (type_name, k)
        fmu.terminate()
        fmu.freeInstance()


#: The nonlinear MPC's real-time iteration through FMI against the Python block, explicit terminal weight: NumPy's
#: 2 x 2 solves, products and norm are BLAS / LAPACK's (docs/c_blocks.md): lambda within this, about 10x the worst
#: of tests/test_c_blocks.py over the numerics settings (5.0e-16).
NLMPC_RTI_ATOL = 5e-15


@pytest.mark.parametrize(
    "params",
    [
        {"candidate": 8, "horizon": 0.5, "h_pred": 0.025},
        {"solver": "quasi-newton", "period": 0.025, "horizon": 0.5, "h_pred": 0.025, "max_iter": 20},
    ],
    ids=["rti", "quasi-newton"],
)
def test_nlmpc_through_fmi(c_fmu_dir, params):
    """The nonlinear MPC's C FMU against the Python block over 200 varied steps (explicit terminal weight, so
    no Riccati design): with the quasi-Newton solver every output bit-identical (Python float arithmetic in
    the twin's order), with the real-time iteration the states and step counts equal and lambda, yref within
    NLMPC_RTI_ATOL."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    params = {**params, "terminal": "explicit", "p11": 2.0, "p12": 0.3, "p22": 1.0}
    cls = BLOCKS["nlmpc"]
    block = cls(**params)
    path = cbuild.fmu_path(c_fmu_dir, "nlmpc")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=cls.model_name)
    fmu.instantiate()
    for name, value in params.items():
        if isinstance(value, str):
            fmu.setString([vr[name]], [value])
        else:
            (fmu.setInteger if isinstance(value, int) else fmu.setReal)([vr[name]], [value])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    rng = np.random.default_rng(5)
    h = block.n_ticks * 0.005
    for k in range(200):
        t = 0.01 * k
        u = [0.05 * np.sin(3 * t), 0.15 * np.cos(3 * t), 0.3 * np.sin(t) + rng.normal(0, 0.01), 0.3 * np.cos(t)]
        fmu.setReal([vr[v.name] for v in cls.inputs], u)
        fmu.doStep(k * h, h)
        want = block.step(k * block.n_ticks, block.n_ticks, u)
        got = fmu.getReal([vr[n] for n in ("yref", "lam", "eta1", "eta2", "grad_norm")]) + fmu.getInteger([vr["iterations"]])
        if block.p["solver"] == "quasi-newton":
            assert got == [want[0], want[1], want[2], want[3], want[5], want[4]], k
        else:
            assert abs(got[0] - want[0]) <= NLMPC_RTI_ATOL and abs(got[1] - want[1]) <= NLMPC_RTI_ATOL, k
            assert got[2:4] == list(want[2:4]) and got[5] == want[4], k
    fmu.terminate()
    fmu.freeInstance()


def test_every_c_fmu_validates(c_fmu_dir):
    for type_name in cbuild.twins():
        for version in ("2.0", "3.0") if type_name in CASCADE else ("2.0",):
            assert validate_fmu(str(cbuild.fmu_path(c_fmu_dir, type_name, version))) == [], (type_name, version)


def test_fmi3_twins_give_the_fmi2_rows(c_fmu_dir, tmp_path):
    """nlc_5ms with the FMI 3.0 C FMUs as external nodes: the rows of the FMI 2.0 C FMUs, to the byte."""
    base = load_scenario(scenarios.resolve("nlc_5ms"))
    lines = [f'extends = "{base.path}"', 'name = "nlc_5ms_fmi3"']
    for name, node in base.nodes.items():
        path = cbuild.fmu_path(c_fmu_dir, node.fmu, "3.0")
        params = ", ".join(f"{k} = {v!r}" for k, v in node.parameters.items())
        lines += [f"[nodes.{name}]", f'fmu = "{path}"', f"parameters = {{ {params} }}"]
    scenario_path = tmp_path / "fmi3.toml"
    scenario_path.write_text("\n".join(lines) + "\n")
    fmi3 = run(load_scenario(scenario_path), "fmu", tmp_path / "a", c_fmu_dir, plot=False, progress=False)
    fmi2 = run(base, "fmu", tmp_path / "b", c_fmu_dir, plot=False, progress=False)
    assert fmi3.ok and fmi3.rows == fmi2.rows == base.n_ticks + 1
    assert fmi3.csv_path.read_bytes().split(b"\n", 1)[1] == fmi2.csv_path.read_bytes().split(b"\n", 1)[1]


def test_fmu_state_get_set_and_serialise(c_fmu_dir):
    """Save the plant's FMU state, step on, restore it (directly and through serialisation): the same outputs again."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    path = cbuild.fmu_path(c_fmu_dir, "plant")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="PendubotPlant")
    fmu.instantiate()
    fmu.setReal([vr["phi0"], vr["noise_std"]], [0.3, 0.01])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    outputs = [vr[v.name] for v in BLOCKS["plant"].outputs if v.type is float]

    def advance(start):
        rows = []
        for k in range(start, start + 50):
            fmu.setReal([vr["u"]], [np.sin(k / 7.0)])
            fmu.doStep(k * 0.005, 0.005)
            rows.append(fmu.getReal(outputs))
        return rows

    advance(0)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    first = advance(50)
    fmu.setFMUstate(state)
    assert advance(50) == first
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    assert advance(50) == first
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)
    fmu.terminate()
    fmu.freeInstance()


def test_wrong_guid_and_missing_resources(c_fmu_dir):
    """A wrong GUID is refused (NULL, one log line); no resource location at all is fine (no crash)."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    path = cbuild.fmu_path(c_fmu_dir, "nlc")
    folder = extract(str(path))
    messages = []
    wrong = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=folder, modelIdentifier="PendubotNLC")
    with pytest.raises(Exception, match="instantiate"):
        wrong.instantiate(logger=lambda *args: messages.append(args[-1]))
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="PendubotNLC")
    fmu.fmuLocation = None
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.005)
    fmu.terminate()
    fmu.freeInstance()


def test_c_and_python_descriptions_agree_variable_by_variable():
    """The C modelDescription against the Python FMU's declaration: the same layout, names, value references,
    types, causality, variability, start values, units, descriptions, dependencies and default step."""
    for type_name in cbuild.twins():
        cls = BLOCKS[type_name]
        root = ElementTree.fromstring(cbuild.model_description(type_name))
        scalars = root.find("ModelVariables").findall("ScalarVariable")
        layout = variable_layout(cls)
        assert len(scalars) == len(layout)
        for vr, ((var, causality), element) in enumerate(zip(layout, scalars)):
            typed = element[0]
            assert (element.get("name"), int(element.get("valueReference")), element.get("causality"), typed.tag) == (
                var.name,
                vr,
                causality,
                var.fmi_type,
            )
            assert element.get("variability") == ("fixed" if causality == "parameter" else None if var.type is float else "discrete")
            assert typed.get("unit") == (var.unit if var.type is float and var.unit else None)
            if causality != "output":
                start = typed.get("start")
                expected = {float: float, int: int, str: str, bool: lambda s: s == "true"}[var.type](start)
                assert expected == var.default, (type_name, var.name)
        outputs = root.find("ModelStructure/Outputs").findall("Unknown")
        inputs = " ".join(str(i + 1) for i, (_, c) in enumerate(layout) if c == "input")
        assert [u.get("dependencies") for u in outputs] == [inputs if cls.feedthrough else ""] * len(cls.outputs)
        period = next(v for v in cls.all_parameters() if v.name == "period")
        assert float(root.find("DefaultExperiment").get("stepSize")) == period.default


def test_python_fmu_description_matches_the_c_one(fmu_dir):
    """The pythonfmu FMU of each twin's block: the same variables as the C description (name, value reference,
    causality, variability, type, start, unit, min/max)."""
    for type_name in cbuild.twins():
        python = read_model_description(str(fmu_dir / f"{BLOCKS[type_name].model_name}.fmu"))
        c = ElementTree.fromstring(cbuild.model_description(type_name)).find("ModelVariables")
        for pv, element in zip(python.modelVariables, c.findall("ScalarVariable"), strict=True):
            typed = element[0]
            assert (pv.name, pv.valueReference, pv.causality, pv.variability, pv.type) == (
                element.get("name"),
                int(element.get("valueReference")),
                element.get("causality"),
                element.get("variability") or "continuous",
                typed.tag,
            )
            assert (pv.unit, pv.min, pv.max) == (typed.get("unit"), typed.get("min"), typed.get("max")), pv.name
            if pv.causality != "output" and pv.type in ("Real", "Integer"):
                assert float(pv.start) == float(typed.get("start")), pv.name


def test_a_twin_that_lacks_a_parameter_fails_the_build(monkeypatch):
    """A block that declares a parameter its twin's struct lacks (the interfaces drifted): the build stops,
    naming it."""
    cls = BLOCKS["inner"]
    extra = Var("adaptive_gain", float, "", "a parameter the C twin does not have", 0.0)
    monkeypatch.setattr(cls, "parameters", cls.parameters + (extra,))
    with pytest.raises(cbuild.CTwinError, match="missing adaptive_gain"):
        cbuild.check_interface("inner")
    monkeypatch.setattr(cls, "parameters", tuple(dataclasses.replace(v, type=int) if v.name == "eps" else v for v in cls.parameters[:-1]))
    with pytest.raises(cbuild.CTwinError, match="'eps' is double"):
        cbuild.check_interface("inner")


def test_archive_layout(c_fmu_dir):
    with zipfile.ZipFile(cbuild.fmu_path(c_fmu_dir, "plant")) as z:
        names = set(z.namelist())
    assert {
        "modelDescription.xml",
        "binaries/linux64/PendubotPlant.so",
        "sources/PendubotPlant.c",
        "sources/blocks/plant.c",
        "sources/sim/plant.c",
        "sources/fmi/pb_fmi2.h",
    } <= names
    if cbuild.has_mingw():
        assert "binaries/win64/PendubotPlant.dll" in names
    with zipfile.ZipFile(cbuild.fmu_path(c_fmu_dir, "plant", "3.0")) as z:
        names3 = set(z.namelist())
    assert {"binaries/x86_64-linux/PendubotPlant.so", "sources/buildDescription.xml", "sources/fmi/pb_fmi3.h"} <= names3
    assert not any(n.startswith("resources/") and n.endswith(".py") for n in names)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed (fmpy's build_platform_binary)")
def test_rebuilt_from_sources_gives_the_same_rows(c_fmu_dir, tmp_path):
    """Delete the binaries of nlc_5ms's FMUs and of the FMI 3.0 plant, rebuild them from sources/ with fmpy
    (FMI 2.0: SourceFiles; FMI 3.0: buildDescription.xml), run nlc_5ms on the rebuilt FMUs: the same rows."""
    from fmpy.build import build_platform_binary

    rebuilt = tmp_path / "rebuilt"
    rebuilt.mkdir()
    scenario = load_scenario(scenarios.resolve("nlc_5ms"))
    paths = [cbuild.fmu_path(c_fmu_dir, t) for t in scenario.block_types] + [cbuild.fmu_path(c_fmu_dir, "plant", "3.0")]
    for path in paths:
        folder = tmp_path / path.parent.name / path.stem
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
        shutil.rmtree(folder / "binaries")
        build_dir = tmp_path / "build" / path.parent.name / path.stem
        build_dir.mkdir(parents=True)
        build_platform_binary(folder, build_dir=build_dir)
        fmi3 = path.parent.name == "fmi3"
        assert (folder / "binaries" / ("x86_64-linux" if fmi3 else "linux64") / f"{path.stem}.so").is_file()
        (rebuilt / path.parent.name).mkdir(exist_ok=True)
        with zipfile.ZipFile(rebuilt / path.parent.name / path.name if fmi3 else rebuilt / path.name, "w") as z:
            for item in sorted(folder.rglob("*")):
                if item.is_file():
                    z.write(item, item.relative_to(folder).as_posix())
    a = run(scenario, "fmu", tmp_path / "a", c_fmu_dir, plot=False, progress=False)
    b = run(scenario, "fmu", tmp_path / "b", rebuilt, plot=False, progress=False)
    assert a.csv_path.read_bytes() == b.csv_path.read_bytes()


def _host_runs(c_fmu_dir, tmp_path, binary_dir, suffix, command):
    """Run the C host on every C FMU for 200 steps; the outputs after them, as printed."""
    results = {}
    for type_name in cbuild.twins():
        cls = BLOCKS[type_name]
        path = cbuild.fmu_path(c_fmu_dir, type_name)
        folder = tmp_path / type_name
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
        md = read_model_description(str(path))
        real_out = [str(v.valueReference) for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        binary = folder / "binaries" / binary_dir / f"{cls.model_name}{suffix}"
        out = subprocess.run(
            [*command, str(binary), md.guid, str(folder / "resources"), "200", "0.005", *real_out],
            capture_output=True,
            text=True,
            timeout=120,
            env={},
        )
        assert out.returncode == 0, (type_name, out.stdout, out.stderr[-500:])
        line = next(x for x in out.stdout.splitlines() if x.startswith("values"))
        results[type_name] = [float(x) for x in line.split()[1:]]
        assert "allocations after fmi2Instantiate: 0" in out.stderr, (type_name, out.stderr[-300:])  # no heap after
    return results


def _fmpy_values(path: Path) -> list[float]:
    """The Real outputs of the FMU at ``path`` after 200 steps of 5 ms from its defaults, through fmpy."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(200):
        fmu.doStep(k * 0.005, 0.005)
    values = fmu.getReal([v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"])
    fmu.terminate()
    fmu.freeInstance()
    return values


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed (scripts/ci-apt-interop.sh)")
def test_c_host_without_python_runs_every_c_fmu(c_fmu_dir, tmp_path):
    """The C host under `env -i` (no PATH, no PYTHONHOME, no venv): every C FMU steps, with the values fmpy reads
    from the same FMU."""
    import fmpy

    host = tmp_path / "fmi2_host"
    subprocess.run(["gcc", "-std=c99", f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(HOST_SOURCE), "-o", str(host), "-ldl"], check=True)
    results = _host_runs(c_fmu_dir, tmp_path, "linux64", ".so", ["/usr/bin/env", "-i", str(host)])
    assert set(results) == set(cbuild.twins())
    for type_name, values in results.items():
        assert values == _fmpy_values(cbuild.fmu_path(c_fmu_dir, type_name)), type_name


#: The C twins whose win64 rows are not the linux64 rows to the bit under Wine, and the largest difference allowed
#: (rad and rad/s alike). The filter: its Butterworth gain, ``pow(warped, order)`` in the design, comes from
#: mingw-w64's own ``pow`` (linked into the DLL, so Windows gives the same), 1 ulp below glibc's correctly rounded
#: one for the defaults (order 3, eps = 0.05: 0x3ff10c376cb4031d against ...031e); measured over the 201 rows:
#: angles 8.9e-16 rad, velocity estimates 3.4e-14 rad/s (of 35 rad/s).
WINE_ATOL = {"filter": 1e-13}


def _host_jobs(c_fmu_dir: Path, folder: Path, binary_dir: str, suffix: str) -> tuple[Path, set[str]]:
    """The jobs file of ``fmi2_host --jobs`` (tests/hosts/fmi2_host.c): every C FMU unpacked into ``folder``,
    200 steps of 5 ms with its Real inputs driven by the host, every Real output recorded; and the twins that
    have Real inputs."""
    assert " " not in str(folder), "fmi2_host --jobs takes no blank in a path"
    lines, driven = [], set()
    for type_name in cbuild.twins():
        path = cbuild.fmu_path(c_fmu_dir, type_name)
        with zipfile.ZipFile(path) as z:
            z.extractall(folder / type_name)
        md = read_model_description(str(path))
        real = {
            c: ",".join(str(v.valueReference) for v in md.modelVariables if v.causality == c and v.type == "Real") or "-"
            for c in ("input", "output")
        }
        if real["input"] != "-":
            driven.add(type_name)
        binary = folder / type_name / "binaries" / binary_dir / f"{BLOCKS[type_name].model_name}{suffix}"
        lines.append(f"{type_name} {binary} {md.guid} {folder / type_name / 'resources'} 200 0.005 {real['input']} {real['output']}")
    jobs = folder / "jobs.txt"
    jobs.write_text("\n".join(lines) + "\n")
    return jobs, driven


def _job_rows(stdout: str) -> dict[str, list[str]]:
    """``fmi2_host --jobs`` output: ``{type: [row, ...]}``, each row its outputs' 64-bit patterns in hex; every
    job's ``allocations`` line says 0 (no heap after instantiation)."""
    rows: dict[str, list[str]] = {}
    for line in stdout.splitlines():
        kind, tag, rest = line.split(" ", 2)
        if kind == "row":
            k, bits = rest.split(" ", 1) if " " in rest else (rest, "")
            assert int(k) == len(rows.setdefault(tag, [])), line
            rows[tag].append(bits)
        else:
            assert kind == "allocations" and rest == "0", line
    return rows


@pytest.mark.slow
@pytest.mark.skipif(
    not cbuild.has_mingw() or shutil.which("wine") is None, reason="mingw-w64 or wine is not installed (scripts/ci-apt-cfmu.sh)"
)
def test_win64_binaries_under_wine_give_the_linux_rows(c_fmu_dir, tmp_path):
    """The C host cross-compiled for Windows loads every win64 binary in one Wine process and steps each 200 times
    with driven inputs: every row of every output has the bits of the linux64 binary's row in the Linux host, but
    the filter's (WINE_ATOL)."""
    import fmpy

    flags = ["-std=c99", "-ffp-contract=off", f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(HOST_SOURCE)]
    subprocess.run([cbuild.MINGW, *flags, "-o", str(tmp_path / "fmi2_host.exe")], check=True)
    subprocess.run(["gcc", *flags, "-o", str(tmp_path / "fmi2_host"), "-ldl"], check=True)
    found = {}
    for side, binary_dir, suffix, host in (
        ("windows", "win64", ".dll", [shutil.which("wine"), str(tmp_path / "fmi2_host.exe")]),
        ("linux", "linux64", ".so", [str(tmp_path / "fmi2_host")]),
    ):
        jobs, driven = _host_jobs(c_fmu_dir, tmp_path / side, binary_dir, suffix)
        env = {"WINEPREFIX": str(tmp_path / "wineprefix"), "WINEDEBUG": "-all", "HOME": str(tmp_path)} if side == "windows" else {}
        out = subprocess.run([*host, "--jobs", str(jobs)], capture_output=True, text=True, timeout=600, env=env)
        assert out.returncode == 0, (side, out.stdout[-500:], out.stderr[-1500:])
        found[side] = _job_rows(out.stdout)
    assert set(found["linux"]) == set(cbuild.twins())
    for type_name, rows in found["linux"].items():
        assert len(rows) == 201 and (len(set(rows)) > 1 or type_name not in driven), type_name  # driven outputs move
        if type_name not in WINE_ATOL:
            assert found["windows"][type_name] == rows, type_name
            continue
        linux, windows = (
            np.array([[int(b, 16) for b in r.split()] for r in x], dtype=np.uint64).view(np.float64)
            for x in (rows, found["windows"][type_name])
        )
        np.testing.assert_allclose(windows, linux, rtol=0, atol=WINE_ATOL[type_name], err_msg=type_name)


def test_scenario_asking_for_a_missing_twin_gets_one_line(tmp_path, capsys):
    assert "cmpc" not in cbuild.twins()
    assert main(["simulate", "arm_bound_cmpc", "--fmu-kind", "c", "--out", str(tmp_path / "out"), "--no-plot", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "block 'cmpc' has no C twin" in err[0]
    scenario = tmp_path / "s.toml"
    scenario.write_text('extends = "' + str(ROOT / "cosim/scenarios/arm_bound_cmpc.toml") + '"\nname = "s"\nfmu_kind = "c"\n')
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "out"), "--no-plot", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fmu_kind" in err[0] and "has no C twin" in err[0]
    assert not (tmp_path / "out").exists()


def test_simulate_with_c_fmus(c_fmu_dir, tmp_path):
    """`simulate --fmu-kind c` on current C FMUs (not rebuilt) and on an empty folder (built there)."""
    before = cbuild.fmu_path(c_fmu_dir, "nlc").stat().st_mtime_ns
    assert (
        main(["simulate", "nlc_5ms", "--fmu-kind", "c", "--fmu-dir", str(c_fmu_dir), "--out", str(tmp_path / "a"), "--no-plot", "-q"]) == 0
    )
    assert cbuild.fmu_path(c_fmu_dir, "nlc").stat().st_mtime_ns == before
    assert (
        main(["simulate", "pd_5ms", "--fmu-kind", "c", "--fmu-dir", str(tmp_path / "cf"), "--out", str(tmp_path / "b"), "--no-plot", "-q"])
        == 0
    )
    assert (tmp_path / "cf" / "PendubotPD.fmu").is_file() and (tmp_path / "b" / "pd_5ms.csv").is_file()


def _stop_at_fmu(folder: Path, fmi3: bool = False) -> Path:
    """StopAt.fmu (tests/fmus/stop_at.c; FMI 3.0: StopAt3.fmu, stop_at3.c): asks to end the simulation at its
    parameter stop_time."""
    import fmpy

    model, source = ("StopAt3", "stop_at3.c") if fmi3 else ("StopAt", "stop_at.c")
    root = folder / model
    binaries = root / "binaries" / ("x86_64-linux" if fmi3 else "linux64")
    binaries.mkdir(parents=True)
    shutil.copy(ROOT / "tests" / "fmus" / f"{model}.xml", root / "modelDescription.xml")
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-shared",
            "-fPIC",
            "-Wall",
            "-Werror",
            f"-I{Path(fmpy.__file__).parent / 'c-code'}",
            str(ROOT / "tests" / "fmus" / source),
            "-o",
            str(binaries / f"{model}.so"),
        ],
        check=True,
    )
    path = folder / f"{model}.fmu"
    with zipfile.ZipFile(path, "w") as z:
        for item in sorted(root.rglob("*")):
            if item.is_file():
                z.write(item, item.relative_to(root).as_posix())
    return path


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed (scripts/ci-apt-interop.sh)")
@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi", "libcosim", "fmi3"])
def test_a_node_that_asks_to_terminate_ends_the_run_in_order(c_fmu_dir, tmp_path, ordering):
    """fmi2DoStep -> fmi2Discard with fmi2Terminated at 2 s (FMI 3.0: terminateSimulation): the run ends there, ok,
    with the rows so far (the fmpy master in both orderings, libcosim on the SSP of the C FMUs)."""
    fmu = _stop_at_fmu(tmp_path, fmi3=ordering == "fmi3")
    assert validate_fmu(str(fmu)) == []
    base = load_scenario(scenarios.resolve("nlc_5ms"))
    path = tmp_path / "stop.toml"
    path.write_text(
        f'extends = "{base.path}"\nname = "stop"\nrecord = ["plant.phi", "stop.count"]\n'
        f'[nodes.stop]\nfmu = "{fmu}"\nparameters = {{ stop_time = 2.0 }}\n'
    )
    scenario = load_scenario(path)
    if ordering == "libcosim":
        result = run_libcosim(scenario, tmp_path / "out", c_fmu_dir, plot=False, fmu_kind="c")
    else:
        result = run(
            scenario,
            "fmu",
            tmp_path / "out",
            c_fmu_dir,
            plot=False,
            progress=False,
            ordering="gauss-seidel" if ordering == "fmi3" else ordering,
        )
    assert result.ok and result.message == "terminated by node 'stop' at t = 2.000 s"
    data = read_columns(result.csv_path)
    assert result.rows == len(data["time"]) == 401 and data["time"][-1] == 2.0
    assert data["stop.count"][-1] == 400.0


def test_libcosim_runs_the_ssp_of_c_fmus_as_the_fmpy_master(c_fmu_dir, tmp_path):
    """nlc_5ms (its finger touch from the signal source's twin) exported with the C FMUs only: libcosim gives the
    fmpy master's jacobi rows to the byte."""
    from cosim.ssp import export_ssp

    scenario = load_scenario(scenarios.resolve("nlc_5ms"))
    archive = export_ssp(scenario, tmp_path / "nlc.ssp", c_fmu_dir, "c")
    with zipfile.ZipFile(archive) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
        assert len(fmus) == 5
        for name in fmus:
            with zipfile.ZipFile(z.open(name)) as fmu:
                assert 'generationTool="pendubot-fmu (C twin)"' in fmu.read("modelDescription.xml").decode()
    theirs = run_libcosim(scenario, tmp_path / "libcosim", c_fmu_dir, plot=False, fmu_kind="c")
    ours = run(scenario, "fmu", tmp_path / "fmpy", c_fmu_dir, plot=False, progress=False, ordering="jacobi")
    assert theirs.ok and ours.ok and theirs.rows == ours.rows == scenario.n_ticks + 1
    assert theirs.csv_path.read_bytes() == ours.csv_path.read_bytes()


def test_one_parameter_set_name_applies_the_whole_system(tmp_path):
    """Every component's ParameterSet has the one name cosim.ssp.PARAMETER_SET (Ecos: --parameterSet scenario)."""
    from cosim.ssp import PARAMETER_SET, system_structure

    root = ElementTree.fromstring(system_structure(load_scenario(scenarios.resolve("nlc_5ms"))))
    names = {e.get("name") for e in root.iter("{http://ssp-standard.org/SSP1/SystemStructureParameterValues}ParameterSet")}
    assert names == {PARAMETER_SET} == {"scenario"}


def test_the_twins_defaults_are_the_declared_ones(c_fmu_dir):
    """Every parameter of every C FMU, read back after fmi2Instantiate (NAME_default_params), is its Var default."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    for type_name in cbuild.twins():
        cls = BLOCKS[type_name]
        path = cbuild.fmu_path(c_fmu_dir, type_name)
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=cls.model_name)
        fmu.instantiate()
        for var in cls.all_parameters():
            getter = {"Real": fmu.getReal, "Integer": fmu.getInteger, "Boolean": fmu.getBoolean, "String": fmu.getString}[var.fmi_type]
            value = getter([vr[var.name]])[0]
            assert (value.decode() if isinstance(value, bytes) else value) == var.default, (type_name, var.name)
        fmu.freeInstance()


if __name__ == "__main__" and sys.argv[1:2] == ["rows"]:
    runs = run_both(Path(sys.argv[2]), Path(sys.argv[3]))
    (Path(sys.argv[3]) / "runs.json").write_text(json.dumps(runs))
