"""Sequential Causality Assignment Procedure (SCAP) on one mode of a bond graph.

Conventions
-----------
* Causal stroke at the end of the element that *receives* the effort
  (:mod:`bondgraph.causality_result`). ``Se -> 1``: stroke at the ``1``; a C in
  integral causality imposes effort (stroke at the junction end); an I in
  integral causality receives effort (stroke at the I end).
* Junctions: exactly one *strong* bond each. At a 0-junction the strong bond
  imposes the common effort on it (its stroke is at the junction); at a
  1-junction the strong bond imposes the common flow (its stroke is at the far
  end, every other stroke is at the junction).
* TF passes causality through (exactly one of its two bonds has its stroke at
  the TF); GY reverses it (both strokes at the GY, or neither).
* An off switched junction is a zero source on each of its bonds: an off
  1-junction imposes zero flow (every stroke at the junction), an off
  0-junction zero effort (no stroke at the junction).
* Detector bonds are activated: they take no part in SCAP. A De receives the
  junction's effort (stroke at the De), a Df receives its flow (stroke at the
  junction end).

Notes
-----
The procedure of Karnopp, Margolis & Rosenberg, run as unit propagation over a
work list so that it takes time linear in the number of bonds:

1. assign the fixed causality of every source and of every off junction,
   carried through any TF/GY chain it feeds, then propagate the junction, TF
   and GY constraints (so two sources meeting at a junction, even through
   two-ports, are reported there, naming the chain);
2. for each storage element in file order still open, assign integral
   causality and propagate;
3. for each R still open, choose resistance causality (the R receives flow),
   propagate, and remember the choice;
4. for each bond still open, choose arbitrarily, propagate, remember.

Each element keeps how many of its bonds have their stroke at it and away from
it, so visiting an element is O(1) unless it forces its open bonds, which it
does at most once. Constraint violations are read from these counts at the end
(:func:`_check`), and arbitrary choices lead to the algebraic loops found by
:mod:`bondgraph.causal_paths`. A violated constraint does not stop the
propagation, so every bond still gets a stroke and a drawing can show the
conflict. On tree-structured junction graphs the procedure is complete and
keeps the most storage elements in integral causality (checked against an
exhaustive search in ``tests/test_scap_properties.py``); with loops in the
junction structure an arbitrary choice in step 4 may report a conflict that
another choice would avoid, as in every SCAP.

References
----------
D. C. Karnopp, D. L. Margolis, R. C. Rosenberg, *System Dynamics: Modeling,
Simulation, and Control of Mechatronic Systems*, 5th ed., Wiley, 2012, ch. 5.

W. Borutzky, *Bond Graph Methodology*, Springer, 2010, ch. 2 and 6.
"""
from __future__ import annotations

import gc
from collections import deque
from collections.abc import Iterator
from itertools import compress
from operator import and_, attrgetter, eq, gt, itemgetter

from .causal_paths import CausalGraph
from .causality_result import AlgebraicLoop, CausalityResult, Diagnostic, Strokes
from .elements import element_type
from .errors import Location
from .model import ELEMENT_FIELD, BondGraph

__all__ = ["assign_causality", "CODES"]

#: Stable diagnostic codes -> (severity, title). Documented in docs/lint-codes.md.
CODES: dict[str, tuple[str, str]] = {
    "C101": ("error", "effort conflict at a 0-junction"),
    "C102": ("error", "flow conflict at a 1-junction"),
    "C103": ("error", "under-determined 0-junction (nothing sets its effort)"),
    "C104": ("error", "under-determined 1-junction (nothing sets its flow)"),
    "C105": ("error", "causal conflict at a TF or GY"),
    "C106": ("error", "source forced into the wrong causality"),
    "C107": ("error", "source shorted by a switched junction that is off"),
    "C108": ("error", "element with a wrong number of bonds"),
    "C201": ("warning", "storage element in derivative causality"),
    "C202": ("warning", "algebraic loop"),
    # not a causality finding: bondgraph.plausibility checks it for the lint
    "C203": ("warning", "negative R, or non-positive C or I"),
    "C301": ("error", "constitutive law cannot be solved for the causality assigned"),
}

# Constraint kinds of an element over its (non-detector) bonds, from the
# causality rule of its type (bondgraph.elements).
_FREE, _ONE_AT, _ONE_AWAY, _EQUAL, _ALL_AT, _ALL_AWAY = range(6)
# Element fields by position (Element is a tuple of its fields: C-level reads,
# without the property call per element).
_TYPE, _LAW = ELEMENT_FIELD["type"], ELEMENT_FIELD["law"]
_NAME, _STORAGE = attrgetter("name"), attrgetter("storage")
_FIRST = itemgetter(0)
#: Rules whose elements propagate (the others are free or fixed by step 1).
_ACTIVE = {_FREE: False, _ONE_AT: True, _ONE_AWAY: True, _EQUAL: True, _ALL_AT: False,
           _ALL_AWAY: False}
_FIXED = {_FREE: False, _ONE_AT: False, _ONE_AWAY: False, _EQUAL: False, _ALL_AT: True,
          _ALL_AWAY: True}
_RULE = {"free": _FREE, "one_at": _ONE_AT, "one_away": _ONE_AWAY, "equal": _EQUAL,
         "all_at": _ALL_AT, "all_away": _ALL_AWAY}


class _Scap:
    """The mutable state of one assignment, over integer element/bond indices."""

    def resistor_order(self) -> list[int]:
        """Resistors in the order step (3) gives them their preferred causality.

        Those whose law cannot be solved for the other causality go first: when
        the graph leaves one choice to two resistors (two R on a junction fed
        by a source), the one that has no inverse keeps the causality its law
        is written for and the invertible one takes the other, so that C301 is
        avoided wherever the graph allows. Model order otherwise.

        Only resistors with a bond still open when step (3) starts are listed:
        strokes are never taken back, so a resistor closed by then is a no-op
        wherever the order puts it, and its law need not be inverted (sympy's
        ``solve`` of a law with no closed-form inverse took a second).
        """
        resistance = {t: element_type(t).preferred == "resistance" for t in set(self.types)}
        res = list(compress(range(len(self.types)), map(resistance.__getitem__, self.types)))
        if not self.has_law:
            return res
        els = list(self.model.elements.values())
        if not any(els[n].law is not None for n in res):
            return res
        st, inc = self.st, self.inc
        res = [n for n in res if any(st[b] < 0 for b in inc[n])]
        from .laws import solve_law   # sympy: only models with laws pay for it

        def stuck(n: int) -> bool:
            law = els[n].law
            return law is not None and solve_law(law, "e" if law.output == "f" else "f") is None
        return sorted(res, key=lambda n: not stuck(n))

    def __init__(self, model: BondGraph, off: frozenset[str]):
        self.model = model
        self.names = list(model.elements)
        # Per-element arrays built by map() over per-type tables: on 10^6
        # elements the Python-level comprehensions were a third of SCAP.
        self.tail, self.head = model._element_ends()
        els = list(model.elements.values())
        types = list(map(_TYPE, els))
        self.types = types
        specs = {t: element_type(t) for t in set(types)}
        self.spec = list(map(specs.__getitem__, types))
        # Per element: 1 one-port, 2 two-port, 3 junction, 0 anything else.
        port_of = {t: {"one": 1, "in_out": 2, "many": 3}.get(sp.ports, 0)
                   for t, sp in specs.items()}
        self.port = list(map(port_of.__getitem__, types))
        # The preferred stroke: the type's, or the one a resistor's law is
        # written for ('f = ...': conductance causality, stroke at the R), so
        # that the law need not be inverted where the graph leaves the choice.
        pref_of = {t: sp.preferred_at for t, sp in specs.items()}
        self.pref_at = list(map(pref_of.__getitem__, types))
        self.has_law = any(map(_LAW, els))
        if self.has_law:
            for i, law in enumerate(map(_LAW, els)):
                if law is not None and self.spec[i].storage is None:
                    self.pref_at[i] = law.output == "f"
        nb = len(model.bonds)
        det_of = {t: sp.ports == "detector" for t, sp in specs.items()}
        if True in det_of.values():
            is_det = list(map(det_of.__getitem__, types))
            self.detector = [is_det[t] or is_det[h] for t, h in zip(self.tail, self.head)]
        else:
            is_det, self.detector = [False] * len(els), [False] * nb
        self.is_det = is_det
        inc: list[list[int]] = [[] for _ in self.names]
        self.inc = inc
        if True in self.detector or any(map(eq, self.tail, self.head)):
            for b, (t, h, d) in enumerate(zip(self.tail, self.head, self.detector)):
                if d or t == h:
                    continue
                inc[t].append(b)
                inc[h].append(b)
        else:
            # The same lists built in C (map over list.append), tails then
            # heads, then each list sorted back into bond order: the Python
            # loop was a third of building the arrays on 10^6 bonds.
            bonds = list(range(nb))  # one int object per bond, shared by both ends
            deque(map(list.append, map(inc.__getitem__, self.tail), bonds), 0)
            deque(map(list.append, map(inc.__getitem__, self.head), bonds), 0)
            deque(map(list.sort, inc), 0)
        self.off = [False] * len(self.names)
        rule_of = {t: _RULE[sp.causality] for t, sp in specs.items()}
        rule = list(map(rule_of.__getitem__, types))
        index = dict(zip(self.names, range(len(self.names)))) if off else {}
        for name in off:
            i = index.get(name, -1)
            oc = self.spec[i].off_causality if i >= 0 else None
            if oc is not None:
                self.off[i] = True
                rule[i] = _RULE[oc]
        self.rule = rule
        self.active = list(map(_ACTIVE.__getitem__, rule))
        self.st = [-1] * nb          # element index at the stroke end, -1 open
        self.n_at = [0] * len(self.names)
        self.n_away = [0] * len(self.names)
        self.work: list[int] = []
        self.arbitrary: list[int] = []   # bonds whose causality was chosen (steps 3, 4)

    def other(self, b: int, n: int) -> int:
        return self.head[b] if self.tail[b] == n else self.tail[b]

    def assign(self, b: int, at: int) -> None:
        """Put the stroke of open bond ``b`` at element ``at``."""
        self.st[b] = at
        away = self.other(b, at)
        self.n_at[at] += 1
        self.n_away[away] += 1
        # Only constrained elements propagate; propagate() skips the others,
        # so leaving them off the stack changes nothing but the time.
        if self.active[at]:
            self.work.append(at)
        if self.active[away]:
            self.work.append(away)

    def through_two_ports(self, b: int, n: int) -> None:
        """Carry the causality of fixed bond ``b`` (from ``n``) through a TF/GY chain.

        Done before any junction propagates, so that a source reaching a
        junction through two-ports meets the other sources *at the junction*,
        where the conflict is reported, rather than inside the chain.
        """
        st, inc, port, rule = self.st, self.inc, self.port, self.rule
        x = self.other(b, n)
        while port[x] == 2 and len(inc[x]) == 2:
            nxt = inc[x][1] if inc[x][0] == b else inc[x][0]
            if st[nxt] >= 0 or nxt == b:
                return
            into = st[b] == x
            at_x = (not into) if rule[x] == _ONE_AT else into
            self.assign(nxt, x if at_x else self.other(nxt, x))
            b, x = nxt, self.other(nxt, x)

    def propagate(self, storage: Iterator[int] | None = None) -> None:
        """Propagate the strokes on the work list until it is empty.

        With ``storage`` (step 2), each time it is empty the next storage
        element of ``storage`` whose bond is still open gets its preferred
        (integral) causality, until ``storage`` is exhausted: the same work as
        assigning them one at a time and propagating after each, without a
        call per storage element (a third of SCAP on a 10^6-bond ladder).
        """
        # assign() and other() written out: this loop is most of SCAP's time
        # on a large model, and the calls were half of it. Same order of
        # work as assign() (stroke end first, then the other end). Only
        # constrained elements (_ONE_AT, _ONE_AWAY, _EQUAL) are ever pushed.
        work, inc, st, rule = self.work, self.inc, self.st, self.rule
        tail, head = self.tail, self.head
        n_at, n_away, active = self.n_at, self.n_away, self.active
        push, pop = work.append, work.pop
        spec = self.spec
        while True:
            if not work:
                if storage is None:
                    return
                for n in storage:
                    bonds = inc[n]
                    if len(bonds) != 1:
                        continue
                    b = bonds[0]
                    if st[b] >= 0:
                        continue
                    o = head[b] if tail[b] == n else tail[b]
                    at, away = (n, o) if spec[n].preferred_at else (o, n)
                    st[b] = at
                    n_at[at] += 1
                    n_away[away] += 1
                    if active[at]:
                        push(at)
                    if active[away]:
                        push(away)
                    if work:
                        break
                else:
                    return
            n = pop()
            r = rule[n]
            bonds = inc[n]
            k = len(bonds)
            n_open = k - n_at[n] - n_away[n]
            if n_open == 0:
                continue
            if r == _EQUAL:
                if k == 2 and n_open == 1:
                    b = bonds[0] if st[bonds[0]] < 0 else bonds[1]
                    o = head[b] if tail[b] == n else tail[b]
                    at, away = (n, o) if n_at[n] else (o, n)
                    st[b] = at
                    n_at[at] += 1
                    n_away[away] += 1
                    if active[at]:
                        push(at)
                    if active[away]:
                        push(away)
                continue
            # Exactly one bond with the literal: "at n" (0-junction, TF) or
            # "away from n" (1-junction).
            lit = n_at[n] if r == _ONE_AT else n_away[n]
            if lit >= 1:
                # every open bond takes the other causality
                for b in bonds:
                    if st[b] < 0:
                        o = head[b] if tail[b] == n else tail[b]
                        at, away = (o, n) if r == _ONE_AT else (n, o)
                        st[b] = at
                        n_at[at] += 1
                        n_away[away] += 1
                        if active[at]:
                            push(at)
                        if active[away]:
                            push(away)
            elif n_open == 1:
                for b in bonds:
                    if st[b] < 0:
                        o = head[b] if tail[b] == n else tail[b]
                        at, away = (n, o) if r == _ONE_AT else (o, n)
                        st[b] = at
                        n_at[at] += 1
                        n_away[away] += 1
                        if active[at]:
                            push(at)
                        if active[away]:
                            push(away)
                        break

    def run(self) -> None:
        inc, st = self.inc, self.st
        # Every constrained element is visited once even if none of its bonds
        # is ever assigned from outside (a 0-junction with a lone I).
        every = range(len(self.rule))
        self.work.extend(compress(every, self.active))
        # (1) sources and off junctions, all before propagating, so that two
        # sources fighting over a junction both show up at that junction.
        for n in compress(every, map(_FIXED.__getitem__, self.rule)):
            r = self.rule[n]
            for b in inc[n]:
                if st[b] < 0:
                    self.assign(b, n if r == _ALL_AT else self.other(b, n))
                    self.through_two_ports(b, n)
        self.propagate()
        # (2) storage, preferred integral causality, one at a time, each
        # propagated before the next (propagate() takes them in turn).
        integral_of = {t: element_type(t).preferred == "integral" for t in set(self.types)}
        self.propagate(compress(every, map(integral_of.__getitem__, self.types)))
        # (3) resistors left open: resistance causality (e = R f), or the one
        # their law is written for.
        for n in self.resistor_order():
            for b in inc[n]:
                if st[b] < 0:
                    self.assign(b, n if self.pref_at[n] else self.other(b, n))
                    self.arbitrary.append(b)
                    self.propagate()
        # (4) whatever is left (loops of the junction structure).
        # Candidates listed once (a stroke is never taken back), checked again
        # at their turn.
        for b in list(compress(range(len(st)), map((-1).__eq__, st))):
            if st[b] < 0 and not self.detector[b] and self.tail[b] != self.head[b]:
                self.assign(b, self.head[b])
                self.arbitrary.append(b)
                self.propagate()


def assign_causality(model: BondGraph, mode: str | None = None) -> CausalityResult:
    """Assign causality to every bond of ``model`` in ``mode`` (SCAP).

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
        Mode name; default the automaton's initial mode, or the first mode.

    Returns
    -------
    CausalityResult
        Strokes of every bond (detector bonds included), integral and
        derivative storage elements in file order, algebraic loops and
        diagnostics (codes in :data:`CODES`, ``mode`` left None: the result
        carries its mode, :mod:`bondgraph.lint` labels merged findings).

    Raises
    ------
    ModelError
        If ``mode`` is not a mode of the model.

    Notes
    -----
    Never raises on a causally wrong model: conflicts are diagnostics, and the
    bonds involved still get a stroke (the first one propagated), so a drawing
    can show them. Runs in time linear in the number of bonds, plus the
    dependency search of each storage element in derivative causality.

    Examples
    --------
    >>> from bondgraph import BondGraph, Element
    >>> from bondgraph.model import make_bonds
    >>> m = BondGraph("rc", [Element("U", "Se"), Element("j", "1"), Element("R1", "R"),
    ...                     Element("j0", "0"), Element("C1", "C")],
    ...               make_bonds([("U", "j"), ("j", "R1"), ("j", "j0"), ("j0", "C1")]))
    >>> r = assign_causality(m)
    >>> r.states, r.strokes["b1"], r.strokes["b4"]
    (['C1'], 'j', 'j0')
    """
    name = model.resolve_mode(mode)
    off = model.off_junctions(name)
    # The work allocates many small lists; with a large model alive (sympy
    # values), each generational collection they trigger walks all of it and
    # costs more than SCAP itself. Nothing here creates reference cycles.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _assign(model, name, off)
    finally:
        if enabled:
            gc.enable()


def _assign(model: BondGraph, name: str, off: frozenset[str]) -> CausalityResult:
    s = _Scap(model, off)
    s.run()
    names = s.names
    strokes = _strokes(model, s)
    states: list[int] = []
    derivative: list[int] = []
    spec, inc, st = s.spec, s.inc, s.st
    storage = list(compress(range(len(spec)), map(_STORAGE, spec)))
    if storage:
        # Per storage element with one bond whose stroke is set: integral when
        # (stroke at it) == its type's integral_at. In C-level passes over the
        # per-type flag (the loop was ~0.5 s on 10^6 elements).
        integral_at = {t: element_type(t).storage.integral_at  # type: ignore[union-attr]
                       for t in set(map(s.types.__getitem__, storage))}
        first = map(_FIRST, map(inc.__getitem__, storage))
        one = list(map((1).__eq__, map(len, map(inc.__getitem__, storage))))
        if False in one:
            at = [st[inc[n][0]] if k else -2 for n, k in zip(storage, one)]
        else:
            at = list(map(st.__getitem__, first))
        want = map(integral_at.__getitem__, map(s.types.__getitem__, storage))
        integral = list(map(eq, map(eq, at, storage), want))
        closed = list(map((-1).__lt__, at))
        states = list(compress(storage, map(and_, closed, integral)))
        if False in integral:  # closed and not integral: gt on bools
            derivative = list(compress(storage, map(gt, closed, integral)))
    diagnostics = _check(s)
    if s.has_law:
        from .laws import law_diagnostics
        diagnostics += law_diagnostics(model, strokes, [names[n] for n in states],
                                       [names[n] for n in derivative], name)
    loops: list[AlgebraicLoop] = []
    if s.arbitrary or derivative:
        graph = CausalGraph(s.inc, s.st, s.types, s.off, s.tail, s.head)
        if s.arbitrary:
            for rs, bs in graph.algebraic_loops():
                loop = AlgebraicLoop(tuple(names[n] for n in rs),
                                     tuple(model.bonds[b].name for b in bs))
                loops.append(loop)
                diagnostics.append(_loop_diagnostic(s, loop, rs, bs))
        for n in derivative:
            deps = graph.dependencies(s.inc[n][0], n)
            diagnostics.append(_derivative_diagnostic(s, n, deps))
    return CausalityResult(mode=name, strokes=strokes, states=list(map(names.__getitem__, states)),
                           derivative=[names[n] for n in derivative],
                           algebraic_loops=loops, diagnostics=diagnostics, off=off)


def _strokes(model: BondGraph, s: _Scap) -> Strokes:
    """The strokes by name, as a :class:`Strokes` built from positions on first read.

    The dict it builds: every bond with its stroke set, in bond order, then
    the detector bonds (theirs are set here, not by the propagation).
    """
    det = _detector_strokes(model, s)
    bonds, names, st = list(model.bonds), s.names, s.st
    if min(st, default=0) >= 0:  # every bond has its stroke (so no detector bonds)
        def make() -> dict[str, str]:
            return dict(zip(map(_NAME, bonds), map(names.__getitem__, st)))
        return Strokes(make, len(st))

    def make_some() -> dict[str, str]:
        out = {bond.name: names[at] for bond, at in zip(bonds, st) if at >= 0}
        out.update(det)
        return out
    return Strokes(make_some, len(st) - st.count(-1) + len(det))


def _detector_strokes(model: BondGraph, s: _Scap) -> dict[str, str]:
    strokes: dict[str, str] = {}
    if True not in s.detector:
        return strokes
    for b, bond in enumerate(model.bonds):
        if not s.detector[b]:
            continue
        t, h = s.tail[b], s.head[b]
        det = h if s.is_det[h] else t
        other = t if det == h else h
        # A De receives (reads) effort; a Df reads flow, so its far end
        # receives the (zero) effort of the activated bond.
        strokes[bond.name] = s.names[det] if s.spec[det].detector_at else s.names[other]
    return strokes


# -- diagnostics ----------------------------------------------------------
def _label(s: _Scap, n: int) -> str:
    e = s.model.elements[s.names[n]]
    if e.is_junction:
        return f"{'off ' if s.off[n] else ''}{e.type}-junction {e.name}"
    return e.label


def _loc(s: _Scap, n: int) -> Location:
    return s.model.elements[s.names[n]].location


def _diag(s: _Scap, code: str, message: str, elements: list[int], bonds: list[int],
          hint: str) -> Diagnostic:
    names = []
    for n in elements:
        if s.names[n] not in names:
            names.append(s.names[n])
    return Diagnostic(code, CODES[code][0], message, tuple(names),  # type: ignore[arg-type]
                      tuple(s.model.bonds[b].name for b in bonds), None,
                      _loc(s, elements[0]), hint)


def _origin(s: _Scap, b: int, n: int) -> tuple[int, list[int]]:
    """Where the variable bond ``b`` brings to ``n`` comes from, through TF/GY.

    Returns the origin element and the two-ports crossed.
    """
    via: list[int] = []
    seen = {n}
    src = s.other(b, n)
    while s.port[src] == 2 and len(s.inc[src]) == 2 and src not in seen:
        seen.add(src)
        via.append(src)
        nxt = s.inc[src][0] if s.inc[src][1] == b else s.inc[src][1]
        b, src = nxt, s.other(nxt, src)
    return src, via


def _describe(s: _Scap, b: int, n: int) -> tuple[str, int, list[int]]:
    src, via = _origin(s, b, n)
    text = f"{_label(s, src)} (bond {s.model.bonds[b].name})"
    if via:
        text += " through " + ", ".join(_label(s, v) for v in via)
    return text, src, via


def _check(s: _Scap) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    n_at, n_away, port, inc = s.n_at, s.n_away, s.port, s.inc
    for n, r in enumerate(s.rule):
        pk, bonds = port[n], inc[n]
        k = len(bonds)
        # Fast path from the counts: the element is fine, nothing to say.
        if r == _FREE:
            if pk != 1 or k == 1:
                continue
        elif r == _ONE_AT:
            if n_at[n] == 1 and n_away[n] == k - 1 and (pk == 3 or k == 2):
                continue
        elif r == _ONE_AWAY:
            if n_away[n] == 1 and n_at[n] == k - 1:
                continue
        elif r == _EQUAL:
            if k == 2 and n_at[n] != 1:
                continue
        elif r == _ALL_AT:
            if n_at[n] == k and (k == 1 or pk == 3):
                continue
        elif n_away[n] == k and (k == 1 or pk == 3):
            continue
        if pk == 1 and k != 1:
            out.append(_diag(s, "C108", f"{_label(s, n)} has {len(bonds)} bonds; a one-port "
                             "element takes exactly one", [n], bonds,
                             "connect it with exactly one bond to a junction"))
            continue
        if pk == 2 and len(bonds) != 2:
            out.append(_diag(s, "C108", f"{_label(s, n)} has {len(bonds)} bonds; a two-port "
                             "takes exactly two", [n], bonds,
                             "connect it with one bond in and one bond out"))
            continue
        if r in (_ONE_AT, _ONE_AWAY) and pk == 3 and bonds:
            out += _check_junction(s, n, r)
        elif pk == 2 and s.st[bonds[0]] >= 0 and s.st[bonds[1]] >= 0:
            at = s.n_at[n]
            passes = r == _ONE_AT   # a TF passes causality through, a GY reverses it
            if (passes and at != 1) or (not passes and at == 1):
                side = [_describe(s, b, n) for b in bonds]
                if passes:
                    what = ("effort imposed on both sides" if at == 2
                            else "flow imposed on both sides")
                    msg = f"{_label(s, n)} has {what}: from {side[0][0]} and from {side[1][0]}"
                else:
                    e_side, f_side = (side[0], side[1]) if s.st[bonds[0]] == n else (side[1], side[0])
                    msg = (f"{_label(s, n)} receives effort from {e_side[0]} and flow from "
                           f"{f_side[0]}; a gyrator takes both efforts or both flows")
                out.append(_diag(
                    s, "C105", msg, [n, side[0][1], side[1][1]], bonds,
                    "a TF passes effort one way and flow the other, a GY turns effort into "
                    "flow: change the source or junction type on one side"))
        elif r in (_ALL_AT, _ALL_AWAY):
            wrong = [b for b in bonds if s.st[b] >= 0 and (s.st[b] == n) != (r == _ALL_AT)]
            if s.off[n]:
                # Two off junctions side by side both impose a zero: 0 = 0.
                wrong = [b for b in wrong if not s.off[_origin(s, b, n)[0]]]
            for b in wrong:
                out.append(_source_conflict(s, n, b, r))
    return out


def _source_conflict(s: _Scap, n: int, b: int, r: int) -> Diagnostic:
    imposed = "effort" if r == _ALL_AWAY else "flow"
    text, src, via = _describe(s, b, n)
    switched = s.off[n] or s.off[src]
    code = "C107" if switched else "C106"
    if s.off[n]:
        # The off junction lost: name the source as the culprit.
        msg = (f"{text} imposes {imposed} on {_label(s, n)}, which imposes zero "
               f"{imposed} on all its bonds in this mode")
        hint = "a source on a switched junction must impose the variable the junction " \
               "keeps free when off: put Se on a 1-junction and Sf on a 0-junction, or " \
               "add an R between them"
        elements = [src, n]
    else:
        msg = (f"{_label(s, n)} must impose {imposed}, but {text} imposes it too")
        hint = ("add a storage or R element between them, or drive with the other kind "
                "of source") if not switched else ("a source on a switched junction must "
                "impose the variable the junction keeps free when off")
        elements = [n, src]
    return _diag(s, code, msg, elements + via, [b], hint)


def _check_junction(s: _Scap, n: int, r: int) -> list[Diagnostic]:
    bonds = s.inc[n]
    if any(s.st[b] < 0 for b in bonds):
        return []
    zero = r == _ONE_AT
    var = "effort" if zero else "flow"
    strong = [b for b in bonds if (s.st[b] == n) == zero]
    if len(strong) == 1:
        return []
    if not strong:
        others = [_describe(s, b, n) for b in bonds]
        code = "C103" if zero else "C104"
        what = "flow" if zero else "effort"
        msg = (f"{_label(s, n)}: no bond sets its {var}; every bond imposes {what} on it "
               f"({', '.join(o[0] for o in others)})")
        hint = (f"add an element that can set the {var} (" +
                ("C, R or Se" if zero else "I, R or Sf") +
                f") on {s.names[n]}, or turn one {what} source into a{'n effort' if zero else ' flow'} source")
        return [_diag(s, code, msg, [n] + [o[1] for o in others], bonds, hint)]
    setters = [_describe(s, b, n) for b in strong]
    if all(s.off[o[1]] for o in setters):
        return []   # only off junctions, each imposing a zero: 0 = 0
    switched = any(s.off[o[1]] for o in setters)
    code = "C107" if switched else ("C101" if zero else "C102")
    kind = "effort" if zero else "flow"
    msg = (f"{_label(s, n)} has its {var} imposed by {len(strong)} bonds: "
           + "; ".join(o[0] for o in setters))
    if switched:
        hint = ("in this mode the off junction imposes zero " + kind + " against a source: "
                "add an R between the source and the switched junction")
    else:
        hint = (f"keep one {kind} source on {s.names[n]}: put an R or "
                + ("I" if zero else "C") + " between the others and the junction, "
                "or change one into a" + (" flow" if zero else "n effort") + " source")
    return [_diag(s, code, msg, [n] + [o[1] for o in setters] +
                  [v for o in setters for v in o[2]], strong, hint)]


def _few(items, limit: int = 8) -> str:
    """``a, b, c`` or, for long lists, ``a, b, ... (120 in all)`` (one-line messages)."""
    items = list(items)
    if len(items) <= limit:
        return ", ".join(items)
    return ", ".join(items[:limit - 1]) + f", ... ({len(items)} in all)"


def _loop_diagnostic(s: _Scap, loop: AlgebraicLoop, elements: list[int],
                     bonds: list[int]) -> Diagnostic:
    if not elements:
        # A loop of the junction structure alone: point at the first bond's tail.
        elements = [s.tail[bonds[0]]]
        msg = f"algebraic loop in the junction structure through bonds {_few(loop.bonds)}"
    else:
        msg = (f"algebraic loop through {_few(['R:' + r for r in loop.resistors])} "
               f"(bonds {_few(loop.bonds)}): their equations must be solved together")
    return Diagnostic("C202", "warning", msg, tuple(s.names[n] for n in elements),
                      loop.bonds, None, _loc(s, elements[0]),
                      "usually harmless (solved symbolically); to remove it add a small "
                      "C or I where the R's meet (a parasitic storage)")


def _derivative_diagnostic(s: _Scap, n: int, deps: list[int]) -> Diagnostic:
    kind = s.types[n]
    storage = s.spec[n].storage
    assert storage is not None  # only storage elements reach derivative causality
    cap = not storage.integral_at   # C-like: its effort is imposed on it
    var = "effort" if cap else "flow"
    on = (", ".join(_label(s, d) for d in deps) if deps
          else "the causality of its neighbours (see the other findings)")
    msg = (f"{_label(s, n)} is in derivative causality (dependent state): its {var} is "
           f"set by {on}")
    same = any(s.types[d] == kind for d in deps)
    if cap:
        hint = ("merge it with the C it depends on (capacitances on one 0-junction add), "
                "or put an R in series with it") if same else \
            "put an R in series with it (e.g. the internal resistance of the source)"
    else:
        hint = ("merge it with the I it depends on (inertias on one 1-junction add), "
                "or couple it through a compliance (a 0-junction with a C)") if same else \
            "put an R in parallel with it, or couple it through a compliance (a C)"
    return _diag(s, "C201", msg, [n] + deps, [s.inc[n][0]], hint)
