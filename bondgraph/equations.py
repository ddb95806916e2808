"""Causal equations of one mode, evaluated as sparse linear combinations.

Every bond variable (effort ``e``, flow ``f``) is defined by exactly one
element: the one the causality makes compute it. This module writes those
definitions (:func:`causal_equations`) and evaluates them in causal order
(:func:`evaluate`), so that each variable becomes an explicit linear
combination of the *terminals*: states ``x``, inputs ``u``, and the time
derivatives ``dx``, ``du`` that storage elements in derivative causality
bring in. :mod:`bondgraph.derive` turns the result into matrices.

Conventions
-----------
* Variables are keys ``("e", bond)``, ``("f", bond)``, ``("y", detector)``
  (outputs) and ``("dx", k)``-definitions ``("xdot", k)`` (state equations).
  Terminals are ``("x", k)``, ``("u", j)``, ``("dx", k)``, ``("du", j)``
  with ``k`` the state index and ``j`` the input index.
* A linear combination is a ``dict`` key -> sympy coefficient; absent keys
  are zero. Coefficients are never simplified globally; loop solutions are
  cancelled only when small (see :func:`solve_linear`).
* One-port sign: the element's port effort is the bond effort, its inward
  flow is ``+f`` for a bond ``j -> X`` and ``-f`` for ``X -> j``. Sources
  impose their value on the bond variable as it is oriented in the file.
* Detector bonds are activated (no power): they take no part in junction
  balances; a ``De`` reads the common effort of its 0-junction, a ``Df``
  the common flow of its 1-junction.
* An off switched 1-junction imposes zero flow on all its bonds, an off
  0-junction zero effort (whatever strokes the causality drew there).

Notes
-----
The variables and their dependencies form a directed graph (networkx);
its condensation is walked in topological order. A strongly connected
component of more than one variable is an algebraic loop (through R
elements) or a signal loop (through modulated sources): it is solved alone
(:func:`solve_linear`), exactly, by sparse elimination over unexpanded
expressions whose pivots are proved non-zero modulo a prime, with an exact
rational-function solve when that proof fails. The cost is linear in the size of the graph outside loops, which
is what makes large models fast: no global ``sympy.solve``, no large
expressions, and no reliance on sympy's cache (each coefficient is built
once; signs are applied as ``-v``, far cheaper in sympy than ``(-1) * v``).

References
----------
.. [1] D. Karnopp, D. Margolis, R. Rosenberg, *System Dynamics*, 5th ed.,
   Wiley, 2012, ch. 5 (causal equation formulation).
"""
from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field

import networkx as nx
import sympy

from .causality_result import CausalityResult
from .errors import DerivationError
from .linsolve import _MINUS_ONE, _ONE, _ZERO, SingularSystem, _times, solve_linear
from .model import Bond, BondGraph, Element

__all__ = ["LinComb", "Definition", "CausalEquations", "causal_equations", "evaluate",
           "solve_linear", "SingularSystem", "lc_add", "lc_scale"]

LinComb = dict
"""Sparse linear combination: key -> sympy coefficient."""

_TERMINALS = frozenset({"x", "u", "dx", "du"})


def lc_scale(c: sympy.Expr, a: Mapping) -> dict:
    """``c * a`` for a linear combination ``a``."""
    if c is _ONE:
        return dict(a)
    if c is _ZERO:
        return {}
    return {k: _times(c, v) for k, v in a.items()}


def lc_add(acc: dict, a: Mapping, c: sympy.Expr = _ONE) -> dict:
    """``acc += c * a`` in place (zeros dropped); returns ``acc``."""
    for k, v in a.items():
        term = _times(c, v)
        old = acc.get(k)
        if old is None:
            acc[k] = term
        else:
            new = old + term
            if new == 0:
                del acc[k]
            else:
                acc[k] = new
    return acc


@dataclass
class Definition:
    """How one variable is computed.

    Attributes
    ----------
    terms : dict
        ``var = sum(coef * key)`` over variables and terminals.
    element : str
        The element that writes this equation (for messages).
    derivative_of : tuple or None
        For storage elements in derivative causality: the variable is
        ``terms`` coefficient of ``derivative_of`` times its time derivative,
        i.e. ``var = c * d/dt(derivative_of)`` with ``c = terms[derivative_of]``.
    zero_by_switch : bool
        Imposed zero of an off switched junction.
    """

    terms: dict
    element: str
    derivative_of: tuple | None = None
    zero_by_switch: bool = False


@dataclass
class CausalEquations:
    """The definitions of one mode, ready for :func:`evaluate`.

    Attributes
    ----------
    defs : dict
        Variable key -> :class:`Definition`; includes ``("xdot", k)`` state
        equations and ``("y", name)`` outputs.
    states, inputs, outputs : list of str
        State elements (storage elements in integral causality), input names,
        detector names, in file order.
    derivative : list of str
        Storage elements in derivative causality.
    """

    defs: dict[tuple, Definition]
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    derivative: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------
# writing the equations


def _where(element: Element) -> str:
    loc = element.location
    return f"{loc}: " if loc.file or loc.line else ""


def _err(element: Element | None, message: str, hint: str | None = None) -> DerivationError:
    text = (_where(element) if element is not None else "") + message
    if hint:
        text += f" (hint: {hint})"
    return DerivationError(text)


def _element_value(model: BondGraph, el: Element, params: set) -> sympy.Expr:
    """The parameter expression of an R, C, I, TF or GY (checked)."""
    if el.value is None:
        raise _err(el, f"{el.type} element {el.name!r} has no value",
                   "give it a value or a parameter name")
    extra = el.value.free_symbols - params
    if extra:
        raise _err(el, f"the value of {el.type} element {el.name!r} reads "
                       f"{', '.join(sorted(map(str, extra)))}, which are not parameters; only "
                       f"modulated sources (MSe, MSf) may depend on outputs or signals",
                   "make the value a parameter expression")
    return el.value


def _nonzero(el: Element, value: sympy.Expr, role: str) -> sympy.Expr:
    if value.is_zero:
        raise _err(el, f"{el.type} element {el.name!r} has value 0, but its causality "
                       f"divides by it ({role})", "give it a non-zero value or change the model")
    return value


def _modulated_terms(model: BondGraph, el: Element, params: set, inputs: list[str]) -> dict:
    """Linear combination of a modulated source's value over outputs and signals."""
    detectors = {d.name for d in model.detectors}
    signal_index = {n: j for j, n in enumerate(inputs) if n in model.signals}
    expr = sympy.expand(el.value)
    terms: dict = {}
    read = sorted(expr.free_symbols - params, key=lambda s: s.name)
    for s in read:
        coef = expr.diff(s)
        if coef.free_symbols - params:
            raise _err(el, f"the value of {el.type} {el.name!r} is not linear in {s.name!r} "
                           f"({el.value}); hybond derives linear state spaces only",
                       "linearise the modulation law around an operating point")
        if s.name in detectors:
            terms[("y", s.name)] = coef
        elif s.name in signal_index:
            terms[("u", signal_index[s.name])] = coef
        else:
            raise _err(el, f"the value of {el.type} {el.name!r} reads {s.name!r}, "
                           f"which is neither a parameter, an output nor a signal")
    rest = expr.xreplace({s: 0 for s in read})
    if rest != 0:
        raise _err(el, f"the value of {el.type} {el.name!r} has a constant part {rest} besides "
                       f"its outputs and signals; a state space x' = Ax + Bu has no place for it",
                   "declare the constant as a signal (an input) and use it in the expression")
    return terms


def causal_equations(model: BondGraph, causality: CausalityResult,
                     states: str = "energy") -> CausalEquations:
    """Write the causal equations of one mode.

    Parameters
    ----------
    model : BondGraph
    causality : CausalityResult
        Strokes, states and derivative-causality elements of the mode (see
        :func:`bondgraph.assign_causality`). ``strokes[bond]`` is the element
        that *receives* the effort of ``bond``.
    states : {"energy", "coenergy"}
        ``energy``: ``p`` of I and ``q`` of C; ``coenergy``: flow of I and
        effort of C.

    Returns
    -------
    CausalEquations

    Raises
    ------
    DerivationError
        If the causality is incomplete or inconsistent with the element
        laws, or an element's law cannot be written (non-linear modulation,
        zero value where it divides).
    """
    if states not in ("energy", "coenergy"):
        raise DerivationError(f"states must be 'energy' or 'coenergy', not {states!r}")
    energy = states == "energy"
    params = {p.symbol for p in model.parameters.values()}
    off = set(causality.off)
    if causality.mode in model.modes:
        off |= model.off_junctions(causality.mode)
    inputs = model.inputs
    input_index = {n: j for j, n in enumerate(inputs)}
    state_index = {n: k for k, n in enumerate(causality.states)}
    derivative = set(causality.derivative)
    els = model.elements
    detector_bond = {b.name for b in model.bonds
                     if els[b.tail].is_detector or els[b.head].is_detector}
    strokes = dict(causality.strokes)
    # Off junctions impose their zero whatever the strokes say.
    for j in off:
        for b in model.bonds_of(j):
            if b.name in detector_bond:
                continue
            other = els[b.other(j)]
            if other.is_junction and other.name in off:
                continue
            strokes[b.name] = j if els[j].type == "1" else other.name

    defs: dict[tuple, Definition] = {}

    def define(var: tuple, terms: dict, el: Element, **kw) -> None:
        new = Definition(terms, el.name, **kw)
        old = defs.get(var)
        if old is not None:
            if old.zero_by_switch and new.zero_by_switch and not old.terms and not terms:
                return
            what = "effort" if var[0] == "e" else "flow"
            raise _err(el, f"the {what} of bond {var[1]!r} is imposed by both {old.element!r} "
                           f"and {el.name!r}: the causality is inconsistent",
                       "run 'hybond lint' on the model to see the causal conflict")
        defs[var] = new

    def stroke(b: Bond, el: Element) -> bool:
        """True when ``el`` receives the effort of ``b`` (stroke at ``el``)."""
        try:
            return strokes[b.name] == el.name
        except KeyError:
            raise _err(el, f"bond {b.name!r} ({b.tail} -> {b.head}) has no causal stroke "
                           f"in mode {causality.mode!r}",
                       "run 'hybond lint' to see why causality could not be assigned") from None

    ctx = _Context(params, inputs, energy, input_index, state_index, derivative, causality.mode)
    for el in els.values():
        t = el.type
        bonds = [b for b in model.bonds_of(el.name) if b.name not in detector_bond]
        if el.is_detector:
            _detector(model, el, off, strokes, detector_bond, defs)
            continue
        if el.is_junction:
            _junction(model, el, bonds, el.name in off, stroke, define)
            continue
        if t in ("TF", "GY"):
            _two_port(model, el, bonds, params, stroke, define)
            continue
        _one_port(model, el, bonds, ctx, stroke, define)
    return CausalEquations(defs, list(causality.states), inputs, model.outputs,
                           list(causality.derivative))


@dataclass(frozen=True)
class _Context:
    """What the element equations of one mode need to know besides the element."""

    params: set
    inputs: list[str]
    energy: bool
    input_index: dict[str, int]
    state_index: dict[str, int]
    derivative: set
    mode: str


def _one_port(model: BondGraph, el: Element, bonds: list[Bond], ctx: _Context, stroke,
              define) -> None:
    """Sources, R, and C/I in integral or derivative causality."""
    t = el.type
    params, inputs, energy = ctx.params, ctx.inputs, ctx.energy
    input_index, state_index, derivative, mode = (ctx.input_index, ctx.state_index,
                                                  ctx.derivative, ctx.mode)
    if len(bonds) != 1:
        raise _err(el, f"{t} element {el.name!r} must have exactly one bond, has {len(bonds)}")
    (b,) = bonds
    # One-port sign: inward flow is +f for j -> X, -f for X -> j.
    e, f, s = ("e", b.name), ("f", b.name), (_ONE if b.head == el.name else _MINUS_ONE)
    if el.is_source:
        flow_source = t in ("Sf", "MSf")
        imposes_effort = not stroke(b, el)
        if imposes_effort == flow_source:
            kind = "flow" if flow_source else "effort"
            raise _err(el, f"source {el.name!r} imposes {kind} but the causality of bond "
                           f"{b.name!r} disagrees (causal conflict)",
                       "run 'hybond lint' on the model")
        if model.is_modulated(el):
            terms = _modulated_terms(model, el, params, inputs)
        else:
            terms = {("u", input_index[el.name]): _ONE}
        define(f if flow_source else e, terms, el)
    elif t == "R":
        r = _element_value(model, el, params)
        if stroke(b, el):   # R receives effort: f = e / R, signed
            define(f, {e: _times(s, _ONE / _nonzero(el, r, "conductance causality f = e/R"))}, el)
        else:
            define(e, {f: _times(s, r)}, el)
    elif t in ("C", "I"):
        v = _element_value(model, el, params)
        cap = t == "C"
        if el.name in state_index:
            k = state_index[el.name]
            x, xdot = ("x", k), ("xdot", k)
            if cap:     # e = q / C, dq/dt = inward flow
                define(e, {x: _ONE / _nonzero(el, v, "e = q/C") if energy else _ONE}, el)
                define(xdot, {f: s if energy else _times(s, _ONE / _nonzero(el, v, "de/dt = f/C"))}, el)
            else:       # f_in = p / I, dp/dt = e
                define(f, {x: _times(s, _ONE / _nonzero(el, v, "f = p/I")) if energy else s}, el)
                define(xdot, {e: _ONE if energy else _ONE / _nonzero(el, v, "df/dt = e/I")}, el)
        elif el.name in derivative:
            # Derivative causality: the imposed co-energy variable fixes the
            # energy variable, whose derivative is the element's output.
            if cap:     # q = C e  ->  f_in = C de/dt
                define(f, {e: _times(s, v)}, el, derivative_of=e)
            else:       # p = I f_in  ->  e = I d(f_in)/dt
                define(e, {f: _times(s, v)}, el, derivative_of=f)
        else:
            raise _err(el, f"storage element {el.name!r} is neither a state nor in "
                           f"derivative causality in mode {mode!r}",
                       "run 'hybond lint' to see the causality problem")
    else:  # pragma: no cover - the loader rejects unknown types
        raise _err(el, f"unknown element type {t!r}")


def _junction(model: BondGraph, el: Element, bonds: list[Bond], is_off: bool, stroke, define) -> None:
    effort_junction = el.type == "0"
    if not bonds:
        raise _err(el, f"junction {el.name!r} has no power bond")
    if is_off:
        for b in bonds:
            define(("e" if effort_junction else "f", b.name), {}, el, zero_by_switch=True)
        return
    # 0-junction: the one bond that imposes the common effort has its stroke
    # at the junction; 1-junction: the one that imposes the common flow has it
    # at the other end.
    strong = [b for b in bonds if stroke(b, el) == effort_junction]
    if len(strong) != 1:
        what = "effort" if effort_junction else "flow"
        names = ", ".join(b.name for b in strong) or "none"
        raise _err(el, f"{el.type}-junction {el.name!r} must have exactly one bond imposing its "
                       f"common {what}; bonds imposing it: {names} (causal conflict)",
                   "run 'hybond lint' on the model")
    (s,) = strong
    common, balance = ("e", "f") if effort_junction else ("f", "e")
    sgn = {b.name: (_ONE if b.head == el.name else _MINUS_ONE) for b in bonds}
    for b in bonds:
        if b is not s:
            define((common, b.name), {(common, s.name): _ONE}, el)
    # sum(sgn * var) = 0 solved for the strong bond's variable.
    k = -sgn[s.name]
    define((balance, s.name), {(balance, b.name): _times(k, sgn[b.name])
                               for b in bonds if b is not s}, el)


def _two_port(model: BondGraph, el: Element, bonds: list[Bond], params: set, stroke, define) -> None:
    ins = [b for b in bonds if b.head == el.name]
    outs = [b for b in bonds if b.tail == el.name]
    if len(ins) != 1 or len(outs) != 1:
        raise _err(el, f"{el.type} {el.name!r} needs one bond in and one bond out, has "
                       f"{len(ins)} in and {len(outs)} out", "orient its bonds j -> TF -> j")
    (bi,), (bo,) = ins, outs
    m = _element_value(model, el, params)
    ei, fi, eo, fo = ("e", bi.name), ("f", bi.name), ("e", bo.name), ("f", bo.name)
    si, so = stroke(bi, el), stroke(bo, el)
    if el.type == "TF":     # e_in = m e_out, f_out = m f_in
        if si and not so:
            inv = _ONE / _nonzero(el, m, "e_out = e_in/m")
            define(eo, {ei: inv}, el)
            define(fi, {fo: inv}, el)
        elif so and not si:
            define(ei, {eo: m}, el)
            define(fo, {fi: m}, el)
        else:
            raise _err(el, f"TF {el.name!r} must pass the effort through (one stroke at it, one "
                           f"away), the causality has {'both' if si else 'no'} strokes at it",
                       "run 'hybond lint' on the model")
    else:                   # GY: e_in = r f_out, e_out = r f_in
        if si and so:
            inv = _ONE / _nonzero(el, m, "f = e/r")
            define(fi, {eo: inv}, el)
            define(fo, {ei: inv}, el)
        elif not si and not so:
            define(ei, {fo: m}, el)
            define(eo, {fi: m}, el)
        else:
            raise _err(el, f"GY {el.name!r} must receive or impose both efforts; the causality "
                           f"mixes them", "run 'hybond lint' on the model")


def _detector(model: BondGraph, el: Element, off: Collection, strokes: Mapping,
              detector_bond: set, defs: dict) -> None:
    bonds = model.bonds_of(el.name)
    if len(bonds) != 1:
        raise _err(el, f"detector {el.name!r} must have exactly one bond, has {len(bonds)}")
    j = model.elements[bonds[0].other(el.name)]
    want = "0" if el.type == "De" else "1"
    if j.type != want:
        what = "effort" if el.type == "De" else "flow"
        raise _err(el, f"{el.type} {el.name!r} is attached to {j.label}; it must sit on a "
                       f"{want}-junction, whose {what} is common to all its bonds",
                   f"attach it to a {want}-junction")
    y = ("y", el.name)
    if j.name in off:
        defs[y] = Definition({}, el.name)
        return
    common = "e" if want == "0" else "f"
    power = [b for b in model.bonds_of(j.name) if b.name not in detector_bond]
    if not power:
        raise _err(el, f"detector {el.name!r} sits on junction {j.name!r}, which has no power bond")
    # Any power bond of the junction carries the common variable; the first
    # keeps the dependency chain short.
    defs[y] = Definition({(common, power[0].name): _ONE}, el.name)


# ---------------------------------------------------------------------------
# evaluation in causal order


def evaluate(eqs: CausalEquations, wanted: Iterable[tuple]) -> dict[tuple, dict]:
    """Evaluate the variables ``wanted`` (and what they need) as combinations of terminals.

    Returns
    -------
    dict
        Variable key -> linear combination over terminal keys ``("x", k)``,
        ``("u", j)``, ``("dx", k)``, ``("du", j)``.

    Raises
    ------
    DerivationError
        On a variable no element defines, a singular algebraic or signal
        loop, a loop through a storage element in derivative causality, or a
        second time derivative.
    """
    defs = eqs.defs
    g = nx.DiGraph()
    stack = list(wanted)
    seen = set(stack)
    while stack:
        v = stack.pop()
        d = defs.get(v)
        if d is None:
            raise DerivationError(_undefined(v))
        g.add_node(v)
        for k in d.terms:
            if k[0] in _TERMINALS:
                continue
            g.add_edge(k, v)
            if k not in seen:
                seen.add(k)
                stack.append(k)
    values: dict[tuple, dict] = {}
    try:
        # Most models have no loop: a plain topological order is much cheaper
        # than the condensation.
        order = list(nx.topological_sort(g))
    except nx.NetworkXUnfeasible:
        order = None
    if order is not None:
        for v in order:
            values[v] = _evaluate_one(defs[v], values)
        return values
    cond = nx.condensation(g)
    members = cond.graph["mapping"]
    groups: dict[int, list] = {}
    for v, c in members.items():
        groups.setdefault(c, []).append(v)
    for c in nx.topological_sort(cond):
        group = groups[c]
        if len(group) == 1 and not g.has_edge(group[0], group[0]):
            v = group[0]
            values[v] = _evaluate_one(defs[v], values)
        else:
            inside = set(group)
            read = [v for v in group if any(w not in inside for w in g.successors(v))]
            values.update(_solve_loop(eqs, group, values, read))
    return values


def _undefined(v: tuple) -> str:
    kind = {"e": "effort of bond", "f": "flow of bond", "y": "output", "xdot": "state"}.get(v[0], v[0])
    return (f"the {kind} {v[1]!r} is not determined by the causality (no element computes it); "
            f"the causal assignment is incomplete")


def _evaluate_one(d: Definition, values: Mapping) -> dict:
    if d.derivative_of is not None:
        c = d.terms[d.derivative_of]
        return lc_scale(c, _time_derivative(values[d.derivative_of], d.element))
    out: dict = {}
    for k, c in d.terms.items():
        if k[0] in _TERMINALS:
            lc_add(out, {k: c})
        else:
            lc_add(out, values[k], c)
    return out


def _time_derivative(a: Mapping, element: str) -> dict:
    out = {}
    for (kind, i), c in a.items():
        if kind in ("dx", "du"):
            raise DerivationError(
                f"storage element {element!r} in derivative causality would need a second time "
                f"derivative (it is driven by another element in derivative causality); hybond "
                f"cannot reduce this model to x' = Ax + Bu")
        out[("d" + kind, i)] = c
    return out


def _solve_loop(eqs: CausalEquations, group: list, values: Mapping,
                read: Iterable = ()) -> dict[tuple, dict]:
    """Solve the linear equations of one strongly connected set of variables.

    ``read`` are the loop variables that variables outside the loop read:
    they get compact expressions (see :func:`solve_linear`).
    """
    defs = eqs.defs
    inside = set(group)
    elements = sorted({defs[v].element for v in group})
    bonds = sorted({v[1] for v in group if v[0] in ("e", "f")})
    for v in group:
        if defs[v].derivative_of is not None:
            raise DerivationError(
                f"a causal loop runs through {defs[v].element!r}, a storage element in "
                f"derivative causality (loop elements: {', '.join(elements)}); hybond cannot "
                f"reduce it", )
    is_signal = any(v[0] == "y" for v in group)
    # v = sum(M_vw w, w in loop) + rest_v(terminals)
    rows: dict[tuple, dict] = {}
    for v in group:
        row: dict = {}
        for k, c in defs[v].terms.items():
            if k in inside:
                lc_add(row, {k: c})
            elif k[0] in _TERMINALS:
                lc_add(row, {k: c})
            else:
                lc_add(row, values[k], c)
        rows[v] = row
    try:
        return solve_linear(rows, group, read)
    except SingularSystem:
        kind = "signal loop" if is_signal else "algebraic loop"
        raise DerivationError(
            f"the {kind} through {', '.join(elements)} (bonds {', '.join(bonds)}) is singular: "
            f"its equations do not determine its variables (hint: check the signs and values of "
            f"the elements in the loop; a zero-resistance or parallel-source loop is not a model)"
        ) from None
