"""``pendubot rig-emulator``: the plant model behind the rig protocol, in real time."""
from __future__ import annotations


def register(subparsers) -> None:
    """Add the ``rig-emulator`` command."""
    p = subparsers.add_parser("rig-emulator", help="the plant model behind the rig protocol, in real time")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--udp", metavar="[HOST:]PORT", help="listen on UDP (default 127.0.0.1:0, a free port)")
    where.add_argument("--pty", action="store_true", help="serve a pseudo-terminal pair (serial)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="plant parameter (repeatable)")
    p.add_argument("--inject", action="append", default=[], metavar="KIND@TIME[=VALUE]",
                   help="fault from TIME s on: drop, delay=MS, corrupt, glitch=COUNTS, freeze, fault (repeatable)")
    p.add_argument("--drop-rate", type=float, default=0.0, help="probability of dropping a telemetry frame")
    p.add_argument("--corrupt-rate", type=float, default=0.0, help="probability of corrupting a telemetry CRC")
    p.add_argument("--seed", type=int, default=0, help="seed of the random faults")
    p.add_argument("--log", help="CSV of every command received and every status change")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--watchdog-ms", type=float, default=50.0, help="firmware watchdog in ms (default 50)")
    p.add_argument("--reverse", action="append", default=[], metavar="WHAT",
                   help="wire backwards, for bring-up checks: encoder-a (arm), encoder-b (relative) or motor (repeatable)")
    p.add_argument("--link-latency-ms", default="0", metavar="MS|ftdi",
                   help="hold answers like a USB-serial adapter's latency timer of MS ms; ftdi: its 16 ms default "
                        "(default 0: none)")
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling and CPU affinity")
    p.set_defaults(func=run)


def run(args) -> int:
    """Serve the emulated rig until the duration ends or a signal arrives."""
    from cosim.hil.emulator import main as emulator_main

    return emulator_main(args)
