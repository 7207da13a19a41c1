"""The C twins of the controller blocks (pendubot_fmu/c/blocks, docs/c_blocks.md) against the Python blocks.

Each twin is compiled with ``gcc -std=c99 -ffp-contract=off`` and called through ctypes with the
parameters the Python block resolved. The twins without a numerical design (supervisor, swing-ups,
signal source, channel) must give the Python block's outputs bit for bit; the LQR and MPC twins
solve their Riccati equations with their own algorithm, so their designs and outputs are held to
the tolerances that docs/c_blocks.md states and justifies.

These tests hold on every x86-64 CPU: bit-identity is asserted only where the Python side of the
quantity is Python's own float arithmetic or NumPy's elementwise ``+ - * /`` (correctly rounded in
each of NumPy's SIMD variants), whose rounding is the C twin's; where it goes through NumPy's BLAS or LAPACK, whose last bits depend on
the kernels picked for the CPU, a tolerance holds it: the worst measured over the numerics settings
of tests/numerics_variants.py and tests/pinned_numerics.py (as on AVX-512, AVX2-only and SSE4 CPUs,
and the pinned path), or a bound of the computation's own rounding. Under the pinned numerics, which
are the same on every CPU, the MPC twins are also checked bit for bit (``test_mpc_bit_identical_pinned``).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import c_twins
import numpy as np
import pytest
from c_twins import TWINS, CTwin, recording_class, run_scenario, twin_class

from pendubot_fmu.blocks import ParameterError
from pendubot_fmu.fmi import cbuild
from pendubot_fmu.registry import block_class

SCENARIOS = Path(__file__).resolve().parents[1] / "cosim" / "scenarios"
#: Relative agreement of the Riccati designs with SciPy's / python-control's (LAPACK's QZ, whose last
#: bits depend on the CPU's BLAS kernels), about 10x the worst measured over the four numerics settings
#: (default AVX-512, avx2, sse4, pinned):
LQR_RTOL = 5e-13  # lqr gains: worst 5.2e-14 (avx2)
LQR4_RTOL = 1e-11  # lqr4 gains: worst 1.33e-12 (avx2)
MPC_RTOL = 2e-14  # mpc P, and H, F through it: worst 2.0e-15 (P and F with candidate 1, default setting)
#: H, F from an explicit P: the same sums of 2 x 2 products, NumPy's through BLAS (rounded with or without
#: fused multiply-adds, by the CPU's kernel), the twin's rounded as written: worst 2.2e-16.
PRODUCT_RTOL = 2e-15
EPS = float(np.finfo(float).eps)
#: The nonlinear MPC's real-time iteration on the same design against NumPy's 2 x 2 solves, products and norm
#: (BLAS / LAPACK, rounded with or without fused multiply-adds by the CPU's kernels; the twin rounds as the
#: kernels without): lambda and yref, worst 5.0e-16 (default; 1.7e-16 avx2, 0 sse4 and pinned); the gradient
#: norm, a rounding residue near convergence, absolute: worst 2.1e-15 (default).
NLMPC_RTI_ATOL = 5e-15
NLMPC_NORM_ATOL = 2e-14
#: The nonlinear MPC on recorded closed-loop inputs with the Riccati terminal weight (P to MPC_RTOL), lambda
#: and yref: worst 2.5e-9 (figA_1's quasi-Newton iteration, avx2; nlmpc_5ms's real-time iteration 5.6e-17).
NLMPC_LOOP_ATOL = 3e-8


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed (Debian build-essential)")
    return c_twins.compile_twins(tmp_path_factory.mktemp("c_blocks"))


def bits(values) -> list[bytes]:
    """The IEEE bytes of each value (so that 0.0 and -0.0 differ)."""
    return [struct.pack("<d", float(v)) for v in values]


@pytest.mark.parametrize("type_name", TWINS)
def test_params_struct_is_the_declarations(type_name):
    """The C struct holds one field per declared parameter, in declaration order, with the type of the
    convention; each String choice has its code macro."""
    cls = block_class(type_name)
    expected = []
    for var in cls.all_parameters():
        field = c_twins.c_field(type_name, var)[1]
        ctype = "double" if field is c_twins.ctypes.c_double else "int"
        if var.type is str and not var.choices:
            ctype = f"char[{c_twins.STRING_LENGTHS[(type_name, var.name)]}]"
        expected.append((ctype, var.name))
    assert c_twins.header_fields(type_name) == expected
    codes = c_twins.header_codes(type_name)
    for var in cls.all_parameters():
        for code, choice in enumerate(var.choices):
            assert codes[c_twins.choice_macro(type_name, var, choice)] == code


@pytest.mark.parametrize("type_name", TWINS)
def test_default_params_are_the_declared_defaults(lib, type_name):
    """The generated ``<type>_default_params``, compiled, gives every declared default (choice codes included)."""
    cls = block_class(type_name)
    got = c_twins.default_params(lib, type_name)
    want = c_twins.fill_params(type_name, {v.name: v.default for v in cls.all_parameters()})
    for var in cls.all_parameters():
        assert getattr(got, var.name) == getattr(want, var.name), var.name


# Closed-loop recordings: (scenario, node, overrides). Every step's inputs and outputs of the Python
# block are recorded, then the C twin is fed the same inputs.
BIT_IDENTICAL_RUNS = [
    ("swingup_nlc", "supervisor", {}),
    ("swingup_nlc", "swingup", {}),
    ("swingup_simple_nlc", "swingup", {}),
    ("swingup_simple_nlc", "supervisor", {}),
    ("supervised_nlc", "supervisor", {"nodes": {"supervisor": {"parameters": {"recover": True}}}}),
    (
        "swingup_nlc",
        "supervisor",
        {
            "nodes": {
                "supervisor": {"parameters": {"calibrate": False, "wait_s": 0.5}},
                "plant": {"parameters": {"phi0": 0.05, "psi0": 2.0}},
            }
        },
    ),
]
DESIGN_RUNS = [
    ("lqr_5ms", "outer", {}),
    ("lqr_200ms", "outer", {}),
    ("lqr_25ms", "outer", {"nodes": {"outer": {"parameters": {"gain_design": "place"}}}}),
    (
        "lqr_5ms",
        "outer",
        {"nodes": {"outer": {"parameters": {"candidate": 0, "q11": 4.0, "q12": 1.0, "q22": 2.0, "r": 0.5, "discretization": "discrete"}}}},
    ),
    ("lqr4_5ms", "lqr", {}),
    ("lqr4_5ms", "lqr", {"nodes": {"lqr": {"period": 0.01, "parameters": {"friction_compensation": False}}}}),
    ("mpc1_5ms", "outer", {}),
    ("mpc2_5ms", "outer", {}),
    ("mpc1_25ms", "outer", {}),
    ("mpc1_25ms", "outer", {"nodes": {"outer": {"parameters": {"integrator": "rk4", "solver": "exact"}}}}),
    ("mpc2_25ms", "outer", {}),
    ("fig6_05_mpc2_c5_25ms", "outer", {}),
    (
        "mpc2_200ms",
        "outer",
        {"nodes": {"outer": {"parameters": {"terminal": "explicit", "p11": 30.0, "p12": 5.0, "p22": 9.0, "integrator": "rk4"}}}},
    ),
    ("mpc2_25ms", "outer", {"nodes": {"outer": {"parameters": {"solver": "exact", "gradient": "report"}}}}),
]


def record(tmp_path, scenario: str, node: str, overrides: dict, duration: float = 6.0):
    """Run a scenario with the node's Python block recording; (resolved parameters, log)."""
    from cosim.scenario import load_scenario

    log: list = []
    overrides = {"duration": duration, **overrides}
    spec = load_scenario(SCENARIOS / f"{scenario}.toml", overrides).nodes[node]
    run_scenario(SCENARIOS / f"{scenario}.toml", tmp_path, {node: recording_class(spec.fmu, log)}, overrides)
    values = block_class(spec.fmu).resolve_parameters(spec.all_parameters())
    assert len(log) > 10
    return spec.fmu, values, log


@pytest.mark.parametrize(
    "scenario, node, overrides", BIT_IDENTICAL_RUNS, ids=[f"{s}-{n}-{i}" for i, (s, n, _) in enumerate(BIT_IDENTICAL_RUNS)]
)
def test_recorded_steps_bit_identical(lib, tmp_path, scenario, node, overrides):
    type_name, values, log = record(tmp_path, scenario, node, overrides, duration=40.0)
    twin = CTwin(lib, type_name, values)
    assert bits(twin.outputs()) == bits(block_class(type_name)(**values).y)
    for tick, u, y in log:
        assert bits(twin.step(tick, u)) == bits(y), f"tick {tick}"


@pytest.mark.parametrize("scenario, node, overrides", DESIGN_RUNS, ids=[f"{s}-{n}-{i}" for i, (s, n, _) in enumerate(DESIGN_RUNS)])
def test_recorded_steps_within_design_tolerance(lib, tmp_path, scenario, node, overrides):
    """The LQR twins to OUTPUT_ATOL. An MPC's quasi-Newton iterate ends where the gradient norm falls
    below tol or where the halving line search can no longer decrease the cost within its rounding;
    either way lambda lies within |H^-1| |g| of the optimum, so the two lambdas agree to
    |H^-1| (g_python + g_c), plus, with delay = 1, what the last period's difference in the applied
    lambda moves the predicted start state and so the optimum (measured: 4.8e-8 in MPC-2 at 5 ms,
    where one side stops at a gradient of 3.4e-10 and |H^-1| = 200)."""
    type_name, values, log = record(tmp_path, scenario, node, overrides)
    twin = CTwin(lib, type_name, values)
    if type_name in ("lqr", "lqr4"):
        law_within_gain_difference(type_name, twin, values, log)
        return
    block = block_class(type_name)(**values)
    pred = block.predictor
    inverse = np.linalg.inv(np.atleast_2d(pred.Hg))
    inverse_norm = float(np.linalg.norm(inverse, 2))
    start_gain = np.asarray(pred.predict((0.0, 0.0), 1.0, block.sub_steps)) if values["delay"] else np.zeros(2)
    carry = float(np.linalg.norm(inverse @ pred.Fg @ start_gain))
    lmax = values["lambda_max"]
    previous = 0.0
    for tick, u, y in log:
        yref, lam, eta1, eta2, _, gnorm = twin.step(tick, u)
        bound = (inverse_norm * (gnorm + y[5]) + carry * previous) * (1.0 + 1e-6) + 1e-14
        assert abs(lam - y[1]) <= bound, f"tick {tick}"
        assert abs(yref - y[0]) <= block.ff * bound / math.sqrt(1.0 - lmax * lmax) + 1e-15, f"tick {tick}"
        assert bits((eta1, eta2)) == bits(y[2:4])
        previous = abs(lam - y[1])


def law_within_gain_difference(type_name: str, twin: CTwin, values: dict, log: list) -> None:
    """The LQR laws ``-K x`` on the same ``x`` differ by at most ``sum |K_c - K_py| |x|`` plus the rounding
    of the sums (a few eps of ``sum |K x|``); ``asin`` (``lqr``'s yref) stretches it by at most
    ``1 / sqrt(1 - lambda_max^2)``, the friction term and the clamp not at all (measured: 3.2e-15 rad,
    4.6e-13 V)."""
    block = block_class(type_name)(**values)
    if type_name == "lqr":
        k_py = np.array([block.K1, block.K2])
        stretch = 1.0 / math.sqrt(1.0 - values["lambda_max"] ** 2)
    else:
        k_py = np.asarray(block.K)
        stretch = 1.0
    dk = np.abs(np.asarray(twin.state_doubles(len(k_py))) - k_py)
    for tick, u, y in log:
        got = twin.step(tick, u)
        x = np.abs(np.asarray(y[2:4] if type_name == "lqr" else u[:4], dtype=float))
        bound = (float(dk @ x) + 8 * EPS * float(np.abs(k_py) @ x)) * stretch * (1.0 + 1e-9) + 1e-300
        for a, b in zip(got[:2], y[:2]):
            assert abs(a - b) <= bound, f"tick {tick}"
        if type_name == "lqr":
            assert bits(got[2:4]) == bits(y[2:4]), f"tick {tick}"


def relative(a, b) -> float:
    a, b = np.ravel(np.asarray(a, dtype=float)), np.ravel(np.asarray(b, dtype=float))
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"period": 0.025},
        {"period": 0.2},
        {"period": 0.6, "candidate": 9},
        {"candidate": 1},
        {"candidate": 0, "q11": 4.0, "q12": 1.5, "q22": 1.0, "r": 0.2, "period": 0.1},
        {"gain_design": "place"},
        {"gain_design": "place", "period": 0.4, "pole1": -0.8, "pole2": -0.8},
        {"gain_design": "place", "period": 0.025, "discretization": "continuous"},
    ],
)
def test_lqr_gains_agree(lib, params):
    block = block_class("lqr")(**params)
    twin = CTwin(lib, "lqr", block.p)
    assert relative(twin.state_doubles(2), [block.K1, block.K2]) <= LQR_RTOL


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"period": 0.01},
        {"period": 0.05, "q_phi": 10.0, "r": 0.1},
        {"q_phi": 0.0, "q_phid": 0.0, "q_psi": 0.0, "q_psid": 0.0},
        {"discretization": "discrete"},
        {"period": 0.2, "discretization": "continuous"},
    ],
)
def test_lqr4_design_agrees(lib, params):
    block = block_class("lqr4")(**params)
    twin = CTwin(lib, "lqr4", block.p)
    assert relative(twin.state_doubles(4), block.K) <= LQR4_RTOL


def test_lqr4_linearisation_bit_identical(lib):
    from pendubot_fmu.controllers.fullstate import linearize_upright
    from pendubot_fmu.model import PendubotParameters

    values = block_class("lqr4").resolve_parameters({"J1": 0.25, "g1": 1.9})
    A, B = linearize_upright(PendubotParameters.from_mapping(values))
    a, b = (c_twins.ctypes.c_double * 16)(), (c_twins.ctypes.c_double * 4)()
    lib["lqr4"].lqr4_linearize(c_twins.ctypes.byref(c_twins.fill_params("lqr4", values)), a, b)
    assert bits(a) == bits(A.ravel()) and bits(b) == bits(B.ravel())


MPC_CASES = [
    ("mpc1", {}),
    ("mpc1", {"candidate": 1}),
    ("mpc1", {"period": 0.025, "horizon": 0.5, "max_iter": 175}),
    ("mpc1", {"integrator": "rk4"}),
    ("mpc1", {"period": 0.2, "candidate": 8, "delay": 1}),
    ("mpc2", {}),
    ("mpc2", {"period": 0.025, "horizon": 0.5, "gradient": "report"}),
    ("mpc2", {"period": 0.6, "candidate": 9, "integrator": "rk4", "h_pred": 0.01}),
]


@pytest.mark.parametrize("type_name, params", MPC_CASES)
@pytest.mark.parametrize("terminal", ["riccati", "explicit"])
def test_mpc_design_agrees(lib, type_name, params, terminal):
    """Terminal weight, gradient map, prediction step and feed-forward gain. The feed-forward gain is
    closed-form in Python floats, and the prediction step's matrix products are exact (each sum has a
    zero term: the double integrator's ``A`` is nilpotent and ``B = [0, g2]``): bit-identical. The
    gradient map is a fixed sequence of products, NumPy's through BLAS: to PRODUCT_RTOL with an
    explicit terminal weight; the Riccati terminal weight is SciPy's to MPC_RTOL and carries its
    difference into the gradient map."""
    if terminal == "explicit":
        params = {**params, "terminal": "explicit", "p11": 20.0, "p12": 4.0, "p22": 7.0}
    block = block_class(type_name)(**params)
    twin = CTwin(lib, type_name, block.p)
    d = twin.state_doubles(19)
    n = block.n_lambda
    pred = block.predictor
    assert bits(d[12:16]) == bits(pred.phi.ravel()) and bits(d[16:18]) == bits(pred.gamma.ravel())
    assert bits(d[18:19]) == bits([block.ff])
    assert relative(d[0:4], block.P) <= (0.0 if terminal == "explicit" else MPC_RTOL)
    rtol = PRODUCT_RTOL if terminal == "explicit" else MPC_RTOL
    assert relative(d[4 : 4 + n * n], pred.Hg.ravel()) <= rtol
    assert relative(d[8 : 8 + 2 * n], pred.Fg.ravel()) <= rtol


MPC_STEP_CASES = [
    ("mpc1", {}),
    ("mpc1", {"period": 0.025, "ffgain": 0.0, "eps": 0.04, "delay": 1, "max_iter": 175}),
    ("mpc1", {"integrator": "rk4", "horizon": 0.2}),
    ("mpc2", {}),
    ("mpc2", {"period": 0.025, "horizon": 0.5, "delay": 1, "max_iter": 175}),
    ("mpc2", {"period": 0.2, "gradient": "report", "integrator": "rk4", "delay": 1}),
    ("mpc1", {"solver": "exact", "period": 0.2, "integrator": "rk4", "delay": 1}),
    ("mpc2", {"solver": "exact", "period": 0.025, "horizon": 0.5, "delay": 1}),
    ("mpc2", {"solver": "exact", "gradient": "report"}),
]


def mpc_inputs(k: int) -> tuple[float, float, float, float]:
    """Step ``k`` of a plausible trajectory of the pendulum near upright."""
    t = 0.01 * k
    return 0.05 * math.sin(3 * t), 0.15 * math.cos(3 * t), 0.3 * math.sin(t), 0.3 * math.cos(t)


def explicit_mpc(lib, type_name: str, params: dict):
    """An MPC block with an explicit terminal weight and its C twin."""
    block = block_class(type_name)(terminal="explicit", p11=2.0, p12=0.3, p22=1.0, **params)
    return block, CTwin(lib, type_name, block.p)


@pytest.mark.parametrize("type_name, params", MPC_STEP_CASES)
def test_mpc_steps_on_the_same_design(lib, type_name, params):
    """Given the twin's design (``H``, ``F``; the prediction step is bit-identical), the Python block's
    quasi-Newton steps are Python float arithmetic in the twin's order: bit-identical. The exact solver's
    are NumPy's ``Fg @ eta0`` and ``linalg.solve`` (BLAS and LAPACK): each side's lambda is the solution
    of a problem perturbed by its rounding, so they differ by at most
    ``2 (|H^-1| 2 eps |F| |eta0| + 8 eps cond(H) |lambda|)``, plus with ``delay = 1`` what the last
    period's difference moves the start state (measured: 3.5e-18)."""
    block, twin = explicit_mpc(lib, type_name, params)
    n = block.n_lambda
    d = twin.state_doubles(12)
    pred = block.predictor
    pred.Hg = np.array(d[4 : 4 + n * n]).reshape(n, n)
    pred.Fg = np.array(d[8 : 8 + 2 * n]).reshape(n, 2)
    block._H, block._F = pred.Hg.tolist(), pred.Fg.tolist()
    inverse = np.linalg.inv(pred.Hg)
    inverse_norm = float(np.linalg.norm(inverse, 2))
    kappa = inverse_norm * float(np.linalg.norm(pred.Hg, 2))
    f_norm = float(np.linalg.norm(pred.Fg, 2))
    start_gain = np.asarray(pred.predict((0.0, 0.0), 1.0, block.sub_steps)) if params.get("delay") else np.zeros(2)
    carry = float(np.linalg.norm(inverse @ pred.Fg @ start_gain))
    previous = 0.0
    for k in range(300):
        u = mpc_inputs(k)
        applied = block.applied
        got, want = twin.step(k * block.n_ticks, u), block.step(k * block.n_ticks, block.n_ticks, u)
        if params.get("solver") != "exact":
            assert bits(got) == bits(want), k
            continue
        eta0 = float(np.linalg.norm(block.predict(want[2:4], applied) if block.p["delay"] else want[2:4]))
        bound = (2 * (inverse_norm * 2 * EPS * f_norm * eta0 + 8 * EPS * kappa * float(np.linalg.norm(block.lam))) + carry * previous) * (
            1.0 + 1e-6
        ) + 1e-300
        assert abs(got[1] - want[1]) <= bound, k
        assert abs(got[0] - want[0]) <= block.ff * bound / math.sqrt(1.0 - block.p["lambda_max"] ** 2), k
        assert bits(got[2:]) == bits(want[2:]), k
        previous = abs(got[1] - want[1])


#: The nonlinear MPC (both solvers: the real-time iteration "rti", the report's quasi-Newton method).
NLMPC_CASES = [
    {},
    {"candidate": 8, "horizon": 0.5, "h_pred": 0.025},
    {"integrator": "euler", "period": 0.025, "horizon": 0.5, "h_pred": 0.005, "delay": 1, "newton_steps": 3},
    {"solver": "quasi-newton", "period": 0.4, "horizon": 0.8, "h_pred": 0.02, "max_iter": 200, "delay": 1, "candidate": 8},
    {"solver": "quasi-newton", "period": 0.025, "horizon": 0.5, "h_pred": 0.025, "integrator": "euler"},
]
NLMPC_EXPLICIT = {"terminal": "explicit", "p11": 2.0, "p12": 0.3, "p22": 1.0}


@pytest.mark.parametrize("params", NLMPC_CASES)
@pytest.mark.parametrize("terminal", ["riccati", "explicit"])
def test_nlmpc_design_agrees(lib, params, terminal):
    """The weights of A.12 (``diag(J^2, 1) Q``: one product of each entry is an exact zero), R and the
    feed-forward gain are bit-identical; P is the explicit one exactly, or the Riccati solution of A.11 to
    MPC_RTOL of SciPy's."""
    block = block_class("nlmpc")(**params, **(NLMPC_EXPLICIT if terminal == "explicit" else {}))
    d = CTwin(lib, "nlmpc", block.p).state_doubles(10)
    assert bits(d[4:8]) == bits(block.Q.ravel()) and bits(d[8:10]) == bits([block.R, block.ff])
    assert relative(d[0:4], block.P) <= (0.0 if terminal == "explicit" else MPC_RTOL)


@pytest.mark.parametrize("params", NLMPC_CASES)
def test_nlmpc_steps_on_the_same_design(lib, params):
    """With an explicit terminal weight (no route (b) design), 300 steps (20 with the quasi-Newton solver,
    which uses its whole budget on these inputs). The quasi-Newton solver and the prediction are Python
    float arithmetic in the twin's order: bit-identical. The real-time iteration's
    2 x 2 solves (LAPACK), its products ``G dx``, ``K dx`` (BLAS) and its gradient norm (a dot product) are
    NumPy's, rounded by the CPU's kernels: lambda within NLMPC_RTI_ATOL, the gradient norm within
    NLMPC_NORM_ATOL, the states and the step counts equal (bit for bit under the pinned numerics:
    test_mpc_bit_identical_pinned)."""
    block = block_class("nlmpc")(**params, **NLMPC_EXPLICIT)
    twin = CTwin(lib, "nlmpc", block.p)
    for k in range(300 if block.p["solver"] == "rti" else 20):
        u = mpc_inputs(k)
        got, want = twin.step(k * block.n_ticks, u), block.step(k * block.n_ticks, block.n_ticks, u)
        if block.p["solver"] == "quasi-newton":
            assert bits(got) == bits(want), k
            continue
        assert abs(got[1] - want[1]) <= NLMPC_RTI_ATOL and abs(got[0] - want[0]) <= NLMPC_RTI_ATOL, k
        assert bits(got[2:5]) == bits(want[2:5]), k
        assert abs(got[5] - want[5]) <= NLMPC_NORM_ATOL, k


@pytest.mark.parametrize("scenario", ["nlmpc_5ms", "figA_1_nlmpc_c8_400ms"])
def test_nlmpc_recorded_steps(lib, tmp_path, scenario):
    """The closed-loop inputs of the Python block (Riccati terminal weight) fed to the twin: lambda within
    NLMPC_LOOP_ATOL, the states bit-identical."""
    type_name, values, log = record(tmp_path, scenario, "outer", {}, duration=12.0)
    twin = CTwin(lib, type_name, values)
    for tick, u, y in log:
        got = twin.step(tick, u)
        assert abs(got[1] - y[1]) <= NLMPC_LOOP_ATOL and abs(got[0] - y[0]) <= NLMPC_LOOP_ATOL, f"tick {tick}"
        assert bits(got[2:4]) == bits(y[2:4]), f"tick {tick}"


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"kind": "chirp", "f_low": 0.2, "f_high": 5.0, "length": 8.0, "start": 0.5, "amplitude": 3.0},
        {"kind": "pulse", "amplitude": 6.0, "start": 0.1, "length": 0.3, "u_max": 4.0},
        {"f_step": 0.05, "f_low": 0.1, "f_high": 7.3, "psi_rest": 0.0, "psi_bound": 0.5, "amplitude": 2.5, "start": 1.0, "length": 5.0},
    ],
)
def test_excitation_bit_identical(lib, params):
    """The excitation source (multi-sine, chirp, pulse; the guard cuts and restores the voltage as the arm
    swings through psi_bound, the clamp acts) over 15 s: Python float arithmetic and libm, bit for bit."""
    rng = np.random.default_rng(0)
    block = block_class("excitation")(**params)
    twin = CTwin(lib, "excitation", block.p)
    for k in range(3000):
        u = (float(math.pi + 1.5 * math.sin(k / 300.0) + rng.normal(0, 0.05)),)
        assert bits(twin.step(k, u)) == bits(block.step(k, 1, u)), k


def supervisor_inputs(rng) -> list[tuple[float, ...]]:
    """Inputs that walk the supervisor through every event of Fig. 4.2 (0-7), with noise."""
    pi = math.pi
    phases = (
        [(0.0, 0.0, 2.5, -3.0)] * 12
        + [(0.0, 0.0, pi - 0.2, -0.5)] * 5
        + [(0.0, 0.0, pi - 0.1, -0.3)] * 5
        + [(0.0, (-1.0) ** k * 0.1, pi - 0.05, 0.01) for k in range(6)]
        + [(0.3, 2.0, pi, 0.0)] * 30
        + [(0.1, 1.0, 0.1, 0.5)] * 10
        + [(0.05, 0.0, 2.0, 1.0)] * 10
        + [(0.1, 1.0, 0.1, 0.5)] * 10
    )
    return [(phi, phid, psi, psid, float(rng.normal()), float(rng.normal())) for phi, phid, psi, psid in phases]


@pytest.mark.parametrize(
    "params",
    [
        {"wait_s": 0.1},
        {"wait_s": 0.1, "recover": True, "swingup": "simple", "catch_phid": 1.5},
        {"calibrate": False, "wait_s": 0.0},
        {"period": 0.01, "wait_s": 0.05, "speed_ki": 0.0},
    ],
)
def test_supervisor_every_event_bit_identical(lib, params):
    block = block_class("supervisor")(**params)
    twin = CTwin(lib, "supervisor", block.p)
    assert bits(twin.outputs()) == bits(block.y)
    events = set()
    for k, u in enumerate(supervisor_inputs(np.random.default_rng(3))):
        y = block.step(k * block.n_ticks, block.n_ticks, u)
        assert bits(twin.step(k * block.n_ticks, u)) == bits(y), k
        events.add(y[2])
    if params.get("calibrate", True):
        assert events >= {0, 1, 2, 3, 4, 5, 6, 7}


def test_signal_bit_identical(lib):
    cases = [
        {"kind": "step", "start": 0.5, "value": -2.5},
        {"kind": "pulse", "start": 0.1, "duration": 0.05, "value": 0.1},
        {"kind": "table", "table": " 0 1e-3 ; 0.25 -7;;0.3 1_000.5; 1.0 0"},
        {"kind": "table", "table": ""},
        {"kind": "pulse", "period": 0.025, "start": 0.05, "duration": 0.1, "value": 3.0},
    ]
    for params in cases:
        block = block_class("signal")(**params)
        twin = CTwin(lib, "signal", block.p)
        assert bits(twin.outputs()) == bits(block.y)
        for k in range(0, 300, block.n_ticks):
            assert bits(twin.step(k, ())) == bits(block.step(k, block.n_ticks, ())), (params, k)


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"noise_std": 0.01, "seed": 7},
        {"noise_std": 0.3, "seed": -123456789, "k_resp": 0.4},
        {"transport_delay": 0.02, "k_resp": 1.6, "noise_std": 0.05, "seed": 2**31 - 1},
        {"period": 0.025, "transport_delay": 0.1, "noise_std": 1.0, "seed": 0},
    ],
)
def test_channel_bit_identical(lib, params):
    block = block_class("channel")(**params)
    twin = CTwin(lib, "channel", block.p)
    rng = np.random.default_rng(5)
    for k in range(500):
        u = (float(np.sin(0.05 * k) + 0.1 * rng.standard_normal()),)
        assert bits(twin.step(k * block.n_ticks, u)) == bits(block.step(k * block.n_ticks, block.n_ticks, u)), k


SETUP_ERRORS = [
    ("lqr", {"period": 0.0075}, "period"),
    ("lqr", {"J": 0.1}, "J"),
    ("lqr", {"candidate": 12}, "candidate"),
    ("lqr", {"candidate": 0, "q11": -1.0}, "Q"),
    ("lqr", {"candidate": 0, "r": 0.0}, "R"),
    ("lqr", {"gain_design": "place", "pole1": 0.5}, "poles"),
    ("lqr4", {"J2": 0.001}, "J"),
    ("lqr4", {"period": 0.0125}, "period"),
    ("mpc1", {"horizon": 0.002}, "horizon"),
    ("mpc1", {"horizon": 0.5, "h_pred": 0.0001}, "h_pred"),
    ("mpc1", {"horizon": 0.5, "h_pred": 0.003}, "h_pred"),
    ("mpc1", {"period": 0.025, "horizon": 0.05, "h_pred": 0.01, "delay": 1}, "h_pred"),
    ("mpc1", {"max_iter": 501}, "max_iter"),
    ("mpc1", {"terminal": "explicit", "p11": -1.0}, "P"),
    ("mpc1", {"candidate": 10}, "candidate"),
    ("mpc1", {"J1": 0.001}, "J"),
    ("mpc2", {"horizon": 0.005}, "horizon"),
    ("mpc2", {"horizon": 0.015}, "h_pred"),
    ("mpc2", {"period": 0.01, "max_iter": 1001}, "max_iter"),
    ("nlmpc", {"horizon": 0.005}, "horizon"),
    ("nlmpc", {"horizon": 0.5, "h_pred": 0.003}, "h_pred"),
    ("nlmpc", {"terminal": "explicit", "p22": -1.0}, "P"),
    ("nlmpc", {"horizon": 0.5, "newton_steps": 9}, "newton_steps"),
    ("nlmpc", {"solver": "quasi-newton", "period": 0.025, "horizon": 0.5, "max_iter": 7}, "max_iter"),
    ("nlmpc", {"J2": 0.001}, "J"),
    ("excitation", {"f_low": 4.0}, "f_low"),
    ("excitation", {"period": 0.0125}, "period"),
    ("supervisor", {"period": 0.003}, "period"),
    ("iofl_swingup", {"J": 0.07}, "J"),
    ("simple_swingup", {"period": 0.0101}, "period"),
    ("signal", {"start": 0.0025}, "start"),
    ("signal", {"kind": "pulse", "start": 1.0}, "duration"),
    ("signal", {"kind": "table", "table": "0 1; 0.0025 2"}, "table"),
    ("signal", {"kind": "table", "table": "0 1; 0 2"}, "table"),
    ("signal", {"kind": "table", "table": "0 1 2"}, "table"),
    ("signal", {"kind": "table", "table": "0 0x10"}, "table"),
    ("signal", {"kind": "table", "table": "0.5 nan"}, "table"),
    ("channel", {"transport_delay": 0.0075}, "transport_delay"),
    ("channel", {"period": 0.01, "transport_delay": 0.015}, "transport_delay"),
]


@pytest.mark.parametrize("type_name, params, field", SETUP_ERRORS, ids=[f"{t}-{f}-{i}" for i, (t, _, f) in enumerate(SETUP_ERRORS)])
def test_setup_error_names_the_parameter(lib, type_name, params, field):
    """Both refuse the parameters; the C twin's one line starts with the parameter the Python block names."""
    with pytest.raises(ParameterError) as python:
        block_class(type_name)(**params)
    assert python.value.field == field
    cls = block_class(type_name)
    values = {v.name: v.default for v in cls.all_parameters()}
    values.update({k: cls.resolve_parameters({k: v})[k] for k, v in params.items()})
    with pytest.raises(ParameterError) as twin:
        CTwin(lib, type_name, values)
    assert twin.value.field == field
    assert "\n" not in str(twin.value)


def test_lqr_without_stabilising_solution_is_refused(lib):
    """Weights that leave the double integrator undetectable: SciPy returns its marginal solution
    (K1 of the size of the rounding, a closed-loop pole at 0), the C twin refuses them naming Q."""
    values = block_class("lqr").resolve_parameters({"candidate": 0, "q11": 0.0, "q12": 0.0, "q22": 1.0})
    block_class("lqr")(**values)
    with pytest.raises(ParameterError) as twin:
        CTwin(lib, "lqr", values)
    assert twin.value.field == "Q"


def test_channel_delay_beyond_the_twin_limit_is_refused(lib):
    limit = int(re.search(r"#define CHANNEL_MAX_DELAY (\d+)", c_twins.c_header("channel").read_text()).group(1))
    values = block_class("channel").resolve_parameters({"transport_delay": 0.005 * (limit + 1)})
    with pytest.raises(ParameterError, match="at most"):
        CTwin(lib, "channel", values)


EXPLICIT_TERMINAL = {"nodes": {"outer": {"parameters": {"terminal": "explicit", "p11": 20.0, "p12": 5.0, "p22": 9.0}}}}


def scenario_mismatch(lib, out_dir: Path, scenario: str, nodes: tuple[str, ...], overrides: dict | None) -> str:
    """Run a shipped scenario with and without its ``nodes`` as C twins: ``""`` when the rows are
    bit-identical, else the first differing row and columns."""
    from cosim.scenario import load_scenario

    path = SCENARIOS / f"{scenario}.toml"
    spec = load_scenario(path, overrides)
    header, python_rows, ok = run_scenario(path, out_dir / "py", overrides=overrides)
    _, c_rows, c_ok = run_scenario(path, out_dir / "c", {n: twin_class(lib, spec.nodes[n].fmu) for n in nodes}, overrides)
    if not (ok and c_ok) or len(python_rows) != round(spec.duration / 0.005) + 1 or len(c_rows) != len(python_rows):
        return f"{scenario}: ok {ok} / {c_ok}, {len(python_rows)} / {len(c_rows)} rows"
    for i, (c_row, python_row) in enumerate(zip(c_rows, python_rows)):
        if bits(c_row) != bits(python_row):
            return f"{scenario}: row {i} differs in {[h for h, a, b in zip(header, c_row, python_row) if a != b]}"
    return ""


@pytest.mark.parametrize(
    "scenario, nodes",
    [("supervised_nlc", ("supervisor", "swingup")), ("swingup_simple_nlc", ("supervisor", "swingup")), ("ident_free_swing", ("exc",))],
)
def test_scenario_rows_bit_identical_with_twins(lib, tmp_path, scenario, nodes):
    """A shipped scenario with its nodes of these blocks replaced by their C twins gives the same rows."""
    assert scenario_mismatch(lib, tmp_path, scenario, nodes, None) == ""


def pinned_mismatches(libs, out_dir: Path) -> list[str]:
    """What differs between the MPC twins with an explicit terminal weight and the Python blocks (run in
    a process with the pinned numerics): the designs of MPC_CASES, the steps of MPC_STEP_CASES (each
    side with its own design) and the rows of ``mpc2_5ms``."""
    found = []
    for type_name, params in MPC_CASES:
        block = block_class(type_name)(**params, terminal="explicit", p11=20.0, p12=4.0, p22=7.0)
        d, n = CTwin(libs, type_name, block.p).state_doubles(12), block.n_lambda
        if bits(d[4 : 4 + n * n] + d[8 : 8 + 2 * n]) != bits(list(block.predictor.Hg.ravel()) + list(block.predictor.Fg.ravel())):
            found.append(f"design {type_name} {params}")
    for type_name, params in MPC_STEP_CASES:
        block, twin = explicit_mpc(libs, type_name, params)
        for k in range(300):
            if bits(twin.step(k * block.n_ticks, mpc_inputs(k))) != bits(block.step(k * block.n_ticks, block.n_ticks, mpc_inputs(k))):
                found.append(f"steps {type_name} {params} from step {k}")
                break
    for params in NLMPC_CASES:
        block = block_class("nlmpc")(**params, **NLMPC_EXPLICIT)
        twin = CTwin(libs, "nlmpc", block.p)
        for k in range(300 if block.p["solver"] == "rti" else 20):
            if bits(twin.step(k * block.n_ticks, mpc_inputs(k))) != bits(block.step(k * block.n_ticks, block.n_ticks, mpc_inputs(k))):
                found.append(f"steps nlmpc {params} from step {k}")
                break
    found.append(scenario_mismatch(libs, out_dir, "mpc2_5ms", ("outer",), EXPLICIT_TERMINAL))
    found.append(scenario_mismatch(libs, out_dir, "nlmpc_5ms", ("outer",), EXPLICIT_TERMINAL))
    return [f for f in found if f]


def test_mpc_bit_identical_pinned(lib, tmp_path):
    """Under the pinned numerics (OpenBLAS's kernels without fused multiply-adds, the same bits on every
    x86-64 CPU) the MPC twins with an explicit terminal weight are the Python blocks bit for bit: every
    design, every step of either solver (the nonlinear MPC's too), and the rows of ``mpc2_5ms`` and
    ``nlmpc_5ms`` with the twin as their outer loop.
    The twin rounds its products as written, which are these kernels' bits."""
    from pinned_numerics import pinned_env

    libdir = Path(lib["mpc1"]._name).parent
    done = subprocess.run(
        [sys.executable, __file__, "pinned", str(libdir), str(tmp_path)], env=pinned_env(), capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.splitlines()[-1]) == []


def twinned_scenarios() -> list[str]:
    """The shipped scenarios with at least one node of a block of TWINS."""
    from cosim.scenario import load_scenario

    return [p.stem for p in sorted(SCENARIOS.glob("*.toml")) if any(n.fmu in TWINS for n in load_scenario(p).nodes.values())]


#: Scenarios whose rows follow the last bit of the Riccati terminal weight: in figA_2 (the quasi-Newton solver
#: at 0.6 s) the Python block alone, with P multiplied by 1 + eps, ends 0.036 rad of phi and 2.9 V of inner.u
#: away from its own run (measured), and SciPy's P differs by an ulp between the numerics settings.
TERMINAL_WEIGHT_SENSITIVE = {"figA_2_nlmpc_c8_600ms"}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", twinned_scenarios())
def test_every_twinned_scenario(lib, tmp_path, scenario):
    """Every shipped scenario with its nodes of these blocks as C twins (docs/c_blocks.md, "What the
    differences do"): bit-identical rows with the design-free twins; with a route (b) design the plant
    and filter columns bit-identical (the differences stay below the DAC's step) and the twins' and the
    inner loop's outputs within 1e-5 (the largest measured over the four numerics settings: 1.3e-6 V
    of inner.u in mpc2_5ms). The scenarios of TERMINAL_WEIGHT_SENSITIVE give the same outcome and number of
    rows; their rows are compared under the pinned numerics (tests/test_cfmu.py)."""
    from cosim.scenario import load_scenario

    path = SCENARIOS / f"{scenario}.toml"
    twinned = {n: node.fmu for n, node in load_scenario(path).nodes.items() if node.fmu in TWINS}
    header, python_rows, ok = run_scenario(path, tmp_path / "py")
    _, c_rows, c_ok = run_scenario(path, tmp_path / "c", {n: twin_class(lib, t) for n, t in twinned.items()})
    assert ok == c_ok and len(c_rows) == len(python_rows)
    if scenario in TERMINAL_WEIGHT_SENSITIVE:
        return
    designed = [n for n, t in twinned.items() if t in ("lqr", "lqr4", "mpc1", "mpc2", "nlmpc")]
    loose = {i for i, name in enumerate(header) if name.split(".")[0] in designed + ["inner"]} if designed else set()
    for c_row, python_row in zip(c_rows, python_rows):
        for i, (a, b) in enumerate(zip(c_row, python_row)):
            if i in loose:
                assert abs(a - b) <= 1e-5, header[i]
            else:
                assert bits([a]) == bits([b]), header[i]


def test_states_are_plain_data():
    """Every state struct of these twins (and the structs they embed) holds no pointer, so that a copy of
    it is a copy of the block (the FMU state and its serialisation)."""
    headers = {c_twins.c_header(t) for t in TWINS} | {c_twins.C_BLOCKS / h for h in ("mpc_common.h", "swingup.h", "pb_random.h")}
    bodies = 0
    for header in headers:
        text = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
        for body, name in re.findall(r"typedef struct \{([^{}]*)\}\s*(\w+);", text):
            if not name.endswith("_params"):
                bodies += 1
                assert "*" not in body, f"{header.name}: {name} holds a pointer"
    assert bodies >= 8


def test_firmware_plant_defaults_are_generated():
    """The eq. 2.1 defaults the firmware compiles (pendubot_fmu/c/sim/plant_defaults.h) are the plant block's
    Var defaults: the committed header is the generator's text."""
    assert cbuild.PLANT_DEFAULTS.read_text() == cbuild.plant_defaults_header(), (
        "regenerate: .venv/bin/python -c 'from pendubot_fmu.fmi import cbuild; "
        "cbuild.PLANT_DEFAULTS.write_text(cbuild.plant_defaults_header())'"
    )


def test_no_twin_writes_its_own_defaults():
    """No C twin assigns a default of its own: ``<type>_default_params`` exists only as generated code."""
    for path in sorted(c_twins.C_BLOCKS.glob("*.[ch]")):
        assert "_default_params" not in path.read_text(), path.name


def test_wheel_holds_every_c_source(tmp_path):
    """A wheel of the package holds every file a C FMU build copies into ``sources/``, and the plant's C FMU
    (the one with the eq. 2.1 sources of ``pendubot_fmu/c/sim``) builds from the unpacked wheel alone."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed (Debian build-essential)")
    src = tmp_path / "src"
    for name in ("pendubot_fmu", "cosim", "pendubot"):
        shutil.copytree(c_twins.ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copyfile(c_twins.ROOT / name, src / name)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", "--no-index", "-w", str(wheels), str(src)],
        check=True,
        capture_output=True,
    )
    installed = tmp_path / "installed"
    with zipfile.ZipFile(next(wheels.glob("*.whl"))) as wheel:
        names = set(wheel.namelist())
        wheel.extractall(installed)
    package = Path(cbuild.PACKAGE_DIR)
    for type_name in cbuild.twins():
        for path in [*cbuild.source_files(type_name).values(), cbuild.module_of(type_name)[1]]:
            assert f"pendubot_fmu/{path.relative_to(package).as_posix()}" in names, path
    build = (
        "import sys; from pendubot_fmu.fmi import cbuild; "
        "assert cbuild.PACKAGE_DIR.is_relative_to(sys.argv[1]), cbuild.PACKAGE_DIR; "
        "print(cbuild.build(sys.argv[2], types=['plant'], windows=False, versions=('2.0',))[0])"
    )
    done = subprocess.run(
        [sys.executable, "-c", build, str(installed), str(tmp_path / "fmus")],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(installed)},
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(done.stdout.strip()) as fmu:
        assert {"sources/sim/plant.c", "sources/blocks/plant_defaults.h", "binaries/linux64/PendubotPlant.so"} <= set(fmu.namelist())


if __name__ == "__main__" and sys.argv[1:2] == ["pinned"]:
    twins = {t: c_twins.ctypes.CDLL(str(Path(sys.argv[2]) / f"c_twin_{t}.so")) for t in TWINS}
    print(json.dumps(pinned_mismatches(twins, Path(sys.argv[3]))))
