"""A sensor drift that began before the switches it made in the mode estimate
(:mod:`diagnosis.robust`'s isolation, after :func:`~diagnosis.robust_isolate.isolate`).

A drift on a reading the guards read moves the tracker's switches, and its excess
reaches the detector's bound long after its onset: the onset search along the
detector's mode segment (:func:`~diagnosis.robust_isolate.onset_search`) then dates
it at that segment's start. ``drift_along`` scores the drift along the estimate's
own modes from any onset (exact for a sensor fault); ``drift_taken`` decides whether
that drift replaces the estimate the isolation made.

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import math

import numpy as np

from .robust_accommodate import corrected_reading, retrack_corrected
from .robust_isolate import max_level
from .robust_modes import track, unguarded_before

__all__ = ["drift_along", "drift_taken"]


def drift_along(dg, t, u, nu, sig, tau, U, ia, states, banks, k0, kd, W, settle, only=None,
                gate=True, rivals=False, Ns=None):
    """A sensor drift that began before the estimated switches it made, or None.

    A drift on a reading the guards read moves the tracker's switches (a level read
    low closes the valve early in the estimate, the plant does not), and its excess
    reaches the detector's bound long after its onset: the detector's onset ``k0``
    then lies in a mode segment that started after the drift, and
    :func:`onset_search`'s drift onsets, on the segment's mode alone, cannot reach
    back past that segment's start ``s0``. A sensor fault adds to the reading
    whatever the plant does, and every mode's filter runs free on the whole record,
    so "output ``j`` drifts from ``k``, the modes as estimated" has an exact
    likelihood: each sample scored by its estimated mode's innovations less the
    drift's response of that mode's filter from ``k`` (from rest: the filters are
    linear and time-invariant), the estimate's own costs before ``k``, all on the
    same samples (to ``H = 2 (2 W + settle)`` after the detection, as
    :func:`onset_search`). Over onsets on a grid doubling back from ``k0`` by ``W``
    to the record's start, refined by halving steps, the best drift from before
    ``s0`` must beat the best from ``s0`` on, no fault, and every actuator's and
    parameter's fault along the same modes from any onset of the grid (the
    plant's response to it carried through the estimated segments, as
    :mod:`~diagnosis.robust_detectable` does, then each mode's filter's response
    to that output change), by the chi-square level of the maximum over the
    onsets and hypotheses tried (Bonferroni, as :func:`onset_search`'s span
    scan). A tank's outlet resistance raised before the switches it moved reads
    as a level drift along the estimate's modes, unless it competes there.

    ``only`` a drift hypothesis ``(label, "drift", output)``; ``gate=False``: its best
    fit from any onset, no test (the rate refitted on modes tracked again);
    ``rivals=True``: the best actuator's or parameter's fault instead (its cost
    ``J``); ``Ns`` the end of the samples scored (default as above), so that fits
    on different mode sequences are scored on the same samples.

    Returns
    -------
    dict or None
        The drift as an estimate (``candidate``, ``kind`` "drift", ``size`` (rate),
        ``std``, ``uncertainty_bound``, ``onset``) and its onset sample ``k``.

    Notes
    -----
    The modes are the estimate's, including the switches the drift moved, so the
    fitted rate is biased where they are wrong; the caller takes the drift only
    when the reading corrected by it is consistent (the modes tracked again on it
    explain that output, :func:`~diagnosis.robust_accommodate.retrack_corrected`).
    The actuator and parameter responses are to first order in the fault (a
    parameter's through the filter's state estimate), as in the minimal detectable
    sizes.
    """
    from .robust_detectable import _plant_response

    N = ia.shape[0]
    a0 = int(ia[kd])
    prev = np.flatnonzero(ia[:k0] != a0)
    if not prev.size and gate:
        return None
    s0 = int(prev[-1]) + 1 if prev.size else 0
    nxt = np.flatnonzero(ia[kd:] != a0)
    Ne = kd + (int(nxt[0]) if nxt.size else N - kd)
    Ns = min(Ne, kd + 2 * (2 * W + settle)) if Ns is None else int(Ns)
    drifts = [h for h in dg.hyp if h[0].startswith("sensor:") and h[1] == "drift"
              and (only is None or h == only)]
    if not drifts or Ns - k0 < 2:
        return None
    seg = np.arange(Ns)
    ie = ia[:Ns]
    w = 1.0 / (sig[ie] + U[seg, ie]) ** 2
    v = nu[seg, ie]
    vvw = (v * v * w).sum(axis=1)
    ce = np.concatenate([[0.0], np.cumsum(vvw)])
    tail = np.concatenate([np.cumsum(vvw[::-1])[::-1], [0.0]])
    tt = t[:Ns] - t[0]
    R = {h: np.stack([df.sensor_response(dg.output_names.index(h[2]), tt) for df in banks],
                     axis=1) for h in drifts}                           # (Ns, M, m)
    memo: dict = {}
    p_ = len(dg.input_names)
    others = []
    if rivals:
        for h in dg.hyp:
            if h[0].startswith("actuator:") and h[1] in ("bias", "gain"):
                others.append((h, "actuator", (dg.input_names.index(h[2]), h[1])))
            elif h[1] == "parameter" and any(h[2] in df.raw for df in banks):
                others.append((h, "component", h[2]))
    plant = {h: (kind, idx) for h, kind, idx in others}
    open_md: dict = {}

    def response(k, h):
        """(L, m): the response from k of each sample's estimated mode's filter."""
        L = Ns - k
        if h in R:
            return R[h][np.arange(L), ie[k:]]
        kind, idx = plant[h]
        dy = _plant_response(dg, banks, ie, k, Ns, kind, idx, u, states, open_md)
        wv = np.hstack([np.zeros((L, p_)), dy, np.zeros((L, 1))])
        rr = np.stack([df.innovations(wv) for df in banks], axis=1)    # (L, M, m)
        return rr[np.arange(L), ie[k:]]

    def score(k, h):
        if (k, h) not in memo:
            r = response(k, h)                                          # (L, m)
            den = float(np.sum(r * r * w[k:]))
            num = float(np.sum(r * v[k:] * w[k:]))
            J = float(ce[k] + tail[k]) - (num * num / den if den > 1e-300 else 0.0)
            memo[(k, h)] = (J, num / den if den > 1e-300 else 0.0, den, r)
        return memo[(k, h)]

    grid = {k0}
    g = W
    while k0 - g > 0:
        grid.add(k0 - g)
        g *= 2
    grid.add(0)

    def best_of(lo, hi, hyps=None):
        """The best (J, k, h) with onset in [lo, hi), refined by halving steps."""
        pts = sorted(k for k in grid if lo <= k < hi)
        if not pts:
            return None
        b = min((score(k, h)[0], k, h) for k in pts for h in (hyps or drifts))
        # the doubling grid is coarse far back: every W / 2 samples between the best
        # point's neighbours, then halving steps
        i = pts.index(b[1])
        left = pts[i - 1] if i > 0 else lo
        right = pts[i + 1] if i < len(pts) - 1 else hi - 1
        fine = max(1, W // 2)
        for k_ in range(left, right + 1, fine):
            if lo <= k_ < hi:
                J = score(k_, b[2])[0]
                if J < b[0]:
                    b = (J, k_, b[2])
        step = max(1, fine // 2)
        while step >= 1:
            k = b[1]
            for k_ in (k - step, k + step):
                if lo <= k_ < hi:
                    J = score(k_, b[2])[0]
                    if J < b[0]:
                        b = (J, k_, b[2])
            step //= 2
        return b

    tc0 = float(np.mean(tau[a0]))
    if rivals:
        rival = best_of(0, kd + 1, [h for h, _, _ in others]) if others else None
        return None if rival is None else {"candidate": rival[2][0], "J": rival[0],
                                           "tries": len(memo)}
    if gate:
        across = best_of(0, s0)
        within = best_of(s0, kd + 1)
        if across is None:
            return None
        chi = max_level(tc0, max(1, len(memo)))
        ref = min(float(ce[Ns]), within[0] if within is not None else math.inf)
        if not across[0] + chi < ref:
            return None
    else:
        across = best_of(0, kd + 1)
        if across is None:
            return None
    J, k, h = across
    _, d, den, r = score(k, h)
    bound = float(np.sum(np.abs(r) * U[seg[k:], ie[k:]] * w[k:])) / den
    return {"candidate": h[0], "kind": "drift", "size": d, "std": math.sqrt(tc0 / den),
            "uncertainty_bound": bound, "onset": float(t[k]), "unit": "signal units",
            "k": int(k), "key": h, "J": J, "Ns": Ns, "tries": len(memo)}


def drift_taken(dg, t, u, y, missing, x0, mode0, dt, nu, sig, tau, U, ia, states, banks, kdet,
                kd, k0, W, settle, est, switches, dfaults, estimate):
    """``(onset sample, estimate)`` of a sensor drift :func:`drift_along` dates before
    the detector's mode segment, when it replaces the isolation's ``estimate``; else
    None. It is taken when all of:

    1. the gate: it beats the same drift from the segment on, and no fault;
    2. the reading it corrects is consistent
       (:func:`~diagnosis.robust_accommodate.retrack_corrected`), the rate refitted
       on the modes tracked on the corrected reading up to 3 rounds (a fixed point);
    3. the drift on those modes beats every actuator's and parameter's fault along
       the first pass's modes on the same samples (a Bonferroni chi-square level);
    4. the ``estimate`` it replaces, when a sensor's, is another sensor's bias,
       drift or gain whose own corrected reading is not consistent.

    Notes
    -----
    Condition 3 keeps a tank's outlet resistance raised before the switches it moved
    (which reads as a level drift along the estimate's modes) a component fault;
    condition 4 keeps a sensor estimate that explains the record (the starter's vt
    drift run 871 was renamed a w drift without it), and this sensor's own estimate
    (the drift along modes the drift itself misled can date it a few samples before
    the segment, not at its onset: the two tanks' run 7, true onset 24.2 s, dated
    30.4 s, its valve's false opening at 24.8 s kept). Measured in
    ``docs/evaluation.md`` (sessions 17 and 18).
    """
    along = drift_along(dg, t, u, nu, sig, tau, U, ia, states, banks, kdet, kd, W, settle)
    if along is None:
        return None
    if estimate is not None and estimate["candidate"].startswith("sensor:"):
        if estimate["candidate"] == along["candidate"] \
                or estimate["kind"] not in ("bias", "drift", "gain"):
            return None
        je = dg.output_names.index(estimate["candidate"].split(":", 1)[1])
        kre = min(k0, unguarded_before(dg, t, switches, k0))
        if retrack_corrected(dg, t, u, y, missing, x0, mode0, dt, je, estimate, kre, settle,
                             est, switches, dfaults, kd) is not None:
            return None

    ja = dg.output_names.index(along["candidate"].split(":", 1)[1])
    Ns_a = along["Ns"]
    for _ in range(3):
        ka, key_a = along.pop("k"), along.pop("key")
        for x_ in ("J", "Ns", "tries"):
            along.pop(x_, None)
        kra = min(ka, unguarded_before(dg, t, switches, ka))
        redo_a = retrack_corrected(dg, t, u, y, missing, x0, mode0, dt, ja, along, kra, settle,
                                   est, switches, dfaults, kd)
        if redo_a is not None:
            # each hypothesis on its own modes, the same samples: the drift on the
            # modes its corrected reading gives, an actuator's or a parameter's fault
            # on the first pass's (the guards read a true reading there)
            e_a = np.asarray(redo_a[0])
            fit = drift_along(dg, t, u, nu, sig, tau, U, np.where(e_a >= 0, e_a, 0), states,
                              banks, kdet, kd, W, settle, only=key_a, gate=False, Ns=Ns_a)
            riv = drift_along(dg, t, u, nu, sig, tau, U, ia, states, banks, kdet, kd, W, settle,
                              rivals=True, Ns=Ns_a)
            if fit is not None and riv is not None:
                tc_ = float(np.mean(tau[int(ia[kd])]))
                n_ = fit["tries"] + riv["tries"]
                chi_ = max_level(tc_, n_)
                if not fit["J"] + chi_ < riv["J"]:
                    return None
            return ka, along
        # the rate was fitted on the modes the drift misled: again on the modes
        # tracked on the reading it corrects
        y2 = corrected_reading(t, y, ja, along)
        if y2 is None:
            return None
        *_, e2, _, _ = track(dg, t, u, y2, missing, x0, mode0, dt)   # (est, switches, dfaults) last
        e2 = np.asarray(e2)
        again = drift_along(dg, t, u, nu, sig, tau, U, np.where(e2 >= 0, e2, 0), states, banks,
                            kdet, kd, W, settle, only=key_a, gate=False)
        if again is None or (again["k"] == ka and again["size"] == along["size"]):
            return None
        along = again
    return None
