"""A mode's numeric matrices as a fast function of a few of its parameters.

:meth:`StateSpaceModel.to_numpy <bondgraph.statespace.StateSpaceModel.to_numpy>`
resolves every parameter (derived ones through sympy) and walks every matrix
entry's expression on each call: about a millisecond for a three-state mode.
A fit that moves a few parameters calls it thousands of times.
:func:`numpy_function` does that work once: the parameters that do not depend on
the moved ones are resolved once, and each matrix's expression DAG becomes a
tape of float operations in the order the walk of ``to_numpy`` takes them
(``math.fsum`` for a sum, ``math.prod`` for a product, ``**``, ``exp``/``log``/
``sin``/``cos``), so the function returns the same arrays, bit for bit, as
``to_numpy`` with the same values. A derived parameter that reads a moved one is
computed as ``to_numpy`` computes it (its sympy definition with the values put
in). Whatever the tape cannot reproduce (an entry sympy must evaluate, a value
that is not a finite real, a descriptor model) goes to ``to_numpy`` itself, with
its errors.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .model import _finite_value, resolve_parameter_values
from .statespace import _FUNCS, StateSpaceModel, _float_sum

__all__ = ["numpy_function"]

_SYM, _ADD, _MUL, _POW, _FUN = range(5)


class _Fallback(Exception):
    """The tape cannot reproduce ``to_numpy`` here: call it."""


def _tape(mats, leaves: dict):
    """The DAG of the matrices' entries as ``(ops, entries)``.

    ``ops`` a list of ``(slot, kind, arg)`` in evaluation order, ``entries``
    per matrix ``(shape, [(i, j, slot)])``; ``leaves`` maps a symbol to its slot
    (filled in by the caller) and is extended with the constants' slots."""
    slot_of: dict = {}
    consts: list = []
    ops: list = []

    def slot(e):
        got = slot_of.get(id(e))
        if got is not None:
            return got[1]
        stack = [e]
        while stack:
            x = stack[-1]
            if id(x) in slot_of:
                stack.pop()
                continue
            if x.is_Symbol:
                k = leaves.setdefault(x, len(leaves))
            elif x.is_Number or x.is_NumberSymbol:
                k = len(leaves)
                leaves[("const", len(consts))] = k
                consts.append((k, float(x)))
            else:
                todo = [a for a in x.args if id(a) not in slot_of]
                if todo:
                    stack.extend(todo)
                    continue
                args = tuple(slot_of[id(a)][1] for a in x.args)
                k = len(leaves)
                leaves[("op", len(ops))] = k
                if x.is_Add:
                    ops.append((k, _ADD, args))
                elif x.is_Mul:
                    ops.append((k, _MUL, args))
                elif x.is_Pow:
                    ops.append((k, _POW, args))
                elif x.func in _FUNCS:
                    ops.append((k, _FUN, (_FUNCS[x.func], args[0])))
                else:
                    raise _Fallback
            slot_of[id(x)] = (x, k)
            stack.pop()
        return slot_of[id(e)][1]

    entries = []
    for M in mats:
        entries.append((M.shape, [(i, j, slot(v)) for (i, j), v in M.todok().items()]))
    return ops, entries, consts


def _sympy_arithmetic(expr, canon):
    """``f(vals) -> float``: the value sympy gives ``expr.xreplace(vals)``, in floats.

    With floats put in, sympy evaluates a product or a sum of its numbers one
    argument after the other in the order of its arguments (each operation
    rounded to 53 bits: IEEE's own rounding), ``x**-1`` as the rounded ``1/x`` and
    ``x**2`` as ``x*x``. Only those nodes (and symbols, rationals, floats) are
    taken; otherwise None, and for a value where the rounding of zero's sign or of
    a non-finite number could differ, ``f`` returns None: the caller then asks
    sympy."""
    import sympy

    def build(e):
        if e.is_Symbol:
            key = canon.get(e, e)
            return lambda v: v[key]
        if isinstance(e, (sympy.Integer, sympy.Rational, sympy.Float)):
            c = float(e)
            return lambda v: c
        if e.is_Mul or e.is_Add:
            parts = [build(a) for a in e.args]
            if any(q is None for q in parts):
                return None
            if e.is_Mul:
                def mul(v, parts=parts):
                    acc = 1.0
                    for q in parts:
                        acc = acc * q(v)
                    return acc
                return mul

            def add(v, parts=parts):
                acc = parts[0](v)
                for q in parts[1:]:
                    acc = acc + q(v)
                return acc
            return add
        if e.is_Pow and isinstance(e.exp, sympy.Integer) and int(e.exp) in (-1, 2):
            q = build(e.base)
            if q is None:
                return None
            if int(e.exp) == -1:
                return lambda v: 1.0 / q(v)
            return lambda v: q(v) * q(v)
        return None

    fn = build(expr)
    if fn is None:
        return None

    def value(vals):
        try:
            got = float(fn(vals))
        except (ArithmeticError, KeyError, TypeError):
            return None
        return got if math.isfinite(got) and got != 0.0 else None
    return value


def numpy_function(ss: StateSpaceModel, names: Sequence[str],
                   base: Mapping[str, float] | None = None
                   ) -> Callable[[Mapping[str, float]], tuple]:
    """``f(values) -> (A, B, C, D)``, the same as ``ss.to_numpy({**base, **values})``.

    Parameters
    ----------
    ss : StateSpaceModel
    names : sequence of str
        The parameters ``values`` gives (each call gives all of them).
    base : mapping, optional
        Parameter name -> number for the others (as ``to_numpy``'s ``values``).

    Returns
    -------
    callable
        Of a mapping name -> number over ``names``; it returns float arrays that
        equal ``to_numpy``'s bit for bit (the module docstring says how), or
        raises what ``to_numpy`` raises.
    """
    base = dict(base or {})
    moved = set(names)
    params = ss.parameters
    full = lambda values: ss.to_numpy({**base, **values})     # noqa: E731
    if ss.E is not None or not moved <= set(params):
        return full
    # the parameters the moved ones reach (a derived one that is not overridden
    # reads its definition's symbols), in an order that resolves them
    reach: list = []
    syms = {params[k].symbol for k in moved}
    free = {p.name: p.expr.free_symbols for p in params.values()
            if p.name not in moved and p.name not in base}
    grew = True
    while grew:
        grew = False
        for p in params.values():
            if p.name in free and p not in reach and free[p.name] & syms:
                reach.append(p)
                syms.add(p.symbol)
                grew = True
    # dependencies first (a derived parameter may read another reached one)
    order: list = []
    left = list(reach)
    while left:
        done = {q.symbol for q in reach} - {q.symbol for q in left}
        ready = [q for q in left if not (free[q.name] & ({r.symbol for r in left} - done))]
        if not ready:
            return full
        order += ready
        left = [q for q in left if q not in ready]
    try:
        values0 = resolve_parameter_values(params, base)
        leaves: dict = {}
        ops, entries, consts = _tape((ss.A, ss.B, ss.C, ss.D), leaves)
    except Exception:              # not reproducible here: to_numpy's own path
        return full
    aux = list(ss.aux or ())
    # every symbol as the key object of values0 (a lookup by the same object skips
    # sympy's structural comparison: most of a call's time otherwise)
    canon = {s_: s_ for s_ in values0}
    sym_slots = [(canon.get(s_, s_), k) for s_, k in leaves.items() if not isinstance(s_, tuple)]
    by_name = {canon.get(params[k].symbol, params[k].symbol): k for k in moved}
    reach = [(q, canon.get(q.symbol, q.symbol), _sympy_arithmetic(q.expr, canon))
             for q in order]
    width = len(leaves)

    def evaluate(values: Mapping[str, float]):
        vals = dict(values0)
        try:
            for sym, k in by_name.items():
                vals[sym] = _finite_value(params[k], values[k], overridden=True)
            for p, psym, fast in reach:
                v = fast(vals) if fast is not None else None
                vals[psym] = v if v is not None else _finite_value(
                    p, p.expr.xreplace(vals) if p.expr.free_symbols else p.expr)
            if aux:
                memo: dict = {}
                for w, body in aux:
                    vals[w] = v = _float_sum(body, vals, memo)
                    if not math.isfinite(v):
                        raise _Fallback
            reg = [0.0] * width
            for s, k in sym_slots:
                reg[k] = float(vals[s])
            for k, c in consts:
                reg[k] = c
            for k, kind, arg in ops:
                if kind == _ADD:
                    v = math.fsum([reg[j] for j in arg])
                elif kind == _MUL:
                    v = math.prod([reg[j] for j in arg])
                elif kind == _POW:
                    v = reg[arg[0]] ** reg[arg[1]]
                else:
                    v = arg[0](reg[arg[1]])
                if isinstance(v, complex):
                    raise _Fallback
                reg[k] = v
        except Exception:          # to_numpy gives the value or its error
            return full(values)
        out = []
        for shape, ent in entries:
            M = np.zeros(shape, dtype=float)
            for i, j, k in ent:
                v = reg[k]
                if not math.isfinite(v):
                    return full(values)
                M[i, j] = v
            out.append(M)
        return tuple(out)

    return evaluate
