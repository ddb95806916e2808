"""Offline driver of the rewind method: a whole record, evaluated by segments.

Between two decisions that change the observers' states the bank is LTI and
is evaluated vectorised (:meth:`~diagnosis.lti.BlockBank.run`, states kept
for the switch test); :meth:`RewindCore.fast_forward` applies the per-sample
rules in vectorised form up to the next sample that needs a decision, where
:meth:`RewindCore.decide` (the streaming path's code) runs. Chunk boundaries
change residuals by rounding only, no decision.
"""
from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from bondgraph import compiled

from .carried import fold_carried
from .contradiction import RecordIncrements
from .decision import sensor_signatures
from . import isolation
from .isolation import RecordNamed, chunk_estimates
from .options import Options
from .result import DiagnosisResult, build_result
from .rewind import RewindCore

__all__ = ["run_rewind", "windowed", "CHUNK"]

#: Longest chunk of samples filtered in one pass.
CHUNK = 8192
#: Length of the first chunk after a reset into a mode with no segment of
#: known length still ahead (:func:`_span`), and the length later chunks
#: double from while nothing happens: short, since the rows of a chunk after
#: the next switch are filtered for nothing (a PWM converter switches every
#: ~170 samples). The compiled loop (:mod:`diagnosis.rewind_loop`: noise-free
#: records) sizes its first chunk on the mode's last segment ``+ 128``, at
#: least this.
FIRST = 256
#: Segment lengths kept per mode for the chunk schedule (:func:`_span`).
RECENT = 4
#: Least length of a chunk sized on a known segment length (:func:`_span`):
#: a chunk's fixed cost (its calls of the recursion, the rows' and the tests'
#: kernels) is that of filtering a few dozen rows.
SPAN_MIN = 64
#: Whether the per-chunk reads of the parity test and the contradiction test
#: come from whole-record arrays: the parity names from
#: :class:`~diagnosis.isolation.RecordNamed` (the record's estimates and
#: guard-band mask, when the estimates are whole-record ones,
#: :data:`diagnosis.isolation.WHOLE_RECORD`), the trackers' increments from
#: :class:`~diagnosis.contradiction.RecordIncrements`; the same numbers.
#: False computes them per chunk (the reference, tests).
RECORD_ONCE = True
#: First look-ahead after a decision of the compiled rules when their wrapper
#: prepares the rows of the horizon (doubles while nothing happens).
AHEAD = 64


def run_rewind(bank, t, dt, w, missing, T, *, x0=None, mode0=None, options=None,
               label: str = "rewind", reference: bool = False) -> DiagnosisResult:
    """The rewind method over a whole record (:mod:`diagnosis.rewind`).

    Parameters
    ----------
    bank : ObserverBank
    t, dt, w, missing
        The record as :meth:`ObserverBank.prepare` returns it.
    T : (M, m) array
        Thresholds.
    x0, mode0, options
        See :meth:`ObserverBank.run`.
    label : str
        ``method`` of the result (the name the method was asked by).
    reference : bool
        The straightforward path (tests only): every triggered switch test
        run, each by rerunning the observers.
    """
    core = RewindCore(bank, dt, T, options or Options(), mode0, reference=reference)
    if missing is not None and not missing.any():
        missing = None              # (the same: no sample is missing; checked once)
    B = core.blocks
    N = t.size
    No = len(bank.pairs)
    r_all = np.empty((N, No))
    core.rows = lambda k0, k1: r_all[k0:k1]
    if core.evidence is not None:
        # the contradiction test's full-output observers run free: once per record
        E = core.evidence.rows(w)
        if missing is not None:
            E[missing.any(axis=1)] = np.nan       # no evidence from a missing sample
        core.ev_rows = lambda k0, k1: E[k0:k1]
        if RECORD_ONCE and core.cscale is not None:
            # ... and so are their increments, per pair of modes on first use
            core.ev_incr = RecordIncrements(E, core.cscale)
    # compiled per-sample rules and observer recursion (diagnosis.rewind_kernels)
    # when kernels are enabled; the numpy path is the reference
    run_states: Callable[..., tuple]
    fast_forward: Callable[..., int | None]
    step: Callable[..., np.ndarray]
    compiled_rules = compiled.enabled() and not reference
    # (the switch test asks once per record, not at each of its calls)
    core.switch_test.kernels = compiled_rules
    if compiled_rules:
        from . import rewind_kernels as rk

        # the recursion and the rules compiled for the bank's shape on long records
        gen_rules = N >= rk.GENERATE_FROM
        finite = rk.all_finite(w)
        run_states = functools.partial(rk.run_states, B, generated=gen_rules,
                                       finite=finite)
        # decide's common rows applied by the compiled rules themselves
        # (rewind_kernels.fast_forward(lite_out=))
        lite_out: np.ndarray | None = np.zeros(core.M + 1, dtype=np.int64)
        fast_forward = functools.partial(rk.fast_forward, core, rows=r_all, lite_out=lite_out,
                                         generated=gen_rules)
        step = functools.partial(rk.step_states, B)
        fusable = rk.fused_rows(core)
        from . import rewind_loop

        loop_ok = fusable and rewind_loop.eligible(core, missing, finite)
        # the fused rules read the measured outputs in w's rows (after the
        # inputs: fast_forward(yoff=)), no copy
        wc = np.ascontiguousarray(w, dtype=float)
    else:
        run_states = functools.partial(B.run, return_states=True)
        fast_forward = core.fast_forward
        step = B.step
        fusable = gen_rules = False
        lite_out = None
        wc = w
    alarms = np.zeros((N, bank.n_outputs), dtype=bool)
    est = np.full(N, -1, dtype=int)
    # the parity test's windows hold no sample where a guard is within its
    # tolerance band (relaxed true, tightened false: a switch may be under way),
    # on the measured outputs over the whole record; the rules' guard rows are
    # computed per chunk from the active mode's predictions (below)
    # (only the parity test reads it: without it, no whole-record evaluation)
    nt = core.n_tr
    clear_all = (core.guard_rows(w[:, bank.n_inputs:])
                 if nt and core.parity is not None else None)
    quiet = (~(clear_all[:, nt:2 * nt] & ~clear_all[:, :nt]).any(axis=1)
             if clear_all is not None else None)
    starts = {0: bank.initial_states(x0)}          # sample -> states there (segment starts)
    k = 0
    # the chunk loop's common path in one compiled call (diagnosis.rewind_loop):
    # the same chunks, rules, switch tests and hand-overs; back here at a row
    # that decide() decides, and the rest of that chunk runs below
    loop = None
    sv_todo: list = []              # chunks whose signatures and votes are left to compute
    if compiled_rules and loop_ok:
        sig_all = np.empty((N, core.M, core.m), dtype=np.bool_)
        votes_all = np.empty((N, core.m), dtype=np.intp)
        try:
            loop = rewind_loop.Loop(core, wc, r_all, alarms, est, sig_all, votes_all,
                                    generated=gen_rules)
        except rewind_loop.LoopUnavailable:
            loop = None

    cache: dict = {}

    def window(k0, k1):
        # states of the current chunk, computed once per chunk on first use
        s0 = max(s for s in starts if s <= k0)
        if cache.get("start") != s0 or cache["end"] <= k1:
            # ahead of k1 too: no reset happens before the next decision, so
            # these states stay valid until then (cache.clear() at a reset);
            # computing only up to k1 would rerun the segment at every test
            end = min(N, max(k1 + 1, s0 + 1024) + 2048)
            cache.update(start=s0, end=end, X=run_states(starts[s0], w[s0:end])[2])
        return cache["X"][k0 - s0:k1 - s0 + 1], w[k0:k1 + 1]

    pmemo: dict = {}                 # the parity test's whole-record estimates per mode
    # ... and the names they give, read per chunk from the record's arrays
    pnames = (RecordNamed(core.parity, w, bank.n_inputs, quiet, pmemo, kernel=compiled_rules)
              if core.parity is not None and RECORD_ONCE and isolation.WHOLE_RECORD else None)
    chunk_kernel = compiled_rules and (core.Nw or core.carried is not None)
    if chunk_kernel:
        from .offline_kernels import chunk_stats
    seg = 0                          # chunks since the last reset
    k_reset = 0                      # first sample of the current segment
    # samples from a reset into a mode to the next switch, the last time:
    # the first chunk of a segment is sized on it, so that a switched system
    # with regular dwell times is filtered about once (speed only: chunk
    # boundaries change no decision)
    seg_len: dict = {}
    # ... and the last RECENT of them per mode (a mode's stays may be of a few
    # kinds: long ones, and short ones between re-decisions near a guard)
    recent: dict = {}
    while k < N:
        pending = None              # a row of this chunk the compiled loop left to decide
        if loop is not None and core.a is not None:
            got = loop.run(t, k, seg, k_reset, seg_len, starts)
            if got is not None:
                cache.clear()
                k, seg, k_reset, bail = got
                if bail is None:
                    break
                pending, e_chunk, xs = bail
                r, x_last = r_all[k:e_chunk], xs[-1].copy()
                cache.update(start=k, end=e_chunk, X=xs)
        if pending is None:
            # short chunks right after a reset (decisions cluster around switches),
            # doubling up to CHUNK while nothing happens
            e_chunk = min(N, k + _span(recent.get(core.a, ()), k - k_reset, seg))
            seg += 1
            X = starts[k]
            if compiled_rules:
                r, x_last, xs = run_states(X, w[k:e_chunk], out=r_all[k:e_chunk])
            else:
                r, x_last, xs = run_states(X, w[k:e_chunk])
                r_all[k:e_chunk] = r
            cache.update(start=k, end=e_chunk, X=xs)
        # the guards read the active mode's predictions (constant over the
        # chunk: a switch ends it); compiled with the normalised rows when
        # the guards are plain comparisons (the same numbers): computed row by
        # row inside the compiled rules (never stored) unless a sample is
        # missing (its rows are changed below)
        Yc = w[k:e_chunk, bank.n_inputs:]
        # (not with the contradiction test: its increments read the normalised
        # rows ahead, so the rows are computed once per chunk instead)
        fused = (fusable and core.hc is None
                 and (missing is None or not missing[k:e_chunk].any()))
        zc = rk.chunk_rows(core, r, Yc) if compiled_rules and not fused else None
        if fused:
            Yc = wc[k:e_chunk]
            row_out = ((loop.zk.copy(), loop.ck.copy()) if pending is not None and loop is not None
                       else (np.empty((core.M, core.m)), np.empty(3 * nt, dtype=bool)))
        elif zc is not None:
            z, clear = zc
        else:
            Rg = bank.to_grid(r)
            z = Rg / T[None]
            clear = core.guard_rows(core.guard_outputs(Yc, Rg))
        # the carried CUSUM (diagnosis.carried) from its committed state, on
        # the active mode's residuals (constant over what the rules consume)
        cs = core.carried
        if chunk_kernel:
            # both in one compiled pass (diagnosis.offline_kernels: the same numbers)
            zw, Gc = chunk_stats(core, r_all, k_reset, k, e_chunk)
        else:
            zw = windowed(core, r_all, k_reset, k, e_chunk) if core.Nw else None
            Gc = np.zeros((0, 2, bank.n_outputs))
            if cs is not None:
                Rc = bank.to_grid(r) if compiled_rules else Rg
                Gc = cs.rows(Rc[:, core.a if core.a is not None else 0], core.a, k)
                zw = fold_carried(zw, cs.ratio(Gc), bank.monitored)
        c_done = k                  # this chunk's CUSUM rows committed: k .. c_done - 1
        # (the active mode is constant over what this chunk's rules consume:
        # a reset ends the chunk)
        zb: np.ndarray | _Lazy | None = None
        if core.parity is not None and core.a is not None:
            zb = _Lazy(core, w, k_reset, k, e_chunk, quiet, pmemo, pnames)
        pcache: dict = {}
        if not fused and missing is not None and missing[k:e_chunk].any():
            # a missing sample is explained by no mode (every residual reading it)
            gone = np.einsum("lf,ijf->lij", missing[k:e_chunk].astype(np.int8),
                             core.reads.astype(np.int8)) > 0
            z[gone] = np.inf
        s, L = 0, e_chunk - k
        nxt = e_chunk
        reset = False               # a switch ended the chunk (its start is set)
        # the whole chunk first: it is sized to end shortly after the next
        # expected switch, so one pass of the rules usually reaches it
        h = max(1024, L)
        while s < L:
            # look ahead over a horizon that doubles while nothing happens, so
            # that a burst of decisions does not rescan the whole chunk each time
            e_h = min(L, s + h)
            zw_h = None if zw is None else zw[s:e_h]
            pf_h = None if zb is None else _named(core, zb, pcache)[s:e_h]
            if pending is not None:
                # (the compiled loop's rules stopped here, its row uncommitted)
                e, pending = pending, None
                assert lite_out is not None
                lite_out[0] = 0
            elif fused:
                e = rk.fast_forward(core, k + s, None, None, alarms[k + s:k + e_h],
                                    est[k + s:k + e_h], zw_h, pf_h, rows=r_all, raw=r[s:e_h],
                                    Y=Yc[s:e_h], row_out=row_out, lite_out=lite_out,
                                    generated=gen_rules, yoff=bank.n_inputs)
            else:
                e = fast_forward(k + s, z[s:e_h], clear[s:e_h], alarms[k + s:k + e_h],
                                 est[k + s:k + e_h], zw_h, pf_h)
            if e is None:
                s = e_h
                h *= 2
                continue
            # (the compiled rules stop at the first decision row themselves:
            # the whole rest of the chunk, unless their wrapper prepares the
            # horizon's rows first (the contradiction test's increments), which
            # costs O(horizon) per decision: then a short one, doubling while
            # nothing happens (decisions every few samples, as a PWM converter's)
            h = 1024 if not compiled_rules else (L if fused else AHEAD)
            s += e
            kk = k + s
            a_before = core.a
            if cs is not None:
                # rows up to this one are consumed (a switch rewinds from here)
                cs.commit(c_done, Gc[c_done - k:kk + 1 - k])
                c_done = kk + 1
            z_s, clear_s = row_out if fused else (z[s], clear[s])
            if lite_out is not None and lite_out[0]:
                # the rules are applied at this row (alarm row written): the switch test
                gnow = {b: int(v) for b, v in enumerate(lite_out[1:].tolist()) if v >= 0}
                est[kk], new = core.decide_test(kk, t, clear_s, window, gnow)
            else:
                alarms[kk], est[kk], new = core.decide(kk, t, z_s, clear_s, window,
                                                       None if zw is None else zw[s],
                                                       None if zb is None else
                                                       _named(core, zb, pcache)[s])
            if new is not None:
                reset = True
                nxt = kk + 1
                seg_len[a_before] = nxt - k_reset
                if a_before is not None:
                    got_len = recent.setdefault(a_before, [])
                    got_len.append(nxt - k_reset)
                    del got_len[:-RECENT]
                k_reset = nxt
                seg = 0
                if nxt < N:
                    starts = {sk: v for sk, v in starts.items() if sk < nxt}
                    starts[nxt] = step(new, w[kk], w[nxt])
                    cache.clear()
                break
            s += 1
        if cs is not None and c_done < nxt:
            cs.commit(c_done, Gc[c_done - k:nxt - k])
        if loop is not None:
            sv_todo.append((k, nxt))
        if not reset and e_chunk < N:
            # the chunk's last state steps into the next chunk (not after a
            # switch on its last row: that start holds the hand-over)
            starts[e_chunk] = step(x_last, w[e_chunk - 1], w[e_chunk])
        # a window reaches back H samples at most: older segment starts are dead
        old = [sk for sk in starts if sk <= nxt - core.H]
        for sk in old[:-1]:
            del starts[sk]
        k = nxt
    R = bank.to_grid(r_all)
    votes = None
    if loop is not None:
        # the compiled loop's chunks have theirs
        sig, votes = sig_all, votes_all
        for k0, k1 in sv_todo:
            sig[k0:k1], votes[k0:k1] = rk.signatures_votes(R[k0:k1], T)
    elif compiled_rules:
        sig, votes = rk.signatures_votes(R, T)
    else:
        sig = sensor_signatures(R, T)
    if missing is not None and missing.any():
        sig |= missing[:, None, :] & bank.monitored[None]
    return build_result(bank, t, R, T, alarms, est, label, sig, votes=votes,
                        events=(sorted(core.isolated), list(core.switches), list(core.faults)))


def _span(lengths, offset: int, seg: int) -> int:
    """Samples of the next chunk, ``offset`` samples into a segment (its
    ``seg``-th chunk) of a mode whose last segments were ``lengths`` long.

    Notes
    -----
    The chunk ends a margin after the shortest of those lengths still ahead,
    so that the next switch likely falls in it and few rows after it are
    filtered for nothing; the margin, ``16 + length / 16`` samples, covers the
    spread of a regular stay (a PWM period's jitter in noise, a slow drift of
    the duty cycle). Past every known length (or with none known) chunks
    double from :data:`FIRST`. Only the speed depends on the schedule: the
    rows, tests and decisions are those of any other chunking.
    """
    ahead = [n for n in lengths if n > offset]
    if ahead:
        n = min(ahead)
        return min(CHUNK, max(SPAN_MIN, n + n // 16 + 16 - offset))
    return min(CHUNK, FIRST << seg)


class _Lazy:
    """A chunk's parity estimates (:func:`~diagnosis.isolation.chunk_estimates`
    for the active mode at the chunk's start), computed only if read; with
    ``names`` (:class:`~diagnosis.isolation.RecordNamed`) the names they give
    are read from it instead, while that mode is active."""

    __slots__ = ("core", "w", "k_seg", "k", "e", "quiet", "memo", "names", "a", "_zb")

    def __init__(self, core, w, k_seg, k, e, quiet, memo, names) -> None:
        self.core, self.w, self.k_seg, self.k, self.e = core, w, k_seg, k, e
        self.quiet, self.memo, self.names, self.a = quiet, memo, names, core.a
        self._zb: np.ndarray | None = None

    def estimates(self) -> np.ndarray:
        if self._zb is None:
            c = self.core
            self._zb = chunk_estimates(c.parity, self.w, self.k_seg, self.k, self.e,
                                       c.bank.n_inputs, self.quiet, active=self.a,
                                       memo=self.memo)
        return self._zb

    def fire(self) -> np.ndarray:
        """:meth:`RewindCore.parity_fire` of the chunk's estimates."""
        c = self.core
        if c.parity is None or c.a is None or True in c.latched.tolist():
            return np.zeros((self.e - self.k, c.m), dtype=bool)
        if self.names is not None and c.a == self.a:
            # (parity_fire with no sensor latched: nothing excluded)
            return self.names.rows(self.k_seg, self.k, self.e, self.a)
        return c.parity_fire(self.estimates())


def _named(core, zb, cache: dict) -> np.ndarray:
    """The parity test's named sensors over the chunk (:meth:`RewindCore.parity_fire`),
    evaluated once per chunk and set of faulty sensors (all it depends on).

    ``zb``: the chunk's estimates (:func:`~diagnosis.isolation.chunk_estimates`)
    or the driver's lazy stand-in for them."""
    key = core.latched.tobytes()
    if key not in cache:
        cache.clear()
        cache[key] = zb.fire() if isinstance(zb, _Lazy) else core.parity_fire(zb)
    return cache[key]


def windowed(core, r_all: np.ndarray, k_seg: int, k: int, e: int) -> np.ndarray:
    """``|moving mean| / Tw`` of the residual rows ``k .. e - 1``, ``(e - k, M, m)``.

    The mean is over the last ``core.Nw`` samples, all at or after ``k_seg``
    (the last reset: a window never mixes the observers before and after a
    switch); NaN where fewer samples are available or the active mode's
    settling time since the reset has not passed. One cumulative sum per
    chunk: O(1) per sample.
    """
    Nw = core.Nw
    lo = max(k_seg, k - Nw + 1)
    seg = r_all[lo:e]
    c = np.zeros((seg.shape[0] + 1, seg.shape[1]))
    np.cumsum(seg, axis=0, out=c[1:])
    rows = np.arange(k, e)
    first = rows - Nw + 1
    valid = (first >= k_seg) & (rows - k_seg >= core.window_start()) & (rows >= core.start_settle)
    mean = (c[rows + 1 - lo] - c[np.maximum(first - lo, 0)]) / Nw
    zw = np.abs(core.bank.to_grid(mean)) / core.Tw[None]
    zw[~valid] = np.nan
    return zw
