"""Whitelist parser: the functions of nonlinear laws (sign, abs, min, max, tanh,
atan, where, piecewise), parsed to sympy and evaluated in double precision."""
from __future__ import annotations

import math

import pytest
import sympy

from bondgraph.errors import ModelError
from bondgraph.expressions import evaluate_float, parse_expression
from bondgraph.model import symbol


@pytest.mark.parametrize("text, values, expected", [
    ("sign(e)*sqrt(abs(e))", {"e": -4.0}, -2.0),
    ("min(a, b, 3)", {"a": 5.0, "b": 4.0}, 3.0),
    ("max(a, -b)", {"a": -5.0, "b": 4.0}, -4.0),
    ("tanh(a) + atan(a)", {"a": 0.3}, math.tanh(0.3) + math.atan(0.3)),
    ("atan2(a, b)", {"a": 1.0, "b": -1.0}, math.atan2(1.0, -1.0)),
    ("where(e > 0, 2*e, -e)", {"e": -3.0}, 3.0),
    ("where(e > 0 and e < 1, 1, 0)", {"e": 0.5}, 1.0),
    ("piecewise(a < 0, -1, a < 2, a, 2)", {"a": 1.5}, 1.5),
    ("piecewise(a < 0, -1, a < 2, a, 2)", {"a": 7.0}, 2.0),
    ("cosh(a) - sinh(a) + tan(a)", {"a": 0.2}, math.exp(-0.2) + math.tan(0.2)),
])
def test_functions_parse_and_evaluate(text, values, expected):
    expr = parse_expression(text)
    assert evaluate_float(expr, values) == pytest.approx(expected, rel=1e-14)
    # The same value through sympy: the parser builds the expression meant.
    subs = {symbol(k): v for k, v in values.items()}
    assert float(expr.xreplace(subs)) == pytest.approx(expected, rel=1e-12)


def test_where_is_a_piecewise():
    e = symbol("e")
    assert parse_expression("where(e >= 0, e, 0)") == sympy.Piecewise((e, e >= 0), (0, True))


@pytest.mark.parametrize("text, fragment", [
    ("where(e > 0, 1)", "three arguments"),
    ("piecewise(e > 0, 1)", "condition/value pairs"),
    ("min(e)", "at least 2"),
    ("atan2(e, 1, 2)", "exactly 2"),
    ("where(1 > 0, e, 0)", "constant"),
    ("where(e, 1, 0)", "comparison"),
    ("sign(e, 1)", "exactly one argument"),
    ("max", "without an argument"),
    ("clip(e, 0, 1)", "unknown function"),
])
def test_misuse_is_refused_with_a_reason(text, fragment):
    with pytest.raises(ModelError) as ei:
        parse_expression(text)
    assert fragment in ei.value.problems[0].message
