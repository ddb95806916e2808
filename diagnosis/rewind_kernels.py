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
isolation, rewinds) stay in Python, shared with the streaming path, except
the switch test's sums: :func:`window_rows` (the window's residuals and the
cost of staying) and :func:`restart_costs` (the cost of every restart
hypothesis), which :class:`~diagnosis.switch_test.SwitchTest` calls with
kernels on (its numpy superposition is the reference); for a bank without
straddle maps (continuous time) :func:`switch_window` does those sums, the
prior states and their hand-over (:func:`handover_program`) for every
target mode in one call, and :func:`restarted_state` the accepted restart; and
:func:`chunk_rows`: a chunk's normalised residual rows and its guard rows on
the active mode's predictions in one pass, for guards that are single
comparisons of ``c y + b`` sides (:func:`guard_program`; the lambdified
guards are the reference and run for any other guard). The offline driver
does not store those rows: :func:`fast_forward` given the raw residual rows
and the measurements (``raw=``, ``Y=``) computes each row's normalised
residuals and guard row inside the rules' pass (:func:`_row`, the numbers of
:func:`chunk_rows`) and hands only the decision row back.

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

import functools
from typing import Any

import numba
import numpy as np

from .rewind import GUARD_HOLD, GUARD_TEST_EVERY

__all__ = ["run_states", "step_states", "fast_forward", "restart_costs", "window_rows", "chunk_rows",
           "switch_window", "handover_program", "restarted_state", "guards_hold", "all_finite"]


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


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _step(Phi, Ga, Gb, cols, ncol, x, wp, wn, xn):  # pragma: no cover
    # one step of _recursion_states: xn = Phi x + Ga wp + Gb wn (compacted columns)
    No, n = x.shape
    for o in range(No):
        for i in range(n):
            s = 0.0
            for c in range(ncol[o]):
                cc = cols[o, c]
                s += Ga[o, i, c] * wp[cc] + Gb[o, i, c] * wn[cc]
            for l in range(n):
                s += Phi[o, i, l] * x[o, l]
            xn[o, i] = s


def step_states(blocks, x: np.ndarray, w_prev: np.ndarray, w_now: np.ndarray) -> np.ndarray:
    """:meth:`~diagnosis.lti.BlockBank.step` compiled (the recursion's step of
    :func:`run_states`; equal to rounding): the states at the next sample."""
    Phi, Ga, Gb, h, jv, cols, ncol = _compacted(blocks)
    xn = np.empty(h.shape)
    _step(Phi, Ga, Gb, cols, ncol, np.ascontiguousarray(x, dtype=float),
          np.ascontiguousarray(w_prev, dtype=float), np.ascontiguousarray(w_now, dtype=float), xn)
    return xn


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


def _states_source(orders, used) -> str:
    """Straight-line recursion with states of a bank with this structure
    (as :func:`diagnosis.kernels._source`, in the plain state ``x``)."""
    L = ["# Generated by diagnosis.rewind_kernels for one bank structure; safe to delete.",
         "import numba", "", "",
         "@numba.njit(cache=True, nogil=True, error_model='numpy')",
         "def recursion(P, A, B, H, J, x0, w, r, xs):"]
    cols = sorted({c for us in used for c in us})
    for o, (n, us) in enumerate(zip(orders, used)):
        for i in range(n):
            L += [f"    P{o}_{i}_{l} = P[{o}, {i}, {l}]" for l in range(n)]
            L += [f"    A{o}_{i}_{c} = A[{o}, {i}, {c}]" for c in us]
            L += [f"    B{o}_{i}_{c} = B[{o}, {i}, {c}]" for c in us]
            L.append(f"    H{o}_{i} = H[{o}, {i}]")
            L.append(f"    x{o}_{i} = x0[{o}, {i}]")
        L += [f"    J{o}_{c} = J[{o}, {c}]" for c in us]
    L.append("    N = w.shape[0]")
    L += [f"    v{c} = w[0, {c}]" for c in cols]
    L.append("    for k in range(N):")
    for o, (n, us) in enumerate(zip(orders, used)):
        terms = [f"J{o}_{c} * v{c}" for c in us] + [f"H{o}_{i} * x{o}_{i}" for i in range(n)]
        L.append(f"        r[k, {o}] = " + (" + ".join(terms) or "0.0"))
        L += [f"        xs[k, {o}, {i}] = x{o}_{i}" for i in range(n)]
    L += ["        if k + 1 == N:", "            break"]
    L += [f"        nv{c} = w[k + 1, {c}]" for c in cols]
    for o, (n, us) in enumerate(zip(orders, used)):
        for i in range(n):
            terms = ([f"P{o}_{i}_{l} * x{o}_{l}" for l in range(n)]
                     + [f"A{o}_{i}_{c} * v{c}" for c in us] + [f"B{o}_{i}_{c} * nv{c}" for c in us])
            L.append(f"        n{o}_{i} = " + (" + ".join(terms) or "0.0"))
        L += [f"        x{o}_{i} = n{o}_{i}" for i in range(n)]
    L += [f"        v{c} = nv{c}" for c in cols]
    return "\n".join(L) + "\n"


@functools.lru_cache(maxsize=32)
def _generated(orders, used):
    from bondgraph.compiled import import_generated

    mod = import_generated("_hybond_rewind_states", _states_source(orders, used))
    return None if mod is None else mod.recursion


#: Records of at least this many samples run generated straight-line code
#: (compiled once per bank structure and installation, ~2-5 s: worth it on
#: long records only), shorter ones the compiled loop.
GENERATE_FROM = 200_000


def run_states(blocks, x0: np.ndarray, w: np.ndarray, generated: bool = False,
               out: np.ndarray | None = None, finite: bool = False):
    """``(r, x_last, states)`` of ``blocks.run(x0, w, return_states=True)``, compiled.

    ``out`` (C-contiguous ``(N, N_o)``, optional) receives the residuals
    ``r`` (returned): the offline driver passes its record's rows, no copy.

    With ``generated`` (the offline driver sets it on records of at least
    :data:`GENERATE_FROM` samples) a small bank (at most
    :data:`diagnosis.kernels.GENERATE_UP_TO` live coefficients) runs
    straight-line code generated for its structure (as the free-running
    kernel, :mod:`diagnosis.kernels`), else the compiled loop. Records with
    a non-finite input take the reference path (NaN spreads as there);
    ``finite`` says the caller has checked that ``w`` is finite (the offline
    driver checks its record once, not each chunk).
    """
    w = np.ascontiguousarray(w, dtype=float)
    N = w.shape[0]
    if N == 0 or not (finite or np.isfinite(w).all()):
        ref = blocks.run(x0, w, return_states=True)
        if out is None:
            return ref
        out[...] = ref[0]
        return (out,) + tuple(ref[1:])
    Phi, Ga, Gb, h, jv, cols, ncol = _compacted(blocks)
    No, n = h.shape
    if not (isinstance(x0, np.ndarray) and x0.shape == (No, n) and x0.dtype == np.float64
            and x0.flags.c_contiguous):
        x0 = np.ascontiguousarray(np.broadcast_to(np.asarray(x0, float), (No, n)))
    r = np.empty((N, No)) if out is None else out
    gen: Any = getattr(blocks, "_rk_generated", False) if generated else None
    if gen is False:
        from .kernels import GENERATE_UP_TO, _structure

        orders, used = _structure(blocks)
        live = sum(k * (k + 2 * len(us) + 1) + len(us) for k, us in zip(orders, used))
        gen = _generated(orders, used) if live <= GENERATE_UP_TO else None
        blocks._rk_generated = gen
        blocks._rk_padded = any(k < n for k in orders)
    if gen is not None:
        xs = np.zeros((N, No, n)) if blocks._rk_padded else np.empty((N, No, n))
        xs[0] = x0                      # padding states keep their value at sample 0
        gen(*_dense(blocks), x0, w, r, xs)
    else:
        xs = np.empty((N, No, n))
        _recursion_states(Phi, Ga, Gb, h, jv, cols, ncol, x0, w, r, xs)
    return r, xs[-1].copy(), xs


def _dense(blocks):
    d = getattr(blocks, "_rk_dense", None)
    if d is None:
        d = tuple(np.ascontiguousarray(M, dtype=float)
                  for M in (blocks.Phi, blocks.Ga, blocks.Gb, blocks.h, blocks.j))
        blocks._rk_dense = d
    return d


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _rules(k0, r, clear, zw, has_zw, pf, has_pf, rows_all, alarms_out,
           fused, rr, Y, yo, idx, T, pred, gj, gc, gb, op, zk, ck,
           cnt, pmem, hrun, ema, eruns, runs,
           latched, healthy, reads, readers, dos, others,
           a, P, trigger, al, omal, ages, H, nt, fa, veto, every, hold, Pper, last_reset, W,
           may, dwell, bound, oa, Ta, use_a, margin,
           cb, cx, hcb, ns, cD, cmin, czero, cnear, cnlast, cmargin,
           lite, etgt, lite_out, sv, sig_out, votes_out):  # pragma: no cover
    """Rows of :meth:`RewindCore.fast_forward` until the first that needs a decision.

    Returns that row's offset (``L`` if none); the state arrays (``cnt`` ...
    ``runs``, the contradiction's ``cD`` ... ``cnlast``) are left at the
    last row before it, ``alarms_out`` written for the rows before it.

    ``fused``: the normalised rows ``r`` and guard rows ``clear`` are not
    given but computed row by row from the raw residuals ``rr`` ``(L, N_o)``
    and the measured outputs ``Y[:, yo:yo + m]`` (``Y`` ``(L, >= yo + m)``: the
    record's ``w`` rows with ``yo`` inputs, or the outputs alone with 0) as
    :func:`_chunk_rows` computes them (:func:`_row`, the same numbers), never
    stored; ``ck`` holds the current row's guard row, ``zk`` the normalised
    residuals the rules read (the active mode's row; every row on return:
    the decision row's, for ``decide``).

    ``lite``: at a row that needs a decision, :meth:`RewindCore.decide`'s
    own rules are applied here when the row is of the common kinds (an
    active mode, no fresh alarm, no missed switch, the contradiction test's
    CUSUM within its bounds: then ``decide``'s contradiction step only
    carries the CUSUM, as committed here): the row is committed as ``decide`` commits it (the
    guards' veto too, ``veto`` updated in place) and, when ``decide`` would
    run no switch test there, the pass goes on; when it would,
    ``lite_out[0]`` is set to 1, ``lite_out[1 + b]`` to the sample where the
    guard into mode ``b`` started to hold (``guard_now``, -1: none;
    ``etgt``: each guard's target mode) and that row's offset is returned:
    what is left of ``decide`` there is :meth:`RewindCore.decide_test`. Any
    other decision row is returned uncommitted (``lite_out[0]`` 0).

    ``sv`` (with ``fused``): each row's signatures and paper votes
    (:func:`_sv_row`'s numbers: ``S = r > T or r < -T``, the first mode of
    least ``|r|``, a missing pair NaN) are written to ``sig_out[k]``
    ``(L, M, m)`` and ``votes_out[k]`` ``(L, m)`` as the row is read, the
    returned row's too: the compiled loop's pass over the chunk's rows,
    not a second one (:mod:`diagnosis.rewind_loop`).
    """
    L = rr.shape[0] if fused else r.shape[0]
    M, m = zk.shape
    fire = np.zeros((M, m), dtype=np.bool_)
    big = np.zeros((M, m), dtype=np.bool_)       # |zk| > 1, the fire test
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
    # phases of the guard test (kk % every) and of the periodic test
    # ((kk - last_reset) % Pper), counted instead of divided per row
    ph_e = k0 % every
    ph_p = (k0 - last_reset) % Pper if Pper > 0 else 0
    # squared normalised used residuals of a per row (the cost of staying),
    # computed once per row: rows k0 - H .. k0 + L - 1
    q2 = np.zeros(L + H)
    have = np.zeros(L + H, dtype=np.bool_)
    yp = np.empty(m)
    veto_n = veto.copy()
    lite_out[0] = 0
    for k in range(L):
        kk = k0 + k
        cand = False
        if fused:
            # _row, written out here: as a call (16 array arguments) it is not
            # inlined, and the call costs more than the row
            for i in range(M):
                for j in range(m):
                    o = idx[i, j]
                    if o < 0:
                        zk[i, j] = np.nan
                        big[i, j] = False
                    elif a < 0 or i == a:
                        z = rr[k, o] / T[i, j]
                        zk[i, j] = z
                        big[i, j] = abs(z) > 1.0
                    else:
                        big[i, j] = abs(rr[k, o]) > abs(T[i, j])
            for j in range(m):
                v = Y[k, yo + j]
                if a >= 0 and pred[j]:
                    o = idx[a, j]
                    if o >= 0:
                        x = rr[k, o]
                        if np.isfinite(x):
                            v = v - x
                yp[j] = v
            # (3 nt rows, guard_program's: a bound the generated rules unroll)
            for g in range(3 * nt):
                j0 = gj[g, 0]
                s0 = gc[g, 0] * yp[j0] + gb[g, 0] if j0 >= 0 else gb[g, 0]
                j1 = gj[g, 1]
                s1 = gc[g, 1] * yp[j1] + gb[g, 1] if j1 >= 0 else gb[g, 1]
                ck[g] = (s0 > s1) | ((op[g] == _GE) & (s0 == s1))
            if sv:
                # _sv_row on the row (its operations, read from rr)
                for j in range(m):
                    best = np.inf
                    v = -1
                    for i in range(M):
                        o = idx[i, j]
                        if o < 0:
                            sig_out[k, i, j] = False
                        else:
                            x = rr[k, o]
                            t = T[i, j]
                            sig_out[k, i, j] = x > t or x < -t
                            ax = abs(x)
                            if ax < best:
                                best = ax
                                v = i
                    votes_out[k, j] = v
        else:
            for i in range(M):
                for j in range(m):
                    zk[i, j] = r[k, i, j]
                    big[i, j] = abs(zk[i, j]) > 1.0
            for g in range(ck.shape[0]):
                ck[g] = clear[k, g]
        if k:
            ph_e += 1
            if ph_e == every:
                ph_e = 0
            if Pper > 0:
                ph_p += 1
                if ph_p == Pper:
                    ph_p = 0
        # -- suspect sensors (RewindCore.suspect) ----------------------------
        anyfire = False
        for i in range(M):
            for j in range(m):
                f = big[i, j]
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
            eruns_n[n] = eruns[n] + 1 if ck[2 * nt + n] else 0
            runs_n[n] = runs[n] + 1 if (ck[n] and fa[n]) else 0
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
                        if not (abs(zk[i, j]) <= trigger):
                            allx = False
                if anyuse and allx:
                    count += 1
            if count == 1:
                cand = True
        else:
            trig = False
            for j in range(m):
                x = zk[a, j]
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
                    near = ck[nt + n]
                    if near and fa[n] and ph_e == 0:
                        trig = True
                    if eruns_n[n] >= hold and fa[n] and not veto[n]:
                        prior = True
                    if veto[n] and not near:
                        cand = True
                trig = trig or prior
            if Pper > 0 and ph_p == Pper - 1:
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
                            i_ = row - (k0 - H)
                            if not have[i_]:
                                v2 = 0.0
                                for j in range(m):
                                    if use_a[j]:
                                        q = rows_all[row, oa[j]] / Ta[j]
                                        v2 += q * q
                                q2[i_] = v2
                                have[i_] = True
                            stay += q2[i_]
                        ok = ok and (stay > bound - margin * (1.0 + stay) or prior)
                trig = ok
            if trig:
                cand = True
            # -- contradiction CUSUM (RewindCore._contra) -----------------------
            live = (kk - last_reset) >= cmargin
            chit = False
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
                        if ns[c, n] and ck[nt + n]:
                            nb = True
                    nr = max(cnear[b], kk) if (nb and not cnlast[b]) else cnear[b]
                else:
                    nb = True
                    nr = max(cnear[b], last_reset)
                cD_n[c], cmin_n[c], cz_n[c], cn_n[c], cl_n[c] = D, mn, lz, nr, nb
                if S > hcb[c] and nr >= 0 and live:
                    cand = True
                    chit = True
        test = False
        if cand:
            if fused:
                _zrest(rr, k, idx, T, a, zk)     # the whole row, for decide
            if not lite or a < 0 or chit:
                return k            # (chit: the contradiction test may switch)
            # -- RewindCore.decide's rules at this row (its common kinds) ---------
            for f in range(m):
                if cnt_n[f] >= P and not latched[f]:
                    return k            # a fresh alarm
            for n in range(nt):
                if fa[n] and runs_n[n] == W:
                    return k            # a missed switch
            for j in range(m):
                if abs(ema_n[j]) > trigger and healthy[a, j] and ages[min(hrun_n[j], H + 1)]:
                    test = True
            for b in range(M):
                lite_out[1 + b] = -1
            for n in range(nt):
                near = ck[nt + n]
                veto_n[n] = veto[n] and near
                fn = fa[n] and not veto_n[n]
                if near and fn and ph_e == 0:
                    test = True
                if eruns_n[n] >= hold and fn:
                    b = etgt[n]
                    lite_out[1 + b] = max(lite_out[1 + b], kk - eruns_n[n] + 1)
                    test = True
            if Pper > 0 and ph_p == Pper - 1:
                test = True
        # -- commit the row -------------------------------------------------
        for f in range(m):
            alarms_out[k, f] = cnt_n[f] >= P
            cnt[f] = cnt_n[f]
            if has_pf:
                pmem[f] = pm_n[f]
        for n in range(nt):
            eruns[n] = eruns_n[n]
            runs[n] = runs_n[n]
            veto[n] = veto_n[n]         # (changed at a decision row only)
        if a >= 0:
            for j in range(m):
                ema[j] = ema_n[j]
                hrun[j] = hrun_n[j]
            for c in range(nc):
                b = cb[c]
                cD[b], cmin[b], czero[b], cnear[b], cnlast[b] = (
                    cD_n[c], cmin_n[c], cz_n[c], cn_n[c], cl_n[c])
        if test:
            lite_out[0] = 1
            return k
    return L


def _rules_source(M: int, m: int, nt: int) -> str | None:
    """:func:`_rules` specialised to a bank of ``M`` modes, ``m`` outputs and
    ``nt`` guards: its own source (and :func:`_zrest`'s) with the three sizes
    as module constants, so that the compiler unrolls the loops over modes,
    outputs and guards (the same operations in the same order: the same
    numbers). None when the source is not available or not as expected."""
    import inspect
    import textwrap

    try:
        rules = textwrap.dedent(inspect.getsource(_rules.py_func))
        zrest = textwrap.dedent(inspect.getsource(_zrest.py_func))
    except (OSError, TypeError):
        return None
    shape = "    M, m = zk.shape\n"
    sig = " H, nt, fa,"
    body = '"""\n    L = rr.shape[0] if fused'
    if rules.count(shape) != 1 or rules.count(sig) != 1 or rules.count(body) != 1:
        return None
    rules = (rules.replace(shape, "    M, m = _M, _MM\n").replace(sig, " H, nt_given, fa,")
             .replace(body, '"""\n    nt = _NT\n    L = rr.shape[0] if fused'))
    head = ["# Generated by diagnosis.rewind_kernels (the rules for one bank shape); safe to delete.",
            "import numba", "import numpy as np", "", f"_M = {int(M)}", f"_MM = {int(m)}",
            f"_NT = {int(nt)}", f"_GE = {_GE}", "", ""]
    return "\n".join(head) + zrest + "\n\n" + rules


@functools.lru_cache(maxsize=16)
def _generated_rules(M: int, m: int, nt: int):
    """The compiled :func:`_rules` for one bank shape (:func:`_rules_source`), or None."""
    from bondgraph.compiled import import_generated

    src = _rules_source(M, m, nt)
    mod = None if src is None else import_generated("_hybond_rewind_rules", src)
    return None if mod is None else mod._rules


_NO_B = np.zeros((0, 0, 0), dtype=np.bool_)
# placeholders of the optional arrays (never written by the kernel)
_NO_ZW = np.zeros((1, 1, 1))
_NO_PF = np.zeros((1, 1), dtype=np.bool_)
_NO_ROWS = np.zeros((1, 1))
_NO_F = np.zeros((0, 0))
# the guard program and grid of the fused rows, unused without them
_NO_PROG = (np.zeros((0, 2), np.int64), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64),
            np.zeros((1, 1), np.int64), np.ones((1, 1)), np.zeros(1, np.bool_))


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
    # (fa writable, as the compiled loop's rows of it: one compile of the rules)
    c = {"healthy": healthy, "others": others, "a": a,
         "fa": np.array(core._from_a(), dtype=np.bool_)}
    if a >= 0:
        oa = np.asarray(core.bank.index[a], dtype=np.int64)
        c["oa"] = np.ascontiguousarray(np.maximum(oa, 0))
        c["use_a"] = np.ascontiguousarray(healthy[a] & (oa >= 0))
        c["Ta"] = np.ascontiguousarray(np.asarray(core.T[a], dtype=float))
        c["bound"] = float(core.switch_test.bound(a, gate=True))   # the trigger's rows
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


def fast_forward(core, k0: int, r: np.ndarray | None, clear: np.ndarray | None,
                 alarms_out: np.ndarray, est_out: np.ndarray, zw: np.ndarray | None = None,
                 pf: np.ndarray | None = None, *, rows: np.ndarray | None = None,
                 raw: np.ndarray | None = None, Y: np.ndarray | None = None,
                 row_out: tuple[np.ndarray, np.ndarray] | None = None,
                 lite_out: np.ndarray | None = None, generated: bool = False,
                 yoff: int = 0) -> int | None:
    """:meth:`RewindCore.fast_forward` (same arguments, result and state updates), compiled.

    ``rows`` are the raw residual rows of the record ``(N, N_o)`` (what
    ``core.rows`` reads, for the switch test's necessary condition); without
    them that condition is not applied, as in the reference without ``core.rows``.

    With ``r`` and ``clear`` None the kernel computes each normalised row and
    guard row itself from the raw residual rows ``raw`` ``(L, N_o)`` and the
    measured outputs ``Y`` ``(L, m)`` (or ``Y[:, yoff:yoff + m]``: the
    record's ``w`` rows, ``yoff`` its inputs; as :func:`chunk_rows`, the same
    numbers; :func:`fused_rows` says whether it can), never storing them:
    one pass over the rows. ``row_out = (z, clear)`` ``((M, m), (3 n_tr,))``
    receives the rows of the returned row (the one :meth:`RewindCore.decide`
    then reads).

    ``lite_out`` (int64 ``(M + 1,)``, see :func:`_rules`): the rows where :meth:`RewindCore.decide` would decide
    nothing are applied here too, and a row where it would only run the
    switch test is returned committed with ``lite_out[0] == 1`` (the caller
    then runs :meth:`RewindCore.decide_test` there, not ``decide``); the
    estimate of that row is left to the caller.

    ``generated`` (the offline driver sets it on records of at least
    :data:`GENERATE_FROM` samples): the rules compiled for the bank's shape
    (:func:`_generated_rules`; the same source, so the same numbers), once
    per shape and installation.
    """
    o = core.opts
    fused = r is None
    L = raw.shape[0] if fused else r.shape[0]      # type: ignore[union-attr]
    if L == 0:
        return None
    c = _constants(core)
    s = _statics(core)
    st = _chunk_state(core) if fused else None
    a = c["a"]
    pairs = c["pairs"]
    need_cx = a >= 0 and bool(pairs)
    if fused and (st is None or need_cx):
        # the contradiction test's increments read the normalised rows ahead
        assert raw is not None and Y is not None
        zc = chunk_rows(core, raw, Y[:, yoff:yoff + core.m])
        if zc is None:
            raise ValueError("fast_forward: the guards are not compiled comparisons "
                             "(fused_rows(core) is False): pass r and clear")
        (r, clear), fused = zc, False
    if fused:
        assert st is not None and raw is not None and Y is not None
        (gj, gc, gb, op), idx, T, slots = st
        rr = np.ascontiguousarray(raw, dtype=float)
        Yc = np.ascontiguousarray(Y, dtype=float)
        pred = slots[max(a, 0)]
        r, clear = _NO_ZW, _NO_PF
        M, m = idx.shape
        G = op.shape[0]
    else:
        assert r is not None and clear is not None
        r = np.ascontiguousarray(r, dtype=float)
        clear = np.ascontiguousarray(clear, dtype=np.bool_)
        if clear.shape[1] == 0:
            clear = np.zeros((L, 0), dtype=np.bool_)
        rr, Yc = _NO_F, _NO_F
        gj, gc, gb, op, idx, T, pred = _NO_PROG
        M, m = r.shape[1:]
        G = clear.shape[1]
    if row_out is not None and row_out[0].shape == (M, m) and row_out[1].shape == (G,):
        zk, ck = row_out
    else:
        zk, ck = np.empty((M, m)), np.empty(G, dtype=np.bool_)
    has_zw = zw is not None
    zwa = np.ascontiguousarray(zw, dtype=float) if has_zw else _NO_ZW
    has_pf = pf is not None
    pfa = np.ascontiguousarray(pf, dtype=np.bool_) if has_pf else _NO_PF
    if need_cx:
        cx = np.empty((len(pairs), L))
        for i, (b, use) in enumerate(pairs):
            cx[i] = core._contra_increments(k0, r, b, use)
    else:
        cx = _NO_F
    may = rows is not None
    rows_all = _NO_ROWS if rows is None else rows
    # the kernel writes the rows it commits (row e - 1 at most), as the
    # reference assigns ``alarms_out[:e]``: straight into the record's rows
    direct = (alarms_out.dtype == np.bool_ and alarms_out.flags.c_contiguous
              and alarms_out.shape == (L, core.m))
    alarms_k = alarms_out if direct else np.empty((L, core.m), dtype=np.bool_)
    # the kernel writes these only when it commits a row, as the reference
    # assigns them (row e - 1's values, nothing for e = 0): updated in place
    cnt = np.ascontiguousarray(core.cnt, dtype=np.int64)
    pmem = np.ascontiguousarray(core.pmem, dtype=np.bool_)
    hrun = np.ascontiguousarray(core.hrun, dtype=np.int64)
    ema = np.ascontiguousarray(core.ema, dtype=float)
    eruns = np.ascontiguousarray(core.eruns, dtype=np.int64)
    runs = np.ascontiguousarray(core.runs, dtype=np.int64)
    veto = np.ascontiguousarray(core.veto, dtype=np.bool_)
    lite = lite_out is not None
    lo: np.ndarray = lite_out if lite_out is not None else _NO_LITE
    rules = _rules
    if generated:
        rules = _generated_rules(M, m, int(core.n_tr)) or _rules
    e = rules(k0, r, clear, zwa, has_zw, pfa, has_pf, rows_all, alarms_k,
               fused, rr, Yc, int(yoff) if fused else 0, idx, T, pred, gj, gc, gb, op, zk, ck,
               cnt, pmem, hrun, ema, eruns, runs,
               np.ascontiguousarray(core.latched, dtype=np.bool_), c["healthy"], s["reads"],
               s["readers"], s["dos"], c["others"],
               a, int(o.persistence), float(o.trigger), float(o.smoothing),
               float(1.0 - o.smoothing), s["ages"], int(core.H), int(core.n_tr), c["fa"],
               veto, GUARD_TEST_EVERY, GUARD_HOLD,
               int(core.P), int(core.last_reset), int(core.W),
               may, int(core.dwell), c["bound"], c["oa"], c["Ta"], c["use_a"], 1e-6,
               c["cb"], cx, c["hcb"], c["ns"], core.cD, core.cmin, core.czero, core.cnear,
               core.cnlast, int(core.cmargin), lite, _edge_targets(core), lo, False,
               _NO_B, _NO_VOTES)
    if row_out is not None and zk is not row_out[0] and e < L:
        row_out[0][...] = zk
        row_out[1][...] = ck
    # rows committed: those before e, and e itself when it is a lite test row
    done = e + 1 if lite and e < L and lo[0] == 1 else e
    if done > 0:
        if not direct:
            alarms_out[:done] = alarms_k[:done]
        est_out[:e] = core.estimate()
        core.cnt, core.pmem, core.eruns, core.runs = cnt, pmem, eruns, runs
        core.veto = veto
        if a >= 0:
            core.hrun, core.ema = hrun, ema
    return None if e == L else e


_NO_LITE = np.zeros(1, dtype=np.int64)
# (the votes' placeholder of _rules(sv=False): the dtype of the loop's votes)
_NO_VOTES = np.zeros((0, 0), dtype=np.intp)


def _edge_targets(core) -> np.ndarray:
    """Each guard's target mode, ``(n_tr,)`` int64 (cached on ``core``)."""
    t = core.__dict__.get("_rk_etgt")
    if t is None:
        t = core._rk_etgt = np.array([e[1] for e in core.guards.edges] if core.n_tr else [],
                                     dtype=np.int64)
    return t


@numba.njit(cache=True, nogil=True)
def _all_finite(w):  # pragma: no cover - compiled
    for v in w.flat:
        if not np.isfinite(v):
            return False
    return True


def all_finite(w: np.ndarray) -> bool:
    """``np.isfinite(w).all()`` in one pass, without the boolean temporary."""
    return bool(_all_finite(np.ascontiguousarray(w, dtype=float)))


@numba.njit(cache=True, nogil=True)
def _sv_row(Rk, T, sig_k, votes_k):  # pragma: no cover - compiled
    # one row (M, m) of diagnosis.decision.sensor_signatures and paper_mode_votes:
    # S = r > T or r < -T; the vote is the first mode of least |r| (NaN never votes);
    # shared with the offline driver's compiled loop (diagnosis.rewind_loop)
    M, m = Rk.shape
    for j in range(m):
        best = np.inf
        v = -1
        for i in range(M):
            x = Rk[i, j]
            t = T[i, j]
            sig_k[i, j] = x > t or x < -t
            a = abs(x)
            if a < best:
                best = a
                v = i
        votes_k[j] = v


@numba.njit(cache=True, nogil=True)
def _signatures_votes(R, T, sig, votes):  # pragma: no cover - compiled
    # diagnosis.decision.sensor_signatures and paper_mode_votes in one pass
    for k in range(R.shape[0]):
        _sv_row(R[k], T, sig[k], votes[k])


def signatures_votes(R: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(sensor_signatures(R, T), paper_mode_votes(R))`` of :mod:`diagnosis.decision`, compiled."""
    R = np.ascontiguousarray(R, dtype=float)
    sig = np.empty(R.shape, dtype=np.bool_)
    votes = np.empty((R.shape[0], R.shape[2]), dtype=np.intp)
    _signatures_votes(R, np.ascontiguousarray(T, dtype=float), sig, votes)
    return sig, votes


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _window_rows(Xw, ww, h, j, oa, Ta, R, prefix):  # pragma: no cover
    # R = the running observers' raw residuals (einsum(Xw, h) + ww j^T);
    # prefix = cumulative sum of a's squared normalised used residuals
    L, No, n = Xw.shape
    q = ww.shape[1]
    c = 0.0
    prefix[0] = 0.0
    for k in range(L):
        for o in range(No):
            s = 0.0
            for l in range(n):
                s += Xw[k, o, l] * h[o, l]
            u = 0.0
            for c_ in range(q):
                u += ww[k, c_] * j[o, c_]
            R[k, o] = s + u
        z = 0.0
        for i in range(oa.shape[0]):
            x = R[k, oa[i]] / Ta[i]
            z += x * x
        c += z
        prefix[k + 1] = c


def window_rows(Xw: np.ndarray, ww: np.ndarray, h: np.ndarray, j: np.ndarray, oa: np.ndarray,
                Ta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R, prefix)`` of a switch-test window: the observers' raw residuals
    ``(L, N_o)`` (states ``Xw`` ``(L, N_o, n)``, inputs ``ww`` ``(L, q)``, the bank's
    ``h``, ``j``) and the cumulative cost of staying in the active mode ``(L + 1,)``
    (observers ``oa`` of the used outputs, thresholds ``Ta``)."""
    L, No = Xw.shape[:2]
    R = np.empty((L, No))
    prefix = np.empty(L + 1)
    _window_rows(np.ascontiguousarray(Xw, dtype=float), np.ascontiguousarray(ww, dtype=float),
                 h, j, oa, Ta, R, prefix)
    return R, prefix


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _restart_sum(R, hp, obj, Tb, s, d):  # pragma: no cover
    # (sum_{o, tau >= s} ((R[tau, ob] + hp[ob, tau - s] . d[ob]) / Tb[o])^2, zl)
    # with ob = obj[o], the sum taken in that order, zl (from 0) raised to each tau = L - 1
    # term that is larger or NaN (NaN propagates as numpy's sum and max do); shared
    # with the straddle kernel (diagnosis/straddle_kernels.py)
    L = R.shape[0]
    n = hp.shape[2]
    c = 0.0
    zl = 0.0
    for o in range(obj.shape[0]):
        ob = obj[o]
        t_ = Tb[o]
        for tau in range(s, L):
            q = R[tau, ob]
            for l in range(n):
                q += hp[ob, tau - s, l] * d[ob, l]
            x = q / t_
            v = x * x
            c += v
            if tau == L - 1 and zl == zl and not v <= zl:
                zl = v          # larger, or NaN (kept from then on)
    return c, zl


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _restart_costs(R, hp, obj, Tb, starts, dlt, base, cost, zlast):  # pragma: no cover
    # cost[i] = base[i] + sum_{o, tau >= s} ((R[tau, ob] + hp[ob, tau - s] . dlt[i, ob]) / Tb[o])^2
    # with s = starts[i], ob = obj[o]; zlast[i] = max_o of the tau = L - 1 term
    for i in range(starts.shape[0]):
        c, zl = _restart_sum(R, hp, obj, Tb, starts[i], dlt[i])
        cost[i] = base[i] + c
        zlast[i] = zl


def restart_costs(R: np.ndarray, hp: np.ndarray, obj: np.ndarray, Tb: np.ndarray,
                  starts: np.ndarray, dlt: np.ndarray, base: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Costs of restarting observers ``obj`` at samples ``starts`` with state changes ``dlt``.

    The switch test's sums (:meth:`diagnosis.switch_test.SwitchTest.superposition`
    and its straddle refinement) without the ``(o, s, tau)`` arrays:
    ``R`` ``(L, N_o)`` the running observers' raw residuals over the window,
    ``hp`` ``(N_o, >= L, n)`` the powers ``h Phi^d``, ``Tb`` ``(o,)`` the
    thresholds of the used outputs, ``dlt`` ``(S, N_o, n)`` what is added to
    the observers' states at ``starts[i]`` (hypothesis ``i``; rows of
    observers not in ``obj`` are not read), ``base`` ``(S,)`` the cost before
    it (``a``'s prefix). Returns ``(cost, zlast)`` ``(S,)``: ``base`` plus the
    sum of squared normalised residuals from the start on, and the largest
    squared normalised residual at the last sample.
    """
    S = starts.shape[0]
    cost = np.empty(S)
    zlast = np.empty(S)
    _restart_costs(R, hp, obj, Tb, np.ascontiguousarray(starts, np.int64),
                   np.ascontiguousarray(dlt, dtype=float), np.ascontiguousarray(base, float),
                   cost, zlast)
    return cost, zlast


# -- the switch test of a bank without straddle maps, in one call -------------
@numba.njit(cache=True, nogil=True, error_model="numpy")
def _switch_window(Xw, ww, h, j, oa, Ta, bound, always, gby, has_gby, p, src, gO, gR, gT,
                   tS, tC, tK, hp, tob, tTb, R, prefix, Xp, Xh, dl, starts, cost,
                   zlast):  # pragma: no cover
    # SwitchTest._compiled's sums for every target mode in one call: the
    # window's rows and the cost of staying (_window_rows), the prior states
    # (SwitchTest.prior), the hand-over of the prior (HandoverMap.__call__:
    # pure copies src, then the general rows gO (gR rows each) as the sum of
    # their terms gT[g] .. gT[g + 1] - 1, source tS, tC columns of tK, in
    # the map's order), and each target's restart costs (_restart_costs).
    # Returns the cost of staying; nothing more is computed when it is at
    # or below ``bound`` and not ``always`` (the caller returns no switch).
    _window_rows(Xw, ww, h, j, oa, Ta, R, prefix)
    L, No, n = Xw.shape
    stay = prefix[L]
    if not always and stay <= bound:
        return stay
    for l in range(L):
        for o in range(No):
            for i in range(n):
                Xp[l, o, i] = Xw[l, o, i]
    if has_gby and L >= 2:
        my = gby.shape[2]
        for l in range(1, L):
            for o in range(No):
                for i in range(n):
                    v = 0.0
                    for c in range(my):
                        v += gby[o, i, c] * (ww[l, p + c] - ww[l - 1, p + c])
                    Xp[l, o, i] -= v
    for l in range(L):
        for o in range(No):
            so = src[o]
            for i in range(n):
                Xh[l, o, i] = Xp[l, so, i]
        for g in range(gO.shape[0]):
            o = gO[g]
            ro = gR[g]
            for i in range(n):
                Xh[l, o, i] = 0.0
            for t in range(gT[g], gT[g + 1]):
                s_ = tS[t]
                for i in range(ro):
                    v = 0.0
                    for c in range(tC[t]):
                        v += Xp[l, s_, c] * tK[t, i, c]
                    Xh[l, o, i] += v
        for o in range(No):
            for i in range(n):
                dl[l, o, i] = Xh[l, o, i] - Xw[l, o, i]
    for b in range(tob.shape[0]):
        _restart_costs(R, hp, tob[b], tTb[b], starts, dl, prefix[:L], cost[b], zlast[b])
    return stay


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _restarted_state(X, Pw, obs, d, dls):  # pragma: no cover
    # X[obs] += Phi_obs^d (dls[obs]): SwitchTest._restarted without a
    # straddle correction (the free response of the restart's state change)
    n = X.shape[1]
    for k in range(obs.shape[0]):
        o = obs[k]
        for i in range(n):
            v = 0.0
            for l in range(n):
                v += Pw[o, d, i, l] * dls[o, l]
            X[o, i] += v


def restarted_state(Xlast: np.ndarray, powers: np.ndarray, obs: np.ndarray, d: int,
                    dls: np.ndarray) -> np.ndarray:
    """``Xlast`` (copied) with observers ``obs`` moved by ``Phi^d dls``: the states at
    the window's end after a restart whose state change at its start is ``dls``
    ``(N_o, n)`` (``powers`` ``(N_o, >d, n, n)``, :meth:`SwitchTest._powers`)."""
    X = np.array(Xlast, dtype=float, order="C")
    _restarted_state(X, powers, np.ascontiguousarray(obs, dtype=np.int64), int(d),
                     np.ascontiguousarray(dls, dtype=float))
    return X


def handover_program(hmap, n_pad: int) -> tuple | None:
    """A :class:`diagnosis.handover.HandoverMap` as the arrays :func:`switch_window` reads.

    ``(src, gO, gR, gT, tS, tC, tK)``: the pure copies, then per general
    target observer its rows and its terms (source observer, columns, matrix
    padded to ``(n_pad, n_pad)``) in the map's order. None for a map of
    another shape.
    """
    src = getattr(hmap, "src", None)
    general = getattr(hmap, "general", None)
    if src is None or general is None:
        return None
    gO, gR, gT, tS, tC, tK = [], [], [0], [], [], []
    for o, terms in general:
        ro = terms[0][1].shape[0] if terms else 0
        if ro > n_pad:
            return None
        gO.append(o)
        gR.append(ro)
        for s_, K in terms:
            if K.shape[0] != ro or K.shape[1] > n_pad:
                return None
            P = np.zeros((n_pad, n_pad))
            P[:ro, :K.shape[1]] = K
            tS.append(s_)
            tC.append(K.shape[1])
            tK.append(P)
        gT.append(len(tS))
    i64 = np.int64
    return (np.ascontiguousarray(src, dtype=i64), np.array(gO, dtype=i64), np.array(gR, dtype=i64),
            np.array(gT, dtype=i64), np.array(tS, dtype=i64), np.array(tC, dtype=i64),
            np.ascontiguousarray(np.array(tK, dtype=float).reshape(len(tK), n_pad, n_pad)))


def switch_window(Xw: np.ndarray, ww: np.ndarray, h: np.ndarray, j: np.ndarray, oa: np.ndarray,
                  Ta: np.ndarray, bound: float, always: bool, gby: np.ndarray | None, p: int,
                  program: tuple, hp: np.ndarray, tob: np.ndarray, tTb: np.ndarray):
    """The switch test's sums for every target mode of a bank without straddle maps, one call.

    As :func:`window_rows`, then (unless the cost of staying is at or below
    ``bound`` and not ``always``) the prior states (``gby`` ``(N_o, n, m)``
    the observers' ``Gb`` on ``y``, None when zero; ``p`` inputs), their
    hand-over (``program``, :func:`handover_program`) and
    :func:`restart_costs` from every start for each target (``tob``
    ``(B, o)`` its observers of the used outputs, ``tTb`` ``(B, o)`` their
    thresholds). Returns ``(stay, Xh, cost, zlast)``: ``Xh`` ``(L, N_o, n)``
    the handed-over prior states, ``cost``/``zlast`` ``(B, L)``; ``Xh``,
    ``cost`` and ``zlast`` are None when nothing beyond the stay cost was
    computed.
    """
    Xw = np.ascontiguousarray(Xw, dtype=float)
    ww = np.ascontiguousarray(ww, dtype=float)
    L, No, n = Xw.shape
    B = tob.shape[0]
    R = np.empty((L, No))
    prefix = np.empty(L + 1)
    Xp = np.empty((L, No, n))
    Xh = np.empty((L, No, n))
    dl = np.empty((L, No, n))
    cost = np.empty((B, L))
    zlast = np.empty((B, L))
    src, gO, gR, gT, tS, tC, tK = program
    has_gby = gby is not None
    stay = _switch_window(Xw, ww, h, j, oa, Ta, float(bound), bool(always),
                          gby if has_gby else _NO_GBY, has_gby, int(p), src, gO, gR, gT,
                          tS, tC, tK, hp, tob, tTb, R, prefix, Xp, Xh, dl,
                          np.arange(L, dtype=np.int64), cost, zlast)
    if not always and stay <= bound:
        return stay, None, None, None, None
    return stay, Xh, cost, zlast, dl


_NO_GBY = np.zeros((1, 1, 1))


# -- the chunk's normalised rows and guard rows ------------------------------
#: comparison codes of the compiled guards: ``s0 >= s1``, ``s0 > s1``
#: (:func:`guard_program` writes ``<=`` and ``<`` with their sides swapped,
#: the same truth for every pair of floats, NaN included)
_GE, _GT = 0, 1


def _printed(c) -> float:
    """The float a sympy number ``c`` becomes in the lambdified guard
    (:func:`bondgraph.expressions.lambdify_numpy` prints a Float with 15
    significant digits, which Python parses back: not always ``float(c)``)."""
    import sympy
    from sympy.printing.numpy import NumPyPrinter

    if isinstance(c, sympy.Integer):
        return float(int(c))
    if isinstance(c, sympy.Rational):
        return int(c.p) / int(c.q)          # printed as (p/q): Python's true division
    if isinstance(c, sympy.Float):
        return float(NumPyPrinter().doprint(c))
    raise TypeError(c)


def _affine_side(e, index: dict) -> tuple[int, float, float] | None:
    """``(output, coefficient, constant)`` of a guard side ``c y + b`` (output -1:
    a constant), or None when the side is not of that form."""
    import sympy

    if e.is_Number:
        return -1, 0.0, _printed(e)
    terms = e.as_coefficients_dict()
    j, c, b = -1, 0.0, 0.0
    for term, coef in terms.items():
        if not coef.is_Number:
            return None
        if term == 1:
            b = _printed(coef)
        elif isinstance(term, sympy.Symbol) and term in index and j < 0:
            j, c = index[term], _printed(coef)
        else:
            return None             # a product, a power, a second output: numpy path
    if j < 0:
        return None
    return j, c, b


def guard_program(guards, output_names) -> tuple | None:
    """The guards' ``clear + near + exact`` rows as compiled comparisons, or None.

    Each guard must be a single comparison of two sides of the form ``c y + b``
    (one output ``y``, numbers ``c``, ``b``: every bundled automaton) or a
    constant; the sides are evaluated as the lambdified guard evaluates them
    (``c * y + b``: a product, then a sum; a single output term is exact in
    either order), so the rows are bit-identical. Anything else (``And``,
    products of outputs, equalities) returns None: the numpy guards run.
    Cached on the (read-only) guard set per naming.

    ``(gj, gc, gb, op)``: per guard row its two sides (output, -1 for a
    constant; coefficient; constant) and ``op`` :data:`_GE` (``s0 >= s1``) or
    :data:`_GT` (``s0 > s1``). ``s0 <= s1`` is stored as ``s1 >= s0`` and
    ``s0 < s1`` as ``s1 > s0`` (the same truth for every pair of floats, NaN
    included: both false); a constant guard as ``0 >= 0`` (true) or ``0 > 0``
    (false). One comparison form: no dispatch per guard in the compiled rows.
    """
    import sympy

    from bondgraph.model import symbol

    key = tuple(output_names)
    cache = guards.__dict__.setdefault("_rk_programs", {})
    if key in cache:
        return cache[key]
    index = {symbol(n): j for j, n in enumerate(output_names)}
    # (code, sides swapped)
    ops = {sympy.GreaterThan: (_GE, False), sympy.StrictGreaterThan: (_GT, False),
           sympy.LessThan: (_GE, True), sympy.StrictLessThan: (_GT, True)}
    exprs = [f.expr for f in guards.clear + guards.near + guards.exact]
    G = len(exprs)
    gj = np.full((G, 2), -1, dtype=np.int64)
    gc = np.zeros((G, 2))
    gb = np.zeros((G, 2))
    op = np.zeros(G, dtype=np.int64)
    prog: tuple | None = (gj, gc, gb, op)
    for g, e in enumerate(exprs):
        if e is sympy.true or e is sympy.false:
            op[g] = _GE if e is sympy.true else _GT        # 0 >= 0, 0 > 0
            continue
        code = ops.get(type(e))
        sides = ([_affine_side(e.lhs, index), _affine_side(e.rhs, index)]
                 if code is not None else [None])
        if code is None or any(sd is None for sd in sides):
            prog = None
            break
        op[g] = code[0]
        if code[1]:
            sides.reverse()
        for q, sd in enumerate(sides):
            assert sd is not None
            gj[g, q], gc[g, q], gb[g, q] = sd
    cache[key] = prog
    return prog


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _row(r, Y, yo, k, idx, T, a, pred, gj, gc, gb, op, zk, big, yp, ck):  # pragma: no cover
    # row k of to_grid(r) / T into zk (M, m): every mode's with a < 0, else
    # mode a's only (the others: _zrest); big = |to_grid(r)[k]| > |T|, which
    # is |zk| > 1 bit for bit (the quotient is correctly rounded and monotone,
    # and a quotient above 1 is at least 1 + ulp(T)/T > 1 + 2^-53: it never
    # rounds to 1; NaN, inf and zero operands alike); the guards' row on
    # predicted_outputs(Y[:, yo:], to_grid(r), slots, a) into ck (G,) (yp:
    # scratch (m,)), guard_program's comparisons (GE or GT, no dispatch)
    M, m = idx.shape
    for i in range(M):
        for j in range(m):
            o = idx[i, j]
            if o < 0:
                zk[i, j] = np.nan
                big[i, j] = False
            elif a < 0 or i == a:
                z = r[k, o] / T[i, j]
                zk[i, j] = z
                big[i, j] = abs(z) > 1.0
            else:
                big[i, j] = abs(r[k, o]) > abs(T[i, j])
    for j in range(m):
        v = Y[k, yo + j]
        if a >= 0 and pred[j]:
            o = idx[a, j]
            if o >= 0:
                x = r[k, o]
                if np.isfinite(x):
                    v = v - x
        yp[j] = v
    for g in range(op.shape[0]):
        j0 = gj[g, 0]
        s0 = gc[g, 0] * yp[j0] + gb[g, 0] if j0 >= 0 else gb[g, 0]
        j1 = gj[g, 1]
        s1 = gc[g, 1] * yp[j1] + gb[g, 1] if j1 >= 0 else gb[g, 1]
        ck[g] = (s0 > s1) | ((op[g] == _GE) & (s0 == s1))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _zrest(r, k, idx, T, a, zk):  # pragma: no cover
    # the rows of zk that _row leaves out (every mode but a, when a >= 0)
    if a < 0:
        return
    M, m = idx.shape
    for i in range(M):
        if i == a:
            continue
        for j in range(m):
            o = idx[i, j]
            if o >= 0:
                zk[i, j] = r[k, o] / T[i, j]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _chunk_rows(r, Y, idx, T, a, pred, gj, gc, gb, op, z, clear):  # pragma: no cover
    # z = to_grid(r) / T; the guards' rows on predicted_outputs(Y, to_grid(r), slots, a)
    yp = np.empty(idx.shape[1])
    big = np.empty(idx.shape, dtype=np.bool_)
    for k in range(r.shape[0]):
        _row(r, Y, 0, k, idx, T, a, pred, gj, gc, gb, op, z[k], big, yp, clear[k])
        _zrest(r, k, idx, T, a, z[k])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _guards_any(Y, yo, gj, gc, gb, op, sel):  # pragma: no cover
    # any guard row sel[q] (of clear + near + exact) true at some row of the
    # measured outputs Y[:, yo:], each evaluated as _row evaluates it
    for k in range(Y.shape[0]):
        for q in range(sel.shape[0]):
            g = sel[q]
            j0 = gj[g, 0]
            s0 = gc[g, 0] * Y[k, yo + j0] + gb[g, 0] if j0 >= 0 else gb[g, 0]
            j1 = gj[g, 1]
            s1 = gc[g, 1] * Y[k, yo + j1] + gb[g, 1] if j1 >= 0 else gb[g, 1]
            if s0 > s1 or (op[g] == _GE and s0 == s1):
                return True
    return False


def guards_hold(core, Y: np.ndarray, rows) -> bool | None:
    """Whether any of the guard rows ``rows`` (indices into the guards'
    ``clear + near + exact``) holds at some row of the measured outputs ``Y``
    ``(L, m)``, compiled (the lambdified guards' numbers, :func:`guard_program`);
    None when the guards are not compiled comparisons."""
    st = _chunk_state(core)
    if st is None:
        return None
    gj, gc, gb, op = st[0]
    return bool(_guards_any(np.ascontiguousarray(Y, dtype=float), 0, gj, gc, gb, op,
                            np.asarray(rows, dtype=np.int64)))


def _chunk_state(core):
    """``((gj, gc, gb, op), idx, T, slots)`` of :func:`chunk_rows` (cached on ``core``), or None."""
    st = core.__dict__.get("_rk_chunk", False)
    if st is False:
        bank = core.bank
        if core.n_tr:
            prog = guard_program(core.guards, bank.output_names)
        else:
            prog = (np.zeros((0, 2), np.int64), np.zeros((0, 2)), np.zeros((0, 2)),
                    np.zeros(0, np.int64))
        if prog is not None and not all(len(a) == 3 * core.n_tr for a in prog):
            # the compiled rules loop over 3 n_tr rows unchecked (numba does not
            # check bounds): a program of another size would read past its arrays
            raise RuntimeError(f"guard program has {len(prog[0])} rows for "
                               f"{core.n_tr} transitions (3 per transition expected)")
        st = core._rk_chunk = (None if prog is None else
                               (prog, np.ascontiguousarray(bank.index, dtype=np.int64),
                                np.ascontiguousarray(core.T, dtype=float),
                                np.ascontiguousarray(core._pred_slots, dtype=np.bool_)))
    return st


def fused_rows(core) -> bool:
    """Whether :func:`fast_forward` can compute the rows itself (``raw=``, ``Y=``):
    the guards are compiled comparisons (:func:`guard_program`)."""
    return _chunk_state(core) is not None


def chunk_rows(core, r: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """``(z, clear)`` of a chunk, compiled: the normalised residuals
    ``bank.to_grid(r) / T`` ``(L, M, m)`` and the guard rows
    ``core.guard_rows(core.guard_outputs(Y, bank.to_grid(r)))`` ``(L, 3 n_tr)``
    (raw residuals ``r`` ``(L, N_o)``, measured outputs ``Y`` ``(L, m)``).
    None when a guard is not a compiled comparison (:func:`guard_program`).
    """
    st = _chunk_state(core)
    if st is None:
        return None
    (gj, gc, gb, op), idx, T, slots = st
    L = r.shape[0]
    a = -1 if core.a is None else int(core.a)
    z = np.empty((L,) + idx.shape)
    clear = np.empty((L, op.shape[0]), dtype=np.bool_)
    _chunk_rows(np.ascontiguousarray(r, dtype=float), np.ascontiguousarray(Y, dtype=float),
                idx, T, a, slots[max(a, 0)], gj, gc, gb, op, z, clear)
    return z, clear
