"""The element types of hybond, each declared once.

Every stage that needs to know what an element *is* reads it here: the loader
(which keys and values a type takes), the validation (ports, what a value may
read), the JSON Schema (the element part is generated from this registry),
SCAP (the causality rule and the preferred causality), the causal paths (which
bond variables an element computes algebraically from which), the causal
equations (the constitutive law for the causality the element gets), the
re-initialisation at a switch (the law as a numeric constraint) and the
drawing (which side a hanging element prefers). Adding a type is one
:class:`ElementType` passed to :func:`register`, with its law functions.

Conventions
-----------
* Bond ``tail -> head`` carries positive power towards ``head``; a one-port's
  inward flow is ``+f`` for ``j -> X`` and ``-f`` for ``X -> j`` (the sign
  ``s`` handed to the law functions).
* Causal stroke at the element that *receives* the effort. ``stroke(b, el)``
  in the law context is True when ``el`` receives the effort of ``b``.
* TF with modulus m: ``e_in = m e_out``, ``f_out = m f_in``; GY with ratio r:
  ``e_in = r f_out``, ``e_out = r f_in`` (bond in -> two-port -> bond out).
* Storage: C ``q = C e``, ``dq/dt = f``; I ``p = I f``, ``dp/dt = e``.

Notes
-----
Causal equations are sparse linear combinations (:mod:`bondgraph.equations`):
a law function writes, for the causality it is given, one definition per
variable the element computes, with ``ctx.define(var, terms, el)``. The same
law is written as a numeric linear constraint over bond efforts and flows for
:mod:`bondgraph.reinit` (``ctx.eq(...)``), and as signal-graph edges for
:mod:`bondgraph.causal_paths`.

References
----------
.. [1] D. C. Karnopp, D. L. Margolis, R. C. Rosenberg, *System Dynamics*, 5th
   ed., Wiley, 2012, ch. 3-5.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ._lazy import lazy_module
from .errors import DerivationError

if TYPE_CHECKING:  # pragma: no cover
    import sympy

    from . import linsolve as _ls
    from .model import Bond, Element
else:  # the derivation rules need sympy; the registry itself (lint, SCAP) does not
    _ls = lazy_module("bondgraph.linsolve", globals(), "_ls")

__all__ = ["ElementType", "StorageLaw", "register", "unregister", "element_type",
           "is_known", "registered", "type_names", "names_in", "element_schema",
           "PORTS", "CAUSALITY_RULES", "CATEGORIES", "VALUE_RULES", "READABLE"]

#: Port rules: exactly one bond; one bond in and one out; at least one bond;
#: one activated bond from a junction of the detector's kind.
PORTS = ("one", "in_out", "many", "detector")
#: SCAP rules over an element's power bonds (strokes "at" the element or "away"):
#: free; exactly one at (0-junction, TF); exactly one away (1-junction);
#: both or neither at (GY); all at (flow source); all away (effort source).
CAUSALITY_RULES = ("free", "one_at", "one_away", "equal", "all_at", "all_away")
#: What an element is, for the views of :class:`~bondgraph.model.BondGraph`.
CATEGORIES = ("source", "storage", "resistor", "two_port", "junction", "detector")
#: Whether ``value:`` is required, optional or refused.
VALUE_RULES = ("required", "optional", "none")
#: Namespaces a value may read (``time``: the symbol ``t``).
READABLE = ("parameters", "outputs", "signals", "time")


@dataclass(frozen=True)
class StorageLaw:
    """How a storage element's state is named and integrated.

    Attributes
    ----------
    energy, coenergy : str
        Prefixes of the state names (``q``/``e`` for C, ``p``/``f`` for I).
    integral_at : bool
        True when integral causality puts the stroke at the element (an I
        receives effort), False when it puts it away (a C imposes effort).
    """

    energy: str
    coenergy: str
    integral_at: bool


@dataclass(frozen=True)
class ElementType:
    """One element type: ports, causality, value rules and law.

    Attributes
    ----------
    name : str
        The ``type:`` of the model file.
    category : str
        One of :data:`CATEGORIES`.
    title : str
        One line for messages and the schema.
    ports : str
        One of :data:`PORTS`.
    causality : str
        SCAP rule, one of :data:`CAUSALITY_RULES`.
    value : str
        One of :data:`VALUE_RULES`.
    reads : frozenset of str
        Namespaces of :data:`READABLE` the value may read.
    parametric : bool
        A literal value becomes an implicit parameter named after the element.
    preferred : str or None
        ``"integral"`` (storage, SCAP step 2) or ``"resistance"`` (SCAP step 3)
        preferred causality; None when the causality is fixed or free.
    preferred_at : bool
        Whether the preferred causality puts the stroke at the element.
    off_causality : str or None
        Junctions only: the rule of the junction when switched off.
    imposes : {"effort", "flow"} or None
        Sources only: the variable the source imposes.
    modulated : bool
        Sources whose value may read outputs and signals (MSe, MSf); such a
        source is not an input when its value does.
    unmodulated_hint : str or None
        For a source that may not read outputs: the type to use instead.
    storage : StorageLaw or None
    detects : str or None
        Detectors only: the junction type they sit on (``"0"`` for De).
    detector_at : bool
        Detectors only: the stroke of the activated bond is at the detector.
    origin : bool
        Its outputs are not computed algebraically from other bonds (sources,
        storage): the causal-path search stops there.
    law : callable
        ``law(ctx, el, bonds)`` writes the causal equations (see the module notes).
    edges : callable or None
        ``edges(adj, n, bonds, st)`` adds the signal-graph edges of an
        algebraic element (effort node ``2 b``, flow node ``2 b + 1``).
    constraints : callable or None
        ``constraints(ctx, el, bonds)`` writes the law as numeric linear rows.
    side : int
        Drawing: +1 hangs above the main path, -1 below, 0 either.
    law_reads : frozenset of str
        Namespaces a ``law:`` may read besides the element's own variables;
        empty: the type takes no ``law:``.
    nonlinear : callable or None
        ``nonlinear(ctx, el, bonds)`` writes the equations of the nonlinear
        derivation (:mod:`bondgraph.nonlinear`) as sympy expressions; None:
        the linear ``law`` is used there too.
    linear_if_parametric : bool
        The element is linear when its value reads parameters only (MTF, MGY,
        modulated sources); otherwise it needs the nonlinear derivation.
    """

    name: str
    category: str
    title: str
    ports: str
    causality: str
    value: str
    law: Callable[..., None]
    reads: frozenset[str] = frozenset({"parameters"})
    parametric: bool = False
    preferred: str | None = None
    preferred_at: bool = False
    off_causality: str | None = None
    imposes: str | None = None
    modulated: bool = False
    unmodulated_hint: str | None = None
    storage: StorageLaw | None = None
    detects: str | None = None
    detector_at: bool = False
    origin: bool = False
    edges: Callable[..., None] | None = None
    constraints: Callable[..., None] | None = None
    side: int = 0
    law_reads: frozenset[str] = frozenset()
    nonlinear: Callable[..., None] | None = None
    linear_if_parametric: bool = False

    def __post_init__(self) -> None:
        for what, v, allowed in (("category", self.category, CATEGORIES),
                                 ("ports", self.ports, PORTS),
                                 ("causality", self.causality, CAUSALITY_RULES),
                                 ("value", self.value, VALUE_RULES)):
            if v not in allowed:
                raise ValueError(f"element type {self.name!r}: {what} {v!r} is not one of "
                                 f"{', '.join(allowed)}")
        bad = (set(self.reads) | set(self.law_reads)) - set(READABLE)
        if bad:
            raise ValueError(f"element type {self.name!r}: cannot read {', '.join(sorted(bad))}")
        if self.category == "storage" and self.storage is None:
            raise ValueError(f"storage type {self.name!r} needs a StorageLaw")


_REGISTRY: dict[str, ElementType] = {}


def register(spec: ElementType, *, replace: bool = False) -> ElementType:
    """Add an element type; every stage reads it from then on.

    Raises
    ------
    ValueError
        If a type of that name exists and ``replace`` is false.
    """
    if spec.name in _REGISTRY and not replace:
        raise ValueError(f"element type {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove an element type (tests that register their own)."""
    del _REGISTRY[name]


def element_type(name: str) -> ElementType:
    """The declaration of type ``name``; KeyError when unknown."""
    return _REGISTRY[name]


def is_known(name: object) -> bool:
    return isinstance(name, str) and name in _REGISTRY


def registered() -> Iterator[ElementType]:
    """Every declaration, in registration order."""
    return iter(list(_REGISTRY.values()))


def type_names() -> list[str]:
    """Every type name, in registration order."""
    return list(_REGISTRY)


def names_in(category: str) -> frozenset[str]:
    """Type names of one category."""
    return frozenset(n for n, s in _REGISTRY.items() if s.category == category)


# ---------------------------------------------------------------------------
# helpers of the law functions


def law_error(element: Element | None, message: str, hint: str | None = None) -> DerivationError:
    """A :class:`DerivationError` located at ``element``."""
    where = ""
    if element is not None:
        loc = element.location
        where = f"{loc}: " if loc.file or loc.line else ""
    text = where + message
    if hint:
        text += f" (hint: {hint})"
    return DerivationError(text)


def parameter_value(el: Element, params: set) -> sympy.Expr:
    """The parameter expression of an element that needs one (checked)."""
    value = el.value
    if value is None:
        raise law_error(el, f"{el.type} element {el.name!r} has no value",
                        "give it a value or a parameter name")
    if value in params:
        return value  # a parameter's symbol: its free symbols are itself
    extra = value.free_symbols - params
    if extra:
        raise law_error(el, f"the value of {el.type} element {el.name!r} reads "
                            f"{', '.join(sorted(map(str, extra)))}, which are not parameters; only "
                            f"modulated sources (MSe, MSf) may depend on outputs or signals",
                        "make the value a parameter expression")
    return value


def nonzero(el: Element, value: sympy.Expr, role: str) -> sympy.Expr:
    if value.is_zero:
        raise law_error(el, f"{el.type} element {el.name!r} has value 0, but its causality "
                            f"divides by it ({role})", "give it a non-zero value or change the model")
    return value


def one_bond(el: Element, bonds: list[Bond]) -> Bond:
    if len(bonds) != 1:
        raise law_error(el, f"{el.type} element {el.name!r} must have exactly one bond, "
                            f"has {len(bonds)}")
    return bonds[0]


def in_out(el: Element, bonds: list[Bond]) -> tuple[Bond, Bond]:
    ins = [b for b in bonds if b.head == el.name]
    outs = [b for b in bonds if b.tail == el.name]
    if len(ins) != 1 or len(outs) != 1:
        raise law_error(el, f"{el.type} {el.name!r} needs one bond in and one bond out, has "
                            f"{len(ins)} in and {len(outs)} out", "orient its bonds j -> TF -> j")
    return ins[0], outs[0]


def _sign(b: Bond, el: Element) -> sympy.Expr:
    # One-port sign: inward flow is +f for j -> X, -f for X -> j.
    return _ls._ONE if b.head == el.name else _ls._MINUS_ONE


# ---------------------------------------------------------------------------
# laws of the built-in types: causal equations


def _source_law(ctx, el, bonds) -> None:
    spec = element_type(el.type)
    b = one_bond(el, bonds)
    flow_source = spec.imposes == "flow"
    imposes_effort = not ctx.stroke(b, el)
    if imposes_effort == flow_source:
        raise law_error(el, f"source {el.name!r} imposes {spec.imposes} but the causality of "
                            f"bond {b.name!r} disagrees (causal conflict)",
                        "run 'hybond lint' on the model")
    if ctx.model.is_modulated(el):
        terms = ctx.modulated_terms(el)
    else:
        terms = {("u", ctx.input_index[el.name]): _ls._ONE}
    ctx.define(("f" if flow_source else "e", b.name), terms, el)


def _resistor_law(ctx, el, bonds) -> None:
    b = one_bond(el, bonds)
    e, f, s = ("e", b.name), ("f", b.name), _sign(b, el)
    r = parameter_value(el, ctx.params)
    if ctx.stroke(b, el):   # R receives effort: f = e / R, signed
        ctx.define(f, {e: _ls._times(s, _ls._reciprocal(nonzero(el, r, "conductance causality f = e/R")))}, el)
    else:
        ctx.define(e, {f: _ls._times(s, r)}, el)


def _storage_law(ctx, el, bonds) -> None:
    """C (``q = C e``, ``dq/dt = f``) and I (``p = I f``, ``dp/dt = e``)."""
    b = one_bond(el, bonds)
    law = element_type(el.type).storage
    e, f, s = ("e", b.name), ("f", b.name), _sign(b, el)
    v = parameter_value(el, ctx.params)
    energy = ctx.energy
    # The C form in the co-energy/energy variables of the stroke side; the I
    # form is its dual (effort <-> flow) with the sign on the flow.
    assert law is not None  # a storage type declares its storage law
    cap = not law.integral_at
    if el.name in ctx.state_index:
        k = ctx.state_index[el.name]
        x, xdot = ("x", k), ("xdot", k)
        if cap:     # e = q / C, dq/dt = inward flow
            ctx.define(e, {x: _ls._reciprocal(nonzero(el, v, "e = q/C")) if energy else _ls._ONE}, el)
            ctx.define(xdot, {f: s if energy else _ls._times(s, _ls._reciprocal(nonzero(el, v, "de/dt = f/C")))}, el)
        else:       # f_in = p / I, dp/dt = e
            ctx.define(f, {x: _ls._times(s, _ls._reciprocal(nonzero(el, v, "f = p/I"))) if energy else s}, el)
            ctx.define(xdot, {e: _ls._ONE if energy else _ls._reciprocal(nonzero(el, v, "df/dt = e/I"))}, el)
    elif el.name in ctx.derivative:
        # Derivative causality: the imposed co-energy variable fixes the
        # energy variable, whose derivative is the element's output.
        if cap:     # q = C e  ->  f_in = C de/dt
            ctx.define(f, {e: _ls._times(s, v)}, el, derivative_of=e)
        else:       # p = I f_in  ->  e = I d(f_in)/dt
            ctx.define(e, {f: _ls._times(s, v)}, el, derivative_of=f)
    else:
        raise law_error(el, f"storage element {el.name!r} is neither a state nor in "
                            f"derivative causality in mode {ctx.mode!r}",
                        "run 'hybond lint' to see the causality problem")


def _junction_law(ctx, el, bonds) -> None:
    effort_junction = el.type == "0"
    if not bonds:
        raise law_error(el, f"junction {el.name!r} has no power bond")
    if el.name in ctx.off:
        for b in bonds:
            ctx.define(("e" if effort_junction else "f", b.name), {}, el, zero_by_switch=True)
        return
    # 0-junction: the one bond that imposes the common effort has its stroke
    # at the junction; 1-junction: the one that imposes the common flow has it
    # at the other end.
    name = el.name
    strokes = ctx.strokes
    try:  # ctx.stroke(b, el) of each bond, read directly
        strong = [b for b in bonds if (strokes[b.name] == name) == effort_junction]
    except KeyError:  # a bond without a stroke: ctx.stroke says which
        strong = [b for b in bonds if ctx.stroke(b, el) == effort_junction]
    if len(strong) != 1:
        what = "effort" if effort_junction else "flow"
        names = ", ".join(b.name for b in strong) or "none"
        raise law_error(el, f"{el.type}-junction {el.name!r} must have exactly one bond imposing "
                            f"its common {what}; bonds imposing it: {names} (causal conflict)",
                        "run 'hybond lint' on the model")
    (s,) = strong
    common, balance = ("e", "f") if effort_junction else ("f", "e")
    one = _ls._ONE
    define = ctx.define
    # The copies of the common variable share one terms dict (definitions are read only).
    copy = {(common, s.name): one}
    for b in bonds:
        if b is not s:
            define((common, b.name), copy, el)
    # sum(sgn * var) = 0 solved for the strong bond's variable: the sign of
    # b's term is -sgn(s) sgn(b), sgn = +1 for a bond into the junction
    # (the singletons -1 and 1 that -sgn[s] * sgn[b] gives in sympy).
    into_s = s.head == name
    for b in bonds:  # as a sign table by bond name would: the last bond of s's name
        if b.name == s.name:
            into_s = b.head == name
    ctx.define((balance, s.name), {(balance, b.name): (_ls._MINUS_ONE if (b.head == name) == into_s
                                                       else one)
                                   for b in bonds if b is not s}, el)


def _tf_law(ctx, el, bonds) -> None:
    bi, bo = in_out(el, bonds)
    m = parameter_value(el, ctx.params)
    ei, fi, eo, fo = ("e", bi.name), ("f", bi.name), ("e", bo.name), ("f", bo.name)
    si, so = ctx.stroke(bi, el), ctx.stroke(bo, el)
    # e_in = m e_out, f_out = m f_in
    if si and not so:
        inv = _ls._reciprocal(nonzero(el, m, "e_out = e_in/m"))
        ctx.define(eo, {ei: inv}, el)
        ctx.define(fi, {fo: inv}, el)
    elif so and not si:
        ctx.define(ei, {eo: m}, el)
        ctx.define(fo, {fi: m}, el)
    else:
        raise law_error(el, f"TF {el.name!r} must pass the effort through (one stroke at it, one "
                            f"away), the causality has {'both' if si else 'no'} strokes at it",
                        "run 'hybond lint' on the model")


def _gy_law(ctx, el, bonds) -> None:
    bi, bo = in_out(el, bonds)
    m = parameter_value(el, ctx.params)
    ei, fi, eo, fo = ("e", bi.name), ("f", bi.name), ("e", bo.name), ("f", bo.name)
    si, so = ctx.stroke(bi, el), ctx.stroke(bo, el)
    # e_in = r f_out, e_out = r f_in
    if si and so:
        inv = _ls._reciprocal(nonzero(el, m, "f = e/r"))
        ctx.define(fi, {eo: inv}, el)
        ctx.define(fo, {ei: inv}, el)
    elif not si and not so:
        ctx.define(ei, {fo: m}, el)
        ctx.define(eo, {fi: m}, el)
    else:
        raise law_error(el, f"GY {el.name!r} must receive or impose both efforts; the causality "
                            f"mixes them", "run 'hybond lint' on the model")


def _detector_law(ctx, el, bonds) -> None:
    from .equations import Definition  # the law is written into the definitions directly

    model = ctx.model
    spec = element_type(el.type)
    all_bonds = model.bonds_of(el.name)
    if len(all_bonds) != 1:
        raise law_error(el, f"detector {el.name!r} must have exactly one bond, has "
                            f"{len(all_bonds)}")
    j = model.elements[all_bonds[0].other(el.name)]
    want = spec.detects
    if j.type != want:
        what = "effort" if want == "0" else "flow"
        raise law_error(el, f"{el.type} {el.name!r} is attached to {j.label}; it must sit on a "
                            f"{want}-junction, whose {what} is common to all its bonds",
                        f"attach it to a {want}-junction")
    y = ("y", el.name)
    if j.name in ctx.off:
        ctx.defs[y] = Definition({}, el.name)
        return
    common = "e" if want == "0" else "f"
    power = [b for b in model.bonds_of(j.name) if b.name not in ctx.detector_bond]
    if not power:
        raise law_error(el, f"detector {el.name!r} sits on junction {j.name!r}, which has no "
                            f"power bond")
    # Any power bond of the junction carries the common variable; the first
    # keeps the dependency chain short.
    ctx.defs[y] = Definition({(common, power[0].name): _ls._ONE}, el.name)


# ---------------------------------------------------------------------------
# signal-graph edges (causal paths): effort node 2 b, flow node 2 b + 1


def _junction_edges(adj, n, bonds, st, effort_junction: bool) -> None:
    strong = [b for b in bonds if (st[b] == n) == effort_junction]
    if len(strong) != 1:
        return  # a conflict: reported elsewhere, no causal meaning
    s = strong[0]
    for b in bonds:
        if b != s:
            if effort_junction:
                adj[2 * s].append(2 * b)
                adj[2 * b + 1].append(2 * s + 1)
            else:
                adj[2 * s + 1].append(2 * b + 1)
                adj[2 * b].append(2 * s)


def _resistor_edges(adj, n, bonds, st) -> None:
    if len(bonds) == 1:
        b = bonds[0]
        if st[b] == n:
            adj[2 * b].append(2 * b + 1)
        else:
            adj[2 * b + 1].append(2 * b)


def _tf_edges(adj, n, bonds, st) -> None:
    if len(bonds) == 2:
        b1, b2 = bonds
        at1, at2 = st[b1] == n, st[b2] == n
        if at1 != at2:
            i, o = (b1, b2) if at1 else (b2, b1)
            adj[2 * i].append(2 * o)
            adj[2 * o + 1].append(2 * i + 1)


def _gy_edges(adj, n, bonds, st) -> None:
    if len(bonds) == 2:
        b1, b2 = bonds
        at1, at2 = st[b1] == n, st[b2] == n
        if at1 == at2:
            if at1:
                adj[2 * b1].append(2 * b2 + 1)
                adj[2 * b2].append(2 * b1 + 1)
            else:
                adj[2 * b1 + 1].append(2 * b2)
                adj[2 * b2 + 1].append(2 * b1)


# ---------------------------------------------------------------------------
# numeric constraint rows (re-initialisation): ctx.eq(w, z=None, u=None),
# ctx.E(b) / ctx.F(b) the effort / flow column of bond b


def _junction_rows(ctx, el, bonds) -> None:
    T = el.type
    if el.name in ctx.off:
        for bb in bonds:
            ctx.eq({ctx.F(bb) if T == "1" else ctx.E(bb): 1.0})
        return
    common, summed = (ctx.E, ctx.F) if T == "0" else (ctx.F, ctx.E)
    for bb in bonds[1:]:
        ctx.eq({common(bonds[0]): 1.0, common(bb): -1.0})
    ctx.eq({summed(bb): (1.0 if bb.head == el.name else -1.0) for bb in bonds})


def _two_port_rows(ctx, el, bonds) -> None:
    ins = [bb for bb in bonds if bb.head == el.name]
    outs = [bb for bb in bonds if bb.tail == el.name]
    bi, bo = (ins[0], outs[0]) if len(ins) == 1 and len(outs) == 1 else (bonds[0], bonds[-1])
    m = ctx.val(el)
    E, F = ctx.E, ctx.F
    if element_type(el.type).causality == "one_at":   # TF, MTF
        ctx.eq({E(bi): 1.0, E(bo): -m})
        ctx.eq({F(bo): 1.0, F(bi): -m})
    else:
        ctx.eq({E(bi): 1.0, F(bo): -m})
        ctx.eq({E(bo): 1.0, F(bi): -m})


def _resistor_rows(ctx, el, bonds) -> None:
    b = bonds[0]
    s = 1.0 if b.head == el.name else -1.0
    ctx.eq({ctx.E(b): 1.0, ctx.F(b): -ctx.val(el) * s})


def _storage_rows(ctx, el, bonds) -> None:
    b = bonds[0]
    law = element_type(el.type).storage
    assert law is not None  # a storage type declares its storage law
    if law.integral_at:   # I: inward flow = p / I
        s = 1.0 if b.head == el.name else -1.0
        ctx.eq({ctx.F(b): s}, z={ctx.six[el.name]: 1.0 / ctx.val(el)})
    else:                 # C: effort = q / C
        ctx.eq({ctx.E(b): 1.0}, z={ctx.six[el.name]: 1.0 / ctx.val(el)})


def _source_rows(ctx, el, bonds) -> None:
    # Modulated sources are left free (no equation), see bondgraph.reinit.
    if el.name in ctx.uix:
        b = bonds[0]
        col = ctx.E(b) if element_type(el.type).imposes == "effort" else ctx.F(b)
        ctx.eq({col: 1.0}, u={ctx.uix[el.name]: 1.0})


def _detector_rows(ctx, el, bonds) -> None:
    # The activated bond carries no power: zero flow into a De, zero effort on a Df.
    b = bonds[0]
    ctx.eq({ctx.F(b) if element_type(el.type).detects == "0" else ctx.E(b): 1.0})


# ---------------------------------------------------------------------------
# the built-in types

def _nl(name: str):
    """The nonlinear writer ``name`` of :mod:`bondgraph.nonlinear` (imported when used)."""
    def writer(ctx, el, bonds):
        from . import nonlinear
        return getattr(nonlinear, name)(ctx, el, bonds)
    writer.__name__ = name
    return writer


_SOURCE = dict(category="source", ports="one", value="optional", law=_source_law,
               origin=True, constraints=_source_rows, nonlinear=_nl("source_equations"))
_MOD = frozenset({"parameters", "outputs", "signals", "time"})
_LAW = frozenset({"parameters", "outputs", "signals", "time"})

for _spec in (
    ElementType("Se", title="effort source: an input u named after the element",
                causality="all_away", imposes="effort", unmodulated_hint="MSe", **_SOURCE),
    ElementType("Sf", title="flow source: an input u named after the element",
                causality="all_at", imposes="flow", unmodulated_hint="MSf", **_SOURCE),
    ElementType("MSe", title="modulated effort source (value over parameters, outputs, signals)",
                causality="all_away", imposes="effort", modulated=True, reads=_MOD,
                linear_if_parametric=True, **_SOURCE),
    ElementType("MSf", title="modulated flow source (value over parameters, outputs, signals)",
                causality="all_at", imposes="flow", modulated=True, reads=_MOD,
                linear_if_parametric=True, **_SOURCE),
    ElementType("R", category="resistor", title="resistor e = R f", ports="one",
                causality="free", value="required", parametric=True, law=_resistor_law,
                preferred="resistance", preferred_at=False, edges=_resistor_edges,
                constraints=_resistor_rows, side=-1, law_reads=_LAW,
                nonlinear=_nl("resistor_equations")),
    ElementType("C", category="storage", title="capacitor q = C e, dq/dt = f", ports="one",
                causality="free", value="required", parametric=True, law=_storage_law,
                preferred="integral", preferred_at=False, origin=True,
                storage=StorageLaw("q", "e", integral_at=False), constraints=_storage_rows,
                side=1, law_reads=_LAW, nonlinear=_nl("storage_equations")),
    ElementType("I", category="storage", title="inertia p = I f, dp/dt = e", ports="one",
                causality="free", value="required", parametric=True, law=_storage_law,
                preferred="integral", preferred_at=True, origin=True,
                storage=StorageLaw("p", "f", integral_at=True), constraints=_storage_rows,
                side=1, law_reads=_LAW, nonlinear=_nl("storage_equations")),
    ElementType("TF", category="two_port", title="transformer e_in = m e_out, f_out = m f_in",
                ports="in_out", causality="one_at", value="required", parametric=True,
                law=_tf_law, edges=_tf_edges, constraints=_two_port_rows),
    ElementType("GY", category="two_port", title="gyrator e_in = r f_out, e_out = r f_in",
                ports="in_out", causality="equal", value="required", parametric=True,
                law=_gy_law, edges=_gy_edges, constraints=_two_port_rows),
    ElementType("MTF", category="two_port",
                title="modulated transformer: TF whose modulus reads outputs, signals, t",
                ports="in_out", causality="one_at", value="required", parametric=True,
                reads=_MOD, linear_if_parametric=True, law=_tf_law, edges=_tf_edges,
                constraints=_two_port_rows, nonlinear=_nl("two_port_equations")),
    ElementType("MGY", category="two_port",
                title="modulated gyrator: GY whose ratio reads outputs, signals, t",
                ports="in_out", causality="equal", value="required", parametric=True,
                reads=_MOD, linear_if_parametric=True, law=_gy_law, edges=_gy_edges,
                constraints=_two_port_rows, nonlinear=_nl("two_port_equations")),
    ElementType("0", category="junction", title="0-junction: common effort, flows sum to zero",
                ports="many", causality="one_at", value="none", off_causality="all_away",
                law=_junction_law,
                edges=lambda adj, n, bonds, st: _junction_edges(adj, n, bonds, st, True),
                constraints=_junction_rows),
    ElementType("1", category="junction", title="1-junction: common flow, efforts sum to zero",
                ports="many", causality="one_away", value="none", off_causality="all_at",
                law=_junction_law,
                edges=lambda adj, n, bonds, st: _junction_edges(adj, n, bonds, st, False),
                constraints=_junction_rows),
    ElementType("De", category="detector", title="effort detector on a 0-junction: output y",
                ports="detector", causality="free", value="none", detects="0",
                detector_at=True, law=_detector_law, constraints=_detector_rows),
    ElementType("Df", category="detector", title="flow detector on a 1-junction: output y",
                ports="detector", causality="free", value="none", detects="1",
                detector_at=False, law=_detector_law, constraints=_detector_rows),
):
    register(_spec)
del _spec

#: The built-in type names (the registry may hold more).
BUILTIN_TYPES = tuple(type_names())


# ---------------------------------------------------------------------------
# JSON Schema of an element


def _enum(names: list[str]) -> list:
    # YAML reads an unquoted 0 or 1 as an integer; the loader accepts both,
    # listed right after the junction names.
    out: list = list(names)
    ints = [int(n) for n in names if n in ("0", "1")]
    if ints:
        last = max(i for i, n in enumerate(out) if n in ("0", "1"))
        out[last + 1:last + 1] = ints
    return out


def element_schema() -> dict:
    """The ``$defs/element`` part of the model-file JSON Schema, from the registry."""
    specs = list(registered())
    names = [s.name for s in specs]
    groups: dict[str, list[str]] = {}
    for s in specs:
        groups.setdefault(s.category, []).append(s.name)
    plural = {"source": "sources", "storage": "storage", "resistor": "resistors",
              "two_port": "two-ports", "junction": "junctions", "detector": "detectors"}
    desc = "; ".join(f"{' '.join(v)} {plural[k]}" for k, v in groups.items()) + "."
    required = [s.name for s in specs if s.value == "required"]
    refused = [s.name for s in specs if s.value == "none"]
    junctions = [s.name for s in specs if s.category == "junction"]
    return {
        "type": "object",
        "required": ["type"],
        "additionalProperties": False,
        "properties": {
            "type": {"enum": _enum(names), "description": desc},
            "value": {"$ref": "#/$defs/value"},
            "law": {"type": "string", "minLength": 3, "maxLength": 2000,
                    "description": "Nonlinear law of an R (e, f), C (e, q) or I (f, p): "
                                   "'f = Kv*sign(e)*sqrt(abs(e))'."},
            "switch": {"type": "boolean",
                       "description": "Junctions only: can be turned off per mode."},
            "unit": {"type": "string"},
            "description": {"type": "string"},
            "pos": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2,
                    "description": "Drawing position hint [x, y]."},
        },
        "allOf": [
            {"if": {"properties": {"type": {"enum": _enum(required)}},
                    "not": {"required": ["law"]}},
             "then": {"required": ["value"]}},
            {"if": {"properties": {"type": {"enum": _enum(refused)}}},
             "then": {"not": {"required": ["value"]}}},
            {"if": {"not": {"properties": {"type": {"enum": _enum(junctions)}}}},
             "then": {"not": {"required": ["switch"]}}},
        ],
    }
