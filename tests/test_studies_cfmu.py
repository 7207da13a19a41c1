"""The studies on the C FMUs (``--fmu-kind c``, spec key ``fmu_kind``): the refusals before any run, the
results' hashes, and a small sweep, robustness table and region of attraction on the C twins with the
verdicts and metrics of the in-process Python blocks (slow: one child process with the pinned numerics)."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pendubot.cli import main
from pendubot.studies import roa
from pendubot.studies import robustness as rb

ROOT = Path(__file__).resolve().parents[1]
TWINS = "(C twins: channel, filter, inner"

SPEC = """base = "nlc_5ms"
{extra}metrics = ["lost", "max_abs_phi", "max_abs_psi", "success", "settling_time"]
[overrides]
duration = 3.0
disturbances = []
[[axes]]
field = "nodes.plant.parameters.phi0"
values = [0.05, 0.2]
[[axes]]
field = "nodes.outer.period"
name = "h_sub"
values = [0.005, 0.2]
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            ["robustness", "nlc", "cmpc", "--fmu-kind", "c"],
            "--fmu-kind c: cmpc at h_sub = 0.005 s (arm_bound_cmpc.toml): node 'outer': block 'cmpc' ",
        ),
        (
            ["robustness", "cmpc", "--h-sub", "0.2", "--fmu-kind", "c"],
            "c: cmpc at h_sub = 0.2 s (arm_bound_cmpc.toml): node 'outer': block 'cmpc' ",
        ),
        (
            ["roa", "cmpc", "--h-sub", "0.005", "--fmu-kind", "c"],
            "c: cmpc at h_sub = 0.005 s (arm_bound_cmpc.toml): node 'outer': block 'cmpc' ",
        ),
        (["sweep", "{cmpc}", "--fmu-kind", "c"], "cmpc.toml: --fmu-kind: node 'outer': block 'cmpc' "),
        (["sweep", "{cmpc_c}"], "cmpc_c.toml: fmu_kind: node 'outer': block 'cmpc' "),
        (["sweep", "{axis_cmpc}"], "axis_cmpc.toml: fmu_kind: block 'cmpc' "),
        (
            ["robustness", "--quick", "--fmu-kind", "c", "--mode", "inprocess"],
            "--fmu-kind: selects the FMUs of --mode fmu, got --mode inprocess",
        ),
        (["sweep", "{inprocess_c}"], "inprocess_c.toml: fmu_kind: the C twins run in mode 'fmu' only (mode is 'inprocess')"),
    ],
)
def test_a_config_without_c_twins_is_one_line_exit_2_before_anything_runs(tmp_path, capsys, argv, expected):
    specs = {
        "cmpc": 'base = "arm_bound_cmpc"\n[overrides]\nduration = 1.0\n',
        "cmpc_c": 'base = "arm_bound_cmpc"\nfmu_kind = "c"\n[overrides]\nduration = 1.0\n',
        "axis_cmpc": 'base = "nlc_5ms"\nfmu_kind = "c"\n[[axes]]\nfield = "nodes.outer.fmu"\nvalues = ["nlc", "cmpc"]\n',
        "inprocess_c": SPEC.format(extra='mode = "inprocess"\nfmu_kind = "c"\n'),
    }
    argv = [str(_write(tmp_path / f"{a[1:-1]}.toml", specs[a[1:-1]])) if a.startswith("{") else a for a in argv]
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert "no C twin" not in expected or TWINS in err
    assert not out.exists()


def test_the_c_twins_have_their_own_results_hash_and_the_other_modes_keep_theirs():
    configs = rb.select(rb.load_controllers(), ["nlc", "mpc2"], [0.005, 0.2])
    hashes = {
        (mode, kind): rb.job(configs, rb.QUICK_GRIDS, mode, 300, fmu_kind=kind).spec_hash
        for mode in ("inprocess", "fmu")
        for kind in ("python", "c")
    }
    assert hashes[("inprocess", "python")] == hashes[("inprocess", "c")]  # no FMU runs in-process
    assert len({hashes[("inprocess", "python")], hashes[("fmu", "python")], hashes[("fmu", "c")]}) == 3
    assert rb.job(configs, rb.QUICK_GRIDS, "fmu", 300).spec_hash == hashes[("fmu", "python")]  # python: the default
    grid = roa.Grid(n_phi=3, n_phid=3)
    assert roa.job(configs, grid, "fmu", 300, "c").spec_hash != roa.job(configs, grid, "fmu", 300).spec_hash
    assert roa.job(configs, grid, "fmu", 300, "c").fmu_kind == "c"


#: The robustness configurations of the slow test (one run per criterion each): a place design and an MPC.
ROBUSTNESS = (("nlc", 0.005), ("mpc2", 0.2))


def _robustness_points():
    configs = [c for c in rb.select(rb.load_controllers(), ["nlc", "mpc2"], [0.005, 0.2]) if (c.controller, c.h_sub) in ROBUSTNESS]
    chosen, seen = [], set()
    for point in rb.points(configs, rb.QUICK_GRIDS):
        key = (point.params["controller"], point.params["h_sub"], point.params["criterion"])
        if key not in seen:
            seen.add(key)
            chosen.append(point)
    return configs, chosen


def _child(out: Path) -> None:
    """The studies both ways on one LocalCluster of 2 workers (this process runs with the pinned numerics)."""
    from pendubot.studies.sweep import connect, run_sweep

    spec = _write(out / "spec.toml", SPEC.format(extra='mode = "inprocess"\n'))
    client, cluster = connect(None, 2)
    address = cluster.scheduler_address
    try:
        configs, chosen = _robustness_points()
        for kind, extra in (("c", ["--fmu-kind", "c", "--fmu-dir", str(out / "fmus_c")]), ("inprocess", [])):
            common = ["--scheduler", address, "--no-progress", *extra]
            assert main(["sweep", str(spec), "--out", str(out / f"sweep_{kind}"), *common]) == 0
            assert main(["roa", "lqr", "--grid", "3", "--out", str(out / f"roa_{kind}"), *common]) == 0
            mode, fmu_kind = ("fmu", "c") if kind == "c" else ("inprocess", "python")
            job = rb.job(configs, rb.QUICK_GRIDS, mode, 300, fmu_kind=fmu_kind)
            run_sweep(job, lambda: iter(chosen), out / f"robustness_{kind}", scheduler=address, fmu_dir=out / "fmus_c", progress=False)
    finally:
        client.close()
        cluster.close()


def _rows(folder: Path, columns: tuple[str, ...]) -> dict[str, dict]:
    """``run_id -> {status, metric: value}`` (NaN as the string "nan", so that rows compare with ``==``)."""
    rows = pq.read_table(folder / "results.parquet").to_pylist()
    return {r["run_id"]: {c: "nan" if isinstance(r[c], float) and math.isnan(r[c]) else r[c] for c in ("status", *columns)} for r in rows}


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed (the C FMUs are compiled for the study)")
def test_sweep_robustness_and_roa_on_the_c_fmus_give_the_in_process_verdicts_and_metrics(tmp_path):
    """Under the pinned numerics the C twins give the plant and filter columns of the Python blocks bit for bit
    (docs/fmus.md): the controllers' outputs differ by the designs' last bits only (place and Riccati designs to
    1.5e-13, the MPCs to 1.3e-6 V), below the DAC's quantisation step, so every metric of the plant's columns is
    bit-identical too."""
    from pinned_numerics import pinned_env

    child = subprocess.run(
        [sys.executable, __file__, "child", str(tmp_path)], env=pinned_env(), cwd=tmp_path, capture_output=True, text=True, timeout=1800
    )
    assert child.returncode == 0, child.stderr[-3000:]
    assert json.loads((tmp_path / "sweep_c" / "sweep.json").read_text())["fmu_kind"] == "c"
    from pendubot_fmu.fmi import cbuild

    for t in ("plant", "filter", "inner", "nlc", "lqr", "mpc2", "channel"):  # built once, shared by the three studies
        assert cbuild.is_current(cbuild.fmu_path(tmp_path / "fmus_c", t), t, windows=False)
    studies = {
        "sweep": ("lost", "max_abs_phi", "max_abs_psi", "success", "settling_time"),
        "roa": ("success", "lost", "max_abs_psi"),
        "robustness": ("success", "goal_success", "lost", "max_abs_phi", "max_abs_psi"),
    }
    sizes = {"sweep": 4, "roa": 9, "robustness": 12}
    for study, columns in studies.items():
        runs = "runs" if study == "roa" else ""
        c = _rows(tmp_path / f"{study}_c" / runs, columns)
        python = _rows(tmp_path / f"{study}_inprocess" / runs, columns)
        assert len(c) == sizes[study] and c.keys() == python.keys()
        assert {r["status"] for r in c.values()} == {"ok"}
        for run_id, row in python.items():
            assert c[run_id] == row, (study, run_id)
        assert any(r["success"] for r in c.values()), study


if __name__ == "__main__" and sys.argv[1:2] == ["child"]:
    sys.path.insert(0, str(ROOT / "tests"))
    _child(Path(sys.argv[2]))
