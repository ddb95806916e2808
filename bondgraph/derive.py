"""State-space derivation: bond graph + causality -> ``x' = A x + B u, y = C x + D u``.

Conventions
-----------
* States, in the file order of the storage elements in integral causality:
  energy ``p_<I>`` (momentum) and ``q_<C>`` (displacement), or co-energy
  ``f_<I>`` (flow into the I) and ``e_<C>`` (effort on the C).
* Inputs: unmodulated sources by element name, then signals; outputs:
  detectors, file order (see :attr:`BondGraph.inputs`, :attr:`BondGraph.outputs`).
* Signs: see :mod:`bondgraph.equations` (bond orientation gives power
  direction; a one-port's inward flow is the bond flow for ``j -> X``).

Notes
-----
The causal equations are written and evaluated by :mod:`bondgraph.equations`
as sparse linear combinations; this module collects the state and output
rows into matrices. A storage element in derivative causality contributes
the time derivative of a combination of states and inputs, so the state rows
read ``x' = M x' + A0 x + B0 u + B1 u'``. The rows coupled through ``M`` are
solved alone (``E = I - M`` restricted to them), giving the reduced ODE; the
descriptor form ``E x' = A0 x + B0 u`` is returned on request. A non-zero
``B1`` after the reduction (or an output reading ``u'``) is reported rather
than dropped.

References
----------
.. [1] D. Karnopp, D. Margolis, R. Rosenberg, *System Dynamics: Modeling,
   Simulation, and Control of Mechatronic Systems*, 5th ed., Wiley, 2012,
   ch. 5 (state equations from causal bond graphs, derivative causality,
   algebraic loops).
.. [2] Abboudi, Belmajdoub, "Hybrid Diagnosis Method Applied to Switched
   Mechatronic Systems", JESA 54(5), 2021, Eq. (8)-(21).
"""
from __future__ import annotations

import gc
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

import sympy
from sympy import EXRAW, QQ, ZZ
from sympy.polys.matrices import DomainMatrix

from .causality_result import CausalityResult
from .elements import element_type
from .equations import SingularSystem, causal_equations, evaluate, lc_add, solve_linear
from .errors import CausalityError, DerivationError
from .model import BondGraph, resolve_parameter_values
from .statespace import StateSpaceModel

__all__ = ["derive_state_space", "derive_all_modes", "state_names", "expansion_map"]

def state_names(model: BondGraph, elements: list[str], states: str = "energy") -> list[str]:
    """State names ``p_<I>``/``q_<C>`` (energy) or ``f_<I>``/``e_<C>`` (co-energy).

    The prefixes are those of the storage type's declaration (:mod:`bondgraph.elements`).
    """
    out = []
    for n in elements:
        law = element_type(model.elements[n].type).storage
        assert law is not None  # a storage type declares its storage law
        out.append(f"{law.energy if states == 'energy' else law.coenergy}_{n}")
    return out


def expansion_map(model: BondGraph) -> dict[sympy.Symbol, sympy.Expr]:
    """Derived parameter symbol -> its definition over base parameters only."""
    sub = {p.symbol: p.expr for p in model.parameters.values() if p.derived}
    # Definitions may chain (a derived parameter of derived parameters); the
    # loader rejects cycles, so this reaches a fixed point in len(sub) rounds.
    for _ in range(len(sub)):
        changed = False
        for s, e in sub.items():
            new = e.xreplace(sub)
            if new != e:
                sub[s], changed = new, True
        if not changed:
            break
    return sub


def derive_state_space(model: BondGraph, mode: str | None = None, states: str = "energy",
                       expand_parameters: bool = False, descriptor: bool = False, *,
                       causality: CausalityResult | None = None,
                       shared: bool | None = None) -> StateSpaceModel:
    """Derive the symbolic state space of one mode.

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
        Mode name; default the automaton's initial mode (or the only mode).
    states : {"energy", "coenergy"}
        Choice of state variables (see the module conventions). ``"energy"``
        (momenta p, displacements q: the bond-graph convention) is the default
        here and in ``hybond derive``; simulation, scenarios and diagnosis
        default to ``"coenergy"`` (flows f, efforts e: what sensors measure and
        what initial conditions are given in). Both give the same transfer
        functions.
    expand_parameters : bool
        Replace derived parameters (``r = Cy*rho*g``) by their definitions.
    descriptor : bool
        Return ``E x' = A x + B u`` with ``E = I - M`` (``M`` couples the
        state derivatives through storage elements in derivative causality)
        instead of solving for ``x'``; ``E`` is None otherwise. The output
        equation is always explicit.
    causality : CausalityResult, optional
        A causality already assigned for ``mode``; computed with
        :func:`bondgraph.assign_causality` when omitted.
    shared : bool, optional
        How algebraic and signal loops are solved. None (default): loops of
        more than :data:`~bondgraph.shared_elimination.SHARED_MIN_UNKNOWNS`
        unknowns in shared form, the others nested as before; True: every
        loop in shared form; False: none. In shared form the matrices are
        small expressions over named auxiliaries ``_w<k>`` whose ordered
        definitions are :attr:`StateSpaceModel.aux` (exact; expanded on
        request by :meth:`StateSpaceModel.expand_aux`): a meshed network's
        entries, ratios of spanning-tree polynomials, would not fit in memory
        written out. See :mod:`bondgraph.shared_elimination`.

    Returns
    -------
    StateSpaceModel
        Matrices over the model's parameter symbols.

    Raises
    ------
    CausalityError
        If the mode's causality has errors (conflicts, undetermined parts).
    DerivationError
        If the equations cannot be reduced to an explicit linear state
        space: singular algebraic or signal loop, non-linear modulation,
        dependence on time derivatives of inputs.

    Examples
    --------
    >>> import bondgraph
    >>> bg = bondgraph.load("models/dc_motor_pump_tank.yaml")   # doctest: +SKIP
    >>> ss = bondgraph.derive_state_space(bg, "open", states="coenergy")  # doctest: +SKIP
    >>> ss.states  # doctest: +SKIP
    ['f_La', 'f_J', 'e_tank']
    """
    mode = model.resolve_mode(mode)
    _refuse_nonlinear(model)
    if causality is None:
        from .scap import assign_causality
        causality = assign_causality(model, mode)
    _check_causality(model, causality, mode)
    from .shared_elimination import SHARED_MIN_UNKNOWNS, SharedPool
    pool = SharedPool({None: SHARED_MIN_UNKNOWNS, True: 0, False: None}[shared])
    with _gc_paused():
        return _derive(model, mode, causality, states, expand_parameters, descriptor, pool)


def _derive(model: BondGraph, mode: str, causality: CausalityResult, states: str,
            expand_parameters: bool, descriptor: bool, pool) -> StateSpaceModel:
    eqs = causal_equations(model, causality, states)
    n, p = len(eqs.states), len(eqs.inputs)
    outputs = eqs.outputs
    # Every variable, not only those the states and outputs read: a singular
    # loop in an unobserved part still makes the model ill-posed.
    values = evaluate(eqs, list(eqs.defs), pool=pool)
    rows = [values[("xdot", k)] for k in range(n)]
    youts = [values[("y", o)] for o in outputs]
    du_origin = _input_derivative_origins(eqs, values)
    names = state_names(model, eqs.states, states)

    explicit = _reduce(rows, n, eqs, model, pool)
    E = None
    if descriptor:
        E = sympy.eye(n)
        for k, row in enumerate(rows):
            for (kind, i), c in row.items():
                if kind == "dx":
                    E[k, i] -= c
        arows = rows
    else:
        arows = explicit
    shift = None
    if not descriptor and any(key[0] == "du" for row in explicit for key in row):
        arows, shift = _shift_states(explicit, n, p)
        names = [f"{nm}~" for nm in names]
    for k, row in enumerate(arows):
        _refuse_input_derivatives(row, f"the state equation of {names[k]}", eqs, du_origin,
                                  model.elements[eqs.states[k]])
    ys = []
    for o, row in zip(outputs, youts):
        y: dict = {}
        for key, c in row.items():
            if key[0] == "dx":
                lc_add(y, explicit[key[1]], c)
            else:
                lc_add(y, {key: c})
        _refuse_input_derivatives(y, f"output {o!r}", eqs, du_origin, model.elements[o])
        ys.append(_unshift(y, shift, p) if shift is not None else y)

    A, B = _matrices(arows, n, p)
    C, D = _matrices(ys, n, p)
    if expand_parameters:
        sub = expansion_map(model)
        if sub:
            A, B, C, D = (_expand(M, sub) for M in (A, B, C, D))
            E = _expand(E, sub) if E is not None else None
            shift = _expand(shift, sub) if shift is not None else None
    A, B, C, D = (_tidy(M) for M in (A, B, C, D))
    E = _tidy(E) if E is not None else None
    shift = _tidy(shift) if shift is not None else None
    aux = _auxiliaries(pool, [A, B, C, D, E, shift])
    if expand_parameters and aux:
        sub = expansion_map(model)
        aux = [(w, body.xreplace(sub) if body.free_symbols & sub.keys() else body)
               for w, body in aux]
    # Source values stay expressions over the parameters (input_exprs) so that
    # an override of a parameter reaches the input; input_values are the
    # file's numbers, for display.
    mode_parameters = model.mode_parameters(mode)
    values_num = resolve_parameter_values(mode_parameters)
    input_values, input_exprs = {}, {}
    for name in eqs.inputs:
        el = model.elements.get(name)
        v = el.value if el is not None and el.is_source else None
        input_values[name] = float(v.xreplace(values_num)) if v is not None else 0.0
        if v is not None:
            input_exprs[name] = v
    return StateSpaceModel(A=A, B=B, C=C, D=D, states=names, inputs=list(eqs.inputs),
                           outputs=list(outputs), mode=mode, state_kind=states,
                           state_elements=list(eqs.states), parameters=dict(mode_parameters),
                           input_values=input_values, E=E, model_name=model.name,
                           derivative_elements=list(eqs.derivative), input_exprs=input_exprs,
                           shift=shift, aux=aux)


def _auxiliaries(pool, matrices: list) -> list:
    """The ordered definitions of the auxiliaries the matrices read (shared-form loops)."""
    if pool is None or not pool._aux_of_symbol:
        return []
    used = set()
    for M in matrices:
        if M is not None:
            for v in M.todok().values():
                used |= {s for s in v.free_symbols if pool.is_aux(s)}
    return pool.definitions(used)


def _shift_states(rows: list[dict], n: int, p: int) -> tuple[list[dict], sympy.Matrix]:
    """``x~ = x - S u`` for explicit rows ``x' = A0 x + B0 u + S u'``.

    Returns the rows of ``x~' = A0 x~ + (A0 S + B0) u`` (over ``x~``, in the
    same ``("x", i)`` keys) and ``S``. ``S`` is constant: the rows are linear
    with coefficients over the parameters.
    """
    S = sympy.zeros(n, p)
    for k, row in enumerate(rows):
        for (kind, j), c in row.items():
            if kind == "du":
                S[k, j] = c
    out = []
    for row in rows:
        new: dict = {key: c for key, c in row.items() if key[0] != "du"}
        _add_shift(new, row, S, p)
        out.append(new)
    return out, S


def _add_shift(acc: dict, row: Mapping, S: sympy.Matrix, p: int) -> None:
    """``acc += (row's x part) S u``: the ``u`` terms of ``x = x~ + S u``."""
    for (kind, i), c in list(row.items()):
        if kind != "x":
            continue
        for j in range(p):
            if S[i, j] != 0:
                lc_add(acc, {("u", j): S[i, j]}, c)


def _unshift(y: dict, S: sympy.Matrix, p: int) -> dict:
    """An output row over ``x`` rewritten over ``x~ = x - S u``."""
    new = dict(y)
    _add_shift(new, y, S, p)
    return new


def derive_all_modes(model: BondGraph, **kw) -> dict[str, StateSpaceModel]:
    """:func:`derive_state_space` for every mode, in file order (same keywords)."""
    return {m: derive_state_space(model, m, **kw) for m in model.modes}


# ---------------------------------------------------------------------------


@contextmanager
def _gc_paused() -> Iterator[None]:
    # The derivation allocates many small acyclic sympy objects; the cyclic
    # collector's full passes over a heap full of them cost a third of the
    # run time on large models and collect nothing.
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _check_causality(model: BondGraph, causality: CausalityResult, mode: str) -> None:
    if causality.mode != mode:
        raise DerivationError(f"the causality given is for mode {causality.mode!r}, "
                              f"not {mode!r}")
    errors = [d for d in causality.diagnostics if d.severity == "error"]
    if errors:
        lines = []
        for d in errors:
            where = f"{d.location}: " if (d.location.file or d.location.line) else ""
            hint = f" (hint: {d.hint})" if d.hint else ""
            lines.append(f"{where}{d.code} {d.message}{hint}")
        raise CausalityError(f"cannot derive mode {mode!r} of {model.name!r}: the causality has "
                             f"errors:\n  " + "\n  ".join(lines))


def _input_derivative_origins(eqs, values: Mapping) -> dict[int, set[str]]:
    """Input index -> storage elements in derivative causality that differentiate it."""
    out: dict[int, set[str]] = {}
    for v, d in eqs.defs.items():
        if d.derivative_of is not None and v in values:
            for kind, j in values[v]:
                if kind == "du":
                    out.setdefault(j, set()).add(d.element)
    return out


def _refuse_nonlinear(model: BondGraph) -> None:
    """A linear state space (symbolic or numeric) cannot describe laws or modulated two-ports."""
    from .nonlinear import nonlinear_elements
    # Modulated sources keep the linear derivation's own messages (which say
    # what is not linear in what); laws and modulated two-ports are refused here.
    nl = [n for n in nonlinear_elements(model) if not model.elements[n].is_source]
    if nl:
        raise DerivationError(
            f"{model.name!r} is nonlinear ({', '.join(nl)}): x' = Ax + Bu does not describe it "
            f"(hint: bondgraph.linearize(model, mode, x0, u0) gives the state space at an "
            f"operating point, bondgraph.derive_equations(model, mode) the nonlinear "
            f"equations)")


def _refuse_input_derivatives(row: Mapping, what: str, eqs, origins: Mapping, element) -> None:
    for kind, _j in row:
        if kind == "du":
            break
    else:
        return  # (the common case, a row per state, without a generator and a sort)
    used = sorted(j for kind, j in row if kind == "du")
    parts = []
    for j in used:
        via = ", ".join(sorted(origins.get(j, ()))) or "a storage element in derivative causality"
        parts.append(f"input {eqs.inputs[j]!r} (differentiated by {via})")
    loc = element.location
    where = f"{loc}: " if (loc.file or loc.line) else ""
    raise DerivationError(
        f"{where}{what} depends on the time derivative of {'; '.join(parts)}; x' = Ax + Bu, y = Cx + Du "
        f"cannot represent it (hint: the storage element is driven directly by the source: add a "
        f"resistance between them, or measure another variable)")


def _reduce(rows: list[dict], n: int, eqs, model: BondGraph, pool=None) -> list[dict]:
    """Eliminate the state derivatives that appear on the right-hand sides."""
    coupled = sorted({i for row in rows for kind, i in row if kind == "dx"})
    if not coupled:
        return rows
    # Every dx referenced is in `coupled`, so these rows form a closed system.
    keys = [("dx", k) for k in coupled]
    try:
        solved = solve_linear({("dx", k): rows[k] for k in coupled}, keys, pool=pool)
    except SingularSystem:
        raise DerivationError(
            f"the storage elements in derivative causality ({', '.join(eqs.derivative)}) make the "
            f"state equations of {', '.join(eqs.states[k] for k in coupled)} singular") from None
    out = []
    for k, row in enumerate(rows):
        if ("dx", k) in solved:
            out.append(solved[("dx", k)])
            continue
        r: dict = {}
        for key, c in row.items():
            if key[0] == "dx":
                lc_add(r, solved[key], c)
            else:
                lc_add(r, {key: c})
        out.append(r)
    return out


def _matrices(rows: list[dict], n: int, p: int) -> tuple[sympy.Matrix, sympy.Matrix]:
    X: dict[int, dict] = {}
    U: dict[int, dict] = {}
    for r, row in enumerate(rows):
        for (kind, i), c in row.items():
            if kind == "x":
                X.setdefault(r, {})[i] = c
            elif kind == "u":
                U.setdefault(r, {})[i] = c
            elif kind == "dx":  # descriptor rows: E holds these
                continue
            else:  # pragma: no cover - removed or refused before
                raise AssertionError(f"unexpected terminal {kind}")
    return _matrix(X, len(rows), n), _matrix(U, len(rows), p)


def _matrix(entries: dict[int, dict], rows: int, cols: int) -> sympy.Matrix:
    """The matrix ``zeros(rows, cols)`` with ``M[i, j] = entries[i][j]`` set entry by entry.

    Built in one go from its sparse rows (sympy's per-entry ``__setitem__``
    costs ~20 us, a tenth of deriving a large ladder), in the domain the
    entry-by-entry assignment ends in: ZZ for integers only, QQ for rationals,
    EXRAW otherwise.
    """
    dod: dict[int, dict] = {}
    integer = rational = True
    for i, row in entries.items():
        kept = {}
        for j, c in row.items():
            # setting a zero stores nothing (a Mul, Pow or Symbol is never 0:
            # sympy's == against 0, which sympifies, left out for them)
            if type(c) not in _NEVER_ZERO and c == 0:
                continue
            kept[j] = c
            if integer and not c.is_Integer:
                integer = False
                rational = rational and c.is_Rational
            elif rational and not c.is_Rational:
                rational = False
        if kept:
            dod[i] = kept
    rep = DomainMatrix(dod, (rows, cols), EXRAW)
    if integer:
        rep = rep.convert_to(ZZ)
    elif rational:
        rep = rep.convert_to(QQ)
    return rep.to_Matrix()


_NEVER_ZERO = frozenset((sympy.Mul, sympy.Pow, sympy.Symbol))

_TIDY_MAX_OPS = 60


def _tidy(M: sympy.Matrix) -> sympy.Matrix:
    """Local simplification of the entries that are not monomials.

    Sums arise where several causal paths meet (``-b1/m1 - b2/m1``) and from
    loops; ``cancel`` then ``factor_terms`` gives one fraction with common
    factors pulled out (``-(b1 + b2)/m1``). Monomials, the bulk of a large
    model, are left untouched, so the cost stays proportional to the sums.
    """
    for (i, j), v in M.todok().items():
        # Large entries (loop solutions of big resistive networks) are left as
        # they come: tidying them would cost more than deriving them.
        if not _is_monomial(v) and _few_nodes(v) and sympy.count_ops(v) <= _TIDY_MAX_OPS:
            M[i, j] = sympy.factor_terms(sympy.cancel(v))
    return M


def _few_nodes(v: sympy.Expr, limit: int = 10 * _TIDY_MAX_OPS) -> bool:
    # count_ops walks the whole tree; nested loop solutions (ladders) have
    # hundreds of thousands of nodes, and an operation takes at most a few.
    for count, _ in enumerate(sympy.preorder_traversal(v), 1):
        if count > limit:
            return False
    return True


def _atom(v: sympy.Expr) -> bool:
    return v.is_Symbol or v.is_Number or (v.is_Pow and v.base.is_Symbol and v.exp.is_Number)


def _is_monomial(v: sympy.Expr) -> bool:
    # Cheaper than v.has(Add) on the thousands of entries of a large model;
    # _atom written out over the factors (a generator per entry cost more
    # than the test).
    if _atom(v):
        return True
    if not v.is_Mul:
        return False
    for a in v.args:
        if not (a.is_Symbol or a.is_Number
                or (a.is_Pow and a.args[0].is_Symbol and a.args[1].is_Number)):
            return False
    return True


def _expand(M: sympy.Matrix, sub: Mapping) -> sympy.Matrix:
    out = M.copy()
    for (i, j), v in M.todok().items():
        if v.free_symbols & sub.keys():
            out[i, j] = v.xreplace(sub)
    return out
