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

import heapq
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import networkx as nx
import sympy
from sympy.polys.matrices import DomainMatrix
from sympy.polys.matrices.exceptions import DMNonInvertibleMatrixError

from .causality_result import CausalityResult
from .errors import DerivationError
from .model import Bond, BondGraph, Element

__all__ = ["LinComb", "Definition", "CausalEquations", "causal_equations", "evaluate",
           "solve_linear", "SingularSystem", "lc_add", "lc_scale"]

LinComb = dict
"""Sparse linear combination: key -> sympy coefficient."""

_ZERO, _ONE, _MINUS_ONE = sympy.S.Zero, sympy.S.One, sympy.S.NegativeOne
_TERMINALS = frozenset({"x", "u", "dx", "du"})


def _times(c: sympy.Expr, v: sympy.Expr) -> sympy.Expr:
    """``c * v``, with the signs of bond-graph coefficients taken cheaply.

    ``-v`` costs a few microseconds where sympy's general ``(-1) * v`` costs
    over a hundred: most coefficients of a causal pass are plus or minus one.
    """
    if c is _ONE:
        return v
    if c is _MINUS_ONE:
        return -v
    if v is _ONE:
        return c
    if v is _MINUS_ONE:
        return -c
    return c * v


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


def _detector(model: BondGraph, el: Element, off: frozenset, strokes: Mapping,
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


class SingularSystem(ArithmeticError):
    """The linear system of a loop does not determine its unknowns."""


def solve_linear(rows: dict, unknowns: list, targets: Iterable = ()) -> dict:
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
    try:
        sol = _nested_solve(entries, n, [index[t] for t in targets])
    except _Undecided:
        sol = _exact_solve(entries, n, len(others))
    result: dict = {v: {} for v in unknowns}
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


def _nested_solve(entries: dict[int, dict], n: int, targets: Iterable[int] = ()) -> dict[int, dict]:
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
    shadow = _Shadow()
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
