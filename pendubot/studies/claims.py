"""The claims of the report's chapter 6 (and the two of 5.3 and A.2 it rests on), each with a measure and a verdict.

A claim's ``evaluate(ctx, variant)`` runs what the claim needs under one modelling
assumption (:data:`pendubot.studies.assumptions.VARIANTS`) and returns an
:class:`Evaluation`: the measured value in words, the numbers, and a verdict by the rule
stated in the claim's ``metric``. :func:`assess` evaluates under the shipped model and,
unless that reproduces the claim, under each assumption in :data:`FLIP_CANDIDATES` that
applies: the assumptions that change the verdict go into the claim's ``reason``.

A claim whose metric is an amplitude, an RMS, an excursion, a balanced/lost outcome or a
ratio of them is judged over an ensemble of perturbed starts (:func:`judged`): with
stiction and quantisation a limit cycle's amplitude, and whether a marginal run keeps the
arm, depend on the last bits of the arithmetic (docs/testing.md), so one start would give
a verdict that depends on the CPU. Every run of such a claim starts from
``phi0 + k PERTURBATION`` (k = 0 .. n-1, n odd: :data:`STARTS`); each measure is taken per
start, the metric's rule is applied to the measures' medians, and the starts whose own
measures give another verdict make it *borderline*. A rule that orders two measures ("smoother
than", "the smallest") asks the ensemble to resolve the order (:func:`order`: the medians'
distribution-free intervals, :func:`median_interval`, do not overlap) and calls an unresolved
order a tie.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.scenario import load_scenario
from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.controllers.design import candidate_weights, lqr_design
from pendubot_fmu.controllers.mpc import MPC2
from pendubot_fmu.model import TABLE_2_1

from . import metrics as m
from .assumptions import FLIP_CANDIDATES, VARIANTS, applies
from .assumptions import overrides as variant_overrides
from .catch import families, largest_caught, scan_all
from .gains import estimate_from_columns
from .runs import SCENARIO_DIR, Outcome, Runner, merge
from .stability import stability_table

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"

#: Perturbed starts of an ensemble, ``(under the shipped model, under any other assumption)``, by ``quick``.
#: Odd, so that a median is one start's value.
STARTS: dict[bool, tuple[int, int]] = {False: (9, 3), True: (9, 3)}
#: Start ``k`` of an ensemble begins at ``phi0 + k PERTURBATION`` (rad); start 0 is the scenario's own run.
PERTURBATION = 1e-6
#: The recorded columns kept of a perturbed start (k >= 1): all that the ensemble measures read.
ENSEMBLE_COLUMNS = ("plant.psi", "inner.u")


@dataclass
class Evaluation:
    """Outcome of one claim under one assumption.

    ``start_verdicts`` holds the verdict each perturbed start's own measures give (empty for a
    claim that is not judged over an ensemble); the verdict is that of the medians.
    """

    value: str
    numbers: dict
    verdict: str
    detail: str = ""
    start_verdicts: tuple[str, ...] = ()

    @property
    def starts(self) -> int:
        """Perturbed starts the verdict was judged over (0: one run, or no run)."""
        return len(self.start_verdicts)

    @property
    def agreeing(self) -> int:
        """Starts whose own measures give :attr:`verdict`."""
        return sum(v == self.verdict for v in self.start_verdicts)

    @property
    def borderline(self) -> bool:
        """Some starts on their own give another verdict: a threshold lies inside the ensemble's spread."""
        return self.agreeing < self.starts

    @property
    def verdict_text(self) -> str:
        """The verdict, with ``(borderline: a of n starts)`` when it is borderline, ``(a tie of the
        ensemble: ...)`` when no start alone gives it (an order that the medians' intervals leave open)."""
        if self.borderline and not self.agreeing:
            return f"{self.verdict} (a tie of the ensemble: no start alone gives it, {self.starts} starts)"
        if self.borderline:
            return f"{self.verdict} (borderline: {self.agreeing} of {self.starts} starts)"
        return self.verdict


@dataclass
class Context:
    """What the claims share: the runner, the run length and cached sub-studies."""

    runner: Runner
    quick: bool
    duration: float
    cache: dict = field(default_factory=dict)

    def overrides(self, scenario: str, variant: str, extra: dict | None = None) -> dict:
        """The overrides of a run of ``scenario`` for :attr:`duration` under ``variant`` with ``extra``."""
        return merge(variant_overrides(variant, scenario), {"duration": self.duration}, extra or {})

    def run(self, scenario: str, variant: str = "model", extra: dict | None = None) -> Outcome:
        """Run a shipped scenario for :attr:`duration` under ``variant`` with ``extra`` overrides."""
        return self.runner.run(scenario, self.overrides(scenario, variant, extra), label=scenario)

    def run_all(self, runs: list[tuple[str, str, dict | None]]) -> list[Outcome]:
        """:meth:`run` for each ``(scenario, variant, extra)``, in parallel."""
        return self.runner.run_many([(s, self.overrides(s, v, e), s, None) for s, v, e in runs])

    def n_starts(self, variant: str) -> int:
        """Starts of an ensemble under ``variant`` (:data:`STARTS`)."""
        base, other = STARTS[self.quick]
        return base if variant == "model" else other

    def ensemble(self, variant: str, runs: Mapping[str, tuple[str, dict | None]]) -> dict[str, list[Outcome]]:
        """Each named ``(scenario, extra)`` run from :meth:`n_starts` perturbed starts, all in parallel.

        Start ``k`` sets the plant's ``phi0`` to the scenario's ``phi0 + k PERTURBATION``; start 0
        is :meth:`run` itself (the figures and Table 6.1 use it), the others keep only
        :data:`ENSEMBLE_COLUMNS`.
        """
        n = self.n_starts(variant)
        items = []
        for scenario, extra in runs.values():
            phi0 = self.memo(
                ("phi0", scenario), lambda s=scenario: load_scenario(SCENARIO_DIR / f"{s}.toml").nodes["plant"].parameters.get("phi0", 0.0)
            )
            for k in range(n):
                start = {"nodes": {"plant": {"parameters": {"phi0": phi0 + k * PERTURBATION}}}} if k else {}
                items.append(
                    (scenario, self.overrides(scenario, variant, merge(extra or {}, start)), scenario, ENSEMBLE_COLUMNS if k else None)
                )
        outcomes = self.runner.run_many(items)
        return {name: outcomes[i * n : (i + 1) * n] for i, name in enumerate(runs)}

    def memo(self, key, compute: Callable):
        """Compute once per key."""
        if key not in self.cache:
            self.cache[key] = compute()
        return self.cache[key]


def median(values) -> float:
    """The middle value of an odd number of values (``nan`` sorts above ``inf``, as a run with no value)."""
    ordered = sorted((float(v) for v in values), key=lambda x: (math.isnan(x), x))
    return ordered[len(ordered) // 2]


#: Coverage of the interval of a median that an order between two medians must clear (:func:`order`).
MEDIAN_COVERAGE = 0.9


def median_interval(values) -> tuple[float, float]:
    """The distribution-free confidence interval of the median of ``values``: ``(x_(k), x_(n+1-k))``.

    ``k`` is the largest rank whose interval covers the true median with a probability of at
    least :data:`MEDIAN_COVERAGE` (``1 - 2 P(Bin(n, 1/2) <= k - 1)``), and 1 when none does:
    the 2nd and 8th of 9 ordered starts (96 %), the smallest and largest of 3 or 5. One value
    is its own interval. ``nan`` sorts above ``inf``, as in :func:`median`.
    """
    ordered = sorted((float(v) for v in values), key=lambda x: (math.isnan(x), x))
    n = len(ordered)
    k = 1
    for rank in range(1, n // 2 + 1):
        if 1.0 - 2.0 * sum(math.comb(n, i) for i in range(rank)) / 2.0**n >= MEDIAN_COVERAGE:
            k = rank
    return ordered[k - 1], ordered[n - k]


class Medians(dict):
    """The measures' medians (``{measure: float}``, what a :data:`Rule` reads) with each one's
    :func:`median_interval` in ``intervals``; for one start, each value is its own interval."""

    def __init__(self, values: Mapping[str, float], intervals: Mapping[str, tuple[float, float]] | None = None):
        super().__init__(values)
        self.intervals = dict(intervals) if intervals is not None else {k: (v, v) for k, v in values.items()}


def order(x: Medians, a: str, b: str) -> int:
    """-1 when measure ``a`` is resolved below ``b`` (``a``'s interval lies wholly below ``b``'s), 1 when
    above, 0 when the intervals overlap: the ensemble cannot tell the two apart (a tie)."""
    (alo, ahi), (blo, bhi) = x.intervals[a], x.intervals[b]
    return -1 if ahi < blo else (1 if alo > bhi else 0)


@dataclass(frozen=True)
class Spread:
    """A measure over an ensemble: its value (the median, or computed from the medians) and the value per start."""

    value: float
    per_start: tuple[float, ...]

    @property
    def lo(self) -> float:
        """Smallest value of a start (``nan`` if none has one)."""
        finite = [v for v in self.per_start if not math.isnan(v)]
        return min(finite) if finite else math.nan

    @property
    def hi(self) -> float:
        """Largest value of a start (``nan`` if none has one)."""
        finite = [v for v in self.per_start if not math.isnan(v)]
        return max(finite) if finite else math.nan

    @property
    def count(self) -> int:
        """Starts where a yes/no measure (1.0 / 0.0) is yes."""
        return sum(v > 0.5 for v in self.per_start)

    def __format__(self, spec: str) -> str:
        """``value [min, max]`` over the starts (the value alone when every start gives it)."""
        if len(self.per_start) < 2 or all(fmt(v) == fmt(self.value) for v in self.per_start):
            return fmt(self.value)
        return f"{fmt(self.value)} [{fmt(self.lo)}, {fmt(self.hi)}]"

    def as_json(self) -> dict:
        """``{"value", "min", "max", "starts"}`` (``null`` for a lost run's infinite value)."""
        return {"value": self.value, "min": self.lo, "max": self.hi, "starts": list(self.per_start)}


Measure = Callable[[dict[str, Outcome]], dict[str, float]]
Rule = Callable[[Medians], tuple[str, dict[str, float]]]


def judged(
    ctx: Context,
    variant: str,
    runs: Mapping[str, tuple[str, dict | None]],
    measure: Measure,
    rule: Rule,
    text: Callable[[dict[str, Spread], dict[str, list[Outcome]]], str],
    detail: str = "",
) -> Evaluation:
    """A claim judged over the ensemble of perturbed starts of its ``runs`` (:meth:`Context.ensemble`).

    Parameters
    ----------
    ctx : Context
    variant : str
        The modelling assumption.
    runs : dict of str to (str, dict or None)
        The claim's runs by name: shipped scenario and extra overrides.
    measure : callable
        ``measure({name: Outcome of one start})`` -> ``{measure: float}`` (a yes/no measure as 1.0 / 0.0,
        a lost run's amplitude ``inf``).
    rule : callable
        The metric's thresholds: ``rule({measure: float})`` -> ``(verdict, {derived quantity: float})``.
    text : callable
        ``text({measure or derived quantity: Spread}, {name: outcomes})`` -> the value in words.
    detail : str
        Passed to the :class:`Evaluation`.

    Returns
    -------
    Evaluation
        The rule applied to the medians of the measures (its derived quantities, ratios say,
        computed from the medians too), the verdict of each start, and per quantity its
        :meth:`Spread.as_json` in ``numbers``.
    """
    ens = ctx.ensemble(variant, runs)
    n = len(next(iter(ens.values())))
    per_start = [measure({name: outs[k] for name, outs in ens.items()}) for k in range(n)]
    medians = {key: median(p[key] for p in per_start) for key in per_start[0]}
    intervals = {key: median_interval(p[key] for p in per_start) for key in per_start[0]}
    verdict, derived = rule(Medians(medians, intervals))
    judged_starts = [rule(Medians(p)) for p in per_start]
    spreads = {key: Spread(medians[key], tuple(p[key] for p in per_start)) for key in medians}
    spreads.update({key: Spread(value, tuple(d[key] for _, d in judged_starts)) for key, value in derived.items()})
    return Evaluation(text(spreads, ens), {k: s.as_json() for k, s in spreads.items()}, verdict, detail, tuple(v for v, _ in judged_starts))


def ratio(a: float, b: float) -> float:
    """``a / b``; ``inf`` when ``b`` is 0 or not finite (the denominator's run lost control)."""
    return a / b if b > 0 and math.isfinite(b) else math.inf


def yes(x: float) -> bool:
    """A yes/no measure's median (1.0 / 0.0) as a bool."""
    return x > 0.5


def balanced_text(outcomes: list[Outcome], duration: float) -> str:
    """``balanced 60 s`` (every start), or ``balanced 60 s in 3/9 starts, lost control at 8.15-9.20 s``."""
    lost = [o.t_end for o in outcomes if not m.balanced(o, duration)]
    if len(outcomes) == 1:
        return m.describe(outcomes[0], duration)
    if not lost:
        return f"balanced {duration:g} s in {len(outcomes)}/{len(outcomes)} starts"
    at = f"{min(lost):.2f} s" if min(lost) == max(lost) else f"{min(lost):.2f}-{max(lost):.2f} s"
    return f"balanced {duration:g} s in {len(outcomes) - len(lost)}/{len(outcomes)} starts, lost control at {at}"


@dataclass(frozen=True)
class Claim:
    """One claim: where, what it says, how it is measured, what the report gives."""

    id: str
    section: str
    quote: str
    metric: str
    report_value: str
    evaluate: Callable[[Context, str], Evaluation]
    scenarios: tuple[str, ...]
    #: The assumptions tried with ``--quick`` when the claim's runs are costly (default: all quick ones).
    quick_flips: tuple[str, ...] | None = None
    #: Assumptions always evaluated, also when the claim is reproduced (the project's correct controller).
    contrast: tuple[str, ...] = ()


def fmt(x: float, digits: int = 3) -> str:
    """A number for the page (``inf`` as 'lost')."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if math.isinf(x):
        return "lost"
    return f"{x:.{digits}g}"


def cand(c: int) -> dict:
    """Overrides selecting Table 5.6 candidate ``c`` for the outer node."""
    return {"nodes": {"outer": {"parameters": {"candidate": c}}}}


# --- chapter 6 claims --------------------------------------------------------------------------------------------


def c61_equal(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {
            "nlc_excursion": m.touch_excursion(o["nlc"]),
            "mpc1_excursion": m.touch_excursion(o["mpc"]),
            "nlc_balanced": float(m.balanced(o["nlc"], d)),
            "mpc1_balanced": float(m.balanced(o["mpc"], d)),
        }

    def rule(x):
        r = ratio(x["nlc_excursion"], x["mpc1_excursion"])
        both = yes(x["nlc_balanced"]) and yes(x["mpc1_balanced"])
        return (REPRODUCED if both and 2 / 3 <= r <= 1.5 else (PARTLY if both else NOT)), {"ratio": r}

    return judged(
        ctx,
        variant,
        {"nlc": ("fig6_01_nlc_c5_5ms", None), "mpc": ("fig6_02_mpc1_c5_5ms", None)},
        measure,
        rule,
        lambda s, e: (
            f"touch excursion of psi: NLC {s['nlc_excursion']} rad, MPC-1 {s['mpc1_excursion']} rad (ratio "
            f"{s['ratio']}); NLC {balanced_text(e['nlc'], d)}, MPC-1 {balanced_text(e['mpc'], d)}"
        ),
    )


CONTROLLERS_25MS = {"NLC": "fig6_03_nlc_c5_25ms", "MPC-1": "fig6_04_mpc1_c5_25ms", "MPC-2": "fig6_05_mpc2_c5_25ms"}


def c62_similar(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {f"rms_{k}": m.rms_after_touch(o[k], d) for k in CONTROLLERS_25MS}

    def rule(x):
        r = [x[f"rms_{k}"] for k in CONTROLLERS_25MS]
        spread = max(r) / min(r) if all(math.isfinite(v) for v in r) and min(r) > 0 else math.inf
        a, b = x["rms_NLC"], x["rms_MPC-1"]
        two = math.isfinite(a) and math.isfinite(b) and max(a, b) <= 1.5 * min(a, b)
        return (REPRODUCED if spread <= 1.5 else (PARTLY if two else NOT)), {"spread": spread}

    return judged(
        ctx,
        variant,
        {k: (s, None) for k, s in CONTROLLERS_25MS.items()},
        measure,
        rule,
        lambda s, e: (
            "psi RMS after the touch: "
            + ", ".join(f"{k} {s[f'rms_{k}']} rad" for k in CONTROLLERS_25MS)
            + "; "
            + ", ".join(f"{k} {balanced_text(e[k], d)}" for k in CONTROLLERS_25MS)
        ),
    )


def c63_nlc_oscillates(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {
            "nlc_p2p": m.p2p(o["nlc"], d),
            "mpc1_p2p": m.p2p(o["mpc"], d),
            "nlc_hz": m.dominant_frequency(o["nlc"], d),
            "mpc1_hz": m.dominant_frequency(o["mpc"], d),
        }

    def rule(x):
        fn, fm = x["nlc_hz"], x["mpc1_hz"]
        amp = x["nlc_p2p"] > 1.2 * x["mpc1_p2p"]
        freq = (math.isnan(fn) and not math.isnan(fm)) or (not math.isnan(fn) and not math.isnan(fm) and fn >= fm)
        return (REPRODUCED if amp and freq else (PARTLY if amp or freq else NOT)), {}

    return judged(
        ctx,
        variant,
        {"nlc": ("fig6_06_nlc_c5_200ms", None), "mpc": ("fig6_07_mpc1_c5_200ms", None)},
        measure,
        rule,
        lambda s, e: (
            f"psi peak-to-peak over the last 10 s: NLC {s['nlc_p2p']} rad at {s['nlc_hz']} Hz, MPC-1 "
            f"{s['mpc1_p2p']} rad at {s['mpc1_hz']} Hz"
        ),
    )


def c63_mpc2_c5(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {"lost": float(not m.balanced(o["mpc2"], d)), "max_abs_psi": float(np.abs(o["mpc2"].column("plant.psi")).max())}

    def rule(x):
        return (REPRODUCED if yes(x["lost"]) else (PARTLY if x["max_abs_psi"] > 1.0 else NOT)), {}

    return judged(
        ctx,
        variant,
        {"mpc2": ("fig6_08_mpc2_c8_200ms", cand(5))},
        measure,
        rule,
        lambda s, e: f"MPC-2 controller 5 at 0.2 s: {balanced_text(e['mpc2'], d)}, max |psi| {s['max_abs_psi']} rad",
    )


CONTROLLERS_200MS = {
    "NLC c5": ("fig6_06_nlc_c5_200ms", None),
    "MPC-1 c5": ("fig6_07_mpc1_c5_200ms", None),
    "MPC-2 c8": ("fig6_08_mpc2_c8_200ms", None),
}


def c63_disturbance(ctx: Context, variant: str) -> Evaluation:
    def measure(o):
        return {f"excursion_{k}": m.touch_excursion(o[k]) for k in CONTROLLERS_200MS}

    def rule(x):
        worse = [k for k in ("MPC-1 c5", "MPC-2 c8") if x["excursion_NLC c5"] > 1.2 * x[f"excursion_{k}"]]
        return (REPRODUCED if len(worse) == 2 else (PARTLY if worse else NOT)), {}

    return judged(
        ctx,
        variant,
        CONTROLLERS_200MS,
        measure,
        rule,
        lambda s, e: "touch excursion of psi at 0.2 s: " + ", ".join(f"{k} {s[f'excursion_{k}']} rad" for k in CONTROLLERS_200MS),
    )


def c64_nlc_heavy(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {"p2p_400ms": m.p2p(o["slow"], d), "p2p_5ms": m.p2p(o["fast"], d)}

    def rule(x):
        r = ratio(x["p2p_400ms"], x["p2p_5ms"])
        return (REPRODUCED if r >= 3.0 else (PARTLY if r >= 1.5 else NOT)), {"ratio": r}

    return judged(
        ctx,
        variant,
        {"slow": ("fig6_09_nlc_c3_400ms", None), "fast": ("fig6_01_nlc_c5_5ms", None)},
        measure,
        rule,
        lambda s, e: (
            f"psi peak-to-peak over the last 10 s: NLC c3 at 0.4 s {s['p2p_400ms']} rad, NLC c5 at 5 ms "
            f"{s['p2p_5ms']} rad (ratio {s['ratio']})"
        ),
    )


def c64_mpc1_better(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {
            "nlc_excursion": m.touch_excursion(o["nlc"]),
            "mpc1_excursion": m.touch_excursion(o["mpc"]),
            "nlc_rms": m.rms_after_touch(o["nlc"], d),
            "mpc1_rms": m.rms_after_touch(o["mpc"], d),
        }

    def rule(x):
        better = (x["mpc1_excursion"] < x["nlc_excursion"]) + (x["mpc1_rms"] < x["nlc_rms"])
        return (REPRODUCED if better == 2 else (PARTLY if better == 1 else NOT)), {}

    return judged(
        ctx,
        variant,
        {"nlc": ("fig6_09_nlc_c3_400ms", None), "mpc": ("fig6_10_mpc1_c3_400ms", None)},
        measure,
        rule,
        lambda s, e: (
            f"at 0.4 s, controller 3: touch excursion NLC {s['nlc_excursion']} / MPC-1 {s['mpc1_excursion']} "
            f"rad; psi RMS after the touch NLC {s['nlc_rms']} / MPC-1 {s['mpc1_rms']} rad"
        ),
    )


def sweep_candidates(ctx: Context) -> tuple[int, ...]:
    """Table 5.6 candidates swept at 0.6 s: all nine, or every other one with ``--quick``."""
    return (1, 3, 5, 7, 9) if ctx.quick else tuple(range(1, 10))


#: The 0.6 s sweeps: family -> (scenario, extra overrides besides the candidate).
SWEEPS_600MS: dict[str, tuple[str, dict]] = {
    "NLC": ("nlc_c3_600ms", {}),
    "MPC-1": ("fig6_10_mpc1_c3_400ms", {"nodes": {"outer": {"period": 0.6}}}),
    "MPC-2": ("fig6_13_mpc2_c9_600ms", {}),
}


def _sweep_runs(ctx: Context, *families: str) -> dict[str, tuple[str, dict | None]]:
    """The 0.6 s runs of ``families`` for every swept candidate, named ``"<family> c<n>"``."""
    return {f"{f} c{c}": (SWEEPS_600MS[f][0], merge(cand(c), SWEEPS_600MS[f][1])) for f in families for c in sweep_candidates(ctx)}


def _sweep_measure(ctx: Context) -> Measure:
    """Per run of a 0.6 s sweep: ``balanced <name>`` (1.0 / 0.0) and ``p2p <name>`` (inf when lost)."""

    def measure(o):
        out = {}
        for name, run in o.items():
            out[f"balanced {name}"] = float(m.balanced(run, ctx.duration))
            out[f"p2p {name}"] = m.p2p(run, ctx.duration)
        return out

    return measure


def _balanced(x: dict[str, float], family: str, candidates: tuple[int, ...]) -> list[int]:
    return [c for c in candidates if yes(x[f"balanced {family} c{c}"])]


def _per_candidate(s: dict[str, Spread], family: str, candidates: tuple[int, ...]) -> str:
    return ", ".join(f"c{c} {s[f'balanced {family} c{c}'].count}/{len(s[f'balanced {family} c{c}'].per_start)}" for c in candidates)


def c65_no_nlc(ctx: Context, variant: str) -> Evaluation:
    cs = sweep_candidates(ctx)

    def rule(x):
        return (NOT if _balanced(x, "NLC", cs) else REPRODUCED), {}

    return judged(
        ctx,
        variant,
        _sweep_runs(ctx, "NLC"),
        _sweep_measure(ctx),
        rule,
        lambda s, e: (
            f"NLC at 0.6 s, controllers {cs}: balanced {ctx.duration:g} s (median start) with "
            f"{_balanced({k: v.value for k, v in s.items()}, 'NLC', cs) or 'none'}; starts balanced: " + _per_candidate(s, "NLC", cs)
        ),
    )


def c65_mpc1_sometimes(ctx: Context, variant: str) -> Evaluation:
    cs = sweep_candidates(ctx)

    def rule(x):
        stable = _balanced(x, "MPC-1", cs)
        large = [c for c in stable if x[f"p2p MPC-1 c{c}"] >= 0.5]
        return (REPRODUCED if stable and len(large) == len(stable) else (PARTLY if stable else NOT)), {}

    def text(s, e):
        stable = _balanced({k: v.value for k, v in s.items()}, "MPC-1", cs)
        return (
            f"MPC-1 at 0.6 s, controllers {cs}: balanced (median start) with "
            + (", ".join(f"c{c} (psi p2p {s[f'p2p MPC-1 c{c}']} rad)" for c in stable) or "none")
            + "; starts balanced: "
            + _per_candidate(s, "MPC-1", cs)
        )

    return judged(ctx, variant, _sweep_runs(ctx, "MPC-1"), _sweep_measure(ctx), rule, text)


def c65_weights(ctx: Context, variant: str) -> Evaluation:
    cs = sweep_candidates(ctx)

    def rule(x):
        s1, s2 = _balanced(x, "MPC-1", cs), _balanced(x, "MPC-2", cs)
        low1 = bool(s1) and max(s1) <= 4
        high2 = bool(s2) and max(s2) >= 8 and (not s1 or np.mean(s2) > np.mean(s1))
        return (REPRODUCED if low1 and high2 else (PARTLY if low1 or high2 else NOT)), {}

    def text(s, e):
        x = {k: v.value for k, v in s.items()}
        return (
            f"at 0.6 s balanced {ctx.duration:g} s (median start): MPC-1 with {_balanced(x, 'MPC-1', cs) or 'none'}, "
            f"MPC-2 with {_balanced(x, 'MPC-2', cs) or 'none'}; starts balanced: MPC-1 "
            f"{_per_candidate(s, 'MPC-1', cs)}; MPC-2 {_per_candidate(s, 'MPC-2', cs)}"
        )

    return judged(ctx, variant, _sweep_runs(ctx, "MPC-1", "MPC-2"), _sweep_measure(ctx), rule, text)


def c65_mpc2_stable(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration
    runs = {"c8": ("fig6_12_mpc2_c8_600ms", None), "c9": ("fig6_13_mpc2_c9_600ms", None)}

    def measure(o):
        return {f"balanced_{k}": float(m.balanced(o[k], d)) for k in runs} | {f"p2p_{k}": m.p2p(o[k], d) for k in runs}

    def rule(x):
        ok = [k for k in runs if yes(x[f"balanced_{k}"])]
        return (REPRODUCED if len(ok) == 2 else (PARTLY if ok else NOT)), {}

    return judged(
        ctx,
        variant,
        runs,
        measure,
        rule,
        lambda s, e: (
            "MPC-2 at 0.6 s: " + "; ".join(f"{k} {balanced_text(e[k], d)}, psi p2p over the last 10 s {s[f'p2p_{k}']} rad" for k in runs)
        ),
    )


#: Table 6.1: (h_sub, controller number, family, scenario, the report's K-hat).
TABLE_6_1: tuple[tuple[float, int, str, str, tuple[float, float]], ...] = (
    (0.005, 5, "NLC", "fig6_01_nlc_c5_5ms", (3.18, 5.33)),
    (0.005, 5, "MPC-1", "fig6_02_mpc1_c5_5ms", (3.18, 5.11)),
    (0.025, 5, "NLC", "fig6_03_nlc_c5_25ms", (3.65, 3.30)),
    (0.025, 5, "MPC-1", "fig6_04_mpc1_c5_25ms", (3.41, 2.43)),
    (0.025, 5, "MPC-2", "fig6_05_mpc2_c5_25ms", (3.95, 3.55)),
    (0.2, 5, "NLC", "fig6_06_nlc_c5_200ms", (3.70, 2.52)),
    (0.2, 5, "MPC-1", "fig6_07_mpc1_c5_200ms", (3.29, 2.29)),
    (0.2, 8, "MPC-2", "fig6_08_mpc2_c8_200ms", (1.94, 2.73)),
    (0.4, 3, "NLC", "fig6_09_nlc_c3_400ms", (2.49, 1.10)),
    (0.4, 3, "MPC-1", "fig6_10_mpc1_c3_400ms", (1.87, 1.49)),
    (0.4, 8, "MPC-2", "fig6_11_mpc2_c8_400ms", (2.02, 1.77)),
    (0.6, 8, "MPC-2", "fig6_12_mpc2_c8_600ms", (1.58, 1.49)),
    (0.6, 9, "MPC-2", "fig6_13_mpc2_c9_600ms", (2.29, 2.02)),
)
#: The report's N = 5000 samples at 5 ms (6.6).
GAIN_WINDOW = 25.0


def khat(o: Outcome) -> tuple[np.ndarray, float, int]:
    """Eq. 6.2 on the first 25 s (the report's 5000 samples) of a run, from the filtered states."""
    data = {k: v[o.data["time"] < GAIN_WINDOW] for k, v in o.data.items()}
    try:
        est, _, _ = estimate_from_columns(data, o.csv_path, "filter")
    except ValueError:  # a run that fell over at once: no two independent directions
        return np.full(2, math.nan), math.nan, len(data["time"])
    return est.K, est.relative_residual, est.n


def table_6_1(ctx: Context, variant: str) -> list[dict]:
    """Every entry of Table 6.1 recomputed (and, for MPC-2, also with the gradient of J)."""
    full = {"nodes": {"outer": {"parameters": {"gradient": "full"}}}}
    ctx.run_all(
        [(row[3], variant, None) for row in TABLE_6_1]
        + [(row[3], "mpc2_full" if variant == "model" else variant, full) for row in TABLE_6_1 if row[2] == "MPC-2"]
    )
    rows = []
    for h_sub, c, family, scenario, report in TABLE_6_1:
        o = ctx.run(scenario, variant)
        K, resid, n = khat(o)
        design = lqr_design(*candidate_weights(c), TABLE_2_1["g2"], None if h_sub == BASE_STEP else h_sub).K
        row = {
            "h_sub": h_sub,
            "controller": c,
            "family": family,
            "scenario": scenario,
            "report": list(report),
            "project": K.tolist(),
            "relative_residual": resid,
            "samples": n,
            "balanced": m.balanced(o, ctx.duration),
            "design": np.asarray(design).ravel().tolist(),
            "rel_error": float(np.max(np.abs(K - np.array(report)) / np.abs(report))),
        }
        if family == "MPC-2":
            Kf, _, _ = khat(ctx.run(scenario, "mpc2_full" if variant == "model" else variant, full))
            row["project_full_gradient"] = Kf.tolist()
            row["rel_error_full_gradient"] = float(np.max(np.abs(Kf - np.array(report)) / np.abs(report)))
        rows.append(row)
    return rows


def c66_table(ctx: Context, variant: str) -> Evaluation:
    rows = ctx.memo(("table", variant), lambda: table_6_1(ctx, variant))
    close = [r for r in rows if r["rel_error"] <= 0.25]
    near = [r for r in rows if r["rel_error"] <= 0.5]
    verdict = REPRODUCED if len(close) == len(rows) else (PARTLY if len(near) >= len(rows) / 2 else NOT)
    worst = max(rows, key=lambda r: r["rel_error"] if math.isfinite(r["rel_error"]) else math.inf)
    between = [
        r
        for r in rows
        if r["family"] == "MPC-2"
        and min(r["project"][0], r["project_full_gradient"][0]) <= r["report"][0] <= max(r["project"][0], r["project_full_gradient"][0])
    ]
    by_family = {f: [r for r in rows if r["family"] == f] for f in ("NLC", "MPC-1", "MPC-2")}
    detail = (
        "Within 25 % by family: "
        + ", ".join(f"{f} {sum(r['rel_error'] <= 0.25 for r in rs)}/{len(rs)}" for f, rs in by_family.items())
        + f". MPC-2: the report's K1 lies between this project's report-structure K1 and its gradient-of-J K1 in "
        f"{len(between)} of {len(by_family['MPC-2'])} rows, so the report's MPC-2 differs from both structures "
        f"modelled here (its printed loop leaves the sensitivity bookkeeping of the second piece open)."
    )
    return Evaluation(
        f"{len(close)} of {len(rows)} entries within 25 % of the report, {len(near)} within 50 %; "
        f"largest error {fmt(100 * worst['rel_error'])} % ({worst['family']} c{worst['controller']} at "
        f"{worst['h_sub']:g} s: [{worst['project'][0]:.2f} {worst['project'][1]:.2f}] against "
        f"[{worst['report'][0]:.2f} {worst['report'][1]:.2f}])",
        {"within_25pct": len(close), "within_50pct": len(near), "entries": len(rows)},
        verdict,
        detail,
    )


def lambda1_sensitivity_to_p(gradient: str, h_sub: float = 0.2, candidate: int = 8) -> float:
    """Relative change of the applied lambda1 of MPC-2 when P is multiplied by 10 (exact root of its gradient)."""
    base = MPC2(period=h_sub, candidate=candidate, gradient=gradient, solver="exact")
    P = base.P
    scaled = MPC2(
        period=h_sub,
        candidate=candidate,
        gradient=gradient,
        solver="exact",
        terminal="explicit",
        p11=10 * P[0, 0],
        p12=10 * P[0, 1],
        p22=10 * P[1, 1],
    )
    eta = (0.01, -0.02)
    l0, l1 = base.solve(eta)[0][0], scaled.solve(eta)[0][0]
    return abs(l1 - l0) / abs(l0)


def c66_endpoint(ctx: Context, variant: str) -> Evaluation:
    report_sens = lambda1_sensitivity_to_p("report")
    full_sens = lambda1_sensitivity_to_p("full")
    rows = ctx.memo(("table", "model"), lambda: table_6_1(ctx, "model"))
    r = next(r for r in rows if r["family"] == "MPC-2" and r["h_sub"] == 0.2)
    ok_struct = report_sens < 1e-9 < full_sens
    ok_gain = r["rel_error"] < r["rel_error_full_gradient"]
    verdict = REPRODUCED if ok_struct and ok_gain else (PARTLY if ok_struct or ok_gain else NOT)
    return Evaluation(
        f"lambda1 change for P x 10: report's gradient {fmt(100 * report_sens)} %, gradient of J "
        f"{fmt(100 * full_sens)} %; MPC-2 c8 at 0.2 s K-hat [{r['project'][0]:.2f} {r['project'][1]:.2f}] "
        f"(gradient of J: [{r['project_full_gradient'][0]:.2f} {r['project_full_gradient'][1]:.2f}], "
        f"report [1.94 2.73])",
        {"report_sensitivity": report_sens, "full_sensitivity": full_sens},
        verdict,
    )


def c66_ffgain(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration
    runs = {
        "with": ("fig6_08_mpc2_c8_200ms", None),
        "without": ("fig6_08_mpc2_c8_200ms", {"nodes": {"outer": {"parameters": {"ffgain": 1.0}}}}),
    }

    def measure(o):
        return {"rms_with": m.rms_after_touch(o["with"], d), "rms_without": m.rms_after_touch(o["without"], d)}

    def rule(x):
        a, b = x["rms_with"], x["rms_without"]
        return (REPRODUCED if a < b else (PARTLY if math.isfinite(a) and a <= 1.1 * b else NOT)), {}

    def text(s, e):
        ka, kb = khat(e["with"][0])[0], khat(e["without"][0])[0]
        return (
            f"MPC-2 c8 at 0.2 s: psi RMS after the touch {s['rms_with']} rad with ffgain (eq. 5.16), "
            f"{s['rms_without']} rad without; with {balanced_text(e['with'], d)}, without "
            f"{balanced_text(e['without'], d)}; K-hat of the unperturbed start [{ka[0]:.2f} {ka[1]:.2f}] with, "
            f"[{kb[0]:.2f} {kb[1]:.2f}] without"
        )

    return judged(ctx, variant, runs, measure, rule, text)


def c67_nlc_smoother(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {"nlc": m.voltage_roughness(o["nlc"], d), "mpc1": m.voltage_roughness(o["mpc"], d)}

    def rule(x):
        rn, rm = x["nlc"], x["mpc1"]
        smoother = order(x, "nlc", "mpc1") < 0
        return (REPRODUCED if smoother and rm <= 1.2 * rn else (PARTLY if math.isfinite(rn) and abs(rn - rm) <= 0.2 * rm else NOT)), {}

    return judged(
        ctx,
        variant,
        {"nlc": ("fig6_01_nlc_c5_5ms", None), "mpc": ("fig6_02_mpc1_c5_5ms", None)},
        measure,
        rule,
        lambda s, e: f"RMS of the 5 ms voltage increments: NLC {s['nlc']} V, MPC-1 {s['mpc1']} V",
    )


def c67_delay(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration
    runs = {
        "nlc": ("fig6_06_nlc_c5_200ms", None),
        "nlc0": ("fig6_06_nlc_c5_200ms", {"nodes": {"outer": {"delay": 0}}}),
        "mpc": ("fig6_07_mpc1_c5_200ms", None),
    }

    def measure(o):
        return {"nlc_delay": m.p2p(o["nlc"], d), "nlc_no_delay": m.p2p(o["nlc0"], d), "mpc1": m.p2p(o["mpc"], d)}

    def rule(x):
        a, a0, am = x["nlc_delay"], x["nlc_no_delay"], x["mpc1"]
        destab = a > 1.5 * a0
        return (REPRODUCED if destab and am < a else (PARTLY if destab or am < a else NOT)), {}

    return judged(
        ctx,
        variant,
        runs,
        measure,
        rule,
        lambda s, e: (
            f"psi peak-to-peak at 0.2 s: NLC with the one-period delay {s['nlc_delay']} rad, without {s['nlc_no_delay']} "
            f"rad; MPC-1 (step-0 prediction) {s['mpc1']} rad"
        ),
    )


def c67_mpc2_5ms(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration
    runs = {
        "mpc2": (
            "fig6_08_mpc2_c8_200ms",
            merge(cand(5), {"nodes": {"outer": {"period": BASE_STEP, "delay": 0, "parameters": {"ffgain": 1.0}}}}),
        ),
        "mpc1": ("fig6_02_mpc1_c5_5ms", None),
    }

    def measure(o):
        return {"mpc2_rms": m.rms(o["mpc2"], d), "mpc1_rms": m.rms(o["mpc1"], d)}

    def rule(x):
        r = x["mpc2_rms"] / x["mpc1_rms"] if x["mpc1_rms"] > 0 else math.inf
        return (REPRODUCED if r > 1.5 else (PARTLY if r > 1.2 else NOT)), {"ratio": r}

    return judged(
        ctx,
        variant,
        runs,
        measure,
        rule,
        lambda s, e: (
            f"at 5 ms, controller 5: MPC-2 {balanced_text(e['mpc2'], d)}, psi RMS {s['mpc2_rms']} rad; MPC-1 "
            f"{balanced_text(e['mpc1'], d)}, psi RMS {s['mpc1_rms']} rad (ratio {s['ratio']})"
        ),
    )


def c67_mpc2_long(ctx: Context, variant: str) -> Evaluation:
    cs = sweep_candidates(ctx)
    families = tuple(SWEEPS_600MS)

    def rule(x):
        # each family's best: its candidate with the smallest median
        keys = {f: min((f"p2p {f} c{c}" for c in cs), key=lambda k: x[k]) for f in families}
        others = [order(x, keys["MPC-2"], keys[f]) for f in families if f != "MPC-2"]
        if not math.isfinite(x[keys["MPC-2"]]) or max(others) > 0:
            verdict = NOT
        else:
            verdict = REPRODUCED if max(others) < 0 else PARTLY
        return verdict, {f"best_{f}": x[k] for f, k in keys.items()}

    return judged(
        ctx,
        variant,
        _sweep_runs(ctx, *families),
        _sweep_measure(ctx),
        rule,
        lambda s, e: (
            f"at 0.6 s, smallest psi peak-to-peak over the last 10 s among controllers {cs} (median start): "
            + ", ".join(f"{f} {s[f'best_{f}']} rad" for f in families)
        ),
    )


def c67_mpc1_equal_nlc(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration

    def measure(o):
        return {"nlc_rms": m.rms(o["nlc"], d), "mpc1_rms": m.rms(o["mpc"], d)}

    def rule(x):
        r = x["mpc1_rms"] / x["nlc_rms"] if x["nlc_rms"] > 0 else math.inf
        return (REPRODUCED if 0.8 <= r <= 1.25 else (PARTLY if 2 / 3 <= r <= 1.5 else NOT)), {"ratio": r}

    def text(s, e):
        kn, km = khat(e["nlc"][0])[0], khat(e["mpc"][0])[0]
        return (
            f"psi RMS over the run: NLC {s['nlc_rms']} rad, MPC-1 {s['mpc1_rms']} rad (ratio {s['ratio']}); "
            f"K-hat of the unperturbed start NLC [{kn[0]:.2f} {kn[1]:.2f}], MPC-1 [{km[0]:.2f} {km[1]:.2f}]"
        )

    return judged(ctx, variant, {"nlc": ("fig6_01_nlc_c5_5ms", None), "mpc": ("fig6_02_mpc1_c5_5ms", None)}, measure, rule, text)


def compute_times(ctx: Context) -> list[dict]:
    """Per-call times of ``benchmarks/mpc_solve.py`` (run as a script, ``--json``)."""
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "mpc_solve.py"
    if not script.exists():
        raise FileNotFoundError(f"{script}: the benchmark is not in this installation")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "times.json"
        subprocess.run([sys.executable, str(script), "--json", str(out)], check=True, capture_output=True, timeout=600)
        return json.loads(out.read_text())


#: The report's compute times per control signal (6.7), microseconds, against the benchmark's rows.
REPORT_TIMES = (
    ("NLC", 150.0, "NLC (5 ms)"),
    ("MPC-1", 500.0, "MPC-1 (5 ms, T = 5 ms, 20 it)"),
    ("MPC-2", 30000.0, "MPC-2 as in the report (25 ms, gradient = report)"),
)


def c67_compute(ctx: Context, variant: str) -> Evaluation:
    rows = {r["name"]: r for r in ctx.memo("compute", lambda: compute_times(ctx))}
    ours = [rows[name]["p50_us"] for _, _, name in REPORT_TIMES]
    worst = [rows[name]["p99_us"] for _, _, name in REPORT_TIMES]
    order = ours[0] < ours[1] < ours[2]
    verdict = PARTLY if order else NOT
    return Evaluation(
        "p50 / p99 per call: " + ", ".join(f"{label} {fmt(a)} / {fmt(b)} us" for (label, _, _), a, b in zip(REPORT_TIMES, ours, worst)),
        {"p50_us": ours, "p99_us": worst},
        verdict,
        "The ordering NLC < MPC-1 < MPC-2 is the claim's substance; the absolute times are of a 2003 "
        "Macintosh running C and cannot be compared with this machine's Python.",
    )


def catch_table(ctx: Context, variant: str) -> dict:
    """Largest caught velocity per controller tuning (see :mod:`pendubot.studies.catch`)."""
    scan = tuple(float(v) for v in np.arange(0.0, 12.01, 1.5 if ctx.quick else 0.5))
    tol = 0.1 if ctx.quick else 0.02
    out = {}
    scan_all(ctx.runner, [member for members in families(ctx.quick).values() for member in members.values()], variant, scan)
    for family, members in families(ctx.quick).items():
        out[family] = {label: largest_caught(ctx.runner, label, member, variant, scan, tol).v_max for label, member in members.items()}
    return out


def c67_catch(ctx: Context, variant: str) -> Evaluation:
    table = ctx.memo(("catch", variant), lambda: catch_table(ctx, variant))
    best = {f: max((v for v in members.values() if v is not None), default=None) for f, members in table.items()}
    nlc = best["NLC"]
    linear = [best["cascade LQR"], best["full-state LQR"]]
    beats = nlc is not None and all(v is None or nlc > v for v in linear)
    verdict = REPRODUCED if beats else (PARTLY if nlc is not None and any(v is None or nlc > v for v in linear) else NOT)
    return Evaluation(
        "largest entry velocity caught (best tuning): "
        + ", ".join(f"{f} {fmt(v) if v is not None else 'none'} rad/s" for f, v in best.items()),
        {"best": best, "table": table},
        verdict,
    )


def c53_drop_phid(ctx: Context, variant: str) -> Evaluation:
    table = ctx.memo("stability", stability_table)
    row = next(r for r in table if r["eps"] == 0.05 and r["candidate"] == 5)
    unstable = [f"c{r['candidate']}" for r in table if r["eps"] == 0.05 and r["max_re_drop"] > 0]
    unstable_01 = [f"c{r['candidate']}" for r in table if r["eps"] == 0.1 and r["max_re_drop"] > 0]

    def measure(o):
        return {"balanced": float(m.balanced(o["drop"], ctx.duration))}

    def rule(x):
        return (NOT if row["max_re_drop"] > 0 or not yes(x["balanced"]) else REPRODUCED), {}

    evaluation = judged(
        ctx,
        variant,
        {"drop": ("fig6_01_nlc_c5_5ms", {"nodes": {"outer": {"parameters": {"drop_phid": True}}}})},
        measure,
        rule,
        lambda s, e: (
            f"linearised cascade, eps = 0.05, controller 5: largest real part {fmt(row['max_re_full'])} 1/s with J2 phid, "
            f"{fmt(row['max_re_drop'])} 1/s without ({fmt(row['drop_oscillation_hz'])} Hz); unstable without it at "
            f"eps = 0.05 for {', '.join(unstable) or 'none'}, at eps = 0.1 for {', '.join(unstable_01) or 'none'}; "
            f"Fig. 6.1's run without it {balanced_text(e['drop'], ctx.duration)}"
        ),
    )
    evaluation.numbers.update(
        {"max_re_full": row["max_re_full"], "max_re_drop": row["max_re_drop"], "unstable_eps005": unstable, "unstable_eps01": unstable_01}
    )
    return evaluation


def ca2_nlmpc(ctx: Context, variant: str) -> Evaluation:
    d = ctx.duration
    pairs = {"0.4 s": ("figA_1_nlmpc_c8_400ms", "fig6_11_mpc2_c8_400ms"), "0.6 s": ("figA_2_nlmpc_c8_600ms", "fig6_12_mpc2_c8_600ms")}
    runs = {f"{kind} {k}": (s, None) for k, p in pairs.items() for kind, s in zip(("nl", "lin"), p)}

    def measure(o):
        return {f"rms {name}": m.rms_after_touch(run, d) for name, run in o.items()}

    def rule(x):
        ratios = {}
        for k in pairs:
            a, b = x[f"rms nl {k}"], x[f"rms lin {k}"]
            ratios[f"ratio {k}"] = a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else (1.0 if a == b else math.inf)
        good = [k for k, r in ratios.items() if 2 / 3 <= r <= 1.5]
        return (REPRODUCED if len(good) == 2 else (PARTLY if good else NOT)), ratios

    return judged(
        ctx,
        variant,
        runs,
        measure,
        rule,
        lambda s, e: (
            "psi RMS after the touch, nonlinear MPC / MPC-2 (controller 8): "
            + ", ".join(
                f"{k} {s[f'ratio {k}']} ({s[f'rms nl {k}']} / {s[f'rms lin {k}']} rad; {balanced_text(e[f'nl {k}'], d)} / "
                f"{balanced_text(e[f'lin {k}'], d)})"
                for k in pairs
            )
        ),
    )


CLAIMS: tuple[Claim, ...] = (
    Claim(
        "c6.1-equal",
        "6.1",
        "Here we can see that the controllers perform almost equally good with very good disturbance rejection and good recovery.",
        "NLC c5 and MPC-1 c5 at 5 ms: both balanced; excursion of |psi| in the 5 s after the touch (minus the 5 s "
        "before). Reproduced: both balanced and excursion ratio in [2/3, 3/2]; partly: both balanced.",
        "Figs. 6.1, 6.2: equal",
        c61_equal,
        ("fig6_01_nlc_c5_5ms", "fig6_02_mpc1_c5_5ms"),
    ),
    Claim(
        "c6.2-similar",
        "6.2",
        "Once again the controllers seem to work similar. The extra time to solve the the "
        "optimization doesn't seem to do any significant difference.",
        "NLC, MPC-1, MPC-2 (report's gradient), c5 at 25 ms: psi RMS after the touch. Reproduced: all within a factor "
        "1.5; partly: NLC and MPC-1 within 1.5.",
        "Figs. 6.3-6.5: similar",
        c62_similar,
        ("fig6_03_nlc_c5_25ms", "fig6_04_mpc1_c5_25ms", "fig6_05_mpc2_c5_25ms"),
    ),
    Claim(
        "c6.3-nlc-oscillates",
        "6.3",
        "The results show that NLC produces oscillations with higher frequency and amplitude than MPC-1.",
        "c5 at 0.2 s: psi peak-to-peak and dominant frequency over the last 10 s / 20 s. Reproduced: NLC amplitude > 1.2 "
        "x MPC-1 and frequency >= MPC-1's; partly: one of the two.",
        "Figs. 6.6, 6.7: NLC higher amplitude and frequency",
        c63_nlc_oscillates,
        ("fig6_06_nlc_c5_200ms", "fig6_07_mpc1_c5_200ms"),
    ),
    Claim(
        "c6.3-mpc2-c5",
        "6.3",
        "Controller 5 from table 5.6 was never used for the MPC-2 due to it was to slow, the "
        "arm reached the singularity area and was therefore not controllable.",
        "MPC-2 (report's gradient) c5 at 0.2 s. Reproduced: it loses control (|psi| > pi/2); partly: max |psi| > 1 rad.",
        "loses control",
        c63_mpc2_c5,
        ("fig6_08_mpc2_c8_200ms",),
    ),
    Claim(
        "c6.3-disturbance",
        "6.3",
        "The disturbance rejection and recovery was bad for the NLC which was already "
        "suffering from heavy oscillations. However the MPCs could still deal with some disturbance quite good.",
        "0.2 s: touch excursion of |psi| of NLC c5, MPC-1 c5, MPC-2 c8. Reproduced: the NLC's is larger than both MPCs' "
        "(by more than 1.2 x, as for 6.3's amplitudes); partly: than one.",
        "NLC worst",
        c63_disturbance,
        ("fig6_06_nlc_c5_200ms", "fig6_07_mpc1_c5_200ms", "fig6_08_mpc2_c8_200ms"),
    ),
    Claim(
        "c6.4-nlc-heavy",
        "6.4",
        "As perhaps expected from the previous results using h_sub = 0.2 the NLC-controlled system oscillated heavily.",
        "psi peak-to-peak over the last 10 s of NLC c3 at 0.4 s over that of NLC c5 at 5 ms. Reproduced: >= 3; partly: >= 1.5.",
        "Fig. 6.9: heavy oscillation",
        c64_nlc_heavy,
        ("fig6_09_nlc_c3_400ms",),
    ),
    Claim(
        "c6.4-mpc1-better",
        "6.4",
        "MPC-1 showed compared to the NLC better disturbance rejection and recovery "
        "abilities even though it's clear that long sub-sampling periods decreases this ability.",
        "c3 at 0.4 s: touch excursion and psi RMS after the touch. Reproduced: MPC-1 lower in both; partly: in one.",
        "Figs. 6.9, 6.10: MPC-1 better",
        c64_mpc1_better,
        ("fig6_09_nlc_c3_400ms", "fig6_10_mpc1_c3_400ms"),
    ),
    Claim(
        "c6.5-no-nlc",
        "6.5",
        "Having increased the sub-sampling period even further a stable NLC was simply not found.",
        "NLC at 0.6 s with controllers 1-9 (result applied at the next sub-sample). Reproduced: none balances the whole run.",
        "no stable NLC at 0.6 s",
        c65_no_nlc,
        ("nlc_c3_600ms",),
    ),
    Claim(
        "c6.5-mpc1-sometimes",
        "6.5",
        "A sometime stable MPC-1 was found but the oscillations were of that magnitude that it can basically be considered as unstable.",
        "MPC-1 at 0.6 s, controllers 1-9. Reproduced: some balance, all of them with psi peak-to-peak >= 0.5 rad; partly: some balance.",
        "sometimes stable, heavy oscillation",
        c65_mpc1_sometimes,
        ("fig6_10_mpc1_c3_400ms",),
    ),
    Claim(
        "c6.5-weights",
        "6.5",
        "MPC-1 only worked when choosing lower than before weighting matrix, MPC-2 seems to "
        "work better when augmenting the weighting matrix.",
        "0.6 s, controllers 1-9: which balance. Reproduced: MPC-1 only with c <= 4 and MPC-2 with some c >= 8 (and a "
        "higher mean c than MPC-1); partly: one of the two.",
        "MPC-1 low weights, MPC-2 high weights",
        c65_weights,
        ("fig6_10_mpc1_c3_400ms", "fig6_13_mpc2_c9_600ms"),
    ),
    Claim(
        "c6.5-mpc2-stable",
        "6.5",
        "using MPC-2 which has a two dimensional lambda seems still be stable for long sampling periods as 0.6 seconds.",
        "MPC-2 (report's gradient) c8 and c9 at 0.6 s: balanced the whole run (60 s; 30 s with --quick). Reproduced: both; partly: one.",
        "Figs. 6.12, 6.13: stable",
        c65_mpc2_stable,
        ("fig6_12_mpc2_c8_600ms", "fig6_13_mpc2_c9_600ms"),
        contrast=("mpc2_full",),
    ),
    Claim(
        "c6.6-table",
        "6.6",
        "Estimate feedback gains when not sub-sampling, Table 6.1",
        "Eq. 6.2 on the first 25 s (5000 samples, filtered states) of each figure's run, every entry of Table 6.1. "
        "Reproduced: all within 25 % (largest relative error of the two gains); partly: half within 50 %.",
        "Table 6.1 (13 entries)",
        c66_table,
        tuple(row[3] for row in TABLE_6_1),
        quick_flips=("ideal", "filter_20hz", "no_delay"),
    ),
    Claim(
        "c6.6-endpoint",
        "6.6",
        "This suggest that using Quasi-Newton in a way as it is done in MPC-2 is not completely "
        "valid due to the missing endpoint penalization, it's not really missing but rather never affected by the "
        "input we are using.",
        "Change of MPC-2's applied lambda1 when P is multiplied by 10, report's gradient vs the gradient of J; and "
        "whether the report's structure brings K-hat (c8, 0.2 s) closer to the report's [1.94 2.73]. Reproduced: both.",
        "lambda1 independent of P; K-hat [1.94 2.73]",
        c66_endpoint,
        ("fig6_08_mpc2_c8_200ms",),
    ),
    Claim(
        "c6.6-ffgain",
        "6.6",
        "The feedforward gain can therefore also be used as a mean of compensation for not penalizing the endpoint in MPC-2.",
        "MPC-2 (report's gradient) c8 at 0.2 s with the ffgain of eq. 5.16 against ffgain = 1: psi RMS after the touch. "
        "Reproduced: lower with the ffgain; partly: within 10 %.",
        "ffgain compensates",
        c66_ffgain,
        ("fig6_08_mpc2_c8_200ms",),
    ),
    Claim(
        "c6.7-nlc-smoother",
        "6.7",
        "Firstly even though it isn't totally clear in the plots but the NLC works "
        "smoother for short sub-sampling periods than the MPC-1s. this difference is so small that it is almost "
        "negligible.",
        "5 ms, c5: RMS of the 5 ms increments of the motor voltage. Reproduced: NLC below MPC-1, resolved by the ensemble (the "
        "intervals of the two medians, of >= 90 % coverage, do not overlap), and MPC-1 <= 1.2 x NLC; partly: within 20 % either way.",
        "NLC slightly smoother",
        c67_nlc_smoother,
        ("fig6_01_nlc_c5_5ms", "fig6_02_mpc1_c5_5ms"),
    ),
    Claim(
        "c6.7-delay",
        "6.7",
        "But for longer sub-sampling periods the delay is acting destabilizing yielding "
        "oscillations for the NLC while the MPC-1 seemingly still performed quite well even for longer sub-sampling "
        "periods.",
        "c5 at 0.2 s: psi peak-to-peak of the NLC with and without the one-period computation delay, and of MPC-1. "
        "Reproduced: the delay raises the NLC's by > 1.5x and MPC-1's is below the delayed NLC's; partly: one.",
        "delay destabilises the NLC",
        c67_delay,
        ("fig6_06_nlc_c5_200ms", "fig6_07_mpc1_c5_200ms"),
    ),
    Claim(
        "c6.7-mpc2-5ms",
        "6.7",
        "MPC-2 is not able to work good with no sub-sampling",
        "c5 at 5 ms, T = 2 h_sub, no ffgain: psi RMS of MPC-2 (report's gradient; a lost run counts as infinite) over "
        "MPC-1's. Reproduced: > 1.5; partly: > 1.2.",
        "MPC-2 poor at 5 ms",
        c67_mpc2_5ms,
        ("fig6_08_mpc2_c8_200ms", "fig6_02_mpc1_c5_5ms"),
        contrast=("mpc2_full",),
    ),
    Claim(
        "c6.7-mpc2-long",
        "6.7",
        "but shows the best performance for long sub-sampling periods.",
        "0.6 s, controllers 1-9 each: the smallest psi peak-to-peak over the last 10 s of NLC, MPC-1, MPC-2. "
        "Reproduced: MPC-2's is the smallest, resolved by the ensemble (its median's interval of >= 90 % coverage lies "
        "below the others'); partly: it ties for the smallest (the intervals overlap).",
        "MPC-2 best at 0.6 s",
        c67_mpc2_long,
        ("nlc_c3_600ms", "fig6_10_mpc1_c3_400ms", "fig6_13_mpc2_c9_600ms"),
    ),
    Claim(
        "c6.7-mpc1-equal-nlc",
        "6.7",
        "An impressive result is that the MPC-1 performs equally good as the NLC when not sub-sampling.",
        "5 ms, c5: psi RMS over the run, MPC-1 over NLC. Reproduced: in [0.8, 1.25]; partly: in [2/3, 1.5].",
        "equal",
        c67_mpc1_equal_nlc,
        ("fig6_01_nlc_c5_5ms", "fig6_02_mpc1_c5_5ms"),
    ),
    Claim(
        "c6.7-compute",
        "6.7",
        "when the NLC is used, it takes approximately 150 us to get a control signal, while "
        "compared the MPC-2 which have to optimize, it took up to 30000 us to compute an input signal. MPC-1 showed "
        "impressive speeds when optimizing, it took approximately 500 us",
        "p50 per call from benchmarks/mpc_solve.py on the states of nlc_5ms. Partly: the ordering NLC < MPC-1 < MPC-2 "
        "holds (absolute times are not comparable across 20 years of hardware).",
        "150 / 500 / 30 000 us",
        c67_compute,
        (),
    ),
    Claim(
        "c6.7-catch",
        "6.7",
        "The 'best' LQR managed to catch the pendulum at phid = 4.9 (rad/s), the NLC could catch the pendulum at phid = 6.2 (rad/s).",
        "Largest entry velocity caught (catch study: entry at the edge of event 6's zone, bisection) of the NLC, the "
        "cascade with a linear LQR outer loop and the full-state LQR, each at its best tuning. Reproduced: the NLC's "
        "is larger than both linear controllers'.",
        "LQR 4.9 rad/s, NLC 6.2 rad/s",
        c67_catch,
        ("fig6_01_nlc_c5_5ms", "lqr4_5ms"),
    ),
    Claim(
        "c5.3-drop-phid",
        "5.3",
        "In the actual implementation the underlined part was neglected because of phid's "
        "sensitivity to noise. Neglecting this part yielded a smother control signal without loss in performance.",
        "Eigenvalues of the linearised continuous cascade (NLC c5, eps = 0.05) with and without J2 phid in eta2, and "
        "Fig. 6.1's run without it. Reproduced: stable without it.",
        "no loss in performance",
        c53_drop_phid,
        ("fig6_01_nlc_c5_5ms",),
    ),
    Claim(
        "cA.2-nlmpc",
        "A.2",
        "As figure A.1 and A.2 suggests, that the non-linear MPC (nlMPC) have equivalent "
        "performance as the linear MPC-2 (MPC-2), just as expected.",
        "c8 at 0.4 s and 0.6 s: psi RMS after the touch, nonlinear MPC over MPC-2 (report's gradient). Reproduced: both "
        "in [2/3, 3/2]; partly: one.",
        "Figs. A.1, A.2: equivalent",
        ca2_nlmpc,
        ("figA_1_nlmpc_c8_400ms", "figA_2_nlmpc_c8_600ms", "fig6_11_mpc2_c8_400ms", "fig6_12_mpc2_c8_600ms"),
        quick_flips=("ideal", "mpc2_full", "light_touch"),
    ),
)

#: Why a claim can come out differently here, beyond the variants: set by analysis, printed in the reason.
NOTES: dict[str, str] = {
    "c5.3-drop-phid": "The report is wrong here: without J2 phid the outer law feeds the pendulum velocity back "
    "positively through the fast inner loop (yref gains +K2 J2 phid, so the inner damping 2/eps "
    "loses K2 J2/eps^2), which at eps = 0.05 destroys the inner loop for K2 >= about 5.3 (Table 5.6 "
    "candidates 5-9 and the [-1, -1.5] placement); the C code's gains were for eps = 0.1, where it is "
    "stable up to candidate 6. Fig. 6.1 (eps = 0.05, controller 5) cannot have run eq. 5.3 as written.",
    "c6.7-compute": "Absolute times measure hardware and language, not the algorithms.",
}


@dataclass
class Assessment:
    """A claim with its evaluation under the model and the flip search."""

    claim: Claim
    base: Evaluation
    flips: list[tuple[str, Evaluation]]

    @property
    def reason(self) -> str:
        """Why the verdict is what it is: the measured detail, the assumptions that change it, notes."""
        parts = [self.base.detail] if self.base.detail else []
        base = self.base
        if base.starts:
            others = {e.starts for _, e in self.flips} - {base.starts}
            parts.append(
                f"Judged on the medians of the measures over {base.starts} perturbed starts (phi0 + k "
                f"{PERTURBATION:g} rad, k = 0 .. {base.starts - 1}"
                + (f"; {', '.join(map(str, sorted(others)))} under the other assumptions" if others else "")
                + "); a value is shown as median [min, max] over the starts."
            )
        if base.borderline:
            tally = {v: base.start_verdicts.count(v) for v in (REPRODUCED, PARTLY, NOT) if v in base.start_verdicts}
            parts.append(
                "Borderline: a threshold of the metric lies inside the ensemble's spread; on their own the "
                "starts give " + ", ".join(f"{v} in {k}" for v, k in tally.items()) + "."
            )
        if base.verdict == REPRODUCED:
            parts.insert(0, "The value measured under the shipped model meets the metric's rule for 'reproduced'.")
            parts.extend(f"With {VARIANTS[v]}: {e.verdict_text} ({e.value})." for v, e in self.flips)
        else:
            changed = [(v, e) for v, e in self.flips if e.verdict != self.base.verdict]
            if changed:
                parts.append(
                    "Assumptions that change the verdict: "
                    + "; ".join(f"{VARIANTS[v]} -> {e.verdict_text} ({e.value})" for v, e in changed)
                    + "."
                )
                parts.append(
                    "Shown by the runs of "
                    + ", ".join(f"cosim/scenarios/{s}.toml" for s in self.claim.scenarios)
                    + " with the overrides of pendubot.studies.assumptions.overrides("
                    + ", ".join(repr(v) for v, _ in changed)
                    + ", scenario)."
                )
            elif self.flips:
                parts.append("No single assumption among " + ", ".join(v for v, _ in self.flips) + " changes the verdict.")
        if self.claim.id in NOTES:
            parts.append(NOTES[self.claim.id])
        return " ".join(parts)

    def as_json(self) -> dict:
        """The claims.json object."""
        c = self.claim
        return {
            "id": c.id,
            "section": c.section,
            "quote": c.quote,
            "metric": c.metric,
            "report_value": c.report_value,
            "project_value": self.base.value,
            "verdict": self.base.verdict,
            "reason": self.reason,
            **_ensemble_json(self.base),
            "numbers": jsonable(self.base.numbers),
            "variants": {v: {"verdict": e.verdict, "value": e.value, **_ensemble_json(e)} for v, e in self.flips},
        }


def _ensemble_json(e: Evaluation) -> dict:
    """The ensemble's part of a claims.json object: starts, their verdicts, borderline."""
    return {
        "verdict_text": e.verdict_text,
        "starts": e.starts,
        "start_verdicts": list(e.start_verdicts),
        "agreeing_starts": e.agreeing,
        "borderline": e.borderline,
    }


def jsonable(x):
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    return x


#: The assumptions tried with ``--quick`` (the two single ones are covered by ``ideal``).
QUICK_FLIP_CANDIDATES = tuple(v for v in FLIP_CANDIDATES if v not in ("no_friction", "no_quantisation"))


def assess(ctx: Context, claim: Claim, flip_candidates=None) -> Assessment:
    """Evaluate ``claim`` under the model and, unless reproduced, under each applicable assumption
    (default: :data:`FLIP_CANDIDATES`, :data:`QUICK_FLIP_CANDIDATES` in a quick study)."""
    if flip_candidates is None:
        flip_candidates = (claim.quick_flips or QUICK_FLIP_CANDIDATES) if ctx.quick else FLIP_CANDIDATES
    base = claim.evaluate(ctx, "model")
    flips = [(variant, claim.evaluate(ctx, variant)) for variant in claim.contrast]
    if base.verdict != REPRODUCED and claim.scenarios:
        for variant in (v for v in flip_candidates if v not in claim.contrast):
            if any(applies(variant, s) for s in claim.scenarios):
                flips.append((variant, claim.evaluate(ctx, variant)))
    return Assessment(claim, base, flips)
