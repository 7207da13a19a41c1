"""``pendubot simulate``: co-simulate a scenario (fmpy master or libcosim) and write the results."""
from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path

from pendubot_fmu.blocks import tick_time

from . import scenarios


def register(subparsers) -> None:
    """Add the ``simulate`` command."""
    p = subparsers.add_parser("simulate", help="co-simulate a scenario")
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
    p.set_defaults(func=run)


def run(args) -> int:
    """Simulate; 0 when the run completed, 1 when it stopped early or failed, 2 on a bad scenario."""
    from cosim.master import run as run_master
    from cosim.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(scenarios.resolve(args.scenario))
    except ScenarioError as exc:
        print(f"pendubot simulate: {exc}", file=sys.stderr)
        return 2
    if args.engine == "libcosim" or args.ordering == "jacobi":
        scenarios.warn_if_unstable_under_jacobi("simulate", scenario)
    if args.engine == "libcosim":
        from cosim.libcosim import run_libcosim
        from cosim.ssp import SspError

        try:
            result = run_libcosim(scenario, args.out, args.fmu_dir, plot=not args.no_plot)
        except SspError as exc:
            print(f"pendubot simulate: {exc}", file=sys.stderr)
            return 2
        return report(scenario, result, args.out)
    if args.mode == "fmu":
        from pendubot_fmu.fmi.build import build

        build(args.fmu_dir, types=scenario.block_types)
    try:
        result = run_master(scenario, args.mode, args.out, args.fmu_dir, plot=not args.no_plot,
                            progress=not args.quiet, ordering=args.ordering)
    except Exception as exc:
        print(f"pendubot simulate: {scenario.path}: {exc}", file=sys.stderr)
        if args.verbose:
            traceback.print_exc()
        return 1
    return report(scenario, result, args.out)


def report(scenario, result, out) -> int:
    """Write ``<out>/<name>.summary.json``, print one line; the exit code of the run."""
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
