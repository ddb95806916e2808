"""Symbolic nonlinear state equations of one mode: ``x' = f(x, u, t)``, ``y = g(x, u, t)``.

The same causal machinery as the linear derivation (SCAP strokes, one
definition per bond variable, evaluation in causal order, loops solved
alone, derivative causality reduced), but every definition is a sympy
expression instead of a linear combination, so that nonlinear laws
(``law:``), modulated two-ports (MTF, MGY) and sources modulated by
nonlinear expressions of outputs, signals and time can be written.

Conventions
-----------
* States: energy variables ``q_<C>``, ``p_<I>`` (``states="energy"``) or
  co-energy ``e_<C>``, ``f_<I>`` (``states="coenergy"``; needs each law
  inverted for the energy variable, exact for linear elements).
* Inputs: as :attr:`BondGraph.inputs` (unmodulated sources, then signals);
  their symbols are :func:`bondgraph.model.symbol` of the input name (a
  source named like a parameter gets ``<name>_u``).
* Time: :data:`bondgraph.model.TIME` (``t``).
* Signs and conventions of :mod:`bondgraph.elements`.

Notes
-----
Linear elements write their equations with the law of their type
(:attr:`ElementType.law`), each linear definition turned into an
expression; nonlinear ones with :attr:`ElementType.nonlinear`. The
definitions are evaluated in topological order by substitution of
small expressions (linear in the size of the graph for chains of tanks); a
strongly connected set of variables is solved alone, linearly when it is
linear in its unknowns (a resistive loop), with ``sympy.solve`` otherwise.
A storage element in derivative causality contributes the time
derivative of an expression of states, inputs and time,
``dh/dt = h_x x' + h_u u' + h_t``, linear in ``x'``: the coupled state rows are
solved for ``x'``. An input derivative ``u'`` left in a state equation is
removed by the state shift ``x~ = x - E u`` when that makes the system
proper (see :func:`derive_equations`).

References
----------
.. [1] D. Karnopp, D. Margolis, R. Rosenberg, *System Dynamics*, 5th ed.,
   Wiley, 2012, ch. 5 and 12 (nonlinear systems).
.. [2] W. Borutzky, *Bond Graph Methodology*, Springer, 2010, ch. 4.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import networkx as nx
import sympy

from .causality_result import CausalityResult
from .elements import element_type, in_out, law_error, nonzero, one_bond
from .errors import DerivationError
from .laws import needed_variable, solve_law
from .linsolve import _times
from .model import TIME, BondGraph, Element, Parameter, port_symbol, resolve_parameter_values, symbol

__all__ = ["NonlinearEquations", "derive_equations", "nonlinear_elements", "is_nonlinear"]

_ONE, _MINUS_ONE = sympy.S.One, sympy.S.NegativeOne


def nonlinear_elements(model: BondGraph) -> list[str]:
    """Elements that need the nonlinear derivation, file order.

    Elements with a ``law:``; MTF, MGY and modulated sources whose value reads
    time, or is not linear in the outputs and signals it reads (or has a
    constant part besides them, for sources).
    """
    params = None  # made when a value reads a name: a large linear model's values mostly don't
    out = []
    for el in model.elements.values():
        if el.law is not None:
            out.append(el.name)
            continue
        spec = element_type(el.type)
        if not spec.linear_if_parametric or el.value is None:
            continue
        v = el.value
        if not v.free_symbols:
            continue
        if params is None:
            params = {p.symbol for p in model.parameters.values()}
        read = v.free_symbols - params
        if not read:
            continue
        if TIME in read or spec.category != "source":
            out.append(el.name)
            continue
        ex = sympy.expand(v)
        if any(ex.diff(s).free_symbols - params for s in read) or \
                ex.xreplace({s: 0 for s in read}) != 0:
            out.append(el.name)
    return out


def is_nonlinear(model: BondGraph) -> bool:
    """True when :func:`nonlinear_elements` is not empty."""
    return bool(nonlinear_elements(model))


@dataclass
class NonlinearEquations:
    """``x' = f(x, u, t)``, ``y = g(x, u, t)`` of one mode, as sympy.

    Attributes
    ----------
    f, g : sympy.Matrix
        Columns of shapes (n, 1), (m, 1), over :attr:`x`, :attr:`u`,
        :attr:`t` and the parameter symbols.
    x, u : list of sympy.Symbol
        State and input symbols, in :attr:`states` / :attr:`inputs` order.
    t : sympy.Symbol
    states, inputs, outputs : list of str
    state_elements : list of str
    state_kind : {"energy", "coenergy"}
    mode : str
    parameters : dict of str to Parameter
        The parameters of the mode (its ``parameters:`` applied).
    input_exprs : dict of str to sympy.Expr
        Nominal source values over the parameters.
    derivative_elements : list of str
    shift : sympy.Matrix or None
        ``E`` of the state shift ``x~ = x - E u`` when one was needed (the
        states are then the shifted ones, named ``<state>~``); else None.
    """

    f: sympy.Matrix
    g: sympy.Matrix
    x: list[sympy.Symbol]
    u: list[sympy.Symbol]
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    state_elements: list[str]
    state_kind: str
    mode: str
    parameters: dict[str, Parameter] = field(default_factory=dict)
    input_exprs: dict[str, sympy.Expr] = field(default_factory=dict)
    derivative_elements: list[str] = field(default_factory=list)
    model_name: str = ""
    shift: sympy.Matrix | None = None
    t: sympy.Symbol = TIME

    def parameter_values(self, values: Mapping[str, float] | None = None
                         ) -> dict[sympy.Symbol, float]:
        """Symbol -> number, ``values`` (name -> number) overriding the mode's."""
        return resolve_parameter_values(self.parameters, values)

    def input_vector(self, values: Mapping[str, float] | None = None):
        """Nominal inputs (source values; 0 for signals), with parameter overrides."""
        import numpy as np

        pv = self.parameter_values(values)
        return np.array([float(sympy.sympify(self.input_exprs.get(n, 0)).xreplace(pv))
                         for n in self.inputs])

    def jacobians(self) -> tuple[sympy.Matrix, sympy.Matrix, sympy.Matrix, sympy.Matrix]:
        """``(df/dx, df/du, dg/dx, dg/du)``, sparse: each row differentiated only
        by the symbols it reads."""
        return (_jacobian(self.f, self.x), _jacobian(self.f, self.u),
                _jacobian(self.g, self.x), _jacobian(self.g, self.u))


def _jacobian(F: sympy.Matrix, syms: Sequence[sympy.Symbol]) -> sympy.Matrix:
    J = sympy.zeros(F.shape[0], len(syms))
    index = {s: j for j, s in enumerate(syms)}
    for i in range(F.shape[0]):
        for s in F[i].free_symbols:
            j = index.get(s)
            if j is not None:
                J[i, j] = sympy.diff(F[i], s)
    return J


# ---------------------------------------------------------------------------
# writing the equations


def _var(key: tuple) -> sympy.Symbol:
    """The symbol of a bond variable or output during the evaluation."""
    return sympy.Symbol(f"{key[0]}[{key[1]}]", real=True)


@dataclass
class _Def:
    expr: sympy.Expr            # over _var symbols and terminals
    element: str
    derivative_of: tuple | None = None   # var = d/dt expr(value of derivative_of)


class _NonlinearContext:
    """The context the laws write into (the linear ``LawContext`` interface too)."""

    def __init__(self, model: BondGraph, causality: CausalityResult, params: set,
                 energy_states: dict[str, sympy.Symbol], input_syms: dict[str, sympy.Symbol]):
        self.model = model
        self.mode = causality.mode
        self.params = params
        self.inputs = list(model.inputs)
        self.input_index = {n: j for j, n in enumerate(self.inputs)}
        self.state_index = {n: k for k, n in enumerate(causality.states)}
        self._state_list = list(causality.states)
        self.derivative = set(causality.derivative)
        self.energy = True
        self.off = set(causality.off) | set(model.off_junctions(causality.mode)
                                             if causality.mode in model.modes else ())
        els = model.elements
        self.detector_bond = {b.name for b in model.bonds
                              if els[b.tail].is_detector or els[b.head].is_detector}
        strokes = dict(causality.strokes.items())  # a Strokes too: its dict, in C
        for j in self.off:
            for b in model.bonds_of(j):
                if b.name in self.detector_bond:
                    continue
                other = els[b.other(j)]
                if other.is_junction and other.name in self.off:
                    continue
                strokes[b.name] = j if els[j].type == "1" else other.name
        self.strokes = strokes
        self.x = energy_states
        self.u = input_syms
        self.ndefs: dict[tuple, _Def] = {}
        self.defs = _LinearDefs(self)
        self.readable = self._readable()

    def _readable(self) -> dict[sympy.Symbol, sympy.Expr]:
        """Symbols an expression may read -> what they are in the evaluation."""
        out: dict[sympy.Symbol, sympy.Expr] = {}
        for o in self.model.outputs:
            out[symbol(o)] = _var(("y", o))
        for s in self.model.signals:
            out[symbol(s)] = self.u[s]
        return out

    # -- the LawContext interface of the linear laws --------------------------
    def stroke(self, b, el: Element) -> bool:
        try:
            return self.strokes[b.name] == el.name
        except KeyError:
            raise law_error(el, f"bond {b.name!r} ({b.tail} -> {b.head}) has no causal stroke "
                                f"in mode {self.mode!r}",
                            "run 'hybond lint' to see why causality could not be assigned") from None

    def define(self, var: tuple, terms: dict, el: Element, derivative_of: tuple | None = None,
               zero_by_switch: bool = False) -> None:
        if derivative_of is not None:
            expr = _times(terms[derivative_of], _var(derivative_of))
        else:
            expr = sympy.Add(*[_times(c, self.terminal(k)) for k, c in terms.items()])
        self.define_expr(var, expr, el, derivative_of, zero_by_switch)

    def terminal(self, key: tuple) -> sympy.Expr:
        kind, i = key
        if kind == "x":
            return self.x[self._state_list[i]]
        if kind == "u":
            return self.u[self.inputs[i]]
        return _var(key)

    def modulated_terms(self, el):  # pragma: no cover - sources write expressions here
        raise AssertionError("nonlinear sources write expressions")

    # -- expressions ------------------------------------------------------------
    def define_expr(self, var: tuple, expr: sympy.Expr, el: Element,
                    derivative_of: tuple | None = None, zero_by_switch: bool = False) -> None:
        old = self.ndefs.get(var)
        if old is not None:
            if zero_by_switch and old.expr == 0 and expr == 0:
                return
            what = "effort" if var[0] == "e" else "flow"
            raise law_error(el, f"the {what} of bond {var[1]!r} is imposed by both "
                                f"{old.element!r} and {el.name!r}: the causality is inconsistent",
                            "run 'hybond lint' on the model to see the causal conflict")
        self.ndefs[var] = _Def(sympy.sympify(expr), el.name, derivative_of)

    def value(self, el: Element, expr: sympy.Expr) -> sympy.Expr:
        """An element's value or law with outputs, signals and states replaced."""
        return expr.xreplace(self.readable)


class _LinearDefs(dict):
    """``ctx.defs[y] = Definition(terms, element)`` of the linear detector law."""

    def __init__(self, ctx: _NonlinearContext):
        super().__init__()
        self._ctx = ctx

    def __setitem__(self, key, d) -> None:
        expr = sympy.Add(*[_times(c, self._ctx.terminal(k)) for k, c in d.terms.items()])
        self._ctx.ndefs[key] = _Def(expr, d.element)


# -- the nonlinear laws of the built-in types (ElementType.nonlinear) -----------


def source_equations(ctx: _NonlinearContext, el: Element, bonds) -> None:
    spec = element_type(el.type)
    b = one_bond(el, bonds)
    flow_source = spec.imposes == "flow"
    if (not ctx.stroke(b, el)) == flow_source:
        raise law_error(el, f"source {el.name!r} imposes {spec.imposes} but the causality of "
                            f"bond {b.name!r} disagrees (causal conflict)",
                        "run 'hybond lint' on the model")
    if ctx.model.is_modulated(el):
        expr = ctx.value(el, el.value)
    else:
        expr = ctx.u[el.name]
    ctx.define_expr(("f" if flow_source else "e", b.name), expr, el)


def _port(ctx, el: Element, b) -> tuple[tuple, tuple, sympy.Expr]:
    return ("e", b.name), ("f", b.name), (_ONE if b.head == el.name else _MINUS_ONE)


def resistor_equations(ctx: _NonlinearContext, el: Element, bonds) -> None:
    if el.law is None:
        return element_type(el.type).law(ctx, el, bonds)
    b = one_bond(el, bonds)
    e, f, s = _port(ctx, el, b)
    at = ctx.stroke(b, el)
    var = needed_variable(el, at)
    sol = solve_law(el.law, var)
    if sol is None:
        if b.other(el.name) in ctx.off:
            # The off junction imposes its zero; what the law would give is
            # read by nothing (the junction balances nothing when off).
            ctx.define_expr(f if var == "f" else e, sympy.S.Zero, el)
            return
        raise _not_invertible(el, var, "conductance" if at else "resistance")
    # The law is over the inward flow s*f and the effort e.
    sub = {port_symbol("e"): _var(e), port_symbol("f"): s * _var(f)}
    expr = ctx.value(el, sol).xreplace(sub)
    if var == "f":
        ctx.define_expr(f, s * expr, el)
    else:
        ctx.define_expr(e, expr, el)


def storage_equations(ctx: _NonlinearContext, el: Element, bonds) -> None:
    if el.law is None:
        return element_type(el.type).law(ctx, el, bonds)
    b = one_bond(el, bonds)
    e, f, s = _port(ctx, el, b)
    law = element_type(el.type).storage
    assert law is not None  # a storage type declares its storage law
    co = "f" if law.integral_at else "e"
    # The bond variable of the co-energy side, as the law sees it (inward flow).
    co_key, co_sign = (f, s) if law.integral_at else (e, _ONE)
    if el.name in ctx.state_index:
        sol = solve_law(el.law, co)
        if sol is None:
            raise _not_invertible(el, co, "integral")
        xk = ctx.x[el.name]
        expr = ctx.value(el, sol).xreplace({port_symbol(law.energy): xk})
        ctx.define_expr(co_key, co_sign * expr, el)     # co-energy variable from the state
        k = ctx.state_index[el.name]
        # d(energy)/dt = the other port variable (inward flow of a C, effort of an I)
        ctx.define_expr(("xdot", k), (_var(e) if law.integral_at else s * _var(f)), el)
    elif el.name in ctx.derivative:
        sol = solve_law(el.law, law.energy)
        if sol is None:
            raise _not_invertible(el, law.energy, "derivative")
        z = ctx.value(el, sol).xreplace({port_symbol(co): co_sign * _var(co_key)})
        # energy = z(co-energy); the other variable is its time derivative.
        if law.integral_at:     # I: e = dp/dt
            ctx.define_expr(e, z, el, derivative_of=co_key)
        else:                   # C: inward flow = dq/dt
            ctx.define_expr(f, s * z, el, derivative_of=co_key)
    else:
        raise law_error(el, f"storage element {el.name!r} is neither a state nor in "
                            f"derivative causality in mode {ctx.mode!r}",
                        "run 'hybond lint' to see the causality problem")


def two_port_equations(ctx: _NonlinearContext, el: Element, bonds) -> None:
    spec = element_type(el.type)
    bi, bo = in_out(el, bonds)
    m = ctx.value(el, el.value)
    ei, fi, eo, fo = (_var(("e", bi.name)), _var(("f", bi.name)), _var(("e", bo.name)),
                      _var(("f", bo.name)))
    si, so = ctx.stroke(bi, el), ctx.stroke(bo, el)
    if spec.causality == "one_at":     # TF: e_in = m e_out, f_out = m f_in
        if si and not so:
            ctx.define_expr(("e", bo.name), ei / nonzero(el, m, "e_out = e_in/m"), el)
            ctx.define_expr(("f", bi.name), fo / m, el)
        elif so and not si:
            ctx.define_expr(("e", bi.name), m * eo, el)
            ctx.define_expr(("f", bo.name), m * fi, el)
        else:
            raise law_error(el, f"{el.type} {el.name!r} must pass the effort through",
                            "run 'hybond lint' on the model")
    else:                              # GY: e_in = r f_out, e_out = r f_in
        if si and so:
            ctx.define_expr(("f", bi.name), eo / nonzero(el, m, "f = e/r"), el)
            ctx.define_expr(("f", bo.name), ei / m, el)
        elif not si and not so:
            ctx.define_expr(("e", bi.name), m * fo, el)
            ctx.define_expr(("e", bo.name), m * fi, el)
        else:
            raise law_error(el, f"{el.type} {el.name!r} must receive or impose both efforts",
                            "run 'hybond lint' on the model")


def _not_invertible(el: Element, var: str, what: str) -> DerivationError:
    return law_error(el, f"C301 the law '{el.law.text}' of {el.label} cannot be solved for "  # type: ignore[union-attr]
                         f"{var}, which its {what} causality needs",
                     f"write the law for {var} ('{var} = ...'), or change the model so that "
                     f"{el.name} gets the causality its law is written for")


# ---------------------------------------------------------------------------
# derivation


def derive_equations(model: BondGraph, mode: str | None = None, states: str = "energy", *,
                     causality: CausalityResult | None = None) -> NonlinearEquations:
    """Derive the nonlinear state equations of one mode.

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
        Default: the automaton's initial mode (or the only mode).
    states : {"energy", "coenergy"}
    causality : CausalityResult, optional
        Assigned with :func:`bondgraph.assign_causality` when omitted.

    Returns
    -------
    NonlinearEquations

    Raises
    ------
    CausalityError
        If the causality of the mode has errors (conflicts, a law that cannot
        be solved for the causality it gets: C301).
    DerivationError
        A loop that cannot be solved, an output that needs a time derivative
        of an input, a second time derivative.

    Notes
    -----
    A linear model gives ``f = A x + B u``, ``g = C x + D u`` of
    :func:`bondgraph.derive_state_space` (checked in the tests). When a state
    equation needs ``u'`` (a storage element in derivative causality driven
    through the junction structure by a source) and ``u'`` enters as
    ``x' = F(x, u) + E u'`` with ``E`` constant, the states are shifted to
    ``x~ = x - E u``: ``x~' = F(x~ + E u, u)`` is proper; outputs that read
    ``u'`` remain an error.
    """
    from .derive import _check_causality, _gc_paused, state_names

    mode = model.resolve_mode(mode)
    if states not in ("energy", "coenergy"):
        raise DerivationError(f"states must be 'energy' or 'coenergy', not {states!r}")
    if causality is None:
        from .scap import assign_causality
        causality = assign_causality(model, mode)
    _check_causality(model, causality, mode)
    with _gc_paused():
        return _derive(model, mode, causality, states, state_names)


def _input_symbols(model: BondGraph) -> dict[str, sympy.Symbol]:
    taken = set(model.parameters) | set(model.outputs)
    out = {}
    for n in model.inputs:
        out[n] = symbol(n if (n in model.signals or n not in taken) else f"{n}_u")
    return out


def _derive(model: BondGraph, mode: str, causality: CausalityResult, states: str,
            state_names) -> NonlinearEquations:
    parameters = model.mode_parameters(mode)
    params = {p.symbol for p in parameters.values()}
    energy_names = state_names(model, causality.states, "energy")
    xs = {el: symbol(n) for el, n in zip(causality.states, energy_names)}
    us = _input_symbols(model)
    ctx = _NonlinearContext(model, causality, params, xs, us)
    for el in model.elements.values():
        bonds = [b for b in model.bonds_of(el.name) if b.name not in ctx.detector_bond]
        spec = element_type(el.type)
        (spec.nonlinear or spec.law)(ctx, el, bonds)
    n = len(causality.states)
    wanted = [("xdot", k) for k in range(n)] + [("y", o) for o in model.outputs]
    values = _evaluate(ctx.ndefs, list(ctx.ndefs), ctx, xs, us)
    xd = [sympy.Symbol(f"d[{k}]", real=True) for k in range(n)]
    rows = [values[w] for w in wanted[:n]]
    youts = [values[w] for w in wanted[n:]]
    rows, youts = _reduce_derivatives(rows, youts, xd, causality, model)
    x_list = [xs[e] for e in causality.states]
    u_list = [us[n_] for n_ in model.inputs]
    ud = [_du(us[n_]) for n_ in model.inputs]
    shift = None
    uds = set(ud)
    if uds and any(r.free_symbols & uds for r in rows):
        rows, youts, shift, x_list = _shift_states(rows, youts, x_list, u_list, ud, model,
                                                   causality)
    for o, y in zip(model.outputs, youts):
        if uds and y.free_symbols & uds:
            el = model.elements[o]
            raise law_error(el, f"output {o!r} depends on the time derivative of an input; "
                                f"y = g(x, u, t) cannot represent it",
                            "the storage element is driven directly by the source: add a "
                            "resistance between them, or measure another variable")
    names = list(energy_names)
    if states == "coenergy":
        rows, youts, x_list, names = _to_coenergy(model, causality, rows, youts, x_list,
                                                  parameters)
    if shift is not None:
        names = [f"{s}~" for s in names]
    input_exprs = {}
    for name in model.inputs:
        el = model.elements.get(name)  # type: ignore[assignment]
        if el is not None and el.is_source and el.value is not None:
            input_exprs[name] = el.value
    f = sympy.Matrix(rows) if rows else sympy.zeros(0, 1)
    g = sympy.Matrix(youts) if youts else sympy.zeros(0, 1)
    return NonlinearEquations(f=f, g=g, x=x_list, u=u_list, states=names,
                              inputs=list(model.inputs), outputs=list(model.outputs),
                              state_elements=list(causality.states), state_kind=states,
                              mode=mode, parameters=dict(parameters), input_exprs=input_exprs,
                              derivative_elements=list(causality.derivative),
                              model_name=model.name, shift=shift)


def _subs(expr: sympy.Basic, sub: Mapping) -> sympy.Basic:
    """``expr.xreplace(sub)`` without re-evaluating the nodes it rebuilds.

    ``xreplace`` rebuilds every node above a replaced symbol with evaluation,
    and evaluating ``sign``, ``Abs``, ``Min``... of an expression runs sympy's
    assumption queries on it: most of the derivation time of a chain of
    orifices. Nodes are rebuilt unevaluated instead (``evaluate=False``),
    which keeps the same value.
    """
    hit = sub.get(expr)
    if hit is not None:
        return hit
    args = expr.args
    if not args:
        return expr
    new = [_subs(a, sub) for a in args]
    if all(a is b for a, b in zip(new, args)):
        return expr
    try:
        return expr.func(*new, evaluate=False)
    except TypeError:
        return expr.func(*new)


def _du(u: sympy.Symbol) -> sympy.Symbol:
    return sympy.Symbol(f"{u.name}'", real=True)


def _evaluate(defs: dict, wanted, ctx, xs, us) -> dict:
    """Every variable as an expression of states, inputs, time and state derivatives."""
    sym_of = {v: _var(v) for v in defs}
    var_of = {s: v for v, s in sym_of.items()}
    g = nx.DiGraph()
    for v, d in defs.items():
        g.add_node(v)
        for s in d.expr.free_symbols:
            w = var_of.get(s)
            if w is not None:
                g.add_edge(w, v)
            elif s.name.endswith("]") and not s.name.startswith("d["):
                raise DerivationError(_undefined(s.name))
        if d.derivative_of is not None and d.derivative_of not in defs:
            raise DerivationError(_undefined(str(d.derivative_of)))
    for v, d in defs.items():
        if d.derivative_of is not None:
            g.add_edge(d.derivative_of, v)
    values: dict = {}
    xd = {xs[e]: sympy.Symbol(f"d[{k}]", real=True) for k, e in enumerate(ctx.state_index)}
    ud = {u: _du(u) for u in us.values()}

    def one(v):
        d = defs[v]
        sub = {sym_of[w]: values[w] for w in (var_of[s] for s in d.expr.free_symbols
                                              if s in var_of)}
        inner = _subs(d.expr, sub) if sub else d.expr
        if d.derivative_of is None:
            return inner
        # var = d/dt z(w): chain rule over states, inputs and time.
        return _time_derivative(inner, xd, ud, d.element)

    try:
        order = list(nx.topological_sort(g))
    except nx.NetworkXUnfeasible:
        order = None
    if order is not None:
        for v in order:
            values[v] = one(v)
        return values
    cond = nx.condensation(g)
    groups: dict[int, list] = {}
    for v, c in cond.graph["mapping"].items():
        groups.setdefault(c, []).append(v)
    for c in nx.topological_sort(cond):
        group = groups[c]
        if len(group) == 1 and not g.has_edge(group[0], group[0]):
            values[group[0]] = one(group[0])
        else:
            values.update(_solve_group(defs, group, values, sym_of, var_of))
    return values


def _time_derivative(h: sympy.Expr, xd: Mapping, ud: Mapping, element: str) -> sympy.Expr:
    if any(s.name.startswith("d[") or s.name.endswith("'") for s in h.free_symbols):
        raise DerivationError(
            f"storage element {element!r} in derivative causality would need a second time "
            f"derivative (it is driven by another element in derivative causality)")
    out = sympy.diff(h, TIME) if h.has(TIME) else sympy.S.Zero
    for s in h.free_symbols:
        if s in xd:
            out += sympy.diff(h, s) * xd[s]
        elif s in ud:
            out += sympy.diff(h, s) * ud[s]
    return out


def _solve_group(defs, group, values, sym_of, var_of) -> dict:
    elements = sorted({defs[v].element for v in group})
    for v in group:
        if defs[v].derivative_of is not None:
            raise DerivationError(
                f"a causal loop runs through {defs[v].element!r}, a storage element in "
                f"derivative causality (loop elements: {', '.join(elements)}); hybond cannot "
                f"reduce it")
    inside = {sym_of[v] for v in group}
    eqs = []
    for v in group:
        d = defs[v]
        sub = {s: values[var_of[s]] for s in d.expr.free_symbols
               if s in var_of and s not in inside}
        eqs.append(sym_of[v] - d.expr.xreplace(sub))
    unknowns = [sym_of[v] for v in group]
    try:
        A, b = sympy.linear_eq_to_matrix(eqs, unknowns)
        linear = not any(A.has(u) for u in unknowns)
    except (sympy.polys.polyerrors.PolynomialError, ValueError):
        linear = False
    if linear:
        try:
            sol = A.LUsolve(b)
        except (ValueError, ZeroDivisionError):
            sol = None
        if sol is None or any(s.has(sympy.nan, sympy.zoo) for s in sol):
            raise DerivationError(f"the algebraic loop through {', '.join(elements)} is "
                                  f"singular: its equations do not determine its variables")
        return {v: sympy.cancel(s) if sympy.count_ops(s) < 200 else s
                for v, s in zip(group, sol)}
    try:
        sols = sympy.solve(eqs, unknowns, dict=True)
    except (NotImplementedError, ValueError, TypeError):
        sols = []
    if len(sols) != 1 or set(sols[0]) != set(unknowns):
        raise DerivationError(
            f"the nonlinear algebraic loop through {', '.join(elements)} has "
            f"{'no' if not sols else 'no unique'} closed-form solution (hint: add a small "
            f"storage element (C or I) where the elements meet, or write one law for the "
            f"other causality)")
    return {v: sols[0][sym_of[v]] for v in group}


def _undefined(name: str) -> str:
    return (f"the variable {name} is not determined by the causality (no element computes "
            f"it); the causal assignment is incomplete")


def _reduce_derivatives(rows, youts, xd, causality, model):
    """Eliminate the state derivatives ``d[k]`` from the right-hand sides."""
    xds = set(xd)
    coupled = [k for k, r in enumerate(rows) if r.free_symbols & xds]
    if not coupled and not any(y.free_symbols & xds for y in youts):
        return rows, youts
    # x'_k = rows_k(d) for every k: d_k = rows_k, linear in d (chain rule).
    eqs = [xd[k] - rows[k] for k in range(len(rows))]
    try:
        A, b = sympy.linear_eq_to_matrix(eqs, xd)
    except (ValueError, sympy.polys.polyerrors.PolynomialError):
        A = None
    if A is None or any(A.has(s) for s in xd):
        raise DerivationError(
            f"the storage elements in derivative causality ({', '.join(causality.derivative)}) "
            f"enter the state equations nonlinearly in the state derivatives; hybond cannot "
            f"reduce them")
    try:
        sol = A.LUsolve(b)
    except (ValueError, ZeroDivisionError):
        raise DerivationError(
            f"the storage elements in derivative causality ({', '.join(causality.derivative)}) "
            f"make the state equations of "
            f"{', '.join(causality.states[k] for k in coupled)} singular") from None
    sub = dict(zip(xd, sol))
    rows = [sympy.together(s) if sympy.count_ops(s) < 200 else s for s in sol]
    youts = [y.xreplace(sub) for y in youts]
    return rows, youts


def _shift_states(rows, youts, x_list, u_list, ud, model, causality):
    """``x~ = x - E u`` when ``x' = F(x, u) + E u'`` with ``E`` constant."""
    n, p = len(rows), len(u_list)
    E = sympy.zeros(n, p)
    F = []
    for k, r in enumerate(rows):
        for j, d in enumerate(ud):
            c = sympy.diff(r, d)
            if c.has(*x_list, *u_list, TIME, *ud):
                el = model.elements[causality.states[k]]
                raise law_error(el, f"the state equation of {causality.states[k]!r} depends on "
                                    f"the time derivative of input {model.inputs[j]!r} "
                                    f"with a coefficient that varies with the state or input; "
                                    f"the state shift x~ = x - E u does not apply",
                                "add a resistance between the source and the storage element")
            E[k, j] = c
        F.append(r.xreplace({d: 0 for d in ud}))
    shifted = [sympy.Symbol(f"{x.name}~", real=True) for x in x_list]
    back = {x: xs + sum((E[k, j] * u_list[j] for j in range(p)), sympy.S.Zero)
            for k, (x, xs) in enumerate(zip(x_list, shifted))}
    F = [f.xreplace(back) for f in F]
    youts = [y.xreplace(back) for y in youts]
    return F, youts, E, shifted


def _to_coenergy(model, causality, rows, youts, x_list, parameters):
    """States ``e_C = phi(q)``, ``f_I = phi(p)``: ``x_co' = phi'(q) q'`` with ``q = phi^-1``."""
    from .derive import state_names

    names = state_names(model, causality.states, "coenergy")
    co_syms = [symbol(n) for n in names]
    back, forward = {}, []
    for el_name, x, c in zip(causality.states, x_list, co_syms):
        el = model.elements[el_name]
        law = element_type(el.type).storage
        co = "f" if law.integral_at else "e"
        if el.law is None:
            v = el.value
            phi = x / v            # e = q/C, f = p/I
            inv = c * v
        else:
            phi = solve_law(el.law, co)
            inv = solve_law(el.law, law.energy)
            if phi is None or inv is None:
                raise law_error(el, f"co-energy states need the law of {el.label} solved for "
                                    f"both {co} and {law.energy}",
                                "use states='energy'")
            phi = phi.xreplace({port_symbol(law.energy): x})
            inv = inv.xreplace({port_symbol(co): c})
        back[x] = inv
        forward.append(phi)
    new_rows = []
    for phi, x, r in zip(forward, x_list, rows):
        dphi = sympy.diff(phi, x)
        new_rows.append(_subs(dphi * r, back))
    youts = [_subs(y, back) for y in youts]
    return new_rows, youts, co_syms, names
