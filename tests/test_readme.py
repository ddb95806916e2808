"""The README's Python example runs and says what its comments claim."""
from __future__ import annotations

import contextlib
import io
import os
import re

from conftest import ROOT


def test_readme_python_example_runs(monkeypatch):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, "README.md", "exec"), {"__name__": "readme"})  # our own docs, not model text
    printed = out.getvalue()
    assert printed.splitlines()[0] == "[[], []]"
    assert "-1/(Ch*Rh)" in printed
    assert "no faulty output" in printed


def test_readme_has_the_two_setup_commands():
    text = (ROOT / "README.md").read_text()
    assert "hybond diagnose models/scenarios/paper_bias_y1.yaml" in text
    assert 'pip install -e ".[test]" && python -m pytest' in text
    # CI runs the README's test command, options included.
    command = text.split('pip install -e ".[test]" && ', 1)[1].split("\n", 1)[0].strip()
    assert command.startswith("python -m pytest")
    assert command in (ROOT / ".ci" / "run").read_text().splitlines()
    assert os.path.exists(ROOT / "models" / "scenarios" / "paper_bias_y1.yaml")
