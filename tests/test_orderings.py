"""Ordering honesty: every shipped scenario's outcome under Gauss-Seidel and under Jacobi ordering, as stated.

The outcome is the scenario's own loss-of-control check (its ``limits``; |psi| <= pi/2 by default,
the arm's physical stop). A scenario that loses control under an ordering lists it in
``unstable_under``, and the CLI warns in one line for jacobi runs and SSP exports (docs/interop.md).
"""
from __future__ import annotations

import logging

import pytest
from conftest import SCENARIOS

from cosim.master import run
from cosim.scenario import load_scenario
from pendubot.cli import main

#: (completes under gauss-seidel, completes under jacobi), measured in-process on this branch.
OUTCOMES = {
    "arm_bound_cmpc": (True, True),
    "arm_bound_mpc1": (False, False),      # lose the arm by design (their description)
    "arm_bound_nlc": (False, False),
    "lqr_5ms": (True, True), "lqr_25ms": (True, True), "lqr_200ms": (True, True),
    "mpc1_5ms": (True, True), "mpc1_25ms": (True, True), "mpc1_200ms": (True, True),
    "mpc1_400ms": (True, True), "mpc1_600ms": (True, True),
    "mpc2_5ms": (True, True), "mpc2_25ms": (True, True), "mpc2_200ms": (True, True),
    "mpc2_400ms": (True, True), "mpc2_600ms": (True, True),
    "nlc_5ms": (True, True), "nlc_25ms": (True, True), "nlc_200ms": (True, True),
    "nlmpc_400ms": (True, True), "nlmpc_600ms": (True, True),
    "pd_5ms": (True, False),               # jacobi: loses the arm at 1.865 s
    "pd_25ms": (True, False),              # jacobi: loses the arm at 2.705 s
    "pd_200ms": (True, True),
    "supervised_nlc": (True, True), "swingup_nlc": (True, True), "swingup_simple_nlc": (True, True),
    # the report's figures (docs/reproduction.md)
    "fig6_01_nlc_c5_5ms": (True, True), "fig6_02_mpc1_c5_5ms": (True, True), "fig6_03_nlc_c5_25ms": (True, True),
    "fig6_04_mpc1_c5_25ms": (True, True),
    "fig6_05_mpc2_c5_25ms": (False, False),   # the report's MPC-2 falls at the touch (8.365 s; jacobi 4.350 s)
    "fig6_06_nlc_c5_200ms": (True, True), "fig6_07_mpc1_c5_200ms": (True, True),
    "fig6_08_mpc2_c8_200ms": (True, False),   # jacobi: loses the arm at 8.225 s
    "fig6_09_nlc_c3_400ms": (True, True), "fig6_10_mpc1_c3_400ms": (True, True), "fig6_11_mpc2_c8_400ms": (True, True),
    "fig6_12_mpc2_c8_600ms": (True, True), "fig6_13_mpc2_c9_600ms": (True, True),
    "figA_1_nlmpc_c8_400ms": (True, True), "figA_2_nlmpc_c8_600ms": (True, True),
    "nlc_c3_600ms": (True, False),            # jacobi: loses the arm at 9.630 s
    "lqr4_5ms": (True, True),
}
SLOW = {"arm_bound_cmpc", "nlmpc_400ms", "nlmpc_600ms", "mpc2_5ms", "figA_1_nlmpc_c8_400ms", "figA_2_nlmpc_c8_600ms"}


def test_every_shipped_scenario_has_a_stated_outcome():
    assert sorted(OUTCOMES) == sorted(p.stem for p in SCENARIOS.glob("*.toml"))


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(OUTCOMES)])
def test_outcome_under_each_ordering_is_as_stated(tmp_path, name):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    outcome = tuple(run(scenario, "inprocess", tmp_path / ordering, plot=False, progress=False, ordering=ordering).ok
                    for ordering in ("gauss-seidel", "jacobi"))
    assert outcome == OUTCOMES[name]
    assert set(scenario.unstable_under) == {o for o, ok in zip(("gauss-seidel", "jacobi"), outcome) if not ok}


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
