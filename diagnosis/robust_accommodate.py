"""Fault accommodation of the robust method: the modes tracked again after a
sensor is isolated, on its corrected reading (``retrack_corrected``) or without it
(``retrack_without``), spliced to the first pass before the fault.

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import math

import numpy as np

from .robust_modes import drop_blips, modes, track

__all__ = ["retrack_corrected", "retrack_without"]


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
    d = float(e["size"])
    if not math.isfinite(d) or (e["kind"] == "gain" and d >= 1.0):
        return None
    y2 = y.copy()
    if e["kind"] == "bias":
        y2[k1:, j] -= d
    elif e["kind"] == "drift":
        y2[k1:, j] -= d * (t[k1:] - t[k1])
    else:
        # the gain hypothesis adds d times the reading: y_true = (1 - d) y
        y2[k1:, j] *= 1.0 - d
    tr = track(dg, t, u, y2, missing, x0, mode0, dt)
    expl2, (est2, sw2, df2), W = tr[16], tr[17:], tr[9]
    # the corrected reading must be consistent: output j explained by the active
    # mode away from switches (the detector's pauses) after the onset's settling;
    # a wrong kind or size (a bias fitted to a gain on a short window) or a fault
    # that is not this sensor's leaves it unexplained, and the modes are then
    # tracked without the sensor instead
    N = t.size
    e2 = np.asarray(est2)
    quiet = np.zeros(N, dtype=bool)
    quiet[min(N, k1 + settle):max(0, N - 2 * W)] = True
    for s_ in sw2:
        k_, k0s = int(np.searchsorted(t, s_.time)), int(np.searchsorted(t, s_.onset))
        quiet[max(0, min(k0s, k_ - 2 * W) - W):k_ + settle] = False
    idx = np.flatnonzero(quiet & (e2 >= 0))
    if idx.size and float(np.mean(~expl2[idx, e2[idx], j])) > 0.01:
        return None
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
        expl_i = np.abs(nur) <= Ur + c * sig[i]
        bad[:, i] = (~expl_i).sum(axis=1)
    nm[ks:] = bad[ks:].min(axis=1) > (m - 1) / 2

    def score(est):
        e = np.asarray(est)[ks:]
        return np.where(e >= 0, cr[ks:][np.arange(e.size), np.maximum(e, 0)], 25.0 * m)

    # of the mode sequences these costs give (and the first pass's), keep the
    # one the data the fault does not touch explain best: the least reduced-
    # filter cost from the onset on (a likelihood comparison)
    best, sbest = None, None
    for cs in (cr, cf):
        cost = np.cumsum(cs, axis=0)
        cost = cost - np.vstack([np.zeros((W, cs.shape[1])), cost[:-W]])
        est, switches, dfaults = modes(dg, t, cs, cost, nm, yp, W, missed, m, settle)
        est, switches = drop_blips(t, est, switches, dg._by_guard, settle + W)
        sc = score(est)
        if sbest is None or sc.sum() < sbest.sum():
            best, sbest = (est, switches, dfaults), sc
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
