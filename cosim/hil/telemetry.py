"""Live telemetry of a HIL run: one UDP datagram per tick from the master to a viewer (``pendubot monitor``).

The master sends with :class:`TelemetrySender`: a non-blocking socket whose ``sendto`` of
one small datagram never waits (a full socket buffer or nobody listening drops the
datagram), so the view can never hold up the loop. The datagram (:data:`DATAGRAM`, 28
bytes, little-endian): magic ``b"PBT1"``, ``tick`` u32 (5 ms ticks), ``phi``, ``psi``,
``yref``, ``u`` as f32 (rad, rad, rad, V; ``yref`` NaN when the scenario has none),
``status`` u16 (the rig's status word), ``flags`` u16 (bit 0: this tick stopped the run).
"""
from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

DATAGRAM = struct.Struct("<4sIffffHH")
MAGIC = b"PBT1"
FLAG_STOPPED = 0x0001


@dataclass(frozen=True)
class Sample:
    """One decoded telemetry datagram."""

    tick: int
    phi: float
    psi: float
    yref: float
    u: float
    status: int
    stopped: bool


def encode(tick: int, phi: float, psi: float, yref: float, u: float, status: int, stopped: bool = False) -> bytes:
    """The datagram of one tick."""
    return DATAGRAM.pack(MAGIC, tick & 0xFFFFFFFF, phi, psi, yref, u, status & 0xFFFF, FLAG_STOPPED if stopped else 0)


def decode(data: bytes) -> Sample | None:
    """The sample in ``data``, None when it is not a telemetry datagram."""
    if len(data) != DATAGRAM.size:
        return None
    magic, tick, phi, psi, yref, u, status, flags = DATAGRAM.unpack(data)
    if magic != MAGIC:
        return None
    return Sample(tick, phi, psi, yref, u, status, bool(flags & FLAG_STOPPED))


class TelemetrySender:
    """Sends each tick's datagram to ``(host, port)``; never blocks, never raises on the way.

    Parameters
    ----------
    host, port : str, int
        The viewer's address (IPv4).
    """

    def __init__(self, host: str, port: int):
        self.address = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sent = self.dropped = 0

    def send(self, tick: int, phi: float, psi: float, yref: float, u: float, status: int,
             stopped: bool = False) -> None:
        """One datagram; a full buffer or an absent viewer drops it (counted in ``dropped``)."""
        try:
            self.sock.sendto(encode(tick, phi, psi, yref, u, status, stopped), self.address)
            self.sent += 1
        except OSError:
            self.dropped += 1

    def close(self) -> None:
        """Release the socket."""
        self.sock.close()
