"""A fake rig written from docs/rig_protocol.md (v2) alone: standard library only, no import of ``cosim``.

It answers the master over UDP on 127.0.0.1 from a thread, holds the links still (arm and
pendulum upright, so a balancing controller commands about 0 V), and can misbehave in one
named way (``Behaviour``) so the judged cases of ``tests/test_fake_rig.py`` can check what
the master does. It records every frame it receives (``received``).
"""

from __future__ import annotations

import binascii
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

SYNC = b"\xa5\x5a"
HEADER = struct.Struct("<2sBBIH")  # sync, version, type, session, seq (section 2.1)
PAYLOADS = {  # section 2.2
    0x10: struct.Struct("<"),
    0x90: struct.Struct("<BHHHBB"),
    0x01: struct.Struct("<I"),
    0x81: struct.Struct("<IHhhhHIHH"),
    0x02: struct.Struct("<Bh"),
    0x03: struct.Struct("<"),
}
OPEN, OPEN_ACK, SAMPLE, TELEMETRY, COMMAND, CLOSE = 0x10, 0x90, 0x01, 0x81, 0x02, 0x03
ENABLED, WATCHDOG, RIG_FAULT, ENCODER_FAULT, DAC_CLAMPED = 0x1, 0x2, 0x4, 0x8, 0x10


def crc(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (section 2.1)."""
    return binascii.crc_hqx(data, 0xFFFF)


def frame(kind: int, session: int, seq: int, *fields, version: int = 2) -> bytes:
    body = HEADER.pack(SYNC, version, kind, session, seq & 0xFFFF) + PAYLOADS[kind].pack(*fields)
    return body + struct.pack("<H", crc(body))


def parse(data: bytes):
    """(type, session, seq, fields) of a valid v2 datagram, else None (section 2.3)."""
    if len(data) < 12 or data[:2] != SYNC or data[2] != 2 or data[3] not in PAYLOADS:
        return None
    kind = data[3]
    if len(data) != HEADER.size + PAYLOADS[kind].size + 2 or struct.unpack("<H", data[-2:])[0] != crc(data[:-2]):
        return None
    _, _, _, session, seq = HEADER.unpack_from(data)
    return kind, session, seq, PAYLOADS[kind].unpack_from(data, HEADER.size)


@dataclass
class Behaviour:
    """How the fake rig departs from the document (all default: it follows it)."""

    silent: bool = False  # never answers anything
    v1: bool = False  # a v1 rig: ignores v2, answers a v1 SAMPLE with a v1 TELEMETRY
    version: int = 2  # another version: OPEN_ACK with this version byte and result 1
    busy: bool = False  # refuses OPEN (result 2)
    prior_status: int = 0  # status reported at OPEN (a latch from an earlier session)
    fault_cause_present: bool = False  # CLEAR_FAULTS does not clear RIG_FAULT
    watchdog_ms: int = 1000  # long: the test process that runs this thread stalls now and then
    encoder_bits: int = 14
    dead_driver: bool = False  # never sets ENABLED
    dac_offset: int = 0  # applies (and echoes) the commanded code plus this
    ignore_commands: bool = False  # never accepts a COMMAND (cmd_seq stays at the OPEN's)
    frozen_clock: bool = False  # rig_time_us never advances
    early_from: int = -1  # before this SAMPLE: sends its TELEMETRY (guessed), then answers nothing
    wrong_seq: bool = False  # answers with seq + 1
    echo: bool = False  # sends the master's SAMPLE back instead of answering
    foreign_address: bool = False  # answers everything from another socket
    foreign_from: int = -1  # answers SAMPLEs from another socket from this one on
    other_session: bool = False  # answers with another session id
    count_b: int = 0  # GetB (counts)
    count_b_at: tuple = ()  # (tick, value, ticks): GetB = value for ticks SAMPLEs from that one
    count_b_ramp: tuple = ()  # (tick, counts): GetB grows by counts per SAMPLE from that one on
    extra_status: int = 0  # bits ORed into every status word
    corrupt_every: int = 0  # flip the CRC of every n-th TELEMETRY
    drop_from: int = -1  # no answer from this SAMPLE on
    delay_us: int = 0  # answer this late


@dataclass
class FakeRig:
    """The fake rig on a thread; ``spec`` is where it listens (``udp:127.0.0.1:PORT``)."""

    behaviour: Behaviour = field(default_factory=Behaviour)

    def __post_init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.other.bind(("127.0.0.1", 0))
        self.spec = f"udp:127.0.0.1:{self.sock.getsockname()[1]}"
        self.received: list[tuple[float, int, int, tuple]] = []  # (time, type, seq, fields)
        self.owner = None
        self.cmd_seq = 0
        self.status = self.behaviour.prior_status
        self.enabled = False
        self.dac = 0
        self.samples = 0
        self.telemetry_sent = 0
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.sock.close()
        self.other.close()

    def commands(self) -> list[tuple[float, int, int]]:
        """(time, flags, dac) of every COMMAND received."""
        return [(t, f[0], f[1]) for t, kind, _, f in self.received if kind == COMMAND]

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.05)
            if not ready:
                continue
            data, peer = self.sock.recvfrom(4096)
            self._handle(data, peer)

    def _send(self, data: bytes, peer, foreign: bool = False) -> None:
        (self.other if self.behaviour.foreign_address or foreign else self.sock).sendto(data, peer)

    def _handle(self, data: bytes, peer) -> None:
        b = self.behaviour
        if b.silent:
            return
        if b.v1:
            if len(data) == 7 and data[:3] == SYNC + b"\x01" and struct.unpack("<H", data[-2:])[0] == crc(data[:-2]):
                body = SYNC + struct.pack("<BHHhhhI", 0x81, struct.unpack_from("<H", data, 3)[0], 0, 0, 0, 0, 0)
                self._send(body + struct.pack("<H", crc(body)), peer)
            return
        parsed = parse(data)
        if parsed is None:
            return
        kind, session, seq, fields = parsed
        self.received.append((time.monotonic() - self.t0, kind, seq, fields))
        if kind == OPEN:
            result = 1 if b.version != 2 else 2 if b.busy else 0
            if result == 0:
                self.owner, self.cmd_seq = (session, peer), seq
            self._send(frame(OPEN_ACK, session, seq, result, self.status, b.watchdog_ms, 1000, b.encoder_bits, 12, version=b.version), peer)
            self.status &= ~WATCHDOG
            return
        if self.owner != (session, peer):
            return
        if kind == COMMAND and not b.ignore_commands and 1 <= (seq - self.cmd_seq) & 0xFFFF <= 0x7FFF:
            self.cmd_seq = seq
            flags, dac = fields
            if flags & 2 and not b.fault_cause_present:
                self.status &= ~(RIG_FAULT | ENCODER_FAULT)
            latched = self.status & (WATCHDOG | RIG_FAULT | ENCODER_FAULT)
            self.enabled = bool(flags & 1) and not latched and not b.dead_driver
            self.dac = dac + b.dac_offset if self.enabled else 0
        elif kind == SAMPLE:
            self._answer(session, seq, fields[0], peer, data)

    def _answer(self, session: int, seq: int, token: int, peer, raw: bytes) -> None:
        b = self.behaviour
        n = self.samples
        self.samples += 1
        if b.echo:
            self._send(raw, peer)
            return
        if b.drop_from >= 0 and n >= b.drop_from:
            return
        count_b = b.count_b
        if b.count_b_at and b.count_b_at[0] <= n < b.count_b_at[0] + b.count_b_at[2]:
            count_b = b.count_b_at[1]
        if b.count_b_ramp and n >= b.count_b_ramp[0]:
            half = 1 << (b.encoder_bits - 1)
            count_b = (count_b + (n - b.count_b_ramp[0] + 1) * b.count_b_ramp[1] + half) % (2 * half) - half
        status = self.status | (ENABLED if self.enabled else 0) | b.extra_status
        rig_time = 0 if b.frozen_clock else int((time.monotonic() - self.t0) * 1e6) & 0xFFFFFFFF
        fields = (token, status, -(1 << (b.encoder_bits - 1)), count_b, self.dac, self.cmd_seq, rig_time, 0, 0)
        if 0 <= b.early_from <= n:
            return
        out = frame(TELEMETRY, session ^ 0x5A5A if b.other_session else session, seq + 1 if b.wrong_seq else seq, *fields)
        self.telemetry_sent += 1
        if b.corrupt_every and self.telemetry_sent % b.corrupt_every == 0:
            out = out[:-1] + bytes([out[-1] ^ 0xFF])
        if b.delay_us:
            time.sleep(b.delay_us / 1e6)
        self._send(out, peer, 0 <= b.foreign_from <= n)
        if n == b.early_from - 1:  # the next SAMPLE's seq (a COMMAND comes between), a guessed token
            self._send(frame(TELEMETRY, session, seq + 2, 0, *fields[1:]), peer)
