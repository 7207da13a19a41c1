"""Catch-velocity study (report 6.7, event 6 of Fig. 4.2): the fastest pendulum a controller catches.

Entry state: the first 5 ms sample at which event 6 (``|psi| < pi/2`` and ``|phi| < pi/4``)
becomes true for a pendulum swinging up towards the upright: ``phi0 = -(pi/4 - 0.01)``
(just inside the zone), ``phid0 = v > 0`` (towards upright), arm upright and at rest
(``psi0 = psid0 = 0``). The arm state is fixed so that the controllers are compared on the
pendulum velocity alone, at the arm state most favourable for all of them; the filter
starts in steady state at the entry angle, so its velocity estimates start at 0 and reach
the true velocity within about 30 ms (the same handicap for every controller). A
pendulum moving at ``v`` reaches upright by itself, arm held, only for
``v >= sqrt(2 g2 (1 - cos(pi/4)) / J2) = 3.3 rad/s``.

Caught: the run completes ``duration`` seconds with ``|psi| < pi/2`` throughout (the
scenario's loss-of-control limit) and, over its last 2 s, ``|phi| < 0.2`` and
``|psi| < 0.5`` (rad). The caught set need not be an interval starting at 0, so a coarse
scan over ``v`` finds the largest caught velocity followed by a failing one, and
bisection between those two refines it to ``tol``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cosim.scenario import merge

from .assumptions import overrides as variant_overrides
from .runs import Runner

ENTRY_PHI = -(math.pi / 4 - 0.01)


def nlc(candidate: int) -> tuple[str, dict]:
    """The NLC (eq. 3.8 with the J2 phid term) with the LQR gains of Table 5.6 candidate ``candidate``."""
    return "fig6_01_nlc_c5_5ms", {"nodes": {"outer": {"parameters": {"candidate": candidate}}}}


def cascade_lqr(candidate: int) -> tuple[str, dict]:
    """The linear cascade: PD-structured outer loop on ``eta* = [J psi, J psid]`` (3.6-3.7), LQR gains."""
    return "fig6_01_nlc_c5_5ms", {"nodes": {"outer": {"fmu": "pd", "parameters": {"gain_design": "lqr", "candidate": candidate}}}}


def full_state_lqr(q_phi: float, q_psi: float) -> tuple[str, dict]:
    """The linear full-state LQR (no cascade) with ``Q = diag(q_phi, 1, q_psi, 1)``, ``R = 1``."""
    return "lqr4_5ms", {"nodes": {"lqr": {"parameters": {"q_phi": q_phi, "q_psi": q_psi}}}}


def families(quick: bool) -> dict[str, dict[str, tuple[str, dict]]]:
    """The three controller families of the comparison, each a set of tunings (the report's 'best' LQR)."""
    candidates = (3, 5) if quick else tuple(range(1, 10))
    weights = ((100.0, 10.0), (10.0, 1.0)) if quick else tuple((a, b) for a in (10.0, 100.0, 1000.0) for b in (1.0, 10.0))
    return {
        "NLC": {f"NLC c{c}": nlc(c) for c in candidates},
        "cascade LQR": {f"cascade LQR c{c}": cascade_lqr(c) for c in candidates},
        "full-state LQR": {f"full-state LQR Q = diag({a:g}, 1, {b:g}, 1)": full_state_lqr(a, b) for a, b in weights},
    }


@dataclass(frozen=True)
class CatchResult:
    """Largest caught velocity (rad/s) of one controller and configuration; ``None`` if none caught."""

    controller: str
    variant: str
    v_max: float | None
    scanned: tuple[tuple[float, bool], ...]
    runs: int


def catch_overrides(v: float, duration: float) -> dict:
    """Overrides that start the plant at the entry state with pendulum velocity ``v``, no touch."""
    return {
        "duration": duration,
        "disturbances": [],
        "nodes": {"plant": {"parameters": {"phi0": ENTRY_PHI, "phid0": float(v), "psi0": 0.0, "psid0": 0.0}}},
    }


def _run(base: str, extra: dict, variant: str, v: float, duration: float) -> tuple[str, dict, str, None]:
    """The :meth:`Runner.run_many` item of one catch run."""
    return base, merge(variant_overrides(variant, base), extra, catch_overrides(v, duration)), f"catch_{base}", None


def scan_all(runner: Runner, members: list[tuple[str, dict]], variant: str, scan: tuple[float, ...], duration: float = 6.0) -> None:
    """Run the coarse scans of every controller in ``members`` at once (in parallel on the runner's
    scheduler) into the runner's cache, before :func:`largest_caught` bisects one after the other."""
    runner.run_many([_run(base, extra, variant, v, duration) for base, extra in members for v in scan])


def caught(runner: Runner, base: str, extra: dict, variant: str, v: float, duration: float) -> bool:
    """Whether the controller of ``base`` (with ``extra``) catches a pendulum entering at ``v``."""
    path, over, label, _ = _run(base, extra, variant, v, duration)
    o = runner.run(path, over, label=label)
    if not o.ok:
        return False
    phi = o.window("plant.phi", duration - 2.0)
    psi = o.window("plant.psi", duration - 2.0)
    return bool(len(phi)) and float(abs(phi).max()) < 0.2 and float(abs(psi).max()) < 0.5


def largest_caught(
    runner: Runner, label: str, member: tuple[str, dict], variant: str, scan: tuple[float, ...], tol: float, duration: float = 6.0
) -> CatchResult:
    """Coarse scan over ``scan`` (rad/s), then bisection to ``tol`` above the largest caught value.

    Parameters
    ----------
    runner : Runner
        Runs and caches the scenarios.
    label : str
        Name of the controller tuning.
    member : (base scenario, overrides)
        The controller, as returned by :func:`nlc`, :func:`cascade_lqr`, :func:`full_state_lqr`.
    variant : str
        Modelling assumption (:data:`pendubot.studies.assumptions.VARIANTS`).
    scan : tuple of float
        Coarse grid of entry velocities (rad/s), increasing.
    tol : float
        Bisection tolerance (rad/s).
    duration : float
        Length of each run (s).
    """
    base, extra = member
    start = runner.runs
    results = tuple((v, caught(runner, base, extra, variant, v, duration)) for v in scan)
    good = [v for v, ok in results if ok]
    if not good:
        return CatchResult(label, variant, None, results, runner.runs - start)
    lo = max(good)
    higher = [v for v, _ in results if v > lo]
    if not higher:
        return CatchResult(label, variant, lo, results, runner.runs - start)
    hi = min(higher)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if caught(runner, base, extra, variant, mid, duration):
            lo = mid
        else:
            hi = mid
    return CatchResult(label, variant, lo, results, runner.runs - start)
