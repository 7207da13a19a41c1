"""The master's side of rig protocol v2 (``docs/rig_protocol.md``) on a serial line or UDP.

``open_rig("serial:/dev/ttyUSB0")`` or ``open_rig("udp:127.0.0.1:5005")`` returns a
:class:`Rig`; :meth:`Rig.open` runs the OPEN handshake (a random session id, the version
check, latches from an earlier session), :meth:`Rig.read` samples the rig once
(SAMPLE with a random token, the answering TELEMETRY or a :class:`RigError` naming what
arrived instead), :meth:`Rig.command` sends one COMMAND, :meth:`Rig.stop` drives 0 V,
disables the driver and CLOSEs the session.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import secrets
import select
import socket
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

from ..graph import Stop
from . import protocol

log = logging.getLogger(__name__)

#: The handshake: OPEN attempts, and how long each waits for its OPEN_ACK (s) (section 10 of the document).
OPEN_ATTEMPTS = 3
OPEN_WAIT = 0.1
#: Commands the master may see behind in ``cmd_seq`` before it stops ("commands lost").
MAX_LOST_COMMANDS = 3
#: A stop's COMMANDs of 0 V without ENABLE before its CLOSE (the link may be lossy).
STOP_REPEATS = 3
#: Where Linux's USB-serial drivers (ftdi_sio) expose an adapter's latency timer (ms) for its tty.
LATENCY_TIMER = "/sys/bus/usb-serial/devices/{tty}/latency_timer"


def latency_timer_path(port: str) -> Path:
    """The ``latency_timer`` file of the USB-serial adapter behind ``port`` (a /dev path or a symlink to one,
    e.g. /dev/serial/by-id/...); it exists only for such an adapter under Linux."""
    return Path(LATENCY_TIMER.format(tty=Path(os.path.realpath(port)).name))


def read_latency_timer(port: str) -> int | None:
    """The adapter's latency timer (ms), None when ``port`` has none (a pty, a native UART) or it is unreadable."""
    try:
        return int(latency_timer_path(port).read_text().strip())
    except (OSError, ValueError):
        return None


class RigError(RuntimeError):
    """A rig fault the master must stop on.

    Parameters
    ----------
    reason : Stop
        The typed reason (:class:`cosim.graph.Stop`).
    detail : str
        What was measured, for the operator.
    label : str, optional
        The message's first words when they are not ``reason.value`` (a write timeout is said as the
        ``rig I/O error`` it is).
    """

    def __init__(self, reason: Stop, detail: str, label: str | None = None):
        super().__init__(f"{label or reason.value}: {detail}")
        self.reason, self.detail = reason, detail
        self.label = label or reason.value


class RigSetupError(Exception):
    """The rig cannot be used (handshake, version, timing relations); nothing was enabled. ``what`` is the
    short label (or the option) the message starts with."""

    def __init__(self, what: str, detail: str):
        super().__init__(f"{what}: {detail}")
        self.what, self.detail = what, detail


class Transport(ABC):
    """A pipe to the rig; ``datagrams`` tells whether each received chunk is one whole frame (UDP)."""

    datagrams = False
    peer = "the rig"

    @abstractmethod
    def send(self, data: bytes) -> None:
        """Send one frame."""

    @abstractmethod
    def recv(self, timeout: float) -> list[tuple[bytes, object]]:
        """Chunks received within ``timeout`` s, each with its source (``[]`` when none arrived)."""

    @abstractmethod
    def close(self) -> None:
        """Release the port."""


def parse_udp_address(text: str, option: str) -> tuple[str, int]:
    """``HOST:PORT`` (IPv4 address or a name resolving to one) -> ``(address, port)``.

    Raises
    ------
    ValueError
        Naming ``option`` on anything else (``::1:0``, a port outside 0..65535, ...).
    """
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise ValueError(f"{option}: expected HOST:PORT with an IPv4 host and a port 0..65535, got {text!r}")
    try:
        return str(ipaddress.IPv4Address(host)), int(port)
    except ValueError:
        pass
    try:
        return str(socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0]), int(port)
    except (socket.gaierror, UnicodeError):
        raise ValueError(f"{option}: {host!r} is not an IPv4 address or a host name with one (rig protocol v2 runs on IPv4 UDP)") from None


class UdpTransport(Transport):
    """UDP datagrams to ``host:port`` from an unconnected socket, so foreign senders are seen (and counted)."""

    datagrams = True

    def __init__(self, host: str, port: int):
        self.address = (host, port)
        self.peer = f"udp:{host}:{port}"
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if ipaddress.IPv4Address(host).is_loopback else "0.0.0.0", 0))
        self.sock.setblocking(False)

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.address)
        except ConnectionRefusedError:
            pass  # nobody listening (an ICMP error from an earlier datagram): the read says so

    def recv(self, timeout: float) -> list[tuple[bytes, object]]:
        ready, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        chunks = []
        while ready:
            try:
                chunks.append(self.sock.recvfrom(4096))
            except (BlockingIOError, ConnectionRefusedError):
                break
        return chunks

    def close(self) -> None:
        self.sock.close()


class SerialTransport(Transport):
    """A serial port (pyserial), e.g. a USB adapter or a pseudo-terminal; the line is the only source."""

    def __init__(self, port: str, baudrate: int = 921600):
        import serial

        self.path = port
        self.peer = f"serial:{port}"
        try:
            self.port = serial.Serial(port, baudrate=baudrate, timeout=0, write_timeout=0.05)
            self._write_timeout = serial.SerialTimeoutException
        except (serial.SerialException, ValueError) as exc:
            raise RigSetupError("serial port", str(exc)) from None

    def send(self, data: bytes) -> None:
        """Write ``data``; a write that outlasts ``write_timeout`` is :attr:`Stop.WRITE_TIMEOUT`."""
        try:
            self.port.write(data)
        except self._write_timeout as exc:
            raise RigError(Stop.WRITE_TIMEOUT, str(exc), label=Stop.LINK_ERROR.value) from None

    def recv(self, timeout: float) -> list[tuple[bytes, object]]:
        ready, _, _ = select.select([self.port.fileno()], [], [], max(timeout, 0.0))
        if not ready:
            return []
        return [(self.port.read(self.port.in_waiting or 1), None)]

    def close(self) -> None:
        self.port.close()


@dataclass(frozen=True)
class OpenInfo:
    """What the rig said in its OPEN_ACK."""

    session: int
    prior_status: int
    watchdog_ms: int
    deadline_us: int
    encoder_bits: int
    dac_bits: int


@dataclass(frozen=True)
class Reading:
    """A checked-for-identity TELEMETRY and its response time (ns from SAMPLE sent to TELEMETRY received)."""

    frame: protocol.Frame
    response_ns: int
    sent_ns: int


class _Arrivals:
    """What arrived while waiting for one answer, by kind, for the stop message."""

    LABELS = {
        "early": "arrived before the SAMPLE was sent",
        "damaged": "damaged (CRC, length, sync)",
        "version": "of another protocol version",
        "address": "from another address",
        "session": "of another session",
        "kind": "not TELEMETRY (e.g. an echo of a master frame)",
        "stale": "answering another SAMPLE (sequence number or token)",
    }

    def __init__(self):
        self.counts = dict.fromkeys(self.LABELS, 0)

    def describe(self) -> str:
        parts = [f"{n} frame(s) {self.LABELS[k]}" for k, n in self.counts.items() if n]
        return "; arrived instead: " + ", ".join(parts) if parts else "; nothing arrived"


class Rig:
    """Protocol v2 client on a transport.

    Parameters
    ----------
    transport : Transport
        The pipe.
    timeout : float
        Sensor timeout (s): the longest wait for the TELEMETRY answering a SAMPLE.
    """

    def __init__(self, transport: Transport, timeout: float = 0.010):
        self.transport = transport
        self.timeout = timeout
        self.decoder = protocol.StreamDecoder()
        self.session = 0
        self.enabled = False
        self.dac = 0
        self.cmd_seq: int | None = None
        self._seq = secrets.randbits(16)
        self._source = getattr(transport, "address", None)
        self._raw: list[bytes] = []
        self._leftover = 0  # frames received with the last answer, after it
        self.answers = 0  # OPEN_ACKs and TELEMETRYs received
        self.late_answers = 0  # those that came after the rig's deadline

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq

    def _frames(self, timeout: float, arrivals: _Arrivals):
        """The valid v2 frames from the rig's address, received within ``timeout`` s; the rest is counted."""
        out = []
        for data, source in self.transport.recv(timeout):
            if self.transport.datagrams:
                if source != self._source:
                    arrivals.counts["address"] += 1
                    continue
                try:
                    out.append(protocol.decode_datagram(data))
                except protocol.FrameError as exc:
                    arrivals.counts["version" if exc.verdict == "bad_version" else "damaged"] += 1
                    self._raw.append(data)
            else:
                before = self.decoder.crc_errors
                out.extend(self.decoder.feed(data))
                arrivals.counts["damaged"] += self.decoder.crc_errors - before
                self._raw.append(data)
        return out

    def _drain(self, arrivals: _Arrivals) -> None:
        early = _Arrivals()
        arrivals.counts["early"] += len(self._frames(0.0, early)) + sum(early.counts.values()) + self._leftover
        self._leftover = 0

    def open(self) -> OpenInfo:
        """The OPEN handshake (document section 4 and 10).

        Raises
        ------
        RigSetupError
            No answer, a v1 rig or another version, a busy rig.
        """
        self.session = secrets.randbits(32) or 1  # unguessable by design: the id guards the motor
        self._raw = []
        arrivals = _Arrivals()
        for _ in range(OPEN_ATTEMPTS):
            seq = self._next_seq()
            sent = time.monotonic_ns()
            self.transport.send(protocol.encode(protocol.OPEN, self.session, seq))
            deadline = time.monotonic() + OPEN_WAIT
            while (remaining := deadline - time.monotonic()) > 0:
                for frame in self._frames(remaining, arrivals):
                    if frame.kind == protocol.OPEN_ACK and frame.session == self.session and frame.seq == seq:
                        self._count_late(time.monotonic_ns() - sent)
                        return self._accepted(frame)
                other = _other_version_open_ack(self._raw)
                if other is not None:
                    raise RigSetupError(
                        "protocol version",
                        f"the rig speaks rig protocol v{other}; this master speaks v{protocol.VERSION} (docs/rig_protocol.md)",
                    )
        self._raw = []
        self.transport.send(protocol.v1_sample(self._next_seq()))
        deadline = time.monotonic() + OPEN_WAIT
        while (remaining := deadline - time.monotonic()) > 0:
            self._frames(remaining, arrivals)
            if protocol.is_v1_telemetry(b"".join(self._raw)):
                raise RigSetupError(
                    "protocol version", "the rig speaks rig protocol v1; this master needs v2 (docs/rig_protocol.md): update the firmware"
                )
        raise RigSetupError(
            "no answer",
            f"no OPEN_ACK from {self.transport.peer} to {OPEN_ATTEMPTS} OPENs {OPEN_WAIT * 1000:g} ms apart{arrivals.describe()}",
        )

    def _accepted(self, frame: protocol.Frame) -> OpenInfo:
        if frame.result != protocol.OPEN_ACCEPTED:
            if frame.result == protocol.OPEN_BUSY:
                raise RigSetupError(
                    "rig busy", "another master holds the rig's session (OPEN refused); it ends with that master's CLOSE or its watchdog"
                )
            raise RigSetupError(
                "protocol version", f"the rig refused OPEN: {protocol.OPEN_RESULTS.get(frame.result, f'result {frame.result}')}"
            )
        self.cmd_seq = frame.seq
        return OpenInfo(self.session, frame.prior_status, frame.watchdog_ms, frame.deadline_us, frame.encoder_bits, frame.dac_bits)

    def read(self) -> Reading:
        """Sample the rig once (document section 8, steps 1-2).

        Raises
        ------
        RigError
            ``Stop.CRC_ERROR`` when only damaged frames came (a blind tick), ``Stop.SENSOR_TIMEOUT``
            when nothing valid came, each naming what arrived instead.
        """
        self._raw = []
        arrivals = _Arrivals()
        self._drain(arrivals)
        seq = self._next_seq()
        token = secrets.randbits(32)  # unpredictable: no frame sent before the SAMPLE can carry it
        sent = time.monotonic_ns()
        self.transport.send(protocol.encode(protocol.SAMPLE, self.session, seq, token=token))
        deadline = sent + int(self.timeout * 1e9)
        while True:
            remaining = (deadline - time.monotonic_ns()) / 1e9
            frames = self._frames(remaining, arrivals)
            for i, frame in enumerate(frames):
                now = time.monotonic_ns()
                if frame.session != self.session:
                    arrivals.counts["session"] += 1
                elif frame.kind != protocol.TELEMETRY:
                    arrivals.counts["kind"] += 1
                elif frame.seq != seq or frame.token != token:
                    arrivals.counts["stale"] += 1
                else:
                    self._leftover = len(frames) - i - 1
                    self._count_late(now - sent)
                    return Reading(frame, now - sent, sent)
            if remaining <= 0.0:
                detail = f"no valid TELEMETRY within {self.timeout * 1000:g} ms{arrivals.describe()}"
                if arrivals.counts["damaged"]:
                    raise RigError(Stop.CRC_ERROR, detail)
                raise RigError(Stop.SENSOR_TIMEOUT, detail)

    def _count_late(self, response_ns: int) -> None:
        self.answers += 1
        if response_ns > protocol.DEADLINE_US * 1000:
            self.late_answers += 1

    def latency_hint(self) -> str:
        """For a stop on time (sensor timeout, overruns): ``"; ..."`` naming the USB-serial adapter's latency
        timer when it is above 1 ms or when most answers came late (a held link, not a stall), else ``""``."""
        path = getattr(self.transport, "path", None)
        timer = read_latency_timer(path) if path else None
        if timer is not None and timer > 1:
            where = latency_timer_path(str(path))
            return (
                f"; the USB-serial adapter's latency_timer ({where}) is {timer} ms: it holds every answer of "
                f"the rig up to that long; set it to 1 ms: echo 1 | sudo tee {where} (docs/lab.md)"
            )
        if self.late_answers and 2 * self.late_answers >= self.answers:
            return (
                f"; {self.late_answers} of {self.answers} answers of the rig came after its {protocol.DEADLINE_US} us deadline: "
                f"a USB-serial adapter's latency timer (16 ms by default under Linux's ftdi_sio) holds the "
                f"answers; set it to 1 ms (docs/lab.md, the latency timer)"
            )
        return ""

    def command(self, enabled: bool, code: int, clear_faults: bool = False) -> int:
        """Send one COMMAND (``code`` already a DAC code); returns its sequence number."""
        self.enabled = enabled
        self.dac = code if enabled else 0
        seq = self._next_seq()
        flags = (protocol.FLAG_ENABLE if enabled else 0) | (protocol.FLAG_CLEAR_FAULTS if clear_faults else 0)
        self.transport.send(protocol.encode(protocol.COMMAND, self.session, seq, flags=flags, dac=self.dac))
        self.cmd_seq = seq
        return seq

    def stop(self) -> None:
        """0 V without ENABLE (:data:`STOP_REPEATS` times: the link may be lossy), then CLOSE; once per session."""
        if not self.session:
            return
        for _ in range(STOP_REPEATS):
            self.command(False, 0)
        self.transport.send(protocol.encode(protocol.CLOSE, self.session, self._next_seq()))
        self.session = 0

    def close(self) -> None:
        """Release the transport."""
        self.transport.close()


def _other_version_open_ack(chunks: list[bytes]) -> int | None:
    """The version byte of an OPEN_ACK of another version among ``chunks`` (frozen layout), else None."""
    size = protocol.FRAME_SIZE[protocol.OPEN_ACK]
    data = b"".join(chunks)
    start = data.find(protocol.SYNC)
    while 0 <= start <= len(data) - size:
        raw = data[start : start + size]
        if raw[2] != protocol.VERSION and raw[3] == protocol.OPEN_ACK and int.from_bytes(raw[-2:], "little") == protocol.crc16(raw[:-2]):
            return raw[2]
        start = data.find(protocol.SYNC, start + 1)
    return None


def open_rig(spec: str, timeout: float = 0.010) -> Rig:
    """Open ``serial:PATH[@BAUD]`` or ``udp:HOST:PORT`` (nothing is sent yet).

    Raises
    ------
    ValueError
        On a malformed specification (naming ``--rig``).
    RigSetupError
        When the serial port cannot be opened.
    """
    kind, _, rest = spec.partition(":")
    if kind == "serial" and rest:
        path, _, baud = rest.partition("@")
        if baud and not (baud.isdigit() and int(baud) > 0):
            raise ValueError(f"--rig: baud rate must be a positive integer, got {baud!r}")
        return Rig(SerialTransport(path, int(baud) if baud else 921600), timeout)
    if kind == "udp":
        host, port = parse_udp_address(rest, "--rig")
        if port == 0:
            raise ValueError(f"--rig: port 0 is not a rig's port, got {spec!r}")
        return Rig(UdpTransport(host, port), timeout)
    raise ValueError(f"--rig: expected serial:PATH[@BAUD] or udp:HOST:PORT, got {spec!r}")
