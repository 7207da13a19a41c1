"""Ordering honesty: every shipped scenario's outcome under Gauss-Seidel and under Jacobi ordering, as stated.

The outcome is the scenario's own loss-of-control check (its ``limits``; |psi| <= pi/2 by default,
the arm's physical stop). A scenario that loses control under an ordering lists it in
``unstable_under``, and the CLI warns in one line for jacobi runs and SSP exports (docs/interop.md).

Each stated outcome was measured over 11 starts, the scenario's phi0 + k 1e-6 rad (k = -5..5), with the
locked numerics (numpy 2.4.6, scipy 1.17.1) and the newest (numpy 2.5.5, scipy 1.18.1):
True or False where all 22 runs agree, :class:`Marginal` where they do not (docs/testing.md).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import SCENARIOS, read_columns

from cosim.master import Stop, run
from cosim.scenario import load_scenario
from pendubot.cli import main

#: The finger touch of the shipped scenarios (nlc_5ms.toml's disturbance).
TOUCH_S = 8.0


@dataclass(frozen=True)
class Marginal:
    """A verdict that differs between starts 1e-6 rad apart or between library versions: mostly
    where the finger touch at 8 s (0.1 N m for 0.1 s) throws the arm to the edge of the controllable
    zone and it passes pi/2 by a hair or not (|psi| 1.571-1.605 rad at the stop). Robust in every one
    of the 22 runs, and asserted: balanced until ``until`` s (the earliest loss measured, rounded
    down), a stop after it is the loss-of-control check's; with ``until`` at the touch, the pendulum
    within 0.15 rad of upright over the 3 s before it (worst measured 0.118 rad)."""

    until: float = TOUCH_S


#: (completes under gauss-seidel, completes under jacobi); for each Marginal one the balanced
#: fractions of the 11 starts (lock; newest).
OUTCOMES = {
    "arm_bound_cmpc": (True, True),
    "arm_bound_mpc1": (False, False),      # lose the arm by design (their description)
    "arm_bound_nlc": (False, False),
    "lqr_5ms": (True, True), "lqr_25ms": (True, True), "lqr_200ms": (True, True),
    "mpc1_5ms": (True, True), "mpc1_25ms": (True, True), "mpc1_200ms": (True, True),
    "mpc1_400ms": (True, True),
    "mpc1_600ms": (True, Marginal()),            # jacobi 11/11; 10/11 (the report: "only sometimes stable", 6.5)
    "mpc2_5ms": (True, True), "mpc2_25ms": (True, True), "mpc2_200ms": (True, True),
    "mpc2_400ms": (True, True),
    "mpc2_600ms": (True, Marginal()),            # jacobi 10/11; 11/11
    "nlc_5ms": (True, True), "nlc_25ms": (True, True), "nlc_200ms": (True, True),
    "nlmpc_400ms": (True, Marginal()),            # jacobi 10/11; 11/11
    "nlmpc_600ms": (Marginal(), Marginal(3.5)),   # gauss-seidel 8/11; 6/11. jacobi 5/11 (lost from 3.930 s); 11/11
    "pd_5ms": (True, False),               # jacobi: loses the arm at 1.865 s
    "pd_25ms": (True, False),              # jacobi: loses the arm at 2.705 s
    "pd_200ms": (True, True),
    "supervised_nlc": (True, True), "swingup_nlc": (True, True), "swingup_simple_nlc": (True, True),
    # the report's figures (docs/reproduction.md)
    "fig6_01_nlc_c5_5ms": (True, True), "fig6_02_mpc1_c5_5ms": (True, True), "fig6_03_nlc_c5_25ms": (True, True),
    "fig6_04_mpc1_c5_25ms": (True, True),
    "fig6_05_mpc2_c5_25ms": (False, False),   # the report's MPC-2 falls at the touch (8.365 s; jacobi 4.350 s)
    "fig6_06_nlc_c5_200ms": (True, True), "fig6_07_mpc1_c5_200ms": (True, True),
    "fig6_08_mpc2_c8_200ms": (Marginal(), False),  # gauss-seidel 8/11; 9/11. jacobi: loses the arm at 8.225 s
    "fig6_09_nlc_c3_400ms": (True, True), "fig6_10_mpc1_c3_400ms": (True, True),
    "fig6_11_mpc2_c8_400ms": (True, Marginal()),   # jacobi 10/11; 6/11
    "fig6_12_mpc2_c8_600ms": (True, Marginal()),   # jacobi 11/11; 8/11
    "fig6_13_mpc2_c9_600ms": (Marginal(), True),   # gauss-seidel 11/11; 9/11
    "figA_1_nlmpc_c8_400ms": (True, Marginal()),  # jacobi 10/11; 11/11
    "figA_2_nlmpc_c8_600ms": (Marginal(), Marginal(20.0)),  # gauss-seidel 8/11; 6/11. jacobi 2/11; 7/11 (lost from 20.97 s)
    "nlc_c3_600ms": (True, Marginal()),         # jacobi 3/11; 5/11 (loses the arm at 9.630 s from phi0 = 0.1)
    "lqr4_5ms": (True, True),
    "nlmpc_5ms": (True, True),            # measured with the locked numerics only
    # the identification experiments (open loop on the hanging arm, docs/identification.md)
    "ident_arm_multisine": (True, True), "ident_free_swing": (True, True),
}
SLOW = {"arm_bound_cmpc", "nlmpc_5ms", "nlmpc_400ms", "nlmpc_600ms", "mpc2_5ms", "figA_1_nlmpc_c8_400ms", "figA_2_nlmpc_c8_600ms"}


def test_every_shipped_scenario_has_a_stated_outcome():
    assert sorted(OUTCOMES) == sorted(p.stem for p in SCENARIOS.glob("*.toml"))


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(OUTCOMES)])
def test_outcome_under_each_ordering_is_as_stated(tmp_path, name):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    for ordering, stated in zip(("gauss-seidel", "jacobi"), OUTCOMES[name]):
        result = run(scenario, "inprocess", tmp_path / ordering, plot=False, progress=False, ordering=ordering)
        if isinstance(stated, Marginal):
            data = read_columns(result.csv_path)
            assert result.ok or (result.reason is Stop.LOSS_OF_CONTROL and data["time"][-1] > stated.until), \
                (ordering, result.message)
            if stated.until >= TOUCH_S:
                before = (data["time"] >= TOUCH_S - 3.0) & (data["time"] < TOUCH_S)
                assert np.max(np.abs(data["plant.phi"][before])) < 0.15, ordering
        else:
            assert result.ok == stated, (ordering, result.message)
            # a loop that always loses control under an ordering says so (a marginal one may or not)
            assert (ordering in scenario.unstable_under) == (not stated), ordering


def test_jacobi_runs_and_exports_of_an_unstable_scenario_warn_in_one_line(tmp_path, caplog, fmu_dir):
    caplog.set_level(logging.WARNING, logger="pendubot")
    main(["simulate", "pd_5ms", "--mode", "inprocess", "--ordering", "jacobi", "--out", str(tmp_path), "--no-plot", "-q"])
    main(["export-ssp", "pd_5ms", "--out", str(tmp_path / "pd.ssp"), "--fmu-dir", str(fmu_dir)])
    warnings = [r.getMessage() for r in caplog.records if r.name == "pendubot"]
    assert len(warnings) == 2 and all("\n" not in w for w in warnings)
    assert warnings[0].startswith("simulate: pd_5ms is known to lose control under the jacobi ordering")
    assert warnings[1].startswith("export-ssp: pd_5ms is known to lose control under the jacobi ordering")
    caplog.clear()
    main(["simulate", "pd_5ms", "--mode", "inprocess", "--out", str(tmp_path), "--no-plot", "-q"])
    main(["simulate", "nlc_5ms", "--mode", "inprocess", "--ordering", "jacobi", "--out", str(tmp_path), "--no-plot", "-q"])
    assert not [r for r in caplog.records if r.name == "pendubot"]
