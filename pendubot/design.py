"""``pendubot design``: the outer-loop design tables (Tables 5.3, 5.4, 5.6) and time-scale checks."""

from __future__ import annotations

import math
import sys

from pendubot_fmu.model import TABLE_2_1

from .options import OptionError


def register(subparsers) -> None:
    """Add the ``design`` command."""
    p = subparsers.add_parser("design", help="outer-loop design tables (Tables 5.3, 5.4, 5.6) and time-scale checks")
    p.add_argument(
        "--q",
        type=float,
        nargs="+",
        default=[0.5, 1, 2, 5, 10, 25, 50, 75, 100],
        help="Q = q I weights for Table 5.6 (default: the report's nine candidates)",
    )
    p.add_argument("--h-sub", type=float, nargs="+", default=[0.2, 0.3, 0.4], help="sub-sampling periods in s")
    p.add_argument("--eps", type=float, nargs="+", default=[0.05, 0.1], help="inner-loop eps values in s")
    p.add_argument("--poles", type=float, nargs=2, default=[-1.0, -1.5], help="continuous outer poles for place")
    p.add_argument("--candidate", type=int, default=5, help="Table 5.6 candidate for dlqr and the checks")
    p.add_argument("--g2", type=float, default=TABLE_2_1["g2"], help="pendulum gravity torque g2 in N m (default: Table 2.1)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Print the design report; 2 on an invalid option or design parameter."""
    from pendubot_fmu.blocks import ParameterError
    from pendubot_fmu.controllers.design import design_report

    try:
        check_options(args)
        print(design_report(args.g2, args.q, args.h_sub, args.eps, args.poles, args.candidate))
    except (ParameterError, OptionError) as exc:
        print(f"pendubot design: {exc}", file=sys.stderr)
        return 2
    return 0


def check_options(args) -> None:
    """Every value of ``design``'s options in its domain, else :class:`OptionError` naming the option."""
    from pendubot_fmu.blocks import MAX_PERIOD, ParameterError, ticks_of
    from pendubot_fmu.controllers.design import CANDIDATES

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
        raise OptionError(f"--candidate: must be one of {', '.join(map(str, sorted(CANDIDATES)))} (Table 5.6, got {args.candidate})")
