"""Reference documentation generated from the block declarations (``pendubot blocks``)."""
from __future__ import annotations

from .registry import BLOCKS


def _default(var) -> str:
    if var.type is bool:
        return "true" if var.default else "false"
    if var.type is str:
        return f'"{var.default}"'
    return f"{var.default:g}" if var.type is float else str(var.default)


def interface_markdown() -> str:
    """Markdown tables of every block's FMU variables (parameters, inputs, outputs).

    Returns
    -------
    str
        One section per block, in registry order.
    """
    lines = []
    for type_name, cls in BLOCKS.items():
        lines.append(f"### `{type_name}` — {cls.model_name}.fmu")
        lines.append("")
        lines.append(f"{cls.description}. Feedthrough: {'yes' if cls.feedthrough else 'no (outputs depend on the state only)'}.")
        lines.append("")
        lines.append("| variable | causality | type | unit | default | description |")
        lines.append("|---|---|---|---|---|---|")
        for causality, group in (("parameter", cls.all_parameters()), ("input", cls.inputs), ("output", cls.outputs)):
            for var in group:
                default = _default(var) if causality != "output" else ""
                note = "" if causality != "input" or var.required else " (optional)"
                lines.append(f"| `{var.name}` | {causality}{note} | {var.fmi_type} | {var.unit} | {default} | {var.description} |")
        lines.append("")
    return "\n".join(lines)
