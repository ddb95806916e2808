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

Long records of small banks (the paper's: 6 blocks of 3 states) run a kernel
*generated* for the bank's structure (block count, live states, columns read):
straight-line code over scalar locals, every coefficient loaded once into a
local before the loop, each input read once a sample, in the shifted state
``z = x - Gb w``, which folds the first-order-hold term into the others::

    z[k+1] = Phi z[k] + (Phi Gb + Ga) w[k],   r[k] = h z[k] + (h Gb + j) w[k]

(``x[N-1] = z[N-1] + Gb w[N-1]`` is returned). It runs ~3x the compiled loop
above: the loop's cost was index arithmetic and reloading coefficients, not
the ~20 multiply-adds a block and sample. Its source is written once into a
cache directory (``HYBOND_KERNEL_DIR``, default ``~/.cache/hybond/kernels``)
so that numba caches its machine code like the other kernels (~3 s to
compile once per structure and installation); where that directory cannot
be written the compiled loop runs.

It equals :meth:`BlockBank.run_direct` (the plain recursion, the reference)
up to rounding (summation order; the shifted state's products), and the
modal path to its rounding (tests/test_bank_kernel.py). Used when
:func:`bondgraph.compiled.enabled` (numba installed, ``HYBOND_KERNELS`` not
``0``) and the states are not asked for.
"""
from __future__ import annotations

import functools

import numba
import numpy as np

from bondgraph.compiled import import_generated

__all__ = ["run", "run_split", "uniform_step", "stacked"]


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
#: shorter records use the loop specialised without it from
#: :data:`LOOP_SPECIALISE_FROM`, and the generic kernel below that.
SPECIALISE_FROM = 200_000
#: ... and the loop specialised for the block size and input width
#: (:func:`_specialised`: the generic loop's operations in the same order,
#: so the same bits) from this many samples, below :data:`SPECIALISE_FROM`
#: too: its compile is once per installation, and from here the generic
#: loop's extra time over a record (~40 % of it: the full-output trackers'
#: record run is a fifth of a noisy DC motor starter's rewind run at 10^5
#: samples) repays it within a few dozen records.
LOOP_SPECIALISE_FROM = 20_000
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


#: Banks with at most this many live coefficients (``Phi``, input, output
#: weights) get a generated kernel on long records; larger ones the loop above
#: (compiling straight-line code grows with its length).
GENERATE_UP_TO = 600


def _structure(bank):
    """``(orders, used columns)`` per block: what the generated code depends on."""
    used = (np.any(bank.Ga != 0, axis=1) | np.any(bank.Gb != 0, axis=1) | (bank.j != 0))
    orders = tuple(int(r) for r in bank.orders)
    return orders, tuple(tuple(int(c) for c in np.flatnonzero(row)) for row in used)


def _source(orders, used, p: int) -> str:
    """Straight-line recursion of a bank with this structure (shifted state, see the module notes).

    Inputs ``c < p`` are read from ``u[k, c]``, the others from ``y[k, c - p]``.
    """
    L = ["# Generated by diagnosis.kernels for one bank structure; safe to delete.",
         "import numba", "",
         "", "@numba.njit(cache=True, nogil=True, error_model='numpy')",
         "def recursion(P, G, H, J, z0, u, y, r, z_last):"]
    cols = sorted({c for us in used for c in us})
    for o, (n, us) in enumerate(zip(orders, used)):
        for i in range(n):
            L += [f"    P{o}_{i}_{l} = P[{o}, {i}, {l}]" for l in range(n)]
            L += [f"    G{o}_{i}_{c} = G[{o}, {i}, {c}]" for c in us]
            L.append(f"    H{o}_{i} = H[{o}, {i}]")
            L.append(f"    z{o}_{i} = z0[{o}, {i}]")
        L += [f"    J{o}_{c} = J[{o}, {c}]" for c in us]
    L += ["    N = u.shape[0]", "    for k in range(N):"]
    L += [f"        w{c} = " + (f"u[k, {c}]" if c < p else f"y[k, {c - p}]") for c in cols]
    for o, (n, us) in enumerate(zip(orders, used)):
        terms = [f"J{o}_{c} * w{c}" for c in us] + [f"H{o}_{i} * z{o}_{i}" for i in range(n)]
        L.append(f"        r[k, {o}] = " + (" + ".join(terms) or "0.0"))
    L += ["        if k + 1 == N:", "            break"]
    for o, (n, us) in enumerate(zip(orders, used)):
        for i in range(n):
            terms = [f"G{o}_{i}_{c} * w{c}" for c in us] + [f"P{o}_{i}_{l} * z{o}_{l}"
                                                             for l in range(n)]
            L.append(f"        n{o}_{i} = " + (" + ".join(terms) or "0.0"))
        L += [f"        z{o}_{i} = n{o}_{i}" for i in range(n)]
    for o, n in enumerate(orders):
        L += [f"    z_last[{o}, {i}] = z{o}_{i}" for i in range(n)]
    return "\n".join(L) + "\n"


@functools.lru_cache(maxsize=32)
def _generated(orders, used, p: int):
    """The generated kernel for this structure, or None where its source cannot be written."""
    mod = import_generated("_hybond_bank", _source(orders, used, p))
    return None if mod is None else mod.recursion


def _run_generated(bank, x0, u, y):
    """``(r, x_last)`` by the generated kernel, or None when the bank does not get one."""
    orders, used = _structure(bank)
    live = sum(n * (n + len(us) + 1) + len(us) for n, us in zip(orders, used))
    if live > GENERATE_UP_TO:
        return None
    kern = _generated(orders, used, u.shape[1])
    if kern is None:
        return None
    Phi, Ga, Gb, h, jv = (np.asarray(M, dtype=float)
                          for M in (bank.Phi, bank.Ga, bank.Gb, bank.h, bank.j))
    G = np.ascontiguousarray(np.einsum("oil,olc->oic", Phi, Gb) + Ga)
    J = np.ascontiguousarray(np.einsum("oi,oic->oc", h, Gb) + jv)
    first, last = np.concatenate([u[0], y[0]]), np.concatenate([u[-1], y[-1]])
    z0 = np.ascontiguousarray(x0 - Gb @ first)
    N, No = u.shape[0], bank.n_blocks
    r = np.empty((N, No))
    z_last = np.zeros((No, bank.n))
    kern(np.ascontiguousarray(Phi), G, np.ascontiguousarray(h), J, z0, u, y, r, z_last)
    x_last = z_last + Gb @ last
    for o, n in enumerate(orders):
        x_last[o, n:] = 0.0  # padding states: zero dynamics, they stay at zero
    return r, x_last


def run_split(bank, x0: np.ndarray, u: np.ndarray, y: np.ndarray):
    """:meth:`BlockBank.run` on ``w = [u, y]`` without stacking it.

    ``u`` ``(N, p)`` and ``y`` ``(N, q - p)`` must be finite (the bank's
    ``prepare`` checked them): a long record of a small bank runs the
    generated kernel on them directly, anything else :func:`run` on the
    stacked record.
    """
    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    No, n = bank.n_blocks, bank.n
    x0 = np.ascontiguousarray(np.broadcast_to(np.asarray(x0, float), (No, n)))
    if u.shape[0] >= max(SPECIALISE_FROM, 2):
        out = _run_generated(bank, x0, u, y)
        if out is not None:
            return out
    return run(bank, x0, np.hstack([u, y]))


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
    if N >= max(SPECIALISE_FROM, 2):
        out = _run_generated(bank, x0, w, w[:, :0])
        if out is not None:
            return out
    Gac, Gbc, jc, cols, ncol = _compact(Ga, Gb, jv)
    x_last = np.empty((No, n))
    width = cols.shape[1]
    if N >= min(SPECIALISE_FROM, LOOP_SPECIALISE_FROM) and n <= _MAX_SPECIAL \
            and width <= _MAX_SPECIAL and np.all(ncol == width):
        _specialised(n, width)(Phi, Gac, Gbc, h, jc, cols, x0, w, r, x_last)
    else:
        _recursion(Phi, Gac, Gbc, h, jc, cols, ncol, x0, w, r, x_last)
    return r, x_last


@numba.njit(cache=True, nogil=True)
def _step_counts(t, vals, counts):  # pragma: no cover - compiled
    # Distinct steps t[k+1] - t[k] with their counts (at most vals.size of
    # them): -1 when there are more, -2 on a NaN step.
    # (the last two distinct steps seen are tried first: a grid's rounding
    # alternates between a few)
    nd = 0
    last = prev = -1
    for k in range(t.size - 1):
        d = t[k + 1] - t[k]
        if d != d:
            return -2
        if last >= 0 and vals[last] == d:
            counts[last] += 1
            continue
        if prev >= 0 and vals[prev] == d:
            counts[prev] += 1
            last, prev = prev, last
            continue
        found = False
        for a in range(nd):
            if vals[a] == d:
                counts[a] += 1
                found = True
                last, prev = a, last
                break
        if not found:
            if nd == vals.size:
                return -1
            vals[nd] = d
            counts[nd] = 1
            last, prev = nd, last
            nd += 1
    return nd


def uniform_step(t: np.ndarray) -> tuple[float, float, float]:
    """``(median, min, max)`` of the steps ``np.diff(t)``, equal to numpy's.

    A sampled time grid has a handful of distinct steps (rounding of
    ``k dt``): counted in one pass, their median is read off without the
    full-size ``diff`` and partition (``np.median`` of 10^6 steps costs ~10 ms).
    Grids with more distinct steps take numpy's route.
    """
    t = np.ascontiguousarray(t, dtype=float)
    vals, counts = np.empty(64), np.zeros(64, np.int64)
    nd = _step_counts(t, vals, counts)
    if nd == -2:
        return np.nan, np.nan, np.nan
    if nd < 1:
        dts = np.diff(t)
        return float(np.median(dts)), float(dts.min()), float(dts.max())
    order = np.argsort(vals[:nd], kind="stable")
    v, cum = vals[:nd][order], np.cumsum(counts[:nd][order])
    m = t.size - 1

    def at(i):  # the i-th smallest step
        return float(v[np.searchsorted(cum, i, side="right")])

    med = at(m // 2) if m % 2 else (at(m // 2 - 1) + at(m // 2)) / 2.0
    return med, float(v[0]), float(v[-1])


@numba.njit(cache=True, nogil=True)
def _stack_scan(u, y, w):  # pragma: no cover - compiled
    # w = [u, y] (np.hstack), and what ObserverBank._checked tests of the values
    # in the same pass: bit 1 a non-finite input, 2 an inf output, 4 a NaN output
    N, p = u.shape
    m = y.shape[1]
    flags = 0
    for k in range(N):
        for c in range(p):
            v = u[k, c]
            w[k, c] = v
            if not np.isfinite(v):
                flags |= 1
        for c in range(m):
            v = y[k, c]
            w[k, p + c] = v
            if v != v:
                flags |= 4
            elif not np.isfinite(v):
                flags |= 2
    return flags


def stacked(u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, int]:
    """``(np.hstack([u, y]), flags)`` in one pass: ``flags`` bit 1 a non-finite
    ``u``, bit 2 an infinite ``y``, bit 4 a NaN in ``y`` (``u`` ``(N, p)``, ``y``
    ``(N, m)``; ``w`` holds the same values, copied)."""
    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    w = np.empty((u.shape[0], u.shape[1] + y.shape[1]))
    return w, int(_stack_scan(u, y, w))
