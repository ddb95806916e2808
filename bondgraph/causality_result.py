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

from dataclasses import dataclass, field
from typing import Literal

from .errors import Location

__all__ = ["Severity", "Diagnostic", "AlgebraicLoop", "CausalityResult"]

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


@dataclass
class CausalityResult:
    """Causality of one mode of a bond graph.

    Attributes
    ----------
    mode : str
    strokes : dict of str to str
        Bond name -> element at the stroke end (the element receiving effort).
        Every bond, detector bonds included (a De receives the junction effort;
        a Df's stroke sits at the junction end). Bonds left open because of an
        error are absent.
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
    strokes: dict[str, str] = field(default_factory=dict)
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
