"""``pendubot estimate-gains LOG.csv``: the least-squares gains of eq. 6.2 from a simulation CSV or a HIL log."""

from __future__ import annotations

import argparse
import math
import sys


def register(subparsers) -> None:
    """Add the ``estimate-gains`` command to ``subparsers``."""
    p = subparsers.add_parser(
        "estimate-gains",
        help="least-squares outer-loop gains K-hat of eq. 6.2 from a log",
        description="Fit yref = -K [eta1, eta2] (eqs. 6.1-6.2, eta of eq. 3.3) to a "
        "simulation result CSV or a HIL log and print K-hat and the residual.",
    )
    p.add_argument("log", help="result CSV (pendubot simulate) or HIL log (pendubot hil)")
    p.add_argument("--states", metavar="NODE", help="node whose phi, phid, psi, psid columns are used (default: filter, else plant)")
    p.add_argument("--start", type=float, default=0.0, help="ignore the rows before this time in s (default 0)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print ``K_hat`` and the residual; exit 2 with one line on a bad log."""
    from .studies.gains import GainLogError, estimate_from_log

    if not math.isfinite(args.start):
        print(f"pendubot estimate-gains: --start: must be a finite time in s (got {args.start})", file=sys.stderr)
        return 2
    try:
        est, yref_col, node = estimate_from_log(args.log, args.states, args.start)
    except (GainLogError, ValueError) as exc:
        print(f"pendubot estimate-gains: {exc}", file=sys.stderr)
        return 2
    print(f"{args.log}: {est.n} samples, yref = {yref_col}, states = {node}.phi/phid/psi/psid")
    print(f"K_hat = [{est.K[0]:.3f} {est.K[1]:.3f}]")
    print(f"residual: rms {est.residual_rms:.3g} rad, relative {est.relative_residual:.3f}")
    return 0
