"""Command line: ``pendubot build | validate | simulate | export-ssp | hil | rig-emulator | design | blocks``."""
from __future__ import annotations

import argparse
import json
import math
import logging
import sys
from pathlib import Path

from .blocks import tick_time

log = logging.getLogger("pendubot")

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "cosim" / "scenarios"


def _resolve_scenario(name: str) -> Path:
    """A scenario path, or the name of a shipped scenario (``nlc_5ms``)."""
    path = Path(name)
    if path.exists() or path.suffix:
        return path
    shipped = SCENARIO_DIR / f"{name}.toml"
    return shipped if shipped.exists() else path


def cmd_build(args) -> int:
    from .fmi.build import build

    paths = build(args.out, force=args.force)
    for p in paths:
        print(p)
    return 0


def cmd_validate(args) -> int:
    from fmpy.validation import validate_fmu

    paths = sorted(Path(args.dir).glob("*.fmu"))
    if not paths:
        print(f"pendubot validate: no FMUs in {args.dir} (run 'pendubot build')", file=sys.stderr)
        return 2
    failed = 0
    for path in paths:
        problems = validate_fmu(str(path))
        print(f"{path}: {len(problems)} problem(s)")
        for problem in problems:
            print(f"  - {problem}")
        failed += bool(problems)
    return 1 if failed else 0


def cmd_simulate(args) -> int:
    from cosim.master import run
    from cosim.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(_resolve_scenario(args.scenario))
    except ScenarioError as exc:
        print(f"pendubot simulate: {exc}", file=sys.stderr)
        return 2
    if args.engine == "libcosim":
        from cosim.ssp import SspError, run_libcosim

        try:
            result = run_libcosim(scenario, args.out, args.fmu_dir, plot=not args.no_plot)
        except SspError as exc:
            print(f"pendubot simulate: {exc}", file=sys.stderr)
            return 2
        return _report(scenario, result, args.out)
    if args.mode == "fmu":
        from .fmi.build import build

        build(args.fmu_dir, types=sorted({n.fmu for n in scenario.nodes.values()}))
    try:
        result = run(scenario, args.mode, args.out, args.fmu_dir, plot=not args.no_plot, progress=not args.quiet,
                     ordering=args.ordering)
    except Exception as exc:
        print(f"pendubot simulate: {scenario.path}: {exc}", file=sys.stderr)
        return 1
    return _report(scenario, result, args.out)


def _report(scenario, result, out) -> int:
    summary = {
        "scenario": str(scenario.path), "mode": result.mode, "ok": result.ok, "message": result.message,
        "simulated_s": tick_time(result.ticks), "rows": result.rows, "wall_time_s": round(result.wall_time, 4),
        "csv": str(result.csv_path), "png": str(result.png_path) if result.png_path else None,
    }
    (Path(out) / f"{scenario.name}.summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if result.ok:
        print(f"{scenario.name}: {result.message}, {tick_time(result.ticks):g} s simulated in {result.wall_time:.2f} s "
              f"({result.mode}); results: {result.csv_path}" + (f", plot: {result.png_path}" if result.png_path else ""))
        return 0
    print(f"pendubot simulate: {scenario.name}: FAILED: {result.message} (rows kept in {result.csv_path})", file=sys.stderr)
    return 1


def cmd_export_ssp(args) -> int:
    from cosim.scenario import ScenarioError, load_scenario
    from cosim.ssp import SspError, export_ssp

    try:
        scenario = load_scenario(_resolve_scenario(args.scenario))
        path = export_ssp(scenario, args.out, args.fmu_dir)
    except (ScenarioError, SspError) as exc:
        print(f"pendubot export-ssp: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


def cmd_hil(args) -> int:
    from cosim.hil.master import HilLimits, run_hil
    from cosim.hil.rig import RigError, open_rig
    from cosim.scenario import ScenarioError, load_scenario

    from .blocks import ParameterError, ticks_of

    try:
        scenario = load_scenario(_resolve_scenario(args.scenario))
        if args.duration is not None:
            scenario.n_ticks = ticks_of(args.duration, "--duration")
    except (ScenarioError, ParameterError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    if args.mode == "fmu":
        from .fmi.build import build

        build(args.fmu_dir, types=sorted({n.fmu for n in scenario.nodes.values() if n.fmu != "plant"}))
    try:
        rig = open_rig(args.rig, timeout=args.timeout_ms / 1000)
    except (ValueError, RigError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    from cosim.scenario import Port

    plant = next((n.name for n in scenario.nodes.values() if n.fmu == "plant"), "plant")
    limits = HilLimits(psi_max=scenario.limits.get(Port(plant, "psi"), math.inf), max_overruns=args.max_overruns)
    try:
        result = run_hil(scenario, rig, args.out, args.fmu_dir, args.mode, limits, realtime=not args.no_rt)
    except (ValueError, OSError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    if result.ok:
        print(f"{scenario.name}: HIL completed, {tick_time(result.ticks):g} s, {result.overruns} overruns "
              f"({result.realtime}); log: {result.csv_path}")
        return 0
    print(f"pendubot hil: {scenario.name}: STOPPED at {result.message} (0 V, motor disabled; log: {result.csv_path})",
          file=sys.stderr)
    return 1


def cmd_rig_emulator(args) -> int:
    from cosim.hil.emulator import main as emulator_main

    return emulator_main(args)


def cmd_design(args) -> int:
    from .blocks import ParameterError
    from .controllers.design import design_report

    try:
        print(design_report(args.g2, args.q, args.h_sub, args.eps, args.poles, args.candidate))
    except ParameterError as exc:
        print(f"pendubot design: {exc}", file=sys.stderr)
        return 2
    return 0


def cmd_blocks(args) -> int:
    from .docs import interface_markdown

    print(interface_markdown())
    return 0


def main(argv=None) -> int:
    """Entry point of the ``pendubot`` console script."""
    parser = argparse.ArgumentParser(prog="pendubot", description="Pendubot cascade control as FMI 2.0 FMUs")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build every block as an FMU")
    p.add_argument("--out", default="fmus", help="destination folder (default: fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if the FMUs are current")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("validate", help="validate every FMU with fmpy (zero problems required)")
    p.add_argument("--dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("simulate", help="co-simulate a scenario")
    p.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario (e.g. nlc_5ms)")
    p.add_argument("--mode", choices=("fmu", "inprocess"), default="fmu", help="FMUs through fmpy, or plain blocks")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--engine", choices=("fmpy", "libcosim"), default="fmpy",
                   help="the fmpy master (default) or libcosim on the exported SSP (FMUs, jacobi ordering)")
    p.add_argument("--ordering", choices=("gauss-seidel", "jacobi"), default="gauss-seidel",
                   help="fmpy master: sample-compute-actuate in one tick (default) or libcosim's jacobi exchange")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("export-ssp", help="write a scenario as an SSP archive (SystemStructure.ssd and the FMUs)")
    p.add_argument("scenario", help="scenario TOML file or shipped scenario name")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.set_defaults(func=cmd_export_ssp)

    p = sub.add_parser("hil", help="run a scenario's controller FMUs against the rig (hardware in the loop)")
    p.add_argument("scenario", help="scenario TOML file or shipped scenario name; its plant node is the rig")
    p.add_argument("--rig", required=True, help="serial:PATH[@BAUD] or udp:HOST:PORT")
    p.add_argument("--mode", choices=("fmu", "inprocess"), default="fmu", help="controllers as FMUs (default) or blocks")
    p.add_argument("--out", default="results", help="log folder (default: results)")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.add_argument("--duration", type=float, help="run time in s (default: the scenario's duration)")
    p.add_argument("--timeout-ms", type=float, default=10.0, help="sensor timeout per sample in ms (default 10)")
    p.add_argument("--max-overruns", type=int, default=5, help="consecutive overruns that stop the run (default 5)")
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling and CPU affinity")
    p.set_defaults(func=cmd_hil)

    p = sub.add_parser("rig-emulator", help="the plant model behind the rig protocol, in real time")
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
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling and CPU affinity")
    p.set_defaults(func=cmd_rig_emulator)

    p = sub.add_parser("design", help="outer-loop design tables (Tables 5.3, 5.4, 5.6) and time-scale checks")
    p.add_argument("--q", type=float, nargs="+", default=[0.5, 1, 2, 5, 10, 25, 50, 75, 100],
                   help="Q = q I weights for Table 5.6 (default: the report's nine candidates)")
    p.add_argument("--h-sub", type=float, nargs="+", default=[0.2, 0.3, 0.4], help="sub-sampling periods in s")
    p.add_argument("--eps", type=float, nargs="+", default=[0.05, 0.1], help="inner-loop eps values in s")
    p.add_argument("--poles", type=float, nargs=2, default=[-1.0, -1.5], help="continuous outer poles for place")
    p.add_argument("--candidate", type=int, default=5, help="Table 5.6 candidate for dlqr and the checks")
    p.add_argument("--g2", type=float, default=0.36, help="pendulum gravity torque g2 in N m")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("blocks", help="print every block's FMU variables as Markdown")
    p.set_defaults(func=cmd_blocks)

    from pendubot import cmd_animate, cmd_roa, cmd_robustness, cmd_sweep
    cmd_sweep.register(sub)
    cmd_robustness.register(sub)
    cmd_roa.register(sub)
    cmd_animate.register(sub)

    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
