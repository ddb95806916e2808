"""A per-sample mode estimate held as mode indices and a names table.

:class:`ModeEstimate` is what :func:`diagnosis.result.build_result` stores in
:attr:`DiagnosisResult.mode_estimate` and ``mode_estimate_causal``: the
``(N,)`` integer array the method decided (``-1`` where undecided) and the
mode names, read like the list of names (``str`` or ``None``) it stands for.
A list of 10^6 Python strings cost the rewind method ~7 % of its run on the
paper's record; the names are now made only when the sequence is read as
names (once, then kept).
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, overload

import numpy as np

__all__ = ["ModeEstimate", "mode_indices"]


class ModeEstimate(Sequence):
    """Estimated mode per sample: ``names[indices[k]]``, None where ``indices[k] < 0``.

    Parameters
    ----------
    indices : (N,) int array
        Index into ``names`` per sample, ``-1`` where undecided. Not copied:
        the caller hands it over.
    names : sequence of str
        The bank's mode names (``ObserverBank.mode_names``).

    Notes
    -----
    Behaves as the ``list`` of names it replaces: ``len``, indexing (an int
    gives a name or None, a slice a list), iteration, ``==`` against any
    sequence (a list, a tuple, another :class:`ModeEstimate`; two estimates
    over the same names compare their index arrays), ``np.asarray`` (an
    object array of names), :meth:`tolist`, pickling. It is not a ``list``
    (``isinstance(x, list)`` is False) and is read-only; :attr:`indices`
    gives the array itself (no names made).
    """

    __slots__ = ("indices", "names", "_list")

    def __init__(self, indices: np.ndarray, names: Sequence[str]):
        self.indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        self.names = tuple(names)
        self._list: list | None = None

    def tolist(self) -> list:
        """The estimate as a list of names (None where undecided), made once."""
        if self._list is None:
            lookup = np.array(list(self.names) + [None], dtype=object)
            self._list = lookup[self.indices].tolist()
        return self._list

    def __len__(self) -> int:
        return int(self.indices.shape[0])

    @overload
    def __getitem__(self, k: int) -> str | None: ...

    @overload
    def __getitem__(self, k: slice) -> list: ...

    def __getitem__(self, k):
        if isinstance(k, slice):
            if self._list is not None:
                return self._list[k]
            return ModeEstimate(self.indices[k], self.names).tolist()
        i = int(self.indices[k])
        return None if i < 0 else self.names[i]

    def __iter__(self) -> Iterator[str | None]:
        return iter(self.tolist())

    def __contains__(self, value: object) -> bool:
        if value is None:
            return bool((self.indices < 0).any())
        if value not in self.names:
            return False
        return bool((self.indices == self.names.index(value)).any())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ModeEstimate) and other.names == self.names:
            return bool(np.array_equal(self.indices, other.indices))
        if isinstance(other, (ModeEstimate, list, tuple)):
            return self.tolist() == list(other)
        return NotImplemented

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None  # type: ignore[assignment]  # mutable-sequence semantics, as a list

    def __repr__(self) -> str:
        return repr(self.tolist())

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = np.array(self.tolist(), dtype=object)
        return out if dtype is None else out.astype(dtype)

    def __reduce__(self):
        return (ModeEstimate, (self.indices, self.names))


def mode_indices(estimate: Sequence, names: Sequence[str]) -> np.ndarray:
    """``(N,)`` int array of ``estimate``'s mode indices in ``names`` (-1: None or unknown).

    No names are read for a :class:`ModeEstimate` over the same names.
    """
    if isinstance(estimate, ModeEstimate) and estimate.names == tuple(names):
        return estimate.indices
    pos = {n: i for i, n in enumerate(names)}
    return np.array([pos.get(x, -1) if x is not None else -1 for x in estimate], dtype=np.int64)
