"""Sweeps: spec checks, deterministic points and seeds, Dask runs, resumption, error and timeout rows."""

import csv
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pendubot.cli import main
from pendubot.studies.sweep import batch_size
from pendubot.studies.sweep_spec import Point, load_spec, spec_points

METRICS = """
import time

def final_psi(columns, scenario):
    return float(columns["plant.psi"][-1])

def picky(columns, scenario):
    if abs(columns["plant.phi"][0] - 0.3) < 1e-9:
        raise ValueError("phi0 = 0.3 is refused")
    return 1.0

def slow(columns, scenario):
    if abs(columns["plant.phi"][0] - 0.3) < 1e-9:
        time.sleep(120)
    return 0.0

def moody(columns, scenario):
    if abs(columns["plant.phi"][0] - 0.25) < 1e-9:
        time.sleep(120)
    return picky(columns, scenario)
"""

SPEC = """{extra}base = "nlc_5ms"
mode = "inprocess"
timeout = {timeout}
metrics = ["lost", "max_abs_phi", "success", "{user}"]
[overrides]
duration = 1.0
disturbances = []
[[axes]]
field = "nodes.plant.parameters.phi0"
values = {phi0}
[[axes]]
field = "nodes.outer.period"
name = "h_sub"
values = [0.005, 0.2]
"""


def _spec(tmp_path: Path, user="mymetrics:final_psi", phi0="[0.05, 0.1, 0.2, 0.3]", timeout=120, extra="") -> Path:
    (tmp_path / "mymetrics.py").write_text(METRICS)
    path = tmp_path / "spec.toml"
    path.write_text(SPEC.format(user=user, phi0=phi0, timeout=timeout, extra=extra))
    return path


def _rows(out: Path) -> list[dict]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_points_seeds_and_ids_are_deterministic(tmp_path):
    path = _spec(tmp_path, extra='seed_fields = ["nodes.plant.parameters.seed"]\n')
    spec = load_spec(path)
    points = list(spec_points(spec))
    assert len(points) == spec.n_points == 8
    assert [p.run_id for p in points] == [p.run_id for p in spec_points(load_spec(path))]
    seeds = [spec.job.run_seed(p) for p in points]
    assert len(set(seeds)) == 8 and seeds == [load_spec(path).job.run_seed(p) for p in points]
    assert points[0].params == {"nodes.plant.parameters.phi0": 0.05, "h_sub": 0.005}
    assert points[0].overrides["nodes"]["outer"]["period"] == 0.005
    assert Point({"a": 1}, {}).run_id != Point({"a": 1}, {}, replicate=1).run_id


def test_latin_hypercube_is_stratified_and_seeded(tmp_path):
    path = tmp_path / "lhs.toml"
    path.write_text("""base = "nlc_5ms"
seed = 3
[sampling]
method = "lhs"
n = 20
[[axes]]
field = "nodes.plant.parameters.J1"
low = 0.2
high = 0.3
[[axes]]
field = "nodes.plant.parameters.phi0"
low = -0.2
high = 0.2
""")
    spec = load_spec(path)
    points = list(spec_points(spec))
    assert len(points) == 20
    j1 = sorted(p.params["nodes.plant.parameters.J1"] for p in points)
    bins = [int((x - 0.2) / 0.1 * 20) for x in j1]
    assert bins == list(range(20))  # one sample per stratum
    assert [p.params for p in points] == [p.params for p in spec_points(load_spec(path))]


BAD_SPECS = {
    "no base": ('mode = "fmu"\n', "base: missing"),
    "unknown key": ('base = "nlc_5ms"\nbogus = 1\n', "bogus: unknown key"),
    "unknown scenario": ('base = "nope"\n', "base: no such scenario"),
    "bad field": (
        'base = "nlc_5ms"\n[[axes]]\nfield = "nodes.plant.parameters.mass"\nvalues = [1.0]\n',
        "axes[0] (nodes.plant.parameters.mass = 1.0): ",
    ),
    "bad value": (
        'base = "nlc_5ms"\n[[axes]]\nfield = "nodes.plant.parameters.J1"\nvalues = [0.2, -1.0]\n',
        "nodes.plant.parameters.J1: must be > 0",
    ),
    "two kinds": (
        'base = "nlc_5ms"\n[[axes]]\nfield = "duration"\nvalues = [1.0]\nlow = 1.0\nhigh = 2.0\n',
        "axes[0]: give exactly one of",
    ),
    "sampled without sampling": ('base = "nlc_5ms"\n[[axes]]\nfield = "duration"\nlow = 1.0\nhigh = 2.0\n', "sampling: missing"),
    "unknown metric": ('base = "nlc_5ms"\nmetrics = ["speed"]\n', "metrics[0]: unknown metric 'speed'"),
    "missing user metric": ('base = "nlc_5ms"\nmetrics = ["nomodule_xyz:f"]\n', "metrics[0]: cannot import"),
    "malformed": ("base = \n", "malformed TOML"),
    "bad mode": ('base = "nlc_5ms"\nmode = "gpu"\n', "mode: must be one of"),
    "bad band": ('base = "nlc_5ms"\n[success]\nphi = -0.1\n', "success.phi: expected a positive number"),
    "bad goal": ('base = "nlc_5ms"\n[success]\ngoal = [0.35, 0.35, 1.0]\n', "success.goal: expected 4 positive numbers"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_bad_spec_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    body, expected = BAD_SPECS[case]
    path = tmp_path / "bad.toml"
    path.write_text(body)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and expected in err, err
    assert not out.exists()


@pytest.mark.slow
def test_unreachable_scheduler_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    start = time.monotonic()
    code = main(["sweep", str(_spec(tmp_path)), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "2"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--scheduler" in err
    assert time.monotonic() - start < 30  # bounded by --connect-timeout (2 s) plus start-up
    assert not out.exists()


@pytest.mark.slow
def test_sweep_of_8_runs_on_2_workers_then_resumes_with_0_new_runs(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(_spec(tmp_path)), "--out", str(out), "--workers", "2"]) == 0
    assert "8 new runs" in capsys.readouterr().out
    rows = _rows(out)
    table = pq.read_table(out / "results.parquet")
    assert len(rows) == table.num_rows == 8
    assert {r["status"] for r in rows} == {"ok"} and len({r["seed"] for r in rows}) == 8
    assert set(table.column_names) >= {"run_id", "seed", "status", "spec_hash", "h_sub", "final_psi", "success"}
    assert main(["sweep", str(_spec(tmp_path)), "--out", str(out), "--workers", "2"]) == 0
    assert "0 new runs" in capsys.readouterr().out
    assert len(_rows(out)) == pq.read_table(out / "results.parquet").num_rows == 8


@pytest.mark.slow
def test_a_raising_run_becomes_an_error_row_beside_the_7_others(tmp_path):
    out = tmp_path / "out"
    assert main(["sweep", str(_spec(tmp_path, user="mymetrics:picky")), "--out", str(out), "--workers", "2"]) == 0
    rows = _rows(out)
    assert len(rows) == 8
    errors = [r for r in rows if r["status"] == "error"]
    assert len(errors) == 2 and all("phi0 = 0.3 is refused" in r["message"] for r in errors)  # both h_sub
    assert all(r["status"] == "ok" and r["picky"] == "1.0" for r in rows if r not in errors)


@pytest.mark.slow
def test_a_hanging_run_becomes_a_timeout_row(tmp_path):
    out = tmp_path / "out"
    path = _spec(tmp_path, user="mymetrics:slow", phi0="[0.1, 0.3]", timeout=4)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--logs"]) == 0
    rows = _rows(out)
    status = sorted((r["nodes.plant.parameters.phi0"], r["h_sub"], r["status"]) for r in rows)
    assert status == [("0.1", "0.005", "ok"), ("0.1", "0.2", "ok"), ("0.3", "0.005", "timeout"), ("0.3", "0.2", "timeout")]
    for r in rows:  # --logs: each completed run's CSV comes back from the worker
        assert (r["log"] != "") == (r["status"] == "ok")
        if r["log"]:
            assert (out / r["log"]).read_text().startswith("time,plant.phi,")


@pytest.mark.slow
def test_short_runs_go_in_batches_and_each_keeps_its_own_row_timeout_and_error(tmp_path, capsys):
    """40 runs of 1 s in-process (about 10 ms each) on one worker: after the first two tasks the runs go
    in batches (docs/sweeps.md); the batch with phi0 = 0.25 (hangs) and 0.3 (raises) gives their rows."""
    phi0 = [round(0.05 + 0.01 * k, 2) for k in range(9)] + [0.25, 0.3] + [round(0.14 + 0.01 * k, 2) for k in range(9)]
    out = tmp_path / "out"
    path = _spec(tmp_path, user="mymetrics:moody", phi0=str(phi0), timeout=4)
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--window", "2"]) == 0
    tasks = int(capsys.readouterr().out.split(" Dask tasks")[0].rsplit(" ", 1)[1])
    rows = _rows(out)
    assert len(rows) == 40 and tasks < 20, tasks
    by = {(r["nodes.plant.parameters.phi0"], r["h_sub"]): r for r in rows}
    assert [by["0.25", h]["status"] for h in ("0.005", "0.2")] == ["timeout", "timeout"]
    assert all("phi0 = 0.3 is refused" in by["0.3", h]["message"] for h in ("0.005", "0.2"))
    assert all(r["status"] == "ok" and r["moody"] == "1.0" for k, r in by.items() if k[0] not in ("0.25", "0.3"))


def test_batch_size_is_one_until_timed_then_fills_a_second_and_shrinks_at_the_end():
    assert batch_size(100, 2, None) == 1
    assert batch_size(100, 2, 0.25) == 4 and batch_size(100, 2, 0.01) == 13 and batch_size(10_000, 2, 0.001) == 32
    assert batch_size(3, 2, 0.01) == 1 and batch_size(100, 2, 1.5) == 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_sweep_on_a_dask_scheduler_and_two_dask_worker_processes(tmp_path):
    dask = shutil.which("dask", path=os.path.dirname(sys.executable))
    assert dask, "the dask command comes with dask[distributed]"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    workdir = tmp_path / "cluster"  # the workers run elsewhere: the spec's folder is not on their path
    workdir.mkdir()
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", "127.0.0.1:0", "--no-show"],
            cwd=workdir,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard"],
                    cwd=workdir,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / "out"
        assert main(["sweep", str(_spec(tmp_path)), "--out", str(out), "--scheduler", address, "--mode", "fmu"]) == 0
        rows = _rows(out)
        assert len(rows) == 8 and {r["status"] for r in rows} == {"ok"}
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_duplicate_axis_values_are_refused(tmp_path, capsys):
    path = tmp_path / "dup.toml"
    path.write_text('base = "nlc_5ms"\n[[axes]]\nfield = "duration"\nvalues = [1.0, 2.0, 1.0]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "axes[0].values: lists a value twice" in capsys.readouterr().err
