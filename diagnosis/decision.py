"""Decision rules of the reference paper (Abboudi & Belmajdoub 2021, 4.2-4.3).

All functions are vectorised over time. Conventions: residual arrays are
``(N, M, m)`` (time, mode ``i``, output ``j``), thresholds ``(M, m)``; an
observer that does not exist has NaN residuals and never fires.

References
----------
A. Abboudi, F. Belmajdoub, "Hybrid Diagnosis Method Applied to Switched
Mechatronic Systems", JESA 54(5), 2021, sections 4.2 (fault detection logic,
Table 2) and 4.3 (mode identification).
"""
from __future__ import annotations

import numpy as np

__all__ = ["sensor_signatures", "table2_match", "first_times", "paper_mode_votes",
           "paper_mode_identification"]


def sensor_signatures(residuals: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """``S_ij[k] = |r_ij[k]| > T_ij`` (NaN residuals give False)."""
    # two comparisons instead of |r|: no (N, M, m) float temporary, same
    # truth table (NaN compares False, and T >= 0 or not)
    Tn = thresholds[None]
    with np.errstate(invalid="ignore"):
        sig = residuals > Tn
        sig |= residuals < -Tn
    return sig


def table2_match(signatures: np.ndarray, monitored: np.ndarray) -> np.ndarray:
    """Outputs whose column of the theoretical signature table is matched.

    Table 2: a fault on output ``j`` fires every ``S_ij`` (all modes ``i``,
    monitored observers only) and no ``S_ik`` for ``k != j``. Returns ``(N,
    m)`` bool: True where the signature at that sample is exactly the column of
    output ``j``.
    """
    fired_col = np.all(signatures | ~monitored[None], axis=1) & np.any(monitored, axis=0)[None]
    any_col = np.any(signatures, axis=1)
    n_cols = any_col.sum(axis=1)
    return fired_col & (n_cols == 1)[:, None]


def first_times(t: np.ndarray, alarms: np.ndarray, output_names) -> list:
    """``[(time, output)]`` of the first alarm of each output, in time order."""
    out = []
    for j, name in enumerate(output_names):
        idx = np.flatnonzero(alarms[:, j])
        if idx.size:
            out.append((float(t[idx[0]]), name))
    return sorted(out)


def paper_mode_votes(residuals: np.ndarray) -> np.ndarray:
    """``S_j[k]``: for each output the mode with the smallest ``|r_ij[k]|``.

    Ties go to the lowest mode index (the paper's loop keeps the first
    minimum, ``if r_ij < Min``). Outputs without any observer vote -1.
    """
    # a running minimum over the modes: M passes over (N, m) arrays, no
    # transposed copy; the strict < keeps the first minimum on ties
    N, M, m = residuals.shape
    votes = np.full((N, m), -1, dtype=np.intp)
    # by blocks of rows: the temporaries stay in cache (a fresh (N, m) array
    # per temporary costs more in page faults than the arithmetic)
    B = max(1, min(N, 1 << 14))
    best = np.empty((B, m))
    ri = np.empty((B, m))
    better = np.empty((B, m), dtype=bool)
    for k0 in range(0, N, B):
        k1 = min(N, k0 + B)
        n = k1 - k0
        bs, rs, bt, vs = best[:n], ri[:n], better[:n], votes[k0:k1]
        bs.fill(np.inf)
        for i in range(M):
            np.abs(residuals[k0:k1, i, :], out=rs)
            np.less(rs, bs, out=bt)     # False for NaN: a missing observer never votes
            # masked copies, not boolean indexing (no gathered temporaries)
            np.copyto(bs, rs, where=bt)
            np.copyto(vs, i, where=bt)
    return votes


def paper_mode_identification(votes: np.ndarray) -> np.ndarray:
    """The active mode from the votes: ``S_c`` if ``V_c > m/2`` else -1.

    ``V_j`` counts the outputs whose vote equals output ``j``'s; ``c`` is the
    first output with the largest count. -1 is the paper's "fault mode"
    (more than half of the outputs disagree).
    """
    N, m = votes.shape
    V = np.zeros((N, m), dtype=int)
    for j in range(m):
        V[:, j] = np.sum(votes == votes[:, [j]], axis=1)
    V[votes < 0] = 0
    c = np.argmax(V, axis=1)
    Vc = V[np.arange(N), c]
    mode = votes[np.arange(N), c]
    return np.where(Vc > m / 2, mode, -1)
