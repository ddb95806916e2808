"""Operating points and linearisation of nonlinear bond graphs.

:func:`equilibrium` solves ``f(x, u, t) = 0`` for the state of one mode;
:func:`linearize` evaluates the symbolic Jacobians of
:func:`bondgraph.derive_equations` at an operating point and returns the
existing :class:`~bondgraph.statespace.StateSpaceModel` (in deviation
variables ``dx = x - x0``, ``du = u - u0``, ``dy = y - y0``), so that lint,
drawing, python-control, simulation and the diagnosis package use it
unchanged. On a linear model ``linearize`` gives the matrices of
:func:`bondgraph.derive_state_space` evaluated at the parameter values.

Conventions
-----------
* States as :func:`bondgraph.derive_equations` (``energy`` by default,
  ``coenergy`` on request); inputs and outputs in model order.
* ``x0`` / ``u0`` / ``x_guess``: a sequence in state (input) order or a
  mapping name -> value (missing names: 0 for states; the nominal source
  value for inputs).
* The returned model's :attr:`StateSpaceModel.operating_point` holds
  ``x``, ``u``, ``y`` and ``xdot = f(x0, u0)`` (zero at an equilibrium), the
  affine part: ``x' = xdot0 + A dx + B du``, ``y = y0 + C dx + D du``.

Notes
-----
The equilibrium is found with MINPACK's hybrid Powell method
(``scipy.optimize.root(method="hybr")``) with the compiled Jacobian, from
the guess given and, failing that, from a few scaled guesses; a root is
accepted when ``max |f| <= tol * (1 + max |f(guess)|)``. Laws that are not
differentiable at the operating point (``sqrt`` at 0, ``sign``) give
infinite or undefined Jacobian entries: :func:`linearize` reports them.

References
----------
.. [1] M. J. D. Powell, "A hybrid method for nonlinear equations", in
   *Numerical Methods for Nonlinear Algebraic Equations*, 1970.
.. [2] H. K. Khalil, *Nonlinear Systems*, 3rd ed., Prentice Hall, 2002, sec. 2.3.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import sympy

from .equation_functions import CompiledEquations
from .errors import DerivationError
from .model import BondGraph
from .nonlinear import NonlinearEquations, derive_equations
from .statespace import StateSpaceModel

__all__ = ["OperatingPoint", "equilibrium", "linearize", "linearize_all_modes"]


@dataclass(frozen=True)
class OperatingPoint:
    """A state, input and output of one mode.

    Attributes
    ----------
    mode : str
    x, u, y, xdot : ndarray
        ``xdot = f(x, u, t)``; zero (to ``residual``) at an equilibrium.
    states, inputs, outputs : tuple of str
    t : float
    residual : float
        ``max |f(x, u, t)|``.
    """

    mode: str
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    xdot: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    t: float = 0.0
    residual: float = 0.0

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {"x": dict(zip(self.states, self.x.tolist())),
                "u": dict(zip(self.inputs, self.u.tolist())),
                "y": dict(zip(self.outputs, self.y.tolist()))}


def _vector(value, names: Sequence[str], default: np.ndarray, what: str) -> np.ndarray:
    if value is None:
        return np.array(default, dtype=float)
    if isinstance(value, Mapping):
        unknown = set(value) - set(names)
        if unknown:
            raise DerivationError(f"{what} names unknown {', '.join(sorted(unknown))}; "
                                  f"known: {', '.join(names) or '(none)'}")
        out = np.array(default, dtype=float)
        for k, v in value.items():
            out[list(names).index(k)] = float(v)
        return out
    arr = np.asarray(value, dtype=float).ravel()
    if arr.shape != (len(names),):
        raise DerivationError(f"{what} has {arr.size} values, needs {len(names)} "
                              f"({', '.join(names)})")
    return arr


def _equations(model, mode, states, equations) -> NonlinearEquations:
    if equations is not None:
        return equations
    return derive_equations(model, mode, states=states)


def equilibrium(model: BondGraph, mode: str | None = None,
                u: Sequence[float] | Mapping[str, float] | None = None, *,
                x_guess: Sequence[float] | Mapping[str, float] | None = None, t: float = 0.0,
                states: str = "energy", parameters: Mapping[str, float] | None = None,
                tol: float = 1e-12, equations: NonlinearEquations | None = None
                ) -> OperatingPoint:
    """The state where ``f(x, u, t) = 0`` in ``mode``.

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
    u : sequence or mapping, optional
        Inputs; default their nominal (source) values, 0 for signals.
    x_guess : sequence or mapping, optional
        Where the search starts; default ones.
    t : float
        Time (for laws and sources that read it).
    states : {"energy", "coenergy"}
    parameters : mapping, optional
        Parameter name -> value overriding the mode's.
    tol : float
        Relative tolerance on ``max |f|``.
    equations : NonlinearEquations, optional
        Already derived for ``mode`` and ``states``.

    Returns
    -------
    OperatingPoint

    Raises
    ------
    DerivationError
        When no equilibrium is found (the message gives the best residual).
    """
    eqs = _equations(model, mode, states, equations)
    cf = CompiledEquations(eqs, parameters)
    uu = _vector(u, eqs.inputs, eqs.input_vector(parameters), "u")
    guess = _vector(x_guess, eqs.states, np.ones(cf.n), "x_guess")
    if cf.n == 0:
        return _point(cf, eqs, np.zeros(0), uu, t)

    def fun(x):
        return cf.f(t, x, uu)

    def jac(x):
        J = cf.f_x(t, x, uu)
        return np.where(np.isfinite(J), J, 0.0)

    scale = 1.0 + float(np.max(np.abs(fun(guess)), initial=0.0))
    best = None
    guesses = [guess] if x_guess is not None else []
    guesses += [guess * s for s in (1.0, 10.0, 0.1, 100.0)] + [-guess]
    for g0 in guesses:
        with np.errstate(all="ignore"):
            sol = scipy.optimize.root(fun, g0, jac=jac, method="hybr", options={"xtol": 1e-14})
            r = fun(sol.x)
        res = float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else np.inf
        if best is None or res < best[1]:
            best = (sol.x, res)
        if res <= tol * scale:
            break
    x, res = best  # type: ignore[misc]
    if not res <= tol * scale:
        raise DerivationError(f"no equilibrium of mode {eqs.mode!r} of {model.name!r} found "
                              f"for u = {uu.tolist()}: best max |f| = {res:.3g} (hint: give "
                              f"x_guess near the expected state, or check that the inputs "
                              f"admit a steady state)")
    return _point(cf, eqs, x, uu, t)


def _point(cf, eqs, x, u, t) -> OperatingPoint:
    xdot = cf.f(t, x, u)
    return OperatingPoint(eqs.mode, np.asarray(x, dtype=float), np.asarray(u, dtype=float),
                          cf.g(t, x, u), xdot, tuple(eqs.states), tuple(eqs.inputs),
                          tuple(eqs.outputs), float(t),
                          float(np.max(np.abs(xdot), initial=0.0)))


def linearize(model: BondGraph, mode: str | None = None,
              x0: Sequence[float] | Mapping[str, float] | None = None,
              u0: Sequence[float] | Mapping[str, float] | None = None, *, t: float = 0.0,
              states: str = "energy", parameters: Mapping[str, float] | None = None,
              equations: NonlinearEquations | None = None) -> StateSpaceModel:
    """The linear model of ``mode`` at ``(x0, u0, t)``.

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
    x0 : sequence or mapping, optional
        Default: the equilibrium for ``u0`` (:func:`equilibrium`).
    u0 : sequence or mapping, optional
        Default: the nominal inputs.
    t : float
    states : {"energy", "coenergy"}
    parameters : mapping, optional
    equations : NonlinearEquations, optional

    Returns
    -------
    StateSpaceModel
        Numeric ``A = df/dx``, ``B = df/du``, ``C = dg/dx``, ``D = dg/du`` (sympy
        Floats), ``operating_point`` set, ``input_values`` = ``u0``.

    Raises
    ------
    DerivationError
        No equilibrium found, or a Jacobian entry that is not finite (a law
        not differentiable at the point, e.g. an orifice at zero pressure drop).
    """
    eqs = _equations(model, mode, states, equations)
    cf = CompiledEquations(eqs, parameters)
    uu = _vector(u0, eqs.inputs, eqs.input_vector(parameters), "u0")
    if x0 is None:
        op = equilibrium(model, eqs.mode, uu, t=t, states=states, parameters=parameters,  # type: ignore[arg-type]
                         equations=eqs)
        xx = op.x
    else:
        xx = _vector(x0, eqs.states, np.zeros(cf.n), "x0")
    with np.errstate(all="ignore"):
        A, B, C, D = cf.jacobian(t, xx, uu)
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        bad = np.argwhere(~np.isfinite(M))
        if bad.size:
            i, j = bad[0]
            rows = eqs.states if name in ("A", "B") else eqs.outputs
            cols = eqs.states if name in ("A", "C") else eqs.inputs
            raise DerivationError(
                f"the linearisation of mode {eqs.mode!r} is not defined at this point: "
                f"d({rows[i]})/d({cols[j]}) is not finite (a law not differentiable there, "
                f"e.g. an orifice at zero pressure drop; hint: linearise at another point)")
    point = _point(cf, eqs, xx, uu, t)
    values = dict(zip(eqs.inputs, uu.tolist()))
    return StateSpaceModel(A=_mat(A), B=_mat(B), C=_mat(C), D=_mat(D),
                           states=list(eqs.states), inputs=list(eqs.inputs),
                           outputs=list(eqs.outputs), mode=eqs.mode, state_kind=states,
                           state_elements=list(eqs.state_elements), parameters={},
                           input_values=values, model_name=model.name,
                           derivative_elements=list(eqs.derivative_elements),
                           operating_point=point)


def linearize_all_modes(model: BondGraph, u0: Sequence[float] | Mapping[str, float] | None = None,
                        x0: Mapping[str, Sequence[float] | Mapping[str, float]] | None = None,
                        modes: Sequence[str] | None = None, **kw) -> dict[str, StateSpaceModel]:
    """:func:`linearize` of every mode (or of ``modes``), each at its own operating point.

    ``x0`` maps mode names to states; a mode not in it is linearised at its
    equilibrium for ``u0`` (the per-mode models of an observer bank).

    Notes
    -----
    Each model is linear in the deviations from its own operating point
    (``ss.operating_point``): an observer bank built from them reads
    ``u - u0`` and ``y - y0``. When the modes' operating points differ, the
    deviations are taken about the point of the mode the plant is expected
    in, and the other modes' residuals carry the offset between the points
    (which is what tells the modes apart).
    """
    x0 = dict(x0 or {})
    names = list(model.modes) if modes is None else [model.resolve_mode(m) for m in modes]
    return {m: linearize(model, m, x0.get(m), u0, **kw) for m in names}


def _mat(M: np.ndarray) -> sympy.Matrix:
    return sympy.Matrix(M.shape[0], M.shape[1], [sympy.Float(float(v)) for v in M.ravel()])
