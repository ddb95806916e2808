"""bondgraph.fast_sympy builds the objects sympy's own constructors build."""
from __future__ import annotations

import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from bondgraph import fast_sympy
from bondgraph.fast_sympy import negative, product, real_symbol

_SYMS = [sympy.Symbol(n, real=True) for n in ("a", "b", "c", "R_1", "L_10", "L_2")]
_SYMS += [sympy.Dummy("w1"), sympy.Dummy("w2"), sympy.Symbol("z")]


def _same(x, y) -> bool:
    return x == y and hash(x) == hash(y) and type(x) is type(y) and sympy.srepr(x) == sympy.srepr(y)


def test_checks_pass_on_this_sympy():
    # Otherwise the fast paths are off and the tests below compare sympy with itself.
    assert fast_sympy._check_symbol() and fast_sympy._check_product()
    assert fast_sympy._check_negative()


def test_real_symbol_is_sympys_symbol():
    s = real_symbol("hybond_fresh_name")
    t = sympy.Symbol("hybond_fresh_name", real=True)
    assert _same(s, t)
    assert s.is_real and s.is_commutative and s.is_positive is None
    assert s.is_finite == t.is_finite and s.is_zero == t.is_zero
    assert s.assumptions0 == t.assumptions0
    assert {s: 1}[t] == 1
    assert _same(s / 2 + t, sympy.Rational(3, 2) * t)
    assert s != sympy.Symbol("hybond_fresh_name")   # assumptions count, as in sympy


factor = st.tuples(st.sampled_from(range(len(_SYMS))), st.integers(-3, 3).filter(bool))
coefficient = st.sampled_from([sympy.Integer(1), sympy.Integer(-1), sympy.Integer(2),
                               sympy.Rational(-3, 7), sympy.Float(0.5), sympy.Integer(0)])
monomial = st.builds(lambda c, fs: c * sympy.Mul(*[_SYMS[i] ** e for i, e in fs]),
                     coefficient, st.lists(factor, max_size=4))
term = st.one_of(monomial, monomial.map(lambda m: m + _SYMS[0]),
                 monomial.map(lambda m: sympy.sqrt(2) * m))


@settings(max_examples=100)
@given(term, term)
def test_product_is_sympys_product(x, y):
    assert _same(product(x, y), x * y)
    assert _same(product(y, x), y * x)


@settings(max_examples=100)
@given(term)
def test_negative_is_sympys_negation(x):
    # monomials (the coefficient negated or -1 put in front), sums, floats,
    # sqrt(2) times a monomial (a coefficient that is no Rational)
    assert _same(negative(x), -x)
    assert _same(negative(negative(x)), -(-x))


def test_negative_of_products_of_fresh_symbols():
    # the derivation's case: R/L and -1/(R*C) over symbols sympy has not seen,
    # so that sympy's cached coefficient split holds nothing for them
    for k in range(20):
        r, l, c = (real_symbol(f"hb_neg_{n}_{k}") for n in "RLC")
        for v in (product(r, 1 / l), -1 / (r * c), sympy.Rational(3, 2) * r * l, r ** 2 / c):
            assert _same(negative(v), -v)
