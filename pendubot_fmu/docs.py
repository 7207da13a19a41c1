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
        lines.append("| variable | causality | type | unit | default | range | description |")
        lines.append("|---|---|---|---|---|---|---|")
        for causality, group in (("parameter", cls.all_parameters()), ("input", cls.inputs), ("output", cls.outputs)):
            for var in group:
                default = _default(var) if causality != "output" else ""
                note = "" if causality != "input" or var.required else " (optional)"
                lines.append(f"| `{var.name}` | {causality}{note} | {var.fmi_type} | {var.unit} | {default} "
                             f"| {var.range_text} | {var.description} |")
        lines.append("")
    return "\n".join(lines)


def scenario_markdown(directory) -> str:
    """Markdown table of the scenarios in ``directory`` (name, outer loop, h_sub, description)."""
    from pathlib import Path

    from cosim.scenario import load_scenario

    lines = ["| scenario | outer loop | h_sub | description |", "|---|---|---|---|"]
    for path in sorted(Path(directory).glob("*.toml")):
        s = load_scenario(path)
        outer = next((n for n in s.nodes.values() if any(v.name == "yref" for v in n.block_class.outputs)), None)
        kind = outer.fmu if outer else "-"
        period = f"{outer.period:g} s" if outer else "-"
        lines.append(f"| `{s.name}` | {kind} | {period} | {s.description} |")
    return "\n".join(lines)


def render_readme(text: str, scenario_dir) -> str:
    """``text`` with the generated sections (between ``<!-- X:start -->`` and ``<!-- X:end -->``) regenerated."""
    sections = {"blocks": interface_markdown().rstrip(), "scenarios": scenario_markdown(scenario_dir)}
    for key, body in sections.items():
        start, end = f"<!-- {key}:start -->", f"<!-- {key}:end -->"
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n{body}\n{end}{tail}"
    return text


if __name__ == "__main__":
    import sys
    from pathlib import Path

    readme = Path(sys.argv[1] if len(sys.argv) > 1 else "README.md")
    readme.write_text(render_readme(readme.read_text(), Path(__file__).resolve().parents[1] / "cosim" / "scenarios"))
