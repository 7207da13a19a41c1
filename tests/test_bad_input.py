"""Bad input everywhere: one clear line, exit 2, nothing written; FMU calls that fail and stay failed.

Every kind of bad input has a test here: scenario files, unbounded work, CLI options, FMU calls,
NaN and inf. docs/errors.md is the contract these tests check.
"""

import json
import math
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS, derived_scenario, read_columns
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from cosim.master import run
from cosim.runtime import FMURuntime, InProcessRuntime, NodeError
from cosim.scenario import MAX_EXTENDS_DEPTH, MAX_FILE_BYTES, ScenarioError, load_scenario
from pendubot.cli import main
from pendubot_fmu.blocks import InputError
from pendubot_fmu.controllers.inner import InnerLoop
from pendubot_fmu.controllers.swingup import Supervisor
from pendubot_fmu.fmi.build import fmu_path
from pendubot_fmu.registry import BLOCKS

BASE = (SCENARIOS / "nlc_5ms.toml").as_posix()


def tree(root: Path) -> set[str]:
    """Every path under ``root`` (to prove that nothing was written)."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def write(tmp_path: Path, body: str, name: str = "bad.toml", extends: bool = True) -> Path:
    path = tmp_path / name
    path.write_text((f'extends = "{BASE}"\n' if extends else "") + body)
    return path


def refused(path: Path, expected: str) -> str:
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    message = str(err.value)
    assert expected in message and "\n" not in message, message
    return message


def cli_refuses(args: list[str], expected: str, capsys, root: Path) -> str:
    """``pendubot ARGS`` exits 2 with one stderr line containing ``expected`` and writes nothing under ``root``."""
    before = tree(root)
    code = main(args)
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.err.count("\n") == 1 and expected in captured.err, captured.err
    assert "Traceback" not in captured.err
    assert tree(root) == before
    return captured.err


# ---------------------------------------------------------------- scenario files: names and outputs


@pytest.mark.parametrize("name", ["../escape_name", "/abs/path", "a/b", "nul\u0000byte", "x" * 300, "..", ".", "with space", "semi;colon"])
def test_scenario_name_must_be_a_plain_file_name(tmp_path, capsys, name):
    path = write(tmp_path, f"name = {json.dumps(name)}\n")
    refused(path, f"{path}: name: must be a plain file name")
    cli_refuses(
        ["simulate", str(path), "--mode", "inprocess", "--out", str(tmp_path / "out")], "name: must be a plain file name", capsys, tmp_path
    )


def test_outputs_stay_in_out(tmp_path, capsys):
    path = write(tmp_path, 'name = "in.side-1"\nduration = 0.05\n')
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--mode", "inprocess", "--out", str(out), "-q", "--no-plot"]) == 0
    assert tree(tmp_path) == {"bad.toml", "out", "out/in.side-1.csv", "out/in.side-1.summary.json"}


def test_a_default_name_from_the_file_name_is_checked_too(tmp_path):
    path = tmp_path / "my scenario.toml"
    path.write_text(f'extends = "{BASE}"\n')
    refused(path, "name: must be a plain file name")


@pytest.mark.parametrize("node", ['"a,b"', '"a\\nb"', '"x y"'])
def test_node_names_are_plain_csv_column_prefixes(tmp_path, node):
    path = write(tmp_path, f'duration = 1.0\n[nodes.{node}]\nfmu = "nlc"\n', extends=False)
    refused(path, "a node name is 1 to 64 letters, digits")


# ---------------------------------------------------------------- scenario files: extends


def test_extends_must_name_a_toml_file(tmp_path):
    refused(write(tmp_path, 'extends = ""\nduration = 1.0\n', extends=False), "extends: expected the path of a .toml")
    refused(
        write(tmp_path, 'extends = "/etc/passwd"\nduration = 1.0\n', extends=False),
        "extends: expected the path of a .toml scenario, got '/etc/passwd'",
    )
    refused(write(tmp_path, 'extends = "/dev/zero"\nduration = 1.0\n', extends=False), "extends: expected the path of a .toml")


def test_extends_with_a_nul_byte(tmp_path):
    refused(write(tmp_path, 'extends = "a\\u0000b.toml"\nduration = 1.0\n', extends=False), "extends: the path contains a NUL byte")


@pytest.mark.timeout(30)
def test_fifos_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    refused(fifo, f"{fifo}: {fifo} is not a regular file")
    path = write(tmp_path, f'extends = "{fifo}"\nduration = 1.0\n', extends=False)
    refused(path, f"{path.resolve()}: extends: {fifo} is not a regular file")


def test_devices_are_refused(tmp_path):
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")
    refused(write(tmp_path, f'extends = "{zero}"\nduration = 1.0\n', extends=False), "is not a regular file")
    refused(zero, "is not a regular file")


def test_files_are_bounded_in_size(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * MAX_FILE_BYTES + "\n")
    refused(big, f"has {big.stat().st_size} bytes, at most {MAX_FILE_BYTES} allowed")
    refused(write(tmp_path, f'extends = "{big}"\nduration = 1.0\n', extends=False), "at most")


def test_extends_chains_are_bounded_in_depth(tmp_path):
    (tmp_path / "s0.toml").write_text(f'extends = "{BASE}"\n')
    for i in range(1, 1500):
        (tmp_path / f"s{i}.toml").write_text(f'extends = "s{i - 1}.toml"\n')
    refused(tmp_path / "s1499.toml", f"extends: more than {MAX_EXTENDS_DEPTH} levels of extends")
    assert load_scenario(tmp_path / f"s{MAX_EXTENDS_DEPTH - 1}.toml").name == f"s{MAX_EXTENDS_DEPTH - 1}"


def test_deep_nesting_is_refused(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("duration = 1.0\nx = " + "[" * 200_000 + "]" * 200_000 + "\n")
    refused(path, f"{path}: nested too deeply")


# ---------------------------------------------------------------- scenario files: types and values


@pytest.mark.parametrize("value", ["5", "[1, 2]", "{ a = 1 }", "true"])
def test_description_must_be_a_string(tmp_path, value):
    refused(write(tmp_path, f"description = {value}\n"), "description: expected a string")


@pytest.mark.parametrize("value", ['["nlc"]', "{ x = 1 }", "5"])
def test_fmu_must_be_a_known_name(tmp_path, value):
    refused(write(tmp_path, f"[nodes.outer]\nfmu = {value}\n"), "nodes.outer.fmu: unknown FMU")


def test_a_huge_period_is_refused_with_the_node_field(tmp_path, capsys):
    refused(write(tmp_path, "[nodes.outer]\nperiod = 20.0\n"), "nodes.outer.period: must be in (0, 10] (got 20.0)")
    path = write(tmp_path, "[nodes.outer]\nperiod = 1e300\n")
    refused(path, f"{path}: nodes.outer.period: must be")
    cli_refuses(["simulate", str(path), "--mode", "inprocess", "--out", str(tmp_path / "o")], "nodes.outer.period", capsys, tmp_path)


UNBOUNDED = {
    "duration": ("duration = 1e9\n", "duration: must be at most 86400 s"),
    # Finite, but 9e305 s / 5 ms overflows to inf (found by tests/test_fuzz.py): still one line.
    "duration near the float limit": ("duration = 8.98846567431158e+305\n", "duration: is too large to count in 5 ms ticks"),
    "period near the float limit": ("[nodes.outer]\nperiod = 1.7e308\n", "nodes.outer.period: "),
    "substeps": ("[nodes.plant.parameters]\nsubsteps = 1000000000\n", "nodes.plant.parameters.substeps: must be in [1, 1000]"),
    "cmpc horizon": (
        '[nodes.outer]\nfmu = "cmpc"\nparameters = { horizon = 1e5 }\n',
        "nodes.outer.parameters.h_pred: horizon / h_pred = 100000 s / 0.01 s = 1e+07 prediction steps, at most 2000 allowed",
    ),
    "mpc1 h_pred": ('[nodes.outer]\nfmu = "mpc1"\nparameters = { h_pred = 1e-9 }\n', "nodes.outer.parameters.h_pred: horizon / h_pred"),
    "mpc2 iterations": (
        '[nodes.outer]\nfmu = "mpc2"\nperiod = 0.025\nparameters = { max_iter = 1000000000, tol = 1e-300 }\n',
        "nodes.outer.parameters.max_iter: must be in [1, 1e+06]",
    ),
    "mpc2 tol": (
        '[nodes.outer]\nfmu = "mpc2"\nperiod = 0.025\nparameters = { tol = 1e-300 }\n',
        "nodes.outer.parameters.tol: must be >= 1e-15",
    ),
    "mpc1 budget per period": (
        '[nodes.outer]\nfmu = "mpc1"\nparameters = { max_iter = 501 }\n',
        "nodes.outer.parameters.max_iter: must be <= 500 for a 0.005 s period",
    ),
    "nlmpc budget per period": (
        '[nodes.outer]\nfmu = "nlmpc"\nperiod = 0.4\n'
        'parameters = { horizon = 0.8, h_pred = 0.02, max_iter = 251, solver = "quasi-newton" }\n',
        "nodes.outer.parameters.max_iter: max_iter * horizon / h_pred = 251 * 40 = 10040 must be <= 10000",
    ),
    "nlmpc rti budget per period": (
        '[nodes.outer]\nfmu = "nlmpc"\nparameters = { horizon = 0.5, h_pred = 0.005, newton_steps = 5 }\n',
        "nodes.outer.parameters.newton_steps: newton_steps * (horizon / h_pred + 5) = 5 * 105 = 525 must be <= 200",
    ),
    "cmpc budget per period": (
        '[nodes.outer]\nfmu = "cmpc"\nparameters = { max_iter = 4000 }\n',
        "nodes.outer.parameters.max_iter: max_iter x constraint nonzeros = 4000 x 1311",
    ),
    "cmpc moves": (
        '[nodes.outer]\nfmu = "cmpc"\nparameters = { n_moves = 100000 }\n',
        "nodes.outer.parameters.n_moves: must be in [1, 200]",
    ),
}


@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", sorted(UNBOUNDED))
def test_unbounded_work_is_refused_at_load(tmp_path, case):
    body, expected = UNBOUNDED[case]
    path = write(tmp_path, body)
    refused(path, f"{path}: {expected}")


def test_every_bound_is_declared_on_the_variables():
    """The bounds show in the generated reference (``pendubot blocks``)."""
    from pendubot.docs import interface_markdown

    text = interface_markdown()
    for needle in (
        "| `substeps` | parameter | Integer |  | 2 | [1, 1000] |",
        "| `n_moves` | parameter | Integer |  | 10 | [1, 200] |",
        "| `period` | parameter | Real | s | 0.005 | (0, 10] |",
        "horizon / h_pred at most 2000 steps",
        "at most 500 per 5 ms of the period",
        "at most 25000 per second of the period",
        "at most 2.5e+08 per second of the period",
        "| >= 1e-15 |",
    ):
        assert needle in text, needle


def test_long_runs_warn_with_the_csv_size_and_max_rows_refuses(tmp_path, capsys):
    path = write(tmp_path, 'name = "long"\nduration = 86400.0\n')
    err = cli_refuses(
        ["simulate", str(path), "--mode", "inprocess", "--out", str(tmp_path / "o"), "--max-rows", "1000"], "--max-rows: ", capsys, tmp_path
    )
    assert "writes 17280001 rows (86400 s), more than --max-rows 1000" in err
    from pendubot.options import check_csv_rows

    check_csv_rows(load_scenario(path), None, "simulate")
    warning = capsys.readouterr().err
    assert warning.count("\n") == 1 and "warning: long.csv will have 17280001 rows, about" in warning


# ---------------------------------------------------------------- NaN and inf in a run


def test_plus_and_minus_infinity_stop_a_run_like_nan(tmp_path):
    """The inner loop's requested acceleration v overflows to +inf (or -inf) from finite inputs: the run stops."""
    for sign, shown in ((1.0, "inf"), (-1.0, "-inf")):
        path = tmp_path / f"inf{shown}.toml"
        path.write_text(f"""
duration = 0.05
record = ["inner.v"]
disturbances = [
  {{ to = "inner.phi", kind = "step", start = 0.0, value = {-sign * 1e308} }},
  {{ to = "inner.phid", kind = "step", start = 0.0, value = 0.0 }},
  {{ to = "inner.psi", kind = "step", start = 0.0, value = 0.0 }},
  {{ to = "inner.psid", kind = "step", start = 0.0, value = 0.0 }},
  {{ to = "inner.yref", kind = "step", start = 0.0, value = {sign * 1e308} }},
]
[nodes.inner]
fmu = "inner"
""")
        result = run(load_scenario(path), "inprocess", tmp_path / shown, plot=False, progress=False)
        assert not result.ok and result.ticks == 0
        assert result.message == f"loss of control at t = 0.000 s: a recorded value is NaN or infinite ({shown})"


def test_an_early_stop_prints_one_stderr_line(tmp_path):
    """In its own process: the CLI's logging setup is what a user gets (pytest captures logging otherwise)."""
    import subprocess
    import sys

    extra = "[nodes.inner.parameters]\neps = 0.05\n[nodes.outer.parameters]\ndrop_phid = true\n"
    path = derived_scenario(tmp_path, "nlc_5ms", "lost_one_line", extra)
    proc = subprocess.run(
        [sys.executable, "-m", "pendubot.cli", "simulate", str(path), "--mode", "inprocess", "--out", str(tmp_path / "out"), "--no-plot"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 1 and proc.stderr.count("\n") == 1, proc.stderr
    assert "FAILED: loss of control" in proc.stderr


# ---------------------------------------------------------------- CLI options

DESIGN = [
    (["--h-sub", "0"], "--h-sub: must be a positive integer multiple of 5 ms"),
    (["--h-sub", "-1"], "--h-sub: must be a positive integer multiple of 5 ms"),
    (["--h-sub", "nan"], "--h-sub: must be a finite number of seconds"),
    (["--h-sub", "100"], "--h-sub: must be at most 10 s"),
    (["--eps", "0"], "--eps: the inner-loop time constant eps (s) must be finite and > 0 (got 0.0)"),
    (["--eps", "-1"], "--eps: the inner-loop time constant eps (s) must be finite and > 0 (got -1.0)"),
    (["--g2", "-0.36"], "--g2: the pendulum's gravity torque g2 (N m) must be finite and > 0 (got -0.36)"),
    (["--g2", "0"], "--g2: the pendulum's gravity torque g2 (N m) must be finite and > 0 (got 0.0)"),
    (["--q", "nan"], "--q: the weight q of Q = q I must be finite and > 0 (got nan)"),
    (["--poles", "1", "-1"], "--poles: must be finite and < 0"),
    (["--candidate", "12"], "--candidate: must be one of 1, 2, 3, 4, 5, 6, 7, 8, 9"),
]


@pytest.mark.parametrize("args, expected", DESIGN, ids=[" ".join(a) for a, _ in DESIGN])
def test_design_options(tmp_path, capsys, monkeypatch, args, expected):
    monkeypatch.chdir(tmp_path)
    cli_refuses(["design", *args], expected, capsys, tmp_path)


def test_validate_with_a_corrupt_fmu(tmp_path, capsys, fmu_dir):
    folder = tmp_path / "fmus"
    folder.mkdir()
    shutil.copy(fmu_path(fmu_dir, "inner"), folder)
    (folder / "Broken.fmu").write_bytes(b"PK\x03\x04 not really a zip")
    cli_refuses(["validate", "--dir", str(folder)], f"--dir: {folder / 'Broken.fmu'} is not an FMU", capsys, tmp_path)


def test_simulate_with_an_unwritable_fmu_dir_or_out(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cli_refuses(
        ["simulate", "nlc_5ms", "--fmu-dir", str(blocker / "fmus"), "--out", str(tmp_path / "o")],
        f"--fmu-dir: cannot create {blocker / 'fmus'}: {blocker} is not a folder",
        capsys,
        tmp_path,
    )
    cli_refuses(
        ["simulate", "nlc_5ms", "--mode", "inprocess", "--out", str(blocker)],
        f"--out: {blocker} exists and is not a folder",
        capsys,
        tmp_path,
    )


def test_simulate_with_a_read_only_fmu_dir(tmp_path, capsys, monkeypatch):
    """``os.access`` says yes to root everywhere; the build's own OSError is then the one line."""
    monkeypatch.chdir(tmp_path)
    import pendubot_fmu.fmi.build as build_module

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(build_module, "build", refuse)
    cli_refuses(
        ["simulate", "nlc_5ms", "--fmu-dir", str(tmp_path / "f"), "--out", str(tmp_path / "o")],
        f"--fmu-dir: cannot build the FMUs in {tmp_path / 'f'}: Permission denied",
        capsys,
        tmp_path,
    )


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0.007", "1e300"])
def test_hil_duration(tmp_path, capsys, monkeypatch, value):
    monkeypatch.chdir(tmp_path)
    cli_refuses(["hil", "nlc_5ms", "--rig", "udp:127.0.0.1:9", "--duration", value], "--duration: ", capsys, tmp_path)


@pytest.mark.parametrize("mode", ["inprocess", "fmu"])
@pytest.mark.parametrize("spec", ["udp:127.0.0.1:99999", "udp:127.0.0.1:0", "udp::5000", "udp:127.0.0.1:x"])
def test_hil_rig_port(tmp_path, capsys, monkeypatch, spec, mode):
    monkeypatch.chdir(tmp_path)  # fmu mode would build into ./fmus before opening the rig
    expected = "--rig: port 0 is not a rig's port" if spec.endswith(":0") else "--rig: expected HOST:PORT"
    cli_refuses(["hil", "nlc_5ms", "--mode", mode, "--rig", spec], expected, capsys, tmp_path)


@pytest.mark.parametrize("udp", ["99999", "127.0.0.1:70000", "127.0.0.1:-1", "host:"])
def test_rig_emulator_port(tmp_path, capsys, monkeypatch, udp):
    monkeypatch.chdir(tmp_path)
    cli_refuses(["rig-emulator", "--udp", udp], "--udp: expected HOST:PORT with an IPv4 host and a port 0..65535", capsys, tmp_path)


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--mode", "inprocess"], "--mode: the libcosim engine runs FMUs only ('fmu'), got 'inprocess'"),
        (["--ordering", "gauss-seidel"], "--ordering: the libcosim engine has its own 'jacobi' ordering only"),
    ],
)
def test_libcosim_refuses_what_it_does_not_honour(tmp_path, capsys, monkeypatch, args, expected):
    monkeypatch.chdir(tmp_path)
    cli_refuses(["simulate", "nlc_5ms", "--engine", "libcosim", "--out", str(tmp_path / "o"), *args], expected, capsys, tmp_path)


def test_version(capsys):
    import importlib.metadata

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"pendubot {importlib.metadata.version('pendubot-fmu')}\n"


def test_max_rows_must_be_positive(tmp_path, capsys):
    cli_refuses(
        ["simulate", "nlc_5ms", "--mode", "inprocess", "--out", str(tmp_path / "o"), "--max-rows", "0"],
        "--max-rows: must be a positive number of rows",
        capsys,
        tmp_path,
    )


def test_reproduce_refuses_an_output_folder_it_cannot_write(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    cli_refuses(["reproduce", "--quick", "--out", str(tmp_path / "file")], "--out: ", capsys, tmp_path)
    cli_refuses(
        ["reproduce", "--quick", "--out", str(tmp_path / "file" / "sub")],
        f"--out: cannot create {tmp_path / 'file' / 'sub'}: {tmp_path / 'file'} is not a folder",
        capsys,
        tmp_path,
    )
    cli_refuses(
        ["reproduce", "--quick", "--mode", "fmu", "--out", str(tmp_path / "o"), "--fmu-dir", str(tmp_path / "file")],
        "--fmu-dir: ",
        capsys,
        tmp_path,
    )


@pytest.mark.parametrize(
    "fmu, expected",
    [
        ('["outer.fmu"]', "unknown FMU ['outer.fmu']"),  # a list (unhashable) is no path
        ('"a\\u0000b.fmu"', "the path contains a NUL byte"),
        ('"folder.fmu"', "folder.fmu is not a regular file"),
        ('"big.fmu"', "bytes, at most 268435456 allowed"),
    ],
)
def test_external_fmu_paths_get_the_scenario_guards(tmp_path, fmu, expected):
    from cosim.external import MAX_FMU_BYTES

    (tmp_path / "folder.fmu").mkdir()
    with open(tmp_path / "big.fmu", "wb") as f:  # sparse: no disk used
        f.truncate(MAX_FMU_BYTES + 1)
    path = derived_scenario(tmp_path, "nlc_5ms", "ext", f"[nodes.outer]\nfmu = {fmu}\n")
    with pytest.raises(ScenarioError, match="nodes.outer.fmu: ") as exc:
        load_scenario(path)
    assert expected in str(exc.value) and "\n" not in str(exc.value)


# ---------------------------------------------------------------- summary.json


def test_summary_has_parameters_versions_metrics_and_units(tmp_path, capsys):
    path = derived_scenario(tmp_path, "nlc_5ms", "summ", "duration = 3.0\n")
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--mode", "inprocess", "--out", str(out), "-q", "--no-plot"]) == 0
    summary = json.loads((out / "summ.summary.json").read_text())
    nodes = summary["scenario"]["nodes"]
    assert nodes["inner"]["parameters"]["eps"] == 0.05 and nodes["inner"]["fmu"] == "inner"  # defaults resolved
    assert nodes["plant"]["parameters"]["encoder_bits"] == 14 and nodes["outer"]["period_s"] == 0.005
    assert summary["scenario"]["disturbances"] == [  # nlc_5ms's pulse as breakpoints
        {"to": "plant.tau_d", "kind": "pulse", "breakpoints": [[8.0, 0.1], [8.1, 0.0]]}
    ]
    versions = summary["versions"]
    for package in ("pendubot-fmu", "numpy", "scipy", "control", "fmpy", "pythonfmu", "python"):
        assert versions[package], package
    header = (out / "summ.csv").read_text().splitlines()[0].split(",")
    assert list(summary["columns"]) == header  # the CSV keeps its single header line
    assert summary["columns"]["time"] == "s" and summary["columns"]["plant.phi"] == "rad"
    assert summary["columns"]["inner.u"] == "V" and summary["columns"]["plant.phid"] == "rad/s"
    metrics = summary["metrics"]
    data = read_columns(out / "summ.csv")
    assert metrics["max_abs_psi"] == pytest.approx(np.max(np.abs(data["plant.psi"])))
    assert metrics["max_abs_phi"] == pytest.approx(np.max(np.abs(data["plant.phi"])))
    assert metrics["rms_voltage"] == pytest.approx(np.sqrt(np.mean(data["plant.u_applied"] ** 2)))
    assert 0.0 < metrics["settling_time_s"] < 3.0 and metrics["caught"] is None


@pytest.mark.slow
def test_summary_of_a_swing_up_says_whether_it_was_caught(tmp_path):
    path = derived_scenario(tmp_path, "supervised_nlc", "caught", "duration = 3.0\n")
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--mode", "inprocess", "--out", str(out), "-q", "--no-plot"]) == 0
    assert json.loads((out / "caught.summary.json").read_text())["metrics"]["caught"] is True


# ---------------------------------------------------------------- blocks: NaN and inf inputs, voltages

BAD_VALUES = (math.nan, math.inf, -math.inf)


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_non_finite_inputs_are_refused_naming_the_input(type_name):
    cls = BLOCKS[type_name]
    for i, var in enumerate(cls.inputs):
        if var.type is not float:
            continue
        for value in BAD_VALUES:
            runtime = InProcessRuntime(_node(type_name))
            u = [v.default for v in cls.inputs]
            runtime.step(0, runtime.block.n_ticks, u)
            u[i] = value
            with pytest.raises(InputError) as err:
                runtime.step(runtime.block.n_ticks, runtime.block.n_ticks, u)
            assert err.value.name == var.name and f"input '{var.name}' is {value}" in str(err.value)


@pytest.mark.parametrize("cls", [InnerLoop, Supervisor], ids=["inner", "supervisor"])
def test_the_voltage_blocks_never_output_a_non_finite_voltage(cls):
    """Even past the input guard (a block stepped directly), every input NaN, inf or -inf: a finite u or an error."""
    for i in range(len(cls.inputs)):
        for value in BAD_VALUES:
            block = cls(calibrate=False) if cls is Supervisor else cls()
            u = [0.1, 0.0, 0.2, 0.0, 0.0, 0.0][: len(cls.inputs)]
            u[i] = value
            for tick in range(0, 5):
                try:
                    volts = block.step(tick, 1, list(u))[0]
                except (ValueError, ArithmeticError):
                    break
                assert math.isfinite(volts) and abs(volts) <= 5.0


def _node(type_name: str, **params):
    from cosim.scenario import Node

    period = {"cmpc": 0.05, "nlmpc": 0.4}.get(type_name, 0.005)
    extra = {"nlmpc": {"horizon": 0.8, "h_pred": 0.02}, "cmpc": {"horizon": 1.0}}.get(type_name, {})
    return Node(type_name, type_name, BLOCKS[type_name], {**extra, **params}, round(period / 0.005), 0)


# ---------------------------------------------------------------- FMU calls


class Host:
    """A bare FMI host on fmpy for one FMU, keeping every log message."""

    def __init__(self, md, directory, guid=None):
        from cosim.runtime import fmi2_callbacks

        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages = []
        self.callbacks = fmi2_callbacks(lambda status, text: self.messages.append(text))
        self.fmu = FMU2Slave(
            guid=guid or md.guid, unzipDirectory=directory, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="host"
        )
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)

    def init(self):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def fails(self, call, *args) -> str:
        """Call ``fmu.<call>(*args)``; it must fail. Returns the last log message."""
        with pytest.raises(FMICallException):
            getattr(self.fmu, call)(*args)
        return self.messages[-1]

    def close(self):
        from cosim.runtime import release_callbacks

        self.fmu.freeInstance()
        release_callbacks(self.callbacks)


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_fmu_refuses_non_finite_inputs_at_the_step_where_they_arrive(unpacked_fmus, type_name):
    md, directory = unpacked_fmus[type_name]
    cls = BLOCKS[type_name]
    node = _node(type_name)
    h = node.period
    for k, var in enumerate(v for v in cls.inputs if v.type is float):
        value = BAD_VALUES[k % 3]
        host = Host(md, directory)
        for name, param in node.parameters.items():
            host.fmu.setReal([host.vr[name]], [param])
        host.fmu.setReal([host.vr["period"]], [h])
        host.init()
        host.fmu.doStep(0.0, h)
        host.fmu.setReal([host.vr[var.name]], [value])
        message = host.fails("doStep", h, h)
        assert f"input '{var.name}' is {value}" in message, message
        later = host.fails("getReal", [host.vr[cls.outputs[0].name]])  # latched
        assert "refused after an earlier fatal error (fmi2DoStep failed" in later
        host.close()


def test_fmu_calling_sequence(unpacked_fmus):
    md, directory = unpacked_fmus["inner"]
    host = Host(md, directory)
    assert "fmi2DoStep before initialisation" in host.fails("doStep", 0.0, 0.005)
    host.close()

    host = Host(md, directory).init()
    host.fmu.doStep(0.0, 0.005)
    host.fmu.terminate()
    assert len(host.fmu.getReal([host.vr["u"]])) == 1  # reading the final values is allowed
    assert "fmi2DoStep after fmi2Terminate" in host.fails("doStep", 0.005, 0.005)
    host.close()

    host = Host(md, directory).init()
    host.fmu.terminate()
    assert "fmi2SetReal after fmi2Terminate" in host.fails("setReal", [host.vr["yref"]], [0.1])
    host.close()

    host = Host(md, directory).init()
    host.fmu.doStep(0.0, 0.005)
    assert "previous step ended at 0.005 s" in host.fails("doStep", 0.0, 0.005)
    host.close()

    host = Host(md, directory).init()
    assert "parameters are fixed after initialisation" in host.fails("setReal", [host.vr["eps"]], [0.1])
    host.close()

    host = Host(md, directory)
    host.fmu.setupExperiment(startTime=0.0)
    assert "fmi2ExitInitializationMode is not allowed before fmi2EnterInitializationMode" in host.fails("exitInitializationMode")
    host.close()


@pytest.mark.parametrize(
    "step, expected",
    [
        (math.nan, "communication step: must be a finite number of seconds (got nan)"),
        (math.inf, "communication step: must be a finite number of seconds (got inf)"),
        (-0.005, "communication step: must be a positive integer multiple of 5 ms (got -0.005 s)"),
        (0.0, "communication step: must be a positive integer multiple of 5 ms (got 0.0 s)"),
        (0.0075, "communication step 0.0075 s is not a whole number of its period 0.005 s"),
        (10.005, "communication step 10.005 s exceeds the bound of 10 s (MAX_PERIOD"),  # k periods, bounded
        (1e300, "communication step 1e+300 s exceeds the bound of 10 s (MAX_PERIOD"),
    ],
)
def test_fmu_step_sizes(unpacked_fmus, step, expected):
    md, directory = unpacked_fmus["inner"]
    host = Host(md, directory).init()
    assert expected in host.fails("doStep", 0.0, step)
    host.close()


def test_fmu_step_of_max_period_runs_k_periods(unpacked_fmus):
    md, directory = unpacked_fmus["inner"]
    host = Host(md, directory).init()
    host.fmu.doStep(0.0, 10.0)  # 2000 periods of 5 ms, inputs held
    host.fmu.doStep(10.0, 0.005)
    host.close()


@pytest.mark.parametrize("time", [math.nan, math.inf])
def test_fmu_communication_points(unpacked_fmus, time):
    md, directory = unpacked_fmus["inner"]
    host = Host(md, directory).init()
    assert f"communication point {time} s is not finite" in host.fails("doStep", time, 0.005)
    host.close()


@pytest.mark.parametrize("type_name", sorted(BLOCKS))
def test_fmu_state_functions_fail_as_declared(unpacked_fmus, type_name):
    md, directory = unpacked_fmus[type_name]
    assert md.coSimulation.canGetAndSetFMUstate is False and md.coSimulation.canSerializeFMUstate is False
    host = Host(md, directory)
    node = _node(type_name)
    for name, param in node.parameters.items():
        host.fmu.setReal([host.vr[name]], [param])
    host.fmu.setReal([host.vr["period"]], [node.period])
    host.init()
    assert "fmi2GetFMUstate is not supported (canGetAndSetFMUstate is false)" in host.fails("getFMUstate")
    assert "refused after an earlier fatal error (fmi2GetFMUstate failed" in host.fails("doStep", 0.0, node.period)
    host.close()


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "type_name, params, expected",
    [
        ("plant", {"substeps": 100_000_000}, "substeps: must be in [1, 1000]"),
        ("cmpc", {"horizon": 1000.0}, "h_pred: horizon / h_pred = 1000 s / 0.01 s = 100000 prediction steps"),
    ],
)
def test_fmu_bounds_work_at_initialisation(fmu_dir, type_name, params, expected):
    node = _node(type_name, **params)
    with pytest.raises(NodeError) as err:
        FMURuntime(node, fmu_path(fmu_dir, type_name), 1.0)
    assert expected in str(err.value)


def test_an_fmu_with_empty_resources_is_refused_before_instantiation(tmp_path, fmu_dir):
    broken = tmp_path / "PendubotPlant.fmu"
    with zipfile.ZipFile(fmu_path(fmu_dir, "plant")) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("resources/") or item.filename == "resources/":
                zout.writestr(item, zin.read(item.filename))
        zout.writestr("resources/", b"")
    with pytest.raises(NodeError, match="resources/slavemodule.txt is missing"):
        FMURuntime(_node("plant"), broken, 1.0)


def test_a_missing_slave_script_is_refused(tmp_path, fmu_dir):
    broken = tmp_path / "PendubotPlant.fmu"
    with zipfile.ZipFile(fmu_path(fmu_dir, "plant")) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            if item.filename != "resources/pendubot_plant_fmu.py":
                zout.writestr(item, zin.read(item.filename))
    with pytest.raises(NodeError, match="resources/pendubot_plant_fmu.py named by resources/slavemodule.txt"):
        FMURuntime(_node("plant"), broken, 1.0)
