"""The live view: the master's telemetry datagrams (cosim/hil/telemetry.py) and ``pendubot monitor``."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from hil_helpers import TIMING_STOPS, Emulator, run_hil

from cosim.graph import Stop
from cosim.hil.telemetry import DATAGRAM, TelemetrySender, decode, encode


def test_a_datagram_round_trips_and_foreign_bytes_are_ignored():
    data = encode(1234, 0.5, -3.0, float("nan"), 4.25, 0x0011, stopped=True)
    assert len(data) == DATAGRAM.size == 28
    sample = decode(data)
    assert (sample.tick, sample.phi, sample.psi, sample.u, sample.status, sample.stopped) == (1234, 0.5, -3.0, 4.25, 0x0011, True)
    assert np.isnan(sample.yref)
    assert decode(b"x" + data[1:]) is None and decode(data[:-1]) is None


def test_the_sender_never_raises_without_a_viewer():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there: ICMP errors come back
    sender = TelemetrySender("127.0.0.1", port)
    for tick in range(50):
        sender.send(tick, 0.0, 0.0, 0.0, 0.0, 0)
    assert sender.sent + sender.dropped == 50
    sender.close()


@pytest.mark.parametrize(
    "args, expected", [(["--listen", "::1:0", "--text"], "--listen"), (["--text", "--idle", "nan"], "--idle"), ([], "no display")]
)
def test_monitor_refuses_bad_options(args, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([sys.executable, "-m", "pendubot.cli", "monitor", *args], capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and expected in result.stderr, result.stderr


@pytest.mark.realtime
def test_the_monitor_shows_what_the_master_logs(tmp_path):
    """Every line the text view prints is a row of the log: its time, angles, reference and voltage."""
    monitor = subprocess.Popen(
        [sys.executable, "-m", "pendubot.cli", "monitor", "--text", "--idle", "2", "--duration", "60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    address = monitor.stdout.readline().split("listening on udp:")[1].strip()
    emu = Emulator(tmp_path, ["--udp", "127.0.0.1:0"], ["--watchdog-ms", "1000"])
    try:
        options = ("--mode", "inprocess", "--timeout-ms", "60", "--max-overruns", "400", "--telemetry", address)
        result = run_hil(emu.spec, tmp_path / "out", *options, duration=2)
    finally:
        emu.stop()
    out, err = monitor.communicate(timeout=60)
    # a timing stop: a stall of the machine stopped it, and the rows up to the stop are still logged and viewed
    assert result.reason is Stop.COMPLETED or result.reason in TIMING_STOPS, result.stderr
    log = result.log()
    rows = {round(t * 200): i for i, t in enumerate(log["time"])}
    lines = [line.split() for line in out.splitlines()]
    assert len(lines) >= 10, out + err
    for line in lines:
        i = rows[round(float(line[0]) * 200)]
        for value, column in zip(line[1:5], ("plant.phi", "plant.psi", "outer.yref", "hil.command_v")):
            assert abs(float(value) - log[column][i]) <= 1e-4 + 1e-6 * abs(log[column][i]), (line, column)
    received = int(err.split("monitor: ")[1].split()[0])
    # every row goes to the view; loopback drops only what arrives while the viewer is stalled for more than its
    # receive buffer (about a second of datagrams)
    assert 0.9 * len(log["time"]) <= received <= len(log["time"]), err


def test_hil_refuses_a_bad_telemetry_address_before_anything_is_sent(tmp_path):
    result = run_hil("udp:127.0.0.1:9", tmp_path / "o", "--telemetry", "localhost", timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "--telemetry" in result.stderr, result.stderr
    assert not (tmp_path / "o").exists()
