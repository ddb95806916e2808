"""Observer gains by pole placement, with an observability check.

One Luenberger observer ``O_ij`` per mode ``i`` and output ``j`` reads the
single output ``y_j``; its gain ``L_ij`` (a column of ``n`` entries) places the
eigenvalues of ``A_i - L_ij C_ij`` at the requested poles.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bondgraph.errors import HybondError

__all__ = ["UnobservableError", "PolePlacementError", "is_observable", "observer_gain"]


class UnobservableError(HybondError):
    """A pair ``(A_i, C_ij)`` is not observable: no gain can place all poles."""

    def __init__(self, mode: str, output: str, rank: int, n: int):
        self.mode, self.output, self.rank, self.n = mode, output, rank, n
        super().__init__(
            f"mode {mode!r}, output {output!r}: (A, C) is not observable "
            f"(observability rank {rank} < {n} states); this output cannot be monitored "
            f"by its own observer in this mode (hint: pass unobservable='drop' to "
            f"skip it with a warning, or measure another variable)")


class PolePlacementError(HybondError):
    """Pole placement did not reach the requested poles (numerically)."""


def observability_rank(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> int:
    """Rank of the observability matrix ``[C; CA; ...; CA^(n-1)]``.

    Notes
    -----
    Each block row is normalised to unit norm before the SVD, so that a
    badly scaled model (states of very different magnitudes, as currents,
    speeds and levels) is not declared unobservable by a tolerance relative to
    its largest row.
    """
    n = A.shape[0]
    rows, M = [], np.atleast_2d(C).astype(float)
    for _ in range(n):
        for r in M:
            nrm = np.linalg.norm(r)
            rows.append(r / nrm if nrm > 0 else r)
        M = M @ A
    O = np.array(rows)
    s = np.linalg.svd(O, compute_uv=False)
    return int(np.sum(s > tol * max(1.0, s[0]))) if s.size else 0


def is_observable(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> bool:
    """True when ``(A, C)`` is observable (see :func:`observability_rank`)."""
    return observability_rank(A, C, tol) == A.shape[0]


def observer_gain(A: np.ndarray, C: np.ndarray, poles: Sequence[complex], *,
                  mode: str = "?", output: str = "?") -> np.ndarray:
    """Gain ``L`` (shape ``(n,)``) with ``eig(A - L C) = poles`` for one output row ``C``.

    Parameters
    ----------
    A : (n, n) array
    C : (n,) or (1, n) array
        The row of the measured output.
    poles : sequence of n complex
        Closed under conjugation. Repeated poles are allowed.
    mode, output : str
        Names used in error messages.

    Returns
    -------
    L : (n,) float array

    Raises
    ------
    UnobservableError
        If ``(A, C)`` is not observable.
    PolePlacementError
        If the placed poles miss the requested ones by more than 1e-3 relative.

    Notes
    -----
    By duality ``L = place(A^T, C^T, poles)^T``. ``control.place`` (the
    Kautsky-Nichols-Van Dooren algorithm of scipy) refuses a pole repeated more
    often than the number of outputs (1 here), so repeated poles go through
    Ackermann's formula (``control.acker``). With one output the gain is
    unique, so both give the same answer when both apply.
    """
    import control

    A = np.asarray(A, dtype=float)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = A.shape[0]
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (n,):
        raise PolePlacementError(f"mode {mode!r}, output {output!r}: {poles.size} poles "
                                 f"given for {n} states")
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise PolePlacementError(f"mode {mode!r}, output {output!r}: poles must be closed "
                                 f"under complex conjugation, got {list(poles)}")
    rank = observability_rank(A, C)
    if rank < n:
        raise UnobservableError(mode, output, rank, n)
    repeated = len(np.unique(np.round(poles, 12))) < n
    if repeated:
        L = np.asarray(control.acker(A.T, C.T, poles)).T
    else:
        try:
            L = np.asarray(control.place(A.T, C.T, poles)).T
        except (ValueError, np.linalg.LinAlgError):
            L = np.asarray(control.acker(A.T, C.T, poles)).T
    L = np.real(L).reshape(n)
    want = poles
    scale = max(1.0, float(np.max(np.abs(want))))
    # Single-output placement of clustered poles is ill-conditioned (a pole of
    # multiplicity k is only placed to ~eps^(1/k)): refuse only a clear miss.
    # The bank uses the gain actually computed, so its observers have the
    # placed poles, whatever their small distance to the requested ones.
    tol = 1e-3
    got = np.linalg.eigvals(A - np.outer(L, C[0]))
    if not repeated and _pole_distance(got, want) > tol * scale:
        # the iterative placement can stall on single-output problems: the
        # gain is unique, so Ackermann's formula is a valid second opinion
        L2 = np.real(np.asarray(control.acker(A.T, C.T, poles)).T).reshape(n)
        got2 = np.linalg.eigvals(A - np.outer(L2, C[0]))
        if _pole_distance(got2, want) < _pole_distance(got, want):
            L, got = L2, got2
    if _pole_distance(got, want) > tol * scale:
        raise PolePlacementError(f"mode {mode!r}, output {output!r}: placed poles {got} differ "
                                 f"from the requested {want} (ill-conditioned placement: "
                                 f"spread the poles or move them closer to the model's)")
    return L


def _pole_distance(got: np.ndarray, want: np.ndarray) -> float:
    """Largest distance between matched poles (optimal one-to-one matching)."""
    from scipy.optimize import linear_sum_assignment

    D = np.abs(got[:, None] - want[None, :])
    r, c = linear_sum_assignment(D)
    return float(D[r, c].max())
