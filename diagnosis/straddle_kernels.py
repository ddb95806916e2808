"""The switch test's straddle refinement compiled (numba): one call per target mode.

:meth:`diagnosis.switch_test.SwitchTest.between` weighs, for a few samples
``s`` of the window (the best one of a target mode ``b``, its neighbours, the
sample where the automaton's guard into ``b`` started to hold), the
hypotheses "switched at ``t_s - delta``" on the grid of
:class:`~diagnosis.straddle.StraddleMaps`: the restart of ``b``'s observers at
``s`` corrected by ``W_o (E(delta) xhat_a[s] + F(delta) u[s-1])``, ``xhat_a[s]``
the least-squares state of ``a`` from its observers' prior states (gather,
``Pa``). :func:`straddle_costs` computes those corrections and the cost of
every ``(s, delta)`` hypothesis (the sums of
:func:`diagnosis.rewind_kernels.restart_costs`) in one pass, and picks each
sample's best ``delta``; the batched numpy path
(:meth:`StraddleMaps.corrections_at` and ``restart_costs``, which the
compiled switch test ran before) and :meth:`SwitchTest.between` (the numpy
superposition, the reference of ``tests/test_rewind_kernels.py``) give the
same numbers up to rounding (the same products summed in another order).

:func:`switch_straddle` runs the whole switch test of such a bank (after the
cost of staying, or with :func:`switch_straddle_copies` from the window's
states when the hand-over is pure copies) in one call: every target's
restart costs, its refinement and :meth:`SwitchTest.better`, in the order
of the per-target calls; in noise the test runs hundreds of times per
record, and its Python calls cost more than its sums.

Over a finite window the restart costs are ranked in closed form: per
observer ``sum_{tau >= s} (R[tau] + h Phi^(tau-s) d)^2 = S2[s] + 2 d . W[s]
+ d' G[L - s] d``, the suffix sums ``S2`` of ``R^2`` and ``W[s] = R[s] h +
W[s + 1] Phi`` by one backward pass, ``G`` the Gram sums of the powers
(:func:`gram`, cached per bank): O(L n^2) per target and window instead of
the O(L^2 n) terms (a 170-sample window of the buck: 85 -> 33 us per test).
The expanded square rounds otherwise than the sum of its terms: it breaks
exact ties (a restart that is staying) and cancels when a restart explains a
large transient (``R ~ -h Phi^(tau-s) d``: at 1e8 thresholds the cost loses
every digit). So each closed-form cost comes with a bound on how far it and
the term-by-term sum can be from the exact sum (:func:`_gamma` times the
terms' size, from the same recursion and Gram sums on absolute values), and
every cost the decision reads is summed term by term
(:func:`diagnosis.rewind_kernels._restart_sum`): the starts (and the refined
grid points) whose cost may be the least, the refined samples, the guard's
crossing. The decision, every cost it reads and the accepted one are those of
the per-target calls, to the bit (``tests/test_rewind_kernels.py``, and every
switch test of the bundled noisy scenarios); the last sample's term
(``zlast``) is the same to the bit anyway. A window with a non-finite row,
state change, prior state or input sums every term, as the per-target calls do.
"""
from __future__ import annotations

import numba
import numpy as np

from .rewind_kernels import _restart_sum, _window_rows

__all__ = ["straddle_costs", "switch_straddle", "switch_straddle_copies", "pack_targets", "gram"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _straddle(R, hp, obj, Tb, sa, dl, prefix, Xp, U, g0, g1, PaT, E, F, tgt, torder, Wt,
              D, cost, zlast, best, quad, Gc, Ga, S2, Wv, Wa):  # pragma: no cover
    # D[i, g] (N_o, n): the restart correction of hypothesis (sa[i], delta_g);
    # cost[i, g], zlast[i, g] as restart_costs with start sa[i] and states
    # dl[sa[i]] + D[i, g]; best[i] the first g of least cost (numpy's argmin).
    # With ``quad`` the costs are ranked in closed form (_quad_cost, from the
    # rows' sums S2, Wv, Wa and the Gram sums Gc, Ga), and every grid point
    # whose cost may be the least is summed term by term (_restart_sum): best[i]
    # and cost[i, best[i]] are the full sums' to the bit (other costs to rounding)
    n = hp.shape[2]
    na = PaT.shape[1]
    nb = E.shape[1]
    p = F.shape[2]
    G = E.shape[0]
    xa = np.empty(na)
    Db = np.empty(nb)
    dlt = np.empty((G,) + dl.shape[1:])
    eg = np.empty(G)
    exg = np.empty(G, np.bool_)
    gam = _gamma(R.shape[0], obj.shape[0], n)
    for i in range(sa.shape[0]):
        s = sa[i]
        for q in range(na):
            v = 0.0
            for r in range(g0.shape[0]):
                v += Xp[s, g0[r], g1[r]] * PaT[r, q]
            xa[q] = v
        for g in range(G):
            for q in range(nb):
                v = 0.0
                for c in range(na):
                    v += E[g, q, c] * xa[c]
                for c in range(p):
                    v += U[i, c] * F[g, q, c]
                Db[q] = v
            for t in range(tgt.shape[0]):
                o = tgt[t]
                for r in range(torder[t]):
                    v = 0.0
                    for q in range(nb):
                        v += Db[q] * Wt[t, r, q]
                    D[i, g, o, r] = v
            for o in range(dl.shape[1]):
                for l in range(n):
                    dlt[g, o, l] = dl[s, o, l] + D[i, g, o, l]
            if quad:
                c_, zl, m_ = _quad_cost(R, hp, Gc, Ga, obj, Tb, s, dlt[g], S2, Wv, Wa)
                cost[i, g] = prefix[s] + c_
                eg[g] = _err(gam, m_, cost[i, g])
                exg[g] = False
            else:
                c_, zl = _restart_sum(R, hp, obj, Tb, s, dlt[g])
                cost[i, g] = prefix[s] + c_
                exg[g] = True
            zlast[i, g] = zl
        if quad:
            # every grid point that may be the least: its cost summed term by term
            _exact_near_min(cost[i], zlast[i], eg, exg, G, R, hp, obj, Tb, dlt, prefix, s, True)
        b = 0
        for g in range(1, G):
            # numpy's argmin: the first least value; a NaN wins where it first occurs
            cb = cost[i, b]
            if cb != cb:
                break
            cg = cost[i, g]
            if cg != cg or cg < cb:
                b = g
        best[i] = b


def straddle_costs(R: np.ndarray, hp: np.ndarray, obj: np.ndarray, Tb: np.ndarray,
                   sa: np.ndarray, dl: np.ndarray, prefix: np.ndarray, Xp: np.ndarray,
                   U: np.ndarray, maps: tuple):
    """The straddle hypotheses of the samples ``sa`` ``(k,)`` of one target mode.

    ``R`` ``(L, N_o)``, ``hp``, ``obj``, ``Tb``, ``prefix`` ``(>= L,)`` as for
    :func:`diagnosis.rewind_kernels.restart_costs`; ``dl`` ``(L, N_o, n)`` the
    plain restart's state changes, ``Xp`` ``(L, N_o, n)`` the window's prior
    states, ``U`` ``(k, p)`` the inputs held over each straddled interval
    (``u[s - 1]``), ``maps`` :meth:`StraddleMaps.kernel_maps`. Returns ``(D,
    cost, zlast, best)``: the corrections ``(k, G, N_o, n)`` (zero outside
    ``b``'s observers), the costs and last-sample maxima ``(k, G)`` and each
    sample's least-cost grid index ``(k,)``.
    """
    g0, g1, PaT, E, F, tgt, torder, Wt = maps
    k = sa.shape[0]
    G = E.shape[0]
    D = np.zeros((k, G) + dl.shape[1:])
    cost = np.empty((k, G))
    zlast = np.empty((k, G))
    best = np.empty(k, dtype=np.int64)
    _straddle(R, hp, obj, Tb, np.ascontiguousarray(sa, np.int64),
              np.ascontiguousarray(dl, dtype=float), np.ascontiguousarray(prefix, dtype=float),
              np.ascontiguousarray(Xp, dtype=float), np.ascontiguousarray(U, dtype=float),
              g0, g1, PaT, E, F, tgt, torder, Wt, D, cost, zlast, best, False, _NO4, _NO4, _NO2,
              _NO3, _NO3)
    return D, cost, zlast, best


# -- the whole switch test of a bank with straddle maps, in one call -----------
@numba.njit(cache=True, nogil=True, error_model="numpy")
def _suffix_sums(R, Phi, hp, obj, S2, Wv, Wa):  # pragma: no cover
    # per used observer o (ob = obj[o]) and start s: S2[s, o] = sum_{tau >= s} R[tau, ob]^2
    # and Wv[s, o] = sum_{tau >= s} R[tau, ob] hp[ob, tau - s] (hp[d] = h Phi^d), by the
    # backward recursion Wv[s] = R[s] h + Wv[s + 1] Phi: O(L n^2), not O(L^2 n); Wa the
    # same recursion on absolute values (|R| |h| + Wa[s + 1] |Phi|), the size that
    # bounds the rounding of Wv and of the terms' cross products (_quad_cost)
    L = R.shape[0]
    n = hp.shape[2]
    for o in range(obj.shape[0]):
        ob = obj[o]
        acc = 0.0
        for s in range(L - 1, -1, -1):
            r = R[s, ob]
            acc += r * r
            S2[s, o] = acc
            for m in range(n):
                v = r * hp[ob, 0, m]
                va = abs(v)
                if s + 1 < L:
                    for k in range(n):
                        v += Wv[s + 1, o, k] * Phi[ob, k, m]
                        va += Wa[s + 1, o, k] * abs(Phi[ob, k, m])
                Wv[s, o, m] = v
                Wa[s, o, m] = va


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _quad_cost(R, hp, Gc, Ga, obj, Tb, s, d, S2, Wv, Wa):  # pragma: no cover
    # _restart_sum by expanding the square, for finite rows: per observer
    # sum_{tau >= s} (R[tau] + hp[tau - s] . d)^2 = S2[s] + 2 d . Wv[s] + d' Gc[L - s] d
    # with Gc[m] = sum_{k < m} hp[k]' hp[k] (_suffix_sums' S2, Wv); O(n^2) per start.
    # The same sum to rounding; the last sample's term (zl) exactly as _restart_sum.
    # Also the terms' size sum_o (S2 + 2 |d| . Wa[s] + |d|' Ga[L - s] |d|) / t^2 (Ga the
    # Gram sums of |hp|): both this sum and _restart_sum's are within
    # _gamma(...) times it of the exact value (cancellation when R ~ -hp . d is large)
    L = R.shape[0]
    n = hp.shape[2]
    g = L - s
    c = 0.0
    zl = 0.0
    sz = 0.0
    for o in range(obj.shape[0]):
        ob = obj[o]
        t_ = Tb[o]
        q = S2[s, o]
        qa = q
        for m in range(n):
            dm = d[ob, m]
            am = abs(dm)
            v = 2.0 * Wv[s, o, m]
            va = 2.0 * Wa[s, o, m]
            for k in range(n):
                v += Gc[ob, g, m, k] * d[ob, k]
                va += Ga[ob, g, m, k] * abs(d[ob, k])
            q += dm * v
            qa += am * va
        t2 = t_ * t_
        c += q / t2
        sz += qa / t2
        x = R[L - 1, ob]
        for l in range(n):
            x += hp[ob, L - 1 - s, l] * d[ob, l]
        x = x / t_
        v = x * x
        if zl == zl and not v <= zl:
            zl = v
    return c, zl, sz


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gamma(L, o, n):  # pragma: no cover
    # a bound, relative to _quad_cost's size, on how far its closed form and
    # _restart_sum's term-by-term sum can each be from the exact sum (products of
    # n + 2 factors, sums of L o terms, the recursion and Gram sums over L steps),
    # taken 8 times over: only which costs are summed again depends on it
    return 8.0 * (L + n + 4) * (o + n + 2) * 2.220446049250313e-16


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _err(gam, sz, cost):  # pragma: no cover
    # how far a closed-form cost (prefix added) may be from the full sum's
    return gam * sz + 4.440892098500626e-16 * abs(cost) + 1e-300


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _exact_near_min(cost, zlast, err, ex, K, R, hp, obj, Tb, dl, base, s0, one):  # pragma: no cover
    # cost[:K] of the restarts with state changes dl[k] (from start s0 if ``one``,
    # else from start k; base[s0] or base[k] before it): every cost not yet
    # exact (ex[k] False: the closed form's, within err[k] of the full sum) that
    # may be the least, or is not finite, summed term by term (_restart_sum), so
    # that the first least value (numpy's argmin, _argmin) and its cost are the
    # full sums': a cost whose lower bound is above the least upper bound cannot be it
    U = np.inf
    for k in range(K):
        v = cost[k] if ex[k] else cost[k] + err[k]
        if v < U:
            U = v
    for k in range(K):
        if ex[k] or cost[k] - err[k] > U:
            continue
        s = s0 if one else k
        c, zl = _restart_sum(R, hp, obj, Tb, s, dl[k])
        cost[k] = base[s] + c
        zlast[k] = zl
        ex[k] = True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _exact_at(cost, zlast, ex, s, R, hp, obj, Tb, dl, base):  # pragma: no cover
    # the cost of the restart from s summed term by term, if not yet
    if not ex[s]:
        c, zl = _restart_sum(R, hp, obj, Tb, s, dl[s])
        cost[s] = base[s] + c
        zlast[s] = zl
        ex[s] = True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _target_costs(quad, R, Phi, hp, Gc, Ga, obj, Tb, dl, base, cost, zlast, err, ex, S2, Wv,
                  Wa):  # pragma: no cover
    # rewind_kernels._restart_costs from every start s (state changes dl[s]):
    # with ``quad`` (a finite window) in closed form (_quad_cost, the same
    # costs to rounding, within err[s] of the full sums, ex[s] False; S2, Wv, Wa
    # hold the rows' sums for the refinement), else every term summed
    # (_restart_sum, the same bits, ex[s] True)
    L = R.shape[0]
    if quad:
        _suffix_sums(R, Phi, hp, obj, S2, Wv, Wa)
        gam = _gamma(L, obj.shape[0], hp.shape[2])
    for s in range(L):
        if quad:
            c, zl, sz = _quad_cost(R, hp, Gc, Ga, obj, Tb, s, dl[s], S2, Wv, Wa)
            cost[s] = base[s] + c
            err[s] = _err(gam, sz, cost[s])
            ex[s] = False
        else:
            c, zl = _restart_sum(R, hp, obj, Tb, s, dl[s])
            cost[s] = base[s] + c
            ex[s] = True
        zlast[s] = zl


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _all_finite(R, dl, Xp, ww):  # pragma: no cover
    # every row the costs and the refinement's corrections read is finite (the
    # closed form's inf - inf would be NaN where the full sum is inf)
    for l in range(R.shape[0]):
        for o in range(R.shape[1]):
            if not np.isfinite(R[l, o]):
                return False
    for X in (dl, Xp):
        for l in range(X.shape[0]):
            for o in range(X.shape[1]):
                for i in range(X.shape[2]):
                    if not np.isfinite(X[l, o, i]):
                        return False
    for l in range(ww.shape[0]):
        for c in range(ww.shape[1]):
            if not np.isfinite(ww[l, c]):
                return False
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _argmin(x, L):  # pragma: no cover
    # numpy's argmin of x[:L]: the first least value; the first NaN wins
    b = 0
    mv = x[0]
    if mv != mv:
        return 0
    for q in range(1, L):
        v = x[q]
        if v != v:
            return q
        if v < mv:
            mv = v
            b = q
    return b


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _switch_straddle(rows, Xw, ww, h, j, oa, Ta, bound, always, src, R, prefix, Xh, dl, Xp, hp,
                     tb, tob, tTb, dims, ibuf, fbuf, gin, gsc, gain, evidence, strong, cost, zlast,
                     Dsel, info, Phi, Gc, Ga, S2, Wv, Wa):  # pragma: no cover
    # SwitchTest._compiled with straddle maps. With ``rows``: first the
    # window's rows and the cost of staying (_window_rows, as window_rows),
    # nothing more at or below ``bound`` unless ``always`` (info[0] = -1),
    # then the hand-over of pure copies ``src`` and its state changes (as
    # numpy's fancy indexing and difference; the prior Xp is Xw); without,
    # R, prefix, dl are given. Then per target (in order) the restart costs
    # from every start (_restart_costs), the straddle refinement of the
    # samples around its best one (_between_compiled: _straddle with the
    # target's maps, unpacked from dims/ibuf/fbuf), SwitchTest.better.
    # A finite window's costs are ranked in closed form, and every cost the
    # decision reads (the starts that may be the least, before and after the
    # refinement, the refined samples, the guard's crossing) is summed term by
    # term: the decision, the costs it reads and the one returned are the
    # per-target calls' to the bit.
    # info: found, target index, s, weak, explains, whether the best's
    # sample was refined and its grid index, whose correction goes to Dsel
    # (N_o, n). Returns the cost of staying.
    L = R.shape[0]
    No, n = dl.shape[1], dl.shape[2]
    if rows:
        _window_rows(Xw, ww, h, j, oa, Ta, R, prefix)
    stay = prefix[L]
    if rows:
        if not always and stay <= bound:
            info[0] = -1
            return stay
        for l in range(L):
            for o in range(No):
                so = src[o]
                for i in range(n):
                    Xh[l, o, i] = Xw[l, so, i]
                    dl[l, o, i] = Xh[l, o, i] - Xw[l, o, i]
    nT = tb.shape[0]
    expl = False
    bc = 0.0
    bi = -1
    bs = -1
    bw = False
    info[5] = 0
    info[6] = 0
    sa = np.empty(4, np.int64)
    rs = np.empty(4, np.int64)
    rg = np.empty(4, np.int64)
    # a finite window's costs by expanding the square (_quad_cost: O(L n^2)
    # per target, the same costs to rounding), else every term summed
    quad = _all_finite(R, dl, Xp, ww)
    err = np.empty(L)
    ex = np.empty(L, np.bool_)
    for i in range(nT):
        b = tb[i]
        ci = cost[i]
        zi = zlast[i]
        ob = tob[i]
        Tb = tTb[i]
        _target_costs(quad, R, Phi, hp, Gc, Ga, ob, Tb, dl, prefix, ci, zi, err, ex, S2, Wv, Wa)
        # the starts that may cost the least, summed term by term (ex: summed)
        _exact_near_min(ci, zi, err, ex, L, R, hp, ob, Tb, dl, prefix, 0, False)
        if gin[b] and 0 <= gsc[b] < L:
            _exact_at(ci, zi, ex, gsc[b], R, hp, ob, Tb, dl, prefix)
        k = 0
        if L >= 2 and dims[i, 0] > 0:
            # SwitchTest._between_compiled: the samples around the best one and
            # the guard's crossing, sorted, unique, inside [1, L)
            s0 = _argmin(cost[i], L)
            nc = 4 if gin[b] and 0 <= gsc[b] < L else 3
            for q in range(nc):
                v = s0 - 1 + q if q < 3 else gsc[b]
                if v < 1 or v >= L:
                    continue
                dup = False
                for r in range(k):
                    if sa[r] == v:
                        dup = True
                if dup:
                    continue
                r = k
                while r > 0 and sa[r - 1] > v:
                    sa[r] = sa[r - 1]
                    r -= 1
                sa[r] = v
                k += 1
            for q in range(k):
                _exact_at(ci, zi, ex, sa[q], R, hp, ob, Tb, dl, prefix)
        Dq = np.zeros((max(k, 1), 8 if k == 0 else dims[i, 2], No, n))
        for q in range(4):
            rs[q] = -1
        if k > 0:
            nr, na, G, nb = dims[i, 0], dims[i, 1], dims[i, 2], dims[i, 3]
            pF, ntg, rmax, io, fo = dims[i, 4], dims[i, 5], dims[i, 6], dims[i, 7], dims[i, 8]
            f1 = fo + nr * na
            f2 = f1 + G * nb * na
            f3 = f2 + G * nb * pF
            U = np.empty((k, pF))              # the inputs held: u[s - 1]
            for q in range(k):
                for c_ in range(pF):
                    U[q, c_] = ww[sa[q] - 1, c_]
            c2 = np.empty((k, G))
            z2 = np.empty((k, G))
            gs = np.empty(k, np.int64)
            _straddle(R, hp, tob[i], tTb[i], sa[:k], dl, prefix, Xp, U, ibuf[io:io + nr],
                      ibuf[io + nr:io + 2 * nr], fbuf[fo:f1].reshape((nr, na)),
                      fbuf[f1:f2].reshape((G, nb, na)), fbuf[f2:f3].reshape((G, nb, pF)),
                      ibuf[io + 2 * nr:io + 2 * nr + ntg],
                      ibuf[io + 2 * nr + ntg:io + 2 * nr + 2 * ntg],
                      fbuf[f3:f3 + ntg * rmax * nb].reshape((ntg, rmax, nb)), Dq, c2, z2, gs,
                      quad, Gc, Ga, S2, Wv, Wa)
            for q in range(k):
                g = gs[q]
                s = sa[q]
                if c2[q, g] < cost[i, s]:
                    cost[i, s] = c2[q, g]
                    zlast[i, s] = z2[q, g]
                    rs[q] = s
                    rg[q] = g
            # (a refined cost only lowers the least: nothing more to sum, unless
            # a cost is not finite)
            _exact_near_min(ci, zi, err, ex, L, R, hp, ob, Tb, dl, prefix, 0, False)
        # SwitchTest.better
        s = _argmin(cost[i], L)
        gv = stay - cost[i, s]
        if gv > 0 and zlast[i, s] <= 1.0:
            expl = True
        fast = cost[i, s] < gain * stay and gv > evidence
        strong_ = fast or gv > strong
        if not strong_ and gin[b] and 0 <= gsc[b] < L:
            s = gsc[b]
            gv = stay - cost[i, s]
        prior = gin[b] and gv > -evidence
        if (strong_ or prior) and zlast[i, s] <= 1.0 and (bi < 0 or cost[i, s] < bc):
            bc, bi, bs, bw = cost[i, s], i, s, not strong_
            # its refinement (correction), if its sample was refined
            info[5] = 0
            for q in range(k):
                if rs[q] == s:
                    info[5] = 1
                    info[6] = rg[q]
                    for o in range(No):
                        for l in range(n):
                            Dsel[o, l] = Dq[q, rg[q], o, l]
    info[0] = 1 if bi >= 0 else 0
    info[1] = bi
    info[2] = bs
    info[3] = 1 if bw else 0
    info[4] = 1 if expl else 0
    return stay


def gram(hp: np.ndarray) -> np.ndarray:
    """The Gram sums of the powers ``hp`` ``(N_o, K, n)`` (``hp[o, d] = h_o Phi_o^d``):
    ``G[o, m] = sum_{d < m} hp[o, d]' hp[o, d]``, ``(N_o, K + 1, n, n)``; with
    :func:`_suffix_sums` a restart's cost in closed form (:func:`_quad_cost`)."""
    No, K, n = hp.shape
    out = np.zeros((No, K + 1, n, n))
    np.cumsum(hp[:, :, :, None] * hp[:, :, None, :], axis=1, out=out[:, 1:])
    return out


def pack_targets(straddle, a: int, tb) -> tuple:
    """The straddle maps of ``a``'s targets ``tb`` (:meth:`StraddleMaps.kernel_maps`)
    packed for :func:`switch_straddle`: ``(dims, ibuf, fbuf)``, per target
    ``dims[i] = (rows of a's gather (0: no maps), n_a, grid, n_b, inputs,
    target observers, their largest order, int offset, float offset)``."""
    dims = np.zeros((len(tb), 9), dtype=np.int64)
    ints: list = []
    floats: list = []
    io = fo = 0
    for i, b in enumerate(tb):
        maps = straddle.kernel_maps(a, int(b))
        if maps is None:
            continue
        g0, g1, PaT, E, F, tgt, tord, Wt = maps
        dims[i] = (g0.size, PaT.shape[1], E.shape[0], E.shape[1], F.shape[2], tgt.size,
                   Wt.shape[1], io, fo)
        for x in (g0, g1, tgt, tord):
            ints.append(np.asarray(x, dtype=np.int64).ravel())
            io += x.size
        for x in (PaT, E, F, Wt):
            floats.append(np.asarray(x, dtype=float).ravel())
            fo += x.size
    ibuf = np.ascontiguousarray(np.concatenate(ints) if ints else np.zeros(0), dtype=np.int64)
    fbuf = np.ascontiguousarray(np.concatenate(floats) if floats else np.zeros(0), dtype=float)
    return dims, ibuf, fbuf


def _guards(guard_now, M: int):
    # (lists, one conversion each: M is a few modes, per test; no guard
    # holding, the test's common case, reads one pair kept per M: the kernel
    # only reads them)
    if not guard_now:
        got = _NO_GUARD.get(M)
        if got is None:
            got = _NO_GUARD[M] = (np.zeros(M, dtype=np.bool_), np.full(M, -1, dtype=np.int64))
        return got
    gin = [False] * M
    gsc = [-1] * M
    if isinstance(guard_now, dict):
        for b, sc in guard_now.items():
            gin[b] = True
            gsc[b] = sc if sc is not None else -1
    return np.array(gin, dtype=np.bool_), np.array(gsc, dtype=np.int64)


def _result(info, cost, tb, D):
    found, bi, bs, bw, expl, refined, g = info.tolist()
    if found <= 0:
        return None, bool(expl), None
    best = (cost[bi, bs], int(tb[bi]), bs, bool(bw))
    return best, bool(expl), ((g, D) if refined else None)


def switch_straddle(R, prefix, dl, Xp, ww, pack, guard_now, gain: float, evidence: float,
                    strong: float):
    """:meth:`SwitchTest._compiled`'s hypotheses for a bank with straddle maps, one call.

    After the cost of staying (``prefix[-1]``) was found above the bound:
    ``R`` ``(L, N_o)`` and ``prefix`` ``(L + 1,)`` of
    :func:`diagnosis.rewind_kernels.window_rows`,
    ``dl`` ``(L, N_o, n)`` the hand-over's state changes (handed-over prior
    minus the running states), ``Xp`` the prior states, ``ww`` the window's
    inputs ``[u, y]``, ``pack`` :meth:`SwitchTest._straddle_pack`'s arrays
    (the powers ``h Phi^d`` among them), ``guard_now`` the target modes whose guard holds (mode -> window sample;
    or an empty tuple), ``gain``, ``evidence``, ``strong`` the acceptance
    options. The same hypotheses in the same order as the per-target calls
    (:func:`diagnosis.rewind_kernels.restart_costs`, :func:`straddle_costs`,
    :meth:`SwitchTest.better`): the same decision and accepted cost, to the bit
    (the costs ranked in closed form, those the decision reads summed term by term).

    Returns ``(best, explains, refined)``: ``best = (cost, b, s, weak)`` or
    None; whether some hypothesis explains the last sample at a lower cost
    than staying; for the best, ``(grid index, correction (N_o, n))`` when
    its sample was refined, else None.
    """
    c = np.ascontiguousarray
    Xp = c(Xp, dtype=float)
    return _call(False, Xp, c(ww, dtype=float), _NO2, _NO2, _NOI, _NO1, 0.0, True, _NOI,
                 c(R, dtype=float), c(prefix, dtype=float), Xp, c(dl, dtype=float), Xp, pack,
                 guard_now, gain, evidence, strong)[1]


def switch_straddle_copies(Xw, ww, h, j, oa, Ta, bound: float, always: bool, pack, guard_now,
                           gain: float, evidence: float, strong: float):
    """:func:`switch_straddle` from the window's states ``Xw`` ``(L, N_o, n)``
    and inputs ``ww``, for a bank whose observers do not read the new
    sample (the prior is the states) and whose hand-over from the active
    mode is pure copies (``pack[7]``, the source of each observer): the
    window's rows (the bank's ``h``, ``j``; observers ``oa`` and thresholds
    ``Ta`` of the used outputs, as :func:`diagnosis.rewind_kernels.window_rows`),
    the cost of staying and the hand-over in the same call.

    Returns ``(Xh, result)``: the handed-over states ``(L, N_o, n)`` and
    :func:`switch_straddle`'s result; ``(None, None)`` when the cost of
    staying is at or below ``bound`` and not ``always`` (nothing more computed).
    """
    L, No, n = Xw.shape
    Xw = np.ascontiguousarray(Xw, dtype=float)
    Xh = np.empty((L, No, n))
    return _call(True, Xw, np.ascontiguousarray(ww, dtype=float), h, j, oa, Ta, float(bound),
                 bool(always), pack[7], np.empty((L, No)), np.empty(L + 1), Xh,
                 np.empty((L, No, n)), Xw, pack, guard_now, gain, evidence, strong)


def _call(rows, Xw, ww, h, j, oa, Ta, bound, always, src, R, prefix, Xh, dl, Xp, pack, guard_now,
          gain, evidence, strong):
    tb, tob, tTb, dims, ibuf, fbuf, M, _, hp, Phi, Gc, Ga = pack
    L = R.shape[0]
    gin, gsc = _guards(guard_now, M)
    nT = tb.shape[0]
    cost = np.empty((nT, L))
    zlast = np.empty((nT, L))
    info = np.zeros(7, dtype=np.int64)
    D = np.zeros(dl.shape[1:])
    _switch_straddle(rows, Xw, ww, h, j, oa, Ta, bound, always, src, R, prefix, Xh, dl, Xp, hp,
                     tb, tob, tTb, dims, ibuf, fbuf, gin, gsc, float(gain), float(evidence),
                     float(strong), cost, zlast, D, info, Phi, Gc, Ga, np.empty((L, tob.shape[1])),
                     np.empty((L, tob.shape[1], dl.shape[2])), np.empty((L, tob.shape[1], dl.shape[2])))
    found, bi, bs, bw, expl, refined, g = info.tolist()
    if found < 0:
        return None, None
    if not found:
        return Xh, (None, bool(expl), None)
    best = (cost[bi, bs], int(tb[bi]), bs, bool(bw))
    return Xh, (best, bool(expl), ((g, D) if refined else None))


_NO_GUARD: dict = {}
_NO1 = np.zeros(0)
_NO2 = np.zeros((0, 0))
_NO3 = np.zeros((0, 0, 0))
_NO4 = np.zeros((0, 0, 0, 0))
_NOI = np.zeros(0, dtype=np.int64)
