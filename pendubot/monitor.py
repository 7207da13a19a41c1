"""``pendubot monitor``: the live view of a HIL run (phi, psi, yref and u), fed by the master's telemetry
datagrams (:mod:`cosim.hil.telemetry`) in a process of its own."""
from __future__ import annotations

import math
import os
import select
import socket
import sys
import time
from collections import deque

#: The view's refresh period (s): 20 Hz.
FRAME_S = 0.05


def register(subparsers) -> None:
    """Add the ``monitor`` command."""
    p = subparsers.add_parser("monitor", help="live view of a HIL run: phi, psi, yref and u from the master's "
                              "telemetry (pendubot hil --telemetry HOST:PORT, or --live)")
    p.add_argument("--listen", default="127.0.0.1:0", metavar="HOST:PORT",
                   help="where the datagrams arrive (default 127.0.0.1:0, a free port; printed first)")
    view = p.add_mutually_exclusive_group()
    view.add_argument("--text", action="store_true", help="instead of a window, one line per frame with new data on "
                      "stdout: time phi psi yref u status")
    view.add_argument("--offscreen", action="store_true", help="draw every frame without showing it (benchmarks)")
    p.add_argument("--window", type=float, default=10.0, help="seconds of history shown (default 10)")
    p.add_argument("--idle", type=float, help="exit this many s after the last datagram (default: never)")
    p.add_argument("--duration", type=float, help="exit after this many s")
    p.set_defaults(func=run)


class View:
    """The last ``window`` seconds of samples, drawn with matplotlib (a window, or offscreen with Agg)."""

    def __init__(self, window: float, offscreen: bool):
        import matplotlib

        if offscreen:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self.plt = plt
        self.samples: deque = deque(maxlen=int(window / 0.005) + 1)
        self.fig, (self.ax1, self.ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 5),
                                                      gridspec_kw={"height_ratios": [2, 1]})
        self.lines = [self.ax1.plot([], [], style, label=label)[0]
                      for style, label in (("-", "y = phi"), ("--", "yref"), ("-", "psi"))]
        self.u_line = self.ax2.plot([], [], color="tab:red", lw=0.8, label="u")[0]
        self.ax1.set_ylabel("angle [rad]")
        self.ax2.set(ylabel="voltage [V]", xlabel="time [s]", ylim=(-5.5, 5.5))
        self.ax1.legend(loc="upper left")
        if not offscreen:
            plt.ion()
            plt.show(block=False)

    def add(self, sample) -> None:
        self.samples.append(sample)

    def draw(self, title: str) -> bool:
        """One frame; False once the window was closed."""
        if self.samples:
            t = [s.tick * 0.005 for s in self.samples]
            for line, values in zip(self.lines, ([s.phi for s in self.samples], [s.yref for s in self.samples],
                                                 [s.psi for s in self.samples])):
                line.set_data(t, values)
            self.u_line.set_data(t, [s.u for s in self.samples])
            self.ax1.set_xlim(t[0], max(t[-1], t[0] + 1.0))
            self.ax1.relim()
            self.ax1.autoscale_view(scalex=False)
        self.ax1.set_title(title)
        self.fig.canvas.draw()
        self.fig.canvas.flush_events()
        return self.plt.fignum_exists(self.fig.number)


def run(args) -> int:
    """Receive and show until the window closes, ``--idle``/``--duration`` ends it or SIGINT; 2 on bad input."""
    from cosim.hil.rig import parse_udp_address
    from cosim.hil.telemetry import decode

    try:
        host, port = parse_udp_address(args.listen, "--listen")
        for name in ("window", "idle", "duration"):
            value = getattr(args, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"--{name}: must be a finite number of seconds > 0, got {value!r}")
        if not (args.text or args.offscreen or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("no display (DISPLAY is not set): use --text")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise ValueError(f"--listen {args.listen}: cannot listen there: {exc.strerror}") from None
    except ValueError as exc:
        print(f"pendubot monitor: {exc}", file=sys.stderr)
        return 2
    sock.setblocking(False)
    print(f"monitor: listening on udp:{sock.getsockname()[0]}:{sock.getsockname()[1]}", flush=True)
    view = None if args.text else View(args.window, args.offscreen)
    start = last_data = time.monotonic()
    received = frames = drawn = 0
    latest = None
    fresh = False
    try:
        while True:
            now = time.monotonic()
            if args.duration is not None and now - start >= args.duration:
                break
            if args.idle is not None and received and now - last_data >= args.idle:
                break
            frame_end = start + (frames + 1) * FRAME_S               # absolute: 20 frames a second
            if frame_end < now:
                frames = int((now - start) / FRAME_S)                 # behind (a slow frame): skip, do not burst
                frame_end = now
            while True:
                while True:
                    try:
                        sample = decode(sock.recv(64))
                    except BlockingIOError:
                        break
                    if sample is not None:
                        received += 1
                        last_data = time.monotonic()
                        latest, fresh = sample, True
                        if view is not None:
                            view.add(sample)
                left = frame_end - time.monotonic()
                if left <= 0 or not select.select([sock], [], [], left)[0]:
                    break
            frames += 1
            if latest is None:
                continue
            title = (f"t = {latest.tick * 0.005:.3f} s   phi {latest.phi:+.4f}   psi {latest.psi:+.4f}   "
                     f"u {latest.u:+.3f} V" + ("   STOPPED" if latest.stopped else ""))
            if view is None:
                if not fresh:
                    continue
                fresh = False
                print(f"{latest.tick * 0.005:.3f} {latest.phi:+.5f} {latest.psi:+.5f} {latest.yref:+.5f} "
                      f"{latest.u:+.4f} 0x{latest.status:04x}{' stopped' if latest.stopped else ''}", flush=True)
            elif not view.draw(title):
                break
            drawn += 1
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
    print(f"monitor: {received} datagrams, {drawn} frames in {time.monotonic() - start:.1f} s", file=sys.stderr)
    return 0
