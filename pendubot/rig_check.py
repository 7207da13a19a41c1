"""``pendubot rig-check``: the bring-up check of a new or rewired rig (:mod:`cosim.hil.bringup`, docs/lab.md)."""

from __future__ import annotations

import csv
import gc
import json
import sys
from pathlib import Path

from pendubot_fmu.blocks import ParameterError

from . import scenarios


def register(subparsers) -> None:
    """Add the ``rig-check`` command."""
    p = subparsers.add_parser(
        "rig-check", help="check a new or rewired rig before the controller drives it: link, sensors, motor, watchdog"
    )
    p.add_argument("--rig", required=True, help="serial:PATH[@BAUD] or udp:HOST:PORT")
    p.add_argument("--out", default="results/rig-check", help="folder of rig_check.json, .csv, .png (default: results/rig-check)")
    p.add_argument("--scenario", default="nlc_5ms", help="the scenario whose plant the rig is checked against (default: nlc_5ms)")
    p.add_argument(
        "--yes",
        action="store_true",
        help="confirm every stage without asking and move no link by hand (scripted runs against the emulator, rig-sim, QEMU)",
    )
    p.add_argument(
        "--fix-latency",
        action="store_true",
        help="write 1 to the USB-serial adapter's latency_timer when it is above 1 ms (needs the permission)",
    )
    p.add_argument("--timeout-ms", type=float, default=10.0, help="sensor timeout per sample in ms, as pendubot hil (default 10)")
    p.add_argument("--max-overruns", type=int, default=5, help="consecutive overruns that stop a stage, as pendubot hil (default 5)")
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling and CPU affinity")
    p.add_argument("--no-plot", action="store_true", help="do not write rig_check.png")
    p.set_defaults(func=run)


def run(args) -> int:
    """0 when no check failed, 1 when one did, 2 on bad input (nothing sent, nothing written)."""
    from cosim.hil.bringup import BringUp, Operator
    from cosim.hil.rig import RigSetupError, open_rig
    from cosim.scenario import ScenarioError, load_scenario

    from .hil import check_link_options

    try:
        check_link_options(args)
        scenario = load_scenario(scenarios.resolve(args.scenario))
        plants = [n for n in scenario.nodes.values() if n.fmu == "plant"]
        if len(plants) != 1 or not {"max_phid", "max_psid"} <= scenario.hil.keys():
            raise ValueError(f"--scenario: {scenario.path}: needs one plant node and hil.max_phid, hil.max_psid")
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out: {out} is not a folder")
        rig = open_rig(args.rig, timeout=args.timeout_ms / 1000)
    except (ValueError, ScenarioError, ParameterError, RigSetupError) as exc:
        print(f"pendubot rig-check: {exc}", file=sys.stderr)
        return 2
    from cosim.hil.master import setup_realtime

    check = BringUp(
        rig,
        plants[0].parameters,
        (scenario.hil["max_phid"], scenario.hil["max_psid"]),
        Operator(args.yes),
        args.fix_latency,
        args.max_overruns,
    )
    granted = setup_realtime(not args.no_rt)
    gc.collect()
    gc.disable()  # no collection pauses while the rig may be enabled
    try:
        verdicts = check.run()
    finally:
        gc.enable()
    report = check.report() | dict(rig=args.rig, scenario=scenario.name, realtime=granted)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "rig_check.json").write_text(json.dumps(report, indent=1) + "\n")
        with open(out / "rig_check.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["stage", "time", "rig_time_us", "count_a", "count_b", "command_v", "response_us", "status"])
            writer.writerows(check.trace)
        if not args.no_plot:
            plot(check, out / "rig_check.png")
    except OSError as exc:
        print(f"pendubot rig-check: --out {out}: {exc.strerror}", file=sys.stderr)
        return 1
    failed = [v for v in verdicts if v.verdict == "fail"]
    print(
        f"rig-check {args.rig}: {'FAIL' if failed else 'PASS'}, {len(failed)} check(s) failed, "
        f"{sum(v.verdict == 'warn' for v in verdicts)} warning(s); report: {out / 'rig_check.json'}"
    )
    for v in failed:
        print(f"  {v.stage}.{v.name}: {v.fix}")
    return 1 if failed else 0


def plot(check, path: Path) -> None:
    """``rig_check.png``: the response-time histogram, the counts at rest, the motor stage, the watchdog."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from cosim.hil import protocol

    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5))
    ax = axes[0, 0]
    if check.response_us:
        r = np.array(check.response_us) / 1000
        ax.hist(r, bins=60, color="tab:blue")
        ax.axvline(protocol.DEADLINE_US / 1000, color="tab:orange", ls="--", label="rig deadline 1 ms")
        ax.axvline(5.0, color="tab:red", ls="--", label="period 5 ms")
        ax.legend()
    ax.set(title=f"link: response time ({check.link_timeouts} timeouts)", xlabel="SAMPLE -> TELEMETRY (ms)", ylabel="samples")
    for ax, stages, title in (
        (axes[0, 1], ("sensors",), "sensors (motor disabled)"),
        (axes[1, 0], ("motor",), "motor: ramps and pulses"),
        (axes[1, 1], ("watchdog",), "watchdog"),
    ):
        rows = [r for r in check.trace if r[0] in stages]
        ax.set(title=title, xlabel="rig time (s)")
        if not rows:
            ax.text(0.5, 0.5, "not run", ha="center", transform=ax.transAxes)
            continue
        t = (np.array([r[2] for r in rows], dtype=float) - rows[0][2]) / 1e6
        ax.plot(t, [r[3] for r in rows], label="GetA (counts)")
        ax.plot(t, [r[4] for r in rows], label="GetB (counts)")
        ax.set_ylabel("counts")
        right = ax.twinx()
        if stages == ("watchdog",):
            right.step(t, [r[7] & protocol.STATUS_ENABLED for r in rows], "k", where="post", label="ENABLED")
            right.set_ylabel("ENABLED")
        else:
            right.plot(t, [r[5] for r in rows], "k", lw=0.8, label="command (V)")
            right.set_ylabel("V")
        ax.legend(loc="upper left", fontsize=8)
    verdicts = ", ".join(f"{v.stage}.{v.name} {v.verdict}" for v in check.verdicts if v.verdict in ("warn", "fail"))
    fig.suptitle(
        f"rig-check: {'FAIL' if any(v.verdict == 'fail' for v in check.verdicts) else 'PASS'}{': ' + verdicts if verdicts else ''}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
