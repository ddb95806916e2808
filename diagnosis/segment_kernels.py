"""Compiled kernel of one discrete LTI segment (numba): the record fit's simulation.

:func:`diagnosis.robust_size.record_size` simulates the model over the whole
record thousands of times (every finite-difference column and trial step of its
fit), one segment per stretch of a mode between switches::

    x[k+1] = Ad x[k] + Bd u[k],   y[k] = C x[k] + D u[k]

Its numpy path runs the modal first-order filters (``lfilter`` per eigen-
coordinate, then back to the states and the outputs: six passes over the
segment and their temporaries). This kernel runs the plain recursion in one pass,
sample-major. It equals the modal path to rounding (the modal path's own error is
of order ``cond(V) eps``; tests/test_segment_kernels.py). Used when
:func:`bondgraph.compiled.enabled`.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["segment", "segment_until", "advance"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _segment_until(Ad, Bd, C, D, x0, u, Ga, gb, X, Y, gv):  # pragma: no cover - compiled
    # the plain recursion (outputs, then the next state, per sample), stopping at
    # the first sample k >= 1 where a guard's margin Ga[g] . y[k] + gb[g] is >= 0
    # (the first such guard in order): returns (k, g) with the margins at k - 1
    # and k in gv, or (L, -1); with no guards (ng = 0) the whole segment
    L = u.shape[0]
    n = Ad.shape[0]
    m, q = D.shape
    ng = gb.shape[0]
    for i in range(n):
        X[0, i] = x0[i]
    for k in range(L):
        for o in range(m):
            s = 0.0
            for i in range(n):
                s += C[o, i] * X[k, i]
            for c in range(q):
                s += D[o, c] * u[k, c]
            Y[k, o] = s
        if k >= 1:
            for g in range(ng):
                s = gb[g]
                for o in range(m):
                    s += Ga[g, o] * Y[k, o]
                if s >= 0.0:
                    p = gb[g]
                    for o in range(m):
                        p += Ga[g, o] * Y[k - 1, o]
                    gv[0] = p
                    gv[1] = s
                    return k, g
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Ad[i, j] * X[k, j]
            for c in range(q):
                s += Bd[i, c] * u[k, c]
            X[k + 1, i] = s
    return L, -1


def segment_until(Ad, Bd, C, D, x0, u, Ga, gb):
    """``(X, Y, j, g, g0, g1)``: :func:`segment` up to the first sample ``j >= 1``
    where the margin ``Ga[g] . y + gb[g]`` of a guard is ``>= 0`` (the first such
    guard in order; ``g0``, ``g1`` its margins at ``j - 1`` and ``j``): ``X`` holds
    the states up to ``j`` and ``Y`` the outputs up to ``j`` (the later rows are
    not set). With no such sample, ``j`` is L and ``g`` is -1: the whole segment,
    as :func:`segment`. Every array must be float64 and C-contiguous."""
    L, n = u.shape[0], Ad.shape[0]
    X = np.empty((L + 1, n))
    Y = np.empty((L, C.shape[0]))
    gv = np.zeros(2)
    j, g = _segment_until(Ad, Bd, C, D, x0, u, Ga, gb, X, Y, gv)
    return X, Y, int(j), int(g), float(gv[0]), float(gv[1])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _advance(lc, Vc, Vci, B, x, ue, tau, out):  # pragma: no cover - compiled
    # x(tau) of x' = A x + B ue from x, A = Vc diag(lc) Vci: per coordinate
    # z(tau) = e^(l tau) z + tau phi(l tau) (Vci B ue), phi(s) = (e^s - 1) / s
    n = lc.shape[0]
    q = ue.shape[0]
    bu = np.zeros(n)
    for i in range(n):
        s = 0.0
        for c in range(q):
            s += B[i, c] * ue[c]
        bu[i] = s
    zt = np.zeros(n, dtype=np.complex128)
    for i in range(n):
        zx = 0j
        zb = 0j
        for j in range(n):
            zx += Vci[i, j] * x[j]
            zb += Vci[i, j] * bu[j]
        s_ = lc[i] * tau
        e = np.exp(s_)
        if abs(s_) < 1e-2:
            # the series where e^s - 1 would cancel
            phi = 1.0 + s_ * (0.5 + s_ * (1.0 / 6.0 + s_ * (1.0 / 24.0 + s_ * (1.0 / 120.0
                                                                              + s_ / 720.0))))
        else:
            phi = (e - 1.0) / s_
        zt[i] = e * zx + tau * phi * zb
    for i in range(n):
        r = 0j
        for j in range(n):
            r += Vc[i, j] * zt[j]
        out[i] = r.real


def advance(lc, Vc, Vci, B, x, ue, tau):
    """The state ``tau`` after ``x`` of ``x' = A x + B ue`` (``ue`` held), with
    ``A = Vc diag(lc) Vci`` (complex): ``e^(A tau) x + int_0^tau e^(A s) ds B ue``
    by the eigen-coordinates (accurate to rounding times the condition number of
    ``Vc``; the caller takes a well-conditioned one)."""
    out = np.empty(lc.shape[0])
    _advance(lc, Vc, Vci, B, np.ascontiguousarray(x, dtype=float),
             np.ascontiguousarray(ue, dtype=float), float(tau), out)
    return out


def segment(Ad, Bd, C, D, x0, u):
    """``(X, Y)``: the states ``X`` (L + 1, n) from ``x0`` (the last is the state
    after the segment) and the outputs ``Y`` (L, m) over the inputs ``u`` (L, q)."""
    Ad, Bd, C, D, u = (np.ascontiguousarray(M, dtype=float) for M in (Ad, Bd, C, D, u))
    L, n = u.shape[0], Ad.shape[0]
    X = np.empty((L + 1, n))
    Y = np.empty((L, C.shape[0]))
    # the guarded kernel with no guards: one compiled recursion, not two copies
    _segment_until(Ad, Bd, C, D, np.ascontiguousarray(x0, dtype=float), u,
                   np.zeros((0, C.shape[0])), np.zeros(0), X, Y, np.zeros(2))
    return X, Y
