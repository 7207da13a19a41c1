"""The claims of the report's chapter 6 (and the two of 5.3 and A.2 it rests on), each with a measure and a verdict.

A claim's ``evaluate(ctx, variant)`` runs what the claim needs under one modelling
assumption (:data:`pendubot.studies.assumptions.VARIANTS`) and returns an
:class:`Evaluation`: the measured value in words, the numbers, and a verdict by the rule
stated in the claim's ``metric``. :func:`assess` evaluates under the shipped model and,
unless that reproduces the claim, under each assumption in :data:`FLIP_CANDIDATES` that
applies: the assumptions that change the verdict go into the claim's ``reason``.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable

import numpy as np

from cosim.scenario import load_scenario
from pendubot_fmu.blocks import BASE_STEP
from pendubot_fmu.controllers.design import candidate_weights, lqr_design
from pendubot_fmu.controllers.mpc import MPC2
from pendubot_fmu.model import TABLE_2_1

from . import metrics as m
from .assumptions import FLIP_CANDIDATES, VARIANTS, applies
from .assumptions import overrides as variant_overrides
from .catch import families, largest_caught
from .gains import estimate_from_columns
from .runs import SCENARIO_DIR, Outcome, Runner, merge
from .stability import stability_table


REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"


@dataclass
class Evaluation:
    """Outcome of one claim under one assumption."""

    value: str
    numbers: dict
    verdict: str
    detail: str = ""


@dataclass
class Context:
    """What the claims share: the runner, the run length and cached sub-studies."""

    runner: Runner
    quick: bool
    duration: float
    cache: dict = field(default_factory=dict)

    def run(self, scenario: str, variant: str = "model", extra: dict | None = None) -> Outcome:
        """Run a shipped scenario for :attr:`duration` under ``variant`` with ``extra`` overrides."""
        over = merge(variant_overrides(variant, scenario), {"duration": self.duration}, extra or {})
        return self.runner.run(scenario, over, label=scenario)

    def starts(self, scenario: str, variant: str = "model", extra: dict | None = None) -> list[Outcome]:
        """The run from the perturbed starts ``phi0 + k 1e-7 rad``, ``k = 0 .. n-1`` (n = 8, 4 with ``--quick``).

        With stiction and quantisation a limit cycle's amplitude depends on the last bits of a run
        (docs/testing.md); a claim about stability is judged on this ensemble, not on one start.
        """
        phi0 = self.memo(("phi0", scenario), lambda: load_scenario(
            SCENARIO_DIR / f"{scenario}.toml").nodes["plant"].parameters.get("phi0", 0.0))
        return [self.run(scenario, variant, merge(extra or {}, {"nodes": {"plant": {"parameters": {
            "phi0": phi0 + k * 1e-7}}}})) for k in range(4 if self.quick else 8)]

    def memo(self, key, compute: Callable):
        """Compute once per key."""
        if key not in self.cache:
            self.cache[key] = compute()
        return self.cache[key]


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
    nlc, mpc = ctx.run("fig6_01_nlc_c5_5ms", variant), ctx.run("fig6_02_mpc1_c5_5ms", variant)
    en, em = m.touch_excursion(nlc), m.touch_excursion(mpc)
    ratio = en / em if em > 0 and math.isfinite(em) else math.inf
    both = m.balanced(nlc, ctx.duration) and m.balanced(mpc, ctx.duration)
    verdict = REPRODUCED if both and 2 / 3 <= ratio <= 1.5 else (PARTLY if both else NOT)
    return Evaluation(f"touch excursion of psi: NLC {fmt(en)} rad, MPC-1 {fmt(em)} rad (ratio {fmt(ratio)}); "
                      f"NLC {m.describe(nlc, ctx.duration)}, MPC-1 {m.describe(mpc, ctx.duration)}",
                      {"nlc_excursion": en, "mpc1_excursion": em, "ratio": ratio}, verdict)


def c62_similar(ctx: Context, variant: str) -> Evaluation:
    runs = {"NLC": ctx.run("fig6_03_nlc_c5_25ms", variant), "MPC-1": ctx.run("fig6_04_mpc1_c5_25ms", variant),
            "MPC-2": ctx.run("fig6_05_mpc2_c5_25ms", variant)}
    r = {k: m.rms_after_touch(o, ctx.duration) for k, o in runs.items()}
    finite = [v for v in r.values() if math.isfinite(v)]
    spread = max(finite) / min(finite) if len(finite) == 3 and min(finite) > 0 else math.inf
    two = math.isfinite(r["NLC"]) and math.isfinite(r["MPC-1"]) and max(r["NLC"], r["MPC-1"]) <= 1.5 * min(
        r["NLC"], r["MPC-1"])
    verdict = REPRODUCED if spread <= 1.5 else (PARTLY if two else NOT)
    return Evaluation("psi RMS after the touch: " + ", ".join(f"{k} {fmt(v)} rad" for k, v in r.items())
                      + "; " + ", ".join(f"{k} {m.describe(o, ctx.duration)}" for k, o in runs.items()),
                      {f"rms_{k}": v for k, v in r.items()} | {"spread": spread}, verdict)


def c63_nlc_oscillates(ctx: Context, variant: str) -> Evaluation:
    nlc, mpc = ctx.run("fig6_06_nlc_c5_200ms", variant), ctx.run("fig6_07_mpc1_c5_200ms", variant)
    an, am = m.p2p(nlc, ctx.duration), m.p2p(mpc, ctx.duration)
    fn, fm = m.dominant_frequency(nlc, ctx.duration), m.dominant_frequency(mpc, ctx.duration)
    amp = an > 1.2 * am
    freq = (math.isnan(fn) and not math.isnan(fm)) or (not math.isnan(fn) and not math.isnan(fm) and fn >= fm)
    verdict = REPRODUCED if amp and freq else (PARTLY if amp or freq else NOT)
    return Evaluation(f"psi peak-to-peak over the last 10 s: NLC {fmt(an)} rad at {fmt(fn)} Hz, MPC-1 {fmt(am)} rad "
                      f"at {fmt(fm)} Hz", {"nlc_p2p": an, "mpc1_p2p": am, "nlc_hz": fn, "mpc1_hz": fm}, verdict)


def c63_mpc2_c5(ctx: Context, variant: str) -> Evaluation:
    o = ctx.run("fig6_08_mpc2_c8_200ms", variant, cand(5))
    peak = float(np.abs(o.column("plant.psi")).max())
    lost = not m.balanced(o, ctx.duration)
    verdict = REPRODUCED if lost else (PARTLY if peak > 1.0 else NOT)
    return Evaluation(f"MPC-2 controller 5 at 0.2 s: {m.describe(o, ctx.duration)}, max |psi| {fmt(peak)} rad",
                      {"lost": lost, "max_abs_psi": peak}, verdict)


def c63_disturbance(ctx: Context, variant: str) -> Evaluation:
    runs = {"NLC c5": ctx.run("fig6_06_nlc_c5_200ms", variant), "MPC-1 c5": ctx.run("fig6_07_mpc1_c5_200ms", variant),
            "MPC-2 c8": ctx.run("fig6_08_mpc2_c8_200ms", variant)}
    e = {k: m.touch_excursion(o) for k, o in runs.items()}
    worse = [k for k in ("MPC-1 c5", "MPC-2 c8") if e["NLC c5"] > e[k]]
    verdict = REPRODUCED if len(worse) == 2 else (PARTLY if worse else NOT)
    return Evaluation("touch excursion of psi at 0.2 s: " + ", ".join(f"{k} {fmt(v)} rad" for k, v in e.items()),
                      {f"excursion_{k}": v for k, v in e.items()}, verdict)


def c64_nlc_heavy(ctx: Context, variant: str) -> Evaluation:
    slow, fast = ctx.run("fig6_09_nlc_c3_400ms", variant), ctx.run("fig6_01_nlc_c5_5ms", variant)
    a_slow, a_fast = m.p2p(slow, ctx.duration), m.p2p(fast, ctx.duration)
    ratio = a_slow / a_fast if a_fast > 0 else math.inf
    verdict = REPRODUCED if ratio >= 3.0 else (PARTLY if ratio >= 1.5 else NOT)
    return Evaluation(f"psi peak-to-peak over the last 10 s: NLC c3 at 0.4 s {fmt(a_slow)} rad, NLC c5 at 5 ms "
                      f"{fmt(a_fast)} rad (ratio {fmt(ratio)})", {"p2p_400ms": a_slow, "p2p_5ms": a_fast,
                                                                  "ratio": ratio}, verdict)


def c64_mpc1_better(ctx: Context, variant: str) -> Evaluation:
    nlc, mpc = ctx.run("fig6_09_nlc_c3_400ms", variant), ctx.run("fig6_10_mpc1_c3_400ms", variant)
    en, em = m.touch_excursion(nlc), m.touch_excursion(mpc)
    rn, rm = m.rms_after_touch(nlc, ctx.duration), m.rms_after_touch(mpc, ctx.duration)
    better = (em < en) + (rm < rn)
    verdict = REPRODUCED if better == 2 else (PARTLY if better == 1 else NOT)
    return Evaluation(f"at 0.4 s, controller 3: touch excursion NLC {fmt(en)} / MPC-1 {fmt(em)} rad; psi RMS after "
                      f"the touch NLC {fmt(rn)} / MPC-1 {fmt(rm)} rad",
                      {"nlc_excursion": en, "mpc1_excursion": em, "nlc_rms": rn, "mpc1_rms": rm}, verdict)


def sweep_candidates(ctx: Context) -> tuple[int, ...]:
    """Table 5.6 candidates swept at 0.6 s: all nine, or every other one with ``--quick``."""
    return (1, 3, 5, 7, 9) if ctx.quick else tuple(range(1, 10))


def _sweep(ctx: Context, scenario: str, variant: str) -> dict[int, Outcome]:
    return {c: ctx.run(scenario, variant, cand(c)) for c in sweep_candidates(ctx)}


def _mpc1_600ms(ctx: Context, variant: str) -> dict[int, Outcome]:
    return {c: ctx.run("fig6_10_mpc1_c3_400ms", variant, merge(cand(c), {"nodes": {"outer": {"period": 0.6}}}))
            for c in sweep_candidates(ctx)}


def c65_no_nlc(ctx: Context, variant: str) -> Evaluation:
    runs = _sweep(ctx, "nlc_c3_600ms", variant)
    stable = [c for c, o in runs.items() if m.balanced(o, ctx.duration)]
    verdict = REPRODUCED if not stable else NOT
    return Evaluation(f"NLC at 0.6 s, controllers {sweep_candidates(ctx)}: balanced {ctx.duration:g} s with {stable or 'none'}",
                      {"balanced_candidates": stable}, verdict)


def c65_mpc1_sometimes(ctx: Context, variant: str) -> Evaluation:
    runs = _mpc1_600ms(ctx, variant)
    stable = {c: m.p2p(o, ctx.duration) for c, o in runs.items() if m.balanced(o, ctx.duration)}
    large = [c for c, a in stable.items() if a >= 0.5]
    verdict = REPRODUCED if stable and len(large) == len(stable) else (PARTLY if stable else NOT)
    return Evaluation(f"MPC-1 at 0.6 s, controllers {sweep_candidates(ctx)}: balanced with "
                      + (", ".join(f"c{c} (psi p2p {fmt(a)} rad)" for c, a in stable.items()) or "none"),
                      {"balanced_p2p": stable}, verdict)


def c65_weights(ctx: Context, variant: str) -> Evaluation:
    mpc1 = _mpc1_600ms(ctx, variant)
    mpc2 = _sweep(ctx, "fig6_13_mpc2_c9_600ms", variant)
    s1 = [c for c, o in mpc1.items() if m.balanced(o, ctx.duration)]
    s2 = [c for c, o in mpc2.items() if m.balanced(o, ctx.duration)]
    low1 = bool(s1) and max(s1) <= 4
    high2 = bool(s2) and max(s2) >= 8 and (not s1 or np.mean(s2) > np.mean(s1))
    verdict = REPRODUCED if low1 and high2 else (PARTLY if low1 or high2 else NOT)
    return Evaluation(f"at 0.6 s balanced {ctx.duration:g} s: MPC-1 with {s1 or 'none'}, MPC-2 with {s2 or 'none'}",
                      {"mpc1_balanced": s1, "mpc2_balanced": s2}, verdict)


def c65_mpc2_stable(ctx: Context, variant: str) -> Evaluation:
    runs = {"c8": ctx.starts("fig6_12_mpc2_c8_600ms", variant), "c9": ctx.starts("fig6_13_mpc2_c9_600ms", variant)}
    counts = {k: sum(m.balanced(o, ctx.duration) for o in os) for k, os in runs.items()}
    n = len(runs["c8"])
    verdict = REPRODUCED if all(c == n for c in counts.values()) else (
        PARTLY if any(2 * c >= n for c in counts.values()) else NOT)
    parts = []
    for k, os in runs.items():
        lost = [o.t_end for o in os if not m.balanced(o, ctx.duration)]
        amp = float(np.median([m.p2p(o, ctx.duration) for o in os]))
        parts.append(f"{k} in {counts[k]}/{n}" + (f" (earliest loss at {min(lost):.1f} s)" if lost else "")
                     + f", median psi p2p over the last 10 s {fmt(amp)} rad")
    return Evaluation(f"MPC-2 at 0.6 s, balanced {ctx.duration:g} s from {n} perturbed starts: " + "; ".join(parts),
                      {"balanced": counts, "starts": n}, verdict)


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
    except ValueError:                       # a run that fell over at once: no two independent directions
        return np.full(2, math.nan), math.nan, len(data["time"])
    return est.K, est.relative_residual, est.n


def table_6_1(ctx: Context, variant: str) -> list[dict]:
    """Every entry of Table 6.1 recomputed (and, for MPC-2, also with the gradient of J)."""
    rows = []
    for h_sub, c, family, scenario, report in TABLE_6_1:
        o = ctx.run(scenario, variant)
        K, resid, n = khat(o)
        design = lqr_design(*candidate_weights(c), TABLE_2_1["g2"], None if h_sub == BASE_STEP else h_sub).K
        row = {"h_sub": h_sub, "controller": c, "family": family, "scenario": scenario, "report": list(report),
               "project": K.tolist(), "relative_residual": resid, "samples": n, "balanced": m.balanced(o, ctx.duration),
               "design": np.asarray(design).ravel().tolist(),
               "rel_error": float(np.max(np.abs(K - np.array(report)) / np.abs(report)))}
        if family == "MPC-2":
            full = ctx.run(scenario, "mpc2_full" if variant == "model" else variant,
                           {"nodes": {"outer": {"parameters": {"gradient": "full"}}}})
            Kf, _, _ = khat(full)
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
    between = [r for r in rows if r["family"] == "MPC-2"
               and min(r["project"][0], r["project_full_gradient"][0]) <= r["report"][0]
               <= max(r["project"][0], r["project_full_gradient"][0])]
    by_family = {f: [r for r in rows if r["family"] == f] for f in ("NLC", "MPC-1", "MPC-2")}
    detail = ("Within 25 % by family: " + ", ".join(
        f"{f} {sum(r['rel_error'] <= 0.25 for r in rs)}/{len(rs)}" for f, rs in by_family.items())
        + f". MPC-2: the report's K1 lies between this project's report-structure K1 and its gradient-of-J K1 in "
          f"{len(between)} of {len(by_family['MPC-2'])} rows, so the report's MPC-2 differs from both structures "
          f"modelled here (its printed loop leaves the sensitivity bookkeeping of the second piece open).")
    return Evaluation(f"{len(close)} of {len(rows)} entries within 25 % of the report, {len(near)} within 50 %; "
                      f"largest error {fmt(100 * worst['rel_error'])} % ({worst['family']} c{worst['controller']} at "
                      f"{worst['h_sub']:g} s: [{worst['project'][0]:.2f} {worst['project'][1]:.2f}] against "
                      f"[{worst['report'][0]:.2f} {worst['report'][1]:.2f}])",
                      {"within_25pct": len(close), "within_50pct": len(near), "entries": len(rows)}, verdict,
                      detail)


def lambda1_sensitivity_to_p(gradient: str, h_sub: float = 0.2, candidate: int = 8) -> float:
    """Relative change of the applied lambda1 of MPC-2 when P is multiplied by 10 (exact root of its gradient)."""
    base = MPC2(period=h_sub, candidate=candidate, gradient=gradient, solver="exact")
    P = base.P
    scaled = MPC2(period=h_sub, candidate=candidate, gradient=gradient, solver="exact", terminal="explicit",
                  p11=10 * P[0, 0], p12=10 * P[0, 1], p22=10 * P[1, 1])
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
    return Evaluation(f"lambda1 change for P x 10: report's gradient {fmt(100 * report_sens)} %, gradient of J "
                      f"{fmt(100 * full_sens)} %; MPC-2 c8 at 0.2 s K-hat [{r['project'][0]:.2f} {r['project'][1]:.2f}] "
                      f"(gradient of J: [{r['project_full_gradient'][0]:.2f} {r['project_full_gradient'][1]:.2f}], "
                      f"report [1.94 2.73])", {"report_sensitivity": report_sens, "full_sensitivity": full_sens},
                      verdict)


def c66_ffgain(ctx: Context, variant: str) -> Evaluation:
    with_ff = ctx.run("fig6_08_mpc2_c8_200ms", variant)
    without = ctx.run("fig6_08_mpc2_c8_200ms", variant, {"nodes": {"outer": {"parameters": {"ffgain": 1.0}}}})
    a, b = m.rms_after_touch(with_ff, ctx.duration), m.rms_after_touch(without, ctx.duration)
    ka, kb = khat(with_ff)[0], khat(without)[0]
    verdict = REPRODUCED if a < b else (PARTLY if math.isfinite(a) and a <= 1.1 * b else NOT)
    return Evaluation(f"MPC-2 c8 at 0.2 s: psi RMS after the touch {fmt(a)} rad with ffgain (eq. 5.16), {fmt(b)} rad "
                      f"without; K-hat [{ka[0]:.2f} {ka[1]:.2f}] with, [{kb[0]:.2f} {kb[1]:.2f}] without",
                      {"rms_with": a, "rms_without": b}, verdict)


def c67_nlc_smoother(ctx: Context, variant: str) -> Evaluation:
    nlc, mpc = ctx.run("fig6_01_nlc_c5_5ms", variant), ctx.run("fig6_02_mpc1_c5_5ms", variant)
    rn, rm = m.voltage_roughness(nlc, ctx.duration), m.voltage_roughness(mpc, ctx.duration)
    verdict = REPRODUCED if rn <= rm <= 1.2 * rn else (PARTLY if math.isfinite(rn) and abs(rn - rm) <= 0.2 * rm else NOT)
    return Evaluation(f"RMS of the 5 ms voltage increments: NLC {fmt(rn)} V, MPC-1 {fmt(rm)} V",
                      {"nlc": rn, "mpc1": rm}, verdict)


def c67_delay(ctx: Context, variant: str) -> Evaluation:
    nlc = ctx.run("fig6_06_nlc_c5_200ms", variant)
    nlc0 = ctx.run("fig6_06_nlc_c5_200ms", variant, {"nodes": {"outer": {"delay": 0}}})
    mpc = ctx.run("fig6_07_mpc1_c5_200ms", variant)
    a, a0, am = m.p2p(nlc, ctx.duration), m.p2p(nlc0, ctx.duration), m.p2p(mpc, ctx.duration)
    destab = a > 1.5 * a0
    verdict = REPRODUCED if destab and am < a else (PARTLY if destab or am < a else NOT)
    return Evaluation(f"psi peak-to-peak at 0.2 s: NLC with the one-period delay {fmt(a)} rad, without {fmt(a0)} rad; "
                      f"MPC-1 (step-0 prediction) {fmt(am)} rad", {"nlc_delay": a, "nlc_no_delay": a0, "mpc1": am},
                      verdict)


def c67_mpc2_5ms(ctx: Context, variant: str) -> Evaluation:
    mpc2 = ctx.starts("fig6_08_mpc2_c8_200ms", variant, merge(cand(5), {"nodes": {"outer": {
        "period": BASE_STEP, "delay": 0, "parameters": {"ffgain": 1.0}}}}))
    mpc1 = ctx.starts("fig6_02_mpc1_c5_5ms", variant)
    r2 = [m.rms(o, ctx.duration) for o in mpc2]
    r1 = [m.rms(o, ctx.duration) for o in mpc1]
    worse = sum(a > 1.5 * b for a, b in zip(r2, r1))
    lost = sum(not m.balanced(o, ctx.duration) for o in mpc2)
    n = len(r1)
    verdict = REPRODUCED if worse == n else (PARTLY if 2 * worse >= n else NOT)
    when = [o.t_end for o in mpc2 if not m.balanced(o, ctx.duration)]
    at = f" (at {min(when):.2f}-{max(when):.2f} s)" if when else ""
    return Evaluation(f"at 5 ms, controller 5, {n} perturbed starts: MPC-2 loses control in {lost}/{n}{at}, psi "
                      f"RMS > 1.5 x MPC-1's in {worse}/{n}; MPC-1 balanced in "
                      f"{sum(m.balanced(o, ctx.duration) for o in mpc1)}/{n}, median psi RMS {fmt(float(np.median(r1)))} rad",
                      {"mpc2_lost": lost, "worse": worse, "starts": n}, verdict)


def c67_mpc2_long(ctx: Context, variant: str) -> Evaluation:
    nlc = _sweep(ctx, "nlc_c3_600ms", variant)
    mpc1 = _mpc1_600ms(ctx, variant)
    mpc2 = _sweep(ctx, "fig6_13_mpc2_c9_600ms", variant)

    def best(runs):
        amps = [m.p2p(o, ctx.duration) for o in runs.values()]
        return min(amps)

    b = {"NLC": best(nlc), "MPC-1": best(mpc1), "MPC-2": best(mpc2)}
    winner = min(b, key=lambda k: b[k])
    verdict = REPRODUCED if winner == "MPC-2" and math.isfinite(b["MPC-2"]) else NOT
    return Evaluation(f"at 0.6 s, smallest psi peak-to-peak over the last 10 s among controllers {sweep_candidates(ctx)}: "
                      + ", ".join(f"{k} {fmt(v)} rad" for k, v in b.items()), {f"best_{k}": v for k, v in b.items()},
                      verdict)


def c67_mpc1_equal_nlc(ctx: Context, variant: str) -> Evaluation:
    nlc, mpc = ctx.run("fig6_01_nlc_c5_5ms", variant), ctx.run("fig6_02_mpc1_c5_5ms", variant)
    rn, rm = m.rms(nlc, ctx.duration), m.rms(mpc, ctx.duration)
    kn, km = khat(nlc)[0], khat(mpc)[0]
    ratio = rm / rn if rn > 0 else math.inf
    verdict = REPRODUCED if 0.8 <= ratio <= 1.25 else (PARTLY if 2 / 3 <= ratio <= 1.5 else NOT)
    return Evaluation(f"psi RMS over the run: NLC {fmt(rn)} rad, MPC-1 {fmt(rm)} rad (ratio {fmt(ratio)}); K-hat NLC "
                      f"[{kn[0]:.2f} {kn[1]:.2f}], MPC-1 [{km[0]:.2f} {km[1]:.2f}]", {"ratio": ratio}, verdict)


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
REPORT_TIMES = (("NLC", 150.0, "NLC (5 ms)"), ("MPC-1", 500.0, "MPC-1 (5 ms, T = 5 ms, 20 it)"),
                ("MPC-2", 30000.0, "MPC-2 as in the report (25 ms, gradient = report)"))


def c67_compute(ctx: Context, variant: str) -> Evaluation:
    rows = {r["name"]: r for r in ctx.memo("compute", lambda: compute_times(ctx))}
    ours = [rows[name]["p50_us"] for _, _, name in REPORT_TIMES]
    worst = [rows[name]["p99_us"] for _, _, name in REPORT_TIMES]
    order = ours[0] < ours[1] < ours[2]
    verdict = PARTLY if order else NOT
    return Evaluation("p50 / p99 per call: " + ", ".join(f"{label} {fmt(a)} / {fmt(b)} us"
                                                         for (label, _, _), a, b in zip(REPORT_TIMES, ours, worst)),
                      {"p50_us": ours, "p99_us": worst}, verdict,
                      "The ordering NLC < MPC-1 < MPC-2 is the claim's substance; the absolute times are of a 2003 "
                      "Macintosh running C and cannot be compared with this machine's Python.")


def catch_table(ctx: Context, variant: str) -> dict:
    """Largest caught velocity per controller tuning (see :mod:`pendubot.studies.catch`)."""
    scan = tuple(float(v) for v in np.arange(0.0, 12.01, 1.5 if ctx.quick else 0.5))
    tol = 0.1 if ctx.quick else 0.02
    out = {}
    for family, members in families(ctx.quick).items():
        out[family] = {label: largest_caught(ctx.runner, label, member, variant, scan, tol).v_max
                       for label, member in members.items()}
    return out


def c67_catch(ctx: Context, variant: str) -> Evaluation:
    table = ctx.memo(("catch", variant), lambda: catch_table(ctx, variant))
    best = {f: max((v for v in members.values() if v is not None), default=None) for f, members in table.items()}
    nlc = best["NLC"]
    linear = [best["cascade LQR"], best["full-state LQR"]]
    beats = nlc is not None and all(v is None or nlc > v for v in linear)
    verdict = REPRODUCED if beats else (PARTLY if nlc is not None and any(v is None or nlc > v for v in linear) else NOT)
    return Evaluation("largest entry velocity caught (best tuning): " + ", ".join(
        f"{f} {fmt(v) if v is not None else 'none'} rad/s" for f, v in best.items()), {"best": best, "table": table},
        verdict)


def c53_drop_phid(ctx: Context, variant: str) -> Evaluation:
    table = ctx.memo("stability", stability_table)
    row = next(r for r in table if r["eps"] == 0.05 and r["candidate"] == 5)
    unstable = [f"c{r['candidate']}" for r in table if r["eps"] == 0.05 and r["max_re_drop"] > 0]
    unstable_01 = [f"c{r['candidate']}" for r in table if r["eps"] == 0.1 and r["max_re_drop"] > 0]
    o = ctx.run("fig6_01_nlc_c5_5ms", variant, {"nodes": {"outer": {"parameters": {"drop_phid": True}}}})
    verdict = NOT if row["max_re_drop"] > 0 or not m.balanced(o, ctx.duration) else REPRODUCED
    return Evaluation(f"linearised cascade, eps = 0.05, controller 5: largest real part {fmt(row['max_re_full'])} 1/s "
                      f"with J2 phid, {fmt(row['max_re_drop'])} 1/s without ({fmt(row['drop_oscillation_hz'])} Hz); "
                      f"unstable without it at eps = 0.05 for {', '.join(unstable) or 'none'}, at eps = 0.1 for "
                      f"{', '.join(unstable_01) or 'none'}; Fig. 6.1's run without it {m.describe(o, ctx.duration)}",
                      {"max_re_full": row["max_re_full"], "max_re_drop": row["max_re_drop"], "unstable_eps005": unstable,
                       "unstable_eps01": unstable_01}, verdict)


def ca2_nlmpc(ctx: Context, variant: str) -> Evaluation:
    pairs = {"0.4 s": (ctx.run("figA_1_nlmpc_c8_400ms", variant), ctx.run("fig6_11_mpc2_c8_400ms", variant)),
             "0.6 s": (ctx.run("figA_2_nlmpc_c8_600ms", variant), ctx.run("fig6_12_mpc2_c8_600ms", variant))}
    ratios = {}
    for k, (nl, lin) in pairs.items():
        a, b = m.rms_after_touch(nl, ctx.duration), m.rms_after_touch(lin, ctx.duration)
        ratios[k] = a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else (1.0 if a == b else math.inf)
    good = [k for k, r in ratios.items() if 2 / 3 <= r <= 1.5]
    verdict = REPRODUCED if len(good) == 2 else (PARTLY if good else NOT)
    return Evaluation("psi RMS after the touch, nonlinear MPC / MPC-2 (controller 8): "
                      + ", ".join(f"{k} {fmt(r)} ({m.describe(p[0], ctx.duration)} / {m.describe(p[1], ctx.duration)})"
                                  for (k, r), p in zip(ratios.items(), pairs.values())), {"ratios": ratios}, verdict)


CLAIMS: tuple[Claim, ...] = (
    Claim("c6.1-equal", "6.1", "Here we can see that the controllers perform almost equally good with very good "
          "disturbance rejection and good recovery.",
          "NLC c5 and MPC-1 c5 at 5 ms: both balanced; excursion of |psi| in the 5 s after the touch (minus the 5 s "
          "before). Reproduced: both balanced and excursion ratio in [2/3, 3/2]; partly: both balanced.",
          "Figs. 6.1, 6.2: equal", c61_equal, ("fig6_01_nlc_c5_5ms", "fig6_02_mpc1_c5_5ms")),
    Claim("c6.2-similar", "6.2", "Once again the controllers seem to work similar. The extra time to solve the the "
          "optimization doesn't seem to do any significant difference.",
          "NLC, MPC-1, MPC-2 (report's gradient), c5 at 25 ms: psi RMS after the touch. Reproduced: all within a factor "
          "1.5; partly: NLC and MPC-1 within 1.5.", "Figs. 6.3-6.5: similar", c62_similar,
          ("fig6_03_nlc_c5_25ms", "fig6_04_mpc1_c5_25ms", "fig6_05_mpc2_c5_25ms")),
    Claim("c6.3-nlc-oscillates", "6.3", "The results show that NLC produces oscillations with higher frequency and "
          "amplitude than MPC-1.",
          "c5 at 0.2 s: psi peak-to-peak and dominant frequency over the last 10 s / 20 s. Reproduced: NLC amplitude > 1.2 "
          "x MPC-1 and frequency >= MPC-1's; partly: one of the two.", "Figs. 6.6, 6.7: NLC higher amplitude and frequency",
          c63_nlc_oscillates, ("fig6_06_nlc_c5_200ms", "fig6_07_mpc1_c5_200ms")),
    Claim("c6.3-mpc2-c5", "6.3", "Controller 5 from table 5.6 was never used for the MPC-2 due to it was to slow, the "
          "arm reached the singularity area and was therefore not controllable.",
          "MPC-2 (report's gradient) c5 at 0.2 s. Reproduced: it loses control (|psi| > pi/2); partly: max |psi| > 1 rad.",
          "loses control", c63_mpc2_c5, ("fig6_08_mpc2_c8_200ms",)),
    Claim("c6.3-disturbance", "6.3", "The disturbance rejection and recovery was bad for the NLC which was already "
          "suffering from heavy oscillations. However the MPCs could still deal with some disturbance quite good.",
          "0.2 s: touch excursion of |psi| of NLC c5, MPC-1 c5, MPC-2 c8. Reproduced: the NLC's is larger than both MPCs'; "
          "partly: than one.", "NLC worst", c63_disturbance,
          ("fig6_06_nlc_c5_200ms", "fig6_07_mpc1_c5_200ms", "fig6_08_mpc2_c8_200ms")),
    Claim("c6.4-nlc-heavy", "6.4", "As perhaps expected from the previous results using h_sub = 0.2 the NLC-controlled "
          "system oscillated heavily.",
          "psi peak-to-peak over the last 10 s of NLC c3 at 0.4 s over that of NLC c5 at 5 ms. Reproduced: >= 3; "
          "partly: >= 1.5.", "Fig. 6.9: heavy oscillation", c64_nlc_heavy, ("fig6_09_nlc_c3_400ms",)),
    Claim("c6.4-mpc1-better", "6.4", "MPC-1 showed compared to the NLC better disturbance rejection and recovery "
          "abilities even though it's clear that long sub-sampling periods decreases this ability.",
          "c3 at 0.4 s: touch excursion and psi RMS after the touch. Reproduced: MPC-1 lower in both; partly: in one.",
          "Figs. 6.9, 6.10: MPC-1 better", c64_mpc1_better, ("fig6_09_nlc_c3_400ms", "fig6_10_mpc1_c3_400ms")),
    Claim("c6.5-no-nlc", "6.5", "Having increased the sub-sampling period even further a stable NLC was simply not "
          "found.", "NLC at 0.6 s with controllers 1-9 (result applied at the next sub-sample). Reproduced: none "
          "balances the whole run.", "no stable NLC at 0.6 s", c65_no_nlc, ("nlc_c3_600ms",)),
    Claim("c6.5-mpc1-sometimes", "6.5", "A sometime stable MPC-1 was found but the oscillations were of that magnitude "
          "that it can basically be considered as unstable.",
          "MPC-1 at 0.6 s, controllers 1-9. Reproduced: some balance, all of them with psi peak-to-peak >= 0.5 rad; partly: "
          "some balance.", "sometimes stable, heavy oscillation", c65_mpc1_sometimes, ("fig6_10_mpc1_c3_400ms",)),
    Claim("c6.5-weights", "6.5", "MPC-1 only worked when choosing lower than before weighting matrix, MPC-2 seems to "
          "work better when augmenting the weighting matrix.",
          "0.6 s, controllers 1-9: which balance. Reproduced: MPC-1 only with c <= 4 and MPC-2 with some c >= 8 (and a "
          "higher mean c than MPC-1); partly: one of the two.", "MPC-1 low weights, MPC-2 high weights", c65_weights,
          ("fig6_10_mpc1_c3_400ms", "fig6_13_mpc2_c9_600ms")),
    Claim("c6.5-mpc2-stable", "6.5", "using MPC-2 which has a two dimensional lambda seems still be stable for long "
          "sampling periods as 0.6 seconds.",
          "MPC-2 (report's gradient) c8 and c9 at 0.6 s from 8 perturbed starts phi0 + k 1e-7 rad (4 with --quick): "
          "balanced the whole run (60 s; 30 s with --quick). Reproduced: every start of both; partly: half the starts of "
          "one.", "Figs. 6.12, 6.13: stable", c65_mpc2_stable, ("fig6_12_mpc2_c8_600ms", "fig6_13_mpc2_c9_600ms"),
          contrast=("mpc2_full",)),
    Claim("c6.6-table", "6.6", "Estimate feedback gains when not sub-sampling, Table 6.1",
          "Eq. 6.2 on the first 25 s (5000 samples, filtered states) of each figure's run, every entry of Table 6.1. "
          "Reproduced: all within 25 % (largest relative error of the two gains); partly: half within 50 %.",
          "Table 6.1 (13 entries)", c66_table, tuple(row[3] for row in TABLE_6_1),
          quick_flips=("ideal", "filter_20hz", "no_delay")),
    Claim("c6.6-endpoint", "6.6", "This suggest that using Quasi-Newton in a way as it is done in MPC-2 is not completely "
          "valid due to the missing endpoint penalization, it's not really missing but rather never affected by the "
          "input we are using.",
          "Change of MPC-2's applied lambda1 when P is multiplied by 10, report's gradient vs the gradient of J; and "
          "whether the report's structure brings K-hat (c8, 0.2 s) closer to the report's [1.94 2.73]. Reproduced: both.",
          "lambda1 independent of P; K-hat [1.94 2.73]", c66_endpoint, ("fig6_08_mpc2_c8_200ms",)),
    Claim("c6.6-ffgain", "6.6", "The feedforward gain can therefore also be used as a mean of compensation for not "
          "penalizing the endpoint in MPC-2.",
          "MPC-2 (report's gradient) c8 at 0.2 s with the ffgain of eq. 5.16 against ffgain = 1: psi RMS after the touch. "
          "Reproduced: lower with the ffgain; partly: within 10 %.", "ffgain compensates", c66_ffgain,
          ("fig6_08_mpc2_c8_200ms",)),
    Claim("c6.7-nlc-smoother", "6.7", "Firstly even though it isn't totally clear in the plots but the NLC works "
          "smoother for short sub-sampling periods than the MPC-1s. this difference is so small that it is almost "
          "negligible.",
          "5 ms, c5: RMS of the 5 ms increments of the motor voltage. Reproduced: NLC <= MPC-1 <= 1.2 x NLC; partly: "
          "within 20 % either way.", "NLC slightly smoother", c67_nlc_smoother,
          ("fig6_01_nlc_c5_5ms", "fig6_02_mpc1_c5_5ms")),
    Claim("c6.7-delay", "6.7", "But for longer sub-sampling periods the delay is acting destabilizing yielding "
          "oscillations for the NLC while the MPC-1 seemingly still performed quite well even for longer sub-sampling "
          "periods.",
          "c5 at 0.2 s: psi peak-to-peak of the NLC with and without the one-period computation delay, and of MPC-1. "
          "Reproduced: the delay raises the NLC's by > 1.5x and MPC-1's is below the delayed NLC's; partly: one.",
          "delay destabilises the NLC", c67_delay, ("fig6_06_nlc_c5_200ms", "fig6_07_mpc1_c5_200ms")),
    Claim("c6.7-mpc2-5ms", "6.7", "MPC-2 is not able to work good with no sub-sampling",
          "c5 at 5 ms, T = 2 h_sub, no ffgain, 8 perturbed starts (4 with --quick): psi RMS of MPC-2 (report's gradient; "
          "a lost run counts as infinite) over MPC-1's. Reproduced: > 1.5 in every start; partly: in half of them.",
          "MPC-2 poor at 5 ms", c67_mpc2_5ms, ("fig6_08_mpc2_c8_200ms", "fig6_02_mpc1_c5_5ms"), contrast=("mpc2_full",)),
    Claim("c6.7-mpc2-long", "6.7", "but shows the best performance for long sub-sampling periods.",
          "0.6 s, controllers 1-9 each: the smallest psi peak-to-peak over the last 10 s of NLC, MPC-1, MPC-2. "
          "Reproduced: MPC-2's is the smallest.", "MPC-2 best at 0.6 s", c67_mpc2_long,
          ("nlc_c3_600ms", "fig6_10_mpc1_c3_400ms", "fig6_13_mpc2_c9_600ms")),
    Claim("c6.7-mpc1-equal-nlc", "6.7", "An impressive result is that the MPC-1 performs equally good as the NLC when "
          "not sub-sampling.",
          "5 ms, c5: psi RMS over the run, MPC-1 over NLC. Reproduced: in [0.8, 1.25]; partly: in [2/3, 1.5].",
          "equal", c67_mpc1_equal_nlc, ("fig6_01_nlc_c5_5ms", "fig6_02_mpc1_c5_5ms")),
    Claim("c6.7-compute", "6.7", "when the NLC is used, it takes approximately 150 us to get a control signal, while "
          "compared the MPC-2 which have to optimize, it took up to 30000 us to compute an input signal. MPC-1 showed "
          "impressive speeds when optimizing, it took approximately 500 us",
          "p50 per call from benchmarks/mpc_solve.py on the states of nlc_5ms. Partly: the ordering NLC < MPC-1 < MPC-2 "
          "holds (absolute times are not comparable across 20 years of hardware).", "150 / 500 / 30 000 us",
          c67_compute, ()),
    Claim("c6.7-catch", "6.7", "The 'best' LQR managed to catch the pendulum at phid = 4.9 (rad/s), the NLC could catch "
          "the pendulum at phid = 6.2 (rad/s).",
          "Largest entry velocity caught (catch study: entry at the edge of event 6's zone, bisection) of the NLC, the "
          "cascade with a linear LQR outer loop and the full-state LQR, each at its best tuning. Reproduced: the NLC's "
          "is larger than both linear controllers'.", "LQR 4.9 rad/s, NLC 6.2 rad/s", c67_catch,
          ("fig6_01_nlc_c5_5ms", "lqr4_5ms")),
    Claim("c5.3-drop-phid", "5.3", "In the actual implementation the underlined part was neglected because of phid's "
          "sensitivity to noise. Neglecting this part yielded a smother control signal without loss in performance.",
          "Eigenvalues of the linearised continuous cascade (NLC c5, eps = 0.05) with and without J2 phid in eta2, and "
          "Fig. 6.1's run without it. Reproduced: stable without it.", "no loss in performance", c53_drop_phid,
          ("fig6_01_nlc_c5_5ms",)),
    Claim("cA.2-nlmpc", "A.2", "As figure A.1 and A.2 suggests, that the non-linear MPC (nlMPC) have equivalent "
          "performance as the linear MPC-2 (MPC-2), just as expected.",
          "c8 at 0.4 s and 0.6 s: psi RMS after the touch, nonlinear MPC over MPC-2 (report's gradient). Reproduced: both "
          "in [2/3, 3/2]; partly: one.", "Figs. A.1, A.2: equivalent", ca2_nlmpc,
          ("figA_1_nlmpc_c8_400ms", "figA_2_nlmpc_c8_600ms", "fig6_11_mpc2_c8_400ms", "fig6_12_mpc2_c8_600ms"),
          quick_flips=("ideal", "mpc2_full", "light_touch")),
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
        if self.base.verdict == REPRODUCED:
            parts.insert(0, "The value measured under the shipped model meets the metric's rule for 'reproduced'.")
            parts.extend(f"With {VARIANTS[v]}: {e.verdict} ({e.value})." for v, e in self.flips)
        else:
            changed = [(v, e) for v, e in self.flips if e.verdict != self.base.verdict]
            if changed:
                parts.append("Assumptions that change the verdict: " + "; ".join(
                    f"{VARIANTS[v]} -> {e.verdict} ({e.value})" for v, e in changed) + ".")
                parts.append("Shown by the runs of " + ", ".join(f"cosim/scenarios/{s}.toml" for s in self.claim.scenarios)
                             + " with the overrides of pendubot.studies.assumptions.overrides(" + ", ".join(
                                 repr(v) for v, _ in changed) + ", scenario).")
            elif self.flips:
                parts.append("No single assumption among " + ", ".join(v for v, _ in self.flips)
                             + " changes the verdict.")
        if self.claim.id in NOTES:
            parts.append(NOTES[self.claim.id])
        return " ".join(parts)

    def as_json(self) -> dict:
        """The claims.json object."""
        c = self.claim
        return {"id": c.id, "section": c.section, "quote": c.quote, "metric": c.metric, "report_value": c.report_value,
                "project_value": self.base.value, "verdict": self.base.verdict, "reason": self.reason,
                "numbers": jsonable(self.base.numbers),
                "variants": {v: {"verdict": e.verdict, "value": e.value} for v, e in self.flips}}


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
