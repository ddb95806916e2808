"""The light expression path of loading (no sympy) against the full whitelist parser."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import sympy
from hypothesis import example, given, settings
from hypothesis import strategies as st

import bondgraph
from bondgraph import loader
from bondgraph.errors import ModelError
from bondgraph.expressions import evaluate_float, parse_expression, parse_guard
from bondgraph.light_expressions import LightExpr, parse_light
from bondgraph.model import symbol

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.yaml"))


def _full_path(monkeypatch):
    """The loader as it was: every expression through the full parser, sympy numbers."""
    monkeypatch.setattr(loader, "parse_light", lambda *a, **k: None)
    monkeypatch.setattr(loader, "light_number",
                        lambda v: sympy.Integer(v) if isinstance(v, int) else sympy.Float(v))
    monkeypatch.setattr(loader, "light_name", symbol)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_bundled_models_equal_the_full_parser(path, monkeypatch):
    light = bondgraph.load(path)
    _full_path(monkeypatch)
    full = bondgraph.load(path)
    assert list(light.parameters) == list(full.parameters)
    for n, p in full.parameters.items():
        q = light.parameters[n]
        assert q.symbol == p.symbol and q.expr == p.expr and q.derived == p.derived
        assert q.value == p.value or (math.isnan(q.value) and math.isnan(p.value))
    for n, e in full.elements.items():
        assert light.elements[n].value == e.value
    for a, b in zip(light.automaton.transitions if light.automaton else (),
                    full.automaton.transitions if full.automaton else ()):
        assert a.guard.expr == b.guard.expr and a.guard.outputs == b.guard.outputs
    assert light.inputs == full.inputs


def test_lint_imports_neither_sympy_nor_networkx():
    code = ("import sys\nfrom bondgraph.cli import main\n"
            "try:\n    main(['lint', sys.argv[1]])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('sympy', 'networkx', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, str(ROOT / "models" / "dc_motor_pump_tank.yaml")],
                         capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


_NAMES = ("a", "b", "c", "x")
_VALUES = {"a": 2.5, "b": -0.75, "c": 1e-3, "x": 0.0}
_atom = st.one_of(st.sampled_from(_NAMES), st.sampled_from(["0", "1", "2.5", "1e300", "3", "pi"]))


def _combine(children):
    return st.one_of(
        st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**"]), children).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        children.map(lambda c: f"-{c}"),
        children.map(lambda c: f"sqrt({c})"))


_exprs = st.recursive(_atom, _combine, max_leaves=5)


def _outcome(fn):
    try:
        v = fn()
    except ModelError:
        return "error", None
    except (ArithmeticError, ValueError) as exc:
        return type(exc).__name__, None
    return "ok", v


@settings(max_examples=150, deadline=None)
@given(_exprs)
@example("(1 ** a)")  # sympy folds 1**a to 1: the light walk must hand it to the full parser
@example("+1 ** a")
def test_light_parse_equals_full_parse(text):
    light = parse_light(text, _NAMES)
    full = _outcome(lambda: parse_expression(text, _NAMES))
    if light is None:
        return  # outside the light subset: the loader takes the full parser
    assert isinstance(light, LightExpr)
    assert full[0] == "ok"  # the light subset never accepts what the full parser refuses
    assert light.sympy() == full[1]
    assert light.names == {s.name for s in full[1].free_symbols}
    want = _outcome(lambda: evaluate_float(full[1], _VALUES))
    got = _outcome(lambda: light.evaluate(_VALUES))
    if want[0] == "ok" and got[0] == "ok" and math.isfinite(want[1]):
        assert got[1] == pytest.approx(want[1], rel=1e-12, abs=1e-300)
    elif want[0] == "ok" or got[0] == "ok":
        # checks only ask "finite or not": both must agree on that
        assert not (want[0] == "ok" and math.isfinite(want[1])) and \
            not (got[0] == "ok" and math.isfinite(got[1]))


@pytest.mark.parametrize("text", ["l >= 1.5", "0.8 < l < 1.5", "l <= 0.8 and not w > 2",
                                  "2*l - w > 0", "l >= 0"])
def test_light_guards_equal_full_guards(text):
    light = parse_light(text, ("l", "w"), guard=True)
    assert light is not None
    assert light.sympy() == parse_guard(text, ("l", "w"))


@pytest.mark.parametrize("text", ["l - l > 0", "l**2 >= 0", "1 < 2", "abs(l) > 1", "l > pi",
                                  "l == 1", "q > 1"])
def test_guards_sympy_could_decide_take_the_full_parser(text):
    assert parse_light(text, ("l", "w"), guard=True) is None
