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
   ``robust_isolate.onset_search``), and for a sensor drift also before the switches it
   made in the estimate (its likelihood along the estimated modes,
   ``robust_along.drift_taken``); after a sensor is isolated with a size, the modes are
   tracked again on its corrected reading and the fault fitted again on them
   (fault accommodation, ``robust_accommodate.retrack_corrected``); after an
   actuator is, on the input the plant received by its estimate
   (``robust_accommodate.retrack_input``); after a component is, on the model
   with the parameter at its estimated size (``robust_component.retrack_parameter``).
6. **Stuck switches**: after a switch disagreement no continuous fault explains,
   the modes are tracked as the automaton's commanded mode with one junction
   forced, each configuration's filter scoring the samples (a declared mode's, or
   one derived from the bond graph for a configuration no mode declares), when
   the data prefer it (``robust_stuck.forced_tracking``).

Where each step lives: the filters in :mod:`diagnosis.robust_filters`, the
hypotheses and their responses in :mod:`diagnosis.robust_hypotheses`, the
mode tracking (4) in :mod:`diagnosis.robust_modes`, the onset search,
isolation and estimation (5) in :mod:`diagnosis.robust_isolate`, a sensor drift
dated along the estimated modes in :mod:`diagnosis.robust_along`, the
re-tracking after a sensor or an actuator is isolated in
:mod:`diagnosis.robust_accommodate`, the stuck-switch configurations (6) in
:mod:`diagnosis.robust_stuck`;
this module holds the diagnoser, the detection (2, 3) and the run's order.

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

from .bank import _hold_last
from .robust_accommodate import (retrack_corrected, retrack_input, retrack_without,
                                  rival_input)
from .robust_component import component_tracking, retrack_parameter
from .robust_kind import record_kind
from .robust_filters import DFilter, ModeFilter, numeric_abcd
from .robust_hypotheses import hypotheses, key_target
from .robust_along import drift_taken
from .robust_isolate import isolate, onset_search
from .robust_modes import guard_functions, runlength, track, undecided_tail, unguarded_before
from .robust_options import RobustError, RobustOptions
from .robust_size import record_size
from .robust_stuck import forced_tracking

__all__ = ["RobustDiagnoser", "RobustOptions", "RobustError", "relative_tolerances",
           "run_robust", "RobustStepper"]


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
        A0, B0, C0, _ = numeric_abcd(first, parameters)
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
                  for A in (np.atleast_2d(numeric_abcd(s, self.params)[0])
                            for s in models.values()))
        # twice the fastest mode; pure integrators only: one rad per time unit until
        # the sample period is known (run() raises it to 1/(5 dt) when faster)
        self.rho = 2.0 * rho if rho > 0 else 1.0
        self._models, self._tol = dict(models), tol
        self.filters = [ModeFilter(n, s, self.params, tol, self.noise_std, None, self.rho)
                        for n, s in models.items()]
        self.tolerances = tol
        self.components = dict(components or {})   # parameter -> candidate label
        self.hyp = hypotheses(self, faults)
        # per-run scratch of the modules that work on the diagnoser: the drift an
        # onset was chosen for (robust_isolate), the record's guard rows and switch
        # bookkeeping (robust_modes: _guard_memo, _loose, _near, _by_guard, ...)
        self._ramp: tuple | None = None
        self._fit_len = 0          # samples of the last isolation's fit window
        self._fit_cut = False      # ... and whether it stopped before its end
        self._fit_misfit = math.inf  # ... its cost over the noise level (<= 1: explained)
        self._cache: dict = {}

    def _configuration_matrices(self):
        """``[(state names, C, D)]`` (numeric, 2-D) of every mode and every stuck
        configuration (``options.configurations``), or None when one's matrices
        cannot be evaluated at the nominal parameters (cached)."""
        if "configurations" not in self._cache:
            confs = list(self._models.values()) + list(
                (getattr(self.options, "configurations", None) or {}).values())
            rows = []
            for ss in confs:
                try:
                    _, _, C, D = (np.atleast_2d(np.asarray(M, float))
                                  for M in numeric_abcd(ss, self.params))
                except (RobustError, ValueError, TypeError, KeyError):
                    rows = None
                    break
                rows.append((list(getattr(ss, "states", None) or []), C, D))
            self._cache["configurations"] = rows
        return self._cache["configurations"]

    def _no_feedthrough(self):
        """(m,) bool: outputs no input reaches directly (a zero ``D`` row in every
        mode and stuck configuration). An actuator's step moves such an output only
        through the states; one read through ``D`` (the starter's supply terminal
        voltage, ``vs = U - Rs i``) jumps with it as a sensor's step would, so a jump
        there is no evidence of a reading's fault (:func:`_jump_open`)."""
        if "no_feedthrough" not in self._cache:
            rows = self._configuration_matrices()
            ok = np.full(len(self.output_names), rows is not None)
            for _, _, D in rows or ():
                if D.shape[0] != ok.size:
                    ok[:] = False
                    break
                if D.size:
                    ok &= ~np.any(D != 0.0, axis=1)
            self._cache["no_feedthrough"] = ok
        return self._cache["no_feedthrough"]

    def _continuous(self):
        """(m,) bool: outputs no change of configuration can make jump.

        Every mode and every stuck configuration (``options.configurations``) has
        the same storage elements as states, and the output the same equation
        (``C`` row on the states by name, ``D`` row) in all of them. A switch
        between configurations with the same states keeps them
        (:mod:`bondgraph.reinit`: energy variables are continuous), so such an
        output moves only as the states do; a configuration that drops a state
        (the buck's inductor with both switches off) or merges two (a clutch
        engaging shares the inertias' momentum) re-initialises them at once."""
        if "continuous" not in self._cache:
            confs = self._configuration_matrices()
            rows = None if confs is None else []
            for names, C, D in confs or ():
                if len(names) != C.shape[1] or C.shape[0] != len(self.output_names):
                    rows = None
                    break
                rows.append((dict(zip(names, C.T)), D))
            m = len(self.output_names)
            ok = np.zeros(m, dtype=bool)
            if rows and len({frozenset(r) for r, _ in rows}) > 1:
                rows = None                       # a switch may re-initialise the states
            if rows:
                allnames = sorted({n for r, _ in rows for n in r})
                zero = np.zeros(m)
                Cs = np.stack([np.column_stack([r.get(n, zero) for n in allnames])
                               if allnames else np.zeros((m, 0)) for r, _ in rows])
                Ds = [d for _, d in rows]
                scale = np.maximum(np.abs(Cs).max(axis=(0, 2), initial=0.0), 1e-300)
                sameC = np.all(np.abs(Cs - Cs[0]).max(axis=2, initial=0.0)
                               <= 1e-9 * scale, axis=0)
                sameD = np.ones(m, dtype=bool)
                if all(d.shape == Ds[0].shape for d in Ds):
                    for d in Ds[1:]:
                        sameD &= np.all(np.abs(d - Ds[0]) <= 1e-9 * (np.abs(Ds[0]) + 1e-300),
                                        axis=1) if d.size else True
                else:
                    sameD[:] = False
                ok = sameC & sameD
            self._cache["continuous"] = ok
        return self._cache["continuous"]

    # -- discrete-time filters ----------------------------------------------------
    def _banks(self, dt):
        key = round(dt, 15)
        if key not in self._cache:
            self._cache[key] = [DFilter(f, dt, self.rho) for f in self.filters]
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
            self.filters = [ModeFilter(n, s, self.params, self._tol, self.noise_std, None,
                                        self.rho) for n, s in self._models.items()]
            self._cache = {}
        m = y.shape[1]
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
         ypred, expl, est, switches, dfaults) = track(self, t, u, y, missing, x0, mode0, dt)
        # a switch a guard asked for that the residuals undid at once did not happen
        # (see _undone): neither it nor its undoing is kept, so neither pauses the
        # detection nor ends a fit window
        est, switches = _drop_undone(t, est, switches, W, z, self.mode_names,
                                     max(1, opts.persistence), getattr(self, "_loose", None),
                                     guard_functions(self))
        # detection on the active mode
        act = np.asarray(est)
        alarms = np.zeros((N, m), dtype=bool)
        kappa = 0.8 + opts.kappa
        hcus = math.log(max(N, 2) / opts.alpha) / _lundberg(kappa)
        quiet = np.ones(N, dtype=bool)
        quiet[:settle] = False
        # the last 2 W samples are undecided: a switch there would be decided after
        # the record ends (offline detection latency)
        quiet[max(0, N - undecided_tail(W)):] = False
        for s in switches:
            # from the window the switch was decided on to the filters' settling
            # (a switch the residuals found was decided up to 2 W after it happened:
            # the excursion before the decision is the switch's, not a fault's)
            k, k0s = int(np.searchsorted(t, s.time)), int(np.searchsorted(t, s.onset))
            quiet[max(0, min(k0s, k - 2 * W) - W):k + settle] = False
        ia = np.where(act >= 0, act, 0)
        taua = tau[ia]
        # an output is suspect when no mode explains it (a late switch decision
        # cannot raise an alarm: the new mode's filter explains the output)
        za = np.nanmin(z, axis=1)
        exc = np.nanmin((np.abs(nu) - U) / sig[None], axis=1)
        ok = quiet & (act >= 0)
        hj = hcus * taua
        # a reading's jump that every mode's filter fails to explain, right after a
        # window every filter explained, is no switch's excursion: seen inside a pause
        # (on an output an input reaches directly an actuator's step jumps too)
        cont = self._continuous() & self._no_feedthrough()
        if cont.any():
            jok = _jump_open(z, W, max(1, opts.persistence), settle) & (act >= 0)[:, None] \
                & cont[None]
            over = (za > 1.0) & (ok[:, None] | jok)
        else:
            over = (za > 1.0) & ok[:, None]
        runl = runlength(over)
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
        if self.noise_std.any():
            same = np.vstack([np.zeros((1, m), bool), y[1:] == y[:-1]]) & (self.noise_std > 0)
            fro = runlength(same & ok[:, None])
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
        best = None
        record_tried: set = set()    # estimates whose record fit was already tried
        if (first >= 0).any():
            kd = int(first[first >= 0].min())
            k0 = int(onset[first >= 0].min())
            stuck = [j for j in range(m) if frozen[j] >= opts.persistence]
            # the fault may have started before the detector's onset: inside a pause
            # around a switch, or before switches the tracker took because of it (a
            # biased level crossing a guard): the GLR's onset and mode, searched back
            kdet = k0
            k0, ia_i = onset_search(self, t, u, y, nu, sig, tau, U, ia, states, k0, kd, W,
                                          settle, switches, banks, ok, ramps=not stuck)
            ramp, self._ramp = self._ramp, None
            Ui = U[np.arange(N), ia_i]
            candidates, estimate = isolate(self, t, u, y, nu, sig, tau, Ui, ia_i, states, k0,
                                                 kd, dt, stuck)
            if ramp is not None and (estimate is None or (estimate["candidate"],
                                                          estimate["kind"]) != ramp):
                # an onset chosen for a drift stands only when the fit from it is that
                # drift (a step fitted from before its onset is a worse step, and the
                # fit would then name whatever else absorbs the ramp it needs)
                k0, ia_i = onset_search(self, t, u, y, nu, sig, tau, U, ia, states, kdet, kd,
                                              W, settle, switches, banks, ok, ramps=False)
                Ui = U[np.arange(N), ia_i]
                candidates, estimate = isolate(self, t, u, y, nu, sig, tau, Ui, ia_i, states,
                                                     k0, kd, dt, stuck)
            # a sensor drift that began before switches it made in the estimate (the
            # onset search above looks back along one mode only)
            along_adopted = False
            taken = None if stuck else drift_taken(
                self, t, u, y, missing, x0, mode0, dt, nu, sig, tau, U, ia, states, banks, kdet,
                kd, k0, W, settle, est, switches, dfaults, estimate)
            if taken is not None:
                k0, along = taken
                ia_i, along_adopted = ia, True
                candidates, estimate = [(float(t[kd]), [along["candidate"]])], along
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
                kr = min(k0, unguarded_before(self, t, switches, k0))
                redo = None
                accommodated = False
                first_pass = (est, switches, dfaults)
                rejected = False        # the sensor's corrected reading not consistent
                if estimate is not None and estimate["candidate"] == best \
                        and estimate["kind"] in ("bias", "drift", "gain"):
                    # a sensor whose fault is estimated: the modes are tracked again on
                    # its corrected reading (fault accommodation), which the guards that
                    # read it can trust far more than its estimate from the other outputs
                    redo = retrack_corrected(self, t, u, y, missing, x0, mode0, dt, jf, estimate,
                                              kr, settle, *first_pass, kd)
                    accommodated = redo is not None
                    rejected = not accommodated
                    if accommodated and redo[0] == list(est):
                        # the corrected reading's guards agree with the first pass: the
                        # modes tracked without the sensor replace it only where the
                        # other outputs prefer them significantly (their guards read the
                        # sensor's far rougher estimate from the other outputs)
                        alt = retrack_without(self, t, u, y, w, dt, jf, kr, csamp, ypred, W,
                                                   missed, settle, nomode, zc, est, states,
                                                   switches, dfaults, prefer_first=True)
                        if alt is not None:
                            redo, accommodated = alt, False
                if redo is None:
                    redo = retrack_without(self, t, u, y, w, dt, jf, kr, csamp, ypred, W,
                                                missed, settle, nomode, zc, est, states,
                                                switches, dfaults)
                if redo is not None:
                    est, switches, dfaults = redo
                    act = np.asarray(est)
                    if accommodated and not along_adopted:
                        # the fit again on the modes the corrected reading gives (the
                        # first fit's window ran on modes the faulty reading misled)
                        # ... and the modes tracked again on that fit when it is of
                        # another kind than the one accommodated: the modes reported are
                        # those of the reading the estimate corrects.
                        # A bias and a gain on a reading that stays near one level (a
                        # converter's current in its hysteresis band) are nearly the
                        # same on a window shorter than one switching period; the
                        # corrected reading's guards are not: a bias read as a gain
                        # shrinks the band the guards see, and the tracker, reading it,
                        # stays in one mode to the end
                        fitted, tried, kept = estimate, [estimate], None
                        fitted_c = candidates
                        for _ in range(3):
                            first_misfit = self._fit_misfit
                            ia2 = np.where(act >= 0, act, 0)
                            c2, e2 = isolate(self, t, u, y, nu, sig, tau, U[np.arange(N), ia2],
                                             ia2, states, k0, kd, dt, stuck)
                            # ... unless no single fault explains the new modes' window to
                            # its end (a re-tracking that keeps a switch the fault caused
                            # ends the fit's validity early: the first fit is then the
                            # better one), or the new estimate's window is further from the
                            # noise level than the first one's (a corrected reading that
                            # left the fault's mode)
                            if not (c2 and c2[-1][1] and c2[-1][1][0] == best and e2 is not None
                                    and e2["candidate"] == best and not self._fit_cut
                                    and self._fit_misfit <= max(1.0, first_misfit)):
                                break
                            candidates, estimate = c2, e2
                            if kept is None:
                                kept = (est, switches, dfaults, c2, e2)
                            if not _differs(e2, fitted):
                                break
                            if any(not _differs(e2, f_) for f_ in tried):
                                # the fits alternate between estimates already tracked (two
                                # kinds the window cannot tell apart, each re-fitted as the
                                # other on its own modes): no fixed point; the first
                                # accommodation's modes and re-fit stand, as before
                                est, switches, dfaults, candidates, estimate = kept
                                act = np.asarray(est)
                                break
                            redo = retrack_corrected(self, t, u, y, missing, x0, mode0, dt, jf,
                                                     e2, kr, settle, *first_pass, kd)
                            if redo is None:
                                if len(tried) > 1:
                                    # a re-fit whose corrected reading is not consistent
                                    # after a round that re-tracked: the last estimate
                                    # whose modes were tracked stands with them (the
                                    # modes and the estimate reported are of one round)
                                    candidates, estimate = fitted_c, fitted
                                break
                            est, switches, dfaults = redo
                            act = np.asarray(est)
                            fitted, fitted_c = e2, c2
                            tried.append(e2)
                # a sensor estimate whose corrected reading the modes do not explain
                # (the single fault of that sensor in doubt) against an actuator's
                # bias, its size and modes fitted on the record (rival_input): the
                # fit window ends at the next switch, and a supply's bias that
                # shortens a converter's on-time to a few samples leaves a window a
                # current sensor's bias fits as well; the guards across the switches
                # do not (the plant's controller reads the true current, and the
                # sensor hypothesis' corrected reading stops crossing its thresholds)
                rival = None
                if rejected:
                    rival = rival_input(self, t, u, y, missing, x0, mode0, dt, estimate, jf, est,
                                         kr, settle, kd, first_pass)
                if rival is not None:
                    est, switches, dfaults, estimate = rival
                    act = np.asarray(est)
                    best = estimate["candidate"]
                    isolated = []
                    candidates = [(tk, [best] + [x for x in labs if x != best])
                                  for tk, labs in candidates]
            elif best and best.startswith("actuator:") and estimate is not None \
                    and estimate["candidate"] == best and estimate["kind"] in ("bias", "gain"):
                # an actuator fault misleads every mode's filter alike (they are given
                # the commanded input): from its onset on, the modes are tracked again
                # on the input the plant received by the estimate (fault accommodation)
                q = self.input_names.index(best.split(":", 1)[1])
                kr = min(k0, unguarded_before(self, t, switches, k0))
                redo = retrack_input(self, t, u, y, missing, x0, mode0, dt, q, estimate, kr,
                                     settle, est, switches, dfaults, kd)
                if redo is not None:
                    est, switches, dfaults, size, std, converged = redo
                    act = np.asarray(est)
                    if converged is not None:
                        # whether the size left no significant fault over the record
                        estimate["refit_converged"] = converged
                    if size != estimate["size"]:
                        # the size that makes the record consistent and leaves no
                        # significant fault, fitted over the whole record along the
                        # accommodated modes (the first fit had one mode's window),
                        # and its standard error there
                        estimate["window_size"] = estimate["size"]
                        estimate["size"] = size
                        if std is not None:
                            # the record's fit has the tolerances in its model (their
                            # nuisance share is in the standard error, no bound added)
                            estimate["window_std"] = estimate["std"]
                            estimate["window_uncertainty_bound"] = estimate["uncertainty_bound"]
                            estimate["std"], estimate["uncertainty_bound"] = std, 0.0
            elif best and best.startswith("component:") and estimate is not None \
                    and estimate["candidate"] == best and estimate["kind"] == "parameter":
                # a parameter fault misleads every mode's filter alike (they are on the
                # nominal model): from its onset on, the modes are tracked again on the
                # model with the parameter at its estimated size (fault accommodation)
                name = estimate.get("parameter") or key_target((best, "parameter"), self.hyp)
                # at the record fit's size when it explains the record (the window's
                # first-order size of a large change is far short: an outlet at 47
                # times nominal read as 2.8)
                self._record_size(estimate, t, u, y, missing, dt, act, x0, W)
                record_tried.add(id(estimate))
                kr = min(k0, unguarded_before(self, t, switches, k0))
                redo = retrack_parameter(self, t, u, y, missing, x0, mode0, dt, name, estimate,
                                         kr, settle, est, switches, dfaults, kd)
                if redo is not None:
                    est, switches, dfaults = redo
                    act = np.asarray(est)
        mode_estimate = np.array(list(self.mode_names) + [None], dtype=object)[act].tolist()
        if dfaults and best is None:
            # a switch disagreement no continuous fault explains (under the single-
            # fault hypothesis an isolated one is the fault, the disagreement its
            # effect; with nothing isolated the first pass's modes stand): the plant may sit in the
            # commanded mode with a junction stuck (a configuration of another mode,
            # or of none the automaton declares)
            got = forced_tracking(self, t, u, y, missing, x0, dt, est, switches, dfaults,
                                  csamp, expl, W, settle, missed)
            # ... or in the commanded mode on a model with one parameter changed (a
            # winding resistance forty times nominal: no declared mode explains the
            # record; a pipe clogged between two tanks: as a valve stuck closed, nearly)
            comp = None if got is not None else component_tracking(
                self, t, u, y, missing, dt, est, switches, dfaults, csamp, sig, U, states, W,
                settle, missed)
            if comp is not None:
                mode_estimate, switches, dfaults, candidates, estimate = comp
            elif got is not None:
                mode_estimate, switches, dfaults = got
        if estimate:
            # a parameter fault's size over the whole record (the window's fit reads a
            # large change through its first-order response on one mode: the two
            # tanks' outlet at 5-8 times nominal sized 40-70 % short), for the named
            # candidate and every alternative of the final set
            for e in [estimate] + list(estimate.get("alternatives", [])):
                if e.get("kind") == "parameter" and "source" not in e \
                        and id(e) not in record_tried:
                    self._record_size(e, t, u, y, missing, dt, act, x0, W)
            # a sensor's kind and size over the record (the window's kind is chosen on
            # a misfit when a bias and a gain are nearly one regressor over it)
            got = record_kind(self, t, u, y, missing, dt, act, estimate, x0, mode0, settle)
            if got is not None:
                estimate = got
        M_ = len(self.mode_names)
        res = DiagnosisResult(
            t=t, residuals=nu, thresholds=np.nanmax(bound, axis=0), signatures=~expl,
            alarms=alarms, isolated=isolated, mode_estimate=mode_estimate,
            mode_votes=np.argmin(np.abs(nu), axis=1).astype(np.intp),
            mode_names=list(self.mode_names), output_names=list(self.output_names),
            monitored=np.ones((M_, m), dtype=bool), method="robust", switches=switches,
            discrete_faults=dfaults)
        res.candidates = candidates
        res.estimates = []
        if estimate:
            alts = estimate.pop("alternatives", [])
            res.estimates = [estimate] + [dict(e, alternative=True) for e in alts]
        # the method's own extras (bounds; what minimal_detectable reads back)
        # (and the mode test's cost scale, window and dwell: a stuck switch's
        # detectability, robust_detectable.stuck_multiple)
        detector = {"ok": ok, "est": np.asarray(act), "scale": sig[None] + U, "W": W,
                    "settle": settle}
        for name, val in (("bounds", bound), ("_robust_states", states), ("_robust_u", u),
                          ("_robust_y", y), ("_robust_detector", detector)):
            setattr(res, name, val)
        # the guard rows are memoised for the re-trackings of this record only
        self._guard_memo = None
        return res



    def _record_size(self, e, t, u, y, missing, dt, act, x0, W):
        """Replace parameter estimate ``e``'s size by the record's output-error fit
        (:func:`diagnosis.robust_size.record_size`) when that fit explains the record;
        the window's size, std and bound are kept as ``window_*``."""
        name = e.get("parameter") or key_target((e["candidate"], "parameter"), self.hyp)
        got = record_size(self, t, u, y, missing, dt, act,
                          int(np.searchsorted(t, e["onset"])), name, float(e["size"]), W, x0=x0)
        if got is None:
            return
        d, std, _, _ = got
        e["window_size"], e["window_std"] = e["size"], e["std"]
        e["window_uncertainty_bound"] = e.get("uncertainty_bound")
        # the tolerances are fitted with it (their share is in the std: no bound added)
        e["size"], e["std"], e["uncertainty_bound"] = d, std, 0.0
        e["source"] = "record fit"
        if "nominal" in e:
            e["absolute"] = d * e["nominal"]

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

    def _reduced_banks(self, dt, j):
        """Filters of every mode that do not read output ``j`` and their noise std,
        or None when the other outputs leave a mode undetectable."""
        key = ("without", round(dt, 15), j)
        if key not in self._cache:
            try:
                fl = [DFilter(f.without_output(j), dt, self.rho, partial=True)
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


def _differs(e, f) -> bool:
    """Whether sensor estimate ``e`` is of another kind than ``f`` (a bias against a
    gain, ...): its correction then moves the reading otherwise across the guards. A
    size alone that moved is not tracked again: on a window shorter than the signal's
    own variation a re-fitted size is no better supported than the first (a tanks' h2
    gain of -9 re-fitted at -35 on the modes it gave, the truth a bias)."""
    return e["kind"] != f["kind"]


def _undone(t, switches, W: int, z, names, gp: int, loose, gl) -> set:
    """Indices of the switches a guard asked for that the residuals undid from
    within ``W`` samples of them (the undoing switch's estimated onset) while the
    guard's crossing itself was a jump of the reading, not dynamics of the source
    mode, and of the undoing switches. A jump: the source mode's filter explained
    every output over the ``W`` samples before the guard's first sample ``kg``
    (``z <= 1`` on ``[kg - gp - W, kg - gp)``: no fault under way), stopped
    explaining one within ``gp`` samples before it (``z > 1`` on ``[kg - gp,
    kg]``), and that excursion was the largest, not the start of one that grows
    (``z`` at most as large over the ``gp`` samples after ``kg``: a step of the
    reading decays at the filter's poles, a ramp or a real short stay in the target
    mode grows). The plant did not switch there, so there is no switch's excursion
    to excuse from detection: a level sensor's bias that makes its guard hold on
    the reading is such a pair, and pausing the detection there hid the step from
    it while the filters absorbed it."""
    out: set = set()
    for i in range(len(switches) - 1):
        a, b = switches[i], switches[i + 1]
        if not (a.by_prior and not b.by_prior and b.target == a.source
                and b.source == a.target):
            continue
        kg = int(np.searchsorted(t, a.onset))
        if int(np.searchsorted(t, b.onset)) - int(np.searchsorted(t, a.time)) > W:
            continue
        src, tgt = names.index(a.source), names.index(a.target)
        zs = np.max(z[:, src], axis=1)
        lo = max(0, kg - gp)
        before = zs[max(0, lo - W):lo]
        at = zs[lo:kg + 1]
        after = zs[kg + 1:kg + gp + 1]
        if not (at.size and at.max() > 1.0 and not np.any(before > 1.0)
                and (not after.size or at.max() > after.max())):
            continue
        # ... and the reading jumped from clearly short of the guard: where the
        # excursion starts, the source mode's prediction (made before that sample was
        # seen) is not within its bound of the guard (a plant reaching its threshold,
        # as a converter's current does at every switch, is there)
        kb = lo + int(np.argmax(at > 1.0))
        rows = [r for r, g in enumerate(gl) if g[0] == src and g[1] == tgt]
        if loose is not None and any(bool(loose[r, kb]) for r in rows):
            continue
        out |= {i, i + 1}
    return out


def _drop_undone(t, est, switches, W: int, z, names, gp: int, loose, gl):
    """``(est, switches)`` without the pairs :func:`_undone` finds: the estimate
    keeps the source mode over the pair's stay."""
    undone = _undone(t, switches, W, z, names, gp, loose, gl)
    if not undone:
        return est, switches
    est = np.array(est)
    for i in sorted(undone)[::2]:
        k0 = int(np.searchsorted(t, switches[i].onset))
        k1 = int(np.searchsorted(t, switches[i + 1].onset))
        if k0 > 0:
            est[k0:k1] = est[k0 - 1]
    return est, [s for i, s in enumerate(switches) if i not in undone]


def _jump_open(z, W: int, P: int, settle: int):
    """Samples of a reading's jump that the detection sees inside a switch's pause.

    Parameters
    ----------
    z : (N, M, m) array
        ``|nu| / bound`` of every mode's filter (> 1: the mode does not explain it).
    W, P, settle : int
        Cost window, persistence and settling time, samples.

    Returns
    -------
    (N, m) bool array
        True on the ``P`` samples from ``k`` on output ``j`` when no mode's filter
        explains ``j`` on any of them, every mode's filter explained ``j`` and some
        mode's filter explained every output over the ``W`` samples before ``k``,
        and the excursion is largest at ``k``
        (the caller keeps the outputs no switch can make jump,
        :meth:`RobustDiagnoser._continuous`).

    Notes
    -----
    The pause around a switch (from the window it was decided on to the new
    filter's settling) excuses the excursion a switch makes. A real switch cannot
    make this one: the filters run free in every mode, so the target mode's
    filter, which explained the output before, keeps explaining it once the
    plant follows its model (an output whose equation differs between the modes
    is predicted by the target's own). The other modes' filters need explain only
    output ``j`` before ``k``: where the modes differ by a resistor in the
    armature circuit (the starter), a filter of another configuration never
    explains the current or the terminal voltage, and asking it to did not let the
    rule open on the starter at all; that some mode explained every output says no
    fault was under way. Only the reading itself moving by more
    than every filter's bound at once does, and a step of the reading enters the
    innovation whole and decays at the filter's poles, where an actuator's or a
    parameter's fault enters through the plant's dynamics and grows. A level
    sensor's bias that made the tracker switch at its onset (its guard held on
    the faulty reading, or another mode's costs won) was hidden by that switch's
    pause, and by its end the filters had absorbed the step: the 3-sample rule
    that the minimal detectable sizes are computed for (at the step, on the
    fault-free record's open samples) now sees the step there too.
    """
    N, M, m = z.shape
    out = np.zeros((N, m), dtype=bool)
    if N <= settle + W + P:
        return out
    with np.errstate(invalid="ignore"):
        # output j explained by every mode's filter, and every output by some mode's
        # (the plant followed a mode: no fault under way); the other modes' filters
        # need not explain the outputs a change of configuration moves (the starter's
        # current and terminal voltage differ by a starting resistor between modes)
        some = np.any(~np.any(z > 1.0, axis=2), axis=1)    # (N,)
        allok = some[:, None] & ~np.any(z > 1.0, axis=1)   # (N, m)
        none = np.all(z > 1.0, axis=1)                     # (N, m): no mode explains j
    clean = runlength(allok)
    before = np.zeros((N, m), dtype=bool)
    before[1:] = clean[:-1] >= W
    before[:settle] = False
    runs = runlength(none[::-1])[::-1]                     # samples of no-mode ahead of k
    starts = before & (runs >= P)
    za = np.nanmin(z, axis=1)
    for k, j in zip(*np.nonzero(starts)):
        # ... and the excursion is largest at its first sample: a step of the reading
        # enters the innovation at once and decays at the filter's poles; what moves
        # the plant (an actuator, a parameter) enters through its dynamics and grows
        if za[k, j] >= np.max(za[k:k + P, j]):
            out[k:k + P, j] = True
    return out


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








