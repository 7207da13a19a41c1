"""Per-call solve time of the outer loops on the same recorded states, against CasADi + IPOPT.

The states are the filtered states of the NLC cascade (``nlc_5ms``, 15 s, with the finger
touch), recorded once in-process. Each controller then runs over the same states in
sequence (so warm starts act as in closed loop) and the time of every call of its ``step``
is measured (wall and thread CPU time; a controller slower than the base rate from
:data:`STARTS` starting states). The same optimisation problems (cost, discretisation,
bounds) are also built in CasADi and solved by IPOPT, warm-started from the previous
solution, on every ``--stride``-th state. Printed: p50 and p99 per call in microseconds, the
ratio IPOPT / ours, and for the nonlinear MPC the largest relative excess of our cost over
IPOPT's optimum on the same states, and the latency of the real-time iteration (state in
to output out, without the preparation for the next call).

Targets: MPC-1 <= 50 us and MPC-2 <= 100 us p50, each >= 10x faster than the general tool;
the nonlinear MPC >= 5x faster than IPOPT at p50 with p99 <= 2 p50 and its cost within
1e-6 of IPOPT's optimum, and at the 5 ms base rate within 1 ms at p99 (a fifth of the tick,
docs/benchmarks.md). The report's C code took 150 us (NLC), 500 us (MPC-1), up to 30 000 us (MPC-2).

Usage: ``python benchmarks/mpc_solve.py [--stride 10] [--json FILE]`` (CasADi: ``pip install '.[bench]'``);
``--json`` also writes the rows as JSON (``pendubot reproduce`` reads them for its compute-time table).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.master import run  # noqa: E402
from cosim.results import read_csv  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402
from pendubot_fmu.controllers import NLCOuter  # noqa: E402
from pendubot_fmu.controllers.constrained import ConstrainedMPC  # noqa: E402
from pendubot_fmu.controllers.mpc import MPC1, MPC2, NonlinearMPC  # noqa: E402

#: Starting states of a controller slower than the base rate (each a fresh block over the states a period apart).
STARTS = 8

CONTROLLERS = {
    "NLC (5 ms)": lambda: NLCOuter(gain_design="lqr", candidate=5),
    "MPC-1 (5 ms, T = 5 ms, 20 it)": lambda: MPC1(candidate=5),
    "MPC-2 (25 ms, T = 0.5 s, 175 it)": lambda: MPC2(period=0.025, horizon=0.5, max_iter=175, candidate=5),
    "MPC-2 as in the report (25 ms, gradient = report)": lambda: MPC2(
        period=0.025, horizon=0.5, max_iter=175, candidate=5, gradient="report"
    ),
    "nonlinear MPC (0.4 s, T = 0.8 s, rti, 2 steps)": lambda: NonlinearMPC(
        period=0.4, horizon=0.8, h_pred=0.02, candidate=8, newton_steps=2
    ),
    "nonlinear MPC (0.4 s, T = 0.8 s, report's quasi-Newton)": lambda: NonlinearMPC(
        period=0.4, horizon=0.8, h_pred=0.02, candidate=8, solver="quasi-newton", max_iter=200
    ),
    "nonlinear MPC (5 ms, T = 0.5 s, rti, 2 steps)": lambda: NonlinearMPC(
        period=0.005, horizon=0.5, h_pred=0.025, candidate=8, newton_steps=2
    ),
    "constrained MPC (5 ms, 10 moves, T = 1 s)": lambda: ConstrainedMPC(candidate=5),
}


def record_states() -> np.ndarray:
    """Filtered states [phi, phid, psi, psid] of the NLC cascade, one row per 5 ms."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rec.toml"
        path.write_text(
            f'extends = "{(ROOT / "cosim" / "scenarios" / "nlc_5ms.toml").as_posix()}"\nname = "rec"\n'
            'record = ["filter.phi", "filter.phid", "filter.psi", "filter.psid"]\n'
        )
        result = run(load_scenario(path), "inprocess", tmp, plot=False, progress=False)
        data = read_csv(result.csv_path)
    return np.column_stack([data[f"filter.{v}"] for v in ("phi", "phid", "psi", "psid")])


def time_ours(make, states: np.ndarray) -> dict[str, np.ndarray]:
    """Wall and CPU time (us) of every ``step`` call over the states, one call per period.

    A controller slower than the base rate runs :data:`STARTS` times, fresh, from as many
    starting states (so that its p99 rests on some hundred calls). With the real-time
    iteration, ``latency`` is the wall time from the state in to the output out: the
    call without the preparation for the next one. ``lam`` and ``eta`` hold the solutions
    and the initial states of the first sequence.
    """
    first = make()
    stride = first.n_ticks
    wall, cpu, latency, lam, eta = [], [], [], [], []
    for start in sorted({round(i * stride / STARTS) for i in range(STARTS)}) if stride > 1 else [0]:
        block = make() if start else first
        prep = [0.0]
        if getattr(block, "rti", None) is not None:
            prepare = block.rti.prepare_next

            def timed(prepare=prepare, prep=prep):
                t0 = time.perf_counter()
                prepare()
                prep[0] = time.perf_counter() - t0

            block.rti.prepare_next = timed
        for k, u in enumerate(states[start::stride].tolist()):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            block.step(k * stride, stride, u)
            t1 = time.perf_counter()
            cpu.append(time.thread_time() - c0)
            wall.append(t1 - t0)
            latency.append(t1 - t0 - prep[0])
            if not start and isinstance(block, NonlinearMPC):
                lam.append(list(block.lam))
                eta.append(block.states(*u))
    us = {name: np.array(v) * 1e6 for name, v in (("wall", wall), ("cpu", cpu), ("latency", latency))}
    return {**us, "lam": np.array(lam), "eta": np.array(eta)}


def casadi_solver(block):
    """The block's optimisation problem in CasADi, solved by IPOPT: ``solve(state) -> seconds``."""
    import casadi as ca

    n = block.n_lambda
    lam = ca.MX.sym("lam", n)
    par = ca.MX.sym("p", 4)  # eta0 (2), phi0, psi0
    h = block.p["h_pred"]
    if isinstance(block, NonlinearMPC):
        J, g2 = block.model.J, block.model.g2
        x = par[:2]
        cost = 0
        Q = ca.DM(block.Q)

        def f(x, lp):
            return ca.vertcat(x[1] / (J * ca.cos(x[0] - ca.asin(lp))), g2 * lp)

        for p in block.pieces:
            lp = lam[p]
            k1 = f(x, lp)
            k2 = f(x + h / 2 * k1, lp)
            k3 = f(x + h / 2 * k2, lp)
            k4 = f(x + h * k3, lp)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            cost += 0.5 * h * (ca.mtimes([x.T, Q, x]) + block.R * lp**2)
        cost += 0.5 * ca.mtimes([x.T, ca.DM(block.P), x])
    else:
        pred = block.predictor
        eta0 = par[:2]
        cost = 0.5 * ca.mtimes([lam.T, ca.DM(pred.H), lam]) + ca.mtimes([lam.T, ca.DM(pred.F), eta0])
    g = ca.MX.zeros(0, 1)
    lmax = block.p["lambda_max"]
    if isinstance(block, ConstrainedMPC):
        m = block.model
        c0 = ca.cos(par[3] - par[2])
        jump = c0 + m.J2 / m.J
        arm = (
            ca.mtimes(ca.DM(block._eta1_rows), lam)
            + ca.mtimes(ca.DM(block._eta1_free), par[:2])
            + (math.cos(block.p["psi_max"]) - jump) * ca.mtimes(ca.DM(block.onehot), lam)
            + jump * par[2]
        )
        g = arm
    nlp = {"x": lam, "p": par, "f": cost, "g": g}
    solver = ca.nlpsol(
        "s", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.warm_start_init_point": "yes"}
    )
    bound = math.sin(block.p["psi_max"]) if isinstance(block, ConstrainedMPC) else 0.0
    warm = [np.zeros(n)]

    def solve(state):
        """IPOPT from the last solution: ``(seconds, solution)``."""
        phi, phid, psi, psid = state
        eta = block.states(phi, phid, psi, psid)
        args = dict(x0=warm[0], p=[eta[0], eta[1], phi, psi], lbx=-lmax, ubx=lmax)
        if isinstance(block, ConstrainedMPC):
            args.update(lbg=-bound, ubg=bound)
        t0 = time.perf_counter()
        sol = solver(**args)
        elapsed = time.perf_counter() - t0
        warm[0] = np.array(sol["x"]).ravel()
        return elapsed, warm[0]

    return solve


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stride", type=int, default=10, help="IPOPT solves every stride-th state (default 10)")
    parser.add_argument("--json", metavar="FILE", help="also write the rows (name, calls, p50_us, p99_us) as JSON")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    states = record_states()
    try:
        import casadi  # noqa: F401

        have_casadi = True
    except ImportError:
        have_casadi = False
        print("CasADi is not installed (pip install '.[bench]'): the comparison is skipped")
    print(
        f"{len(states)} recorded states of nlc_5ms; times per call in microseconds (wall; CPU: the calling "
        f"thread's CPU time, without the time the machine ran other jobs); cost gap: the largest relative excess of "
        f"our cost over IPOPT's optimum (the block's cost function at both solutions)"
    )
    print(
        f"{'controller':<58} {'calls':>6} {'p50':>8} {'p99':>8} {'CPU p50':>8} {'CPU p99':>8} {'IPOPT p50':>10} "
        f"{'IPOPT p99':>10} {'ratio p50':>10} {'cost gap':>9}"
    )
    rows = []
    for name, make in CONTROLLERS.items():
        ours = time_ours(make, states)
        wall = ours["wall"]
        rows.append({"name": name, "calls": len(wall), "p50_us": float(np.percentile(wall, 50)), "p99_us": float(np.percentile(wall, 99))})
        line = (
            f"{name:<58} {len(wall):6d} {np.percentile(wall, 50):8.1f} {np.percentile(wall, 99):8.1f} "
            f"{np.percentile(ours['cpu'], 50):8.1f} {np.percentile(ours['cpu'], 99):8.1f}"
        )
        if have_casadi and name != "NLC (5 ms)":
            block = make()
            solve = casadi_solver(block)
            stride = block.n_ticks
            every = max(1, args.stride // stride) if stride < args.stride else 1
            solved = [solve(s) for s in states[::stride][::every]]
            ipopt = np.array([t for t, _ in solved]) * 1e6
            line += (
                f" {np.percentile(ipopt, 50):10.0f} {np.percentile(ipopt, 99):10.0f}"
                f" {np.percentile(ipopt, 50) / np.percentile(wall, 50):9.1f}x"
            )
            if isinstance(block, NonlinearMPC):
                # the same cost function (the block's) at our solution and at IPOPT's, on the same states
                gaps = [
                    (block.cost(lam, eta) - block.cost(x, eta)) / block.cost(x, eta)
                    for lam, eta, (_, x) in zip(ours["lam"][::every], ours["eta"][::every], solved)
                ]
                line += f" {max(gaps):9.1e}"
        print(line)
        if name.endswith("steps)"):
            latency = ours["latency"]
            print(
                f"{'  state in -> lambda out (without the preparation)':<58} {len(latency):6d} "
                f"{np.percentile(latency, 50):8.1f} {np.percentile(latency, 99):8.1f}"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
