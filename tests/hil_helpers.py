"""The HIL command as the tests run it: ``pendubot hil`` in its own process, and its typed outcome.

:func:`run_hil` / :func:`start_hil` build the one command line; :class:`HilRun` holds what the
process said and the outcome it wrote (``<name>.hil.json``, docs/hil.md), whose ``reason`` is
read as the typed :class:`cosim.graph.Stop`. The tests judge a run by that reason; the stderr
line is only checked for its documented form.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from conftest import read_columns, skip_for_stall

from cosim.graph import Stop
from pendubot_fmu.blocks import tick_time

#: The emulated rig's initial angles (rad): near upright, for the controllers to balance.
START = ["--set", "phi0=0.05", "--set", "psi0=0.1"]
#: The stops of ``pendubot hil`` that only a late master causes (its timing checks).
TIMING_STOPS = frozenset({Stop.OVERRUNS, Stop.SENSOR_TIMEOUT, Stop.WATCHDOG, Stop.WRITE_TIMEOUT, Stop.RIG_CLOCK})


def hil_command(rig: str, out: Path, *options: str, scenario: str = "nlc_5ms") -> list[str]:
    """``pendubot hil SCENARIO --rig RIG --out OUT OPTIONS...`` as an argument list."""
    return [sys.executable, "-m", "pendubot.cli", "hil", scenario, "--rig", rig, "--out", str(out), *options]


def _options(duration: float | None, fmu_dir: Path | None, options) -> list[str]:
    return [*(("--duration", str(duration)) if duration is not None else ()), *(("--fmu-dir", str(fmu_dir)) if fmu_dir else ()), *options]


@dataclass
class HilRun:
    """A finished ``pendubot hil`` process: exit code, output, and the outcome file it wrote."""

    returncode: int
    stdout: str
    stderr: str
    csv_path: Path

    @property
    def outcome(self) -> dict | None:
        """``<name>.hil.json``; None when the master wrote none (refused before the run, or killed)."""
        path = self.csv_path.with_suffix(".json")
        return json.loads(path.read_text()) if path.exists() else None

    @property
    def reason(self) -> Stop | None:
        """The typed reason the run ended (:class:`cosim.graph.Stop`), None without an outcome file."""
        outcome = self.outcome
        return None if outcome is None else Stop(outcome["reason"])

    @property
    def stopped_at(self) -> float | None:
        """Time (s) of the run's last tick (the stopping one), None without an outcome file."""
        outcome = self.outcome
        return None if outcome is None else tick_time(outcome["ticks"])

    def log(self) -> dict[str, np.ndarray]:
        """The run's log ``<name>.hil.csv`` as float columns."""
        return read_columns(self.csv_path)

    def assert_stopped(self, reason: Stop) -> None:
        """Exit 1 on a safety stop for ``reason``, said in the one documented stderr line, 0 V in the log's last row."""
        assert self.returncode == 1, self.stderr
        assert self.reason is reason, (self.reason, self.stderr)
        assert self.stderr.count("\n") == 1, self.stderr  # the one line the README promises, no WARNING
        assert "STOPPED at t = " in self.stderr and "0 V, motor disabled" in self.stderr, self.stderr
        assert self.log()["hil.command_v"][-1] == 0.0  # the stopping tick commanded 0 V


def start_hil(
    rig: str, out: Path, *options: str, duration: float | None = None, fmu_dir: Path | None = None, scenario: str = "nlc_5ms"
) -> subprocess.Popen:
    """``pendubot hil`` started in the background (text pipes for stdout and stderr); :func:`finish` it."""
    args = hil_command(rig, out, *_options(duration, fmu_dir, options), scenario=scenario)
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen, out: Path, scenario: str = "nlc_5ms", timeout: float = 120) -> HilRun:
    """Wait for a :func:`start_hil` process (signalled or killed, or running to its end) and read what it wrote."""
    stdout, stderr = proc.communicate(timeout=timeout)
    return HilRun(proc.returncode, stdout, stderr, Path(out) / f"{scenario}.hil.csv")


def run_hil(
    rig: str,
    out: Path,
    *options: str,
    duration: float | None = None,
    fmu_dir: Path | None = None,
    scenario: str = "nlc_5ms",
    timeout: float = 120,
) -> HilRun:
    """``pendubot hil SCENARIO --rig RIG --out OUT [--duration S] [--fmu-dir DIR] OPTIONS...`` to its end."""
    proc = start_hil(rig, out, *options, duration=duration, fmu_dir=fmu_dir, scenario=scenario)
    try:
        return finish(proc, out, scenario, timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise


def skip_if_a_timing_check_stopped_it(run: HilRun) -> None:
    """A HIL run that a timing check stopped (a master starved of CPU on a loaded machine) says nothing
    about a case that tests something else: skip it as a stall, naming the stop."""
    if run.returncode != 0 and run.reason in TIMING_STOPS:
        skip_for_stall(f"a timing check stopped the run: {run.stderr.strip().split('STOPPED at ')[-1][:120]}")


class Emulator:
    """``pendubot rig-emulator`` as a child process (UDP or a pty) starting at :data:`START` (``extra`` may set
    other initial angles); ``spec`` is where it listens."""

    def __init__(self, folder: Path, transport: list[str], extra: list[str] = ()):
        self.log = folder / "emulator.csv"
        self.stderr = folder / "emulator.err"
        with open(self.stderr, "w") as err:
            self.proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "pendubot.cli",
                    "rig-emulator",
                    *transport,
                    *START,
                    *extra,
                    "--log",
                    str(self.log),
                    "--duration",
                    "60",
                ],
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
            )
        line = self.proc.stdout.readline()
        assert line.startswith("rig-emulator: listening on "), line + self.stderr.read_text()
        self.spec = line.split("listening on ", 1)[1].split()[0]

    def commands(self) -> list[dict]:
        """The commands the emulator received (it writes its log completely when it stops)."""
        import csv

        self.stop()
        with open(self.log, newline="") as f:
            return [row for row in csv.DictReader(f) if row["event"] == "command"]

    def stop(self) -> None:
        if self.proc.poll() is not None:
            return
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
