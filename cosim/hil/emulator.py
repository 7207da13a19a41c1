"""Rig emulator: the plant model behind the rig protocol, in real time, in its own process.

It stands in for the lab rig. Until the first COMMAND that enables the motor, the plant
is held at its initial state (as a technician holds the pendulum until the controller
takes over); from then on (emulator time 0) it advances the plant block every 5 ms on
absolute monotonic deadlines with the voltage last commanded (zero-order hold), answers SAMPLE
frames with TELEMETRY, and behaves like the firmware: a watchdog forces 0 V and latches
``STATUS_WATCHDOG`` when no COMMAND arrives for 50 ms (``--watchdog-ms``), until a COMMAND
that disables the motor clears it. Faults can be injected at given times (deterministic) or at random
rates (seeded): dropped and delayed frames, corrupted CRC, encoder glitches, a frozen
sensor, the rig's own fault flag.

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
from pendubot_fmu.plant.encoder import RIG_ENCODER_BITS, dac_volts, wrap_counts

from . import protocol

STEP_NS = 5_000_000
WATCHDOG_S = 0.05
#: How long an injected encoder glitch lasts (three steps: a master sampling at 5 ms sees it).
GLITCH_S = 0.015
FAULT_KINDS = ("drop", "delay", "corrupt", "glitch", "freeze", "fault")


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
        for name, rate in (("--drop-rate", drop_rate), ("--corrupt-rate", corrupt_rate)):
            if not 0.0 <= rate <= 1.0:
                raise ValueError(f"{name}: must be in [0, 1], got {rate}")
        return cls(at, drop_rate, corrupt_rate, seed)

    def active(self, kind: str, t: float) -> bool:
        """Whether the deterministic fault ``kind`` is in force at time ``t`` (s)."""
        return kind in self.at and t >= self.at[kind][0]


class UdpServer:
    """UDP endpoint of the emulator; answers the last peer that wrote to it."""

    def __init__(self, host: str, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.peer = None
        host, port = self.sock.getsockname()
        self.spec = f"udp:{host}:{port}"

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> bytes:
        try:
            data, self.peer = self.sock.recvfrom(4096)
            return data
        except BlockingIOError:
            return b""

    def send(self, data: bytes) -> None:
        if self.peer is not None:
            self.sock.sendto(data, self.peer)

    def close(self) -> None:
        self.sock.close()


class PtyServer:
    """Pseudo-terminal pair: the master side is the emulator's, the slave path is the 'serial port'."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave, termios.TCSANOW)
        os.set_blocking(self.master, False)
        self.spec = f"serial:{os.ttyname(self.slave)}"

    def fileno(self) -> int:
        return self.master

    def read(self) -> bytes:
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def send(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except OSError:
            pass

    def close(self) -> None:
        os.close(self.master)
        os.close(self.slave)


class RigEmulator:
    """The emulated rig.

    Parameters
    ----------
    server : UdpServer or PtyServer
        Where the master talks to.
    plant_parameters : dict
        Parameters of the plant block (initial state, friction, noise, ...).
    faults : Faults
        What to inject.
    log_path : str, optional
        CSV of every COMMAND received and every status change (time, event, seq, enabled, dac, status).
    """

    def __init__(self, server, plant_parameters: dict, faults: Faults, log_path: str | None = None,
                 watchdog: float = WATCHDOG_S):
        self.watchdog_ns = int(watchdog * 1e9)
        self.server = server
        self.plant = Plant(**plant_parameters)
        self.faults = faults
        self.rng = random.Random(faults.seed)
        self.decoder = protocol.Decoder()
        self.enabled = False
        self.volts = 0.0
        self.dac = 0
        self.status = 0
        self.counts = self._counts()
        self.frozen = None
        self.tick = 0
        self.t0 = time.monotonic_ns()
        self.started = False
        self.last_command = self.t0
        self.delayed: list[tuple[int, bytes]] = []
        self.running = True
        # line-buffered would block the serving loop on a slow disk; the log is complete when the emulator stops
        self._log_file = open(log_path, "w", newline="", buffering=1 << 16) if log_path else None
        self._log = csv.writer(self._log_file) if self._log_file else None
        if self._log:
            self._log.writerow(["time", "event", "seq", "enabled", "dac", "status"])

    def _counts(self) -> tuple[int, int]:
        y = self.plant.outputs_named()
        return y["enc_a"], y["enc_b"]

    def now(self) -> float:
        """Emulator time (s) since start."""
        return (time.monotonic_ns() - self.t0) / 1e9

    def record(self, event: str, seq: int = -1) -> None:
        if self._log:
            self._log.writerow([f"{self.now():.6f}", event, seq, int(self.enabled), self.dac, self.status])

    def handle(self, frame: protocol.Frame) -> None:
        t = self.now()
        if frame.kind == protocol.COMMAND:
            flags, dac = frame.fields
            self.last_command = time.monotonic_ns()
            if flags & protocol.FLAG_ENABLE and not self.started:
                self.started = True                                  # time 0: the controller takes over
                self.t0 = self.last_command
                self.tick = 0
                t = 0.0
            if not flags & protocol.FLAG_ENABLE:
                self.status &= ~protocol.STATUS_WATCHDOG            # disabling clears the watchdog latch
            self.enabled = bool(flags & protocol.FLAG_ENABLE) and not self.status & protocol.STATUS_WATCHDOG
            self.dac = dac if self.enabled else 0
            self.volts = dac_volts(dac) if self.enabled else 0.0
            self.record("command", frame.seq)
        elif frame.kind == protocol.SAMPLE:
            if self.faults.active("drop", t) or self.rng.random() < self.faults.drop_rate:
                return
            status = self.status | (protocol.STATUS_ENABLED if self.enabled else 0)
            reply = bytearray(protocol.telemetry(protocol.Telemetry(
                frame.seq, status, self.counts[0], self.counts[1], self.dac, int(t * 1e6))))
            if self.faults.active("corrupt", t) or self.rng.random() < self.faults.corrupt_rate:
                reply[-1] ^= 0xFF
            if self.faults.active("delay", t):
                heapq.heappush(self.delayed, (time.monotonic_ns() + int(self.faults.at["delay"][1] * 1e6), bytes(reply)))
            else:
                self.server.send(bytes(reply))

    def advance(self) -> None:
        """One 5 ms step of the firmware and the plant."""
        t = (self.tick + 1) * BASE_STEP
        if self.enabled and time.monotonic_ns() - self.last_command > self.watchdog_ns:
            self.enabled = False
            self.volts = 0.0
            self.dac = 0
            self.status |= protocol.STATUS_WATCHDOG
            self.record("watchdog")
        if self.faults.active("fault", t) and not self.status & protocol.STATUS_RIG_FAULT:
            self.status |= protocol.STATUS_RIG_FAULT
            self.record("rig fault")
        self.plant.step(self.tick, 1, [self.volts if self.enabled else 0.0, 0.0])
        self.tick += 1
        counts = self._counts()
        if self.faults.active("freeze", t):
            self.frozen = self.frozen or self.counts
            counts = self.frozen
        glitch_start = self.faults.at.get("glitch", (math.inf, 0))[0]
        if glitch_start <= t < glitch_start + GLITCH_S:
            counts = (counts[0], wrap_counts(counts[1] + int(self.faults.at["glitch"][1] or 2048), RIG_ENCODER_BITS))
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
                    self.server.send(heapq.heappop(self.delayed)[1])
                wake = min(deadline, self.delayed[0][0]) if self.delayed else deadline
                if now >= deadline:
                    break
                ready, _, _ = select.select([fd], [], [], max(wake - now, 0) / 1e9)
                if ready:
                    for frame in self.decoder.feed(self.server.read()):
                        self.handle(frame)
                    if self.started and deadline > self.t0 + (self.tick + 1) * STEP_NS:
                        break                                        # time 0 was just set
            if self.started:
                self.advance()

    def close(self) -> None:
        self.server.close()
        if self._log_file:
            self._log_file.close()


def main(args) -> int:
    """``pendubot rig-emulator``: parse the options, print where it listens, serve."""
    try:
        faults = Faults.parse(args.inject, args.drop_rate, args.corrupt_rate, args.seed)
        params = {}
        for item in args.set:
            name, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set: expected NAME=VALUE, got {item!r}")
            params[name] = int(value) if value.lstrip("-").isdigit() else float(value)
        if args.watchdog_ms <= 0:
            raise ValueError(f"--watchdog-ms: must be > 0, got {args.watchdog_ms}")
        if args.duration is not None and args.duration <= 0:
            raise ValueError(f"--duration: must be > 0, got {args.duration}")
        Plant.check_parameters(params)
    except (ValueError, ParameterError) as exc:
        print(f"pendubot rig-emulator: {exc}", file=sys.stderr)
        return 2
    if args.pty:
        server = PtyServer()
    else:
        host, _, port = (args.udp or "127.0.0.1:0").rpartition(":")
        server = UdpServer(host or "127.0.0.1", int(port))
    emulator = RigEmulator(server, params, faults, args.log, args.watchdog_ms / 1000)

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
