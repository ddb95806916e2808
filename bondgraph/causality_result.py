"""Result types of causality assignment (see :func:`bondgraph.assign_causality`).

Kept apart from the SCAP algorithm so that consumers (lint, draw, derivation)
depend on the data, not on the algorithm.

Causal stroke convention
------------------------
The causal stroke of a bond sits at the end whose element *receives* the effort
(effort is its input, flow its output). ``strokes[bond] == element at the stroke
end``; the element at the other end imposes the effort. Examples: ``Se -> 1``
has its stroke at the ``1`` end; an I in integral causality receives effort
(dp/dt = e) and imposes flow, so its stroke is at the I end; a C in integral
causality imposes effort (e = q/C), so its stroke is at the junction end.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, MutableMapping
from dataclasses import dataclass, field
from typing import Literal

from .errors import Location

__all__ = ["Severity", "Diagnostic", "AlgebraicLoop", "CausalityResult", "Strokes"]

Severity = Literal["error", "warning", "info"]


@dataclass(frozen=True)
class Diagnostic:
    """One lint finding.

    Attributes
    ----------
    code : str
        Stable code (see ``docs/lint-codes.md``).
    severity : {"error", "warning", "info"}
    message : str
        One line, without the mode.
    elements, bonds : tuple of str
        What is involved (element / bond names).
    mode : str or None
        The mode that shows it; None when it holds in every mode.
    location : Location
        Where to point the user (usually the first element involved).
    hint : str or None
        One-line fix.
    """

    code: str
    severity: Severity
    message: str
    elements: tuple[str, ...] = ()
    bonds: tuple[str, ...] = ()
    mode: str | None = None
    location: Location = Location()
    hint: str | None = None


@dataclass(frozen=True)
class AlgebraicLoop:
    """A set of R elements and bonds whose equations must be solved together."""

    resistors: tuple[str, ...]
    bonds: tuple[str, ...]


class Strokes(MutableMapping[str, str]):
    """Bond name -> element at the stroke end, as a dict built on first read.

    What :func:`bondgraph.assign_causality` returns as
    :attr:`CausalityResult.strokes`: SCAP works on bond and element positions,
    and the name -> name dict is one more pass over every bond (about a tenth
    of SCAP on 10^6 bonds) that checking a model never reads. The dict is
    built from those positions the first time anything but ``len`` reads it;
    from then on this is that dict (same order, same contents, mutable).
    ``copy()`` and pickling give a plain ``dict``.
    """

    __slots__ = ("_dict", "_make", "_len")

    def __init__(self, make: Callable[[], dict[str, str]], length: int) -> None:
        self._dict: dict[str, str] | None = None
        self._make: Callable[[], dict[str, str]] | None = make
        self._len = length

    def _get(self) -> dict[str, str]:
        # The strokes as a plain dict (built now if not yet).
        d = self._dict
        if d is None:
            assert self._make is not None
            d = self._dict = self._make()
            self._make = None
        return d

    def __getitem__(self, bond: str) -> str:
        return self._get()[bond]

    def __setitem__(self, bond: str, element: str) -> None:
        self._get()[bond] = element

    def __delitem__(self, bond: str) -> None:
        del self._get()[bond]

    def __iter__(self) -> Iterator[str]:
        return iter(self._get())

    def __len__(self) -> int:
        return self._len if self._dict is None else len(self._dict)

    def __contains__(self, bond: object) -> bool:
        return bond in self._get()

    def get(self, bond, default=None):
        return self._get().get(bond, default)

    def keys(self):
        return self._get().keys()

    def values(self):
        return self._get().values()

    def items(self):
        return self._get().items()

    def copy(self) -> dict[str, str]:
        return self._get().copy()

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Strokes):
            return self._get() == other._get()
        if isinstance(other, Mapping):
            return self._get() == (other if isinstance(other, dict) else dict(other.items()))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # mutable, as a dict

    def __repr__(self) -> str:
        return repr(self._get())

    def __reduce__(self):
        return dict, (self._get(),)


@dataclass
class CausalityResult:
    """Causality of one mode of a bond graph.

    Attributes
    ----------
    mode : str
    strokes : mapping of str to str
        Bond name -> element at the stroke end (the element receiving effort).
        Every bond, detector bonds included (a De receives the junction effort;
        a Df's stroke sits at the junction end). Bonds left open because of an
        error are absent. A dict, or (from :func:`bondgraph.assign_causality`)
        a :class:`Strokes`, which behaves as one and builds it on first read;
        ``strokes.copy()`` gives a plain dict either way.
    states : list of str
        Storage elements in integral causality, file order.
    derivative : list of str
        Storage elements in derivative causality, file order.
    algebraic_loops : list of AlgebraicLoop
    diagnostics : list of Diagnostic
    off : frozenset of str
        Switched junctions that are off in this mode.
    """

    mode: str
    strokes: MutableMapping[str, str] = field(default_factory=dict)
    states: list[str] = field(default_factory=list)
    derivative: list[str] = field(default_factory=list)
    algebraic_loops: list[AlgebraicLoop] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    off: frozenset[str] = frozenset()

    @property
    def ok(self) -> bool:
        """No error-level diagnostic."""
        return not any(d.severity == "error" for d in self.diagnostics)

    def effort_setter(self, bond, model) -> str:
        """Element that imposes the effort on ``bond`` (the end without the stroke)."""
        b = model.bond(bond) if isinstance(bond, str) else bond
        return b.other(self.strokes[b.name])
