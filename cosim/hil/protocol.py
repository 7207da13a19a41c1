"""The rig protocol: fixed-length binary frames with a sync word, a sequence number and a CRC.

See ``docs/rig_protocol.md`` for the specification the firmware side implements. All
integers are little-endian. Every frame is::

    sync (2 bytes: 0xA5 0x5A) | type (u8) | seq (u16) | payload | crc (u16)

with ``crc`` the CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF) of every
byte before it, sync included. Frame types:

=======  =========  =====================================================  ============
type     direction  payload                                                frame bytes
=======  =========  =====================================================  ============
0x01     to rig     SAMPLE: none (request a telemetry frame)               7
0x02     to rig     COMMAND: flags (u8; bit 0 = motor enabled), DAC (i16)  10
0x81     to master  TELEMETRY: status (u16), GetA (i16), GetB (i16),       19
                    DAC applied (i16), rig time (u32, microseconds)
=======  =========  =====================================================  ============

A TELEMETRY frame answers a SAMPLE and carries the SAMPLE's sequence number. A COMMAND
is not answered; its effect shows in the next TELEMETRY (``DAC applied``, status).
"""
from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

SYNC = b"\xa5\x5a"
SAMPLE = 0x01
COMMAND = 0x02
TELEMETRY = 0x81

#: Status bits of a TELEMETRY frame.
STATUS_ENABLED = 0x0001       # motor driver enabled
STATUS_WATCHDOG = 0x0002      # no COMMAND for 50 ms: output forced to 0 V (latched until re-enabled)
STATUS_RIG_FAULT = 0x0004     # the rig's own fault (driver, supply, limit switch)
STATUS_ENCODER_FAULT = 0x0008  # encoder read error reported by the firmware
FAULT_MASK = STATUS_WATCHDOG | STATUS_RIG_FAULT | STATUS_ENCODER_FAULT

FLAG_ENABLE = 0x01

_PAYLOAD = {SAMPLE: "", COMMAND: "<Bh", TELEMETRY: "<HhhhI"}
_HEADER = struct.Struct("<2sBH")
_CRC = struct.Struct("<H")
FRAME_SIZE = {kind: _HEADER.size + struct.calcsize(fmt or "<") + _CRC.size for kind, fmt in _PAYLOAD.items()}


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (polynomial 0x1021, initial 0xFFFF, no reflection; "123456789" -> 0x29B1)."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """A decoded frame: ``kind`` (frame type), ``seq`` and the payload ``fields``."""

    kind: int
    seq: int
    fields: tuple


@dataclass(frozen=True)
class Telemetry:
    """The content of a TELEMETRY frame."""

    seq: int
    status: int
    count_a: int
    count_b: int
    dac: int
    rig_time_us: int


def encode(kind: int, seq: int, *fields) -> bytes:
    """Encode one frame.

    Parameters
    ----------
    kind : int
        Frame type (SAMPLE, COMMAND, TELEMETRY).
    seq : int
        Sequence number, taken modulo 2^16.
    *fields
        Payload fields in the order of the table above.
    """
    if kind not in _PAYLOAD:
        raise ValueError(f"unknown frame type 0x{kind:02x}")
    body = _HEADER.pack(SYNC, kind, seq & 0xFFFF) + (struct.pack(_PAYLOAD[kind], *fields) if _PAYLOAD[kind] else b"")
    return body + _CRC.pack(crc16(body))


def sample(seq: int) -> bytes:
    """SAMPLE frame."""
    return encode(SAMPLE, seq)


def command(seq: int, enabled: bool, dac: int) -> bytes:
    """COMMAND frame: motor enable flag and 12-bit DAC code (-2048 .. 2047)."""
    if not -2048 <= dac <= 2047:
        raise ValueError(f"DAC code {dac} outside -2048 .. 2047")
    return encode(COMMAND, seq, FLAG_ENABLE if enabled else 0, dac)


def telemetry(t: Telemetry) -> bytes:
    """TELEMETRY frame."""
    return encode(TELEMETRY, t.seq, t.status, t.count_a, t.count_b, t.dac, t.rig_time_us & 0xFFFFFFFF)


class Decoder:
    """Incremental frame decoder: feed bytes, get complete valid frames.

    Bytes before a sync word, frames of unknown type and frames whose CRC does not match
    are skipped (one byte at a time, so a frame right behind a damaged one is still
    found); ``crc_errors`` and ``skipped_bytes`` count them.
    """

    def __init__(self):
        self._buffer = bytearray()
        self.crc_errors = 0
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[Frame]:
        """Append ``data`` and return the frames completed by it."""
        buf = self._buffer
        buf += data
        frames = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf.endswith(SYNC[:1]) else 0
                self.skipped_bytes += len(buf) - keep
                del buf[:len(buf) - keep]
                return frames
            if start:
                self.skipped_bytes += start
                del buf[:start]
            if len(buf) < _HEADER.size:
                return frames
            kind = buf[2]
            size = FRAME_SIZE.get(kind)
            if size is None:
                self.skipped_bytes += 1
                del buf[:1]
                continue
            if len(buf) < size:
                return frames
            raw = bytes(buf[:size])
            if _CRC.unpack_from(raw, size - 2)[0] != crc16(raw[:-2]):
                self.crc_errors += 1
                self.skipped_bytes += 1
                del buf[:1]
                continue
            del buf[:size]
            seq = _HEADER.unpack_from(raw)[2]
            fmt = _PAYLOAD[kind]
            fields = struct.unpack_from(fmt, raw, _HEADER.size) if fmt else ()
            frames.append(Frame(kind, seq, fields))


def as_telemetry(frame: Frame) -> Telemetry:
    """The TELEMETRY content of ``frame``."""
    return Telemetry(frame.seq, *frame.fields)
