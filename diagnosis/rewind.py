"""The decision state machine of hybond's rewind method (``method="rewind"``, alias ``"default"``).

Rules
-----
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
4. **Contradiction** (with learnt bounds, :mod:`diagnosis.contradiction`):
   per other mode ``b`` reachable from ``a`` in the automaton, a CUSUM of
   the evidence for ``b`` against ``a``: squared innovations over their
   fault-free rms of one full-output observer per mode, run free on the
   data (:mod:`diagnosis.mode_evidence`; single-output residuals can carry
   no mode information: they absorb the mismatch); beyond the bound learnt
   on fault-free data of ``a``, once a guard ``a -> b`` has nearly held
   since the last reset (or ``a`` was entered from ``b`` on the automaton's
   word alone), ``b`` explaining the sample and no sensor suspect or
   faulty, the estimate switches to ``b`` (a switch the window test and the
   guards missed: a grazing crossing in noise; or a guard taken too early
   on a noisy prediction), dated at the CUSUM's last zero or where that
   guard last started to nearly hold.
5. **Mode estimate**: the active mode, None before the first decision (no
   automaton, no ``mode0``: the first sample where exactly one mode explains
   every healthy output within ``trigger``) and when more than half of the
   outputs are declared faulty (the paper's assumption).

Offline runs are evaluated by segments: between two decisions that change the
observers' states, the bank is LTI and is evaluated vectorised
(:meth:`~diagnosis.lti.BlockBank.run`, states kept for the switch test,
:mod:`diagnosis.offline`); the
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
  inputs (:mod:`diagnosis.switch_test`; the rerun is kept as the reference,
  and ``RewindCore(..., reference=True)`` selects the straightforward path
  for the equivalence tests).

The offline driver is :mod:`diagnosis.offline`, the streaming one
:mod:`diagnosis.streaming`; both call :meth:`RewindCore.decide`.
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.signal import lfilter

from bondgraph import compiled

from .carried import CarriedCusum, CarriedState
from .contradiction import cusum as _cusum
from .contradiction import increments as _increments
from .guards import GuardSet, predicted_outputs, prediction_slots
from .isolation import ParityTest
from .isolation import named as parity_named
from .options import Options
from .result import DiscreteFault, Switch
from .switch_test import SwitchTest

__all__ = ["RewindCore", "GUARD_TEST_EVERY", "GUARD_HOLD", "TEST_AGES", "excursion_ages"]

#: While a guard nearly holds, the switch test runs on every n-th sample only.
GUARD_TEST_EVERY = 4
#: Least steady-state sensitivity (residual per unit bias) of a residual to
#: a sensor bias it reads for the windowed test to run on it.
WINDOW_DC_MIN = 0.05
#: Consecutive samples a guard must hold on the measured outputs before its
#: switch is taken on the automaton's word (noise debouncing).
GUARD_HOLD = 3
#: Ages (samples) of an excursion of the active residuals at which the switch
#: test runs: every sample first, then backing off by ~1.2x (evidence
#: accumulates, so a later test catches what an earlier one could not yet
#: accept); continued geometrically up to the window (:func:`excursion_ages`).
TEST_AGES = frozenset({1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 18, 22, 27, 33, 40, 50, 60, 75, 90})


def excursion_ages(H: int) -> frozenset:
    """:data:`TEST_AGES` up to ``H``, continued by a factor 1.2 beyond 90 samples."""
    ages, a = set(TEST_AGES), 90.0
    while a <= H:
        a *= 1.2
        ages.add(int(round(a)))
    return frozenset(x for x in ages if x <= H)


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


class RewindCore:
    """Decision state of the rewind method, shared by offline and streaming runs.

    Parameters
    ----------
    bank : ObserverBank
    dt : float
        Sample period (s).
    T : (M, m) array
        Thresholds.
    opts : Options
    mode0 : str or int or None
        Known initial mode (else the automaton's initial mode, else decided
        from the residuals).
    reference : bool
        The straightforward path (tests only): every triggered switch test is
        run, each by rerunning the observers (:meth:`SwitchTest.rerun`).
    """

    def __init__(self, bank, dt, T, opts: Options, mode0, *, reference: bool = False):
        self.reference = reference
        self.bank, self.T, self.opts = bank, T, opts
        self.blocks = bank.blocks(dt)
        self.M, self.m, self.p = bank.n_modes, bank.n_outputs, bank.n_inputs
        # every time constant from the system: the bank's slowest observer
        # time constant and the sample period (diagnosis.options)
        opts = opts.derive(bank.time_constant, dt)
        assert opts.periodic is not None and opts.lookback is not None  # derived above
        self.opts = opts
        self.H = max(2, int(round(opts.lookback / dt)))
        self.W = max(1, int(round(opts.missed_after / dt)))
        self.P = int(round(opts.periodic / dt)) if opts.periodic > 0 else 0
        #: dwell: a switch test needs this many samples since the last reset
        self.dwell = min(self.H, int(opts.dwell / dt + 1e-9))
        self.switch_test = SwitchTest(bank, self.blocks, T, opts, self.H, reference=reference,
                                      dt=dt)
        self.guards: GuardSet | None = (GuardSet.from_automaton(bank.automaton, bank.mode_names, bank.output_names,
                                               opts.guard_tolerance)
                       if bank.automaton is not None else None)
        self.n_tr = len(self.guards.edges) if self.guards else 0
        if mode0 is None and bank.automaton is not None and bank.automaton.initial in bank.mode_names:
            mode0 = bank.automaton.initial
        self.a = None if mode0 is None else bank._mode_index(mode0)
        self.cnt = np.zeros(self.m, dtype=int)
        self.latched = np.zeros(self.m, dtype=bool)
        #: residual slot (i, j) reads sensor f (a bias on f moves it): DOS
        #: slot j reads y_j, GOS every output but y_j
        self.reads = np.asarray(bank.reads, dtype=bool) & bank.monitored[:, :, None]
        self._readers = self.reads.any(axis=1)                       # (M, m): mode i reads f
        #: residual slots whose complement is the mode's prediction of the
        #: output (the guards read predictions, diagnosis.guards)
        self._pred_slots = prediction_slots(self.reads, bank.monitored, bank.order)
        self._reads_f = self.reads.astype(np.float32)
        # modes whose slot j reads y_j only (DOS): the first half is the slot itself
        self._dos = [bool(np.array_equal(self.reads[i], np.diag(np.diag(self.reads[i]))))
                     for i in range(self.M)]
        self._usable_cache: dict = {}
        self._rowtab_cache: dict = {}
        self._ja_cache: dict = {}
        self._others_cache: dict = {}
        #: windowed sensor test: moving mean of each residual over ``Nw``
        #: samples since the last reset, normalised by ``Tw`` (learnt on the
        #: same statistic); off when no window thresholds are given
        Tw = opts.window_thresholds
        self.Tw = None if Tw is None else np.asarray(Tw, dtype=float).reshape(self.M, self.m)
        if self.Tw is not None:
            # only residuals that keep a steady-state signature of some sensor
            # bias they read: an observer that absorbs its sensor's bias
            # (DOS on a redundant output) shows nothing but model mismatch
            # in its mean (bank.dc_sensitivity)
            dc = np.nan_to_num(np.abs(np.asarray(bank.dc_sensitivity, float)) * self.reads)
            self.Tw = np.where(dc.max(axis=2) >= WINDOW_DC_MIN, self.Tw, np.inf)
        self.Nw = max(1, int(round(opts.window / dt))) if self.Tw is not None else 0
        #: the carried CUSUM of each output's residual mean (diagnosis.carried):
        #: the drivers fold its statistic into the windowed one; rewound to a
        #: switch's onset when one is accepted (the samples since were read
        #: in the old mode); off without a learnt test
        ct = opts.carried
        self.carried: CarriedState | None = (
            CarriedState(ct, self.H + 1) if isinstance(ct, CarriedCusum)
            and ct.bound.shape == (self.m,) else None)
        #: the parity bias test (diagnosis.isolation): a sensor whose jump no
        #: mode explains; off without a learnt test for this sample period
        pt = opts.parity
        self.parity: ParityTest | None = (
            pt if isinstance(pt, ParityTest) and pt.thresholds is not None
            and abs(pt.dt - dt) <= 1e-6 * dt else None)
        #: sensors the parity test has named since the last reset: they stay
        #: suspect (its window passes the jump in a few samples, while the
        #: latch may wait for a switch hypothesis to be ruled out)
        self.pmem = np.zeros(self.m, dtype=bool)
        ws = opts.window_settle
        #: samples after a reset into each mode before the windowed test runs
        self.settle = (np.zeros(self.M, dtype=int) if ws is None else
                       np.round(np.broadcast_to(np.asarray(ws, float), (self.M,)) / dt
                                ).astype(int))
        #: nor before the learning's start margin (the thresholds were learnt after it)
        self.start_settle = (int(round((opts.learn_margin or 0.0) / dt))
                             if self.Tw is not None else 0)
        self.hrun = np.zeros(self.m, dtype=int)
        self.ema = np.zeros(self.m)
        #: the contradiction test (diagnosis.contradiction): CUSUM of the
        #: evidence for each mode b against the active one, from the learnt
        #: bounds (floored at ``evidence``); off without them
        hc: dict | None = opts.contradiction if isinstance(opts.contradiction, dict) else None
        self.hc = (None if hc is None else
                   np.maximum(np.asarray(hc["bound"], float).reshape(self.M, self.M),
                              opts.evidence))
        self.cscale = (None if hc is None else
                       np.asarray(hc["scale"], float).reshape(self.M, self.m))
        self.cD = np.zeros(self.M)          # running sum per b
        self.cmin = np.zeros(self.M)        # its running minimum
        self.czero = np.zeros(self.M, dtype=int)   # last sample where S_b was 0
        #: start of the last run of samples where a guard a -> b nearly held
        #: (-1: none since the reset), and whether it held at the last sample
        self.cnear = np.full(self.M, -1, dtype=int)
        self.cnlast = np.zeros(self.M, dtype=bool)
        #: the CUSUM starts this long after a reset (the learning's margin)
        self.cmargin = int(round((opts.learn_margin or 0.0) / dt))
        #: its evidence from free-running full-output observers, one per mode
        #: (diagnosis.mode_evidence), when the bounds were learnt on them:
        #: ``ev_rows(k0, k1)`` gives their innovations at samples k0 .. k1 - 1
        #: (set by the offline / streaming driver); they are never reset, so
        #: the CUSUM runs from a reset on, after the start margin only
        self.evidence = None
        self.ev_rows: Callable[[int, int], np.ndarray] | None = None
        #: ``ev_incr(a, b, k0, k1)``: the increments of those rows
        #: (:class:`diagnosis.contradiction.RecordIncrements`; the offline
        #: driver's, the same numbers), else computed from ``ev_rows``
        self.ev_incr: Callable[[int, int, int, int], np.ndarray] | None = None
        self.cstart = 0
        if hc is not None and hc.get("evidence") == "trackers":
            from .mode_evidence import ModeEvidence

            self.evidence = ModeEvidence(bank, dt)
            self.cstart, self.cmargin = self.cmargin, 0
        #: samples from a switch to the trackers' expected change of sign (ln 2 tau)
        self.ev_lag = int(round(np.log(2.0) * float(bank.time_constant) / dt))
        self.runs = np.zeros(self.n_tr, dtype=int)
        # a switch taken on the automaton's word and then undone by the
        # residuals vetoes that word until its guard stops nearly holding
        # (no chatter while a noisy output hovers at the guard)
        self.veto = np.zeros(self.n_tr, dtype=bool)
        self.eruns = np.zeros(self.n_tr, dtype=int)     # samples the guard has held
        self.prior_edge: tuple[int | None, int] | None = None
        self.last_reset = 0
        self.isolated: list = []
        self.switches: list = []
        self.faults: list = []
        self._from_cache: dict = {}
        self._unmonitored = ~bank.monitored
        self._all_monitored = bool(bank.monitored.all())
        #: ``rows(k0, k1)``: raw residuals of samples ``k0 .. k1 - 1`` (offline runs)
        self.rows: Callable[[int, int], np.ndarray] | None = None

    # -- guards ---------------------------------------------------------
    @property
    def _guards(self) -> GuardSet:
        # read only where n_tr > 0, i.e. the bank has an automaton
        assert self.guards is not None
        return self.guards

    def guard_rows(self, Y: np.ndarray) -> np.ndarray:
        """``(L, 3 n_tr)`` bool: each guard tightened (clearly true), relaxed
        (near), as written (exact)."""
        if not self.n_tr:
            return np.zeros((Y.shape[0], 0), dtype=bool)
        g = self._guards
        if g.row is not None and Y.ndim == 2:
            # the 3 n_tr guards in one call (the same expressions, elementwise)
            cols = g.row([Y[:, c] for c in range(Y.shape[1])])
            out = np.empty((Y.shape[0], len(cols)), dtype=bool)
            for i, c in enumerate(cols):
                out[:, i] = c           # a constant guard broadcasts
            return out
        return np.column_stack([f(Y) for f in g.clear + g.near + g.exact])

    def guard_outputs(self, Y: np.ndarray, R: np.ndarray) -> np.ndarray:
        """What the guards read at rows ``Y`` ``(L, m)`` with raw residuals ``R``
        ``(L, M, m)``: the active mode's one-step predictions where it has them
        (:func:`diagnosis.guards.predicted_outputs`)."""
        return predicted_outputs(Y, R, self._pred_slots, self.a)

    def guard_row(self, y) -> tuple:
        """:meth:`guard_rows` of one sample ``y`` (a list of floats), as a tuple of bools."""
        if not self.n_tr:
            return ()
        return self._guards.row(y)

    def _from_a(self) -> np.ndarray:
        mask = self._from_cache.get(self.a)
        if mask is None:
            mask = np.zeros(self.n_tr, dtype=bool)
            if self.a is not None and self.n_tr:
                mask[self._guards.from_mode(self.a)] = True
            mask.flags.writeable = False
            self._from_cache[self.a] = mask
        return mask

    def _age_ok(self, hrun: np.ndarray) -> np.ndarray:
        if getattr(self, "_ages", None) is None:
            ages = excursion_ages(self.H)
            self._ages = np.array([a in ages for a in range(self.H + 2)])
        return self._ages[np.minimum(hrun, self.H + 1)]

    def window_start(self) -> int:
        """Samples after the last reset before the windowed statistic is used
        (a full window, and the active mode's settling time)."""
        s = self.settle[self.a] if self.a is not None else int(self.settle.max(initial=0))
        return max(self.Nw - 1, int(s))

    def usable(self) -> np.ndarray:
        """``(M, m)`` residual slots that read no latched sensor (the healthy residuals)."""
        key = self.latched.tobytes()
        u = self._usable_cache.get(key)
        if u is None:
            u = ~(self.reads & self.latched[None, None, :]).any(axis=2) & self.bank.monitored
            u.flags.writeable = False
            self._usable_cache[key] = u
        return u

    def suspect(self, fire: np.ndarray) -> np.ndarray:
        """Sensors suspect at each row, ``(L, m)``, from the residual slots out of band ``fire`` ``(L, M, m)``.

        Sensor ``f`` is suspect when **no mode explains the residuals that
        read it** (in every mode some residual reading ``f`` is out of its
        band; a mode without such a residual does not object) **and some mode
        explains every other residual** (no residual of that mode that reads
        neither ``f`` nor a sensor already faulty is out of band). Under DOS
        (slot ``j`` reads ``y_j``) the first half is Table 2's column ``j``,
        ``min_i z_ij > 1``; the second keeps a disagreement of every output
        (an undetected switch, a wrong mode) from being a sensor fault. Under
        GOS (slot ``j`` reads every output but ``y_j``) a bias on ``f``
        moves the slots ``j != f``: the same rule reads it through
        ``bank.reads``.
        """
        L = fire.shape[0]
        out = np.zeros((L, self.m), dtype=bool)
        if not fire.any():
            return out
        rd, M = self._reads_f, self.M
        # a slot reading a sensor already faulty is evidence of nothing else
        fire = fire & self.usable()[None]
        # first half, mode by mode (an m x m product each; DOS: the slot itself)
        e = []
        E = np.ones((L, self.m), dtype=bool)
        for i in range(M):
            fi = fire[:, i, :]
            ei = fi.copy() if self._dos[i] else (fi.astype(np.float32) @ rd[i]) > 0
            e.append(ei)
            E &= ei | ~self._readers[i][None]
        rows = np.flatnonzero(_any_rows(E))
        if rows.size == 0:
            return out
        other = self._others()                                  # (M, m, m) float32
        ok = np.zeros((rows.size, self.m), dtype=bool)
        for i in range(M):
            ci = (fire[rows, i, :].astype(np.float32) @ other[i]) > 0
            ok |= e[i][rows] & ~ci
        out[rows] = E[rows] & ok
        return out

    def _suspect_row(self, fire) -> list:
        """:meth:`suspect` of one row ``fire`` ``(M, m)`` (an array or nested
        lists of bools), as a list of bools.

        The same rule on Python lists (the per-sample decision: with a few
        modes and outputs the loops cost less than the array operations).
        """
        m = self.m
        if isinstance(fire, np.ndarray):
            fire = fire.tolist()
        if not any(map(any, fire)):
            return [False] * m
        key = self.latched.tobytes()
        tabs = self._rowtab_cache.get(key)
        if tabs is None:
            tabs = self._rowtab_cache[key] = (
                self.usable().tolist(), self.reads.tolist(), self._readers.tolist(),
                (self._others() > 0).tolist())
        use, rd, readers, other = tabs
        fl = [[f and u for f, u in zip(fi, ui)] for fi, ui in zip(fire, use)]
        e = []
        E = [True] * m
        for i, fi in enumerate(fl):
            if self._dos[i]:
                ei = fi
            else:
                ri = rd[i]
                ei = [any(fi[j] and ri[j][f] for j in range(m)) for f in range(m)]
            e.append(ei)
            for f, (x, r) in enumerate(zip(ei, readers[i])):
                if r and not x:
                    E[f] = False
        out = [False] * m
        for f in range(m):
            if E[f]:
                for i, fi in enumerate(fl):
                    if e[i][f] and not any(fi[j] and other[i][j][f] for j in range(m)):
                        out[f] = True
                        break
        return out

    def _others(self) -> np.ndarray:
        """``(M, m, m)`` float: usable slot ``j`` of mode ``i`` does not read sensor ``f``."""
        key = self.latched.tobytes()
        o = self._others_cache.get(key)
        if o is None:
            o = ((~self.reads) & self.usable()[:, :, None]).astype(np.float32)
            self._others_cache[key] = o
        return o

    def parity_fire(self, zb: np.ndarray) -> np.ndarray:
        """``(L, m)`` sensors the parity test names from the bias estimates ``zb`` ``(L, M, m)``."""
        if self.parity is None or self.a is None or self.latched.any():
            # once a sensor is faulty its bias is in every later window, on
            # every direction it is not orthogonal to: the test names the
            # first faulty sensor only (the residual rules go on)
            return np.zeros((zb.shape[0], self.m), dtype=bool)
        return parity_named(self.parity, zb, self.a, self.latched)

    def fire_rows(self, z: np.ndarray, zw) -> np.ndarray:
        """Residual slots out of band: ``z > 1`` or (windowed) ``zw > 1``; NaN never fires."""
        with np.errstate(invalid="ignore"):
            f = z > 1.0
            if zw is not None:
                f |= zw > 1.0
        return f

    def estimate(self) -> int:
        # (a sum over the list: a numpy reduction on a few booleans costs more)
        if self.a is None or sum(self.latched.tolist()) > self.m / 2:
            return -1
        return self.a

    # -- vectorised fast-forward -----------------------------------------
    def _ema_rows(self, rn: np.ndarray) -> np.ndarray:
        """Exponential average of normalised residual rows ``rn`` (L, m), from ``self.ema``."""
        al = self.opts.smoothing
        x = rn if np.isfinite(rn).all() else np.nan_to_num(rn, posinf=0.0, neginf=0.0)
        return lfilter([al], [1.0, -(1.0 - al)], x, axis=0, zi=((1.0 - al) * self.ema)[None])[0]

    def fast_forward(self, k0: int, r: np.ndarray, clear: np.ndarray, alarms_out: np.ndarray,
                     est_out: np.ndarray, zw: np.ndarray | None = None,
                     pf: np.ndarray | None = None) -> int | None:
        """Apply the rules to rows of the normalised residuals ``r`` (signed,
        ``(L, M, m)``, first row = sample ``k0``) that need no decision; return
        the offset of the first row that does (None if none). ``zw``: the
        windowed statistic of the same rows (NaN where the window is not
        full), or None; ``pf`` the sensors the parity test names at those
        rows ``(L, m)`` (:meth:`parity_fire`), or None."""
        z = np.abs(r)
        L = z.shape[0]
        P = self.opts.persistence
        fire = self.fire_rows(z, zw)
        raw = self.suspect(fire) if fire.any() else np.zeros((L, self.m), dtype=bool)
        pm = None
        if pf is not None:
            if pf.any() or self.pmem.any():
                pm = np.logical_or.accumulate(pf, axis=0) | self.pmem[None]
                raw |= pm
        cnt = _runlength(raw, self.cnt)
        alarm = cnt >= P
        cand = [L]
        new = alarm & ~self.latched[None]
        if new.any():
            cand.append(int(np.flatnonzero(_any_rows(new))[0]))
        healthy = self.usable()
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
            trig = _any_rows(hi & self._age_ok(hrun) & healthy[self.a][None])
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
                trig &= self._may_switch(ks, healthy[self.a], prior)
            if trig.any():
                cand.append(int(np.flatnonzero(trig)[0]))
        con = None
        if self.a is not None and self.hc is not None:
            con, chit = self._contra(k0, r, clear, healthy)
            if chit.any():
                cand.append(int(np.flatnonzero(chit)[0]))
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
            if pm is not None:
                self.pmem = pm[e - 1].copy()
            if con is not None:
                self._contra_keep(con, e - 1)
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

    # -- contradiction test (diagnosis.contradiction) ----------------------
    def _contra_pairs(self) -> list:
        """Modes ``b`` the contradiction test weighs against the active mode:
        a learnt bound, and a transition ``a -> b`` in the automaton (if any)."""
        a = self.a
        assert a is not None and self.hc is not None
        out: list = []
        if self.evidence is not None and self.latched.any():
            return out          # a faulty sensor biases every full-output observer
        for b in range(self.M):
            if b == a or not np.isfinite(self.hc[a, b]):
                continue
            if self.guards is not None and not self._guards.allowed(a, b):
                continue
            out.append(b)
        return out

    def _contra(self, k0: int, z: np.ndarray, clear, healthy: np.ndarray):
        """CUSUM rows of the contradiction test over normalised rows ``z`` ``(L, M, m)`` from sample ``k0``.

        Returns ``(state, hit)``: per mode ``b`` the running sum, minimum,
        last zero and guard-near flag of each row, and the rows ``(L,)``
        where some ``b`` exceeds its bound while a guard ``a -> b`` has
        nearly held since the last reset (or there is no automaton).
        """
        a = self.a
        assert a is not None and self.hc is not None and self.cscale is not None
        L = z.shape[0]
        ks = np.arange(k0, k0 + L)
        live = (ks - self.last_reset) >= self.cmargin
        hit = np.zeros(L, dtype=bool)
        state = {}
        for b in self._contra_pairs():
            use = healthy[a] & healthy[b]
            if not use.any():
                continue
            x = self._contra_increments(k0, z, b, use)
            x[~live] = 0.0
            D, mn = _cusum(x, float(self.cD[b]), float(self.cmin[b]))
            S = D - mn
            lz = np.maximum(np.maximum.accumulate(np.where(S <= 0.0, ks, -1)), self.czero[b])
            if self.n_tr:
                nt = self.n_tr
                ns = self._guards.allowed(a, b)
                near = clear[:, nt:2 * nt][:, ns].any(axis=1)
                prev = np.concatenate([[bool(self.cnlast[b])], near[:-1]])
                nr = np.maximum(np.maximum.accumulate(np.where(near & ~prev, ks, -1)),
                                self.cnear[b])
            else:
                near = np.ones(L, dtype=bool)
                nr = np.full(L, max(int(self.cnear[b]), self.last_reset))
            state[b] = (D, mn, lz, nr, near)
            hit |= (S > self.hc[a, b]) & (nr >= 0) & live
        return state, hit

    def _contra_row(self, k: int, rn: np.ndarray, clear, healthy: np.ndarray):
        """:meth:`_contra` of the one row ``rn`` ``(M, m)`` at sample ``k`` (the per-sample decision).

        The same numbers (the increment by :meth:`_contra_increments`, the
        CUSUM step and the run starts in scalars: a sum and a minimum of one
        row); returns ``(state, hit)`` with each state entry a 1-row tuple as
        :meth:`_contra` has it, ``hit`` a bool.
        """
        a = self.a
        assert a is not None and self.hc is not None and self.cscale is not None
        live = (k - self.last_reset) >= self.cmargin
        hit = False
        state = {}
        nt = self.n_tr
        if nt:
            near_row = list(clear[nt:2 * nt])
        z = None
        for b in self._contra_pairs():
            use = healthy[a] & healthy[b]
            if not use.any():
                continue
            if z is None:
                z = rn[None]
            x = float(self._contra_increments(k, z, b, use)[0]) if live else 0.0
            d0, m0 = float(self.cD[b]), float(self.cmin[b])
            D = d0 + x
            mn = D if not m0 <= D else m0          # np.minimum: NaN propagates
            S = D - mn
            lz = max(k if S <= 0.0 else -1, int(self.czero[b]))
            if nt:
                near = any(near_row[n] for n in self._guards.allowed(a, b))
                nr = max(k if (near and not self.cnlast[b]) else -1, int(self.cnear[b]))
            else:
                near = True
                nr = max(int(self.cnear[b]), self.last_reset)
            state[b] = ((D,), (mn,), (lz,), (nr,), (near,))
            hit = hit or (S > self.hc[a, b] and nr >= 0 and live)
        return state, bool(hit)

    def _contra_increments(self, k0: int, z: np.ndarray, b: int, use: np.ndarray) -> np.ndarray:
        """Evidence for ``b`` against the active mode at rows ``z`` ``(L, M, m)`` from sample ``k0``.

        From the full-output observers' innovations when the test has them
        (every output; none before the start margin), else from the
        residual rows ``z`` over the outputs ``use``
        (:func:`diagnosis.contradiction.increments`).
        """
        a = self.a
        assert a is not None and self.cscale is not None
        if self.evidence is None:
            return _increments(z, a, b, use, self.cscale)
        L = z.shape[0]
        if self.ev_incr is not None:
            x = self.ev_incr(a, b, k0, k0 + L)
        else:
            assert self.ev_rows is not None  # set by the driver
            x = _increments(self.ev_rows(k0, k0 + L), a, b, np.ones(self.m, dtype=bool),
                            self.cscale)
        if k0 < self.cstart:
            x[:max(0, min(L, self.cstart - k0))] = 0.0
        return x

    def _contra_keep(self, state: dict, row: int) -> None:
        """Carry the CUSUM state of row ``row`` (:meth:`_contra`)."""
        for b, (D, mn, lz, nr, near) in state.items():
            self.cD[b], self.cmin[b] = D[row], mn[row]
            self.czero[b], self.cnear[b], self.cnlast[b] = lz[row], nr[row], near[row]

    def _contra_reset(self, k: int) -> None:
        self.cD[:] = 0.0
        self.cmin[:] = 0.0
        self.czero[:] = k
        self.cnear[:] = -1
        self.cnlast[:] = False

    def _contra_decide(self, k, t, rn, clear, window, healthy):
        """The contradiction test at sample ``k`` (after the other rules found no switch).

        Switches to the mode ``b`` of largest ``S / bound`` beyond its bound
        when ``b`` explains the sample (every healthy residual within its
        threshold) and no sensor is suspect; dated at the CUSUM's last zero
        or, later, where the guard into ``b`` last started to nearly hold.
        Returns the new observer states or None.
        """
        state, hit = self._contra_row(k, rn, clear, healthy)
        self._contra_keep(state, 0)
        if not hit or self.cnt.any():
            return None
        a = self.a
        assert a is not None and self.hc is not None
        best, score = None, 0.0
        for b, (D, mn, lz, nr, _) in state.items():
            S = float(D[0] - mn[0])
            use = healthy[b]
            with np.errstate(invalid="ignore"):
                explains = bool(np.all(np.abs(rn[b][use]) <= 1.0))
            if S > self.hc[a, b] and nr[0] >= 0 and explains and S / self.hc[a, b] > score:
                best, score = b, S / self.hc[a, b]
        if best is None:
            return None
        b = best
        bank = self.bank
        revert = self.guards is not None and self.prior_edge == (b, a)
        if revert:
            # undoing a switch taken on the automaton's word: veto its guard
            self.veto[self._guards.allowed(b, a)] = True
        self.prior_edge = None
        X = window(k, k)[0][-1].copy()
        X = self._handover(X, b)            # b's observers have run on these data
        # dated at the CUSUM's last zero, or later where the guard into b
        # last started to nearly hold (a grazing crossing is inside that run;
        # the CUSUM's zero wanders early when the modes differ little)
        z0 = int(self.czero[b]) + 1
        if self.evidence is not None:
            # the free-running trackers: after a switch the new mode's
            # tracker sheds its old error as the old mode's builds up, each
            # ~ exp(-t / tau); the expected evidence changes sign (the
            # CUSUM's zero) when they are equal, ln 2 tau after the switch
            z0 = max(z0 - self.ev_lag, self.last_reset)
        onset = float(t[min(max(z0, int(self.cnear[b])), k)])
        ko = min(max(z0, int(self.cnear[b])), k)
        self.switches.append(Switch(float(t[k]), onset, bank.mode_names[a],
                                    bank.mode_names[b], False))
        self._enter(b, k, ko)
        return X

    def _may_switch(self, ks: np.ndarray, healthy: np.ndarray, prior: np.ndarray) -> np.ndarray:
        """Rows ``ks`` where the switch test could accept a switch (a necessary condition).

        The test returns None without a switch during the dwell (fewer than
        ``dwell`` samples since the last reset) and, unless the automaton's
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
        H = self.H
        start = np.maximum(ks - H, self.last_reset)
        ok = (ks - start) >= self.dwell
        assert self.a is not None  # a switch test needs an active mode
        bound = self.switch_test.bound(self.a, gate=True)
        oa = self.bank.index[self.a]
        use = healthy & (oa >= 0)
        if bound < 0:
            return ok
        if not use.any():
            return np.zeros(ks.size, dtype=bool)
        ja = np.flatnonzero(use)
        lo = int(start[0])
        assert self.rows is not None  # set by the offline run before any test
        rr = self.rows(lo, int(ks[-1]) + 1)[:, oa[ja]] / self.T[self.a, ja]
        c = np.concatenate([[0.0], np.cumsum(np.einsum("lj,lj->l", rr, rr))])
        stay = c[ks - lo + 1] - c[start - lo]
        return ok & ((stay > bound - 1e-9 * (1.0 + c[-1])) | prior)

    def _consistent(self, z: np.ndarray, healthy: np.ndarray) -> np.ndarray:
        """Rows where exactly one mode explains every healthy residual (``healthy`` (M, m)) within ``trigger``."""
        kap = self.opts.trigger
        mon = self.bank.monitored
        use = healthy & mon                                            # (M, m)
        with np.errstate(invalid="ignore"):
            explains = np.all((z <= kap) | ~use[None], axis=2) & use.any(axis=1)[None]
        return explains.sum(axis=1) == 1

    # -- per-sample decision ------------------------------------------------
    def decide(self, k: int, t: np.ndarray, rn: np.ndarray, clear, window, zw=None, pf=None):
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
        # fire_rows of the one row, on Python floats (NaN never fires)
        if zw is None:
            fire_l = [[x > 1.0 for x in row] for row in z.tolist()]
        else:
            fire_l = [[x > 1.0 or v > 1.0 for x, v in zip(row, wrow)]
                      for row, wrow in zip(z.tolist(), np.asarray(zw).tolist())]
        raw = self._suspect_row(fire_l)
        if pf is not None:
            self.pmem = self.pmem | np.asarray(pf, dtype=bool)
            raw = [r or bool(x) for r, x in zip(raw, self.pmem.tolist())]
        P = o.persistence
        assert P is not None  # derived in __init__
        cnt = [c + 1 if r else 0 for c, r in zip(self.cnt.tolist(), raw)]
        alarm_l = [c >= P for c in cnt]
        latched = self.latched.tolist()
        nt = self.n_tr
        clear = clear.tolist() if isinstance(clear, np.ndarray) else list(clear)
        new_states = None
        tested = False
        fresh = [j for j in range(self.m) if alarm_l[j] and not latched[j]]
        if fresh and np.isinf(z).any():
            # a missing sample: no switch explains it, it is the sensor's
            gone = (np.isinf(z)[:, :, None] & self.reads).any(axis=(0, 1))
            for j in [j for j in fresh if gone[j]]:
                self.isolated.append((float(t[k]), bank.output_names[j]))
                latched[j] = True
                fresh.remove(j)
        if fresh and self.a is not None:
            # a switch that explains the excursion is no sensor fault: test it
            # before latching (outputs jump between two samples at a switch
            # and no running observer explains them until it is accepted)
            tested = True
            new_states = self._hypothesis(k, t, self._switch_healthy(self.usable()), window, ())
            if new_states is not None:
                for j in fresh:                 # the new mode explains this sample
                    cnt[j], alarm_l[j] = 0, False
                fresh = []
            else:
                # a hypothesis explains the sample but has not won yet, or a
                # guard out of the active mode nearly holds and the sample
                # itself is out of band (a switch may be under way whose
                # restart the test cannot place yet; a windowed mean is
                # restarted at switches and is not such a transient): wait,
                # at most a window (the delay stays within a few tau)
                near = self._leaving_near(clear)
                jump = (self.suspect(self.fire_rows(z[None], None))[0] if near
                        else np.zeros(self.m, dtype=bool))
                for j in list(fresh):
                    if not (self.switch_test.explains or jump[j]):
                        continue
                    if cnt[j] < P + self.H:
                        alarm_l[j] = False
                        fresh.remove(j)
        if len(fresh) > 1 and self.pmem[fresh].any():
            # several sensors at once (GOS: two biases that move the same
            # residuals): the parity test's direction fit says which jumped
            fresh = [j for j in fresh if self.pmem[j]]
        if len(fresh) > 1 and self.a is not None:
            fresh = self._likeliest(fresh, np.array(fire_l, dtype=bool))
        for j in fresh:
            self.isolated.append((float(t[k]), bank.output_names[j]))
            latched[j] = True
        if fresh and self.hc is not None:
            # the evidence so far read the sensor now faulty: start over
            self._contra_reset(k)
        self.cnt = np.array(cnt, dtype=int)
        self.latched = np.array(latched, dtype=bool)
        alarm = np.array(alarm_l, dtype=bool)
        healthy = self.usable()
        if new_states is not None:
            if nt:
                near, exact = clear[nt:2 * nt], clear[2 * nt:]
                self.veto = np.array([v and x for v, x in zip(self.veto.tolist(), near)], bool)
                self.eruns = np.array([e + 1 if x else 0 for e, x in
                                       zip(self.eruns.tolist(), exact)], dtype=int)
                self._count_guards(k, t, clear)
            return alarm, self.estimate(), new_states
        if self.a is None:
            ok = self._consistent(z[None], healthy)[0]
            if ok:
                kap = o.trigger
                use = healthy & bank.monitored
                with np.errstate(invalid="ignore"):
                    b = int(np.flatnonzero(np.all((z <= kap) | ~use, axis=1)
                                           & use.any(axis=1))[0])
                X = window(k, k)[0][-1].copy()
                new_states = self._handover(X, b)
                self.switches.append(Switch(float(t[k]), float(t[k]), None, bank.mode_names[b]))
                self._enter(b, k)
        else:
            al, kap = o.smoothing, o.trigger
            # (non-finite as 0, nan_to_num(posinf=0, neginf=0)'s numbers, on Python floats)
            ra = [x if math.isfinite(x) else 0.0 for x in rn[self.a].tolist()]
            ema = [al * x + (1.0 - al) * e for x, e in zip(ra, self.ema.tolist())]
            hi = [abs(e) > kap for e in ema]
            hrun = [h + 1 if x else 0 for h, x in zip(self.hrun.tolist(), hi)]
            ages, top = self._age_list(), self.H + 1
            ok_a = healthy[self.a].tolist()
            test = any(x and ages[min(h, top)] and u for x, h, u in zip(hi, hrun, ok_a))
            self.ema = np.array(ema)
            self.hrun = np.array(hrun, dtype=int)
            guard_now: dict = {}
            if nt:
                near, exact = clear[nt:2 * nt], clear[2 * nt:]
                veto = [v and x for v, x in zip(self.veto.tolist(), near)]
                eruns = [e + 1 if x else 0 for e, x in zip(self.eruns.tolist(), exact)]
                self.veto = np.array(veto, dtype=bool)
                self.eruns = np.array(eruns, dtype=int)
                fa = [f and not v for f, v in zip(self._from_a().tolist(), veto)]
                if k % GUARD_TEST_EVERY == 0 and any(x and f for x, f in zip(near, fa)):
                    test = True
                # target mode -> the sample where its guard started to hold
                # (the switch is dated there when taken on the guard's word)
                for n in range(nt):
                    if eruns[n] >= GUARD_HOLD and fa[n]:
                        b_ = self._guards.edges[n][1]
                        guard_now[b_] = max(guard_now.get(b_, -1), k - eruns[n] + 1)
                if guard_now:
                    test = True
            if self.P and (k - self.last_reset) % self.P == self.P - 1:
                test = True
            if test and not (tested and not guard_now):
                new_states = self._hypothesis(k, t, self._switch_healthy(healthy), window,
                                              guard_now, gate=True)
            if new_states is None and self.hc is not None:
                new_states = self._contra_decide(k, t, rn, clear, window, healthy)
        if nt:
            self._count_guards(k, t, clear)
        return alarm, self.estimate(), new_states

    def decide_test(self, k: int, t: np.ndarray, clear, window, guard_now: dict):
        """What is left of :meth:`decide` at a row whose rules have been applied
        (by :func:`diagnosis.rewind_kernels.fast_forward` with ``lite_out``):
        the switch test the trigger fired, ``guard_now`` mapping each target
        mode whose guard holds to the sample where it started to (as
        :meth:`decide` builds it). For a row with an active mode, no fresh
        alarm, no missed switch and the contradiction test's CUSUM within its
        bounds (the rules carried it: without a switch, :meth:`decide`'s
        contradiction step would only have carried it too); returns
        ``(estimate, new_states or None)``.
        """
        new_states = self._hypothesis(k, t, self._switch_healthy(self.usable()), window,
                                      guard_now, gate=True)
        if new_states is not None and self.n_tr:
            # the guards' counters of the mode entered (decide's last step;
            # without a switch the rules have counted them already)
            self._count_guards(k, t, clear)
        return self.estimate(), new_states

    def _switch_healthy(self, healthy: np.ndarray) -> np.ndarray:
        """The slots the switch test weighs: ``healthy`` without the outputs whose
        carried CUSUM is beyond its bound (:mod:`diagnosis.carried`): a residual
        a sensor test flags is no evidence of a switch (a sensor bias's jump
        would be read as one, as a faulty sensor's would)."""
        cs = self.carried
        if cs is None:
            return healthy
        # (g is (2, m): the larger of its two rows beyond the bound, as
        # g.max(axis=0) > bound, a NaN in either row not beyond it; in lists:
        # a few outputs, per test, where numpy's calls cost more than the sums)
        g0, g1 = cs.g.tolist()
        bl = cs.test.bound.tolist()
        flagged = [(x > b or y > b) and x == x and y == y for x, y, b in zip(g0, g1, bl)]
        if True not in flagged:
            return healthy
        return healthy & ~np.array(flagged, dtype=bool)[None, :]

    def _leaving_near(self, clear: list) -> bool:
        """A guard out of the active mode nearly holds at this sample (``clear``: :meth:`guard_rows`'s row)."""
        nt = self.n_tr
        if not nt or self.a is None:
            return False
        return any(x and f for x, f in zip(clear[nt:2 * nt], self._from_a().tolist()))

    def _likeliest(self, fresh: list, fire: np.ndarray) -> list:
        """Of several sensors suspect at once, the one whose bias explains the fired slots best.

        Sensors whose biases move the same residuals (under GOS two sensors
        read by the same slots) are told apart by size: a bias of one noise
        sigma on sensor ``f`` moves slot ``j`` of the active mode by
        ``|dc_sensitivity[a, j, f]| sigma_f``; the sensor that moves the
        fired slots most (relative to their thresholds) needs the smallest,
        most plausible bias (the single-fault assumption).
        """
        a = self.a
        dc = np.nan_to_num(np.abs(np.asarray(self.bank.dc_sensitivity, float)[a]))   # (m, m)
        noise = getattr(self.bank, "noise", None)
        sig = np.ones(self.m) if noise is None else np.where(np.asarray(noise) > 0, noise, 1.0)
        fired = fire[a] & self.usable()[a]
        if not fired.any():
            return fresh
        score = [float(np.sum(dc[fired, f] * sig[f] / self.T[a, fired])) for f in fresh]
        best = max(score)
        if best <= 0:
            return fresh
        # the others stay suspect and latch later if the residuals still say so
        return [f for f, s in zip(fresh, score) if s >= 0.5 * best]

    def _count_guards(self, k, t, clear) -> None:
        """Missed-switch counters of the guards leaving the active mode (end of :meth:`decide`)."""
        bank, o, nt = self.bank, self.opts, self.n_tr
        from_a = self._from_a().tolist()
        cl = clear[:nt]
        # (Python bools: zip over a numpy row makes a numpy scalar per item)
        cl = cl.tolist() if isinstance(cl, np.ndarray) else cl
        runs = [r + 1 if (c and f) else 0
                for r, c, f in zip(self.runs.tolist(), cl, from_a)]
        self.runs = np.array(runs, dtype=int)
        for n in range(nt):
            if runs[n] == self.W and from_a[n]:
                src, dst = self._guards.edges[n]
                self.faults.append(DiscreteFault(
                    float(t[k]), "missed-switch",
                    f"guard '{self._guards.texts[n]}' of {bank.mode_names[src]} -> "
                    f"{bank.mode_names[dst]} has held for {o.missed_after:g} s but the "
                    f"residuals still show mode {bank.mode_names[src]} (switch stuck?)"))

    def _age_list(self) -> list:
        if getattr(self, "_ages_l", None) is None:
            ages = excursion_ages(self.H)
            self._ages_l = [a in ages for a in range(self.H + 2)]
        return self._ages_l

    def _enter(self, b: int, k: int, onset: int | None = None) -> None:
        """Make ``b`` the active mode after sample ``k`` (a switch dated at sample ``onset``)."""
        if self.carried is not None and onset is not None:
            self.carried.rewind(onset)
        self.a = b
        self.pmem = np.zeros(self.m, dtype=bool)
        self.hrun[:] = 0
        self.ema[:] = 0.0
        self.runs[:] = 0
        self.last_reset = k + 1
        self._contra_reset(k + 1)

    def _handover(self, X: np.ndarray, b: int) -> np.ndarray:
        """Observer states after entering mode ``b``: every other mode's
        observers restart from ``b``'s (the one place where observers are
        reset; no stale observer carries a switching transient)."""
        # projections between observers of any order and state set (bank.handover)
        return self.bank.handover(X, b)

    def _hypothesis(self, k, t, healthy, window, guard_now=(), gate: bool = False):
        """The switch test at sample ``k`` (:class:`~diagnosis.switch_test.SwitchTest`).

        ``gate``: the trigger fired it (the learnt ``test_bound`` applies,
        :meth:`SwitchTest.bound`), not a fresh alarm.
        Returns the new observer states at ``k`` when a switch is accepted, else None.
        """
        self.switch_test.explains = False
        self.switch_test.gate = gate
        k0 = max(k - self.H, self.last_reset)
        if k - k0 < self.dwell:
            # dwell: half a window of evidence since the last switch, or
            # noise on a few samples could pass for a switch
            return None
        assert self.a is not None   # a switch test needs an active mode
        key = (self.a, healthy.tobytes())
        ja = self._ja_cache.get(key)
        if ja is None:
            # the outputs the test weighs: healthy and observed in the active mode
            use = healthy[self.a] & (self.bank.index[self.a] >= 0)
            ja = self._ja_cache[key] = np.flatnonzero(use)
            ja.flags.writeable = False
        if not ja.size:
            return None
        Xw, ww = window(k0, k)
        if isinstance(guard_now, dict):
            # crossing samples as window offsets
            guard_now = {b: kc - k0 for b, kc in guard_now.items()}
        found = self.switch_test(self.a, ja, Xw, ww, guard_now)
        if found is None:
            return None
        best, X = found
        return self._accept(best, X, k, k0, t, ww)

    def _accept(self, best, X, k, k0, t, ww) -> np.ndarray:
        """Take the switch ``best = (cost, b, s, by_prior)`` with states ``X`` at ``k``."""
        bank, a = self.bank, self.a
        _, b, s, by_prior = best
        revert = self.guards is not None and self.prior_edge == (b, a)
        if revert:
            # undoing our own premature switch: veto, and no discrete fault
            assert a is not None  # a switch leaves a known mode
            self.veto[self._guards.allowed(b, a)] = True
        self.prior_edge = (a, b) if by_prior else None
        X = self._handover(X, b)
        # onset: the refined instant inside the straddled interval (t[s] - delta)
        onset = float(t[k0 + s]) - float(self.switch_test.delta)
        self.switches.append(Switch(float(t[k]), onset, bank.mode_names[a],
                                    bank.mode_names[b], bool(by_prior)))
        if self.guards is not None and not revert:
            self._check_automaton(a, b, k, t, ww)
        self._enter(b, k, k0 + s)
        if by_prior and self.evidence is not None:
            # taken on the automaton's word: the trackers' evidence may undo
            # it without a guard back to ``a`` (the contradiction test)
            self.cnear[a] = k + 1
        return X

    def _check_automaton(self, a, b, k, t, ww):
        names = self.bank.mode_names
        allowed = self.guards.allowed(a, b)
        if not allowed:
            self.faults.append(DiscreteFault(
                float(t[k]), "unexpected-switch",
                f"residuals show a switch {names[a]} -> {names[b]} that the automaton does not have"))
            return
        Y = ww[:, self.p:]
        held = None
        kern = self.switch_test.kernels
        if (compiled.enabled() if kern is None else kern) and not self.reference:
            from . import rewind_kernels

            # the relaxed guards ("near": after the clear rows) as compiled comparisons
            held = rewind_kernels.guards_hold(self, Y, [self.n_tr + n for n in allowed])
        if held is None:
            held = any(self.guards.near[n](Y).any() for n in allowed)
        if not held:
            texts = " or ".join(f"'{self.guards.texts[n]}'" for n in allowed)
            self.faults.append(DiscreteFault(
                float(t[k]), "unexpected-switch",
                f"residuals show a switch {names[a]} -> {names[b]} but its guard {texts} did "
                f"not hold on the measured outputs"))
