"""``pendubot export-ssp``: a scenario graph as an SSP archive."""
from __future__ import annotations

import sys

from . import scenarios


def register(subparsers) -> None:
    """Add the ``export-ssp`` command."""
    p = subparsers.add_parser("export-ssp", help="write a scenario as an SSP archive (SystemStructure.ssd and the FMUs)")
    p.add_argument("scenario", help="scenario TOML file or shipped scenario name")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    p.add_argument("--fmu-dir", default="fmus", help="folder of the FMUs (default: fmus)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Export; 2 with a one-line reason for what SSP cannot express."""
    from cosim.scenario import ScenarioError, load_scenario
    from cosim.ssp import SspError, export_ssp

    try:
        scenario = load_scenario(scenarios.resolve(args.scenario))
        scenarios.warn_if_unstable_under_jacobi("export-ssp", scenario)
        path = export_ssp(scenario, args.out, args.fmu_dir)
    except (ScenarioError, SspError) as exc:
        print(f"pendubot export-ssp: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0
