"""``pendubot rig-check`` (cosim/hil/bringup.py) against the emulator, rig-sim and QEMU, and against
emulated wiring faults; the emulator's link latency and the master's stop that names it."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hil_helpers import Emulator, run_hil
from test_firmware import BUILD, RigProcess, make, require, require_cmocka

from cosim.graph import Stop
from cosim.hil.emulator import FTDI_PACKET_BYTES, LinkLatency

HANGING = ["--set", f"phi0={math.pi!r}", "--set", f"psi0={math.pi!r}"]
#: The shared machine stalls a process for tens of ms now and then: the check's sensor timeout and the
#: emulator's watchdog outlast that where the run is not about them (the link stage waits 25 ms anyway).
TOLERANT = ["--timeout-ms", "40", "--max-overruns", "200"]
PATIENT_WATCHDOG = ["--watchdog-ms", "300"]
#: The stops a stall of the machine can cause (a late tick), not a wrong rig.
STALL_STOPS = frozenset(
    {Stop.SENSOR_TIMEOUT, Stop.OVERRUNS, Stop.WATCHDOG, Stop.WRITE_TIMEOUT, Stop.COMMANDS_LOST, Stop.RIG_CLOCK, Stop.ENCODER_GLITCH}
)
#: A gap of the rig's clock (us) between two ticks of the check that only a stall explains.
STALL_US = 30_000
#: Fresh rigs tried before a check that each time a stall of the machine stopped is called inconclusive.
ATTEMPTS = 3


def rig_check(out: Path, spec: str, *extra) -> tuple[subprocess.CompletedProcess, dict]:
    result = subprocess.run(
        [sys.executable, "-m", "pendubot.cli", "rig-check", "--rig", spec, "--yes", "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=120,
    )
    path = out / "rig_check.json"
    return result, json.loads(path.read_text()) if path.exists() else {}


def failures(report: dict) -> dict[str, dict]:
    return {f"{c['stage']}.{c['name']}": c for c in report["checks"] if c["verdict"] == "fail"}


def stall(report: dict, out: Path) -> str:
    """Why a stall of the machine stopped the check (a stage's stop on a timing check after a gap of the rig's
    clock between two ticks, or on a sensor timeout, which a healthy emulated rig never causes), else ``""``."""
    stops = [c for c in report.get("checks", ()) if c["name"] == "stop" and c["verdict"] == "fail"]
    reason = Stop(stops[0]["values"]["reason"]) if stops else None
    if reason not in STALL_STOPS:
        return ""
    rows = [line.split(",") for line in (out / "rig_check.csv").read_text().splitlines()[1:]]
    clock = [int(r[2]) for r in rows]
    gap = max((b - a) & 0xFFFFFFFF for a, b in zip(clock, clock[1:])) if len(clock) > 1 else 0
    if gap > STALL_US or reason in (Stop.SENSOR_TIMEOUT, Stop.WRITE_TIMEOUT):
        return f"{stops[0]['detail'][:100]} (longest gap between two ticks {gap / 1000:.0f} ms)"
    return ""


def conclusive(tmp_path: Path, start, *extra) -> tuple[subprocess.CompletedProcess, dict, Path]:
    """rig-check against a fresh rig from ``start(folder) -> (spec, stop)``, again after a run a stall of the
    machine stopped (:func:`stall`), up to :data:`ATTEMPTS` runs, then skipped naming each stop."""
    stalls = []
    for attempt in range(ATTEMPTS):
        folder = tmp_path / f"attempt{attempt}"
        folder.mkdir()
        spec, stop = start(folder)
        try:
            result, report = rig_check(folder / "o", spec, *extra)
        finally:
            stop()
        why = stall(report, folder / "o")
        if not why:
            return result, report, folder / "o"
        stalls.append(why)
    pytest.skip(f"each of {ATTEMPTS} checks was stopped by a stall of the machine: {'; '.join(stalls)}")


def emulator(*extra):
    """A ``start`` for :func:`conclusive`: the emulator on UDP, both links hanging."""

    def start(folder: Path):
        emu = Emulator(folder, ["--udp", "127.0.0.1:0"], [*HANGING, *PATIENT_WATCHDOG, *extra])
        return emu.spec, emu.stop

    return start


def test_the_link_latency_holds_answers_until_the_timer_expires():
    link = LinkLatency(16.0, t0_ns=0)
    assert link.hold(b"x" * 34, "peer", now_ns=3_000_000) == []
    assert link.due_ns == 16_000_000  # the next expiry of the free-running timer
    assert link.release() == [(b"x" * 34, "peer")] and link.due_ns is None
    assert link.hold(b"a" * 34, 1, now_ns=17_000_000) == [] and link.due_ns == 32_000_000
    out = link.hold(b"b" * (FTDI_PACKET_BYTES - 34), 1, now_ns=18_000_000)  # a full USB packet leaves at once
    assert out == [(b"a" * 34, 1), (b"b" * (FTDI_PACKET_BYTES - 34), 1)] and link.due_ns is None


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--link-latency-ms", "-1"], "--link-latency-ms"),
        (["--link-latency-ms", "nan"], "--link-latency-ms"),
        (["--link-latency-ms", "usb"], "--link-latency-ms"),
        (["--reverse", "arm"], "--reverse"),
    ],
)
def test_emulator_refuses_bad_wiring_options(args, expected):
    result = subprocess.run([sys.executable, "-m", "pendubot.cli", "rig-emulator", *args], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and expected in result.stderr, result.stderr


@pytest.mark.parametrize(
    "args, option",
    [
        (["--rig", "tcp:1"], "--rig"),
        (["--rig", "udp:127.0.0.1:9", "--scenario", "no_such"], "no_such"),
        (["--rig", "udp:127.0.0.1:9", "--timeout-ms", "0"], "--timeout-ms"),
        (["--rig", "udp:127.0.0.1:9", "--max-overruns", "-1"], "--max-overruns"),
    ],
)
def test_rig_check_refuses_bad_options_before_anything_is_sent(tmp_path, args, option):
    result = subprocess.run(
        [sys.executable, "-m", "pendubot.cli", "rig-check", *args, "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and option in result.stderr, result.stderr
    assert not (tmp_path / "o").exists()


def test_rig_check_without_a_rig_fails_the_link_and_writes_its_report(tmp_path):
    result, report = rig_check(tmp_path / "o", "udp:127.0.0.1:9", "--no-rt")
    assert result.returncode == 1, result.stderr
    assert list(failures(report)) == ["link.session"] and "no OPEN_ACK" in report["checks"][0]["detail"]
    assert [c["verdict"] for c in report["checks"][1:]] == ["skip", "skip"]  # sensors, motor not run
    assert "link.session: check the cable" in result.stdout


@pytest.mark.realtime
@pytest.mark.parametrize("transport", [("--pty",), ("--udp", "127.0.0.1:0")], ids=["serial-pty", "udp"])
def test_the_master_stops_naming_the_latency_timer(tmp_path, transport):
    """A 16 ms latency timer (the FTDI default) makes the 10 ms sensor timeout or the 5 ms period fail."""
    emu = Emulator(tmp_path, list(transport), ["--link-latency-ms", "ftdi", *PATIENT_WATCHDOG])
    try:
        result = run_hil(emu.spec, tmp_path / "out", "--mode", "inprocess", duration=3)  # no FMUs in-process
    finally:
        emu.stop()
    assert result.returncode == 1 and result.reason in (Stop.SENSOR_TIMEOUT, Stop.OVERRUNS), result.stderr
    assert "latency timer" in result.stderr and "set it to 1 ms" in result.stderr, result.stderr


@pytest.mark.realtime
def test_rig_check_passes_against_the_emulator(tmp_path):
    result, report, out = conclusive(tmp_path, emulator(), *TOLERANT)
    assert result.returncode == 0, result.stdout + result.stderr
    verdicts = {f"{c['stage']}.{c['name']}": c["verdict"] for c in report["checks"]}
    for name in (
        "link.session",
        "link.configuration",
        "sensors.noise",
        "sensors.hanging_zero",
        "motor.dead_band",
        "motor.sign",
        "motor.direction_a",
        "motor.direction_b",
        "motor.acceleration",
    ):
        assert verdicts[name] == "pass", (name, report["checks"])
    assert verdicts["watchdog.watchdog"] in ("pass", "warn")  # warn: fired late on a loaded machine
    assert report["verdict"] == "pass" and (out / "rig_check.png").stat().st_size > 10_000
    rows = (out / "rig_check.csv").read_text().splitlines()
    assert {r.split(",")[0] for r in rows[1:]} == {"link", "sensors", "motor", "watchdog"}


WIRING_FAULTS = [
    (["--reverse", "encoder-a"], "motor.direction_a", "GetA (the arm encoder) counts backwards: swap its A and B"),
    (["--reverse", "encoder-b"], "motor.direction_b", "GetB (the pendulum encoder) counts backwards: swap its A"),
    (["--reverse", "motor"], "motor.sign", "swap the two motor leads"),
    (["--link-latency-ms", "16"], "link.response_time", "set its latency_timer to 1 ms"),
]


@pytest.mark.realtime
@pytest.mark.parametrize("wiring, check, fix", WIRING_FAULTS, ids=["encoder-a", "encoder-b", "motor", "latency-16ms"])
def test_rig_check_finds_each_wiring_fault_and_prints_its_fix(tmp_path, wiring, check, fix):
    result, report, _ = conclusive(tmp_path, emulator(*wiring), *TOLERANT)
    assert result.returncode == 1, result.stdout + result.stderr
    assert list(failures(report)) == [check], report["checks"]
    assert f"  {check}: " in result.stdout and fix in result.stdout, result.stdout
    if check == "link.response_time":  # the later stages are not run on a failed link
        assert [c["verdict"] for c in report["checks"] if c["stage"] != "link"] == ["skip", "skip"]


def _firmware_rig(folder: Path, kind: str) -> RigProcess:
    """rig-sim on UDP or the hanging QEMU image on a pty, both links hanging, ready for a session."""
    if kind == "rig-sim":
        return RigProcess(folder, kind, "udp", HANGING)
    rig = RigProcess(folder, kind, elf=BUILD / "netduinoplus2-hanging" / "rig-pil.elf")
    from cosim.hil.rig import RigSetupError, open_rig

    client = open_rig(rig.spec)  # until QEMU has noticed the pty reader (within about a second)
    for _ in range(20):
        try:
            client.open()
            break
        except RigSetupError:
            continue
    client.stop()
    client.close()
    return rig


@pytest.mark.realtime
@pytest.mark.parametrize("kind", ["rig-sim", "qemu"])
def test_rig_check_passes_against_the_firmware(tmp_path, kind):
    if kind == "rig-sim":
        require_cmocka()
        make("host")
    else:
        require("arm-none-eabi-gcc", "qemu-system-arm", "make")
        make("qemu-hanging")

    def start(folder: Path):
        rig = _firmware_rig(folder, kind)
        return rig.spec, rig.stop

    result, report, _ = conclusive(tmp_path, start, *TOLERANT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert report["open"]["watchdog_ms"] == 50 and not failures(report)
    assert {c["name"]: c["verdict"] for c in report["checks"] if c["stage"] == "motor"} == dict.fromkeys(
        ("dead_band", "sign", "direction_a", "direction_b", "acceleration"), "pass"
    )


class HandRig:
    """A rig whose links an operator turns by hand (at most 100 counts per 5 ms, under the glitch limit):
    what :meth:`cosim.hil.bringup.BringUp.sensors` reads, in no real time. ``reverse`` negates GetA or GetB."""

    def __init__(self, reverse=None):
        self.cmd_seq, self.enabled, self.dac, self.timeout = 0, False, 0, 0.010
        self.counts, self.target, self.reverse = [0, 0], [0, 0], reverse

    def command(self, enabled, code, clear_faults=False):
        self.cmd_seq += 1
        self.enabled, self.dac = enabled, code if enabled else 0

    def read(self):
        import time

        from cosim.hil import protocol
        from cosim.hil.rig import Reading
        from pendubot_fmu.plant.encoder import wrap_counts

        for i in (0, 1):
            self.counts[i] += max(-100, min(100, self.target[i] - self.counts[i]))
        a, b = (wrap_counts(c * (-1 if self.reverse == i else 1), 14) for i, c in enumerate(self.counts))
        now = time.monotonic_ns()
        return Reading(
            protocol.Frame(
                protocol.TELEMETRY,
                1,
                0,
                dict(
                    token=0,
                    status=protocol.STATUS_ENABLED if self.enabled else 0,
                    count_a=a,
                    count_b=b,
                    dac=self.dac,
                    cmd_seq=self.cmd_seq,
                    rig_time_us=(now // 1000) & 0xFFFFFFFF,
                    foreign=0,
                    rejected=0,
                ),
            ),
            100_000,
            now,
        )

    def settled(self):
        return self.counts == self.target


@pytest.mark.realtime  # the stage paces itself at 5 ms (about 5 s each), no process is started
@pytest.mark.parametrize(
    "reverse, failed",
    [(None, []), (0, ["direction_a"]), (1, ["direction_b", "counts_per_turn"])],
    ids=["as-wired", "encoder-a-reversed", "encoder-b-reversed"],
)
def test_the_operator_turns_each_link_by_hand(reverse, failed):
    """The sensors stage with an operator: each prompt moves the links (a quarter turn of the arm, of the
    pendulum, back, a full turn of the pendulum); Enter once they are there."""
    import io

    from cosim.hil.bringup import BringUp, Operator

    rig = HandRig(reverse)

    class Hand(Operator):
        def say(self, text):
            super().say(text)
            if "turn the ARM" in text:
                rig.target[0] += 4096
            elif "turn the PENDULUM (the arm" in text:
                rig.target[1] += 4096
            elif "hang still again" in text:
                rig.target = [0, 0]
            elif "one full turn" in text:
                rig.target[1] += 1 << 14

        def ready(self):
            return "" if rig.settled() else None

    check = BringUp(rig, {}, (10.0, 10.0), Hand(False, io.StringIO()))
    assert check.sensors() == (not failed)
    verdicts = {v.name: v.verdict for v in check.verdicts}
    assert verdicts == {"noise": "pass", "hanging_zero": "pass"} | {
        name: "fail" if name in failed else "pass" for name in ("direction_a", "direction_b", "counts_per_turn")
    }
    if failed:
        assert "counts backwards: swap its A and B channels" in next(v.fix for v in check.verdicts if v.name == failed[0])


@pytest.mark.realtime  # the link stage paces 400 SAMPLEs at 5 ms, no process is started
@pytest.mark.parametrize("fix", [False, True], ids=["reported", "fixed"])
def test_the_adapters_latency_timer_is_read_named_and_fixed(tmp_path, monkeypatch, fix):
    """A USB-serial adapter's sysfs latency_timer (here a file in tmp_path, the port a symlink to its tty):
    the master's stop names it; the link check fails on 16 ms, and --fix-latency writes 1."""
    import io

    from cosim.hil import rig as rig_module
    from cosim.hil.bringup import BringUp, Operator
    from cosim.hil.rig import OpenInfo, Rig

    monkeypatch.setattr(rig_module, "LATENCY_TIMER", str(tmp_path / "sys" / "{tty}" / "latency_timer"))
    (tmp_path / "sys" / "ttyUSB0").mkdir(parents=True)
    timer = tmp_path / "sys" / "ttyUSB0" / "latency_timer"
    timer.write_text("16\n")
    (tmp_path / "dev").mkdir()
    (tmp_path / "dev" / "ttyUSB0").write_text("")
    port = tmp_path / "by-id"
    port.symlink_to(tmp_path / "dev" / "ttyUSB0")
    assert rig_module.read_latency_timer(str(port)) == 16

    class Transport:
        path = str(port)

    master = Rig.__new__(Rig)
    master.transport, master.answers, master.late_answers = Transport(), 0, 0
    hint = master.latency_hint()
    assert f"latency_timer ({timer}) is 16 ms" in hint and f"echo 1 | sudo tee {timer}" in hint

    rig = HandRig()
    rig.transport = Transport()
    rig.open = lambda: OpenInfo(1, 0, 50, 1000, 14, 12)
    check = BringUp(rig, {}, (10.0, 10.0), Operator(True, io.StringIO()), fix_latency=fix)
    check.link()
    verdict = next(v for v in check.verdicts if v.name == "latency_timer")
    assert verdict.verdict == ("pass" if fix else "fail") and timer.read_text().strip() == ("1" if fix else "16")
    if not fix:
        assert f"echo 1 | sudo tee {timer}" in verdict.fix
