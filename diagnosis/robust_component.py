"""Component faults behind a switch disagreement, in the robust method: the plant
follows its automaton on a model with one parameter changed.

A large parameter change can leave the mode tracking of the nominal model no
declared mode that explains the data, and the first pass
(:func:`diagnosis.robust_modes.track`) then reports a switch disagreement while it
follows whichever mode explains the data least badly: a converter's winding
resistance forty times nominal holds the current under the transistor's turn-off
threshold, the transistor stays on, and the nominal "on" filter, which expects a
rising current, loses to the "off" one (a ``missed-switch``: "transistor stuck
off?"); a clogged pipe between two tanks, or a valve's resistance many times
nominal, makes the open valve look closed. The residuals of the full-output
filters stay within their bounds (each filter absorbs a steady model error), so
no continuous fault is isolated, and when no stuck configuration explains the
record either (:func:`diagnosis.robust_stuck.forced_tracking`) the first pass's
wrong mode stood for the rest of the record.

:func:`component_tracking` tests, after such a disagreement, for every parameter
hypothesis of the diagnoser (``component:<p>``), that ``p`` changed to ``(1 + d)``
times its nominal value at an onset ``k1`` and the plant follows the automaton's
commanded mode (its guards read on the measured outputs, as the plant's controller
reads them): every mode's filter on the model with ``p`` changed (its predictor
gain, tolerance bound and noise level its own) gives the cost of each sample, the
first pass's before ``k1``. ``d`` and ``k1`` minimise the record's cost (the
GLR's: a multiplicative grid in ``1 + d``, extended while its best point is at an
end, refined by bounded Brent in ``log(1 + d)``; the onset by running sums). The
hypothesis stands, as a stuck configuration does, when it explains the record
(every output explained by the active mode's changed filter on more than 99 % of
the quiet samples after the onset) and its log-likelihood ratio to the first pass
is above ``log(N / alpha)`` plus the price of the fitted size (half the
chi-square quantile of one degree of freedom at ``alpha``). The component is then
the isolated fault, with its size (``kind: "parameter"``), and the modes are the
commanded ones from the onset: the fault accommodated, as a sensor's or an
actuator's is (:mod:`diagnosis.robust_accommodate`).

After a component is isolated by the GLR fit (a parameter estimate, not behind a
disagreement), :func:`retrack_parameter` tracks the modes again on the model with
the parameter at its estimated size: the component fault accommodated.

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import copy
import math

import numpy as np

from .robust_filters import DFilter, ModeFilter, numeric_abcd, parameter_value
from .robust_options import RobustError
from .robust_stuck import commanded_since

__all__ = ["component_tracking", "retrack_parameter"]


def _changed_banks(dg, dt, name, f, bound=True):
    """Every mode's discrete filter on the model with parameter ``name`` at ``f``
    times its nominal value, or None when a mode has no stable observer there.
    ``bound``: with the tolerances' sensitivities at that value (the faulty
    parameter's nominal half-widths around it); else none (the filter only)."""
    import copy

    out = []
    for mf in dg.filters:
        ss = dg._models[mf.name]
        if name not in getattr(ss, "parameters", {}):
            return None
        v0 = float(parameter_value(ss, name, dg.params))
        par = {**dg.params, name: v0 * f}
        try:
            if bound:
                # the changed part keeps its nominal tolerance's half-widths around the
                # new value: scaled with the change, the bound would widen with the fault
                # and its costs fall below a rival's on the same data (a starter's bypass
                # stuck off, R1 left in, against R2 raised by R1 on the commanded modes)
                tol = dict(dg._tol)
                if name in tol:
                    lo, hi = tol[name]
                    tol[name] = (v0 * f - (v0 - lo), v0 * f + (hi - v0))
                g = ModeFilter(mf.name, ss, par, tol, dg.noise_std, None, dg.rho)
            else:
                g = copy.copy(mf)
                g.A, g.B, g.C, g.D = (np.atleast_2d(np.asarray(M, float))
                                      for M in numeric_abcd(ss, par))
                g.sens = []
            out.append(DFilter(g, dt, dg.rho))
        except (RobustError, ValueError, ZeroDivisionError, np.linalg.LinAlgError):
            return None
    return out


def _noise_std(dg, dt, banks):
    """Innovation std per mode and output under the sensor noise (the synthetic
    record of ``RobustDiagnoser._noise_stats``)."""
    p, m = len(dg.input_names), len(dg.output_names)
    L = int(min(20000, max(4000, 40 / (dg.rho * dt))))
    v = np.random.default_rng(7).standard_normal((L, m)) * dg.noise_std
    w = np.hstack([np.zeros((L, p)), v, np.zeros((L, 1))])
    return np.array([df.innovations(w)[L // 10:].std(axis=0) for df in banks])


def component_tracking(dg, t, u, y, missing, dt, est, switches, dfaults, csamp, sig, U,
                       states, W, settle, missed):
    """The best component hypothesis after the first switch disagreement of
    ``dfaults`` (see the module docstring): ``(names, switches, discrete faults,
    candidates, estimate)`` or None when none explains the record and beats the
    first pass ``est`` (mode indices, -1: no mode) by the margin.

    ``csamp`` (N, modes) are the first pass's per-sample costs, ``sig`` its
    innovation std (modes, m) with the record's floor, ``U`` (N, modes, m) its
    tolerance bounds, ``states`` its filters' state estimates (the changed filters
    start there at the hypotheses' start). Called only when no stuck configuration
    stands (:func:`~diagnosis.robust_stuck.forced_tracking`).
    """
    from scipy.optimize import minimize_scalar
    from scipy.special import ndtri
    from scipy.stats import chi2

    from .result import Switch

    got = commanded_since(dg, t, y, est, dfaults, W, settle, missed)
    pars = [(lab, tg) for lab, kind, tg in dg.hyp if kind == "parameter"]
    if got is None or not pars:
        return None
    trig, kf, k0, cmd = got
    N, m = y.shape
    est = np.asarray(est)
    names = dg.mode_names
    alpha = dg.options.alpha
    cm = cmd[k0:]
    L = N - k0
    rng = np.arange(k0, N)
    first = np.where(est[k0:] >= 0, csamp[rng, np.maximum(est[k0:], 0)], 25.0 * m)
    head = np.concatenate([[0.0], np.cumsum(first)])
    w = np.hstack([u, y, np.ones((N, 1))])[k0:]
    uk = u[k0:]
    floor = sig.min(axis=0)
    c = float(-ndtri(alpha / (2.0 * max(N, 1))))
    memo: dict = {}

    def evaluate(name, lf, full=False):
        """Total cost of the best onset for ``name`` at ``exp(lf)`` times nominal:
        ``(cost, onset index i1, per-sample costs, explained (L,) or None)``. On the
        grid (``full`` False) each sample is normalised by the first pass's bound
        (the filters alone are built); ``full``: by the changed model's own."""
        key = (name, round(lf, 12), full)
        if key in memo:
            return memo[key]
        banks = _changed_banks(dg, dt, name, math.exp(lf), bound=full)
        if banks is None:
            memo[key] = (math.inf, 0, None, None)
            return memo[key]
        sg = np.maximum(_noise_std(dg, dt, banks), floor[None]) if full else sig
        ch = np.empty(L)
        ok = np.zeros(L, dtype=bool) if full else None
        for i, df in enumerate(banks):
            sel = cm == i
            if not sel.any():
                continue
            nu, xs = df.run(w, states[i][k0])
            Ub = dg.options.margin * df.bound(xs, uk) if full else U[k0:, i]
            zc = np.minimum((nu / (sg[i][None] + Ub)) ** 2, 25.0)
            zc[missing[k0:]] = 25.0
            ch[sel] = zc[sel].sum(axis=1)
            if full:
                ok[sel] = (np.abs(nu[sel]) <= Ub[sel] + c * sg[i][None]).all(axis=1)
        tail = np.concatenate([np.cumsum(ch[::-1])[::-1], [0.0]])
        tot = head + tail
        i1 = int(np.argmin(tot[:kf - k0 + 1]))
        memo[key] = (float(tot[i1]), i1, ch, ok)
        return memo[key]

    # a multiplicative grid: a physical parameter keeps its sign, and the changes
    # that matter here are large (the nominal tracking lost the mode)
    step = math.log(2.0)
    fits = []
    for _, name in pars:
        grid = [k * step for k in (-4, -3, -2, -1, 1, 2, 3, 4, 5, 6)]
        Js = [evaluate(name, g_)[0] for g_ in grid]
        i = int(np.argmin(Js))
        for _ in range(12):
            if i == len(grid) - 1:
                grid.append(grid[-1] + step)
                Js.append(evaluate(name, grid[-1])[0])
            elif i == 0:
                grid.insert(0, grid[0] - step)
                Js.insert(0, evaluate(name, grid[0])[0])
            else:
                break
            i = int(np.argmin(Js))
        if math.isfinite(Js[i]):
            fits.append((Js[i], name, grid, Js, i))
    if not fits:
        return None
    # the best few refined (a coarse grid point can hide a better minimum)
    refined = []
    for Jg, name, grid, Js, i in sorted(fits, key=lambda f_: f_[0])[:3]:
        lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
        r = minimize_scalar(lambda x: evaluate(name, x)[0], bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-3})
        refined.append((float(r.fun), float(r.x), name) if r.fun < Jg else (Jg, grid[i], name))
    # the candidates: the parameters the record cannot tell apart (within the
    # chi-square margin of one fitted size; in the one mode a converter holds, a
    # winding and a transistor resistance in series); of those, the smallest
    # change from nominal is named first (the data support each as well, and a
    # smaller departure from the model is the simpler explanation)
    chi = float(chi2.isf(alpha, 1))
    Jb = min(r_[0] for r_ in refined)
    same = sorted((r_ for r_ in refined if r_[0] <= Jb + chi), key=lambda r_: abs(r_[1]))
    _, lf, name = same[0]
    J, i1, ch, ok = evaluate(name, lf, full=True)
    if ch is None:
        return None
    # explains the record: every output explained by the active mode's changed
    # filter on more than 99 % of the quiet samples (from the onset's settling,
    # away from the commanded switches and the undecided tail)
    quiet = np.zeros(L, dtype=bool)
    quiet[min(L, i1 + settle):max(0, L - 2 * W)] = True
    for k in np.flatnonzero(cm[1:] != cm[:-1]) + 1:
        quiet[max(0, k - W):k + settle] = False
    qi = np.flatnonzero(quiet)
    if not qi.size or float(np.mean(~ok[qi])) > 0.01:
        return None
    ks = k0 + i1
    out = [names[a] if a >= 0 else None for a in est[:ks]]
    out += [names[a] for a in cm[i1:]]
    hyp = np.concatenate([first[:i1], ch[i1:]])
    # the log-likelihood ratio to the first pass over the samples where the two mode
    # sequences differ, as a stuck switch's is judged (elsewhere a fitted parameter
    # would only absorb what the tolerances leave), against the false-alarm level
    # over the record plus the fitted size's price
    base_names = [names[a] if a >= 0 else None for a in est]
    base = first
    diff = np.array([a != b for a, b in zip(out[k0:], base_names[k0:])])
    if not diff.any():
        return None
    gain = float(hyp[diff].sum() - base[diff].sum())
    if -0.5 * gain <= math.log(max(N, 2) / alpha) + 0.5 * chi:
        return None
    ts = float(t[ks])
    sw = [s for s in switches if s.time < ts]
    for k in range(ks + 1, N):
        if out[k] != out[k - 1]:
            sw.append(Switch(float(t[k]), float(t[k]), out[k - 1], out[k], by_prior=True))
    # the disagreements from the onset on were the changed parameter's effect on
    # the nominal filters
    df_out = [d for d in dfaults if d.time < ts]
    lab_of = {tg: lab for lab, tg in pars}
    label = lab_of[name]
    d = math.expm1(lf)
    # the size's std from the cost's curvature in log(1 + d) (J'' = 2 <phi, phi>_w)
    h = 1e-2
    c2 = (evaluate(name, lf + h)[0] - 2.0 * evaluate(name, lf)[0]
          + evaluate(name, lf - h)[0]) / (h * h)
    tc = float(np.mean(dg._noise_stats(dt)[1]))
    std = math.exp(lf) * math.sqrt(2.0 * tc / c2) if c2 > 0 else math.nan
    estimate = {"candidate": label, "kind": "parameter", "size": d, "std": std,
                "uncertainty_bound": math.nan, "onset": ts, "unit": "relative change",
                "source": "component tracking"}
    estimate["alternatives"] = [
        {"candidate": lab_of[n_], "kind": "parameter", "size": math.expm1(l_), "std": math.nan,
         "uncertainty_bound": math.nan, "onset": ts, "unit": "relative change",
         "source": "component tracking"} for _, l_, n_ in same[1:]]
    return out, sw, df_out, [(float(t[kf]), [lab_of[n_] for _, _, n_ in same])], estimate


def retrack_parameter(dg, t, u, y, missing, x0, mode0, dt, name, e, kr, settle, first_est,
                      first_switches, first_dfaults, kd):
    """Mode tracking again on the model with parameter ``name`` at its estimated size
    ``e`` (component accommodation): ``(est, switches, discrete faults)`` spliced to
    the first pass from the onset's settling (as a sensor's or an actuator's
    accommodation is, :mod:`diagnosis.robust_accommodate`), or None when the changed
    model does not explain the record.

    Every mode's filter is on the nominal model, so a parameter fault misleads them
    all: the tracker follows whichever mode's error absorbs the fault (the two
    tanks' outlet R2 at 300 times nominal holds the second tank's level with the
    valve closed, which only the nominal *open* filter expects: the tracker stayed
    open to the end, mode right 0.52). The record is tracked again
    (:func:`~diagnosis.robust_modes.track`) by the filters of the changed model
    (each mode's, with its own predictor gain, tolerance bound and noise level; the
    changed parameter keeps its nominal half-widths, :func:`_changed_banks`). The
    pass is consistent when every output is explained by its active mode on more
    than 99 % of the quiet samples after the onset (the test of an actuator's
    accommodation: a wrong parameter, or a wrong size, leaves a misfit the changed
    filters cannot absorb). When the first pass's modes are consistent with the
    changed model too, they stand (the passes then differ in switch timings only;
    the discrete faults reported with either pass:
    :func:`~diagnosis.robust_accommodate.accommodated`)."""
    from .robust_accommodate import accommodated, explained, quiet_samples
    from .robust_modes import track

    d = float(e["size"])
    if not math.isfinite(d) or d <= -1.0:
        return None
    banks = _changed_banks(dg, dt, name, 1.0 + d)
    if banks is None:
        return None
    # a diagnoser whose filters are the changed model's (the same options, guards and
    # per-record scratch, its own filter cache)
    dg2 = copy.copy(dg)
    dg2._cache = {k: v for k, v in dg._cache.items() if k == "guards"}
    dg2._cache[round(dt, 15)] = banks
    dg2.filters = [b.f for b in banks]
    tr = track(dg2, t, u, y, missing, x0, mode0, dt)
    W = tr[9]
    expl2, (est2, sw2, df2) = tr[16], tr[17:]
    k1 = int(np.searchsorted(t, e["onset"]))
    quiet = quiet_samples(t, k1, settle, W, sw2)
    idx = np.flatnonzero(quiet)
    if not idx.size or not explained(expl2, est2, idx):
        return None
    return accommodated(t, kr, k1, settle, kd, W, quiet, expl2,
                        (first_est, first_switches, first_dfaults), (est2, sw2, df2))
