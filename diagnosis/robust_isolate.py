"""Isolation and estimation of the robust method (:mod:`diagnosis.robust`): the
fault's onset and the plant's mode from it (``onset_search``), then the GLR fit
of every hypothesis over growing windows, the candidates over time and the
estimate of the best (``isolate``); a parameter fault's size by the model itself
rather than its first-order sensitivity (``refine_parameter``).

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import math

import numpy as np

from .robust_filters import DFilter, numeric_abcd, parameter_value
from .robust_hypotheses import key_target, responses

__all__ = ["onset_search", "isolate", "refine_parameter", "shifted_fit", "max_level"]


def onset_search(dg, t, u, y, nu, sig, tau, U, ia, states, k0, kd, W, settle,
                  switches, banks, ok, ramps=True):
    """The fault's onset and the plant's mode from it, ``(k0, ia)`` for the GLR.

    The detector's onset (the CUSUM's last zero) cannot lie inside a pause of the
    detection around a switch, and a fault the tracker took for a switch (a level
    sensor's bias that makes its guard hold, or that another mode's filter absorbs)
    starts before that switch, while the plant stayed in the mode before it. When
    the ``H = 2 (2 W + settle)`` samples before the detector's onset hold a pause
    or an estimated switch, over onsets ``k`` there (every ``W`` samples and at
    every estimated switch's onset) and every mode ``a`` the estimate visits from
    there to the detection, the hypothesis "a single fault from ``k`` with the
    plant in ``a``" is scored over the samples up to ``H`` after the detection (or
    the end of the detection's segment) by the weighted least-squares cost of the
    best fault hypothesis (the isolation's responses and weights) plus the
    estimate's own cost before ``k``: a likelihood over the same samples for every
    hypothesis. Where ``a`` denies an estimated switch only sensor faults compete:
    a sensor fault can make the tracker switch while the plant did not (its guard
    read the faulty reading, or another mode's filter absorbed it); a switch an
    actuator or parameter fault caused is real, and a parameter step on the wrong
    mode would mimic the right one (a valve's resistance rising is the valve
    closing). The detector's onset on the estimate's mode stands unless another
    one is better by the isolation's chi-square margin. Returns the onset and the
    mode sequence with ``ia[k:end] = a`` (``end`` the end of the detection's
    segment).
    """
    dg._ramp = None          # the drift hypothesis an onset was chosen for
    N = ia.shape[0]
    a0 = int(ia[kd])
    nxt = np.flatnonzero(ia[kd:] != a0)
    Ne = kd + (int(nxt[0]) if nxt.size else N - kd)
    H = 2 * (2 * W + settle)
    kb = max(0, k0 - H)
    Ns = min(Ne, kd + H)
    if Ns - k0 < 2:
        return k0, ia
    plain = kb >= k0 or (ok[kb:k0].all() and (ia[kb:kd + 1] == a0).all())
    cand = {k0} if plain else set(range(kb, k0, max(1, W))) | {k0}
    # the CUSUM's last zero dates a step early by the noise that kept the sum above
    # zero before it (a sample or a few): the onset is also searched forward, up to
    # the detection or W samples, every sample (the GLR's onset over the same samples)
    fwd = set(range(k0 + 1, min(kd, k0 + W) + 1))
    cand |= fwd
    if not plain:
        for s in switches:
            ko = int(np.searchsorted(t, s.onset))
            if kb <= ko <= kd:
                cand.add(min(ko, k0))
    # a drift's excess reaches the detector's bound only after the ramp has grown
    # to it: its last CUSUM zero is late by the time the ramp takes to get there,
    # however long (a slow drift, hundreds of samples). Drift onsets are searched
    # back along the estimate's mode segment, on a grid doubling from W, with the
    # drift hypotheses only (the other kinds step at their onset, and the detector
    # dates a step to within a few samples)
    prev = np.flatnonzero(ia[:k0] != a0)
    s0 = int(prev[-1]) + 1 if prev.size else 0
    # (not for a frozen reading: the detector dates it to the sample)
    ramp = set()
    g = W
    while ramps and k0 - g > s0:
        ramp.add(k0 - g)
        g *= 2
    if ramps and k0 - s0 > W:
        ramp.add(s0)
    ramp -= cand
    if plain and not ramp and not fwd:
        return k0, ia
    kb = min([kb] + sorted(ramp))
    seg = np.arange(kb, Ns)
    ie = ia[kb:Ns]
    we = 1.0 / (sig[ie] + U[seg, ie]) ** 2
    ce = np.concatenate([[0.0], np.cumsum((nu[seg, ie] ** 2 * we).sum(axis=1))])
    L = Ns - kb
    one, tt = np.ones(L), t[kb:Ns] - t[kb]
    shifts: dict = {}

    def score(k, a, only=None, drifts=False):
        """(cost, best hypothesis) of a fault from ``k`` with the plant in ``a``
        (sensor drifts only with ``drifts``)."""
        df = banks[a]
        if a not in shifts:
            # responses to faults that do not depend on the signals (a filter
            # from rest is time-invariant): computed once from kb, shifted
            sh = {}
            for h in dg.hyp:
                if h[0].startswith("sensor:") and h[1] in ("bias", "drift"):
                    j = dg.output_names.index(h[2])
                    sh[h[:2]] = df.sensor_response(j, one if h[1] == "bias" else tt)
                elif h[0].startswith("actuator:") and h[1] == "bias":
                    sh[h[:2]] = df.actuator_response(dg.input_names.index(h[2]), one)
            shifts[a] = sh
        sh = shifts[a]
        o = k - kb
        v = nu[k:Ns, a]
        w = 1.0 / (sig[a][None] + U[k:Ns, a]) ** 2
        vw = v * w
        alter = bool((ia[k:kd + 1] != a).any())
        rs = {h: r[:L - o] for h, r in sh.items()
              if (not alter or h[0].startswith("sensor:")) and (only is None or h == only)
              and (not drifts or h[1] == "drift")}
        if not drifts and (only is None or only not in sh):
            rs.update(responses(dg, df, t[k:Ns], u[k:Ns], y[k:Ns], states[a][k:Ns],
                                      skip=set(sh), sensors_only=alter, only=only))
        red, key = 0.0, None
        for h, r in rs.items():
            if only is not None and h != only:
                continue
            den = float(np.sum(r * r * w))
            if den > 1e-300:
                x = float(np.sum(r * vw)) ** 2 / den
                if x > red:
                    red, key = x, h
        return float(ce[o]) + float(np.sum(v * vw)) - red, key

    best, J0 = None, None
    for a in sorted({int(x) for x in ia[kb:kd + 1]}):
        for k in sorted(cand):
            J, key = score(k, a)
            if best is None or J < best[0]:
                best = (J, k, a, key)
            if k == k0 and a == a0:
                J0 = J
    # a step's likelihood peaks at its onset sample, the more sharply the larger the
    # step (an onset one sample off leaves the whole step on that sample's
    # innovation, and a fault the size of a drivetrain's speed bias costs more there
    # than a wrong mode over hundreds of samples): the grid above, W samples apart,
    # can miss it by more than any other hypothesis's misfit. The step responses
    # (sensor and actuator biases: they do not depend on the signals) are scored at
    # every onset of the grid's span, all at once (a correlation of each response
    # with the weighted innovations). Not a drift's: a ramp starts from zero, so an
    # onset a few samples off costs it little, and the grid refined to the sample
    # below finds it. The best of the scan is the best of many onsets (every sample
    # of the span, correlated): it must beat the detector's onset by the chi-square
    # level of the maximum over them (Bonferroni over the span's onsets), where the
    # grid's best keeps the fit's margin
    span = np.arange(min(cand), max(cand) + 1)
    bs = None
    for a in sorted({int(x) for x in ia[kb:kd + 1]}):
        sh = shifts[a]
        v = nu[kb:Ns, a]
        w = 1.0 / (sig[a][None] + U[kb:Ns, a]) ** 2
        vw = v * w
        tail = np.concatenate([np.cumsum((v * vw).sum(axis=1)[::-1])[::-1], [0.0]])
        os_ = span - kb
        # whether mode a from k denies an estimated switch before the detection
        alter = np.array([bool((ia[k:kd + 1] != a).any()) for k in span])
        for h, r in sh.items():
            sens = h[0].startswith("sensor:")
            if h[1] != "bias" or (alter.all() and not sens):
                continue
            num, den = shifted_fit(vw, w, r)
            nu_, de_ = num[os_], den[os_]
            red = np.where(de_ > 1e-300, nu_ ** 2 / np.where(de_ > 1e-300, de_, 1.0), 0.0)
            J = ce[os_] + tail[os_] - red
            if not sens:
                J = np.where(alter, np.inf, J)
            i = int(np.argmin(J))
            if bs is None or J[i] < bs[0]:
                bs = (float(J[i]), int(span[i]), a, h)
    drift = False        # whether the best is a drift from the doubling grid below
    for k in sorted(ramp):
        J, key = score(k, a0, drifts=True)
        if key is not None and (best is None or J < best[0]):
            best, drift = (J, k, a0, key), True

    tc0 = float(np.mean(tau[a0]))
    chi = 6.63 * tc0
    chi_s = max_level(tc0, span.size)
    if J0 is None:
        return k0, ia
    grid_ok = best is not None and best[3] is not None and best[0] + chi < J0
    if bs is not None and bs[0] + chi_s < J0 and (not grid_ok or bs[0] < best[0]):
        best, drift = bs, False
    elif not grid_ok:
        return k0, ia
    _, k, a, key = best
    dg._ramp = key if drift else None
    if drift:
        # a doubling grid: the onset by halving steps around the best point
        grid = sorted(ramp | {k0})
        i = grid.index(k)
        step = max(1, (grid[i + 1] - grid[i - 1] if i > 0 else grid[i + 1] - k) // 4)
        while step >= 1:
            for k_ in (k - step, k + step):
                if s0 <= k_ < kd:
                    J, _ = score(k_, a, only=key)
                    if J < best[0]:
                        best = (J, k_, a, key)
            k = best[1]
            step //= 2
    else:
        # the grid is W samples apart: the onset to the sample, on the best hypothesis
        for k_ in range(max(kb, k - W + 1), min(kd, k + W)):
            J, _ = score(k_, a, only=key)
            if J < best[0]:
                best = (J, k_, a, key)
    _, k, a, _ = best
    out = ia.copy()
    out[k:Ne] = a
    return k, out


def shifted_fit(vw, w, r):
    """The least-squares sums of a response ``r`` (L, m) started at every offset:
    ``(num, den)`` (L,), ``num[o] = sum_{i < L - o} sum_j r[i, j] vw[o + i, j]`` and
    ``den[o] = sum_{i < L - o} sum_j r[i, j]^2 w[o + i, j]``, with ``vw`` the weighted
    innovations ``nu w`` and ``w`` the weights over the same L samples: a fault whose
    response from rest is ``r`` and that starts ``o`` samples in has the size
    ``num / den`` and takes ``num^2 / den`` from the cost of the samples from there
    (correlations, ``O(L^2 m)``)."""
    L = r.shape[0]
    num = np.zeros(L)
    den = np.zeros(L)
    for j in range(r.shape[1]):
        num += np.correlate(vw[:, j], r[:, j], "full")[L - 1:]
        den += np.correlate(w[:, j], r[:, j] ** 2, "full")[L - 1:]
    return num, den


def isolate(dg, t, u, y, nu, sig, tau, Ua, ia, states, k0, kd, dt, stuck):
    m = y.shape[1]
    dg._fit_len = 0            # the samples of the window the estimate is fitted on
    dg._fit_cut = False        # whether the fit window stopped before its end (below)
    dg._fit_misfit = math.inf  # the estimate's cost over its window's noise level (<= 1: explained)
    a = int(ia[kd])
    f = dg.filters[a]
    df = dg._banks(dt)[a]
    # the hypotheses' responses hold while mode a is active: the window ends at
    # the next estimated switch (the filter of another mode responds otherwise)
    nxt = np.flatnonzero(ia[kd:] != a)
    N = kd + (int(nxt[0]) if nxt.size else len(ia) - kd)
    t, u, y, Ua = t[:N], u[:N], y[:N], Ua[:N]
    L = N - k0
    # the tolerances leave a slowly varying offset on the innovations: take the
    # level just before the onset (same mode) as the baseline of the fit
    pre = np.flatnonzero(ia[:k0] != a)
    b0 = int(pre[-1]) + 1 if pre.size else 0
    nb = max(0, min(k0 - b0, int(round(10.0 / (dg.rho * dt)))))   # 10 time constants
    base = nu[k0 - nb:k0, a].mean(axis=0) if nb >= 5 else np.zeros(m)
    ν = nu[k0:N, a] - base
    # weights: the fault-free spread of the innovations, noise plus what the
    # tolerances leave (a fit by noise alone reads the mismatch as evidence)
    wgt = 1.0 / (sig[a][None] + Ua[k0:N]) ** 2
    resp = responses(dg, df, t[k0:N], u[k0:N], y[k0:N], states[a][k0:N])
    # GLR fit over growing windows: candidates over time
    marks = sorted({kd - k0 + 1} | {int(x) for x in np.geomspace(max(2, kd - k0 + 1), L, 8)})
    candidates = []
    est = est_ok = None
    est_misfit = ok_misfit = math.inf
    keys = list(resp)
    if not keys:
        return candidates, est
    # every window at once: running sums over time of <phi, phi>, <phi, nu>, <nu, nu>
    # (weighted); the least-squares size d = num / den, cost J = S_nn - num d
    Rs = np.stack([resp[k_] for k_ in keys])                    # (H, L, m)
    cden = np.cumsum((Rs * Rs * wgt).sum(axis=2), axis=1)
    cnum = np.cumsum((Rs * ν[None] * wgt).sum(axis=2), axis=1)
    cvv = np.cumsum((ν * ν * wgt).sum(axis=1))
    tc = float(np.mean(tau[a]))
    chi = 6.63 * tc
    pref = {"bias": 0, "parameter": 0, "drift": 1, "gain": 2}
    # the window grows while one single fault in mode a explains it: a fault the
    # tracker took for a switch (or a switch it missed because of the fault) ends
    # mode a's validity inside the window, and a longer window then fits whatever
    # hypothesis absorbs the other mode's dynamics (a w2 gain for the engaged
    # clutch the w1 fault hid). The window stops growing where its best cost rises
    # faster than its own rate so far (at least the noise level, 1 per weighted
    # output sample) allows, by a false-alarm level over the marks, AND the longer
    # window is not explained at the noise level by any hypothesis (a wrong kind
    # first, the right one on the longer window, still counts as explained), AND the
    # hypothesis that leads there never led a shorter window: one that already
    # explained the data best before the rise is the fault the rise reveals (a gain
    # on a reading that starts to move), a new leader is the other mode's dynamics.
    # Before the filters have settled the rate is the onset's transient: no test.
    from scipy.special import ndtri

    def finite_gain(key, d, den):
        """Whether a fitted kind is a fault of finite size: a sensor gain's fit reads
        the fault as ``d'`` times the reading (``d' = g / (1 + g)``), and ``d'`` within
        the GLR's margin of 1 says the reading carries no significant share of the true
        signal (the gain is unbounded: a reading that is all fault, whatever mode the
        filter is in, not a gain of the reading)."""
        return not _sensor_gain(key) \
            or (1.0 - float(d)) ** 2 * float(den) > chi

    # output j's weighted noise energy over the first L samples, per output
    cnoise = np.cumsum(wgt * sig[a][None] ** 2, axis=0)

    def noise_share(key, d, Lk):
        """What a sensor gain fitted at ``d'`` takes from its own reading's noise."""
        if not _sensor_gain(key):
            return 0.0
        jj = dg.output_names.index(key_target(key, dg.hyp))
        return float(d) * (2.0 - float(d)) * float(cnoise[Lk - 1, jj])

    def estimate_of(lab, Lk, dd, JJ, den, valid, order):
        """The estimate of label ``lab`` over the first ``Lk`` samples and its misfit
        (its cost over the window's noise level, <= 1: explained)."""
        # of the best label's kinds that fit as well (within the GLR's chi-square
        # margin: the data do not tell them apart), the simplest: a bias before a
        # drift before a gain (a gain on a steady signal is a bias). A kind that
        # fits better by more than the margin is the estimate, however collinear its
        # response is with a simpler kind's: that is the likelihood ratio of the two
        # over the window (a two-parameter fit would reject the simpler kind alone).
        kinds = [o_ for o_ in order if keys[valid[o_]][0] == lab]
        fin = [o_ for o_ in kinds if finite_gain(keys[valid[o_]], dd[o_], den[valid[o_]])]
        pool = fin or kinds
        # a sensor gain's regressor is the reading, noise and all: at its fit d' it
        # cancels d' (2 - d') of output j's own noise energy E_j (its residual noise
        # is (1 - d') times the reading's), which no other kind can. Its cost as the
        # others' (expected noise energy under its own truth) adds that back
        Jc = {o_: float(JJ[o_]) + noise_share(keys[valid[o_]], dd[o_], Lk) for o_ in pool}
        pool = sorted(pool, key=lambda i_: Jc[i_])
        jt = Jc[pool[0]]
        same = [o_ for o_ in pool if Jc[o_] <= jt + chi]
        # ... and every kind whose cost is the noise's alone (the weighted noise
        # energy E over the window, by the false-alarm level): the data then hold no
        # evidence for the more complex kind beyond what the tolerances leave
        en = float(cnoise[Lk - 1].sum())
        same += [o_ for o_ in pool if o_ not in same
                 and Jc[o_] <= en + cfit * math.sqrt(2.0 * tc * en) + chi]
        nl = float(Lk * m)
        level = nl + cfit * math.sqrt(2.0 * tc * nl) + chi
        o_ = min(same, key=lambda i_: (pref.get(keys[valid[i_]][1], 3), JJ[i_]))
        key, d, dn = keys[valid[o_]], float(dd[o_]), float(den[valid[o_]])
        misfit = float(JJ[o_]) / level
        std = math.sqrt(tc / dn)
        bias = float(np.sum(np.abs(resp[key][:Lk]) * Ua[k0:k0 + Lk] * wgt[:Lk])) / dn
        share = None
        if _sensor_gain(key):
            # the response is d' times the reading y = (1 + g) x (the true x is not
            # known): d' = g / (1 + g), the gain g = d' / (1 - d'), its std and bound
            # through dg/dd' = 1 / (1 - d')^2
            share = d
            jac = 1.0 / (1.0 - d) ** 2 if d != 1.0 else math.inf
            d, std, bias = (d / (1.0 - d) if d != 1.0 else math.inf), std * jac, bias * jac
        est = {"candidate": key[0], "kind": key[1], "size": d, "std": std,
               "uncertainty_bound": bias, "onset": float(t[k0]),
               "unit": "relative change" if key[1] in ("gain", "parameter") else "signal units"}
        if _sensor_gain(key):
            # a gain on a slowly varying signal is read as the bias it amounts to
            jj = dg.output_names.index(key_target(key, dg.hyp))
            if share is not None:
                est["equivalent_bias"] = share * float(np.mean(y[k0:k0 + Lk, jj]))
                est["reading_share"] = share
        if key[1] == "parameter":
            p0 = f.sens[[s_[0] for s_ in f.sens].index(key_target(key, dg.hyp))]
            est["parameter"] = p0[0]
            est["nominal"] = p0[7]
            est["absolute"] = d * p0[7]
        return est, misfit

    cfit = float(-ndtri(dg.options.alpha / len(marks)))
    settle = max(1, int(round((dg.options.settle or 5.0 / dg.rho) / dt)))
    prev, led, was_fine = None, set(), False
    for Lk in marks:
        den, num = cden[:, Lk - 1], cnum[:, Lk - 1]
        valid = np.flatnonzero(den > 1e-300)
        if not valid.size:
            continue
        dd = num[valid] / den[valid]
        JJ = cvv[Lk - 1] - num[valid] * dd
        order = np.argsort(JJ, kind="stable")
        Jmin = float(JJ[order[0]])
        if prev is not None and prev[1] >= settle:
            rate = (Lk - prev[1]) * max(float(m), prev[0] / prev[1])
            nl = float(Lk * m)
            if Jmin - prev[0] > rate + cfit * math.sqrt(2.0 * tc * rate) + chi \
                    and Jmin > nl + cfit * math.sqrt(2.0 * tc * nl) + chi \
                    and keys[valid[order[0]]][0] not in led:
                dg._fit_cut = True
                break
        # the rate so far is the last window's that a single fault explained at the
        # noise level, once one has: a longer one that none explains (the plant
        # switched, unseen) would license any rise after it (a drivetrain w1 gain's
        # window at 1.5 M on 3 924 weighted samples let a w2 gain lead the next one
        # at 2.5 M). Before any is explained (a large parameter change, which its
        # first-order response misfits by itself) the rate is the window's own
        fine = Jmin <= Lk * m + cfit * math.sqrt(2.0 * tc * Lk * m) + chi
        if fine or not was_fine:
            prev = (Jmin, Lk)
        was_fine = was_fine or fine
        dg._fit_len = Lk
        led.add(keys[valid[order[0]]][0])
        labels = []
        for o_ in order:
            if JJ[o_] > Jmin + chi:
                break
            lab = keys[valid[o_]][0]
            if lab not in labels:
                labels.append(lab)
        for j in stuck:
            lab = f"sensor:{dg.output_names[j]}"
            labels = [lab] + [x for x in labels if x != lab]
        candidates.append((float(t[min(N - 1, k0 + Lk - 1)]), labels))
        top = keys[valid[order[0]]][0]
        est, misfit = estimate_of(top, Lk, dd, JJ, den, valid, order)
        explained = misfit <= 1.0
        est_misfit = misfit
        win = (labels, Lk, dd, JJ, den, valid, order)
        if explained:
            est_ok, ok_misfit = est, misfit
        if Lk >= L:
            break
    if est_ok is not None and est is not None and est is not est_ok \
            and est["kind"] != "parameter" and est_ok["candidate"] == est["candidate"]:
        # the size of the longest window its kind explains at the noise level: a
        # longer one no fit explains holds what a single fault of the mode does not
        # (the mode left, a switch missed), and the kind that absorbs the most of it
        # is not the fault's (a sensor bias read as a sign-inverting gain). Not for a
        # parameter: its first-order response misfits a large change by itself
        est, est_misfit = est_ok, ok_misfit
    if est is not None:
        dg._fit_misfit = est_misfit
    Lf = max(dg._fit_len, 2)

    def refined(e):
        if e["kind"] != "parameter":
            return e
        got = refine_parameter(dg, a, key_target((e["candidate"], "parameter"), dg.hyp),
                               e["size"], e["std"], tc, u[k0:k0 + Lf], y[k0:k0 + Lf],
                               states[a][k0], base, wgt[:Lf], dt)
        if got is not None:
            e["linear_size"] = e["size"]
            e["size"], e["std"] = got
            e["absolute"] = e["size"] * e["nominal"]
        return e

    if est is not None:
        est = refined(est)
    if stuck and est is not None:
        j = stuck[0]
        est = {"candidate": f"sensor:{dg.output_names[j]}", "kind": "stuck",
               "size": float(y[kd, j]), "std": 0.0, "uncertainty_bound": 0.0,
               "onset": float(t[k0]), "unit": "reading"}
    elif est is not None:
        # the other candidates the final window cannot tell from the best (within the
        # GLR's chi-square margin: a group the signature matrix calls non-isolable,
        # or evidence still too short) get their own size under their own hypothesis,
        # on the same window: which of them is the fault the data do not say, how
        # large it is if it is that one they do
        labels, Lw, dd, JJ, den, valid, order = win
        est["alternatives"] = [refined(estimate_of(lab, Lw, dd, JJ, den, valid, order)[0])
                               for lab in labels if lab != est["candidate"]]
    return candidates, est


def refine_parameter(dg, a, name, d0, std, tc, u, y, x0, base, wgt, dt):
    """A parameter fault's relative size by the model itself: ``(size, std)`` or None.

    The GLR fit reads a parameter change through the innovations' first-order
    sensitivity, which holds for small changes only: a load resistance R that enters
    the equations as 1/R and doubles reads as a conductance change of -50 %, so the
    fit gives d/(1 + d) (0.6 for +150 %), and the state the change drives away from
    the nominal trajectory adds its own second-order terms. Here the size is the
    ``d`` whose model (mode ``a``'s matrices with ``name`` at ``(1 + d)`` times its
    nominal value, its own predictor gain) leaves the least weighted innovations
    over the fit's window (``u``, ``y`` from the onset, the filter started at the
    nominal filter's estimate ``x0`` there, the pre-onset baseline ``base`` removed,
    weights ``wgt``: the GLR's own cost): a grid over multiples of the first-order
    size ``d0`` (its sign), refined by bounded Brent between the best point's
    neighbours. The std is the cost's curvature there (``J'' = 2 <phi, phi>_w``,
    times the innovations' correlation time ``tc``). None when no ``d`` fits better
    than ``d0`` (then the first-order estimate stands).
    """
    from scipy.optimize import minimize_scalar

    if not math.isfinite(d0) or d0 == 0.0:
        return None
    import copy

    f = dg.filters[a]
    ss = dg._models[f.name]
    v0 = float(parameter_value(ss, name, dg.params))
    w = np.hstack([u, y, np.ones((u.shape[0], 1))])

    def cost(d):
        g = copy.copy(f)
        A, B, C, D = (np.atleast_2d(np.asarray(M, float))
                      for M in numeric_abcd(ss, {**dg.params, name: v0 * (1.0 + d)}))
        g.A, g.B, g.C, g.D, g.sens = A, B, C, D, []
        try:
            df = DFilter(g, dt, dg.rho)
        except Exception:   # noqa: BLE001 - no stable observer for that value
            return math.inf
        r = df.run(w, x0)[0] - base
        return float(np.sum(r * r * wgt))

    J0 = cost(d0)
    # the parameter stays positive: d > -1
    grid = sorted({max(-0.95, d0 * s_) for s_ in (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)})
    Js = [J0 if g_ == d0 else cost(g_) for g_ in grid]
    i = int(np.argmin(Js))
    # a best point at the grid's end does not bracket the minimum: the grid goes on,
    # doubling away from zero above it, halving the way to -1 (a parameter near 0)
    # below it, until the cost rises again (a resistance 30 times nominal reads as
    # a first-order change of a few times nominal)
    for _ in range(24):
        if i == len(grid) - 1 and grid[-1] > 0:
            grid.append(2.0 * grid[-1])
            Js.append(cost(grid[-1]))
        elif i == 0 and grid[0] < 0:
            grid.insert(0, -1.0 + 0.5 * (1.0 + grid[0]))
            Js.insert(0, cost(grid[0]))
        else:
            break
        i = int(np.argmin(Js))
    lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
    best, Jb = grid[i], Js[i]
    if hi > lo:
        r = minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                            options={"xatol": max(1e-4 * abs(d0), 1e-9)})
        if r.fun < Jb:
            best, Jb = float(r.x), float(r.fun)
    if not Jb < J0:
        return None
    h = max(1e-3 * abs(best), std)
    c2 = (cost(best + h) - 2.0 * Jb + cost(best - h)) / (h * h)
    return best, (math.sqrt(2.0 * tc / c2) if c2 > 0 else std)


def _sensor_gain(key) -> bool:
    """Whether hypothesis ``key`` is a sensor gain, whose fit reads ``d'`` times
    the reading (``d' = g / (1 + g)``) rather than the size itself."""
    return key[1] == "gain" and key[0].startswith("sensor:")


def max_level(tc: float, n: int) -> float:
    """The chi-square level (1 % each side, one degree of freedom, inflated by the
    residuals' correlation time ``tc`` in samples) of the maximum of ``n`` tried
    onsets or hypotheses: Bonferroni's ``0.005 / n`` tail, at least the single
    test's 6.63."""
    from scipy.special import ndtri

    return max(6.63 * tc, tc * float(ndtri(0.005 / n)) ** 2)
