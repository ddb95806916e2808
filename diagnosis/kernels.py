"""Compiled kernel of the observer bank's free-running recursion (numba).

:meth:`diagnosis.lti.BlockBank.run` evaluates every block ``o``::

    x_o[k+1] = Phi_o x_o[k] + Ga_o w[k] + Gb_o w[k+1],   r[k, o] = h_o . x_o[k] + j_o . w[k]

by modal first-order filters (the numpy path, :mod:`diagnosis.lti`). This
kernel runs the same recursion directly, sample-major (all blocks' states
stay in cache, ``r`` is written row by row): one pass over the record, no
temporaries beyond ``r`` (the modal path holds a chunk of complex modal
coordinates and the products of the inputs).

Notes
-----
Each block reads only the input columns its matrices use: an observer of
output ``j`` reads ``u`` and ``y_j`` (2 of the paper's 4 columns), so the
input products per sample and block drop from ``n (2 q + 1) + q`` to
``n (2 q_o + 1) + q_o``; the sums are the plain recursion's, term for term.
A record with a non-finite input runs the dense recursion, so that NaN spreads
exactly as in the reference path (``0 * NaN`` is NaN in every block).

It equals :meth:`BlockBank.run_direct` (the plain recursion, the reference)
up to rounding (summation order), and the modal path to its rounding
(tests/test_bank_kernel.py). Used when :func:`bondgraph.compiled.enabled`
(numba installed, ``HYBOND_KERNELS`` not ``0``) and the states are not asked
for.
"""
from __future__ import annotations

import functools

import numba
import numpy as np

__all__ = ["run"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _recursion(Phi, Ga, Gb, h, jv, cols, ncol, x0, w, r, x_last):
    # Ga, Gb, jv hold block o's used input columns cols[o, :ncol[o]] only.
    N = w.shape[0]
    No, n = h.shape
    x = x0.copy()
    xn = np.empty_like(x)
    for k in range(N):
        for o in range(No):
            s = 0.0
            for c in range(ncol[o]):
                s += jv[o, c] * w[k, cols[o, c]]
            for i in range(n):
                s += h[o, i] * x[o, i]
            r[k, o] = s
        if k + 1 == N:
            break
        for o in range(No):
            for i in range(n):
                s = 0.0
                for c in range(ncol[o]):
                    cc = cols[o, c]
                    s += Ga[o, i, c] * w[k, cc] + Gb[o, i, c] * w[k + 1, cc]
                for l in range(n):
                    s += Phi[o, i, l] * x[o, l]
                xn[o, i] = s
        x, xn = xn, x
    for o in range(No):
        for i in range(n):
            x_last[o, i] = x[o, i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _recursion_dense(Phi, Ga, Gb, h, jv, x0, w, r, x_last):
    # The plain recursion, for records with non-finite inputs: NaN spreads
    # exactly as in the reference path (0 * NaN is NaN in every block).
    N, q = w.shape
    No, n = h.shape
    x = x0.copy()
    xn = np.empty_like(x)
    for k in range(N):
        for o in range(No):
            s = 0.0
            for c in range(q):
                s += jv[o, c] * w[k, c]
            for i in range(n):
                s += h[o, i] * x[o, i]
            r[k, o] = s
        if k + 1 == N:
            break
        for o in range(No):
            for i in range(n):
                s = 0.0
                for c in range(q):
                    s += Ga[o, i, c] * w[k, c] + Gb[o, i, c] * w[k + 1, c]
                for l in range(n):
                    s += Phi[o, i, l] * x[o, l]
                xn[o, i] = s
        x, xn = xn, x
    for o in range(No):
        for i in range(n):
            x_last[o, i] = x[o, i]


#: Records at least this long run a kernel compiled for their block size and
#: input width (loop bounds known to the compiler: fully unrolled inner
#: loops, ~1.4x the generic kernel on the paper's bank). Compiling one costs
#: ~1-2 s once per (state size, width) and installation (numba's disk cache);
#: shorter records use the generic kernel.
SPECIALISE_FROM = 200_000
_MAX_SPECIAL = 8


@functools.lru_cache(maxsize=None)
def _specialised(n: int, width: int):
    """The recursion with ``n`` states and ``width`` input columns per block as constants.

    The constants are closure variables: numba compiles them in (and caches
    each closure separately on disk, keyed by their values).
    """
    @numba.njit(cache=True, nogil=True, error_model="numpy")
    def recursion(Phi, Ga, Gb, h, jv, cols, x0, w, r, x_last):  # pragma: no cover - compiled
        N = w.shape[0]
        No = h.shape[0]
        x = x0.copy()
        xn = np.empty_like(x)
        for k in range(N):
            for o in range(No):
                s = 0.0
                for c in range(width):
                    s += jv[o, c] * w[k, cols[o, c]]
                for i in range(n):
                    s += h[o, i] * x[o, i]
                r[k, o] = s
            if k + 1 == N:
                break
            for o in range(No):
                for i in range(n):
                    s = 0.0
                    for c in range(width):
                        cc = cols[o, c]
                        s += Ga[o, i, c] * w[k, cc] + Gb[o, i, c] * w[k + 1, cc]
                    for l in range(n):
                        s += Phi[o, i, l] * x[o, l]
                    xn[o, i] = s
            x, xn = xn, x
        for o in range(No):
            for i in range(n):
                x_last[o, i] = x[o, i]

    return recursion


def _compact(Ga: np.ndarray, Gb: np.ndarray, jv: np.ndarray):
    """Per block, the input columns it reads and its matrices restricted to them."""
    No, n, q = Ga.shape
    used = np.any(Ga != 0, axis=1) | np.any(Gb != 0, axis=1) | (jv != 0)
    ncol = used.sum(axis=1).astype(np.int64)
    width = max(int(ncol.max()) if No else 0, 1)
    cols = np.zeros((No, width), np.int64)
    out = [np.zeros((No, n, width)), np.zeros((No, n, width)), np.zeros((No, width))]
    for o in range(No):
        idx = np.flatnonzero(used[o])
        cols[o, :idx.size] = idx
        out[0][o, :, :idx.size] = Ga[o][:, idx]
        out[1][o, :, :idx.size] = Gb[o][:, idx]
        out[2][o, :idx.size] = jv[o, idx]
    return out[0], out[1], out[2], cols, ncol


def run(bank, x0: np.ndarray, w: np.ndarray):
    """``(r, x_last)`` of :meth:`BlockBank.run` for the blocks of ``bank``."""
    Phi, Ga, Gb, h, jv = (np.ascontiguousarray(M, dtype=float)
                          for M in (bank.Phi, bank.Ga, bank.Gb, bank.h, bank.j))
    w = np.ascontiguousarray(w, dtype=float)
    N = w.shape[0]
    No, n = bank.n_blocks, bank.n
    r = np.empty((N, No))
    x0 = np.ascontiguousarray(np.broadcast_to(np.asarray(x0, float), (No, n)))
    if N == 0:
        return r, x0.copy()
    if not np.isfinite(w).all():
        x_last = np.empty((No, n))
        _recursion_dense(Phi, Ga, Gb, h, jv, x0, w, r, x_last)
        return r, x_last
    Gac, Gbc, jc, cols, ncol = _compact(Ga, Gb, jv)
    x_last = np.empty((No, n))
    width = cols.shape[1]
    if N >= SPECIALISE_FROM and n <= _MAX_SPECIAL and width <= _MAX_SPECIAL \
            and np.all(ncol == width):
        _specialised(n, width)(Phi, Gac, Gbc, h, jc, cols, x0, w, r, x_last)
    else:
        _recursion(Phi, Gac, Gbc, h, jc, cols, ncol, x0, w, r, x_last)
    return r, x_last
