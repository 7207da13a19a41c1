"""The HIL run's report (cosim/hil/report.py): ``pendubot hil`` writes it beside its log, ``pendubot
hil-report LOG.csv`` draws it again."""
from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from test_hil import Emulator, hil

from cosim.hil.master import HIL_COLUMNS
from cosim.hil.report import events, render

COLUMNS = ["time", "plant.phi", "plant.psi", "outer.yref", "supervisor.state", *HIL_COLUMNS]


def _log(path, n=200, overruns=(), blind=(), foreign_at=None, state_at=None):
    """A synthetic ``<name>.hil.csv``: n ticks, overruns and blind ticks at the given tick numbers."""
    rows = []
    total = 0
    for k in range(n):
        total += k in overruns
        row = dict.fromkeys(COLUMNS, 0.0) | {
            "time": k * 0.005, "plant.phi": 0.01 * np.sin(k / 20), "plant.psi": 0.1, "hil.jitter_us": 20 + k % 7,
            "hil.read_us": 300, "hil.response_us": 250, "hil.compute_us": 80, "hil.write_us": 30,
            "hil.command_v": 0.5 if k < n - 1 else 0.0, "hil.overruns": total, "hil.blind": int(k in blind),
            "hil.foreign": int(foreign_at is not None and k >= foreign_at),
            "supervisor.state": 6 if state_at is not None and k >= state_at else 4}
        rows.append([row[c] for c in COLUMNS])
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        writer.writerows(rows)
    return path


def test_events_group_streaks_of_consecutive_ticks(tmp_path):
    from cosim.hil.report import read_log

    data = read_log(_log(tmp_path / "x.hil.csv", overruns=(10, 11, 12, 50), blind=(30,), foreign_at=70, state_at=90))
    found = events(data)
    assert [text for _, text in found] == ["overrun to 0.060 s, 3 ticks; 3 in all", "blind tick", "overrun; 4 in all",
                                           "foreign frame; 1 in all", "supervisor.state 4 -> 6"]
    assert np.allclose([when for when, _ in found], [0.05, 0.15, 0.25, 0.35, 0.45])


def test_the_report_is_drawn_from_the_log_and_its_outcome(tmp_path):
    log = _log(tmp_path / "x.hil.csv", overruns=(10,))
    (tmp_path / "x.hil.json").write_text(json.dumps(dict(ok=False, reason="sensor timeout", message="t = 0.995 s: "
                                                         "sensor timeout: no valid TELEMETRY", overruns=1)))
    result = subprocess.run([sys.executable, "-m", "pendubot.cli", "hil-report", str(log)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "x.hil.png").stat().st_size > 20_000
    assert render(log, tmp_path / "again.png", summary=dict(ok=True)).exists()


@pytest.mark.parametrize("content, expected", [("time,a\n0,1\n", "not a HIL log (no column hil.jitter_us)"),
                                               ("2026-01-01 INFO x\n", "not a HIL log")])
def test_hil_report_refuses_what_is_not_a_hil_log(tmp_path, content, expected):
    path = tmp_path / "x.hil.csv"
    path.write_text(content)
    result = subprocess.run([sys.executable, "-m", "pendubot.cli", "hil-report", str(path)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and expected in result.stderr, result.stderr
    assert str(path) in result.stderr and not (tmp_path / "x.hil.png").exists()


@pytest.mark.realtime
def test_hil_writes_its_report_beside_the_log(tmp_path):
    emu = Emulator(tmp_path, ["--udp", "127.0.0.1:0"], ["--watchdog-ms", "1000", "--inject", "drop@0.5"])
    try:
        result = hil(tmp_path, tmp_path, emu.spec, 2, "--mode", "inprocess", "--timeout-ms", "60")
    finally:
        emu.stop()
    assert result.returncode == 1 and "sensor timeout" in result.stderr, result.stderr
    out = tmp_path / "out"
    outcome = json.loads((out / "nlc_5ms.hil.json").read_text())
    assert outcome["ok"] is False and outcome["reason"] == "sensor timeout"
    assert outcome["message"] in result.stderr and outcome["rows"] >= 1
    assert (out / "nlc_5ms.hil.png").stat().st_size > 20_000 and "report: " in result.stderr
