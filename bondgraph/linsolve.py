"""Exact solution of the sparse linear systems of algebraic and signal loops.

The loop equations of a linear bond graph are linear in the loop variables
with coefficients that are expressions of the parameters. They are solved by
sparse elimination on nested (unexpanded) sympy expressions, so that a ladder's
result grows with the number of sections instead of exploding when put in
canonical rational form; every pivot is proven non-zero by its value modulo a
large prime at a fixed point of the parameters. Where that proof is not
possible (a value that vanishes there, non-rational entries) the exact
rational-function solver (``sympy.polys.matrices.DomainMatrix``) decides.
"""
from __future__ import annotations

import heapq
from collections.abc import Iterable

import sympy
from sympy.polys.matrices import DomainMatrix
from sympy.polys.matrices.exceptions import DMNonInvertibleMatrixError

from .fast_sympy import negative, product
from .fast_sympy import reciprocal as _reciprocal  # noqa: F401  (the element laws' 1/v)

__all__ = ["SingularSystem", "solve_linear"]

_ZERO, _ONE, _MINUS_ONE = sympy.S.Zero, sympy.S.One, sympy.S.NegativeOne


def _times(c: sympy.Expr, v: sympy.Expr) -> sympy.Expr:
    """``c * v``, with the signs of bond-graph coefficients taken cheaply.

    ``-v`` costs a few microseconds where sympy's general ``(-1) * v`` costs
    over a hundred: most coefficients of a causal pass are plus or minus one.
    """
    if c is _ONE:
        return v
    if c is _MINUS_ONE:
        return negative(v)
    if v is _ONE:
        return c
    if v is _MINUS_ONE:
        return negative(c)
    return product(c, v)


class SingularSystem(ArithmeticError):
    """The linear system of a loop does not determine its unknowns."""


def solve_linear(rows: dict, unknowns: list, targets: Iterable = (), *, pool=None) -> dict:
    """Solve ``v = sum(c_vk k)`` for the ``unknowns`` v, symbolically.

    Parameters
    ----------
    rows : dict
        Unknown -> linear combination over unknowns and other keys (the
        right-hand side).
    unknowns : list
        The unknowns, in the order of the system's rows.
    targets : iterable, optional
        Unknowns whose solutions are read further on (matrix entries): each
        gets its own elimination, with itself pivoted last, so that its
        expression is compact (a ladder's input resistance as a continued
        fraction rather than nested back substitutions). Same values.
    pool : bondgraph.shared_elimination.SharedPool, optional
        The auxiliaries of the derivation. A loop it :meth:`~SharedPool.wants`
        is solved in shared form (:func:`~bondgraph.shared_elimination.shared_solve`):
        the coefficients are then expressions over named auxiliaries, and
        only the ``targets`` (all unknowns when none is given) are solved
        for: the other unknowns are absent from the result. Its modular shadow is used by every solve, so that
        an auxiliary of an earlier loop is proved with its true value.

    Returns
    -------
    dict
        Unknown -> linear combination over the other keys only. Each
        coefficient is an exact expression of the parameters: cancelled
        when small, nested (unexpanded) otherwise.

    Raises
    ------
    SingularSystem
        If the system's determinant vanishes identically.

    Notes
    -----
    ``(I - M) v = R`` is first solved by :func:`_nested_solve`: sparse
    elimination over unexpanded sympy expressions, each pivot proved
    non-zero by its value modulo a large prime at a fixed random point of
    the parameters (a rational function non-zero somewhere is non-zero).
    Cancelling inside the elimination would put every entry in canonical
    form, whose size grows exponentially along a resistive ladder; nested,
    it grows polynomially. When that proof fails (a pivot or a result that
    vanishes at the point, or an entry that is not rational over symbols:
    ``sqrt``, floats), the system is solved over the exact field of
    rational functions (``sympy.polys.matrices.DomainMatrix``): sparse
    elimination with diagonal pivots (:func:`_sparse_solve`), then dense LU
    with pivoting when a diagonal pivot vanishes, which also proves
    singularity exactly.
    """
    use_shared = pool is not None and pool.wants(len(unknowns))
    if use_shared:
        # The callers' order can follow set iteration (salted string hashes):
        # the shared form's pivot ties, hence its auxiliaries, must not.
        unknowns = sorted(unknowns, key=str)
    index = {v: i for i, v in enumerate(unknowns)}
    n = len(unknowns)
    others = sorted({k for row in rows.values() for k in row if k not in index}, key=str)
    col = {k: n + i for i, k in enumerate(others)}
    entries: dict[int, dict[int, sympy.Expr]] = {i: {i: _ONE} for i in range(n)}
    for v, row in rows.items():
        i = index[v]
        out = entries[i]
        for k, c in row.items():
            if k in index:
                out[index[k]] = out.get(index[k], _ZERO) - c
            else:
                out[col[k]] = sympy.sympify(c)
    for out in entries.values():
        for j in [j for j, c in out.items() if c == 0]:
            del out[j]
    sol = None
    if use_shared:
        from .shared_elimination import shared_solve
        try:
            sol = shared_solve(entries, n, pool, [index[t] for t in targets] or range(n))
            unknowns_out = [unknowns[i] for i in sol]
        except _Undecided:
            sol = None
    if sol is None:
        unknowns_out = unknowns
        shadow = pool.shadow if pool is not None else None
        try:
            sol = _nested_solve(entries, n, [index[t] for t in targets], shadow)
        except _Undecided:
            if pool is not None:   # auxiliaries of earlier loops are not free symbols
                entries = {i: {j: pool.expand(c) for j, c in r.items()}
                           for i, r in entries.items()}
            sol = _exact_solve(entries, n, len(others))
    result: dict = {v: {} for v in unknowns_out}
    for i, r in sol.items():
        v = unknowns[i]
        for j, c in r.items():
            if j - n < len(others):
                result[v][others[j - n]] = c
    return result


def _exact_solve(entries: dict[int, dict], n: int, m: int) -> dict[int, dict]:
    """Canonical solve over the rational-function field (cancelled entries).

    Exact in every case, but each entry is a cancelled fraction of expanded
    polynomials, whose size can grow exponentially with the loop (resistive
    ladders): the fallback of :func:`_nested_solve`.
    """
    # Unexpanded entries ((a+b)**2 - a**2 - ...) would make sympy pick the
    # inexact expression domain EX; cancelled, they are rational functions
    # (and a hidden zero shows as 0).
    entries = {i: {j: c for j, c in ((j, sympy.cancel(c)) for j, c in r.items()) if c != 0}
               for i, r in entries.items()}
    aug = DomainMatrix.from_dict_sympy(n, n + max(m, 1), entries).to_field()
    K = aug.domain
    try:
        sol = _sparse_solve({i: dict(r) for i, r in aug.to_sdm().items()}, n, K)
    except _NoPivot:
        # A vanishing diagonal pivot: dense LU with row pivoting decides.
        system = aug.extract(range(n), range(n))
        rhs = aug.extract(range(n), range(n, aug.shape[1]))
        try:
            X = system.lu_solve(rhs)
        except DMNonInvertibleMatrixError:
            raise SingularSystem from None
        sol = {i: {j + n: c for j, c in r.items()} for i, r in X.to_sdm().items()}
    return {i: {j: K.to_sympy(c) for j, c in r.items() if c} for i, r in sol.items()}


# ---------------------------------------------------------------------------
# nested (unexpanded) elimination with a modular shadow


class _Undecided(Exception):
    """The nested solve cannot prove its pivots or results: use the exact one."""


#: A Mersenne prime: the shadow values live in GF(P).
_P = (1 << 61) - 1
#: Final entries up to this many nodes are cancelled (canonical and short).
_SMALL_NODES = 40


class _Shadow:
    """Values mod :data:`_P` of expressions at a fixed random point.

    A rational function that is not zero at the point is not zero at all, so
    a non-zero shadow *proves* a pivot usable; a zero shadow is inconclusive
    (probability about ``1/P`` for a non-zero function) and sends the system
    to the exact solver. Only rational expressions over symbols are
    evaluated: anything else (``sqrt``, ``exp``, floats) is undecided, since
    treating it as a free symbol would not prove anything.
    """

    def __init__(self) -> None:
        self.memo: dict = {}
        self.symbols: dict = {}

    def __call__(self, e: sympy.Expr) -> int:
        v = self.memo.get(e)
        if v is None:
            v = self.memo[e] = self._eval(e)
        return v

    def _eval(self, e: sympy.Expr) -> int:
        if e.is_Symbol:
            v = self.symbols.get(e)
            if v is None:
                # Deterministic per symbol name: runs are reproducible.
                v = self.symbols[e] = (_stable_hash(e.name) % (_P - 2)) + 2
            return v
        if e.is_Rational:
            q = e.q % _P
            if q == 0:
                raise _Undecided
            return e.p * pow(q, _P - 2, _P) % _P
        if e.is_Add:
            return sum(self(a) for a in e.args) % _P
        if e.is_Mul:
            v = 1
            for a in e.args:
                v = v * self(a) % _P
            return v
        if e.is_Pow and e.exp.is_Integer:
            b = self(e.base)
            k = int(e.exp)
            if k < 0:
                if b == 0:
                    raise _Undecided
                b, k = pow(b, _P - 2, _P), -k
            return pow(b, k, _P)
        raise _Undecided


def _stable_hash(name: str) -> int:
    # Python's str hash is salted per process; results must not depend on it.
    h = 1469598103934665603
    for ch in name.encode():
        h = (h ^ ch) * 1099511628211 % (1 << 64)
    return h


def _nested_solve(entries: dict[int, dict], n: int, targets: Iterable[int] = (),
                  shadow: _Shadow | None = None) -> dict[int, dict]:
    """Sparse Gaussian elimination over unexpanded sympy expressions.

    Entries are built as ``a - f*v`` and ``v/p`` without cancelling, so a
    ladder's solution stays a nested (continued-fraction-like) expression
    where its canonical form grows exponentially with the ladder. Every
    pivot is proved non-zero by its :class:`_Shadow` value; final entries of
    at most :data:`_SMALL_NODES` nodes are cancelled so that small loops
    print as before.

    Raises
    ------
    _Undecided
        When no diagonal pivot is proved non-zero, a final entry's shadow is
        zero without the entry being structurally zero, or an expression is
        not rational over symbols.

    Notes
    -----
    The expressions share their subexpressions in memory, but printing,
    ``xreplace`` or ``count_ops`` walk them as trees, in which a shared
    subexpression counts once per use. The pivot order therefore minimises,
    greedily, the growth of the *tree* sizes (tracked incrementally, like
    the shadow values) that the elimination step would cause: a
    Markowitz-like criterion weighted by sizes. On a ladder it follows the
    chain from one end, each new pivot nesting the previous one once, which
    is the continued fraction.
    """
    shadow = shadow if shadow is not None else _Shadow()
    rows, vals, order = _eliminate(entries, n, shadow)
    sol: dict[int, dict] = {}
    sval: dict[int, dict] = {}
    for p in reversed(order):
        out = {j: v for j, v in rows[p].items() if j >= n}
        oval = {j: vals[p][j] for j in out}
        for j, v in rows[p].items():
            if j < n:
                vv = vals[p][j]
                for k, w in sol[j].items():
                    term = _times(v, w)
                    old = out.get(k)
                    new = -term if old is None else old - term
                    if new == 0:
                        out.pop(k, None)
                        oval.pop(k, None)
                    else:
                        out[k] = new
                        oval[k] = (oval.get(k, 0) - vv * sval[j][k]) % _P
        sol[p], sval[p] = out, oval
    for t in targets:
        # Pivoted last, the target's row is its solution after the forward
        # pass alone: no back substitution nests the other pivots again.
        trows, tvals, _ = _eliminate(entries, n, shadow, last=t)
        if any(j < n for j in trows[t]):
            raise _Undecided
        sol[t], sval[t] = trows[t], tvals[t]
    for p, r in sol.items():
        for k, c in r.items():
            if sval[p][k] == 0:
                raise _Undecided
            if _small(c):
                r[k] = sympy.cancel(c)
    return sol


def _eliminate(entries: dict[int, dict], n: int, shadow: _Shadow, last: int | None = None):
    """Forward elimination of :func:`_nested_solve` (rows normalised to a unit pivot).

    Returns the rows (pivot column removed), their shadow values and the
    pivot order; ``last`` is pivoted after every other unknown.
    """
    rows = {i: dict(r) for i, r in entries.items()}
    vals = {i: {j: shadow(c) for j, c in r.items()} for i, r in rows.items()}
    size = {i: {j: _nodes(c) for j, c in r.items()} for i, r in rows.items()}
    refs: dict[int, set] = {j: set() for j in range(n)}
    for i, r in rows.items():
        for j in r:
            if j < n:
                refs[j].add(i)
    pending = set(range(n))

    def cost(p: int) -> int:
        row, sp = rows[p], size[p]
        piv = sp[p] if row[p] is not _ONE else 0
        width = sum(sp[j] + piv for j in row if j != p)
        others = [i for i in refs[p] if i != p and i in pending]
        return sum(len(row) - 1 + size[i][p] * (len(row) - 1) + width for i in others) + width

    heap: list = []
    stamp = dict.fromkeys(range(n), 0)

    def push(p: int) -> None:
        stamp[p] += 1
        if vals[p].get(p):
            heapq.heappush(heap, (cost(p) if p != last else float("inf"), p, stamp[p]))

    for p in range(n):
        push(p)
    order = []
    while pending:
        while heap and (heap[0][1] not in pending or heap[0][2] != stamp[heap[0][1]]):
            heapq.heappop(heap)
        if not heap:
            raise _Undecided
        _, p, _ = heapq.heappop(heap)
        pending.discard(p)
        row, rval, rsize = rows[p], vals[p], size[p]
        piv, pval, psize = row.pop(p), rval.pop(p), rsize.pop(p)
        if piv is not _ONE:
            inv, ival = _ONE / piv, pow(pval, _P - 2, _P)
            for j in row:
                row[j] = _times(row[j], inv)
                rval[j] = rval[j] * ival % _P
                rsize[j] += psize + 1
        refs[p].discard(p)
        dirty = set()
        for i in [i for i in refs[p] if i in pending]:
            ri, vi, si = rows[i], vals[i], size[i]
            f, fv, fs = ri.pop(p), vi.pop(p), si.pop(p)
            for j, v in row.items():
                term = _times(f, v)
                old = ri.get(j)
                new = -term if old is None else old - term
                if new == 0:
                    ri.pop(j, None)
                    vi.pop(j, None)
                    si.pop(j, None)
                    if j < n:
                        refs[j].discard(i)
                else:
                    ri[j] = new
                    vi[j] = (vi.get(j, 0) - fv * rval[j]) % _P
                    si[j] = si.get(j, 0) + fs + rsize[j] + 2
                    if j < n:
                        refs[j].add(i)
            dirty.add(i)
            dirty.update(j for j in ri if j < n)
        for q in dirty & pending:
            push(q)
        order.append(p)
    return rows, vals, order


def _nodes(e: sympy.Expr, limit: int | None = None) -> int:
    """Tree size of ``e``, counted up to ``limit + 1`` at most."""
    count = 0
    for count, _ in enumerate(sympy.preorder_traversal(e), 1):
        if limit is not None and count > limit:
            break
    return count


def _small(e: sympy.Expr) -> bool:
    return _nodes(e, _SMALL_NODES) <= _SMALL_NODES


class _NoPivot(Exception):
    pass


def _sparse_solve(rows: dict[int, dict], n: int, K) -> dict[int, dict]:
    """Gauss-Jordan on a sparse augmented system over the field ``K``.

    Unknown ``i`` is row ``i`` and column ``i``; columns ``>= n`` are the
    right-hand sides. Pivots stay on the diagonal, chosen by fewest
    references (Markowitz-like), which keeps the chain structure of causal
    loops (each variable read by one or two others) from filling in; a loop
    through a ladder then costs about what the continued fraction of its
    result does.
    """
    refs: dict[int, set] = {j: set() for j in range(n)}
    for i, r in rows.items():
        for j in r:
            if j < n:
                refs[j].add(i)
    pending = set(range(n))
    order = []
    while pending:
        cands = [i for i in pending if rows[i].get(i)]
        if not cands:
            raise _NoPivot
        p = min(cands, key=lambda i: (len(refs[i]), len(rows[i]), i))
        pending.discard(p)
        row = rows[p]
        inv = K.one / row.pop(p)
        for j in row:
            row[j] = row[j] * inv
        refs[p].discard(p)
        for i in [i for i in refs[p] if i in pending]:
            ri = rows[i]
            f = ri.pop(p)
            for j, v in row.items():
                new = ri.get(j, K.zero) - f * v
                if new:
                    ri[j] = new
                    if j < n:
                        refs[j].add(i)
                else:
                    ri.pop(j, None)
                    if j < n:
                        refs[j].discard(i)
        order.append(p)
    sol: dict[int, dict] = {}
    for p in reversed(order):
        out = {j: v for j, v in rows[p].items() if j >= n}
        for j, v in rows[p].items():
            if j < n:
                for k, w in sol[j].items():
                    new = out.get(k, K.zero) - v * w
                    if new:
                        out[k] = new
                    else:
                        out.pop(k, None)
        sol[p] = out
    return sol
