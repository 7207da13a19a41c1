"""Command line: ``pendubot build | validate | simulate | export-ssp | hil | rig-emulator | design | blocks``."""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import logging
import os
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
    unreadable = [path for path in paths if not _is_zip(path)]
    if unreadable:
        print(f"pendubot validate: --dir: {unreadable[0]} is not an FMU (not a readable zip archive); "
              f"rebuild with 'pendubot build --force'", file=sys.stderr)
        return 2
    failed = 0
    for path in paths:
        problems = validate_fmu(str(path))
        print(f"{path}: {len(problems)} problem(s)")
        for problem in problems:
            print(f"  - {problem}")
        failed += bool(problems)
    return 1 if failed else 0


def _is_zip(path: Path) -> bool:
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return z.testzip() is None and "modelDescription.xml" in z.namelist()
    except (OSError, zipfile.BadZipFile, EOFError, ValueError):
        return False


class OptionError(ValueError):
    """A command-line option is invalid; the message (one line) names the option and what is allowed."""

    def __init__(self, message: str):
        from cosim.scenario import one_line

        super().__init__(one_line(message))


def _check_output_dir(path: str, option: str) -> None:
    """Raise :class:`OptionError` unless ``path`` is, or can be created as, a writable folder."""
    p = Path(path)
    if "\0" in path:
        raise OptionError(f"{option}: the path contains a NUL byte")
    if p.exists():
        if not p.is_dir():
            raise OptionError(f"{option}: {path} exists and is not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise OptionError(f"{option}: {path} is not writable")
        return
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OptionError(f"{option}: cannot create {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OptionError(f"{option}: cannot create {path}: {parent} is not writable")


def _check_duration(value: float, option: str) -> int:
    """Ticks of a run time given on the command line (finite, a multiple of 5 ms, at most one day)."""
    from cosim.scenario import MAX_DURATION

    from .blocks import ParameterError, ticks_of

    try:
        n = ticks_of(value, option)
    except ParameterError as exc:
        raise OptionError(str(exc)) from None
    if tick_time(n) > MAX_DURATION:
        raise OptionError(f"{option}: must be at most {MAX_DURATION:g} s (got {value!r})")
    return n


def _csv_rows_check(scenario, max_rows: int | None) -> None:
    """Refuse a run writing more than ``max_rows`` rows; warn (one line) when the CSV gets large."""
    rows = scenario.n_ticks + 1
    if max_rows is not None and rows > max_rows:
        raise OptionError(f"--max-rows: {scenario.path} writes {rows} rows ({tick_time(scenario.n_ticks):g} s), "
                          f"more than --max-rows {max_rows}")
    size = rows * _CSV_BYTES_PER_VALUE * (len(scenario.record) + 1)
    if size > CSV_WARNING_BYTES:
        print(f"pendubot simulate: warning: {scenario.name}.csv will have {rows} rows, about {size / 1e6:.0f} MB "
              f"(--max-rows N refuses longer runs)", file=sys.stderr)


#: Bytes per value of a result CSV (shortest round-trip floats: 18-22 characters and a comma).
_CSV_BYTES_PER_VALUE = 20
#: CSV size from which ``simulate`` warns (bytes).
CSV_WARNING_BYTES = 100_000_000


def cmd_simulate(args) -> int:
    from cosim.master import run
    from cosim.scenario import ScenarioError, load_scenario

    from cosim.master import check_run_options
    from cosim.runtime import NodeError

    try:
        scenario = load_scenario(_resolve_scenario(args.scenario))
        mode, ordering = _simulate_options(args)
        check_run_options(scenario, mode, ordering)
        if args.max_rows is not None and args.max_rows < 1:
            raise OptionError(f"--max-rows: must be a positive number of rows (got {args.max_rows})")
        _check_output_dir(args.out, "--out")
        if mode == "fmu":
            _check_output_dir(args.fmu_dir, "--fmu-dir")
        _csv_rows_check(scenario, args.max_rows)
    except (ScenarioError, OptionError) as exc:
        print(f"pendubot simulate: {exc}", file=sys.stderr)
        return 2
    try:
        if mode == "fmu":
            from .fmi.build import build

            build(args.fmu_dir, types=sorted({n.fmu for n in scenario.nodes.values()}))
    except OSError as exc:
        print(f"pendubot simulate: --fmu-dir: cannot build the FMUs in {args.fmu_dir}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    if args.engine == "libcosim":
        from cosim.ssp import SspError, run_libcosim

        try:
            result = run_libcosim(scenario, args.out, args.fmu_dir, plot=not args.no_plot)
        except SspError as exc:
            print(f"pendubot simulate: {exc}", file=sys.stderr)
            return 2
        return _report(scenario, result, args.out)
    try:
        result = run(scenario, mode, args.out, args.fmu_dir, plot=not args.no_plot, progress=not args.quiet,
                     ordering=ordering)
    except NodeError as exc:                       # a node that cannot even be loaded: nothing ran
        print(f"pendubot simulate: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        print(f"pendubot simulate: {scenario.path}: {type(exc).__name__}: {exc}".splitlines()[0], file=sys.stderr)
        return 1
    return _report(scenario, result, args.out)


def _simulate_options(args) -> tuple[str, str]:
    """``(mode, ordering)`` of ``simulate``; libcosim runs FMUs with its jacobi ordering and nothing else."""
    if args.engine == "libcosim":
        if args.mode not in (None, "fmu"):
            raise OptionError(f"--mode: the libcosim engine runs FMUs only ('fmu'), got {args.mode!r}")
        if args.ordering not in (None, "jacobi"):
            raise OptionError(f"--ordering: the libcosim engine has its own 'jacobi' ordering only, "
                              f"got {args.ordering!r}")
        return "fmu", "jacobi"
    return args.mode or "fmu", args.ordering or "gauss-seidel"


def _report(scenario, result, out) -> int:
    from cosim.summary import build_summary

    summary = build_summary(scenario, result)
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
    from cosim.hil.address import parse_udp
    from cosim.hil.master import HilLimits, run_hil
    from cosim.hil.rig import RigError, open_rig
    from cosim.scenario import ScenarioError, load_scenario

    from .blocks import ParameterError

    try:
        scenario = load_scenario(_resolve_scenario(args.scenario))
        if args.duration is not None:
            scenario.n_ticks = _check_duration(args.duration, "--duration")
        for value, option in ((args.timeout_ms, "--timeout-ms"),):
            if not (math.isfinite(value) and value > 0):
                raise OptionError(f"{option}: must be a positive finite number of ms (got {value!r})")
        if args.max_overruns < 1:
            raise OptionError(f"--max-overruns: must be >= 1 (got {args.max_overruns})")
        if args.rig.startswith("udp:"):              # before the FMUs are built: nothing written on a bad port
            try:
                parse_udp(args.rig[4:], "--rig udp")
            except ValueError as exc:
                raise OptionError(str(exc)) from None
        _check_output_dir(args.out, "--out")
    except (ScenarioError, ParameterError, OptionError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    if args.mode == "fmu":
        from .fmi.build import build

        build(args.fmu_dir, types=sorted({n.fmu for n in scenario.nodes.values() if n.fmu != "plant"}))
    try:
        rig = open_rig(args.rig, timeout=args.timeout_ms / 1000)
    except (ValueError, RigError, OSError) as exc:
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
        _check_design_options(args)
        print(design_report(args.g2, args.q, args.h_sub, args.eps, args.poles, args.candidate))
    except (ParameterError, OptionError) as exc:
        print(f"pendubot design: {exc}", file=sys.stderr)
        return 2
    return 0


def _check_design_options(args) -> None:
    """Every value of ``design``'s options in its domain, else :class:`OptionError` naming the option."""
    from .blocks import MAX_PERIOD, ParameterError, ticks_of
    from .controllers.design import CANDIDATES

    def positive(values, option, what):
        for value in values:
            if not (math.isfinite(value) and value > 0):
                raise OptionError(f"{option}: {what} must be finite and > 0 (got {value!r})")

    positive([args.g2], "--g2", "the pendulum's gravity torque g2 (N m)")
    positive(args.q, "--q", "the weight q of Q = q I")
    positive(args.eps, "--eps", "the inner-loop time constant eps (s)")
    for h in args.h_sub:
        try:
            ticks_of(h, "--h-sub")
        except ParameterError as exc:
            raise OptionError(str(exc)) from None
        if h > MAX_PERIOD:
            raise OptionError(f"--h-sub: must be at most {MAX_PERIOD:g} s (got {h!r})")
    for pole in args.poles:
        if not (math.isfinite(pole) and pole < 0):
            raise OptionError(f"--poles: must be finite and < 0 (stable continuous poles in rad/s, got {pole!r})")
    if args.candidate not in CANDIDATES:
        raise OptionError(f"--candidate: must be one of {', '.join(map(str, sorted(CANDIDATES)))} "
                          f"(Table 5.6, got {args.candidate})")


def cmd_blocks(args) -> int:
    from .docs import interface_markdown

    print(interface_markdown())
    return 0


def _version() -> str:
    try:
        return importlib.metadata.version("pendubot-fmu")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def main(argv=None) -> int:
    """Entry point of the ``pendubot`` console script."""
    parser = argparse.ArgumentParser(prog="pendubot", description="Pendubot cascade control as FMI 2.0 FMUs")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    parser.add_argument("--version", action="version", version=f"pendubot {_version()}")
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
    p.add_argument("--mode", choices=("fmu", "inprocess"), help="FMUs through fmpy (default), or plain blocks")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    p.add_argument("--max-rows", type=int, help="refuse a run that would write more CSV rows than this")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--engine", choices=("fmpy", "libcosim"), default="fmpy",
                   help="the fmpy master (default) or libcosim on the exported SSP (FMUs, jacobi ordering)")
    p.add_argument("--ordering", choices=("gauss-seidel", "jacobi"),
                   help="fmpy master: sample-compute-actuate in one tick (gauss-seidel, the default) or libcosim's "
                        "jacobi exchange (the only ordering of --engine libcosim)")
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

    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
