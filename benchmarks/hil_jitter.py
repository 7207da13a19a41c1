"""HIL timing: 60 s of the NLC cascade against the rig emulator (a separate process), as on the lab machine.

Starts ``pendubot rig-emulator`` (UDP on loopback by default, ``--pty`` for a pseudo-terminal),
runs ``pendubot hil nlc_5ms`` against it and prints, from the HIL log: the period jitter
(start-time error of each tick: p50, p99, p99.9, max) beside the rig's response time
(SAMPLE sent to its TELEMETRY received, ``hil.response_us``: p50, p99, max, and how many
answers missed the protocol's 1 ms deadline), the overruns, the blind ticks, the read,
compute and write times, and the CPU time the master used (user + system) per second of run.

Targets, on an idle machine: p99 jitter <= 100 us, p99.9 <= 500 us, zero overruns.
The benchmark measures timing, so it relaxes the stops that a stall of the machine would
trigger (emulator watchdog 1 s, sensor timeout 500 ms, no overrun limit, and a derived
scenario whose ``[hil]`` maximum speeds are 1000 rad/s, so the glitch and filtered-velocity
checks do not fire on the jump a stall puts between two readings): a stall is measured
instead of ending the run.

``--live`` compares runs without and with the live view (``pendubot monitor --offscreen``, which
draws every frame at 20 Hz as a window would, fed by the master's telemetry datagrams),
alternating them ``--rounds`` times in one run, and prints the jitter p99, p99.9 and the
overruns of each with their ratios (the goal: no measurable change).

Usage: ``python benchmarks/hil_jitter.py [--duration 60] [--pty] [--no-rt] [--live [--rounds 2]]``
"""
from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.results import read_csv  # noqa: E402


def run_once(cli: list[str], rt: list[str], duration: float, pty: bool, scenario: Path, out: Path,
             telemetry: str | None = None) -> tuple[dict, float, str]:
    """One HIL run against a fresh emulator; the log's columns, the master's CPU time (s) and its result line."""
    emulator = subprocess.Popen(
        [*cli, "rig-emulator", "--pty" if pty else "--udp=127.0.0.1:0", "--set", "phi0=0.05", "--set",
         "psi0=0.1", "--duration", str(duration + 60), "--watchdog-ms", "1000", *rt],
        stdout=subprocess.PIPE, text=True)
    spec = emulator.stdout.readline().split("listening on ", 1)[1].split()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([*cli, "hil", str(scenario), "--rig", spec, "--duration", str(duration),
                             "--out", str(out), "--fmu-dir", str(ROOT / "fmus"), "--timeout-ms", "500",
                             "--max-overruns", "100000", "--no-plot", *rt,
                             *(("--telemetry", telemetry) if telemetry else ())], capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    emulator.terminate()
    emulator.wait(10)
    line = result.stdout.strip() or result.stderr.strip().splitlines()[-1]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return read_csv(out / "nlc_5ms.hil.csv"), cpu, line


def live_comparison(cli: list[str], rt: list[str], args, scenario: Path, tmp: Path) -> int:
    """Without and with the live view (``pendubot monitor --offscreen``: every frame drawn, 20 a second),
    alternating ``--rounds`` times in one run; the jitter p99, p99.9, the overruns and their ratios."""
    figures: dict[bool, list[tuple[float, float, int, int]]] = {False: [], True: []}
    for r in range(args.rounds):
        for view in ((False, True) if r % 2 == 0 else (True, False)):
            monitor = None
            address = None
            if view:
                monitor = subprocess.Popen([*cli, "monitor", "--offscreen", "--idle", "5"], stdout=subprocess.PIPE,
                                           stderr=subprocess.PIPE, text=True)
                address = monitor.stdout.readline().split("listening on udp:", 1)[1].strip()
            out = tmp / f"round{r}-{'view' if view else 'plain'}"
            out.mkdir()
            data, _, line = run_once(cli, rt, args.duration, args.pty, scenario, out, address)
            received = "-"
            if monitor is not None:
                err = monitor.communicate(timeout=60)[1]
                received = err.split("monitor: ", 1)[1].split(" datagrams")[0]
            jitter = data["hil.jitter_us"]
            p99, p999 = np.percentile(jitter, [99, 99.9])
            figures[view].append((p99, p999, int(data["hil.overruns"][-1]), len(jitter)))
            print(f"round {r + 1} {'with   ' if view else 'without'} view: jitter p99 {p99:.0f} us, p99.9 "
                  f"{p999:.0f} us, overruns {int(data['hil.overruns'][-1])} of {len(jitter)} ticks, datagrams "
                  f"received {received}; {line[:60]}")
    print(f"{'':>8} {'jitter p99 (us)':>16} {'p99.9 (us)':>11} {'overruns':>9}   (median over {args.rounds} rounds)")
    med = {view: [float(np.median([f[i] for f in figures[view]])) for i in range(3)] for view in (False, True)}
    for view in (False, True):
        print(f"{'view' if view else 'no view':>8} {med[view][0]:16.0f} {med[view][1]:11.0f} {med[view][2]:9.0f}")
    print("ratio with / without: p99 {:.2f}, p99.9 {:.2f}, overruns {}".format(
        med[True][0] / med[False][0] if med[False][0] else float("nan"),
        med[True][1] / med[False][1] if med[False][1] else float("nan"),
        f"{med[True][2] / med[False][2]:.2f}" if med[False][2] else f"{med[True][2]:.0f} vs 0"))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of HIL (default 60)")
    parser.add_argument("--pty", action="store_true", help="serial over a pseudo-terminal instead of UDP")
    parser.add_argument("--no-rt", action="store_true", help="no real-time scheduling for master and emulator")
    parser.add_argument("--live", action="store_true", help="compare runs without and with the live view, "
                        "alternating (--rounds)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of the --live comparison (default 2)")
    args = parser.parse_args()
    cli = [sys.executable, "-m", "pendubot.cli"]
    rt = ["--no-rt"] if args.no_rt else []
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "nlc_5ms.toml"
        scenario.write_text(f'extends = "{(ROOT / "cosim" / "scenarios" / "nlc_5ms.toml").as_posix()}"\n'
                            'hil = { max_phid = 1000.0, max_psid = 1000.0 }\n')
        if args.live:
            return live_comparison(cli, rt, args, scenario, Path(tmp))
        data, cpu, line = run_once(cli, rt, args.duration, args.pty, scenario, Path(tmp))
        print(line)
    jitter = data["hil.jitter_us"]
    response = data["hil.response_us"][~np.isnan(data["hil.response_us"])]
    print(f"{len(jitter)} ticks over {'pty' if args.pty else 'UDP'}")
    print("period jitter (us): p50 {:.1f}  p99 {:.1f}  p99.9 {:.1f}  max {:.1f}   (targets: p99 <= 100, p99.9 <= 500)"
          .format(*np.percentile(jitter, [50, 99, 99.9]), jitter.max()))
    print("rig response (us): p50 {:.1f}  p99 {:.1f}  max {:.1f}   ({} of {} answers past the 1 ms deadline)"
          .format(*np.percentile(response, [50, 99]), response.max(), int(np.sum(response > 1000)), len(response)))
    print(f"overruns: {int(data['hil.overruns'][-1])}   (target 0)   blind ticks: {int(data['hil.blind'].sum())}")
    for column in ("read", "compute", "write"):
        values = data[f"hil.{column}_us"]
        print(f"{column:>7} time (us): p50 {np.percentile(values, 50):.1f}  p99 {np.percentile(values, 99):.1f}  "
              f"max {values.max():.1f}")
    print(f"master CPU: {cpu:.2f} s for {args.duration:g} s ({100 * cpu / args.duration:.0f} % of one core, "
          f"start-up included)")
    return 0 if "HIL completed" in line else 1


if __name__ == "__main__":
    sys.exit(main())
