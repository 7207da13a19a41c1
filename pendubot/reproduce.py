"""``pendubot reproduce [--out DIR] [--quick]``: the report's chapter 6 against this project, as a page and JSON.

Runs every claim of :mod:`pendubot.studies.claims` (figure runs, Table 6.1, the catch study,
the compute-time benchmark, the linearised cascade) through the public API
(:func:`cosim.scenario.load_scenario` on derived scenario files, :func:`cosim.master.run`) and
writes ``DIR/index.html`` (self-contained) and ``DIR/claims.json``. The ensembles of perturbed
starts that the amplitude claims are judged over run in parallel on a Dask LocalCluster (the
sweep engine, :meth:`pendubot.studies.runs.Runner.run_many`); the rest runs in this process.
``--quick`` runs 30 s per figure run, every other controller in the 0.6 s sweeps, fewer
assumptions in the flip search and a coarser catch study (the same ensembles); the full study
runs 60 s and prints its wall time. See docs/reproduction.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import logging
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from .options import OptionError, check_output_dir

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add the ``reproduce`` command to ``subparsers``."""
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the report's chapter 6: index.html and claims.json",
        description="Evaluate every claim of the report's chapter 6 against this project and "
        "write DIR/index.html (self-contained) and DIR/claims.json.",
    )
    p.add_argument("--out", default="reproduction", help="output folder (default: reproduction)")
    p.add_argument(
        "--quick", action="store_true", help="30 s runs, fewer tunings and assumptions, a coarse catch study (the same ensembles of starts)"
    )
    p.add_argument(
        "--mode", choices=("inprocess", "fmu"), default="inprocess", help="blocks in this process (default) or the built FMUs through fmpy"
    )
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs for --mode fmu (default: fmus)")
    p.add_argument(
        "--only", metavar="ID", action="append", default=[], help="evaluate only this claim (repeatable; for tests and debugging)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the study; exit 2 with one line on a bad option."""
    from .studies.claims import CLAIMS

    known = {c.id for c in CLAIMS}
    unknown = [i for i in args.only if i not in known]
    if unknown:
        print(f"pendubot reproduce: --only: unknown claim {unknown[0]!r} (known: {', '.join(sorted(known))})", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        check_output_dir(args.out, "--out")
        if args.mode == "fmu":
            check_output_dir(args.fmu_dir, "--fmu-dir")
    except OptionError as exc:
        print(f"pendubot reproduce: {exc}", file=sys.stderr)
        return 2
    if args.mode == "fmu":
        from pendubot_fmu.fmi.build import build

        build(args.fmu_dir)
    summary = reproduce(out, quick=args.quick, mode=args.mode, fmu_dir=Path(args.fmu_dir), only=tuple(args.only))
    borderline = f"; borderline: {', '.join(summary['borderline'])}" if summary["borderline"] else ""
    print(
        f"pendubot reproduce: {summary['claims']} claims ({summary['counts']}{borderline}) in "
        f"{summary['wall_s']:.0f} s, {summary['runs']} runs; {out / 'index.html'}, {out / 'claims.json'}"
    )
    return 0


def reproduce(
    out: Path,
    quick: bool = False,
    mode: str = "inprocess",
    fmu_dir: Path = Path("fmus"),
    only: tuple[str, ...] = (),
    workers: int | None = None,
) -> dict:
    """Evaluate the claims and write ``out/index.html`` and ``out/claims.json``.

    Parameters
    ----------
    out : Path
        Output folder (created).
    quick : bool
        30 s figure runs, fewer tunings and assumptions and the coarse catch study instead of 60 s
        and the fine one (the same ensembles of perturbed starts).
    mode : {"inprocess", "fmu"}
        How :func:`cosim.master.run` steps the blocks.
    fmu_dir : Path
        Built FMUs for ``mode = "fmu"``.
    only : tuple of str
        Claim ids to evaluate (all when empty); then only the figures of their scenarios are drawn
        and Table 6.1, the catch study, the benchmark and the stability table are left out.
    workers : int, optional
        Worker processes of the Dask LocalCluster the ensembles run on (default one per core).

    Returns
    -------
    dict
        ``claims, counts, borderline, runs, wall_s``.
    """
    from .studies.sweep import connect

    started = time.perf_counter()
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    out.mkdir(parents=True, exist_ok=True)
    client, cluster = connect(None, workers)
    try:
        with tempfile.TemporaryDirectory(prefix="pendubot-reproduce-") as work:
            claims_json, html_text, summary = _study(Path(work), cluster.scheduler_address, started, stamp, quick, mode, fmu_dir, only)
    finally:
        client.close()
        cluster.close()
    _write(out / "claims.json", json.dumps(claims_json, indent=2) + "\n")
    _write(out / "index.html", html_text)
    return summary


def _study(
    work: Path, scheduler: str, started: float, stamp: str, quick: bool, mode: str, fmu_dir: Path, only: tuple[str, ...]
) -> tuple[dict, str, dict]:
    """The claims and sections of :func:`reproduce` (its runs in ``work`` and on ``scheduler``):
    ``(claims.json object, page, summary)``."""
    from .studies import claims as cl
    from .studies.figures import FIGURES, plot_figure
    from .studies.metrics import describe
    from .studies.page import render
    from .studies.runs import Runner

    runner = Runner(work, mode, fmu_dir, scheduler)
    ctx = cl.Context(runner, quick, 30.0 if quick else 60.0)
    selected = [c for c in cl.CLAIMS if not only or c.id in only]
    assessments = []
    for claim in selected:
        t0 = time.perf_counter()
        assessments.append(cl.assess(ctx, claim))
        log.info("%s: %s (%.1f s)", claim.id, assessments[-1].base.verdict_text, time.perf_counter() - t0)
    figures = []
    used = {s for c in selected for s in c.scenarios}
    for f in (f for f in FIGURES if not only or f.scenario in used):
        o = ctx.run(f.scenario)
        images = [
            (
                "as the report implemented it" if f.project_variant else "this project",
                plot_figure(o, f"Fig. {f.number}: {f.scenario}"),
                describe(o, ctx.duration),
            )
        ]
        if f.project_variant:
            p = ctx.run(f.scenario, f.project_variant)
            images.append(
                (
                    "with the gradient of J (the project's MPC-2)",
                    plot_figure(p, f"Fig. {f.number}: {f.scenario}, gradient of J"),
                    describe(p, ctx.duration),
                )
            )
        if f.number == "6.1":
            d = ctx.run(f.scenario, "model", {"nodes": {"outer": {"parameters": {"drop_phid": True}}}})
            images.append(
                (
                    "eq. 5.3 as implemented (no J2 phid)",
                    plot_figure(d, "Fig. 6.1 without J2 phid (eq. 5.3 as implemented)"),
                    describe(d, ctx.duration),
                )
            )
        figures.append({"number": f.number, "caption": f.caption, "scenario": f.scenario, "images": images})
    full = not only
    table61 = ctx.memo(("table", "model"), lambda: cl.table_6_1(ctx, "model")) if full else []
    catch = {v: ctx.memo(("catch", v), lambda v=v: cl.catch_table(ctx, v)) for v in ("model", "ideal")} if full else {}
    compute = ctx.memo("compute", lambda: cl.compute_times(ctx)) if full else []
    stability = ctx.memo("stability", cl.stability_table) if full else []
    counts = Counter(a.base.verdict for a in assessments)
    count_text = ", ".join(f"{counts[v]} {v}" for v in (cl.REPRODUCED, cl.PARTLY, cl.NOT))
    borderline = [a.claim.id for a in assessments if a.base.borderline]
    wall = time.perf_counter() - started
    starts, other_starts = cl.STARTS[quick]
    meta = {
        "title": "Pendubot cascade report, chapter 6, reproduced",
        "started": stamp,
        "wall_s": wall,
        "quick": quick,
        "mode": mode,
        "runs": runner.runs,
        "duration": ctx.duration,
        "counts": count_text,
        "borderline": borderline,
        "starts": starts,
        "other_starts": other_starts,
    }
    claims_json = {
        "generated": stamp,
        "quick": quick,
        "mode": mode,
        "wall_time_s": round(wall, 1),
        "runs": runner.runs,
        "run_duration_s": ctx.duration,
        "counts": dict(counts),
        "starts": starts,
        "other_starts": other_starts,
        "perturbation_rad": cl.PERTURBATION,
        "borderline": borderline,
        "claims": [a.as_json() for a in assessments],
        "table_6_1": cl.jsonable(table61),
        "catch": cl.jsonable(catch),
        "compute_times": compute,
        "stability_eq_5_3": stability,
    }
    html_text = render(assessments, figures, table61, catch, compute, stability, meta)
    return (
        claims_json,
        html_text,
        {"claims": len(assessments), "counts": count_text, "borderline": borderline, "runs": runner.runs, "wall_s": wall},
    )


def _write(path: Path, text: str) -> None:
    """Write ``text`` atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(path.suffix + ".part")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
