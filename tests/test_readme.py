"""The README's example does what the README says it prints."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_prints_what_it_claims(capsys):
    text = README.read_text()
    block = text.split("## ARCHER on your own function")[1].split("```python")[1].split("```")[0]
    exec(compile(block, "README example", "exec"), {})
    first_hit, last = capsys.readouterr().out.split()
    claimed = re.search(r"# prints: (\d+) ([0-9.e+-]+)", block)
    assert claimed is not None
    assert int(first_hit) == int(claimed.group(1))
    assert float(last) == pytest.approx(float(claimed.group(2)), rel=0.1)
