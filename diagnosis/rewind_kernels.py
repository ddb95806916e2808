"""Compiled per-sample rules of the rewind method (numba): the offline fast path.

:meth:`diagnosis.rewind.RewindCore.fast_forward` applies the method's
per-sample rules (suspect sensors, persistence, the smoothed trigger of the
switch test, the guards' counters, the missed-switch counter, the
contradiction CUSUM) to a chunk of residual rows *vectorised*, up to the
first row that needs a decision; :func:`fast_forward` here is the same
function as one compiled pass over the rows, stopping at that row. Together
with :func:`run_states` (the observers' recursion with their states, the
chunk's filter) it is what :func:`diagnosis.offline.run_rewind` runs when
compiled kernels are enabled (:func:`bondgraph.compiled.enabled`); the
decisions themselves (:meth:`RewindCore.decide`: switch hypotheses, parity,
isolation, rewinds) stay in Python, shared with the streaming path.

The numpy path is the reference: ``bondgraph.compiled.use_kernels(False)``
(or ``HYBOND_KERNELS=0``) selects it, and
``tests/test_rewind_kernels.py`` checks that both give identical decisions,
estimates, alarms and isolations.

Notes
-----
Every rule reads booleans, integer counters and the exponential average of
the active mode's residuals; the average is computed with the operations of
``scipy.signal.lfilter``'s first-order step (``(1 - a) e + a x``), so it is
bit-identical to the reference. The contradiction test's increments are
computed by the reference's own function (:func:`diagnosis.contradiction.increments`)
and summed in the same order. The switch test's necessary condition (the
cost of staying in the active mode over the window,
:meth:`RewindCore._may_switch`) is evaluated with a margin for rounding, so
it may let through a row the reference skips, never the reverse: a row where
:meth:`RewindCore.decide` runs and decides nothing changes nothing (the
per-sample rules are the same there).

The residuals themselves come from :func:`run_states` (a compiled
recursion) instead of the modal evaluation of :meth:`BlockBank.run`: they
differ from the reference by rounding (~1e-12 relative).
"""
from __future__ import annotations

import numba
import numpy as np

from .contradiction import increments as _increments
from .rewind import GUARD_HOLD, GUARD_TEST_EVERY

__all__ = ["run_states", "fast_forward"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _recursion_states(Phi, Ga, Gb, h, jv, cols, ncol, x0, w, r, xs):  # pragma: no cover
    # As diagnosis.kernels._recursion, with every state written to xs.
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
                xs[k, o, i] = x[o, i]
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


def _compacted(blocks):
    c = getattr(blocks, "_rk_compact", None)
    if c is None:
        from .kernels import _compact

        Phi, Ga, Gb, h, jv = (np.ascontiguousarray(M, dtype=float)
                              for M in (blocks.Phi, blocks.Ga, blocks.Gb, blocks.h, blocks.j))
        Gac, Gbc, jc, cols, ncol = _compact(Ga, Gb, jv)
        c = (Phi, Gac, Gbc, h, jc, cols, ncol)
        blocks._rk_compact = c
    return c


def run_states(blocks, x0: np.ndarray, w: np.ndarray):
    """``(r, x_last, states)`` of ``blocks.run(x0, w, return_states=True)``, compiled.

    Records with a non-finite input take the reference path (NaN spreads as
    there).
    """
    w = np.ascontiguousarray(w, dtype=float)
    N = w.shape[0]
    if N == 0 or not np.isfinite(w).all():
        return blocks.run(x0, w, return_states=True)
    Phi, Ga, Gb, h, jv, cols, ncol = _compacted(blocks)
    No, n = h.shape
    x0 = np.ascontiguousarray(np.broadcast_to(np.asarray(x0, float), (No, n)))
    r = np.empty((N, No))
    xs = np.empty((N, No, n))
    _recursion_states(Phi, Ga, Gb, h, jv, cols, ncol, x0, w, r, xs)
    return r, xs[-1].copy(), xs


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _rules(k0, r, clear, zw, has_zw, pf, has_pf, rows_all, alarms_out,
           cnt, pmem, hrun, ema, eruns, runs,
           latched, healthy, reads, readers, dos, others,
           a, P, trigger, al, omal, ages, H, nt, fa, veto, every, hold, Pper, last_reset, W,
           may, dwell, bound, oa, Ta, use_a, margin,
           cb, cx, hcb, ns, cD, cmin, czero, cnear, cnlast, cmargin):  # pragma: no cover
    """Rows of :meth:`RewindCore.fast_forward` until the first that needs a decision.

    Returns that row's offset (``L`` if none); the state arrays (``cnt`` ...
    ``runs``, the contradiction's ``cD`` ... ``cnlast``) are left at the
    last row before it, ``alarms_out`` written for the rows before it.
    """
    L, M, m = r.shape
    fire = np.zeros((M, m), dtype=np.bool_)
    e_i = np.zeros((M, m), dtype=np.bool_)
    raw = np.zeros(m, dtype=np.bool_)
    E = np.zeros(m, dtype=np.bool_)
    cnt_n = np.zeros(m, dtype=np.int64)
    pm_n = pmem.copy()
    ema_n = np.zeros(m)
    hrun_n = np.zeros(m, dtype=np.int64)
    eruns_n = np.zeros(nt, dtype=np.int64)
    runs_n = np.zeros(nt, dtype=np.int64)
    nc = cb.shape[0]
    cD_n = np.zeros(nc)
    cmin_n = np.zeros(nc)
    cz_n = np.zeros(nc, dtype=np.int64)
    cn_n = np.zeros(nc, dtype=np.int64)
    cl_n = np.zeros(nc, dtype=np.bool_)
    for k in range(L):
        kk = k0 + k
        cand = False
        # -- suspect sensors (RewindCore.suspect) ----------------------------
        anyfire = False
        for i in range(M):
            for j in range(m):
                v = abs(r[k, i, j])
                f = v > 1.0
                if has_zw and zw[k, i, j] > 1.0:
                    f = True
                anyfire |= f
                fire[i, j] = f and healthy[i, j]
        for f in range(m):
            raw[f] = False
        if anyfire:
            for f in range(m):
                E[f] = True
            for i in range(M):
                for f in range(m):
                    if dos[i]:
                        ei = fire[i, f]
                    else:
                        ei = False
                        for j in range(m):
                            if fire[i, j] and reads[i, j, f]:
                                ei = True
                                break
                    e_i[i, f] = ei
                    if not (ei or not readers[i, f]):
                        E[f] = False
            for f in range(m):
                if E[f]:
                    ok = False
                    for i in range(M):
                        if e_i[i, f]:
                            ci = False
                            for j in range(m):
                                if fire[i, j] and others[i, j, f]:
                                    ci = True
                                    break
                            if not ci:
                                ok = True
                                break
                    raw[f] = ok
        if has_pf:
            for f in range(m):
                pm_n[f] = pm_n[f] or pf[k, f]
                raw[f] = raw[f] or pm_n[f]
        for f in range(m):
            cnt_n[f] = cnt[f] + 1 if raw[f] else 0
            if cnt_n[f] >= P and not latched[f]:
                cand = True
        # -- guards' counters (every mode) -----------------------------------
        for n in range(nt):
            eruns_n[n] = eruns[n] + 1 if clear[k, 2 * nt + n] else 0
            runs_n[n] = runs[n] + 1 if (clear[k, n] and fa[n]) else 0
            if fa[n] and runs_n[n] == W:
                cand = True
        if a < 0:
            # a mode to start from: exactly one explains every healthy residual
            count = 0
            for i in range(M):
                anyuse = False
                allx = True
                for j in range(m):
                    if healthy[i, j]:
                        anyuse = True
                        if not (abs(r[k, i, j]) <= trigger):
                            allx = False
                if anyuse and allx:
                    count += 1
            if count == 1:
                cand = True
        else:
            trig = False
            for j in range(m):
                x = r[k, a, j]
                if not np.isfinite(x):
                    x = 0.0
                ema_n[j] = omal * ema[j] + al * x
                hi = abs(ema_n[j]) > trigger
                hrun_n[j] = hrun[j] + 1 if hi else 0
                if hi and healthy[a, j] and ages[min(hrun_n[j], H + 1)]:
                    trig = True
            prior = False
            if nt:
                for n in range(nt):
                    near = clear[k, nt + n]
                    if near and fa[n] and kk % every == 0:
                        trig = True
                    if eruns_n[n] >= hold and fa[n] and not veto[n]:
                        prior = True
                    if veto[n] and not near:
                        cand = True
                trig = trig or prior
            if Pper > 0 and (kk - last_reset) % Pper == Pper - 1:
                trig = True
            if trig and may:
                # RewindCore._may_switch: dwell, and the cost of staying in a
                start = max(kk - H, last_reset)
                ok = (kk - start) >= dwell
                if bound >= 0.0:
                    if not use_a.any():
                        ok = False
                    else:
                        stay = 0.0
                        for row in range(start, kk + 1):
                            for j in range(m):
                                if use_a[j]:
                                    q = rows_all[row, oa[j]] / Ta[j]
                                    stay += q * q
                        ok = ok and (stay > bound - margin * (1.0 + stay) or prior)
                trig = ok
            if trig:
                cand = True
            # -- contradiction CUSUM (RewindCore._contra) -----------------------
            live = (kk - last_reset) >= cmargin
            for c in range(nc):
                b = cb[c]
                x = cx[c, k] if live else 0.0
                D = cD[b] + x
                mn = min(cmin[b], D)
                S = D - mn
                lz = max(czero[b], kk) if S <= 0.0 else czero[b]
                if nt:
                    nb = False
                    for n in range(nt):
                        if ns[c, n] and clear[k, nt + n]:
                            nb = True
                    nr = max(cnear[b], kk) if (nb and not cnlast[b]) else cnear[b]
                else:
                    nb = True
                    nr = max(cnear[b], last_reset)
                cD_n[c], cmin_n[c], cz_n[c], cn_n[c], cl_n[c] = D, mn, lz, nr, nb
                if S > hcb[c] and nr >= 0 and live:
                    cand = True
        if cand:
            return k
        # -- commit the row -------------------------------------------------
        for f in range(m):
            alarms_out[k, f] = cnt_n[f] >= P
            cnt[f] = cnt_n[f]
            if has_pf:
                pmem[f] = pm_n[f]
        for n in range(nt):
            eruns[n] = eruns_n[n]
            runs[n] = runs_n[n]
        if a >= 0:
            for j in range(m):
                ema[j] = ema_n[j]
                hrun[j] = hrun_n[j]
            for c in range(nc):
                b = cb[c]
                cD[b], cmin[b], czero[b], cnear[b], cnlast[b] = (
                    cD_n[c], cmin_n[c], cz_n[c], cn_n[c], cl_n[c])
    return L


_NO_B = np.zeros((0, 0, 0), dtype=np.bool_)
_NO_F = np.zeros((0, 0))


def _constants(core) -> dict:
    """What the kernel reads of ``core`` that changes only with the latched sensors or the mode."""
    key = (core.a, core.latched.tobytes())
    cache = core.__dict__.setdefault("_rk_cache", {})
    c = cache.get(key)
    if c is not None:
        return c
    healthy = np.ascontiguousarray(core.usable())
    others = np.ascontiguousarray(core._others() > 0)
    a = -1 if core.a is None else int(core.a)
    c = {"healthy": healthy, "others": others, "a": a, "fa": np.ascontiguousarray(core._from_a())}
    if a >= 0:
        oa = np.asarray(core.bank.index[a], dtype=np.int64)
        c["oa"] = np.ascontiguousarray(np.maximum(oa, 0))
        c["use_a"] = np.ascontiguousarray(healthy[a] & (oa >= 0))
        c["Ta"] = np.ascontiguousarray(np.asarray(core.T[a], dtype=float))
        c["bound"] = float(core.switch_test.bound(a))
        pairs = []
        if core.hc is not None:
            for b in core._contra_pairs():
                use = healthy[a] & healthy[b]
                if use.any():
                    pairs.append((b, use))
        c["pairs"] = pairs
        nt = core.n_tr
        ns = np.zeros((len(pairs), nt), dtype=np.bool_)
        for i, (b, _) in enumerate(pairs):
            if nt:
                ns[i, core._guards.allowed(a, b)] = True
        c["cb"] = np.array([b for b, _ in pairs], dtype=np.int64)
        c["hcb"] = np.array([core.hc[a, b] for b, _ in pairs], dtype=float)
        c["ns"] = ns
    else:
        c.update(oa=np.zeros(core.m, np.int64), use_a=np.zeros(core.m, np.bool_),
                 Ta=np.ones(core.m), bound=-1.0, pairs=[], cb=np.zeros(0, np.int64),
                 hcb=np.zeros(0), ns=np.zeros((0, core.n_tr), np.bool_))
    if len(cache) > 64:
        cache.clear()
    cache[key] = c
    return c


def _statics(core) -> dict:
    s = core.__dict__.get("_rk_static")
    if s is None:
        s = {"reads": np.ascontiguousarray(core.reads, dtype=np.bool_),
             "readers": np.ascontiguousarray(core._readers, dtype=np.bool_),
             "dos": np.array(core._dos, dtype=np.bool_),
             "ages": np.ascontiguousarray(core._age_ok(np.arange(core.H + 2)), dtype=np.bool_)}
        core._rk_static = s
    return s


def fast_forward(core, k0: int, r: np.ndarray, clear: np.ndarray, alarms_out: np.ndarray,
                 est_out: np.ndarray, zw: np.ndarray | None = None,
                 pf: np.ndarray | None = None, *, rows: np.ndarray | None = None) -> int | None:
    """:meth:`RewindCore.fast_forward` (same arguments, result and state updates), compiled.

    ``rows`` are the raw residual rows of the record ``(N, N_o)`` (what
    ``core.rows`` reads, for the switch test's necessary condition); without
    them that condition is not applied, as in the reference without ``core.rows``.
    """
    o = core.opts
    L = r.shape[0]
    if L == 0:
        return None
    c = _constants(core)
    s = _statics(core)
    r = np.ascontiguousarray(r, dtype=float)
    clear = np.ascontiguousarray(clear, dtype=np.bool_)
    if clear.shape[1] == 0:
        clear = np.zeros((L, 0), dtype=np.bool_)
    has_zw = zw is not None
    zwa = np.ascontiguousarray(zw, dtype=float) if has_zw else np.zeros((1, 1, 1))
    has_pf = pf is not None
    pfa = np.ascontiguousarray(pf, dtype=np.bool_) if has_pf else np.zeros((1, 1), np.bool_)
    a = c["a"]
    pairs = c["pairs"]
    if a >= 0 and pairs:
        cx = np.empty((len(pairs), L))
        for i, (b, use) in enumerate(pairs):
            cx[i] = _increments(r, a, b, use, core.cscale)
    else:
        cx = np.zeros((0, L))
    may = rows is not None
    rows_all = np.zeros((1, 1)) if rows is None else rows
    alarms_k = np.empty((L, core.m), dtype=np.bool_)
    cnt = np.ascontiguousarray(core.cnt, dtype=np.int64)
    pmem = np.ascontiguousarray(core.pmem, dtype=np.bool_).copy()
    hrun = np.ascontiguousarray(core.hrun, dtype=np.int64).copy()
    ema = np.ascontiguousarray(core.ema, dtype=float).copy()
    eruns = np.ascontiguousarray(core.eruns, dtype=np.int64).copy()
    runs = np.ascontiguousarray(core.runs, dtype=np.int64).copy()
    cnt = cnt.copy()
    e = _rules(k0, r, clear, zwa, has_zw, pfa, has_pf, rows_all, alarms_k,
               cnt, pmem, hrun, ema, eruns, runs,
               np.ascontiguousarray(core.latched, dtype=np.bool_), c["healthy"], s["reads"],
               s["readers"], s["dos"], c["others"],
               a, int(o.persistence), float(o.trigger), float(o.smoothing),
               float(1.0 - o.smoothing), s["ages"], int(core.H), int(core.n_tr), c["fa"],
               np.ascontiguousarray(core.veto, dtype=np.bool_), GUARD_TEST_EVERY, GUARD_HOLD,
               int(core.P), int(core.last_reset), int(core.W),
               may, int(core.dwell), c["bound"], c["oa"], c["Ta"], c["use_a"], 1e-6,
               c["cb"], cx, c["hcb"], c["ns"], core.cD, core.cmin, core.czero, core.cnear,
               core.cnlast, int(core.cmargin))
    if e > 0:
        alarms_out[:e] = alarms_k[:e]
        est_out[:e] = core.estimate()
        core.cnt, core.pmem, core.eruns, core.runs = cnt, pmem, eruns, runs
        if a >= 0:
            core.hrun, core.ema = hrun, ema
    return None if e == L else e
