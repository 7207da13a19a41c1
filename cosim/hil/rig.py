"""The rig interface and its drivers (serial and UDP, on the protocol of :mod:`cosim.hil.protocol`).

``open_rig("serial:/dev/ttyUSB0")`` or ``open_rig("udp:127.0.0.1:5005")`` returns a
:class:`Rig`: ``read()`` samples the encoders (GetA, GetB) and the rig status,
``write(volts)`` sets the motor voltage (DAout, 12 bits over +-5 V, clamped),
``enable()``/``disable()`` switch the motor driver, ``close()`` releases the port.
"""
from __future__ import annotations

import select
import socket
import time
from abc import ABC, abstractmethod

from pendubot_fmu.plant.encoder import dac_code

from . import protocol
from .address import parse_udp

U_MAX = 5.0
DAC_BITS = 12


class RigError(RuntimeError):
    """A rig fault the master must stop on; ``reason`` is a short label."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


class Transport(ABC):
    """A byte pipe to the rig."""

    @abstractmethod
    def send(self, data: bytes) -> None:
        """Send bytes."""

    @abstractmethod
    def recv(self, timeout: float) -> bytes:
        """Bytes available within ``timeout`` seconds (``b""`` when none arrived)."""

    @abstractmethod
    def close(self) -> None:
        """Release the port."""


class UdpTransport(Transport):
    """UDP datagrams to ``host:port``."""

    def __init__(self, host: str, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect((host, port))
        self.sock.setblocking(False)

    def send(self, data: bytes) -> None:
        try:
            self.sock.send(data)
        except ConnectionRefusedError:
            pass                    # nobody listening yet: the read times out and says so

    def recv(self, timeout: float) -> bytes:
        ready, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        if not ready:
            return b""
        try:
            return self.sock.recv(4096)
        except (BlockingIOError, ConnectionRefusedError):
            return b""

    def close(self) -> None:
        self.sock.close()


class SerialTransport(Transport):
    """A serial port (pyserial), e.g. a USB adapter or a pseudo-terminal."""

    def __init__(self, port: str, baudrate: int = 921600):
        import serial

        try:
            self.port = serial.Serial(port, baudrate=baudrate, timeout=0, write_timeout=0.05)
        except serial.SerialException as exc:
            raise RigError("serial port", str(exc)) from None

    def send(self, data: bytes) -> None:
        self.port.write(data)

    def recv(self, timeout: float) -> bytes:
        ready, _, _ = select.select([self.port.fileno()], [], [], max(timeout, 0.0))
        if not ready:
            return b""
        return self.port.read(self.port.in_waiting or 1)

    def close(self) -> None:
        self.port.close()


class Rig:
    """Protocol client on a transport.

    Parameters
    ----------
    transport : Transport
        The byte pipe.
    timeout : float
        Sensor timeout (s): longest wait for the TELEMETRY answering a SAMPLE.
    """

    def __init__(self, transport: Transport, timeout: float = 0.010):
        self.transport = transport
        self.timeout = timeout
        self.decoder = protocol.Decoder()
        self.enabled = False
        self.dac = 0
        self._seq = 0

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq

    def read(self) -> protocol.Telemetry:
        """Sample the rig: encoder counts, status, applied DAC code.

        Raises
        ------
        RigError
            ``sensor timeout`` when no valid answer arrives in time, ``CRC error`` when only
            damaged frames arrived.
        """
        seq = self._next_seq()
        crc_before = self.decoder.crc_errors
        self.transport.send(protocol.sample(seq))
        deadline = time.monotonic() + self.timeout
        while True:
            remaining = deadline - time.monotonic()
            for frame in self.decoder.feed(self.transport.recv(remaining)):
                if frame.kind == protocol.TELEMETRY and frame.seq == seq:
                    return protocol.as_telemetry(frame)
            if remaining <= 0.0:
                if self.decoder.crc_errors > crc_before:
                    raise RigError("CRC error", f"{self.decoder.crc_errors - crc_before} damaged frame(s), no valid answer")
                raise RigError("sensor timeout", f"no telemetry within {self.timeout * 1000:g} ms")

    def write(self, volts: float) -> int:
        """Command ``volts`` (clamped to +-5 V, 12-bit DAC); returns the DAC code sent."""
        self.dac = dac_code(volts, DAC_BITS, U_MAX) if volts == volts else 0
        self.transport.send(protocol.command(self._next_seq(), self.enabled, self.dac))
        return self.dac

    def enable(self) -> None:
        """Enable the motor driver at 0 V."""
        self.enabled = True
        self.write(0.0)

    def disable(self) -> None:
        """Command 0 V and disable the motor driver."""
        self.enabled = False
        self.write(0.0)

    def close(self) -> None:
        """Release the transport."""
        self.transport.close()


def open_rig(spec: str, timeout: float = 0.010) -> Rig:
    """Open ``serial:PATH[@BAUD]`` or ``udp:HOST:PORT``.

    Raises
    ------
    ValueError
        On a malformed specification.
    """
    kind, _, rest = spec.partition(":")
    if kind == "serial" and rest:
        path, _, baud = rest.partition("@")
        return Rig(SerialTransport(path, int(baud) if baud else 921600), timeout)
    if kind == "udp":
        host, port = parse_udp(rest, "--rig udp")
        return Rig(UdpTransport(host, port), timeout)
    raise ValueError(f"--rig: expected serial:PATH[@BAUD] or udp:HOST:PORT, got {spec!r}")
