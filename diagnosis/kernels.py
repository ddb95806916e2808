"""Compiled kernel of the observer bank's free-running recursion (numba).

:meth:`diagnosis.lti.BlockBank.run` evaluates every block ``o``::

    x_o[k+1] = Phi_o x_o[k] + Ga_o w[k] + Gb_o w[k+1],   r[k, o] = h_o . x_o[k] + j_o . w[k]

by modal first-order filters (the numpy path, :mod:`diagnosis.lti`). This
kernel runs the same recursion directly, sample-major (all blocks' states
stay in cache, ``r`` is written row by row): one pass over the record, no
temporaries beyond ``r`` (the modal path holds a chunk of complex modal
coordinates and the products of the inputs).

It equals :meth:`BlockBank.run_direct` (the plain recursion, the reference)
up to summation order, and the modal path to its rounding
(tests/test_bank_kernel.py). Used when :func:`bondgraph.compiled.enabled`
(numba installed, ``HYBOND_KERNELS`` not ``0``) and the states are not asked
for.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["run"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _recursion(Phi, Ga, Gb, h, jv, x0, w, r, x_last):
    # Dense over the q inputs: an index list of the columns a block reads
    # costs more in indirection than the multiplications by zero it saves.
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
        for o in range(No):
            for i in range(n):
                x[o, i] = xn[o, i]
    for o in range(No):
        for i in range(n):
            x_last[o, i] = x[o, i]


def run(bank, x0: np.ndarray, w: np.ndarray):
    """``(r, x_last)`` of :meth:`BlockBank.run` for the blocks of ``bank``."""
    Phi, Ga, Gb, h, jv = (np.ascontiguousarray(M) for M in (bank.Phi, bank.Ga, bank.Gb,
                                                             bank.h, bank.j))
    w = np.ascontiguousarray(w, dtype=float)
    N = w.shape[0]
    r = np.empty((N, bank.n_blocks))
    x_last = np.empty((bank.n_blocks, bank.n))
    x0 = np.ascontiguousarray(np.broadcast_to(np.asarray(x0, float), (bank.n_blocks, bank.n)))
    if N == 0:
        return r, x0.copy()
    _recursion(Phi, Ga, Gb, h, jv, x0, w, r, x_last)
    return r, x_last
