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
   (correlation-inflated) and a bound from the uncertain parameters. The onset
   is searched back through detection pauses and through switches a sensor
   fault made the tracker take (the GLR over the onset and the plant's mode,
   ``_onset_search``); after a sensor is isolated with a size, the modes are
   tracked again on its corrected reading and the fault fitted again on them
   (fault accommodation, ``_accommodated``).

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
from .robust_detectable import _segments
from .robust_kernels import (GUARDLESS, MISSED, NO_MODE, evidence_running, modal, modal_run,
                             signed_spread, spread, track_modes)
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
        self.u0 = _inputs(ss, params)
        self.states = list(getattr(ss, "states", None) or [])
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

    def without_output(self, j):
        return _without(self, j)


def _without(f, j):
    """A copy of a :class:`_ModeFilter` that does not read output ``j``."""
    import copy

    g = copy.copy(f)
    g.C, g.D = np.delete(f.C, j, 0), np.delete(f.D, j, 0)
    g.m = f.m - 1
    g.noise = np.delete(np.asarray(f.noise), j) if np.ndim(f.noise) else f.noise
    g.sens = [(k, dl, dA, dB, np.delete(dC, j, 0), np.delete(dD, j, 0), du, v0)
              for (k, dl, dA, dB, dC, dD, du, v0) in f.sens]
    return g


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


def _zoh(A, B, dt):
    """Exact ZOH discretisation ``(Ad, Bd)`` (inputs held over each sample period)."""
    Ad, Bd, _ = discretize(A, B, dt, "zoh")
    return Ad, Bd


def _dgain(Ad, C, rho, dt, mode, partial=False):
    """Predictor gain ``L`` placing ``Ad - L C`` at ``exp(-rho (1 + 0.1 k) dt)``.

    ``partial``: when the pair is not observable, place the observable part
    only and leave the unobservable one open loop (``L`` zero on it; its
    estimate is then a model prediction, meant for short horizons).
    """
    import control

    n = Ad.shape[0]
    if n == 0:
        return np.zeros((0, C.shape[0]))
    poles = [math.exp(-rho * (1.0 + 0.1 * k) * dt) for k in range(n)]
    if partial:
        O = np.vstack([C @ np.linalg.matrix_power(Ad, k) for k in range(n)])
        _, sv, Vt = np.linalg.svd(O)
        r = int(np.sum(sv > 1e-9 * max(sv[0], 1e-300))) if sv.size else 0
        if 0 < r < n:
            T = Vt                       # rows: observable directions first
            Az, Cz = T @ Ad @ T.T, C @ T.T
            L1 = np.asarray(control.place(Az[:r, :r].T, Cz[:, :r].T, poles[:r])).T
            Lz = np.vstack([L1, np.zeros((n - r, C.shape[0]))])
            return T.T @ Lz
    try:
        return np.asarray(control.place(Ad.T, C.T, poles)).T
    except Exception:   # noqa: BLE001 - python-control raises several kinds
        try:
            from scipy.linalg import solve_discrete_are

            R = np.eye(C.shape[0])
            P = solve_discrete_are(Ad.T, C.T, np.eye(n) * rho * dt, R)
            return Ad @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        except Exception as exc:  # noqa: BLE001
            raise RobustError(f"mode {mode!r}: no stable full-output observer ({exc}); "
                              "the outputs do not make the state detectable") from None


class _DFilter:
    """One mode's discrete-time full-output observer at a sample period (ZOH-exact).

    ``xhat[k+1] = Ad xhat[k] + Bd u[k] + L nu[k]``, ``nu[k] = y[k] - C xhat[k] - D u[k]``:
    exact for inputs held over each sample (the simulator's piecewise-constant
    inputs), so an input step leaves no transient in the innovations. Every
    evaluation (filter, sensitivities, fault responses) shares ``Phi = Ad - L C``
    and runs by modal first-order filters (:func:`diagnosis.robust_kernels.modal_run`).
    """

    def __init__(self, f, dt, rho, partial=False):
        self.f = f
        n, p, m = f.n, f.p, f.m
        self.n, self.p, self.m = n, p, m
        Ad, Bd = _zoh(f.A, f.B, dt)
        self.Ad, self.Bd, self.C, self.D = Ad, Bd, f.C, f.D
        L = self.L = _dgain(Ad, f.C, rho, dt, f.name, partial)
        self.Phi = Ad - L @ f.C
        self.md = modal(self.Phi)
        q = p + m + 1
        G = np.zeros((n, q))
        G[:, :p] = Bd - L @ f.D
        G[:, p:p + m] = L
        self.Gw = G
        self.Hm = np.vstack([-f.C, np.eye(n)])
        self.Jm = np.vstack([np.hstack([-f.D, np.eye(m), np.zeros((m, 1))]), np.zeros((n, q))])
        self.BL = Bd - L @ f.D
        # sensitivities, driven by v = [xhat; u; 1]: discrete derivatives of the
        # discretisation along each parameter's direction (central differences)
        self.sens = {}
        self.raw = {}          # raw discrete derivatives (dAd, dBd, dC, dD, du, value)
        for (k, delta, dA, dB, dC, dD, du, v0) in f.sens:
            eps = 1e-6 * max(1.0, float(np.abs(f.A).max(initial=0.0)) * dt) / max(
                float(np.abs(dA).max(initial=0.0)) * dt + float(np.abs(dB).max(initial=0.0)) * dt,
                1e-300) if (np.any(dA) or np.any(dB)) else 1.0
            if np.any(dA) or np.any(dB):
                hp, lp = _zoh(f.A + eps * dA, f.B + eps * dB, dt), _zoh(f.A - eps * dA,
                                                                         f.B - eps * dB, dt)
                dAd, dBd = (hp[0] - lp[0]) / (2 * eps), (hp[1] - lp[1]) / (2 * eps)
            else:
                dAd, dBd = np.zeros_like(Ad), np.zeros_like(Bd)
            self.raw[k] = (dAd, dBd, dC, dD, du, v0)
            G2 = np.hstack([dAd - L @ dC, dBd - L @ dD, (self.BL @ du).reshape(-1, 1)])
            J2 = np.hstack([dC, dD, (f.D @ du).reshape(-1, 1)])
            self.sens[k] = (delta, G2, J2, v0)
        bs = [(k, v) for k, v in self.sens.items() if v[0] > 0]
        self.bnames = [k for k, _ in bs]
        self.bdelta = np.array([v[0] for _, v in bs])
        self.bG = np.array([v[1] for _, v in bs]).reshape(len(bs), n, n + p + 1)
        self.bJ = np.array([v[2] for _, v in bs]).reshape(len(bs), m, n + p + 1)

    def x0(self, u0, y0):
        """Least-squares initial estimate: ``C x = y0 - D u0`` first, near equilibrium."""
        n = self.n
        if n == 0:
            return np.zeros(0)
        f = self.f
        sa = float(np.abs(f.A).max(initial=0.0)) or 1.0
        sc = float(np.abs(f.C).max(initial=0.0)) or 1.0
        M = np.vstack([1e3 * f.C / sc, f.A / sa])
        rhs = np.concatenate([1e3 * (y0 - f.D @ u0) / sc, -(f.B @ u0) / sa])
        return np.linalg.lstsq(M, rhs, rcond=None)[0]

    def run(self, w, x0=None):
        """Innovations (N, m) and state estimates (N, n) for ``w = [u, y, 1]``."""
        r = modal_run(self.md, self.Phi, self.Gw[None], self.Hm, self.Jm[None], w, x0)[:, 0]
        return r[:, :self.m], r[:, self.m:]

    def innovations(self, w):
        return self.run(w)[0]

    def sensitivities(self, xs, u):
        """``delta_k s_k`` (N, P, m): the innovation's sensitivity to each uncertain
        parameter, scaled by its tolerance half-width (signed; ``bnames`` order)."""
        N = xs.shape[0]
        if not self.bnames:
            return np.zeros((N, 0, self.m))
        v = np.hstack([xs, u, np.ones((N, 1))])
        return signed_spread(self.md, self.Phi, self.bG, self.C, self.bJ, self.bdelta, v)

    def evidence(self, xs, u, nu, weights, valid, blk):
        """``(bound (N, m), (E, g, G) running sums per block)`` in one compiled pass
        (:func:`diagnosis.robust_kernels.evidence_running`), or None without numba."""
        N = xs.shape[0]
        if not self.bnames:
            return None
        v = np.hstack([xs, u, np.ones((N, 1))])
        # the bound and evidence_sums' running sums in one compiled pass
        return evidence_running(self.md, self.bG, self.C, self.bJ, self.bdelta, v, nu, weights,
                                valid, blk)

    def bound(self, xs, u):
        """``sum_k |delta_k| |s_k|`` (N, m): first-order innovation spread of the tolerances."""
        N = xs.shape[0]
        if not self.bnames:
            return np.zeros((N, self.m))
        v = np.hstack([xs, u, np.ones((N, 1))])
        if self.md is None:
            rs = modal_run(None, self.Phi, self.bG, self.C, self.bJ, v)
            return np.abs(rs).transpose(0, 2, 1) @ self.bdelta
        return spread(self.md, self.bG, self.C, self.bJ, self.bdelta, v)

    def sensor_response(self, j, sig):
        L = sig.shape[0]
        w = np.zeros((L, self.p + self.m + 1))
        w[:, self.p + j] = sig
        return self.innovations(w)

    def actuator_response(self, q, sig):
        """Innovation response to a fault ``sig`` added to input ``q`` of the plant."""
        # e = x - xhat: e[k+1] = Phi e + (Bd - L D)_q s, nu = C e + D_q s
        return modal_run(self.md, self.Phi, self.BL[:, [q]][None], self.C, self.D[:, [q]][None],
                         sig.reshape(-1, 1))[:, 0]

    def param_response(self, name, xs, u):
        """Innovation response to a unit step of a parameter from the window start."""
        _, G2, J2, _ = self.sens[name]
        v = np.hstack([xs, u, np.ones((xs.shape[0], 1))])
        return modal_run(self.md, self.Phi, G2[None], self.C, J2[None], v)[:, 0]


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
        self._ramp: tuple | None = None     # see _onset_search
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

    # -- discrete-time filters ----------------------------------------------------
    def _banks(self, dt):
        key = round(dt, 15)
        if key not in self._cache:
            self._cache[key] = [_DFilter(f, dt, self.rho) for f in self.filters]
        return self._cache[key]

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
        for i, df in enumerate(self._banks(dt)):
            r = df.innovations(w)[L // 10:]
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
    def run(self, t, u, y, *, x0: Mapping[str, float] | None = None, mode0: str | None = None):
        """Diagnose a record: returns a :class:`~diagnosis.result.DiagnosisResult`.

        ``x0`` (state name -> value, the models' state names) is the plant's
        known initial state: every mode's filter starts there (a mode whose
        states it does not all name starts from the least-squares estimate of
        the first sample). ``mode0`` is the known initial mode (default the
        automaton's initial mode).
        """
        from .result import DiagnosisResult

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
        (w, banks, sig, tau, nu, U, states, bound, z, W, settle, missed, zc, csamp, nomode,
         ypred, expl, est, switches, dfaults) = self._track(t, u, y, missing, x0, mode0, dt)
        # detection on the active mode
        act = np.asarray(est)
        alarms = np.zeros((N, m), dtype=bool)
        cus = np.zeros((N, m))
        kappa = 0.8 + opts.kappa
        hcus = math.log(max(N, 2) / opts.alpha) / _lundberg(kappa)
        quiet = np.ones(N, dtype=bool)
        quiet[:settle] = False
        # the last 2 W samples are undecided: a switch there would be decided after
        # the record ends (offline detection latency)
        quiet[max(0, N - 2 * W):] = False
        for s in switches:
            # from the window the switch was decided on to the filters' settling
            # (a switch the residuals found was decided up to 2 W after it happened:
            # the excursion before the decision is the switch's, not a fault's)
            k, k0s = int(np.searchsorted(t, s.time)), int(np.searchsorted(t, s.onset))
            quiet[max(0, min(k0s, k - 2 * W) - W):k + settle] = False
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
            # the fault may have started before the detector's onset: inside a pause
            # around a switch, or before switches the tracker took because of it (a
            # biased level crossing a guard): the GLR's onset and mode, searched back
            kdet = k0
            k0, ia_i = self._onset_search(t, u, y, nu, sig, tau, U, ia, states, k0, kd, W,
                                          settle, switches, banks, ok, ramps=not stuck)
            ramp, self._ramp = self._ramp, None
            Ui = U[np.arange(N), ia_i]
            candidates, estimate = self._isolate(t, u, y, nu, sig, tau, Ui, ia_i, states, k0,
                                                 kd, dt, stuck)
            if ramp is not None and (estimate is None or (estimate["candidate"],
                                                          estimate["kind"]) != ramp):
                # an onset chosen for a drift stands only when the fit from it is that
                # drift (a step fitted from before its onset is a worse step, and the
                # fit would then name whatever else absorbs the ramp it needs)
                k0, ia_i = self._onset_search(t, u, y, nu, sig, tau, U, ia, states, kdet, kd,
                                              W, settle, switches, banks, ok, ramps=False)
                Ui = U[np.arange(N), ia_i]
                candidates, estimate = self._isolate(t, u, y, nu, sig, tau, Ui, ia_i, states,
                                                     k0, kd, dt, stuck)
            best = candidates[-1][1][0] if candidates and candidates[-1][1] else None
            if best and best.startswith("sensor:"):
                isolated = [(float(t[kd]), best.split(":", 1)[1])]
                # the faulty sensor also misleads the mode tracking (its costs, the
                # guards that read it): from the onset on, track the modes with
                # filters that do not read it
                jf = self.output_names.index(best.split(":", 1)[1])
                # switches the residuals found without their guard just before the
                # detection may be the fault's first effect (the new mode's filter
                # absorbed it, delaying the alarm): the re-tracking starts before them
                kr = min(k0, self._unguarded_before(t, switches, k0))
                redo = None
                accommodated = False
                if estimate is not None and estimate["candidate"] == best \
                        and estimate["kind"] in ("bias", "drift", "gain"):
                    # a sensor whose fault is estimated: the modes are tracked again on
                    # its corrected reading (fault accommodation), which the guards that
                    # read it can trust far more than its estimate from the other outputs
                    redo = self._accommodated(t, u, y, missing, x0, mode0, dt, jf, estimate,
                                              kr, settle, est, switches, dfaults, kd)
                    accommodated = redo is not None
                    if accommodated and redo[0] == list(est):
                        # the corrected reading's guards agree with the first pass: the
                        # modes tracked without the sensor replace it only where the
                        # other outputs prefer them significantly (their guards read the
                        # sensor's far rougher estimate from the other outputs)
                        alt = self._without_sensor(t, u, y, w, dt, jf, kr, csamp, ypred, W,
                                                   missed, settle, nomode, zc, est, states,
                                                   switches, dfaults, prefer_first=True)
                        if alt is not None:
                            redo, accommodated = alt, False
                if redo is None:
                    redo = self._without_sensor(t, u, y, w, dt, jf, kr, csamp, ypred, W,
                                                missed, settle, nomode, zc, est, states,
                                                switches, dfaults)
                if redo is not None:
                    est, switches, dfaults = redo
                    act = np.asarray(est)
                    if accommodated:
                        # the fit again on the modes the corrected reading gives (the
                        # first fit's window ran on modes the faulty reading misled)
                        ia2 = np.where(act >= 0, act, 0)
                        c2, e2 = self._isolate(t, u, y, nu, sig, tau, U[np.arange(N), ia2],
                                               ia2, states, k0, kd, dt, stuck)
                        if c2 and c2[-1][1] and c2[-1][1][0] == best and e2 is not None \
                                and e2["candidate"] == best:
                            candidates, estimate = c2, e2
            del a
        mode_estimate = np.array(list(self.mode_names) + [None], dtype=object)[act].tolist()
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
        # the method's own extras (bounds; what minimal_detectable reads back)
        detector = {"ok": ok, "est": np.asarray(act)}
        for name, val in (("bounds", bound), ("_robust_states", states), ("_robust_u", u),
                          ("_robust_y", y), ("_robust_detector", detector)):
            setattr(res, name, val)
        return res

    def _track(self, t, u, y, missing, x0, mode0, dt):
        """Filters, bounds and the mode tracking of a record (``run``'s first part;
        run again on a record whose faulty sensor is corrected, see ``_accommodated``)."""
        N, M, m = t.size, len(self.filters), y.shape[1]
        opts = self.options
        w = np.hstack([u, y, np.ones((N, 1))])
        banks = self._banks(dt)
        sig, tau = self._noise_stats(dt)
        ranges = np.ptp(y, axis=0)
        floor = 1e-6 * np.where(ranges > 0, ranges, 1.0)
        sig = np.maximum(sig, floor[None])
        nu = np.empty((N, M, m))
        U = np.zeros((N, M, m))
        tau_f = 1.0 / self.rho
        W = max(5, int(round((opts.window or 3 * tau_f) / dt)))
        # the windowed mode evidence (see _verified) sums over blocks of a quarter
        # cost window; its per-block sums come with the bound in one pass
        blk = max(1, W // 4)
        evid = opts.prior > 0 and M > 1
        valid = ~missing.any(axis=1)
        states, sums = [], []
        for i, df in enumerate(banks):
            nu[:, i], xs = df.run(w, self._start(df, x0, u[0], y[0]))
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
        self._blk = blk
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
        cost = np.cumsum(csamp, axis=0)
        cost = cost - np.vstack([np.zeros((W, M)), cost[:-W]])
        expl = np.abs(nu) <= bound        # (N, M, m) output explained by mode i
        nomode = (~expl).sum(axis=2).min(axis=1) > m / 2
        ypred = y[:, None, :] - nu        # each mode's one-step prediction of y
        if mode0 is not None and mode0 not in self.mode_names:
            raise RobustError(f"mode0 {mode0!r} is not a mode ({', '.join(self.mode_names)})")
        self._mode0 = mode0
        self._guard_bound = bound
        self._t = t
        est, switches, dfaults = self._modes(t, csamp, cost, nomode, ypred, W, missed, m, settle)
        est, switches = _drop_blips(t, est, switches, self._by_guard, settle + W)
        # a switch the residuals found while its guard did not hold is a switch fault
        # or a continuous fault the new mode's filter happens to absorb (a level
        # sensor's bias): the one that explains the data after it better stands; for
        # a fault, the residuals may not switch there and the modes are tracked again
        hold = np.zeros(N, dtype=bool)
        gl = self._guard_functions()
        for k0s, k, a_, b_, nxt in self._guardless:
            lo, hi = k0s + settle, min(nxt, N - 2 * W)
            # the fault hypothesis keeps the plant in a only until a guard out of a
            # (nearly) holds: the automaton would switch there, fault or not
            outs = [r for r, g in enumerate(gl) if g[0] == a_]
            if outs and hi > lo:
                lh = np.flatnonzero(self._loose[outs, lo:hi].any(axis=0))
                if lh.size:
                    hi = lo + int(lh[0])
            if hi - lo >= W and (
                    self._switch_or_fault(t, u, y, nu, sig, U, states, dt, k0s, lo, hi, a_, b_,
                                          tau)
                    or (evid and hi - lo >= 4 * W and self._fault_explains(
                        t, u, y, nu, sig, tau, states, dt, a_, b_, lo, hi,
                        float(opts.prior), sums))):
                hold[max(0, k0s - 2 * W):hi] = True
        if hold.any():
            est, switches, dfaults = self._modes(t, csamp, cost, nomode, ypred, W, missed, m,
                                                 settle, hold=hold)
            est, switches = _drop_blips(t, est, switches, self._by_guard, settle + W)
        # the segments of the mode estimate checked by the windowed evidence of every
        # mode (tolerances as nuisance): a switch the data say did not happen (stuck),
        # or one the tracker missed
        if evid:
            est, switches, dfaults = self._verified(
                t, u, y, nu, sig, U, tau, sums, states, dt, W, settle, missed, m, csamp, cost,
                nomode, ypred, hold, est, switches, dfaults)
        return (w, banks, sig, tau, nu, U, states, bound, z, W, settle, missed, zc, csamp,
                nomode, ypred, expl, est, switches, dfaults)

    @staticmethod
    def _start(df, x0, u0, y0):
        """A filter's initial state: the known ``x0`` where it names every state of
        the mode, else the least-squares estimate from the first sample."""
        names = df.f.states
        if x0 and names and all(s in x0 for s in names):
            return np.array([float(x0[s]) for s in names])
        return df.x0(u0, y0)

    def minimal_detectable(self, result, *, worst_mode: bool = True, onsets=None,
                           coverage: float = 0.95, labels=None, n_onsets: int = 20) -> dict:
        """Smallest fault per class this method detects, from a fault-free result.

        For each class, onsets spread over ``onsets``: the smallest size the
        3-sample rule detects at each onset, exactly (the faulty innovations
        are the fault-free ones plus the size times the filters' response to
        the fault, moved against it by the mismatch a plant within its
        tolerances typically leaves), and the ``coverage`` quantile over the
        onsets (:mod:`diagnosis.robust_detectable`). A fault of at least the
        reported size is detected for that share of onsets; the CUSUM, which
        detects smaller persistent faults, is not credited.

        Parameters
        ----------
        result : DiagnosisResult
            Of this diagnoser on a fault-free record.
        worst_mode : bool
            True (default): the coverage quantile over onsets (whatever the
            mode at the onset); False: the onset that reveals the class best.
        onsets : (float, float), optional
            Onset range, s (default 10 % to 80 % of the record).
        coverage : float
            Share of onsets detected at the reported size (default 0.95).
        labels : collection of str, optional
            Only these classes (default every sensor, actuator and parameter).
        n_onsets : int
            Onsets evenly spread over the range (the coverage quantile is over them).

        Returns
        -------
        dict
            ``"sensor:<o>"`` (bias, output units), ``"sensor:<o>/drift"``
            (rate, output units per second, detected by the record's end),
            ``"sensor:<o>/gain"`` (relative gain error), ``"actuator:<u>"``
            (bias, input units), ``"actuator:<u>/gain"`` (relative gain) and
            ``"component:<p>"`` (relative step of the parameter, either sign
            it can take). ``inf`` where fewer than ``coverage`` of the onsets
            are detected at any size.
        """
        from .robust_detectable import detectable_sizes

        return detectable_sizes(self, result, onsets=onsets, coverage=coverage,
                                worst=worst_mode, labels=labels, n_onsets=n_onsets)

    # -- modes ----------------------------------------------------------------
    def _guard_functions(self):
        """Compiled guards ``[(source, target, fn(y.T) -> bool)]`` (built once)."""
        if "guards" not in self._cache:
            from bondgraph.model import symbol

            names = self.mode_names
            syms = [symbol(o) for o in self.output_names]
            out = []
            for tr in getattr(self.automaton, "transitions", None) or ():
                if tr.source in names and tr.target in names:
                    out.append((names.index(tr.source), names.index(tr.target),
                                lambdify_numpy(syms, tr.guard.expr)))
            self._cache["guards"] = out
        return self._cache["guards"]

    def _reduced_banks(self, dt, j):
        """Filters of every mode that do not read output ``j`` and their noise std,
        or None when the other outputs leave a mode undetectable."""
        key = ("without", round(dt, 15), j)
        if key not in self._cache:
            try:
                fl = [_DFilter(f.without_output(j), dt, self.rho, partial=True)
                      for f in self.filters]
            except (RobustError, ValueError, np.linalg.LinAlgError):
                fl = None
            if fl is not None and any(np.max(np.abs(np.linalg.eigvals(d.Phi)), initial=0.0)
                                      > 1.0 + 1e-9 for d in fl):
                fl = None          # an unobservable unstable part: no such filter
            sig = None
            if fl is not None:
                keep = [c for c in range(len(self.output_names)) if c != j]
                p, mr = len(self.input_names), len(keep)
                L = int(min(20000, max(4000, 40 / (self.rho * dt))))
                v = np.random.default_rng(7).standard_normal((L, mr)) * self.noise_std[keep]
                wv = np.hstack([np.zeros((L, p)), v, np.zeros((L, 1))])
                sig = np.array([d.innovations(wv)[L // 10:].std(axis=0) for d in fl])
            self._cache[key] = (fl, sig)
        return self._cache[key]

    def _unguarded_before(self, t, switches, k0):
        """The onset of the earliest switch of the unbroken run of switches before
        ``k0`` that no guard backs (back to the last guarded one), else ``k0``.
        A guard backs a switch when it held on the source mode's nominal prediction
        near it (a guard that holds only within the fault-free bound of the
        prediction lets the tracker switch, but is no evidence the switch was real)."""
        gl = self._guard_functions()
        near = getattr(self, "_near_nominal", None)
        names = self.mode_names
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

    def _accommodated(self, t, u, y, missing, x0, mode0, dt, j, e, kr, settle, first_est,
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
        tr = self._track(t, u, y2, missing, x0, mode0, dt)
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

    def _without_sensor(self, t, u, y, w, dt, j, k0, csamp, ypred, W, missed, settle, nomode,
                        zfull, first_est, states, first_switches=(), first_dfaults=(),
                        prefer_first=False):
        """Mode tracking again, from ``k0`` on without output ``j`` (see run);
        ``prefer_first``: the first pass stands unless the other outputs prefer the new
        sequence significantly (else: unless they prefer the first pass)."""
        fl, sig = self._reduced_banks(dt, j)
        if fl is None:
            return None
        N, m = y.shape
        keep = [c for c in range(m) if c != j]
        p = u.shape[1]
        wr = np.hstack([w[:, :p], y[:, keep], np.ones((N, 1))])
        ranges = np.ptp(y[:, keep], axis=0)
        sig = np.maximum(sig, 1e-6 * np.where(ranges > 0, ranges, 1.0)[None])
        from scipy.special import ndtri

        c = float(-ndtri(self.options.alpha / (2.0 * max(N, 1))))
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
            Ur[ks:] = self.options.margin * d.bound(xs[ks:], u[ks:])
            # costs over the other outputs (scaled to the same number of outputs):
            # from the filters that do not read the sensor, and the full filters'
            # costs without its term
            cr[ks:, i] = np.minimum((nur[ks:] / (sig[i] + Ur[ks:])) ** 2, 25.0).sum(axis=1) \
                * m / max(1, m - 1)
            cf[ks:, i] = (csamp[ks:, i] - zfull[ks:, i, j]) * m / max(1, m - 1)
            f = self.filters[i]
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
            est, switches, dfaults = self._modes(t, cs, cost, nm, yp, W, missed, m, settle)
            est, switches = _drop_blips(t, est, switches, self._by_guard, settle + W)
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

    def _modes(self, t, csamp, cost, nomode, ypred, W, missed, m, settle, hold=None,
               force=None, block=None):
        from .result import DiscreteFault, Switch

        N, M = cost.shape
        names = self.mode_names
        aut = self.automaton
        mode0 = getattr(self, "_mode0", None)
        a = names.index(mode0) if mode0 is not None else (
            names.index(aut.initial) if aut is not None and aut.initial in names else None)
        if a is None:
            a = int(np.argmin(cost[min(N - 1, W)]))
        allowed = np.ones((M, M), dtype=bool)
        gl = self._guard_functions()
        if aut is not None:
            allowed[:] = False
            for src, tgt, _ in gl:
                allowed[src, tgt] = True
        margin = max(9.0, 3.0 * math.sqrt(2.0 * W * m))
        # a guard out of mode s reads s's one-step prediction of the outputs,
        # y[k] - nu_s[k] (filtered, and computed before sample k is seen: a state
        # jump at the switch, such as a clutch engaging, cannot hide the crossing
        # that caused it)
        gsrc = np.array([g[0] for g in gl], dtype=np.int64)
        gtgt = np.array([g[1] for g in gl], dtype=np.int64)
        best = np.argmin(cost, axis=1)
        # the guard rows depend on the predictions and bounds only: computed once per
        # record, the same for every re-tracking of it (hold/force/block differ)
        bnd = getattr(self, "_guard_bound", None)
        memo = getattr(self, "_guard_memo", None)
        if memo is not None and memo[0] is ypred and memo[1] is bnd and memo[2] is gl \
                and memo[3] == (W, settle):
            gtrue, loose, strict, near, near_nominal = memo[4]
        else:
            gtrue, loose, strict, near, near_nominal = self._guard_rows(gl, ypred, bnd, N, W,
                                                                        settle)
            self._guard_memo = (ypred, bnd, gl, (W, settle),
                                (gtrue, loose, strict, near, near_nominal))
        self._loose = loose
        self._near_nominal = near_nominal
        self._strict = strict
        # "no mode explains the data" must outlast the decision of a switch that
        # would explain it (window, then the new filter's settling)
        est_i, sw, dfl = track_modes(cost, best, nomode, gsrc, gtgt, gtrue, allowed, a, W,
                                     missed, settle, margin, gp=max(1, self.options.persistence),
                                     NW=2 * W + settle, near=near, hold=hold, force=force,
                                     block=block)
        self._near = near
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
        switches = [Switch(float(t[k]), float(t[k0]), names[s_], names[g_])
                    for k, k0, s_, g_, _ in sw]
        self._by_guard = [bool(b) for *_, b in sw]
        dfaults = []
        self._guardless = []        # (onset, k, source, target, next switch)
        ks = [int(r[0]) for r in sw]
        for k, kind, s_, g_ in dfl:
            if kind == GUARDLESS and k in ks:
                i = ks.index(k)
                if i + 1 < len(sw) and int(sw[i + 1][3]) == s_ and not sw[i + 1][4] \
                        and ks[i + 1] - k <= settle + W:
                    continue        # a blip the residuals undid (see _drop_blips)
                self._guardless.append((int(sw[i][1]), k, int(s_), int(g_),
                                        ks[i + 1] if i + 1 < len(sw) else N))
            if kind == NO_MODE:
                dfaults.append(DiscreteFault(float(t[k]), "no-mode",
                                             "no mode explains the data (more than half of the "
                                             "outputs unexplained by every mode)"))
            elif kind == MISSED:
                dfaults.append(DiscreteFault(float(t[k]), "missed-switch",
                                             f"the guard {names[s_]} -> {names[g_]} holds but "
                                             f"the residuals stay in {names[s_]} (switch stuck?)",
                                             self._switch_label(s_, g_)))
            elif kind == GUARDLESS:
                dfaults.append(DiscreteFault(float(t[k]), "unexpected-switch",
                                             f"{names[s_]} -> {names[g_]} without its guard "
                                             f"holding (switch stuck or failed?)",
                                             self._switch_label(s_, g_)))
            else:
                dfaults.append(DiscreteFault(float(t[k]), "unexpected-switch",
                                             f"{names[s_]} -> {names[g_]} is not a "
                                             f"transition of the automaton",
                                             self._switch_label(s_, g_)))
        dfaults.sort(key=lambda d: d.time)
        return est_i, switches, dfaults

    @staticmethod
    def _guard_rows(gl, ypred, bnd, N, W, settle):
        """:meth:`_modes`' guard rows ``(gtrue, loose, strict, near, near_nominal)``
        from the modes' one-step predictions ``ypred`` and bounds ``bnd``."""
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
        near = _dilate(loose, 2 * W + settle, W)
        return gtrue, loose, strict, near, _dilate(gtrue, 2 * W + settle, W)

    def _verified(self, t, u, y, nu, sig, U, tau, sums, states, dt, W, settle, missed, m,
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

        N, M = nu.shape[0], nu.shape[1]
        prior = float(self.options.prior)
        h = math.log(max(N, 2) / self.options.alpha)
        gl = self._guard_functions()
        force = np.full(N, -1, np.int64)
        block = np.zeros((len(gl), N), dtype=bool)
        hold = np.zeros(N, dtype=bool) if hold is None else hold.copy()
        extra: list = []
        pending: list = []
        checked_from = 0
        names = self.mode_names
        for _ in range(8):
            fix = self._first_contradiction(sums, est, switches, W, settle, h, prior, N,
                                            checked_from)
            if fix is None:
                break
            kind, a, b, k_c, w1, k_sw = fix
            checked_from = k_c
            if self._fault_explains(t, u, y, nu, sig, tau, states, dt, a, b, k_c, w1,
                                    prior, sums):
                checked_from = w1
                continue
            label = self._switch_label(a, b)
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
                near = getattr(self, "_near", None)
                guarded = bool(trs) and near is not None and any(bool(near[r, k_c]) for r in trs)
                if not guarded:
                    extra.append(DiscreteFault(float(t[w1 - 1]), "unexpected-switch",
                                               f"{names[a]} -> {names[b]} without its guard "
                                               f"holding (switch stuck or failed?)", label))
            est, switches, dfaults = self._modes(t, csamp, cost, nomode, ypred, W, missed, m,
                                                 settle, hold=hold, force=force, block=block)
            est, switches = _drop_blips(t, est, switches, self._by_guard, settle + W)
        # a switch found not to happen is reported stuck once its guard held beyond
        # doubt (every output at either edge of its bound) while the data stayed in
        # the source mode (a guard that only grazed its threshold on a noisy
        # prediction switched too early: the plant switches later, no fault)
        e = np.asarray(est)
        strict = getattr(self, "_strict", None)
        for trs, k_sw, w1, b, a, label in pending:
            stay = np.flatnonzero(e[k_sw:] != b)
            k_end = k_sw + (int(stay[0]) if stay.size else N - k_sw)
            if strict is None or k_end <= k_sw:
                continue
            held = np.zeros(k_end - k_sw, dtype=bool)
            for r in trs:
                held |= strict[r, k_sw:k_end]
            run_ = _runlength(held[:, None])[:, 0]
            ok = np.flatnonzero(run_ >= max(1, self.options.persistence))
            if ok.size:
                kd = max(w1 - 1, k_sw + int(ok[0]))
                if kd < k_end:
                    extra.append(DiscreteFault(float(t[kd]), "missed-switch",
                                               f"the guard {names[b]} -> {names[a]} held but the "
                                               f"data stay in {names[b]} (switch stuck?)", label))
        if extra:
            dfaults = sorted(list(dfaults) + extra, key=lambda d: d.time)
        return est, switches, dfaults

    def _first_contradiction(self, sums, est, switches, W, settle, h, prior, N, since):
        """The earliest window where another mode beats the estimate's (see _verified):
        ``(kind, a, b, change point, window end, switch sample)`` or None."""
        from .robust_evidence import window_cost

        M = len(sums)
        blk = self._blk
        nbk = sums[0][0].size - 1                        # whole blocks

        def cost(i, k0, k1):                              # block indices
            return window_cost(sums[i], k0, k1, prior)

        segs = _segments(est)
        chat = self._chatter(segs, cost, settle + 4 * W, blk, h, since, nbk)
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
                if abs(int(np.searchsorted(self._t, sw.time)) - s0) <= 2 * W + settle + 1 \
                        or abs(int(np.searchsorted(self._t, sw.onset)) - s0) <= 1:
                    k_sw = int(np.searchsorted(self._t, sw.time))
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

    def _chatter(self, segs, cost, short, blk, h, since, nbk):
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

    def _fault_explains(self, t, u, y, nu, sig, tau, states, dt, a, b, k0, k1, prior,
                        sums):
        """Whether one continuous fault on mode ``a`` (a free extra column of the
        evidence, priced by a chi-square margin) explains ``[k0, k1)`` as well as
        mode ``b``."""
        from .robust_evidence import window_cost

        blk = self._blk
        Jb = float(window_cost(sums[b], [k0 // blk], [k1 // blk], prior)[0])
        k0, k1 = (k0 // blk) * blk, (k1 // blk) * blk
        df = self._banks(dt)[a]
        sw = np.sqrt(1.0 / (sig[a] ** 2 * tau[a]))
        v = (nu[k0:k1, a] * sw).reshape(-1)                        # (L m,)
        # the sensitivities over the window (from rest at the record's start)
        Sw = df.sensitivities(states[a][:k1], u[:k1])[k0:k1]
        Sa = (Sw * sw[None, None]).transpose(1, 0, 2).reshape(-1, v.size)   # (P, L m)
        P = Sa.shape[0]
        resp = self._responses(df, t[k0:k1], u[k0:k1], y[k0:k1], states[a][k0:k1])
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

    def _responses(self, df, t, u, y, xs, skip=(), sensors_only=False, only=None):
        """Innovation response of each hypothesis through filter ``df``, from rest at
        the first sample (unit size: signal units, relative gain or parameter change);
        without the ``(label, kind)`` in ``skip``, only the sensors' with
        ``sensors_only``, only ``only`` if given (see ``_onset_search``)."""
        L = t.shape[0]
        tt = t - t[0]
        resp = {}
        for (label, kind, target) in self.hyp:
            if (label, kind) in skip or (sensors_only and not label.startswith("sensor:")) \
                    or (only is not None and (label, kind) != only):
                continue
            if kind in ("bias", "drift", "gain") and label.startswith("sensor:"):
                j = self.output_names.index(target)
                sgn = {"bias": np.ones(L), "drift": tt, "gain": y[:, j]}[kind]
                resp[(label, kind)] = df.sensor_response(j, sgn)
            elif label.startswith("actuator:"):
                q = self.input_names.index(target)
                sgn = np.ones(L) if kind == "bias" else u[:, q]
                resp[(label, kind)] = df.actuator_response(q, sgn)
            elif kind == "parameter":
                if target not in df.sens:
                    continue
                # per unit relative change of the parameter
                resp[(label, kind)] = df.param_response(target, xs, u) * df.sens[target][3]
        return resp

    def _switch_or_fault(self, t, u, y, nu, sig, U, states, dt, k0, lo, hi, a, b, tau):
        """Whether a switch ``a -> b`` the residuals found at ``k0`` while its guard did
        not hold is better explained as a fault in mode ``a``: the best single-fault
        fit on ``a``'s innovations against ``b``'s innovations, both over
        ``[lo, hi)`` (after the new filter's settling), a chi-square margin for the
        fitted size (the GLR test of the two hypotheses)."""
        df = self._banks(dt)[a]
        wa = 1.0 / (sig[a][None] + U[k0:hi, a]) ** 2
        wb = 1.0 / (sig[b][None] + U[lo:hi, b]) ** 2
        Jsw = float(np.sum(nu[lo:hi, b] ** 2 * wb))
        resp = self._responses(df, t[k0:hi], u[k0:hi], y[k0:hi], states[a][k0:hi])
        v = nu[k0:hi, a]
        r0 = lo - k0
        vv, ww = v[r0:], wa[r0:]
        best = float(np.sum(vv * vv * ww))
        for r in resp.values():
            ph = r[r0:]
            den = float(np.sum(ph * ph * ww))
            if den <= 1e-300:
                continue
            num = float(np.sum(ph * vv * ww))
            best = min(best, float(np.sum(vv * vv * ww)) - num * num / den)
        chi = 6.63 * float(np.mean(tau[a]))
        return best + chi < Jsw

    def _switch_label(self, s_, g_):
        """``"switch:<junction>"`` for a disagreement between modes ``s_`` and ``g_``:
        the first junction whose state differs between them (None when the modes'
        junctions are not known, ``options.off``)."""
        off = self.options.off
        if not off:
            return None
        a, b = (list(off.get(self.mode_names[i], ())) for i in (s_, g_))
        diff = [j for j in a + b if (j in a) != (j in b)]
        return f"switch:{diff[0]}" if diff else None

    # -- isolation --------------------------------------------------------------
    def _onset_search(self, t, u, y, nu, sig, tau, U, ia, states, k0, kd, W, settle,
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
        self._ramp = None          # the drift hypothesis an onset was chosen for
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
        if plain and not ramp:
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
                for h in self.hyp:
                    if h[0].startswith("sensor:") and h[1] in ("bias", "drift"):
                        j = self.output_names.index(h[2])
                        sh[h[:2]] = df.sensor_response(j, one if h[1] == "bias" else tt)
                    elif h[0].startswith("actuator:") and h[1] == "bias":
                        sh[h[:2]] = df.actuator_response(self.input_names.index(h[2]), one)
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
                rs.update(self._responses(df, t[k:Ns], u[k:Ns], y[k:Ns], states[a][k:Ns],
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
        for k in sorted(ramp):
            J, key = score(k, a0, drifts=True)
            if key is not None and (best is None or J < best[0]):
                best = (J, k, a0, key)
        chi = 6.63 * float(np.mean(tau[a0]))
        if best is None or J0 is None or best[0] + chi >= J0 or best[3] is None:
            return k0, ia
        _, k, a, key = best
        self._ramp = key if k in ramp else None
        if k in ramp:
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

    def _isolate(self, t, u, y, nu, sig, tau, Ua, ia, states, k0, kd, dt, stuck):
        m = y.shape[1]
        a = int(ia[kd])
        f = self.filters[a]
        df = self._banks(dt)[a]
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
        # weights: the fault-free spread of the innovations, noise plus what the
        # tolerances leave (a fit by noise alone reads the mismatch as evidence)
        wgt = 1.0 / (sig[a][None] + Ua[k0:N]) ** 2
        resp = self._responses(df, t[k0:N], u[k0:N], y[k0:N], states[a][k0:N])
        # GLR fit over growing windows: candidates over time
        marks = sorted({kd - k0 + 1} | {int(x) for x in np.geomspace(max(2, kd - k0 + 1), L, 8)})
        candidates = []
        est = None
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
        for Lk in marks:
            den, num = cden[:, Lk - 1], cnum[:, Lk - 1]
            valid = np.flatnonzero(den > 1e-300)
            if not valid.size:
                continue
            dd = num[valid] / den[valid]
            JJ = cvv[Lk - 1] - num[valid] * dd
            order = np.argsort(JJ, kind="stable")
            Jmin = float(JJ[order[0]])
            labels = []
            for o_ in order:
                if JJ[o_] > Jmin + chi:
                    break
                lab = keys[valid[o_]][0]
                if lab not in labels:
                    labels.append(lab)
            for j in stuck:
                lab = f"sensor:{self.output_names[j]}"
                labels = [lab] + [x for x in labels if x != lab]
            candidates.append((float(t[min(N - 1, k0 + Lk - 1)]), labels))
            # of the best label's kinds that fit as well, the simplest: a bias before
            # a drift before a gain (a gain on a steady signal is a bias)
            top = keys[valid[order[0]]][0]
            same = [o_ for o_ in order if keys[valid[o_]][0] == top and JJ[o_] <= Jmin + chi]
            o_ = min(same, key=lambda i_: (pref.get(keys[valid[i_]][1], 3), JJ[i_]))
            # a kind that fits better only through a response nearly collinear with a
            # simpler kind's (a gain on a reading that barely moves is a bias) is not
            # told apart from it by the data: the simpler kind is the estimate
            for i_ in sorted(range(len(valid)), key=lambda i_: pref.get(keys[valid[i_]][1], 3)):
                kk = keys[valid[i_]]
                if kk[0] != top or pref.get(kk[1], 3) >= pref.get(keys[valid[o_]][1], 3):
                    continue
                ra, rb = resp[kk][:Lk], resp[keys[valid[o_]]][:Lk]
                cab = float(np.sum(ra * rb * wgt[:Lk]))
                if cab * cab >= 0.95 * float(den[valid[i_]]) * float(den[valid[o_]]):
                    o_ = i_
                    break
            key, d, dn = keys[valid[o_]], float(dd[o_]), float(den[valid[o_]])
            std = math.sqrt(tc / dn)
            bias = float(np.sum(np.abs(resp[key][:Lk]) * Ua[k0:k0 + Lk] * wgt[:Lk])) / dn
            est = {"candidate": key[0], "kind": key[1], "size": d, "std": std,
                   "uncertainty_bound": bias, "onset": float(t[k0]),
                   "unit": "relative change" if key[1] in ("gain", "parameter") else "signal units"}
            if key[1] == "gain" and key[0].startswith("sensor:"):
                # a gain on a slowly varying signal is read as the bias it amounts to
                jj = self.output_names.index(key_target(key, self.hyp))
                est["equivalent_bias"] = d * float(np.mean(y[k0:k0 + Lk, jj]))
            if key[1] == "parameter":
                p0 = f.sens[[s_[0] for s_ in f.sens].index(key_target(key, self.hyp))]
                est["parameter"] = p0[0]
                est["nominal"] = p0[7]
                est["absolute"] = d * p0[7]
            if Lk >= L:
                break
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
    key = ("robust", id(models), opts.tolerance, tuple(sorted((opts.noise or {}).items())),
           tuple(sorted((opts.parameters or {}).items())))
    cache = bank.__dict__.setdefault("_robust_cache", {})
    if key not in cache:
        cache[key] = RobustDiagnoser(models, bank.automaton, noise=opts.noise,
                                     tolerance=opts.tolerance, options=opts,
                                     parameters=opts.parameters)
    p = bank.n_inputs
    y = np.array(w[:, p:], dtype=float)
    y[missing] = np.nan
    x0d = None
    if x0 is not None:
        x0d = dict(zip(bank.state_names, np.asarray(x0, float).reshape(-1)))
    m0 = mode0 if mode0 is None or isinstance(mode0, str) else bank.mode_names[int(mode0)]
    res = cache[key].run(t, w[:, :p], y, x0=x0d, mode0=m0)
    res.method = label
    return res


class RobustStepper:
    """The robust method needs the record (windowed costs, GLR over the window)."""

    history = 0

    def __init__(self, *args, **kwargs):
        raise RobustError("the robust method runs offline only (bank.run); stream with "
                          "method='rewind' or 'paper'")


def _lundberg(kappa: float) -> float:
    """Exponent ``theta`` of the CUSUM of ``|Z| - kappa`` (``Z`` standard normal).

    ``P(CUSUM ever > h) <= exp(-theta h)`` per start (Lundberg's bound), with
    ``E exp(theta (|Z| - kappa)) = 1``: ``2 exp(theta^2 / 2) Phi(theta) =
    exp(theta kappa)``. The Gaussian (Wald) approximation ``2 |mu| / var``
    overestimates it for the skewed ``|Z|`` (2.75 against 1.9 at kappa 1.3),
    which would set the threshold too low.
    """
    from scipy.optimize import brentq
    from scipy.special import log_ndtr

    if kappa <= math.sqrt(2.0 / math.pi):
        raise RobustError(f"CUSUM drift {kappa} must exceed E|Z| = 0.798")

    def f(th):
        return math.log(2.0) + th * th / 2.0 + float(log_ndtr(th)) - th * kappa

    hi = 2.0 * kappa + 2.0
    return float(brentq(f, 1e-6 + 1e-3, hi)) if f(1e-3) < 0 else float(brentq(f, 1e-2, hi))


def _drop_blips(t, est, switches, by_guard, span):
    """A switch found by the residuals alone and undone by them within ``span``
    samples is not a switch: a fault's onset moved the residuals (the mode
    estimate keeps the first mode; detection is not paused there)."""
    keep, k = [], 0
    idx = [int(np.searchsorted(t, s.time)) for s in switches]
    on = [int(np.searchsorted(t, s.onset)) for s in switches]
    est = np.array(est)
    while k < len(switches):
        s1 = switches[k]
        if k + 1 < len(switches):
            s2 = switches[k + 1]
            if s2.target == s1.source and idx[k + 1] - idx[k] <= span \
                    and not by_guard[k] and not by_guard[k + 1]:
                k0 = min(on[k], idx[k])
                a = est[k0 - 1] if k0 > 0 else est[k0]
                est[k0:idx[k + 1]] = a
                k += 2
                continue
        keep.append(s1)
        k += 1
    return est, keep


def _dilate(b: np.ndarray, before: int, after: int) -> np.ndarray:
    """``out[r, k]``: ``b[r, j]`` for some ``j`` in ``[k - before, k + after]``."""
    R, N = b.shape
    if N == 0:
        return b.copy()
    c = np.concatenate([np.zeros((R, 1), np.int64), np.cumsum(b, axis=1)], axis=1)
    k = np.arange(N)
    hi = np.minimum(N, k + after + 1)
    lo = np.maximum(0, k - before)
    return (c[:, hi] - c[:, lo]) > 0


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
