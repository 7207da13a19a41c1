"""The inner loop's adaptive friction measured in the shipped model (docs/identification.md).

``nlc_5ms`` with the plant's arm friction as shipped (``matched``: Table 5.1, exactly what eq.
2.2 compensates), 20 % below (``friction_drift``) and 20 % above (``friction_under``), the
overrides of :func:`pendubot.studies.assumptions.overrides`, each with and without
``adapt_friction``. The finger touch (0.1 N m for 0.1 s) starts at several times across the
arm's stick-slip limit cycle, because one run's touch excursion depends on where in the cycle
the touch lands. Run as ``python -m pendubot.studies.adaptive [OUT_DIR]`` to print the table.
"""
from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.master import run
from cosim.results import read_csv
from cosim.scenario import load_scenario

from .assumptions import overrides
from .runs import SCENARIO_DIR

SCENARIO = "nlc_5ms"
CASES = ("model", "friction_drift", "friction_under")
#: Touch start times (s): ten across two seconds, about one period of the limit cycle.
TOUCHES = tuple(round(8.0 + 0.2 * i, 1) for i in range(10))
#: Length of the measurement window after the touch and before it (s), as :func:`metrics.touch_excursion`.
WINDOW = 5.0


@dataclass(frozen=True)
class Measure:
    """One run's figures (rad, N m s/rad, N m); ``inf`` amplitudes when control was lost."""

    p2p: float
    excursion: float
    peak: float
    b1_hat: float
    c1_hat: float


def measure(case: str, adapt: bool, touch: float, duration: float, out_dir: Path | str) -> Measure:
    """``nlc_5ms`` under ``case`` for ``duration`` s with the touch at ``touch`` s.

    Returns the psi peak-to-peak over the last 10 s, the touch excursion (largest ``|psi|`` in the
    5 s after the touch minus the largest in the 5 s before), that largest ``|psi|`` after the touch,
    and the inner loop's final ``b1_hat``, ``c1_hat``.
    """
    over = overrides(case, SCENARIO) if case != "model" else {}
    inner = {"parameters": {"adapt_friction": True}} if adapt else {}
    over = {**over, "name": f"{case}_{'adapt' if adapt else 'fixed'}_{touch:g}", "duration": duration,
            "record": ["plant.psi", "inner.b1_hat", "inner.c1_hat"],
            "disturbances": [{"to": "plant.tau_d", "kind": "pulse", "start": touch, "duration": 0.1, "value": 0.1}]}
    if inner:
        over.setdefault("nodes", {})
        over["nodes"] = {**over["nodes"], "inner": inner}
    result = run(load_scenario(SCENARIO_DIR / f"{SCENARIO}.toml", over), "inprocess", out_dir, plot=False,
                 progress=False)
    d = read_csv(result.csv_path)
    t, psi = d["time"], d["plant.psi"]
    b1, c1 = float(d["inner.b1_hat"][-1]), float(d["inner.c1_hat"][-1])
    if not result.ok:
        return Measure(np.inf, np.inf, np.inf, b1, c1)
    after = float(np.abs(psi[(t >= touch) & (t < touch + WINDOW)]).max())
    before = float(np.abs(psi[(t >= touch - WINDOW) & (t < touch)]).max())
    return Measure(float(np.ptp(psi[t >= duration - 10.0])), after - before, after, b1, c1)


def table(out_dir: Path | str, touches=TOUCHES, duration: float = 40.0) -> dict[tuple[str, bool], list[Measure]]:
    """Every case with and without adaptation, one :class:`Measure` per touch time."""
    return {(case, adapt): [measure(case, adapt, touch, duration, out_dir) for touch in touches]
            for case in CASES for adapt in (False, True)}


def main(argv=None) -> int:
    """Print the table of :func:`table` (means over the touch times, ratios to the matched run)."""
    argv = sys.argv[1:] if argv is None else argv
    with tempfile.TemporaryDirectory() as tmp:
        rows = table(argv[0] if argv else tmp)
    ref = rows[("model", False)]
    p2p0 = np.mean([m.p2p for m in ref])
    exc0 = np.mean([m.excursion for m in ref])
    print("| plant friction | adaptation | psi p2p, last 10 s (rad) | / matched | touch excursion (rad) | / matched "
          "| peak after touch (rad) | b1_hat | c1_hat |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (case, adapt), ms in rows.items():
        p2p, exc = np.mean([m.p2p for m in ms]), np.mean([m.excursion for m in ms])
        print(f"| {case} | {'on' if adapt else 'off'} | {p2p:.4f} ({min(m.p2p for m in ms):.3f}-"
              f"{max(m.p2p for m in ms):.3f}) | {p2p / p2p0:.2f} | {exc:.4f} ({min(m.excursion for m in ms):.3f}-"
              f"{max(m.excursion for m in ms):.3f}) | {exc / exc0:.2f} | {np.mean([m.peak for m in ms]):.4f} | "
              f"{np.mean([m.b1_hat for m in ms]):.3f} | {np.mean([m.c1_hat for m in ms]):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
