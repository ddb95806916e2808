"""Vectorised kernels of the robust method (:mod:`diagnosis.robust`).

* :func:`modal_run` evaluates a batch of discrete-time LTI systems that share
  one state matrix (a mode's filter and all its parameter sensitivities):
  diagonalised once, each eigen-coordinate is a first-order recursion run by
  :func:`scipy.signal.lfilter` over every column at once (no Python loop
  over samples).
* :func:`track_modes` is the sequential part of mode tracking (current mode,
  guard hold counts, vetoes, missed / unexpected switches, "no mode"), a
  loop over samples compiled by numba when it is installed (``hybond[fast]``)
  and kernels are enabled (:func:`bondgraph.compiled.enabled`); the same
  function runs as plain Python otherwise.
* :func:`window_costs` is :func:`diagnosis.robust_evidence.window_cost`'s
  per-window solve and log-determinant (a Cholesky factorisation of each
  window's small regularised Gram matrix), compiled when kernels are enabled.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

__all__ = ["modal", "modal_run", "track_modes", "spread", "signed_spread", "window_costs",
           "evidence_running",
           "NO_MODE", "MISSED", "UNEXPECTED", "GUARDLESS"]

NO_MODE, MISSED, UNEXPECTED, GUARDLESS = 0, 1, 2, 3


def modal(Phi: np.ndarray):
    """``(lam, V, Vi)`` with ``Phi = V diag(lam) Vi``, or None when ill-conditioned."""
    n = Phi.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0))
    lam, V = np.linalg.eig(Phi)
    if np.linalg.cond(V) > 1e8:
        return None
    if np.all(np.abs(lam.imag) < 1e-14 * (1 + np.abs(lam.real))) and np.all(np.isreal(V)):
        lam, V = lam.real, V.real
    return lam, V, np.linalg.inv(V)


def modal_run(md, Phi, G, H, J, w, x0=None):
    """Outputs of ``x_p[k+1] = Phi x_p[k] + G_p w[k]``, ``out[k, p] = H x_p[k] + J_p w[k]``.

    Parameters
    ----------
    md : (lam, V, Vi) from :func:`modal`, or None (direct recursion)
    Phi : (n, n)
    G : (P, n, q)
    H : (r, n)
    J : (P, r, q)
    w : (N, q)
    x0 : (n,), optional
        Initial state of every system (default 0).

    Returns
    -------
    out : (N, P, r)
    """
    N = w.shape[0]
    P, n, q = G.shape
    r = H.shape[0]
    # direct term, one matrix product: (N, q) @ (q, P*r)
    out = (w @ J.transpose(2, 0, 1).reshape(q, P * r)).reshape(N, P, r)
    if n == 0:
        return out
    if md is None:
        x = np.zeros((P, n)) if x0 is None else np.repeat(np.asarray(x0, float)[None], P, 0)
        for k in range(N):
            out[k] += x @ H.T
            x = x @ Phi.T + np.einsum("pnq,q->pn", G, w[k])
        return out
    lam, V, Vi = md
    Gm = np.einsum("ln,pnq->qpl", Vi, G).reshape(q, P * n)     # modal input matrices
    Z = (w @ Gm).reshape(N, P, n)                             # drive of each coordinate
    z0 = None if x0 is None else Vi @ np.asarray(x0, float)
    kk = np.arange(N)
    kernel = None if np.iscomplexobj(lam) else _jit(_delayed_first_order)
    if kernel is not None:
        # every coordinate's recursion in one compiled pass, in place: the
        # operations of lfilter's direct form below, so the same numbers
        Z = np.ascontiguousarray(Z)
        kernel(np.ascontiguousarray(lam, float), Z)
        if z0 is not None:
            for ell in range(n):
                if z0[ell] != 0:
                    Z[:, :, ell] = Z[:, :, ell] + (z0[ell] * lam[ell] ** kk)[:, None]
    for ell in range(n if kernel is None else 0):
        # z[k+1] = lam z[k] + drive[k]: a one-sample delayed first-order filter
        z = lfilter([0.0, 1.0], [1.0, -lam[ell]], Z[:, :, ell], axis=0)
        if z0 is not None and z0[ell] != 0:
            z = z + (z0[ell] * lam[ell] ** kk)[:, None]
        Z[:, :, ell] = z
    acc = (Z.reshape(N * P, n) @ (H @ V).T).reshape(N, P, r)   # one product, not N*P
    return out + (acc.real if np.iscomplexobj(acc) else acc)


def _delayed_first_order(lam, Z):
    # in place, per column (p, l): y[0] = 0, y[k] = x[k-1] + lam_l y[k-1] -- what
    # lfilter([0, 1], [1, -lam_l]) computes (its state update 1 x - (-lam) y)
    N, P, n = Z.shape
    y = np.zeros((P, n))
    for k in range(N):
        for p in range(P):
            for ll in range(n):
                x = Z[k, p, ll]
                Z[k, p, ll] = y[p, ll]
                y[p, ll] = x + lam[ll] * y[p, ll]


def _track(cost, best, nomode, gsrc, gtgt, gtrue, near, hold, force, block, allowed, a0, W,
           missed, settle, margin, gp, NW):
    N, M = cost.shape
    T = gsrc.shape[0]
    est = np.empty(N, np.int64)
    held = np.zeros(T, np.int64)
    veto = np.zeros(T, np.bool_)
    stuck = np.zeros(T, np.bool_)            # guard ignored: its junction is stuck
    reported = np.zeros(T, np.bool_)
    sw = np.zeros((N, 5), np.int64)          # k, k0, source, target, by_guard
    df = np.zeros((N, 4), np.int64)          # k, kind, source, target
    nsw = 0
    ndf = 0
    a = a0
    dwell_until = 0
    last_src, last_tgt, last_byg = -1, -1, 0
    no_mode = 0
    for k in range(N):
        if nomode[k] and k >= dwell_until and k >= settle:
            no_mode += 1
        else:
            no_mode = 0
        if no_mode == NW:
            df[ndf, 0] = k
            df[ndf, 1] = 0
            df[ndf, 2] = a
            df[ndf, 3] = -1
            ndf += 1
        gb = -1
        gbi = -1
        pending = False
        for tr in range(T):
            if block[tr, k] and gsrc[tr] == a:
                stuck[tr] = True     # the windowed test found the plant stayed: stuck
        for tr in range(T):
            if gsrc[tr] == a and near[tr, k]:
                pending = True       # a guard out of a is about to hold, within noise
        for tr in range(T):
            if gsrc[tr] == a:
                if gtrue[tr, k]:
                    pending = True
                    held[tr] += 1
                    if held[tr] >= gp:
                        gb = gtgt[tr]
                        gbi = tr
                else:
                    held[tr] = 0
                    veto[tr] = False
        if force[k] >= 0 and force[k] != a:
            # the windowed likelihood test placed a switch here (see diagnosis.robust)
            sw[nsw, 0] = k
            sw[nsw, 1] = k
            sw[nsw, 2] = a
            sw[nsw, 3] = force[k]
            sw[nsw, 4] = 2
            nsw += 1
            last_src, last_tgt, last_byg = a, force[k], 2
            for tr in range(T):
                if gsrc[tr] == a:
                    stuck[tr] = False
            a = force[k]
            for tr in range(T):
                held[tr] = 0
            dwell_until = k + settle
        elif k >= dwell_until and k >= W:
            b = best[k]
            target = -1
            byg = 0
            if gb >= 0 and not veto[gbi] and not stuck[gbi]:
                # the automaton's guard holds: follow it (the target's filter has run
                # in the wrong mode, its cost is no evidence yet)
                target = gb
                byg = 1
            elif b != a and not allowed[a, b] and pending:
                # a guard out of a has started to hold (or is within noise of it):
                # wait for it rather than jump to a mode the automaton does not
                # reach from a
                target = -1
            elif b != a and cost[k, b] < cost[k, a] - margin and not hold[k]:
                target = b
                if not allowed[a, b]:
                    # the best allowed target, when it explains the data as well
                    c = -1
                    for j in range(M):
                        if allowed[a, j] and j != a and (c < 0 or cost[k, j] < cost[k, c]):
                            c = j
                    if c >= 0 and cost[k, c] < cost[k, a] - margin:
                        target = c
                if last_src == b and last_tgt == a and last_byg == 1:
                    # the residuals undo a switch the guard asked for: veto that
                    # guard while it holds
                    for tr in range(T):
                        if gsrc[tr] == b and gtgt[tr] == a:
                            veto[tr] = True
            elif gb >= 0 and held[gbi] >= missed and not reported[gbi]:
                reported[gbi] = True
                df[ndf, 0] = k
                df[ndf, 1] = 1
                df[ndf, 2] = a
                df[ndf, 3] = gb
                ndf += 1
            if target >= 0:
                if not allowed[a, target]:
                    df[ndf, 0] = k
                    df[ndf, 1] = 2
                    df[ndf, 2] = a
                    df[ndf, 3] = target
                    ndf += 1
                elif byg == 0 and not (last_src == target and last_tgt == a and last_byg == 1):
                    # an allowed switch the residuals found while its guard held
                    # nowhere near: the plant switched on its own (a switch stuck
                    # in the target's state, or failed); undoing a switch the guard
                    # asked for is the missed switch (veto above), not this
                    for tr in range(T):
                        if gsrc[tr] == a and gtgt[tr] == target and not near[tr, k]:
                            df[ndf, 0] = k
                            df[ndf, 1] = 3
                            df[ndf, 2] = a
                            df[ndf, 3] = target
                            ndf += 1
                            # the way back is the same junction: its guard no longer
                            # switches (the residuals still may)
                            for tb in range(T):
                                if gsrc[tb] == target and gtgt[tb] == a:
                                    stuck[tb] = True
                            break
                k0 = k - (held[gbi] - 1 if byg == 1 else W)
                if k0 < 0:
                    k0 = 0
                sw[nsw, 0] = k
                sw[nsw, 1] = k0
                sw[nsw, 2] = a
                sw[nsw, 3] = target
                sw[nsw, 4] = byg
                nsw += 1
                last_src, last_tgt, last_byg = a, target, byg
                for tr in range(T):
                    if gsrc[tr] == a:
                        stuck[tr] = False      # left the mode: its guards count again
                a = target
                for tr in range(T):
                    held[tr] = 0
                # the new mode's filter settles before the residuals may decide again
                dwell_until = k + settle
        est[k] = a if no_mode < NW else -1
    return est, sw[:nsw].copy(), df[:ndf].copy()


_JITTED: dict = {}


def _jit(fn):
    """``fn`` compiled by numba (once, disk-cached) when kernels are enabled, else None."""
    try:
        from bondgraph import compiled

        if not compiled.enabled():
            return None
        if fn not in _JITTED:
            import numba

            _JITTED[fn] = numba.njit(cache=True, nogil=True)(fn)
    except ImportError:       # numba missing: the plain loop / numpy path
        return None
    return _JITTED[fn]


def track_modes(cost, best, nomode, gsrc, gtgt, gtrue, allowed, a0, W, missed, settle, margin,
                gp=1, NW=None, near=None, hold=None, force=None, block=None):
    """Sequential mode tracking; returns ``(est (N,), switches (S, 5), faults (F, 4))``.

    A guard switches after holding ``gp`` samples; "no mode" is reported after
    ``NW`` samples (default ``W``). ``est[k]`` is the mode index (-1: no mode explains the data); a switch row
    is ``(k, k0, source, target, by_guard)``; a fault row ``(k, kind, source,
    target)`` with kind :data:`NO_MODE`, :data:`MISSED`, :data:`UNEXPECTED` or
    :data:`GUARDLESS` (an allowed switch the residuals found while its guard
    was not ``near``: ``near[tr, k]`` says the guard of transition ``tr`` held
    close enough to sample ``k`` to have caused it; default: always). Where
    ``hold[k]``, the residuals alone do not switch (a fault explains them).
    ``force[k] >= 0`` switches to that mode at sample ``k`` (a switch row with
    ``by_guard`` 2: placed by the windowed likelihood test); ``block[tr, k]``
    ignores the guard of transition ``tr`` from sample ``k`` while the tracker
    stays in its source mode (the switch was found stuck).
    """
    args = (np.ascontiguousarray(cost, float), np.ascontiguousarray(best, np.int64),
            np.ascontiguousarray(nomode, np.bool_), np.ascontiguousarray(gsrc, np.int64),
            np.ascontiguousarray(gtgt, np.int64), np.ascontiguousarray(gtrue, np.bool_),
            np.ascontiguousarray(np.ones_like(gtrue) if near is None else near, np.bool_),
            np.ascontiguousarray(np.zeros(cost.shape[0], np.bool_) if hold is None else hold,
                                 np.bool_),
            np.ascontiguousarray(np.full(cost.shape[0], -1, np.int64) if force is None else force,
                                 np.int64),
            np.ascontiguousarray(np.zeros(gtrue.shape, np.bool_) if block is None else block,
                                 np.bool_),
            np.ascontiguousarray(allowed, np.bool_), int(a0), int(W), int(missed), int(settle),
            float(margin), int(gp), int(W if NW is None else NW))
    return (_jit(_track) or _track)(*args)


def _spread(lam, Z, Dt, HV, delta, out):
    # out[k, j] = sum_p delta_p |Dt[k, p, j] + sum_l HV[j, l] z_pl[k]|,
    # z_pl[k+1] = lam_l z_pl[k] + Z[k, p, l], z = 0 at k = 0
    N, P, n = Z.shape
    r = HV.shape[0]
    z = np.zeros((P, n))
    for k in range(N):
        for j in range(r):
            acc = 0.0
            for p in range(P):
                s = Dt[k, p, j]
                for ll in range(n):
                    s += HV[j, ll] * z[p, ll]
                acc += delta[p] * abs(s)
            out[k, j] = acc
        for p in range(P):
            for ll in range(n):
                z[p, ll] = lam[ll] * z[p, ll] + Z[k, p, ll]


def spread(md, G, H, J, delta, w):
    """``sum_p delta_p |out_p|`` (N, r) of :func:`modal_run`'s systems, from rest.

    The first-order spread of a batch of sensitivities: fused in one compiled
    pass (no (N, P, r) temporaries) when numba is available and the shared
    state matrix has real eigenvalues; :func:`modal_run` otherwise.
    """
    P, n, q = G.shape
    kernel = None
    if md is not None and n > 0 and not np.iscomplexobj(md[0]):
        kernel = _jit(_spread)
    if kernel is None:
        Phi = None if md is None else (md[1] * md[0]) @ md[2]
        out = modal_run(md, Phi if Phi is not None else np.eye(n), G, H, J, w)
        return np.abs(out).transpose(0, 2, 1) @ np.asarray(delta, float)
    lam, V, Vi = md
    N, r = w.shape[0], H.shape[0]
    Gm = np.einsum("ln,pnq->qpl", Vi, G).reshape(q, P * n)
    Z = np.ascontiguousarray((w @ Gm).reshape(N, P, n))
    Dt = np.ascontiguousarray((w @ J.transpose(2, 0, 1).reshape(q, P * r)).reshape(N, P, r))
    out = np.empty((N, r))
    kernel(np.ascontiguousarray(lam, float), Z, Dt, np.ascontiguousarray(H @ V),
                     np.ascontiguousarray(delta, float), out)
    return out


def _signed(lam, Z, Dt, HV, delta, out):
    # out[k, p, j] = delta_p (Dt[k, p, j] + sum_l HV[j, l] z_pl[k]), z as in _spread
    N, P, n = Z.shape
    r = HV.shape[0]
    z = np.zeros((P, n))
    for k in range(N):
        for p in range(P):
            for j in range(r):
                s = Dt[k, p, j]
                for ll in range(n):
                    s += HV[j, ll] * z[p, ll]
                out[k, p, j] = delta[p] * s
            for ll in range(n):
                z[p, ll] = lam[ll] * z[p, ll] + Z[k, p, ll]


def signed_spread(md, Phi, G, H, J, delta, w):
    """``delta_p out_p`` (N, P, r) of :func:`modal_run`'s systems from rest (signed).

    One compiled pass when numba is available and ``Phi``'s eigenvalues are
    real; :func:`modal_run` (the reference) otherwise.
    """
    P, n, q = G.shape
    delta = np.asarray(delta, float)
    kernel = None
    if md is not None and n > 0 and not np.iscomplexobj(md[0]):
        kernel = _jit(_signed)
    if kernel is None:
        return modal_run(md, Phi, G, H, J, w) * delta[None, :, None]
    lam, V, Vi = md
    N, r = w.shape[0], H.shape[0]
    Gm = np.einsum("ln,pnq->qpl", Vi, G).reshape(q, P * n)
    Z = np.ascontiguousarray((w @ Gm).reshape(N, P, n))
    Dt = np.ascontiguousarray((w @ J.transpose(2, 0, 1).reshape(q, P * r)).reshape(N, P, r))
    out = np.empty((N, P, r))
    kernel(np.ascontiguousarray(lam, float), Z, Dt, np.ascontiguousarray(H @ V),
                     delta, out)
    return out


def _evidence_running(lam, Z, Dt, HV, delta, nu, sw, valid, blk, bound, E, g, G):
    # per sample: s_p = delta_p (Dt[k, p] + HV z_p[k]) (m,), bound[k] = sum_p |s_p|;
    # per block i of blk samples (valid samples only): E[i + 1] = E[i] + |sw nu|^2,
    # g_p[i + 1] = g_p[i] + <sw s_p, sw nu>, G_pq[i + 1] = G_pq[i] + <sw s_p, sw s_q>
    # (evidence_sums' running sums, accumulated block by block); E, g, G have
    # nb + 1 rows, row 0 zero
    N, P, n = Z.shape
    r = HV.shape[0]
    nb = E.shape[0] - 1
    z = np.zeros((P, n))
    s = np.zeros((P, r))
    eb = 0.0
    gb = np.zeros(P)
    Gb = np.zeros((P, P))
    for k in range(N):
        for j in range(r):
            bound[k, j] = 0.0
        for p in range(P):
            for j in range(r):
                acc = Dt[k, p, j]
                for ll in range(n):
                    acc += HV[j, ll] * z[p, ll]
                acc *= delta[p]
                s[p, j] = acc
                bound[k, j] += abs(acc)
            for ll in range(n):
                z[p, ll] = lam[ll] * z[p, ll] + Z[k, p, ll]
        i = k // blk
        if i < nb:
            if valid[k]:
                for j in range(r):
                    x = sw[j] * nu[k, j]
                    eb += x * x
                    for p in range(P):
                        sp = sw[j] * s[p, j]
                        gb[p] += sp * x
                        for q in range(p + 1):
                            Gb[p, q] += sp * sw[j] * s[q, j]
            if (k + 1) % blk == 0:              # block i complete
                E[i + 1] = E[i] + eb
                eb = 0.0
                for p in range(P):
                    g[i + 1, p] = g[i, p] + gb[p]
                    gb[p] = 0.0
                    for q in range(p + 1):
                        G[i + 1, p, q] = G[i, p, q] + Gb[p, q]
                        G[i + 1, q, p] = G[i + 1, p, q]
                        Gb[p, q] = 0.0


def evidence_running(md, G_, H, J, delta, w, nu, weights, valid, blk):
    """Bound ``(N, r)`` and the running sums ``(E, g, G)`` (``nb + 1`` rows, row 0 zero:
    :func:`diagnosis.robust_evidence.evidence_sums`' layout) in one compiled pass:
    no ``(N, P, r)`` sensitivity array. None when numba or real eigenvalues are
    missing (callers then use :func:`signed_spread` and ``evidence_sums``)."""
    P, n, q = G_.shape
    if md is None or n == 0 or np.iscomplexobj(md[0]):
        return None
    kernel = _jit(_evidence_running)
    if kernel is None:
        return None
    lam, V, Vi = md
    N, r = w.shape[0], H.shape[0]
    Gm = np.einsum("ln,pnq->qpl", Vi, G_).reshape(q, P * n)
    Z = np.ascontiguousarray((w @ Gm).reshape(N, P, n))
    Dt = np.ascontiguousarray((w @ J.transpose(2, 0, 1).reshape(q, P * r)).reshape(N, P, r))
    nb = N // max(1, int(blk))
    bound = np.empty((N, r))
    E = np.zeros(nb + 1)
    g = np.zeros((nb + 1, P))
    GG = np.zeros((nb + 1, P, P))
    kernel(np.ascontiguousarray(lam, float), Z, Dt, np.ascontiguousarray(H @ V),
           np.asarray(delta, float), np.ascontiguousarray(nu, float),
           np.sqrt(np.asarray(weights, float)), np.ascontiguousarray(valid, np.bool_),
           int(max(1, blk)), bound, E, g, GG)
    return bound, (E, g, GG)


def _window_cost(E, g, G, k0, k1, s2, out):
    # per window: A = G[k1] - G[k0] + I / s2 (SPD), b = g[k1] - g[k0]; Cholesky
    # A = L L': fit = |L^-1 b|^2, log det A = 2 sum log L_ii. NaN where the
    # factorisation fails (rounding made A indefinite: the caller's LU path)
    nw = k0.size
    P = g.shape[1]
    A = np.empty((P, P))
    b = np.empty(P)
    c = P * np.log(s2)
    for w in range(nw):
        i0 = k0[w]
        i1 = k1[w]
        for i in range(P):
            b[i] = g[i1, i] - g[i0, i]
            for j in range(i + 1):
                A[i, j] = G[i1, i, j] - G[i0, i, j]
            A[i, i] += 1.0 / s2
        ld = 0.0
        ok = True
        for j in range(P):
            d = A[j, j]
            for k in range(j):
                d -= A[j, k] * A[j, k]
            if not d > 0.0:
                ok = False
                break
            d = np.sqrt(d)
            A[j, j] = d
            ld += 2.0 * np.log(d)
            for i in range(j + 1, P):
                x = A[i, j]
                for k in range(j):
                    x -= A[i, k] * A[j, k]
                A[i, j] = x / d
        if not ok:
            out[w] = np.nan
            continue
        fit = 0.0
        for i in range(P):
            x = b[i]
            for k in range(i):
                x -= A[i, k] * b[k]
            b[i] = x / A[i, i]
            fit += b[i] * b[i]
        out[w] = (E[i1] - E[i0]) - fit + ld + c


def window_costs(sums, k0: np.ndarray, k1: np.ndarray, s2: float) -> np.ndarray | None:
    """The evidence ``J`` of windows ``[k0, k1)`` (int64 block indices) from the running
    sums ``(E, g, G)``, compiled (NaN where a window's matrix is not numerically
    positive definite); None when kernels are off or numba is missing."""
    kernel = _jit(_window_cost)
    if kernel is None:
        return None
    E, g, G = sums
    out = np.empty(k0.size)
    kernel(np.ascontiguousarray(E, float), np.ascontiguousarray(g, float),
           np.ascontiguousarray(G, float), np.ascontiguousarray(k0, np.int64),
           np.ascontiguousarray(k1, np.int64), float(s2), out)
    return out
