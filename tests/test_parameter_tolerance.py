"""Parameter tolerances in the model file (``tolerance: 5%``, a deviation, an interval)."""
from __future__ import annotations

import pytest

import bondgraph
from bondgraph.errors import ModelError

BASE = """format: hybond/1
name: t
parameters:
{params}
elements:
  U: {{type: Se, value: 1}}
  j: {{type: "1"}}
  R1: {{type: R, value: R}}
  L1: {{type: I, value: L}}
  i: {{type: Df}}
bonds: [U -> j, j -> R1, j -> L1, j -> i]
"""


def model(params: str):
    return bondgraph.loads(BASE.format(params=params), file="m.yaml")


def test_three_spellings():
    m = model("  R: {value: 200, tolerance: 5%}\n  L: {value: 0.5, tolerance: 0.1}\n"
              "  K: {value: 2, tolerance: [1.5, 2.25]}\n  D: 2*R")
    assert m.parameters["R"].tolerance == pytest.approx((190.0, 210.0))
    assert m.parameters["L"].tolerance == pytest.approx((0.4, 0.6))
    assert m.parameters["K"].tolerance == (1.5, 2.25)
    assert m.parameters["D"].tolerance is None


@pytest.mark.parametrize("text, msg", [
    ("  R: {value: 200, tolerance: -1}\n  L: 0.5", "must be a percentage"),
    ("  R: {value: 200, tolerance: five%}\n  L: 0.5", "must be a percentage"),
    ("  R: {value: 200, tolerance: [1, 2]}\n  L: 0.5", "must contain the value 200"),
    ("  R: {value: 200, tolerance: true}\n  L: 0.5", "must be a percentage"),
    ("  R: 200\n  L: {value: R/400, tolerance: 5%}", "derived parameter"),
])
def test_bad_tolerances_are_located(text, msg):
    with pytest.raises(ModelError) as exc:
        model(text)
    p = exc.value.problems[0]
    assert p.code == "M105" and msg in p.message
    assert p.location.file == "m.yaml" and p.location.line >= 4


def test_schema_knows_tolerance():
    jsonschema = pytest.importorskip("jsonschema")
    from bondgraph.schema import load_schema
    import yaml
    doc = yaml.safe_load(BASE.format(params="  R: {value: 200, tolerance: 5%}\n  L: 0.5"))
    jsonschema.validate(doc, load_schema())
    doc["parameters"]["R"]["tolerance"] = {"a": 1}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, load_schema())
