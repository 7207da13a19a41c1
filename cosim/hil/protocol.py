"""Rig protocol v2: the reference codec of ``docs/rig_protocol.md``.

Every frame is ``sync (A5 5A) | version (u8, 2) | type (u8) | session (u32) | seq (u16) |
payload | crc (u16)``, all integers little-endian, ``crc`` the CRC-16/CCITT-FALSE of every
byte before it. On UDP a datagram is exactly one frame (:func:`decode_datagram`); on a
serial line frames follow each other in a byte stream (:class:`StreamDecoder`). The
document is the specification; this module and ``docs/rig_protocol_vectors.json``
(written by :func:`test_vectors`) must agree with it.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

VERSION = 2
SYNC = b"\xa5\x5a"

OPEN = 0x10
OPEN_ACK = 0x90
SAMPLE = 0x01
TELEMETRY = 0x81
COMMAND = 0x02
CLOSE = 0x03

TYPE_NAMES = {OPEN: "OPEN", OPEN_ACK: "OPEN_ACK", SAMPLE: "SAMPLE", TELEMETRY: "TELEMETRY", COMMAND: "COMMAND", CLOSE: "CLOSE"}

#: Payload fields of each frame type, in wire order: (name, struct code).
PAYLOAD = {
    OPEN: (),
    OPEN_ACK: (
        ("result", "B"),
        ("prior_status", "H"),
        ("watchdog_ms", "H"),
        ("deadline_us", "H"),
        ("encoder_bits", "B"),
        ("dac_bits", "B"),
    ),
    SAMPLE: (("token", "I"),),
    TELEMETRY: (
        ("token", "I"),
        ("status", "H"),
        ("count_a", "h"),
        ("count_b", "h"),
        ("dac", "h"),
        ("cmd_seq", "H"),
        ("rig_time_us", "I"),
        ("foreign", "H"),
        ("rejected", "H"),
    ),
    COMMAND: (("flags", "B"), ("dac", "h")),
    CLOSE: (),
}

#: OPEN_ACK results.
OPEN_ACCEPTED = 0
OPEN_VERSION_UNSUPPORTED = 1
OPEN_BUSY = 2
OPEN_RESULTS = {OPEN_ACCEPTED: "accepted", OPEN_VERSION_UNSUPPORTED: "version unsupported", OPEN_BUSY: "busy"}

#: COMMAND flags; every other bit must be 0.
FLAG_ENABLE = 0x01
FLAG_CLEAR_FAULTS = 0x02
FLAGS_KNOWN = FLAG_ENABLE | FLAG_CLEAR_FAULTS

#: TELEMETRY status bits; every other bit is reserved (0) and means "stop" to the master.
STATUS_ENABLED = 0x0001  # the motor driver is enabled (state, not latched)
STATUS_WATCHDOG = 0x0002  # latched: the watchdog fired; cleared by the next accepted OPEN
STATUS_RIG_FAULT = 0x0004  # latched: driver, supply or limit switch; cleared by CLEAR_FAULTS once gone
STATUS_ENCODER_FAULT = 0x0008  # latched: an encoder could not be read; cleared by CLEAR_FAULTS once gone
STATUS_DAC_CLAMPED = 0x0010  # not latched: the last accepted COMMAND's code was outside the DAC range
STATUS_KNOWN = 0x001F
STATUS_LATCHED = STATUS_WATCHDOG | STATUS_RIG_FAULT | STATUS_ENCODER_FAULT
STATUS_NAMES = {
    STATUS_ENABLED: "enabled",
    STATUS_WATCHDOG: "watchdog",
    STATUS_RIG_FAULT: "rig fault",
    STATUS_ENCODER_FAULT: "encoder fault",
    STATUS_DAC_CLAMPED: "DAC clamped",
}

#: The rig answers a SAMPLE within this time (us), measured from the SAMPLE's last byte.
DEADLINE_US = 1000

_HEADER = struct.Struct("<2sBBIH")
HEADER_SIZE = _HEADER.size
CRC_SIZE = 2
_STRUCTS = {kind: struct.Struct("<" + "".join(code for _, code in fields)) for kind, fields in PAYLOAD.items()}
FRAME_SIZE = {kind: HEADER_SIZE + s.size + CRC_SIZE for kind, s in _STRUCTS.items()}
MIN_FRAME = min(FRAME_SIZE.values())

#: Protocol v1 (refused; recognised only to say so): sync | type | seq | payload | crc.
V1_SAMPLE = 0x01
V1_TELEMETRY = 0x81
V1_TELEMETRY_SIZE = 19


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data``: polynomial 0x1021, initial 0xFFFF, no reflection, no final XOR.

    ``crc16(b"123456789") == 0x29B1``. ``binascii.crc_hqx`` computes exactly this CRC.
    """
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """A decoded frame: type, session id, sequence number and the payload fields by name."""

    kind: int
    session: int
    seq: int
    fields: dict

    def __getattr__(self, name):
        try:
            return self.__dict__["fields"][name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def name(self) -> str:
        """The type's name, e.g. ``"TELEMETRY"``."""
        return TYPE_NAMES[self.kind]


class FrameError(ValueError):
    """A datagram that is not a valid v2 frame; ``verdict`` is one of :data:`VERDICTS`."""

    def __init__(self, verdict: str, detail: str):
        super().__init__(f"{verdict}: {detail}")
        self.verdict = verdict


#: Decoder verdicts, in the order a datagram is checked.
VERDICTS = ("short", "bad_sync", "bad_version", "unknown_type", "bad_length", "bad_crc")


def encode(kind: int, session: int, seq: int, version: int = VERSION, **fields) -> bytes:
    """Encode one frame.

    Parameters
    ----------
    kind : int
        Frame type.
    session : int
        Session id (u32).
    seq : int
        Sequence number, taken modulo 2^16.
    version : int
        Version byte (2; other values only to test the other side's refusal).
    **fields
        Every payload field of the type, by name (see :data:`PAYLOAD`).
    """
    if kind not in PAYLOAD:
        raise ValueError(f"unknown frame type 0x{kind:02x}")
    names = [name for name, _ in PAYLOAD[kind]]
    if sorted(fields) != sorted(names):
        raise ValueError(f"{TYPE_NAMES[kind]} needs the fields {', '.join(names) or 'none'}, got {', '.join(fields)}")
    body = _HEADER.pack(SYNC, version, kind, session & 0xFFFFFFFF, seq & 0xFFFF) + _STRUCTS[kind].pack(*(fields[name] for name in names))
    return body + struct.pack("<H", crc16(body))


def _unpack(raw: bytes) -> Frame:
    _, _, kind, session, seq = _HEADER.unpack_from(raw)
    values = _STRUCTS[kind].unpack_from(raw, HEADER_SIZE)
    return Frame(kind, session, seq, dict(zip((name for name, _ in PAYLOAD[kind]), values)))


def decode_datagram(data: bytes) -> Frame:
    """Decode one UDP datagram, which must be exactly one frame (no scanning, no joining).

    Raises
    ------
    FrameError
        With the first verdict of :data:`VERDICTS` that applies.
    """
    if len(data) < MIN_FRAME:
        raise FrameError("short", f"{len(data)} bytes, a frame has at least {MIN_FRAME}")
    if data[:2] != SYNC:
        raise FrameError("bad_sync", f"starts with {data[:2].hex()}, expected a55a")
    if data[2] != VERSION:
        raise FrameError("bad_version", f"version byte {data[2]}, expected {VERSION}")
    kind = data[3]
    if kind not in PAYLOAD:
        raise FrameError("unknown_type", f"type 0x{kind:02x}")
    if len(data) != FRAME_SIZE[kind]:
        raise FrameError("bad_length", f"{TYPE_NAMES[kind]} of {len(data)} bytes, expected {FRAME_SIZE[kind]}")
    if struct.unpack_from("<H", data, len(data) - CRC_SIZE)[0] != crc16(data[:-CRC_SIZE]):
        raise FrameError("bad_crc", "CRC mismatch")
    return _unpack(data)


class StreamDecoder:
    """Serial framing: feed bytes, get the complete valid frames.

    A frame starts at a sync word followed by version 2 and a known type; anything else
    is skipped one byte at a time, as is a frame whose CRC does not match (so a frame
    right behind a damaged one is still found). ``crc_errors`` counts the CRC
    mismatches, ``skipped_bytes`` every byte not part of a valid frame.
    """

    def __init__(self):
        self._buffer = bytearray()
        self.crc_errors = 0
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[Frame]:
        """Append ``data`` and return the frames completed by it."""
        buf = self._buffer
        buf += data
        frames: list[Frame] = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf.endswith(SYNC[:1]) else 0
                self.skipped_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return frames
            if start:
                self.skipped_bytes += start
                del buf[:start]
            if len(buf) < 4:
                return frames
            size = FRAME_SIZE.get(buf[3]) if buf[2] == VERSION else None
            if size is None:
                self.skipped_bytes += 1
                del buf[:1]
                continue
            if len(buf) < size:
                return frames
            raw = bytes(buf[:size])
            if struct.unpack_from("<H", raw, size - CRC_SIZE)[0] != crc16(raw[:-CRC_SIZE]):
                self.crc_errors += 1
                self.skipped_bytes += 1
                del buf[:1]
                continue
            del buf[:size]
            frames.append(_unpack(raw))


def newer(seq: int, last: int) -> bool:
    """Whether sequence number ``seq`` is newer than ``last`` (u16 serial arithmetic: 1 .. 32767 ahead)."""
    return 1 <= (seq - last) & 0xFFFF <= 0x7FFF


def status_names(status: int) -> str:
    """The set bits of a status word in words, e.g. ``"watchdog, rig fault"``; unknown bits in hex."""
    names = [name for bit, name in STATUS_NAMES.items() if status & bit]
    if status & ~STATUS_KNOWN & 0xFFFF:
        names.append(f"unknown bits 0x{status & ~STATUS_KNOWN & 0xFFFF:04x}")
    return ", ".join(names) or "none"


def v1_sample(seq: int) -> bytes:
    """A protocol v1 SAMPLE (``A5 5A 01 seq crc``): sent only to recognise a v1 rig and refuse it."""
    body = SYNC + struct.pack("<BH", V1_SAMPLE, seq & 0xFFFF)
    return body + struct.pack("<H", crc16(body))


def is_v1_telemetry(data: bytes) -> bool:
    """Whether ``data`` holds a valid protocol v1 TELEMETRY frame (19 bytes, type 0x81 right after the sync)."""
    start = data.find(SYNC + bytes([V1_TELEMETRY]))
    while 0 <= start <= len(data) - V1_TELEMETRY_SIZE:
        raw = data[start : start + V1_TELEMETRY_SIZE]
        if struct.unpack_from("<H", raw, V1_TELEMETRY_SIZE - CRC_SIZE)[0] == crc16(raw[:-CRC_SIZE]):
            return True
        start = data.find(SYNC + bytes([V1_TELEMETRY]), start + 1)
    return False


def test_vectors() -> dict:
    """The shared test vectors of ``docs/rig_protocol_vectors.json`` (see the document, section 10)."""
    session = 0x1A2B3C4D
    frames = [
        ("open", OPEN, 0, {}),
        (
            "open_ack_accepted",
            OPEN_ACK,
            0,
            dict(result=OPEN_ACCEPTED, prior_status=STATUS_WATCHDOG, watchdog_ms=50, deadline_us=DEADLINE_US, encoder_bits=14, dac_bits=12),
        ),
        (
            "open_ack_busy",
            OPEN_ACK,
            0,
            dict(result=OPEN_BUSY, prior_status=STATUS_ENABLED, watchdog_ms=50, deadline_us=DEADLINE_US, encoder_bits=14, dac_bits=12),
        ),
        ("command_enable_0V", COMMAND, 1, dict(flags=FLAG_ENABLE, dac=0)),
        ("sample", SAMPLE, 2, dict(token=0xDEADBEEF)),
        (
            "telemetry",
            TELEMETRY,
            2,
            dict(
                token=0xDEADBEEF,
                status=STATUS_ENABLED,
                count_a=-8192,
                count_b=8191,
                dac=0,
                cmd_seq=1,
                rig_time_us=123456,
                foreign=0,
                rejected=0,
            ),
        ),
        ("command_minus_5V", COMMAND, 3, dict(flags=FLAG_ENABLE, dac=-2048)),
        ("command_clear_faults", COMMAND, 0xFFFF, dict(flags=FLAG_CLEAR_FAULTS, dac=0)),
        (
            "telemetry_faults",
            TELEMETRY,
            0xFFFF,
            dict(
                token=1,
                status=STATUS_RIG_FAULT | STATUS_DAC_CLAMPED,
                count_a=100,
                count_b=-100,
                dac=2047,
                cmd_seq=0xFFFE,
                rig_time_us=0xFFFFFFFF,
                foreign=3,
                rejected=65535,
            ),
        ),
        ("close", CLOSE, 4, {}),
    ]
    encoded = {name: encode(kind, session, seq, **fields) for name, kind, seq, fields in frames}
    tel = encoded["telemetry"]
    cmd = encoded["command_enable_0V"]

    def recrc(raw: bytes) -> bytes:
        return raw[:-2] + struct.pack("<H", crc16(raw[:-2]))

    malformed = [
        ("empty", b"", "short"),
        ("eleven_bytes", cmd[:11], "short"),
        ("bad_sync", b"\x5a\xa5" + cmd[2:], "bad_sync"),
        ("version_1", recrc(cmd[:2] + b"\x01" + cmd[3:]), "bad_version"),
        ("version_3", recrc(cmd[:2] + b"\x03" + cmd[3:]), "bad_version"),
        ("unknown_type", recrc(cmd[:3] + b"\x42" + cmd[4:]), "unknown_type"),
        ("truncated_telemetry", tel[:-1], "bad_length"),
        ("two_frames_in_one_datagram", cmd + encoded["sample"], "bad_length"),
        ("trailing_byte", cmd + b"\x00", "bad_length"),
        ("crc_flipped", tel[:-1] + bytes([tel[-1] ^ 0x01]), "bad_crc"),
        ("payload_bit_flipped", tel[:12] + bytes([tel[12] ^ 0x40]) + tel[13:], "bad_crc"),
        ("crc_big_endian", tel[:-2] + tel[-2:][::-1], "bad_crc"),
        ("v1_sample", v1_sample(7), "short"),
        ("v1_telemetry", SYNC + b"\x81" + bytes(16), "bad_version"),
    ]
    for name, data, verdict in malformed:
        try:
            decode_datagram(data)
            got = "ok"
        except FrameError as exc:
            got = exc.verdict
        if got != verdict:
            raise RuntimeError(f"malformed vector {name}: the codec says {got}, the document {verdict}")
    stream_cases = [
        ("noise_then_frame", b"\x00\xa5\x13\xa5" + cmd, ["command_enable_0V"], 0),
        ("damaged_then_good", tel[:-1] + bytes([tel[-1] ^ 0xFF]) + tel, ["telemetry"], 1),
        ("back_to_back", cmd + encoded["sample"] + encoded["close"], ["command_enable_0V", "sample", "close"], 0),
        ("v1_frame_ignored", v1_sample(7) + cmd, ["command_enable_0V"], 0),
    ]
    by_bytes = {raw: name for name, raw in encoded.items()}
    for name, data, expected, crc_errors in stream_cases:
        decoder = StreamDecoder()
        decoded = [encode(f.kind, f.session, f.seq, **f.fields) for f in decoder.feed(data)]
        if [by_bytes[g] for g in decoded] != expected or decoder.crc_errors != crc_errors:
            raise RuntimeError(f"stream vector {name}: the codec disagrees with the document")
    return {
        "protocol": "pendubot rig protocol",
        "version": VERSION,
        "generated_by": "cosim.hil.protocol.test_vectors (python -m cosim.hil.protocol docs/rig_protocol_vectors.json)",
        "crc": {
            "name": "CRC-16/CCITT-FALSE",
            "poly": "0x1021",
            "init": "0xFFFF",
            "refin": False,
            "refout": False,
            "xorout": "0x0000",
            "checks": [
                {"ascii": "123456789", "hex": b"123456789".hex(), "crc": "0x29B1"},
                {"ascii": "", "hex": "", "crc": f"0x{crc16(b''):04X}"},
                {"hex": "a55a", "crc": f"0x{crc16(SYNC):04X}"},
            ],
        },
        "frame_sizes": {TYPE_NAMES[k]: v for k, v in FRAME_SIZE.items()},
        "frames": [
            {
                "name": name,
                "type": TYPE_NAMES[kind],
                "session": session,
                "seq": seq,
                "fields": fields,
                "crc": f"0x{struct.unpack_from('<H', encoded[name], len(encoded[name]) - 2)[0]:04X}",
                "hex": encoded[name].hex(),
            }
            for name, kind, seq, fields in frames
        ],
        "malformed_datagrams": [{"name": name, "hex": data.hex(), "verdict": verdict} for name, data, verdict in malformed],
        "stream_cases": [
            {"name": name, "hex": data.hex(), "frames": expected, "crc_errors": crc_errors}
            for name, data, expected, crc_errors in stream_cases
        ],
    }


if __name__ == "__main__":
    import json
    import sys

    text = json.dumps(test_vectors(), indent=1) + "\n"
    if len(sys.argv) > 1:
        with open(sys.argv[1], "w", encoding="utf-8") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
