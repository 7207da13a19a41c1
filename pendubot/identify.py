"""``pendubot identify LOG.csv [LOG.csv ...]``: eq. 2.1's parameters by least squares from logged runs."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

#: The scale of eq. 2.1 when no --fix is given: the motor gain of Table 2.1.
DEFAULT_FIX = ("b=3.2",)


def register(subparsers) -> None:
    """Add the ``identify`` command to ``subparsers``."""
    p = subparsers.add_parser("identify", help="plant parameters of eq. 2.1 by least squares from logged runs",
                              description="Fit J1, J2, J, g1, g2, b, b1, c1, c2 of eq. 2.1 to simulation result CSVs "
                                          "or HIL logs (columns <node>.phi_meas, <node>.psi_meas, <node>.u_applied), "
                                          "print each estimate with its standard error, re-simulate every log "
                                          "through the identified plant (NRMSE of phi and psi) and optionally write "
                                          "a TOML fragment for a scenario's controllers and a PNG "
                                          "(docs/identification.md).")
    p.add_argument("logs", nargs="+", metavar="LOG.csv", help="result CSV (pendubot simulate) or HIL log")
    p.add_argument("--out", metavar="FILE.toml", help="write the identified parameters as [nodes.inner.parameters] "
                                                       "and [nodes.outer.parameters], and FILE.png")
    p.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="hold a parameter at a value (repeatable); eq. 2.1 is identifiable only up to a common "
                        "scale, so at least one is fixed. Default: b=3.2 (Table 2.1); giving --fix replaces it "
                        "(--fix J1=0.22 estimates b)")
    p.add_argument("--start", type=float, default=0.0, help="ignore the rows before this time in s (default 0)")
    p.add_argument("--window", type=int, default=21, help="Savitzky-Golay window of the differentiator, odd number "
                                                          "of 5 ms samples (default 21)")
    p.add_argument("--horizon", type=float, default=5.0, help="re-simulate in pieces of this many seconds, each "
                                                              "from the log's state (default 5; 0: one free run)")
    p.add_argument("--extends", metavar="SCENARIO", help="with --out: make the file a scenario that extends this one "
                                                          "(a path, or the name of a shipped scenario)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Fit and report; exit 2 with one line on bad input (nothing written)."""
    from pendubot_fmu.identification import NAMES, UNITS, IdentificationError

    from . import scenarios
    from .options import OptionError, check_output_dir
    from .studies.identification import LogError, fragment, identify, parse_fix, plot

    def fail(text: str) -> int:
        print(f"pendubot identify: {text}", file=sys.stderr)
        return 2

    if not math.isfinite(args.start):
        return fail(f"--start: must be a finite time in s (got {args.start})")
    extends = None
    if args.extends is not None:
        if args.out is None:
            return fail("--extends: needs --out")
        base = scenarios.resolve(args.extends)
        if not base.is_file():
            return fail(f"--extends: no such scenario {args.extends}")
        extends = base.resolve().as_posix()
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.suffix != ".toml":
            return fail(f"--out: expected a .toml file name, got {args.out}")
        try:
            check_output_dir(str(out.parent), "--out")
        except OptionError as exc:
            return fail(str(exc))
    try:
        fixed = parse_fix(args.fix or DEFAULT_FIX)
        result, checks = identify(args.logs, fixed, args.start, args.window, horizon=args.horizon)
    except (LogError, IdentificationError) as exc:
        return fail(str(exc))
    print(f"{len(checks)} log(s): {result.rows_arm} arm rows, {result.rows_pendulum} pendulum rows away from "
          f"velocity reversals; condition number {result.condition:.3g}")
    for name, unit in zip(NAMES, UNITS):
        if name in result.fixed:
            print(f"  {name:3s} = {result.values[name]:.6g} {unit} (fixed)")
        else:
            print(f"  {name:3s} = {result.values[name]:.6g} +- {result.stderr[name]:.2g} {unit}")
    print(f"residual RMS: arm {result.residual_arm:.3g} N.m, pendulum {result.residual_pendulum:.3g} N.m")
    for c in checks:
        pieces = f"in {args.horizon:g} s pieces" if args.horizon > 0 else "in one free run"
        print(f"{c.log.path}: re-simulated through the identified plant {pieces}: NRMSE phi {c.nrmse_phi:.4f}, "
              f"psi {c.nrmse_psi:.4f}")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        plot(checks, out.with_suffix(".png"))
        tmp = out.with_suffix(".part.toml")
        tmp.write_text(fragment(result, args.logs, extends), encoding="utf-8")
        tmp.replace(out)
        print(f"wrote {out} and {out.with_suffix('.png')}")
    return 0
