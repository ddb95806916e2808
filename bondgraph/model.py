"""The in-memory bond graph: elements, bonds, parameters, modes and automaton.

This module only *holds* a model; reading files lives in :mod:`bondgraph.loader`,
algorithms (causality, derivation, simulation) are functions over a
:class:`BondGraph` in their own modules, networkx style.

Conventions
-----------
* A bond ``tail -> head`` carries positive power from ``tail`` to ``head``
  (the half-arrow is drawn at ``head``).
* Every name (element, bond, parameter, signal, mode) is a Python-style
  identifier, except junction *types* ``"0"`` and ``"1"``. Element names and
  parameter names live in separate namespaces (``R1`` may be both an element and
  the parameter giving its value); detector and signal names share the
  expression namespace with parameters and must not clash with them.
* Order is meaningful and kept from the file: states follow the order of the
  storage elements, inputs the order of the (unmodulated) sources then
  ``signals``, outputs the order of the detectors.
* Element values are sympy expressions over :attr:`Parameter.symbol`. A literal
  number given for an R, C, I, TF or GY becomes an *implicit* parameter named
  after the element, so derived matrices stay symbolic.
* Source values (``Se``, ``Sf``, unmodulated ``MSe``/``MSf``) are the nominal value
  of the input named after the element; a modulated source's value is an
  expression over parameters, detector names (outputs) and signals.
"""
from __future__ import annotations

import gc
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import FrozenInstanceError, dataclass, field
from functools import cached_property
from functools import partial
from itertools import count, repeat
from operator import itemgetter
from typing import TYPE_CHECKING, Any

from ._lazy import lazy_module
from .elements import BUILTIN_TYPES, element_type, is_known, names_in
from .errors import Location, ModelError, ParameterError, Problem, with_location

from .light_expressions import LightExpr, is_number, names_of

if TYPE_CHECKING:
    import networkx as nx
    import sympy
else:  # imported on first use: loading and lint run without sympy
    sympy = lazy_module("sympy", globals())

__all__ = [
    "Law", "TIME", "port_symbol", "ELEMENT_TYPES", "SOURCE_TYPES", "STORAGE_TYPES", "JUNCTION_TYPES",
    "DETECTOR_TYPES", "TWO_PORT_TYPES", "Parameter", "Element", "Bond", "Signal",
    "Mode", "Guard", "Transition", "Automaton", "BondGraph", "DEFAULT_MODE",
    "symbol", "make_bonds", "make_elements", "resolve_parameter_values",
]

# The built-in types by category, kept for callers that test membership; the
# stages themselves read :mod:`bondgraph.elements`, which may hold more types.
SOURCE_TYPES = names_in("source")
STORAGE_TYPES = names_in("storage")
JUNCTION_TYPES = names_in("junction")
DETECTOR_TYPES = names_in("detector")
TWO_PORT_TYPES = names_in("two_port")
ONE_PORT_TYPES = SOURCE_TYPES | STORAGE_TYPES | names_in("resistor")
ELEMENT_TYPES = frozenset(BUILTIN_TYPES)

#: Name of the single mode of a model file without ``modes:``.
DEFAULT_MODE = "default"


def symbol(name: str) -> sympy.Symbol:
    """The sympy symbol hybond uses for a parameter, output or signal name."""
    # Memoized: sympy's own cache holds 1000 entries, so on a model with more
    # names every Symbol(name, real=True) was built anew (~30 us each, a
    # sixth of deriving a 10^4-stage ladder). Same object for the same name,
    # as sympy's cache gives for the names it still holds.
    s = _SYMBOLS.get(name)
    if s is None:
        if len(_SYMBOLS) >= _MAX_SYMBOLS:
            _SYMBOLS.clear()
        s = _SYMBOLS[name] = _real_symbol(name)
    return s


def _real_symbol(name: str) -> Any:
    # fast_sympy.real_symbol (sympy's Symbol(name, real=True), built directly),
    # bound on first use: importing it imports sympy.
    global _real_symbol
    from .fast_sympy import real_symbol as _real_symbol
    return _real_symbol(name)


_SYMBOLS: dict[str, Any] = {}
_MAX_SYMBOLS = 1 << 20


#: Name of time in expressions (sources, laws, guards).
TIME_NAME = "t"


def __getattr__(name: str):
    # TIME, the symbol ``t`` of expressions that may read it, is a sympy
    # object: made on first use so that importing this module needs no sympy.
    if name == "TIME":
        value = globals()["TIME"] = symbol(TIME_NAME)
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_NO_DEFAULT = object()
_NOWHERE = Location()
# The fields of Bond / Element by position (C-level, for passes over 10^6).
_NAME, _TAIL, _HEAD = itemgetter(0), itemgetter(1), itemgetter(2)
_tuple_new = tuple.__new__

try:  # namedtuple's C-level field descriptor: ~2x faster to read than a property
    from collections import _tuplegetter  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover  (another implementation)
    _tuplegetter = None


def _field(index: int, doc: str | None = None) -> Any:
    """The descriptor of field ``index`` of a tuple subclass (Element, Bond)."""
    if _tuplegetter is not None:
        return _tuplegetter(index, doc)
    return property(itemgetter(index), doc=doc)  # pragma: no cover


class _Record(tuple):
    """A tuple of fields with the semantics of a frozen ``eq=False`` dataclass:
    compared and hashed by identity (not a tuple's value), assignment raises
    ``FrozenInstanceError``, pickled by its fields. Base of :class:`Element` and
    :class:`Bond`."""

    __slots__ = ()

    __eq__ = object.__eq__
    __ne__ = object.__ne__
    __hash__ = object.__hash__

    def __getnewargs__(self) -> tuple:
        return tuple(self)

    def __setattr__(self, name: str, value: Any) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")


class _SympyField:
    """A dataclass field that may hold a :class:`~bondgraph.light_expressions.LightExpr`.

    Reading it gives the sympy form (built on first read); :func:`raw_field`
    gives what is stored, so that loading and lint never build sympy.
    """

    def __init__(self, default: Any = _NO_DEFAULT):
        self.default = default

    def __set_name__(self, owner, name: str) -> None:
        self.key = "_raw_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            if self.default is _NO_DEFAULT:
                raise AttributeError(self.key)  # dataclasses: no default
            return self.default
        value = obj.__dict__[self.key]
        return value.sympy() if isinstance(value, LightExpr) else value

    def __set__(self, obj, value) -> None:
        obj.__dict__[self.key] = value


class DeferredValue:
    """A parameter value computed on first read (from the sympy form of its definition).

    ``check`` is the double-precision value the loader checked (finite), from
    the light form; the stored value is computed as the full path computes it.
    """

    __slots__ = ("check", "compute")

    def __init__(self, check: float, compute: Callable[[], float]):
        self.check, self.compute = check, compute

    def value(self) -> float:
        try:
            return float(self.compute())
        except (ArithmeticError, ValueError, TypeError, KeyError):
            return self.check

    def __reduce__(self):
        return float, (self.value(),)  # pickled (multiprocessing, dask) as the number


class _ValueField(_SympyField):
    def __get__(self, obj, owner=None):
        if obj is None:
            return super().__get__(obj, owner)
        value = obj.__dict__[self.key]
        if isinstance(value, DeferredValue):
            obj.__dict__[self.key] = value = value.value()
        return value


def raw_field(obj: Any, name: str) -> Any:
    """What a model object stores in field ``name``: a LightExpr, a sympy object, a number..."""
    if isinstance(obj, _Record):  # Element, Bond: a tuple of fields, no __dict__
        value = getattr(obj, "_raw_" + name, _NO_DEFAULT)
    else:
        try:
            value = obj.__dict__.get("_raw_" + name, _NO_DEFAULT)
        except AttributeError:  # another object without a __dict__
            value = getattr(obj, "_raw_" + name, _NO_DEFAULT)
    if value is _NO_DEFAULT:
        return getattr(obj, name)
    if isinstance(value, DeferredValue):
        return value.check
    return value


def port_symbol(name: str) -> sympy.Symbol:
    """The symbol of a port or state variable (``e f q p``) in a constitutive law.

    Distinct from :func:`symbol` (``@e`` is no identifier), so a law's ``e`` is
    never a parameter named ``e``.
    """
    return sympy.Symbol("@" + name, real=True)


@dataclass(frozen=True, eq=False)
class Law:
    """A constitutive law written ``output = expr`` for an element's port variables.

    Attributes
    ----------
    text : str
        As written, e.g. ``"f = Kv*sign(e)*sqrt(abs(e))"``.
    output : str
        The variable the law gives (``e``, ``f``, ``q`` or ``p``).
    expr : sympy.Expr
        Over :func:`port_symbol` of the element's other variables, parameters,
        outputs, signals and :data:`TIME`.
    """

    text: str
    output: str
    expr: sympy.Expr
    location: Location = Location()

    @property
    def relation(self) -> sympy.Expr:
        """``output - expr``, zero on the law."""
        return port_symbol(self.output) - self.expr


@dataclass(frozen=True, eq=False, init=False)
class Parameter:
    """A named model parameter.

    Attributes
    ----------
    name : str
    symbol : sympy.Symbol
    expr : sympy.Expr
        Its definition: a number, or an expression over other parameters'
        symbols (a *derived* parameter such as ``Rh = R/(rho*g)``).
    value : float
        Numeric value, every reference resolved.
    unit, description : str or None
    implicit : bool
        Created by the loader for a literal element value.
    tolerance : (float, float) or None
        Interval the real value may lie in (``tolerance: 5%``, ``0.2`` or
        ``[low, high]`` in the file); None when not declared. Robust
        diagnosis bounds its residuals over it.
    """

    name: str
    symbol: sympy.Symbol = _SympyField()
    expr: sympy.Expr = _SympyField()
    value: float = _ValueField()  # type: ignore[assignment]
    unit: str | None = None
    description: str | None = None
    implicit: bool = False
    location: Location = Location()
    tolerance: tuple[float, float] | None = None

    # The generated frozen-dataclass __init__ sets each field through
    # object.__setattr__; filling __dict__ directly gives the same object in
    # less than half the time, same memory (a large model has one per element).
    def __init__(self, name: str, symbol: Any, expr: Any, value: Any,
                 unit: str | None = None, description: str | None = None,
                 implicit: bool = False, location: Location = _NOWHERE,
                 tolerance: tuple[float, float] | None = None) -> None:
        d = self.__dict__
        d["name"] = name
        d["_raw_symbol"] = symbol
        d["_raw_expr"] = expr
        d["_raw_value"] = value
        d["unit"] = unit
        d["description"] = description
        d["implicit"] = implicit
        d["location"] = location
        d["tolerance"] = tolerance

    @property
    def derived(self) -> bool:
        return not is_number(raw_field(self, "expr"))


class Element(_Record):
    """A bond-graph element (node of :attr:`BondGraph.graph`).

    Attributes
    ----------
    name : str
    type : str
        A registered type (:mod:`bondgraph.elements`; built in: :data:`ELEMENT_TYPES`).
    value : sympy.Expr or None
        See the module conventions. None for junctions, detectors and
        unmodulated sources without a nominal value (taken as 0).
    law : Law or None
        A nonlinear constitutive law (R, C, I), instead of ``value``.
    switch : bool
        Junctions only: can be turned off per mode.
    pos : tuple of float or None
        Optional drawing position hint ``(x, y)``.
    unit, description : str or None
    location : Location

    Notes
    -----
    Immutable, compared and hashed by identity, like the frozen dataclass it
    was. Stored as a tuple of its fields (in the order above, ``value`` as
    given: a LightExpr stays light until ``value`` is read) so that
    :func:`make_elements` builds 10^6 of them in one C-level pass, at 112
    bytes each instead of 224 (an object with a ``__dict__``). Being a tuple
    is an implementation detail: read the fields by name.
    """

    __slots__ = ()

    def __new__(cls, name: str, type: str, value: Any = None, switch: bool = False,
                law: Law | None = None, unit: str | None = None,
                description: str | None = None, pos: tuple[float, float] | None = None,
                location: Location = _NOWHERE) -> Element:
        return _tuple_new(cls, (name, type, value, switch, law, unit, description, pos,
                                location))

    if TYPE_CHECKING:
        name: str
        type: str
        switch: bool
        law: Law | None
        unit: str | None
        description: str | None
        pos: tuple[float, float] | None
        location: Location
        _raw_value: Any
    else:
        name = _field(0, "Element name.")
        type = _field(1, "Element type name.")
        _raw_value = _field(2, "The value as stored (LightExpr, sympy, None).")
        switch = _field(3, "Junctions only: can be turned off per mode.")
        law = _field(4, "Nonlinear constitutive law or None.")
        unit = _field(5)
        description = _field(6)
        pos = _field(7, "Drawing position hint or None.")
        location = _field(8)

    @property
    def value(self) -> sympy.Expr | None:
        """The value as a sympy expression (built on first read from a light form)."""
        v = self[2]
        return v.sympy() if isinstance(v, LightExpr) else v

    def __repr__(self) -> str:
        return ("Element(" + ", ".join(f"{f}={getattr(self, f)!r}" for f in _ELEMENT_FIELDS)
                + ")")

    @property
    def category(self) -> str | None:
        """The category of its type (:data:`bondgraph.elements.CATEGORIES`), None if unknown."""
        return element_type(self.type).category if is_known(self.type) else None

    @property
    def is_junction(self) -> bool:
        return self.category == "junction"

    @property
    def is_source(self) -> bool:
        return self.category == "source"

    @property
    def is_storage(self) -> bool:
        return self.category == "storage"

    @property
    def is_detector(self) -> bool:
        return self.category == "detector"

    @property
    def label(self) -> str:
        """Label as drawn: ``Se:U``, ``R:Ra``, ``1``, ``0``..."""
        return self.type if self.is_junction else f"{self.type}:{self.name}"


_ELEMENT_FIELDS = ("name", "type", "value", "switch", "law", "unit", "description", "pos",
                   "location")
#: Field name -> C-level getter of that field of an Element (for passes over
#: 10^6 elements; ``value`` gives the stored form, as :func:`raw_field`).
ELEMENT_FIELD = {f: itemgetter(i) for i, f in enumerate(_ELEMENT_FIELDS)}


class Bond(_Record):
    """A power bond from ``tail`` to ``head`` (positive power in that direction).

    ``index`` is the bond's 0-based position in the file; ``name`` is the name
    given in the file or ``b<index+1>``.

    Notes
    -----
    Immutable, compared and hashed by identity, like the frozen dataclass it
    was; stored as the tuple ``(name, tail, head, index, location)`` so that
    :func:`make_bonds` builds 10^6 of them in one C-level pass (80 bytes
    each, as the slotted dataclass). Read the fields by name.
    """

    __slots__ = ()

    def __new__(cls, name: str, tail: str, head: str, index: int,
                location: Location = _NOWHERE) -> Bond:
        return _tuple_new(cls, (name, tail, head, index, location))

    if TYPE_CHECKING:
        name: str
        tail: str
        head: str
        index: int  # type: ignore[assignment]  # the field, over tuple.index
        location: Location
    else:
        name = _field(0)
        tail = _field(1)
        head = _field(2)
        index = _field(3)
        location = _field(4)

    def __repr__(self) -> str:
        return (f"Bond(name={self.name!r}, tail={self[1]!r}, head={self[2]!r}, "
                f"index={self[3]!r}, location={self[4]!r})")

    def other(self, element: str) -> str:
        """The element at the other end from ``element``."""
        if element == self[1]:
            return self[2]
        if element == self[2]:
            return self[1]
        raise KeyError(f"{element!r} is not an end of bond {self.name!r}")


@dataclass(frozen=True, eq=False)
class Signal:
    """An external signal (an input not tied to a source element)."""

    name: str
    unit: str | None = None
    description: str | None = None
    location: Location = Location()

    @property
    def symbol(self) -> sympy.Symbol:
        return symbol(self.name)


@dataclass(frozen=True, eq=False)
class Mode:
    """A mode of a switched model: the switched junctions that are off in it.

    ``parameters`` maps parameter names to the value they take in this mode
    (a sympy number or an expression over the model's parameters); the others
    keep their model value.
    """

    name: str
    off: tuple[str, ...] = ()
    description: str | None = None
    location: Location = Location()
    parameters: Mapping[str, sympy.Expr] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Guard:
    """A transition condition over outputs, e.g. ``l >= 1.5 and i < 3``.

    Attributes
    ----------
    text : str
        As written in the file.
    expr : sympy.Basic
        A sympy boolean (``Relational``, ``And``, ``Or``, ``Not``) over the
        output symbols.
    """

    text: str
    expr: sympy.Basic = _SympyField()
    location: Location = Location()

    @property
    def outputs(self) -> tuple[str, ...]:
        """Names of the outputs the guard reads, sorted."""
        return tuple(sorted(names_of(raw_field(self, "expr"))))

    def relations(self) -> list[sympy.Rel]:
        """The relational atoms, for root finding on ``lhs - rhs``."""
        return sorted(self.expr.atoms(sympy.Rel), key=sympy.default_sort_key)

    def compile(self, output_names: Sequence[str]) -> Callable[..., bool]:
        """A fast ``f(y) -> bool`` where ``y`` is a vector in ``output_names`` order."""
        syms = [symbol(n) for n in output_names]
        from .expressions import lambdify_numpy

        fn = lambdify_numpy(syms, self.expr)
        return lambda y: bool(fn(y))

    def evaluate(self, values: Mapping[str, float]) -> bool:
        """Truth value for the outputs in ``values`` (name -> number)."""
        subs = {symbol(k): v for k, v in values.items()}
        return bool(self.expr.subs(subs))


@dataclass(frozen=True, eq=False)
class Transition:
    """An automaton edge ``source -> target`` taken when ``guard`` holds."""

    source: str
    target: str
    guard: Guard
    location: Location = Location()


@dataclass(frozen=True, eq=False)
class Automaton:
    """The hybrid automaton driving the discrete state (mode)."""

    initial: str
    transitions: tuple[Transition, ...] = ()
    location: Location = Location()

    def transitions_from(self, mode: str) -> list[Transition]:
        return [t for t in self.transitions if t.source == mode]


@dataclass(eq=False)
class BondGraph:
    """A validated bond graph with its modes and automaton.

    Build it with :func:`bondgraph.load` / :func:`bondgraph.loads`, or directly
    from the parts (the constructor checks only structure: names and bond ends
    exist; :func:`bondgraph.validate` does the full checks the loader does).

    Attributes
    ----------
    name : str
    parameters : dict of str to Parameter, file order
    elements : dict of str to Element, file order
    bonds : list of Bond, file order
    signals : dict of str to Signal
    modes : dict of str to Mode
        Never empty: a model without ``modes:`` has the single mode
        :data:`DEFAULT_MODE` with nothing off. Iterating gives the mode names
        in file order.
    automaton : Automaton or None
    graph : networkx.DiGraph
        Nodes are element names (attribute ``element``), edges ``tail -> head``
        (attribute ``bond``).
    source : str or None
        Path of the file it was read from.
    """

    name: str
    elements: dict[str, Element]
    bonds: list[Bond]
    parameters: dict[str, Parameter] = field(default_factory=dict)
    signals: dict[str, Signal] = field(default_factory=dict)
    modes: dict[str, Mode] = field(default_factory=dict)
    automaton: Automaton | None = None
    description: str | None = None
    source: str | None = None
    location: Location = Location()

    def __post_init__(self) -> None:
        if isinstance(self.elements, (list, tuple)):
            els = self.elements
            self.elements = dict(zip(map(_NAME, els), els))
        if isinstance(self.parameters, (list, tuple)):
            self.parameters = {p.name: p for p in self.parameters}
        if isinstance(self.signals, (list, tuple)):
            self.signals = {s.name: s for s in self.signals}
        if isinstance(self.modes, (list, tuple)):
            self.modes = {m.name: m for m in self.modes}
        if not self.modes:
            self.modes = {DEFAULT_MODE: Mode(DEFAULT_MODE)}
        self.bonds = list(self.bonds)
        names = self.elements
        # The ends checked by looking up their element positions, which SCAP
        # (and anything else over integer indices) reads back from
        # _element_ends: on 10^6 bonds each pass over them is ~0.5 s of dict
        # look-ups, so there is one.
        try:
            self._set_ends()
        except KeyError:
            raise ModelError([Problem(f"bond {b.name!r} names unknown element {end!r}",
                                      b.location)
                              for b in self.bonds for end in (b.tail, b.head)
                              if end not in names]) from None

    def _set_ends(self) -> tuple[list[int], list[int]]:
        # A copy has the table of `elements` (no hashing, no resizing); then
        # each value set to the position: ~2x dict(zip(names, range(n))).
        index: dict[str, Any] = self.elements.copy()
        index.update(zip(self.elements, range(len(self.elements))))
        get = index.__getitem__
        ends = (list(map(get, map(_TAIL, self.bonds))), list(map(get, map(_HEAD, self.bonds))))
        # Kept without the index (~40 MB on 10^6 elements).
        self.__dict__["_ends"] = (self.bonds, len(self.bonds), self.elements,
                                  len(self.elements), ends)
        return ends

    def _element_ends(self) -> tuple[list[int], list[int]]:
        """``(tail, head)``: the positions in :attr:`elements` of every bond's tail
        and head (read-only; recomputed if the bonds or elements were replaced)."""
        c = self.__dict__.get("_ends")
        if (c is None or c[0] is not self.bonds or c[1] != len(self.bonds)
                or c[2] is not self.elements or c[3] != len(self.elements)):
            return self._set_ends()
        return c[4]

    @cached_property
    def graph(self) -> nx.DiGraph:
        """The elements and bonds as a networkx ``DiGraph`` (built on first use).

        Built lazily: the stages themselves read :meth:`bonds_of`, and the graph
        was two thirds of the time and most of the memory of building a large
        model (10^6 bonds: ~1 GB of networkx dictionaries).
        """
        import networkx as nx

        g = nx.DiGraph(name=self.name)
        for e in self.elements.values():
            g.add_node(e.name, element=e, type=e.type)
        for b in self.bonds:
            g.add_edge(b.tail, b.head, bond=b, name=b.name)
        return g

    # -- look-ups ---------------------------------------------------------
    @cached_property
    def _bond_by_name(self) -> dict[str, Bond]:
        return {b.name: b for b in self.bonds}

    @cached_property
    def _bonds_by_element(self) -> dict[str, list[Bond]]:
        out: dict[str, list[Bond]] = {n: [] for n in self.elements}
        for b in self.bonds:
            out[b.tail].append(b)
            out[b.head].append(b)
        return out

    def bond(self, name: str) -> Bond:
        return self._bond_by_name[name]

    def bonds_of(self, element: str) -> list[Bond]:
        """Bonds attached to ``element``, in file order."""
        return self._bonds_by_element[element]

    def elements_of_type(self, *types: str) -> list[Element]:
        return [e for e in self.elements.values() if e.type in types]

    # -- ordered views the derivation relies on ---------------------------
    def elements_of_category(self, category: str) -> list[Element]:
        # By the category's type names: the same elements as testing
        # e.category (a registry look-up per element, called several times
        # per model by validation and the outputs).
        types = names_in(category)
        try:
            return [e for e in self.elements.values() if e.type in types]
        except TypeError:  # an unhashable type (a programmatic model's mistake)
            return [e for e in self.elements.values() if e.category == category]

    @property
    def storage_elements(self) -> list[Element]:
        """Storage elements (C, I) in file order (candidate states)."""
        return self.elements_of_category("storage")

    @property
    def detectors(self) -> list[Element]:
        return self.elements_of_category("detector")

    @property
    def outputs(self) -> list[str]:
        """Output names (detector names), file order."""
        return [e.name for e in self.detectors]

    def is_modulated(self, element: Element | str) -> bool:
        """True for an MSe/MSf whose value reads outputs or signals."""
        e = self.elements[element] if isinstance(element, str) else element
        value = raw_field(e, "value")
        if value is None or not is_known(e.type) or not element_type(e.type).modulated:
            return False
        return not names_of(value) <= self.parameters.keys()

    @property
    def input_sources(self) -> list[Element]:
        """Sources that are inputs u: Se, Sf and unmodulated MSe/MSf, file order."""
        return [e for e in self.elements_of_category("source") if not self.is_modulated(e)]

    @property
    def inputs(self) -> list[str]:
        """Input names: input sources (by element name), then signals."""
        return [e.name for e in self.input_sources] + list(self.signals)

    @property
    def switches(self) -> list[str]:
        """Switched junctions, file order."""
        return [e.name for e in self.elements.values() if e.is_junction and e.switch]

    def resolve_mode(self, mode: str | None = None) -> str:
        """``mode``, or the automaton's initial mode, or the first mode."""
        if mode is None:
            if self.automaton is not None:
                return self.automaton.initial
            return next(iter(self.modes))
        if mode not in self.modes:
            raise ModelError(f"unknown mode {mode!r}; modes are {', '.join(self.modes)}")
        return mode

    def off_junctions(self, mode: str | None = None) -> frozenset[str]:
        """Switched junctions that are off in ``mode``."""
        return frozenset(self.modes[self.resolve_mode(mode)].off)

    def mode_parameters(self, mode: str | None = None) -> dict[str, Parameter]:
        """The parameters as they are in ``mode``: its ``parameters:`` applied.

        An overridden parameter becomes a plain one with the mode's value; a
        derived parameter that is not overridden follows the overridden ones.
        Returns :attr:`parameters` itself when the mode overrides nothing.
        """
        m = self.modes[self.resolve_mode(mode)]
        if not m.parameters:
            return self.parameters
        base = resolve_parameter_values(self.parameters)
        over = {n: float(sympy.sympify(e).xreplace(base)) for n, e in m.parameters.items()}
        values = resolve_parameter_values(self.parameters, over)
        out = {}
        for n, p in self.parameters.items():
            if n in over:
                out[n] = Parameter(p.name, p.symbol, sympy.Float(over[n]), over[n], p.unit,
                                   p.description, p.implicit, p.location)
            elif p.derived and values[p.symbol] != p.value:
                out[n] = Parameter(p.name, p.symbol, p.expr, values[p.symbol], p.unit,
                                   p.description, p.implicit, p.location)
            else:
                out[n] = p
        return out

    # -- parameters -------------------------------------------------------
    @property
    def symbols(self) -> dict[str, sympy.Symbol]:
        """Parameter name -> symbol."""
        return {p.name: p.symbol for p in self.parameters.values()}

    def parameter_values(self, overrides: Mapping[str, float] | None = None
                         ) -> dict[sympy.Symbol, float]:
        """Symbol -> numeric value, derived parameters recomputed from ``overrides``.

        ``overrides`` maps parameter names to numbers; a derived parameter that
        is not itself overridden follows the parameters it is defined from.
        """
        return resolve_parameter_values(self.parameters, overrides)

    def parameter_floats(self) -> dict[str, float]:
        """Parameter name -> value in double precision, computed without sympy.

        For checks (lint's plausibility): derived parameters are evaluated from
        their light form, equal to :meth:`parameter_values` up to rounding.

        Raises
        ------
        ValueError
            A value is not a finite number, or definitions are circular.
        """
        from .light_expressions import float_of

        values: dict[str, float] = {}
        pending = list(self.parameters.values())
        while pending:
            rest = []
            for p in pending:
                expr = raw_field(p, "expr")
                if names_of(expr) <= values.keys():
                    v = float_of(expr, values)
                    if not math.isfinite(v):
                        raise ValueError(f"parameter {p.name!r} is not finite")
                    values[p.name] = v
                else:
                    rest.append(p)
            if len(rest) == len(pending):
                raise ValueError("circular or dangling parameter definitions")
            pending = rest
        return values

    def element_value(self, name: str) -> sympy.Expr:
        """The value expression of element ``name`` (0 when absent)."""
        v = self.elements[name].value
        return sympy.Integer(0) if v is None else v

    def __repr__(self) -> str:
        return (f"<BondGraph {self.name!r}: {len(self.elements)} elements, "
                f"{len(self.bonds)} bonds, {len(self.modes)} mode(s)>")

    # Jupyter: a summary table with the drawing (bondgraph.display)
    def _repr_html_(self) -> str:
        from .display import model_html, model_svg

        svg = model_svg(self)
        text = model_html(self)
        if svg is not None:
            text += "<div>" + svg[svg.find("<svg"):] + "</div>"
        return text

    def _repr_svg_(self) -> str | None:
        from .display import model_svg

        return model_svg(self)


class _NumberedBond(Bond):
    """A :class:`Bond` of :func:`make_bonds`: its name ``b<index+1>`` made when read.

    10^6 names made up front were ~0.5 s and 57 MB that checking a
    programmatic model never reads; a loaded model's bonds store theirs.
    """

    __slots__ = ()

    if not TYPE_CHECKING:
        @property
        def name(self) -> str:
            n = self[0]
            return f"b{self[3] + 1}" if n is None else n


def make_bonds(pairs: Iterable[tuple[str, str]]) -> list[Bond]:
    """Bonds ``b1, b2, ...`` from ``(tail, head)`` pairs (for programmatic models)."""
    # Bond(f"b{i + 1}", t, h, i), each made by tuple.__new__ from a zip of the
    # columns: the whole list in C-level passes (a Python loop over the
    # object's fields was ~2 us a bond, most of building a 10^6-bond model).
    # The name is stored as None and made from the index when read.
    pairs = pairs if isinstance(pairs, list) else list(pairs)
    with _gc_paused():
        rows = zip(repeat(None), map(_FIRST, pairs), map(_SECOND, pairs), count(),
                   repeat(_NOWHERE))
        return list(map(_NEW_BOND, rows))


def new_bond(name: str, tail: str, head: str, index: int, location: Location) -> Bond:
    """``Bond(name, tail, head, index, location)`` without the keyword handling
    (for loaders of large models)."""
    return _tuple_new(Bond, (name, tail, head, index, location))


def new_element(name: str, type: str, value: Any, switch: bool, law: Law | None,
                unit: str | None, description: str | None, pos: tuple[float, float] | None,
                location: Location) -> Element:
    """``Element(...)`` of all its fields, without the keyword handling (for loaders)."""
    return _tuple_new(Element, (name, type, value, switch, law, unit, description, pos,
                                location))


_FIRST, _SECOND = itemgetter(0), itemgetter(1)
_NEW_BOND = partial(_tuple_new, _NumberedBond)
_NEW_ELEMENT = partial(_tuple_new, Element)
#: The fields of an Element made by make_elements after its name and type.
_ELEMENT_DEFAULTS = (None, False, None, None, None, None, _NOWHERE)


def make_elements(pairs: Iterable[tuple[str, str]]) -> list[Element]:
    """Elements from ``(name, type)`` pairs, without values (for programmatic models)."""
    # Element(n, t), each made by tuple.__new__ from a zip of the columns and
    # the defaults, in C-level passes (as make_bonds).
    pairs = pairs if isinstance(pairs, list) else list(pairs)
    with _gc_paused():
        rows = zip(map(_FIRST, pairs), map(_SECOND, pairs),
                   *map(repeat, _ELEMENT_DEFAULTS))
        return list(map(_NEW_ELEMENT, rows))


@contextmanager
def _gc_paused() -> Iterator[None]:
    # Building 10^6 objects in a row triggers the cyclic collector's full
    # passes over everything alive, ~2/3 of the time; these objects hold no
    # reference cycles, so it pauses meanwhile (as the loader and SCAP do).
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def resolve_parameter_values(parameters: Mapping[str, Parameter],
                             overrides: Mapping[str, float] | None = None
                             ) -> dict[sympy.Symbol, float]:
    """Symbol -> number for ``parameters``, with ``overrides`` (name -> number).

    A derived parameter that is not itself overridden is recomputed from the
    parameters it is defined from, so overriding ``R`` changes ``Rh = R/(rho*g)``.
    """
    overrides = dict(overrides or {})
    unknown = set(overrides) - set(parameters)
    if unknown:
        raise ModelError(f"unknown parameter(s) {', '.join(sorted(unknown))}; "
                         f"known: {', '.join(parameters)}")
    values: dict[sympy.Symbol, float] = {}
    pending = list(parameters.values())
    # The loader stores parameters in file order, which need not be dependency
    # order: iterate to a fixed point (a cycle is rejected at load time).
    while pending:
        rest = []
        for p in pending:
            raw = p.__dict__.get("_raw_expr")
            if type(raw) is LightExpr and raw.number is not None and math.isfinite(raw.number) \
                    and p.name not in overrides:
                # A plain number from the file: float(Integer(n)) / float(Float(x)) is the
                # number itself, without building the sympy form.
                values[p.symbol] = raw.number
                continue
            if p.name in overrides:
                values[p.symbol] = _finite_value(p, overrides[p.name], overridden=True)
            elif p.expr.free_symbols <= values.keys():
                values[p.symbol] = _finite_value(
                    p, p.expr.xreplace(values) if p.expr.free_symbols else p.expr)
            else:
                rest.append(p)
        if len(rest) == len(pending):
            raise ModelError("circular or dangling parameter definitions: "
                             + ", ".join(p.name for p in rest))
        pending = rest
    return values


def _finite_value(p: Parameter, value, overridden: bool = False) -> float:
    """``float(value)`` for parameter ``p``, or a ParameterError saying why not
    (``Rh = R/(rho*g)`` with ``rho = 0`` is complex infinity, not a number)."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        v = math.nan
    if not math.isfinite(v):
        how = "given" if overridden else f"= {p.expr} ="
        raise with_location(ParameterError(
            f"parameter {p.name!r} {how} {value} is not a finite real number with these "
            "parameter values (hint: check for zero divisors among the overrides)"), p.location)
    return v
