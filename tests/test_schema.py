"""The JSON Schema: a valid draft 2020-12 schema that accepts the bundled models.

The schema is for editors; it is weaker than the loader on purpose, so these
tests also show a file the schema accepts and the loader still rejects.
"""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

import bondgraph
from bondgraph.cli import main
from bondgraph.schema import load_schema, schema_text
from bondgraph.yamlio import load_yaml

MODELS = sorted((Path(__file__).resolve().parent.parent / "models").glob("*.yaml"))


def _plain(value):
    """YamlMap/YamlSeq -> plain dict/list, as a JSON-Schema validator expects."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


@pytest.fixture(scope="module")
def validator():
    schema = load_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_bundled_models_validate(validator, path):
    errors = list(validator.iter_errors(_plain(load_yaml(path.read_text()))))
    assert errors == []


@pytest.mark.parametrize("doc, path", [
    ({"name": "m", "elements": {}, "bonds": []}, ()),
    ({"format": "hybond/2", "name": "m", "elements": {}, "bonds": []}, ("format",)),
    ({"format": "hybond/1", "name": "1m", "elements": {}, "bonds": []}, ("name",)),
    ({"format": "hybond/1", "name": "m", "elements": {"R": {"type": "Rr", "value": 1}},
      "bonds": []}, ("elements", "R", "type")),
    ({"format": "hybond/1", "name": "m", "elements": {"R": {"type": "R"}}, "bonds": []},
     ("elements", "R")),
    ({"format": "hybond/1", "name": "m", "elements": {"j": {"type": "0", "value": 1}},
      "bonds": []}, ("elements", "j")),
    ({"format": "hybond/1", "name": "m", "elements": {"R": {"type": "R", "value": 1,
                                                           "switch": True}}, "bonds": []},
     ("elements", "R")),
    ({"format": "hybond/1", "name": "m", "elements": {}, "bonds": ["a <- b"]}, ("bonds", 0)),
    ({"format": "hybond/1", "name": "m", "elements": {}, "bonds": [], "extra": 1}, ()),
    ({"format": "hybond/1", "name": "m", "elements": {}, "bonds": [],
      "automaton": {"transitions": []}}, ("automaton",)),
    ({"format": "hybond/1", "name": "m", "elements": {}, "bonds": [],
      "parameters": {"sin": 1}}, ("parameters",)),
])
def test_schema_rejects(validator, doc, path):
    errors = list(validator.iter_errors(doc))
    assert errors
    assert any(tuple(e.absolute_path)[: len(path)] == path for e in errors)


def test_schema_is_weaker_than_the_loader(validator):
    text = """format: hybond/1
name: m
elements:
  R: {type: R, value: 1}
bonds: [R -> nowhere]
"""
    assert list(validator.iter_errors(_plain(load_yaml(text)))) == []
    with pytest.raises(bondgraph.ModelError, match="unknown element 'nowhere'"):
        bondgraph.loads(text)


def test_schema_keys_match_the_loader():
    from bondgraph import loader
    schema = load_schema()
    assert set(schema["properties"]) == set(loader.TOP_KEYS)
    assert set(schema["$defs"]["element"]["properties"]) == set(loader.ELEMENT_KEYS)
    types = {t for t in schema["$defs"]["element"]["properties"]["type"]["enum"]
             if isinstance(t, str)}
    assert types == set(bondgraph.model.ELEMENT_TYPES)


def test_hybond_schema_prints_it(capsys):
    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    assert json.loads(out) == load_schema() and out == schema_text()
