"""The examples of the README and of docs/own-system.md do what they say they print."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_block(path, heading, capsys):
    text = path.read_text()
    block = text.split(heading)[1].split("```python")[1].split("```")[0]
    exec(compile(block, f"{path.name} example", "exec"), {})
    claimed = re.search(r"# prints: (.+)", block)
    assert claimed is not None
    return capsys.readouterr().out.split(), claimed.group(1).split()


def test_the_readme_example_prints_what_it_claims(capsys):
    printed, claimed = run_block(ROOT / "README.md", "## Aim your own system", capsys)
    assert printed == claimed


def test_the_own_system_example_prints_what_it_claims(capsys):
    doc = ROOT / "docs" / "own-system.md"
    printed, claimed = run_block(doc, "## Your own function, one call", capsys)
    assert int(printed[0]) == int(claimed[0])
    assert float(printed[1]) == pytest.approx(float(claimed[1]), rel=0.1)


def test_the_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    for page in re.findall(r"\(docs/([a-z-]+\.md)\)", text):
        assert (ROOT / "docs" / page).is_file(), page


def test_the_readme_retarget_example_prints_what_it_claims(capsys):
    text = (ROOT / "README.md").read_text()
    section = text.split("## Aim your own system")[1]
    first, second = (block.split("```")[0] for block in section.split("```python")[1:3])
    exec(compile(first + second, "README retarget example", "exec"), {})
    claimed = re.search(r"# prints: (.+)", second)
    assert claimed is not None
    assert capsys.readouterr().out.split()[-1:] == claimed.group(1).split()


def test_the_retargeting_example_prints_what_it_claims(capsys):
    doc = ROOT / "docs" / "retargeting.md"
    printed, claimed = run_block(doc, "## A new target", capsys)
    assert printed == claimed
