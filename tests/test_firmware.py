"""The rig firmware (firmware/, docs/firmware.md): host unit tests, the C plant against the Python
plant, the cross build, and the firmware in the loop as rig-sim (host process) and in QEMU.

The tools come from Debian (scripts/ci-apt-firmware.sh). Without them a test skips and says so,
except in CI (CI=true), where a missing tool is a failure.
"""

from __future__ import annotations

import os
import re
import secrets
import select
import shutil
import signal
import subprocess
import tempfile
import time
import tty
from pathlib import Path

import numpy as np
import pytest
from conftest import longest_silence, skip_for_stall
from hil_helpers import finish, start_hil

from cosim.graph import Stop
from cosim.hil import protocol
from cosim.hil.rig import STOP_REPEATS
from pendubot_fmu.plant import Plant
from pendubot_fmu.plant.encoder import dac_code, encoder_counts

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "firmware"
BUILD = FIRMWARE / "build"
RIG_SIM = BUILD / "host" / "rig-sim"
PIL_ELF = BUILD / "netduinoplus2" / "rig-pil.elf"
#: The firmware's watchdog (docs/rig_protocol.md section 6).
WATCHDOG_S = 0.050
#: The firmware checks the watchdog on every main-loop pass: rig-sim polls at least every
#: 0.5 ms, the QEMU build wakes at least every 1 ms (SysTick); the cut comes within that.
WATCHDOG_RESOLUTION_S = 0.001


def missing(what: str) -> None:
    """Skip naming what to install (``make test`` runs scripts/ci-apt-firmware.sh, which says why it could not)."""
    pytest.skip(f"{what} not installed: run scripts/ci-apt-firmware.sh")


def require(*tools: str) -> None:
    """Skip (fail under CI=true) unless every tool is on PATH."""
    absent = [t for t in tools if shutil.which(t) is None]
    if absent:
        missing(", ".join(absent))


def require_cmocka() -> None:
    require("cc", "make")
    if not Path("/usr/include/cmocka.h").exists():
        missing("libcmocka-dev")


def make(*targets: str) -> subprocess.CompletedProcess:
    result = subprocess.run(["make", "-C", str(FIRMWARE), *targets], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


@pytest.fixture(scope="module")
def host_build():
    require_cmocka()
    make("host")


@pytest.fixture(scope="module")
def pil_build():
    require("arm-none-eabi-gcc", "qemu-system-arm", "make")
    make("qemu")


def test_host_unit_tests_pass():
    require_cmocka()
    out = make("test").stdout
    summary = re.findall(r"^(\d+) passed, (\d+) failed$", out, re.M)
    assert summary, out
    passed, failed = map(int, summary[-1])
    assert failed == 0 and passed >= 32, out


@pytest.mark.parametrize(
    "params",
    [dict(phi0=0.05, psi0=0.1), dict(phi0=2.0, psid0=-1.0, c2=0.01, substeps=3), dict(c1=0.0, b1=0.1)],
    ids=["lab", "pendulum-friction", "no-stiction"],
)
def test_c_plant_matches_the_python_plant(host_build, params):
    """5 s of a 3 V chirp (0.2 .. 4.2 Hz) through the DAC: the C plant (pendubot_fmu/c/sim/plant.c) stays within
    1e-9 of pendubot_fmu.plant (the same operations in the same order: it is bit-identical on x86-64)."""
    t = np.arange(1000) * 0.005
    volts = 3.0 * np.sin(2 * np.pi * (0.2 * t + 0.4 * t * t))
    codes = [dac_code(float(v), 12, 5.0) for v in volts]
    plant = Plant(**params)
    ref = np.array([plant.step(k, 1, [c * 5.0 / 2048, 0.0, 0.0]) for k, c in enumerate(codes)], dtype=object)
    ref = np.array([[r[0], r[1], r[2], r[3], r[7], r[8]] for r in ref], dtype=float)
    out = subprocess.run(
        [str(BUILD / "host" / "plant-trace"), *(f"{k}={v}" for k, v in params.items())],
        input="\n".join(map(str, codes)),
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    c = np.array([line.split() for line in out.splitlines()], dtype=float)
    assert c.shape == ref.shape
    assert np.max(np.abs(c[:, :4] - ref[:, :4])) <= 1e-9
    assert np.array_equal(c[:, 4:], ref[:, 4:])  # the encoder counts
    assert np.max(np.abs(ref[:, 2])) > 0.5  # the chirp did move the arm


def test_cross_build_links_without_warnings_and_prints_its_size():
    require("arm-none-eabi-gcc", "make")
    result = make("-B", "cross", "qemu")  # -B: compile again, so warnings would show
    out = result.stdout
    assert "warning:" not in out + result.stderr  # (and -Werror makes any warning an error)
    size = re.search(r"STM32F407 Discovery: flash (\d+) bytes .* RAM (\d+) bytes", out)
    assert size, out
    flash, ram = map(int, size.groups())
    assert 0 < flash <= 1024 * 1024 and 0 < ram <= 128 * 1024  # the STM32F407VG's flash and SRAM
    assert (BUILD / "stm32f407" / "rig-firmware.bin").stat().st_size == flash


# ---------------------------------------------------------------- the firmware in the loop


def realtime() -> None:
    """SCHED_FIFO 60 for QEMU where permitted, above the master's 50 (rig-sim asks for the same itself):
    the emulated rig stands for hardware, which never waits for the master's process.

    QEMU hands each received byte to the emulated USART in a round trip between its threads; on a
    loaded machine those wake-ups are what makes a SAMPLE late. The guest sleeps in WFI between
    interrupts, so the real-time QEMU does not spin."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(60))
    except OSError:
        pass


class RigProcess:
    """rig-sim (``kind="rig-sim"``, on UDP or a pty; ``extra`` options after its own) or QEMU running the PIL
    build ``elf`` (``kind="qemu"``, pty).

    ``events()`` reads the firmware's event log: ``(time, event, seq, enabled, dac, status)`` rows,
    ``time`` in s on the rig's clock (rig-sim: the host's CLOCK_MONOTONIC, as ``time.monotonic``;
    QEMU: the guest's SysTick clock).
    """

    def __init__(self, tmp_path: Path, kind: str, transport: str = "pty", extra=(), elf: Path = PIL_ELF):
        self.kind = kind
        self.log = tmp_path / f"{kind}-events.csv"
        self.keeper = None
        if kind == "rig-sim":
            args = [
                str(RIG_SIM),
                "--pty" if transport == "pty" else "--udp",
                *(() if transport == "pty" else ("127.0.0.1:0",)),
                "--set",
                "phi0=0.05",
                "--set",
                "psi0=0.1",
                "--log",
                str(self.log),
                *extra,
            ]
        else:
            args = [
                "qemu-system-arm",
                "-M",
                "netduinoplus2",
                "-nographic",
                "-monitor",
                "none",
                "-serial",
                "pty",
                "-serial",
                f"file:{self.log}",
                "-kernel",
                str(elf),
            ]
        self.proc = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=realtime if kind == "qemu" else None
        )
        line = self.proc.stdout.readline()
        found = re.search(r"(/dev/pts/\d+|udp:[\d.]+:\d+)", line)
        assert found, line
        self.spec = found.group(1) if found.group(1).startswith("udp") else f"serial:{found.group(1)}"
        if self.spec.startswith("serial:"):
            # Keep the slave side open for the whole test: QEMU's pty back end stops reading
            # on a hang-up and looks again only once a second, and a killed master must not
            # cut the line. The test never reads from this descriptor while the master runs.
            self.keeper = os.open(self.spec[7:], os.O_RDWR | os.O_NOCTTY)
            tty.setraw(self.keeper)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.keeper is not None:
            os.close(self.keeper)
            self.keeper = None

    def events(self) -> list[tuple]:
        rows = []
        for line in self.log.read_text().splitlines()[1:]:
            t, event, seq, enabled, dac, status = line.split(",")
            rows.append((float(t), event, int(seq), int(enabled), int(dac), int(status)))
        return rows


@pytest.fixture
def fast_path(tmp_path):
    """A folder in memory (/dev/shm) where there is one: the logs the real-time processes write
    must not wait for a disk that other processes keep busy (a write can stall for tens of ms)."""
    if not Path("/dev/shm").is_dir():
        yield tmp_path
        return
    path = Path(tempfile.mkdtemp(prefix="test-firmware-", dir="/dev/shm"))
    yield path
    shutil.copytree(path, tmp_path / "logs", dirs_exist_ok=True)  # kept with pytest's tmp_path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def rig_factory(fast_path):
    started = []

    def start(kind, transport="pty", extra=(), tmp_path=None):
        rig = RigProcess(tmp_path or fast_path, kind, transport, extra)
        started.append(rig)
        return rig

    yield start
    for rig in started:
        rig.stop()


class Client:
    """A minimal protocol v2 master side written from docs/rig_protocol.md, for conformance tests."""

    def __init__(self, rig: RigProcess):
        self.session = secrets.randbits(32) | 1
        self.seq = 0
        if rig.spec.startswith("udp:"):
            import socket

            host, port = rig.spec[4:].rsplit(":", 1)
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.connect((host, int(port)))
            self.fd = self.sock.fileno()
            self.send_raw = self.sock.send
            self.read_raw = lambda: self.sock.recv(4096)
            self.frames = lambda data: [protocol.decode_datagram(data)]
        else:
            self.fd = rig.keeper
            self.send_raw = lambda data: os.write(self.fd, data)
            self.read_raw = lambda: os.read(self.fd, 4096)
            decoder = protocol.StreamDecoder()
            self.frames = decoder.feed

    def send(self, kind: int, **fields) -> int:
        self.seq = (self.seq + 1) & 0xFFFF
        self.send_raw(protocol.encode(kind, self.session, self.seq, **fields))
        return self.seq

    def receive(self, timeout: float):
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            if select.select([self.fd], [], [], left)[0]:
                frames = self.frames(self.read_raw())
                if frames:
                    return frames[0]
        return None

    def open(self, attempts: int = 40):
        """OPEN until answered (QEMU notices a new pty reader within about a second, then answers
        the OPENs queued so far in order: the first answer may be to an earlier one)."""
        sent = set()
        for _ in range(attempts):
            sent.add(self.send(protocol.OPEN))
            ack = self.receive(0.1)
            if ack is not None:
                assert ack.kind == protocol.OPEN_ACK and ack.seq in sent and ack.session == self.session
                self.first_prior_status = ack.prior_status
                while self.receive(0.02) is not None:  # the answers to the other queued OPENs
                    pass
                seq = self.send(protocol.OPEN)  # a fresh session: its watchdog timer starts now
                ack = self.receive(0.1)
                assert ack.kind == protocol.OPEN_ACK and ack.seq == seq and ack.session == self.session
                return ack
        raise AssertionError("no OPEN_ACK")

    def sample(self):
        token = secrets.randbits(32)
        sent = time.monotonic()
        seq = self.send(protocol.SAMPLE, token=token)
        tel = self.receive(0.1)
        assert tel is not None and tel.kind == protocol.TELEMETRY
        assert tel.seq == seq and tel.token == token
        return tel, time.monotonic() - sent


@pytest.mark.realtime
@pytest.mark.parametrize(
    "kind, transport", [("rig-sim", "pty"), ("rig-sim", "udp"), ("qemu", "pty")], ids=["rig-sim-pty", "rig-sim-udp", "qemu-pty"]
)
def test_the_firmware_speaks_protocol_v2(request, rig_factory, kind, transport):
    """Handshake, SAMPLE/TELEMETRY, COMMAND with clamping, foreign frames, the watchdog, CLOSE."""
    request.getfixturevalue("host_build" if kind == "rig-sim" else "pil_build")
    rig = rig_factory(kind, transport)
    client = Client(rig)
    ack = client.open()
    assert (ack.result, ack.watchdog_ms, ack.deadline_us, ack.encoder_bits, ack.dac_bits) == (0, 50, 1000, 14, 12)
    tel, _ = client.sample()
    assert tel.status == 0 and tel.cmd_seq == ack.seq
    assert (tel.count_a, tel.count_b) == encoder_counts(0.05, 0.1, 14)  # held at the initial state
    client.send(protocol.COMMAND, flags=protocol.FLAG_ENABLE, dac=4000)
    tel, _ = client.sample()
    assert tel.status == protocol.STATUS_ENABLED | protocol.STATUS_DAC_CLAMPED and tel.dac == 2047
    stale = client.seq - 1
    client.send_raw(protocol.encode(protocol.COMMAND, client.session, stale, flags=1, dac=5))  # an old seq
    client.send_raw(protocol.encode(protocol.COMMAND, client.session ^ 0xFFFF, client.seq + 9, flags=1, dac=5))
    client.send_raw(b"\xa5\x5a\x02\x02" + bytes(11))  # a damaged frame
    client.send(protocol.COMMAND, flags=protocol.FLAG_ENABLE, dac=-300)
    times = []
    for _ in range(20):
        tel, response = client.sample()
        times.append(response)
    assert tel.dac == -300 and tel.rejected == 1 and tel.foreign == 1 and tel.status == protocol.STATUS_ENABLED
    # the rig answers within 1 ms (section 7); the median of 20 round trips through the host's
    # pty or UDP stack measured 0.1-0.3 ms here, the bound leaves room for a loaded machine
    assert sorted(times)[len(times) // 2] < 0.005
    time.sleep(WATCHDOG_S + 0.05)
    tel, _ = client.sample()
    assert tel.status == protocol.STATUS_WATCHDOG and tel.dac == 0
    client.send(protocol.CLOSE)
    other = Client(rig)
    ack = other.open()
    assert ack.result == 0 and other.first_prior_status == protocol.STATUS_WATCHDOG
    rig.stop()
    events = [e[1] for e in rig.events()]
    assert events.count("watchdog") == 1 and events.count("open") >= 4 and "close" in events


@pytest.mark.realtime
@pytest.mark.parametrize(
    "inject, latched, event",
    [("fault@0.1", protocol.STATUS_RIG_FAULT, "rig fault"), ("encoder@0.1", protocol.STATUS_ENCODER_FAULT, "encoder fault")],
    ids=["rig-fault", "encoder-fault"],
)
def test_rig_sim_faults_latch_and_cut_the_motor(host_build, rig_factory, inject, latched, event):
    """A fault injected behind the HAL (0.1 s after the first enable) latches, drives 0 V and
    refuses enabling until CLEAR_FAULTS; with the cause still present, the latch stays."""
    rig = rig_factory("rig-sim", "udp", ["--inject", inject])
    client = Client(rig)
    client.open()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:  # the watchdog fed every 5 ms
        client.send(protocol.COMMAND, flags=protocol.FLAG_ENABLE, dac=500)
        time.sleep(0.005)
    tel, _ = client.sample()
    assert tel.status == latched and tel.dac == 0
    client.send(protocol.COMMAND, flags=protocol.FLAG_CLEAR_FAULTS, dac=0)
    client.send(protocol.COMMAND, flags=protocol.FLAG_ENABLE, dac=500)
    tel, _ = client.sample()
    assert tel.status == latched and tel.dac == 0 and tel.rejected == 0
    rig.stop()
    assert [e[1] for e in rig.events()].count(event) == 1


# ---------------------------------------------------------------- the HIL master against the firmware

#: The controllers' room on a machine shared by other test processes: a sensor timeout of 40 ms
#: keeps the master's timing relation with the firmware's 50 ms watchdog (section 9:
#: timeout + 5 ms < watchdog) while tolerating stalls of tens of ms; up to 40 overruns.
TOLERANT = ["--timeout-ms", "40", "--max-overruns", "40"]
#: Under QEMU a SAMPLE round trip is one QEMU I/O-thread round trip per byte (docs/firmware.md):
#: 2.4-3 ms median and up to 9 ms on an idle 2-core machine of this round, so ticks overrun in
#: streaks by design (1113 of 2401 ticks in a 12 s run that balanced, max|phi| 0.016 rad over its
#: last second). The overrun stop is rig-sim's to test; under QEMU it is effectively off.
QEMU_TOLERANT = ["--timeout-ms", "40", "--max-overruns", "100000"]


def read_log(path: Path) -> dict[str, np.ndarray]:
    """The columns of a HIL log; empty while the master has not written its header line yet."""
    text = path.read_text()
    if "\n" not in text:  # created, header not flushed yet (the master is polled)
        return {}
    lines = text.splitlines()
    names = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:] if line.count(",") == len(names) - 1]
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))  # the file may hold the header only
    return {name: data[:, i] for i, name in enumerate(names)}


#: A master that went this long (us) without a COMMAND (:func:`conftest.longest_silence`; 5 ms less
#: than the watchdog: the transit) leaves the rig its watchdog without one: the run then ends on the
#: watchdog however right both sides are.
STALL_US = (WATCHDOG_S - 0.005) * 1e6
#: Fresh rigs tried before a run that each time a stall of the shared machine ended is called inconclusive.
ATTEMPTS = 3


def late_command(events: list[tuple]) -> str:
    """Where the rig's log shows that its watchdog fired while the master's next COMMAND was on its
    way, the gap on the rig's clock; else ``""``. Every COMMAND of an expired session is rejected;
    once the master learns of the watchdog it sends :data:`~cosim.hil.rig.STOP_REPEATS` of them, so
    a rejected one more was sent before (the master's SAMPLEs take sequence numbers too)."""
    cut = [i for i, e in enumerate(events) if e[1] == "watchdog"]
    accepted = [e for e in events[: cut[0]] if e[1] == "command"] if cut else []
    rejected = [e for e in events[cut[0] + 1 :] if e[1] == "rejected"] if cut else []
    if not accepted or len(rejected) <= STOP_REPEATS:
        return ""
    return (
        f"COMMAND seq {rejected[0][2]} reached the rig {(rejected[0][0] - accepted[-1][0]) * 1000:.0f} ms "
        f"after seq {accepted[-1][2]}, after its watchdog"
    )


def balance(rig: RigProcess, out: Path, fmu_dir) -> tuple[subprocess.Popen, dict | None]:
    """Start the master on ``rig`` and wait until it logged 10 s (or stopped); the master and its log."""
    if rig.kind == "qemu":
        client = Client(rig)  # until QEMU has noticed the pty reader
        client.open()
        client.send(protocol.CLOSE)
    options = QEMU_TOLERANT if rig.kind == "qemu" else TOLERANT
    master = start_hil(rig.spec, out / "out", *options, duration=30, fmu_dir=fmu_dir)
    log_path = out / "out" / "nlc_5ms.hil.csv"
    deadline = time.monotonic() + 90
    data = None
    while time.monotonic() < deadline and master.poll() is None:
        time.sleep(0.05)
        if log_path.exists():
            data = read_log(log_path)
            if data and len(data["time"]) and data["time"][-1] >= 10.0:
                break
    return master, data


@pytest.mark.realtime
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["rig-sim", "qemu"])
def test_hil_master_balances_the_firmware_then_its_watchdog_cuts_the_motor(request, fast_path, fmu_dir, rig_factory, kind):
    """The HIL master balances the pendulum on the firmware for 10 s; killed (SIGKILL, no goodbye),
    the firmware's watchdog drives 0 V and disables the driver within 50 ms of its last COMMAND.

    The lab's 50 ms watchdog and a 40 ms sensor timeout stay, so a stall of the shared machine can
    end a run: one that the watchdog ended after the master went more than :data:`STALL_US` without
    a COMMAND (the master was stalled: its log's times), or while the next COMMAND was on its way
    (the rig's log: :func:`late_command`; the bytes were held up between them), or a sensor timeout (seen at load 6 on
    2 cores with both sides under SCHED_FIFO; on the pty the bytes also pass the kernel's tty work
    queue, which runs at ordinary priority), or pyserial's write timeout (a write call that took
    more than 50 ms: the master stalled inside it; seen once at load 6), or more than 40 consecutive
    overruns on rig-sim (the ticks run back to back after a stall and did not catch up within 40 of
    them), is repeated on a fresh rig, up to :data:`ATTEMPTS` runs, then skipped naming each stop;
    any other stop fails at once. Under QEMU overruns do not stop the run (:data:`QEMU_TOLERANT`)."""
    request.getfixturevalue("host_build" if kind == "rig-sim" else "pil_build")
    stalls = []
    for attempt in range(ATTEMPTS):
        out = fast_path / f"attempt{attempt}"
        out.mkdir()
        rig = rig_factory(kind, tmp_path=out)
        master, data = balance(rig, out, fmu_dir)
        if master.poll() is None:
            killed_at = time.monotonic()
            master.kill()
            run = finish(master, out / "out")
            if run.outcome is None:
                break  # killed while it ran (no outcome written): the case under test
            # it stopped by itself between the last look at its log and the kill (seen once under QEMU:
            # a 40 ms sensor timeout at t = 10.010 s): judged like any other stop
        else:
            run = finish(master, out / "out")
        err = run.stderr.strip()
        data = read_log(run.csv_path) if run.csv_path.exists() else {}  # with the stopping tick's row
        rig.stop()  # its log complete
        silence, at = longest_silence(data)
        events = rig.events()
        why = ""
        if run.reason is Stop.WATCHDOG:
            late = late_command(events)
            why = (
                f" after the master went {silence / 1000:.0f} ms without a COMMAND (at t = {at:.3f} s)"
                if silence > STALL_US
                else f" ({late})"
                if late
                else ""
            )
        if not (why or run.reason in (Stop.SENSOR_TIMEOUT, Stop.WRITE_TIMEOUT, Stop.OVERRUNS)):
            pytest.fail(
                f"{err} (the master's longest silence: {silence / 1000:.1f} ms at t = {at:.3f} s; the rig's last events: {events[-6:]})"
            )
        stalls.append(err.split("STOPPED at ")[-1].split(" (0 V")[0] + why)
    else:
        skip_for_stall(f"each of {ATTEMPTS} runs ended on a deadline the loaded machine missed: {'; '.join(stalls)}")
    # balanced: the thresholds of tests/test_hil.py (upright within 0.05 rad over the last second)
    ten = data["time"] <= 10.0
    assert data["time"][ten][-1] == 10.0 and len(data["time"][ten]) == 2001
    last = ten & (data["time"] >= 9.0)
    assert np.max(np.abs(data["plant.phi"][last])) < 0.05
    assert np.max(np.abs(data["plant.psi"][last])) < 0.2
    assert np.max(np.abs(data["inner.u"][ten])) > 0.1
    time.sleep(0.3)
    rig.stop()
    events = rig.events()
    commands = [e for e in events if e[1] == "command"]
    cut = [e for e in events if e[1] == "watchdog"]
    assert len(cut) == 1, events[-5:]
    _, _, _, enabled, dac, status = cut[0]
    assert enabled == 0 and dac == 0 and status & protocol.STATUS_WATCHDOG
    # on the rig's clock, from the last COMMAND: the watchdog's resolution plus as much again for
    # scheduling (measured on a loaded machine: 50.3 ms on rig-sim, 50.2-50.8 ms under QEMU)
    silence = cut[0][0] - commands[-1][0]
    assert WATCHDOG_S <= silence <= WATCHDOG_S + 2 * WATCHDOG_RESOLUTION_S, silence
    if kind == "rig-sim":
        # rig-sim's clock is ours: from the kill (the master's last COMMAND may still be on its way
        # when it is killed, so up to the same bound; measured 50.4 ms)
        after_kill = cut[0][0] - killed_at
        assert after_kill <= WATCHDOG_S + 2 * WATCHDOG_RESOLUTION_S, after_kill


FAULTS = [
    ("fault@1.0", Stop.RIG_FAULT),
    ("encoder@1.0", Stop.RIG_FAULT),
    ("drop@1.0", Stop.SENSOR_TIMEOUT),
    ("corrupt@1.0", Stop.CRC_ERRORS),
    ("glitch@1.0=3000", Stop.ENCODER_GLITCH),
    ("freeze@1.0", Stop.FROZEN_SENSOR),
    ("delay@1.0=25", Stop.SENSOR_TIMEOUT),
]
FAULT_TIMEOUT_MS = 15
#: As tests/test_hil.py gives the emulator: these tests are about the faults, not the watchdog, and
#: the shared test machines stall a process for more than 50 ms now and then.
PATIENT_WATCHDOG = ["--watchdog-ms", "300"]


@pytest.mark.realtime
@pytest.mark.slow
@pytest.mark.parametrize("inject, reason", FAULTS, ids=[f[0] for f in FAULTS])
def test_each_hil_fault_stops_the_master_on_rig_sim(fast_path, fmu_dir, host_build, rig_factory, inject, reason):
    """The fault tests of tests/test_hil.py against the firmware: the faults injected behind its
    HAL and on its transport; the master stops in that tick at 0 V, the firmware ends disabled.

    Every fault is injected at t = 1.0 s, so a stop before t = 0.9 s is not the fault's: with the
    15 ms sensor timeout these cases need (below the 25 ms delay case), a stall of the machine can
    end a run early (seen once in a clean-clone run: "sensor timeout ... within 15 ms" at
    t = 0.640 s). Such a run is repeated on a fresh rig, up to :data:`ATTEMPTS` runs, then skipped
    naming each stop; any other stop is judged."""
    early = []
    for attempt in range(ATTEMPTS):
        out = fast_path / f"attempt{attempt}"
        rig = rig_factory("rig-sim", "udp", ["--inject", inject, *PATIENT_WATCHDOG])
        master = start_hil(
            rig.spec, out / "out", "--timeout-ms", str(FAULT_TIMEOUT_MS), "--max-overruns", "200", duration=4, fmu_dir=fmu_dir
        )
        run = finish(master, out / "out")
        message = run.stderr.strip().splitlines()[-1] if run.stderr.strip() else ""
        if not (run.reason is not Stop.COMPLETED and run.stopped_at is not None and run.stopped_at < 0.9):
            break
        early.append(message.split("STOPPED at ")[-1].split(" (0 V")[0])
        rig.stop()
    else:
        skip_for_stall(f"each of {ATTEMPTS} runs stopped before the fault at t = 1.0 s: {'; '.join(early)}")
    assert run.returncode == 1 and run.reason is reason, (run.reason, message)
    assert "STOPPED at t = " in message and "0 V, motor disabled" in message
    data = read_log(run.csv_path)
    assert 0.9 <= data["time"][-1] <= 1.7 and data["hil.command_v"][-1] == 0.0
    rig.stop()
    commands = [e for e in rig.events() if e[1] == "command"]
    live = [i for i, c in enumerate(commands) if c[4] != 0]
    assert live and all(c[4] == 0 for c in commands[live[-1] + 1 :])
    # the first 0 V came in the stopping tick: one period plus the sensor timeout (+2 ms slack, as test_hil.py)
    assert commands[live[-1] + 1][0] - commands[live[-1]][0] <= 0.005 + FAULT_TIMEOUT_MS / 1000 + 0.002
    assert commands[-1][3] == 0
