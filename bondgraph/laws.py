"""Nonlinear constitutive laws: parsing ``law:`` texts and solving them for a causality.

A law relates an element's own variables: for an R its effort ``e`` and
inward flow ``f``; for a C its effort ``e`` and displacement ``q`` (the state);
for an I its flow ``f`` and momentum ``p``. It is written for one of them,
``output = expression``, e.g. ``f = Kv*sign(e)*sqrt(abs(e))`` (an orifice),
``e = q/(rho*g*S)`` (a tank), ``e = R1*f + R3*f**3`` (a cubic damper). The
expression may also read parameters, outputs (detector names), signals and
the time ``t``.

Causality decides which variable the element must compute: an R receiving
effort computes ``f``, one receiving flow computes ``e``; a C in integral
causality computes ``e`` from ``q``, in derivative causality ``q`` from ``e``
(and then ``f = dq/dt``); an I likewise with ``f`` and ``p``. When the law is
written for the other variable, :func:`solve_law` inverts it symbolically.

Notes
-----
Inversion is attempted only where it is well defined and cheap:

* ``y = c*sign(v)*abs(v)**a`` (orifices, power laws; odd and monotone) gives
  ``v = sign(y/c)*abs(y/c)**(1/a)``, and ``y = c*v**k`` with k odd likewise
  ``v = sign(y/c)*abs(y/c)**(1/k)`` (real on both signs of y);
* otherwise, when the expression has no conditional parts (and is at most a
  cubic if it is a polynomial in ``v``), ``sympy.solve`` must find exactly one
  real solution, which must satisfy the law back at a sample point. sympy's
  own check of the roots is switched off: on a cubic with float coefficients
  (``f = 0.5*e + 1.0*e**3``) it simplified for hours.

A law that is not invertible for the causality it gets is reported by
:func:`law_diagnostics` (lint code C301) naming the element, and SCAP prefers
the causality the law is written for (resistors) so that this is avoided where
the graph allows.
"""
from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import sympy

from .causality_result import Diagnostic
from .elements import element_type
from .model import BondGraph, Element, Law, port_symbol

__all__ = ["LAW_CODES", "solve_law", "needed_variable", "law_diagnostics", "law_variables"]

#: Lint codes of laws -> (severity, title).
LAW_CODES = {
    "C301": ("error", "constitutive law cannot be solved for the causality assigned"),
}

_CONDITIONAL = (sympy.Piecewise, sympy.Min, sympy.Max, sympy.sign, sympy.Abs,
                sympy.Heaviside)


def law_variables(element: Element) -> tuple[str, str] | None:
    """``(co-energy variable, other)`` a law of ``element`` relates, or None.

    R: ``("e", "f")``; C: ``("e", "q")``; I: ``("f", "p")`` (storage types by
    their declaration).
    """
    spec = element_type(element.type)
    if spec.category == "resistor":
        return ("e", "f")
    if spec.storage is not None:
        return ("f", "p") if spec.storage.integral_at else ("e", "q")
    return None


def needed_variable(element: Element, at: bool, integral: bool = True) -> str:
    """The variable the causality makes ``element`` compute from its law.

    An R computes ``f`` when it receives effort (``at``, stroke at the R),
    else ``e``. A storage element computes its co-energy variable (C: ``e``,
    I: ``f``) in integral causality, its energy variable (``q``, ``p``) in
    derivative causality.
    """
    co, other = law_variables(element)  # type: ignore[misc]
    if element_type(element.type).storage is not None:
        return co if integral else other
    return "f" if at else "e"


def solve_law(law: Law, var: str) -> sympy.Expr | None:
    """``law`` solved for ``var``: an expression of the law's other variables, or None."""
    if law.output == var:
        return law.expr
    return _invert(law.output, law.expr, var)


@lru_cache(maxsize=4096)
def _invert(output: str, expr: sympy.Expr, var: str) -> sympy.Expr | None:
    y, v = port_symbol(output), port_symbol(var)
    if not expr.has(v):
        return None  # the law does not depend on var: nothing determines it
    odd = _odd_power(expr, v)
    if odd is not None:
        c, a = odd
        return sympy.sign(y / c) * sympy.Abs(y / c) ** (1 / a)
    if any(expr.has(f) for f in _CONDITIONAL) or expr.has(sympy.sin) or expr.has(sympy.cos):
        return None
    mono = _odd_monomial(expr, v)
    if mono is not None:
        c, k = mono
        return sympy.sign(y / c) * sympy.Abs(y / c) ** sympy.Rational(1, k)
    sol = _unwind(expr, y, v) if _occurrences(expr, v) == 1 else None
    if sol is None:
        if not _cheaply_invertible(expr, v):
            return None
        try:
            # check=False: sympy's own check simplifies every root and can run
            # for hours on a cubic with float coefficients; the root is checked
            # back at sample points below instead.
            sols = sympy.solve(sympy.Eq(y, expr), v, dict=False, check=False, simplify=False)
        except (NotImplementedError, ValueError, TypeError):
            return None
        sols = [s for s in sols if not s.has(sympy.I)]
        if len(sols) != 1:
            return None
        sol = sols[0]
    return sol if _inverts(expr, sol, y, v) else None


def _inverts(expr: sympy.Expr, sol: sympy.Expr, y: sympy.Symbol, v: sympy.Symbol) -> bool:
    """Whether ``sol(expr(v0)) == v0`` at sample points (a branch that is one).

    The points are taken on the law's side (``v0`` = 0.7 and -0.6, parameters
    1.4, 1.5...), so they lie in the law's range whatever it is; a point where
    the law itself is not real (``sqrt``, ``log``) is skipped, but 0.7 must work.
    """
    point = {s: sympy.Rational(7, 5) + sympy.Rational(i, 10) for i, s in
             enumerate(sorted(expr.free_symbols - {v}, key=str))}
    for v0 in (sympy.Rational(7, 10), sympy.Rational(-3, 5)):
        try:
            y0 = complex(expr.xreplace({**point, v: v0}).evalf())
            if abs(y0.imag) > 1e-12 or y0.real != y0.real or abs(y0.real) == float("inf"):
                if v0 > 0:
                    return False
                continue
            back = complex(sol.xreplace({**point, y: sympy.Float(y0.real, 30)}).evalf(30))
        except (TypeError, ValueError, ZeroDivisionError):
            return False
        if abs(back - float(v0)) > 1e-9:
            return False
    return True


def _occurrences(expr: sympy.Expr, v: sympy.Symbol) -> int:
    return sum(1 for a in sympy.preorder_traversal(expr) if a == v)


#: Inverses of the one-to-one functions a law may apply to its variable.
_INVERSES = {sympy.exp: sympy.log, sympy.log: sympy.exp, sympy.sinh: sympy.asinh,
             sympy.asinh: sympy.sinh, sympy.tanh: sympy.atanh, sympy.atanh: sympy.tanh,
             sympy.atan: sympy.tan}


def _unwind(expr: sympy.Expr, y: sympy.Expr, v: sympy.Symbol) -> sympy.Expr | None:
    """Invert ``y = expr`` for ``v`` occurring once, peeling one operation at a time.

    Direct and instantaneous where ``sympy.solve`` rewrites ``tanh`` into
    exponentials and took seconds; None for a non one-to-one step (an even
    power, ``cosh``) so that the caller refuses or tries ``solve``.
    """
    target = y
    while expr != v:
        if expr.is_Add or expr.is_Mul:
            rest, dep = expr.as_independent(v, as_Add=expr.is_Add)
            if dep == expr:
                return None
            target = target - rest if expr.is_Add else target / rest
            expr = dep
        elif expr.is_Pow:
            base, ex = expr.args
            if ex.has(v):
                if base.has(v) or not base.is_positive:
                    return None
                target, expr = sympy.log(target) / sympy.log(base), ex
            elif ex.is_Integer and ex % 2 == 1:
                target, expr = sympy.sign(target) * sympy.Abs(target) ** (1 / ex), base
            elif ex == -1:
                target, expr = 1 / target, base
            elif (1 / ex).is_Integer and 1 / ex > 0:
                target, expr = target ** (1 / ex), base
            else:
                return None
        elif expr.func in _INVERSES and len(expr.args) == 1:
            target, expr = _INVERSES[expr.func](target), expr.args[0]
        else:
            return None
    return target


def _odd_monomial(expr: sympy.Expr, v: sympy.Symbol) -> tuple[sympy.Expr, int] | None:
    """``(c, k)`` when ``expr == c*v**k`` with k odd and at least 3 (real inverse on all of R)."""
    if not expr.is_polynomial(v):
        return None
    terms = sympy.Poly(expr, v).terms()
    if len(terms) != 1 or terms[0][0][0] < 3 or terms[0][0][0] % 2 == 0:
        return None
    return terms[0][1], terms[0][0][0]


def _cheaply_invertible(expr: sympy.Expr, v: sympy.Symbol) -> bool:
    """Whether ``y = expr`` is worth handing to ``sympy.solve`` for ``v``.

    A polynomial in ``v`` up to degree three (a monotone cubic damper has one
    real root, in Cardano's form); a quartic's closed-form roots run to pages
    and are never a single real branch. Any other expression is tried.
    """
    if expr.is_polynomial(v):
        return sympy.degree(expr, v) <= 3
    return True


def _odd_power(expr: sympy.Expr, v: sympy.Symbol) -> tuple[sympy.Expr, sympy.Expr] | None:
    """``(c, a)`` when ``expr == c*sign(v)*abs(v)**a`` with c, a free of v, a > 0."""
    c, rest = expr.as_independent(v, as_Add=False)
    if rest == sympy.sign(v) * sympy.Abs(v):
        return c, sympy.Integer(1)
    if not rest.is_Mul:
        return None
    parts = list(rest.args)
    if sympy.sign(v) not in parts:
        return None
    parts.remove(sympy.sign(v))
    if len(parts) != 1:
        return None
    p = parts[0]
    if p == sympy.Abs(v):
        return c, sympy.Integer(1)
    if p.is_Pow and p.base == sympy.Abs(v) and not p.exp.has(v) and p.exp.is_positive:
        return c, p.exp
    return None


def law_diagnostics(model: BondGraph, strokes: Mapping[str, str], states: list[str],
                    derivative: list[str], mode: str | None = None) -> list[Diagnostic]:
    """C301 for each element whose law cannot give what its causality needs.

    An element bonded to a junction that is off in ``mode`` is left out: the
    junction imposes its zero, and the variable the law would give is read by
    nothing.
    """
    out = []
    integral = set(states)
    off = model.off_junctions(mode) if mode in model.modes else frozenset()
    for el in model.elements.values():
        if el.law is None:
            continue
        bonds = model.bonds_of(el.name)
        if len(bonds) != 1 or bonds[0].name not in strokes:
            continue
        b = bonds[0]
        if b.other(el.name) in off:
            continue  # the off junction's zero: the law's other variable is read by nothing
        at = strokes[b.name] == el.name
        if el.is_storage:
            if el.name not in integral and el.name not in derivative:
                continue
            var = needed_variable(el, at, integral=el.name in integral)
            what = "integral" if el.name in integral else "derivative"
        else:
            var = needed_variable(el, at)
            what = "conductance" if at else "resistance"
        if solve_law(el.law, var) is None:
            out.append(Diagnostic(
                "C301", "error",
                f"{el.label}: the law '{el.law.text}' cannot be solved for {var} "
                f"({what} causality)", (el.name,), (b.name,), None, el.law.location,
                f"write the law for {var} ('{var} = ...'), or change the model so that "
                f"{el.name} gets the causality its law is written for"))
    return out
