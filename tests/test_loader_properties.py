"""Property: mutated model files raise ModelError and nothing else.

Valid bundled files are mutated line by line (deleted, duplicated, swapped,
retyped keys, garbled values, random unicode) and fed to the loader; it must
either load them or raise :class:`bondgraph.ModelError` with located problems.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph
from bondgraph import BondGraph, ModelError

MODELS = sorted((Path(__file__).resolve().parent.parent / "models").glob("*.yaml"))
TEXTS = {p.name: p.read_text() for p in MODELS}
KEYS = ["format", "name", "type", "value", "switch", "off", "from", "to", "when", "initial",
        "transitions", "modes", "bonds", "elements", "parameters", "signals", "unit", "pos"]
GARBAGE = ["", "~", "[]", "{}", "true", "no", "1e999", ".nan", "-", "->", "'", "\"", ":", "{",
           "[1, [2]]", "!!python/object/apply:os.system ['true']", "&a x", "*a", "|", ">-",
           "0x", "1/0", "__import__('os')", "x.y", "9**9**9", "sqrt(-1)", "a -> a", "R",
           "TF", "De", "0", "1", "\t", "é", "\u202e", "\x00", "\ud7ff", "l >= ", "? x"]


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(sorted(TEXTS)))
    lines = TEXTS[name].splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "rekey", "garble", "unicode",
                                   "truncate", "indent"]))
        line = lines[i]
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, line)
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], line
        elif op == "rekey" and ":" in line:
            head, _, tail = line.partition(":")
            indent = head[: len(head) - len(head.lstrip())]
            lines[i] = indent + draw(st.sampled_from(KEYS)) + ":" + tail
        elif op == "garble" and ":" in line:
            head, _, _tail = line.rpartition(":")
            lines[i] = head + ": " + draw(st.sampled_from(GARBAGE))
        elif op == "unicode":
            pos = draw(st.integers(0, len(line)))
            lines[i] = line[:pos] + draw(st.text(min_size=1, max_size=3)) + line[pos:]
        elif op == "truncate":
            lines[i] = line[: draw(st.integers(0, len(line)))]
        elif op == "indent":
            lines[i] = draw(st.sampled_from(["  ", "", "\t", "    "])) + line.lstrip()
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("name", sorted(TEXTS))
def test_unmutated_files_load(name):
    assert isinstance(bondgraph.loads(TEXTS[name], file=name), BondGraph)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_files_raise_only_model_error(text):
    try:
        model = bondgraph.loads(text, file="mutant.yaml")
    except ModelError as exc:
        assert exc.problems
        for p in exc.problems:
            assert p.message and p.code and p.location.file == "mutant.yaml"
            assert p.location.line is None or p.location.line >= 1
        return
    assert isinstance(model, BondGraph)
    assert bondgraph.validate(model) == []


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_random_text_raises_only_model_error(text):
    try:
        bondgraph.loads(text)
    except ModelError:
        pass
