"""Symbolic state-space model of one mode: x' = A x + B u, y = C x + D u.

Produced by :func:`bondgraph.derive_state_space`; consumed by simulation and by
the ``diagnosis`` package (which only needs :meth:`StateSpaceModel.to_numpy`).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy

from .errors import ParameterError
from .model import Parameter, resolve_parameter_values

__all__ = ["StateSpaceModel"]


@dataclass(eq=False)
class StateSpaceModel:
    """State-space matrices of one mode, over the model's parameter symbols.

    Attributes
    ----------
    A, B, C, D : sympy.Matrix
        Shapes (n, n), (n, p), (m, n), (m, p).
    states, inputs, outputs : list of str
        Names in file order (states: storage elements in integral causality;
        inputs: sources then signals; outputs: detectors).
    mode : str
    state_kind : {"energy", "coenergy"}
        ``energy``: momenta p of I and displacements q of C;
        ``coenergy``: flows of I and efforts of C.
    state_elements : list of str
        The storage element behind each state.
    parameters : dict of str to Parameter
        The parameters the matrices may reference (for numeric evaluation).
    input_values : dict of str to float
        Nominal value of each input with the file's parameter values (the
        source values; 0 for signals and for sources without a value), for
        display. Numeric work uses :meth:`input_vector`, which follows
        parameter overrides.
    input_exprs : dict of str to sympy.Expr
        Source values as expressions over the parameter symbols (``Ua`` for
        ``U: {type: Se, value: Ua}``), so that overriding ``Ua`` changes the
        input. Inputs missing here (signals, sources without a value, models
        built by hand) take their ``input_values`` entry.
    E : sympy.Matrix or None
        Descriptor matrix when requested (``E x' = A x + B u``), else None.
    model_name : str
    derivative_elements : list of str
        Storage elements in derivative causality, eliminated from the states.
    operating_point : bondgraph.operating_point.OperatingPoint or None
        For a linearised nonlinear model (:func:`bondgraph.linearize`): the
        point ``(x0, u0, y0, f(x0, u0))``; the matrices act on deviations from it.
    shift : sympy.Matrix or None
        ``S`` (n, p) when the states are shifted, ``x~ = x - S u`` (named
        ``<state>~``): the derivation needed ``u'`` in ``x' = A0 x + B0 u + S u'``
        (a storage element in derivative causality driven by a source through
        the junction structure), and the shifted states make the model proper:
        ``x~' = A0 x~ + (A0 S + B0) u``, ``y = C0 x~ + (C0 S + D0) u``. The
        physical (energy or co-energy) state is ``x~ + S u``. None otherwise.
    aux : list of (sympy.Symbol, sympy.Expr)
        Ordered definitions of the auxiliary symbols ``_w<k>`` (sympy
        ``Dummy``) that the matrices read when a large loop was solved in
        shared form (:mod:`bondgraph.shared_elimination`); each definition
        reads parameters and earlier auxiliaries. Empty otherwise. The
        matrices are exact with these definitions; :meth:`expand_aux` writes
        them out (small systems only: the expanded entries of a meshed
        network are astronomically large). Numeric evaluation reads them
        in order (:meth:`to_numpy`).
    """

    A: sympy.Matrix
    B: sympy.Matrix
    C: sympy.Matrix
    D: sympy.Matrix
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    mode: str
    state_kind: str = "energy"
    state_elements: list[str] = field(default_factory=list)
    parameters: dict[str, Parameter] = field(default_factory=dict)
    input_values: dict[str, float] = field(default_factory=dict)
    E: sympy.Matrix | None = None
    model_name: str = ""
    derivative_elements: list[str] = field(default_factory=list)
    input_exprs: dict[str, sympy.Expr] = field(default_factory=dict)
    operating_point: Any = None
    shift: sympy.Matrix | None = None
    aux: list[tuple[sympy.Symbol, sympy.Expr]] = field(default_factory=list)

    # -- numeric ----------------------------------------------------------
    def parameter_values(self, values: Mapping[str, float] | None = None
                         ) -> dict[sympy.Symbol, float]:
        """Symbol -> number, with ``values`` (parameter name -> number) overriding."""
        return resolve_parameter_values(self.parameters, values)

    def _numeric_subs(self, values: Mapping[str, float] | None) -> dict:
        """Parameter values, and the auxiliaries' values computed from them in order."""
        subs: dict = dict(self.parameter_values(values))
        if self.aux:
            memo: dict = {}
            for w, body in self.aux:
                try:
                    subs[w] = _float_sum(body, subs, memo)
                except KeyError:
                    missing = body.free_symbols - subs.keys()
                    raise ParameterError(f"auxiliary {w} = {_short_expr(body)} has no value for "
                                         f"{', '.join(sorted(map(str, missing)))}") from None
                except (ZeroDivisionError, OverflowError, ValueError):
                    subs[w] = math.nan
                except _Unsupported:
                    subs[w] = _float_sympy(body, subs)
                if not math.isfinite(subs[w]):
                    raise ParameterError(f"auxiliary {w} = {_short_expr(body)} is not a finite "
                                         f"number with these parameter values")
        return subs

    def expand_aux(self) -> StateSpaceModel:
        """A copy whose matrices are written over the parameters only (no auxiliaries).

        Exact; the expanded entries are nested, not cancelled. Their size can
        grow exponentially with the loops that were solved in shared form
        (the entries of an r x r resistive grid are ratios of spanning-tree
        polynomials): meant for small systems.
        """
        if not self.aux:
            return self
        from dataclasses import replace

        from .shared_elimination import expansion_map
        full = expansion_map(self.aux)

        def ex(M):
            if M is None:
                return None
            out = M.copy()
            for (i, j), v in M.todok().items():
                if v.free_symbols & full.keys():
                    out[i, j] = v.xreplace(full)
            return out
        return replace(self, A=ex(self.A), B=ex(self.B), C=ex(self.C), D=ex(self.D),
                       E=ex(self.E), shift=ex(self.shift), aux=[])

    def to_numpy(self, values: Mapping[str, float] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` of ``x' = A x + B u`` as float arrays.

        Parameters come from the model, ``values`` (name -> number)
        overriding them. For a descriptor model (``E`` set) the explicit
        ``E^-1 A, E^-1 B`` are returned, so the result is always an ODE; use
        :meth:`descriptor_numpy` for ``E`` itself.

        Raises
        ------
        ValueError
            If an entry still holds a symbol with no value, or is not finite
            (a parameter that a law divides by is 0), or ``E`` is singular.
        """
        subs = self._numeric_subs(values)
        A, B, C, D = (_numeric(M, subs) for M in (self.A, self.B, self.C, self.D))
        if self.E is not None:
            E = _numeric(self.E, subs)
            try:
                A, B = np.linalg.solve(E, A), np.linalg.solve(E, B)
            except np.linalg.LinAlgError:
                raise ValueError("the descriptor matrix E is singular with these parameter "
                                 "values") from None
        return A, B, C, D

    def descriptor_numpy(self, values: Mapping[str, float] | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(E, A, B, C, D)`` of ``E x' = A x + B u`` as stored (``E = I`` when not set)."""
        subs = self._numeric_subs(values)
        n = self.A.shape[0]
        E = _numeric(self.E, subs) if self.E is not None else np.eye(n)
        A, B, C, D = (_numeric(M, subs) for M in (self.A, self.B, self.C, self.D))
        return E, A, B, C, D

    def to_control(self, values: Mapping[str, float] | None = None):
        """A :class:`control.StateSpace` with named states, inputs and outputs."""
        import control

        A, B, C, D = self.to_numpy(values)
        return control.ss(A, B, C, D, states=list(self.states), inputs=list(self.inputs),
                          outputs=list(self.outputs), name=f"{self.model_name}:{self.mode}")

    def input_vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """Nominal input vector, in input order, with ``values`` overriding parameters.

        Source values are evaluated from :attr:`input_exprs` with the same
        parameter resolution as :meth:`to_numpy` (a derived parameter follows
        the ones it is defined from), so ``values={"Ua": 24}`` on a source
        ``U: {type: Se, value: Ua}`` gives ``U = 24``.

        Raises
        ------
        ValueError
            If a source value reads a parameter with no value or is not finite.
        """
        if not self.input_exprs:
            return np.array([float(self.input_values.get(n, 0.0)) for n in self.inputs])
        subs = self.parameter_values(values)
        expr = sympy.Matrix([[self.input_exprs.get(n, sympy.Float(self.input_values.get(n, 0.0)))
                              for n in self.inputs]]) if self.inputs else sympy.zeros(1, 0)
        try:
            row = _numeric(expr, subs)
        except ValueError as exc:
            raise ValueError(f"source values: {exc}") from None
        return row.reshape(-1)

    @property
    def u0(self) -> np.ndarray:
        """Nominal input vector with the model's own parameter values (:meth:`input_vector`)."""
        return self.input_vector()

    # -- symbolic ---------------------------------------------------------
    @cached_property
    def state_symbols(self) -> list[sympy.Symbol]:
        return [sympy.Symbol(n, real=True) for n in self.states]

    @cached_property
    def input_symbols(self) -> list[sympy.Symbol]:
        return [sympy.Symbol(n, real=True) for n in self.inputs]

    def transfer_function(self, s: sympy.Symbol | None = None) -> sympy.Matrix:
        """G(s) = C (sI - A)^-1 B + D as a sympy Matrix of rational functions.

        Independent of the choice of states, hence the reference check of
        derivations. Computed exactly over the field of rational functions
        in ``s`` and the parameters (``DomainMatrix``), so entries come out
        cancelled; the cost still grows fast with the order: meant for small
        models. Auxiliaries (:attr:`aux`) are expanded first.
        """
        from sympy.polys.matrices import DomainMatrix

        if self.aux:
            return self.expand_aux().transfer_function(s)
        s = s or sympy.Symbol("s")
        n = self.A.shape[0]
        if n == 0:
            return sympy.Matrix(self.D)
        M = s * sympy.eye(n) - self.A
        if self.E is not None:
            M = s * self.E - self.A
        blocks = [M, self.B, self.C, self.D]
        # One common domain for the four blocks.
        big = sympy.diag(*blocks)
        dm = DomainMatrix.from_Matrix(big).to_field()
        K = dm.domain
        m, p = self.C.shape[0], self.B.shape[1]
        r0, c0 = 0, 0
        parts = []
        for blk in blocks:
            h, w = blk.shape
            parts.append(dm.extract(range(r0, r0 + h), range(c0, c0 + w)))
            r0, c0 = r0 + h, c0 + w
        Md, Bd, Cd, Dd = parts
        G = Cd * Md.lu_solve(Bd) + Dd
        out = sympy.zeros(m, p)
        for i, row in G.to_sdm().items():
            for j, v in row.items():
                out[i, j] = K.to_sympy(v)
        return out

    def latex(self, environment: str | None = "align*") -> str:
        """LaTeX of the matrices with the state, input and output vectors.

        Parameters
        ----------
        environment : str or None
            The math environment the lines are set in (``"align*"``, needing
            amsmath, by default; ``"aligned"`` for inside ``$$ ... $$`` as
            notebooks want it); None gives the bare ``x = ...`` lines.
        """
        vec = lambda names: sympy.latex(sympy.Matrix([sympy.Symbol(n) for n in names]))  # noqa: E731
        lines = [rf"x = {vec(self.states)},\quad u = {vec(self.inputs)},\quad y = {vec(self.outputs)}"]
        for name in self._matrix_names():
            lines.append(rf"{name} = {sympy.latex(getattr(self, name))}")
        for w, body in self.aux:
            lines.append(rf"{sympy.latex(w)} = {sympy.latex(body)}")
        if environment is None:
            return "\n".join(lines)
        body = " \\\\\n".join(line.replace(" = ", " &= ", 1) for line in lines)
        return f"\\begin{{{environment}}}\n{body}\n\\end{{{environment}}}"

    @property
    def symbols(self) -> dict[str, sympy.Symbol]:
        """Name -> the sympy symbol the matrices use, for ``subs``.

        hybond's symbols are real (``Symbol(name, real=True)``): a plain
        ``sympy.Symbol("R1")`` is another symbol, so ``A.subs(Symbol("R1"), 1)``
        silently changes nothing. Use ``A.subs(ss.symbols["R1"], 1)``.
        """
        found: dict[str, sympy.Symbol] = {}
        aux = {w for w, _ in self.aux}
        for M in (self.A, self.B, self.C, self.D) + ((self.E,) if self.E is not None else ()):
            for s in M.free_symbols:
                if s not in aux:
                    found[s.name] = s
        for _, body in self.aux:
            for s in body.free_symbols:
                if s not in aux:
                    found[s.name] = s
        for name, p in self.parameters.items():
            found.setdefault(name, p.symbol)
        return dict(sorted(found.items()))

    def _repr_latex_(self) -> str:
        from .display import statespace_latex

        return statespace_latex(self)

    def _matrix_names(self) -> tuple[str, ...]:
        return ("E", "A", "B", "C", "D") if self.E is not None else ("A", "B", "C", "D")

    def __str__(self) -> str:
        out = [f"state space of {self.model_name or 'model'}, mode {self.mode} "
               f"({self.state_kind} states)",
               f"  x = [{', '.join(self.states)}]",
               f"  u = [{', '.join(self.inputs)}]",
               f"  y = [{', '.join(self.outputs)}]"]
        if self.E is not None:
            out.append("  descriptor form: E x' = A x + B u")
        for name in self._matrix_names():
            M = getattr(self, name)
            out.append(f"  {name} ({M.shape[0]}x{M.shape[1]}):")
            for r in range(M.shape[0]):
                out.append("    [" + ", ".join(str(M[r, c]) for c in range(M.shape[1])) + "]")
        out += aux_lines(self.aux)
        return "\n".join(out)


def aux_lines(aux: list, most: int | None = None) -> list[str]:
    """``where`` lines of the auxiliary definitions (at most ``most`` of them)."""
    if not aux:
        return []
    out = [f"  where ({len(aux)} auxiliaries, each read after its definition):"]
    for w, body in aux[:most]:
        out.append(f"    {w} = {body}")
    if most is not None and len(aux) > most:
        out.append(f"    ... {len(aux) - most} more auxiliaries (--format json writes every one)")
    return out


def _numeric(M: sympy.Matrix, subs: Mapping[sympy.Symbol, float]) -> np.ndarray:
    # Iterate non-zeros only: derived matrices of large networks are sparse and
    # a dense element-wise substitution would dominate the run time. Entries of
    # solved loops are DAGs with much sharing (a tree walk is cubic in a ladder's
    # length), so they are evaluated in floats with one memo for the matrix.
    out = np.zeros(M.shape, dtype=float)
    memo: dict = {}
    for (i, j), v in M.todok().items():
        try:
            val = _float_dag(v, subs, memo)
        except KeyError:
            # only here: free_symbols walks the entry as a tree, without sharing
            missing = v.free_symbols - subs.keys()
            raise ParameterError(f"entry ({i}, {j}) = {_short_expr(v)} has no value for "
                             f"{', '.join(sorted(map(str, missing)))}") from None
        except (ZeroDivisionError, OverflowError, ValueError):
            val = math.nan
        except _Unsupported:
            val = _float_sympy(v, subs)
        if not math.isfinite(val):
            zeros = sorted(str(k) for k in v.free_symbols if subs.get(k) == 0)
            why = f" ({', '.join(zeros)} = 0)" if zeros else ""
            raise ParameterError(f"entry ({i}, {j}) = {_short_expr(v)} is not a finite number "
                                 f"with these parameter values{why}")
        out[i, j] = val
    return out


def _short_expr(v: sympy.Expr, limit: int = 200) -> str:
    """An entry for a message: ``str`` of a solved-loop DAG can be megabytes."""
    for k, _node in enumerate(sympy.preorder_traversal(v)):
        if k > 200:  # printing walks the DAG as a tree: stop before it explodes
            return "<a large expression>"
    text = str(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class _Unsupported(Exception):
    """A node the float evaluator does not know; sympy evaluates the entry."""


_FUNCS = {sympy.exp: math.exp, sympy.log: math.log, sympy.sin: math.sin, sympy.cos: math.cos}


def _float_dag(expr: sympy.Expr, subs: Mapping[sympy.Symbol, float], memo: dict) -> float:
    """Float value of ``expr``, each shared subexpression evaluated once (iterative).

    The memo is keyed by object identity, ``id(node) -> (node, value)``:
    hashing sympy expressions for a dict key compares them structurally
    (``Basic.__eq__``), millions of calls on the loop solutions of meshed
    networks, while the nodes shared by a DAG are the same objects. The node
    is kept in the entry so that its id cannot be reused while the memo lives.
    Structurally equal but distinct nodes are evaluated once each (same value).
    """
    got = memo.get(id(expr))
    if got is not None:
        return got[1]
    stack = [expr]
    while stack:
        e = stack[-1]
        if id(e) in memo:
            stack.pop()
            continue
        if e.is_Symbol:
            val = float(subs[e])
        elif e.is_Number or e.is_NumberSymbol:
            val = float(e)
        else:
            args = e.args
            todo = [a for a in args if id(a) not in memo]
            if todo:
                stack.extend(todo)
                continue
            vals = [memo[id(a)][1] for a in args]
            if e.is_Add:
                val = math.fsum(vals)
            elif e.is_Mul:
                val = math.prod(vals)
            elif e.is_Pow:
                val = vals[0] ** vals[1]
            elif e.func in _FUNCS:
                val = _FUNCS[e.func](vals[0])
            else:
                raise _Unsupported(e.func)
            if isinstance(val, complex):
                raise ValueError("complex value")
        memo[id(e)] = (e, val)
        stack.pop()
    return memo[id(expr)][1]


def _float_sum(body: sympy.Expr, subs: Mapping[sympy.Symbol, float], memo: dict) -> float:
    """Float value of an auxiliary's definition: a sum of products of symbols.

    The shape :mod:`bondgraph.shared_elimination` writes (``c*a*b + d/e``);
    anything else goes to :func:`_float_dag`. Tens of thousands of these make
    one meshed network, so the common shape skips the general walk.
    """
    terms = body.args if body.is_Add else (body,)
    total = 0.0
    for t in terms:
        factors = t.args if t.is_Mul else (t,)
        v = 1.0
        for f in factors:
            if f.is_Symbol:
                v *= subs[f]
            elif f.is_Number:
                v *= float(f)
            elif f.is_Pow and f.exp is _MINUS_ONE and f.base.is_Symbol:
                v /= subs[f.base]
            else:
                v *= _float_dag(f, subs, memo)
        total += v
    return total


_MINUS_ONE = sympy.S.NegativeOne


def _float_sympy(v: sympy.Expr, subs: Mapping[sympy.Symbol, float]) -> float:
    val = v.xreplace(subs) if v.free_symbols else v
    if not isinstance(val, sympy.Basic):   # a bare symbol replaced by a float
        return float(val)
    if not (val.is_extended_real and val.is_finite):
        return math.nan
    return float(val)
