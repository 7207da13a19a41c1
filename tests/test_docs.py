"""The generated reference pages (docs/blocks.md, docs/scenarios.md) match the code; the README is a front door."""
from pathlib import Path

from pendubot.docs import PAGES, render

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_generated_pages_are_current():
    for page, sections in PAGES.items():
        text = (ROOT / "docs" / page).read_text(encoding="utf-8")
        assert render(text, sections) == text, f"docs/{page} is stale: run make docs"


def test_readme_quick_start_is_two_commands():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    commands = [line.split("#")[0].strip() for line in quick.strip().splitlines()]
    assert commands == ["make run", "make test"]
    assert "make test" in (ROOT / ".ci" / "run").read_text()


def test_readme_is_a_front_door():
    assert README.stat().st_size <= 12 * 1024


def test_nothing_refers_outside_the_repository():
    files = [README, *ROOT.glob("docs/*.md"), *ROOT.glob("*/**/*.py")]
    for path in files:
        if ".venv" in path.parts or path == Path(__file__).resolve():
            continue
        text = path.read_text(encoding="utf-8")
        for outside in ("../shared", "shared/seed", "NOTES.md"):
            assert outside not in text, f"{path.relative_to(ROOT)} refers to {outside}"
