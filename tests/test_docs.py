"""The reference pages match the product: generated sections current, counts and lists true, every
command's synopsis equal to its parser, links that resolve, the README a front door, the tutorial's
Python example runs."""

import argparse
import re
from pathlib import Path

import pytest

from cosim.scenario import load_scenario
from pendubot.cli import parser
from pendubot.docs import PAGES, render
from pendubot.scenarios import shipped_paths
from pendubot_fmu.registry import BLOCKS
from pendubot_fmu.signals import KINDS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES_MD = sorted((ROOT / "docs").glob("*.md"))
NUMBER_WORDS = {
    "one": 1,
    "two": 2,
    "three": 3,
    "four": 4,
    "five": 5,
    "six": 6,
    "seven": 7,
    "eight": 8,
    "nine": 9,
    "ten": 10,
    "eleven": 11,
    "twelve": 12,
    "thirteen": 13,
    "fourteen": 14,
    "fifteen": 15,
    "sixteen": 16,
    "seventeen": 17,
    "eighteen": 18,
    "nineteen": 19,
    "twenty": 20,
}


def _commands() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _synopses(command: str) -> list[str]:
    """Every `pendubot COMMAND ...` of README.md and docs/*.md: inline code spans and lines of code blocks
    (a code-block line that does not start a command continues the one above)."""
    found = []
    start = re.compile(rf"^(?:\.venv/bin/)?pendubot {re.escape(command)}(?:\s|$)")
    for path in [README, *PAGES_MD]:
        text = path.read_text(encoding="utf-8")
        blocks = re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.S | re.M)
        prose = re.sub(r"^```[^\n]*\n.*?^```", "", text, flags=re.S | re.M)
        spans = [" ".join(span.split()) for span in re.findall(r"`([^`]+)`", prose)]
        for block in blocks:
            current: list[str] = []
            for line in block.splitlines():
                line = line.split("#")[0].strip()
                if line.startswith(("pendubot ", ".venv/bin/pendubot ")) or not line:
                    if current:
                        spans.append(" ".join(current))
                    current = [line] if line else []
                elif current:
                    current.append(line)
            if current:
                spans.append(" ".join(current))
        found += [span for span in spans if start.match(span)]
    return found


def _flags(text: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", text))


def test_generated_pages_are_current():
    for page, sections in PAGES.items():
        text = (ROOT / "docs" / page).read_text(encoding="utf-8")
        assert render(text, sections) == text, f"docs/{page} is stale: run make docs"


@pytest.mark.parametrize("command", sorted(_commands()))
def test_every_command_has_a_synopsis_with_exactly_its_options(command):
    sub = _commands()[command]
    options = [a.option_strings for a in sub._actions if a.option_strings and "--help" not in a.option_strings]
    synopses = _synopses(command)
    assert synopses, (
        f"`pendubot {command}` has no synopsis: add `pendubot {command} [OPTIONS...]` with every "
        f"option of its --help to README.md's command table or to its page in docs/"
    )
    written = set().union(*(_flags(s) for s in synopses))
    known = {flag for names in options for flag in names}
    assert not written - known, f"pendubot {command}: the docs name options its parser lacks: {sorted(written - known)}"
    missing = [names[-1] for names in options if not set(names) & written]
    assert not missing, f"pendubot {command}: options of its --help in no synopsis (README.md, docs/): {missing}"


#: Pages that state a count the product no longer has (strict: the test fails once they are right).
STALE_COUNTS: dict[str, str] = {}


@pytest.mark.parametrize(
    "path",
    [
        pytest.param(p, id=p.name, marks=pytest.mark.xfail(reason=STALE_COUNTS[p.name], strict=True))
        if p.name in STALE_COUNTS
        else pytest.param(p, id=p.name)
        for p in [README, *PAGES_MD]
    ],
)
def test_counts_of_fmus_and_scenarios_are_current(path):
    counts = {"FMUs": len(BLOCKS), "shipped scenarios": len(shipped_paths()), "scenarios ship": len(shipped_paths())}
    number = "|".join(NUMBER_WORDS)
    text = " ".join(path.read_text(encoding="utf-8").split())
    for noun, expected in counts.items():
        for match in re.finditer(rf"\b(?:all|the) (\d+|{number}) {noun}", text, flags=re.I):
            value = match.group(1).lower()
            stated = int(value) if value.isdigit() else NUMBER_WORDS[value]
            assert stated == expected, f"{path.relative_to(ROOT)}: '{match.group(0)}', but {expected} {noun}"


def test_the_scenario_format_lists_every_block_type():
    text = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    listing = text.split('fmu = "plant"', 1)[1].split('or "path/Any.fmu"', 1)[0]
    named = re.findall(r"\b([a-z][a-z0-9_]*)\b", listing.replace("#", " "))
    assert [n for n in named if n in BLOCKS] == [t for t, cls in BLOCKS.items() if cls.scenario_node]


def test_the_master_page_describes_every_disturbance_kind():
    text = (ROOT / "docs" / "master.md").read_text(encoding="utf-8")
    manipulators = text.split("**Manipulators**", 1)[1].split("* **", 1)[0]
    assert all(f"`{kind}`" in manipulators for kind in KINDS)


def test_relative_links_resolve_and_every_page_is_in_the_readme():
    for path in [README, *PAGES_MD]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            assert (path.parent / target).exists(), f"{path.relative_to(ROOT)}: link to {target} resolves to nothing"
    table = README.read_text(encoding="utf-8").split("## Documentation", 1)[1]
    listed = set(re.findall(r"\]\((docs/[^)]+\.md)\)", table))
    assert {f"docs/{p.name}" for p in PAGES_MD} == listed


def test_readme_quick_start_is_two_commands():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    commands = [line.split("#")[0].strip() for line in quick.strip().splitlines()]
    assert commands == ["make run", "make test"]
    assert "make test" in (ROOT / ".ci" / "run").read_text()


def test_readme_is_a_front_door():
    text = README.read_text()
    assert README.stat().st_size <= 12 * 1024
    image = re.search(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)
    assert image and (ROOT / image.group(1)).stat().st_size < 200_000
    assert "docs/pendubot_cascade_report.txt" in text


def test_the_tutorials_python_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "docs" / "tutorial.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    (tmp_path / "my_nlc.toml").write_text(re.search(r"```toml\n(.*?)```", text, flags=re.S).group(1))
    (tmp_path / "cosim").symlink_to(ROOT / "cosim")  # the tutorial works in the repository's root
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "docs/tutorial.md", "exec"), namespace)
    result = namespace["result"]
    assert result.ok and (tmp_path / "results" / "my_nlc.csv").exists()
    assert load_scenario(tmp_path / "my_nlc.toml").nodes["outer"].parameters["pole1"] == -1.5
    assert abs(namespace["phi"][namespace["late"]]).max() < 0.05
