"""Judged cases: ``pendubot hil`` against a fake rig written from docs/rig_protocol.md alone (tests/fake_rig.py).

Every case checks the verdict (exit code and the one stderr line), and for every stop that
the stopping tick commanded 0 V, that the rig then received 0 V without ENABLE and CLOSE,
and that the log holds exactly one row per tick; for every refusal that the motor was
never enabled and nothing was logged.
"""
import subprocess
import sys

import numpy as np
import pytest

from conftest import read_columns, skip_if_a_timing_check_stopped_it
from fake_rig import CLOSE, COMMAND, DAC_CLAMPED, RIG_FAULT, WATCHDOG, Behaviour, FakeRig

pytestmark = pytest.mark.realtime

#: The fake rig answers from a thread of the (loaded) test process, which stalls for tens of ms now and
#: then (324 ms measured): a 200 ms sensor timeout rides that out and stays below the fake rig's 1 s
#: watchdog minus the 5 ms period (document section 9); 200 overruns cover the catch-up after a stall.
TIMEOUT = ["--timeout-ms", "200", "--max-overruns", "200"]
#: Glitch limits of nlc_5ms (hil.max_phid = hil.max_psid = 10 rad/s, 14 bits): GetA 132, GetB 262 counts per tick.
GETB_LIMIT = 262

CASES = [
    # id, behaviour, extra options, exit code, text of the stderr line
    ("conforming", {}, [], 0, ""),
    ("v1-rig", dict(v1=True), [], 2, "rig speaks rig protocol v1"),
    ("v3-rig", dict(version=3), [], 2, "rig speaks rig protocol v3"),
    ("busy", dict(busy=True), [], 2, "rig busy"),
    ("silent", dict(silent=True), [], 2, "no OPEN_ACK"),
    ("dead-driver", dict(dead_driver=True), [], 1, "motor driver not enabled"),
    ("dac-echo", dict(dac_offset=5), [], 1, "DAC echo"),
    ("ignores-commands", dict(ignore_commands=True), [], 1, "commands lost"),
    ("frozen-clock", dict(frozen_clock=True), [], 1, "rig clock"),
    ("answers-before-sample", dict(early_from=20), [], 1, "arrived before the SAMPLE was sent"),
    ("wrong-seq", dict(wrong_seq=True), [], 1, "answering another SAMPLE"),
    ("echo", dict(echo=True), [], 1, "not TELEMETRY"),
    ("foreign-address-at-open", dict(foreign_address=True), [], 2, "from another address"),
    ("foreign-address", dict(foreign_from=20), [], 1, "from another address"),
    ("other-session", dict(other_session=True), [], 1, "of another session"),
    ("encoder-out-of-range", dict(count_b=9000), [], 1, "GetB = 9000 outside -8192 .. 8191"),
    ("unknown-status-bit", dict(extra_status=0x0100), [], 1, "unknown status bits"),
    ("dac-clamped", dict(extra_status=DAC_CLAMPED), [], 1, "DAC clamped"),
    ("watchdog-latch-found", dict(prior_status=WATCHDOG), [], 0, ""),
    ("rig-fault-latched", dict(prior_status=RIG_FAULT), [], 2, "rig fault latched since an earlier session"),
    ("rig-fault-cleared", dict(prior_status=RIG_FAULT), ["--clear-faults"], 0, ""),
    ("rig-fault-cause-present", dict(prior_status=RIG_FAULT, fault_cause_present=True), ["--clear-faults"], 2,
     "the cause is present"),
    ("timeout-above-watchdog", dict(watchdog_ms=200), [], 2, "--timeout-ms: 200 ms + the 5 ms period"),
    ("encoder-bits-mismatch", dict(encoder_bits=16), [], 2, "encoder_bits = 16"),
    # three times the limit: the limit scales with the rig-clock time between two readings, which a stall
    # of the test machine stretches (the exact limit is tested without timing in test_hil.py)
    ("glitch", dict(count_b_at=(40, 3 * GETB_LIMIT, 1)), [], 1, "encoder glitch"),
    # under the glitch limit every tick, but 250 counts per 5 ms are 19 rad/s of pendulum against arm: the
    # filtered velocity passes hil.max_phid = 10 rad/s within a few ticks
    ("velocity-ramp", dict(count_b_ramp=(40, 250)), [], 1, "implausible velocity: filter.phid"),
    ("crc-loss-2-percent", dict(corrupt_every=50), [], 0, ""),
    ("silent-mid-run", dict(drop_from=60), [], 1, "sensor timeout"),
    ("late-answers", dict(delay_us=1200), [], 0, "201 rig answers past 1 ms"),   # a sleep never ends early
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_judged_case(tmp_path, case):
    name, behaviour, extra, code, text = case
    rig = FakeRig(Behaviour(**behaviour))
    try:
        result = subprocess.run([sys.executable, "-m", "pendubot.cli", "hil", "nlc_5ms", "--rig", rig.spec,
                                 "--duration", "1", "--mode", "inprocess", "--out", str(tmp_path), *TIMEOUT, *extra],
                                capture_output=True, text=True, timeout=120)
    finally:
        rig.close()
    assert result.returncode == code, result.stderr
    csv_path = tmp_path / "nlc_5ms.hil.csv"
    enables = [c for c in rig.commands() if c[1] & 1]
    if code == 0:
        assert result.stderr == "" and result.stdout.count("\n") == 1 and "HIL completed" in result.stdout
        assert text in result.stdout
        data = read_columns(csv_path)
        assert np.array_equal(np.round(data["time"] * 200), np.arange(201))    # one row per tick, none twice
        return
    assert result.stderr.count("\n") == 1 and text in result.stderr, result.stderr
    if code == 2:                                                       # refused: never enabled, nothing logged
        assert not enables and not csv_path.exists() and not (tmp_path / "nlc_5ms.hil.log").exists()
        return
    assert "STOPPED at t = " in result.stderr and "0 V, motor disabled" in result.stderr
    data = read_columns(csv_path)
    n = len(data["time"])
    assert np.array_equal(np.round(data["time"] * 200), np.arange(n))            # one row per tick up to the stopping one
    assert data["hil.command_v"][-1] == 0.0
    kinds = [kind for _, kind, _, _ in rig.received]
    last_enable = max(i for i, k in enumerate(rig.received) if k[1] == COMMAND and k[3][0] & 1)
    after = rig.received[last_enable + 1:]
    assert [f[3] for f in after if f[1] == COMMAND][:1] == [(0, 0)]    # then 0 V without ENABLE
    assert kinds[-1] == CLOSE


def test_crc_loss_is_logged_as_blind_ticks(tmp_path):
    """A tolerated CRC loss keeps its row, marked blind (2 % corruption: 1 in 50)."""
    rig = FakeRig(Behaviour(corrupt_every=50))
    try:
        result = subprocess.run([sys.executable, "-m", "pendubot.cli", "hil", "nlc_5ms", "--rig", rig.spec,
                                 "--duration", "3", "--mode", "inprocess", "--out", str(tmp_path), *TIMEOUT],
                                capture_output=True, text=True, timeout=120)
    finally:
        rig.close()
    skip_if_a_timing_check_stopped_it(result)
    assert result.returncode == 0, result.stderr
    data = read_columns(tmp_path / "nlc_5ms.hil.csv")
    assert len(data["time"]) == 601
    assert int(data["hil.blind"].sum()) == rig.telemetry_sent // 50 >= 11
    assert "12 blind ticks" in result.stdout or f"{int(data['hil.blind'].sum())} blind ticks" in result.stdout


def test_a_watchdog_latch_from_an_earlier_session_is_said_in_words(tmp_path):
    """The latch is found at OPEN, cleared by it, and said in the run log (not on stderr)."""
    rig = FakeRig(Behaviour(prior_status=WATCHDOG))
    try:
        result = subprocess.run([sys.executable, "-m", "pendubot.cli", "hil", "nlc_5ms", "--rig", rig.spec,
                                 "--duration", "0.5", "--mode", "inprocess", "--out", str(tmp_path), *TIMEOUT],
                                capture_output=True, text=True, timeout=120)
    finally:
        rig.close()
    assert result.returncode == 0 and result.stderr == ""
    log = (tmp_path / "nlc_5ms.hil.log").read_text()
    assert "watchdog had fired in an earlier session" in log and "OPEN cleared the latch" in log
    assert "warning(s) in" in result.stdout
