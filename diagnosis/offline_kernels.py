"""Compiled per-chunk statistics of the offline rewind driver (numba).

:func:`diagnosis.offline.run_rewind` prepares, for every chunk of residual
rows, the windowed sensor statistic (:func:`diagnosis.offline.windowed`: the
moving mean of each residual over ``Nw`` samples since the last reset, over
``Tw``) and the carried CUSUM of the active mode's residuals
(:class:`diagnosis.carried.CarriedState`: its rows, their ratio to the
bounds, folded into the windowed statistic by
:func:`diagnosis.carried.fold_carried`). On a fast switching system a chunk
is one stay of a hundred-odd samples, and those steps cost a few dozen numpy
calls each: the Python calls, not the arithmetic, set the rate.
:func:`chunk_stats` does all of them in one compiled pass with the
reference's operations in the reference's order (the same cumulative sums
from the same first sample, the same closed-form CUSUM, the same divisions),
so the numbers are the same, bit for bit; the numpy functions stay the
reference (``bondgraph.compiled.use_kernels(False)``) and
``tests/test_offline_kernels.py`` compares both.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["chunk_stats", "grid_index", "named_rows", "explained_rows"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _fmax(a, b):  # pragma: no cover
    # np.fmax: the number when one side is NaN
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _minimum(a, b):  # pragma: no cover
    # np.minimum: NaN when either side is
    if a != a or b != b:
        return np.nan
    return a if a < b else b


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _chunk_stats(r_all, k_seg, k, e, Nw, wstart, settle, Tw, ii, jj, monitored,
                 has_c, a, mean_a, scale_a, on_a, nu_a, c_start, g0, bound, zw, G):  # pragma: no cover
    # zw (L, M, m): windowed statistic (NaN where not valid), carried CUSUM
    # folded in when has_c; G (L, 2, m): the carried CUSUM rows (has_c).
    L = e - k
    No = r_all.shape[1]
    M, m = Tw.shape
    has_w = Nw > 0
    if has_w:
        # offline.windowed: cumulative sums from lo, c[0] = 0, c[i + 1] = c[i] + r[lo + i]
        lo = max(k_seg, k - Nw + 1)
        n = e - lo
        c = np.empty((n + 1, No))
        for o in range(No):
            c[0, o] = 0.0
        if n > 0:
            for o in range(No):
                c[1, o] = r_all[lo, o]
        for i in range(1, n):
            for o in range(No):
                c[i + 1, o] = c[i, o] + r_all[lo + i, o]
        for l in range(L):
            for i in range(M):
                for j in range(m):
                    zw[l, i, j] = np.nan
            row = k + l
            first = row - Nw + 1
            if not (first >= k_seg and row - k_seg >= wstart and row >= settle):
                continue
            f = max(first - lo, 0)
            for o in range(No):
                mean = (c[row + 1 - lo, o] - c[f, o]) / Nw
                zw[l, ii[o], jj[o]] = abs(mean) / Tw[ii[o], jj[o]]
    if not has_c:
        return
    # carried.CarriedState.rows: increments of the active mode's residuals
    x = np.empty((L, m))
    nu = np.empty((L, m))
    ra = np.empty(m)
    for l in range(L):
        for j in range(m):
            ra[j] = np.nan
        for o in range(No):
            if ii[o] == max(a, 0):
                ra[jj[o]] = r_all[k + l, o]
        for j in range(m):
            if a < 0:
                x[l, j] = 0.0
                nu[l, j] = 0.0
                continue
            v = (ra[j] - mean_a[j]) / scale_a[j]
            if not on_a[j]:
                v = 0.0
            if not np.isfinite(v):
                v = 0.0
            x[l, j] = v
            nu[l, j] = nu_a[j]
    if k < c_start:
        n0 = max(0, min(L, c_start - k))
        for l in range(n0):
            for j in range(m):
                x[l, j] = 0.0
                nu[l, j] = 0.0
    # carried.cusum_rows / contradiction.cusum: D from 0, running minimum from -g0
    for side in range(2):
        for j in range(m):
            D = 0.0
            mn = -g0[side, j]
            for l in range(L):
                if side == 0:
                    d = x[l, j] - nu[l, j]
                else:
                    d = -x[l, j] - nu[l, j]
                D = D + d
                mn = _minimum(mn, D)
                G[l, side, j] = D - mn
    # carried.CarriedState.ratio and carried.fold_carried
    for l in range(L):
        for j in range(m):
            gp, gm = G[l, 0, j], G[l, 1, j]
            if gp != gp or gm != gm:
                cz = np.nan
            else:
                cz = (gp if gp > gm else gm) / bound[j]
            for i in range(M):
                if not monitored[i, j]:
                    zw[l, i, j] = np.nan
                elif has_w:
                    zw[l, i, j] = _fmax(zw[l, i, j], cz)
                else:
                    zw[l, i, j] = cz


def grid_index(bank) -> tuple[np.ndarray, np.ndarray]:
    """Mode and output of each observer's residual column, as
    :meth:`~diagnosis.bank.ObserverBank.to_grid` places them (int64 ``(N_o,)`` each)."""
    M, m = bank.n_modes, bank.n_outputs
    No = len(bank.pairs)
    if No == M * m:
        o = np.arange(No)
        return (o // m).astype(np.int64), (o % m).astype(np.int64)
    ii, jj = zip(*bank.pairs)
    return np.asarray(ii, dtype=np.int64), np.asarray(jj, dtype=np.int64)


def chunk_stats(core, r_all: np.ndarray, k_seg: int, k: int, e: int):
    """``(zw, G)`` of the chunk ``k .. e - 1`` in one compiled pass.

    ``zw`` ``(e - k, M, m)``: :func:`diagnosis.offline.windowed` of the
    record's residual rows ``r_all`` ``(N, N_o)`` (C-contiguous) with the
    carried CUSUM folded in (:func:`diagnosis.carried.fold_carried` of
    ``core.carried.ratio(G)``), or None when the core has neither test;
    ``G`` ``(e - k, 2, m)``: ``core.carried.rows`` of the active mode's
    residual rows from sample ``k`` (empty ``(0, 2, m)`` without the carried
    test). The same numbers as those functions.
    """
    bank = core.bank
    M, m = core.M, core.m
    L = e - k
    cs = core.carried
    Nw = int(core.Nw)
    if cs is None and not Nw:
        return None, np.zeros((0, 2, bank.n_outputs))
    st = core.__dict__.get("_ok_static")
    if st is None:
        ii, jj = grid_index(bank)
        Tw = (np.ascontiguousarray(core.Tw, dtype=float) if core.Tw is not None
              else np.ones((M, m)))
        st = core._ok_static = (ii, jj, Tw, np.ascontiguousarray(bank.monitored, dtype=np.bool_))
    ii, jj, Tw, monitored = st
    zw = np.empty((L, M, m))
    if cs is not None:
        t = cs.test
        a = -1 if core.a is None or core.a < 0 else int(core.a)
        ai = max(a, 0)
        G = np.empty((L, 2, m))
        mean_a, scale_a = t.mean[ai], t.scale[ai]
        on_a, nu_a = t.on[ai], t.nu[ai]
        g0, bound, c_start = cs.g, t.bound, int(t.start)
    else:
        a, G = -1, np.zeros((0, 2, m))
        mean_a = scale_a = nu_a = bound = np.zeros(m)
        on_a = np.zeros(m, dtype=np.bool_)
        g0, c_start = np.zeros((2, m)), 0
    _chunk_stats(r_all, int(k_seg), int(k), int(e), Nw,
                 int(core.window_start()) if Nw else 0, int(core.start_settle), Tw, ii, jj,
                 monitored, cs is not None, a,
                 np.ascontiguousarray(mean_a, dtype=float), np.ascontiguousarray(scale_a, dtype=float),
                 np.ascontiguousarray(on_a, dtype=np.bool_), np.ascontiguousarray(nu_a, dtype=float),
                 c_start, np.ascontiguousarray(g0, dtype=float),
                 np.ascontiguousarray(bound, dtype=float), zw, G)
    return zw, G


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _named_rows(full, N, k, k0, e, noisy, has_noisy, T, E, nu, cand, out):  # pragma: no cover
    # isolation.isolate_rows of the rows k0 .. e - 1 (estimate of row r:
    # full[r - N + 1]; NaN at a noisy row), written to out[r - k]; the rows
    # where it names someone counted
    m = T.shape[0]
    lam = np.empty(m)
    passes = np.empty(m, dtype=np.bool_)
    hits = 0
    for r in range(k0, e):
        if has_noisy and noisy[r]:
            continue
        any_pass = False
        for f in range(m):
            b = full[r - N + 1, f]
            fin = np.isfinite(b)
            bb = b if fin else 0.0
            lam[f] = bb ** 2 * E[f] if cand[f] else -np.inf
            p = abs(bb) > T[f] and cand[f] and fin
            passes[f] = p
            any_pass = any_pass or p
        if not any_pass:
            continue
        best = 0
        for f in range(1, m):
            if lam[f] > lam[best]:
                best = f
        if not passes[best]:
            continue
        top = lam[best]
        named = False
        for f in range(m):
            g = passes[f] and lam[f] >= top - nu[f]
            out[r - k, f] = g
            named = named or g
        if named:
            hits += 1
    return hits


_NO_NOISY = np.zeros(1, dtype=np.bool_)


def named_rows(full: np.ndarray, N: int, k: int, k0: int, e: int, noisy: np.ndarray | None,
               T: np.ndarray, E: np.ndarray, nu: np.ndarray, cand: np.ndarray,
               out: np.ndarray) -> int:
    """:func:`diagnosis.isolation.isolate_rows` of the active mode's rows ``k0 .. e - 1``
    (row ``r``'s estimate ``full[r - N + 1]``, none where ``noisy[r]``), written
    into ``out[r - k]`` (bool ``(e - k, m)``, False beforehand); returns the number
    of rows that name someone. The same comparisons as the reference
    (:class:`diagnosis.isolation.RecordNamed` without kernels)."""
    return int(_named_rows(full, int(N), int(k), int(k0), int(e),
                           _NO_NOISY if noisy is None else noisy, noisy is not None,
                           np.ascontiguousarray(T, dtype=float), np.ascontiguousarray(E, dtype=float),
                           np.ascontiguousarray(nu, dtype=float),
                           np.ascontiguousarray(cand, dtype=np.bool_), out))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _explained_rows(full, N, k, k0, e, T, blind, out):  # pragma: no cover
    # isolation.named's test of another mode on the named rows: a sensor stays
    # named where that mode's estimate passes its threshold or the mode
    # cannot see the sensor (blind)
    m = T.shape[0]
    hits = 0
    for r in range(k0, e):
        named = False
        for f in range(m):
            if out[r - k, f]:
                b = full[r - N + 1, f]
                g = (abs(b) > T[f]) or blind[f]
                out[r - k, f] = g
                named = named or g
        if named:
            hits += 1
    return hits


def explained_rows(full: np.ndarray, N: int, k: int, k0: int, e: int, T: np.ndarray,
                   blind: np.ndarray, out: np.ndarray) -> int:
    """The rows ``out`` (:func:`named_rows`) with another mode's test applied, in place:
    a named sensor stays named where that mode's estimate ``full[r - N + 1]``
    passes its threshold ``T`` or the mode is ``blind`` to it (energy 0), as
    :func:`diagnosis.isolation.named`; returns the rows still naming someone."""
    return int(_explained_rows(full, int(N), int(k), int(k0), int(e),
                               np.ascontiguousarray(T, dtype=float),
                               np.ascontiguousarray(blind, dtype=np.bool_), out))
