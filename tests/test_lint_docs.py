"""docs/lint-codes.md is executable: every problem gives its code, every fix does not."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from bondgraph import loads
from bondgraph.lint import lint_model
from bondgraph.scap import CODES

ROOT = Path(__file__).resolve().parent.parent
DOC = (ROOT / "docs" / "lint-codes.md").read_text()


def sections() -> dict[str, str]:
    parts = re.split(r"^## (C\d{3}):", DOC, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}


def yaml_blocks(text: str) -> list[str]:
    return re.findall(r"```yaml\n(.*?)```", text, flags=re.S)


def test_every_code_is_documented_with_an_anchor():
    assert set(sections()) == set(CODES)
    for code in CODES:
        assert f'<a id="{code.lower()}"></a>' in DOC
        assert f"[{code}](#{code.lower()})" in DOC


@pytest.mark.parametrize("code", sorted(c for c in CODES if c != "C108"))
def test_problem_and_fix_examples(code):
    problem, fix = yaml_blocks(sections()[code])[:2]
    got = [d.code for d in lint_model(loads(problem, file=f"{code}.yaml"))]
    assert got == [code]
    fixed = lint_model(loads(fix, file=f"{code}_fixed.yaml"))
    assert all(d.code != code and d.severity != "error" for d in fixed), fixed


def test_programmatic_example_runs():
    (block,) = re.findall(r"```python\n(.*?)```", sections()["C108"], flags=re.S)
    exec(compile(block, "lint-codes.md", "exec"), {})


def test_command_line_example_output():
    m = re.search(r"```\n\$ (hybond lint .*?)\n(.*?)```", DOC, flags=re.S)
    args = m.group(1).split()[2:]
    proc = subprocess.run([sys.executable, "-m", "bondgraph", "lint", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert proc.stdout == m.group(2)
