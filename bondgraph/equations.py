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

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import networkx as nx
import sympy

from .causality_result import CausalityResult
from .elements import element_type, is_known, law_error
from .errors import DerivationError
from .linsolve import _ONE, _ZERO, SingularSystem, _times, solve_linear
from .model import Bond, BondGraph, Element

__all__ = ["LinComb", "Definition", "CausalEquations", "LawContext", "causal_equations",
           "evaluate", "solve_linear", "SingularSystem", "lc_add", "lc_scale"]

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
    # the commonest coefficient is 1: its terms are a's own, no product to take
    terms = a.items() if c is _ONE else ((k, _times(c, v)) for k, v in a.items())
    for k, term in terms:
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


@dataclass(slots=True)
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


def _err(element: Element | None, message: str, hint: str | None = None) -> DerivationError:
    return law_error(element, message, hint)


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
    detectors = set(model.outputs)  # by type names: a category look-up per bond end was slow
    detector_bond = {b.name for b in model.bonds if b.tail in detectors or b.head in detectors}
    strokes = dict(causality.strokes.items())  # a Strokes too: its dict, in C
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

    def define(var: tuple, terms: dict, el: Element, derivative_of: tuple | None = None,
               zero_by_switch: bool = False) -> None:
        old = defs.get(var)
        new = Definition(terms, el.name, derivative_of, zero_by_switch)
        if old is None:
            defs[var] = new
            return
        if old.zero_by_switch and new.zero_by_switch and not old.terms and not terms:
            return
        what = "effort" if var[0] == "e" else "flow"
        raise _err(el, f"the {what} of bond {var[1]!r} is imposed by both {old.element!r} "
                       f"and {el.name!r}: the causality is inconsistent",
                   "run 'hybond lint' on the model to see the causal conflict")

    def stroke(b: Bond, el: Element) -> bool:
        """True when ``el`` receives the effort of ``b`` (stroke at ``el``)."""
        try:
            return strokes[b.name] == el.name
        except KeyError:
            raise _err(el, f"bond {b.name!r} ({b.tail} -> {b.head}) has no causal stroke "
                           f"in mode {causality.mode!r}",
                       "run 'hybond lint' to see why causality could not be assigned") from None

    ctx = LawContext(model, params, inputs, energy, input_index, state_index, derivative,
                     causality.mode, frozenset(off), detector_bond, defs, stroke, define,
                     strokes)
    by_element = model._bonds_by_element
    laws: dict[str, Callable] = {}
    for el in els.values():
        law = laws.get(el.type)
        if law is None:
            if not is_known(el.type):  # pragma: no cover - the loader rejects unknown types
                raise _err(el, f"unknown element type {el.type!r}")
            law = laws[el.type] = element_type(el.type).law
        if detector_bond:
            bonds = [b for b in by_element[el.name] if b.name not in detector_bond]
        else:
            bonds = list(by_element[el.name])  # a copy, as the filter made
        # The constitutive law of the element's type, for the causality it got.
        law(ctx, el, bonds)
    return CausalEquations(defs, list(causality.states), inputs, model.outputs,
                           list(causality.derivative))


@dataclass(frozen=True)
class LawContext:
    """What the law of an element (:attr:`ElementType.law`) needs besides the element.

    ``stroke(b, el)`` is True when ``el`` receives the effort of bond ``b``;
    ``define(var, terms, el, derivative_of=None, zero_by_switch=False)``
    records the definition of one variable (refusing a second one).
    ``strokes`` is what ``stroke`` reads, bond name -> the element that
    receives its effort (a bond without one is absent: ``stroke`` says so).
    """

    model: BondGraph
    params: set
    inputs: list[str]
    energy: bool
    input_index: dict[str, int]
    state_index: dict[str, int]
    derivative: set
    mode: str
    off: frozenset
    detector_bond: set
    defs: dict
    stroke: Callable[[Bond, Element], bool]
    define: Callable[..., None]
    strokes: Mapping[str, str] = field(default_factory=dict)

    def modulated_terms(self, el: Element) -> dict:
        """Linear combination of a modulated source's value over outputs and signals."""
        return _modulated_terms(self.model, el, self.params, self.inputs)


# ---------------------------------------------------------------------------
# evaluation in causal order


def evaluate(eqs: CausalEquations, wanted: Iterable[tuple], *, pool=None) -> dict[tuple, dict]:
    """Evaluate the variables ``wanted`` (and what they need) as combinations of terminals.

    ``pool`` (a :class:`~bondgraph.shared_elimination.SharedPool`) solves the
    large loops in shared form (see :func:`solve_linear`): a loop variable
    that nothing outside its loop reads then has no value in the result.

    Returns
    -------
    dict
        Variable key -> linear combination over terminal keys ``("x", k)``,
        ``("u", j)``, ``("dx", k)``, ``("du", j)``. A variable defined as a
        copy of another (``v = 1 * w``) shares ``w``'s combination (the same
        dict): read the combinations, do not change them in place.

    Raises
    ------
    DerivationError
        On a variable no element defines, a singular algebraic or signal
        loop, a loop through a storage element in derivative causality, or a
        second time derivative.
    """
    defs = eqs.defs
    wanted = list(wanted)
    # Each value is a function of its definition and of the values it reads:
    # any order that puts a variable after those gives the values of the
    # topological order below. A loop, an undefined variable or an error (a
    # second derivative) is left to that path, so that the same one is raised
    # first.
    values = _depth_first_values(defs, wanted)
    if values is not None:
        return values
    # The dependency graph as plain successor lists, nodes in first-seen order:
    # the same graph, walked in the same order, as the networkx DiGraph below
    # (which a large model's 10^5 variables made a third of the derivation).
    succ: dict[tuple, list] = {}
    indegree: dict[tuple, int] = {}
    stack = list(wanted)
    seen = set(stack)
    while stack:
        v = stack.pop()
        d = defs.get(v)
        if d is None:
            raise DerivationError(_undefined(v))
        if v not in succ:
            succ[v] = []
            indegree[v] = 0
        n_in = 0
        for k in d.terms:
            if k[0] in _TERMINALS:
                continue
            s = succ.get(k)
            if s is None:
                succ[k] = s = []
                indegree[k] = 0
            s.append(v)
            n_in += 1
            if k not in seen:
                seen.add(k)
                stack.append(k)
        indegree[v] += n_in
    # Most models have no loop: a plain topological order (networkx's: Kahn's
    # generations, each in node order) is much cheaper than the condensation.
    order = _topological_order(succ, indegree)
    if order is not None:
        values = {}
        for v in order:
            values[v] = _evaluate_one(defs[v], values)
        return values
    return _evaluate_with_loops(eqs, wanted, pool)


def _depth_first_values(defs: Mapping, wanted: list) -> dict | None:
    """The values of ``wanted`` and of those they read, by a depth-first walk.

    Each variable is evaluated when the walk finishes it (post-order: after
    those it reads), so no graph and no order list is built (the successor
    lists and Kahn's generations of the graph path cost a third of evaluating
    a large ladder). None on a loop, an undefined variable or a
    :class:`DerivationError` of an evaluation, which the graph path reports.
    """
    values: dict = {}
    terminals = _TERMINALS
    evaluate_one = _evaluate_one
    try:
        for w in wanted:
            if w in values:
                continue
            d = defs.get(w)
            if d is None:
                return None
            # What w reads is known already (a third of a ladder's variables):
            # evaluated here, without the walk's stack and set.
            for k in d.terms:
                if k not in values and k[0] not in terminals:
                    break
            else:
                values[w] = evaluate_one(d, values)
                continue
            stack = [w]
            open_: set = set()  # expanded, waiting for what they read
            while stack:
                v = stack[-1]
                if v in values:
                    stack.pop()
                    continue
                d = defs.get(v)
                if d is None:
                    return None
                pending = False
                for k in d.terms:
                    if k[0] not in terminals and k not in values:
                        if k in open_:
                            return None  # a loop
                        stack.append(k)
                        pending = True
                if pending:
                    open_.add(v)
                    continue
                values[v] = evaluate_one(d, values)
                open_.discard(v)
                stack.pop()
    except DerivationError:
        return None
    return values


def _topological_order(succ: Mapping, indegree: dict) -> list | None:
    """``networkx.topological_sort``'s order of the graph, or None if it has a cycle."""
    remaining = {v: d for v, d in indegree.items() if d > 0}
    zero = [v for v, d in indegree.items() if d == 0]
    order: list = []
    while zero:
        generation, zero = zero, []
        for v in generation:
            for child in succ[v]:
                left = remaining[child] - 1
                if left:
                    remaining[child] = left
                else:
                    zero.append(child)
                    del remaining[child]
        order += generation
    return None if remaining else order


def _evaluate_with_loops(eqs: CausalEquations, wanted: list, pool) -> dict[tuple, dict]:
    """:func:`evaluate` over the condensation of the dependency graph (loops solved alone)."""
    defs = eqs.defs
    g = nx.DiGraph()
    stack = list(wanted)
    seen = set(stack)
    while stack:
        v = stack.pop()
        d = defs[v]
        g.add_node(v)
        for k in d.terms:
            if k[0] in _TERMINALS:
                continue
            g.add_edge(k, v)
            if k not in seen:
                seen.add(k)
                stack.append(k)
    values: dict[tuple, dict] = {}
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
            read = [v for v in group if v[0] in ("xdot", "y")
                    or any(w not in inside for w in g.successors(v))]
            values.update(_solve_loop(eqs, group, values, read, pool))
    return values


def _undefined(v: tuple) -> str:
    kind = {"e": "effort of bond", "f": "flow of bond", "y": "output", "xdot": "state"}.get(v[0], v[0])
    return (f"the {kind} {v[1]!r} is not determined by the causality (no element computes it); "
            f"the causal assignment is incomplete")


def _evaluate_one(d: Definition, values: Mapping) -> dict:
    if d.derivative_of is not None:
        c = d.terms[d.derivative_of]
        return lc_scale(c, _time_derivative(values[d.derivative_of], d.element))
    terms = d.terms
    if len(terms) == 1:
        for k, c in terms.items():
            if c is _ONE and k[0] not in _TERMINALS:
                # A copy (a junction's common variable on another of its
                # bonds, most of a large model's variables): the same
                # combination, shared, not copied (evaluate's values are read only).
                return values[k]
    out: dict = {}
    for k, c in d.terms.items():
        if not out and k[0] not in _TERMINALS:
            # lc_add into nothing: every term is new (a junction's common
            # variable, most definitions, is one such term with c = 1)
            a = values[k]
            out = dict(a) if c is _ONE else {key: _times(c, v) for key, v in a.items()}
            continue
        if k[0] in _TERMINALS:
            # lc_add(out, {k: c}) without the one-entry dict
            old = out.get(k)
            if old is None:
                out[k] = c
            else:
                new = old + c
                if new == 0:
                    del out[k]
                else:
                    out[k] = new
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
                read: Iterable = (), pool=None) -> dict[tuple, dict]:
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
        return solve_linear(rows, group, read, pool=pool)
    except SingularSystem:
        kind = "signal loop" if is_signal else "algebraic loop"
        raise DerivationError(
            f"the {kind} through {', '.join(elements)} (bonds {', '.join(bonds)}) is singular: "
            f"its equations do not determine its variables (hint: check the signs and values of "
            f"the elements in the loop; a zero-resistance or parallel-source loop is not a model)"
        ) from None
