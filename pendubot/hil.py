"""``pendubot hil``: the scenario's controller FMUs against the rig (hardware in the loop, rig protocol v2)."""

from __future__ import annotations

import logging
import math
import sys
from pathlib import Path

from pendubot_fmu.blocks import ParameterError, tick_time, ticks_of

from . import scenarios

#: The longest HIL run accepted (s): a day.
HIL_MAX_DURATION = 86400.0


def register(subparsers) -> None:
    """Add the ``hil`` command."""
    p = subparsers.add_parser("hil", help="run a scenario's controller FMUs against the rig (hardware in the loop)")
    p.add_argument("scenario", help="scenario TOML file or shipped scenario name; its plant node is the rig")
    p.add_argument("--rig", required=True, help="serial:PATH[@BAUD] or udp:HOST:PORT")
    p.add_argument("--mode", choices=("fmu", "inprocess"), default="fmu", help="controllers as FMUs (default) or blocks")
    p.add_argument("--out", default="results", help="log folder (default: results)")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.add_argument("--duration", type=float, help="run time in s (default: the scenario's duration)")
    p.add_argument(
        "--timeout-ms",
        type=float,
        default=10.0,
        help="sensor timeout per sample in ms, 1 .. 500, below the rig's watchdog minus 5 ms (default 10)",
    )
    p.add_argument("--max-overruns", type=int, default=5, help="consecutive overruns that stop the run (default 5)")
    p.add_argument(
        "--clear-faults", action="store_true", help="clear a rig or encoder fault latched in an earlier session (after checking the rig)"
    )
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling and CPU affinity")
    live = p.add_mutually_exclusive_group()
    live.add_argument(
        "--live", action="store_true", help="start pendubot monitor (a window, or text without a display) and send it the run's telemetry"
    )
    live.add_argument(
        "--telemetry", metavar="HOST:PORT", help="send each tick's telemetry datagram there (a pendubot monitor started separately)"
    )
    p.add_argument("--no-plot", action="store_true", help="write the outcome (<name>.hil.json) but not the figure (<name>.hil.png)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run against the rig; 0 when completed, 1 after a safety stop, 2 on bad input or an unusable rig.

    Every option is checked before anything is sent to the rig.
    """
    from cosim.hil.master import HilLimits, HilOptions, run_hil
    from cosim.hil.rig import RigError, RigSetupError, open_rig
    from cosim.scenario import ScenarioError, load_scenario

    try:
        check_link_options(args)
        scenario = load_scenario(scenarios.resolve(args.scenario))
        if args.duration is not None:
            if not 0 < args.duration <= HIL_MAX_DURATION:  # also refuses nan
                raise ValueError(f"--duration: must be a number of seconds in (0, {HIL_MAX_DURATION:g}], got {args.duration!r}")
            scenario.n_ticks = ticks_of(args.duration, "--duration")
        telemetry = None
        if args.telemetry:
            from cosim.hil.rig import parse_udp_address

            telemetry = parse_udp_address(args.telemetry, "--telemetry")
        rig = open_rig(args.rig, timeout=args.timeout_ms / 1000)
    except (ValueError, ScenarioError, ParameterError, RigSetupError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    from cosim.hil.telemetry import TelemetrySender

    if args.live:
        telemetry = start_monitor()
    sender = TelemetrySender(*telemetry) if telemetry else None
    out = Path(args.out)
    run_log = RunLog(out / f"{scenario.name}.hil.log", args.verbose)
    try:
        if args.mode == "fmu":
            from pendubot_fmu.fmi.build import build

            build(args.fmu_dir, types=[t for t in scenario.block_types if t != "plant"])
        options = HilOptions(
            out,
            args.fmu_dir,
            args.mode,
            HilLimits(max_overruns=args.max_overruns),
            realtime=not args.no_rt,
            clear_faults=args.clear_faults,
            telemetry=sender,
        )
        result = run_hil(scenario, rig, options)
    except (ValueError, OSError, RigSetupError, RigError) as exc:  # RigError: the link failed before the loop
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    finally:
        run_log.close()
        if sender is not None:
            sender.close()
    report = write_report(result, args.no_plot)
    note = f"; {len(result.warnings)} warning(s) in {run_log.path}" if result.warnings else ""
    if result.ok:
        print(
            f"{scenario.name}: HIL completed, {tick_time(result.ticks):g} s, {result.overruns} overruns, "
            f"{result.blind_ticks} blind ticks, {result.late_responses} rig answers past 1 ms ({result.realtime}); "
            f"log: {result.csv_path}{report}{note}"
        )
        return 0
    print(
        f"pendubot hil: {scenario.name}: STOPPED at {result.message} (0 V, motor disabled; log: {result.csv_path}{report}{note})",
        file=sys.stderr,
    )
    return 1


def check_link_options(args) -> None:
    """``--timeout-ms`` and ``--max-overruns`` of ``pendubot hil`` and ``pendubot rig-check``.

    Raises
    ------
    ValueError
        Naming the option.
    """
    from cosim.hil.master import TIMEOUT_RANGE_MS

    low, high = TIMEOUT_RANGE_MS
    if not (math.isfinite(args.timeout_ms) and low <= args.timeout_ms <= high):
        raise ValueError(f"--timeout-ms: must be a finite number of ms in [{low:g}, {high:g}], got {args.timeout_ms!r}")
    if args.max_overruns < 0:
        raise ValueError(f"--max-overruns: must be >= 0, got {args.max_overruns}")


def start_monitor() -> tuple[str, int]:
    """``pendubot monitor`` in a process of its own on a free loopback port (a window with a display, else
    text on this terminal; it ends 3 s after the run's last datagram); its address."""
    import os
    import socket
    import subprocess

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pendubot.cli",
            "monitor",
            "--listen",
            f"127.0.0.1:{port}",
            *(() if display else ("--text",)),
            "--idle",
            "3",
        ],
        stdout=None if display else sys.stderr,
        start_new_session=True,
    )
    return "127.0.0.1", port


def write_report(result, no_plot: bool) -> str:
    """The run's outcome and figure beside its log (after the rig is closed); ``", report: ..."`` for the
    result line, or what went wrong (the run's outcome stands either way)."""
    from cosim.hil.report import png_path, render, summary_path, write_summary

    try:
        write_summary(result, summary_path(result.csv_path))
        if no_plot or not result.rows:
            return ""
        return f", report: {render(result.csv_path)}"
    except (OSError, ValueError) as exc:
        logging.getLogger(__name__).warning("the run's report %s was not written: %s", png_path(result.csv_path), exc)
        return f", report not written: {exc}"


class RunLog:
    """The HIL run's text log (``<name>.hil.log``, created at the first message, once the run wrote its
    folder): every message of ``cosim.hil``; on stderr too only with -v.

    Parameters
    ----------
    path : Path
        The log file.
    verbose : bool
        Also pass the messages on to the root logger (stderr).
    """

    def __init__(self, path: Path, verbose: bool):
        self.path = path
        self.logger = logging.getLogger("cosim.hil")
        self.propagate = self.logger.propagate
        self.logger.propagate = verbose
        self.handler = logging.FileHandler(path, mode="w", encoding="utf-8", delay=True)
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        self.logger.addHandler(self.handler)
        self.level = self.logger.level
        self.logger.setLevel(logging.INFO)

    def close(self) -> None:
        """Detach the file and restore the logger."""
        self.logger.removeHandler(self.handler)
        self.handler.close()
        self.logger.propagate = self.propagate
        self.logger.setLevel(self.level)
