"""Domain exceptions and the located problem record shared by every stage.

Every message a user sees points at a place in a model file: ``file:line:col``,
1-based, as compilers and linters print them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .limits import MAX_SHOWN_PROBLEMS, safe_text

__all__ = ["Location", "Problem", "HybondError", "ModelError", "CausalityError",
           "DerivationError", "SimulationError", "ScenarioError", "ParameterError",
           "with_location"]


@dataclass(frozen=True, slots=True, init=False)
class Location:
    """A place in a source file (1-based line and column; None when unknown)."""

    file: str | None = None
    line: int | None = None
    column: int | None = None

    # A large model has a location per parameter, element and bond (10^5 for
    # the 10^4-stage ladder): the slots' own setters cost half of the
    # generated frozen __init__'s object.__setattr__ calls, and slots keep
    # no __dict__ (what the dataclass stays: frozen, compared and hashed by
    # its fields).
    def __init__(self, file: str | None = None, line: int | None = None,
                 column: int | None = None) -> None:
        _set_file(self, file)
        _set_line(self, line)
        _set_column(self, column)

    def __str__(self) -> str:
        parts = [safe_text(self.file) if self.file else "<string>"]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)


# The slots' member descriptors' setters (the frozen class refuses setattr).
_set_file: Any = vars(Location)["file"].__set__
_set_line: Any = vars(Location)["line"].__set__
_set_column: Any = vars(Location)["column"].__set__


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a model file.

    Attributes
    ----------
    message : str
        What is wrong, one line.
    location : Location
        Where it is.
    hint : str or None
        How to fix it, one line.
    code : str or None
        Stable identifier of the kind of problem (``"M201"``...).
    """

    message: str
    location: Location = Location()
    hint: str | None = None
    code: str | None = None

    @property
    def file(self) -> str | None:
        return self.location.file

    @property
    def line(self) -> int | None:
        return self.location.line

    @property
    def column(self) -> int | None:
        return self.location.column

    def __str__(self) -> str:
        text = f"{self.location}: {self.code + ' ' if self.code else ''}{self.message}"
        if self.hint:
            text += f" (hint: {self.hint})"
        return safe_text(text)


class HybondError(Exception):
    """Base of every error hybond raises on purpose.

    ``location`` (None when unknown) is where the cause lies in a model or
    scenario file; the command line prints it in front of the message.
    """

    location: Location | None = None


def with_location(exc: HybondError, location: Location | None) -> HybondError:
    """``exc`` with ``location`` set unless it already has one (for ``raise ... from``)."""
    if getattr(exc, "location", None) is None and location is not None:
        exc.location = location
    return exc


class ModelError(HybondError, ValueError):
    """A model file (or model built in Python) is invalid.

    Carries *every* problem found, not just the first, in ``problems``.
    """

    def __init__(self, problems: list[Problem] | Problem | str):
        if isinstance(problems, str):
            problems = [Problem(problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems: list[Problem] = list(problems)
        super().__init__(self._text())

    def _text(self) -> str:
        if len(self.problems) == 1:
            return str(self.problems[0])
        shown = self.problems[:MAX_SHOWN_PROBLEMS]
        text = f"{len(self.problems)} problems:\n" + "\n".join(str(p) for p in shown)
        if len(self.problems) > len(shown):
            text += f"\n... and {len(self.problems) - len(shown)} more problems"
        return text


class CausalityError(HybondError):
    """Causality makes the requested operation impossible (e.g. a causal conflict)."""


class DerivationError(HybondError):
    """The state-space model cannot be derived (singular loop, input derivatives...)."""


class SimulationError(HybondError):
    """A simulation cannot proceed (Zeno behaviour, unknown mode...)."""


class ParameterError(HybondError, ValueError):
    """Parameter values make a model numerically meaningless (a zero divisor, an
    entry that is not a finite real number). A ValueError too, for callers that
    evaluate matrices numerically."""


class ScenarioError(ModelError):
    """A scenario file is invalid; same contract as :class:`ModelError`."""
