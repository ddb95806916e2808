"""Structural checks of a bond graph, for loaded and programmatic models alike.

:func:`validate` returns every problem it finds as a
:class:`~bondgraph.errors.Problem` (with the element's, bond's... location
when the model came from a file); it raises nothing. The loader runs the same
checks after its file-level checks, so ``bondgraph.loads`` and ``validate``
agree on what a valid model is.

Rules
-----
* Names are identifiers (``[A-Za-z_][A-Za-z0-9_]*``), not Python keywords and
  not the expression functions ``sqrt exp log sin cos pi``.
* Ports: R, C, I and sources have exactly one bond; TF and GY exactly one bond
  in and one out; a detector exactly one bond, from a junction of its kind
  (``De`` on a ``0``, ``Df`` on a ``1``); a junction at least one bond. A
  one-port may be bonded directly to another one-port.
* No bond to itself, no two bonds between the same two elements (in either
  direction), bond names unique.
* R, C, I, TF and GY need a value; junctions and detectors take none;
  ``switch`` only on junctions.
* Values use parameters only, except modulated sources (``MSe``/``MSf``),
  which may also read outputs (detector names) and signals. Detector and
  signal names must not clash with parameter names (one namespace).
* Modes turn off only switched junctions; the automaton's initial mode and
  transition ends are modes; guards read outputs only.
"""
from __future__ import annotations

import keyword
import re
from collections import Counter
from collections.abc import Collection, Iterable
from operator import attrgetter, ne
from typing import Any

from ._lazy import lazy_module
from .errors import Location, Problem
from .expressions import RESERVED_NAMES
from .elements import _REGISTRY, element_type, type_names
from .limits import closest, short_repr, suggestion_budget
from .light_expressions import is_expression, names_of
from .model import TIME_NAME, BondGraph, raw_field

# Names, not sympy symbols, throughout: validation runs on the lint path, which
# imports neither sympy nor networkx (networkx only for parameter cycles of
# models built in Python; the loader checks its own).
nx = lazy_module("networkx", globals(), "nx")

__all__ = ["validate", "check_model", "check_name", "sort_problems", "CODES"]

#: Every problem code hybond's model checks use -> short title
#: (``docs/model-format.md`` documents each one).
CODES: dict[str, str] = {
    "M000": "file cannot be read",
    "M001": "YAML syntax error",
    "M002": "duplicate key",
    "M003": "YAML tag not allowed",
    "M004": "unsupported YAML structure",
    "M010": "required key missing",
    "M011": "unsupported format version",
    "M013": "unknown key",
    "M014": "wrong kind of value",
    "M020": "invalid name",
    "M050": "expression refused",
    "M051": "unknown name in expression",
    "M101": "parameter value missing or not a number",
    "M102": "value not finite or not real",
    "M103": "undefined parameter reference",
    "M104": "circular parameter definition",
    "M105": "parameter tolerance not a percentage, deviation or interval around the value",
    "M201": "unknown or missing element type",
    "M202": "element value missing",
    "M203": "value not allowed on this element",
    "M204": "switch on a non-junction",
    "M205": "name clash between parameters, outputs and signals",
    "M206": "element value uses names it may not use",
    "M207": "law on an element that takes none, or with a value",
    "M208": "law cannot be read",
    "M302": "bond names an unknown element",
    "M301": "bond cannot be read",
    "M303": "bond from an element to itself",
    "M304": "duplicate bond",
    "M305": "duplicate or clashing bond name",
    "M310": "wrong number of bonds",
    "M311": "two-port bonds not one in and one out",
    "M312": "detector not bonded from a junction of its kind",
    "M313": "junction without bonds",
    "M401": "mode names an unknown element",
    "M402": "mode turns off a non-switched element",
    "M403": "junction listed twice in a mode",
    "M404": "mode sets an unknown parameter",
    "M501": "unknown initial mode",
    "M502": "initial mode missing",
    "M503": "transition between unknown modes",
    "M504": "guard reads an unknown output",
    "M505": "guard missing",
}

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NOT_NAMES = frozenset(keyword.kwlist) | RESERVED_NAMES  # identifiers check_name refuses
_NAME = attrgetter("name")
_TAIL, _HEAD = attrgetter("tail"), attrgetter("head")


def validate(model: BondGraph) -> list[Problem]:
    """Structural problems of ``model`` (empty when it is valid).

    Parameters
    ----------
    model : BondGraph
        Loaded or built in Python.

    Returns
    -------
    list of Problem
        Sorted by location; problems of programmatic models have no file.
    """
    with suggestion_budget():
        return sort_problems(check_model(model))


def check_name(name: object, what: str, loc: Location) -> Problem | None:
    """A problem if ``name`` is not a valid hybond name, else None."""
    if not isinstance(name, str) or not _IDENT.fullmatch(name):
        # fullmatch: '$' would accept a trailing newline ("R1\n")
        return Problem(f"{what} name {short_repr(name)} is not an identifier", loc, code="M020",
                       hint="use letters, digits and _, not starting with a digit")
    if keyword.iskeyword(name):
        return Problem(f"{what} name {name!r} is a Python keyword", loc, code="M020",
                       hint=f"rename it, e.g. {name}_")
    if name in RESERVED_NAMES:
        return Problem(f"{what} name {name!r} is reserved for the expression function",
                       loc, code="M020", hint=f"rename it, e.g. {name}_")
    return None


def sort_problems(problems: Iterable[Problem]) -> list[Problem]:
    """Problems by file, line and column (unlocated ones first), duplicates dropped."""
    seen, out = set(), []
    for p in problems:
        key = (p.code, p.message, p.location)
        if key not in seen:
            seen.add(key)
            out.append(p)
    return sorted(out, key=lambda p: (p.location.file or "", p.location.line or 0,
                                      p.location.column or 0))


def check_model(model: BondGraph, *, skip: Collection[int] = (),
                skip_elements: Collection[str] = (),
                check_model_name: bool = True) -> list[Problem]:
    """Unsorted problems of ``model``.

    ``skip`` holds ``id()`` of parts (element, guard, parameter, automaton)
    whose content has already been reported; ``skip_elements`` names elements
    whose port counts must not be checked (their entry or bonds were broken).
    The loader uses both so that one mistake gives one message.
    """
    out: list[Problem] = []
    if check_model_name:
        p = check_name(model.name, "model", model.location)
        if p:
            out.append(p)
    out += _names(model)
    out += _parameters(model, skip)
    out += _elements(model, skip)
    out += _bonds(model, skip_elements)
    out += _modes(model)
    out += _automaton(model, skip)
    return out


def _all_valid_names(items: Iterable[Any]) -> bool:
    """True when every item's name passes :func:`check_name` (C-level passes, no Problem)."""
    names = list(map(_NAME, items))
    try:
        if not all(map(_IDENT.fullmatch, names)):  # TypeError for a name that is no str
            return False
    except TypeError:
        return False
    return _NOT_NAMES.isdisjoint(names)


def _names(model: BondGraph) -> list[Problem]:
    out = []
    for what, items in (("parameter", [p for p in model.parameters.values() if not p.implicit]),
                        ("element", model.elements.values()),
                        ("signal", model.signals.values()),
                        ("mode", model.modes.values()),
                        ("bond", model.bonds)):
        if _all_valid_names(items):
            continue  # the loop below would find nothing
        for item in items:
            p = check_name(item.name, what, item.location)
            if p:
                out.append(p)
    params = model.parameters
    for e in model.detectors:
        if e.name in params and not params[e.name].implicit:
            out.append(Problem(f"output {e.name!r} has the name of a parameter", e.location,
                               code="M205", hint="rename the detector or the parameter: "
                                                 "both are names in expressions"))
    named: tuple[tuple[str, Iterable[Any]], ...] = (
        ("parameter", [p for p in params.values() if not p.implicit]),
        ("output", model.detectors), ("signal", model.signals.values()))
    for what, items in named:  # type: ignore[assignment]
        for item in items:
            if item.name == TIME_NAME:
                out.append(Problem(f"{what} {item.name!r} has the name of time", item.location,
                                   code="M205", hint="'t' is the time in expressions; "
                                                     "rename it"))
    outputs = set(model.outputs)
    sources = ({e.name for e in model.elements.values() if e.is_source} if model.signals
               else set())
    for s in model.signals.values():
        if s.name in params or s.name in outputs or s.name in sources:
            other = ("a parameter" if s.name in params else "an output" if s.name in outputs
                     else "a source (inputs are named after sources and signals)")
            out.append(Problem(f"signal {s.name!r} has the name of {other}", s.location,
                               code="M205", hint="rename the signal"))
    return out


def _parameters(model: BondGraph, skip: Collection[int]) -> list[Problem]:
    out = []
    # a set: 'frozenset - dict_keys' builds a set of the keys each time (quadratic)
    known = frozenset(model.parameters)
    nodes: list[str] = []
    edges: list[tuple[str, str]] = []
    for p in model.parameters.values():
        if id(p) in skip:
            continue
        expr = raw_field(p, "expr")
        if not is_expression(expr):
            out.append(Problem(f"parameter {p.name!r}: expr {expr!r} is not a sympy expression",
                               p.location, code="M014", hint="use sympy.Float(value)"))
            continue
        nodes.append(p.name)
        used = names_of(expr)
        for s in sorted(used - known):
            hint = _close(s, model.parameters) or "define it under 'parameters:'"
            out.append(Problem(f"parameter {p.name!r} uses undefined parameter {s!r}",
                               p.location, code="M103", hint=hint))
        edges += [(s, p.name) for s in used & known]
    if not nodes:
        return out
    deps = nx.DiGraph()
    deps.add_nodes_from(nodes)
    deps.add_edges_from(edges)
    for comp in nx.strongly_connected_components(deps):
        first = next(iter(comp))
        if len(comp) > 1 or deps.has_edge(first, first):
            names = sorted(comp, key=list(model.parameters).index)
            out.append(Problem(f"circular parameter definition: {' -> '.join(names)}",
                               model.parameters[names[0]].location, code="M104",
                               hint="define one of these parameters by a number"))
    return out


def _elements(model: BondGraph, skip: Collection[int]) -> list[Problem]:
    out = []
    params = set(model.parameters)
    exprs = params | set(model.signals) | set(model.outputs)
    readable = {"parameters": params, "signals": set(model.signals),
                "outputs": set(model.outputs), "time": {TIME_NAME}}
    allowed_by: dict[Any, set] = {}
    for e in model.elements.values():
        loc = e.location
        spec = _spec(e.type)
        if spec is None:
            hint = _close(e.type, type_names(), lower=True)
            out.append(Problem(f"unknown element type {e.type!r} for {e.name!r}", loc,
                               code="M201", hint=hint or "types: " + " ".join(type_names())))
            continue
        if e.switch and spec.category != "junction":
            out.append(Problem(f"element {e.name!r}: only junctions can be switched", loc,
                               code="M204", hint="put the switch on a 0 or 1 junction "
                                                 "bonded to this element"))
        if id(e) in skip:
            continue
        if e.law is not None:
            out += _law(e, spec, readable)
            continue
        value = raw_field(e, "value")
        if spec.value == "required" and value is None:
            out.append(Problem(f"element {e.name!r} ({e.type}) has a missing value", loc,
                               code="M202", hint="add 'value:' with a number or a parameter"))
        if spec.value == "none" and value is not None:
            out.append(Problem(f"element {e.name!r} ({e.type}) takes no value", loc,
                               code="M203", hint="remove 'value:'"))
        if value is None or spec.value == "none":
            continue
        if not is_expression(value):
            out.append(Problem(f"element {e.name!r}: value {value!r} is not a sympy expression",
                               loc, code="M014", hint="use sympy numbers or "
                                                      "bondgraph.model.symbol(name)"))
            continue
        # One union per distinct 'reads' set: a union per element made
        # validation quadratic in the number of elements (N = 10^4 ladder: 4 s).
        allowed = allowed_by.get(spec.reads)
        if allowed is None:
            allowed = allowed_by[spec.reads] = set().union(*(readable[r] for r in spec.reads))
        read = names_of(value)
        if read <= allowed:
            continue
        for s in sorted(read - allowed):
            if s == TIME_NAME:
                hint = "only modulated elements (MSe, MSf, MTF, MGY) and laws read the time t"
            elif spec.unmodulated_hint and s in exprs:
                hint = f"use {spec.unmodulated_hint} for a source modulated by outputs or signals"
            elif s in exprs:
                hint = "only modulated sources (MSe, MSf) may read outputs and signals"
            else:
                hint = "define it under 'parameters:'"
            out.append(Problem(f"element {e.name!r}: value uses unknown name {s!r}", loc,
                               code="M206", hint=hint))
    return out


def _law(e, spec, readable) -> list[Problem]:
    if not spec.law_reads:
        return [Problem(f"element {e.name!r}: a {e.type} takes no law", e.location, code="M207",
                        hint="laws are written for R, C and I elements")]
    if raw_field(e, "value") is not None:
        return [Problem(f"element {e.name!r} has both a value and a law", e.location,
                        code="M207", hint="keep one: a law replaces the linear value")]
    if spec.storage is not None:
        own = ("f" if spec.storage.integral_at else "e", spec.storage.energy)
    else:
        own = ("e", "f")
    if e.law.output not in own:
        return [Problem(f"element {e.name!r}: a law of a {e.type} gives {' or '.join(own)}, "
                        f"not {e.law.output!r}", e.law.location, code="M208",
                        hint=f"write '{own[0]} = ...' or '{own[1]} = ...'")]
    allowed = set().union(*(readable[r] for r in spec.law_reads))
    allowed |= {"@" + v for v in own if v != e.law.output}  # model.port_symbol names
    return [Problem(f"element {e.name!r}: law uses unknown name {s.lstrip('@')!r}",
                    e.law.location, code="M206",
                    hint="a law reads the element's own variables, parameters, outputs, "
                         "signals and t")
            for s in sorted(names_of(e.law.expr) - allowed)]


def _bonds(model: BondGraph, skip_elements: Collection[str]) -> list[Problem]:
    out = []
    elements = model.elements
    out += _bond_names(model.bonds)
    bonds = model.bonds
    tails, heads = list(map(_TAIL, bonds)), list(map(_HEAD, bonds))
    if (elements.keys() >= set(tails) and elements.keys() >= set(heads)
            and all(map(ne, tails, heads))
            and len(ordered := set(zip(tails, heads))) == len(bonds)
            and ordered.isdisjoint(zip(heads, tails))):
        # No unknown end, self bond or duplicate (C-level passes): the loops
        # below would report nothing and exclude no bond; count the ports.
        # (Without self bonds, two bonds join the same two elements when
        # their (tail, head) pairs are equal or one is the other reversed:
        # ordered pairs, cheaper than a frozenset per bond.)
        return out + _port_counts(elements, bonds, tails, heads, skip_elements)
    pairs: dict[frozenset, str] = {}
    extra: set[int] = set()  # duplicate and self bonds: not counted as ports
    for b in model.bonds:
        for end in (b.tail, b.head):
            if end not in elements:
                out.append(Problem(f"bond {b.name!r} names unknown element {end!r}",
                                   b.location, code="M302",
                                   hint=_close(end, elements) or "declare the element"))
        if b.tail == b.head:
            out.append(Problem(f"bond {b.tail} -> {b.head} connects {b.tail!r} to itself",
                               b.location, code="M303", hint="bond it to a junction"))
            extra.add(id(b))
            continue
        key = frozenset((b.tail, b.head))
        if key in pairs:
            out.append(Problem(f"duplicate bond between {b.tail!r} and {b.head!r} "
                               f"(same as {pairs[key]})", b.location, code="M304",
                               hint="two elements are joined by one bond at most; "
                                    "remove this one"))
            extra.add(id(b))
        else:
            pairs[key] = b.name
    kept = [b for b in bonds if id(b) not in extra]
    return out + _port_counts(elements, kept, list(map(_TAIL, kept)), list(map(_HEAD, kept)),
                              skip_elements)


def _port_counts(elements, bonds, tails: list, heads: list,
                 skip_elements: Collection[str]) -> list[Problem]:
    """Port-count problems of the elements, ``bonds`` those that count as ports
    (duplicate and self bonds left out), ``tails``/``heads`` their ends."""
    out = []
    ins = Counter(heads)
    count = Counter(tails)
    count.update(heads)
    first: dict[str, Any] | None = None  # detector -> its first bond (made when needed)
    for e in elements.values():
        if e.name in skip_elements:
            continue
        spec = _spec(e.type)
        if spec is None:
            continue
        n = count[e.name]
        ports = spec.ports
        if ports == "one":
            if n != 1:
                out.append(Problem(f"{e.type} element {e.name!r} has {n} bonds, needs "
                                   "exactly 1", e.location, code="M310",
                                   hint=_port_hint(n, "bond it to one junction")))
        elif ports == "in_out":
            n_in = ins[e.name]
            outs = n - n_in
            if (n_in, outs) != (1, 1):
                out.append(Problem(f"{e.type} {e.name!r} has {n_in} bond(s) in and {outs} out, "
                                   "needs exactly one in and one out", e.location, code="M311",
                                   hint="write 'a -> {0}' and '{0} -> b'".format(e.name)))
        elif ports == "detector":
            kind = element_type(e.type).detects
            if n != 1:
                out.append(Problem(f"detector {e.name!r} has {n} bonds, needs exactly 1",
                                   e.location, code="M310",
                                   hint=f"bond it from one {kind}-junction: 'j -> {e.name}'"))
                continue
            if first is None:
                first = {}
                for b in bonds:
                    for end in (b.tail, b.head):
                        if end not in first:
                            first[end] = b
            b = first[e.name]
            src = elements.get(b.tail)
            if b.head != e.name or src is None or src.type != kind:
                what = ("effort, so it sits on a 0-junction" if kind == "0"
                        else "flow, so it sits on a 1-junction")
                out.append(Problem(f"detector {e.name!r} must be bonded from a {kind}-junction "
                                   f"(a {e.type} measures {what})", b.location, code="M312",
                                   hint=f"write 'j -> {e.name}' with j a {kind}-junction"))
        elif ports == "many" and n == 0:
            out.append(Problem(f"junction {e.name!r} has no bonds", e.location, code="M313",
                               hint="bond it or remove it"))
    return out


def _spec(type_name: Any) -> Any:
    """``element_type(type_name)`` when it is known, else None."""
    return _REGISTRY.get(type_name) if isinstance(type_name, str) else None


def _bond_names(bonds) -> list[Problem]:
    names = list(map(_NAME, bonds))
    try:
        if len(set(names)) == len(names):
            return []  # no name twice: no group below has two bonds
    except TypeError:  # an unhashable name: the loop below says so as before
        pass
    groups: dict[str, list] = {}
    for b in bonds:
        groups.setdefault(b.name, []).append(b)
    out = []
    for name, group in groups.items():
        if len(group) < 2:
            continue
        auto = [b for b in group if b.name == f"b{b.index + 1}"]
        if auto:
            # An explicit name taken from an unnamed bond's automatic name:
            # point at the explicit one, which is the one to change.
            for b in group:
                if b not in auto:
                    out.append(Problem(f"bond name {name!r} clashes with the automatic name "
                                       f"of bond {auto[0].index + 1}", b.location, code="M305",
                                       hint="unnamed bonds are called b<position>; "
                                            "choose another name"))
            continue
        line = group[0].location.line
        where = f" (first at line {line})" if line is not None else ""
        for b in group[1:]:
            out.append(Problem(f"duplicate bond name {name!r}{where}", b.location,
                               code="M305", hint="give each bond its own name"))
    return out


def _port_hint(n: int, default: str) -> str:
    return "remove the extra bonds or add a junction" if n > 1 else default


def _modes(model: BondGraph) -> list[Problem]:
    out = []
    for m in model.modes.values():
        for name, count in Counter(m.off).items():
            if count > 1:
                out.append(Problem(f"mode {m.name!r} lists {name!r} twice", m.location,
                                   code="M403", hint="list each junction once"))
        for name in dict.fromkeys(m.off):
            e = model.elements.get(name)
            if e is None:
                out.append(Problem(f"mode {m.name!r} turns off unknown element {name!r}",
                                   m.location, code="M401",
                                   hint=_close(name, model.switches) or
                                   "name a junction declared with 'switch: true'"))
            elif not (e.is_junction and e.switch):
                what = "junction" if e.is_junction else f"{e.type} element"
                hint = (f"add 'switch: true' to {name!r}" if e.is_junction
                        else "only switched junctions can be turned off")
                out.append(Problem(f"mode {m.name!r} turns off {name!r}, a non-switched {what}",
                                   m.location, code="M402", hint=hint))
    return out


def _automaton(model: BondGraph, skip: Collection[int]) -> list[Problem]:
    a = model.automaton
    if a is None:
        return []
    out = []
    modes = list(model.modes)
    if id(a) not in skip and a.initial not in model.modes:
        out.append(Problem(f"unknown initial mode {a.initial!r}", a.location, code="M501",
                           hint=_close(a.initial, modes) or f"modes: {', '.join(modes)}"))
    outputs = set(model.outputs) | {TIME_NAME}
    for t in a.transitions:
        for end in (t.source, t.target):
            if end not in model.modes:
                out.append(Problem(f"transition {t.source} -> {t.target}: unknown mode {end!r}",
                                   t.location, code="M503",
                                   hint=_close(end, modes) or f"modes: {', '.join(modes)}"))
        if id(t.guard) in skip:
            continue
        gexpr = raw_field(t.guard, "expr")
        if not is_expression(gexpr):
            out.append(Problem(f"guard {t.guard.text!r} is not a sympy expression",
                               t.guard.location, code="M014",
                               hint="build guards with bondgraph.expressions.parse_guard"))
            continue
        for s in sorted(names_of(gexpr)):
            if s in outputs:
                continue
            loc = t.guard.location
            m = re.search(rf"\b{re.escape(s)}\b", t.guard.text)
            if m and loc.column is not None:
                loc = Location(loc.file, loc.line, loc.column + m.start())
            out.append(Problem(f"guard {t.guard.text!r} reads unknown output {s!r}", loc,
                               code="M504", hint=_close(s, sorted(outputs))
                               or "guards read detector (De/Df) names"))
    return out


def _close(word: str, choices: Iterable[str], lower: bool = False) -> str | None:
    if lower:
        choices = list(choices)
        for c in choices:
            if c.lower() == str(word).lower():
                return f"did you mean {c!r}?"
    close = closest(word, choices)
    return f"did you mean {close!r}?" if close else None
