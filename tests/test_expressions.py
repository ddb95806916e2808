"""The whitelist expression parser: grammar, refusals with columns, bounds, guards."""
from __future__ import annotations

import math
import time

import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from bondgraph.errors import Location, ModelError
from bondgraph.expressions import evaluate_float, parse_expression, parse_guard
from bondgraph.model import symbol

x, y = symbol("x"), symbol("y")


@pytest.mark.parametrize("text, expected", [
    ("2", sympy.Integer(2)), ("1 + 2*3", sympy.Integer(7)), ("(1 + 2)*3", sympy.Integer(9)),
    ("2**3**2", sympy.Integer(512)), ("-2**2", sympy.Integer(-4)), ("7/2", sympy.Rational(7, 2)),
    ("x - -y", x + y), ("+x", x), ("x/y*2", 2 * x / y), ("sqrt(x)", sympy.sqrt(x)),
    ("exp(x) + log(y)", sympy.exp(x) + sympy.log(y)),
    ("sin(x)*cos(y)", sympy.sin(x) * sympy.cos(y)),
    ("2*pi", 2 * sympy.pi), ("x**2", x ** 2), ("1e-3*x", sympy.Float(1e-3) * x),
])
def test_grammar(text, expected):
    assert sympy.simplify(parse_expression(text) - expected) == 0


def test_symbols_are_real_hybond_symbols():
    e = parse_expression("Cy*rho*g")
    assert e.free_symbols == {symbol("Cy"), symbol("rho"), symbol("g")}
    assert all(s.is_real for s in e.free_symbols)


@pytest.mark.parametrize("text, fragment, column", [
    ("__import__('os').system('ls')", "attribute access", 0),
    ("x.real", "attribute access", 0),
    ("x[0]", "subscripts", 0),
    ("(lambda: 1)()", "lambda is not allowed", 0),
    ("(1)(2)", "only the functions", 0),
    ("[a for a in b]", "comprehensions", 0),
    ("sum(a for a in b)", "unknown function", 0),
    ("f'{x}'", "f-strings", 0),
    ("'text'", "strings", 0),
    ("1 + open('f')", "unknown function 'open'", 4),
    ("x ^ 2", "operator '^'", 0),
    ("x % 2", "operator '%'", 0),
    ("x if y else 1", "conditional", 0),
    ("(x := 1)", "assignments", 1),
    ("sqrt(x, y)", "exactly one argument", 0),
    ("sqrt(x=1)", "exactly one argument", 0),
    ("x < 1", "only allowed in guards", 0),
    ("x and y", "only allowed in guards", 0),
    ("1j", "complex", 0),
    ("True", "not a number", 0),
    ("x +", "syntax error", None),
    ("", "empty", 0),
    ("sqrt", "without an argument", 0),
    ("2 * (1, 2)", "tuples", 4),
    ("{1: 2}", "dicts", 0),
])
def test_refused_constructs_name_the_problem_and_column(text, fragment, column):
    with pytest.raises(ModelError) as ei:
        parse_expression(text, location=Location("m.yaml", 3, 10))
    (p,) = ei.value.problems
    assert fragment in p.message and p.code == "M050" and p.line == 3
    if column is not None:
        assert p.column == 10 + column


def test_unknown_names_are_all_reported_with_columns_and_suggestions():
    with pytest.raises(ModelError) as ei:
        parse_expression("Ra*i + Lb*z", names={"Ra", "La"}, location=Location("m", 1, 5),
                         kind="parameter")
    probs = ei.value.problems
    assert [(p.column, p.code) for p in probs] == [(8, "M051"), (12, "M051"), (15, "M051")]
    assert "did you mean 'La'" in probs[1].hint


def test_columns_count_characters_not_bytes():
    with pytest.raises(ModelError) as ei:
        parse_expression("é + x.y", names=None, location=Location(None, 1, 1))
    assert ei.value.problems[0].column == 5


@pytest.mark.parametrize("text", ["9**9**9", "10**400", "2**(10**300)", "x**(10**300)",
                                  "exp(exp(exp(100)))", "(10**300)**2", "1e5000",
                                  "10**300*10**300", "-" * 1000 + "1", "(" * 300 + "1" + ")" * 300,
                                  "x" + "+x" * 2000])
def test_huge_or_deep_input_is_refused_quickly(text):
    # a guard against runaway work (a huge power or nested exp evaluated, a deep
    # recursion), not a speed test: CPU time of this process, so that a loaded
    # machine's waiting does not count, with a bound far above the milliseconds
    # a refusal takes
    t0 = time.process_time()
    with pytest.raises(ModelError):
        parse_expression(text)
    assert time.process_time() - t0 < 5.0


def test_guards():
    l, i = symbol("l"), symbol("i")
    assert parse_guard("l >= 1.5") == sympy.Ge(l, sympy.Float(1.5))
    assert parse_guard("0.8 < l < 1.5") == sympy.And(sympy.Lt(0.8, l), sympy.Lt(l, 1.5))
    g = parse_guard("l <= 0.8 or not i > 2 and i < 5")
    assert g.subs({l: 0.5, i: 3}) == sympy.true
    assert g.subs({l: 1.0, i: 1.5}) == sympy.true
    assert g.subs({l: 1.0, i: 6}) == sympy.false
    assert parse_guard("l - 2*i >= -1").free_symbols == {l, i}


@pytest.mark.parametrize("text, fragment", [
    ("l == 1", "'=='"), ("l != 1", "'!='"), ("l", "must be a comparison"),
    ("1 < 2", "always true"), ("2 < 1", "always false"), ("l > 1 and True", "constant"),
    ("l in y", "'in'"), ("l.x > 1", "attribute"),
])
def test_bad_guards(text, fragment):
    with pytest.raises(ModelError, match=fragment):
        parse_guard(text)


def test_guard_unknown_output():
    with pytest.raises(ModelError) as ei:
        parse_guard("l >= 1.5 and q < 2", names={"l", "i"}, location=Location("m", 4, 20))
    (p,) = ei.value.problems
    assert p.code == "M051" and p.column == 33 and "output" in p.message


def test_evaluate_float_matches_sympy_and_is_bounded():
    e = parse_expression("sqrt(a)*exp(-b) + log(a)/cos(b) - a**-1.5 + pi")
    vals = {"a": 2.3, "b": 0.4}
    ref = float(e.subs({symbol(k): v for k, v in vals.items()}).evalf())
    assert evaluate_float(e, vals) == pytest.approx(ref, rel=1e-12)
    with pytest.raises(OverflowError):
        evaluate_float(parse_expression("exp(exp(a))"), {"a": 100.0})
    with pytest.raises(ValueError):
        evaluate_float(parse_expression("sqrt(a)"), {"a": -1.0})


# -- property: random arithmetic agrees with an independent float evaluation --------
def _leaf():
    return st.one_of(
        st.integers(1, 9).map(lambda n: (str(n), float(n))),
        st.sampled_from([("a", 1.7), ("b", 0.6), ("pi", math.pi)]),
    )


def _extend(children):
    def binop(args):
        (ta, va), op, (tb, vb) = args
        if op == "/" and abs(vb) < 1e-6:
            op = "*"
        if op == "**":
            # sin(pi) is 1.2e-16 in floats but exactly 0 to sympy: a base that
            # small is treated as zero, or the float oracle divides by it.
            tiny = va <= 1e-9
            tb, vb = ("2", 2.0) if abs(vb) > 3 or tiny else (tb, vb)
            if tiny:
                return f"({ta})*({tb})", va * vb
        val = {"+": va + vb, "-": va - vb, "*": va * vb,
               "/": va / vb if op == "/" else 0, "**": va ** vb if op == "**" else 0}[op]
        return f"({ta}){op}({tb})", val

    def func(args):
        name, (t, v) = args
        if name in ("sqrt", "log") and v <= 1e-6:  # sympy knows sin(pi) is exactly 0
            name = "exp" if v < 5 else "sin"
        if name == "exp" and v > 5:
            name = "cos"
        fn = {"sqrt": math.sqrt, "log": math.log, "exp": math.exp, "sin": math.sin,
              "cos": math.cos}[name]
        return f"{name}({t})", fn(v)

    return st.one_of(
        st.tuples(children, st.sampled_from(["+", "-", "*", "/", "**"]), children).map(binop),
        st.tuples(st.sampled_from(["sqrt", "log", "exp", "sin", "cos"]), children).map(func),
        children.map(lambda tv: (f"-({tv[0]})", -tv[1])),
    )


@settings(max_examples=150, deadline=None)
@given(st.recursive(_leaf(), _extend, max_leaves=8))
def test_random_expressions_agree_with_float_arithmetic(tv):
    text, value = tv
    if not math.isfinite(value) or abs(value) > 1e12:
        return
    e = parse_expression(text, names={"a", "b"})
    got = evaluate_float(e, {"a": 1.7, "b": 0.6})
    assert got == pytest.approx(value, rel=1e-9, abs=1e-9)


def test_memoized_parse_still_checks_names_and_reports_the_same_errors():
    """A text parsed once is returned from the memo only where its names are allowed;
    elsewhere the error is the first parse's, at the caller's location."""
    text = "K13*Beta*sign(e)*sqrt(abs(e)) + q_memo_probe"
    first = parse_expression(text, {"K13", "Beta", "e", "q_memo_probe"})
    assert parse_expression(text, {"K13", "Beta", "e", "q_memo_probe", "x"}) is first
    assert parse_expression(text) is first
    loc = Location("m.yaml", 7, 11)
    with pytest.raises(ModelError) as exc:
        parse_expression(text, {"K13", "Beta", "e"}, location=loc, kind="parameter")
    (p,) = exc.value.problems
    assert (p.code, p.location, p.message) == ("M051", Location("m.yaml", 7, 11 + text.index("q_memo")),
                                               "unknown parameter 'q_memo_probe'")
    g = parse_guard("h_memo_probe >= 2", {"h_memo_probe"})
    assert parse_guard("h_memo_probe >= 2", {"h_memo_probe"}) is g
    with pytest.raises(ModelError):
        parse_guard("h_memo_probe >= 2", {"h"})
