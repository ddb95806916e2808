"""Decision engines: the paper's rules and hybond's default method.

Default method
--------------
Per sample ``k``, with ``z_ij = |r_ij| / T_ij`` (normalised residuals):

1. **Detection** (Table 2 read as a test): output ``j`` is suspect when *no
   mode explains it*, ``min_i z_ij > 1``; it is declared faulty after
   ``persistence`` consecutive suspect samples, and stays faulty (latched).
   A wrong-mode observer drifting after a switch cannot raise an alarm on its
   own, because the active mode's observer still explains the output.
2. **Switch detection by rewind**: the active mode ``a`` is suspect while a
   healthy output's smoothed residual is above ``trigger`` (0.2: a fifth of
   the threshold), for at most ``lookback`` seconds per excursion (at every
   sample first, then backing off, see ``TEST_AGES``). The engine then tests,
   for every other mode ``b`` and every candidate switching sample ``s`` of
   the last ``lookback`` seconds, the hypothesis "the system switched to
   ``b`` at ``s``": observers of ``b`` restarted at ``s`` from the state
   estimated by ``a`` (the physical state is continuous across a switch) and
   rerun over the window. The cost of a hypothesis is the sum of squared
   normalised residuals of the healthy outputs (``a``'s before ``s``,
   ``b``'s after); the best one is accepted when ``b`` explains the current
   sample and the cost is below ``gain`` (0.5) times staying in ``a`` and
   lower by ``evidence`` (0.1), or lower by ``strong_evidence`` (4, for
   noise). On a switch the observers of ``b`` take the rerun states and every
   other mode's observers are reset to them, so no stale observer carries a
   switching transient into the residuals. A sensor fault is never taken for
   a switch: it affects the observers of every mode alike, so no hypothesis
   explains it. Switches are at least half a window apart (dwell).
3. **Automaton prior** (when known): the initial mode; the switch test also
   runs every 4 samples while a guard leaving the active mode nearly holds on
   the measured outputs (relaxed by ``guard_tolerance``, 2 % of its
   constants), every ``periodic`` seconds anyway, and at every sample once
   the guard has held as written for ``GUARD_HOLD`` samples; then its target
   mode is accepted unless the residuals argue against it (cost higher by
   more than ``evidence``), so a switch the automaton announces is taken even
   where noise hides it from the residuals. If the residuals undo such a
   switch, the prior is vetoed until the guard stops nearly holding. A switch
   the automaton does not allow, or whose relaxed guard held nowhere in the
   window, is reported as a discrete fault (``unexpected-switch``); a guard
   holding clearly (tightened by the same tolerance) for ``missed_after``
   seconds without a switch is reported as ``missed-switch`` (e.g. a valve
   stuck closed).
4. **Mode estimate**: the active mode, None before the first decision (no
   automaton, no ``mode0``: the first sample where exactly one mode explains
   every healthy output within ``trigger``) and when more than half of the
   outputs are declared faulty (the paper's assumption).

Offline runs are evaluated by segments: between two decisions that change the
observers' states, the bank is LTI and is evaluated vectorised
(:meth:`~diagnosis.lti.BlockBank.run`, states kept for the switch test); the
per-sample rules are evaluated in vectorised form up to the next sample that
needs a decision, where the same per-sample code as the streaming evaluation
runs. Two exact shortcuts keep the cost per switch, not per sample:

* a triggered switch test that cannot accept (dwell, or a window where the
  active mode's cost is at most ``min(evidence, strong_evidence)`` and no
  guard prior holds: every cost is >= 0) is not run; on the paper's system
  that removes about 90 of every 91 tests (the level guard nearly holds for
  ~0.3 s before each switch and asks for a test every 4 samples);
* the test itself uses superposition (restarted observer = running observer
  + free response of the state difference), so it needs no rerun of the
  inputs (:meth:`_Core._hypothesis`; the rerun is kept as the reference
  :meth:`_Core._hypothesis_rerun`, and ``_Core.reference = True`` selects the
  straightforward path for the equivalence tests).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from .decision import (first_times, paper_mode_identification, paper_mode_votes,
                       sensor_signatures, table2_match)
from .guards import GuardSet
from .result import DiagnosisResult, DiscreteFault, Switch

__all__ = ["Options", "Stream", "run_default", "run_paper"]

CHUNK = 8192
#: While a guard nearly holds, the switch test runs on every n-th sample only.
GUARD_TEST_EVERY = 4
#: Consecutive samples a guard must hold on the measured outputs before its
#: switch is taken on the automaton's word (noise debouncing).
GUARD_HOLD = 3
#: Ages (samples) of an excursion of the active residuals at which the switch
#: test runs: every sample first, then backing off (evidence accumulates, so a
#: later test catches what an earlier one could not yet accept).
TEST_AGES = frozenset({1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 18, 22, 27, 33, 40, 50, 60, 75, 90})


@dataclass(frozen=True)
class Options:
    """Tuning of the default method (see the module notes).

    Attributes
    ----------
    persistence : int
        Consecutive samples with ``min_i z_ij > 1`` before output ``j`` is faulty.
    trigger : float
        Level of the smoothed normalised residual ``|e_aj|`` of the active
        mode that makes it suspect (fraction of ``T``).
    smoothing : float
        Weight ``alpha`` of the exponential average ``e_aj[k] = (1 - alpha)
        e_aj[k-1] + alpha r_aj[k] / T_aj`` (1: no smoothing). It divides white
        noise by ``sqrt(alpha / (2 - alpha))`` (0.58 at 0.5) at the price of
        about ``1/alpha - 1`` samples of delay.
    evidence : float
        Minimum decrease of the cost (sum of squared normalised residuals)
        for a switch, besides the ratio ``gain``.
    strong_evidence : float
        A decrease of the cost that accepts a switch whatever the ratio (in
        noise, where both costs carry the same noise energy and the ratio
        stays near 1).
    lookback : float
        Rewind window (s) of the switching-time search.
    gain : float
        Accept a switch whose cost is below ``gain`` times the cost of staying.
    guard_tolerance : float
        Relative tolerance on the guards' constants.
    missed_after : float
        Seconds a guard must hold clearly before a missed switch is reported.
    periodic : float
        The switch test also runs every ``periodic`` seconds (0: never), so a
        switch whose evidence builds up too slowly to trigger a test (in
        noise) is still found.
    """

    persistence: int = 3
    trigger: float = 0.2
    smoothing: float = 0.5
    evidence: float = 0.1
    lookback: float = 0.05
    gain: float = 0.5
    strong_evidence: float = 4.0
    guard_tolerance: float = 0.02
    missed_after: float = 0.1
    periodic: float = 0.1


def _runlength(b: np.ndarray, carry: np.ndarray) -> np.ndarray:
    """Length of the run of True ending at each row (``carry`` before row 0)."""
    if not b.any():
        # the common case on a quiet record (and exactly what the general
        # formula gives: every run is broken at its own row)
        return np.zeros(b.shape, dtype=int)
    L = b.shape[0]
    idx = np.arange(L)[:, None]
    last_false = np.maximum.accumulate(np.where(~b, idx, -1), axis=0)
    return np.where(last_false < 0, idx + 1 + carry[None], idx - last_false)


def _nanmin(z: np.ndarray, axis: int) -> np.ndarray:
    return np.min(np.where(np.isnan(z), np.inf, z), axis=axis)


def _any_rows(x: np.ndarray) -> np.ndarray:
    """``x.any(axis=1)`` of an ``(L, c)`` bool array with few columns: an OR
    over the columns (several times faster than a reduction over a short
    last axis)."""
    out = np.zeros(x.shape[0], dtype=bool)
    for c in range(x.shape[1]):
        out |= x[:, c]
    return out


def _nanmin_modes(z: np.ndarray) -> np.ndarray:
    """``_nanmin(z, axis=1)`` of ``(L, M, m)`` rows: a running ``fmin`` over
    the few modes (a reduction over a short middle axis is slow in numpy)."""
    out = np.full((z.shape[0], z.shape[2]), np.inf)
    for i in range(z.shape[1]):
        np.fmin(out, z[:, i], out=out)      # fmin ignores NaN: inf if all are NaN
    return out


class _Core:
    """Decision state of the default method, shared by offline and streaming runs."""

    #: The straightforward path (tests only): every triggered switch test is
    #: run, each by rerunning the observers (:meth:`_hypothesis_rerun`).
    reference = False

    def __init__(self, bank, dt, T, opts: Options, mode0):
        self.bank, self.T, self.opts = bank, T, opts
        self.blocks = bank.blocks(dt)
        self.M, self.m, self.p = bank.n_modes, bank.n_outputs, bank.n_inputs
        self.H = max(2, int(round(opts.lookback / dt)))
        self.W = max(1, int(round(opts.missed_after / dt)))
        self.P = int(round(opts.periodic / dt)) if opts.periodic > 0 else 0
        self.guards = (GuardSet.from_automaton(bank.automaton, bank.mode_names, bank.output_names,
                                               opts.guard_tolerance)
                       if bank.automaton is not None else None)
        self.n_tr = len(self.guards.edges) if self.guards else 0
        if mode0 is None and bank.automaton is not None and bank.automaton.initial in bank.mode_names:
            mode0 = bank.automaton.initial
        self.a = None if mode0 is None else bank._mode_index(mode0)
        self.cnt = np.zeros(self.m, dtype=int)
        self.latched = np.zeros(self.m, dtype=bool)
        self.hrun = np.zeros(self.m, dtype=int)
        self.ema = np.zeros(self.m)
        self.runs = np.zeros(self.n_tr, dtype=int)
        # a switch taken on the automaton's word and then undone by the
        # residuals vetoes that word until its guard stops nearly holding
        # (no chatter while a noisy output hovers at the guard)
        self.veto = np.zeros(self.n_tr, dtype=bool)
        self.eruns = np.zeros(self.n_tr, dtype=int)     # samples the guard has held
        self.prior_edge = None
        self.last_reset = 0
        self.isolated: list = []
        self.switches: list = []
        self.faults: list = []
        self._lag_cache: dict = {}
        self._from_cache: dict = {}
        self._unmonitored = ~bank.monitored
        self._all_monitored = bool(bank.monitored.all())
        #: ``rows(k0, k1)``: raw residuals of samples ``k0 .. k1 - 1`` (offline runs)
        self.rows = None

    # -- guards ---------------------------------------------------------
    def guard_rows(self, Y: np.ndarray) -> np.ndarray:
        """``(L, 3 n_tr)`` bool: each guard tightened (clearly true), relaxed
        (near), as written (exact)."""
        if not self.n_tr:
            return np.zeros((Y.shape[0], 0), dtype=bool)
        g = self.guards
        return np.column_stack([f(Y) for f in g.clear + g.near + g.exact])

    def guard_row(self, y) -> tuple:
        """:meth:`guard_rows` of one sample ``y`` (a list of floats), as a tuple of bools."""
        if not self.n_tr:
            return ()
        return self.guards.row(y)

    def _from_a(self) -> np.ndarray:
        mask = self._from_cache.get(self.a)
        if mask is None:
            mask = np.zeros(self.n_tr, dtype=bool)
            if self.a is not None and self.n_tr:
                mask[self.guards.from_mode(self.a)] = True
            mask.flags.writeable = False
            self._from_cache[self.a] = mask
        return mask

    def _age_ok(self, hrun: np.ndarray) -> np.ndarray:
        if getattr(self, "_ages", None) is None:
            self._ages = np.array([a in TEST_AGES and a <= self.H for a in range(self.H + 2)])
        return self._ages[np.minimum(hrun, self.H + 1)]

    def estimate(self) -> int:
        if self.a is None or self.latched.sum() > self.m / 2:
            return -1
        return self.a

    # -- vectorised fast-forward -----------------------------------------
    def _ema_rows(self, rn: np.ndarray) -> np.ndarray:
        """Exponential average of normalised residual rows ``rn`` (L, m), from ``self.ema``."""
        al = self.opts.smoothing
        x = rn if np.isfinite(rn).all() else np.nan_to_num(rn, posinf=0.0, neginf=0.0)
        return lfilter([al], [1.0, -(1.0 - al)], x, axis=0, zi=((1.0 - al) * self.ema)[None])[0]

    def fast_forward(self, k0: int, r: np.ndarray, clear: np.ndarray, alarms_out: np.ndarray,
                     est_out: np.ndarray) -> int | None:
        """Apply the rules to rows of the normalised residuals ``r`` (signed,
        ``(L, M, m)``, first row = sample ``k0``) that need no decision; return
        the offset of the first row that does (None if none)."""
        z = np.abs(r)
        L = z.shape[0]
        P = self.opts.persistence
        with np.errstate(invalid="ignore"):
            raw = _nanmin_modes(z) > 1.0                               # (L, m)
        cnt = _runlength(raw, self.cnt)
        alarm = cnt >= P
        cand = [L]
        new = alarm & ~self.latched[None]
        if new.any():
            cand.append(int(np.flatnonzero(_any_rows(new))[0]))
        healthy = ~self.latched
        hi = eruns = None
        if self.a is None:
            ok = self._consistent(z, healthy)
            if ok.any():
                cand.append(int(np.flatnonzero(ok)[0]))
        else:
            ema = self._ema_rows(r[:, self.a, :])
            with np.errstate(invalid="ignore"):
                hi = np.abs(ema) > self.opts.trigger
            hrun = _runlength(hi, self.hrun)
            trig = _any_rows(hi & self._age_ok(hrun) & healthy[None])
            ks = np.arange(k0, k0 + L)
            if self.n_tr:
                nt, fa = self.n_tr, self._from_a()[None]
                every = (ks % GUARD_TEST_EVERY) == 0
                trig |= _any_rows(clear[:, nt:2 * nt] & fa) & every
                eruns = _runlength(clear[:, 2 * nt:], self.eruns)
                prior_rows = _any_rows((eruns >= GUARD_HOLD) & fa & ~self.veto[None])
                trig |= prior_rows
                lift = _any_rows(self.veto[None] & ~clear[:, nt:2 * nt])
                if lift.any():
                    cand.append(int(np.flatnonzero(lift)[0]))
            if self.P:
                trig |= ((ks - self.last_reset) % self.P == self.P - 1)
            if trig.any() and self.rows is not None:
                prior = prior_rows if self.n_tr else np.zeros(L, dtype=bool)
                trig &= self._may_switch(ks, healthy, prior)
            if trig.any():
                cand.append(int(np.flatnonzero(trig)[0]))
        from_a = self._from_a()
        runs = None
        if self.n_tr:
            runs = _runlength(clear[:, :self.n_tr] & from_a[None], self.runs)
            runs[:, ~from_a] = 0
            hit = (runs == self.W) & from_a[None]
            if hit.any():
                cand.append(int(np.flatnonzero(_any_rows(hit))[0]))
        e = min(cand)
        if e > 0:
            alarms_out[:e] = alarm[:e]
            est_out[:e] = self.estimate()
            self.cnt = cnt[e - 1].copy()
            if hi is not None:
                self.hrun = hrun[e - 1].copy()
                self.ema = ema[e - 1].copy()
            if runs is not None:
                self.runs = runs[e - 1].copy()
                if eruns is None:
                    eruns = _runlength(clear[:e, 2 * self.n_tr:], self.eruns)
                # a run length at row e - 1 depends on rows 0 .. e - 1 only
                self.eruns = eruns[e - 1].copy()
        return None if e == L else e

    def _may_switch(self, ks: np.ndarray, healthy: np.ndarray, prior: np.ndarray) -> np.ndarray:
        """Rows ``ks`` where the switch test could accept a switch (a necessary condition).

        The test returns None without a switch during the dwell (fewer than
        ``H // 2`` samples since the last reset) and, unless the automaton's
        prior holds (``prior``), whenever the cost of staying in ``a`` over
        the window is at most ``min(evidence, strong_evidence)``: every
        cost is >= 0, so no hypothesis can lower it by more. That cost is a
        windowed sum of squared normalised residuals, here one cumulative sum
        over the rows (``self.rows(k0, k1)``: raw residuals ``(k1 - k0, N_o)``),
        with a margin for the rounding of the cumulative sum. Skipping those
        rows changes no decision; it removes most tests on a quiet record
        (the guard of a slowly rising level nearly holds for a long time).
        """
        if self.reference:
            return np.ones(ks.size, dtype=bool)
        o, H = self.opts, self.H
        start = np.maximum(ks - H, self.last_reset)
        ok = (ks - start) >= H // 2
        bound = min(o.evidence, o.strong_evidence)
        oa = self.bank.index[self.a]
        use = healthy & (oa >= 0)
        if bound < 0:
            return ok
        if not use.any():
            return np.zeros(ks.size, dtype=bool)
        ja = np.flatnonzero(use)
        lo = int(start[0])
        rr = self.rows(lo, int(ks[-1]) + 1)[:, oa[ja]] / self.T[self.a, ja]
        c = np.concatenate([[0.0], np.cumsum(np.einsum("lj,lj->l", rr, rr))])
        stay = c[ks - lo + 1] - c[start - lo]
        return ok & ((stay > bound - 1e-9 * (1.0 + c[-1])) | prior)

    def _consistent(self, z: np.ndarray, healthy: np.ndarray) -> np.ndarray:
        """Rows where exactly one mode explains every healthy output within ``trigger``."""
        kap = self.opts.trigger
        mon = self.bank.monitored
        use = healthy[None, :] & mon                                   # (M, m)
        with np.errstate(invalid="ignore"):
            explains = np.all((z <= kap) | ~use[None], axis=2) & use.any(axis=1)[None]
        return explains.sum(axis=1) == 1

    # -- per-sample decision ------------------------------------------------
    def decide(self, k: int, t: np.ndarray, rn: np.ndarray, clear, window):
        """All rules at sample ``k``; returns ``(alarm_row, estimate, new_states or None)``.

        ``clear`` is the guard row of sample ``k`` (see :meth:`guard_rows`).
        ``window(k0, k1)`` gives ``(X, w)``: observer states ``(L, N_o, n)``
        and inputs ``(L, q)`` at samples ``k0 .. k1``.

        Notes
        -----
        The per-output and per-guard counters are updated on Python lists:
        with a handful of outputs a ufunc call on a 3-vector costs more than
        the arithmetic (this is the streaming path, once per sample); the
        rules are those of :meth:`fast_forward`, row by row.
        """
        o = self.opts
        bank = self.bank
        z = np.abs(rn)
        zmin = z.min(axis=0)            # NaN propagates: then the general rule
        if not self._all_monitored or np.isnan(zmin).any():
            with np.errstate(invalid="ignore"):
                zmin = _nanmin(z[None], axis=1)[0]
        raw = (zmin > 1.0).tolist()
        P = o.persistence
        cnt = [c + 1 if r else 0 for c, r in zip(self.cnt.tolist(), raw)]
        alarm_l = [c >= P for c in cnt]
        latched = self.latched.tolist()
        for j in range(self.m):
            if alarm_l[j] and not latched[j]:
                self.isolated.append((float(t[k]), bank.output_names[j]))
                latched[j] = True
        self.cnt = np.array(cnt, dtype=int)
        self.latched = np.array(latched, dtype=bool)
        alarm = np.array(alarm_l, dtype=bool)
        healthy = ~self.latched
        nt = self.n_tr
        clear = clear.tolist() if isinstance(clear, np.ndarray) else list(clear)
        new_states = None
        if self.a is None:
            ok = self._consistent(z[None], healthy)[0]
            if ok:
                kap = o.trigger
                use = healthy[None, :] & bank.monitored
                with np.errstate(invalid="ignore"):
                    b = int(np.flatnonzero(np.all((z <= kap) | ~use, axis=1)
                                           & use.any(axis=1))[0])
                X = window(k, k)[0][-1].copy()
                new_states = self._reset_others(X, b)
                self.switches.append(Switch(float(t[k]), float(t[k]), None, bank.mode_names[b]))
                self._enter(b, k)
        else:
            al, kap = o.smoothing, o.trigger
            ra = rn[self.a]
            if not np.isfinite(ra).all():
                ra = np.nan_to_num(ra, posinf=0.0, neginf=0.0)
            ema = [al * x + (1.0 - al) * e for x, e in zip(ra.tolist(), self.ema.tolist())]
            hi = [abs(e) > kap for e in ema]
            hrun = [h + 1 if x else 0 for h, x in zip(self.hrun.tolist(), hi)]
            ages, top = self._age_list(), self.H + 1
            test = any(x and ages[min(h, top)] and not lt for x, h, lt in zip(hi, hrun, latched))
            self.ema = np.array(ema)
            self.hrun = np.array(hrun, dtype=int)
            guard_now = []
            if nt:
                near, exact = clear[nt:2 * nt], clear[2 * nt:]
                veto = [v and x for v, x in zip(self.veto.tolist(), near)]
                eruns = [e + 1 if x else 0 for e, x in zip(self.eruns.tolist(), exact)]
                self.veto = np.array(veto, dtype=bool)
                self.eruns = np.array(eruns, dtype=int)
                fa = [f and not v for f, v in zip(self._from_a().tolist(), veto)]
                if k % GUARD_TEST_EVERY == 0 and any(x and f for x, f in zip(near, fa)):
                    test = True
                guard_now = [self.guards.edges[n][1] for n in range(nt)
                             if eruns[n] >= GUARD_HOLD and fa[n]]
                if guard_now:
                    test = True
            if self.P and (k - self.last_reset) % self.P == self.P - 1:
                test = True
            if test:
                new_states = self._hypothesis(k, t, healthy, window, guard_now)
        if nt:
            from_a = self._from_a().tolist()
            runs = [r + 1 if (c and f) else 0
                    for r, c, f in zip(self.runs.tolist(), clear[:nt], from_a)]
            self.runs = np.array(runs, dtype=int)
            for n in range(nt):
                if runs[n] == self.W and from_a[n]:
                    src, dst = self.guards.edges[n]
                    self.faults.append(DiscreteFault(
                        float(t[k]), "missed-switch",
                        f"guard '{self.guards.texts[n]}' of {bank.mode_names[src]} -> "
                        f"{bank.mode_names[dst]} has held for {o.missed_after:g} s but the "
                        f"residuals still show mode {bank.mode_names[src]} (switch stuck?)"))
        return alarm, self.estimate(), new_states

    def _age_list(self) -> list:
        if getattr(self, "_ages_l", None) is None:
            self._ages_l = [a in TEST_AGES and a <= self.H for a in range(self.H + 2)]
        return self._ages_l

    def _enter(self, b: int, k: int) -> None:
        self.a = b
        self.hrun[:] = 0
        self.ema[:] = 0.0
        self.runs[:] = 0
        self.last_reset = k + 1

    def _reset_others(self, X: np.ndarray, b: int) -> np.ndarray:
        # projections between observers of any order and state set (bank.handover)
        return self.bank.handover(X, b)

    def _hp(self) -> np.ndarray:
        """``h_o Phi_o^d`` for every observer and ``d = 0 .. H`` (cached)."""
        if getattr(self, "_hp_cache", None) is None:
            B = self.blocks
            out = np.empty((B.n_blocks, self.H + 1, B.n))
            v = B.h.copy()
            for d in range(self.H + 1):
                out[:, d] = v
                v = np.einsum("on,onm->om", v, B.Phi)
            self._hp_cache = out
        return self._hp_cache

    def _hypothesis(self, k, t, healthy, window, guard_now=()):
        """Test "switched to b at s" for every other mode b and sample s of the window.

        Returns the new observer states at ``k`` when a switch is accepted, else None.

        Notes
        -----
        The bank is LTI over the window (no reset inside it), so observer
        ``b`` restarted at ``s`` from ``a``'s state ``X_a[s]`` differs from
        the running observer ``b`` only by the free response of the state
        difference: ``xb_s[tau] = X_b[tau] + Phi_b^(tau-s) (X_a[s] - X_b[s])``
        and ``r_b[s, tau] = r_b[tau] + h_b Phi_b^(tau-s) (X_a[s] - X_b[s])``
        for ``tau >= s``. With the cached powers ``h Phi^d`` this is one
        ``(L, n) x (n, L)`` product per observer and a gather; the input
        convolution of :meth:`_hypothesis_rerun` (same numbers up to
        rounding) is not needed.
        """
        if self.reference:
            return self._hypothesis_rerun(k, t, healthy, window, guard_now)
        o, bank, B = self.opts, self.bank, self.blocks
        a = self.a
        k0 = max(k - self.H, self.last_reset)
        if k - k0 < self.H // 2:
            return None
        oa = bank.index[a]
        use = healthy & (oa >= 0)
        if not use.any():
            return None
        Xw, ww = window(k0, k)
        L = k - k0 + 1
        ja = np.flatnonzero(use)
        oa_j = oa[ja]
        R = np.einsum("lon,on->lo", Xw, B.h) + ww @ B.j.T                # (L, N_o)
        za2 = ((R[:, oa_j] / self.T[a, ja]) ** 2).sum(axis=1)
        stay = za2.sum()
        if not guard_now and stay <= min(o.evidence, o.strong_evidence):
            # every cost is >= 0: no hypothesis can gain more than ``stay``
            return None
        prefix = np.concatenate([[0.0], np.cumsum(za2)])
        hp = self._hp()
        Dc, valid, ar = self._lags(L)
        Xh = bank.handover(Xw, a)             # every other mode restarted from a's estimate
        best = None
        for b in range(self.M):
            ob = bank.index[b]
            if b == a or np.any(ob[ja] < 0):
                continue
            ob_j = ob[ja]
            delta = (Xh[:, ob_j] - Xw[:, ob_j]).transpose(1, 2, 0)         # (o, n, s)
            Q = np.matmul(hp[ob_j, :L], delta)                            # (o, d, s)
            rb = R[:, ob_j].T[:, None, :] + Q[:, Dc, ar]                   # (o, s, tau)
            zb2 = (rb / self.T[b, ja][:, None, None]) ** 2
            zb2 *= valid
            cost = prefix[:L] + zb2.sum(axis=(0, 2))
            best = self._better(best, b, cost, stay, zb2[:, :, -1].max(axis=0), guard_now)
        if best is None:
            return None
        _, b, s, _ = best
        X = Xw[-1].copy()
        sel = [j for j in range(self.m) if oa[j] >= 0 and bank.index[b, j] >= 0]
        obs = bank.index[b, sel]
        X[obs] += np.einsum("onm,om->on", self._powers()[obs, L - 1 - s],
                            bank.handover(Xw[s], a)[obs] - Xw[s, obs])
        return self._accept(best, X, k, k0, t, ww)

    def _better(self, best, b: int, cost: np.ndarray, stay: float, zlast: np.ndarray, guard_now):
        """``best`` or the hypothesis "switch to mode b at the argmin of ``cost``" if it wins.

        ``best`` is ``(cost, mode, start, weak)`` or None; ``zlast`` the largest
        normalised squared residual at the last sample per start.
        """
        o = self.opts
        s = int(np.argmin(cost))
        gain = stay - cost[s]
        fast = cost[s] < o.gain * stay and gain > o.evidence
        # the automaton's guard holds on the measured outputs right now:
        # take its switch unless the residuals argue against it
        prior = b in guard_now and gain > -o.evidence
        strong = fast or gain > o.strong_evidence
        if (strong or prior) and zlast[s] <= 1.0 and (best is None or cost[s] < best[0]):
            return (cost[s], b, s, not strong)
        return best

    def _lags(self, L: int):
        """``(tau - s)`` clipped at 0, the mask ``tau >= s`` and the column of ``s``, (L, L)."""
        c = self._lag_cache.get(L)
        if c is None:
            tau = np.arange(L)
            D = tau[None, :] - tau[:, None]
            c = self._lag_cache[L] = (np.clip(D, 0, None), (D >= 0).astype(float),
                                      np.broadcast_to(tau[:, None], (L, L)))
        return c

    def _powers(self) -> np.ndarray:
        """``Phi_o^d`` for every observer and ``d = 0 .. H`` (cached)."""
        if getattr(self, "_pw_cache", None) is None:
            B = self.blocks
            out = np.empty((B.n_blocks, self.H + 1, B.n, B.n))
            out[:, 0] = np.eye(B.n)
            for d in range(1, self.H + 1):
                out[:, d] = np.matmul(B.Phi, out[:, d - 1])
            self._pw_cache = out
        return self._pw_cache

    def _accept(self, best, X, k, k0, t, ww) -> np.ndarray:
        """Take the switch ``best = (cost, b, s, by_prior)`` with states ``X`` at ``k``."""
        bank, a = self.bank, self.a
        _, b, s, by_prior = best
        revert = self.guards is not None and self.prior_edge == (b, a)
        if revert:
            # undoing our own premature switch: veto, and no discrete fault
            self.veto[self.guards.allowed(b, a)] = True
        self.prior_edge = (a, b) if by_prior else None
        X = self._reset_others(X, b)
        self.switches.append(Switch(float(t[k]), float(t[k0 + s]), bank.mode_names[a],
                                    bank.mode_names[b]))
        if self.guards is not None and not revert:
            self._check_automaton(a, b, k, t, ww)
        self._enter(b, k)
        return X

    def _hypothesis_rerun(self, k, t, healthy, window, guard_now=()):
        """Reference of :meth:`_hypothesis`: the observers of ``b`` rerun from ``a``'s state.

        Notes
        -----
        With ``g[l] = Ga w[l] + Gb w[l+1]``, observer ``b`` restarted at ``s``
        from ``a``'s state ``X_a[s]`` has, for ``tau >= s``, the residual
        ``r_b[s, tau] = h Phi^(tau-s) X_a[s] + sum_{l=s}^{tau-1} h Phi^(tau-1-l)
        g[l] + j w[tau]``: one (L, L) array per observer from the powers
        ``h Phi^d``, a reversed cumulative sum for the convolution, no loop.
        """
        bank, B = self.bank, self.blocks
        a = self.a
        k0 = max(k - self.H, self.last_reset)
        if k - k0 < self.H // 2:
            # dwell: half a window of evidence since the last switch, or
            # noise on a few samples could pass for a switch
            return None
        Xw, ww = window(k0, k)
        L = k - k0 + 1
        oa = bank.index[a]
        use = healthy & (oa >= 0)
        if not use.any():
            return None
        ja = np.flatnonzero(use)
        ra = np.einsum("lon,on->lo", Xw[:, oa[ja]], B.h[oa[ja]]) + ww @ B.j[oa[ja]].T
        za2 = ((ra / self.T[a, ja]) ** 2).sum(axis=1)
        stay = za2.sum()
        prefix = np.concatenate([[0.0], np.cumsum(za2)])
        hp = self._hp()
        tau = np.arange(L)
        D = tau[None, :] - tau[:, None]                     # D[s, tau] = tau - s
        valid = D >= 0
        Dc = np.clip(D, 0, None)
        Dg = D - 1                                          # tau - 1 - l, as D[l, tau] - 1
        Dgc = np.clip(Dg, 0, None)
        gmask = Dg[:-1] >= 0
        Xh = bank.handover(Xw, a)             # every other mode restarted from a's estimate
        best = None
        for b in range(self.M):
            ob = bank.index[b]
            if b == a or np.any(ob[ja] < 0):
                continue
            ob_j = ob[ja]
            # every used output at once: (outputs, s, tau) arrays
            g = (np.einsum("lq,onq->oln", ww[:-1], B.Ga[ob_j])
                 + np.einsum("lq,onq->oln", ww[1:], B.Gb[ob_j]))           # (o, L-1, n)
            P = hp[ob_j]                                                   # (o, H+1, n)
            free = np.einsum("osdn,osn->osd", P[:, Dc], Xh[:, ob_j].transpose(1, 0, 2))
            Gm = np.zeros((len(ja), L, L))
            if L > 1:
                Gm[:, :-1] = np.einsum("oldn,oln->old", P[:, Dgc[:-1]], g) * gmask[None]
            S = np.cumsum(Gm[:, ::-1], axis=1)[:, ::-1]                     # sum over l >= s
            rb = free + S + (ww @ B.j[ob_j].T).T[:, None, :]
            zb2 = np.where(valid[None], (rb / self.T[b, ja][:, None, None]) ** 2, 0.0)
            cost = prefix[:L] + zb2.sum(axis=(0, 2))
            zlast = zb2[:, :, -1].max(axis=0)
            best = self._better(best, b, cost, stay, zlast, guard_now)
        if best is None:
            return None
        _, b, s, _ = best
        X = Xw[-1].copy()
        sel = [j for j in range(self.m) if oa[j] >= 0 and bank.index[b, j] >= 0]
        obs = bank.index[b, sel]
        C = bank.handover(Xw[s], a)[obs]
        for tau_ in range(s + 1, L):
            C = (np.einsum("onm,om->on", B.Phi[obs], C) + B.Ga[obs] @ ww[tau_ - 1]
                 + B.Gb[obs] @ ww[tau_])
        X[obs] = C
        return self._accept(best, X, k, k0, t, ww)

    def _check_automaton(self, a, b, k, t, ww):
        names = self.bank.mode_names
        allowed = self.guards.allowed(a, b)
        if not allowed:
            self.faults.append(DiscreteFault(
                float(t[k]), "unexpected-switch",
                f"residuals show a switch {names[a]} -> {names[b]} that the automaton does not have"))
            return
        Y = ww[:, self.p:]
        if not any(self.guards.near[n](Y).any() for n in allowed):
            texts = " or ".join(f"'{self.guards.texts[n]}'" for n in allowed)
            self.faults.append(DiscreteFault(
                float(t[k]), "unexpected-switch",
                f"residuals show a switch {names[a]} -> {names[b]} but its guard {texts} did "
                f"not hold on the measured outputs"))


def _result(bank, t, R, T, alarms, est, core, method, sig=None, votes=None):
    if sig is None:
        sig = sensor_signatures(R, T)
    names = bank.mode_names
    return DiagnosisResult(
        t=t, residuals=R, thresholds=T, signatures=sig, alarms=alarms,
        isolated=sorted(core.isolated) if core is not None else first_times(
            t, table2_match(sig, bank.monitored), bank.output_names),
        mode_estimate=np.array(list(names) + [None], dtype=object)[est].tolist(),
        mode_votes=paper_mode_votes(R) if votes is None else votes, mode_names=list(names),
        output_names=list(bank.output_names), monitored=bank.monitored.copy(), method=method,
        switches=list(core.switches) if core is not None else _paper_switches(t, est, names),
        discrete_faults=list(core.faults) if core is not None else [])


def _paper_switches(t, est, names) -> list:
    known = np.flatnonzero(est >= 0)
    ek = est[known]
    ch = np.flatnonzero(ek[1:] != ek[:-1])      # changes between consecutive decided samples
    return [Switch(float(t[known[c + 1]]), float(t[known[c + 1]]), names[ek[c]], names[ek[c + 1]])
            for c in ch]


def run_paper(bank, t, dt, w, T, x0, missing=None) -> DiagnosisResult:
    """The paper's rules on the free-running bank.

    Detection: output ``j`` is faulty at ``k`` when any ``S_ij`` fires (section
    4.2, "If |r_ij(t)| > T_ij, S_ij = 1, the output j is faulty"); isolation:
    first time the signature matches column ``j`` of Table 2; mode: section 4.3.
    """
    r, _ = bank.blocks(dt).run(bank.initial_states(x0), w)
    R = bank.to_grid(r)
    sig = sensor_signatures(R, T)
    if missing is not None:
        sig |= missing[:, None, :] & bank.monitored[None]
    alarms = sig.any(axis=1)
    votes = paper_mode_votes(R)
    est = paper_mode_identification(votes)
    return _result(bank, t, R, T, alarms, est, None, "paper", sig, votes)


def run_default(bank, t, dt, w, T, x0, mode0, options, missing=None) -> DiagnosisResult:
    """The default method over a whole record (see the module notes)."""
    core = _Core(bank, dt, T, options or Options(), mode0)
    B = core.blocks
    N = t.size
    No = len(bank.pairs)
    r_all = np.empty((N, No))
    core.rows = lambda k0, k1: r_all[k0:k1]
    alarms = np.zeros((N, bank.n_outputs), dtype=bool)
    est = np.full(N, -1, dtype=int)
    clear = core.guard_rows(w[:, bank.n_inputs:])
    starts = {0: bank.initial_states(x0)}          # sample -> states there (segment starts)
    k = 0

    cache = {}

    def window(k0, k1):
        # states of the current chunk, computed once per chunk on first use
        s0 = max(s for s in starts if s <= k0)
        if cache.get("start") != s0 or cache["end"] <= k1:
            end = min(N, max(k1 + 1, s0 + 1024))
            cache.update(start=s0, end=end, X=B.run(starts[s0], w[s0:end], return_states=True)[2])
        return cache["X"][k0 - s0:k1 - s0 + 1], w[k0:k1 + 1]

    seg = 0                          # chunks since the last reset
    k_reset = 0                      # first sample of the current segment
    # samples from a reset into a mode to the next switch, the last time:
    # the first chunk of a segment is sized on it, so that a switched system
    # with regular dwell times is filtered about once (speed only: chunk
    # boundaries change no decision)
    seg_len: dict = {}
    while k < N:
        # short chunks right after a reset (decisions cluster around switches),
        # doubling up to CHUNK while nothing happens
        first = max(1024, seg_len.get(core.a, 0) + 128) if seg == 0 else 1024
        e_chunk = min(N, k + min(CHUNK, first << seg))
        seg += 1
        X = starts[k]
        r, x_last, xs = B.run(X, w[k:e_chunk], return_states=True)
        r_all[k:e_chunk] = r
        cache.update(start=k, end=e_chunk, X=xs)
        z = bank.to_grid(r) / T[None]
        if missing is not None:
            # a missing sample is explained by no mode
            z[missing[k:e_chunk][:, None, :] & bank.monitored[None]] = np.inf
        s, L = 0, e_chunk - k
        nxt = e_chunk
        # the whole chunk first: it is sized to end shortly after the next
        # expected switch, so one pass of the rules usually reaches it
        h = max(1024, L)
        while s < L:
            # look ahead over a horizon that doubles while nothing happens, so
            # that a burst of decisions does not rescan the whole chunk each time
            e_h = min(L, s + h)
            e = core.fast_forward(k + s, z[s:e_h], clear[k + s:k + e_h], alarms[k + s:k + e_h],
                                  est[k + s:k + e_h])
            if e is None:
                s = e_h
                h *= 2
                continue
            h = 1024
            s += e
            kk = k + s
            a_before = core.a
            alarms[kk], est[kk], new = core.decide(kk, t, z[s], clear[kk], window)
            if new is not None:
                nxt = kk + 1
                seg_len[a_before] = nxt - k_reset
                k_reset = nxt
                seg = 0
                if nxt < N:
                    starts = {sk: v for sk, v in starts.items() if sk < nxt}
                    starts[nxt] = B.step(new, w[kk], w[nxt])
                    cache.clear()
                break
            s += 1
        else:
            pass
        if nxt == e_chunk and e_chunk < N:
            starts[e_chunk] = B.step(x_last, w[e_chunk - 1], w[e_chunk])
        # a window reaches back H samples at most: older segment starts are dead
        old = [sk for sk in starts if sk <= nxt - core.H]
        for sk in old[:-1]:
            del starts[sk]
        k = nxt
    R = bank.to_grid(r_all)
    sig = sensor_signatures(R, T)
    if missing is not None:
        sig |= missing[:, None, :] & bank.monitored[None]
    return _result(bank, t, R, T, alarms, est, core, "default", sig)


class _Times:
    # t[k] without building an array of every past sample time
    def __init__(self, t0, dt):
        self.t0, self.dt = t0, dt

    def __getitem__(self, k):
        return self.t0 + k * self.dt


class Stream:
    """Sample-by-sample diagnosis with the numbers of :meth:`ObserverBank.run`.

    Use ``step(u_k, y_k)`` for each new sample; it returns ``(residuals (M, m),
    alarms (m,), mode or None)``. ``result()`` assembles a
    :class:`DiagnosisResult` of everything seen so far.
    """

    def __init__(self, bank, dt, T, method, t0, x0, mode0, options):
        self.bank, self.dt, self.T, self.method = bank, dt, T, method
        self.blocks = B = bank.blocks(dt)
        self.k = 0
        self.t0 = t0
        self.X = bank.initial_states(x0)
        self.w_prev = None
        self.core = _Core(bank, dt, T, options or Options(), mode0) if method == "default" else None
        self._buf: deque = deque(maxlen=self.core.H + 1 if self.core else 1)
        self._y_last = np.zeros(bank.n_outputs)
        self._R, self._A, self._E, self._t, self._S = [], [], [], [], []
        # The stacked blocks as one dense map [x; w_prev; w] -> x_next and
        # [x; w] -> r: two small products per sample instead of einsums
        # (block-diagonal zeros add exact zeros; same numbers up to rounding).
        No, n, q = B.n_blocks, B.n, B.q
        Phi = np.zeros((No * n, No * n))
        Hd = np.zeros((No, No * n))
        for o in range(No):
            Phi[o * n:(o + 1) * n, o * n:(o + 1) * n] = B.Phi[o]
            Hd[o, o * n:(o + 1) * n] = B.h[o]
        self._step_map = np.hstack([Phi, B.Ga.reshape(No * n, q), B.Gb.reshape(No * n, q)])
        self._out_map = np.hstack([Hd, B.j])
        self._times = _Times(t0, dt)
        self._grid = bank.monitored.all()

    def step(self, u, y):
        bank = self.bank
        p, m = bank.n_inputs, bank.n_outputs
        u = np.asarray(u, float).reshape(-1)
        if u.size != p:
            u = np.broadcast_to(u, (p,))
        y = np.asarray(y, float).reshape(m)
        missing = np.isnan(y)
        any_missing = bool(missing.any())
        if any_missing:
            y = np.where(missing, self._y_last, y)
        self._y_last = y
        w = np.concatenate([u, y])
        if self.w_prev is not None:
            self.X = (self._step_map @ np.concatenate([self.X.reshape(-1), self.w_prev, w])
                      ).reshape(self.X.shape)
        self.w_prev = w
        ro = self._out_map @ np.concatenate([self.X.reshape(-1), w])
        r = ro.reshape(bank.n_modes, m) if self._grid else bank.to_grid(ro[None])[0]
        k = self.k
        self._t.append(self.t0 + k * self.dt)
        z = r / self.T
        sig = np.abs(r) > self.T
        if any_missing:
            gone = missing[None, :] & bank.monitored
            z[gone] = np.inf
            sig |= gone
        self._S.append(sig)
        if self.method == "paper":
            alarm = sig.any(axis=0)
            est = int(paper_mode_identification(paper_mode_votes(r[None]))[0])
        else:
            core = self.core
            self._buf.append((k, self.X.copy(), w))
            clear = core.guard_row(y.tolist())
            alarm, est, new = core.decide(k, self._times, z, clear, self._window)
            if new is not None:
                self.X = new
        self._R.append(r)
        self._A.append(alarm)
        self._E.append(est)
        self.k += 1
        return r, alarm, (bank.mode_names[est] if est >= 0 else None)

    def _window(self, k0, k1):
        items = [(X, w) for k, X, w in self._buf if k0 <= k <= k1]
        return np.array([X for X, _ in items]), np.array([w for _, w in items])

    def result(self) -> DiagnosisResult:
        t = np.asarray(self._t)
        R = np.array(self._R).reshape(-1, self.bank.n_modes, self.bank.n_outputs)
        sig = np.array(self._S).reshape(R.shape)
        return _result(self.bank, t, R, self.T, np.array(self._A).reshape(len(t), -1),
                       np.array(self._E, dtype=int), self.core, self.method, sig)
