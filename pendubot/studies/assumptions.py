"""Modelling assumptions a claim's verdict may hinge on, as scenario overrides (report 5.1, 5.4, 6.6).

``model`` is the project's plant and loop as shipped: the arm friction of Table 5.1 in the
plant and exactly compensated by eq. 2.2, a 12-bit DAC and 14-bit encoders, the
Butterworth cut-off of eq. 5.2 (15.9 Hz at eps = 0.05), and a sub-sampled outer loop whose
result is applied at the next sub-sample (docs/report_notes.md item 12). Each other variant changes
one of these; :func:`overrides` turns a variant into the overrides of a given scenario
(only for the nodes that scenario has).
"""
from __future__ import annotations

from cosim.scenario import load_scenario

from .runs import SCENARIO_DIR

#: Table 5.1 friction.
B1, C1 = 0.5, 2.41

VARIANTS: dict[str, str] = {
    "model": "the shipped model: Table 5.1 friction compensated exactly (eq. 2.2), 12-bit DAC, 14-bit encoders, "
             "15.9 Hz filter (eq. 5.2), sub-sampled result applied at the next sub-sample",
    "no_friction": "no arm friction in the plant (and none compensated)",
    "no_quantisation": "no DAC quantisation, 30-bit encoders",
    "ideal": "no friction and no quantisation",
    "friction_drift": "plant friction 20 % below Table 5.1 (b1 = 0.4, c1 = 1.93) while eq. 2.2 still compensates "
                      "Table 5.1: the drift of 5.1.2 ('the friction seemed to decrease')",
    "friction_under": "plant friction 20 % above Table 5.1 (b1 = 0.6, c1 = 2.89): under-compensation",
    "friction_drift_adaptive": "friction_drift with the inner loop's adaptive friction (adapt_friction: b1, c1 "
                               "estimated online, docs/identification.md)",
    "friction_under_adaptive": "friction_under with the inner loop's adaptive friction (adapt_friction: b1, c1 "
                               "estimated online, docs/identification.md)",
    "filter_20hz": "filter cut-off 20 Hz (the value the text of 5.1.3 says was used) instead of eq. 5.2's 15.9 Hz",
    "no_delay": "the sub-sampled outer loop's result applied at once (no computation delay of one sub-sample)",
    "mpc2_full": "MPC-2 with the gradient of J (lambda1 sees P) instead of the report's gradient structure",
    "mpc2_report": "MPC-2 with the report's gradient structure (lambda1 sees only Q)",
    "light_touch": "a finger touch of half the force (0.05 N m for 0.1 s; 6: 'this touch differed in force')",
}

#: The variants tried when a verdict is not 'reproduced'.
FLIP_CANDIDATES = ("no_friction", "no_quantisation", "ideal", "friction_drift", "friction_under",
                   "friction_drift_adaptive", "friction_under_adaptive", "filter_20hz", "no_delay", "mpc2_full",
                   "light_touch")

_NODES: dict[str, dict[str, tuple[str, int]]] = {}


def node_types(base: str) -> dict[str, tuple[str, int]]:
    """``{node name: (fmu type, delay)}`` of a shipped scenario (stem) or scenario path."""
    if base not in _NODES:
        path = SCENARIO_DIR / f"{base}.toml" if not base.endswith(".toml") else base
        _NODES[base] = {name: (node.fmu, node.delay) for name, node in load_scenario(path).nodes.items()}
    return _NODES[base]


def overrides(variant: str, base: str) -> dict:
    """The overrides that apply ``variant`` to scenario ``base``; ``{}`` when it does not apply.

    Raises
    ------
    KeyError
        For an unknown variant.
    """
    if variant not in VARIANTS:
        raise KeyError(f"unknown variant {variant!r} (known: {', '.join(VARIANTS)})")
    types = node_types(base)
    nodes: dict[str, dict] = {}

    def params(fmu_types, values):
        for name, (fmu, _) in types.items():
            if fmu in fmu_types:
                nodes.setdefault(name, {}).setdefault("parameters", {}).update(values)

    if variant in ("no_friction", "ideal"):
        params(("plant", "inner", "lqr4"), {"b1": 0.0, "c1": 0.0})
    if variant in ("no_quantisation", "ideal"):
        params(("plant",), {"dac_bits": 0, "encoder_bits": 30})
    if variant in ("friction_drift", "friction_drift_adaptive"):
        params(("plant",), {"b1": 0.8 * B1, "c1": round(0.8 * C1, 4)})
    if variant in ("friction_under", "friction_under_adaptive"):
        params(("plant",), {"b1": 1.2 * B1, "c1": round(1.2 * C1, 4)})
    if variant.endswith("_adaptive"):
        params(("inner",), {"adapt_friction": True})
    if variant == "filter_20hz":
        params(("filter",), {"f_cut": 20.0})
    if variant == "no_delay":
        for name, (_, delay) in types.items():
            if delay:
                nodes.setdefault(name, {})["delay"] = 0
    if variant in ("mpc2_full", "mpc2_report"):
        params(("mpc2",), {"gradient": variant.split("_")[1]})
    result: dict = {"nodes": nodes} if nodes else {}
    if variant == "light_touch" and "plant" in types:
        result["disturbances"] = [{"to": "plant.tau_d", "kind": "pulse", "start": 8.0, "duration": 0.1, "value": 0.05}]
    return result


def applies(variant: str, base: str) -> bool:
    """Whether ``variant`` changes anything in scenario ``base``."""
    return variant == "model" or bool(overrides(variant, base))
