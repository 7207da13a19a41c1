"""The README's generated sections (block variables, shipped scenarios) match the code."""
from pathlib import Path

from conftest import SCENARIOS
from pendubot_fmu.docs import render_readme

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_generated_sections_are_current():
    text = README.read_text()
    assert render_readme(text, SCENARIOS) == text, "run: python -m pendubot_fmu.docs README.md"


def test_readme_quick_start_is_two_commands():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    commands = [line.split("#")[0].strip() for line in quick.strip().splitlines()]
    assert commands == ["make run", "make test"]
    assert "make test" in (README.parent / ".ci" / "run").read_text()
