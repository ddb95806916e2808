"""The offline rewind driver's common path as one compiled loop (numba).

:func:`diagnosis.offline.run_rewind` filters a record chunk by chunk, applies
the per-sample rules up to the next decision row
(:func:`diagnosis.rewind_kernels.fast_forward`) and, at a row where only the
trigger's switch test is left (:meth:`RewindCore.decide_test`), runs the test,
accepts or rejects the best hypothesis, hands the observers over, checks the
automaton and starts the next chunk from the new states. Each of those steps
is a Python call; on a record with hundreds of switches they cost more than
the compiled passes themselves. :func:`drive` runs that whole loop in one
compiled call: the chunks' recursion (the same function and chunk schedule as
the driver's, so the same residuals to the bit), the compiled rules, the
switch test's sums (:func:`diagnosis.rewind_kernels.switch_window`),
:meth:`SwitchTest.better`, the restart (:func:`restarted_state`), the
hand-over, the automaton check (:func:`guards_hold`), the mode's entry and
the guards' counters, in the order of the Python code.

It returns to Python at a row the Python rules must decide (a fresh alarm, a
missed switch, the veto's lift is decided in the rules; anything but the
switch test: :meth:`RewindCore.decide` runs there and the driver finishes
that chunk as before), and at the record's end; the switches and discrete
faults it found are handed back as rows of integers and recorded in order.

It runs only where every step has a compiled twin with the same numbers
(:func:`eligible`): no contradiction, parity, windowed or carried test (the
noise-free method), no missing sample, a finite record, a bank without
straddle maps whose hand-overs are pure copies, guards that are compiled
comparisons. Anything else runs the Python driver (the reference for
:func:`drive` in ``tests/test_rewind_loop.py``).
"""
from __future__ import annotations

import functools
from typing import Any

import numba
import numpy as np

from . import rewind_kernels as rk
from .result import DiscreteFault, Switch
from .rewind_kernels import (_guards_any, _recursion_states, _restarted_state, _rules,
                             _step, _switch_window)

__all__ = ["eligible", "Loop"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _rec(Phi, Ga, Gb, h, jv, cols, ncol, P, A, B, Hd, Jd, x0, w, r, xs):  # pragma: no cover
    # the chunk's recursion with states (run_states' loop kernel)
    _recursion_states(Phi, Ga, Gb, h, jv, cols, ncol, x0, w, r, xs)


@numba.njit(cache=True, nogil=True)
def _copy_states(dst, src):  # pragma: no cover
    # dst[...] = src, (N_o, n) states, element by element: a slice assignment
    # from an array compiles numba's shape-mismatch message (string
    # formatting), several seconds of the loop's first compile
    for o in range(src.shape[0]):
        for i in range(src.shape[1]):
            dst[o, i] = src[o, i]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _switch_accept(kk, kw, a, pra, prb, nsw, nf, last_reset, Xw, w, Yall, yo, p, h, j,
                   jn, oaj_all, taj_all, bound_all, gby, has_gby, src_all, gO, gR, gT, tS, tC,
                   tK, hp, nb_all, tb_all, tobf, ttbf, toff, R, prefix, Xp, Xh, dl, starts_ar,
                   costf, zlastf, lite_out, gain, evidence, strong, Xn, Xo, pw, obs_all,
                   nobs_all, has_guards, allow_idx, allow_n, veto, sw, fl, gj, gc, gb, op, nt,
                   pmem, hrun, ema, runs, ck, fa_all, W):  # pragma: no cover
    """RewindCore.decide_test's switch test at row ``kk`` (window ``kw .. kk``,
    states ``Xw``) and, for an accepted hypothesis, ``_accept``, the automaton
    check, ``_enter`` and the guards' counters of the mode entered.

    Shared by :func:`_drive` and the loop generated for a bank (compiled once).
    Returns ``(new, a, pra, prb, nsw, nf, last_reset)``; ``Xo`` holds the
    handed-over states when ``new``.
    """
    new = kk < 0                    # (False, not a literal: one compile of the callees)
    nj = jn[a]
    Lw = kk - kw + 1
    n_gn = 0
    for b in range(lite_out.shape[0] - 1):
        if lite_out[1 + b] >= 0:
            n_gn += 1
    always = n_gn > 0
    nb = nb_all[a]
    o0 = toff[a]
    cost = costf[:nb * Lw].reshape((nb, Lw))
    zlast = zlastf[:nb * Lw].reshape((nb, Lw))
    stay = _switch_window(Xw, w[kw:kk + 1], h, j, oaj_all[a, :nj], taj_all[a, :nj],
                          bound_all[a], always, gby, has_gby, p, src_all[a], gO, gR,
                          gT, tS, tC, tK, hp, tobf[o0:o0 + nb * nj].reshape((nb, nj)),
                          ttbf[o0:o0 + nb * nj].reshape((nb, nj)), R[:Lw], prefix[:Lw + 1],
                          Xp[:Lw], Xh[:Lw], dl[:Lw], starts_ar[:Lw], cost, zlast)
    if not (always or not stay <= bound_all[a]):
        return new, a, pra, prb, nsw, nf, last_reset
    # SwitchTest.better over the targets, in their order
    bc = 0.0
    bb = -1
    bs = -1
    bw = False
    for i in range(nb):
        b = tb_all[a, i]
        sm = 0
        mv = cost[i, 0]
        if mv == mv:
            for q in range(1, Lw):
                v = cost[i, q]
                if not v == v:
                    sm = q
                    break
                if v < mv:
                    mv = v
                    sm = q
        gv = stay - cost[i, sm]
        fast = cost[i, sm] < gain * stay and gv > evidence
        strong_ = fast or gv > strong
        gn = lite_out[1 + b]
        if not strong_ and gn >= 0:
            sc = gn - kw
            if 0 <= sc < Lw:
                sm = sc
                gv = stay - cost[i, sm]
        prior = gn >= 0 and gv > -evidence
        if ((strong_ or prior) and zlast[i, sm] <= 1.0
                and (bb < 0 or cost[i, sm] < bc)):
            bc, bb, bs, bw = cost[i, sm], b, sm, not strong_
    if bb < 0:
        return new, a, pra, prb, nsw, nf, last_reset
    new = kk >= 0
    b = bb
    # SwitchTest: the restarted states at the window's end
    _copy_states(Xn, Xw[Lw - 1])
    _restarted_state(Xn, pw, obs_all[a, b, :nobs_all[a, b]], Lw - 1 - bs, dl[bs])
    # RewindCore._accept
    revert = has_guards and pra == b and prb == a
    if revert:
        for q in range(allow_n[b, a]):
            veto[allow_idx[b, a, q]] = True
    if bw:
        pra, prb = a, b
    else:
        pra, prb = -2, -2
    for o in range(Xn.shape[0]):         # the hand-over: pure copies
        so = src_all[b, o]
        for i in range(Xn.shape[1]):
            Xo[o, i] = Xn[so, i]
    sw[nsw, 0], sw[nsw, 1], sw[nsw, 2], sw[nsw, 3], sw[nsw, 4] = (
        kk, kw + bs, a, b, 1 if bw else 0)
    nsw += 1
    if has_guards and not revert:
        # RewindCore._check_automaton
        if allow_n[a, b] == 0:
            fl[nf, 0], fl[nf, 1], fl[nf, 2], fl[nf, 3] = kk, 1, a, b
            nf += 1
        else:
            sel = allow_idx[a, b, :allow_n[a, b]] + nt
            if not _guards_any(Yall[kw:kk + 1], yo, gj, gc, gb, op, sel):
                fl[nf, 0], fl[nf, 1], fl[nf, 2], fl[nf, 3] = kk, 2, a, b
                nf += 1
    # RewindCore._enter
    a = b
    for f in range(pmem.shape[0]):
        pmem[f] = False
        hrun[f] = 0
        ema[f] = 0.0
    for n in range(nt):
        runs[n] = 0
    last_reset = kk + 1
    # decide_test: the guards' counters of the mode entered
    for n in range(nt):
        runs[n] = 1 if (ck[n] and fa_all[a, n]) else 0
        if runs[n] == W and fa_all[a, n]:
            fl[nf, 0], fl[nf, 1], fl[nf, 2], fl[nf, 3] = kk, 3, n, 0
            nf += 1
    return new, a, pra, prb, nsw, nf, last_reset


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _drive(N, w, p, Yall, yo, r_all, alarms, est,
           Phi, Ga, Gb, h, jv, cols, ncol, D0, D1, D2, D3, D4, padded,
           ist, seg_len, st_k, st_x, xs, xwin, rwin,
           cnt, pmem, hrun, ema, eruns, runs, veto, latched,
           healthy, reads, readers, dos, others, ages,
           H, nt, P, trigger, al, omal, every, hold, Pper, W, dwell, margin, chunk, first_min,
           idx, T, slots, gj, gc, gb, op, etgt, fa_all, oa_all, use_all, bound_all,
           jn, oaj_all, taj_all, nb_all, tb_all, tobf, ttbf, toff,
           src_all, gO, gR, gT, tS, tC, tK, gby, has_gby, hp, pw, obs_all, nobs_all,
           allow_idx, allow_n, has_guards, gain, evidence, strong, est_ok,
           zk, ck, lite_out, R, prefix, Xp, Xh, dl, starts_ar, costf, zlastf, Xn, Xo,
           sw, fl, no_zw, no_pf, no_f, cb, hcb, ns, cD, cmin, czero, cnear, cnlast,
           sig, votes):  # pragma: no cover
    """run_rewind's chunk loop from chunk start ``ist[0]``; see :func:`drive`.

    ``ist``: k, seg, k_reset, a, last_reset, prior edge (a, b; -2 none),
    number of starts, switches and faults found, the bail-out row (-1: none)
    and its chunk's end, the window cache's start and end.

    Only what the bank's generated code changes is here (the recursion
    ``_rec``, the rules ``_rules``); the rest is in shared helpers
    (:func:`_switch_accept`), compiled once for this
    function and the loop generated for a bank (:func:`_loop_source`).
    """
    # flags and a zero that are not literals: the callees compile once, for
    # the argument types the Python driver passes them too
    on = ist.shape[0] > 0
    off = not on
    zero = ist.shape[0] - ist.shape[0]
    k = ist[0]
    seg = ist[1]
    k_reset = ist[2]
    a = ist[3]
    last_reset = ist[4]
    pra = ist[5]
    prb = ist[6]
    n_st = ist[7]
    nsw = ist[8]
    nf = ist[9]
    wc0 = ist[12]
    wc1 = ist[13]
    ist[10] = -1
    while k < N:
        # -- the chunk (run_rewind: short after a reset, doubling) ----------------
        if seg == 0:
            first = max(first_min, seg_len[a] + 128)
        else:
            first = first_min
        span = chunk if seg > 30 else min(chunk, first << seg)
        e_chunk = min(N, k + span)
        seg += 1
        si = -1
        for q in range(n_st):
            if st_k[q] == k:
                si = q
        if si < 0:
            ist[10] = -2            # (no start at the chunk: cannot happen)
            return
        L = e_chunk - k
        if padded:
            xs[:L] = 0.0
            _copy_states(xs[0], st_x[si])
        _rec(Phi, Ga, Gb, h, jv, cols, ncol, D0, D1, D2, D3, D4, st_x[si], w[k:e_chunk],
             r_all[k:e_chunk], xs[:L])
        nxt = e_chunk
        reset = off                 # a switch ended the chunk (its start is set)
        e_v = a if est_ok else -1
        s = 0
        while s < L:
            k0 = k + s
            e = _rules(k0, no_zw, no_pf, no_zw, off, no_pf, off, r_all, alarms[k0:e_chunk],
                       on, r_all[k0:e_chunk], Yall[k0:e_chunk], yo, idx, T, slots[a], gj, gc, gb,
                       op, zk, ck, cnt, pmem, hrun, ema, eruns, runs, latched, healthy, reads,
                       readers, dos, others, a, P, trigger, al, omal, ages, H, nt, fa_all[a],
                       veto, every, hold, Pper, last_reset, W, on, dwell, bound_all[a],
                       oa_all[a], T[a], use_all[a], margin, cb, no_f, hcb, ns, cD, cmin, czero,
                       cnear, cnlast, zero, on, etgt, lite_out, on, sig[k0:e_chunk],
                       votes[k0:e_chunk])
            for q in range(k0, k0 + e):
                est[q] = e_v
            if e == L - s:
                break
            kk = k0 + e
            if lite_out[0] == 0:
                # a row the Python rules decide (RewindCore.decide): hand back
                ist[0], ist[1], ist[2], ist[3], ist[4] = k, seg, k_reset, a, last_reset
                ist[5], ist[6], ist[7], ist[8], ist[9] = pra, prb, n_st, nsw, nf
                ist[10], ist[11], ist[12], ist[13] = kk - k, e_chunk, wc0, wc1
                return
            # -- RewindCore.decide_test: the switch test (_hypothesis) ---------------
            new = off
            ab = a
            kw = max(kk - H, last_reset)
            if kk - kw >= dwell and jn[a] > 0:
                # the window's states (run_rewind's window(): from the latest start)
                sq = -1
                for q in range(n_st):
                    if st_k[q] <= kw:
                        sq = q
                s0 = st_k[sq]
                if s0 == k:
                    Xw = xs[kw - k:kk - k + 1]
                else:
                    if not (wc0 == s0 and wc1 > kk):
                        end = min(N, max(kk + 1, s0 + 1024) + 2048)
                        if padded:
                            xwin[:end - s0] = 0.0
                            _copy_states(xwin[0], st_x[sq])
                        _rec(Phi, Ga, Gb, h, jv, cols, ncol, D0, D1, D2, D3, D4, st_x[sq],
                             w[s0:end], rwin[:end - s0], xwin[:end - s0])
                        wc0 = s0
                        wc1 = end
                    Xw = xwin[kw - s0:kk - s0 + 1]
                new, a, pra, prb, nsw, nf, last_reset = _switch_accept(
                    kk, kw, a, pra, prb, nsw, nf, last_reset, Xw, w, Yall, yo, p, D3, D4,
                    jn, oaj_all, taj_all, bound_all, gby, has_gby, src_all, gO, gR, gT, tS, tC,
                    tK, hp, nb_all, tb_all, tobf, ttbf, toff, R, prefix, Xp, Xh, dl, starts_ar,
                    costf, zlastf, lite_out, gain, evidence, strong, Xn, Xo, pw, obs_all,
                    nobs_all, has_guards, allow_idx, allow_n, veto, sw, fl, gj, gc, gb, op, nt,
                    pmem, hrun, ema, runs, ck, fa_all, W)
            est[kk] = a if est_ok else -1
            if new:
                reset = on
                e_v = a if est_ok else -1
                nxt = kk + 1
                seg_len[ab] = nxt - k_reset
                k_reset = nxt
                seg = 0
                if nxt < N:
                    while n_st > 0 and st_k[n_st - 1] >= nxt:
                        n_st -= 1
                    st_k[n_st] = nxt
                    _step(Phi, Ga, Gb, cols, ncol, Xo, w[kk], w[nxt], st_x[n_st])
                    n_st += 1
                    wc0 = -1
                    wc1 = -1
                break
            s = e + s + 1
        # (this chunk's rows up to nxt, final, have their signatures and the
        # paper's votes: written by the rules as they read each row)
        if not reset and e_chunk < N:
            # (as run_rewind: the chunk's last state steps into the next chunk,
            # not after a switch on its last row: that start holds the hand-over)
            st_k[n_st] = e_chunk
            _step(Phi, Ga, Gb, cols, ncol, xs[L - 1], w[e_chunk - 1], w[e_chunk], st_x[n_st])
            n_st += 1
        # a window reaches back H samples at most: older starts are dead
        last_old = -1
        for q in range(n_st):
            if st_k[q] <= nxt - H:
                last_old = q
        if last_old > 0:
            for q in range(last_old, n_st):
                st_k[q - last_old] = st_k[q]
                _copy_states(st_x[q - last_old], st_x[q])
            n_st -= last_old
        k = nxt
    ist[0], ist[1], ist[2], ist[3], ist[4] = k, seg, k_reset, a, last_reset
    ist[5], ist[6], ist[7], ist[8], ist[9] = pra, prb, n_st, nsw, nf
    ist[12], ist[13] = wc0, wc1


_LOOP_HEAD = '''# Generated by diagnosis.rewind_loop (the chunk loop for one bank); safe to delete.
# helpers {digest}
import numba
import numpy as np

from diagnosis.rewind_kernels import _step
from {loop} import _copy_states, _switch_accept
from {rules} import _rules
from {states} import recursion


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _rec(Phi, Ga, Gb, h, jv, cols, ncol, P, A, B, Hd, Jd, x0, w, r, xs):
    # the chunk's recursion with states (run_states' generated kernel)
    recursion(P, A, B, Hd, Jd, x0, w, r, xs)


'''


def _loop_source(rules: str, states: str) -> str | None:
    """:func:`_drive` for one bank: its own source calling the rules and the
    recursion generated for the bank (the modules ``rules`` and ``states``, of
    :func:`diagnosis.rewind_kernels._generated_rules` and ``_generated``: the
    functions the Python driver runs on such a bank, so the same numbers and
    the same compiled code) and the shared helpers of this module and
    :mod:`diagnosis.rewind_kernels` (compiled once, not copied). The source
    names the helpers' digest, so that numba's cache of the module (which
    holds their machine code) is not used after they change. None when a
    source is not available."""
    import hashlib
    import inspect
    import sys
    import textwrap

    try:
        drive_src = textwrap.dedent(inspect.getsource(_drive.py_func))
        digest = hashlib.sha256("\n".join(
            inspect.getsource(m) for m in (rk, sys.modules[__name__])).encode()).hexdigest()
    except (OSError, TypeError):
        return None
    head = _LOOP_HEAD.format(digest=digest[:20], loop=__name__, rules=rules, states=states)
    return head + drive_src


@functools.lru_cache(maxsize=16)
def _generated_drive(M: int, m: int, nt: int, orders, used):
    """The compiled :func:`_drive` for one bank (:func:`_loop_source`), or None."""
    from bondgraph.compiled import import_generated

    rules = rk._generated_rules(M, m, nt)
    rec = rk._generated(orders, used)
    if rules is None or rec is None:
        return None
    src = _loop_source(rules.py_func.__module__, rec.py_func.__module__)
    mod = None if src is None else import_generated("_hybond_rewind_loop", src)
    return None if mod is None else mod._drive


def eligible(core, missing, finite: bool) -> bool:
    """Whether :class:`Loop` can run the record: every step of the Python
    driver on it has a compiled twin with the same numbers (see the module's
    docstring)."""
    if (core.reference or core.hc is not None or core.carried is not None
            or core.parity is not None or core.Nw or core.evidence is not None):
        return False
    if missing is not None or not finite or core.switch_test.straddle is not None:
        return False
    if not rk.fused_rows(core):
        return False
    bank, B = core.bank, core.blocks
    for a in range(core.M):
        bank.handover(np.zeros((1, B.n_blocks, B.n)), a)         # builds the map
        prog = rk.handover_program(getattr(bank, "_handover", {}).get(a), B.n)
        if prog is None or prog[1].size:
            return False            # a hand-over that is not pure copies: numpy's products
    return True


class LoopUnavailable(RuntimeError):
    """The compiled loop cannot run this record here (the caller runs the Python driver)."""


class Loop:
    """:func:`_drive` over one record of :func:`diagnosis.offline.run_rewind`.

    Made once per record (:func:`eligible` true); :meth:`run` continues the
    Python driver's chunk loop from a chunk start. It writes the record's
    residual rows ``r_all``, ``alarms``, ``est`` as the driver does, and the
    signatures ``sig`` ``(N, M, m)`` and votes ``votes`` ``(N, m)`` of the
    chunks it finishes (the driver computes those of the others).
    """

    def __init__(self, core, w, r_all, alarms, est, sig, votes, generated: bool):
        self.core = core
        self.sig, self.votes = sig, votes
        B = core.blocks
        self.N = w.shape[0]
        self.w = np.ascontiguousarray(w, dtype=float)
        # the rules read the measured outputs in w, after its p inputs (no copy)
        self.Y, self.yo = self.w, int(core.p)
        self.r_all, self.alarms, self.est = r_all, alarms, est
        self.compact = rk._compacted(B)
        self.dense = rk._dense(B)
        drive = None
        padded = False
        if generated:
            from .kernels import GENERATE_UP_TO, _structure

            orders, used = _structure(B)
            live = sum(k * (k + 2 * len(us) + 1) + len(us) for k, us in zip(orders, used))
            if live <= GENERATE_UP_TO:
                # as run_states(generated=True): the generated recursion
                drive = _generated_drive(core.M, core.m, int(core.n_tr), orders, used)
                if drive is None:
                    # (a read-only kernel directory, no source to generate from): the
                    # Python driver runs the record, as it does without this module
                    raise LoopUnavailable("the generated loop is not available")
                padded = any(k < B.n for k in orders)
        self.drive: Any = drive or _drive
        self.padded = padded
        H, No, n = core.H, B.n_blocks, B.n
        from .offline import CHUNK, FIRST

        self.chunk, self.first = CHUNK, FIRST
        self.xs = np.empty((CHUNK, No, n))
        cap = H + 2 * CHUNK + 4096
        self.xwin = np.empty((cap, No, n))
        self.rwin = np.empty((cap, No))
        self.st_k = np.zeros(H + 8, dtype=np.int64)
        self.st_x = np.zeros((H + 8, No, n))
        ncap = self.N // max(1, core.dwell) + 2
        self.sw = np.zeros((ncap, 5), dtype=np.int64)
        self.fl = np.zeros((ncap * (core.n_tr + 1), 4), dtype=np.int64)
        M, m = core.M, core.m
        self.zk = np.empty((M, m))
        self.ck = np.empty(3 * core.n_tr, dtype=np.bool_)
        self.lite = np.zeros(M + 1, dtype=np.int64)
        L = H + 1
        self.R = np.empty((L, No))
        self.prefix = np.empty(L + 1)
        self.Xp = np.empty((L, No, n))
        self.Xh = np.empty((L, No, n))
        self.dl = np.empty((L, No, n))
        self.starts_ar = np.arange(L, dtype=np.int64)
        self.costf = np.empty(M * L)          # (each window's (targets, L) rows, C order)
        self.zlastf = np.empty(M * L)
        self.Xn = np.empty((No, n))
        self.Xo = np.empty((No, n))
        st = core.switch_test
        self.hp = st._hp()
        self.pw = st._powers()
        prog: list = [rk.handover_program(core.bank._handover[a], n) for a in range(M)]
        self.src = np.ascontiguousarray(np.array([p_[0] for p_ in prog], dtype=np.int64))
        self.gen0 = prog[0][1:]          # (empty general rows: pure copies)
        nt = core.n_tr
        self.etgt = rk._edge_targets(core) if nt else np.zeros(0, dtype=np.int64)
        allow_idx = np.zeros((M, M, max(nt, 1)), dtype=np.int64)
        allow_n = np.zeros((M, M), dtype=np.int64)
        fa = np.zeros((M, nt), dtype=np.bool_)
        if nt:
            for a in range(M):
                fa[a, core._guards.from_mode(a)] = True
                for b in range(M):
                    al = core._guards.allowed(a, b)
                    allow_n[a, b] = len(al)
                    allow_idx[a, b, :len(al)] = al
        self.fa, self.allow_idx, self.allow_n = fa, allow_idx, allow_n
        self.obs = np.zeros((M, M, m), dtype=np.int64)
        self.nobs = np.zeros((M, M), dtype=np.int64)
        for a in range(M):
            for b in range(M):
                ob = np.asarray(st._shared_obs(a, b), dtype=np.int64)
                self.obs[a, b, :ob.size] = ob
                self.nobs[a, b] = ob.size
        self._per_latched: dict = {}

    def _constants(self, core):
        """What the loop reads that changes with the latched sensors (None: not compiled)."""
        key = core.latched.tobytes()
        c = self._per_latched.get(key, False)
        if c is not False:
            return c
        M, m = core.M, core.m
        bank, st = core.bank, core.switch_test
        healthy = np.ascontiguousarray(core.usable())
        idx = np.asarray(bank.index, dtype=np.int64)
        oa_all = np.ascontiguousarray(np.maximum(idx, 0))
        use_all = np.ascontiguousarray(healthy & (idx >= 0))
        bound_all = np.array([float(st.bound(a, gate=True)) for a in range(M)])
        jn = np.zeros(M, dtype=np.int64)
        oaj = np.zeros((M, m), dtype=np.int64)
        taj = np.ones((M, m))
        nb = np.zeros(M, dtype=np.int64)
        tb = np.zeros((M, M), dtype=np.int64)
        # each mode's (targets, used outputs) blocks, flat (C-contiguous when
        # reshaped in the loop: the Python driver's argument types)
        tob: list = []
        ttb: list = []
        toff = np.zeros(M, dtype=np.int64)
        gby = None
        ok = True
        for a in range(M):
            ja = np.flatnonzero(use_all[a])
            jn[a] = ja.size
            if not ja.size:
                continue
            targets, oa_j, Ta, _, _ = st._targets(a, ja)
            one = st._one_call(rk, a, ja)
            if one is None:
                ok = False
                break
            t_ob, t_Tb, _, gby = one
            oaj[a, :ja.size], taj[a, :ja.size] = oa_j, Ta
            nb[a] = len(targets)
            for i, (b, _, _) in enumerate(targets):
                tb[a, i] = b
            toff[a] = sum(x.size for x in tob)
            tob.append(np.asarray(t_ob, dtype=np.int64).ravel())
            ttb.append(np.asarray(t_Tb, dtype=float).ravel())
        if ok:
            c = {"healthy": healthy, "others": np.ascontiguousarray(core._others() > 0),
                 "oa": oa_all, "use": use_all, "bound": bound_all, "jn": jn, "oaj": oaj,
                 "taj": taj, "nb": nb, "tb": tb,
                 "tobf": np.concatenate([np.zeros(0, np.int64)] + tob),
                 "ttbf": np.concatenate([np.zeros(0)] + ttb), "toff": toff,
                 "gby": gby, "est_ok": not sum(core.latched.tolist()) > m / 2}
        else:
            c = None
        self._per_latched[key] = c
        return c

    def run(self, t, k: int, seg: int, k_reset: int, seg_len: dict, starts: dict):
        """The driver's chunk loop from chunk start ``k`` (``core.a`` known).

        Returns None when the loop cannot run here (the Python driver goes on),
        else ``(k, seg, k_reset, bail)`` with ``seg_len`` and ``starts``
        updated in place, the core's state, switches and faults too; ``bail``
        is None at the record's end, else ``(s, e_chunk, xs)``: the chunk
        ``k .. e_chunk - 1`` (states ``xs``) was filtered and its rules
        applied up to row ``k + s``, which :meth:`RewindCore.decide` decides
        (its rows in ``self.zk``, ``self.ck``).
        """
        core = self.core
        c = self._constants(core)
        if c is None or core.a is None:
            return None
        M, nt = core.M, core.n_tr
        o = core.opts
        sk = sorted(starts)
        n_st = len(sk)
        if n_st > self.st_k.shape[0]:
            return None
        self.st_k[:n_st] = sk
        for q, s_ in enumerate(sk):
            self.st_x[q] = starts[s_]
        pe = core.prior_edge
        pra, prb = (-2, -2) if pe is None else (-1 if pe[0] is None else int(pe[0]), int(pe[1]))
        ist = np.array([k, seg, k_reset, int(core.a), int(core.last_reset), pra, prb, n_st, 0, 0,
                        -1, 0, -1, -1], dtype=np.int64)
        seg_arr = np.array([int(seg_len.get(i, 0)) for i in range(M)], dtype=np.int64)
        cnt = np.ascontiguousarray(core.cnt, dtype=np.int64)
        pmem = np.ascontiguousarray(core.pmem, dtype=np.bool_).copy()
        hrun = np.ascontiguousarray(core.hrun, dtype=np.int64).copy()
        ema = np.ascontiguousarray(core.ema, dtype=float).copy()
        eruns = np.ascontiguousarray(core.eruns, dtype=np.int64).copy()
        runs = np.ascontiguousarray(core.runs, dtype=np.int64).copy()
        veto = np.ascontiguousarray(core.veto, dtype=np.bool_).copy()
        cnt = cnt.copy()
        Phi, Ga, Gb, h, jv, cols, ncol = self.compact
        s_ = rk._statics(core)
        (gj, gc, gb, op), idx, T, slots = rk._chunk_state(core)
        gO, gR, gT, tS, tC, tK = self.gen0
        gby = c["gby"]
        no = rk._NO_F
        self.drive(self.N, self.w, core.p, self.Y, self.yo, self.r_all, self.alarms, self.est,
                   Phi, Ga, Gb, h, jv, cols, ncol, *self.dense, self.padded,
                   ist, seg_arr, self.st_k, self.st_x, self.xs, self.xwin, self.rwin,
                   cnt, pmem, hrun, ema, eruns, runs, veto,
                   np.ascontiguousarray(core.latched, dtype=np.bool_),
                   c["healthy"], s_["reads"], s_["readers"], s_["dos"], c["others"], s_["ages"],
                   int(core.H), int(nt), int(o.persistence), float(o.trigger),
                   float(o.smoothing), float(1.0 - o.smoothing), rk.GUARD_TEST_EVERY,
                   rk.GUARD_HOLD, int(core.P), int(core.W), int(core.dwell), 1e-6,
                   self.chunk, self.first,
                   idx, T, slots, gj, gc, gb, op, self.etgt, self.fa, c["oa"], c["use"],
                   c["bound"], c["jn"], c["oaj"], c["taj"], c["nb"], c["tb"], c["tobf"],
                   c["ttbf"], c["toff"],
                   self.src, gO, gR, gT, tS, tC, tK,
                   rk._NO_GBY if gby is None else gby, gby is not None, self.hp, self.pw,
                   self.obs, self.nobs, self.allow_idx, self.allow_n, core.guards is not None,
                   float(o.gain), float(o.evidence), float(o.strong_evidence), c["est_ok"],
                   self.zk, self.ck, self.lite, self.R, self.prefix, self.Xp, self.Xh, self.dl,
                   self.starts_ar, self.costf, self.zlastf, self.Xn, self.Xo,
                   self.sw, self.fl, rk._NO_ZW, rk._NO_PF, no, np.zeros(0, np.int64), np.zeros(0),
                   np.zeros((0, nt), np.bool_), core.cD, core.cmin, core.czero, core.cnear,
                   core.cnlast, self.sig, self.votes)
        k, seg, k_reset, a, last_reset, pra, prb, n_st, nsw, nf, bs, be = ist[:12].tolist()
        if bs == -2:
            raise RuntimeError("rewind_loop: no segment start at a chunk")
        # the core's state as the Python driver leaves it
        core.cnt, core.pmem, core.hrun, core.ema = cnt, pmem, hrun, ema
        core.eruns, core.runs, core.veto = eruns, runs, veto
        core.prior_edge = None if pra == -2 else (pra, prb)
        self._record(core, t, nsw, nf)
        if nsw:
            core.a = a
            core.last_reset = last_reset
            core._contra_reset(last_reset)
        for i in range(M):
            if seg_arr[i] or i in seg_len:
                seg_len[i] = int(seg_arr[i])
        starts.clear()
        for q in range(n_st):
            starts[int(self.st_k[q])] = self.st_x[q].copy()
        if bs < 0:
            return k, seg, k_reset, None
        return k, seg, k_reset, (bs, be, self.xs[:be - k].copy())

    def _record(self, core, t, nsw: int, nf: int) -> None:
        """The switches and discrete faults the loop found, as the Python methods record them."""
        bank = core.bank
        names = bank.mode_names
        for kk, s, a, b, pr in self.sw[:nsw].tolist():
            core.switches.append(Switch(float(t[kk]), float(t[s]) - 0.0, names[a], names[b],
                                        bool(pr)))
        g = core.guards
        for kk, code, x, y in self.fl[:nf].tolist():
            if code == 1:
                msg = (f"residuals show a switch {names[x]} -> {names[y]} that the automaton "
                       f"does not have")
                core.faults.append(DiscreteFault(float(t[kk]), "unexpected-switch", msg))
            elif code == 2:
                texts = " or ".join(f"'{g.texts[n]}'" for n in g.allowed(x, y))
                msg = (f"residuals show a switch {names[x]} -> {names[y]} but its guard {texts} "
                       f"did not hold on the measured outputs")
                core.faults.append(DiscreteFault(float(t[kk]), "unexpected-switch", msg))
            else:
                src, dst = g.edges[x]
                core.faults.append(DiscreteFault(
                    float(t[kk]), "missed-switch",
                    f"guard '{g.texts[x]}' of {names[src]} -> {names[dst]} has held for "
                    f"{core.opts.missed_after:g} s but the residuals still show mode "
                    f"{names[src]} (switch stuck?)"))
