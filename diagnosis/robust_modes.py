"""Windowed multiple-model mode tracking of the robust method (:mod:`diagnosis.robust`).

``track`` runs every mode's filter on a record, the tolerances' bounds, the
windowed mode costs, and the mode estimate: the compiled tracker
(:func:`diagnosis.robust_kernels.track_modes`) with the automaton's guards on
each mode's one-step predictions, then the checks of the estimate by the
windowed evidence (``verified``: a switch that did not happen, one the tracker
missed, one the automaton did not command) and of each switch the residuals
found without its guard (``switch_or_fault``, ``fault_explains``: a fault the
new mode's filter absorbs is not a switch).

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``
and leave the record's guard rows and switch bookkeeping on it (``dg._loose``,
``dg._near``, ``dg._by_guard``, ``dg._guardless``, ...) for the isolation and
the accommodation of the same run.
"""
from __future__ import annotations

import math

import numpy as np

from bondgraph.expressions import lambdify_numpy

from .robust_detectable import _segments
from .robust_filters import start_state
from .robust_hypotheses import responses
from .robust_kernels import GUARDLESS, MISSED, NO_MODE, track_modes
from .robust_options import RobustError

__all__ = ["track", "modes", "windowed", "switch_margin", "undecided_tail", "guard_functions", "guard_rows", "unguarded_before", "verified",
           "switch_label", "drop_blips", "dilate", "runlength"]


def track(dg, t, u, y, missing, x0, mode0, dt):
    """Filters, bounds and the mode tracking of a record (``RobustDiagnoser.run``'s
    first part; run again on a record whose faulty sensor is corrected, see
    :func:`diagnosis.robust_accommodate.retrack_corrected`)."""
    N, M, m = t.size, len(dg.filters), y.shape[1]
    opts = dg.options
    w = np.hstack([u, y, np.ones((N, 1))])
    banks = dg._banks(dt)
    sig, tau = dg._noise_stats(dt)
    ranges = np.ptp(y, axis=0)
    floor = 1e-6 * np.where(ranges > 0, ranges, 1.0)
    sig = np.maximum(sig, floor[None])
    nu = np.empty((N, M, m))
    U = np.zeros((N, M, m))
    tau_f = 1.0 / dg.rho
    W = max(5, int(round((opts.window or 3 * tau_f) / dt)))
    # the windowed mode evidence (see _verified) sums over blocks of a quarter
    # cost window; its per-block sums come with the bound in one pass
    blk = max(1, W // 4)
    evid = opts.prior > 0 and M > 1
    valid = ~missing.any(axis=1)
    states, sums = [], []
    for i, df in enumerate(banks):
        nu[:, i], xs = df.run(w, start_state(df, x0, u[0], y[0]))
        states.append(xs)
        wi = 1.0 / (sig[i] ** 2 * tau[i])
        got = df.evidence(xs, u, nu[:, i], wi, valid, blk) if evid else None
        if got is None:
            Si = df.sensitivities(xs, u)
            U[:, i] = opts.margin * np.abs(Si).sum(axis=1)
            if evid:
                from .robust_evidence import evidence_sums

                sums.append(evidence_sums(nu[:, i], Si, wi, valid, blk))
        else:
            Ui, sm = got
            U[:, i] = opts.margin * Ui
            sums.append(sm)
    dg._blk = blk
    # false-alarm control: per-sample level from alpha over the record
    from scipy.special import ndtri

    c = float(-ndtri(opts.alpha / (2.0 * max(N, 1))))
    bound = U + c * sig[None]
    z = np.abs(nu) / bound
    settle = max(1, int(round((opts.settle or 5 * tau_f) / dt)))
    missed = max(W, int(round((opts.missed_after or 20 * tau_f) / dt)))
    # mode costs: windowed, capped per output
    zc = np.minimum((nu / (sig[None] + U)) ** 2, 25.0)
    zc[missing[:, None, :].repeat(M, 1)] = 25.0
    csamp = zc.sum(axis=2)
    cost = windowed(csamp, W)
    expl = np.abs(nu) <= bound        # (N, M, m) output explained by mode i
    nomode = (~expl).sum(axis=2).min(axis=1) > m / 2
    ypred = y[:, None, :] - nu        # each mode's one-step prediction of y
    if mode0 is not None and mode0 not in dg.mode_names:
        raise RobustError(f"mode0 {mode0!r} is not a mode ({', '.join(dg.mode_names)})")
    dg._mode0 = mode0
    dg._guard_bound = bound
    dg._t = t
    est, switches, dfaults = modes(dg, t, csamp, cost, nomode, ypred, W, missed, m, settle)
    est, switches = drop_blips(t, est, switches, dg._by_guard, settle + W, dg._asked_guardless,
                                   dg._reflex)
    # a switch the residuals found while its guard did not hold is a switch fault
    # or a continuous fault the new mode's filter happens to absorb (a level
    # sensor's bias): the one that explains the data after it better stands; for
    # a fault, the residuals may not switch there and the modes are tracked again
    hold = np.zeros(N, dtype=bool)
    gl = guard_functions(dg)
    for k0s, k, a_, b_, nxt in dg._guardless:
        lo, hi = k0s + settle, min(nxt, N - undecided_tail(W))
        # the fault hypothesis keeps the plant in a only until a guard out of a
        # (nearly) holds: the automaton would switch there, fault or not
        outs = [r for r, g in enumerate(gl) if g[0] == a_]
        if outs and hi > lo:
            lh = np.flatnonzero(dg._loose[outs, lo:hi].any(axis=0))
            if lh.size:
                hi = lo + int(lh[0])
        if hi - lo >= W and (
                switch_or_fault(dg, t, u, y, nu, sig, U, states, dt, k0s, lo, hi, a_, b_,
                                      tau)
                or (evid and hi - lo >= 4 * W and fault_explains(dg, 
                    t, u, y, nu, sig, tau, states, dt, a_, b_, lo, hi,
                    float(opts.prior), sums))):
            # the residuals may not switch out of a there, from the window the switch
            # was decided on; not before the switch into a when that was a stay the
            # automaton asked for (a real switch the residuals found, whose guard
            # only grazed its threshold, is no part of the fault's)
            k_in = _stay_into(dg, t, switches, k, a_, gl, settle + 4 * W, z, W)
            hold[max(0, k0s - 2 * W, k_in + 1):hi] = True
    if hold.any():
        est, switches, dfaults = modes(dg, t, csamp, cost, nomode, ypred, W, missed, m,
                                             settle, hold=hold)
        est, switches = drop_blips(t, est, switches, dg._by_guard, settle + W, dg._asked_guardless,
                                   dg._reflex)
    # the segments of the mode estimate checked by the windowed evidence of every
    # mode (tolerances as nuisance): a switch the data say did not happen (stuck),
    # or one the tracker missed
    if evid:
        est, switches, dfaults = verified(dg, 
            t, u, y, nu, sig, U, tau, sums, states, dt, W, settle, missed, m, csamp, cost,
            nomode, ypred, hold, est, switches, dfaults)
    return (w, banks, sig, tau, nu, U, states, bound, z, W, settle, missed, zc, csamp,
            nomode, ypred, expl, est, switches, dfaults)


def _stay_into(dg, t, switches, k, a, gl, short, z, W):
    """The decision sample of the last switch into mode ``a`` before sample ``k``
    when the automaton asked for it (a guard of it near at its decision), it
    ended a stay, not a chatter (the tracker had stayed in the source mode at
    least ``short`` samples, the check window, as in :func:`chatter`), and no
    fault was under way before it (no alarm of the source mode's filter: no
    ``persistence`` samples in a row with an output unexplained, ``z > 1``, over
    the ``W`` samples before its onset); else -1."""
    prev = [s for s in switches if int(np.searchsorted(t, s.time)) < k]
    if not prev or dg.mode_names.index(prev[-1].target) != a:
        return -1
    s_in = prev[-1]
    ki = int(np.searchsorted(t, s_in.time))
    k_from = int(np.searchsorted(t, prev[-2].time)) if len(prev) > 1 else 0
    k_on = int(np.searchsorted(t, s_in.onset))
    if k_on - k_from < short:
        return -1             # the source mode's stay was short: part of a chatter
    src = dg.mode_names.index(s_in.source)
    out = (z[max(0, k_on - W):k_on, src] > 1.0).any(axis=1)
    if out.size and int(runlength(out[:, None]).max()) >= max(1, dg.options.persistence):
        return -1             # a fault was under way (an alarm): the switch may be its doing
    rows = [r for r, g in enumerate(gl) if g[0] == src and g[1] == a]
    return ki if any(bool(dg._near[r, ki]) for r in rows) else -1


def guard_functions(dg):
    """Compiled guards ``[(source, target, fn(y.T) -> bool)]`` (built once)."""
    if "guards" not in dg._cache:
        from bondgraph.model import symbol

        names = dg.mode_names
        syms = [symbol(o) for o in dg.output_names]
        out = []
        for tr in getattr(dg.automaton, "transitions", None) or ():
            if tr.source in names and tr.target in names:
                out.append((names.index(tr.source), names.index(tr.target),
                            lambdify_numpy(syms, tr.guard.expr)))
        dg._cache["guards"] = out
    return dg._cache["guards"]


def unguarded_before(dg, t, switches, k0):
    """The onset of the earliest switch of the unbroken run of switches before
    ``k0`` that no guard backs (back to the last guarded one), else ``k0``.
    A guard backs a switch when it held on the source mode's nominal prediction
    near it (a guard that holds only within the fault-free bound of the
    prediction lets the tracker switch, but is no evidence the switch was real)."""
    gl = guard_functions(dg)
    near = getattr(dg, "_near_nominal", None)
    names = dg.mode_names
    kr = k0
    for s in reversed(switches):
        ko, k = int(np.searchsorted(t, s.onset)), int(np.searchsorted(t, s.time))
        if ko >= k0:
            continue
        a, b = names.index(s.source), names.index(s.target)
        rows = [r for r, g in enumerate(gl) if g[0] == a and g[1] == b]
        if near is None or any(bool(near[r, min(k, near.shape[1] - 1)]) for r in rows):
            break
        kr = ko
    return kr


def modes(dg, t, csamp, cost, nomode, ypred, W, missed, m, settle, hold=None,
           force=None, block=None, estimated=None, bound=None, over=None):
    """The mode sequence of a record by :func:`~diagnosis.robust_kernels.track_modes`:
    ``(est, switches, discrete faults)``; ``estimated = (j, ks, bj)``: from sample
    ``ks`` on, output ``j`` in ``ypred`` is an estimate from the other outputs (the
    sensor is faulty), ``bj`` (N, modes) its bound, which the guards read in place
    of the sensor's (a guard on it holds only where it holds over the bound);
    ``bound`` (N, modes, m): the predictions' bounds the guards read, when not the
    first pass's (``ypred`` from other filters); ``over`` (N, modes, m): for
    predictions that are estimates from fewer outputs than the first pass's, the
    uncertainty a guard on them must clear (a guard holds only where it holds with
    the output moved by ``over`` either way; 0: read as a point, as the first
    pass's predictions are; ``j``'s estimate clears its whole bound ``bj``)."""
    from .result import DiscreteFault, Switch

    N, M = cost.shape
    names = dg.mode_names
    aut = dg.automaton
    mode0 = getattr(dg, "_mode0", None)
    a = names.index(mode0) if mode0 is not None else (
        names.index(aut.initial) if aut is not None and aut.initial in names else None)
    if a is None:
        a = int(np.argmin(cost[min(N - 1, W)]))
    allowed = np.ones((M, M), dtype=bool)
    gl = guard_functions(dg)
    if aut is not None:
        allowed[:] = False
        for src, tgt, _ in gl:
            allowed[src, tgt] = True
    margin = switch_margin(W, m)
    # a guard out of mode s reads s's one-step prediction of the outputs,
    # y[k] - nu_s[k] (filtered, and computed before sample k is seen: a state
    # jump at the switch, such as a clutch engaging, cannot hide the crossing
    # that caused it)
    gsrc = np.array([g[0] for g in gl], dtype=np.int64)
    gtgt = np.array([g[1] for g in gl], dtype=np.int64)
    best = np.argmin(cost, axis=1)
    # the guard rows depend on the predictions and bounds only: computed once per
    # record, the same for every re-tracking of it (hold/force/block differ)
    bnd = getattr(dg, "_guard_bound", None) if bound is None else bound
    sure = None if over is None else over.copy()
    if estimated is not None and bnd is not None:
        je, kse, bje = estimated
        bnd = bnd.copy()
        bnd[kse:, :, je] = bje[kse:]
        if sure is None:
            sure = np.zeros(ypred.shape)
        sure[kse:, :, je] = bje[kse:]
    memo = getattr(dg, "_guard_memo", None)
    if memo is not None and memo[0] is ypred and memo[1] is bnd and memo[2] is gl \
            and memo[3] == (W, settle) and memo[5] is over:
        gtrue, loose, strict, near, near_nominal = memo[4]
    else:
        gtrue, loose, strict, near, near_nominal = guard_rows(
            gl, ypred, bnd, N, W, settle, sure)
        dg._guard_memo = (ypred, bnd, gl, (W, settle),
                            (gtrue, loose, strict, near, near_nominal), over)
    dg._loose = loose
    dg._near_nominal = near_nominal
    dg._strict = strict
    # "no mode explains the data" must outlast the decision of a switch that
    # would explain it (window, then the new filter's settling)
    est_i, sw, dfl = track_modes(cost, best, nomode, gsrc, gtgt, gtrue, allowed, a, W,
                                 missed, settle, margin, gp=max(1, dg.options.persistence),
                                 NW=2 * W + settle, near=near, hold=hold, force=force,
                                 block=block)
    dg._near = near
    # offline, the estimate is backdated to each switch's onset: the guard's
    # first sample, or for a switch the residuals found, the change point of
    # the two modes' cost difference (Page's estimate: the start of the
    # stretch where the target's cost is the lower, cumulatively)
    prev = 0
    for row in sw:
        k, k0, s_, g_, byg = (int(v) for v in row)
        if byg == 0:
            lo = max(prev, k - 2 * W)
            d = csamp[lo:k + 1, s_] - csamp[lo:k + 1, g_]
            tail = np.cumsum(d[::-1])[::-1]         # sum_{j..k} d
            k0 = lo + int(np.argmax(tail))
            row[1] = k0
        k0 = max(k0, prev)
        est_i[k0:k] = g_
        prev = k
    switches = [Switch(float(t[k]), float(t[k0]), names[s_], names[g_], by_prior=byg == 1)
                for k, k0, s_, g_, byg in sw]
    dg._by_guard = [bool(b) for *_, b in sw]
    # per switch, for drop_blips: a guard switch out of a mode whose guard held from
    # the tracker's entry into that mode to the switch (the automaton leaves the mode
    # the moment it is in it: REFLEX)
    dg._reflex = _reflex(sw, gl, gtrue, ypred)
    # per switch, for drop_blips: (the automaton asked for it: a guard of it held
    # loosely between its onset, less the guard's persistence, and its decision;
    # the residuals found it while no guard of it was near: GUARDLESS)
    kgl = {int(k) for k, kind, _, _ in dfl if kind == GUARDLESS}
    gpers = max(1, dg.options.persistence)
    dg._asked_guardless = [
        (any(bool(loose[r, max(0, int(k0) - gpers):int(k) + 1].any())
             for r in range(len(gl)) if gl[r][0] == s_ and gl[r][1] == g_),
         int(k) in kgl)
        for k, k0, s_, g_, _ in sw]
    dfaults = []
    dg._guardless = []        # (onset, k, source, target, next switch)
    ks = [int(r[0]) for r in sw]
    # the residual switches of the blips drop_blips removes for a reflex return:
    # their disagreement with the automaton is no switch's (a fault's onset moved
    # the residuals into a mode the automaton leaves at once)
    reflexed = {ks[i] for i in _reflex_blips([int(r[4]) != 0 for r in sw], ks,
                                             dg._asked_guardless, dg._reflex,
                                             [int(r[2]) for r in sw],
                                             [int(r[3]) for r in sw], settle + W)}
    for k, kind, s_, g_ in dfl:
        if kind != NO_MODE and kind != MISSED and k in reflexed:
            continue
        if kind == GUARDLESS and k in ks:
            i = ks.index(k)
            if i + 1 < len(sw) and int(sw[i + 1][3]) == s_ and not sw[i + 1][4] \
                    and ks[i + 1] - k <= settle + W:
                continue        # a blip the residuals undid (see drop_blips)
            dg._guardless.append((int(sw[i][1]), k, int(s_), int(g_),
                                    ks[i + 1] if i + 1 < len(sw) else N))
        if kind == NO_MODE:
            dfaults.append(DiscreteFault(float(t[k]), "no-mode",
                                         "no mode explains the data (more than half of the "
                                         "outputs unexplained by every mode)"))
        elif kind == MISSED:
            dfaults.append(DiscreteFault(float(t[k]), "missed-switch",
                                         f"the guard {names[s_]} -> {names[g_]} holds but "
                                         f"the residuals stay in {names[s_]} (switch stuck?)",
                                         switch_label(dg, s_, g_)))
        elif kind == GUARDLESS:
            dfaults.append(DiscreteFault(float(t[k]), "unexpected-switch",
                                         f"{names[s_]} -> {names[g_]} without its guard "
                                         f"holding (switch stuck or failed?)",
                                         switch_label(dg, s_, g_)))
        else:
            dfaults.append(DiscreteFault(float(t[k]), "unexpected-switch",
                                         f"{names[s_]} -> {names[g_]} is not a "
                                         f"transition of the automaton",
                                         switch_label(dg, s_, g_)))
    dfaults.sort(key=lambda d: d.time)
    return est_i, switches, dfaults


def guard_rows(gl, ypred, bnd, N, W, settle, sure=None):
    """:func:`modes`' guard rows ``(gtrue, loose, strict, near, near_nominal)``
    from the modes' one-step predictions ``ypred`` and bounds ``bnd``; ``sure`` (N,
    modes, m): where positive, the prediction is an estimate from fewer outputs (a
    faulty sensor's from the others, or a healthy output's from the filter that does
    not read the faulty one) and a guard holds (``gtrue``) only where it holds with
    that output moved by ``sure`` either way (an estimate crossing a threshold
    within its uncertainty is no evidence the plant crossed it)."""
    gtrue = np.zeros((len(gl), N), dtype=bool)
    for r, (src, _, fn) in enumerate(gl):
        yp = ypred[:, src]
        gtrue[r] = np.broadcast_to(np.asarray(fn(yp.T), dtype=bool), (N,))
    # a switch the residuals find is decided up to 2 W + settle after the guard
    # that caused it held (the guard reads noisy predictions: it may hold a
    # little later too): a guard "near" sample k held in [k - 2 W - settle, k + W]
    # ... and the guard reads a prediction that is only known within the
    # fault-free bound: it counts as held where it holds for an output moved to
    # either edge of its bound (a level that just touches a threshold)
    # ... and held beyond doubt where it holds for every output moved to either
    # edge of its bound (a stuck switch is reported only against such a guard);
    # both from one evaluation of each guard per moved output
    loose, strict = gtrue.copy(), gtrue.copy()
    if sure is not None and not (sure > 0).any():
        sure = None
    if bnd is not None and len(gl):
        for r, (src, _, fn) in enumerate(gl):
            yp = ypred[:, src]
            for j in range(yp.shape[1]):
                for sgn in (-1.0, 1.0):
                    yq = yp.copy()
                    yq[:, j] += sgn * bnd[:, src, j]
                    held = np.broadcast_to(np.asarray(fn(yq.T), dtype=bool), (N,))
                    loose[r] |= held
                    strict[r] &= held
                    if sure is not None and (sure[:, src, j] > 0).any():
                        sj = sure[:, src, j]
                        if not np.array_equal(sj, bnd[:, src, j]):
                            yq[:, j] = yp[:, j] + sgn * sj
                            held = np.broadcast_to(np.asarray(fn(yq.T), dtype=bool), (N,))
                        gtrue[r] &= held | (sj <= 0)
    near = dilate(loose, 2 * W + settle, W)
    return gtrue, loose, strict, near, dilate(gtrue, 2 * W + settle, W)


def verified(dg, t, u, y, nu, sig, U, tau, sums, states, dt, W, settle, missed, m,
              csamp, cost, nomode, ypred, hold, est, switches, dfaults):
    """The mode estimate checked segment by segment by the windowed evidence.

    For each segment of the estimate (mode ``a``, after its filter's
    settling), windows of ``4 W, 8 W, ...`` samples (half-overlapping): the
    evidence ``J`` of every mode (:func:`diagnosis.robust_evidence.window_cost`,
    the tolerances as nuisance). When some mode ``b`` explains a window
    better than ``a`` by a log-likelihood ratio above ``log(N / alpha)``
    (the first such window in time), and no single continuous fault on
    ``a`` explains it as well (the same evidence with the fault's response
    as an extra, free column, plus its chi-square price), the estimate is
    corrected and tracked again: if the change is at the segment's start
    and the segment began with a switch from ``b``, that switch did not
    happen (its guard is ignored while the plant stays in ``b``: a switch
    stuck, ``missed-switch``); otherwise the plant switched to ``b`` at
    the change point (the window start maximising the ratio) — a switch
    the tracker missed, or, when no guard ``a -> b`` held near it, one the
    automaton did not command (``unexpected-switch``).
    """
    from .result import DiscreteFault

    N = nu.shape[0]
    prior = float(dg.options.prior)
    h = math.log(max(N, 2) / dg.options.alpha)
    gl = guard_functions(dg)
    force = np.full(N, -1, np.int64)
    block = np.zeros((len(gl), N), dtype=bool)
    hold = np.zeros(N, dtype=bool) if hold is None else hold.copy()
    extra: list = []
    pending: list = []
    checked_from = 0
    names = dg.mode_names
    for _ in range(8):
        fix = first_contradiction(dg, sums, est, switches, W, settle, h, prior, N,
                                        checked_from)
        if fix is None:
            break
        kind, a, b, k_c, w1, k_sw = fix
        checked_from = k_c
        if fault_explains(dg, t, u, y, nu, sig, tau, states, dt, a, b, k_c, w1,
                                prior, sums):
            checked_from = w1
            continue
        label = switch_label(dg, a, b)
        if kind == "stuck":
            # the plant stayed in b: the switch b -> a into this segment did not happen
            trs = [r for r, g in enumerate(gl) if g[0] == b and g[1] == a]
            if trs and k_sw is not None:
                for r in trs:
                    block[r, max(0, k_sw - 2 * W - settle):k_sw + 1] = True
                pending.append((trs, k_sw, w1, b, a, label))
            else:
                hold[max(0, k_c - 2 * W - settle):w1] = True
        else:
            force[k_c] = b
            trs = [r for r, g in enumerate(gl) if g[0] == a and g[1] == b]
            near = getattr(dg, "_near", None)
            guarded = bool(trs) and near is not None and any(bool(near[r, k_c]) for r in trs)
            if not guarded:
                extra.append(DiscreteFault(float(t[w1 - 1]), "unexpected-switch",
                                           f"{names[a]} -> {names[b]} without its guard "
                                           f"holding (switch stuck or failed?)", label))
        est, switches, dfaults = modes(dg, t, csamp, cost, nomode, ypred, W, missed, m,
                                             settle, hold=hold, force=force, block=block)
        est, switches = drop_blips(t, est, switches, dg._by_guard, settle + W, dg._asked_guardless,
                                   dg._reflex)
    # a switch found not to happen is reported stuck once its guard held beyond
    # doubt (every output at either edge of its bound) while the data stayed in
    # the source mode (a guard that only grazed its threshold on a noisy
    # prediction switched too early: the plant switches later, no fault)
    e = np.asarray(est)
    strict = getattr(dg, "_strict", None)
    for trs, k_sw, w1, b, a, label in pending:
        stay = np.flatnonzero(e[k_sw:] != b)
        k_end = k_sw + (int(stay[0]) if stay.size else N - k_sw)
        if strict is None or k_end <= k_sw:
            continue
        held = np.zeros(k_end - k_sw, dtype=bool)
        for r in trs:
            held |= strict[r, k_sw:k_end]
        run_ = runlength(held[:, None])[:, 0]
        ok = np.flatnonzero(run_ >= max(1, dg.options.persistence))
        if ok.size:
            kd = max(w1 - 1, k_sw + int(ok[0]))
            if kd < k_end:
                extra.append(DiscreteFault(float(t[kd]), "missed-switch",
                                           f"the guard {names[b]} -> {names[a]} held but the "
                                           f"data stay in {names[b]} (switch stuck?)", label))
    if extra:
        dfaults = sorted(list(dfaults) + extra, key=lambda d: d.time)
    return est, switches, dfaults


def first_contradiction(dg, sums, est, switches, W, settle, h, prior, N, since):
    """The earliest window where another mode beats the estimate's (see _verified):
    ``(kind, a, b, change point, window end, switch sample)`` or None."""
    from .robust_evidence import window_cost

    M = len(sums)
    blk = dg._blk
    nbk = sums[0][0].size - 1                        # whole blocks

    def cost(i, k0, k1):                              # block indices
        return window_cost(sums[i], k0, k1, prior)

    segs = _segments(est)
    chat = chatter(dg, segs, cost, settle + 4 * W, blk, h, since, nbk)
    for idx, (s0, s1, a) in enumerate(segs):
        if chat is not None and s0 >= chat[3]:
            break                                     # the chattering span comes first
        if a < 0 or s1 <= since:
            continue
        lo = -(-max(s0 + settle, since) // blk)      # first whole block
        hi = min(s1 // blk, nbk)
        Lb = max(2, -(-4 * W // blk))
        found = None
        while Lb <= hi - lo:
            st = np.arange(lo, hi - Lb + 1, max(1, Lb // 2))
            Ja = cost(a, st, st + Lb)
            D = np.full((M, st.size), -np.inf)
            for b in range(M):
                if b != a:
                    D[b] = 0.5 * (Ja - cost(b, st, st + Lb))
            hit = np.flatnonzero(D.max(axis=0) > h)
            if hit.size:
                j = int(hit[0])
                w1 = int(st[j] + Lb)
                if found is None or w1 < found[1]:
                    found = (int(np.argmax(D[:, j])), w1)
            Lb *= 2
        if found is None:
            continue
        b, w1b = found
        # the change point: the window start (to w1) with the largest ratio
        s0b = -(-s0 // blk)
        cand = np.arange(s0b, max(s0b + 1, w1b - max(2, -(-4 * W // blk)) + 1))
        end = np.full(cand.size, w1b)
        r = 0.5 * (cost(a, cand, end) - cost(b, cand, end))
        k_c = int(cand[int(np.argmax(r))]) * blk
        w1 = w1b * blk
        prev = segs[idx - 1][2] if idx > 0 else -1
        k_sw = None
        for sw in switches:
            if abs(int(np.searchsorted(dg._t, sw.time)) - s0) <= 2 * W + settle + 1 \
                    or abs(int(np.searchsorted(dg._t, sw.onset)) - s0) <= 1:
                k_sw = int(np.searchsorted(dg._t, sw.time))
        kind = "stuck" if (idx > 0 and prev == b and k_c <= s0 + settle + 2 * W) else "switch"
        if kind == "stuck" and k_sw is None:
            k_sw = s0
        return (kind, a, b, k_c if kind == "switch" else s0, min(w1, N), k_sw)
    if chat is not None:
        loser, winner, w1, k_span, k_sw = chat
        # the fault alternative is fitted from the span's start (a fault's onset
        # there started the flipping)
        return ("stuck", loser, winner, k_span, min(w1, N), k_sw)
    return None


def chatter(dg, segs, cost, short, blk, h, since, nbk):
    """A run of segments each shorter than the check window that alternate
    between two modes (the tracker flipping between a guard and the residuals,
    as when a stuck clutch keeps its guard and the other mode's guard back
    holding): the mode the evidence prefers over the run, when decisively
    ``(loser, winner, window end, first switch into the loser, its sample)``."""
    i = 0
    while i < len(segs):
        j = i
        while j < len(segs) and segs[j][1] - segs[j][0] < short and segs[j][1] > since:
            j += 1
        # flipping: at least two round trips (a switch and the tracker's own
        # correction of it is one short segment or two, not this)
        if j - i >= 4:
            modes = {segs[r][2] for r in range(i, j)}
            s0, s1 = segs[i][0], segs[j - 1][1]
            if len(modes) == 2 and -1 not in modes:
                a_, b_ = sorted(modes)
                lo, hi = -(-s0 // blk), min(s1 // blk, nbk)
                if hi - lo >= 4:
                    st, en = np.array([lo]), np.array([hi])
                    D = 0.5 * (cost(a_, st, en) - cost(b_, st, en))[0]
                    if abs(D) > h:
                        winner, loser = (b_, a_) if D > 0 else (a_, b_)
                        first = next(r for r in range(i, j) if segs[r][2] == loser)
                        return (loser, winner, hi * blk, s0, segs[first][0])
        i = max(j, i + 1)
    return None


def fault_explains(dg, t, u, y, nu, sig, tau, states, dt, a, b, k0, k1, prior,
                    sums):
    """Whether one continuous fault on mode ``a`` (a free extra column of the
    evidence, priced by a chi-square margin) explains ``[k0, k1)`` as well as
    mode ``b``."""
    from .robust_evidence import window_cost

    blk = dg._blk
    Jb = float(window_cost(sums[b], [k0 // blk], [k1 // blk], prior)[0])
    k0, k1 = (k0 // blk) * blk, (k1 // blk) * blk
    df = dg._banks(dt)[a]
    sw = np.sqrt(1.0 / (sig[a] ** 2 * tau[a]))
    v = (nu[k0:k1, a] * sw).reshape(-1)                        # (L m,)
    # the sensitivities over the window (from rest at the record's start)
    Sw = df.sensitivities(states[a][:k1], u[:k1])[k0:k1]
    Sa = (Sw * sw[None, None]).transpose(1, 0, 2).reshape(-1, v.size)   # (P, L m)
    P = Sa.shape[0]
    resp = responses(dg, df, t[k0:k1], u[k0:k1], y[k0:k1], states[a][k0:k1])
    if not resp:
        return False
    F = np.stack([r_ * sw[None] for r_ in resp.values()]).reshape(len(resp), -1)  # (H, L m)
    A0 = Sa @ Sa.T + np.eye(P) / prior ** 2
    g0 = Sa @ v
    E = float(v @ v)
    # each hypothesis: the nuisance block plus the fault column, by the Schur
    # complement of the nuisance block (one factorisation for all)
    SF = (F @ Sa.T).T                                          # (P, H)
    X = np.linalg.solve(A0, np.column_stack([g0, SF]))         # (P, 1 + H)
    base = E - float(g0 @ X[:, 0])
    pp = np.einsum("hk,hk->h", F, F) - np.einsum("ph,ph->h", SF, X[:, 1:])
    pv = F @ v - SF.T @ X[:, 0]
    ok = pp > 1e-12 * np.maximum(1.0, np.einsum("hk,hk->h", F, F))
    if not ok.any():
        return False
    _, ld = np.linalg.slogdet(A0)
    best = base - float(np.max(pv[ok] ** 2 / pp[ok])) + ld + P * math.log(prior ** 2)
    chi = 6.63
    return best + chi < Jb


def switch_or_fault(dg, t, u, y, nu, sig, U, states, dt, k0, lo, hi, a, b, tau):
    """Whether a switch ``a -> b`` the residuals found at ``k0`` while its guard did
    not hold is better explained as a fault in mode ``a``: the best single-fault
    fit on ``a``'s innovations against ``b``'s innovations, both over
    ``[lo, hi)`` (after the new filter's settling), a chi-square margin for the
    fitted size (the GLR test of the two hypotheses)."""
    df = dg._banks(dt)[a]
    wa = 1.0 / (sig[a][None] + U[k0:hi, a]) ** 2
    wb = 1.0 / (sig[b][None] + U[lo:hi, b]) ** 2
    Jsw = float(np.sum(nu[lo:hi, b] ** 2 * wb))
    resp = responses(dg, df, t[k0:hi], u[k0:hi], y[k0:hi], states[a][k0:hi])
    v = nu[k0:hi, a]
    r0 = lo - k0
    vv, ww = v[r0:], wa[r0:]
    best = float(np.sum(vv * vv * ww))
    for key, r in resp.items():
        ph = r[r0:]
        den = float(np.sum(ph * ph * ww))
        if den <= 1e-300:
            continue
        num = float(np.sum(ph * vv * ww))
        if gain_unseen(dg, key, num / den, y[lo:hi]):
            continue
        best = min(best, float(np.sum(vv * vv * ww)) - num * num / den)
    chi = 6.63 * float(np.mean(tau[a]))
    return best + chi < Jsw


def gain_unseen(dg, key, c: float, y) -> bool:
    """Whether a sensor-gain fit is no gain fault: its implied true signal is
    within the sensor's noise.

    A gain's response is the reading itself (reading ``= (1 + d) x + n``, the
    fault's part ``d x = c (y - n)``, ``c = d / (1 + d)``), so the fit is also a
    regression of the innovation on the reading's own noise. As ``c -> 1`` (a
    gain without bound) it explains any excursion of that output, noise
    included, by reading it as all fault: the implied true signal ``(1 - c) y``
    vanishes. Where that signal is indistinguishable from no signal at all the
    gain is not identifiable from the true signal (no finite gain fault of a
    sensor reading a plant signal there is seen) and the fit is the sensor read
    as nothing: an output that moved for another reason, such as a clutch's
    engagement making the driven inertia's speed jump. A gain of a signal that
    stands clear of the noise (any gain sized from data the sensor saw) keeps
    its fit. Used by :func:`switch_or_fault` (not by :func:`fault_explains`,
    whose first window can be too short for a slow fault's own fit: there such
    a gain stood in for a level drift under way, docs/robust-diagnosis.md step 4).

    "Indistinguishable" is the test at the method's false-alarm level
    ``options.alpha``: with no true signal, ``(1 - c) y = (1 - c) n`` on the
    window's ``L`` samples, and for ``|1 - c| <= 1`` its mean square is at most
    ``sd^2 chi2(L) / L``; the fit is refused while the implied signal's mean
    square is within that law's ``1 - alpha`` quantile, ``sd^2 chi2_{1-alpha}(L)
    / L`` (so an unidentifiable fit is kept with probability at most ``alpha``).
    """
    from scipy.stats import chi2

    if key[1] != "gain" or not key[0].startswith("sensor:"):
        return False
    sd = np.asarray(getattr(dg, "noise_std", ()), float).reshape(-1)
    j = dg.output_names.index(key[0].split(":", 1)[1])
    if j >= sd.size or sd[j] <= 0 or not np.isfinite(c):
        return False
    yj = np.asarray(y, float)[:, j]
    L = yj.size
    if L == 0:
        return False
    level = float(chi2.ppf(1.0 - dg.options.alpha, L)) / L
    return bool((1.0 - c) ** 2 * float(np.mean(yj * yj)) <= sd[j] ** 2 * level)


def switch_label(dg, s_, g_):
    """``"switch:<junction>"`` for a disagreement between modes ``s_`` and ``g_``:
    the first junction whose state differs between them (None when the modes'
    junctions are not known, ``options.off``)."""
    off = dg.options.off
    if not off:
        return None
    a, b = (list(off.get(dg.mode_names[i], ())) for i in (s_, g_))
    diff = [j for j in a + b if (j in a) != (j in b)]
    return f"switch:{diff[0]}" if diff else None


def _reflex(sw, gl, gtrue, ypred) -> list:
    """Per switch row of :func:`~diagnosis.robust_kernels.track_modes`: a guard
    switch whose guard held on every sample from the tracker's entry into its
    source mode (the previous switch's decision) to its own decision, on that
    mode's prediction and on the prediction of the mode the tracker came from: the
    automaton leaves the mode the moment it is entered, whichever of the two the
    plant was in (a guard that holds only on the new mode's prediction may hold
    because that filter reads a faulty sensor: the drivetrain's engaged filter,
    which shares the two shafts' speed, pulls its motor speed down to a w2
    reading of minus the load's, and "w1 <= 250" holds on it alone)."""
    out = []
    for i, (k, _, s_, g_, byg) in enumerate(sw):
        k, s_, g_ = int(k), int(s_), int(g_)
        if int(byg) != 1 or i == 0:
            out.append(False)
            continue
        ke, p_ = int(sw[i - 1][0]), int(sw[i - 1][2])
        rows = [r for r, g in enumerate(gl) if g[0] == s_ and g[1] == g_]
        out.append(any(bool(gtrue[r, ke:k + 1].all())
                       and bool(np.all(np.broadcast_to(np.asarray(
                           gl[r][2](ypred[ke:k + 1, p_].T), dtype=bool), (k + 1 - ke,))))
                       for r in rows))
    return out


def _reflex_blips(by_guard, idx, guardless, reflex, src, tgt, span) -> list:
    """Indices of the switches that start a reflex blip (see :func:`drop_blips`)."""
    out: list = []
    if reflex is None:
        return out
    for k in range(len(idx)):
        if by_guard[k] or guardless[k][0]:
            continue
        j = k + 1
        while j < len(idx) and reflex[j] and idx[j] - idx[k] <= span \
                and src[j] == tgt[j - 1]:
            if tgt[j] == src[k]:
                # ... unless the residuals go the same way again at once: the plant
                # is there, a switch failed (the starter's bypass opening in "run")
                again = j + 1 < len(idx) and not by_guard[j + 1] \
                    and src[j + 1] == src[k] and tgt[j + 1] == tgt[k] \
                    and idx[j + 1] - idx[j] <= span
                if not again:
                    out.append(k)
                break
            j += 1
    return out


def drop_blips(t, est, switches, by_guard, span, guardless, reflex=None):
    """A switch found by the residuals alone and undone by them within ``span``
    samples is not a switch: a fault's onset moved the residuals (the mode
    estimate keeps the first mode; detection is not paused there).

    ``guardless`` (per switch ``(asked, guardless)``, see :func:`modes`): a pair
    whose first switch the automaton asked for (its guard held loosely from the
    switch's onset to its decision) and whose undoing had no guard near is kept:
    a real switch the plant made, then left without its guard (a switch stuck
    right after it switched, or a fault the old mode's filter absorbs:
    :func:`switch_or_fault` tells which).

    ``reflex`` (per switch, see :func:`modes`): a switch the residuals found and
    the automaton did not ask for, undone within ``span`` samples by guard
    switches each of whose guards held from the tracker's entry into its source
    mode (a **reflex** return), is a blip too: the automaton would have left the
    mode the residuals moved to the moment the plant entered it, so the plant
    never stayed there, and the residuals' move was a fault's onset (a speed or a
    current sensor's step that makes the starter's "start2" filter fit better for
    a few samples while the speed is far above its 90 rad/s guard back to "run").
    A plant that did switch there on its own (a switch failed) is found again by
    the residuals once the guard has switched back: when they switch the same way
    again within ``span`` samples, the first pair is kept (its pause covers the
    switch, and its disagreement names the junction)."""
    keep, k = [], 0
    idx = [int(np.searchsorted(t, s.time)) for s in switches]
    on = [int(np.searchsorted(t, s.onset)) for s in switches]
    est = np.array(est)
    ends = {}
    if reflex is not None and len(reflex) == len(switches):
        # the modes by name (a switch's source may be None: no mode explained the data)
        names: dict = {}
        for s in switches:
            names.setdefault(s.source, len(names))
            names.setdefault(s.target, len(names))
        for k1 in _reflex_blips(list(by_guard), idx, guardless, reflex,
                                [names[s.source] for s in switches],
                                [names[s.target] for s in switches], span):
            j = k1 + 1
            while switches[j].target != switches[k1].source:
                j += 1
            ends[k1] = j
    while k < len(switches):
        s1 = switches[k]
        if k in ends:
            j = ends[k]
            k0 = min(on[k], idx[k])
            a = est[k0 - 1] if k0 > 0 else est[k0]
            est[k0:idx[j]] = a
            k = j + 1
            continue
        if k + 1 < len(switches):
            s2 = switches[k + 1]
            if s2.target == s1.source and idx[k + 1] - idx[k] <= span \
                    and not by_guard[k] and not by_guard[k + 1] \
                    and not (guardless[k][0] and guardless[k + 1][1]):
                k0 = min(on[k], idx[k])
                a = est[k0 - 1] if k0 > 0 else est[k0]
                est[k0:idx[k + 1]] = a
                k += 2
                continue
        keep.append(s1)
        k += 1
    return est, keep


def windowed(cs: np.ndarray, W: int) -> np.ndarray:
    """Trailing ``W``-sample sums of the per-sample mode costs ``cs`` (samples,
    modes); the first ``W`` rows sum the samples there are."""
    c = np.cumsum(cs, axis=0)
    return c - np.vstack([np.zeros((W, cs.shape[1])), c[:-W]])


def switch_margin(W: int, m: int) -> float:
    """The lead in ``W``-sample windowed cost over ``m`` outputs a mode needs over
    another to be told from it (:func:`modes`' switch margin: three standard
    deviations of the difference of two chi-square sums, at least 9)."""
    return max(9.0, 3.0 * math.sqrt(2.0 * W * m))


def undecided_tail(W: int) -> int:
    """The samples at a record's end where the method decides nothing, ``2 W``.

    Notes
    -----
    A switch the residuals find is decided up to two cost windows after it
    happened (its windowed cost lead must pass :func:`switch_margin` first), so an
    excursion in the last ``2 W`` samples could be a switch whose decision would
    fall after the record ends: the detector is closed there (the offline
    detection latency), and the minimal detectable sizes and a stuck switch's
    detectability, which judge a fault by what this detector and mode test decide,
    count no decision there either.
    """
    return 2 * int(W)


def dilate(b: np.ndarray, before: int, after: int) -> np.ndarray:
    """``out[r, k]``: ``b[r, j]`` for some ``j`` in ``[k - before, k + after]``."""
    R, N = b.shape
    if N == 0:
        return b.copy()
    c = np.concatenate([np.zeros((R, 1), np.int64), np.cumsum(b, axis=1)], axis=1)
    k = np.arange(N)
    hi = np.minimum(N, k + after + 1)
    lo = np.maximum(0, k - before)
    return (c[:, hi] - c[:, lo]) > 0


def runlength(b: np.ndarray) -> np.ndarray:
    """Length of the run of True ending at each row (per column)."""
    N = b.shape[0]
    idx = np.arange(1, N + 1)[:, None]
    last_false = np.maximum.accumulate(np.where(~b, idx, 0), axis=0)
    return np.where(b, idx - last_false, 0)
