"""Judged cases: ``pendubot hil`` against a fake rig written from docs/rig_protocol.md alone (tests/fake_rig.py).

Every case checks the verdict: the exit code, the typed reason of the outcome file for a run
(with what its message must name where the reason alone does not tell the case), the one
stderr line naming the fault for a refusal; for every stop that the stopping tick commanded
0 V, that the rig then received 0 V without ENABLE and CLOSE, and that the log holds exactly
one row per tick; for every refusal that the motor was never enabled and nothing was logged.
"""

import numpy as np
import pytest
from fake_rig import CLOSE, COMMAND, DAC_CLAMPED, RIG_FAULT, WATCHDOG, Behaviour, FakeRig
from hil_helpers import HilRun, run_hil, skip_if_a_timing_check_stopped_it

from cosim.graph import Stop

pytestmark = pytest.mark.realtime

#: The fake rig answers from a thread of the (loaded) test process, which stalls for tens of ms now and
#: then (324 ms measured): a 200 ms sensor timeout rides that out and stays below the fake rig's 1 s
#: watchdog minus the 5 ms period (document section 9); 200 overruns cover the catch-up after a stall.
TIMEOUT = ["--timeout-ms", "200", "--max-overruns", "200"]
#: Glitch limits of nlc_5ms (hil.max_phid = hil.max_psid = 10 rad/s, 14 bits): GetA 132, GetB 262 counts per tick.
GETB_LIMIT = 262

CASES = [
    # id, behaviour, extra options, exit code, the run's reason (a refusal: None), what its one line must name
    ("conforming", {}, [], 0, Stop.COMPLETED, ""),
    ("v1-rig", dict(v1=True), [], 2, None, "rig speaks rig protocol v1"),
    ("v3-rig", dict(version=3), [], 2, None, "rig speaks rig protocol v3"),
    ("busy", dict(busy=True), [], 2, None, "rig busy"),
    ("silent", dict(silent=True), [], 2, None, "no OPEN_ACK"),
    ("dead-driver", dict(dead_driver=True), [], 1, Stop.DRIVER_DISABLED, ""),
    ("dac-echo", dict(dac_offset=5), [], 1, Stop.DAC_ECHO, ""),
    ("ignores-commands", dict(ignore_commands=True), [], 1, Stop.COMMANDS_LOST, ""),
    ("frozen-clock", dict(frozen_clock=True), [], 1, Stop.RIG_CLOCK, ""),
    ("answers-before-sample", dict(early_from=20), [], 1, Stop.SENSOR_TIMEOUT, "arrived before the SAMPLE was sent"),
    ("wrong-seq", dict(wrong_seq=True), [], 1, Stop.SENSOR_TIMEOUT, "answering another SAMPLE"),
    ("echo", dict(echo=True), [], 1, Stop.SENSOR_TIMEOUT, "not TELEMETRY"),
    ("foreign-address-at-open", dict(foreign_address=True), [], 2, None, "from another address"),
    ("foreign-address", dict(foreign_from=20), [], 1, Stop.SENSOR_TIMEOUT, "from another address"),
    ("other-session", dict(other_session=True), [], 1, Stop.SENSOR_TIMEOUT, "of another session"),
    ("encoder-out-of-range", dict(count_b=9000), [], 1, Stop.ENCODER_FAULT, "GetB = 9000 outside -8192 .. 8191"),
    ("unknown-status-bit", dict(extra_status=0x0100), [], 1, Stop.UNKNOWN_STATUS, ""),
    ("dac-clamped", dict(extra_status=DAC_CLAMPED), [], 1, Stop.DAC_CLAMPED, ""),
    ("watchdog-latch-found", dict(prior_status=WATCHDOG), [], 0, Stop.COMPLETED, ""),
    ("rig-fault-latched", dict(prior_status=RIG_FAULT), [], 2, None, "rig fault latched since an earlier session"),
    ("rig-fault-cleared", dict(prior_status=RIG_FAULT), ["--clear-faults"], 0, Stop.COMPLETED, ""),
    (
        "rig-fault-cause-present",
        dict(prior_status=RIG_FAULT, fault_cause_present=True),
        ["--clear-faults"],
        2,
        None,
        "the cause is present",
    ),
    ("timeout-above-watchdog", dict(watchdog_ms=200), [], 2, None, "--timeout-ms: 200 ms + the 5 ms period"),
    ("encoder-bits-mismatch", dict(encoder_bits=16), [], 2, None, "encoder_bits = 16"),
    # three times the limit: the limit scales with the rig-clock time between two readings, which a stall
    # of the test machine stretches (the exact limit is tested without timing in test_hil.py)
    ("glitch", dict(count_b_at=(40, 3 * GETB_LIMIT, 1)), [], 1, Stop.ENCODER_GLITCH, ""),
    # under the glitch limit every tick, but 250 counts per 5 ms are 19 rad/s of pendulum against arm: the
    # filtered velocity passes hil.max_phid = 10 rad/s within a few ticks
    ("velocity-ramp", dict(count_b_ramp=(40, 250)), [], 1, Stop.IMPLAUSIBLE_VELOCITY, "filter.phid"),
    ("crc-loss-2-percent", dict(corrupt_every=50), [], 0, Stop.COMPLETED, ""),
    ("silent-mid-run", dict(drop_from=60), [], 1, Stop.SENSOR_TIMEOUT, ""),
    ("late-answers", dict(delay_us=1200), [], 0, Stop.COMPLETED, "201 rig answers past 1 ms"),  # a sleep never ends early
]


def hil(tmp_path, rig: FakeRig, duration: float, *extra: str) -> HilRun:
    """``pendubot hil nlc_5ms`` (controllers in-process) against the fake rig, which is closed after the run."""
    try:
        return run_hil(rig.spec, tmp_path, "--mode", "inprocess", *TIMEOUT, *extra, duration=duration)
    finally:
        rig.close()


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_judged_case(tmp_path, case):
    name, behaviour, extra, code, reason, text = case
    rig = FakeRig(Behaviour(**behaviour))
    result = hil(tmp_path, rig, 1, *extra)
    assert result.returncode == code, result.stderr
    enables = [c for c in rig.commands() if c[1] & 1]
    if code == 2:  # refused: one line naming the fault, never enabled, nothing logged
        assert result.stderr.count("\n") == 1 and text in result.stderr, result.stderr
        assert not enables and not result.csv_path.exists() and not (tmp_path / "nlc_5ms.hil.log").exists()
        return
    assert result.reason is reason, (result.reason, result.stderr)
    if code == 0:
        assert result.stderr == "" and result.stdout.count("\n") == 1 and "HIL completed" in result.stdout
        assert text in result.stdout
        data = result.log()
        assert np.array_equal(np.round(data["time"] * 200), np.arange(201))  # one row per tick, none twice
        return
    result.assert_stopped(reason)
    assert text in result.outcome["message"], result.outcome
    data = result.log()
    n = len(data["time"])
    assert np.array_equal(np.round(data["time"] * 200), np.arange(n))  # one row per tick up to the stopping one
    kinds = [kind for _, kind, _, _ in rig.received]
    last_enable = max(i for i, k in enumerate(rig.received) if k[1] == COMMAND and k[3][0] & 1)
    after = rig.received[last_enable + 1 :]
    assert [f[3] for f in after if f[1] == COMMAND][:1] == [(0, 0)]  # then 0 V without ENABLE
    assert kinds[-1] == CLOSE


def test_crc_loss_is_logged_as_blind_ticks(tmp_path):
    """A tolerated CRC loss keeps its row, marked blind (2 % corruption: 1 in 50)."""
    rig = FakeRig(Behaviour(corrupt_every=50))
    result = hil(tmp_path, rig, 3)
    skip_if_a_timing_check_stopped_it(result)
    assert result.returncode == 0 and result.reason is Stop.COMPLETED, result.stderr
    data = result.log()
    assert len(data["time"]) == 601
    assert int(data["hil.blind"].sum()) == rig.telemetry_sent // 50 >= 11
    assert result.outcome["blind_ticks"] == int(data["hil.blind"].sum())
    assert f"{result.outcome['blind_ticks']} blind ticks" in result.stdout


def test_a_watchdog_latch_from_an_earlier_session_is_said_in_words(tmp_path):
    """The latch is found at OPEN, cleared by it, and said in the run log (not on stderr)."""
    result = hil(tmp_path, FakeRig(Behaviour(prior_status=WATCHDOG)), 0.5)
    assert result.returncode == 0 and result.reason is Stop.COMPLETED and result.stderr == ""
    assert any("watchdog had fired in an earlier session" in w for w in result.outcome["warnings"])
    log = (tmp_path / "nlc_5ms.hil.log").read_text()
    assert "watchdog had fired in an earlier session" in log and "OPEN cleared the latch" in log
    assert "warning(s) in" in result.stdout
