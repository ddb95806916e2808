"""Safe YAML reading that keeps where every value came from.

Model files are data. This module turns YAML text into plain Python values
(``dict``, ``list``, ``str``, ``int``, ``float``, ``bool``, ``None``) wrapped so
that every mapping key, mapping value and sequence item keeps its
:class:`~bondgraph.errors.Location`, and it refuses what PyYAML silently
accepts.

Conventions
-----------
* YAML 1.2 core schema for plain scalars: only ``true``/``false`` (and their
  ``True``/``TRUE`` spellings) are booleans, so ``on``, ``off``, ``yes``, ``no``
  stay strings; ``1e-3`` is a float; ``~``/``null``/empty is None;
  ``0x1F``/``0o17`` are integers; sexagesimal ``1:30`` is a string.
* Duplicate keys in a mapping are an error (PyYAML keeps the last one).
* Only the standard tags ``!!str !!int !!float !!bool !!null !!map !!seq`` are
  allowed; every other tag (``!!python/object/apply:...`` in particular) is an
  error. Nothing is ever constructed from a tag: the text is *composed* into a
  node tree and converted here, so no constructor can run.
* Locations are 1-based ``(line, column)``.

Notes
-----
An aliased node is converted once and shared by every alias, as PyYAML's
own constructor does, so an alias bomb ("billion laughs") costs no more than
its text; recursive aliases are refused, and the number of distinct nodes is
bounded by :data:`MAX_NODES`.
Merge keys (``<<``) are not supported: they are plain keys, which the loader
reports as unknown.
"""
from __future__ import annotations

import math
import re
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from .errors import Location, ModelError, Problem

__all__ = ["YamlMap", "YamlSeq", "INVALID", "load_yaml", "parse_yaml", "location_of", "MAX_NODES"]

#: Upper bound on distinct nodes in a document.
MAX_NODES = 1_000_000

_PLAIN = "tag:hybond:plain"
_STD = "tag:yaml.org,2002:"
_ALLOWED_TAGS = {_STD + t for t in ("str", "int", "float", "bool", "null", "map", "seq")}

# YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution).
_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")
_BOOL = {"true": True, "True": True, "TRUE": True,
         "false": False, "False": False, "FALSE": False}
_INT10 = re.compile(r"^[-+]?[0-9]+$")
_INT8 = re.compile(r"^0o[0-7]+$")
_INT16 = re.compile(r"^0x[0-9a-fA-F]+$")
_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$")
_INF = re.compile(r"^[-+]?\.(?:inf|Inf|INF)$")
_NAN = re.compile(r"^\.(?:nan|NaN|NAN)$")


class _Invalid:
    """Stands for a value the YAML layer refused (and already reported)."""

    _instance = None

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "<invalid>"

    def __bool__(self) -> bool:
        return False


#: The value of a node whose tag was refused or whose typed scalar was malformed;
#: its problem is already among the returned problems, so callers skip it silently.
INVALID = _Invalid()


class _Located:
    """Where a mapping or sequence starts, made on first read (see YamlMap's notes)."""

    _loc: Location | None = None
    _file: str | None = None
    _at: tuple[int, int] | None = None

    @property
    def location(self) -> Location:
        loc = self._loc
        if loc is None:
            if self._at is None:
                self._unpack()
                if self._at is None:
                    raise AttributeError("location")
            loc = self._loc = Location(self._file, *self._at)
        return loc

    @location.setter
    def location(self, value: Location) -> None:
        self._loc = value

    def _unpack(self) -> None:
        """Fill ``_at`` (and a mapping's ``_pos``) from a line kept for later (YamlMap)."""


class YamlMap(_Located, dict):
    """A mapping that remembers where it, its keys and its values are.

    Attributes
    ----------
    location : Location
        Where the mapping starts.
    key_locations, value_locations : dict
        Key -> Location of the key / of its value.

    Notes
    -----
    The fast reader (:mod:`bondgraph.yaml_fast`) stores the positions packed,
    ``(key line, key column, value line, value column)`` per key in ``_pos``
    and ``(line, column)`` in ``_at``, and the Location objects are made when
    they are read: a large model has ~4 locations per bond and reads few of
    them unless something is wrong.
    """

    _kl: dict[Any, Location] | None = None
    _vl: dict[Any, Location] | None = None
    _pos: dict[Any, tuple[int, int, int, int]] | None = None
    # A one-line flow mapping of the fast reader ('key: {k: v, ...}', most
    # of a large model's entries) keeps its line, ``(text, line number,
    # indentation)``, and its positions are read from it when first asked.
    _line: tuple[str, int, int] | None = None

    def _unpack(self) -> None:
        line = self._line
        if line is not None:
            from .yaml_fast import line_positions

            self._at, self._pos = line_positions(*line)
            self._line = None

    def _unpacked(self, i: int, what: str) -> dict[Any, Location]:
        if self._pos is None:
            self._unpack()
            if self._pos is None:
                raise AttributeError(what)
        f = self._file
        return {k: Location(f, p[i], p[i + 1]) for k, p in self._pos.items()}

    def _one(self, key: Any, i: int) -> Location:
        if self._pos is None:
            self._unpack()
        assert self._pos is not None
        p = self._pos.get(key)
        return self.location if p is None else Location(self._file, p[i], p[i + 1])

    @property
    def key_locations(self) -> dict[Any, Location]:
        if self._kl is None:
            self._kl = self._unpacked(0, "key_locations")
        return self._kl

    @key_locations.setter
    def key_locations(self, value: dict[Any, Location]) -> None:
        self._kl = value

    @property
    def value_locations(self) -> dict[Any, Location]:
        if self._vl is None:
            self._vl = self._unpacked(2, "value_locations")
        return self._vl

    @value_locations.setter
    def value_locations(self, value: dict[Any, Location]) -> None:
        self._vl = value

    def key_location(self, key: Any) -> Location:
        if self._kl is None and (self._pos is not None or self._line is not None):
            return self._one(key, 0)
        return self.key_locations.get(key, self.location)

    def value_location(self, key: Any) -> Location:
        if self._vl is None and (self._pos is not None or self._line is not None):
            return self._one(key, 2)
        return self.value_locations.get(key, self.location)


class YamlSeq(_Located, list):
    """A sequence that remembers where it and each item are.

    The fast reader stores ``(line, column)`` per item in ``_ipos`` (see
    :class:`YamlMap`'s notes).
    """

    _il: list[Location] | None = None
    _ipos: list[tuple[int, int]] | None = None

    @property
    def item_locations(self) -> list[Location]:
        if self._il is None:
            if self._ipos is None:
                raise AttributeError("item_locations")
            f = self._file
            self._il = [Location(f, line, col) for line, col in self._ipos]
        return self._il

    @item_locations.setter
    def item_locations(self, value: list[Location]) -> None:
        self._il = value

    def item_location(self, index: int) -> Location:
        if self._il is None and self._ipos is not None:
            if 0 <= index < len(self._ipos):
                line, col = self._ipos[index]
                return Location(self._file, line, col)
            return self.location
        if 0 <= index < len(self.item_locations):
            return self.item_locations[index]
        return self.location


def location_of(value: Any, default: Location = Location()) -> Location:
    """The location of a :class:`YamlMap`/:class:`YamlSeq`, else ``default``."""
    return getattr(value, "location", default)


def _resolve(self, kind, value, implicit):
    # Every plain scalar gets our marker tag and is resolved by
    # _resolve_plain (YAML 1.2 core); other nodes keep PyYAML's default tags.
    if kind is ScalarNode and implicit[0]:
        return _PLAIN
    return yaml.resolver.BaseResolver.resolve(self, kind, value, implicit)


class _Loader(yaml.SafeLoader):
    """SafeLoader whose resolver tags every plain scalar for our own resolution."""

    resolve = _resolve


try:  # libyaml's parser is much faster; the resolver stays ours
    class _CLoader(yaml.CSafeLoader):
        resolve = _resolve
    _LOADER: type = _CLoader
except AttributeError:  # pragma: no cover - PyYAML without libyaml
    _LOADER = _Loader


def _loc(node: Node, file: str | None) -> Location:
    m = node.start_mark
    # Point at the text itself, not at its opening quote, so that expression
    # columns add up.
    quoted = isinstance(node, ScalarNode) and node.style in ("'", '"')
    return Location(file, m.line + 1, m.column + 1 + quoted)


def load_yaml(text: str, file: str | None = None) -> Any:
    """Parse one YAML document into located plain values.

    Parameters
    ----------
    text : str
        The YAML text.
    file : str, optional
        File name used in locations.

    Returns
    -------
    YamlMap, YamlSeq, str, int, float, bool or None
        None for an empty document.

    Raises
    ------
    ModelError
        Syntax errors, several documents, duplicate keys, disallowed tags,
        non-scalar keys, malformed typed scalars, alias bombs. Every problem
        found in the document is reported, sorted by position.
    """
    value, problems = parse_yaml(text, file)
    if problems:
        raise ModelError(problems)
    return value


def parse_yaml(text: str, file: str | None = None) -> tuple[Any, list[Problem]]:
    """Like :func:`load_yaml`, but return the problems that still leave a value.

    Duplicate keys (the first one is kept), disallowed tags and malformed
    typed scalars (the value becomes None) and non-scalar keys (dropped) are
    returned with the value so that a caller can go on checking the rest of
    the document. Syntax errors still raise :class:`ModelError`.

    Texts in the plain subset hybond's files are written in (block mappings
    and sequences, one-line flow collections, plain and simply quoted
    scalars: :mod:`bondgraph.yaml_fast`) are read by a line-based reader
    that gives the same values and locations 10-20x faster; everything else,
    every error included, takes PyYAML's composer and the converter below.
    """
    from .yaml_fast import read_plain

    fast = read_plain(text, file)
    if fast is not None:
        return fast, []
    return _parse_full(text, file)


def _parse_full(text: str, file: str | None = None) -> tuple[Any, list[Problem]]:
    """:func:`parse_yaml` by PyYAML's composer and the node converter (any YAML)."""
    try:
        node = yaml.compose(text, Loader=_LOADER)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        loc = Location(file, mark.line + 1, mark.column + 1) if mark else Location(file)
        msg = exc.problem or exc.context or "invalid YAML"
        if exc.context and exc.problem:
            msg = f"{exc.problem} ({exc.context})"
        raise ModelError(Problem(
            f"YAML syntax error: {msg}", loc, code="M001",
            hint="check indentation, colons and quotes around this place")) from None
    except yaml.YAMLError as exc:  # e.g. unacceptable characters
        raise ModelError(Problem(f"YAML error: {exc}".splitlines()[0], Location(file, 1, 1),
                                 code="M001", hint="save the file as plain UTF-8 text")) from None
    except RecursionError:
        raise ModelError(Problem("YAML nesting too deep", Location(file, 1, 1), code="M001",
                                 hint="model files need only a few levels of nesting")) from None
    if node is None:
        return None, []
    conv = _Converter(file)
    try:
        value = conv.convert(node, 0)
    except RecursionError:
        raise ModelError(Problem("YAML nesting too deep", _loc(node, file), code="M001",
                                 hint="model files need only a few levels of nesting")) from None
    return value, sorted(conv.problems, key=_sort_key)


def _sort_key(p: Problem) -> tuple[int, int]:
    return (p.location.line or 0, p.location.column or 0)


class _TooMany(Exception):
    pass


class _Converter:
    def __init__(self, file: str | None):
        self.file = file
        self.count = 0
        self.problems: list[Problem] = []
        self.done: dict[int, Any] = {}    # id(node) -> value, for aliases
        self.active: set[int] = set()     # containers being converted

    def convert(self, node: Node, depth: int) -> Any:
        try:
            return self._convert(node, depth)
        except _TooMany:
            self.problems.append(Problem(
                f"document too large (more than {MAX_NODES} nodes)",
                _loc(node, self.file), code="M004", hint="split the model"))
            return None

    def _convert(self, node: Node, depth: int) -> Any:
        key = id(node)
        if key in self.done:
            return self.done[key]
        if key in self.active:
            self.problems.append(Problem("recursive YAML alias", _loc(node, self.file),
                                         code="M004", hint="an alias may not refer to a "
                                                           "node that contains it"))
            return INVALID
        if isinstance(node, ScalarNode):
            return self._convert1(node, depth)
        self.active.add(key)
        try:
            value = self._convert1(node, depth)
        finally:
            self.active.discard(key)
        self.done[key] = value
        return value

    def _convert1(self, node: Node, depth: int) -> Any:
        self.count += 1
        if self.count > MAX_NODES:
            raise _TooMany
        if depth > 64:
            raise RecursionError
        tag = node.tag
        plain_str = tag == "!" and isinstance(node, ScalarNode)  # '! text' is a string
        if tag != _PLAIN and tag not in _ALLOWED_TAGS and not plain_str:
            shown = "!!" + tag[len(_STD):] if tag.startswith(_STD) else tag
            self.problems.append(Problem(
                f"YAML tag {shown!r} is not allowed", _loc(node, self.file), code="M003",
                hint="model files are plain data: remove the tag"))
            return INVALID
        if isinstance(node, ScalarNode):
            return self._scalar(node)
        if isinstance(node, SequenceNode):
            if tag != _STD + "seq":
                return self._wrong_tag(node, "a sequence")
            seq = YamlSeq()
            seq.location = _loc(node, self.file)
            seq.item_locations = []
            for item in node.value:
                seq.append(self._convert(item, depth + 1))
                seq.item_locations.append(_loc(item, self.file))
            return seq
        if isinstance(node, MappingNode):
            if tag != _STD + "map":
                return self._wrong_tag(node, "a mapping")
            m = YamlMap()
            m.location = _loc(node, self.file)
            m.key_locations, m.value_locations = {}, {}
            for knode, vnode in node.value:
                kloc = _loc(knode, self.file)
                if not isinstance(knode, ScalarNode):
                    self.problems.append(Problem(
                        "mapping keys must be plain names, not lists or mappings", kloc,
                        code="M004", hint="write the key as a name"))
                    continue
                key = self._convert(knode, depth + 1)
                if key in m.key_locations:
                    first = m.key_locations[key]
                    self.problems.append(Problem(
                        f"duplicate key {key!r} (first defined at line {first.line})", kloc,
                        code="M002", hint="each key may appear once in a mapping; "
                                          "remove or rename one of them"))
                    continue
                m[key] = self._convert(vnode, depth + 1)
                m.key_locations[key] = kloc
                m.value_locations[key] = _loc(vnode, self.file)
            return m
        return None  # pragma: no cover - no other node kinds

    def _wrong_tag(self, node: Node, what: str) -> Any:
        self.problems.append(Problem(f"YAML tag {node.tag!r} does not fit {what}",
                                     _loc(node, self.file), code="M003",
                                     hint="remove the tag"))
        return INVALID

    def _scalar(self, node: ScalarNode) -> Any:
        text, tag = node.value, node.tag
        if tag == _PLAIN:
            return _resolve_plain(text)
        if tag in (_STD + "str", "!"):
            return text
        value = _resolve_plain(text)
        kind = tag[len(_STD):]
        ok = {"int": isinstance(value, int) and not isinstance(value, bool),
              "float": isinstance(value, (int, float)) and not isinstance(value, bool),
              "bool": isinstance(value, bool),
              "null": value is None}.get(kind, False)
        if not ok:
            self.problems.append(Problem(f"{text!r} is not a valid !!{kind}",
                                         _loc(node, self.file), code="M003",
                                         hint=f"write a {kind} value or remove the tag"))
            return INVALID
        return float(value) if kind == "float" else value


_NON_TEXT_START = frozenset("0123456789+-.~nNtTfF")


def _resolve_plain(text: str) -> Any:
    if text and text[0] not in _NON_TEXT_START:
        return text  # most scalars are names: skip the regexes
    if _NULL.match(text):
        return None
    if text in _BOOL:
        return _BOOL[text]
    if _INT10.match(text):
        if len(text) > 4000:  # Python refuses to convert longer digit strings
            return text
        return int(text)
    if _INT8.match(text):
        return int(text[2:], 8)
    if _INT16.match(text):
        return int(text[2:], 16)
    if _FLOAT.match(text):
        return float(text)
    if _INF.match(text):
        return -math.inf if text.startswith("-") else math.inf
    if _NAN.match(text):
        return math.nan
    return text
