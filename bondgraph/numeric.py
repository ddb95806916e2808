"""Numeric state space: the junction structure assembled and solved in floats.

When every parameter has a number, the state-space matrices need no symbolic
algebra: the causal equations of :mod:`bondgraph.equations` (one definition
per bond variable, with coefficients that are products of parameters) are
evaluated in floats and assembled into one sparse linear system over all
variables, ``(I - M) v = R t`` with terminals ``t = (x, u, dx, du)``, solved
by a sparse LU factorisation. Algebraic and signal loops of any size are
then ordinary sparse rows: an ``r x r`` resistive mesh costs milliseconds
instead of a symbolic elimination whose expressions grow with the loop.

The result equals ``derive_state_space(...).to_numpy(values)`` to rounding
(tests/test_derive_numeric.py: grids, ladders, random networks, derivative
causality); the symbolic path remains the reference and the only one that
gives matrices over symbols.

Conventions
-----------
States, inputs, outputs, their order and the signs are those of
:func:`bondgraph.derive_state_space` (see :mod:`bondgraph.derive`). Storage
elements in derivative causality are eliminated as there: the state rows
``x' = M x' + A0 x + B0 u + B1 u'`` are solved for the coupled ``x'``; a
non-zero ``B1`` (or an output reading ``u'``) is refused.

Notes
-----
A singular loop shows as a singular factorisation (exactly zero pivot) and
raises :class:`~bondgraph.errors.DerivationError`; a loop that is singular
only symbolically but not at these numbers (a coincidence of values) is not
detected, and an ill-conditioned one is solved with the accuracy LU gives.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .errors import DerivationError
from .model import BondGraph, resolve_parameter_values

__all__ = ["NumericStateSpace", "derive_numeric"]

_TERMINALS = ("x", "u", "dx", "du")


@dataclass(eq=False)
class NumericStateSpace:
    """``x' = A x + B u, y = C x + D u`` of one mode as float arrays.

    The same attributes as :class:`~bondgraph.statespace.StateSpaceModel`
    that simulation and diagnosis read (names, mode, state kind, nominal
    inputs, :meth:`to_numpy`), without symbolic matrices: it can stand in
    for one, e.g. ``Simulator(model, dt, derive=derive_numeric)``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    mode: str
    state_kind: str = "energy"
    state_elements: list[str] = field(default_factory=list)
    input_values: dict[str, float] = field(default_factory=dict)
    model_name: str = ""
    derivative_elements: list[str] = field(default_factory=list)
    model: BondGraph | None = field(default=None, repr=False)
    values: dict[str, float] = field(default_factory=dict)
    E = None

    def to_numpy(self, values: Mapping[str, float] | None = None):
        """``(A, B, C, D)`` (copies). With ``values`` (parameter name -> number) that
        differ from those of the derivation, the mode is derived again with them."""
        if values and dict(values) != self.values:
            if self.model is None:
                raise ValueError("this numeric state space has no model to derive again from")
            return derive_numeric(self.model, self.mode, self.state_kind, values).to_numpy()
        return self.A.copy(), self.B.copy(), self.C.copy(), self.D.copy()

    def input_vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """Nominal input vector (source values), with ``values`` overriding parameters."""
        if values and dict(values) != self.values and self.model is not None:
            return _input_values(self.model, self.inputs, resolve_parameter_values(
                self.model.parameters, values))[1]
        return np.array([float(self.input_values.get(n, 0.0)) for n in self.inputs])

    @property
    def u0(self) -> np.ndarray:
        """Nominal input vector with the values of the derivation (:meth:`input_vector`)."""
        return self.input_vector()


def derive_numeric(model: BondGraph, mode: str | None = None, states: str = "energy",
                   parameters: Mapping[str, float] | None = None, *,
                   causality=None) -> NumericStateSpace:
    """The state space of one mode in floats, without symbolic elimination.

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
        Default: the automaton's initial mode (or the only mode).
    states : {"energy", "coenergy"}
    parameters : mapping, optional
        Parameter name -> number overriding the model's values (derived
        parameters follow, as in :meth:`BondGraph.parameter_values`).
    causality : CausalityResult, optional
        Computed with :func:`bondgraph.assign_causality` when omitted.

    Returns
    -------
    NumericStateSpace

    Raises
    ------
    CausalityError, DerivationError
        As :func:`bondgraph.derive_state_space`; a singular loop is found at
        the given numbers.
    """
    import scipy.sparse
    import scipy.sparse.linalg

    from .derive import _check_causality, _refuse_nonlinear, state_names
    from .equations import causal_equations

    mode = model.resolve_mode(mode)
    _refuse_nonlinear(model)
    if causality is None:
        from .scap import assign_causality
        causality = assign_causality(model, mode)
    _check_causality(model, causality, mode)
    eqs = causal_equations(model, causality, states)
    subs = resolve_parameter_values(model.parameters, parameters)
    n, p = len(eqs.states), len(eqs.inputs)
    variables = list(eqs.defs)
    index = {v: i for i, v in enumerate(variables)}
    nv = len(variables)
    toff = {"x": 0, "u": n, "dx": n + p, "du": 2 * n + p}
    nt = 2 * (n + p)
    memo: dict = {}
    rows, cols, vals = [], [], []          # M: variable <- variable
    trows, tcols, tvals = [], [], []       # R: variable <- terminal
    deriv_rows = []
    for i, v in enumerate(variables):
        d = eqs.defs[v]
        if d.derivative_of is not None:
            # var = c d/dt(w): the derivative of w's combination is that of its
            # terminals (x -> dx, u -> du), solved after the first pass.
            deriv_rows.append((i, index[d.derivative_of], _number(d.terms[d.derivative_of], subs,
                                                                  memo, d.element)))
            continue
        for k, c in d.terms.items():
            val = _number(c, subs, memo, d.element)
            if val == 0.0:
                continue
            if k[0] in toff:
                trows.append(i)
                tcols.append(toff[k[0]] + k[1])
                tvals.append(val)
            else:
                try:
                    j = index[k]
                except KeyError:
                    from .equations import _undefined
                    raise DerivationError(_undefined(k)) from None
                rows.append(i)
                cols.append(j)
                vals.append(val)
    Mmat = scipy.sparse.coo_matrix((vals, (rows, cols)), shape=(nv, nv)).tocsr()
    Rmat = scipy.sparse.coo_matrix((tvals, (trows, tcols)), shape=(nv, nt)).tocsr()
    K = (scipy.sparse.identity(nv, format="csc") - Mmat.tocsc())
    try:
        lu = scipy.sparse.linalg.splu(K, permc_spec="COLAMD")
    except RuntimeError:
        raise DerivationError(_singular_message(eqs, variables, K)) from None
    want = [index[("xdot", k)] for k in range(n)] + [index[("y", o)] for o in eqs.outputs]
    if deriv_rows:
        # A variable defined as c * d/dt(w) is c times w's combination with x, u
        # moved to dx, du. w cannot read a derivative row itself (that would be a
        # second derivative, refused below), so one solve gives w, a second the rest.
        ws = [w for _, w, _ in deriv_rows]
        Sw = _solve_rows(lu, Rmat, ws)
        Rmat = Rmat.tolil()
        for (i, w, c), src in zip(deriv_rows, Sw):
            _no_second_derivative(src, n, p, eqs.defs[variables[i]].element)
            for jt in np.flatnonzero(src[:n + p]).tolist():
                Rmat[i, n + p + jt] = c * src[jt]
        Rmat = Rmat.tocsr()
        for (i, w, c), src in zip(deriv_rows, _solve_rows(lu, Rmat, ws)):
            _no_second_derivative(src, n, p, eqs.defs[variables[i]].element)
    S = _solve_rows(lu, Rmat, want)
    xdot, ys = S[:n], S[n:]
    A0, B0, Mdx, B1 = xdot[:, :n], xdot[:, n:n + p], xdot[:, n + p:2 * n + p], xdot[:, 2 * n + p:]
    names = state_names(model, eqs.states, states)
    if np.any(Mdx != 0.0):
        E = np.eye(n) - Mdx
        try:
            A = np.linalg.solve(E, A0)
            B = np.linalg.solve(E, B0)
            B1 = np.linalg.solve(E, B1)
        except np.linalg.LinAlgError:
            raise DerivationError(
                f"the storage elements in derivative causality ({', '.join(eqs.derivative)}) make "
                f"the state equations singular") from None
    else:
        A, B = A0, B0
    scale = max(1.0, float(np.abs(A).max(initial=0.0)), float(np.abs(B).max(initial=0.0)))
    _refuse_du(B1, scale, [f"the state equation of {s}" for s in names], eqs)
    Yx, Yu, Ydx, Ydu = ys[:, :n], ys[:, n:n + p], ys[:, n + p:2 * n + p], ys[:, 2 * n + p:]
    C = Yx + Ydx @ A
    D = Yu + Ydx @ B
    _refuse_du(Ydu + Ydx @ B1, scale, [f"output {o!r}" for o in eqs.outputs], eqs)
    for M in (A, B, C, D):
        if not np.all(np.isfinite(M)):
            raise DerivationError("the state space is not finite with these parameter values "
                                  "(a loop singular at these numbers)")
    input_values, _ = _input_values(model, eqs.inputs, subs)
    return NumericStateSpace(A=np.ascontiguousarray(A), B=np.ascontiguousarray(B),
                             C=np.ascontiguousarray(C), D=np.ascontiguousarray(D), states=names,
                             inputs=list(eqs.inputs), outputs=list(eqs.outputs), mode=mode,
                             state_kind=states, state_elements=list(eqs.states),
                             input_values=input_values, model_name=model.name,
                             derivative_elements=list(eqs.derivative), model=model,
                             values=dict(parameters or {}))


# Right-hand sides solved at once: SuperLU's solve slows down more than
# linearly with the width of a dense block (16 columns: 4 ms on a 7000-variable
# grid, 256 columns: 0.8-3 s), and a narrow block bounds the dense intermediate.
_BLOCK = 16


def _input_values(model: BondGraph, inputs, subs) -> tuple[dict[str, float], np.ndarray]:
    """Source value of every input (0 for signals and sources without a value)."""
    out = {}
    for name in inputs:
        el = model.elements.get(name)
        v = el.value if el is not None and el.is_source else None
        if v is None:
            out[name] = 0.0
            continue
        val = float(v.xreplace(subs)) if v.free_symbols else float(v)
        if not math.isfinite(val):
            raise ValueError(f"source values: {name} = {v} is not finite with these values")
        out[name] = val
    return out, np.array([out[n] for n in inputs])


def _solve_rows(lu, R, rows: list[int]) -> np.ndarray:
    """Rows ``rows`` of ``K^-1 R`` (dense, len(rows) x terminals) for a sparse ``R``.

    Only the terminal columns that occur are solved for, in blocks, keeping
    the rows asked for: the dense intermediate is (variables x block), not
    (variables x terminals).
    """
    R = R.tocsc()
    out = np.zeros((len(rows), R.shape[1]))
    used = np.flatnonzero(np.diff(R.indptr))
    for b in range(0, used.size, _BLOCK):
        cols = used[b:b + _BLOCK]
        out[:, cols] = lu.solve(np.asfortranarray(R[:, cols].toarray()))[rows]
    return out


def _no_second_derivative(src: np.ndarray, n: int, p: int, element: str) -> None:
    if np.any(src[n + p:] != 0.0):
        raise DerivationError(
            f"storage element {element!r} in derivative causality would need a second time "
            f"derivative (it is driven by another element in derivative causality); hybond "
            f"cannot reduce this model to x' = Ax + Bu")


def _number(c, subs: Mapping, memo: dict, element: str) -> float:
    from .statespace import _float_dag, _float_sympy, _Unsupported

    try:
        val = _float_dag(c, subs, memo)
    except KeyError:
        missing = sorted(str(s) for s in c.free_symbols - subs.keys())
        raise DerivationError(f"element {element!r}: no value for {', '.join(missing)}") from None
    except (ZeroDivisionError, OverflowError, ValueError):
        val = math.nan
    except _Unsupported:
        val = _float_sympy(c, subs)
    if not math.isfinite(val):
        raise DerivationError(f"element {element!r}: coefficient {c} is not a finite number with "
                              f"these parameter values")
    return val


def _refuse_du(M: np.ndarray, scale: float, what: list[str], eqs) -> None:
    bad = np.abs(M) > 1e-12 * scale
    if not bad.any():
        return
    r, j = map(int, np.argwhere(bad)[0])
    raise DerivationError(
        f"{what[r]} depends on the time derivative of input {eqs.inputs[j]!r}; x' = Ax + Bu, "
        f"y = Cx + Du cannot represent it (hint: the storage element is driven directly by the "
        f"source: add a resistance between them, or measure another variable)")


def _singular_message(eqs, variables, K) -> str:
    elements = sorted({eqs.defs[v].element for v in variables})[:12]
    return (f"an algebraic or signal loop is singular with these parameter values (elements "
            f"include {', '.join(elements)}): its equations do not determine its variables "
            f"(hint: check the signs and values of the elements in the loop)")
