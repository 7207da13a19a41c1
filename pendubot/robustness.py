"""``pendubot robustness [CONTROLLERS...]``: the six-criteria robustness benchmark on the sweep engine."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cosim import MODES

from .sweep import add_cluster_options, add_fmu_kind_option, run_on_cluster, study_options

#: The names of pendubot.studies.robustness.PROTOCOLS (not imported here: the CLI starts without numpy).
PROTOCOL_NAMES = ("leaderboard", "project")


def run(args) -> int:
    """Score the configurations; 0 when the table was written, 2 on bad input or an unreachable scheduler."""
    from .studies import robustness as rb
    from .studies.sweep_results import read_results

    prog = "pendubot robustness"
    problem, mode, fmu_kind = study_options(args, prog)
    if problem is None and not args.timeout > 0:
        problem = f"{prog}: --timeout: expected a positive number of seconds, got {args.timeout}"
    if problem is None and args.h_sub and any(not h > 0 for h in args.h_sub):
        problem = f"{prog}: --h-sub: expected positive periods in s, got {args.h_sub}"
    if problem:
        print(problem, file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        protocol = rb.PROTOCOLS[args.protocol]
        controllers = rb.load_controllers(Path(args.controllers_file) if args.controllers_file else protocol.controllers_file)
        names = args.controllers or (list(protocol.quick_controllers) if args.quick else None)
        h_subs = args.h_sub or list(protocol.quick_h_sub if args.quick else protocol.h_sub)
        configs = rb.select(controllers, names, h_subs)
        grids = protocol.quick_grids if args.quick else protocol.grids
        job = rb.job(configs, grids, mode, args.timeout, protocol, fmu_kind)
        points = rb.points(configs, grids, protocol)
    except rb.RobustnessError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    prefix = "" if args.protocol == "project" else f"{args.protocol}_"
    out = Path(args.out or f"robustness/{prefix}{'quick' if args.quick else 'full'}")
    description = {"study": "robustness", "protocol": args.protocol, "quick": args.quick}
    summary = run_on_cluster(args, prog, job, lambda: iter(points), out / "runs", description)
    if summary is None:
        return 2
    results = rb.scores(read_results(summary.out_dir), configs, grids, protocol.success)
    csv_path, md_path = rb.write_tables(results, out)
    rb.plot(results, out)
    print(rb.markdown(results))
    print(
        f"\n{summary.total} runs ({summary.new} new, {summary.skipped} already done) in "
        f"{time.perf_counter() - start:.1f} s; tables: {md_path}, {csv_path}; bar charts: {out}/*.png"
    )
    return 0


def register(subparsers) -> None:
    """Add ``pendubot robustness``."""
    p = subparsers.add_parser("robustness", help="score the outer loops on six robustness criteria (docs/robustness.md)")
    p.add_argument(
        "controllers",
        nargs="*",
        help="controller names of the controllers file (default: all; with --quick: nlc lqr mpc1 mpc2, or su_nlc for the leaderboard)",
    )
    p.add_argument(
        "--protocol",
        choices=PROTOCOL_NAMES,
        default="project",
        help="project: this project's plant, balancing from near upright (default); "
        "leaderboard: the double_pendulum leaderboard's pendubot, grids and "
        "goal, swing-up and balance from hanging down",
    )
    p.add_argument(
        "--h-sub",
        type=float,
        nargs="+",
        metavar="S",
        help="sub-sampling periods in s (default 0.005 0.2 0.4 0.6, with --quick 0.005 0.2; leaderboard protocol: 0.005)",
    )
    p.add_argument("--quick", action="store_true", help="5 values per criterion, 1 run per noise level, 5 perturbations")
    p.add_argument(
        "--out",
        help="output folder (default: robustness/quick or robustness/full; leaderboard "
        "protocol: robustness/leaderboard_quick or robustness/leaderboard_full)",
    )
    p.add_argument("--mode", choices=MODES, help="plain blocks (default) or FMUs through fmpy (default with --fmu-kind)")
    add_fmu_kind_option(p)
    p.add_argument("--timeout", type=float, default=300.0, metavar="S", help="per-run timeout in s (default 300)")
    p.add_argument(
        "--controllers-file",
        help="the controllers table (default: the shipped controllers.toml; leaderboard protocol: leaderboard_controllers.toml)",
    )
    add_cluster_options(p)
    p.set_defaults(func=run)
