"""Hardware in the loop against the rig emulator, each in its own process (as on the lab machine)."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import read_columns

pytestmark = pytest.mark.realtime      # every test here starts the real-time rig emulator

START = ["--set", "phi0=0.05", "--set", "psi0=0.1"]
#: The shared test machines stall a process for tens of milliseconds now and then; where a test is
#: not about the sensor timeout or overruns it allows for that (the lab default is 4 ms, 5 overruns).
TOLERANT = ["--timeout-ms", "60", "--max-overruns", "40"]
PATIENT_WATCHDOG = ["--watchdog-ms", "300"]
FAULT_TIMEOUT_MS = 15


class Emulator:
    """``pendubot rig-emulator`` as a child process; ``spec`` is where it listens."""

    def __init__(self, tmp_path: Path, transport: list[str], extra: list[str] = ()):
        self.log = tmp_path / "emulator.csv"
        self.stderr = tmp_path / "emulator.err"
        with open(self.stderr, "w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "pendubot.cli", "rig-emulator", *transport, *START, *extra,
                 "--log", str(self.log), "--duration", "60"],
                stdout=subprocess.PIPE, stderr=err, text=True)
        line = self.proc.stdout.readline()
        assert line.startswith("rig-emulator: listening on "), line + self.stderr.read_text()
        self.spec = line.split("listening on ", 1)[1].split()[0]

    def commands(self) -> list[dict]:
        """The commands the emulator received (it writes its log completely when it stops)."""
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


@pytest.fixture
def emulator_factory(tmp_path):
    started = []

    def start(transport=("--udp", "127.0.0.1:0"), extra=()):
        emu = Emulator(tmp_path, list(transport), list(extra))
        started.append(emu)
        return emu

    yield start
    for emu in started:
        emu.stop()


def hil(tmp_path, fmu_dir, spec, duration, *extra, wait=True, scenario="nlc_5ms"):
    args = [sys.executable, "-m", "pendubot.cli", "hil", scenario, "--rig", spec, "--duration", str(duration),
            "--out", str(tmp_path / "out"), "--fmu-dir", str(fmu_dir), *extra]
    if not wait:
        return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


def hil_log(tmp_path, scenario="nlc_5ms"):
    return read_columns(tmp_path / "out" / f"{scenario}.hil.csv")


@pytest.mark.parametrize("transport", [("--pty",), ("--udp", "127.0.0.1:0")], ids=["serial-pty", "udp"])
def test_hil_balances_the_emulated_pendubot(tmp_path, fmu_dir, emulator_factory, transport):
    emu = emulator_factory(transport, PATIENT_WATCHDOG)
    result = hil(tmp_path, fmu_dir, emu.spec, 5, *TOLERANT)
    assert result.returncode == 0, result.stderr
    data = hil_log(tmp_path)
    assert len(data["time"]) == 1001 and data["time"][-1] == 5.0
    last = data["time"] >= 4.0
    assert np.max(np.abs(data["plant.phi"][last])) < 0.05
    assert np.max(np.abs(data["plant.psi"][last])) < 0.2
    assert np.max(np.abs(data["inner.u"])) > 0.1                  # the controllers did act
    assert data["hil.overruns"][-1] <= 40
    # the same columns as a simulation result, plus the HIL timing columns
    assert {"plant.phi", "plant.psi", "outer.yref", "inner.u", "hil.read_us", "hil.jitter_us"} <= set(data)
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.060)


FAULTS = [
    ("fault@1.0", "rig fault flag"),
    ("drop@1.0", "sensor timeout"),
    ("corrupt@1.0", "too many CRC errors"),
    ("glitch@1.0=3000", "encoder glitch"),
    ("freeze@1.0", "frozen sensor"),
    ("delay@1.0=25", "sensor timeout"),
]


@pytest.mark.parametrize("inject, reason", FAULTS, ids=[f[0] for f in FAULTS])
def test_each_fault_stops_in_a_safe_state(tmp_path, fmu_dir, emulator_factory, inject, reason):
    emu = emulator_factory(extra=["--inject", inject])
    result = hil(tmp_path, fmu_dir, emu.spec, 4, "--timeout-ms", str(FAULT_TIMEOUT_MS), "--max-overruns", "40")
    assert result.returncode == 1
    message = result.stderr.strip().splitlines()[-1]
    assert "STOPPED at t = " in message and reason in message and "0 V, motor disabled" in message
    data = hil_log(tmp_path)
    stop = data["time"][-1]
    assert 0.9 <= stop <= 1.7
    assert data["hil.command_v"][-1] == 0.0                      # the stopping tick commanded 0 V
    assert np.all(np.diff(data["time"]) > 0) and len(data["time"]) >= round(stop * 200) - 3
    assert_zero_volts_in_the_stopping_tick(emu.commands(), FAULT_TIMEOUT_MS / 1000)


def assert_zero_volts_in_the_stopping_tick(commands, timeout: float):
    """After the last live command the rig saw only 0 V, and the first 0 V came in the next tick:
    within one period plus the sensor timeout that tick may wait; the motor ends disabled."""
    live = [i for i, c in enumerate(commands) if c["dac"] != "0"]
    assert live, "the controllers never commanded a voltage"
    assert all(c["dac"] == "0" for c in commands[live[-1] + 1:])
    gap = float(commands[live[-1] + 1]["time"]) - float(commands[live[-1]]["time"])
    assert gap <= 0.005 + timeout + 0.002
    assert commands[-1]["enabled"] == "0"


def test_consecutive_overruns_stop_the_run(tmp_path, fmu_dir, emulator_factory):
    """Telemetry 6 ms late (tolerated by a 20 ms sensor timeout) makes every tick miss its deadline."""
    emu = emulator_factory(extra=["--inject", "delay@0.5=6"])
    result = hil(tmp_path, fmu_dir, emu.spec, 4, "--timeout-ms", "20")
    assert result.returncode == 1 and "overruns" in result.stderr
    assert hil_log(tmp_path)["hil.command_v"][-1] == 0.0
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.020 + 0.006)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signals_stop_in_a_safe_state(tmp_path, fmu_dir, emulator_factory, sig):
    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    proc = hil(tmp_path, fmu_dir, emu.spec, 30, *TOLERANT, wait=False)
    log_path = tmp_path / "out" / "nlc_5ms.hil.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not log_path.exists() or log_path.stat().st_size < 20_000):
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1 and "interrupted" in err
    data = hil_log(tmp_path)
    assert data["hil.command_v"][-1] == 0.0 and data["time"][-1] > 0.2
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.060)


def test_a_missing_rig_is_a_one_line_error(tmp_path, fmu_dir):
    result = hil(tmp_path, fmu_dir, "serial:/dev/does-not-exist", 1)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "serial port" in result.stderr
    result = hil(tmp_path, fmu_dir, "tcp:1.2.3.4", 1)
    assert result.returncode == 2 and "expected serial:PATH[@BAUD] or udp:HOST:PORT" in result.stderr


def test_nobody_listening_is_a_sensor_timeout(tmp_path, fmu_dir):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = hil(tmp_path, fmu_dir, f"udp:127.0.0.1:{port}", 1)
    assert result.returncode == 1 and "sensor timeout" in result.stderr


def test_emulator_refuses_bad_options(tmp_path):
    for args, expected in ((["--inject", "meteor@1"], "--inject"), (["--set", "eps=1"], "eps: unknown parameter"),
                           (["--drop-rate", "2"], "--drop-rate")):
        result = subprocess.run([sys.executable, "-m", "pendubot.cli", "rig-emulator", *args],
                                capture_output=True, text=True, timeout=30, env={**os.environ})
        assert result.returncode == 2 and expected in result.stderr


def test_emulator_firmware_watchdog(tmp_path, emulator_factory):
    """No command for 50 ms: the rig forces 0 V and latches the watchdog flag until disabled."""
    from cosim.hil import protocol
    from cosim.hil.rig import open_rig

    emu = emulator_factory()
    rig = open_rig(emu.spec, timeout=0.5)
    try:
        rig.enable()
        rig.write(2.0)
        tel = rig.read()
        assert tel.status & protocol.STATUS_ENABLED and tel.dac == round(2.0 / 5 * 2048)
        time.sleep(0.15)
        tel = rig.read()
        assert tel.status & protocol.STATUS_WATCHDOG and tel.dac == 0 and not tel.status & protocol.STATUS_ENABLED
        rig.write(2.0)                          # still latched: commands are refused
        assert rig.read().dac == 0
        rig.disable()
        rig.enable()
        rig.write(1.0)
        tel = rig.read()
        assert not tel.status & protocol.STATUS_WATCHDOG and tel.dac == round(1.0 / 5 * 2048)
    finally:
        rig.disable()
        rig.close()


def test_hil_with_the_supervisor_fmu(tmp_path, fmu_dir, emulator_factory):
    """The supervisor FMU in the HIL graph: it waits, catches and balances the emulated rig."""
    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    result = hil(tmp_path, fmu_dir, emu.spec, 5, *TOLERANT, scenario="supervised_nlc")
    assert result.returncode == 0, result.stderr
    data = hil_log(tmp_path, "supervised_nlc")
    states = data["supervisor.state"].astype(int)
    assert states[0] == 4 and states[-1] == 6
    assert np.max(np.abs(data["plant.phi"][data["time"] >= 4.0])) < 0.05


def test_an_exception_in_a_controller_stops_in_a_safe_state(tmp_path, emulator_factory, monkeypatch):
    """A node that raises mid-run (here the in-process outer loop at 1 s): 0 V in that tick, reason 'FMU error'."""
    from cosim.hil.master import HilLimits, run_hil
    from cosim.hil.rig import open_rig
    from cosim.scenario import load_scenario
    from pendubot_fmu.controllers.outer import NLCOuter

    original = NLCOuter.step

    def failing(self, tick, n_ticks, u):
        if tick >= 200:
            raise ArithmeticError("injected failure")
        return original(self, tick, n_ticks, u)

    monkeypatch.setattr(NLCOuter, "step", failing)
    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    scenario = load_scenario(Path(__file__).resolve().parents[1] / "cosim" / "scenarios" / "nlc_5ms.toml")
    scenario.n_ticks = 600
    result = run_hil(scenario, open_rig(emu.spec, timeout=0.06), tmp_path / "out", mode="inprocess",
                     limits=HilLimits(max_overruns=40), realtime=False)
    assert not result.ok and result.reason == "FMU error"
    assert "node 'outer': injected failure" in result.message and result.message.startswith("t = 1.000 s")
    data = read_columns(result.csv_path)
    assert data["time"][-1] == 1.0 and data["hil.command_v"][-1] == 0.0
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.060)
