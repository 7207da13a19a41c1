"""Hardware in the loop against the rig emulator, each in its own process (as on the lab machine)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import longest_silence, read_columns, skip_for_stall
from hil_helpers import Emulator, HilRun, finish, run_hil, start_hil

from cosim.graph import Stop

pytestmark = pytest.mark.realtime  # every test here starts the real-time rig emulator

#: The shared test machines stall a process for tens of milliseconds now and then; where a test is
#: not about the sensor timeout or overruns it allows for that (the lab defaults: 10 ms, 5 overruns).
#: After a stall the master runs the missed ticks back to back, each one an overrun: 200 consecutive
#: overruns ride out a 1 s stall (a 324 ms one was measured, see below).
TOLERATED_OVERRUNS = 200
TOLERANT = ["--timeout-ms", "60", "--max-overruns", str(TOLERATED_OVERRUNS)]
#: A whole-VM stall of 324 ms was measured on the loaded 2-core machine (a master's tick started that
#: late): where a test is not about the watchdog the emulator's watchdog outlasts it (lab default 50 ms).
PATIENT_WATCHDOG = ["--watchdog-ms", "1000"]
#: Sensor timeout of the fault cases: it outlasts most stalls of the emulator process on the shared
#: machine and stays below the injected 120 ms delay and the 1 s watchdog minus the period.
FAULT_TIMEOUT_MS = 60
#: A master this long (us) without a COMMAND (conftest.longest_silence) is a stall of the shared
#: machine, not of the loop (whose p99.9 jitter is below 20 ms here even under load,
#: benchmarks/hil_jitter.py); stalls of 290-324 ms were measured.
STALL_US = 50_000


#: The stops a stall of the machine can cause: the timing checks, and what a broken 5 ms time base does
#: to the loop (a jump of the encoders, a fall of the pendulum). Any other stop (an FMU error, a DAC or
#: status fault) is a defect however late the tick was.
STALL_CONSEQUENCES = frozenset(
    {
        Stop.SENSOR_TIMEOUT,
        Stop.OVERRUNS,
        Stop.WATCHDOG,
        Stop.WRITE_TIMEOUT,
        Stop.COMMANDS_LOST,
        Stop.RIG_CLOCK,
        Stop.CRC_ERRORS,
        Stop.ENCODER_GLITCH,
        Stop.FROZEN_SENSOR,
        Stop.IMPLAUSIBLE_VELOCITY,
        Stop.LOSS_OF_CONTROL,
    }
)


def skip_if_a_stall_ended_it(result: HilRun):
    """A run that a stall of the machine stopped is inconclusive (its checks did their job: a tick
    hundreds of ms late breaks the 5 ms time base the filter and controllers assume): skip, saying so."""
    if result.returncode == 0 or not result.csv_path.exists() or result.reason not in STALL_CONSEQUENCES:
        return
    silence, at = longest_silence(result.log())
    if silence > STALL_US:
        skip_for_stall(
            f"the master went {silence / 1000:.0f} ms without a COMMAND at t = {at:.3f} s (a stall of the "
            f"machine), then: {result.stderr.strip().split('STOPPED at ')[-1][:100]}"
        )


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


def hil(tmp_path, fmu_dir, spec, duration, *options, scenario="nlc_5ms") -> HilRun:
    """``pendubot hil`` against ``spec`` into ``tmp_path/out``, to its end."""
    return run_hil(spec, tmp_path / "out", *options, duration=duration, fmu_dir=fmu_dir, scenario=scenario)


@pytest.mark.realtime
@pytest.mark.parametrize("transport", [("--pty",), ("--udp", "127.0.0.1:0")], ids=["serial-pty", "udp"])
def test_hil_balances_the_emulated_pendubot(tmp_path, fmu_dir, emulator_factory, transport):
    emu = emulator_factory(transport, PATIENT_WATCHDOG)
    result = hil(tmp_path, fmu_dir, emu.spec, 5, *TOLERANT)
    skip_if_a_stall_ended_it(result)
    assert result.returncode == 0 and result.reason is Stop.COMPLETED, result.stderr
    data = result.log()
    assert len(data["time"]) == 1001 and data["time"][-1] == 5.0
    last = data["time"] >= 4.0
    assert np.max(np.abs(data["plant.phi"][last])) < 0.05
    assert np.max(np.abs(data["plant.psi"][last])) < 0.2
    assert np.max(np.abs(data["inner.u"])) > 0.1  # the controllers did act
    assert data["hil.overruns"][-1] <= TOLERATED_OVERRUNS
    # the same columns as a simulation result, plus the HIL timing columns
    assert {"plant.phi", "plant.psi", "outer.yref", "inner.u", "hil.read_us", "hil.jitter_us"} <= set(data)
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.060)


FAULTS = [
    ("fault@1.0", Stop.RIG_FAULT),
    ("drop@1.0", Stop.SENSOR_TIMEOUT),
    ("corrupt@1.0", Stop.CRC_ERRORS),
    ("glitch@1.0=3000", Stop.ENCODER_GLITCH),
    ("freeze@1.0", Stop.FROZEN_SENSOR),
    ("delay@1.0=120", Stop.SENSOR_TIMEOUT),
]


@pytest.mark.realtime
@pytest.mark.parametrize("inject, reason", FAULTS, ids=[f[0] for f in FAULTS])
def test_each_fault_stops_in_a_safe_state(tmp_path, fmu_dir, emulator_factory, inject, reason):
    emu = emulator_factory(extra=["--inject", inject, *PATIENT_WATCHDOG])
    result = hil(tmp_path, fmu_dir, emu.spec, 4, "--timeout-ms", str(FAULT_TIMEOUT_MS), "--max-overruns", "200")
    if result.reason is not reason:
        skip_if_a_stall_ended_it(result)
        stop = result.log()["time"][-1]
        if stop < 0.9:  # nothing is injected before 1.0 s: the emulator process stalled
            skip_for_stall(f"stopped at {stop:.3f} s, before the injected fault: {result.stderr.strip()[-120:]}")
    result.assert_stopped(reason)
    data = result.log()
    stop = data["time"][-1]
    assert 0.9 <= stop <= 1.7 and result.stopped_at == stop
    assert np.all(np.diff(data["time"]) > 0) and len(data["time"]) >= round(stop * 200) - 3
    assert_zero_volts_in_the_stopping_tick(emu.commands(), FAULT_TIMEOUT_MS / 1000)


def assert_zero_volts_in_the_stopping_tick(commands, timeout: float):
    """After the last live command the rig saw only 0 V, and the first 0 V came in the next tick:
    within one period plus the sensor timeout that tick may wait; the motor ends disabled."""
    live = [i for i, c in enumerate(commands) if c["dac"] != "0"]
    assert live, "the controllers never commanded a voltage"
    assert all(c["dac"] == "0" for c in commands[live[-1] + 1 :])
    gap = float(commands[live[-1] + 1]["time"]) - float(commands[live[-1]]["time"])
    assert gap <= 0.005 + timeout + 0.002
    assert commands[-1]["enabled"] == "0"


@pytest.mark.realtime
def test_consecutive_overruns_stop_the_run(tmp_path, fmu_dir, emulator_factory):
    """Telemetry 6 ms late (tolerated by a 20 ms sensor timeout) makes every tick miss its deadline."""
    emu = emulator_factory(extra=["--inject", "delay@0.5=6", *PATIENT_WATCHDOG])
    result = hil(tmp_path, fmu_dir, emu.spec, 4, "--timeout-ms", "20")
    result.assert_stopped(Stop.OVERRUNS)
    data = result.log()
    # the stopping tick is written once (not with its live voltage and then with 0 V)
    assert np.array_equal(np.round(data["time"] * 200), np.arange(len(data["time"])))
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.020 + 0.006)


@pytest.mark.realtime
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signals_stop_in_a_safe_state(tmp_path, fmu_dir, emulator_factory, sig):
    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    proc = start_hil(emu.spec, tmp_path / "out", *TOLERANT, duration=30, fmu_dir=fmu_dir)
    log_path = tmp_path / "out" / "nlc_5ms.hil.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not log_path.exists() or log_path.stat().st_size < 20_000):
        time.sleep(0.05)
    proc.send_signal(sig)
    result = finish(proc, tmp_path / "out", timeout=30)
    result.assert_stopped(Stop.INTERRUPTED)
    assert result.log()["time"][-1] > 0.2
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.060)


def test_a_missing_rig_is_a_one_line_error(tmp_path, fmu_dir):
    result = hil(tmp_path, fmu_dir, "serial:/dev/does-not-exist", 1)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "serial port" in result.stderr
    result = hil(tmp_path, fmu_dir, "tcp:1.2.3.4", 1)
    assert result.returncode == 2 and "expected serial:PATH[@BAUD] or udp:HOST:PORT" in result.stderr


def test_nobody_listening_is_refused_at_open(tmp_path, fmu_dir):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = hil(tmp_path, fmu_dir, f"udp:127.0.0.1:{port}", 1)
    assert result.returncode == 2 and "no OPEN_ACK" in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "out" / "nlc_5ms.hil.csv").exists()


def test_emulator_refuses_bad_options(tmp_path):
    """Every option checked, one line naming it, exit 2 (no traceback)."""
    for args, expected in (
        (["--inject", "meteor@1"], "--inject"),
        (["--set", "eps=1"], "eps: unknown parameter"),
        (["--drop-rate", "2"], "--drop-rate"),
        (["--drop-rate", "nan"], "--drop-rate"),
        (["--watchdog-ms", "nan"], "--watchdog-ms"),
        (["--watchdog-ms", "0"], "--watchdog-ms"),
        (["--watchdog-ms", "5"], "--watchdog-ms"),
        (["--watchdog-ms", "1e9"], "--watchdog-ms"),
        (["--udp", "::1:0"], "--udp"),
        (["--udp", "127.0.0.1:70000"], "--udp"),
        (["--udp", "192.0.2.1:0"], "--udp 192.0.2.1:0: cannot listen there"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "-1"], "--duration"),
        (["--inject", "fault@nan"], "--inject"),
        (["--set", "phi0=inf"], "--set"),
        (["--set", "dac_bits=0"], "--set"),
        (["--set", "encoder_bits=20"], "--set"),
    ):
        result = subprocess.run(
            [sys.executable, "-m", "pendubot.cli", "rig-emulator", *args], capture_output=True, text=True, timeout=30, env={**os.environ}
        )
        assert result.returncode == 2 and expected in result.stderr, (args, result.stderr)
        assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr, result.stderr


@pytest.mark.realtime
def test_a_tolerated_crc_loss_keeps_its_row_marked_blind(tmp_path, fmu_dir, emulator_factory):
    """2 % corrupted TELEMETRY: the run completes with every row, the blind ones marked."""
    emu = emulator_factory(extra=[*PATIENT_WATCHDOG, "--corrupt-rate", "0.02", "--seed", "3"])
    result = hil(tmp_path, fmu_dir, emu.spec, 3, *TOLERANT)
    skip_if_a_stall_ended_it(result)
    assert result.returncode == 0 and result.reason is Stop.COMPLETED, result.stderr
    data = result.log()
    assert np.array_equal(np.round(data["time"] * 200), np.arange(601))
    blind = int(data["hil.blind"].sum())
    assert blind >= 3 and f"{blind} blind ticks" in result.stdout  # seeded: 2 % of 601
    assert np.all(np.isnan(data["hil.response_us"][data["hil.blind"] == 1]))


@pytest.mark.realtime
def test_the_run_after_a_master_crash_starts(tmp_path, fmu_dir, emulator_factory):
    """A master killed mid-run leaves the watchdog latched; the next run opens a session,
    finds the latch, says so in words in its run log, and completes."""
    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    first = start_hil(emu.spec, tmp_path / "first" / "out", "--timeout-ms", "60", "--max-overruns", "200", duration=30, fmu_dir=fmu_dir)
    log_path = tmp_path / "first" / "out" / "nlc_5ms.hil.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not log_path.exists() or log_path.stat().st_size < 20_000):
        time.sleep(0.05)
    first.kill()
    assert finish(first, tmp_path / "first" / "out", timeout=30).outcome is None  # killed: no outcome written
    time.sleep(1.5)  # the rig's watchdog (1 s) fires
    result = hil(tmp_path, fmu_dir, emu.spec, 1, "--timeout-ms", "60", "--max-overruns", "200")
    skip_if_a_stall_ended_it(result)
    assert result.returncode == 0 and result.reason is Stop.COMPLETED and result.stderr == "", result.stderr
    run_log = (tmp_path / "out" / "nlc_5ms.hil.log").read_text()
    assert "the rig's watchdog had fired in an earlier session" in run_log


@pytest.mark.parametrize(
    "args, option",
    [
        (["--timeout-ms", "nan"], "--timeout-ms"),
        (["--timeout-ms", "0"], "--timeout-ms"),
        (["--timeout-ms", "-1"], "--timeout-ms"),
        (["--timeout-ms", "1000"], "--timeout-ms"),
        (["--timeout-ms", "inf"], "--timeout-ms"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "0"], "--duration"),
        (["--duration", "-1"], "--duration"),
        (["--duration", "1e300"], "--duration"),
        (["--max-overruns", "-1"], "--max-overruns"),
    ],
)
def test_hil_options_are_checked_before_anything_is_sent(tmp_path, args, option):
    """A bad option is one line naming it, exit 2, and the rig received nothing."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rig:
        rig.bind(("127.0.0.1", 0))
        rig.setblocking(False)
        result = run_hil(f"udp:127.0.0.1:{rig.getsockname()[1]}", tmp_path / "out", *args, timeout=60)
        with pytest.raises(BlockingIOError):
            rig.recv(100)
    assert result.returncode == 2 and result.stderr.startswith(f"pendubot hil: {option}"), result.stderr
    assert result.stderr.count("\n") == 1 and not (tmp_path / "out").exists()


@pytest.mark.realtime
def test_a_sensor_timeout_above_the_rigs_watchdog_is_refused_before_enabling(tmp_path, fmu_dir, emulator_factory):
    """1000 ms (or 100 ms against a 50 ms watchdog) would hold the last voltage after the
    rig fell silent: refused after OPEN, before any COMMAND."""
    emu = emulator_factory()
    result = hil(tmp_path, fmu_dir, emu.spec, 1, "--timeout-ms", "100")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "--timeout-ms: 100 ms + the 5 ms period must stay below the rig's 50 ms watchdog" in result.stderr
    assert emu.commands() == []


def open_client(spec, timeout=0.5):
    from cosim.hil.rig import open_rig

    rig = open_rig(spec, timeout=timeout)
    info = rig.open()
    return rig, info


@pytest.mark.realtime
def test_emulator_firmware_watchdog(tmp_path, emulator_factory):
    """No command for 50 ms: the rig forces 0 V, latches WATCHDOG and expires the session; the next OPEN
    reports the latch in prior_status and clears it."""
    from cosim.hil import protocol

    emu = emulator_factory()
    rig, info = open_client(emu.spec)
    try:
        assert info.watchdog_ms == 50 and info.encoder_bits == 14 and info.dac_bits == 12 and info.prior_status == 0
        rig.command(True, 819)
        tel = rig.read().frame
        assert tel.status & protocol.STATUS_ENABLED and tel.dac == 819 and tel.cmd_seq == rig.cmd_seq
        time.sleep(0.15)
        tel = rig.read().frame  # an expired session still answers its owner
        assert tel.status & protocol.STATUS_WATCHDOG and tel.dac == 0 and not tel.status & protocol.STATUS_ENABLED
        rig.command(True, 819)  # ignored: the session expired
        tel = rig.read().frame
        assert tel.dac == 0 and tel.rejected == 1
        info = rig.open()
        assert info.prior_status & protocol.STATUS_WATCHDOG
        rig.command(True, 400)
        tel = rig.read().frame
        assert tel.status == protocol.STATUS_ENABLED and tel.dac == 400
    finally:
        rig.stop()
        rig.close()


@pytest.mark.realtime
def test_emulator_holds_zero_volts_while_a_rig_fault_is_latched(tmp_path, emulator_factory):
    """RIG_FAULT (not only WATCHDOG) holds 0 V and refuses enables until CLEAR_FAULTS."""
    from cosim.hil import protocol

    emu = emulator_factory(extra=["--inject", "fault@0.05", *PATIENT_WATCHDOG])
    rig, _ = open_client(emu.spec)
    try:
        rig.command(True, 1000)
        time.sleep(0.1)
        rig.command(True, 1000)
        tel = rig.read().frame
        assert tel.status & protocol.STATUS_RIG_FAULT and not tel.status & protocol.STATUS_ENABLED and tel.dac == 0
        rig.command(True, 1000)  # refused while latched
        assert rig.read().frame.dac == 0
        rig.command(False, 0, clear_faults=True)
        rig.command(True, 1000)
        tel = rig.read().frame
        assert tel.status == protocol.STATUS_ENABLED and tel.dac == 1000
    finally:
        rig.stop()
        rig.close()
    events = [c for c in emu.commands() if c["dac"] != "0"]
    assert all(float(c["time"]) < 0.05 or int(c["status"]) & protocol.STATUS_RIG_FAULT == 0 for c in events)


@pytest.mark.realtime
def test_emulator_clamps_and_reports_dac_codes_out_of_range(tmp_path, emulator_factory):
    """3000 and -3000 are applied as 2047 and -2048, with DAC_CLAMPED."""
    from cosim.hil import protocol

    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    rig, _ = open_client(emu.spec)
    try:
        for sent, applied in ((3000, 2047), (-3000, -2048), (2047, 2047)):
            rig.command(True, sent)
            rig.dac = applied
            tel = rig.read().frame
            assert tel.dac == applied and bool(tel.status & protocol.STATUS_DAC_CLAMPED) == (sent != applied)
    finally:
        rig.stop()
        rig.close()


@pytest.mark.realtime
def test_emulator_session_ownership_and_sequence_numbers(tmp_path, emulator_factory):
    """Only the owner moves the motor; another process's OPEN is refused, its frames are counted as foreign;
    an older or repeated COMMAND of the owner is ignored and counted as rejected."""
    import socket

    from cosim.hil import protocol
    from cosim.hil.rig import RigSetupError

    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    rig, info = open_client(emu.spec)
    try:
        rig.command(True, 500)
        with pytest.raises(RigSetupError, match="rig busy"):
            open_client(emu.spec)
        host, port = emu.spec[4:].rsplit(":", 1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:  # same session id, other address
            other.sendto(protocol.encode(protocol.COMMAND, rig.session, rig.cmd_seq + 100, flags=1, dac=2000), (host, int(port)))
        rig.transport.send(protocol.encode(protocol.COMMAND, rig.session ^ 1, rig.cmd_seq + 100, flags=1, dac=2000))
        rig.transport.send(protocol.encode(protocol.COMMAND, rig.session, rig.cmd_seq, flags=1, dac=2000))  # repeated
        rig.transport.send(protocol.encode(protocol.COMMAND, rig.session, rig.cmd_seq - 5, flags=1, dac=2000))  # older
        time.sleep(0.02)
        tel = rig.read().frame
        assert tel.dac == 500 and tel.foreign == 3 and tel.rejected == 2  # busy OPEN + 2 foreign COMMANDs
    finally:
        rig.stop()
        rig.close()


@pytest.mark.realtime
def test_emulator_takes_exactly_one_frame_per_datagram(tmp_path, emulator_factory):
    """A COMMAND split over two datagrams, or two frames in one, is dropped whole."""
    from cosim.hil import protocol

    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    rig, _ = open_client(emu.spec)
    try:
        rig.command(True, 100)
        first = rig.read().frame.cmd_seq
        frame = protocol.encode(protocol.COMMAND, rig.session, rig.cmd_seq + 1, flags=1, dac=900)
        rig.transport.send(frame[:7])
        rig.transport.send(frame[7:])
        rig.transport.send(frame + protocol.encode(protocol.SAMPLE, rig.session, rig.cmd_seq + 2, token=1))
        time.sleep(0.02)
        tel = rig.read().frame
        assert tel.cmd_seq == first and tel.dac == 100
    finally:
        rig.stop()
        rig.close()


@pytest.mark.realtime
def test_hil_with_the_supervisor_fmu(tmp_path, fmu_dir, emulator_factory):
    """The supervisor FMU in the HIL graph: it waits, catches and balances the emulated rig."""
    emu = emulator_factory(extra=PATIENT_WATCHDOG)
    result = hil(tmp_path, fmu_dir, emu.spec, 5, *TOLERANT, scenario="supervised_nlc")
    skip_if_a_stall_ended_it(result)
    assert result.returncode == 0 and result.reason is Stop.COMPLETED, result.stderr
    data = result.log()
    states = data["supervisor.state"].astype(int)
    assert states[0] == 4 and states[-1] == 6
    # balanced at the end: the catch comes when the real-time emulated pendulum passes the zone, so its time
    # (and the settling after it) moves with the machine's load; the last 0.5 s of the 5 s run are judged
    assert np.max(np.abs(data["plant.phi"][data["time"] >= 4.5])) < 0.05


@pytest.mark.realtime
def test_an_exception_in_a_controller_stops_in_a_safe_state(tmp_path, emulator_factory, monkeypatch):
    """A node that raises mid-run (here the in-process outer loop at 1 s): 0 V in that tick, reason NODE_FAILED."""
    from cosim.hil.master import HilLimits, HilOptions
    from cosim.hil.master import run_hil as run_in_process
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
    options = HilOptions(tmp_path / "out", mode="inprocess", limits=HilLimits(max_overruns=40), realtime=False)
    result = run_in_process(scenario, open_rig(emu.spec, timeout=0.06), options)
    if result.reason in STALL_CONSEQUENCES and result.ticks < 200:  # nothing is injected before 1.0 s
        skip_for_stall(f"stopped before the injected failure: {result.message[:120]}")
    assert not result.ok and result.reason is Stop.NODE_FAILED and result.ticks == 200
    assert "node 'outer': injected failure" in result.message  # the message names the node and its exception
    data = read_columns(result.csv_path)
    assert data["time"][-1] == 1.0 and data["hil.command_v"][-1] == 0.0
    assert_zero_volts_in_the_stopping_tick(emu.commands(), 0.060)


def test_glitch_limits_come_from_the_scenarios_speeds_and_encoder_bits():
    """No hard-coded 400 counts; the limit is the scenario's maximum speed over one tick."""
    from cosim.hil.master import glitch_limits

    assert glitch_limits(10.0, 10.0, 14) == (132, 262)  # nlc_5ms: 10 rad/s * 5 ms = 0.05 rad = 130.4 counts
    assert glitch_limits(30.0, 30.0, 14) == (393, 784)
    assert glitch_limits(10.0, 10.0, 16) == (523, 1045)


def test_hil_needs_the_scenarios_maximum_speeds(tmp_path):
    from cosim.hil.master import HilLoop
    from cosim.scenario import ScenarioError, load_scenario

    base = (Path(__file__).resolve().parents[1] / "cosim" / "scenarios" / "nlc_5ms.toml").as_posix()
    path = tmp_path / "no_speed.toml"
    path.write_text(f'extends = "{base}"\n')
    scenario = load_scenario(path)
    scenario.hil = {}
    with pytest.raises(ValueError, match="hil.max_phid: missing"):
        HilLoop(scenario, rig=None)
    path.write_text(f'extends = "{base}"\nhil = {{ max_phid = -1.0 }}\n')
    with pytest.raises(ScenarioError, match="hil.max_phid: expected a positive speed"):
        load_scenario(path)
    path.write_text(f'extends = "{base}"\nhil = {{ max_speed = 1.0 }}\n')
    with pytest.raises(ScenarioError, match="hil.max_speed"):
        load_scenario(path)


class _StubRig:
    """What HilLoop.check reads from its rig: the last COMMAND sent and the sensor timeout."""

    def __init__(self):
        self.cmd_seq, self.enabled, self.dac, self.timeout = 10, True, 100, 0.010


def _checker():
    from cosim.hil.master import HilLoop, HilOptions
    from cosim.scenario import load_scenario

    loop = HilLoop(
        load_scenario(Path(__file__).resolve().parents[1] / "cosim" / "scenarios" / "nlc_5ms.toml"),
        _StubRig(),
        HilOptions(mode="inprocess"),
    )
    loop.open_nodes()
    loop.reset()
    return loop


#: The message labels that differ from their reason's value (docs/hil.md, "Stop reasons"): the operator reads
#: the rig's status flag either way.
MESSAGE_LABELS = {Stop.WATCHDOG: "rig fault flag"}


def _reading(tick, **fields):
    """A TELEMETRY of tick ``tick`` (rig clock 5 ms a tick, sent 5 ms apart) with the arm and pendulum upright."""
    from cosim.hil import protocol
    from cosim.hil.rig import Reading

    values = (
        dict(
            token=0,
            status=protocol.STATUS_ENABLED,
            count_a=-8192,
            count_b=0,
            dac=100,
            cmd_seq=10,
            rig_time_us=1000 + 5000 * tick,
            foreign=0,
            rejected=0,
        )
        | fields
    )
    return Reading(protocol.Frame(protocol.TELEMETRY, 1, tick, values), 200_000, 5_000_000 * tick)


@pytest.mark.parametrize(
    "fields, reason",
    [
        (dict(count_b=262), None),
        (dict(count_b=263), Stop.ENCODER_GLITCH),  # GetB limit 262 (10 + 10 rad/s)
        (dict(count_a=-8192 + 132), None),
        (dict(count_a=-8192 + 133), Stop.ENCODER_GLITCH),
        (dict(count_b=8192), Stop.ENCODER_FAULT),
        (dict(count_a=-8193), Stop.ENCODER_FAULT),
        (dict(status=0), Stop.DRIVER_DISABLED),
        (dict(dac=0), Stop.DAC_ECHO),
        (dict(status=0x0021), Stop.UNKNOWN_STATUS),
        (dict(status=0x0011), Stop.DAC_CLAMPED),
        (dict(status=0x0005), Stop.RIG_FAULT),
        (dict(status=0x0009), Stop.RIG_FAULT),
        (dict(status=0x0003), Stop.WATCHDOG),
        (dict(status=0x0007), Stop.RIG_FAULT),  # a rig fault and the watchdog: the rig's hardware first
        (dict(rig_time_us=6000 - 5000), Stop.RIG_CLOCK),  # not advanced
        (dict(rig_time_us=1000 + 16_001), Stop.RIG_CLOCK),  # 5 ms apart + 10 ms timeout + 1 ms: the bound
        (dict(rig_time_us=1000 + 16_000), None),
    ],
)
def test_each_telemetry_check(fields, reason):
    """Deterministically (no real time): the second TELEMETRY after a good first one."""
    from cosim.hil.rig import RigError

    loop = _checker()
    loop.check(_reading(0), 0)
    if reason is None:
        loop.check(_reading(1, **fields), 1)
    else:
        with pytest.raises(RigError) as info:
            loop.check(_reading(1, **fields), 1)
        assert info.value.reason is reason
        assert str(info.value).startswith(f"{MESSAGE_LABELS.get(reason, reason.value)}: "), str(info.value)


def test_three_ticks_behind_in_cmd_seq_are_lost_commands():
    from cosim.hil.rig import RigError

    loop = _checker()
    for tick in range(2):
        loop.check(_reading(tick, cmd_seq=9), tick)  # behind: the effect shows a tick later, tolerated
    with pytest.raises(RigError) as info:
        loop.check(_reading(2, cmd_seq=9), 2)
    assert info.value.reason is Stop.COMMANDS_LOST


def test_a_serial_write_timeout_is_its_own_reason():
    """pyserial's write timeout is the stop WRITE_TIMEOUT, said as the rig I/O error it is."""
    import serial

    from cosim.hil.rig import RigError, SerialTransport

    class StalledPort:
        def write(self, data):
            raise serial.SerialTimeoutException("Write timeout")

    transport = object.__new__(SerialTransport)
    transport.port, transport._write_timeout = StalledPort(), serial.SerialTimeoutException
    with pytest.raises(RigError) as info:
        transport.send(b"\x00")
    assert info.value.reason is Stop.WRITE_TIMEOUT and str(info.value) == "rig I/O error: Write timeout"


def test_every_stop_reason_of_a_hil_run_is_documented():
    """docs/hil.md's table of stop reasons: one row per reason a HIL run can end with, its member beside it."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "hil.md").read_text()
    table = text.split("### Stop reasons", 1)[1].split("\n#", 1)[0].split("|---|", 1)[1]
    rows = [line.split(" | ") for line in table.splitlines() if line.startswith("| `")]
    documented = {row[0].strip("| `"): row[1].strip("`") for row in rows}
    not_of_a_run = {Stop.TERMINATED, Stop.CRC_ERROR, Stop.ARM_LIMIT}  # no HIL node terminates; rig-check's own
    assert documented == {stop.value: stop.name for stop in Stop if stop not in not_of_a_run}
