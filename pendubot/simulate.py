"""``pendubot simulate``: co-simulate a scenario (fmpy master or libcosim) and write the results."""
from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path

from cosim import MODES
from cosim.scenario import FMU_KINDS
from pendubot_fmu.blocks import tick_time

from . import scenarios
from .options import OptionError, check_csv_rows, check_output_dir


def register(subparsers) -> None:
    """Add the ``simulate`` command."""
    p = subparsers.add_parser("simulate", help="co-simulate a scenario")
    p.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario (e.g. nlc_5ms)")
    p.add_argument("--mode", choices=MODES, help="FMUs through fmpy (default), or plain blocks")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--fmu-dir", help="folder of the FMUs (default: fmus, with the C twins fmus/c)")
    p.add_argument("--fmu-kind", choices=FMU_KINDS,
                   help="FMU mode's FMUs: pythonfmu (python) or the C twins (c); default: the scenario's fmu_kind")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG")
    p.add_argument("--max-rows", type=int, help="refuse a run that would write more CSV rows than this")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--engine", choices=("fmpy", "libcosim"), default="fmpy",
                   help="the fmpy master (default) or libcosim on the exported SSP (FMUs, jacobi ordering)")
    p.add_argument("--ordering", choices=("gauss-seidel", "jacobi"),
                   help="fmpy master: sample-compute-actuate in one tick (gauss-seidel, the default) or libcosim's "
                        "jacobi exchange (the only ordering of --engine libcosim)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Simulate; 0 when the run completed, 1 when it stopped early or failed, 2 on bad input (nothing written)."""
    from cosim.master import check_run_options
    from cosim.master import run as run_master
    from cosim.runtime import NodeError
    from cosim.scenario import ScenarioError, check_c_twins, load_scenario

    try:
        scenario = load_scenario(scenarios.resolve(args.scenario))
        kind = args.fmu_kind or scenario.fmu_kind
        if kind == "c":
            try:
                check_c_twins(scenario)
            except ScenarioError as exc:
                raise OptionError(f"--fmu-kind c: {scenario.path}: {exc}") from None
        args.fmu_dir = args.fmu_dir or ("fmus/c" if kind == "c" else "fmus")
        mode, ordering = options_of(args)
        check_run_options(scenario, mode, ordering)
        check_output_dir(args.out, "--out")
        if mode == "fmu":
            check_output_dir(args.fmu_dir, "--fmu-dir")
        check_csv_rows(scenario, args.max_rows, "simulate")
    except (ScenarioError, OptionError) as exc:
        print(f"pendubot simulate: {exc}", file=sys.stderr)
        return 2
    try:
        if mode == "fmu" and kind == "c":
            from pendubot_fmu.fmi.cbuild import CTwinError
            from pendubot_fmu.fmi.cbuild import build as build_c

            try:
                build_c(args.fmu_dir, types=scenario.block_types, windows=False, versions=("2.0",))
            except CTwinError as exc:
                print(f"pendubot simulate: --fmu-kind c: {exc}", file=sys.stderr)
                return 2
        elif mode == "fmu":
            from pendubot_fmu.fmi.build import build

            build(args.fmu_dir, types=scenario.block_types)
    except OSError as exc:
        print(f"pendubot simulate: --fmu-dir: cannot build the FMUs in {args.fmu_dir}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    if args.engine == "libcosim" or ordering == "jacobi":
        scenarios.warn_if_unstable_under_jacobi("simulate", scenario)
    if args.engine == "libcosim":
        from cosim.libcosim import run_libcosim
        from cosim.ssp import SspError

        try:
            result = run_libcosim(scenario, args.out, args.fmu_dir, plot=not args.no_plot, fmu_kind=kind)
        except SspError as exc:
            print(f"pendubot simulate: {exc}", file=sys.stderr)
            return 2
        return report(scenario, result, args.out)
    try:
        result = run_master(scenario, mode, args.out, args.fmu_dir, plot=not args.no_plot,
                            progress=not args.quiet, ordering=ordering)
    except NodeError as exc:                       # a node that cannot even be loaded: nothing ran
        print(f"pendubot simulate: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        print(f"pendubot simulate: {scenario.path}: {type(exc).__name__}: {exc}".splitlines()[0], file=sys.stderr)
        if args.verbose:
            traceback.print_exc()
        return 1
    return report(scenario, result, args.out)


def options_of(args) -> tuple[str, str]:
    """``(mode, ordering)`` of ``simulate``; libcosim runs FMUs with its jacobi ordering and nothing else."""
    if args.engine == "libcosim":
        if args.mode not in (None, "fmu"):
            raise OptionError(f"--mode: the libcosim engine runs FMUs only ('fmu'), got {args.mode!r}")
        if args.ordering not in (None, "jacobi"):
            raise OptionError(f"--ordering: the libcosim engine has its own 'jacobi' ordering only, "
                              f"got {args.ordering!r}")
        return "fmu", "jacobi"
    return args.mode or "fmu", args.ordering or "gauss-seidel"


def report(scenario, result, out) -> int:
    """Write ``<out>/<name>.summary.json``, print one line; the exit code of the run."""
    from cosim.summary import build_summary

    summary = build_summary(scenario, result)
    (Path(out) / f"{scenario.name}.summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if result.ok:
        print(f"{scenario.name}: {result.message}, {tick_time(result.ticks):g} s simulated in {result.wall_time:.2f} s "
              f"({result.mode}); results: {result.csv_path}" + (f", plot: {result.png_path}" if result.png_path else ""))
        return 0
    print(f"pendubot simulate: {scenario.name}: FAILED: {result.message} (rows kept in {result.csv_path})", file=sys.stderr)
    return 1
