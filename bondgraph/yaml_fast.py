"""A fast reader for the plain block YAML that model files are written in.

:func:`read_plain` reads the subset of YAML that hybond's own files use --
block mappings and sequences by indentation, flow mappings and
sequences (``{type: R, value: R1}``, ``[2, 1]``), plain and simply quoted
scalars, comments -- straight from the text, line by line, into the same
located values (:class:`~bondgraph.yamlio.YamlMap`, :class:`~bondgraph.yamlio.YamlSeq`,
every key, value and item with its :class:`~bondgraph.errors.Location`) that
:func:`bondgraph.yamlio.parse_yaml` builds from PyYAML's node tree, 10-20x
faster than composing the nodes (the node tree and its conversion were more
than half of loading a large model).

It returns None for any text outside that subset, and the caller then takes
the full path (PyYAML's composer and :mod:`bondgraph.yamlio`'s converter), so
that every error message, every tag check and every unusual construct stays
exactly the full path's. The subset is a whitelist, checked line by line:

* printable ASCII only (no tab, carriage return or other control character),
  no document markers, directives, tags, anchors, aliases, block scalars,
  complex keys or multi-line scalars;
* keys are identifiers written ``key:`` followed by a space or the line's end;
* a plain scalar starts with a letter, digit, ``_ ( . ~ +`` or a ``-``
  followed by one of ``A-Za-z0-9_.(``; in a flow collection it holds none of
  ``, [ ] { } # : ' "``; in a block it holds no ``': '`` and does not end
  with ``:``;
* a flow collection may span lines when each break follows ``,``, ``{`` or
  ``[``, the continuation lines are indented more than its key, and the
  lines before the last hold no quote or ``#`` (so that no break falls
  inside a scalar, where YAML would fold it);
* a quoted scalar is ``'...'`` without ``'`` inside or ``"..."`` without
  ``"`` or ``\\`` inside;
* no duplicate key, at most :data:`~bondgraph.yamlio.MAX_NODES` nodes and a
  shallow nesting (the full path reports those).

Scalars are resolved by the same YAML 1.2 core-schema function as the full
path's plain scalars. Tests compare both readers' results, types and
locations on every bundled model, scenario and campaign file and on random
documents of the subset (tests/test_yaml_fast.py).
"""
from __future__ import annotations

import re
from bisect import bisect_right
from typing import Any

from .yamlio import MAX_NODES, YamlMap, YamlSeq, _resolve_plain

__all__ = ["read_plain", "line_positions"]

_OUTSIDE = re.compile(r"[^\x20-\x7e\n]")
_KEY = re.compile(r"([A-Za-z_][A-Za-z0-9_]*):(?: +|$)")
_PLAIN_START = re.compile(r"(?:[A-Za-z0-9_(.~+]|-[A-Za-z0-9_.(])")
_SQ = re.compile(r"'([^'\n]*)'")
_DQ = re.compile(r'"([^"\\\n]*)"')
_TAIL = re.compile(r"(?: *| +#.*)$")
_FKEY = re.compile(r"([A-Za-z_][A-Za-z0-9_]*): +")
_FPLAIN = re.compile(r"(?:[A-Za-z0-9_(.~+]|-[A-Za-z0-9_.(])[^,\[\]{}#:'\"]*")
# One 'key: scalar' item of a flow mapping and what follows it (',' or '}'):
# the common flow mapping is read by this pattern alone, item after item.
_FITEM = re.compile(r" *([A-Za-z_][A-Za-z0-9_]*): +(?:'([^'\n]*)'|\"([^\"\\\n]*)\"|"
                    r"((?:[A-Za-z0-9_(.~+]|-[A-Za-z0-9_.(])[^,\[\]{}#:'\"]*?)) *(?:(,)|\})")
_MAX_DEPTH = 24
# A whole block-mapping line 'key: {k: v, k: v, k: v}' (one to three 'key: scalar'
# items, no comment inside, nothing or a comment after): the line shape of a
# large model's parameters and elements, read by one match. Each item is
# _FITEM's (same groups, the same plain scalar: up to the first ',' or '}' less
# its trailing spaces, here written greedy, ending at a non-space, which the
# regex engine finds with less backtracking than the lazy form); any other line
# takes the general path.
_ITEM = (r" *([A-Za-z_][A-Za-z0-9_]*): +(?:'([^'\n]*)'|\"([^\"\\\n]*)\"|"
         r"((?:[A-Za-z0-9_(.~+]|-[A-Za-z0-9_.(])(?:[^,\[\]{}#:'\"]*[^,\[\]{}#:'\" ])?)) *")
_LINE_FLOW = re.compile(r"([A-Za-z_][A-Za-z0-9_]*): +\{" + _ITEM
                        + r"(?:," + _ITEM + r"(?:," + _ITEM + r")?)?\}(?: *| +#.*)$")
_NON_TEXT_START = frozenset("0123456789+-.~nNtTfF")  # yamlio._resolve_plain's
# The identifiers (keys) that _resolve_plain does not return as text: null and
# the booleans (numbers, .inf and .nan do not start with a letter or '_').
_WORDS = frozenset(["null", "Null", "NULL", "true", "True", "TRUE", "false", "False", "FALSE"])
# A block sequence item that is a plain scalar without ':', '#' (so no key, no
# comment) on its own line: '- a -> b', a bond.
# (The scalar less its trailing spaces, written greedy, as _ITEM's.)
_SEQ_PLAIN = re.compile(r"- +((?:[A-Za-z0-9_(.~+]|-[A-Za-z0-9_.(])(?:[^:#]*[^:# ])?) *$")
_DECIMAL = re.compile(r"[0-9]+\.[0-9]*")


def _scalar(text: str) -> Any:
    """``_resolve_plain(text)`` with the commonest numbers read without its regexes.

    The reader's texts are printable ASCII (read_plain checks), so
    ``isdigit`` is ``[0-9]+``: the core schema's decimal integer, and
    ``digits.digits`` its float; anything else is left to ``_resolve_plain``.
    """
    if text.isdigit():
        return int(text) if len(text) <= 4000 else text
    if _DECIMAL.fullmatch(text) is not None:
        return float(text)
    return _resolve_plain(text)


def line_positions(st: str, ln: int, n: int) -> tuple[tuple[int, int], dict]:
    """``(_at, _pos)`` of the flow mapping of a line the reader read by ``_LINE_FLOW``.

    ``st`` is the line's text after its indentation ``n``, ``ln`` its number:
    the positions the reader gives for the line, computed from the same match.
    """
    lm = _LINE_FLOW.match(st)
    assert lm is not None  # the reader read this line by this pattern
    g = lm.groups()
    start = lm.start
    pos: dict[Any, tuple[int, int, int, int]] = {}
    for b in (1, 5, 9):
        k = g[b]
        if k is None:
            break
        if k in _WORDS:
            k = _resolve_plain(k)
        if g[b + 3] is not None:
            vs = start(b + 4)
        elif g[b + 1] is not None:
            vs = start(b + 2)
        else:
            vs = start(b + 3)
        pos[k] = (ln, n + start(b + 1) + 1, ln, n + vs + 1)
    return (ln, n + st.find("{") + 1), pos


class _Outside(Exception):
    """The text leaves the subset: the full reader decides."""


def read_plain(text: str, file: str | None = None) -> YamlMap | YamlSeq | None:
    """The located value of ``text`` when it is in the plain subset, else None.

    Parameters
    ----------
    text : str
        A YAML document.
    file : str, optional
        File name used in locations.

    Returns
    -------
    YamlMap, YamlSeq or None
        None when the text is outside the subset (module notes), so that the
        caller reads it with the full reader; otherwise equal, in values,
        types and locations, to what the full reader returns.
    """
    if _OUTSIDE.search(text) is not None:
        return None
    try:
        return _Reader(text, file).document()
    except (_Outside, RecursionError, IndexError):
        return None  # IndexError: a line ends inside a construct


def _relocate(value: Any, where: Any) -> None:
    """Map the line-0 positions of a joined flow collection back to their lines."""
    if isinstance(value, YamlMap):
        at, pos = value._at, value._pos
        assert at is not None and pos is not None  # made by this reader
        value._at = where(at[1])
        for k, (_kl, kc, _vl, vc) in pos.items():
            pos[k] = (*where(kc), *where(vc))
        for v in value.values():
            _relocate(v, where)
    elif isinstance(value, YamlSeq):
        sat, ipos = value._at, value._ipos
        assert sat is not None and ipos is not None
        value._at = where(sat[1])
        ipos[:] = [where(c) for _l, c in ipos]
        for v in value:
            _relocate(v, where)


def _new_map(file: str | None, line: int, col: int) -> tuple[YamlMap, dict]:
    m = YamlMap()
    pos: dict[Any, tuple[int, int, int, int]] = {}
    m._file, m._at, m._pos = file, (line, col), pos
    return m, pos


def _new_seq(file: str | None, line: int, col: int) -> tuple[YamlSeq, list]:
    seq = YamlSeq()
    ipos: list[tuple[int, int]] = []
    seq._file, seq._at, seq._ipos = file, (line, col), ipos
    return seq, ipos


class _Reader:
    """Positions are kept 1-based ``(line, column)``, as :class:`Location` has them."""

    def __init__(self, text: str, file: str | None):
        self.file = file
        entries = [(len(line) - len(st), st, ln) for ln, line in enumerate(text.split("\n"), 1)
                   if (st := line.lstrip(" ")) and st[0] != "#"]
        self.entries = entries
        self.count = 0

    def document(self) -> YamlMap | YamlSeq | None:
        entries = self.entries
        if not entries:
            return None
        value, _at, i = self.block(0, 0)
        if i != len(entries) or self.count > MAX_NODES:
            raise _Outside
        return value

    # -- block structure ------------------------------------------------------
    def block(self, i: int, depth: int) -> tuple[Any, tuple[int, int], int]:
        if depth > _MAX_DEPTH:
            raise _Outside
        ind, st, _ln = self.entries[i]
        if st[:2] == "- ":
            return self.sequence(i, ind, False, depth)
        return self.mapping(i, ind, depth)

    def mapping(self, i: int, n: int, depth: int) -> tuple[YamlMap, tuple[int, int], int]:
        entries = self.entries
        end = len(entries)
        m, pos = _new_map(self.file, entries[i][2], n + 1)
        key_match = _KEY.match
        line_match = _LINE_FLOW.match
        resolve = _resolve_plain
        file = self.file
        while i < end:
            ind, st, ln = entries[i]
            if ind != n:
                if ind < n:
                    break
                raise _Outside
            lm = line_match(st)
            if lm is not None and (i + 1 == end or entries[i + 1][0] <= n):
                # What the general path below gives for this line (key, the
                # flow mapping by _FITEM item after item), in one match; the
                # flow mapping's own positions are read from the line when
                # first asked (line_positions: most never are).
                key = lm.group(1)
                if key in _WORDS:
                    key = resolve(key)
                if key in pos:
                    raise _Outside  # duplicate: the full path reports it
                g = lm.groups()
                fm = YamlMap()
                fm._file, fm._line = file, (st, ln, n)
                for b in (1, 5, 9):
                    k = g[b]
                    if k is None:
                        break
                    if k in _WORDS:
                        k = resolve(k)
                    if k in fm:
                        raise _Outside
                    plain = g[b + 3]
                    if plain is not None:
                        fm[k] = plain if plain[0] not in _NON_TEXT_START else _scalar(plain)
                    elif g[b + 1] is not None:
                        fm[k] = g[b + 1]
                    else:
                        fm[k] = g[b + 2]
                self.count += 2 * len(fm) + 2
                m[key] = fm
                pos[key] = (ln, n + 1, ln, n + st.find("{") + 1)  # the '{', 1-based
                i += 1
                continue
            km = key_match(st)
            if km is None:
                raise _Outside
            key = resolve(km.group(1))
            if key in pos:
                raise _Outside  # duplicate: the full path reports it
            rest = st[km.end():]
            i += 1
            if rest and rest[0] != "#":
                if i < end and entries[i][0] > n:
                    # continuation lines: only a flow collection broken after commas
                    value, at, i = self.flow_lines(rest, ln, n + km.end(), i, n, depth)
                else:
                    value, at = self.inline(rest, ln, n + km.end(), depth)
            elif i < end and entries[i][0] > n:
                value, at, i = self.block(i, depth + 1)
            elif i < end and entries[i][0] == n and entries[i][1][:2] == "- ":
                value, at, i = self.sequence(i, n, True, depth + 1)
            else:
                value, at = None, (ln, n + km.end(1) + 2)
            self.count += 2
            m[key] = value
            pos[key] = (ln, n + 1, at[0], at[1])
        return m, (m._at or (0, 0)), i

    def sequence(self, i: int, n: int, compact: bool, depth: int
                 ) -> tuple[YamlSeq, tuple[int, int], int]:
        entries = self.entries
        end = len(entries)
        seq, ipos = _new_seq(self.file, entries[i][2], n + 1)
        key_match = _KEY.match
        plain_match = _SEQ_PLAIN.match
        while i < end:
            ind, st, ln = entries[i]
            if ind != n:
                if ind < n:
                    break
                raise _Outside
            pm = plain_match(st)
            if pm is not None and (i + 1 == end or entries[i + 1][0] <= n):
                # What the general path below gives for this line (no key, an
                # inline plain scalar), in one match.
                text = pm.group(1)
                self.count += 1
                seq.append(text if text[0] not in _NON_TEXT_START else _scalar(text))
                ipos.append((ln, n + pm.start(1) + 1))
                i += 1
                continue
            if st[:2] != "- ":
                if compact and st != "-":
                    break  # the next key of the mapping this sequence is a value of
                raise _Outside
            if st[2] == " ":
                j = 3
                while j < len(st) and st[j] == " ":
                    j += 1
                content = st[j:]
            else:
                j, content = 2, st[2:]
            if not content or content[0] == "#" or content[:2] == "- " or content == "-":
                raise _Outside  # null items, nested sequences
            col = n + j
            if key_match(content) is not None:
                # "- key: value": a block mapping whose keys are at this column
                entries[i] = (col, content, ln)
                value, at, i = self.mapping(i, col, depth + 1)
            else:
                i += 1
                if i < end and entries[i][0] > n:
                    value, at, i = self.flow_lines(content, ln, col, i, n, depth)
                else:
                    value, at = self.inline(content, ln, col, depth)
            self.count += 1
            seq.append(value)
            ipos.append(at)
        return seq, (seq._at or (0, 0)), i

    def flow_lines(self, s: str, ln: int, col: int, i: int, n: int, depth: int
                   ) -> tuple[Any, tuple[int, int], int]:
        """A flow collection starting at ``s`` (line ``ln``, 0-based column ``col``)
        and continued on the entries from ``i`` on that are indented more than ``n``.

        Only breaks after ``,``, ``{`` or ``[`` are read here, and the lines
        before the last may hold no quote or ``#``: a break is then always
        between two items, where YAML reads it as a space, never inside a
        scalar (where it would fold). The lines are joined with one space,
        parsed as one line, and every position is mapped back to its line.
        Returns the value, its position and the index of the next entry.
        """
        if s[0] != "{" and s[0] != "[":
            raise _Outside
        entries = self.entries
        end = len(entries)
        parts = [s]
        starts = [(0, ln, col)]       # (offset in the joined text, line, 0-based column)
        width = len(s)
        while i < end and entries[i][0] > n:
            ind, st, lnk = entries[i]
            last = parts[-1].rstrip(" ")
            if not last or last[-1] not in ",{[" or "#" in last or "'" in last or '"' in last:
                raise _Outside
            width += 1
            starts.append((width, lnk, ind))
            parts.append(st)
            width += len(st)
            i += 1
        joined = " ".join(parts)
        # Parsed as if on a line 0 at column 0: every column is then offset + 1.
        value, p = self.flow(joined, 0, 0, 0, depth + 1)
        if _TAIL.match(joined, p) is None:
            raise _Outside
        offsets = [o for o, _l, _c in starts]

        def where(c: int) -> tuple[int, int]:
            q = c - 1
            k = bisect_right(offsets, q) - 1
            o, line, c0 = starts[k]
            return line, c0 + (q - o) + 1

        _relocate(value, where)
        return value, (ln, col + 1), i

    # -- one-line values ---------------------------------------------------------
    def inline(self, s: str, ln: int, col: int, depth: int) -> tuple[Any, tuple[int, int]]:
        """The value written at the end of a line; ``col`` is its 0-based column."""
        c = s[0]
        if c == "{" or c == "[":
            value, p = self.flow(s, 0, ln, col, depth + 1)
            if _TAIL.match(s, p) is None:
                raise _Outside
            return value, (ln, col + 1)
        if c == "'" or c == '"':
            m = (_SQ if c == "'" else _DQ).match(s)
            if m is None or _TAIL.match(s, m.end()) is None:
                raise _Outside
            return m.group(1), (ln, col + 2)
        if _PLAIN_START.match(s) is None:
            raise _Outside
        k = s.find(" #")
        text = (s if k < 0 else s[:k]).rstrip(" ")
        if ": " in text or text[-1] == ":":
            raise _Outside
        return _resolve_plain(text), (ln, col + 1)

    def flow(self, s: str, p: int, ln: int, col: int, depth: int) -> tuple[Any, int]:
        """A flow mapping or sequence starting at ``s[p]``; returns it and its end.

        ``col`` is the 0-based column of ``s[0]``.
        """
        if depth > _MAX_DEPTH:
            raise _Outside
        if s[p] == "{":
            m, pos = _new_map(self.file, ln, col + p + 1)
            # The common case: 'key: scalar' items only.
            q = p + 1
            item = _FITEM.match
            resolve = _resolve_plain
            while True:
                fm = item(s, q)
                if fm is None:
                    break
                key = resolve(fm.group(1))
                if key in pos:
                    raise _Outside  # duplicate: the full path reports it
                plain = fm.group(4)
                if plain is not None:
                    value, vstart = resolve(plain), fm.start(4) + 1
                elif fm.group(2) is not None:
                    value, vstart = fm.group(2), fm.start(2) + 1
                else:
                    value, vstart = fm.group(3), fm.start(3) + 1
                m[key] = value
                pos[key] = (ln, col + fm.start(1) + 1, ln, col + vstart)
                self.count += 2
                q = fm.end()
                if fm.group(5) is None:  # the closing brace
                    return m, q
            # Anything else (nested collections, '{}'), or the rest of it.
            return self.flow_general(s, p, q, m, pos, ln, col, depth)
        seq, ipos = _new_seq(self.file, ln, col + p + 1)
        return self.flow_general(s, p, p + 1, seq, ipos, ln, col, depth)

    def flow_general(self, s: str, p: int, q: int, out: Any, pos: Any, ln: int, col: int,
                     depth: int) -> tuple[Any, int]:
        """Items of the flow collection ``out`` opened at ``s[p]``, from ``s[q]`` on."""
        is_map = s[p] == "{"
        close = "}" if is_map else "]"
        n = len(s)
        first = q == p + 1
        while q < n and s[q] == " ":
            q += 1
        if first and q < n and s[q] == close:
            return out, q + 1
        while True:
            if is_map:
                km = _FKEY.match(s, q)
                if km is None:
                    raise _Outside
                key = _resolve_plain(km.group(1))
                if key in pos:
                    raise _Outside
                kcol = col + q + 1
                q = km.end()
            if q >= n:
                raise _Outside
            c = s[q]
            if c == "{" or c == "[":
                value, end = self.flow(s, q, ln, col, depth + 1)
                vcol = col + q + 1
            elif c == "'" or c == '"':
                qm = (_SQ if c == "'" else _DQ).match(s, q)
                if qm is None:
                    raise _Outside
                value, end, vcol = qm.group(1), qm.end(), col + q + 2
            else:
                pm = _FPLAIN.match(s, q)
                if pm is None:
                    raise _Outside
                value, end, vcol = _resolve_plain(pm.group().rstrip(" ")), pm.end(), col + q + 1
            if is_map:
                self.count += 2
                out[key] = value
                pos[key] = (ln, kcol, ln, vcol)
            else:
                self.count += 1
                out.append(value)
                pos.append((ln, vcol))
            q = end
            while q < n and s[q] == " ":
                q += 1
            if q >= n:
                raise _Outside
            if s[q] == close:
                return out, q + 1
            if s[q] != ",":
                raise _Outside
            q += 1
            while q < n and s[q] == " ":
                q += 1
            if q >= n or s[q] == close:
                raise _Outside  # a trailing comma (or a line break): the full reader decides
