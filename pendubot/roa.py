"""``pendubot roa [CONTROLLERS...]``: region-of-attraction heat maps and catch boundaries on the sweep engine."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cosim import MODES
from pendubot_fmu.blocks import BASE_STEP

from .sweep import add_cluster_options, add_fmu_kind_option, run_on_cluster, study_options


def run(args) -> int:
    """Map the regions of attraction; 0 when the maps were written, 2 on bad input or an unreachable scheduler."""
    from .studies import roa
    from .studies import robustness as rb
    from .studies.sweep_results import read_results

    prog = "pendubot roa"
    problem, mode, fmu_kind = study_options(args, prog)
    for name in ("phi_max", "phid_max", "timeout"):
        if problem is None and not getattr(args, name) > 0:
            problem = f"{prog}: --{name.replace('_', '-')}: expected a positive number, got {getattr(args, name)}"
    if problem is None and args.grid < 2:
        problem = f"{prog}: --grid: expected at least 2 points per axis, got {args.grid}"
    if problem:
        print(problem, file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        controllers = rb.load_controllers(Path(args.controllers_file) if args.controllers_file else rb.CONTROLLERS_FILE)
        configs = rb.select(controllers, args.controllers or ["nlc", "lqr"], args.h_sub or [BASE_STEP])
        grid = roa.Grid(args.phi_max, args.phid_max, args.grid, args.grid, tuple(args.psi), tuple(args.psid))
        job = roa.job(configs, grid, mode, args.timeout, fmu_kind)
    except rb.RobustnessError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    summary = run_on_cluster(args, prog, job, lambda: iter(roa.points(configs, grid)), out / "runs", {"study": "roa"})
    if summary is None:
        return 2
    maps = roa.success_maps(read_results(summary.out_dir), configs, grid)
    roa.plot(maps, configs, grid, out)
    text = roa.summary_markdown(maps, configs)
    (out / "roa.md").write_text(text + "\n", encoding="utf-8")
    print(text)
    print(f"\n{summary.total} runs ({summary.new} new) in {time.perf_counter() - start:.1f} s; heat maps and boundaries: {out}/*.png")
    return 0


def register(subparsers) -> None:
    """Add ``pendubot roa``."""
    p = subparsers.add_parser("roa", help="region of attraction over initial (phi, phid) per controller (docs/robustness.md)")
    p.add_argument("controllers", nargs="*", help="controller names of controllers.toml (default: nlc lqr)")
    p.add_argument("--h-sub", type=float, nargs="+", metavar="S", help="sub-sampling periods in s (default 0.005)")
    p.add_argument("--phi-max", type=float, default=0.6, help="grid half-width of phi0 in rad (default 0.6)")
    p.add_argument("--phid-max", type=float, default=3.0, help="grid half-width of phid0 in rad/s (default 3)")
    p.add_argument("--grid", type=int, default=21, help="points per axis (default 21)")
    p.add_argument("--psi", type=float, nargs="+", default=[0.0], help="psi0 slices in rad (default 0)")
    p.add_argument("--psid", type=float, nargs="+", default=[0.0], help="psid0 slices in rad/s (default 0)")
    p.add_argument("--out", default="roa", help="output folder (default: roa)")
    p.add_argument("--mode", choices=MODES, help="plain blocks (default) or FMUs through fmpy (default with --fmu-kind)")
    add_fmu_kind_option(p)
    p.add_argument("--timeout", type=float, default=300.0, metavar="S", help="per-run timeout in s (default 300)")
    p.add_argument("--controllers-file", help="the controllers table (default: the shipped controllers.toml)")
    add_cluster_options(p)
    p.set_defaults(func=run)
