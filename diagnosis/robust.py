"""Robust diagnosis: thresholds from parameter tolerances and noise, CUSUM, windowed
multiple-model mode tracking, GLR isolation and fault size estimation.

The method (``RobustDiagnoser``, method name ``"robust"``), per mode ``i``:

1. **Filters.** One full-output observer per mode (``x' = A x + B u + K (y -
   C x - D u)``, gain by pole placement at twice the fastest mode's
   eigenvalue modulus, distinct real poles), free-running on the record:
   innovations ``nu_i`` (N, m) and state estimates.
2. **Adaptive thresholds** (Djeziri et al.'s bond-graph LFT bound, on the
   observer's innovation): a plant whose parameters ``theta_k`` are off by
   ``delta_k`` (within the declared tolerances) gives, to first order,
   ``nu_i = sum_k delta_k s_ik(t)`` where ``s_ik`` is the innovation's
   sensitivity: ``e' = (A - K C) e + (dA_k - K dC_k) xhat + (dB_k - K dD_k) u
   + (B - K D) du_k``, ``s_ik = C e + dC_k xhat + dD_k u + D du_k`` (``dA_k =
   dA/dtheta_k`` from the derived model; ``du_k`` for a source value). The
   fault-free bound is ``U_ij(t) = 1.2 sum_k |delta_k| |s_ikj(t)|`` plus the
   noise bound ``c sigma_ij`` (``sigma_ij`` the innovation's standard
   deviation under the scenario's sensor noise, ``c`` from the false-alarm
   rate ``alpha`` over the record).
3. **Detection**: output ``j`` alarms when ``|nu_aj| > U_aj + c sigma_aj`` for
   ``persistence`` samples, or when a CUSUM of the excess ``(|nu_aj| -
   U_aj) / sigma_aj - kappa`` passes ``h`` (``h`` from ``alpha`` and the
   innovation's correlation time, Wald's bound).
4. **Modes**: a windowed cost per mode (sum of squared innovations normalised
   by noise + uncertainty, each output capped so one faulty sensor cannot
   outvote the others) with the automaton as prior: allowed transitions
   switch on a cost margin; a guard holding on the filtered outputs switches
   unless the residuals argue against it; a guard that holds for long while
   the residuals stay is a ``missed-switch`` (a stuck valve); a switch the
   automaton does not allow is an ``unexpected-switch``; more than half of the
   outputs unexplained by every mode is ``no-mode`` ("no mode explains the
   data").
5. **Isolation and estimation** under the single-fault hypothesis: from the
   estimated onset (the CUSUM's last zero), each hypothesis (sensor bias,
   drift or gain per output; actuator bias or gain per input; a step of each
   uncertain or component parameter; a stuck switch) predicts the innovation
   response ``phi_h`` of the active mode's filter; the generalised likelihood
   ratio fit ``delta_h = <phi_h, nu> / <phi_h, phi_h>`` (noise-weighted) and
   its cost ``J_h``. The candidates are the hypotheses within a chi-square
   margin of the best; they are recorded over time and shrink as evidence
   grows. The estimate of the best has a standard deviation from the noise
   (correlation-inflated) and a bound from the uncertain parameters.

Notes
-----
Filters are free-running per mode (no reset at switches): after a switch
the new mode's filter recovers at its own poles (a few ms on the paper's
system), and detection waits ``settle`` (5 filter time constants) after every
switch. Sensitivities assume the plant stayed in the mode (first-order,
valid away from switches). A frozen reading (exactly repeated samples of a
noisy sensor) is a stuck sensor without waiting for the residuals.

References
----------
M. A. Djeziri, R. Merzouki, B. Ould Bouamama, G. Dauphin-Tanguy, "Robust
fault diagnosis by using bond graph approach", IEEE/ASME Trans. Mechatronics
12(6), 2007 (adaptive thresholds from the LFT of the uncertain bond graph).

A. S. Willsky, H. L. Jones, "A generalized likelihood ratio approach to the
detection and estimation of jumps in linear systems", IEEE Trans. Automatic
Control 21(1), 1976.

E. S. Page, "Continuous inspection schemes", Biometrika 41, 1954 (CUSUM);
M. Basseville, I. Nikiforov, *Detection of Abrupt Changes*, Prentice Hall,
1993, ch. 2 and 5.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from bondgraph.errors import HybondError
from bondgraph.expressions import lambdify_numpy

from .bank import _hold_last
from .discretize import discretize
from .lti import BlockBank
from .robust_options import RobustOptions

__all__ = ["RobustDiagnoser", "RobustOptions", "RobustError", "relative_tolerances",
           "run_robust", "RobustStepper"]


class RobustError(HybondError):
    """Inputs the robust method cannot work with."""


def relative_tolerances(ss, tolerance=None) -> dict[str, tuple[float, float]]:
    """``{parameter: (low, high)}`` of the base numeric parameters of a StateSpaceModel.

    From each parameter's declared ``tolerance`` interval (model file), or,
    when ``tolerance`` (a fraction, e.g. 0.05) is given, that relative
    tolerance on every base parameter the matrices or source values read.
    """
    params = getattr(ss, "parameters", {}) or {}
    out = {}
    for name, p in params.items():
        if p.derived:
            continue
        iv = getattr(p, "tolerance", None)
        if tolerance is not None:
            v = float(p.value)
            iv = (v - abs(v) * tolerance, v + abs(v) * tolerance)
        if iv is not None and iv[1] > iv[0]:
            out[name] = (float(iv[0]), float(iv[1]))
    return out


# -- per-mode model ---------------------------------------------------------------
class _ModeFilter:
    def __init__(self, name, ss, params, tol, noise_std, dt, rho):
        self.name = name
        A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in _abcd(ss, params))
        self.A, self.B, self.C, self.D = A, B, C, D
        n, p, m = A.shape[0], B.shape[1], C.shape[0]
        self.n, self.p, self.m = n, p, m
        self.K = _gain(A, C, rho, name)
        self.F = A - self.K @ C
        self.u0 = _inputs(ss, params)
        # sensitivities to each base parameter (those with a tolerance enter the bound)
        self.sens = []
        names = [k for k, pp in getattr(ss, "parameters", {}).items() if not pp.derived]
        for k in names:
            lo, hi = tol.get(k, (None, None))
            v0 = float(_value(ss, k, params))
            h = 1e-6 * (abs(v0) or 1.0)
            hi_m = _abcd(ss, {**params, k: v0 + h})
            lo_m = _abcd(ss, {**params, k: v0 - h})
            dA, dB, dC, dD = ((np.atleast_2d(a) - np.atleast_2d(b)) / (2 * h)
                              for a, b in zip(hi_m, lo_m))
            du = (_inputs(ss, {**params, k: v0 + h}) - _inputs(ss, {**params, k: v0 - h})) / (2 * h)
            delta = 0.0 if lo is None else max(hi - v0, v0 - lo)
            if np.any(dA) or np.any(dB) or np.any(dC) or np.any(dD) or (delta and np.any(du)):
                self.sens.append((k, delta, dA, dB, dC, dD, du, v0))
        self.noise = noise_std


def _abcd(ss, params):
    if hasattr(ss, "to_numpy"):
        known = {k: v for k, v in (params or {}).items() if k in ss.parameters}
        return ss.to_numpy(known)
    if hasattr(ss, "A") and hasattr(ss, "D"):      # diagnosis.bank.ModeModel
        return ss.A, ss.B, ss.C, ss.D
    return tuple(np.asarray(M, float) for M in ss)


def _inputs(ss, params):
    if hasattr(ss, "input_vector"):
        known = {k: v for k, v in (params or {}).items() if k in ss.parameters}
        return np.asarray(ss.input_vector(known), float)
    return np.zeros(np.atleast_2d(_abcd(ss, params)[1]).shape[1])


def _value(ss, name, params):
    if name in (params or {}):
        return params[name]
    return ss.parameters[name].value


def _gain(A, C, rho, mode):
    import control

    n = A.shape[0]
    if n == 0:
        return np.zeros((0, C.shape[0]))
    poles = [-rho * (1.0 + 0.1 * k) for k in range(n)]
    try:
        return np.asarray(control.place(A.T, C.T, poles)).T
    except Exception:   # noqa: BLE001 - python-control raises several kinds
        try:
            K, _, _ = control.lqe(A, np.eye(n), C, np.eye(n) * rho, np.eye(C.shape[0]))
            return np.asarray(K)
        except Exception as exc:  # noqa: BLE001
            raise RobustError(f"mode {mode!r}: no stable full-output observer ({exc}); "
                              "the outputs do not make the state detectable") from None


# -- the diagnoser ----------------------------------------------------------------
class RobustDiagnoser:
    """Robust diagnosis of a switched linear model (see the module docstring).

    Parameters
    ----------
    models : mapping of mode name to bondgraph.StateSpaceModel
        Derived models (nominal parameters; ``parameters`` override).
    automaton : bondgraph.Automaton, optional
    noise : mapping of output name to float, optional
        Sensor noise standard deviations (the scenario's ``noise:``).
    tolerance : float, optional
        Relative tolerance on every base parameter; default each parameter's
        declared ``tolerance`` (model file), else none.
    faults : sequence of bondgraph.signatures.FaultCandidate, optional
        Hypotheses to isolate among; default sensors, actuators and the
        parameters with a tolerance or a component element.
    options : RobustOptions, optional
    """

    def __init__(self, models: Mapping, automaton=None, *, noise=None, tolerance=None,
                 faults: Sequence | None = None, options: RobustOptions | None = None,
                 parameters: Mapping[str, float] | None = None, components=None):
        if not models:
            raise RobustError("no mode models given")
        self.mode_names = list(models)
        first = next(iter(models.values()))
        A0, B0, C0, _ = _abcd(first, parameters)
        self.output_names = list(getattr(first, "outputs", None) or
                                 [f"y{k + 1}" for k in range(np.atleast_2d(C0).shape[0])])
        self.input_names = list(getattr(first, "inputs", None) or
                                [f"u{k + 1}" for k in range(np.atleast_2d(B0).shape[1])])
        self.automaton = automaton
        self.options = options or RobustOptions()
        self.params = dict(parameters or {})
        self.noise_given = noise is not None
        noise = dict(noise or {})
        self.noise_std = np.array([float(noise.get(o, 0.0)) for o in self.output_names])
        tol = relative_tolerances(first, tolerance)
        rho = max(float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
                  for A in (np.atleast_2d(_abcd(s, self.params)[0]) for s in models.values()))
        # twice the fastest mode; pure integrators only: one rad per time unit until
        # the sample period is known (run() raises it to 1/(5 dt) when faster)
        self.rho = 2.0 * rho if rho > 0 else 1.0
        self._models, self._tol = dict(models), tol
        self.filters = [_ModeFilter(n, s, self.params, tol, self.noise_std, None, self.rho)
                        for n, s in models.items()]
        self.tolerances = tol
        self.components = dict(components or {})   # parameter -> candidate label
        self.hyp = self._hypotheses(faults)
        self._cache: dict = {}

    # -- hypotheses ----------------------------------------------------------
    def _hypotheses(self, faults):
        hyp = []
        for o in self.output_names:
            for kind in ("bias", "drift", "gain"):
                hyp.append((f"sensor:{o}", kind, o))
        for u in self.input_names:
            for kind in ("bias", "gain"):
                hyp.append((f"actuator:{u}", kind, u))
        pars = []
        for f in self.filters:
            for sn in f.sens:
                # a parameter that only sets a source value is an actuator fault
                if (np.any(sn[2]) or np.any(sn[3]) or np.any(sn[4]) or np.any(sn[5])) \
                        and sn[0] not in pars:
                    pars.append(sn[0])
        for p in pars:
            hyp.append((f"component:{p}", "parameter", p))
        if faults is not None:
            allowed = {f.name if hasattr(f, "name") else str(f) for f in faults}
            hyp = [h for h in hyp if h[0] in allowed]
        return hyp

    # -- discrete-time blocks ---------------------------------------------------
    def _banks(self, dt):
        key = round(dt, 15)
        if key in self._cache:
            return self._cache[key]
        p, m = len(self.input_names), len(self.output_names)
        q = p + m + 1                  # [u; y; 1]
        fl = []
        for f in self.filters:
            n = f.n
            G = np.zeros((n, q))
            G[:, :p] = f.B - f.K @ f.D
            G[:, p:p + m] = f.K
            Phi, Ga, Gb = discretize(f.F, G, dt, "foh")
            # innovation blocks: one per output, then one per state (its estimate),
            # the same filter (the modal evaluation is much faster than returning
            # the states of a block)
            nb = m + n
            inn = BlockBank(np.repeat(Phi[None], nb, 0), np.repeat(Ga[None], nb, 0),
                            np.repeat(Gb[None], nb, 0), np.vstack([-f.C, np.eye(n)]),
                            np.vstack([np.hstack([-f.D, np.eye(m), np.zeros((m, 1))]),
                                       np.zeros((n, q))]))
            # sensitivity blocks: state [xhat; e] per (parameter, output)
            sb = None
            bs = [sn for sn in f.sens if sn[1] > 0]
            if bs:
                # e' = F e + (dA - K dC) xhat + (dB - K dD) u + (B - K D) du, driven by
                # v = [xhat; u; 1] (the filter's own estimate): a cascade, so the
                # blocks keep F's distinct eigenvalues (modal evaluation)
                qv = n + p + 1
                Phis, Gas, Gbs, hs, js = [], [], [], [], []
                for (_, _, dA, dB, dC, dD, du, _) in bs:
                    G2 = np.hstack([dA - f.K @ dC, dB - f.K @ dD,
                                    ((f.B - f.K @ f.D) @ du).reshape(-1, 1)])
                    P2, A2, B2 = discretize(f.F, G2, dt, "foh")
                    jv = np.hstack([dC, dD, (f.D @ du).reshape(-1, 1)])
                    for j in range(m):
                        Phis.append(P2)
                        Gas.append(A2)
                        Gbs.append(B2)
                        hs.append(f.C[j])
                        js.append(jv[j])
                sb = BlockBank(np.array(Phis), np.array(Gas), np.array(Gbs), np.array(hs),
                               np.array(js))
                del qv
            fl.append((inn, sb, Phi, Ga, Gb))
        self._cache[key] = fl
        return fl

    def _noise_stats(self, dt):
        """Innovation std and correlation time (samples) per mode and output, from a
        synthetic noise record through each filter (deterministic seed)."""
        key = ("noise", round(dt, 15))
        if key in self._cache:
            return self._cache[key]
        p, m = len(self.input_names), len(self.output_names)
        L = int(min(20000, max(4000, 40 / (self.rho * dt))))
        rng = np.random.default_rng(7)
        v = rng.standard_normal((L, m)) * self.noise_std
        w = np.hstack([np.zeros((L, p)), v, np.zeros((L, 1))])
        sig = np.zeros((len(self.filters), m))
        tau = np.ones((len(self.filters), m))
        for i, (inn, *_rest) in enumerate(self._banks(dt)):
            r, _ = inn.run(np.zeros((inn.n_blocks, inn.n)), w)
            r = r[L // 10:, :m]
            sig[i] = r.std(axis=0)
            for j in range(m):
                x = r[:, j] - r[:, j].mean()
                den = float(x @ x)
                if den > 0:
                    ac = [float(x[:-k] @ x[k:]) / den for k in range(1, 200)]
                    s = 0.0
                    for a in ac:
                        if a < 0.05:
                            break
                        s += a
                    tau[i, j] = 1.0 + 2.0 * s
        self._cache[key] = (sig, tau)
        return sig, tau

    # -- run ------------------------------------------------------------------
    def run(self, t, u, y):
        """Diagnose a record: returns a :class:`~diagnosis.result.DiagnosisResult`."""
        from .result import DiagnosisResult, DiscreteFault, Switch

        t = np.asarray(t, float).reshape(-1)
        N = t.size
        if N < 2:
            raise RobustError("need at least 2 samples")
        dt = float(np.median(np.diff(t)))
        u = np.asarray(u, float).reshape(N, -1)
        y = np.asarray(y, float).reshape(N, -1)
        missing = np.isnan(y)
        if missing.any():
            y = _hold_last(y, missing)
        opts = self.options
        if 1.0 / (5.0 * dt) > 1.01 * self.rho:
            # a slow plant sampled fast: filters at 1/5 of the sample rate, so the
            # waits derived from them (window, settling) stay a few samples long
            self.rho = 1.0 / (5.0 * dt)
            self.filters = [_ModeFilter(n, s, self.params, self._tol, self.noise_std, None,
                                        self.rho) for n, s in self._models.items()]
            self._cache = {}
        M, m, p = len(self.filters), y.shape[1], u.shape[1]
        if not self.noise_given:
            # no noise levels given: estimate them from the record (median absolute
            # deviation of the first differences, robust to steps and switches)
            d = np.diff(y, axis=0)
            mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
            est = 1.4826 * mad / math.sqrt(2.0)
            if np.any(np.abs(est - self.noise_std) > 1e-12):
                self.noise_std = est
                self._cache = {k: v for k, v in self._cache.items()
                               if not (isinstance(k, tuple) and k[0] == "noise")}
        w = np.hstack([u, y, np.ones((N, 1))])
        banks = self._banks(dt)
        sig, tau = self._noise_stats(dt)
        ranges = np.ptp(y, axis=0)
        floor = 1e-6 * np.where(ranges > 0, ranges, 1.0)
        sig = np.maximum(sig, floor[None])
        nu = np.empty((N, M, m))
        U = np.zeros((N, M, m))
        states = []
        for i, (inn, sb, *_r) in enumerate(banks):
            r, _ = inn.run(np.zeros((inn.n_blocks, inn.n)), w)
            nu[:, i] = r[:, :m]
            states.append(r[:, m:])
            if sb is not None:
                v = np.hstack([r[:, m:], u, np.ones((N, 1))])
                rs, _ = sb.run(np.zeros((sb.n_blocks, sb.n)), v)
                f = self.filters[i]
                bs = [sn[1] for sn in f.sens if sn[1] > 0]
                deltas = np.repeat(bs, m)
                U[:, i] = opts.margin * (np.abs(rs) * deltas).reshape(N, len(bs), m).sum(axis=1)
        # false-alarm control: per-sample level from alpha over the record
        from scipy.stats import norm

        c = float(norm.isf(opts.alpha / (2.0 * max(N, 1))))
        bound = U + c * sig[None]
        z = np.abs(nu) / bound
        tau_f = 1.0 / self.rho
        W = max(5, int(round((opts.window or 3 * tau_f) / dt)))
        settle = max(1, int(round((opts.settle or 5 * tau_f) / dt)))
        missed = max(W, int(round((opts.missed_after or 20 * tau_f) / dt)))
        # mode costs: windowed, capped per output
        zc = np.minimum((nu / (sig[None] + U)) ** 2, 25.0)
        zc[missing[:, None, :].repeat(M, 1)] = 25.0
        cost = np.cumsum(zc.sum(axis=2), axis=0)
        cost = cost - np.vstack([np.zeros((W, M)), cost[:-W]])
        expl = np.abs(nu) <= bound        # (N, M, m) output explained by mode i
        self._u, self._y = u, y
        est, switches, dfaults = self._modes(t, cost, expl, states, W, missed, m, settle)
        est, switches = _drop_blips(t, est, switches, self._by_guard, settle + W)
        # detection on the active mode
        act = np.array([-1 if e is None else e for e in est])
        alarms = np.zeros((N, m), dtype=bool)
        cus = np.zeros((N, m))
        kappa = 0.8 + opts.kappa
        mu0, var0 = 0.798 - kappa, 0.363
        hcus = math.log(max(N, 2) / opts.alpha) * var0 / (2 * abs(mu0))
        quiet = np.ones(N, dtype=bool)
        quiet[:settle] = False
        for s in switches:
            # from the window the switch was decided on to the filters' settling
            k, k0s = int(np.searchsorted(t, s.time)), int(np.searchsorted(t, s.onset))
            quiet[max(0, k0s - W):k + settle] = False
        ia = np.where(act >= 0, act, 0)
        Ua = U[np.arange(N), ia]
        taua = tau[ia]
        # an output is suspect when no mode explains it (a late switch decision
        # cannot raise an alarm: the new mode's filter explains the output)
        za = np.nanmin(z, axis=1)
        exc = np.nanmin((np.abs(nu) - U) / sig[None], axis=1)
        ok = quiet & (act >= 0)
        hj = hcus * taua
        over = (za > 1.0) & ok[:, None]
        runl = _runlength(over)
        # CUSUM g_k = max(0, g_{k-1} + x_k), restarted at every sample not ok:
        # g = S - running min of S within each ok segment (Lindley)
        x = np.where(ok[:, None], exc - kappa, 0.0)
        seg = np.cumsum(~ok)
        S = np.cumsum(x, axis=0)
        g = np.empty_like(S)
        for sid in np.unique(seg[ok]) if ok.any() else []:
            idx = np.flatnonzero(ok & (seg == sid))
            Ss = S[idx] - (S[idx[0] - 1] if idx[0] > 0 else 0.0)
            g[idx] = Ss - np.minimum(np.minimum.accumulate(Ss, axis=0), 0.0)
        g[~ok] = 0.0
        cus = g
        if self.noise_std.any():
            same = np.vstack([np.zeros((1, m), bool), y[1:] == y[:-1]]) & (self.noise_std > 0)
            fro = _runlength(same & ok[:, None])
        else:
            fro = np.zeros((N, m), int)
        trig = (runl >= opts.persistence) | (g > hj) | (fro >= opts.persistence)
        first = np.where(trig.any(axis=0), np.argmax(trig, axis=0), -1)
        zero_idx = np.where((g == 0) | ~ok[:, None], np.arange(N)[:, None], 0)
        last0 = np.maximum.accumulate(zero_idx, axis=0)
        onset = np.full(m, -1)
        frozen = np.zeros(m, int)
        for j in range(m):
            k = first[j]
            if k >= 0:
                alarms[k:, j] = True
                start_run = k - runl[k, j] + 1 if runl[k, j] else k
                onset[j] = min(last0[k, j] + 1, start_run)
                frozen[j] = fro[k, j]
        # isolation and estimation
        candidates, estimate, isolated = [], None, []
        if (first >= 0).any():
            kd = int(first[first >= 0].min())
            k0 = int(onset[first >= 0].min())
            a = int(ia[kd])
            stuck = [j for j in range(m) if frozen[j] >= opts.persistence]
            candidates, estimate = self._isolate(t, u, y, nu, sig, tau, Ua, ia, states, k0, kd,
                                                 dt, stuck)
            best = candidates[-1][1][0] if candidates and candidates[-1][1] else None
            if best and best.startswith("sensor:"):
                isolated = [(float(t[kd]), best.split(":", 1)[1])]
            del a
        mode_estimate = [None if e is None else self.mode_names[e] for e in est]
        M_ = len(self.mode_names)
        res = DiagnosisResult(
            t=t, residuals=nu, thresholds=np.nanmax(bound, axis=0), signatures=~expl,
            alarms=alarms, isolated=isolated, mode_estimate=mode_estimate,
            mode_votes=np.argmin(np.abs(nu), axis=1).astype(np.intp),
            mode_names=list(self.mode_names), output_names=list(self.output_names),
            monitored=np.ones((M_, m), dtype=bool), method="robust", switches=switches,
            discrete_faults=dfaults)
        res.candidates = candidates
        res.estimates = [estimate] if estimate else []
        res.bounds = bound
        return res

    def minimal_detectable(self, result) -> dict:
        """Smallest step bias per sensor and actuator this method detects, from a fault-free result.

        For each class and mode: the fault-free bound (median over the second
        half of the record) against the innovation response of a unit step
        fault (over half the record), as the detector reads it: the largest
        over time of the smallest ``|nu_j|`` over ``persistence`` consecutive
        samples. The full-output filters absorb most of a constant sensor
        bias into their state, so a sensor step is mostly seen at its onset.
        The smallest size over outputs and modes (a persistent fault shows
        in the mode that reveals it). ``{"sensor:<o>": size, "actuator:<u>":
        size}`` in signal units.
        """
        N = len(result.t)
        dt = float(np.median(np.diff(result.t)))
        B = np.median(result.bounds[N // 2:], axis=0)          # (M, m)
        L = max(10, N // 2)
        P = max(1, self.options.persistence)
        m, p = len(self.output_names), len(self.input_names)
        out = {}

        def seen(r):
            a = np.abs(r)
            if P > 1:
                a = np.min(np.stack([a[k:len(a) - P + 1 + k] for k in range(P)]), axis=0)
            return a.max(axis=0)

        for j, o in enumerate(self.output_names):
            sizes = []
            for i, (inn, *_r) in enumerate(self._banks(dt)):
                wv = np.zeros((L, p + m + 1))
                wv[:, p + j] = 1.0
                r, _ = inn.run(np.zeros((inn.n_blocks, inn.n)), wv)
                sizes.append(_min_ratio(B[i], seen(r[:, :m])))
            out[f"sensor:{o}"] = float(min(sizes))
        for q, u in enumerate(self.input_names):
            sizes = []
            for i, (inn, sb, Phi, Ga, Gb) in enumerate(self._banks(dt)):
                f = self.filters[i]
                r = _plant_response(f, Phi, Ga, Gb, dt, np.ones(L), q, L, m)
                sizes.append(_min_ratio(B[i], seen(r)))
            out[f"actuator:{u}"] = float(min(sizes))
        return out

    # -- modes ----------------------------------------------------------------
    def _modes(self, t, cost, expl, states, W, missed, m, settle):
        from .result import DiscreteFault, Switch

        N, M = cost.shape
        names = self.mode_names
        aut = self.automaton
        a = names.index(aut.initial) if aut is not None and aut.initial in names else None
        if a is None:
            a = int(np.argmin(cost[min(N - 1, W)]))
        allowed = np.ones((M, M), dtype=bool)
        guards = {}
        if aut is not None:
            allowed[:] = False
            for tr in aut.transitions:
                if tr.source in names and tr.target in names:
                    allowed[names.index(tr.source), names.index(tr.target)] = True
                    guards.setdefault(names.index(tr.source), []).append(
                        (names.index(tr.target), tr.guard))
        margin = max(9.0, 3.0 * math.sqrt(2.0 * W * m))
        est: list = [None] * N
        switches, dfaults = [], []
        dwell_until = 0
        held = {}
        self._by_guard = []
        veto: set = set()
        last = None
        no_mode = 0
        reported_missed = set()
        import sympy

        from bondgraph.model import symbol

        syms = [symbol(o) for o in self.output_names]
        gtrue = {}
        # guards read the measurements averaged over 3 samples (noise / sqrt 3, one
        # sample of lag; the filter's estimate lags by its time constant)
        ys = self._y.copy()
        ys[2:] = (self._y[2:] + self._y[1:-1] + self._y[:-2]) / 3.0
        for src, lst in guards.items():
            yh = ys.T
            for tgt, gd in lst:
                fn = lambdify_numpy(syms, gd.expr)
                gtrue[(src, tgt)] = np.broadcast_to(np.asarray(fn(yh), dtype=bool), (N,))
        guards = {src: [(tgt, gtrue[(src, tgt)]) for tgt, _ in lst] for src, lst in guards.items()}
        best = np.argmin(cost, axis=1)
        nomode = (~expl).sum(axis=2).min(axis=1) > m / 2
        for k in range(N):
            if nomode[k]:
                no_mode += 1
            else:
                no_mode = 0
            if no_mode == W:
                dfaults.append(DiscreteFault(float(t[k]), "no-mode",
                                             "no mode explains the data (more than half of the "
                                             "outputs unexplained by every mode)"))
            gb = None
            for tgt, gt in guards.get(a, []):
                if gt[k]:
                    held[(a, tgt)] = held.get((a, tgt), 0) + 1
                    if held[(a, tgt)] >= 1:
                        gb = tgt
                else:
                    held[(a, tgt)] = 0
                    veto.discard((a, tgt))
            if k >= dwell_until and k >= W:
                c = cost[k]
                b = int(best[k])
                target, by_guard = None, False
                if gb is not None and (a, gb) not in veto:
                    # the automaton's guard holds: follow it (the target's filter has
                    # run in the wrong mode, its cost is no evidence yet)
                    target, by_guard = gb, True
                elif b != a and c[b] < c[a] - margin:
                    target = b
                    if last is not None and last[1] == a and last[0] == b and last[2]:
                        # the residuals undo a switch the guard asked for: veto it while
                        # the guard holds
                        veto.add((b, a))
                elif gb is not None and held[(a, gb)] >= missed and (a, gb) not in reported_missed:
                    reported_missed.add((a, gb))
                    dfaults.append(DiscreteFault(float(t[k]), "missed-switch",
                                                 f"the guard {names[a]} -> {names[gb]} holds but "
                                                 f"the residuals stay in {names[a]} (switch stuck?)"))
                if target is not None:
                    if not allowed[a, target]:
                        dfaults.append(DiscreteFault(float(t[k]), "unexpected-switch",
                                                     f"{names[a]} -> {names[target]} is not a "
                                                     f"transition of the automaton"))
                    k0 = max(0, k - (3 if by_guard else W))
                    switches.append(Switch(float(t[k]), float(t[k0]), names[a], names[target]))
                    self._by_guard.append(by_guard)
                    last = (a, target, by_guard)
                    a = target
                    held = {}
                    # the new mode's filter settles before the residuals may decide again
                    dwell_until = k + settle
            est[k] = a if no_mode < W else None
        return est, switches, dfaults

    # -- isolation --------------------------------------------------------------
    def _isolate(self, t, u, y, nu, sig, tau, Ua, ia, states, k0, kd, dt, stuck):
        m = y.shape[1]
        a = int(ia[kd])
        f = self.filters[a]
        inn, sb, Phi, Ga, Gb = self._banks(dt)[a]
        # the hypotheses' responses hold while mode a is active: the window ends at
        # the next estimated switch (the filter of another mode responds otherwise)
        nxt = np.flatnonzero(ia[kd:] != a)
        N = kd + (int(nxt[0]) if nxt.size else len(ia) - kd)
        t, u, y, Ua = t[:N], u[:N], y[:N], Ua[:N]
        L = N - k0
        p = len(self.input_names)
        # the tolerances leave a slowly varying offset on the innovations: take the
        # level just before the onset (same mode) as the baseline of the fit
        pre = np.flatnonzero(ia[:k0] != a)
        b0 = int(pre[-1]) + 1 if pre.size else 0
        nb = max(0, min(k0 - b0, int(round(10.0 / (self.rho * dt)))))   # 10 time constants
        base = nu[k0 - nb:k0, a].mean(axis=0) if nb >= 5 else np.zeros(m)
        ν = nu[k0:N, a] - base
        wgt = 1.0 / (sig[a] ** 2)
        # responses: unit signals through the active mode's filter, from rest at k0
        tt = t[k0:] - t[k0]
        xs = states[a][k0:N]
        resp = {}
        for (label, kind, target) in self.hyp:
            if kind in ("bias", "drift", "gain") and label.startswith("sensor:"):
                j = self.output_names.index(target)
                sgn = {"bias": np.ones(L), "drift": tt, "gain": y[k0:, j]}[kind]
                wv = np.zeros((L, p + m + 1))
                wv[:, p + j] = sgn
                r, _ = inn.run(np.zeros((inn.n_blocks, inn.n)), wv)
                resp[(label, kind)] = r[:, :m]
            elif label.startswith("actuator:"):
                q = self.input_names.index(target)
                sgn = np.ones(L) if kind == "bias" else u[k0:, q]
                resp[(label, kind)] = _plant_response(f, Phi, Ga, Gb, dt, sgn, q, L, m)
            elif kind == "parameter":
                sidx = [s[0] for s in f.sens].index(target) if target in [s[0] for s in f.sens] else None
                if sidx is None:
                    continue
                _, _, dA, dB, dC, dD, du, v0 = f.sens[sidx]
                # per unit relative change of the parameter
                resp[(label, kind)] = _param_response(f, dt, xs, u[k0:], dA, dB, dC, dD, du) * v0
        # GLR fit over growing windows: candidates over time
        marks = sorted({kd - k0 + 1} | {int(x) for x in np.geomspace(max(2, kd - k0 + 1), L, 8)})
        candidates = []
        est = None
        for Lk in marks:
            fits = []
            for key, r in resp.items():
                phi = r[:Lk]
                den = float(np.sum(phi * phi * wgt))
                if den <= 1e-300:
                    continue
                d = float(np.sum(phi * ν[:Lk] * wgt)) / den
                J = float(np.sum((ν[:Lk] - d * phi) ** 2 * wgt))
                fits.append((J, key, d, den))
            if not fits:
                continue
            fits.sort(key=lambda x: x[0])
            tc = float(np.mean(tau[a]))
            Jmin = fits[0][0]
            chi = 6.63 * tc
            labels = []
            for J, key, _, _ in fits:
                if J <= Jmin + chi and key[0] not in labels:
                    labels.append(key[0])
            for j in stuck:
                lab = f"sensor:{self.output_names[j]}"
                labels = [lab] + [x for x in labels if x != lab]
            candidates.append((float(t[min(N - 1, k0 + Lk - 1)]), labels))
            if Lk >= L:
                break
            # of the best label's kinds that fit as well, the simplest: a bias before
            # a drift before a gain (a gain on a steady signal is a bias)
            pref = {"bias": 0, "parameter": 0, "drift": 1, "gain": 2}
            same = [f_ for f_ in fits if f_[1][0] == fits[0][1][0] and f_[0] <= Jmin + chi]
            J, key, d, den = min(same, key=lambda f_: (pref.get(f_[1][1], 3), f_[0]))
            std = math.sqrt(tc / den)
            bias = float(np.sum(np.abs(resp[key][:Lk]) * Ua[k0:k0 + Lk] * wgt)) / den
            est = {"candidate": key[0], "kind": key[1], "size": d, "std": std,
                   "uncertainty_bound": bias, "onset": float(t[k0]),
                   "unit": "relative change" if key[1] in ("gain", "parameter") else "signal units"}
            if key[1] == "gain" and key[0].startswith("sensor:"):
                # a gain on a slowly varying signal is read as the bias it amounts to
                jj = self.output_names.index(key_target(key, self.hyp))
                est["equivalent_bias"] = d * float(np.mean(y[k0:k0 + Lk, jj]))
            if key[1] == "parameter":
                p0 = f.sens[[s[0] for s in f.sens].index(key_target(key, self.hyp))]
                est["parameter"] = p0[0]
                est["nominal"] = p0[7]
                est["absolute"] = d * p0[7]
        if stuck and est is not None:
            j = stuck[0]
            est = {"candidate": f"sensor:{self.output_names[j]}", "kind": "stuck",
                   "size": float(y[kd, j]), "std": 0.0, "uncertainty_bound": 0.0,
                   "onset": float(t[k0]), "unit": "reading"}
        return candidates, est


def run_robust(bank, t, dt, w, missing, T, *, x0=None, mode0=None, options=None,
               label="robust"):
    """Offline driver of the method registry (:mod:`diagnosis.methods`).

    ``options`` is a :class:`RobustOptions`; its ``models`` (symbolic) give the
    parameter sensitivities, else the bank's numeric models are used with the
    noise bound only. The bank's thresholds ``T`` are not used: the bounds
    follow from the tolerances and the noise.
    """
    opts = options if isinstance(options, RobustOptions) else RobustOptions()
    models = opts.models or {mm.name: mm for mm in bank.models}
    key = ("robust", id(models), opts.tolerance, tuple(sorted((opts.noise or {}).items())))
    cache = bank.__dict__.setdefault("_robust_cache", {})
    if key not in cache:
        cache[key] = RobustDiagnoser(models, bank.automaton, noise=opts.noise,
                                     tolerance=opts.tolerance, options=opts)
    p = bank.n_inputs
    y = np.array(w[:, p:], dtype=float)
    y[missing] = np.nan
    res = cache[key].run(t, w[:, :p], y)
    res.method = label
    return res


class RobustStepper:
    """The robust method needs the record (windowed costs, GLR over the window)."""

    history = 0

    def __init__(self, *args, **kwargs):
        raise RobustError("the robust method runs offline only (bank.run); stream with "
                          "method='rewind' or 'paper'")


def _min_ratio(bound, gain) -> float:
    g = np.abs(np.asarray(gain, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(g > 1e-12, bound / g, np.inf)
    return float(np.min(r))


def _drop_blips(t, est, switches, by_guard, span):
    """A switch found by the residuals alone and undone by them within ``span``
    samples is not a switch: a fault's onset moved the residuals (the mode
    estimate keeps the first mode; detection is not paused there)."""
    keep, k = [], 0
    idx = [int(np.searchsorted(t, s.time)) for s in switches]
    est = list(est)
    while k < len(switches):
        s1 = switches[k]
        if k + 1 < len(switches):
            s2 = switches[k + 1]
            if s2.target == s1.source and idx[k + 1] - idx[k] <= span \
                    and not by_guard[k] and not by_guard[k + 1]:
                a = est[idx[k] - 1] if idx[k] > 0 else est[idx[k]]
                for j in range(idx[k], idx[k + 1]):
                    est[j] = a
                k += 2
                continue
        keep.append(s1)
        k += 1
    return est, keep


def _runlength(b: np.ndarray) -> np.ndarray:
    """Length of the run of True ending at each row (per column)."""
    N = b.shape[0]
    idx = np.arange(1, N + 1)[:, None]
    last_false = np.maximum.accumulate(np.where(~b, idx, 0), axis=0)
    return np.where(b, idx - last_false, 0)


def key_target(key, hyp):
    for label, kind, target in hyp:
        if (label, kind) == key:
            return target
    raise KeyError(key)


def _plant_response(f, Phi, Ga, Gb, dt, sgn, q, L, m):
    """Innovation response to an actuator fault signal ``sgn`` on input ``q``."""
    n = f.n
    # e' = F e + (B_q - K D_q) s, nu = C e + D_q s
    Gq = (f.B[:, [q]] - f.K @ f.D[:, [q]])
    P, A_, B_ = discretize(f.F, Gq, dt, "foh")
    bank = BlockBank(np.repeat(P[None], m, 0), np.repeat(A_[None], m, 0), np.repeat(B_[None], m, 0),
                     f.C, f.D[:, [q]])
    r, _ = bank.run(np.zeros((m, n)), sgn.reshape(-1, 1))
    return r


def _param_response(f, dt, xs, u, dA, dB, dC, dD, du):
    """Innovation response to a unit step of a parameter from the window start."""
    n, m = f.n, f.m
    L = xs.shape[0]
    q = n + u.shape[1] + 1
    G = np.hstack([dA - f.K @ dC, dB - f.K @ dD, ((f.B - f.K @ f.D) @ du).reshape(-1, 1)])
    P, A_, B_ = discretize(f.F, G, dt, "foh")
    jv = np.hstack([dC, dD, (f.D @ du).reshape(-1, 1)])
    bank = BlockBank(np.repeat(P[None], m, 0), np.repeat(A_[None], m, 0), np.repeat(B_[None], m, 0),
                     f.C, jv)
    wv = np.hstack([xs, u, np.ones((L, 1))])
    r, _ = bank.run(np.zeros((m, n)), wv)
    del q
    return r
