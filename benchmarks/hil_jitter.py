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

Usage: ``python benchmarks/hil_jitter.py [--duration 60] [--pty] [--no-rt]``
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of HIL (default 60)")
    parser.add_argument("--pty", action="store_true", help="serial over a pseudo-terminal instead of UDP")
    parser.add_argument("--no-rt", action="store_true", help="no real-time scheduling for master and emulator")
    args = parser.parse_args()
    cli = [sys.executable, "-m", "pendubot.cli"]
    rt = ["--no-rt"] if args.no_rt else []
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "nlc_5ms.toml"
        scenario.write_text(f'extends = "{(ROOT / "cosim" / "scenarios" / "nlc_5ms.toml").as_posix()}"\n'
                            'hil = { max_phid = 1000.0, max_psid = 1000.0 }\n')
        emulator = subprocess.Popen(
            [*cli, "rig-emulator", "--pty" if args.pty else "--udp=127.0.0.1:0", "--set", "phi0=0.05", "--set",
             "psi0=0.1", "--duration", str(args.duration + 60), "--watchdog-ms", "1000", *rt],
            stdout=subprocess.PIPE, text=True)
        spec = emulator.stdout.readline().split("listening on ", 1)[1].split()[0]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        result = subprocess.run([*cli, "hil", str(scenario), "--rig", spec, "--duration", str(args.duration),
                                 "--out", tmp, "--fmu-dir", str(ROOT / "fmus"), "--timeout-ms", "500",
                                 "--max-overruns", "100000", *rt], capture_output=True, text=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        emulator.terminate()
        emulator.wait(10)
        print(result.stdout.strip() or result.stderr.strip().splitlines()[-1])
        data = read_csv(Path(tmp) / "nlc_5ms.hil.csv")
    jitter = data["hil.jitter_us"]
    response = data["hil.response_us"][~np.isnan(data["hil.response_us"])]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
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
    return 0 if result.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
