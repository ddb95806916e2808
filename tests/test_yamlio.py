"""Safe YAML reading: YAML 1.2 scalars, duplicate keys, tags, locations, bombs."""
from __future__ import annotations

import math
import time

import pytest

from bondgraph.errors import ModelError
from bondgraph.yamlio import YamlMap, YamlSeq, load_yaml, parse_yaml


@pytest.mark.parametrize("text, value", [
    ("on", "on"), ("off", "off"), ("yes", "yes"), ("no", "no"), ("y", "y"), ("n", "n"),
    ("On", "On"), ("true", True), ("false", False), ("True", True), ("FALSE", False),
    ("~", None), ("null", None), ("", None), ("12", 12), ("-3", -3), ("0x1F", 31),
    ("0o17", 15), ("1e-3", 1e-3), ("1E3", 1000.0), ("0.5", 0.5), (".5", 0.5), ("-2.", -2.0),
    ("1:30", "1:30"), ("0b101", "0b101"), ("1_000", "1_000"), ("012", 12),
    ("'12'", "12"), ('"true"', "true"), ("!!str 12", "12"), ("!!float 2", 2.0),
    ("!!int 7", 7), ("!!bool true", True), ("!!null ~", None), ("L1/R1", "L1/R1"),
])
def test_yaml12_core_scalars(text, value):
    got = load_yaml(f"k: {text}\n")["k"]
    assert got == value and type(got) is type(value)


def test_special_floats_resolve_but_stay_recognisable():
    doc = load_yaml("a: .inf\nb: -.Inf\nc: .nan\n")
    assert doc["a"] == math.inf and doc["b"] == -math.inf and math.isnan(doc["c"])


def test_off_as_mode_key_is_a_string():
    doc = load_yaml("modes:\n  on: {off: [valve]}\n  off: {}\n")
    assert list(doc["modes"]) == ["on", "off"]
    assert doc["modes"]["on"]["off"] == ["valve"]


def test_locations_are_one_based_and_point_at_text():
    doc = load_yaml("a: 1\nb:\n  - x\n  - 'quoted'\nc: {d: \"e\"}\n", file="f.yaml")
    assert isinstance(doc, YamlMap) and isinstance(doc["b"], YamlSeq)
    assert (doc.key_location("a").line, doc.key_location("a").column) == (1, 1)
    assert (doc.value_location("a").line, doc.value_location("a").column) == (1, 4)
    seq = doc["b"]
    assert [(loc.line, loc.column) for loc in seq.item_locations] == [(3, 5), (4, 6)]
    inner = doc["c"]
    assert (inner.value_location("d").line, inner.value_location("d").column) == (5, 9)
    assert doc.key_location("a").file == "f.yaml"


def test_duplicate_keys_are_refused_with_both_lines():
    with pytest.raises(ModelError) as ei:
        load_yaml("a: 1\nb: 2\na: 3\n", file="d.yaml")
    (p,) = ei.value.problems
    assert p.code == "M002" and (p.line, p.column) == (3, 1) and "line 1" in p.message


def test_parse_yaml_keeps_the_first_duplicate_and_goes_on():
    value, problems = parse_yaml("a: 1\na: 2\nb: {c: 1, c: 2}\n")
    assert value["a"] == 1 and value["b"]["c"] == 1
    assert [(p.code, p.line) for p in problems] == [("M002", 2), ("M002", 3)]


@pytest.mark.parametrize("text", [
    "a: !!python/object/apply:os.system ['echo hi']\n",
    "a: !!python/name:os.system\n",
    "a: !!binary aGVsbG8=\n",
    "a: !custom 3\n",
    "a: !!set {x, y}\n",
    "a: !!timestamp 2001-12-14\n",
])
def test_non_standard_tags_are_refused(text):
    with pytest.raises(ModelError) as ei:
        load_yaml(text)
    assert [p.code for p in ei.value.problems] == ["M003"]


def test_python_tags_never_construct(monkeypatch):
    import os
    calls = []
    monkeypatch.setattr(os, "system", lambda *a: calls.append(a) or 0)
    with pytest.raises(ModelError):
        load_yaml("a: !!python/object/apply:os.system ['echo pwned']\n")
    assert calls == []


@pytest.mark.parametrize("text", ["a: !!int abc\n", "a: !!float x\n", "a: !!bool yes\n",
                                  "a: !!null 0\n"])
def test_malformed_typed_scalars(text):
    with pytest.raises(ModelError, match="not a valid"):
        load_yaml(text)


def test_syntax_error_has_a_location():
    with pytest.raises(ModelError) as ei:
        load_yaml("a: [1, 2\nb: 3\n", file="s.yaml")
    (p,) = ei.value.problems
    assert p.code == "M001" and p.file == "s.yaml" and p.line is not None


def test_several_documents_are_an_error():
    with pytest.raises(ModelError, match="YAML"):
        load_yaml("a: 1\n---\nb: 2\n")


def test_non_scalar_keys_are_refused():
    with pytest.raises(ModelError) as ei:
        load_yaml("? [a, b]\n: 1\n")
    assert ei.value.problems[0].code == "M004"


def _bomb(levels: int = 10) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 10)}]")
    return "\n".join(lines) + "\n"


def test_alias_bomb_costs_no_more_than_its_text():
    t0 = time.process_time()  # CPU: runaway work, not a loaded machine's waiting
    doc = load_yaml(_bomb())
    assert time.process_time() - t0 < 5.0
    assert doc["a9"][0] is doc["a8"] and doc["a1"][3] is doc["a0"]  # shared, not copied


def test_alias_bomb_in_a_model_is_a_model_error_quickly():
    import bondgraph
    t0 = time.process_time()  # CPU: runaway work, not a loaded machine's waiting
    with pytest.raises(ModelError):
        bondgraph.loads("format: hybond/1\nname: m\n" + _bomb() + "elements: {}\nbonds: []\n")
    assert time.process_time() - t0 < 5.0


def test_recursive_alias_is_refused():
    with pytest.raises(ModelError) as ei:
        load_yaml("a: &a [1, *a]\n")
    assert ei.value.problems[0].code == "M004" and "recursive" in ei.value.problems[0].message


def test_small_aliases_are_fine():
    doc = load_yaml("base: &b {unit: H}\nx: *b\n")
    assert doc["x"] == {"unit": "H"}


def test_deep_nesting_is_an_error_not_a_crash():
    with pytest.raises(ModelError):
        load_yaml("a: " + "[" * 200 + "]" * 200 + "\n")


def test_empty_document_is_none():
    assert load_yaml("") is None
    assert load_yaml("# only a comment\n") is None
