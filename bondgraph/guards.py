"""Automaton guards compiled for fast evaluation on chunks of samples.

A guard is a sympy boolean over the outputs; each relation ``lhs OP rhs`` is
kept as ``h = lhs - rhs`` (truth ``h >= 0`` for ``>=``, ``h > 0``, ``h <= 0``,
``h < 0``) and the guard as a boolean function of its relations' truths, so
that a whole chunk is evaluated with a few array operations and the relation
that flips can be solved for its crossing. Affine relations over the affine
outputs of a linear mode are affine in the state: then ``h`` and ``dh/dt``
come straight from the states, without forming the outputs.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import sympy

from .errors import SimulationError
from .expressions import lambdify_numpy
from .flow import LinearFlow
from .model import symbol

__all__ = ["CompiledGuards"]



def _constant(value: bool):
    """A guard whose relations fold to a constant (``true``/``false``)."""
    def fn(truths):
        return value
    return fn

class CompiledGuards:
    """The transitions out of one automaton mode, compiled for one flow mode.

    Each relation ``lhs OP rhs`` is kept as ``h = lhs - rhs`` over the outputs;
    its truth is ``h >= 0`` (``>=``), ``h > 0`` (``>``), ``h <= 0``, ``h < 0``.
    A transition's guard is a boolean function of its relations' truths.
    """

    def __init__(self, transitions, output_names: Sequence[str], pvals: Mapping):
        self.targets: list[str] = []
        self.texts: list[str] = []
        self.rel_fns: list[Callable[[np.ndarray], np.ndarray]] = []
        self.rel_ops: list[str] = []
        self.bool_fns: list[Callable[[list[np.ndarray]], np.ndarray]] = []
        self.rel_of: list[list[int]] = []
        ysyms = [symbol(n) for n in output_names]
        known = set(ysyms)
        for tr in transitions:
            expr = tr.guard.expr
            if expr in (sympy.true, sympy.false):
                rels = []
            else:
                rels = sorted(expr.atoms(sympy.Rel), key=sympy.default_sort_key)
            placeholders = {}
            idx = []
            for r in rels:
                if isinstance(r, (sympy.Eq, sympy.Ne)):
                    raise SimulationError(
                        f"{tr.guard.location}: guard {tr.guard.text!r}: equality guards cannot be "
                        f"located in time; use >= or <=")
                h = (r.lhs - r.rhs).xreplace(pvals)
                extra = h.free_symbols - known
                if extra:
                    raise SimulationError(
                        f"{tr.guard.location}: guard {tr.guard.text!r} reads "
                        f"{', '.join(sorted(map(str, extra)))}, which are not outputs "
                        f"({', '.join(output_names)})")
                op = {sympy.GreaterThan: ">=", sympy.StrictGreaterThan: ">",
                      sympy.LessThan: "<=", sympy.StrictLessThan: "<"}[type(r)]
                placeholders[r] = sympy.Symbol(f"_r{len(self.rel_fns)}")
                idx.append(len(self.rel_fns))
                self.rel_fns.append(_relation_fn(h, ysyms))
                self.rel_ops.append(op)
            local = [placeholders[r] for r in rels]
            bexpr = expr.xreplace(placeholders)
            if bexpr in (sympy.true, sympy.false):
                const = bool(bexpr)
                self.bool_fns.append(_constant(const))
            else:
                fn = sympy.lambdify([local], bexpr, modules="numpy")
                self.bool_fns.append(fn)
            self.rel_of.append(idx)
            self.targets.append(tr.target)
            self.texts.append(tr.guard.text)
        found = [getattr(f, "affine", None) for f in self.rel_fns]
        affine = [a for a in found if a is not None]
        self._affine: tuple[np.ndarray, np.ndarray] | None = None
        if self.rel_fns and len(affine) == len(found):
            self._affine = (np.column_stack([a[0] for a in affine]), np.array([a[1] for a in affine]))
        self._maps_for: LinearFlow | None = None
        self._maps: tuple[np.ndarray, np.ndarray] | None = None
        self._slope_for: LinearFlow | None = None
        self._slope: tuple[np.ndarray, np.ndarray] | None = None
        self._both_for: LinearFlow | None = None
        self._both: tuple[np.ndarray, np.ndarray] | None = None

    def __bool__(self) -> bool:
        return bool(self.targets)

    def values(self, sys_: LinearFlow, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``h`` of every relation at states ``X`` (rows) under inputs ``U`` (rows or one vector).

        Affine relations over affine outputs are affine in ``(x, u)``: then ``h``
        is one product with the states, without forming the outputs.
        """
        if self._affine is None:
            return self.relation_values(sys_.outputs(X, U))
        Acoef, b = self._affine
        if self._maps_for is not sys_:
            self._maps = (sys_.C.T @ Acoef, sys_.D.T @ Acoef)
            self._maps_for = sys_
        assert self._maps is not None
        Mx, Mu = self._maps
        if X.shape[0] <= 64:
            return X @ Mx + b + (U @ Mu)
        H = np.einsum("kj,jr->kr", X, Mx) + b
        return H + (Mu.T @ U if U.ndim == 1 else np.einsum("kj,jr->kr", U, Mu))

    @property
    def affine(self) -> bool:
        """Every relation is affine in the outputs."""
        return self._affine is not None

    def slopes(self, sys_: LinearFlow, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``dh/dt`` of every (affine) relation at states ``X`` under the constant input ``u``."""
        assert self._affine is not None, "slopes need affine relations"
        Acoef, _ = self._affine
        if self._slope_for is not sys_:
            CA = sys_.C.T @ Acoef                   # (n, nrel): h = x . CA + ...
            self._slope = (sys_.A.T @ CA, sys_.B.T @ CA)
            self._slope_for = sys_
        assert self._slope is not None
        Mx, Mu = self._slope
        return X @ Mx + u @ Mu if X.shape[0] <= 64 else np.einsum("kj,jr->kr", X, Mx) + u @ Mu

    def values_and_slopes(self, sys_: LinearFlow, X: np.ndarray, u: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`values` and :meth:`slopes` at once (one pass over ``X``), constant ``u``."""
        if self._both_for is not sys_:
            self.values(sys_, X[:1], u)
            self.slopes(sys_, X[:1], u)
            assert self._maps is not None and self._slope is not None
            (Mx, Mu), (Sx, Su) = self._maps, self._slope
            self._both = (np.hstack([Mx, Sx]), np.hstack([Mu, Su]))
            self._both_for = sys_
        assert self._both is not None and self._affine is not None
        Bx, Bu = self._both
        r = len(self.rel_fns)
        HD = np.einsum("kj,jr->kr", X, Bx) + u @ Bu
        HD[:, :r] += self._affine[1]
        return HD[:, :r], HD[:, r:]

    def relation_values(self, Y: np.ndarray) -> np.ndarray:
        """``h`` of every relation, shape (rows, n_relations)."""
        if not self.rel_fns:
            return np.zeros((Y.shape[0], 0))
        return np.column_stack([f(Y) for f in self.rel_fns])

    def truths(self, H: np.ndarray) -> np.ndarray:
        T = np.empty(H.shape, dtype=bool)
        for j, op in enumerate(self.rel_ops):
            h = H[:, j]
            T[:, j] = (h >= 0) if op == ">=" else (h > 0) if op == ">" else (h <= 0) if op == "<=" else (h < 0)
        return T

    def holds(self, T: np.ndarray) -> np.ndarray:
        """Guard truth per row and transition, shape (rows, n_transitions)."""
        out = np.empty((T.shape[0], len(self.targets)), dtype=bool)
        for i, (fn, idx) in enumerate(zip(self.bool_fns, self.rel_of)):
            out[:, i] = np.broadcast_to(fn([T[:, j] for j in idx]), (T.shape[0],))
        return out


def _relation_fn(h: sympy.Expr, ysyms: list[sympy.Symbol]) -> Callable[[np.ndarray], np.ndarray]:
    """``Y (rows, ny) -> h`` per row; a dot product when ``h`` is affine in the outputs."""
    try:
        poly = sympy.Poly(h, *ysyms) if ysyms else None
    except sympy.PolynomialError:
        poly = None
    if poly is not None and poly.total_degree() <= 1:
        coef = np.array([float(poly.coeff_monomial(s)) for s in ysyms])
        const = float(poly.coeff_monomial(1))
        fn = lambda Y: Y @ coef + const  # noqa: E731
        fn.affine = (coef, const)  # type: ignore[attr-defined]
        return fn
    if not h.free_symbols:
        c = float(h)
        return lambda Y: np.full(Y.shape[0], c)
    fn = lambdify_numpy(ysyms, h)
    return lambda Y: np.broadcast_to(np.asarray(fn(Y.T), dtype=float), (Y.shape[0],))
