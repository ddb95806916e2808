"""The fast plain-YAML reader gives exactly the full reader's values and locations, or declines."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bondgraph.errors import ModelError
from bondgraph.yaml_fast import read_plain
from bondgraph.yamlio import YamlMap, YamlSeq, _parse_full, parse_yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_derive_hybond import ladder_yaml  # noqa: E402

FILES = sorted({*ROOT.glob("models/**/*.yaml"), *ROOT.glob("tests/fixtures/**/*.yaml")})


def differ(a, b, path="$"):
    """Where two located YAML values differ (type, value, order, any location), or None."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, YamlMap):
        for what in ("location", "key_locations", "value_locations"):
            if getattr(a, what) != getattr(b, what):
                return f"{path}: {what} {getattr(a, what)} != {getattr(b, what)}"
        if list(a) != list(b):
            return f"{path}: keys {list(a)} != {list(b)}"
        return next((d for k in a if (d := differ(a[k], b[k], f"{path}.{k}"))), None)
    if isinstance(a, YamlSeq):
        for what in ("location", "item_locations"):
            if getattr(a, what) != getattr(b, what):
                return f"{path}: {what} {getattr(a, what)} != {getattr(b, what)}"
        if len(a) != len(b):
            return f"{path}: {len(a)} != {len(b)} items"
        return next((d for i, (x, y) in enumerate(zip(a, b))
                     if (d := differ(x, y, f"{path}[{i}]"))), None)
    if isinstance(a, float) and math.isnan(a) and math.isnan(b):
        return None
    return None if a == b else f"{path}: {a!r} != {b!r}"


def full(text, file=None):
    """The full reader's (value, problems), or None when it raises."""
    try:
        return _parse_full(text, file)
    except ModelError:
        return None


def check_same(text, file=None):
    fast = read_plain(text, file)
    if fast is None:
        return False
    ref = full(text, file)
    assert ref is not None, f"fast reader accepted a text the full reader refuses: {text!r}"
    value, problems = ref
    assert not problems, f"fast reader accepted a text with problems {problems}: {text!r}"
    assert differ(fast, value) is None, (differ(fast, value), text)
    return True


def test_bundled_files_read_the_same_and_models_take_the_fast_path():
    fast = [f for f in FILES if check_same(f.read_text(encoding="utf-8", errors="replace"),
                                           str(f))]
    models = [f for f in ROOT.glob("models/*.yaml")]
    # Every bundled model is in the subset (sim3tanks' flow mappings span lines).
    assert len([f for f in fast if f in models]) == len(models)
    assert len(fast) >= 60


@pytest.mark.parametrize("output", [False, True])
def test_the_ladder_benchmark_file_reads_the_same(output):
    assert check_same(ladder_yaml(40, output=output), "ladder.yaml")


@pytest.mark.parametrize("text", [
    "a:\n  - x\n  -   y   # c\nb:\n- 1\n- {p: q}\nc: d\n",
    "a:\n  b:\n    c: 'q # r'\n  d: \"s, t\"\ne: {f: [1, 2.5, -3], g: {h: ~}, i: []}\n",
    "- k: 1\n  m: [a b, c]\n- n\n- {}\n",
    "x: 0x1F\ny: 1e3\nz: .inf\nw: true\nv: null\nu: on\nt: 1:30\ns: -L1/R1\nr: a#b\n",
    "top:\n\n  # comment\n  k: v   \n",
    "a: {b: c d  , e: 'f'}  # trailing\n",
    "a: {b: 1,\n  c: 2}\n",
    "m:\n  leak: {off: [va, vb, v2], parameters: {K1: 0.2},\n"
    "          description: \"fault f8: (x = 0.2)\"}\n  n: 1\n",
    "- {a: 1,\n   b: [x,\n     y]}\n- z\n",
    "a: [\n  1, 2,\n  3]\nb: c\n",
    "a: {\n  b: {c: d},\n  e: 'f # g'}  # tail\n",
    "x:\n  - [1,\n     2]\n  - 3\n",
])
def test_handwritten_subset_documents(text):
    assert check_same(text, "h.yaml")


@pytest.mark.parametrize("text", [
    "a: 1\na: 2\n",                      # duplicate key: the full reader reports it
    "a: {b: 1, b: 2}\n",
    "a: !!str 1\n",                      # tags
    "a: &x 1\nb: *x\n",                  # anchors and aliases
    "a: |\n  text\n",                    # block scalars
    "a: b\n  c\n",                       # multi-line plain scalar
    "a: {b: 'x,\n  y'}\n",               # multi-line flow: a break inside a scalar,
    "a: {b: 1,  # c\n  d: 2}\n",         # a comment inside,
    "a: {b: c\n  d}\n",                  # a break not after a comma,
    "a: {b: 1,\nc: 2}\n",                # a continuation not indented
    "a: {b: 1,}\n",                      # trailing comma
    "a:\tb\n", "a: b\r\n", "a: caf\u00e9\n",
    "--- \na: 1\n", "%YAML 1.2\n---\na: 1\n",
    "? a\n: b\n", "'a': 1\n", "a: 'it''s'\n", 'a: "x\\n"\n',
    "a: b: c\n", "a: [1, [2, 3]\n", "a:\n  - x\n  y: 1\n", "a: - x\n",
    "", "# only a comment\n", "just text\n",
])
def test_texts_outside_the_subset_are_left_to_the_full_reader(text):
    assert read_plain(text) is None


def test_errors_keep_the_full_readers_messages_and_places():
    value, problems = parse_yaml("a: 1\nb: {c: 1, c: 2}\n", "d.yaml")
    assert value["b"] == {"c": 1}
    assert [(p.code, p.location.line, p.location.column) for p in problems] == [("M002", 2, 11)]
    with pytest.raises(ModelError) as ei:
        parse_yaml("a: {b: 1\n", "s.yaml")
    assert ei.value.problems[0].code == "M001"


_name = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,5}", fullmatch=True)
_plain = st.from_regex(r"[A-Za-z0-9_.~+-][A-Za-z0-9_ ./*+()<>=-]{0,8}", fullmatch=True)
_quoted = st.from_regex(r"[A-Za-z0-9 ,:#{}\[\]-]{0,6}", fullmatch=True)
_scalar = st.one_of(
    _plain, _quoted.map(lambda s: f"'{s}'"), _quoted.map(lambda s: f'"{s}"'),
    st.sampled_from(["1", "-2.5", "1e-3", "0x1F", "true", "null", "~", ".nan", "on", "1:30"]))


def _flow(depth):
    items = st.lists(st.tuples(_name, _scalar if depth > 1 else st.one_of(_scalar, _flow(2))),
                     max_size=3)
    return st.one_of(
        items.map(lambda kv: "{" + ", ".join(f"{k}: {v}" for k, v in kv) + "}"),
        st.lists(_scalar, max_size=3).map(lambda vs: "[" + ", ".join(vs) + "]"))


@st.composite
def _documents(draw):
    lines = []
    for _ in range(draw(st.integers(1, 6))):
        key = draw(_name)
        kind = draw(st.sampled_from(["scalar", "flow", "map", "seq", "compact", "null", "items",
                                     "flow_lines"]))
        if kind == "scalar":
            lines.append(f"{key}: {draw(_scalar)}")
        elif kind == "flow":
            lines.append(f"{key}: {draw(_flow(1))}" + draw(st.sampled_from(["", "  # c"])))
        elif kind == "flow_lines":  # a flow collection broken after its commas
            pad = " " * draw(st.integers(1, 6))
            lines.append(f"{key}: {draw(_flow(1))}".replace(", ", ",\n" + pad))
        elif kind == "null":
            lines.append(f"{key}:")
        elif kind == "map":
            lines.append(f"{key}:")
            lines += [f"  {draw(_name)}: {draw(st.one_of(_scalar, _flow(1)))}"
                      for _ in range(draw(st.integers(1, 3)))]
        elif kind == "items":  # a sequence of block mappings
            lines.append(f"{key}:")
            for _ in range(draw(st.integers(1, 2))):
                lines.append(f"  - {draw(_name)}: {draw(st.one_of(_scalar, _flow(1)))}")
                lines += [f"    {draw(_name)}: {draw(_scalar)}"
                          for _ in range(draw(st.integers(0, 2)))]
        else:
            lines.append(f"{key}:")
            pad = "" if kind == "compact" else "  "
            lines += [f"{pad}- {draw(st.one_of(_scalar, _flow(1)))}"
                      for _ in range(draw(st.integers(1, 3)))]
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None)
@given(_documents(), st.data())
def test_random_documents_and_their_mutations_read_the_same_or_are_declined(text, data):
    check_same(text, "r.yaml")
    # One character replaced, inserted or deleted: the fast reader either gives
    # the full reader's exact result or declines -- never accepts what the full
    # reader refuses, never reads it differently.
    i = data.draw(st.integers(0, len(text) - 1))
    ch = data.draw(st.sampled_from(list(" -:#,{}[]'\"\n!&*|>?%@`a1.")))
    how = data.draw(st.sampled_from(["replace", "insert", "delete"]))
    mutated = {"replace": text[:i] + ch + text[i + 1:], "insert": text[:i] + ch + text[i:],
               "delete": text[:i] + text[i + 1:]}[how]
    check_same(mutated, "r.yaml")
