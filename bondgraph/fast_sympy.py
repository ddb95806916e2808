"""sympy objects of the derivation's hot loops, built without sympy's general constructors.

A large model makes tens of thousands of parameter symbols and products of
them; sympy's ``Symbol(name, real=True)`` (an LRU-cached constructor, ~18 us)
and ``Mul`` (the general ``flatten``, ~100 us for ``R * L**-1``) cost a third
of deriving a 10^4-stage ladder. The two functions here build the *same*
objects (equal, same hash, same ``srepr``, same assumptions) directly where
the canonical form is known in advance, and defer to sympy otherwise.

Notes
-----
:func:`real_symbol` fills the three slots sympy's ``Symbol.__xnew__`` fills
from the assumptions sympy itself computes for ``real=True`` (shared by all
such symbols, as sympy's own cache shares them). :func:`product` handles
products of *monomials* -- a rational coefficient times distinct symbols,
each to a non-zero integer power -- with no base in common between the two
factors: ``Mul.flatten`` then combines nothing, multiplies the coefficients,
and sorts the factors by ``Basic.compare``, which is what is done here. Both
check themselves against sympy once, on first use, and fall back to sympy's
constructors for good if a sympy version builds anything differently.

References
----------
.. [1] sympy/core/mul.py, ``Mul.flatten``; sympy/core/symbol.py,
   ``Symbol.__xnew__`` (sympy 1.12-1.14).
"""
from __future__ import annotations

from functools import cmp_to_key
from typing import Any

import sympy
from sympy.core.expr import Expr

__all__ = ["real_symbol", "product", "reciprocal", "negative"]

_Symbol, _Dummy, _Pow, _Mul = sympy.Symbol, sympy.Dummy, sympy.Pow, sympy.Mul
_Integer, _Rational = sympy.Integer, sympy.Rational
_ONE = sympy.S.One
_COMPARE = sympy.Basic.compare
_SORT_KEY = cmp_to_key(_COMPARE)
_BASES = (_Symbol, _Dummy)

_assumptions: tuple | None = None   # (kb, orig, assumptions0) of real=True, once checked
_symbol_ok: bool | None = None
_product_ok: bool | None = None
_reciprocal_ok: bool | None = None
_negative_ok: bool | None = None
_MINUS_ONE = sympy.S.NegativeOne


def _made_symbol(name: str) -> Any:
    obj = Expr.__new__(_Symbol)
    obj.name = name
    obj._assumptions, obj._assumptions_orig, obj._assumptions0 = _assumptions  # type: ignore[misc]
    return obj


def _same(a: Any, b: Any) -> bool:
    return (a == b and hash(a) == hash(b) and type(a) is type(b)
            and sympy.srepr(a) == sympy.srepr(b))


def _check_symbol() -> bool:
    global _assumptions
    try:
        kb, orig, a0 = _Symbol._canonical_assumptions(real=True)
        _assumptions = (kb, orig, tuple(sorted(a0.items())))
        a, b = _made_symbol("_hybond_check"), _Symbol("_hybond_check", real=True)
        return (_same(a, b) and a._assumptions0 == b._assumptions0
                and a.assumptions0 == b.assumptions0 and a.is_real is True)
    except Exception:  # any other sympy: its own constructor
        return False


def real_symbol(name: str) -> sympy.Symbol:
    """``sympy.Symbol(name, real=True)``, built directly (a new object each call)."""
    global _symbol_ok
    if _symbol_ok is None:
        _symbol_ok = _check_symbol()
    if _symbol_ok:
        return _made_symbol(name)
    return _Symbol(name, real=True)


def _monomial(v: Any) -> tuple | None:
    """(coefficient, factors) of a monomial, None for anything else."""
    t = type(v)
    if t in _BASES:
        return (_ONE, (v,)) if v.is_commutative else None
    if t is _Pow:
        b, e = v.args
        return (_ONE, (v,)) if type(b) in _BASES and e.is_Integer and b.is_commutative else None
    if t is _Mul and v.is_commutative:
        args = v.args
        first = args[0]
        if first.is_Rational:
            coeff, factors = first, args[1:]
        else:
            coeff, factors = _ONE, args
        for f in factors:  # commutative: the Mul is
            tf = type(f)
            if tf in _BASES:
                continue
            if tf is _Pow and type(f.args[0]) in _BASES and f.args[1].is_Integer:
                continue
            return None
        return coeff, factors
    return None


def _base(f: Any) -> Any:
    return f.args[0] if type(f) is _Pow else f


def _product(a: Any, b: Any) -> Any:
    ma = _monomial(a)
    if ma is None:
        return a * b
    mb = _monomial(b)
    if mb is None:
        return a * b
    ca, fa = ma
    cb, fb = mb
    if len(fa) == 1 and len(fb) == 1:
        # The commonest product (R * L**-1): the set test and the sort below
        # for two factors, written out (sorted keeps x first unless y < x).
        x, y = fa[0], fb[0]
        bx, by = _base(x), _base(y)
        # Two plain symbols of different names are different (sympy's __eq__
        # compares their names first); anything else by sympy's ==.
        if not (type(bx) is _Symbol and type(by) is _Symbol and bx.name != by.name) \
                and bx == by:
            return a * b  # powers combine: sympy's flatten
        factors = [y, x] if _order(y, x) < 0 else [x, y]
    else:
        bases = {_base(f) for f in fa}
        if any(_base(f) in bases for f in fb):
            return a * b  # powers combine: sympy's flatten
        factors = sorted(fa + fb, key=_SORT_KEY)
    # one coefficient is mostly 1: the other is the product's
    coeff = cb if ca is _ONE else ca if cb is _ONE else ca * cb
    if coeff is not _ONE:
        factors.insert(0, coeff)
    if len(factors) == 1:
        return factors[0]
    return _Mul._from_args(tuple(factors), True)


_CLASS_ORDER: dict[tuple[type, type], int] = {}


def _order(y: Any, x: Any) -> int:
    """``Basic.compare(y, x)``; for objects of two classes of different names, once per pair.

    ``Basic.compare`` of such objects is the order of their classes' names
    (``_cmp_name``: a search of sympy's class list), whatever the objects.
    """
    ty, tx = type(y), type(x)
    if ty is tx or ty.__name__ == tx.__name__:
        return _COMPARE(y, x)
    c = _CLASS_ORDER.get((ty, tx))
    if c is None:
        c = _CLASS_ORDER[(ty, tx)] = _COMPARE(y, x)
    return c


def _check_product() -> bool:
    try:
        x, y, z = (_Symbol(n, real=True) for n in ("_hb_x", "_hb_y", "_hb_z"))
        w = _Dummy("_hb_w")
        cases = [(x, y), (y, 1 / x), (-x * y, z), (_Rational(3, 2) * x, -2 / (y * z)),
                 (w, x ** -2), (x * w ** 3, -y), (_Integer(-1) / x, _Integer(2) * z)]
        return all(_same(_product(a, b), a * b) and _same(_product(b, a), b * a)
                   for a, b in cases)
    except Exception:
        return False


def product(a: Any, b: Any) -> Any:
    """``a * b`` for sympy expressions; the monomial case without ``Mul.flatten``."""
    global _product_ok
    if _product_ok is None:
        _product_ok = _check_product()
    if _product_ok:
        return _product(a, b)
    return a * b


def _reciprocal(v: Any) -> Any:
    if type(v) in _BASES and v.is_commutative:
        # Pow.__new__(v, -1) on a symbol: none of its simplifications applies
        # (Symbol._eval_power gives None), so it is Expr.__new__ + commutativity.
        obj = Expr.__new__(_Pow, v, _MINUS_ONE)
        obj.is_commutative = True
        return obj
    return _ONE / v


def _check_reciprocal() -> bool:
    try:
        cases = [_Symbol("_hb_x", real=True), _Dummy("_hb_w"), _Symbol("_hb_y"),
                 _Symbol("_hb_p", positive=True), _Symbol("_hb_n", nonzero=True)]
        return all(_same(_reciprocal(x), _ONE / x) and _reciprocal(x).is_commutative
                   for x in cases)
    except Exception:
        return False


def _negative(v: Any) -> Any:
    if type(v) is _Mul:
        # Mul.__neg__'s own steps (the coefficient negated, or -1 put in
        # front) without its as_coeff_mul, a cached method whose cache look-up
        # hashes the product: most of the ~8 us a negated R/L took.
        args = v.args
        first = args[0]
        if first.is_Rational:
            c, rest = -first, args[1:]
        elif first.is_Number:
            return -v  # a float or an infinity: sympy's own steps
        else:
            c, rest = _MINUS_ONE, args
        if rest[0].is_Number:
            return -v
        return _Mul._from_args(rest if c is _ONE else (c,) + rest, v.is_commutative)
    return -v


def _check_negative() -> bool:
    try:
        x, y = _Symbol("_hb_x", real=True), _Symbol("_hb_y", real=True)
        w = _Dummy("_hb_w")
        cases = [x * y, x / y, -x * y, _Rational(3, 2) * x, _Rational(-3, 2) * x / y,
                 -x, 2 * w ** 3 * x, -1 / (x * y), x * (y + 1), sympy.Float(2.5) * x,
                 sympy.Float(-2.5) * x * y, x, 1 / x, x + y]
        return all(_same(_negative(v), -v) for v in cases)
    except Exception:
        return False


def negative(v: Any) -> Any:
    """``-v`` for a sympy expression; a product's without its cached coefficient split."""
    global _negative_ok
    if _negative_ok is None:
        _negative_ok = _check_negative()
    if _negative_ok:
        return _negative(v)
    return -v


def reciprocal(v: Any) -> Any:
    """``1 / v`` for a sympy expression; a symbol's without sympy's general constructors."""
    global _reciprocal_ok
    if _reciprocal_ok is None:
        _reciprocal_ok = _check_reciprocal()
    if _reciprocal_ok:
        return _reciprocal(v)
    return _ONE / v
