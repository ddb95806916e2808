"""Large algebraic loops solved exactly in shared form: named auxiliary quantities.

The state-space entries of a meshed resistive network are ratios of
spanning-tree polynomials: a 10 x 10 grid of distinct resistances has entries
whose expanded (or even tree-printed nested) form is astronomically large,
while a Gaussian elimination of its loop equations takes a few thousand
operations. This module performs that elimination *symbolically* and keeps
its result as a straight-line program: every non-trivial intermediate quantity
(an updated matrix entry, a forward- or back-substituted value) is a named
auxiliary symbol ``_w<k>`` defined by a short expression over parameters and
earlier auxiliaries. The loop's solution, and through it the matrices ``A, B,
C, D``, are small expressions over those auxiliaries; the ordered definitions
travel with the :class:`~bondgraph.statespace.StateSpaceModel` (its ``aux``
attribute) and are expanded only on request (``expand_aux``).

Conventions
-----------
* An auxiliary is a :class:`sympy.Dummy` (printed ``_w<k>``): it can never be
  confused with a parameter of the model. Each definition reads parameters
  and auxiliaries defined before it (definition order = evaluation order).
* The solution is exact: the same rational functions as the nested or
  canonical solve, only written differently.

Notes
-----
Algorithm: sparse LU of the loop matrix with diagonal pivots in Markowitz
order (fewest ``(row - 1) x (column - 1)`` entries first, ties by index),
right-looking on the unknown columns, then, per right-hand-side terminal, a
forward and a back substitution in which every value is *one* fused dot
product (``y_i = r_i - sum_p l_ip y_p``) named as one auxiliary. Only the rows
that the loop's readers need are substituted. On a 2-D grid the number of
auxiliaries grows like (states x fill of the factors), i.e. polynomially with
a small exponent, instead of the expression growth of an elimination that
writes every entry out.

Every pivot is proved non-zero, as in :mod:`bondgraph.linsolve`, by its value
modulo a large prime at a fixed point of the parameters (computed alongside,
from the shadows of the operands). A value whose shadow is zero cannot be
told apart from an exact zero without expanding it: the solve then gives up
(:class:`~bondgraph.linsolve._Undecided`) and the caller uses the nested or
exact solver, which decide. Small expressions of parameters only (at most
:data:`_LEAF_NODES` nodes) are kept inline, so the first eliminations of a
junction structure (``v_a = v_b``, ``f = e / R``) name nothing.

References
----------
.. [1] I. S. Duff, A. M. Erisman, J. K. Reid, *Direct Methods for Sparse
   Matrices*, 2nd ed., Oxford, 2017, ch. 7 (Markowitz ordering) and 10.
.. [2] P. Buergisser, M. Clausen, M. A. Shokrollahi, *Algebraic Complexity
   Theory*, Springer, 1997, ch. 4 (straight-line programs).
"""
from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Mapping
from fractions import Fraction

import sympy

from .linsolve import _P, _Shadow, _Undecided

__all__ = ["SharedPool", "shared_solve"]

#: Parameter-only expressions of at most this many nodes stay inline.
_LEAF_NODES = 12
#: Products of at most this many atoms stay inline (not named).
_PRODUCT_ATOMS = 3
#: Loops with more unknowns than this are solved in shared form by default.
SHARED_MIN_UNKNOWNS = 48

_ONE = sympy.S.One


def _count_nodes(e: sympy.Basic, limit: int) -> int:
    """Tree size of ``e`` up to ``limit + 1``."""
    count, stack = 0, [e]
    while stack:
        x = stack.pop()
        count += 1
        if count > limit:
            return count
        stack.extend(x.args)
    return count


def _inv_mod(v: int) -> int:
    return pow(v, _P - 2, _P)


# Coefficients are ints (nearly always +-1) or Fractions: Python ints are
# several times cheaper than Fractions, and sympy Rationals slower still.
Coef = int | Fraction
#: A value: ``c * prod(atoms)`` (no atoms: the number ``c``).
Value = tuple[Coef, tuple[int, ...]]


def _frac_mod(c: Coef) -> int:
    if type(c) is int:
        return c % _P
    return c.numerator % _P * _inv_mod(c.denominator % _P) % _P


def _recip(c: Coef) -> Coef:
    if c == 1 or c == -1:
        return c
    r = Fraction(1) / c
    return r.numerator if r.denominator == 1 else r


def _norm(c: Coef) -> Coef:
    if type(c) is not int and c.denominator == 1:
        return c.numerator
    return c


def _rational(c: Coef) -> sympy.Rational:
    return sympy.Integer(c) if type(c) is int else sympy.Rational(c.numerator, c.denominator)


class SharedPool:
    """The auxiliary quantities of one derivation (one mode).

    Parameters
    ----------
    min_unknowns : int or None
        Loops with more unknowns than this are solved in shared form; 0 for
        every loop, None for none (every loop nested, as before this module).

    Attributes
    ----------
    shadow : _Shadow
        Values modulo the prime at the fixed point, known for the auxiliaries
        exposed so far, so that later loops (and the derivative-causality
        solve) prove their pivots with the true value of an auxiliary.

    Notes
    -----
    Internally an *atom* is an int: a leaf (a sympy expression from outside,
    or a small inline one), an auxiliary, or the inverse of either. A *value*
    is ``(c, atom)`` with ``c`` an int or :class:`~fractions.Fraction` (``atom`` None:
    the number ``c``). An auxiliary's definition is a list of terms
    ``(c, (atom, ...))``, read as ``sum(c * prod(atoms))``.
    """

    def __init__(self, min_unknowns: int | None = SHARED_MIN_UNKNOWNS) -> None:
        self.min_unknowns = min_unknowns
        self.shadow = _Shadow()
        # atom tables
        self._kind: list[str] = []         # "leaf" | "aux" | "inv"
        self._ref: list = []               # leaf: sympy expr; aux: terms; inv: atom
        self._sv: list[int] = []           # shadow value of the atom
        self._is_leaf: list[bool] = []
        self._sym: dict[int, sympy.Expr] = {}   # atom -> sympy form (created on demand)
        self._leaf_of: dict = {}           # sympy expr -> leaf atom
        self._inv_of: dict[int, int] = {}
        self._aux_of_symbol: dict[sympy.Symbol, int] = {}
        self._count = 0                    # auxiliaries named so far (for their names)

    def wants(self, n: int) -> bool:
        """True when a loop of ``n`` unknowns is to be solved in shared form."""
        return self.min_unknowns is not None and n > self.min_unknowns

    # -- atoms -------------------------------------------------------------
    def _new(self, kind: str, ref, sv: int) -> int:
        self._kind.append(kind)
        self._ref.append(ref)
        self._sv.append(sv)
        if kind != "leaf":
            self._is_leaf.append(False)
        return len(self._kind) - 1

    def leaf(self, e: sympy.Expr) -> Value:
        """The value of a sympy expression (split into rational coefficient and rest)."""
        c, rest = e.as_coeff_Mul()
        if not c.is_Rational:   # a float coefficient: keep it inside the leaf
            c, rest = sympy.S.One, e
        cf: Coef = int(c.p) if c.q == 1 else Fraction(int(c.p), int(c.q))
        if rest is _ONE:
            return cf, ()
        a = self._leaf_of.get(rest)
        if a is None:
            aux = self._aux_of_symbol.get(rest)   # an auxiliary exposed by an earlier loop
            if aux is not None:
                return cf, (aux,)
            a = self._leaf_of[rest] = self._new("leaf", rest, self.shadow(rest))
            self._is_leaf.append(True)
        return cf, (a,)

    def inverse(self, a: int) -> int:
        got = self._inv_of.get(a)
        if got is not None:
            return got
        if self._kind[a] == "inv":
            return self._ref[a]
        sv = self._sv[a]
        if sv == 0:
            raise _Undecided
        if self._kind[a] == "leaf":
            e = 1 / self._ref[a]
            if _count_nodes(e, _LEAF_NODES) <= _LEAF_NODES:
                c, k = self.leaf(e)
                if c == 1 and len(k) == 1:
                    self._inv_of[a] = k[0]
                    return k[0]
        b = self._new("inv", a, _inv_mod(sv))
        self._inv_of[a] = b
        return b

    def combine(self, terms: Iterable[Value]) -> Value:
        """The value ``sum(c * prod(atoms))``: inline when a product of at most
        :data:`_PRODUCT_ATOMS` atoms, else one new auxiliary.

        ``atoms`` of a term are sorted (merging equal products relies on it).

        Raises
        ------
        _Undecided
            If the result's shadow is zero while it is not structurally zero.
        """
        merged: dict[tuple[int, ...], Coef] = {}
        for c, atoms in terms:
            old = merged.get(atoms)
            merged[atoms] = c if old is None else old + c
        items = [(c, k) for k, c in merged.items() if c]
        if not items:
            return 0, ()
        if len(items) == 1 and len(items[0][1]) <= _PRODUCT_ATOMS:
            c, k = items[0]
            return _norm(c), k
        sv, svs, leaf = 0, self._sv, self._is_leaf
        all_leaves = True
        for c, k in items:
            t = c % _P if type(c) is int else _frac_mod(c)
            for a in k:
                t = t * svs[a] % _P
                all_leaves = all_leaves and leaf[a]
            sv += t
        sv %= _P
        if all_leaves:
            e = sympy.Add(*[_rational(c) * sympy.Mul(*[self._ref[a] for a in k])
                            for c, k in items])
            if e == 0:
                return 0, ()
            if _count_nodes(e, _LEAF_NODES) <= _LEAF_NODES:
                return self.leaf(e)
        if sv == 0:
            raise _Undecided
        if len(items) == 1:     # a product: the coefficient stays outside the auxiliary
            c, k = items[0]
            return _norm(c), (self._new("aux", [(1, k)], sv * _frac_mod(_recip(c)) % _P),)
        return 1, (self._new("aux", items, sv),)

    def invert(self, v: Value) -> Value:
        """``1 / v`` for a value proved non-zero."""
        c, k = v
        return _recip(c), tuple(sorted(self.inverse(a) for a in k))

    def value_shadow(self, v: Value) -> int:
        c, k = v
        t = _frac_mod(c)
        for a in k:
            t = t * self._sv[a] % _P
        return t

    # -- sympy forms -------------------------------------------------------
    def to_sympy(self, v: Value) -> sympy.Expr:
        """A value as a sympy expression (auxiliaries as their symbols)."""
        c, k = v
        e = sympy.Mul(*[self._atom_sympy(a) for a in k])
        return _rational(c) * e if c != 1 else e

    def _atom_sympy(self, a: int) -> sympy.Expr:
        got = self._sym.get(a)
        if got is not None:
            return got
        kind = self._kind[a]
        if kind == "leaf":
            e = self._ref[a]
        elif kind == "inv":
            e = sympy.Pow(self._atom_sympy(self._ref[a]), -1)
        else:
            e = sympy.Dummy(f"w{a}")
            self._aux_of_symbol[e] = a
            self.shadow.symbols[e] = self._sv[a]
        self._sym[a] = e
        return e

    def definitions(self, used: Iterable[sympy.Symbol]) -> list[tuple[sympy.Symbol, sympy.Expr]]:
        """Ordered ``(symbol, definition)`` of the auxiliaries that ``used`` need.

        ``used`` are the auxiliary symbols found in the matrices; the result
        holds them and everything their definitions read, each after what it
        reads.
        """
        need: set[int] = set()
        stack = [self._aux_of_symbol[s] for s in used if s in self._aux_of_symbol]
        while stack:
            a = stack.pop()
            if a in need:
                continue
            kind = self._kind[a]
            if kind == "inv":
                stack.append(self._ref[a])
                continue
            if kind == "aux":
                need.add(a)
                stack.extend(b for _, k in self._ref[a] for b in k)
        # Built with _from_args: the operands are already what an evaluated
        # constructor would keep, and sympy's evaluate=False constructors cost
        # ten times more (sympify, commutativity, postprocessors).
        mul, add = sympy.Mul._from_args, sympy.Add._from_args
        out = []
        for a in sorted(need):
            terms = []
            for c, k in self._ref[a]:
                factors = [self._atom_sympy(b) for b in k]
                if c != 1 or not factors:
                    factors.insert(0, _rational(c))
                terms.append(mul(factors, True) if len(factors) > 1 else factors[0])
            body = add(terms, True) if len(terms) > 1 else terms[0]
            out.append((self._atom_sympy(a), body))
        return out

    def is_aux(self, s: sympy.Basic) -> bool:
        return s in self._aux_of_symbol

    def expand(self, e: sympy.Expr) -> sympy.Expr:
        """``e`` with its auxiliaries replaced by their definitions, recursively.

        The expanded tree can be exponentially larger than the definitions:
        meant for small systems and for the exact fallback of a failed proof.
        """
        used = [s for s in e.free_symbols if s in self._aux_of_symbol]
        if not used:
            return e
        return e.xreplace(expansion_map(self.definitions(used)))


def expansion_map(definitions: Iterable[tuple[sympy.Symbol, sympy.Expr]]
                  ) -> dict[sympy.Symbol, sympy.Expr]:
    """Auxiliary symbol -> its definition over parameters only (definitions in order)."""
    full: dict[sympy.Symbol, sympy.Expr] = {}
    for w, body in definitions:
        full[w] = body.xreplace(full) if full else body
    return full


def shared_solve(entries: Mapping[int, Mapping[int, sympy.Expr]], n: int, pool: SharedPool,
                 read: Iterable[int]) -> dict[int, dict[int, sympy.Expr]]:
    """Solve the sparse system of :func:`bondgraph.linsolve.solve_linear` in shared form.

    Parameters
    ----------
    entries : mapping
        Row ``i`` -> column -> coefficient; columns ``< n`` are the unknowns
        (``sum_j a_ij v_j``), columns ``>= n`` the right-hand-side terminals.
    n : int
    pool : SharedPool
        Receives the auxiliaries.
    read : iterable of int
        The unknowns whose solutions are wanted (the others are not computed).

    Returns
    -------
    dict
        Unknown ``i`` (of ``read``) -> terminal column -> sympy coefficient
        (over parameters and auxiliary symbols).

    Raises
    ------
    _Undecided
        No diagonal pivot proved non-zero, or a value's shadow vanishes.
    """
    rows: dict[int, dict[int, Value]] = {}
    rhs: dict[int, dict[int, Value]] = {}
    for i in range(n):
        given = sorted(entries.get(i, {}).items())   # a canonical order: reproducible names
        rows[i] = {j: pool.leaf(c) for j, c in given if j < n}
        rhs[i] = {j: pool.leaf(c) for j, c in given if j >= n}
        rows[i] = {j: v for j, v in rows[i].items() if v[0]}
        rhs[i] = {j: v for j, v in rhs[i].items() if v[0]}
    colrows: dict[int, set[int]] = {j: set() for j in range(n)}
    for i, ri in rows.items():
        for j in ri:
            colrows[j].add(i)
    pending = set(range(n))
    heap: list = []
    stamp = dict.fromkeys(range(n), 0)

    def push(p: int) -> None:
        stamp[p] += 1
        v = rows[p].get(p)
        if v is not None and pool.value_shadow(v):
            cost = (len(rows[p]) - 1) * (len(colrows[p]) - 1)
            heapq.heappush(heap, (cost, p, stamp[p]))

    for p in range(n):
        push(p)
    order: list[int] = []
    urow: dict[int, dict[int, Value]] = {}     # normalised U rows: v_p + sum urow v_j = ...
    inv: dict[int, Value] = {}                 # 1 / pivot
    lcol: dict[int, dict[int, Value]] = {}     # row i -> pivot p -> l_ip (before scaling)
    while pending:
        while heap and (heap[0][1] not in pending or heap[0][2] != stamp[heap[0][1]]):
            heapq.heappop(heap)
        if not heap:
            raise _Undecided
        _, p, _ = heapq.heappop(heap)
        pending.discard(p)
        row = rows[p]
        piv = row.pop(p)
        ip = pool.invert(piv)
        inv[p] = ip
        un = {j: pool.combine([(ip[0] * v[0], _mulk(ip[1], v[1]))]) for j, v in row.items()}
        un = {j: v for j, v in un.items() if v[0]}
        urow[p] = un
        for j in row:
            colrows[j].discard(p)
        colrows[p].discard(p)
        touched = set()
        for i in [i for i in colrows[p] if i in pending]:
            ri = rows[i]
            f = ri.pop(p)
            lcol.setdefault(i, {})[p] = f
            for j, v in un.items():
                old = ri.get(j)
                terms = [(-f[0] * v[0], _mulk(f[1], v[1]))]
                if old is not None:
                    terms.append(old)
                new = pool.combine(terms)
                if new[0]:
                    ri[j] = new
                    colrows[j].add(i)
                elif old is not None:
                    del ri[j]
                    colrows[j].discard(i)
            touched.add(i)
            touched.update(j for j in ri)
        colrows[p] = set()
        for q in touched & pending:
            push(q)
        order.append(p)

    # Rows the readers need: back substitution reads the U rows, forward the L rows.
    back = _reach(read, lambda p: urow[p])
    fwd = _reach(back, lambda p: lcol.get(p, ()))
    # forward: yn_i = inv_i (r_i - sum_p l_ip yn_p), one auxiliary per entry
    yn: dict[int, dict[int, Value]] = {}
    for i in order:
        if i not in fwd:
            continue
        ic, ik = inv[i]
        acc: dict[int, list] = {}
        for k, v in rhs[i].items():
            acc.setdefault(k, []).append((ic * v[0], _mulk(ik, v[1])))
        for p, f in lcol.get(i, {}).items():
            g = pool.combine([(-ic * f[0], _mulk(ik, f[1]))])
            for k, v in yn[p].items():
                acc.setdefault(k, []).append((g[0] * v[0], _mulk(g[1], v[1])))
        yn[i] = _combined(pool, acc)
    # back: v_p = yn_p - sum_j u_pj v_j
    sol: dict[int, dict[int, Value]] = {}
    for p in reversed(order):
        if p not in back:
            continue
        acc = {k: [v] for k, v in yn[p].items()}
        for j, u in urow[p].items():
            for k, v in sol[j].items():
                acc.setdefault(k, []).append((-u[0] * v[0], _mulk(u[1], v[1])))
        sol[p] = _combined(pool, acc)
    return {i: {k: pool.to_sympy(v) for k, v in sol[i].items()} for i in set(read)}


def _mulk(a: tuple[int, ...], b: tuple[int, ...]) -> tuple[int, ...]:
    """The sorted atoms of the product of two values' atoms."""
    if not a:
        return b
    if not b:
        return a
    return tuple(sorted(a + b))


def _reach(start: Iterable[int], succ: Callable[[int], Iterable[int]]) -> set[int]:
    """Every index reachable from ``start`` through ``succ`` (``start`` included)."""
    seen: set[int] = set()
    stack = list(start)
    while stack:
        p = stack.pop()
        if p not in seen:
            seen.add(p)
            stack.extend(succ(p))
    return seen


def _combined(pool: SharedPool, acc: Mapping[int, list[Value]]) -> dict[int, Value]:
    """``acc``'s term lists summed by ``pool``, the entries that vanish dropped."""
    out = {}
    for k, terms in acc.items():
        val = pool.combine(terms)
        if val[0]:
            out[k] = val
    return out
