"""Resource limits and bounded helpers for reading untrusted files.

A model or scenario file is data from anyone: reading it, and reporting
what is wrong with it, must cost time and output bounded by the file's size,
whatever it holds. This module holds the stated limits and the few helpers
that keep error reporting bounded:

* :func:`short_repr` -- the ``repr`` of a value cut to a few dozen characters
  *without* building the full repr first (a YAML alias bomb is a small file
  whose values, once expanded, have 10**9 items: shared, not copied, by
  :mod:`bondgraph.yamlio`, but a plain ``repr`` would expand them).
* :func:`closest` -- the "did you mean" suggestion, with a total work budget
  per file (:func:`suggestion_budget`) so that 5000 unknown names against
  5000 known ones stay linear instead of 25 million string comparisons.

Limits
------
:data:`MAX_FILE_BYTES`
    Largest model or scenario file read (64 MiB).
:data:`MAX_SAMPLES`
    Most samples one simulation may produce (5e7: 5e7 samples of a 3-state,
    3-output plant are ~4 GB of arrays).
:data:`MAX_FAULTS`
    Most faults in one scenario (1000).
:data:`MAX_SHOWN_PROBLEMS`
    Problems printed per error (the rest are counted, never dropped silently).
"""
from __future__ import annotations

import contextlib
import contextvars
import difflib
import reprlib
from collections.abc import Iterable, Iterator
from typing import Any

__all__ = ["MAX_FILE_BYTES", "MAX_SAMPLES", "MAX_FAULTS", "MAX_SHOWN_PROBLEMS", "short_repr",
           "closest", "suggestion_budget", "safe_text", "read_source"]

MAX_FILE_BYTES = 64 * 1024 * 1024
MAX_SAMPLES = 50_000_000
MAX_FAULTS = 1000
MAX_SHOWN_PROBLEMS = 200

#: Candidate names all the suggestions for one file may compare against
#: (difflib takes 10-40 us per comparison: at most about 0.3 s per file).
_SUGGESTION_BUDGET = 15_000
_budget: contextvars.ContextVar[list[int] | None] = contextvars.ContextVar(
    "hybond_suggestion_budget", default=None)


class _ShortRepr(reprlib.Repr):
    """reprlib with small limits; reprlib never builds the full repr of a container."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel = 3
        self.maxlist = self.maxtuple = self.maxset = self.maxdict = 4
        self.maxstring = 60
        self.maxother = 40
        self.maxlong = 40

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 1000:  # str() of a huge int is quadratic, and refused past 4300 digits
            return f"<an integer of about {int(x.bit_length() * 0.30103)} digits>"
        return super().repr_int(x, level)

    # YamlMap / YamlSeq are dict / list subclasses: reprlib dispatches on the
    # class name, so route them to the plain container handlers.
    def repr_YamlMap(self, x: dict, level: int) -> str:
        return self.repr_dict(x, level)

    def repr_YamlSeq(self, x: list, level: int) -> str:
        return self.repr_list(x, level)


_SHORT = _ShortRepr()


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to about ``limit`` characters, in bounded time.

    Containers show their first few items (``[1, 2, 3, 4, ...]``), strings
    their first 60 characters with ``...`` in the middle, huge integers
    their first and last digits. Never raises.
    """
    try:
        text = _SHORT.repr(value)
    except Exception:  # a hostile __repr__ (programmatic models)
        text = f"<{type(value).__name__}>"
    if len(text) > limit:
        text = text[:limit - 3] + "..."
    return safe_text(text)


def safe_text(text: str) -> str:
    """``text`` as one printable line.

    Newlines and other control characters become ``\\n``-style escapes and
    lone surrogates (which cannot be encoded to UTF-8) become ``\\udcxx``,
    so that a file or element name can neither forge an extra output line
    (a finding a CI would read) nor crash printing.
    """
    if text.isprintable() and not any(0xD800 <= ord(ch) <= 0xDFFF for ch in text):
        return text
    out = []
    for ch in text:
        o = ord(ch)
        if 0xD800 <= o <= 0xDFFF:
            out.append(f"\\u{o:04x}")
        elif ch.isprintable():
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape").decode("ascii"))
    return "".join(out)


@contextlib.contextmanager
def suggestion_budget(comparisons: int = _SUGGESTION_BUDGET) -> Iterator[None]:
    """Share one budget of suggestion work among every :func:`closest` call inside.

    A loader wraps the reading of one file in it; nested uses keep the outer
    budget (the scenario's model file shares the scenario's).
    """
    if _budget.get() is not None:
        yield
        return
    token = _budget.set([comparisons])
    try:
        yield
    finally:
        _budget.reset(token)


def closest(word: Any, choices: Iterable[str], *, cutoff: float = 0.5) -> str | None:
    """The choice most similar to ``word`` (difflib ratio >= ``cutoff``), or None.

    Inside :func:`suggestion_budget` the comparisons of all calls share a
    budget; once it is spent, suggestions stop (the messages keep their
    generic hints). Outside, one call compares against at most 2000 choices.
    """
    word = str(word)
    if len(word) > 200:
        return None
    budget = _budget.get()
    pool: list[str] = []
    cost = 0
    cap = budget[0] if budget is not None else 2000
    for c in choices:
        if cost >= cap:
            break
        if isinstance(c, str):
            cost += 1
            pool.append(c)
    if budget is not None:
        budget[0] = max(0, budget[0] - cost)
    if not pool:
        return None
    pool.sort()  # ties resolved the same way whatever the set order
    found = difflib.get_close_matches(word, pool, n=1, cutoff=cutoff)
    return found[0] if found else None


def read_source(path: str, *, what: str = "file", read_code: str = "M000",
                text_code: str = "M001", error: type | None = None) -> str:
    """The UTF-8 text of a model or scenario file, or a located error.

    Refuses, with ``error`` (default :class:`~bondgraph.errors.ModelError`)
    and one problem: paths that cannot be opened, directories, FIFOs and
    devices (opening a FIFO for reading would block until a writer comes),
    files larger than :data:`MAX_FILE_BYTES`, and text that is not UTF-8.
    """
    import os
    import stat

    from .errors import Location, ModelError, Problem

    error = error or ModelError
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(Problem(f"cannot read {what}: {exc.strerror or exc}", Location(path),
                            code=read_code, hint="check the path")) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a directory" if stat.S_ISDIR(st.st_mode) else
                    "a FIFO" if stat.S_ISFIFO(st.st_mode) else "not a regular file")
            raise error(Problem(f"cannot read {what}: it is {kind}", Location(path),
                                code=read_code, hint="give the path of a YAML file "
                                                     "('-' reads standard input)"))
        if st.st_size > MAX_FILE_BYTES:
            raise error(Problem(f"{what} too large ({st.st_size} bytes, at most "
                                f"{MAX_FILE_BYTES})", Location(path, 1, 1), code=read_code,
                                hint="model and scenario files are small text files"))
        with os.fdopen(fd, "rb") as fh:
            fd = -1
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise error(Problem(f"cannot read {what}: {exc.strerror or exc}", Location(path),
                            code=read_code, hint="check the path")) from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise error(Problem(f"{what} too large (more than {MAX_FILE_BYTES} bytes)",
                            Location(path, 1, 1), code=read_code,
                            hint="model and scenario files are small text files"))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise error(Problem(f"{what} is not UTF-8 text ({exc.reason})",
                            Location(path, line, col), code=text_code,
                            hint="save the file as UTF-8")) from None
