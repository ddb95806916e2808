"""Numeric right-hand sides of nonlinear state equations (lambdified sympy).

:class:`CompiledEquations` turns :class:`~bondgraph.nonlinear.NonlinearEquations`
into fast numpy functions ``f(t, x, u)``, ``g(t, x, u)`` and their Jacobians,
with the parameter values substituted before compilation. Used by
:mod:`bondgraph.operating_point` (equilibria, linearisation) and
:mod:`bondgraph.nonlinear_simulation`.

Notes
-----
The Jacobians are symbolic (differentiated row by row, only by the symbols a
row reads) and then compiled, so linearisation is exact up to rounding.
``DiracDelta`` terms from differentiating ``sign``/``Heaviside`` are zero
wherever the law is differentiable and are dropped; ``Heaviside(0)`` is 1/2.
Common subexpressions are shared (``lambdify(cse=True)``).
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import sympy

from .nonlinear import NonlinearEquations

__all__ = ["CompiledEquations"]


def _numeric(expr: sympy.Expr) -> sympy.Expr:
    if expr.has(sympy.DiracDelta):
        expr = expr.replace(sympy.DiracDelta, lambda *a: sympy.S.Zero)
    return expr


class CompiledEquations:
    """``f``, ``g`` and Jacobians of one mode as numpy functions.

    Parameters
    ----------
    eqs : NonlinearEquations
    parameters : mapping, optional
        Parameter name -> value overriding the mode's.

    Attributes
    ----------
    n, p, m : int
        Numbers of states, inputs, outputs.
    """

    def __init__(self, eqs: NonlinearEquations, parameters: Mapping[str, float] | None = None):
        self.eqs = eqs
        self.values = eqs.parameter_values(parameters)
        self.n, self.p, self.m = len(eqs.x), len(eqs.u), len(eqs.outputs)
        sub = {s: sympy.Float(v) for s, v in self.values.items()}
        f = eqs.f.xreplace(sub)
        g = eqs.g.xreplace(sub)
        self._f_expr, self._g_expr = f, g
        self._args = [eqs.t, list(eqs.x), list(eqs.u)]
        self._f = self._compile([_numeric(v) for v in f])
        self._g = self._compile([_numeric(v) for v in g])
        self._jac: tuple | None = None

    def _compile(self, exprs):
        if not exprs:
            return lambda t, x, u: np.zeros(0)
        fn = sympy.lambdify(self._args, exprs, modules="numpy", cse=True)

        def call(t, x, u):
            return np.array(fn(t, x, u), dtype=float).reshape(len(exprs))
        return call

    def _jacobians(self):
        if self._jac is None:
            eqs = self.eqs
            from .nonlinear import _jacobian

            mats = (_jacobian(self._f_expr, eqs.x), _jacobian(self._f_expr, eqs.u),
                    _jacobian(self._g_expr, eqs.x), _jacobian(self._g_expr, eqs.u))
            self._jac = tuple(self._compile_matrix(M) for M in mats)
        return self._jac

    def _compile_matrix(self, M: sympy.Matrix):
        rows, cols = M.shape
        entries = [(i, j, _numeric(v)) for (i, j), v in M.todok().items()]
        if not entries:
            return lambda t, x, u: np.zeros((rows, cols))
        fn = sympy.lambdify(self._args, [v for _, _, v in entries], modules="numpy", cse=True)
        ii = np.array([i for i, _, _ in entries])
        jj = np.array([j for _, j, _ in entries])

        def call(t, x, u):
            out = np.zeros((rows, cols))
            out[ii, jj] = np.asarray(fn(t, x, u), dtype=float)
            return out
        return call

    # -- evaluation ------------------------------------------------------------
    def f(self, t: float, x, u) -> np.ndarray:
        """``x'`` at ``(t, x, u)``."""
        return self._f(t, np.asarray(x, dtype=float), np.asarray(u, dtype=float))

    def g(self, t: float, x, u) -> np.ndarray:
        """``y`` at ``(t, x, u)``."""
        return self._g(t, np.asarray(x, dtype=float), np.asarray(u, dtype=float))

    def jacobian(self, t: float, x, u) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(df/dx, df/du, dg/dx, dg/du)`` at ``(t, x, u)``."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        return tuple(J(t, x, u) for J in self._jacobians())

    def f_x(self, t: float, x, u) -> np.ndarray:
        """``df/dx`` (the Jacobian a stiff integrator needs)."""
        return self._jacobians()[0](t, np.asarray(x, dtype=float), np.asarray(u, dtype=float))
