"""``pendubot export-ssp``: a scenario graph as an SSP archive."""
from __future__ import annotations

import sys

from . import scenarios


def register(subparsers) -> None:
    """Add the ``export-ssp`` command."""
    p = subparsers.add_parser("export-ssp", help="write a scenario as an SSP archive (SystemStructure.ssd and the FMUs)")
    p.add_argument("scenario", help="scenario TOML file or shipped scenario name")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    p.add_argument("--fmu-dir", help="folder of the FMUs (default: fmus, with --fmu-kind c fmus/c)")
    p.add_argument("--fmu-kind", choices=("python", "c"),
                   help="pack the pythonfmu FMUs or the C twins (default: the scenario's fmu_kind)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Export; 2 with a one-line reason for what SSP cannot express."""
    from cosim.scenario import ScenarioError, load_scenario
    from cosim.ssp import SspError, export_ssp

    try:
        scenario = load_scenario(scenarios.resolve(args.scenario))
        scenarios.warn_if_unstable_under_jacobi("export-ssp", scenario)
        kind = args.fmu_kind or scenario.fmu_kind
        path = export_ssp(scenario, args.out, args.fmu_dir or ("fmus/c" if kind == "c" else "fmus"), kind)
    except (ScenarioError, SspError) as exc:
        print(f"pendubot export-ssp: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0
