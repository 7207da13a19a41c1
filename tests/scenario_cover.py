"""One shipped scenario per feature of the FMU path: the scenarios the FMU-mode and libcosim checks run.

Run through FMUs (fmpy's FMI 2.0 calls, or libcosim on the SSP export), a scenario takes the path of
its in-process run except where its nodes and signals reach the FMI boundary: which block each FMU
wraps, which parameters are set through ``fmi2Set*`` (each block declares their FMI types), the
communication step of each period (``period`` ticks of 5 ms, a multi-period step when the master
sub-samples), the output delay, the disturbances (a master-side input in fmpy, a signal-source FMU in
libcosim) and the loss-of-control stop of an ordering the scenario is known to lose control under.
:func:`features` lists them for one scenario; :func:`covering` picks a subset of scenarios whose
features together are those of all of them, so that a check run on that subset exercises every
feature that a run of every scenario would.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "cosim" / "scenarios"

#: A feature: ``("block", fmu)``, ``("parameter", fmu, name)``, ``("period", ticks)``,
#: ``("sub-sampled", fmu)``, ``("delay", fmu)``, ``("disturbance", kind)`` or ``("loses control", ordering)``.
Feature = tuple


@functools.cache
def shipped(name: str):
    """The shipped scenario ``name`` (without .toml), loaded once per process."""
    from cosim.scenario import load_scenario

    return load_scenario(SCENARIOS / f"{name}.toml")


def features(scenario, ordering: str) -> frozenset[Feature]:
    """The features of the FMU path that ``scenario`` exercises when run with ``ordering``.

    Parameters
    ----------
    scenario : cosim.scenario.Scenario
        A loaded scenario.
    ordering : {"gauss-seidel", "jacobi"}
        The ordering of the run (its loss-of-control stop is a feature where the scenario lists the
        ordering in ``unstable_under``).

    Returns
    -------
    frozenset of tuple
        See :data:`Feature`; an external node's block is ``"external"``.
    """
    found: set[Feature] = set()
    for node in scenario.nodes.values():
        block = "external" if node.source is not None else node.fmu
        found.add(("block", block))
        found.update(("parameter", block, name) for name in node.parameters)
        found.add(("period", node.n_ticks))
        if node.n_ticks > 1:
            found.add(("sub-sampled", block))
        if node.delay:
            found.add(("delay", block))
    found.update(("disturbance", d.kind) for d in scenario.disturbances)
    if ordering in scenario.unstable_under:
        found.add(("loses control", ordering))
    return frozenset(found)


def activations(scenario) -> int:
    """Node steps of ``scenario`` over its duration: the tie-break of :func:`covering` (fewer is cheaper)."""
    return sum(-(-scenario.n_ticks // node.n_ticks) for node in scenario.nodes.values())


def covering(names: Iterable[str], ordering: str) -> list[str]:
    """A subset of the shipped scenarios ``names`` whose :func:`features` together are all of theirs.

    Greedy: repeatedly the scenario with the most features not yet covered, ties broken by fewer
    :func:`activations`, then by name; stops when every feature is covered.

    Returns
    -------
    list of str
        The chosen names, sorted.
    """
    loaded = {name: shipped(name) for name in names}
    of = {name: features(s, ordering) for name, s in loaded.items()}
    missing = set().union(*of.values())
    chosen: list[str] = []
    while missing:
        best = min(of, key=lambda n: (-len(of[n] & missing), activations(loaded[n]), n))
        chosen.append(best)
        missing -= of[best]
    return sorted(chosen)
