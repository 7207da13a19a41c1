"""Rig emulator: the plant model behind rig protocol v2 (``docs/rig_protocol.md``), in real time.

It stands in for the lab rig, in its own process, and implements the firmware's side of
the document: sessions (OPEN/OPEN_ACK, foreign frames ignored and counted), monotonic
COMMAND sequence numbers, DAC clamping reported by DAC_CLAMPED, the latched status bits
(every latch holds 0 V and refuses enables until cleared as the document says), the
watchdog (``--watchdog-ms``, 50 ms) and one frame per UDP datagram. Each new session
starts a new experiment: until its first accepted COMMAND that enables the motor, the
plant is held at its initial state (as a technician holds the pendulum until the
controller takes over); from then on (emulator time 0, from which fault times count) it
advances the plant block every 5 ms on absolute monotonic deadlines with the voltage
applied (zero-order hold). Faults can be injected at given times (deterministic) or at
random rates (seeded): dropped and delayed frames, corrupted CRC, encoder glitches,
a frozen sensor, the rig's own fault (latched once at its time). Two options make a faulty
lab rig for bring-up checks (``pendubot rig-check``): ``--reverse`` wires an encoder or the
motor backwards, ``--link-latency-ms`` holds the rig's answers as a USB-serial adapter does
(:class:`LinkLatency`).

``pendubot rig-emulator --udp 127.0.0.1:0`` or ``--pty`` prints one line
``rig-emulator: listening on udp:127.0.0.1:PORT`` (or ``serial:/dev/pts/N``) and runs
until SIGINT/SIGTERM or ``--duration``.
"""
from __future__ import annotations

import csv
import gc
import heapq
import math
import os
import random
import select
import signal
import socket
import sys
import termios
import time
import tty
from dataclasses import dataclass, field

from pendubot_fmu.blocks import BASE_STEP, ParameterError
from pendubot_fmu.plant import Plant
from pendubot_fmu.plant.encoder import dac_volts, wrap_counts

from . import protocol
from .rig import parse_udp_address

STEP_NS = round(BASE_STEP * 1e9)
WATCHDOG_MS = 50.0
#: The watchdog must outlast one period; its OPEN_ACK field is a u16 of milliseconds (document section 9).
WATCHDOG_RANGE_MS = (6.0, 60000.0)
#: How long an injected encoder glitch lasts (three steps: a master sampling at 5 ms sees it).
GLITCH_S = 0.015
FAULT_KINDS = ("drop", "delay", "corrupt", "glitch", "freeze", "fault")
#: What ``--reverse`` can wire backwards: the arm encoder (GetA), the relative encoder (GetB), the motor.
REVERSIBLE = ("encoder-a", "encoder-b", "motor")
#: ``--link-latency-ms ftdi``: the latency timer of an FTDI adapter under Linux's ftdi_sio (ms, its default).
FTDI_LATENCY_MS = 16.0
#: Bytes an FT232R sends at once, before its latency timer expires (a 64-byte USB packet less 2 status bytes).
FTDI_PACKET_BYTES = 62
#: ``--link-latency-ms`` range (ms): the adapters' latency_timer takes 1 .. 255.
LINK_LATENCY_RANGE_MS = (0.0, 255.0)


class LinkLatency:
    """The rig-to-host half of a USB-serial adapter: answers held until its latency timer expires.

    An FTDI adapter passes received bytes to the host when a full USB packet is buffered
    (:data:`FTDI_PACKET_BYTES`) or when its latency timer, free running with period
    ``latency_ms``, expires; a 34-byte TELEMETRY therefore waits up to one period (uniformly
    in ``0 .. latency_ms`` for a SAMPLE sent at a random time). On UDP each held frame
    still leaves as its own datagram.

    Parameters
    ----------
    latency_ms : float
        The timer's period (ms), > 0.
    t0_ns : int
        Where the timer's periods start (monotonic ns).
    """

    def __init__(self, latency_ms: float, t0_ns: int):
        self.period_ns = max(int(latency_ms * 1e6), 1)
        self.t0_ns = t0_ns
        self.held: list[tuple[bytes, object]] = []
        self.due_ns: int | None = None           # the timer's next expiry while bytes are held

    def hold(self, data: bytes, peer, now_ns: int) -> list[tuple[bytes, object]]:
        """Buffer one answer received at ``now_ns``; returns what leaves at once (all, when a packet is full)."""
        if self.due_ns is None:
            self.due_ns = now_ns + self.period_ns - (now_ns - self.t0_ns) % self.period_ns
        self.held.append((data, peer))
        if sum(len(d) for d, _ in self.held) >= FTDI_PACKET_BYTES:
            return self.release()
        return []

    def release(self) -> list[tuple[bytes, object]]:
        """Everything held, in order (the timer expired or a packet is full)."""
        out, self.held, self.due_ns = self.held, [], None
        return out


@dataclass
class Faults:
    """Fault injection: ``at[kind] = (time_s, value)`` from then on, plus random rates."""

    at: dict[str, tuple[float, float]] = field(default_factory=dict)   # glitch: lasts GLITCH_S
    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    seed: int = 0

    @classmethod
    def parse(cls, specs, drop_rate: float = 0.0, corrupt_rate: float = 0.0, seed: int = 0) -> "Faults":
        """Build from ``KIND@TIME[=VALUE]`` strings (see ``pendubot rig-emulator --help``)."""
        at = {}
        for spec in specs:
            kind, sep, rest = spec.partition("@")
            when, _, value = rest.partition("=")
            if kind not in FAULT_KINDS or not sep:
                raise ValueError(f"--inject: expected KIND@TIME[=VALUE] with KIND one of {', '.join(FAULT_KINDS)}, "
                                 f"got {spec!r}")
            try:
                at[kind] = (float(when), float(value) if value else 0.0)
            except ValueError:
                raise ValueError(f"--inject {spec!r}: TIME and VALUE must be numbers") from None
            if not (math.isfinite(at[kind][0]) and at[kind][0] >= 0 and math.isfinite(at[kind][1])):
                raise ValueError(f"--inject {spec!r}: TIME must be a finite number >= 0 and VALUE finite")
        for name, rate in (("--drop-rate", drop_rate), ("--corrupt-rate", corrupt_rate)):
            if not 0.0 <= rate <= 1.0:              # also refuses nan
                raise ValueError(f"{name}: must be in [0, 1], got {rate}")
        return cls(at, drop_rate, corrupt_rate, seed)

    def active(self, kind: str, t: float) -> bool:
        """Whether the deterministic fault ``kind`` is in force at time ``t`` (s)."""
        return kind in self.at and t >= self.at[kind][0]


class UdpServer:
    """UDP endpoint of the emulator (IPv4): every datagram is one frame; answers go to its sender."""

    datagrams = True

    def __init__(self, host: str, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise ValueError(f"--udp {host}:{port}: cannot listen there: {exc.strerror}") from None
        self.sock.setblocking(False)
        host, port = self.sock.getsockname()
        self.spec = f"udp:{host}:{port}"

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> list[tuple[bytes, object]]:
        chunks = []
        while True:
            try:
                chunks.append(self.sock.recvfrom(4096))
            except (BlockingIOError, ConnectionRefusedError):
                return chunks

    def send(self, data: bytes, peer) -> None:
        try:
            self.sock.sendto(data, peer)
        except OSError:
            pass                              # the master is gone: its next read times out

    def close(self) -> None:
        self.sock.close()


class PtyServer:
    """Pseudo-terminal pair: the master side is the emulator's, the slave path is the 'serial port'."""

    datagrams = False

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave, termios.TCSANOW)
        os.set_blocking(self.master, False)
        self.spec = f"serial:{os.ttyname(self.slave)}"

    def fileno(self) -> int:
        return self.master

    def read(self) -> list[tuple[bytes, object]]:
        try:
            return [(os.read(self.master, 4096), None)]
        except (BlockingIOError, OSError):
            return []

    def send(self, data: bytes, peer) -> None:
        try:
            os.write(self.master, data)
        except OSError:
            pass

    def close(self) -> None:
        os.close(self.master)
        os.close(self.slave)


class RigEmulator:
    """The emulated rig (the firmware's side of ``docs/rig_protocol.md``).

    Parameters
    ----------
    server : UdpServer or PtyServer
        Where the master talks to.
    plant_parameters : dict
        Parameters of the plant block (initial state, friction, noise, encoder and DAC bits, ...).
    faults : Faults
        What to inject.
    log_path : str, optional
        CSV of every frame handled and every status change (time, event, seq, enabled, dac, status).
    watchdog_ms : float
        Firmware watchdog (ms); OPEN_ACK reports it rounded down to whole milliseconds.
    reverse : iterable of str
        What is wired backwards (:data:`REVERSIBLE`): an encoder's count is negated (wrapped),
        the motor turns the other way for the same code (the DAC echo stays the code).
    link_latency_ms : float
        Latency timer of the emulated USB-serial adapter (:class:`LinkLatency`); 0: none.
    """

    def __init__(self, server, plant_parameters: dict, faults: Faults, log_path: str | None = None,
                 watchdog_ms: float = WATCHDOG_MS, reverse=(), link_latency_ms: float = 0.0):
        self.watchdog_ms = int(watchdog_ms)
        self.watchdog_ns = self.watchdog_ms * 1_000_000
        self.server = server
        self.plant_parameters = dict(plant_parameters)
        self.plant = Plant(**plant_parameters)
        self.encoder_bits = self.plant.p["encoder_bits"]
        self.reverse = frozenset(reverse)
        self.dac_bits = self.plant.p["dac_bits"]
        self.u_max = self.plant.p["u_max"]
        self.dac_half = 1 << (self.dac_bits - 1)
        self.faults = faults
        self.rng = random.Random(faults.seed)
        self.decoder = protocol.StreamDecoder()
        self.enabled = False
        self.dac = 0
        self.status = 0
        self.counts = self._counts()
        self.frozen = None
        self.tick = 0
        self.t0 = time.monotonic_ns()
        self.clock0 = self.t0
        self.started = False
        self.fault_raised = False
        # the session (document section 4)
        self.owner = None                    # (session id, address)
        self.session_state = "none"          # none, active, expired
        self.cmd_seq = 0
        self.foreign = 0
        self.rejected = 0
        self.last_command = self.t0
        self.delayed: list[tuple[int, bytes, object]] = []
        self.link = LinkLatency(link_latency_ms, self.t0) if link_latency_ms > 0 else None
        self.running = True
        # line-buffered would block the serving loop on a slow disk; the log is complete when the emulator stops
        self._log_file = open(log_path, "w", newline="", buffering=1 << 16) if log_path else None
        self._log = csv.writer(self._log_file) if self._log_file else None
        if self._log:
            self._log.writerow(["time", "event", "seq", "enabled", "dac", "status"])

    def _counts(self) -> tuple[int, int]:
        y = self.plant.outputs_named()
        a, b = y["enc_a"], y["enc_b"]
        if "encoder-a" in self.reverse:
            a = wrap_counts(-a, self.encoder_bits)
        if "encoder-b" in self.reverse:
            b = wrap_counts(-b, self.encoder_bits)
        return a, b

    def send(self, data: bytes, peer) -> None:
        """An answer to the master, through the emulated adapter when it has a latency timer."""
        if self.link is None:
            self.server.send(data, peer)
            return
        for held, to in self.link.hold(data, peer, time.monotonic_ns()):
            self.server.send(held, to)

    def now(self) -> float:
        """Emulator time (s) since the controller took over (since start before that)."""
        return (time.monotonic_ns() - self.t0) / 1e9

    def record(self, event: str, seq: int = -1) -> None:
        if self._log:
            self._log.writerow([f"{self.now():.6f}", event, seq, int(self.enabled), self.dac, self.status])

    def _output_off(self) -> None:
        self.enabled = False
        self.dac = 0

    def receive(self, chunks) -> None:
        """Decode what arrived (one frame per datagram on UDP, a byte stream on the pty) and handle it."""
        for data, peer in chunks:
            if self.server.datagrams:
                try:
                    frame = protocol.decode_datagram(data)
                except protocol.FrameError as exc:
                    self.record(f"dropped {exc.verdict}")
                    continue
                self.handle(frame, peer)
            else:
                for frame in self.decoder.feed(data):
                    self.handle(frame, peer)

    def _count(self, name: str) -> None:
        setattr(self, name, min(getattr(self, name) + 1, 0xFFFF))

    def handle(self, frame: protocol.Frame, peer) -> None:
        """One valid frame from ``peer`` (document sections 4-7)."""
        if frame.kind == protocol.OPEN:
            self.open(frame, peer)
            return
        if frame.kind not in (protocol.SAMPLE, protocol.COMMAND, protocol.CLOSE):
            return                                                   # a rig frame: not for the rig
        if self.owner != (frame.session, peer):
            if self.owner is not None:
                self._count("foreign")
            self.record("foreign", frame.seq)
            return
        if frame.kind == protocol.SAMPLE:
            self.answer(frame, peer)
        elif frame.kind == protocol.CLOSE:
            self._output_off()
            self.owner, self.session_state = None, "none"
            self.record("close", frame.seq)
        else:
            self.command(frame)

    def open(self, frame: protocol.Frame, peer) -> None:
        ack = dict(prior_status=self.status | (protocol.STATUS_ENABLED if self.enabled else 0),
                   watchdog_ms=self.watchdog_ms, deadline_us=protocol.DEADLINE_US, encoder_bits=self.encoder_bits,
                   dac_bits=self.dac_bits)
        if frame.session == 0:
            return
        if self.session_state == "active" and self.owner[1] != peer:
            self._count("foreign")
            self.record("open refused", frame.seq)
            self.send(protocol.encode(protocol.OPEN_ACK, frame.session, frame.seq, result=protocol.OPEN_BUSY, **ack),
                      peer)
            return
        self._output_off()
        if self.owner is None or self.owner[0] != frame.session:
            self._restart_plant()
        self.status &= ~protocol.STATUS_WATCHDOG
        self.owner, self.session_state = (frame.session, peer), "active"
        self.cmd_seq = frame.seq
        self.foreign = self.rejected = 0
        self.last_command = time.monotonic_ns()
        self.record("open", frame.seq)
        self.send(protocol.encode(protocol.OPEN_ACK, frame.session, frame.seq, result=protocol.OPEN_ACCEPTED, **ack),
                  peer)

    def _restart_plant(self) -> None:
        """A new session is a new experiment: the plant back at its initial state, held until enabled."""
        if self.started:
            self.plant = Plant(**self.plant_parameters)
            self.counts = self._counts()
            self.frozen = None
            self.started = False
            self.fault_raised = False
            self.record("plant reset")

    def command(self, frame: protocol.Frame) -> None:
        flags, dac = frame.flags, frame.dac
        if self.session_state != "active" or not protocol.newer(frame.seq, self.cmd_seq) or \
                flags & ~protocol.FLAGS_KNOWN or (flags & protocol.FLAG_CLEAR_FAULTS and flags & protocol.FLAG_ENABLE):
            self._count("rejected")
            self.record("rejected", frame.seq)
            return
        self.cmd_seq = frame.seq
        self.last_command = time.monotonic_ns()
        if flags & protocol.FLAG_CLEAR_FAULTS:
            self.status &= ~(protocol.STATUS_RIG_FAULT | protocol.STATUS_ENCODER_FAULT)   # injected causes are momentary
            self.record("clear faults", frame.seq)
        clamped = min(max(dac, -self.dac_half), self.dac_half - 1)
        self.status = (self.status | protocol.STATUS_DAC_CLAMPED) if clamped != dac else \
            (self.status & ~protocol.STATUS_DAC_CLAMPED)
        if flags & protocol.FLAG_ENABLE and not self.status & protocol.STATUS_LATCHED:
            if not self.started:
                self.started = True                                  # time 0: the controller takes over
                self.t0 = self.last_command
                self.tick = 0
            self.enabled = True
            self.dac = clamped
        else:
            self._output_off()
        self.record("command", frame.seq)

    def answer(self, frame: protocol.Frame, peer) -> None:
        t = self.now()
        if self.faults.active("drop", t) or self.rng.random() < self.faults.drop_rate:
            return
        status = self.status | (protocol.STATUS_ENABLED if self.enabled else 0)
        reply = bytearray(protocol.encode(
            protocol.TELEMETRY, frame.session, frame.seq, token=frame.token, status=status, count_a=self.counts[0],
            count_b=self.counts[1], dac=self.dac, cmd_seq=self.cmd_seq,
            rig_time_us=((time.monotonic_ns() - self.clock0) // 1000) & 0xFFFFFFFF, foreign=self.foreign,
            rejected=self.rejected))
        if self.faults.active("corrupt", t) or self.rng.random() < self.faults.corrupt_rate:
            reply[-1] ^= 0xFF
        if self.faults.active("delay", t):
            heapq.heappush(self.delayed, (time.monotonic_ns() + int(self.faults.at["delay"][1] * 1e6), bytes(reply), peer))
        else:
            self.send(bytes(reply), peer)

    def advance(self) -> None:
        """One 5 ms step of the firmware and the plant."""
        t = (self.tick + 1) * BASE_STEP
        if self.session_state == "active" and time.monotonic_ns() - self.last_command > self.watchdog_ns:
            self.session_state = "expired"
            if self.enabled:
                self._output_off()
                self.status |= protocol.STATUS_WATCHDOG
            self.record("watchdog")
        if self.faults.active("fault", t) and not self.fault_raised:
            self.fault_raised = True
            self._output_off()
            self.status |= protocol.STATUS_RIG_FAULT
            self.record("rig fault")
        volts = dac_volts(self.dac, self.dac_bits, self.u_max) if self.enabled else 0.0
        if "motor" in self.reverse:
            volts = -volts
        self.plant.step(self.tick, 1, [volts, 0.0, 0.0])
        self.tick += 1
        counts = self._counts()
        if self.faults.active("freeze", t):
            self.frozen = self.frozen or self.counts
            counts = self.frozen
        glitch_start = self.faults.at.get("glitch", (math.inf, 0))[0]
        if glitch_start <= t < glitch_start + GLITCH_S:
            jump = int(self.faults.at["glitch"][1] or 1 << (self.encoder_bits - 3))     # 2048 counts at 14 bits
            counts = (counts[0], wrap_counts(counts[1] + jump, self.encoder_bits))
        self.counts = counts

    def run(self, duration: float | None = None) -> None:
        """Serve until stopped (SIGINT/SIGTERM) or for ``duration`` seconds."""
        end = None if duration is None else self.t0 + int(duration * 1e9)
        fd = self.server.fileno()
        while self.running and (end is None or time.monotonic_ns() < end):
            deadline = self.t0 + (self.tick + 1) * STEP_NS if self.started else time.monotonic_ns() + STEP_NS
            while True:
                now = time.monotonic_ns()
                while self.delayed and self.delayed[0][0] <= now:
                    _, data, peer = heapq.heappop(self.delayed)
                    self.send(data, peer)
                if self.link and self.link.due_ns is not None and self.link.due_ns <= now:
                    for data, peer in self.link.release():          # the adapter's latency timer expired
                        self.server.send(data, peer)
                wake = min(deadline, self.delayed[0][0]) if self.delayed else deadline
                if self.link and self.link.due_ns is not None:
                    wake = min(wake, self.link.due_ns)
                if now >= deadline:
                    break
                ready, _, _ = select.select([fd], [], [], max(wake - now, 0) / 1e9)
                if ready:
                    was_started = self.started
                    self.receive(self.server.read())
                    if self.started and not was_started:
                        break                                        # time 0 was just set
            if self.started:
                self.advance()
            elif self.session_state == "active" and time.monotonic_ns() - self.last_command > self.watchdog_ns:
                self.session_state = "expired"                       # an idle session before the start
                self.record("watchdog")

    def close(self) -> None:
        self.server.close()
        if self._log_file:
            self._log_file.close()


def parse_link_latency(text: str) -> float:
    """``--link-latency-ms``: a number of ms in :data:`LINK_LATENCY_RANGE_MS` or ``ftdi`` (:data:`FTDI_LATENCY_MS`)."""
    if text == "ftdi":
        return FTDI_LATENCY_MS
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    low, high = LINK_LATENCY_RANGE_MS
    if not low <= value <= high:                                           # also refuses nan
        raise ValueError(f"--link-latency-ms: expected a number of ms in [{low:g}, {high:g}] or 'ftdi' "
                         f"({FTDI_LATENCY_MS:g} ms), got {text!r}")
    return value


def _finite_in(value: float, low: float, high: float, option: str, unit: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{option}: must be a finite number in [{low:g}, {high:g}] {unit}, got {value!r}")
    return value


def main(args) -> int:
    """``pendubot rig-emulator``: check every option, print where it listens, serve."""
    try:
        faults = Faults.parse(args.inject, args.drop_rate, args.corrupt_rate, args.seed)
        params = {}
        for item in args.set:
            name, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set: expected NAME=VALUE, got {item!r}")
            try:
                params[name] = int(value) if value.lstrip("-").isdigit() else float(value)
            except ValueError:
                raise ValueError(f"--set {item!r}: VALUE must be a number") from None
            if not math.isfinite(params[name]):
                raise ValueError(f"--set {item!r}: VALUE must be finite")
        _finite_in(args.watchdog_ms, *WATCHDOG_RANGE_MS, "--watchdog-ms", "ms")
        latency = parse_link_latency(args.link_latency_ms)
        for item in args.reverse:
            if item not in REVERSIBLE:
                raise ValueError(f"--reverse: expected one of {', '.join(REVERSIBLE)}, got {item!r}")
        if args.duration is not None:
            _finite_in(args.duration, BASE_STEP, 1e7, "--duration", "s")
        Plant.check_parameters(params)
        bits = Plant(**params).p
        if not 2 <= bits["dac_bits"] <= 16 or bits["encoder_bits"] > 16:
            raise ValueError("--set: the rig has a DAC of 2 .. 16 bits and encoders of at most 16 bits "
                             f"(the frames carry i16), got dac_bits={bits['dac_bits']}, "
                             f"encoder_bits={bits['encoder_bits']}")
        udp = None if args.pty else parse_udp_address(
            args.udp if args.udp and ":" in args.udp else f"127.0.0.1:{args.udp or 0}", "--udp")
        server = PtyServer() if args.pty else UdpServer(*udp)
    except (ValueError, ParameterError) as exc:
        print(f"pendubot rig-emulator: {exc}", file=sys.stderr)
        return 2
    emulator = RigEmulator(server, params, faults, args.log, args.watchdog_ms, args.reverse, latency)

    def stop(signum, frame):
        emulator.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    from .master import setup_realtime

    granted = setup_realtime(not args.no_rt, cpu=0, priority=40)
    gc.collect()
    gc.freeze()
    gc.disable()                        # no collection pauses while serving
    print(f"rig-emulator: listening on {server.spec} ({granted})", flush=True)
    try:
        emulator.run(args.duration)
    finally:
        emulator.close()
    return 0
