"""Fault accommodation of the robust method: the modes tracked again after a
sensor is isolated, on its corrected reading (``retrack_corrected``) or without it
(``retrack_without``), or after an actuator is, on the input the plant received
(``retrack_input``), spliced to the first pass before the fault.

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import math

import numpy as np

from .robust_kernels import modal_run, spread
from .robust_modes import drop_blips, modes, switch_margin, track, undecided_tail, windowed

__all__ = ["retrack_corrected", "consistent_reading", "explained", "accommodated", "splice",
           "quiet_samples", "rival_input", "guarded_size", "corrected_reading", "other_kind", "reading_cost", "record_cost",
           "retrack_input", "remaining_fault", "corrected_input", "retrack_without", "estimate_spread", "switched_estimate"]


def retrack_corrected(dg, t, u, y, missing, x0, mode0, dt, j, e, kr, settle, first_est,
                  first_switches, first_dfaults, kd):
    """Mode tracking again on the record with output ``j``'s estimated fault ``e``
    removed from its onset on (a bias subtracted, a drift's ramp, a gain divided
    out), spliced to the first pass a settling time before the re-tracking's start
    ``kr`` (or the estimate's onset if earlier); None when the
    corrected reading is not consistent (the first pass when it is and nothing
    changes). Discrete faults: the first pass's before
    the splice; the new pass's only from the detection ``kd`` on (before it, a
    reading corrected from an onset estimated a few samples early is wrong there,
    and a discrete fault it raised would be an alarm before the fault)."""
    k1 = int(np.searchsorted(t, e["onset"]))
    got = consistent_reading(dg, t, u, y, missing, x0, mode0, dt, j, e, settle)
    if got is None:
        return None
    est2, sw2, df2 = got
    return splice(t, kr, k1, settle, kd, first_est, first_switches, first_dfaults,
                   est2, sw2, df2)


def consistent_reading(dg, t, u, y, missing, x0, mode0, dt, j, e, settle):
    """The modes tracked on the record with output ``j``'s estimated fault ``e``
    removed from its onset on, ``(est, switches, discrete faults)`` of the whole
    record, when that corrected reading is consistent; else None.

    Consistent: output ``j`` explained by the active mode on 99 % of the quiet
    samples after the onset's settling (away from the switches, the detector's
    pauses); a wrong kind or size (a bias fitted to a gain on a short window) or a
    fault that is not this sensor's leaves it unexplained."""
    k1 = int(np.searchsorted(t, e["onset"]))
    y2 = corrected_reading(t, y, j, e)
    if y2 is None:
        return None
    tr = track(dg, t, u, y2, missing, x0, mode0, dt)
    expl2, (est2, sw2, df2), W = tr[16], tr[17:], tr[9]
    e2 = np.asarray(est2)
    idx = np.flatnonzero(quiet_samples(t, k1, settle, W, sw2) & (e2 >= 0))
    if idx.size and float(np.mean(~expl2[idx, e2[idx], j])) > 0.01:
        return None
    return est2, sw2, df2


def corrected_reading(t, y, j, e):
    """The record (a copy of ``y``) with output ``j``'s estimated fault ``e`` removed
    from its onset on (a bias subtracted, a drift's ramp, a gain divided out), or
    None when ``e`` has no finite size to remove."""
    k1 = int(np.searchsorted(t, e["onset"]))
    d = float(e["size"])
    # a gain below -1 is a reading of the opposite sign (a factor 1 + g < 0, which the
    # campaigns draw): dividing it out is as sound as for any other factor but 0
    if not math.isfinite(d) or (e["kind"] == "gain" and 1.0 + d == 0.0):
        return None
    y2 = y.copy()
    if e["kind"] == "bias":
        y2[k1:, j] -= d
    elif e["kind"] == "drift":
        y2[k1:, j] -= d * (t[k1:] - t[k1])
    else:
        # the reading is (1 + g) times the true signal (size11: the estimate is
        # the gain g, no longer its share g / (1 + g) of the reading)
        y2[k1:, j] /= 1.0 + d
    return y2


def other_kind(t, y, j, e):
    """The sensor estimate of the other kind, bias or gain, that removes the same
    level from output ``j``'s reading after the onset as ``e`` does (a copy of ``e``
    with its kind, size, std and bound, or None): over the record from the onset,
    a bias ``b`` and a gain ``g`` with ``(1 + g) xbar = xbar + b``, ``xbar`` the mean
    of the corrected reading (the true signal's). On a window shorter than the
    signal's own variation (a converter's current within its hysteresis band over
    less than one switching period) the two are the same fit; the guards that read
    the corrected reading tell them apart over the record."""
    if e["kind"] not in ("bias", "gain"):
        return None
    k1 = int(np.searchsorted(t, e["onset"]))
    ybar = float(np.mean(y[k1:, j]))
    d = float(e["size"])
    if e["kind"] == "bias":
        xbar = ybar - d
        if not (math.isfinite(d) and abs(xbar) > 0.0):
            return None
        size, jac = d / xbar, 1.0 / abs(xbar)
        kind, unit = "gain", "relative change"
    else:
        if not (math.isfinite(d) and 1.0 + d != 0.0):
            return None
        size, jac = ybar * d / (1.0 + d), abs(ybar) / (1.0 + d) ** 2
        kind, unit = "bias", "signal units"
    out = {k: v for k, v in e.items() if k not in ("equivalent_bias", "reading_share")}
    out.update(kind=kind, size=size, std=float(e["std"]) * jac,
               uncertainty_bound=float(e["uncertainty_bound"]) * jac, unit=unit)
    if kind == "gain":
        out.update(equivalent_bias=d, reading_share=size / (1.0 + size))
    return out


def reading_cost(dg, t, u, y, missing, dt, j, e, est, ks, x0, handover=False):
    """:func:`record_cost` of the raw record under output ``j``'s estimated fault ``e``
    (the modes' filters on the corrected reading, output ``j``'s innovation in the raw
    reading's units: times ``1 + g`` for a gain), or None when ``e`` has no finite
    size."""
    y2 = corrected_reading(t, y, j, e)
    if y2 is None:
        return None
    scale = np.ones(y.shape[1])
    if e["kind"] == "gain":
        scale[j] = abs(1.0 + float(e["size"]))
    return record_cost(dg, t, u, y2, missing, dt, est, ks, x0, scale, handover)


def record_cost(dg, t, u, y, missing, dt, est, ks, x0, scale=None, handover=False):
    """``(N - ks,)``: each sample's cost from ``ks`` on along the mode sequence ``est``
    (indices; <0: no mode, at the cap on every output), as the tracking scores a
    sample: the mode's filter's innovations on ``(u, y)`` (a record corrected by a
    fault hypothesis) over noise plus tolerances (each mode's bound from ``ks``),
    squared, capped per output; the innovations times ``scale`` (m,) first when given.

    ``handover``: one filter follows ``est``, handed over at each of its switches (the
    mode entered starts from the one-step prediction of the mode left, as
    :func:`switched_estimate` runs them; where the modes do not share one state
    vector, each mode's own free-running filter): the likelihood of the record under
    that mode sequence, with no transient of a free-running filter that was in the
    wrong mode before the switch (a converter's on-time of a few samples under a
    supply's bias is shorter than its filter's settling). Else each mode's filter runs
    free over the record."""
    from .robust_filters import start_state

    N, m = y.shape
    est = np.asarray(est)
    banks = dg._banks(dt)
    sig, _ = dg._noise_stats(dt)
    ranges = np.ptp(y, axis=0)
    sig = np.maximum(sig, 1e-6 * np.where(ranges > 0, ranges, 1.0)[None])
    sc = np.ones(m) if scale is None else np.asarray(scale, float)
    w = np.hstack([u, y, np.ones((N, 1))])
    used = [int(i) for i in np.unique(est[ks:][est[ks:] >= 0])]
    free, Ub = {}, {}
    for i in used:
        df = banks[i]
        free[i] = df.run(w, start_state(df, x0, u[0], y[0]))
        Ub[i] = dg.options.margin * df.bound(free[i][1][ks:], u[ks:])
    shared = handover and len({tuple(getattr(b.f, "states", ()) or ()) for b in banks}) == 1
    nu = np.zeros((N - ks, m))
    k, x = ks, None
    while k < N:
        a = int(est[k])
        nxt = np.flatnonzero(est[k + 1:] != est[k])
        k1 = k + 1 + int(nxt[0]) if nxt.size else N
        if a >= 0 and (not shared or x is None):
            nu[k - ks:k1 - ks] = free[a][0][k:k1]
            x = free[a][1][k1] if k1 < N else None
        elif a >= 0:
            r, xs = banks[a].run(w[k:min(N, k1 + 1)], x)
            nu[k - ks:k1 - ks] = r[:k1 - k]
            x = xs[k1 - k] if k1 < N else None
        else:
            x = None
        k = k1
    out = np.full(N - ks, 25.0 * m)
    e = est[ks:]
    for i in used:
        sel = e == i
        z = np.minimum((nu[sel] * sc / (sig[i] + Ub[i][sel])) ** 2, 25.0)
        z[missing[ks:][sel]] = 25.0
        out[sel] = z.sum(axis=1)
    return out


def retrack_input(dg, t, u, y, missing, x0, mode0, dt, q, e, kr, settle, first_est,
                  first_switches, first_dfaults, kd, rounds=3):
    """Mode tracking again on the input the plant received under input ``q``'s
    estimated fault ``e`` (actuator accommodation: the filters, given the commanded
    input, all miss the fault alike): ``(est, switches, discrete faults, size, std,
    converged)``
    spliced to the first pass as :func:`retrack_corrected` does, or None when no
    size makes the record consistent.

    Consistent: every output explained by the active mode on more than 99 % of
    the quiet samples after the onset (an actuator fault reaches them all; a
    sample no mode explains counts against). The estimate was fitted on one
    mode's window: the fault left on a pass is fitted over the whole record along
    the modes that pass tracked (:func:`remaining_fault`), and the record tracked
    again with the size corrected by it, up to ``rounds`` passes, while the pass is
    not consistent or what is left is significant (beyond its standard error at
    the GLR's chi-square margin: a size 10 % off can leave every output inside its
    per-sample bounds). ``size`` is the last size used, ``std`` the standard error
    of the last fit over the record (None when the first size stood untested).
    When the first pass's modes are consistent with the corrected record as well,
    they stand (with the new size; the discrete faults reported with either pass:
    :func:`accommodated`). A gain at or below -1 is accommodated like any
    other: the plant received ``(1 + g) u``, which is zero or of the opposite sign
    (the campaigns draw pump factors below 0); only a sensor's reading cannot be
    divided by a zero factor (:func:`retrack_corrected`).

    The returned tuple's last item, ``converged``, says whether the size returned
    left no significant fault on the pass that returned it: False when that pass's
    remainder was still beyond the chi-square margin (the last of the ``rounds``
    corrected the size and its pass was consistent, but what it left is above
    the margin too), None when the remainder was not fitted (no quiet sample or
    no pass over the record)."""
    k1 = int(np.searchsorted(t, e["onset"]))
    kind, d = e["kind"], float(e["size"])
    kept = None          # the last consistent pass's result
    std = None
    banks = dg._banks(dt)
    for r in range(rounds):
        if not math.isfinite(d):
            return kept
        u2 = corrected_input(t, u, q, {"onset": e["onset"], "kind": kind, "size": d})
        tr = track(dg, t, u2, y, missing, x0, mode0, dt)
        W = tr[9]
        expl2, (est2, sw2, df2) = tr[16], tr[17:]
        e2 = np.asarray(est2)
        quiet = quiet_samples(t, k1, settle, W, sw2)
        idx = np.flatnonzero(quiet)
        if not idx.size:
            return kept
        consistent = explained(expl2, e2, idx)
        if consistent:
            kept = accommodated(t, kr, k1, settle, kd, W, quiet, expl2,
                                (first_est, first_switches, first_dfaults),
                                (est2, sw2, df2)) + (d, std, None)
        # what is left of the fault on this pass, with its standard error (on the
        # last pass too: whether the size it returns left a significant fault)
        pre = np.flatnonzero(quiet_samples(t, 0, settle, W, sw2)[:k1])
        # a gain's regressor is the commanded input (the plant received (1 + g) u,
        # the pass assumed (1 + d) u: the rest is (g - d) u)
        sgn = np.ones(t.size - k1) if kind == "bias" else u[k1:, q]
        ii = np.concatenate([pre, idx])
        got = remaining_fault(dg, dt, lambda i: banks[i].actuator_response(q, sgn), k1, ii,
                              e2[ii], tr, u2)
        if got is None:
            return kept
        step, se, red = got
        if consistent:
            kept = kept[:5] + (red <= 6.63,)
            if red <= 6.63:
                return kept
        if r + 1 == rounds:
            return kept
        d += step
        std = se
    return kept


def remaining_fault(dg, dt, resp_of, k1, idx, act, tr, u2):
    """The fault left on a pass tracked on a record corrected (input ``u2``) by an
    estimate from sample ``k1``: ``(step, std, gain)``, its weighted least-squares
    size over the samples ``idx`` along the pass's modes ``act`` (<0: none), that
    size's standard error and the cost it takes off (chi-square, 1 degree of
    freedom when no fault is left), or None when no sample responds.
    ``resp_of(i)`` is mode ``i``'s filter's innovation response to a unit fault from
    ``k1`` (the samples from ``k1`` on, rows, by outputs).

    Each mode's filter runs free, so the remaining fault's innovation response on
    mode ``i`` is that filter's response to the fault from the onset, whatever the
    modes before (the GLR's). The plant's tolerances are fitted with it as a
    nuisance (the windowed evidence's model, :mod:`diagnosis.robust_evidence`: the
    innovations ``nu = r d + S theta + v``, ``theta`` the mismatch in tolerance
    half-widths with the prior ``N(0, s^2)``, ``v`` the correlation-inflated noise),
    and ``idx`` may hold samples before the onset (``r = 0`` there): they fix the
    mismatch, which then no longer passes for the fault (a supply bias and the
    supply's own tolerance act alike after the onset). The weights are the noise's
    alone: the tolerances are in the model, not in the spread."""
    sig, tau, nu, states = tr[2], tr[3], tr[4], tr[6]
    banks = dg._banks(dt)
    m = nu.shape[2]
    modes_ = [int(i) for i in np.unique(act[act >= 0])]
    names = sorted({n for i in modes_ for n in banks[i].bnames})
    P = len(names)
    a = c = 0.0
    b, g, G = np.zeros(P), np.zeros(P), np.zeros((P, P))
    for i in modes_:
        ki = idx[act == i]
        resp = np.zeros((ki.size, m))
        post = ki >= k1
        if post.any():
            resp[post] = resp_of(i)[ki[post] - k1]
        w = 1.0 / (sig[i] ** 2 * tau[i])
        v = nu[ki, i]
        a += float(np.sum(resp * resp * w))
        c += float(np.sum(resp * v * w))
        if P:
            S = np.zeros((ki.size, P, m))
            S[:, [names.index(n) for n in banks[i].bnames]] = \
                banks[i].sensitivities(states[i], u2)[ki]
            b += np.einsum("npm,nm,m->p", S, resp, w)
            g += np.einsum("npm,nm,m->p", S, v, w)
            G += np.einsum("npm,nqm,m->pq", S, S, w)
    if P:
        A = G + np.eye(P) / float(dg.options.prior) ** 2
        c -= float(b @ np.linalg.solve(A, g))
        a -= float(b @ np.linalg.solve(A, b))
    if not a > 1e-300:
        return None
    return c / a, 1.0 / math.sqrt(a), c * c / a


def splice(t, kr, k1, settle, kd, first_est, first_switches, first_dfaults, est2, sw2, df2):
    """A re-tracking's ``(est, switches, discrete faults)`` spliced to the first pass
    (see :func:`retrack_corrected`)."""
    ks = max(0, min(kr, k1) - settle)
    ts = float(t[ks])
    est_r = np.concatenate([np.asarray(first_est)[:ks], np.asarray(est2)[ks:]])
    if np.array_equal(est_r, np.asarray(first_est)) and len(df2) == len(first_dfaults):
        # consistent and the same modes: the first pass stands (the guards on the
        # corrected reading agree with it; the modes tracked without the sensor,
        # whose guards read its far rougher estimate from the other outputs, would
        # only be worse)
        return (list(first_est), list(first_switches), list(first_dfaults))
    return (est_r.tolist(),
            [s_ for s_ in first_switches if s_.time < ts] + [s_ for s_ in sw2
                                                             if s_.time >= ts],
            sorted([d_ for d_ in first_dfaults if d_.time < ts]
                   + [d_ for d_ in df2 if d_.time >= max(ts, float(t[kd]))],
                   key=lambda d_: d_.time))


def explained(expl2, est, idx) -> bool:
    """Every output explained by the active mode of ``est`` on more than 99 % of the
    samples ``idx`` (``expl2[k, i, j]``: output ``j`` explained by mode ``i``'s
    filter at sample ``k``; an unknown mode, -1, explains nothing): the consistency
    test of an accommodated pass."""
    act = np.asarray(est)[idx]
    bad = (act < 0) | ~expl2[idx, np.maximum(act, 0)].all(axis=1)
    return float(np.mean(bad)) <= 0.01


def accommodated(t, kr, k1, settle, kd, W, quiet, expl2, first_pass, second_pass):
    """A consistent second pass (``(est, switches, discrete faults)``, tracked with
    the fault accommodated) spliced to the first pass from the onset's settling
    (:func:`splice`); or the first pass's modes, when they are consistent with the
    accommodated record too (away from both passes' switches: they differ then only
    in switch timings, which the first pass's residuals found as well as the second
    pass's guards do).

    Discrete faults: the second pass's from the detection ``kd`` on, once its
    filters settled on the accommodated model (``settle`` samples after the onset
    ``k1``; where the first pass's modes stand, only those raised in the mode the
    first pass reports at their time); the first pass's before the splice, and
    after it those the second pass raises too (on the same switch, decided within
    ``2 W + settle`` samples of the first pass's or of its own settling, whichever
    is later: the same disagreement, reported once, at the first pass's time).

    Notes
    -----
    A discrete fault is a judgement of one tracking's modes against the automaton:
    the report keeps those of the pass whose modes it reports at their time. From
    the splice on (a settling time before the onset), the first pass's filters do not
    know the fault, and a disagreement they raise is its effect when the second
    pass, whose filters know it, does not raise it (an actuator's bias read by the
    nominal filters as a contactor's switch, one sample after the onset and before
    the detection; the same contactor's disagreement five seconds later is another
    one); when the second pass raises it too, the fault accommodated does not
    explain it, and the first pass's is the earlier sight of it (a bypass stuck
    open, seen before a resistance fault that explains the rest of the record was
    isolated). The second pass's filters run on the accommodated model or input:
    its consistency is tested only from the onset's settling (:func:`quiet_samples`),
    and a disagreement it raised before is the transient of its filters at the
    change, as the detector pauses ``settle`` samples after every switch. Where the
    first pass's modes stand, a disagreement the second pass raised in another mode
    judges a sequence not reported (the starter's bypass, on the changed model of a
    starter section's resistance, in a mode the first pass is not in)."""
    first_est, first_switches, first_dfaults = first_pass
    est2, _, df2 = second_pass
    N = t.size
    k2 = min(N - 1, max(kd, k1 + settle))
    q1 = np.flatnonzero(quiet & quiet_samples(t, k1, settle, W, first_switches))
    if q1.size and explained(expl2, first_est, q1):
        t2 = float(t[k2])
        e1, e2 = np.asarray(first_est), np.asarray(est2)

        def shared(d_):
            k = min(N - 1, int(np.searchsorted(t, d_.time)))
            return bool(e1[k] == e2[k])

        ts = float(t[max(0, min(kr, k1) - settle)])
        later = [d_ for d_ in df2 if d_.time >= t2]
        # the same disagreement: the accommodated pass's on that switch, decided
        # within 2 W + settle samples (a switch the residuals find is decided up to
        # that long after it) of the first pass's or of the accommodated pass's
        # settling, whichever is later
        span = 2 * W + settle
        kept, seen = [], set()
        for d_ in first_dfaults:
            if d_.time >= ts:
                lo = max(float(d_.time), t2)
                hi = float(t[min(N - 1, int(np.searchsorted(t, lo)) + span)])
                same = next((i for i, e_ in enumerate(later)
                             if i not in seen and d_.candidate is not None
                             and e_.candidate == d_.candidate and lo <= e_.time <= hi), None)
                if same is None:
                    continue
                seen.add(same)
            kept.append(d_)
        return (list(first_est), list(first_switches),
                sorted(kept + [d_ for i, d_ in enumerate(later) if i not in seen and shared(d_)],
                       key=lambda d_: d_.time))
    return splice(t, kr, k1, settle, k2, first_est, first_switches, first_dfaults,
                  *second_pass)


def quiet_samples(t, k1, settle, W, switches):
    """Samples from ``k1``'s settling to the undecided tail, away from the switches
    (the detector's pauses)."""
    N = t.size
    quiet = np.zeros(N, dtype=bool)
    quiet[min(N, k1 + settle):max(0, N - undecided_tail(W))] = True
    for s_ in switches:
        k_, k0s = int(np.searchsorted(t, s_.time)), int(np.searchsorted(t, s_.onset))
        quiet[max(0, min(k0s, k_ - 2 * W) - W):k_ + settle] = False
    return quiet


def corrected_input(t, u, q, e):
    """The input the plant received under input ``q``'s estimated fault ``e`` (a
    copy of ``u``): the bias added, or times ``1 + g``, from the estimate's onset."""
    k1 = int(np.searchsorted(t, e["onset"]))
    u2 = np.array(u, dtype=float, copy=True)
    if e["kind"] == "bias":
        u2[k1:, q] += float(e["size"])
    else:
        u2[k1:, q] *= 1.0 + float(e["size"])
    return u2


def retrack_without(dg, t, u, y, w, dt, j, k0, csamp, ypred, W, missed, settle, nomode,
                    zfull, first_est, states, first_switches=(), first_dfaults=(),
                    prefer_first=False):
    """Mode tracking again, from ``k0`` on without output ``j`` (see run);
    ``prefer_first``: the first pass stands unless the other outputs prefer the new
    sequence significantly (else: unless they prefer the first pass)."""
    fl, sig = dg._reduced_banks(dt, j)
    if fl is None:
        return None
    N, m = y.shape
    keep = [c for c in range(m) if c != j]
    p = u.shape[1]
    wr = np.hstack([w[:, :p], y[:, keep], np.ones((N, 1))])
    ranges = np.ptp(y[:, keep], axis=0)
    sig = np.maximum(sig, 1e-6 * np.where(ranges > 0, ranges, 1.0)[None])
    from scipy.special import ndtri

    c = float(-ndtri(dg.options.alpha / (2.0 * max(N, 1))))
    cr, cf, yp, nm = csamp.copy(), csamp.copy(), ypred.copy(), nomode.copy()
    bad = np.zeros((N, len(fl)))
    base = getattr(dg, "_guard_bound", None)
    gb = None if base is None else base.copy()
    ov = np.zeros(ypred.shape)
    # the guards reading the faulty sensor read its estimate from the other outputs:
    # its uncertainty is the noise through the filter plus the tolerances' spread,
    # far above the sensor's own bound (a level estimated from a motor's current and
    # speed moves by a tenth of a metre from sample to sample): a guard on it holds
    # only where it holds over that whole bound (modes(estimated=))
    bj = np.zeros((N, len(fl)))
    sj = _estimate_noise(dg, dt, j, fl)
    # the reduced filters start where the full ones had not yet seen the fault:
    # the onset estimate may be a few samples late, and the full filter moves
    # towards a faulty reading within its time constant (a level stuck above a
    # guard's threshold would otherwise be carried into the open-loop estimate)
    ks = max(0, k0 - settle)
    for i, d in enumerate(fl):
        # from there, at the full filter's estimate (a part the other outputs do
        # not observe runs open loop from it)
        nur = np.zeros((N, m - 1))
        xs = np.zeros((N, d.n))
        nur[ks:], xs[ks:] = d.run(wr[ks:], states[i][ks])
        Ur = np.zeros_like(nur)
        Ur[ks:] = dg.options.margin * d.bound(xs[ks:], u[ks:])
        # costs over the other outputs (scaled to the same number of outputs):
        # from the filters that do not read the sensor, and the full filters'
        # costs without its term
        cr[ks:, i] = np.minimum((nur[ks:] / (sig[i] + Ur[ks:])) ** 2, 25.0).sum(axis=1) \
            * m / max(1, m - 1)
        cf[ks:, i] = (csamp[ks:, i] - zfull[ks:, i, j]) * m / max(1, m - 1)
        f = dg.filters[i]
        # guards reading the faulty sensor read its estimate from the others
        yp[ks:, i, j] = xs[ks:] @ f.C[j] + u[ks:] @ f.D[j]
        # ... and guards reading the other outputs read the full filter's one-step
        # prediction of each, which reads more data, unless its squared errors on
        # it over the last settling time (the span of a filter's pull by a reading,
        # or of its lag) exceed those of the filter that does not read the sensor by
        # the tracker's switch margin (in that output's noise variance): then the
        # latter's, and a guard on it holds only where it holds over the latter's
        # bound in excess of the full filter's (modes(over=)): nearly nothing where
        # the other outputs observe the output's state as well as the full filter
        # (a tank's level it reads itself, ~5 mm each), several times the full
        # filter's where the faulty sensor carried much of it (the paper's level
        # without the motor speed: 0.22 m against 0.03 m; read as a point it crossed
        # a 1.5 m threshold the level stopped 1 cm short of). The full filter's is
        # pulled towards the faulty reading where the outputs share a state (an engaged
        # clutch's load-shaft speed stuck at 320 rad/s held the motor-speed
        # prediction above the 250 rad/s opening threshold for 0.3 s after the motor
        # speed itself had crossed it), while the reduced filter's lags where the
        # faulty reading still carried what it lost (a converter's output voltage
        # stuck near its mean: the current's prediction from the current alone
        # stayed short of the hysteresis thresholds the current turns at)
        pr = y[ks:, keep] - nur[ks:]
        pf = ypred[ks:, i][:, keep]
        lead = (_trailing((y[ks:, keep] - pf) ** 2, settle) - _trailing(nur[ks:] ** 2, settle))
        better = lead / sig[i][None] ** 2 > switch_margin(settle, 1)
        yp[ks:, i, keep] = np.where(better, pr, pf)
        if gb is not None:
            br = Ur[ks:] + c * sig[i][None]
            bf = base[ks:, i][:, keep]
            gb[ks:, i, keep] = np.where(better, br, bf)
            ov[ks:, i, keep] = np.where(better, np.maximum(br - bf, 0.0), 0.0)
        bj[ks:, i] = dg.options.margin * estimate_spread(d, f, j, xs[ks:], u[ks:]) + c * sj[i]
        expl_i = np.abs(nur) <= Ur + c * sig[i]
        bad[:, i] = (~expl_i).sum(axis=1)
    nm[ks:] = bad[ks:].min(axis=1) > (m - 1) / 2

    # ... unless the guards on the point estimate are the only evidence and they
    # read it well enough: where the other outputs tell apart the modes a guard on
    # j separates (see _separable), the tracker finds the switches from their
    # residuals (near a guard that holds within the bound), and a guard on the
    # estimate's noise would only add switches that did not happen (the two tanks'
    # h1 from h2). Where they cannot, the guards decide alone: on the point
    # estimate when its bound b resolves the guards' band on j (2 b below the
    # narrowest gap between a threshold and the one back, see _band: it crosses a
    # threshold only within b of it, a timing error a fraction of the band, while a
    # guard held over the bound never fires on a signal that turns at the
    # threshold; a converter's current from its output voltage, b ~ 0.18 A in a
    # 0.5 A hysteresis band), over the bound when it does not (the guard out of the
    # band's top then holds loosely from theta_top - b on and the one out of its
    # bottom up to theta_bottom + b, both at once: the point estimate crosses the
    # thresholds on its own noise whatever the plant does; the paper's level from
    # the pump's current and speed, b ~ 0.7 m in a 0.7 m band)
    H = _band(dg, j)
    sure = H is not None and N - ks > W and (
        _separable(dg, j, cr, ks, W, m)
        or 2.0 * float(np.median(bj[ks:], axis=0).max()) >= H)

    def score(est):
        e = np.asarray(est)[ks:]
        return np.where(e >= 0, cr[ks:][np.arange(e.size), np.maximum(e, 0)], 25.0 * m)

    # of the mode sequences these costs give (and the first pass's), keep the
    # one the data the fault does not touch explain best: the least reduced-
    # filter cost from the onset on (a likelihood comparison)
    best, sbest, cbest = None, None, csamp
    for cs in (cr, cf):
        est, switches, dfaults = modes(dg, t, cs, windowed(cs, W), nm, yp, W, missed, m, settle,
                                       estimated=(j, ks, bj) if sure else None, bound=gb, over=ov)
        est, switches = drop_blips(t, est, switches, dg._by_guard, settle + W, dg._asked_guardless,
                                   dg._reflex)
        sc = score(est)
        if sbest is None or sc.sum() < sbest.sum():
            best, sbest, cbest = (est, switches, dfaults), sc, cs
    # each mode's filter runs free over the whole record: its estimate of the sensor
    # is that of a plant that stayed in the mode all along (a tank's level run open
    # loop through the other mode's periods drifts far off). Along the sequence just
    # tracked, the filters handed over at each switch estimate it for the plant that
    # switched: the guards read that estimate (with the active mode's bound) and the
    # modes are tracked once more on the same costs
    yj = switched_estimate(fl, dg.filters, wr, u, states, ks, best[0], j) if sure else None
    if yj is not None:
        ea = np.maximum(np.asarray(best[0]), 0)
        yp2 = yp.copy()
        yp2[ks:, :, j] = yj[ks:, None]
        bj2 = bj.copy()
        bj2[ks:] = bj[np.arange(ks, N), ea[ks:]][:, None]
        est, switches, dfaults = modes(dg, t, cbest, windowed(cbest, W), nm, yp2, W, missed, m, settle,
                                       estimated=(j, ks, bj2), bound=gb, over=ov)
        est, switches = drop_blips(t, est, switches, dg._by_guard, settle + W, dg._asked_guardless,
                                   dg._reflex)
        best = (est, switches, dfaults)
    # the first pass read the faulty sensor (its guards too): it stands only when
    # the other outputs prefer it significantly (a chi-square margin over the
    # samples where the two sequences differ); where they cannot tell the modes
    # apart, the sequence whose guards read the sensor-free estimate is the one
    # the automaton supports
    # before the re-tracking's start the first pass stands (its windowed
    # evidence corrections included): the result is spliced there
    est_r, sw_r, df_r = best
    est_r = np.concatenate([np.asarray(first_est)[:ks], np.asarray(est_r)[ks:]])
    ts = float(t[ks])
    best = (est_r.tolist(),
            [s_ for s_ in first_switches if s_.time < ts] + [s_ for s_ in sw_r
                                                             if s_.time >= ts],
            sorted([d_ for d_ in first_dfaults if d_.time < ts]
                   + [d_ for d_ in df_r if d_.time >= ts], key=lambda d_: d_.time))
    sbest = score(est_r)
    s1 = score(first_est)
    diff = np.asarray(first_est)[ks:] != est_r[ks:]
    nd = int(diff.sum())
    if nd == 0:
        return None
    gain = float(sbest[diff].sum() - s1[diff].sum())
    margin = 3.0 * math.sqrt(2.0 * nd * max(1, m - 1))
    if prefer_first:
        return best if gain < -margin else None
    return None if gain > margin else best


def _trailing(x, W):
    """Sums of ``x`` (N, k) over the ``W`` samples before each sample (not
    including it: what is known of a one-step prediction's errors when it is read)."""
    c = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    k = np.arange(x.shape[0])
    return c[k] - c[np.maximum(0, k - W)]


def _separable(dg, j, cs, ks, W, m):
    """Whether the per-sample mode costs ``cs`` (samples, modes) of the filters that
    do not read output ``j`` tell apart, from sample ``ks`` on, the two modes of
    every transition whose guard reads ``j``: each mode's ``W``-sample windowed cost
    is below the other's by more than the switch margin of
    :func:`~diagnosis.robust_modes.modes` somewhere (the residuals alone follow
    the switches both ways; a fault that inflates one mode's costs parts them one
    way only: a supply's bias read through a converter's voltage)."""
    from bondgraph.model import symbol

    names = dg.mode_names
    yj = symbol(dg.output_names[j])
    pairs = {(names.index(tr.source), names.index(tr.target))
             for tr in getattr(dg.automaton, "transitions", None) or ()
             if yj in tr.guard.expr.free_symbols and tr.source in names
             and tr.target in names}
    if not pairs or cs.shape[0] - ks <= W:
        return False
    c = np.cumsum(cs[ks:], axis=0)
    cw = c[W:] - c[:-W]
    margin = switch_margin(W, m)
    return all(min(float(np.max(cw[:, a] - cw[:, b])), float(np.max(cw[:, b] - cw[:, a])))
               > margin for a, b in pairs)


def _band(dg, j):
    """The narrowest band the automaton's guards leave on output ``j``: over the
    pairs of transitions ``a -> b`` and ``b -> a`` whose guards each have a relation
    linear in ``j`` alone (``y_j >= theta``), the least ``|theta_ab - theta_ba|``;
    ``inf`` when no such pair exists (no guard back), 0 when a guard on ``j`` has no
    such relation, None when no guard reads ``j`` (cached per output)."""
    key = ("guard-band", j)
    if key in dg._cache:
        return dg._cache[key]
    import sympy

    from bondgraph.model import symbol

    yj = symbol(dg.output_names[j])
    th: dict = {}
    for tr in getattr(dg.automaton, "transitions", None) or ():
        if yj not in tr.guard.expr.free_symbols:
            continue
        vals = []
        for rel in tr.guard.relations():
            g = sympy.expand(rel.lhs - rel.rhs)
            if g.free_symbols != {yj} or sympy.degree(g, yj) != 1:
                continue
            a = g.coeff(yj, 1)
            vals.append(float(-(g - a * yj) / a))
        th[(tr.source, tr.target)] = vals
    H = math.inf if th else None
    for (a, b), va in th.items():
        if not va:
            H = 0.0
        for vb in th.get((b, a), ()):
            for v in va:
                H = min(H, abs(v - vb))
    dg._cache[key] = H
    return H


def _estimate_noise(dg, dt, j, fl):
    """Standard deviation (per mode) of the reduced filters' estimate of output ``j``
    under the other outputs' sensor noise (the synthetic record of
    ``RobustDiagnoser._reduced_banks``; cached per sample period and output)."""
    key = ("without-estimate", round(dt, 15), j)
    if key not in dg._cache:
        keep = [c for c in range(len(dg.output_names)) if c != j]
        p = len(dg.input_names)
        L = int(min(20000, max(4000, 40 / (dg.rho * dt))))
        v = np.random.default_rng(7).standard_normal((L, len(keep))) * dg.noise_std[keep]
        wv = np.hstack([np.zeros((L, p)), v, np.zeros((L, 1))])
        dg._cache[key] = np.array([float((d.run(wv)[1][L // 10:] @ f.C[j]).std())
                                   for f, d in zip(dg.filters, fl)])
    return dg._cache[key]


def estimate_spread(d, f, j, xs, u):
    """``sum_k |delta_k| |s_k|`` (N,): the tolerances' first-order spread on filter
    ``d``'s estimate ``C_j xhat + D_j u`` of output ``j``, which ``d`` does not read.

    ``s_k = C_j e_k + dC_kj xhat + dD_kj u + D_j du_k``, with ``e_k`` the state
    error's sensitivity to parameter ``k`` by ``d``'s own recursion, from rest at the
    first sample (``f`` is the full-output mode filter ``d`` was reduced from: its
    rows ``j``).
    """
    N = xs.shape[0]
    if not d.bnames:
        return np.zeros(N)
    rows = {k: (dC, dD, du) for (k, _, _, _, dC, dD, du, _) in f.sens}
    J = np.array([np.concatenate([rows[k][0][j], rows[k][1][j], [float(f.D[j] @ rows[k][2])]])
                  for k in d.bnames]).reshape(len(d.bnames), 1, -1)
    v = np.hstack([xs, u, np.ones((N, 1))])
    H = f.C[[j]]
    if d.md is None:
        rs = modal_run(None, d.Phi, d.bG, H, J, v)
        return (np.abs(rs).transpose(0, 2, 1) @ d.bdelta)[:, 0]
    return spread(d.md, d.bG, H, J, d.bdelta, v)[:, 0]


def switched_estimate(fl, filters, wr, u, states, ks, est, j):
    """Output ``j``'s estimate (N,; zero before ``ks``) by the reduced filters ``fl``
    run along the mode sequence ``est`` from sample ``ks``, the state handed over at
    each switch (the one-step prediction of the mode left); None when the modes do
    not share one state vector (a hand-over would need a map between them).

    ``wr`` is ``[u, y without j, 1]``; the run starts at the full filter's estimate
    ``states[a][ks]`` of the mode ``a`` active there.
    """
    names = [tuple(f.states) for f in filters]
    if len(set(names)) != 1 or not names[0]:
        return None
    N = wr.shape[0]
    est = np.asarray(est)
    yj = np.zeros(N)
    a = int(est[ks]) if est[ks] >= 0 else 0
    x = states[a][ks]
    k = ks
    while k < N:
        a = int(est[k]) if est[k] >= 0 else a      # no mode explains: keep the last
        nxt = np.flatnonzero(est[k + 1:] != est[k])
        k1 = k + 1 + int(nxt[0]) if nxt.size else N
        _, xs = fl[a].run(wr[k:min(N, k1 + 1)], x)
        f = filters[a]
        yj[k:k1] = xs[:k1 - k] @ f.C[j] + u[k:k1] @ f.D[j]
        if k1 < N:
            x = xs[k1 - k]
        k = k1
    return yj


def guarded_size(dg, t, u, y, missing, dt, x0, q, onset, ks, f0, scale, c_tracked):
    """Input ``q``'s bias from ``onset`` that minimises the record's cost (from
    ``ks``, :func:`record_cost` handed over) along the modes the automaton's guards
    give on the biased input (:func:`~diagnosis.robust_guarded.guarded_modes`, the
    first pass's modes ``f0`` before ``ks``), when that cost is below
    ``c_tracked`` (the cost along the tracked modes at their best size), else None
    (also when the guards cannot give modes). The size search starts from
    :func:`rival_input`'s grid, ``+-2^k`` times ``scale`` (the input's largest
    magnitude), ``k = -3..3``, widened an octave at a time on the side where the
    grid's edge is its best point (a bias of 8 times the input is within the draws
    of a supply's fault: the buck's 106-117 V on a 12 V supply), then refined by
    bounded Brent between the best point's neighbours.

    Notes
    -----
    The widening stops at 2^12 times the input (no cost found there is believed:
    the record is then explained by an input no actuator delivers) or where the
    edge's cost is not finite. Where the best point is inside the first grid the
    search is :func:`rival_input`'s own."""
    from scipy.optimize import minimize_scalar

    from .robust_guarded import guarded_modes

    if f0[ks] < 0 or not (np.isfinite(u).all() and np.isfinite(y).all()):
        return None
    memo: dict = {}

    def cost(d):
        if d not in memo:
            u2 = corrected_input(t, u, q, {"onset": onset, "kind": "bias", "size": d})
            g = guarded_modes(dg, t, u2, y, dt, ks, f0, x0)
            if g is None:
                memo[d] = math.inf
            else:
                e2 = np.concatenate([f0[:ks], g[ks:]])
                memo[d] = float(record_cost(dg, t, u2, y, missing, dt, e2, ks, x0,
                                            handover=True).sum())
        return memo[d]

    grid = sorted(sg * scale * 2.0 ** k for k in range(-3, 4) for sg in (-1.0, 1.0))
    c = [cost(d) for d in grid]
    if not np.isfinite(c).any():
        return None
    i = int(np.argmin(c))
    # widened while an edge is the best point (its cost finite)
    while i in (0, len(grid) - 1) and math.isfinite(c[i]) \
            and abs(grid[i]) < scale * 2.0 ** 12:
        d = 2.0 * grid[i]
        if i == 0:
            grid.insert(0, d)
            c.insert(0, cost(d))
        else:
            grid.append(d)
            c.append(cost(d))
        i = int(np.argmin(c))
    lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
    minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                    options={"xatol": 1e-2 * abs(grid[i]), "maxiter": 8})
    d = min(memo, key=lambda d_: memo[d_])
    return d if memo[d] < c_tracked else None


def rival_input(dg, t, u, y, missing, x0, mode0, dt, e, j, est, kr, settle, kd, first_pass):
    """An actuator's bias against output ``j``'s estimate ``e`` when its corrected
    reading was not consistent (``est``: the modes the sensor hypothesis ended with):
    ``(est, switches, discrete faults, estimate)`` of the best input's bias whose
    record beats the sensor's, or None.

    For each input ``q`` with a bias hypothesis, its size ``d`` from ``e``'s onset
    minimises the raw record's cost along the modes tracked on the input it gives
    (:func:`~diagnosis.robust_modes.track` on ``u`` plus ``d``, spliced to the first
    pass; :func:`~diagnosis.robust_accommodate.record_cost` with the filter handed
    over at each switch): a grid of ``+-2^k`` times the input's largest magnitude,
    ``k = -3..3``, refined by bounded Brent. The sensor's cost is its corrected
    reading's along ``est``, handed over alike. The bias stands when its
    log-likelihood ratio over the record is above ``log(N / alpha)`` and its modes
    explain every output on 99 % of the quiet samples after the onset (the test of
    :func:`~diagnosis.robust_accommodate.retrack_input`); they are then the modes
    reported, provided the record along the modes tracked on the commanded input (no
    bias) is worse by the same level (an actuator's bias, not another mode sequence
    with a bias of nothing). The sensor's cost is that of its better kind of the two
    that remove the same level from the reading (:func:`~diagnosis.robust_accommodate.other_kind`);
    when that other kind's corrected reading is consistent, or when the modes do not
    share one state vector (no handed-over likelihood), no rival is tried. Both
    hypotheses have an onset and one size."""
    from scipy.optimize import minimize_scalar

    N = t.size
    if len({tuple(getattr(b.f, "states", ()) or ()) for b in dg._banks(dt)}) != 1:
        # the record's likelihood under a mode sequence is that of one filter handed
        # over at its switches; where the modes do not share one state vector each
        # mode's filter runs free, and its transients after a switch, not the
        # hypotheses, would decide
        return None
    k1 = int(np.searchsorted(t, e["onset"]))
    ks = max(0, min(kr, k1) - settle)
    cs = reading_cost(dg, t, u, y, missing, dt, j, e, est, ks, x0, handover=True)
    if cs is None:
        return None
    # the sensor's hypothesis at its best of the two kinds that remove the same level
    # from the reading (a gain fitted as a bias on a short window leaves a corrected
    # reading that is wrong away from that level: the rival must beat the sensor, not
    # the wrong kind)
    alt = other_kind(t, y, j, e)
    if alt is not None and retrack_corrected(dg, t, u, y, missing, x0, mode0, dt, j, alt, kr,
                                             settle, *first_pass, kd) is not None:
        # ... whose corrected reading is consistent: the sensor's single fault is not
        # in doubt, only the kind its window fitted
        return None
    ca = None if alt is None else reading_cost(dg, t, u, y, missing, dt, j, alt, est, ks, x0,
                                               handover=True)
    if ca is not None and float(ca.sum()) < float(cs.sum()):
        cs = ca
    level = math.log(max(N, 2) / dg.options.alpha)
    f0 = np.asarray(first_pass[0])
    best = None
    for q, name in enumerate(dg.input_names):
        lab = f"actuator:{name}"
        scale = float(np.max(np.abs(u[:, q]), initial=0.0))
        if (lab, "bias", name) not in dg.hyp or not scale > 0:
            continue
        memo: dict = {}

        def cost(d, q=q, memo=memo):
            if d not in memo:
                u2 = corrected_input(t, u, q, {"onset": e["onset"], "kind": "bias", "size": d})
                tr = track(dg, t, u2, y, missing, x0, mode0, dt)
                e2 = np.concatenate([f0[:ks], np.asarray(tr[17])[ks:]])
                memo[d] = (float(record_cost(dg, t, u2, y, missing, dt, e2, ks, x0,
                                             handover=True).sum()), tr)
            return memo[d][0]

        grid = sorted(sg * scale * 2.0 ** k for k in range(-3, 4) for sg in (-1.0, 1.0))
        i = int(np.argmin([cost(d) for d in grid]))
        lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
        minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-2 * abs(grid[i]), "maxiter": 8})
        d = min(memo, key=lambda d_: memo[d_][0])
        gain = 0.5 * float(cs.sum() - memo[d][0])
        # ... and the bias must be an actuator's fault: the record along the modes
        # tracked on the commanded input (no bias) significantly worse, by the same
        # level (else the rival is only another mode sequence, with a bias of nothing)
        if gain > level and 0.5 * (cost(0.0) - memo[d][0]) > level \
                and (best is None or gain > best[0]):
            best = (gain, lab, d, memo[d][1], memo[d][0], q, scale)
    if best is None:
        return None
    _, lab, d, tr, c_tracked, q, scale = best
    # ... and its modes explain the record as an accommodation's must (every output
    # explained by the active mode on 99 % of the quiet samples after the onset,
    # robust_accommodate.retrack_input's test)
    W, expl2, (est2, sw2, df2) = tr[9], tr[16], tr[17:]
    e2 = np.asarray(est2)
    idx = np.flatnonzero(quiet_samples(t, k1, settle, W, sw2))
    if not idx.size:
        return None
    if not explained(expl2, e2, idx):
        return None
    # the size: where the modes the automaton's guards give on the bias's predicted
    # outputs explain the record better than the tracked ones at their best, the size
    # of that profile (a segment shorter than the tracker's window is held in the
    # mode around it, and the cost along it is lowest at a wrong size); the modes
    # reported stay the tracked ones, and the distance between the two sizes is the
    # estimate's uncertainty bound
    size, bound = d, 0.0
    dgd = guarded_size(dg, t, u, y, missing, dt, x0, q, e["onset"], ks, f0, scale, c_tracked)
    if dgd is not None:
        size, bound = dgd, abs(dgd - d)
    # the sensor's estimate it replaces stays on offer as an alternative
    rest = [a for a in e.get("alternatives", []) if a.get("candidate") != lab]
    ea = {"candidate": lab, "kind": "bias", "size": size, "std": math.nan,
          "uncertainty_bound": bound, "onset": e["onset"], "unit": "signal units",
          "source": "record fit",
          "alternatives": [{k: v for k, v in e.items() if k != "alternatives"}] + rest}
    return splice(t, kr, k1, settle, kd, *first_pass, est2, sw2, df2) + (ea,)
