"""Minimal detectable fault sizes of the robust method, by sweeping the onset.

For a fault class (a sensor bias, drift or gain; an actuator bias or gain; a
relative step of a parameter) and an onset ``k_f``, the faulty innovations of
every mode's filter are, by linearity, the fault-free ones plus ``s`` times
the innovation response ``r_i`` of filter ``i`` to the plant's output change
``dy`` caused by a unit fault (a sensor fault adds to the reading; an
actuator or parameter fault moves the plant, propagated through the exact
sampled model of the mode the plant is in, segment by segment). The method's
3-sample rule alarms on output ``j`` at sample ``k`` when ``|nu_ij + s r_ij|
> bound_ij`` for every mode ``i`` on ``persistence`` consecutive samples
where detection is open; each condition is a half-line in ``s``, so the
smallest detected size of an onset is found exactly, without a search:
``min_{k, j} max_{P-window} max_i (bound - a sgn r) / |r|``.

The fault-free innovations ``a`` are those of a nominal record, moved
against the fault by the mismatch a plant within its tolerances typically
leaves (twice the standard deviation of ``sum_k delta_k s_k`` for
parameters uniform within their tolerances): the size is meant for every
plant of the tolerance box, not for the nominal one only. The CUSUM, which
detects persistent faults below this rule's level, is not credited: the
sizes are on the safe side. The reported size of a class is the
``coverage`` quantile over onsets spread over ``onsets`` (default the
middle of the record), for either sign of the fault (a parameter only
where the step keeps it positive): a fault of at least that size is
detected for that share of onsets.

A stuck switch has no size: it changes the plant's configuration, and what
it changes in the outputs depends on the scenario (when the automaton
commands the switch out of its stuck state, and what the plant does then).
The method sees it through its mode test, not through the 3-sample rule: the
stuck configuration's filter explains the stuck plant, and the commanded
mode's filter fails to, by a windowed cost lead the tracker weighs against
its switch margin. Its detectability is judged per run on that footing
(:func:`stuck_multiple`): the output change ``dy`` between the stuck and the
fault-free trajectory of the same plant and inputs enters the commanded
mode's filter linearly (the mode the fault-free plant is in), and its
innovation response ``r``, normalised as the mode costs are (noise plus
tolerance bound, capped per output), must add more than the switch margin
``max(9, 3 sqrt(2 L m))`` (three standard deviations of the difference of
two chi-square sums) to that mode's ``L``-sample cost, for the mode test's
window ``L = W`` or a longer one ``W 2^i`` (the segment evidence that checks
a mode estimate weighs whole segments: a small persistent effect shows over
a long window), on ``persistence`` consecutive samples where the tracker may
decide (``settle`` samples after a commanded switch: the commanded filter's
own transient is no evidence; not in the record's last ``2 W`` samples, where
the detector decides nothing, :func:`~diagnosis.robust_modes.undecided_tail`,
as the other classes' sizes count only its open samples). The smallest multiple ``s`` of the effect
that does so says whether the run's stuck switch is detectable (``s <= 1``);
``1 / s`` is its size ratio. The noise's own share of the cost is the same
in both modes on average and does not count, and the method's missed-switch
latency (the guard must hold ``missed_after``) is the method's, not the
fault's: it is not required.
"""
from __future__ import annotations

import numpy as np

from .robust_kernels import modal, modal_run

__all__ = ["detectable_sizes", "stuck_multiple"]


def _segments(est):
    e = np.asarray(est)
    cut = np.flatnonzero(np.diff(e) != 0) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [e.size]])
    return [(int(s0), int(s1), int(e[s0])) for s0, s1 in zip(starts, ends)]


def _plant_response(D, banks, est, k_f, N, kind, idx, u, states, open_md):
    """Output change ``dy`` (N - k_f, m) of the plant to a unit actuator or parameter
    fault from ``k_f``, through the modes of ``est`` (states carried by name)."""
    m = len(D.output_names)
    dy = np.zeros((N - k_f, m))
    x, names = None, None
    for s0, s1, a in _segments(est):
        if s1 <= k_f:
            continue
        lo, hi = max(s0, k_f), s1
        df = banks[max(a, 0)]
        Ad, Bd, C, Dm = df.Ad, df.Bd, df.C, df.D
        n = Ad.shape[0]
        x0 = np.zeros(n)
        if x is not None:
            for r, s in enumerate(df.f.states):
                if s in names:
                    x0[r] = x[names.index(s)]
        if kind == "actuator":
            q, sig = idx
            f = np.ones(hi - lo) if sig == "bias" else u[lo:hi, q]
            G, J, w = Bd[:, [q]], Dm[:, [q]], f.reshape(-1, 1)
        elif idx not in df.raw:                          # the parameter is not in mode a
            G, J, w = np.zeros((n, 1)), np.zeros((m, 1)), np.zeros((hi - lo, 1))
        else:
            dAd, dBd, dC, dD, du, v0 = df.raw[idx]
            w = np.hstack([states[max(a, 0)][lo:hi], u[lo:hi], np.ones((hi - lo, 1))])
            G = np.hstack([dAd, dBd, (Bd @ du).reshape(-1, 1)]) * v0
            J = np.hstack([dC, dD, (Dm @ du).reshape(-1, 1)]) * v0
        if max(a, 0) not in open_md:
            open_md[max(a, 0)] = modal(Ad)
        H = np.vstack([C, np.eye(n)])
        JJ = np.vstack([J, np.zeros((n, J.shape[1]))])
        out = modal_run(open_md[max(a, 0)], Ad, G[None], H, JJ[None], w, x0)[:, 0]
        dy[lo - k_f:hi - k_f] = out[:, :m]
        x = Ad @ out[-1, m:] + G @ w[-1]
        names = list(df.f.states)
    return dy


def _smallest(a, r, o, c, ok, P):
    """Smallest s > 0 with ``|a + s r| > c`` for every mode on P consecutive open
    samples, for either sign of the fault, ``a`` moved by ``o`` against it:
    ``(positive, negative)``."""
    absr = np.abs(r)
    sr = np.sign(r)
    seen = absr > 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(seen, 1.0 / np.where(seen, absr, 1.0), 0.0)
        co = np.where(seen, (c + o) * inv, np.inf)       # a fault this output never sees
        ar = a * sr * inv
        both = np.stack([co - ar, co + ar])               # (2, L, M, m)
    both = np.maximum(both, 0.0).max(axis=2)              # every mode: (2, L, m)
    both[:, ~ok] = np.inf
    if both.shape[1] < P:
        return np.inf, np.inf
    if P > 1:
        from numpy.lib.stride_tricks import sliding_window_view

        both = sliding_window_view(both, P, axis=1).max(axis=-1)
    mn = both.reshape(2, -1).min(axis=1)
    return float(mn[0]), float(mn[1])


def detectable_sizes(D, result, *, onsets=None, coverage: float = 0.95, n_onsets: int = 20,
                     worst: bool = True, labels=None) -> dict:
    """Per class, the smallest fault detected for ``coverage`` of the onsets (see module).

    Parameters
    ----------
    D : RobustDiagnoser
    result : DiagnosisResult
        Of ``D`` on a fault-free record (its detector state is read back).
    onsets : (float, float), optional
        Onset range, s (default: from 10 % to 80 % of the record).
    coverage : float
        Share of onsets at which a fault of the reported size is detected.
    worst : bool
        False: the onset that reveals the class best (the smallest size).
    labels : collection of str, optional
        Only these classes (``"sensor:i"``, ``"component:R"``...; a sensor's
        drift and gain and an actuator's gain come with its label).
    """
    det = getattr(result, "_robust_detector", None)
    if det is None:
        raise ValueError("minimal detectable sizes need a result of this diagnoser")
    t = np.asarray(result.t, float)
    N = t.size
    dt = float(np.median(np.diff(t)))
    nu = np.asarray(result.residuals, float)             # (N, M, m)
    bound = np.asarray(result.bounds, float)
    ok = det["ok"]
    est = np.where(det["est"] >= 0, det["est"], 0)
    u, y, states = result._robust_u, result._robust_y, result._robust_states
    banks = D._banks(dt)
    # the mismatch a plant within its tolerances typically leaves: twice the std of
    # sum_k delta_k s_k with each parameter uniform within its tolerance
    ofs = np.stack([2.0 * np.sqrt((df.sensitivities(states[i], u) ** 2).sum(axis=1) / 3.0)
                    for i, df in enumerate(banks)], axis=1)          # (N, M, m)
    P = max(1, D.options.persistence)
    lo, hi = onsets if onsets is not None else (t[0] + 0.1 * (t[-1] - t[0]),
                                                t[0] + 0.8 * (t[-1] - t[0]))
    ks = np.unique(np.clip(np.searchsorted(t, np.linspace(lo, hi, n_onsets)), 1, N - P - 1))
    p_ = len(D.input_names)
    open_md: dict = {}

    def sweep(resp_of, positive_only_above=None):
        sizes = []
        for k_f in ks:
            r = resp_of(int(k_f))                         # (L, M, m) unit-fault innovations
            pos, neg = _smallest(nu[k_f:], r, ofs[k_f:], bound[k_f:], ok[k_f:], P)
            if positive_only_above is not None and neg > positive_only_above:
                neg = 0.0                                 # a step the parameter cannot take
            sizes.append(max(pos, neg))
        sizes = np.sort(np.asarray(sizes))
        if not worst:
            return float(sizes[0])
        i = min(sizes.size - 1, int(np.ceil(coverage * sizes.size)) - 1)
        return float(sizes[i])

    def filters(dy):
        L = dy.shape[0]
        w = np.hstack([np.zeros((L, p_)), dy, np.zeros((L, 1))])
        return np.stack([df.innovations(w) for df in banks], axis=1)

    out: dict = {}
    tt = t - t[0]

    def wanted(label):
        return labels is None or label in labels

    for j, o in enumerate(D.output_names):
        if not wanted(f"sensor:{o}"):
            continue
        for key, sig in ((f"sensor:{o}", "bias"), (f"sensor:{o}/drift", "drift"),
                         (f"sensor:{o}/gain", "gain")):
            def resp(k_f, j=j, sig=sig):
                L = N - k_f
                s = {"bias": np.ones(L), "drift": tt[k_f:] - tt[k_f], "gain": y[k_f:, j]}[sig]
                return np.stack([df.sensor_response(j, s) for df in banks], axis=1)
            out[key] = sweep(resp)
    for q, name in enumerate(D.input_names):
        if not wanted(f"actuator:{name}"):
            continue
        for key, sig in ((f"actuator:{name}", "bias"), (f"actuator:{name}/gain", "gain")):
            def resp_a(k_f, q=q, sig=sig):
                return filters(_plant_response(D, banks, est, k_f, N, "actuator", (q, sig), u,
                                               states, open_md))
            out[key] = sweep(resp_a)
    for label, kind, target in D.hyp:
        if kind != "parameter" or not wanted(label) or not any(target in df.raw for df in banks):
            continue

        def resp_c(k_f, target=target):
            return filters(_plant_response(D, banks, est, k_f, N, "component", target, u,
                                           states, open_md))
        out[label] = sweep(resp_c, positive_only_above=1.0)
    return out


def stuck_multiple(D, result, dy, k_f: int, commanded=None, until: int | None = None) -> float:
    """Smallest multiple of a stuck switch's output effect the mode test tells apart.

    Parameters
    ----------
    D : RobustDiagnoser
    result : DiagnosisResult
        Of ``D`` on the fault-free record of the run's plant, inputs and noise
        (its cost scale, window and dwell are read back, and by default its
        tracked modes).
    dy : (N, m) array
        Stuck minus fault-free output of the same plant (noise-free, on the
        grid of ``result.t``).
    k_f : int
        Sample of the onset (windows ending before it are ignored).
    commanded : (N,) array of int, optional
        Per sample, the index of the mode the automaton commands (the fault-free
        plant's mode); default the modes tracked on the fault-free record.
    until : int, optional
        Only decision samples before this one count (where ``commanded`` stops
        being what the automaton commands on the stuck record).

    Returns
    -------
    float
        The smallest ``s > 0`` such that ``s`` times the effect adds more than
        :func:`~diagnosis.robust_modes.switch_margin` to the commanded mode's
        cost over ``W 2^i`` samples on ``persistence`` consecutive samples from
        ``k_f`` on (see the module); ``inf`` when no multiple does within the
        record. The run's stuck switch is detectable when it is at most 1.
    """
    from .robust_modes import switch_margin, undecided_tail, windowed

    det = getattr(result, "_robust_detector", None)
    if det is None or "scale" not in det:
        raise ValueError("a stuck switch's detectability needs a result of this diagnoser")
    t = np.asarray(result.t, float)
    N = t.size
    m = len(D.output_names)
    dy = np.asarray(dy, float)
    if dy.shape != (N, m):
        raise ValueError(f"dy has shape {dy.shape}, expected {(N, m)}")
    dt = float(np.median(np.diff(t)))
    W, settle = int(det["W"]), int(det["settle"])
    k_f = int(min(max(k_f, 0), N))
    est = np.where(det["est"] >= 0, det["est"], 0).astype(int) if commanded is None else \
        np.asarray(commanded, int)
    if est.shape != (N,) or est.min() < 0 or est.max() >= len(D.mode_names):
        raise ValueError("commanded must give a mode index per sample")
    rows = np.arange(N)
    p_ = len(D.input_names)
    # the commanded mode's innovation response from the record's start (dy is 0
    # before the onset up to the simulator's rounding): nu + r is the stuck record's
    w = np.hstack([np.zeros((N, p_)), dy, np.zeros((N, 1))])
    r = np.stack([df.innovations(w) for df in D._banks(dt)], axis=1)[rows, est]   # (N, m)
    q = (r / np.asarray(det["scale"], float)[rows, est]) ** 2                      # cost per unit s^2
    # samples where the tracker may decide: after the onset, settle after a switch
    last = np.maximum.accumulate(np.where(np.r_[True, est[1:] != est[:-1]], rows, 0))
    # ... and not in the record's last 2 W samples, where the detector decides nothing
    # (a lead there would be decided after the record ends): the footing of the
    # other classes' sizes, whose detection samples are the detector's open ones
    may = (rows >= k_f) & (rows - last >= settle) & (rows >= W) \
        & (rows < N - undecided_tail(W))
    if until is not None:
        may &= rows < int(until)
    P = max(1, D.options.persistence)
    if may.sum() < P:
        return float("inf")
    # the mode test's window and the longer ones the segment evidence weighs (W 2^i
    # samples), each against its own margin (three std of two chi-square sums)
    lengths = [W << i for i in range(64) if W << i <= N]
    margins = [switch_margin(L, m) for L in lengths]

    def excess(s):
        """Largest lead over its margin, held on P consecutive decision samples."""
        qs = np.minimum(s * s * q, 25.0).sum(axis=1)[:, None]
        best = -np.inf
        for L, mg in zip(lengths, margins):
            x = np.where(may, windowed(qs, L)[:, 0] - mg, -np.inf)
            if P > 1:
                from numpy.lib.stride_tricks import sliding_window_view

                x = sliding_window_view(x, P).min(axis=-1)
            best = max(best, float(x.max()))
        return best

    hi = 1.0
    while excess(hi) <= 0.0:
        hi *= 10.0
        if hi > 1e12:
            return float("inf")
    lo = hi / 10.0
    if hi == 1.0:
        while excess(lo) > 0.0 and lo > 1e-12:
            lo /= 10.0
        if excess(lo) > 0.0:
            return 0.0
    for _ in range(40):                                 # excess(lo) <= 0 < excess(hi)
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if excess(mid) > 0.0 else (mid, hi)
    return hi
