"""Read model files (format ``hybond/1``) into :class:`~bondgraph.model.BondGraph`.

The loader does the *file* checks (YAML, keys, value kinds, expressions,
parameter references) and then runs the structural checks of
:mod:`bondgraph.validate` on the model it built, so that a file's every
problem is reported in one :class:`~bondgraph.errors.ModelError`, sorted by
line. The format itself is documented in ``docs/model-format.md``.

Conventions
-----------
* Parameters keep file order; a literal number given as the value of an R, C,
  I, TF or GY becomes an implicit parameter (``implicit=True``) named after the
  element, or ``<element>_value`` when that name is already taken, appended
  after the file's parameters in element order.
* Bonds without a name are named ``b1, b2, ...`` after their 1-based position.
* Locations are 1-based; an element, parameter, mode or signal is located at
  its key, a bond or transition at its list item, a guard at its text.
"""
from __future__ import annotations

import gc
import keyword
import math
import os
import re
from collections.abc import Collection, Mapping
from typing import TYPE_CHECKING, Any

from ._lazy import lazy_module
from .errors import Location, ModelError, Problem
from .expressions import parse_expression, parse_guard
from .elements import _REGISTRY as _TYPES
from .elements import element_type, is_known, type_names
from .light_expressions import _MAX_LENGTH as _LIGHT_MAX_LENGTH
from .light_expressions import _RESERVED as _LIGHT_RESERVED
from .light_expressions import (LightExpr, float_of, is_number, light_name, light_number, names_of,
                                parse_light, to_sympy)
from .model import (Automaton, Bond, BondGraph, DeferredValue, Element, Guard, Law, Mode,
                    Parameter, Signal, Transition, new_bond, new_element, port_symbol, raw_field,
                    symbol)
from .validation import check_model, check_name, sort_problems
from .limits import closest, read_source, short_repr, suggestion_budget
from .yamlio import INVALID, YamlMap, YamlSeq, parse_yaml

__all__ = ["load", "loads", "FORMAT", "TOP_KEYS", "ELEMENT_KEYS"]

# Loading a valid model with plain expressions builds no sympy object and no
# networkx graph (bondgraph.light_expressions): ``hybond lint`` and ``check``
# import neither. Both are imported on the first use that needs them (laws,
# mode parameters, expressions outside the light subset, error paths).
if TYPE_CHECKING:
    import networkx as nx
    import sympy
else:
    nx = lazy_module("networkx", globals(), "nx")
    sympy = lazy_module("sympy", globals())

#: The only format version this loader reads.
FORMAT = "hybond/1"

TOP_KEYS = ("format", "name", "description", "parameters", "signals", "elements",
            "bonds", "modes", "automaton")
PARAMETER_KEYS = ("value", "unit", "description", "tolerance")
_PARAMETER_KEYSET = frozenset(PARAMETER_KEYS)
SIGNAL_KEYS = ("unit", "description")
ELEMENT_KEYS = ("type", "value", "law", "switch", "unit", "description", "pos")
_ELEMENT_KEYSET = frozenset(ELEMENT_KEYS)
_TYPE_VALUE = frozenset(("type", "value"))
BOND_KEYS = ("from", "to", "name")
MODE_KEYS = ("off", "parameters", "description")
AUTOMATON_KEYS = ("initial", "transitions")
TRANSITION_KEYS = ("from", "to", "when")

#: Integers number_or_expr reads as a light number (larger ones: sympy.Integer).
_HUGE = 2 ** 1023
_LAW_TEXT = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)\s*=(?!=)(.*)$", re.S)
#: The time symbol's name in expressions that may read it.
TIME_NAME = "t"


def load(path: str | os.PathLike[str]) -> BondGraph:
    """Load a model file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    BondGraph
        With ``source`` set to ``path``.

    Raises
    ------
    ModelError
        Every problem of the file (unreadable file included), sorted by line.
    """
    name = os.fspath(path)
    text = read_source(name)
    return loads(text, file=name)


def loads(text: str, file: str | None = None) -> BondGraph:
    """Load a model from YAML text.

    Parameters
    ----------
    text : str
        The model file's content.
    file : str, optional
        Name used in locations and stored as ``BondGraph.source``.

    Returns
    -------
    BondGraph

    Raises
    ------
    ModelError
        Every problem found, sorted by line.
    """
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError:
            raise ModelError(Problem("model text is not UTF-8", Location(file, 1, 1),
                                     code="M001")) from None
    # Loading allocates many small, acyclic objects (YAML nodes, sympy
    # expressions); the cyclic collector's full passes over them made loading
    # superlinear (40% of the time for 10k elements), so it pauses meanwhile.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        with suggestion_budget():
            doc, problems = parse_yaml(text, file)
            builder = _Builder(file)
            builder.problems.extend(problems)
            return builder.build(doc)
    finally:
        if gc_was_enabled:
            gc.enable()


def _suggest(word: Any, choices: Collection[str]) -> str | None:
    close = closest(word, choices)
    return f"did you mean {close!r}?" if close else None


class _Builder:
    """One model file being turned into a BondGraph; collects every problem."""

    def __init__(self, file: str | None):
        self.file = file
        self.problems: list[Problem] = []
        # Objects whose own entry already produced a problem: the structural
        # checks skip what would only repeat it.
        self.skip: set[int] = set()
        self.broken: set[str] = set()
        self.no_elements = False
        self.light_names: frozenset[str] = frozenset()
        self.parameter_symbols: dict[str, LightExpr] = {}

    def problem(self, message: str, loc: Location | _Where, code: str,
                hint: str | None = None) -> None:
        self.problems.append(Problem(message, _at(loc), hint=hint, code=code))

    def expr_problems(self, exc: ModelError) -> None:
        self.problems.extend(exc.problems)

    # -- shared shape checks ----------------------------------------------
    def keys(self, m: YamlMap, allowed: tuple[str, ...], what: str) -> None:
        for k in m:
            if k not in allowed:
                hint = _suggest(k, allowed) or f"{what} keys are: {', '.join(allowed)}"
                self.problem(f"unknown key {k!r} in {what}", m.key_location(k), "M013", hint)

    def mapping(self, value: Any, loc: Location, what: str, null_ok: bool = True) -> YamlMap | None:
        if (value is None and null_ok) or value is INVALID:
            return None
        if not isinstance(value, YamlMap):
            self.problem(f"{what} must be a mapping, got {_kind(value)}", loc, "M014",
                         f"write {what} as 'key: value' lines or {{key: value}}")
            return None
        return value

    def text(self, value: Any, loc: Location, what: str) -> str | None:
        if value is None or value is INVALID:
            return None
        if not isinstance(value, str):
            self.problem(f"{what} must be text, got {_kind(value)}", loc, "M014",
                         "quote it")
            return None
        return value

    def opt_text(self, m: YamlMap, key: str, what: str) -> str | None:
        """:meth:`text` of ``m[key]``; the location is made only for a problem."""
        value = m.get(key)
        if value is None or value is INVALID:
            return None
        if isinstance(value, str):
            return value
        return self.text(value, m.value_location(key), what)

    def name_key(self, key: Any, loc: Location, what: str) -> str | None:
        if isinstance(key, str):
            return key
        if key is INVALID:
            return None
        self.problem(f"{what} name {short_repr(key)} is not a name", loc, "M020",
                     "names are identifiers such as R1 or valve")
        return None

    # -- whole file -----------------------------------------------------------
    def build(self, doc: Any) -> BondGraph:
        top = Location(self.file, 1, 1)
        if not isinstance(doc, YamlMap):
            self.problem(f"a model file must be a mapping, got {_kind(doc)}",
                         getattr(doc, "location", top), "M014",
                         "start with 'format: hybond/1' and 'name: ...'")
            raise ModelError(sort_problems(self.problems))
        self.keys(doc, TOP_KEYS, "the model")
        self.format(doc, top)
        name = self.model_name(doc, top)
        description = self.opt_text(doc, "description", "description")
        parameters = self.parameters(doc)
        signals = self.signals(doc)
        elements_doc = self.mapping(doc.get("elements"), doc.value_location("elements"),
                                    "elements")
        if "elements" not in doc:
            self.problem("missing 'elements:'", top, "M010",
                         "list the elements, e.g. 'R1: {type: R, value: 10}'")
        # Without a readable elements section, every reference to an element
        # would be reported as unknown: check only the syntax of the rest.
        self.no_elements = "elements" not in doc or (
            elements_doc is None and doc["elements"] is not None)
        outputs = [str(k) for k, v in (elements_doc or {}).items()
                   if isinstance(v, dict) and isinstance(t := v.get("type"), str)
                   and (spec := _TYPES.get(t)) is not None and spec.category == "detector"]
        elements = self.elements(elements_doc if elements_doc is not None else _EMPTY,
                                 parameters, outputs, list(signals))
        bonds = self.bonds(doc, elements)
        modes = self.modes(doc, parameters)
        automaton = self.automaton(doc, None if self.no_elements else outputs)
        model = BondGraph(name=name or "", elements=elements, bonds=bonds,
                          parameters=parameters, signals=signals, modes=modes,
                          automaton=automaton, description=description, source=self.file,
                          location=top)
        if not self.no_elements:
            # The model's name was checked above, where its location is known.
            self.problems.extend(check_model(model, skip=self.skip, skip_elements=self.broken,
                                             check_model_name=False))
        if self.problems:
            raise ModelError(sort_problems(self.problems))
        return model

    def format(self, doc: YamlMap, top: Location) -> None:
        if "format" not in doc:
            self.problem("missing 'format:'", top, "M010",
                         f"add 'format: {FORMAT}' as the first line")
            return
        fmt = doc["format"]
        if fmt != FORMAT:
            self.problem(f"unsupported format {short_repr(fmt)}", doc.value_location("format"),
                         "M011",
                         f"this version of hybond reads 'format: {FORMAT}'")

    def model_name(self, doc: YamlMap, top: Location) -> str | None:
        if "name" not in doc:
            self.problem("missing 'name:'", top, "M010", "add 'name: my_model'")
            return None
        name = doc["name"]
        if not isinstance(name, str):
            self.problem(f"model name must be an identifier, got {_kind(name)}",
                         doc.value_location("name"), "M020", "e.g. 'name: series_rlc'")
            return None
        bad = check_name(name, "model", doc.value_location("name"))
        if bad:
            self.problems.append(bad)
        return name

    # -- parameters -------------------------------------------------------------
    def parameters(self, doc: YamlMap) -> dict[str, Parameter]:
        section = self.mapping(doc.get("parameters"), doc.value_location("parameters"),
                               "parameters")
        if not section:
            return {}
        names = frozenset(k for k in section if isinstance(k, str))
        entries: dict[str, tuple[sympy.Expr | None, str | None, str | None, Location]] = {}
        tolerances: dict[str, tuple[Any, Location]] = {}
        key_location = section.key_location
        # key_location's own first case (the fast reader's packed positions),
        # written out: a method call and a look-up less per parameter.
        packed = section._pos if section._kl is None else None
        sfile = section._file
        parameter_keys = _PARAMETER_KEYSET
        numbers: dict[str, Any] = {}  # the values of the entries that are plain numbers
        for key, raw in section.items():
            at = None if packed is None else packed.get(key)
            kloc = key_location(key) if at is None else Location(sfile, at[0], at[1])
            name = key if isinstance(key, str) else self.name_key(key, kloc, "parameter")
            if name is None:
                continue
            # Where the value is, (mapping, key): made into a _Where only for
            # a value that is no plain number (the only ones that may need it).
            vmap, vkey = section, key
            unit = description = None
            if isinstance(raw, YamlMap):
                if not raw.keys() <= parameter_keys:
                    self.keys(raw, PARAMETER_KEYS, f"parameter {name!r}")
                if "unit" in raw:
                    unit = self.opt_text(raw, "unit", "unit")
                if "description" in raw:
                    description = self.opt_text(raw, "description", "description")
                if "tolerance" in raw:
                    tolerances[name] = (raw["tolerance"], raw.value_location("tolerance"))
                if "value" not in raw:
                    self.problem(f"parameter {name!r} has no value", kloc, "M101",
                                 "add 'value:' with a number or an expression")
                    entries[name] = (None, unit, description, kloc)
                    continue
                vmap, vkey = raw, "value"
                raw = raw["value"]
            cls = raw.__class__
            if (cls is int and -_HUGE < raw < _HUGE) or (cls is float and math.isfinite(raw)):
                expr = light_number(raw)  # number_or_expr's case of a plain number
                # (a LightExpr unless a caller swapped in the full parser's light_number)
                if expr.__class__ is LightExpr and expr.number is not None:
                    numbers[name] = expr.number  # _evaluate_in's value of it
            else:
                expr = self.number_or_expr(raw, _Where(vmap, vkey), names, "parameter",
                                           f"parameter {name!r}")
            entries[name] = (expr, unit, description, kloc)
        if len(numbers) == len(entries):
            # Numbers only (a large model's parameters, mostly): each value is
            # its number, as evaluate gives it (without its dependency order).
            values = numbers
        else:
            values = self.evaluate(entries)
        out_ref: dict[str, Parameter] = {}
        tol = {n: self.tolerance(n, raw, loc, entries[n][0], values.get(n))
               for n, (raw, loc) in tolerances.items()}
        stored = self.stored_value
        # The name's light form, kept for the elements whose value is the name.
        symbols = self.parameter_symbols = {n: light_name(n) for n in entries}
        out = {n: Parameter(n, symbols[n], e if e is not None else light_number(math.nan),
                             # a number's stored value is its value (stored_value's first case)
                             values.get(n, math.nan)
                             if e.__class__ is LightExpr and e.number is not None
                             else stored(n, e, values, out_ref),
                             unit=u, description=d, location=loc, tolerance=tol.get(n))
               for n, (e, u, d, loc) in entries.items()}
        out_ref.update(out)
        self.skip.update(id(p) for p in out.values())  # fully checked here
        return out

    @staticmethod
    def stored_value(name: str, expr: Any, values: Mapping[str, float],
                     parameters: Mapping[str, Parameter]) -> Any:
        """A parameter's value: its number, or a value computed on first read.

        A derived parameter's stored value is computed from the sympy form of
        its definition, exactly as the full parser's path computed it; the
        loader's checks used the light value (same up to rounding).
        """
        v = values.get(name, math.nan)
        if not isinstance(expr, LightExpr) or expr.is_number or not math.isfinite(v):
            return v

        def compute() -> float:
            from .expressions import evaluate_float

            return evaluate_float(to_sympy(expr), {n: parameters[n].value for n in expr.names})

        return DeferredValue(v, compute)

    def tolerance(self, name: str, raw: Any, loc: Location, expr, value
                  ) -> tuple[float, float] | None:
        """The interval ``(low, high)`` a parameter's ``tolerance:`` allows, or None."""
        what = f"parameter {name!r}: tolerance"
        hint = "write 'tolerance: 5%', an absolute deviation such as 0.2, or [low, high]"
        if raw is INVALID or expr is None or value is None:
            return None
        if not is_number(expr):
            self.problem(f"{what} on a derived parameter: its uncertainty follows from the "
                         f"parameters it is defined from", loc, "M105",
                         "put the tolerance on those parameters")
            return None
        dev = None
        if isinstance(raw, str) and raw.strip().endswith("%"):
            try:
                dev = abs(value) * float(raw.strip()[:-1]) / 100.0
            except ValueError:
                dev = None
        elif isinstance(raw, (int, float)) and not isinstance(raw, bool):
            dev = float(raw)
        elif isinstance(raw, YamlSeq) and len(raw) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in raw):
            lo, hi = float(raw[0]), float(raw[1])
            if math.isfinite(lo) and math.isfinite(hi) and lo <= value <= hi:
                return lo, hi
            self.problem(f"{what} [{raw[0]}, {raw[1]}] must contain the value {value:g}", loc,
                         "M105", hint)
            return None
        if dev is None or not math.isfinite(dev) or dev < 0:
            self.problem(f"{what} must be a percentage, a deviation >= 0 or an interval, got "
                         f"{_kind(raw) if not isinstance(raw, (str, int, float)) else repr(raw)}",
                         loc, "M105", hint)
            return None
        return value - dev, value + dev

    def number_or_expr(self, raw: Any, loc: Location | _Where, names: Collection[str] | None,
                       kind: str, what: str) -> Any:
        if raw is INVALID:
            return None  # the YAML layer reported it
        if isinstance(raw, bool) or raw is None or isinstance(raw, (YamlMap, YamlSeq)):
            self.problem(f"{what}: value must be a number or an expression, got {_kind(raw)}",
                         loc, "M101", "e.g. 'value: 0.1' or 'value: L1/R1'")
            return None
        if isinstance(raw, (int, float)):
            if isinstance(raw, float) and not math.isfinite(raw):
                self.problem(f"{what}: value {raw} is not finite", loc, "M102",
                             "use a finite number")
                return None
            if isinstance(raw, int) and abs(raw) >= _HUGE:
                return sympy.Integer(raw)  # no double: the full path says how it overflows
            return light_number(raw)
        light = parse_light(raw, names, location=loc, kind=kind)
        if light is not None:
            return light
        try:
            return parse_expression(raw, names, location=_at(loc), kind=kind)
        except ModelError as exc:
            self.expr_problems(exc)
            return None

    def evaluate(self, entries: Mapping[str, tuple]) -> dict[str, float]:
        order = _definition_order(entries)
        if order is None:
            return self.evaluate_cyclic(entries)
        return self._evaluate_in(order, entries)

    def _evaluate_in(self, order, entries: Mapping[str, tuple]) -> dict[str, float]:
        """Values of the parameters in ``order`` (each after those it reads)."""
        values: dict[str, float] = {}
        for name in order:
            entry = entries[name]
            expr = entry[0]
            if expr.__class__ is LightExpr and expr.number is not None:
                # a plain number: finite (number_or_expr refused the others)
                values[name] = expr.number
                continue
            loc = entry[-1]
            if expr is None or not names_of(expr) <= values.keys():
                continue  # already reported, or depends on something broken
            v = self.value_of(expr, values, f"parameter {name!r}", loc)
            if v is not None:
                values[name] = v
        return values

    def evaluate_cyclic(self, entries: Mapping[str, tuple]) -> dict[str, float]:
        """:meth:`evaluate` when some definitions are circular (reported, with the cycle)."""
        deps = nx.DiGraph()
        for name, (expr, *_rest) in entries.items():
            deps.add_node(name)
            if expr is not None:
                for s in names_of(expr):
                    if s in entries:
                        deps.add_edge(s, name)
        cyclic: set[str] = set()
        for comp in nx.strongly_connected_components(deps):
            if len(comp) == 1 and not deps.has_edge(next(iter(comp)), next(iter(comp))):
                continue
            cyclic |= comp
            cycle = [u for u, _ in nx.find_cycle(deps.subgraph(comp))]
            first = min(cycle, key=lambda n: list(entries).index(n))
            i = cycle.index(first)
            cycle = cycle[i:] + cycle[:i]
            # find_cycle follows "used by" edges; show "defined from" order.
            shown = " -> ".join([cycle[0], *reversed(cycle[1:]), cycle[0]])
            self.problem(f"circular parameter definition: {shown}", entries[first][3], "M104",
                         "define one of these parameters by a number")
        acyclic = deps.subgraph(n for n in deps if n not in cyclic)
        return self._evaluate_in(nx.topological_sort(acyclic), entries)

    def value_of(self, expr: Any, values: Mapping[str, float], what: str,
                 loc: Location | _Where) -> float | None:
        """The float value of ``expr``, or None after reporting why there is none."""
        try:
            v = float_of(expr, values)
            why = None if math.isfinite(v) else "is not finite"
        except OverflowError:
            why = "overflows"
        except ZeroDivisionError:
            why = "divides by zero"
        except (ValueError, TypeError):
            why = "is not a real number"
        if why is None:
            return v
        self.problem(f"{what}: value {why}", loc, "M102",
                     "check divisions by zero, log/sqrt of negatives and huge numbers")
        return None

    # -- signals ------------------------------------------------------------------
    def signals(self, doc: YamlMap) -> dict[str, Signal]:
        raw = doc.get("signals")
        loc = doc.value_location("signals")
        out: dict[str, Signal] = {}
        if raw is None:
            return out
        if isinstance(raw, YamlSeq):
            for i, item in enumerate(raw):
                iloc = raw.item_location(i)
                name = self.name_key(item, iloc, "signal")
                if name is None:
                    continue
                if name in out:
                    self.problem(f"duplicate signal {name!r}", iloc, "M002", "list it once")
                    continue
                out[name] = Signal(name, location=iloc)
            return out
        section = self.mapping(raw, loc, "signals") or _EMPTY
        for key, entry in section.items():
            kloc = section.key_location(key)
            name = self.name_key(key, kloc, "signal")
            if name is None:
                continue
            entry = self.mapping(entry, section.value_location(key), f"signal {name!r}")
            unit = description = None
            if entry is not None:
                self.keys(entry, SIGNAL_KEYS, f"signal {name!r}")
                unit = self.opt_text(entry, "unit", "unit")
                description = self.opt_text(entry, "description", "description")
            out[name] = Signal(name, unit, description, kloc)
        return out

    # -- elements -------------------------------------------------------------------
    def elements(self, section: YamlMap, parameters: dict[str, Parameter],
                 outputs: list[str], signals: list[str]) -> dict[str, Element]:
        out: dict[str, Element] = {}
        implicit: list[Parameter] = []
        pnames = list(parameters)
        # raw_field(p, "value") of the loader's own parameters, read directly
        pvalues = {}
        for p in parameters.values():
            v = p.__dict__["_raw_value"]
            if v.__class__ is DeferredValue:
                v = v.check
            if math.isfinite(v):
                pvalues[p.name] = v
        # Outputs and signals are known names everywhere; validate says which
        # elements may read them (modulated sources only) with a better hint.
        known = frozenset([*pnames, *outputs, *signals, TIME_NAME])
        self.light_names = _light_names(known)
        taken = set(known)
        key_location = section.key_location
        packed = section._pos if section._kl is None else None  # as in parameters()
        sfile = section._file
        element_keys = _ELEMENT_KEYSET
        for key, entry in section.items():
            at = None if packed is None else packed.get(key)
            kloc = key_location(key) if at is None else Location(sfile, at[0], at[1])
            name = key if isinstance(key, str) else self.name_key(key, kloc, "element")
            if name is None:
                continue
            if not isinstance(entry, YamlMap):  # the common case costs no location
                entry = self.mapping(entry, section.value_location(key), f"element {name!r}",
                                     null_ok=False)
                if entry is None:
                    self.broken.add(name)
                    continue
            etype = entry.get("type")
            if etype.__class__ is str and entry.keys() <= _TYPE_VALUE:
                # The commonest entry, {type: T} or {type: T, value: v}: the
                # general path below, with its checks of the other keys
                # (all absent: each gives its default) left out.
                value, bad_value = self.element_value(name, etype, entry, known, pvalues)
                if value.__class__ is not Parameter:
                    element = new_element(name, etype, value, False, None, None, None, None,
                                          kloc)
                    if bad_value:
                        self.skip.add(id(element))
                    out[name] = element
                    continue
                valued = (value, bad_value)  # an implicit parameter: the path below
            else:
                valued = None
            if not entry.keys() <= element_keys:
                self.keys(entry, ELEMENT_KEYS, f"element {name!r}")
            if isinstance(etype, int) and not isinstance(etype, bool) and etype in (0, 1):
                etype = str(etype)
            if "type" not in entry:
                self.problem(f"element {name!r} has no type", kloc, "M201",
                             f"add 'type:' ({' '.join(type_names())})")
                self.broken.add(name)
                continue
            if not isinstance(etype, str):
                self.problem(f"element {name!r}: type must be text, got {_kind(etype)}",
                             entry.value_location("type"), "M201",
                             f"one of {' '.join(type_names())}")
                self.broken.add(name)
                continue
            value, bad_value = (valued if valued is not None
                                else self.element_value(name, etype, entry, known, pvalues))
            if isinstance(value, Parameter):
                pname = name
                n = 1
                while pname in taken:
                    pname = f"{name}_value" if n == 1 else f"{name}_value{n}"
                    n += 1
                value = Parameter(pname, light_name(pname), raw_field(value, "expr"),
                                  raw_field(value, "value"),
                                  unit=self.opt_text(entry, "unit", "unit"),
                                  implicit=True, location=value.location)
                implicit.append(value)
                taken.add(pname)
                value = light_name(pname)
            switch = entry.get("switch", False)
            if switch is not False and not isinstance(switch, bool):
                self.problem(f"element {name!r}: switch must be true or false, got "
                             f"{short_repr(switch)}",
                             entry.value_location("switch"), "M014", "write 'switch: true'")
                switch = False
            pos = self.position(entry, name) if "pos" in entry else None
            law = None
            if "law" in entry:
                law = self.law(name, etype, entry, known)
                if law is None:
                    bad_value = True
            unit = entry.get("unit")
            if unit is not None and type(unit) is not str:
                unit = self.opt_text(entry, "unit", "unit")
            description = entry.get("description")
            if description is not None and type(description) is not str:
                description = self.opt_text(entry, "description", "description")
            element = new_element(name, etype, value, switch, law, unit, description, pos, kloc)
            if bad_value:
                self.skip.add(id(element))
            out[name] = element
        for p in implicit:
            parameters[p.name] = p
        return out

    def element_value(self, name, etype, entry, names, pvalues):
        """``(value, already_reported)``; value is an expr, None or a Parameter stub."""
        if "value" not in entry:
            return None, False
        raw, vloc = entry["value"], _Where(entry, "value")
        spec = _TYPES.get(etype)  # a str (checked by the caller); None for an unknown type
        if spec is None:
            return None, True  # the unknown type is reported by validate
        if spec.value == "none":
            what = {"junction": "junction", "detector": "detector"}.get(spec.category,
                                                                       f"{etype} element")
            self.problem(f"element {name!r}: a {what} takes no value", vloc, "M203",
                         "remove 'value:'")
            return None, True
        if raw.__class__ is str and raw in self.light_names:
            # A known name (a parameter's, mostly): parse_light's own first
            # case; as one name with a finite value or none, it needs no check.
            # A parameter's is its own symbol's light form (the same object:
            # equal, and one sympy symbol either way).
            shared = self.parameter_symbols.get(raw)
            return (light_name(raw) if shared is None else shared), False
        kind = ("parameter, output or signal" if {"outputs", "signals"} <= spec.reads
                else "parameter")
        expr = self.number_or_expr(raw, vloc, names, kind, f"element {name!r}")
        if expr is None:
            return None, True
        free = names_of(expr)
        v = None
        if free <= pvalues.keys():
            # Checked now so that later stages never meet an overflowing value.
            v = self.value_of(expr, pvalues, f"element {name!r}", vloc)
            if v is None:
                return None, True
        if spec.parametric and not free:
            return Parameter(name, light_name(name), expr, v, location=vloc()), False
        return expr, False

    def law(self, name: str, etype: str, entry: YamlMap, names) -> Law | None:
        """The ``law:`` of an element, parsed; None after reporting why there is none."""
        raw, loc = entry["law"], entry.value_location("law")
        if not is_known(etype):
            return None
        spec = element_type(etype)
        variables = _law_variables(spec)
        if variables is None:
            self.problem(f"element {name!r}: a {etype} takes no 'law:'", loc, "M207",
                         "laws are written for R, C and I elements")
            return None
        if "value" in entry:
            self.problem(f"element {name!r} has both 'value:' and 'law:'", loc, "M207",
                         "keep one: a law replaces the linear value")
            return None
        if not isinstance(raw, str):
            self.problem(f"element {name!r}: law must be text, got {_kind(raw)}", loc, "M208",
                         f"e.g. law: \"{variables[0]} = ...\"")
            return None
        m = _LAW_TEXT.match(raw)
        if not m or m.group(2) not in variables:
            self.problem(f"element {name!r}: cannot read law {raw!r}", loc, "M208",
                         f"write '{variables[0]} = <expression of {variables[1]}>' or "
                         f"'{variables[1]} = <expression of {variables[0]}>'")
            return None
        output = m.group(2)
        own = [v for v in variables if v != output]
        allowed = set(names) | set(own) | {TIME_NAME}
        rhs_start = raw.index("=", m.end(2)) + 1
        rloc = loc if loc.column is None else Location(loc.file, loc.line,
                                                        loc.column + rhs_start)
        try:
            expr = parse_expression(m.group(3), allowed, location=rloc,
                                    kind="name (parameter, output, signal, t or "
                                         + " ".join(own) + ")")
        except ModelError as exc:
            self.expr_problems(exc)
            return None
        expr = expr.xreplace({symbol(v): port_symbol(v) for v in own})
        return Law(raw.strip(), output, expr, loc)

    def position(self, entry: YamlMap, name: str) -> tuple[float, float] | None:
        pos = entry.get("pos")
        if pos is None:
            return None
        if (isinstance(pos, YamlSeq) and len(pos) == 2
                and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                        and math.isfinite(x) for x in pos)):
            return (float(pos[0]), float(pos[1]))
        self.problem(f"element {name!r}: pos must be [x, y] numbers", entry.value_location("pos"),
                     "M014", "e.g. 'pos: [2, 1]'")
        return None

    # -- bonds -------------------------------------------------------------------------
    def bonds(self, doc: YamlMap, elements: Mapping[str, Element]) -> list[Bond]:
        raw = doc.get("bonds")
        loc = doc.value_location("bonds")
        if "bonds" not in doc:
            self.problem("missing 'bonds:'", Location(self.file, 1, 1), "M010",
                         "list the bonds, e.g. '- U -> j1'")
            return []
        if raw is None:
            return []
        if not isinstance(raw, YamlSeq):
            self.problem(f"bonds must be a list, got {_kind(raw)}", loc, "M014",
                         "write one '- a -> b' line per bond")
            return []
        parsed: list[tuple[int, str | None, str, str, Location]] = []
        item_location = raw.item_location
        # item_location's own first case (the fast reader's packed positions).
        packed = raw._ipos if raw._il is None else None
        if packed is not None and len(packed) != len(raw):
            packed = None
        sfile = raw._file
        out: list[Bond] = []
        # The commonest bond, 'a -> b' between two known elements: made here
        # directly (bond_item's and the loop's checks below, written out).
        easy = not self.no_elements
        append = out.append
        for i, item in enumerate(raw):
            if packed is None:
                iloc = item_location(i)
            else:
                at = packed[i]
                iloc = Location(sfile, at[0], at[1])
            if easy and item.__class__ is str:
                parts = item.split("->")
                if len(parts) == 2:
                    tail, head = parts[0].strip(), parts[1].strip()
                    if (tail and head and tail in elements and head in elements
                            and (tail + head).split() == [tail + head]):
                        if parsed:  # keep the bonds in file order
                            parsed.append((i, None, tail, head, iloc))
                        else:
                            append(new_bond(f"b{i + 1}", tail, head, i, iloc))
                        continue
            ends = self.bond_item(item, iloc)
            if ends is not None:
                parsed.append((i, *ends, iloc))
        for i, name, tail, head, iloc in parsed:
            if name is None:  # duplicates and clashes are reported by validate
                name = f"b{i + 1}"
            dangling = False
            for end in (tail, head):
                if end in elements:
                    continue
                dangling = True
                if end not in self.broken and not self.no_elements:
                    found = closest(end, elements)
                    close = [found] if found else []
                    hint = (f"did you mean {found!r}?" if found
                            else "declare it under 'elements:'")
                    self.problem(f"bond {tail} -> {head} names unknown element {end!r}", iloc,
                                 "M302", hint)
                    # The element meant (likely the suggestion) would only
                    # repeat this as a missing bond.
                    self.broken.update(close)
            if dangling:
                for end in (tail, head):
                    self.broken.add(end)  # its port count would only repeat this
                continue
            out.append(new_bond(name, tail, head, i, iloc))
        return out

    def bond_item(self, item: Any, loc: Location) -> tuple[str | None, str, str] | None:
        forms = "write 'a -> b', [a, b] or {from: a, to: b, name: n}"
        if item is INVALID:
            return None
        if isinstance(item, str):
            ends = _bond_text(item)
            if ends is None:
                self.problem(f"cannot read bond {short_repr(item)}", loc, "M301", forms)
                return None
            return None, *ends
        if isinstance(item, YamlSeq):
            if len(item) != 2 or not all(isinstance(x, str) for x in item):
                self.problem("a bond list must hold two element names", loc, "M301", forms)
                return None
            return None, item[0], item[1]
        if isinstance(item, YamlMap):
            self.keys(item, BOND_KEYS, "a bond")
            tail, head, name = item.get("from"), item.get("to"), item.get("name")
            if not isinstance(tail, str) or not isinstance(head, str):
                self.problem("a bond mapping needs 'from:' and 'to:' element names", loc,
                             "M301", forms)
                return None
            if name is not None and not isinstance(name, str):
                self.problem(f"bond name must be a name, got {_kind(name)}",
                             item.value_location("name"), "M020", "e.g. 'name: b_valve'")
                name = None
            return name, tail, head
        self.problem(f"cannot read bond: got {_kind(item)}", loc, "M301", forms)
        return None

    # -- modes and automaton -------------------------------------------------------------
    def modes(self, doc: YamlMap, parameters: Mapping[str, Parameter]) -> dict[str, Mode]:
        section = self.mapping(doc.get("modes"), doc.value_location("modes"), "modes") or _EMPTY
        out: dict[str, Mode] = {}
        for key, entry in section.items():
            kloc = section.key_location(key)
            name = self.name_key(key, kloc, "mode")
            if name is None:
                continue
            entry = self.mapping(entry, section.value_location(key), f"mode {name!r}")
            off: list[str] = []
            description = None
            if entry is not None:
                self.keys(entry, MODE_KEYS, f"mode {name!r}")
                raw = entry.get("off")
                if isinstance(raw, YamlSeq):
                    for i, j in enumerate(raw):
                        if isinstance(j, str):
                            off.append(j)
                        else:
                            self.problem(f"mode {name!r}: {short_repr(j)} is not a junction name",
                                         raw.item_location(i), "M014",
                                         "list switched junction names")
                elif raw is not None:
                    self.problem(f"mode {name!r}: 'off' must be a list of junctions, got "
                                 f"{_kind(raw)}", entry.value_location("off"), "M014",
                                 "write 'off: [valve]'")
                description = self.opt_text(entry, "description", "description")
                mode_params = self.mode_parameters(name, entry, parameters)
            else:
                mode_params = {}
            out[name] = Mode(name, tuple(off), description, kloc, mode_params)
        return out

    def mode_parameters(self, mode: str, entry: YamlMap,
                        parameters: Mapping[str, Parameter]) -> dict[str, Any]:
        section = self.mapping(entry.get("parameters"), entry.value_location("parameters"),
                               f"the parameters of mode {mode!r}") or _EMPTY
        out: dict[str, Any] = {}
        values = {p.name: v for p in parameters.values()
                  if math.isfinite(v := raw_field(p, "value"))}
        for key, raw in section.items():
            kloc = section.key_location(key)
            if key not in parameters or parameters[key].implicit:
                self.problem(f"mode {mode!r} sets unknown parameter {key!r}", kloc, "M404",
                             _suggest(key, [n for n, p in parameters.items() if not p.implicit])
                             or "declare it under the top-level 'parameters:' first")
                continue
            vloc = section.value_location(key)
            expr = self.number_or_expr(raw, vloc, list(parameters), "parameter",
                                       f"parameter {key!r} of mode {mode!r}")
            if expr is None:
                continue
            if names_of(expr) <= values.keys():
                if self.value_of(expr, values, f"parameter {key!r} of mode {mode!r}",
                                 vloc) is None:
                    continue
            out[str(key)] = to_sympy(expr)  # Mode.parameters holds sympy (derivation reads it)
        return out

    def automaton(self, doc: YamlMap, outputs: list[str] | None) -> Automaton | None:
        section = self.mapping(doc.get("automaton"), doc.value_location("automaton"),
                               "automaton", null_ok=False) if "automaton" in doc else None
        if section is None:
            return None
        self.keys(section, AUTOMATON_KEYS, "the automaton")
        initial = section.get("initial")
        if "initial" not in section:
            self.problem("automaton has no initial mode", section.location, "M502",
                         "add 'initial: <mode>'")
            initial = ""
        elif not isinstance(initial, str):
            self.problem(f"initial mode must be a mode name, got {_kind(initial)}",
                         section.value_location("initial"), "M502", "e.g. 'initial: closed'")
            initial = ""
        transitions: list[Transition] = []
        raw = section.get("transitions")
        if raw is not None and not isinstance(raw, YamlSeq):
            self.problem(f"transitions must be a list, got {_kind(raw)}",
                         section.value_location("transitions"), "M014",
                         "write '- {from: a, to: b, when: \"y >= 1\"}' items")
            raw = None
        items: YamlSeq = raw if raw is not None else YamlSeq()
        for i, item in enumerate(items):
            iloc = items.item_location(i)
            t = self.transition(item, iloc, outputs)
            if t is not None:
                transitions.append(t)
        auto = Automaton(initial, tuple(transitions), section.location)
        if not initial:
            self.skip.add(id(auto))
        return auto

    def transition(self, item: Any, loc: Location,
                   outputs: list[str] | None) -> Transition | None:
        item = self.mapping(item, loc, "a transition", null_ok=False)
        if item is None:
            return None
        self.keys(item, TRANSITION_KEYS, "a transition")
        ok = True
        for key in ("from", "to", "when"):
            if key not in item:
                code = "M503" if key != "when" else "M505"
                self.problem(f"transition has no '{key}:'", loc, code,
                             "a transition is {from: a, to: b, when: \"y >= 1\"}")
                ok = False
            elif not isinstance(item[key], str):
                self.problem(f"transition '{key}:' must be text, got {_kind(item[key])}",
                             item.value_location(key), "M014",
                             "quote guards: when: \"l >= 1.5\"")
                ok = False
        if not ok:
            return None
        text, gloc = item["when"], item.value_location("when")
        skip = False
        names = None if outputs is None else [*outputs, TIME_NAME]
        try:
            expr = parse_light(text, names, guard=True, location=gloc, kind="output")
            if expr is None:
                expr = parse_guard(text, names, location=gloc, kind="output")
        except ModelError as exc:
            self.expr_problems(exc)
            expr, skip = sympy.false, True
        t = Transition(item["from"], item["to"], Guard(text, expr, gloc), loc)
        if skip:
            self.skip.add(id(t.guard))
        return t


class _Where:
    """Where ``m[key]`` is, made into a Location when first asked (most never are)."""

    __slots__ = ("m", "key", "loc")

    def __init__(self, m: YamlMap, key: Any):
        self.m, self.key = m, key
        self.loc: Location | None = None

    def __call__(self) -> Location:
        loc = self.loc
        if loc is None:
            loc = self.loc = self.m.value_location(self.key)
        return loc


def _at(loc: Location | _Where) -> Location:
    return loc() if isinstance(loc, _Where) else loc


_EMPTY = YamlMap()
_EMPTY.location, _EMPTY.key_locations, _EMPTY.value_locations = Location(), {}, {}


def _definition_order(entries: Mapping[str, tuple]) -> list[str] | None:
    """Parameters in an order where each follows those it is defined from; None on a cycle.

    Kahn's algorithm over the 'defined from' edges (file order among the
    ready ones); the cyclic case goes to networkx, which names the cycle.
    """
    users: dict[str, list[str]] = {n: [] for n in entries}
    waiting: dict[str, int] = {}
    for name, entry in entries.items():
        expr = entry[0]
        read = () if expr is None else names_of(expr)
        if not read:  # a number (most parameters)
            waiting[name] = 0
            continue
        used = [s for s in read if s in entries]
        waiting[name] = len(used)
        for s in used:
            users[s].append(name)
    ready = [n for n in entries if not waiting[n]]
    order: list[str] = []
    while ready:
        n = ready.pop()
        order.append(n)
        for u in users[n]:
            waiting[u] -= 1
            if not waiting[u]:
                ready.append(u)
    return order if len(order) == len(entries) else None


def _light_names(names: frozenset[str]) -> frozenset[str]:
    """The names that parse_light reads as themselves (its first case), as a set."""
    # parse_light's tests for its first case, on a name of the set itself
    return frozenset(n for n in names
                     if len(n) <= _LIGHT_MAX_LENGTH and n.isascii() and n.isidentifier()
                     and n not in _LIGHT_RESERVED and not keyword.iskeyword(n))


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value}"
    if isinstance(value, str):
        return f"the text {short_repr(value)}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


def _bond_text(text: str) -> tuple[str, str] | None:
    """``"a -> b"`` -> ``("a", "b")``; None unless exactly one ``->`` joins two names.

    A split, not a regular expression: ``\\S+?\\s*->`` backtracks
    quadratically on a line of 100000 arrows.
    """
    parts = text.split("->")
    if len(parts) != 2:
        return None
    tail, head = parts[0].strip(), parts[1].strip()
    # split() cuts at the characters isspace() tests (C, not a generator per
    # character: a tenth of reading a bond list), so a name without any is
    # its own only part.
    if not tail or not head or (tail + head).split() != [tail + head]:
        return None
    return tail, head


def _law_variables(spec) -> tuple[str, str] | None:
    """The variables a ``law:`` of this type relates (its declaration), or None."""
    if not spec.law_reads:
        return None
    if spec.storage is not None:
        return ("f" if spec.storage.integral_at else "e", spec.storage.energy)
    return ("e", "f")
