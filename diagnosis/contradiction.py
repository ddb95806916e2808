"""The contradiction test of the rewind method: an active mode the data keep contradicting.

The switch test (:mod:`diagnosis.switch_test`) weighs a switch over one
search window (a few observer time constants). A switch the test and the
guards both miss -- a state-triggered switch at a *grazing* crossing, where
the guarded output only touches its threshold and turns back, so that
neither the measured nor the predicted output holds the guard for more than
a sample or two in noise -- leaves the estimate in the old mode for good: a
window then holds too little evidence against it (the modes differ by less
than the noise per sample), and every later window starts from the old
mode's state, which the observers keep close to the data.

The bank runs the observers of every mode on the same data, each restarted
at the last switch. Their residuals give, per sample, the evidence for mode
``b`` against the active mode ``a``:

    x_ab[k] = sum_j (q_aj[k]^2 - q_bj[k]^2),   q_ij = r_ij / sigma_ij

over the healthy outputs both modes monitor, ``sigma_ij`` the fault-free
rms of residual ``r_ij`` in its own mode (learnt): on data of mode ``a``,
``q_a`` is at its fault-free level and ``q_b`` carries the modes' mismatch
on top of the noise, so ``E[x_ab] <= 0``; on data of ``b`` the opposite (the
log-variance term of a gaussian likelihood ratio is left out on purpose: a
mode with quieter observers would win on noise alone). Its
CUSUM (Page's test), ``S[k] = max(0, S[k-1] + x_ab[k])``, grows without
bound while ``b`` explains the data better than ``a``, and stays small on
fault-free data of ``a``, whatever the window. The bound is learnt with the
thresholds: the largest ``S`` of the fault-free run in each mode ``a`` (the
handed-over residuals of :func:`diagnosis.pipeline.residuals_with_handover`),
times the learning factor. Above it the active mode is contradicted by the
data; the switch is dated at the CUSUM's last zero (its change-point
estimate).

Notes
-----
``S`` is evaluated as ``D[k] - min(m0, min_{j<=k} D[j])`` with ``D`` the
running sum (``D[k] = D[k-1] + x[k]``): the same additions, in the same order,
whether over a chunk of rows (offline) or one row at a time (streaming).
Residuals are correlated in time, so the bound is learnt, not taken from the
chi-square law. Limits: modes whose residuals differ by much less than the
noise need long stays to be told apart (the delay grows as the inverse of
the mean of ``x``); the learning run must visit the mode.
"""
from __future__ import annotations

import numpy as np

__all__ = ["increments", "cusum", "learn_bounds", "RecordIncrements"]


def increments(z: np.ndarray, a: int, b: int, use: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``x_ab`` of rows ``z`` ``(L, M, m)`` (residuals over thresholds) over the outputs ``use`` ``(m,)``.

    ``scale`` ``(M, m)``: ``T / sigma`` (so that ``z * scale = r / sigma``).
    Non-finite rows (a missing sample) count 0: no evidence either way.
    """
    za = z[:, a, :][:, use] * scale[a, use]
    zb = z[:, b, :][:, use] * scale[b, use]
    x = (za * za - zb * zb).sum(axis=1)
    x[~np.isfinite(x)] = 0.0
    return x


class RecordIncrements:
    """:func:`increments` of a record's rows over every output, per pair of modes
    ``(a, b)`` and block of :attr:`BLOCK` rows on first use, read by slices.

    :func:`increments` works row by row (a row's number does not depend on the
    rows around it), so a slice of a block's increments is the increments of
    the slice: the offline driver reads each chunk's evidence from here
    instead of recomputing it at every look-ahead (the full-output trackers'
    innovations, :mod:`diagnosis.mode_evidence`, are computed once per record
    too). Blocks, not the whole record: a pair is read only while ``a`` is
    the active mode.

    Parameters
    ----------
    z : (N, M, m) array
        The record's rows.
    scale : (M, m) array
        As for :func:`increments`.
    """

    #: rows per block
    BLOCK = 8192

    def __init__(self, z: np.ndarray, scale: np.ndarray):
        self.z, self.scale = z, scale
        self.use = np.ones(z.shape[2], dtype=bool)
        self._x: dict = {}

    def _block(self, a: int, b: int, i: int) -> np.ndarray:
        x = self._x.get((a, b, i))
        if x is None:
            B = self.BLOCK
            x = self._x[(a, b, i)] = increments(self.z[i * B:(i + 1) * B], a, b, self.use,
                                                self.scale)
        return x

    def __call__(self, a: int, b: int, k0: int, k1: int) -> np.ndarray:
        """``increments(z[k0:k1], a, b, every output, scale)`` (a copy)."""
        B = self.BLOCK
        i0, i1 = k0 // B, max(k0, k1 - 1) // B
        if i0 == i1:
            return self._block(a, b, i0)[k0 - i0 * B:k1 - i0 * B].copy()
        x = np.concatenate([self._block(a, b, i) for i in range(i0, i1 + 1)])
        return x[k0 - i0 * B:k1 - i0 * B]


def cusum(x: np.ndarray, d0, m0) -> tuple[np.ndarray, np.ndarray]:
    """Running sum ``D`` (from ``d0``) and running minimum (from ``m0``) of increments ``x``
    along axis 0.

    ``S = D - min`` is the one-sided CUSUM (0 at the start when ``d0 == m0``):
    Page's recursion ``S_k = max(0, S_{k-1} + x_k)`` in closed form.
    ``x`` is ``(L,)`` or ``(L, ...)``; ``d0`` and ``m0`` are scalars or
    broadcast to ``x.shape[1:]`` (one state per column).
    """
    x = np.asarray(x, dtype=float)
    tail = x.shape[1:]
    d = np.broadcast_to(np.asarray(d0, dtype=float), tail)[None]
    m = np.broadcast_to(np.asarray(m0, dtype=float), tail)[None]
    D = np.cumsum(np.concatenate([d, x]), axis=0)[1:]
    mn = np.minimum.accumulate(np.concatenate([m, D]), axis=0)[1:]
    return D, mn


def learn_bounds(R: np.ndarray, T: np.ndarray, modes: np.ndarray, names,
                 monitored: np.ndarray, margin: int, factor: float,
                 switch_margin: int | None = None) -> dict:
    """The test's learnt constants from a fault-free run.

    ``R`` ``(N, M, m)`` residuals of observers handed over at the run's true
    switches, ``T`` the thresholds, ``modes`` the physical mode per sample,
    ``margin`` samples left out after the start and ``switch_margin``
    (default ``margin``) after each switch (the observers' transient; the
    method starts its CUSUM as late). Free-running trackers
    (:mod:`diagnosis.mode_evidence`) are not restarted at a switch: their
    transient after one is part of what the method sees, ``switch_margin=0``.

    Returns ``{"scale": (M, m) T / sigma, "bound": (M, M)}``: ``sigma_ij`` the
    rms of ``r_ij`` over the samples of mode ``i``; ``bound[a, b]`` ``factor``
    times the largest CUSUM ``S_ab`` on the data of mode ``a``; inf where a
    mode of the pair never stays longer than the margin (no test there) and
    on the diagonal.
    """
    M = len(names)
    N = R.shape[0]
    idx = np.array([list(names).index(str(m)) if str(m) in names else -1 for m in modes])
    cuts = [0, *(np.flatnonzero(idx[1:] != idx[:-1]) + 1).tolist(), N]
    sm = margin if switch_margin is None else int(switch_margin)
    segs = [(int(idx[k0]), max(k0 + sm, margin), k1) for k0, k1 in zip(cuts[:-1], cuts[1:])
            if idx[k0] >= 0 and max(k0 + sm, margin) < k1]
    sig = np.full(R.shape[1:], np.nan)
    for i in range(M):
        rows = [R[s:e, i] for a, s, e in segs if a == i]
        if rows:
            with np.errstate(invalid="ignore"):
                sig[i] = np.sqrt(np.nanmean(np.concatenate(rows) ** 2, axis=0))
    ok = np.isfinite(sig) & (sig > 0)
    scale = np.where(ok, T / np.where(ok, sig, 1.0), np.nan)
    out = np.full((M, M), -np.inf)
    z = R / T[None]
    for a, s, e in segs:
        for b in range(M):
            use = monitored[a] & monitored[b] & ok[a] & ok[b]
            if b == a or not use.any():
                continue
            D, mn = cusum(increments(z[s:e], a, b, use, scale), 0.0, 0.0)
            out[a, b] = max(out[a, b], float(np.max(D - mn)))
    for a in range(M):
        for b in range(M):
            if not (ok[a] & ok[b] & monitored[a] & monitored[b]).any() or \
                    not any(sa == b for sa, _, _ in segs):
                out[a, b] = -np.inf       # b never seen: its noise level is unknown
    out = np.where(np.isfinite(out), factor * np.maximum(out, 0.0), np.inf)
    np.fill_diagonal(out, np.inf)
    return {"scale": np.nan_to_num(scale, nan=1.0), "bound": out}
