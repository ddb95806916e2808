"""A parameter fault's size over the whole record, in the robust method: an
output-error fit of the changed model, which follows its own automaton, with the
plant's tolerances fitted as a nuisance.

The isolation's fit (:func:`diagnosis.robust_isolate.isolate`, then
``refine_parameter``) reads a parameter change on one mode's window through the
innovations of a fast full-output filter, on the nominal model otherwise. For a
large change that is not enough: a resistance that enters the equations as
``1/R`` and rises to ``1 + d`` times nominal changes its flow by ``d / (1 + d)``,
so at ``d`` = 7 a 10 % error in ``d`` is 1.5 % of the effect, less than what the
other parameters' 5 % tolerances leave on a window; the filter absorbs most of a
slow effect into its state; and the window ends at the next switch. The two
tanks' outlets R1 (5-8 times nominal) and R2 (9-14 times) were sized 40-90 %
short. Yet the record holds the size: the levels between the valve's switches,
and the switch times themselves, depend on it, and the samples before the onset
fix the plant's own mismatch.

:func:`record_size` simulates the model over the record from the plant's initial
state (known, else fitted), in the estimate's first mode, switching where a guard
of the automaton holds on the model's own outputs (the crossing located between
the samples on the guard's margin, the state carried over the switch), as the
plant does (:mod:`bondgraph.simulation`); each mode by its exact ZOH
discretisation at the parameters. With the compiled kernels
(:func:`bondgraph.compiled.enabled`) and guards affine in the outputs, each
stretch between switches runs in :mod:`diagnosis.segment_kernels` (the plain
recursion, stopping at the guard's first sample) and the partial steps at a
crossing by the mode's eigen-coordinates when well conditioned; the numpy path
(modal filters over the rest of the record, a matrix exponential per partial
step) gives the same fit to rounding (sizes within ~1e-6 relative). The unknowns are ``log(1 + d)`` (the parameter
keeps its sign), the onset time (the step that holds it split there), the base
parameters with a tolerance (in half-widths, prior ``N(0, 1)``: the windowed
evidence's model, :mod:`diagnosis.robust_evidence`) and the initial state when it
is not known; the cost is the noise-weighted squared output error plus the
prior's. Levenberg-Marquardt (finite-difference Jacobian) in three stages: the
tolerances on the samples before the onset alone, where the fault does not act;
the size and onset from the best point of a multiplicative grid (around the
window's size and on a fixed ladder, at onsets back to ``8 W`` samples before the
window's: the detector dates a slow change late); then everything. The fit stands
only when it explains the record at the noise level (the weighted squared error
within the false-alarm level of a chi-square with one degree of freedom per
sample); its standard error is the fit's (the nuisance counted in it). Only for
models whose modes share one state vector, and guards that are single relations
of the outputs (else None: the window's size stands).

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from bondgraph.statespace_function import numpy_function

from .robust_filters import numeric_abcd, parameter_value, zoh

__all__ = ["record_size"]


# the last pre-onset fit, as one tuple (diagnoser, key of its record and onset,
# its result): the estimates of a record are sized one after the other
_PRE_FIT: list = [None]


def _record_key(t, u, y, missing, est, rest) -> bytes:
    """A digest of a record and the scalars ``rest`` (what the pre-onset fit reads)."""
    import hashlib

    h = hashlib.blake2b(repr(rest).encode(), digest_size=20)
    for arr in (t, u, y, missing, est):
        arr = np.ascontiguousarray(arr)
        h.update(repr((arr.dtype.str, arr.shape)).encode())
        h.update(arr.tobytes())
    return h.digest()


def _shared_states(dg):
    """The state names every mode shares in the same order, or None."""
    names = None
    for ss in dg._models.values():
        st = list(getattr(ss, "states", None) or [])
        if names is None:
            names = st
        elif st != names:
            return None
    return names


def _margins(dg):
    """The automaton's guards as margins ``[(source, target, g(y) -> float)]``, the
    guard holding where ``g >= 0`` (a single relation of the outputs), or None when
    a guard is not one relation."""
    import sympy

    from bondgraph.expressions import lambdify_numpy
    from bondgraph.model import symbol

    names = dg.mode_names
    syms = [symbol(o) for o in dg.output_names]
    out = []
    for tr in getattr(dg.automaton, "transitions", None) or ():
        if tr.source not in names or tr.target not in names:
            continue
        e = tr.guard.expr
        if isinstance(e, (sympy.GreaterThan, sympy.StrictGreaterThan)):
            diff = e.lhs - e.rhs
        elif isinstance(e, (sympy.LessThan, sympy.StrictLessThan)):
            diff = e.rhs - e.lhs
        else:
            return None
        fn = lambdify_numpy(syms, diff)
        out.append((names.index(tr.source), names.index(tr.target),
                    lambda yv, fn=fn: np.broadcast_to(np.asarray(fn(yv), float),
                                                      np.shape(yv)[1:]), diff))
    return out


def _guard_margins(dg):
    """``(_margins(dg), _affine_guards(dg, margins))``, once per diagnoser (the
    automaton and the outputs do not change between records; each costs ~3 ms of
    sympy, and the guarded size search asks for them ~24 times per run it reaches)."""
    cache = getattr(dg, "_cache", None)
    if cache is not None and "guard_margins" in cache:
        return cache["guard_margins"]
    g = _margins(dg)
    out = (g, _affine_guards(dg, g))
    if cache is not None:
        cache["guard_margins"] = out
    return out


def _affine_guards(dg, guards):
    """Per mode index, the margins of the guards out of it as ``(Ga, gb, targets)``
    with ``g(y) = Ga @ y + gb`` (in the order of ``guards``), for the compiled
    segment (:func:`diagnosis.segment_kernels.segment_until`); None when a margin
    is not affine in the outputs."""
    import sympy

    from bondgraph.model import symbol

    if guards is None:
        return None
    syms = [symbol(o) for o in dg.output_names]
    zero = {s_: 0 for s_ in syms}
    rows: dict = {a: ([], [], []) for a in range(len(dg.mode_names))}
    for src, dst, _, diff in guards:
        coef = [sympy.diff(diff, s_) for s_ in syms]
        if any(c.free_symbols for c in coef) or (diff.free_symbols - set(syms)):
            return None
        try:
            ga = [float(c) for c in coef]
            gb = float(diff.xreplace(zero))
        except (TypeError, ValueError):
            return None
        rows[src][0].append(ga)
        rows[src][1].append(gb)
        rows[src][2].append(dst)
    m = len(syms)
    return {a: (np.array(G, float).reshape(-1, m), np.array(b_, float), d)
            for a, (G, b_, d) in rows.items()}


def record_size(dg, t, u, y, missing, dt, est, k1, name, d0, W, x0=None, max_iter=30):
    """The relative size of a change of parameter ``name`` at sample ``k1``, fitted
    over the record (see the module docstring): ``(size, std, cost, level)`` or
    None when the models do not share one state vector, a mode is missing, or the
    fit does not explain the record at the noise level.

    ``est`` (N,) the estimate's mode indices: the model starts in ``est[0]`` and
    then follows its own automaton; samples where ``est`` has no mode (-1) are left
    out of the cost; ``k1`` the window's onset and ``d0`` its size (start points),
    ``W`` the cost window (the onset's grid steps back by multiples of it);
    ``x0`` the plant's known initial state (state name -> value), else fitted.
    ``cost`` is the fit's weighted squared output error (noise units, samples
    left out excluded) and ``level`` the noise level it was judged against.
    """
    from scipy.special import ndtri

    states = _shared_states(dg)
    N, m = y.shape
    est = np.asarray(est)
    if states is None or not len(states) or N < 2 or not (0 < k1 < N) or est[0] < 0:
        return None
    n = len(states)
    ss_of = {a: dg._models[mn] for a, mn in enumerate(dg.mode_names)}
    if any(name not in getattr(ss, "parameters", {name: None}) for ss in ss_of.values()):
        return None
    tol = {k: v for k, v in dg._tol.items() if all(k in getattr(ss, "parameters", {k: None})
                                                  for ss in ss_of.values())}
    pnames = sorted(tol)
    nominal = {k: float(parameter_value(next(iter(ss_of.values())), k, dg.params))
               for k in pnames + [name]}
    half = np.array([0.5 * (tol[k][1] - tol[k][0]) for k in pnames])
    centre = np.array([0.5 * (tol[k][1] + tol[k][0]) for k in pnames])
    sd = np.asarray(dg.noise_std, float)
    floor = 1e-6 * max(float(np.nanmax(np.abs(y))), 1e-300)
    sd = np.where(sd > 0, sd, floor)
    valid = (~np.asarray(missing, bool)) & (est >= 0)[:, None]
    nval = int(valid.sum())
    if nval < 2 * (len(pnames) + 1 + n):
        return None
    free_x0 = not (x0 and all(s in x0 for s in states))
    xs0 = np.array([float(x0[s]) for s in states]) if not free_x0 else None
    if free_x0:
        # the nominal first mode's equilibrium-ish least-squares start from the first
        # sample (refined by the fit: the state enters linearly)
        A, B, C, D = (np.atleast_2d(np.asarray(M, float))
                      for M in numeric_abcd(ss_of[int(est[0])], dg.params))
        xs0 = np.linalg.lstsq(C, y[0] - D @ u[0], rcond=None)[0]
    guards, affine = _guard_margins(dg)
    if guards is None:
        return None
    a0 = int(est[0])

    # the plain recursion compiled (diagnosis.segment_kernels), else modal filters
    from bondgraph.compiled import enabled

    segment_until: Any = None
    advance_modal: Any = None
    if affine is not None and enabled():
        from .segment_kernels import advance as advance_modal, segment_until
    memo: dict = {}
    moved = pnames + [name] * (name not in pnames)
    fns: dict = {}

    def abcd(a, par):
        """``numeric_abcd`` of mode ``a`` at ``par``: for a symbolic mode by
        :func:`bondgraph.statespace_function.numpy_function` over the parameters the
        fit moves (the same arrays, bit for bit, each in microseconds)."""
        ss = dg._models[dg.mode_names[a]]
        if not hasattr(ss, "to_numpy"):
            return numeric_abcd(ss, par)
        names = tuple(k for k in moved if k in par)
        fn = fns.get((a, names))
        if fn is None:
            base = {k: v for k, v in par.items() if k in ss.parameters and k not in names}
            fn = fns[a, names] = numpy_function(ss, names, base)
        return fn({k: par[k] for k in names})

    def mode_matrices(a, key, par):
        """Mode ``a``'s (A, B, Ad, Bd, C, D, modal) at the parameters ``par`` (``key``
        their values), ``modal`` Ad's eigen-decomposition ``(lamd, V, V^-1)`` for
        :func:`run_mode`, or None when V is ill-conditioned. Memoised on the values:
        a finite-difference column moves one unknown, so the onset's and the initial
        state's columns, and the size's column before the onset, reuse the point's
        matrices (the same calls on the same values: the same numbers)."""
        got = memo.get((a, key))
        if got is None:
            if len(memo) > 4096:
                memo.clear()
            A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in abcd(a, par))
            Ad, Bd = zoh(A, B, dt)
            # the record's inputs are what the plant received (a source's value
            # parameter only sets the model's default input)
            modal = cont = None
            if segment_until is None:
                lamd, V = np.linalg.eig(Ad)
                modal = (lamd, V, np.linalg.inv(V)) if np.linalg.cond(V) < 1e8 else None
            else:
                # contiguous for the kernel; the continuous eigen-decomposition for
                # the partial steps at crossings (advance), when well conditioned
                Ad, Bd, C, D = (np.ascontiguousarray(M) for M in (Ad, Bd, C, D))
                cont = []          # filled on the first crossing (advance)
            got = memo[a, key] = (A, B, Ad, Bd, C, D, modal, cont)
        return got

    def matrices(theta, lam):
        """``mats(a, tag)``: mode ``a``'s :func:`mode_matrices` before (``tag`` "pre")
        or after ("post") the onset, computed when the simulation first enters it."""
        vals = {k: float(centre[i] + theta[i] * half[i]) for i, k in enumerate(pnames)}
        pre = {**dg.params, **vals}
        post = {**pre, name: nominal[name] * math.exp(lam)}
        kpre = tuple(vals.values())
        at = {"pre": (pre, ("pre", kpre)), "post": (post, ("post", kpre + (post[name],)))}

        def mats(a, tag):
            par, key = at[tag]
            return mode_matrices(a, key, par)
        return mats

    def run_mode(Ad, Bd, C, D, modal, x, lo, hi):
        """States (hi - lo, n) and outputs of one mode from ``x`` at ``lo`` (modal
        first-order recursions, ``x[k+1] = Ad x[k] + Bd u[k]``), and the state at
        ``hi``."""
        ue = u[lo:hi]
        bu = ue @ Bd.T
        if modal is not None:
            from scipy.signal import lfilter

            lamd, V, Vi = modal
            z0 = Vi @ x
            bz = bu @ Vi.T
            Z = np.empty((hi - lo + 1, n), complex)
            Z[0] = z0
            for i in range(n):
                Z[1:, i] = lfilter([1.0], [1.0, -lamd[i]], bz[:, i], zi=[lamd[i] * z0[i]])[0]
            X = (Z @ V.T).real
        else:
            X = np.empty((hi - lo + 1, n))
            X[0] = x
            for k in range(hi - lo):
                X[k + 1] = Ad @ X[k] + bu[k]
        return X[:-1], X[:-1] @ C.T + ue @ D.T, X[-1]

    def advance(mm, x, ue, tau):
        """The state ``tau`` (0 <= tau <= dt) after ``x`` in the mode of matrices
        ``mm`` with the input ``ue`` held: by the exact ZOH of ``tau``, or with the
        compiled path by the mode's continuous eigen-decomposition when it is well
        conditioned (``e^(lam tau)`` and ``(e^(lam tau) - 1) / lam`` per coordinate:
        the same to rounding, without a matrix exponential per crossing)."""
        if not tau > 0.0:
            return x
        A, B = mm[0], mm[1]
        cont = mm[7]
        if cont is not None and not cont:
            lc, Vc = np.linalg.eig(A)
            cont.append(None if not np.linalg.cond(Vc) < 1e4 else tuple(
                np.ascontiguousarray(M, dtype=complex) for M in (lc, Vc, np.linalg.inv(Vc))))
        if cont is None or cont[0] is None:
            Ad1, Bd1 = zoh(A, B, tau)
            return Ad1 @ x + Bd1 @ ue
        return advance_modal(*cont[0], B, x, ue, tau)

    def run_segment(mm, a, x, k, hi):
        """Mode ``a`` (matrices ``mm``) from state ``x`` at sample ``k`` towards
        ``hi``, up to the first sample after ``k`` where a guard out of ``a``
        holds: ``(X, Y, xe, hit, dst, g0, g1)``, the states and outputs from ``k``
        (rows up to ``hit``), the state at ``hi`` when no guard holds before it
        (``dst`` None, ``hit`` = hi), else the guard's target and its margins at
        ``hit - 1`` and ``hit``."""
        A, B, Ad, Bd, C, D, modal, cont = mm
        if segment_until is not None:
            Ga, gb, dsts = affine[a]
            X, Y, j, g, g0, g1 = segment_until(Ad, Bd, C, D, x, u[k:hi], Ga, gb)
            if g < 0:
                return X, Y, X[hi - k], hi, None, 0.0, 0.0
            return X, Y, None, k + j, dsts[g], g0, g1
        X, Y, xe = run_mode(Ad, Bd, C, D, modal, x, k, hi)
        hit, dst = hi, None
        if hi - k > 1:
            for src, d_, gm, _ in guards:
                if src != a:
                    continue
                g = np.asarray(gm(Y.T), float).reshape(-1)
                h = np.flatnonzero(g[1:] >= 0.0)
                if h.size and k + 1 + int(h[0]) < hit:
                    hit, dst, gsel = k + 1 + int(h[0]), d_, g
        if dst is None:
            return X, Y, xe, hit, None, 0.0, 0.0
        j = hit - k
        return X, Y, None, hit, dst, float(gsel[j - 1]), float(gsel[j])

    def simulate(theta, lam, xi, t1, upto=N):
        """The model's outputs (N, m) with its own automaton: a guard read on the
        model's outputs, the switch at the crossing located between the samples
        (linear in the guard's margin) and the state carried over it, as the
        plant switches (:mod:`bondgraph.simulation`); the parameter changes at the
        time ``t1`` (the step that holds it split there). Only the samples before
        ``upto`` are simulated (the rows after it are left unset): the recursion
        is causal, so they are the whole run's."""
        mats = matrices(theta, lam)
        kc = min(N, max(1, int(math.floor((t1 - t[0]) / dt))))   # the step [kc, kc+1) holds t1
        yh = np.empty((N, m))
        x = np.array(xi, float)
        a, k = a0, 0
        for _ in range(4 * N):
            if k >= upto:
                break
            tag = "pre" if k <= kc else "post"
            mm = mats(a, tag)
            hi = min(kc if k < kc else kc + 1 if k == kc else N, upto)
            X, Y, xe, hit, dst, g0, g1 = run_segment(mm, a, x, k, hi)
            if k == kc and hi == kc + 1 and dst is None:
                # the onset's step: pre over [kc dt, t1), post to the next sample
                yh[k] = Y[0]
                ue = u[k]
                # (t1 from the record's start, as kc: a record need not start at 0)
                tau = min(dt, max(0.0, t1 - t[0] - kc * dt))
                x = advance(mats(a, "post"), advance(mm, x, ue, tau), ue, dt - tau)
                k = kc + 1
                continue
            if dst is None:
                yh[k:hi] = Y[:hi - k]
                x, k = xe, hi
                continue
            # switch inside the step [hit - 1, hit): located on the guard's margin
            j = hit - k
            yh[k:hit] = Y[:j]
            xa = X[j - 1]
            ue = u[hit - 1]
            tau = dt * (min(1.0, max(0.0, -g0 / (g1 - g0))) if g1 > g0 and g0 < 0 else 0.0)
            x = advance(mats(dst, tag), advance(mm, xa, ue, tau), ue, dt - tau)
            a, k = dst, hit
        return yh

    P = len(pnames)
    it1 = 1 + P            # index of the onset time in the parameter vector

    def residual(p, upto=N):
        lam, theta, t1 = p[0], p[1:1 + P], p[it1]
        if not (abs(lam) < 20.0 and t[1] <= t1 <= t[-1]):
            return None
        xi = p[2 + P:] if free_x0 else xs0
        yh = simulate(theta, lam, xi, t1, upto)
        r = np.zeros((N, m))
        r[:upto] = np.where(valid[:upto], (y[:upto] - yh[:upto]) / sd[None], 0.0)
        return np.concatenate([r.ravel(), theta])

    def fit(p, free, upto=N):
        """Levenberg-Marquardt over the entries ``free`` of ``p``: (cost, p, r, H)."""
        r = residual(p, upto)
        if r is None:
            return None
        cost = float(r @ r)
        mu, H = 1e-3, None
        for _ in range(max_iter):
            Jc = np.empty((r.size, len(free)))
            for c_, i in enumerate(free):
                h = 0.05 * dt if i == it1 else 1e-4 * max(1.0, abs(p[i])) if i < it1 else \
                    1e-6 * max(float(np.abs(xs0).max(initial=0.0)), 1e-12)
                q = p.copy()
                q[i] += h
                rq = residual(q, upto)
                if rq is None:
                    q[i] -= 2 * h
                    rq, h = residual(q, upto), -h
                if rq is None:
                    return None
                Jc[:, c_] = (rq - r) / h
            H = Jc.T @ Jc
            g = Jc.T @ r
            improved = done = False
            for _ in range(10):
                step = np.linalg.solve(H + mu * np.diag(np.maximum(np.diag(H), 1e-12)), -g)
                q = p.copy()
                q[free] += step
                rq = residual(q, upto)
                cq = float(rq @ rq) if rq is not None else math.inf
                if cq < cost:
                    done = cost - cq < 1e-7 * cost
                    p, r, cost = q, rq, cq
                    mu = max(mu / 3.0, 1e-9)
                    improved = True
                    break
                mu *= 4.0
            if not improved or done:
                break
        return cost, p, r, H

    lam0 = math.log1p(d0) if math.isfinite(d0) and d0 > -1.0 else 0.0
    p = np.concatenate([[lam0], np.zeros(P), [float(t[k1])], xs0 if free_x0 else []])
    xfree = list(range(2 + P, p.size))
    # the plant's own mismatch from the samples before the onset (where the fault
    # does not act): the tolerances' nuisance first fitted there. It reads neither
    # the parameter nor its size (the samples before the onset only), so the
    # estimates of one record with the same onset share it (the named candidate
    # and its alternatives)
    # ... and what else it reads: the noise's weights, the parameter values and
    # tolerances, and the path (compiled segments or numpy) that simulates it
    key = _record_key(t, u, y, missing, est, (k1, dt, max_iter, N, free_x0,
                                              None if free_x0 else tuple(xs0),
                                              sd.tobytes(), sorted(dg.params.items(), key=repr),
                                              sorted(tol.items(), key=repr), id(dg._models),
                                              segment_until is not None))
    if abs(lam0) >= 20.0:
        return None
    last = _PRE_FIT[0]            # one read: (diagnoser, key, result)
    if last is not None and last[0] is dg and last[1] == key:
        got = last[2]
    else:
        got = fit(p, list(range(1, 1 + P)) + xfree, upto=k1)
        _PRE_FIT[0] = (dg, key, got)
    if got is None:
        return None
    p = got[1].copy()
    p[0] = lam0
    # the window's size may be far off (a first-order read of a large change), and
    # its onset late (the detector dates a slow change late): the start is the best
    # of a coarse multiplicative grid around the size, at onsets back from it
    # (and sizes from a fixed ladder too: a window's size can be absurd, 1e8 times
    # nominal for a pipe whose first-order response saturates)
    lams = sorted({lam0 + dl for dl in (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
                   if abs(lam0 + dl) < 20.0}
                  | {k_ * math.log(2.0) for k_ in (-4, -2, -1, 1, 2, 3, 4, 6, 8, 10)})
    best = None
    for back in (0, W, 2 * W, 4 * W, 8 * W):
        if k1 - back < 1:
            continue
        for lm in lams:
            q = p.copy()
            q[0] = lm
            q[it1] = float(t[k1 - back])
            r = residual(q)
            if r is None:
                continue
            c = float(r @ r)
            if best is None or c < best[0]:
                best = (c, q)
    if best is None:
        return None
    # the size and onset alone, then everything
    got = fit(best[1], [0, it1])
    if got is None:
        return None
    got = fit(got[1], list(range(p.size)))
    if got is None or got[3] is None:
        return None
    cost, p, r, H = got
    # explained at the noise level: the weighted squared error of the valid samples
    # (the prior's terms are the nuisance's, not data) within the false-alarm level
    # of a chi-square with one degree of freedom per sample
    e = float(np.sum(r[:N * m] ** 2))
    level = nval + float(-ndtri(dg.options.alpha)) * math.sqrt(2.0 * nval)
    if not e <= level:
        return None
    try:
        cov = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return None
    d = math.expm1(float(p[0]))
    std = math.exp(float(p[0])) * math.sqrt(max(float(cov[0, 0]), 0.0))
    return d, std, e, level
