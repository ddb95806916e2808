"""Model files are data: nothing in them can run code."""
from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

import bondgraph
from bondgraph import ModelError

FIXTURE = Path(__file__).parent / "fixtures" / "loader" / "bad_security.yaml"

HEAD = ("format: hybond/1\nname: m\nelements: {j: {type: '0'}, C: {type: C, value: 1}}\n"
        "bonds: [j -> C]\n")

ATTACKS = [
    "parameters: {a: !!python/object/apply:os.system ['touch {s}']}",
    "parameters: {a: !!python/object/new:os.system ['touch {s}']}",
    "parameters: {a: !!python/name:os.system }",
    "parameters: {a: \"__import__('os').system('touch {s}')\"}",
    "parameters: {a: \"exec('open(\\\\'{s}\\\\', \\\\'w\\\\')')\"}",
    "parameters: {a: \"open('{s}', 'w')\"}",
    "parameters: {a: \"(lambda: __import__('os').system('touch {s}'))()\"}",
    "parameters: {a: \"[__import__('os').system('touch {s}') for _ in [1]]\"}",
    "parameters: {a: \"f'{{__import__(\\\"os\\\").system(\\\"touch {s}\\\")}}'\"}",
    "parameters: {a: \"().__class__.__bases__[0].__subclasses__()\"}",
    "parameters: {a: \"globals()['os']\"}",
    "parameters: {a: \"Symbol('x')\"}",
    "parameters: {a: \"x.evalf()\"}",
    "parameters: {a: 9**9**9**9}",
    "parameters: {a: 10**10**10}",
]


@pytest.mark.parametrize("attack", ATTACKS)
def test_attacks_are_refused_and_nothing_runs(attack, tmp_path, monkeypatch):
    sentinel = tmp_path / "SENTINEL"
    calls = []
    monkeypatch.setattr(os, "system", lambda *a, **k: calls.append(a) or 0)
    monkeypatch.chdir(tmp_path)
    text = HEAD + attack.replace("{s}", str(sentinel)) + "\n"
    t0 = time.process_time()  # CPU: runaway work, not a loaded machine's waiting
    with pytest.raises(ModelError) as ei:
        bondgraph.loads(text, file="attack.yaml")
    assert time.process_time() - t0 < 5.0
    assert calls == [] and not sentinel.exists()
    assert all(p.code in {"M003", "M050", "M051"} for p in ei.value.problems), ei.value
    assert all(p.line == 5 for p in ei.value.problems)


def test_security_fixture_refuses_every_line(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(os, "system", lambda *a, **k: calls.append(a) or 0)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ModelError) as ei:
        bondgraph.load(FIXTURE)
    lines = sorted(p.line for p in ei.value.problems)
    assert lines == list(range(4, 12))
    assert calls == [] and not (tmp_path / "SENTINEL").exists()


def test_no_eval_sympify_or_unsafe_yaml_in_the_loading_modules():
    src = Path(bondgraph.__file__).parent
    for name in ("yamlio.py", "expressions.py", "loader.py", "validation.py"):
        text = (src / name).read_text()
        for banned in ("eval(", "exec(", "sympify(", "parse_expr(", "yaml.load(",
                       "yaml.unsafe_load", "FullLoader", "UnsafeLoader"):
            code_lines = [ln for ln in text.splitlines()
                          if banned in ln and not ln.lstrip().startswith(("#", "``", "*"))
                          and "never" not in ln]
            assert not code_lines, f"{name}: {banned} in {code_lines}"
