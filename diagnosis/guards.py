"""The automaton's guards evaluated on the outputs, vectorised.

Used by the default decision method as a prior: a switch the residuals
report is plausible only when the automaton allows it and its guard was
(nearly) true around that time; a guard that is clearly true for long while
the residuals keep the old mode points at a discrete fault (a stuck switch).

What the guards read (:func:`predicted_outputs`): the active mode's
one-step *prediction* of each output where an observer of that mode reads
that output alone (DOS: ``yhat_j = y_j - r_aj``, the innovation's
complement), else the measurement. A noisy output hovering at a guard
crosses it many times before the state does (a level with 5 mm of noise
"crosses" 1.5 m some 50 ms early); the prediction ``C xhat[k|k-1] + D u``
carries the measurement noise only through the observer's gain, filtered
by its dynamics, and is unbiased while the active mode is right, so its
first crossing estimates the state's. After a switch the old mode's
prediction no longer follows the plant, but the guard has done its job by
then (the switch test takes over).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy

from bondgraph.expressions import lambdify_numpy
from bondgraph.model import Automaton, symbol

__all__ = ["GuardSet", "relax", "predicted_outputs", "prediction_slots"]


def prediction_slots(reads: np.ndarray, monitored: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``(M, m)`` bool: residual ``(i, j)`` is the innovation of ``y_j`` alone.

    True where observer ``O_ij`` reads exactly output ``j`` (DOS) and has
    dynamics (order > 0): its residual is ``y_j - yhat_j`` in the output's
    unit, so ``y_j - r_ij`` is mode ``i``'s one-step prediction of ``y_j``.
    """
    M, m = monitored.shape
    eye = np.eye(m, dtype=bool)
    own = np.all(np.asarray(reads, bool) == eye[None], axis=2)
    return own & np.asarray(monitored, bool) & (np.asarray(order) > 0)


def predicted_outputs(Y: np.ndarray, R: np.ndarray, slots: np.ndarray, mode) -> np.ndarray:
    """Outputs the guards read: mode ``mode``'s one-step predictions where it has them.

    ``Y`` ``(L, m)`` measured outputs, ``R`` ``(L, M, m)`` raw residuals of
    the same rows, ``slots`` from :func:`prediction_slots`; ``mode`` the
    active mode's index (None: the measurements). A residual that is not
    finite (a missing sample) leaves the measurement.
    """
    if mode is None:
        return Y
    use = slots[mode]
    if not use.any():
        return Y
    r = R[:, mode, :]
    ok = use[None] & np.isfinite(r)
    return np.where(ok, Y - np.where(ok, r, 0.0), Y)


def relax(expr: sympy.Basic, tol: float) -> sympy.Basic:
    """``expr`` with every inequality moved by ``tol`` toward being true.

    ``l >= 1.5`` becomes ``l - 1.5 >= -tol``; with a negative ``tol`` the
    guard must hold by a margin (``l - 1.5 >= |tol|``). Equalities are kept.
    """
    reps = {}
    for rel in expr.atoms(sympy.Rel):
        d = rel.lhs - rel.rhs
        if isinstance(rel, (sympy.GreaterThan, sympy.StrictGreaterThan)):
            reps[rel] = rel.func(d + tol, 0)
        elif isinstance(rel, (sympy.LessThan, sympy.StrictLessThan)):
            reps[rel] = rel.func(d - tol, 0)
    return expr.xreplace(reps)


def _tolerance(expr: sympy.Basic, rel_tol: float) -> float:
    # Scale by the guard's constants: 2 % of 1.5 m is 3 cm on a level.
    consts = [abs(float(r.rhs)) for r in expr.atoms(sympy.Rel) if r.rhs.is_Number]
    consts += [abs(float(r.lhs)) for r in expr.atoms(sympy.Rel) if r.lhs.is_Number]
    scale = max([c for c in consts if c > 0], default=1.0)
    return rel_tol * scale


#: GuardSet.from_automaton's sets: key -> (automaton, set); the automaton is
#: kept so that its id cannot be reused by another one while the entry lives.
_BUILT: dict = {}


@dataclass
class GuardSet:
    """Transitions ``(source, target)`` with near / clear truth functions of y.

    Attributes
    ----------
    edges : list of (int, int)
        Mode indices of each transition.
    texts : list of str
    near, clear, exact : list of callables ``f(Y) -> bool array``
        ``Y`` has shape ``(N, m)``; ``near`` is the guard relaxed by the
        tolerance, ``clear`` the guard tightened by it, ``exact`` as written.
    """

    edges: list
    texts: list
    near: list
    clear: list
    exact: list
    #: clear + near + exact of one sample in one call (set by from_automaton)
    row: Any = field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def from_automaton(cls, automaton: Automaton, mode_names: Sequence[str],
                       output_names: Sequence[str], rel_tol: float = 0.02) -> "GuardSet":
        # Built once per automaton and naming: lambdifying the guards costs
        # ~0.1 s, as much as diagnosing a 10 s run, and a campaign asks for the
        # same set on every run. The set is read-only once built.
        key = (id(automaton), tuple(mode_names), tuple(output_names), float(rel_tol))
        hit = _BUILT.get(key)
        if hit is not None and hit[0] is automaton:
            return hit[1]
        gs = cls._build(automaton, mode_names, output_names, rel_tol)
        if len(_BUILT) >= 64:
            _BUILT.clear()
        _BUILT[key] = (automaton, gs)
        return gs

    @classmethod
    def _build(cls, automaton: Automaton, mode_names: Sequence[str],
               output_names: Sequence[str], rel_tol: float) -> "GuardSet":
        syms = [symbol(n) for n in output_names]
        edges, texts, near, clear, exact = [], [], [], [], []
        for tr in automaton.transitions:
            if tr.source not in mode_names or tr.target not in mode_names:
                continue
            tol = _tolerance(tr.guard.expr, rel_tol)
            edges.append((list(mode_names).index(tr.source), list(mode_names).index(tr.target)))
            texts.append(tr.guard.text)
            near.append(_vectorise(relax(tr.guard.expr, tol), syms))
            clear.append(_vectorise(relax(tr.guard.expr, -tol), syms))
            exact.append(_vectorise(tr.guard.expr, syms))
        gs = cls(edges, texts, near, clear, exact)
        # clear + near + exact of one sample in one call (streaming)
        exprs = [f.expr for f in clear + near + exact]
        gs.row = lambdify_numpy(syms, sympy.Tuple(*exprs)) if exprs else None
        return gs

    def allowed(self, a: int, b: int) -> list[int]:
        """Indices of the transitions ``a -> b``."""
        return [n for n, e in enumerate(self.edges) if e == (a, b)]

    def from_mode(self, a: int) -> list[int]:
        return [n for n, e in enumerate(self.edges) if e[0] == a]


def _vectorise(expr: sympy.Basic, syms: list[sympy.Symbol]):
    fn = lambdify_numpy(syms, expr)

    def f(Y: np.ndarray) -> np.ndarray:
        Y = np.atleast_2d(Y)
        out = fn([Y[:, c] for c in range(Y.shape[1])])
        return np.broadcast_to(np.asarray(out, dtype=bool), (Y.shape[0],)).copy()

    f.expr = expr  # type: ignore[attr-defined]
    return f
