"""``pendubot hil``: the scenario's controller FMUs against the rig (hardware in the loop)."""
from __future__ import annotations

import math
import sys

from pendubot_fmu.blocks import ParameterError, tick_time, ticks_of

from . import scenarios


def register(subparsers) -> None:
    """Add the ``hil`` command."""
    p = subparsers.add_parser("hil", help="run a scenario's controller FMUs against the rig (hardware in the loop)")
    p.add_argument("scenario", help="scenario TOML file or shipped scenario name; its plant node is the rig")
    p.add_argument("--rig", required=True, help="serial:PATH[@BAUD] or udp:HOST:PORT")
    p.add_argument("--mode", choices=("fmu", "inprocess"), default="fmu", help="controllers as FMUs (default) or blocks")
    p.add_argument("--out", default="results", help="log folder (default: results)")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.add_argument("--duration", type=float, help="run time in s (default: the scenario's duration)")
    p.add_argument("--timeout-ms", type=float, default=10.0, help="sensor timeout per sample in ms (default 10)")
    p.add_argument("--max-overruns", type=int, default=5, help="consecutive overruns that stop the run (default 5)")
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling and CPU affinity")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run against the rig; 0 when completed, 1 after a safety stop, 2 on bad input."""
    from cosim.hil.master import HilLimits, run_hil
    from cosim.hil.rig import RigError, open_rig
    from cosim.scenario import Port, ScenarioError, load_scenario

    try:
        scenario = load_scenario(scenarios.resolve(args.scenario))
        if args.duration is not None:
            scenario.n_ticks = ticks_of(args.duration, "--duration")
    except (ScenarioError, ParameterError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    if args.mode == "fmu":
        from pendubot_fmu.fmi.build import build

        build(args.fmu_dir, types=[t for t in scenario.block_types if t != "plant"])
    try:
        rig = open_rig(args.rig, timeout=args.timeout_ms / 1000)
    except (ValueError, RigError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    plant = next((n.name for n in scenario.nodes.values() if n.fmu == "plant"), "plant")
    limits = HilLimits(psi_max=scenario.limits.get(Port(plant, "psi"), math.inf), max_overruns=args.max_overruns)
    try:
        result = run_hil(scenario, rig, args.out, args.fmu_dir, args.mode, limits, realtime=not args.no_rt)
    except (ValueError, OSError) as exc:
        print(f"pendubot hil: {exc}", file=sys.stderr)
        return 2
    if result.ok:
        print(f"{scenario.name}: HIL completed, {tick_time(result.ticks):g} s, {result.overruns} overruns "
              f"({result.realtime}); log: {result.csv_path}")
        return 0
    print(f"pendubot hil: {scenario.name}: STOPPED at {result.message} (0 V, motor disabled; log: {result.csv_path})",
          file=sys.stderr)
    return 1
