"""``pendubot sweep SPEC.toml``: a parameter sweep on Dask (docs/sweeps.md)."""

from __future__ import annotations

import argparse
import sys

from cosim import MODES
from cosim.scenario import FMU_KINDS


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """The options shared by every command that runs on Dask."""
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="existing Dask scheduler (tcp://HOST:8786); default: a LocalCluster on this machine"
    )
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S", help="seconds to wait for --scheduler (default 10)")
    p.add_argument("--window", type=int, metavar="N", help="tasks in flight at most (default: 4 per worker thread)")
    p.add_argument("--fmu-dir", help="where the FMUs are built before they are shipped (default: a temporary folder)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway when stderr is not a terminal)")


def add_fmu_kind_option(p: argparse.ArgumentParser) -> None:
    """``--fmu-kind``: the FMUs of FMU mode (as ``pendubot simulate``'s)."""
    p.add_argument(
        "--fmu-kind",
        choices=FMU_KINDS,
        help="FMU mode's FMUs: pythonfmu (python) or the C twins (c), built once and shipped to the workers; implies --mode fmu",
    )


def study_options(args, prog: str, default_mode: str = "inprocess") -> tuple[str | None, str, str]:
    """``(problem, mode, fmu_kind)`` of a study command: the one-line error of its cluster options or of
    ``--fmu-kind`` with ``--mode inprocess`` (None when they are fine), and the mode (``--mode``, else ``fmu``
    with ``--fmu-kind``, else ``default_mode``) and FMU kind it runs."""
    problem = check_cluster_options(args, prog)
    mode = args.mode or ("fmu" if args.fmu_kind else default_mode)
    if problem is None and args.fmu_kind and mode != "fmu":
        problem = f"{prog}: --fmu-kind: selects the FMUs of --mode fmu, got --mode {mode}"
    return problem, mode, args.fmu_kind or "python"


def run_on_cluster(args, prog: str, job, points, out, description: dict):
    """Run a study's ``job`` on the points of ``points()`` with the cluster options of ``args``
    (:func:`pendubot.studies.sweep.run_sweep`); the :class:`~pendubot.studies.sweep.Summary`, or None
    after printing the one-line error of an unreachable scheduler, a results folder of another study
    or C FMUs that do not build."""
    from pendubot_fmu.fmi.cbuild import CTwinError

    from .studies.sweep import SchedulerError, run_sweep
    from .studies.sweep_spec import SpecError

    try:
        return run_sweep(
            job,
            points,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            fmu_dir=args.fmu_dir,
            progress=False if args.no_progress else None,
            window=args.window,
            connect_timeout=args.connect_timeout,
            description=description,
        )
    except (SpecError, SchedulerError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
    except CTwinError as exc:
        print(f"{prog}: --fmu-kind c: {exc}", file=sys.stderr)
    return None


def check_cluster_options(args, prog: str) -> str | None:
    """A one-line error for bad cluster options, or None."""
    if args.workers is not None and args.workers < 1:
        return f"{prog}: --workers: expected a positive integer, got {args.workers}"
    if args.window is not None and args.window < 1:
        return f"{prog}: --window: expected a positive integer, got {args.window}"
    if not args.connect_timeout > 0:
        return f"{prog}: --connect-timeout: expected a positive number of seconds, got {args.connect_timeout}"
    return None


def run(args) -> int:
    """Run the sweep; 0 when it ran (failed runs are rows), 2 on a bad spec, option or scheduler."""
    from .studies.sweep_spec import SpecError, load_spec, spec_points

    prog = "pendubot sweep"
    problem = check_cluster_options(args, prog)
    if problem is None and args.timeout is not None and not args.timeout > 0:
        problem = f"{prog}: --timeout: expected a positive number of seconds, got {args.timeout}"
    if problem is None and args.fmu_kind and args.mode not in (None, "fmu"):
        problem = f"{prog}: --fmu-kind: selects the FMUs of --mode fmu, got --mode {args.mode}"
    if problem:
        print(problem, file=sys.stderr)
        return 2
    try:
        spec = load_spec(args.spec, mode=args.mode, timeout=args.timeout, logs=True if args.logs else None, fmu_kind=args.fmu_kind)
    except SpecError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    out = args.out or f"sweeps/{spec.path.stem}"
    summary = run_on_cluster(args, prog, spec.job, lambda: spec_points(spec), out, {"spec": str(spec.path)})
    if summary is None:
        return 2
    counts = ", ".join(f"{v} {k}" for k, v in summary.counts.items() if v)
    print(
        f"{spec.path.name}: {summary.total} points, {summary.new} new runs ({counts or 'none'}), "
        f"{summary.skipped} already done, {summary.wall_time:.1f} s in {summary.tasks} Dask tasks; results: "
        f"{summary.parquet}, {summary.csv}"
    )
    return 0


def register(subparsers) -> None:
    """Add ``pendubot sweep``."""
    p = subparsers.add_parser("sweep", help="run a parameter sweep on Dask (docs/sweeps.md)")
    p.add_argument("spec", help="sweep spec (TOML)")
    p.add_argument("--out", help="results folder (default: sweeps/<spec name>)")
    p.add_argument("--mode", choices=MODES, help="FMUs through fmpy or plain blocks (default: the spec's mode, else fmu)")
    add_fmu_kind_option(p)
    p.add_argument("--timeout", type=float, metavar="S", help="per-run timeout in s (default: the spec's, else 600)")
    p.add_argument("--logs", action="store_true", help="keep every run's CSV under <out>/logs/")
    add_cluster_options(p)
    p.set_defaults(func=run)
