"""Network addresses given on the command line (``--rig udp:HOST:PORT``, ``rig-emulator --udp [HOST:]PORT``)."""
from __future__ import annotations


def parse_udp(text: str, option: str, default_host: str | None = None, allow_zero: bool = False) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT`` (or ``PORT`` alone when ``default_host`` is given).

    Raises
    ------
    ValueError
        Naming ``option`` and what is allowed: a port in 1..65535 (0, a free port, with ``allow_zero``)
        and a non-empty host.
    """
    host, sep, port = text.rpartition(":")
    if not sep:
        host = ""
    if not host:
        host = default_host or ""
    lowest = 0 if allow_zero else 1
    if not host or not port.isdigit() or not lowest <= int(port) <= 65535:
        form = "[HOST:]PORT" if default_host else "HOST:PORT"
        raise ValueError(f"{option}: expected {form} with a port in {lowest}..65535, got {text!r}")
    return host, int(port)
