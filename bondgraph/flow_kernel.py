"""Compiled hybrid run: linear modes under constant inputs, affine guards (numba).

The same algorithm as :meth:`bondgraph.simulation.Simulator.run` (the
*reference* path), step for step, for the runs where every piece has a
compiled form: constant inputs, no actuator or discrete faults, affine
guards over affine outputs, every mode with the same states. Per sample:
``x_{k+j} = Phi^j x_k + Gamma_j u`` from the same tables as the reference
(:meth:`LinearFlow.chunk`, same chunk sizes), the relations ``h`` and their
slopes ``dh/dt`` as dot products with the state, the guards as a lookup in
the truth table of their boolean functions; events are located with Brent's
method (a port of scipy's ``brentq``, same tolerances) on the exact
inter-sample solution, and a guard that holds only between two samples is
found from the sign change of its slope, as in the reference.

Inter-sample solution of ``z' = M z``, ``z = [x; u]``, ``M = [[A, B], [0, 0]]``
over ``tau in [0, h]``: the Taylor series ``sum_k M^k z tau^k / k!`` (24 terms,
used when ``||M dt||_1 <= 1``, so the truncation error is below ``1/25!``),
otherwise the eigenbasis of ``M`` that :class:`LinearFlow` checked.

Results equal the reference to rounding (tests/test_simulate_kernel.py:
states 1e-9 relative, event times 1e-9 s, the same modes at every sample).
Importing this module imports numba; :mod:`bondgraph.simulation` imports it
only when :func:`bondgraph.compiled.enabled` is true.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["run", "fill_modes", "DONE", "PAUSED", "ZENO", "MAX_EVENTS", "NO_ROOT"]

DONE, PAUSED, ZENO, MAX_EVENTS, NO_ROOT = 0, 1, 2, 3, 4

_CHUNK_FIRST = 256
_SNAP = 1e-9
_TAYLOR = 24
# Integer arguments as int64 scalars, not Python ints: numba types a literal
# argument as its own type (Literal[int](0)) and compiles the callee once more
# for each literal it is called with (compile time, not speed).
_I0, _I1, _I100, _I200 = np.int64(0), np.int64(1), np.int64(100), np.int64(200)

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
# Small helpers of the per-sample loop are inlined: a call passes every array
# with a reference-count increment and decrement, which would cost more than
# the arithmetic.
_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")


@_inline
def _true(op, h):
    if op == 0:
        return h >= 0.0
    if op == 1:
        return h > 0.0
    if op == 2:
        return h <= 0.0
    return h < 0.0


@_jit
def _values(q, x, u, nrel, Hx, Hu, hb, out):
    """``h`` of every relation of mode ``q`` at state ``x`` under ``u``, into ``out``."""
    n, p = x.shape[0], u.shape[0]
    for r in range(nrel[q]):
        s = 0.0
        for i in range(n):
            s += x[i] * Hx[q, i, r]
        s += hb[q, r]
        for i in range(p):
            s += u[i] * Hu[q, i, r]
        out[r] = s


@_jit
def _slopes(q, x, u, nrel, Sx, Su, out):
    n, p = x.shape[0], u.shape[0]
    for r in range(nrel[q]):
        s = 0.0
        for i in range(n):
            s += x[i] * Sx[q, i, r]
        for i in range(p):
            s += u[i] * Su[q, i, r]
        out[r] = s


@_inline
def _values_slopes_row(q, Xa, r, u, nrel, Hx, Hu, hb, Sx, Su, HB, DB, slot):
    """``h`` and ``dh/dt`` at the state ``Xa[r]`` into ``HB[slot], DB[slot]`` (no array views:
    a view in the per-sample loop costs reference counting)."""
    n, p = Xa.shape[1], u.shape[0]
    for j in range(nrel[q]):
        s = 0.0
        d = 0.0
        for i in range(n):
            s += Xa[r, i] * Hx[q, i, j]
            d += Xa[r, i] * Sx[q, i, j]
        s += hb[q, j]
        for i in range(p):
            s += u[i] * Hu[q, i, j]
            d += u[i] * Su[q, i, j]
        HB[slot, j] = s
        DB[slot, j] = d


@_inline
def _out_row(q, X, r, u, C, D, Y):
    """``Y[r] = C_q X[r] + D_q u`` (the true outputs, written with the state)."""
    n, p = X.shape[1], u.shape[0]
    for o in range(Y.shape[1]):
        s = 0.0
        for i in range(n):
            s += C[q, o, i] * X[r, i]
        for i in range(p):
            s += D[q, o, i] * u[i]
        Y[r, o] = s


@_inline
def _mask_row(q, HB, slot, nrel, ops):
    m = np.int64(0)
    for r in range(nrel[q]):
        if _true(ops[q, r], HB[slot, r]):
            m |= 1 << r
    return m


@_jit
def _mask(q, h, nrel, ops):
    m = np.int64(0)
    for r in range(nrel[q]):
        if _true(ops[q, r], h[r]):
            m |= 1 << r
    return m


# -- inter-sample solution ----------------------------------------------------
@_jit
def _prop_setup(q, xa, u, pkind, Maug, lam, Vinv, T, W):
    """Coefficients of ``x(t_a + tau)`` from ``x(t_a) = xa``: Taylor terms ``T`` or modal ``W``."""
    n, p = xa.shape[0], u.shape[0]
    m = n + p
    if pkind[q] == 0:
        z = np.empty(m)
        for i in range(n):
            z[i] = xa[i]
        for i in range(p):
            z[n + i] = u[i]
        for i in range(m):
            T[0, i] = z[i]
        for k in range(1, _TAYLOR + 1):
            for i in range(n):  # rows of the input block of M are zero
                s = 0.0
                for j in range(m):
                    s += Maug[q, i, j] * T[k - 1, j]
                T[k, i] = s / k
            for i in range(n, m):
                T[k, i] = 0.0
    else:
        for c in range(m):
            s = 0.0 + 0.0j
            for i in range(n):
                s += Vinv[q, c, i] * xa[i]
            for i in range(p):
                s += Vinv[q, c, n + i] * u[i]
            W[c] = s


@_jit
def _prop_state(q, tau, n, pkind, lam, V, T, W, out):
    if pkind[q] == 0:
        for i in range(n):
            s = T[_TAYLOR, i]
            for k in range(_TAYLOR - 1, -1, -1):
                s = T[k, i] + tau * s
            out[i] = s
    else:
        m = W.shape[0]
        for i in range(n):
            s = 0.0 + 0.0j
            for c in range(m):
                s += V[q, i, c] * (np.exp(lam[q, c] * tau) * W[c])
            out[i] = s.real


@_jit
def _rel_at(tau, kind, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv):
    _prop_state(q, tau, xs.shape[0], pkind, lam, V, T, W, xs)
    if kind == 0:
        _values(q, xs, u, nrel, Hx, Hu, hb, hv)
    else:
        _slopes(q, xs, u, nrel, Sx, Su, hv)
    return hv[j]


@_jit
def _brentq(a, b, xtol, rtol, maxiter, kind, j, q, u, nrel, Hx, Hu, hb, Sx, Su,
            pkind, lam, V, T, W, xs, hv):
    """scipy's ``brentq`` (scipy/optimize/Zeros/brentq.c), same steps; returns (root, ok)."""
    xpre, xcur = a, b
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    fpre = _rel_at(xpre, kind, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
    fcur = _rel_at(xcur, kind, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
    if fpre == 0.0:
        return xpre, True
    if fcur == 0.0:
        return xcur, True
    if (fpre < 0.0) == (fcur < 0.0):
        return 0.0, False
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and ((fpre < 0.0) != (fcur < 0.0)):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur, True
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _rel_at(xcur, kind, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
    return xcur, False


# -- event location (Simulator._locate and Simulator._graze) ------------------
@_jit
def _locate(q, xa, u, h, ma, mb, nrel, ops, Hx, Hu, hb, Sx, Su, tgt, pkind, Maug, lam, V, Vinv,
            T, W, xs, hv, xe):
    """First instant in (0, h] where a guard holds; (tau, target, ok), state in ``xe``."""
    _prop_setup(q, xa, u, pkind, Maug, lam, Vinv, T, W)
    R = nrel[q]
    taus = np.empty(R)
    rels = np.empty(R, np.int64)
    nr = 0
    for j in range(R):
        if ((ma >> j) & 1) == ((mb >> j) & 1):
            continue
        fa = _rel_at(0.0, _I0, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
        fb = _rel_at(h, _I0, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
        if fa == 0.0:
            tau = 0.0
        elif fa * fb > 0.0:
            tau = h
        else:
            tau, ok = _brentq(0.0, h, 1e-14 * max(h, 1e-300), 8.9e-16, _I200, _I0, j, q, u, nrel,
                              Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
            if not ok:
                return 0.0, -1, False
        # insertion in (tau, j) order
        i = nr
        while i > 0 and (taus[i - 1] > tau or (taus[i - 1] == tau and rels[i - 1] > j)):
            taus[i] = taus[i - 1]
            rels[i] = rels[i - 1]
            i -= 1
        taus[i] = tau
        rels[i] = j
        nr += 1
    n = xa.shape[0]
    for k in range(nr):
        tau, j = taus[k], rels[k]
        if tau > 0.0:
            _prop_state(q, tau, n, pkind, lam, V, T, W, xe)
        else:
            for i in range(n):
                xe[i] = xa[i]
        _values(q, xe, u, nrel, Hx, Hu, hb, hv)
        m = _mask(q, hv, nrel, ops)
        m = (m & ~(1 << j)) | (mb & (1 << j))
        target = tgt[q, m]
        if target >= 0:
            return tau, target, True
    _prop_state(q, h, n, pkind, lam, V, T, W, xe)  # defensive: the end holds by construction
    return h, tgt[q, mb], True


@_jit
def _graze_at(q, xa, u, dt, ha, da, db, ma, mb, nrel, ops, Hx, Hu, hb, Sx, Su, tgt, pkind,
              Maug, lam, V, Vinv, T, W, xs, hv, xe):
    """A guard holding strictly inside one interval (relations in index order);
    (tau, target, found, ok)."""
    R = nrel[q]
    setup = False
    for j in range(R):
        up = ops[q, j] <= 1
        a, b = da[j], db[j]
        ext = (a > 0.0 and b < 0.0) if up else (a < 0.0 and b > 0.0)
        if not ext or ((ma >> j) & 1) or ((mb >> j) & 1):
            continue
        if not abs(ha[j]) <= 2.0 * max(abs(a), abs(b)) * dt:
            continue
        if not setup:
            _prop_setup(q, xa, u, pkind, Maug, lam, Vinv, T, W)
            setup = True
        t_ext, ok = _brentq(0.0, dt, 1e-14 * dt, 8.9e-16, _I100, _I1, j, q, u, nrel, Hx, Hu, hb, Sx,
                            Su, pkind, lam, V, T, W, xs, hv)
        if not ok:
            return 0.0, -1, False, False
        h_ext = _rel_at(t_ext, _I0, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
        if (h_ext < 0.0) if up else (h_ext > 0.0):
            continue
        h0 = _rel_at(0.0, _I0, j, q, u, nrel, Hx, Hu, hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
        if h0 * h_ext < 0.0:
            tau, ok = _brentq(0.0, t_ext, 1e-14 * dt, 8.9e-16, _I100, _I0, j, q, u, nrel, Hx, Hu,
                              hb, Sx, Su, pkind, lam, V, T, W, xs, hv)
            if not ok:
                return 0.0, -1, False, False
        else:
            tau = t_ext
        _prop_state(q, tau, xa.shape[0], pkind, lam, V, T, W, xe)
        _values(q, xe, u, nrel, Hx, Hu, hb, hv)
        m = _mask(q, hv, nrel, ops) | (1 << j)
        target = tgt[q, m]
        if target >= 0:
            return tau, target, True, True
    return 0.0, -1, False, True


@_inline
def _graze_candidate(q, dt, HB, DB, sa, sb, ma, mb, nrel, ops):
    """Some relation may hold strictly inside the interval (the test of :func:`_graze_at`)."""
    for j in range(nrel[q]):
        a, b = DB[sa, j], DB[sb, j]
        ext = (a > 0.0 and b < 0.0) if ops[q, j] <= 1 else (a < 0.0 and b > 0.0)
        if ext and not ((ma >> j) & 1) and not ((mb >> j) & 1) \
                and abs(HB[sa, j]) <= 2.0 * max(abs(a), abs(b)) * dt:
            return True
    return False


# -- the run ------------------------------------------------------------------
SCAN_END, SCAN_HOLD, SCAN_GRAZE = 0, 1, 2


@_jit
def _scan_tab(q, x0c, u, k, j0, mc, dt, X, qi, Y, C, D, P, G, nrel, ops, Hx, Hu, hb, Sx, Su, tgt,
              HB, DB):
    """Samples ``j0 .. mc`` of the chunk that starts at row ``k`` in state ``x0c``,
    ``X[k + j] = Phi^j x0c + Gamma_j u`` from the tables.

    Stops at the first sample where a guard holds (``SCAN_HOLD``) or that ends
    an interval where one may hold in between (``SCAN_GRAZE``, the candidate
    test of :meth:`Simulator._graze`); returns ``(kind, j)``. ``HB, DB`` hold
    ``h, dh/dt`` of samples ``j - 1`` and ``j`` in slots ``(j - 1) & 1`` and
    ``j & 1``. Kept apart from the driver, with one plain loop each for the
    tables and the recursion: that is what the compiler turns into tight code
    (a branch between the two, or an inlined helper returning a tuple, inside the
    loop made it several times slower).
    """
    n, p = x0c.shape[0], u.shape[0]
    R = nrel[q]
    m0 = 0
    if R > 0:
        if j0 == 1:
            _values_slopes_row(q, X, k, u, nrel, Hx, Hu, hb, Sx, Su, HB, DB, 0)
        m0 = _mask_row(q, HB, (j0 - 1) & 1, nrel, ops)
    for jj in range(j0, mc + 1):
        r = k + jj
        for i in range(n):
            s = 0.0
            for l in range(n):
                s += P[q, jj, i, l] * x0c[l]
            for l in range(p):
                s += G[q, jj, i, l] * u[l]
            X[r, i] = s
        qi[r] = q
        _out_row(q, X, r, u, C, D, Y)
        if R == 0:
            continue
        sa, sb = (jj - 1) & 1, jj & 1
        _values_slopes_row(q, X, r, u, nrel, Hx, Hu, hb, Sx, Su, HB, DB, sb)
        m1 = _mask_row(q, HB, sb, nrel, ops)
        if tgt[q, m1] >= 0:
            return SCAN_HOLD, jj
        if _graze_candidate(q, dt, HB, DB, sa, sb, m0, m1, nrel, ops):
            return SCAN_GRAZE, jj
        m0 = m1
    return SCAN_END, mc


@_jit
def _scan_rec(q, x0c, u, k, j0, mc, dt, X, qi, Y, C, D, Phi, Gam, nrel, ops, Hx, Hu, hb, Sx, Su,
              tgt, HB, DB):
    """:func:`_scan_tab` with the recursion ``X[r] = Phi X[r - 1] + Gamma u`` (large systems,
    whose tables would not fit in memory)."""
    n, p = x0c.shape[0], u.shape[0]
    R = nrel[q]
    m0 = 0
    if R > 0:
        if j0 == 1:
            _values_slopes_row(q, X, k, u, nrel, Hx, Hu, hb, Sx, Su, HB, DB, 0)
        m0 = _mask_row(q, HB, (j0 - 1) & 1, nrel, ops)
    for jj in range(j0, mc + 1):
        r = k + jj
        for i in range(n):
            s = 0.0
            for l in range(n):
                s += Phi[q, i, l] * X[r - 1, l]
            for l in range(p):
                s += Gam[q, i, l] * u[l]
            X[r, i] = s
        qi[r] = q
        _out_row(q, X, r, u, C, D, Y)
        if R == 0:
            continue
        sa, sb = (jj - 1) & 1, jj & 1
        _values_slopes_row(q, X, r, u, nrel, Hx, Hu, hb, Sx, Su, HB, DB, sb)
        m1 = _mask_row(q, HB, sb, nrel, ops)
        if tgt[q, m1] >= 0:
            return SCAN_HOLD, jj
        if _graze_candidate(q, dt, HB, DB, sa, sb, m0, m1, nrel, ops):
            return SCAN_GRAZE, jj
        m0 = m1
    return SCAN_END, mc


@_jit
def run(N, dt, u, x, q, P, G, use_tab, chunk, Phi, Gam, pkind, Maug, lam, V, Vinv,
        nrel, ops, Hx, Hu, hb, Sx, Su, tgt, C, D, X, qi, Y, ev_t, ev_a, ev_b, st,
        zeno_count, zeno_window, max_events, g_stop):
    """The automaton run of :meth:`Simulator.run` (constant inputs, no faults that break
    the run): states ``X``, mode codes ``qi`` and true outputs ``Y`` of every sample.

    ``st = [t, g, fresh, n_events]`` is the resumable state; returns a status
    code and the (possibly grown) event arrays."""
    n = x.shape[0]
    R = max(Hx.shape[2], 1)
    t, g, fresh, nev = st[0], int(st[1]), st[2] != 0.0, int(st[3])
    h0, h1 = np.empty(R), np.empty(R)
    HB, DB = np.empty((2, R)), np.empty((2, R))
    hv = np.empty(R)
    T = np.empty((_TAYLOR + 1, n + u.shape[0]))
    W = np.empty(n + u.shape[0], np.complex128)
    xs, xe, xn = np.empty(n), np.empty(n), np.empty(n)
    x0c = np.empty(n)
    status = DONE
    while True:
        event = False
        tev, target = t, -1
        if fresh:
            if abs(t - g * dt) <= _SNAP * dt:
                t = g * dt
            if nrel[q] > 0 or tgt[q, 0] >= 0:
                _values(q, x, u, nrel, Hx, Hu, hb, hv)
                target = tgt[q, _mask(q, hv, nrel, ops)]
                if target >= 0:
                    tev, event = t, True
            if not event:
                if t == g * dt:
                    for i in range(n):
                        X[g, i] = x[i]
                    qi[g] = q
                    _out_row(q, X, g, u, C, D, Y)
                    g += 1
                fresh = False
        if not event:
            if g > N:
                break
            if g > g_stop and t == (g - 1) * dt:
                status = PAUSED
                break
            if t == (g - 1) * dt and N - (g - 1) >= 1:
                # Simulator._advance: chunks of growing size from sample k0 = g - 1.
                k0 = g - 1
                steps = min(N - k0, g_stop - k0)
                done = 0
                cap = _CHUNK_FIRST
                while done < steps and not event:
                    mc = min(cap, steps - done)
                    cap = min(2 * cap, chunk)
                    k = k0 + done
                    for i in range(n):
                        x0c[i] = x[i]
                    j0 = np.int64(1)
                    while j0 <= mc:
                        if use_tab:
                            kind, jj = _scan_tab(q, x0c, u, k, j0, mc, dt, X, qi, Y, C, D, P, G,
                                                 nrel, ops, Hx, Hu, hb, Sx, Su, tgt, HB, DB)
                        else:
                            kind, jj = _scan_rec(q, x0c, u, k, j0, mc, dt, X, qi, Y, C, D, Phi,
                                                 Gam, nrel, ops, Hx, Hu, hb, Sx, Su, tgt, HB, DB)
                        if kind == SCAN_END:
                            break
                        sa, sb = (jj - 1) & 1, jj & 1
                        ma = _mask_row(q, HB, sa, nrel, ops)
                        mb = _mask_row(q, HB, sb, nrel, ops)
                        if kind == SCAN_HOLD:
                            # first sample where a guard holds: locate in the interval before it
                            tau, target, ok = _locate(q, X[k + jj - 1], u, dt, ma, mb, nrel, ops,
                                                      Hx, Hu, hb, Sx, Su, tgt, pkind, Maug, lam, V,
                                                      Vinv, T, W, xs, hv, xe)
                            found = True
                        else:
                            # a guard that may hold only between samples jj - 1 and jj
                            tau, target, found, ok = _graze_at(
                                q, X[k + jj - 1], u, dt, HB[sa], DB[sa], DB[sb], ma, mb, nrel,
                                ops, Hx, Hu, hb, Sx, Su, tgt, pkind, Maug, lam, V, Vinv, T, W, xs,
                                hv, xe)
                        if not ok:
                            st[0], st[1], st[2], st[3] = t, g, 0.0, nev
                            return NO_ROOT, ev_t, ev_a, ev_b
                        if found:
                            g = k + jj
                            tev, event = (k + jj - 1) * dt + tau, True
                            break
                        j0 = jj + 1
                    if not event:
                        for i in range(n):
                            x[i] = X[k + mc, i]
                        done += mc
                if not event:
                    g = k0 + done + 1
                    t = (g - 1) * dt
                    continue
                for i in range(n):
                    x[i] = xe[i]
            else:
                # a partial step from t to the next grid point
                hstep = g * dt - t
                _prop_setup(q, x, u, pkind, Maug, lam, Vinv, T, W)
                _prop_state(q, hstep, n, pkind, lam, V, T, W, xn)
                moved = True
                if nrel[q] > 0:
                    _values(q, x, u, nrel, Hx, Hu, hb, h0)
                    _values(q, xn, u, nrel, Hx, Hu, hb, h1)
                    ma, mb = _mask(q, h0, nrel, ops), _mask(q, h1, nrel, ops)
                    if tgt[q, mb] >= 0:
                        tau, target, ok = _locate(q, x, u, hstep, ma, mb, nrel, ops, Hx, Hu, hb,
                                                  Sx, Su, tgt, pkind, Maug, lam, V, Vinv, T, W,
                                                  xs, hv, xe)
                        if not ok:
                            st[0], st[1], st[2], st[3] = t, g, 0.0, nev
                            return NO_ROOT, ev_t, ev_a, ev_b
                        for i in range(n):
                            x[i] = xe[i]
                        tev, event, moved = t + tau, True, False
                if moved:
                    for i in range(n):
                        x[i] = xn[i]
                    t = g * dt
                fresh = True
                if not event:
                    continue
        # a switch at tev to `target` (Simulator._switch)
        if nev >= ev_t.shape[0]:
            size = 2 * ev_t.shape[0]
            ev_t2, ev_a2, ev_b2 = np.empty(size), np.empty(size, np.int32), np.empty(size, np.int32)
            for i in range(nev):
                ev_t2[i], ev_a2[i], ev_b2[i] = ev_t[i], ev_a[i], ev_b[i]
            ev_t, ev_a, ev_b = ev_t2, ev_a2, ev_b2
        ev_t[nev], ev_a[nev], ev_b[nev] = tev, q, target
        nev += 1
        t = tev
        q = target
        fresh = True
        if nev >= zeno_count and tev - ev_t[nev - zeno_count] <= zeno_window:
            status = ZENO
            break
        if nev > max_events:
            status = MAX_EVENTS
            break
    st[0], st[1], st[2], st[3] = t, g, 1.0 if fresh else 0.0, nev
    return status, ev_t, ev_a, ev_b


@_jit
def fill_modes(codes, table, out):
    """``out[k] = table[codes[k]]`` row by row (``table``: the UCS-4 code points of the names)."""
    L = table.shape[1]
    for k in range(codes.shape[0]):
        c = codes[k]
        for i in range(L):
            out[k, i] = table[c, i]

