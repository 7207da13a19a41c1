"""The generated reference: ``docs/blocks.md`` (every block's FMU variables) and ``docs/scenarios.md``.

Each page is hand-written prose with generated sections between ``<!-- X:start -->`` and
``<!-- X:end -->``; ``python -m pendubot.docs [DOCS_DIR]`` regenerates them (``make docs``)
and a test keeps them current.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from pendubot_fmu.registry import BLOCKS

from . import scenarios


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
                lines.append(
                    f"| `{var.name}` | {causality}{note} | {var.fmi_type} | {var.unit} | {default} | {var.range_text} | {var.description} |"
                )
        lines.append("")
    return "\n".join(lines)


def scenario_markdown(paths=None) -> str:
    """Markdown table of scenarios (name, outer loop, h_sub, description); the shipped ones by default."""
    from cosim.scenario import load_scenario

    lines = ["| scenario | outer loop | h_sub | description |", "|---|---|---|---|"]
    for path in paths if paths is not None else scenarios.shipped_paths():
        s = load_scenario(path)
        outer = next((n for n in s.nodes.values() if any(v.name == "yref" for v in n.block_class.outputs)), None)
        kind = outer.fmu if outer else "-"
        period = f"{outer.period:g} s" if outer else "-"
        lines.append(f"| `{s.name}` | {kind} | {period} | {s.description} |")
    return "\n".join(lines)


#: The generated sections of each page.
PAGES: dict[str, dict[str, Callable[[], str]]] = {
    "blocks.md": {"blocks": lambda: interface_markdown().rstrip()},
    "scenarios.md": {"scenarios": scenario_markdown},
}


def render(text: str, sections: dict) -> str:
    """``text`` with every section ``key`` of ``sections`` (a callable giving its body) regenerated."""
    for key, body in sections.items():
        start, end = f"<!-- {key}:start -->", f"<!-- {key}:end -->"
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n{body()}\n{end}{tail}"
    return text


def main(argv=None) -> int:
    """Regenerate the pages in ``DOCS_DIR`` (default: ``docs``)."""
    argv = sys.argv[1:] if argv is None else argv
    docs = Path(argv[0] if argv else "docs")
    for page, sections in PAGES.items():
        path = docs / page
        path.write_text(render(path.read_text(encoding="utf-8"), sections), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
