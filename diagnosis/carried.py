"""A sequential test of each output's residual mean, carried across switches.

The rewind method's windowed test (:mod:`diagnosis.rewind`, rule 1) restarts
its moving mean at every switch, as the observers restart there. On a fast
switching system (the buck converter: stays of 140-190 samples, observer
time constant 215 samples) a window plus the settling time after a reset
barely fits in a stay, so a sensor bias is seen, if at all, in a few short
stretches and the persistence count cannot fill up. But a sensor's bias does
not reset at a switch: the observers are handed over with the estimate (the
bias they absorbed goes with it), and the *active* mode's residual keeps its
offset from one stay to the next.

This module tests that offset sequentially over the whole record. Per output
``j`` the increment at sample ``k`` is the active mode ``a``'s residual
normalised by its fault-free mean and standard deviation in that mode
(learnt on the learning run, :func:`learn_carried`)::

    x_k = (r_aj[k] - mu_aj) / s_aj

and a two-sided CUSUM (Page 1954) with reference ``nu_aj``, the windowed
test's threshold ``Tw_aj`` in standard deviations (``Tw_aj / s_aj``)::

    g+_k = max(0, g+_{k-1} + x_k - nu),   g-_k = max(0, g-_{k-1} - x_k - nu)

runs on through switches: ``g`` is the largest sum of ``x - nu`` over any
stretch of samples ending now, so ``g > 0`` holds exactly when the mean of
some recent stretch exceeds ``Tw`` (the windowed test, "the mean of the last
``Nw`` samples exceeds ``Tw``", over stretches of every length, carried
across switches); a fault-free residual whose mean wanders below ``Tw`` (its
false-alarm bound) adds nothing on average. A slot off in the active mode
(no steady-state signature of a bias, as for the windowed test) adds nothing.
The statistic ``max(g+, g-) / h_j`` is read by the rules as the windowed
statistic is (a slot out of band when > 1, in every mode: the carried
sequence is the estimated mode sequence's residual, with no per-mode
counterpart; whether another mode explains the data is what the switch and
contradiction tests ask). An output beyond its bound is left out of the
switch test's costs (:meth:`diagnosis.rewind.RewindCore._switch_healthy`):
a sensor bias's jump is no evidence of a switch.

Where the samples of a switch's onset up to its acceptance were read with the
old mode's residuals, the CUSUM is rewound to its state before the onset
(:meth:`CarriedState.rewind`; up to the last ``history`` samples): a late
switch is no sensor fault. The test is learnt on the method's own
diagnosis of the fault-free learning run
(:func:`diagnosis.pipeline.carried_from_method`): the restart errors at the
switches the method finds make the fault-free residual's mean wander (on
the buck converter, by ~2 mV over a stay against a 4 mV steady signature
of a 5-sigma bias), and the test must know them.

Threshold ``h_j`` (:func:`learn_carried`): the learning run's own CUSUM, per
output and side, ``max(factor * max g, POT bound, one sample at T)``; the POT
bound is the level that the run's excursions (the stretches where ``g > 0``)
exceed with probability ``alpha / (2 m)`` (``alpha`` =
:data:`~diagnosis.thresholds.FALSE_ALARM_RATE` per run, Bonferroni over sides
and outputs), from an exponential law fitted to the excursion peaks above
their 90 % quantile (peaks over threshold: a CUSUM's excursions have an
exponential tail); the last term is what one sample at the per-sample
threshold adds, ``T_aj / s_aj - nu_aj``. The fault-free residual of a
switched system is not white (restart transients, the straddled switching
instants): its tail is measured, not assumed. The test runs only with
measurement noise (without it the run repeats itself and the windowed
test's maximum rule holds).

References
----------
E. S. Page, "Continuous inspection schemes", Biometrika 41, 1954.
M. Basseville, I. Nikiforov, *Detection of Abrupt Changes*, Prentice Hall
1993, ch. 2 (CUSUM), 5.2 (ARL).
S. Coles, *An Introduction to Statistical Modeling of Extreme Values*,
Springer 2001, ch. 4 (threshold exceedances).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contradiction import cusum

__all__ = ["CarriedCusum", "CarriedState", "learn_carried", "cusum_rows", "tail_bound",
           "steady_slots", "fold_carried", "POT_QUANTILE"]
#: Excursion peaks above this quantile are fitted (peaks over threshold).
POT_QUANTILE = 0.9
#: Fewest fitted peaks for the tail fit; fewer and the bound is the maximum rule's.
MIN_PEAKS = 10


@dataclass
class CarriedCusum:
    """The learnt carried CUSUM test.

    Attributes
    ----------
    mean, scale : (M, m) arrays
        Fault-free mean and standard deviation of residual slot ``(i, j)``
        while mode ``i`` is active (output units).
    on : (M, m) bool array
        Slots that feed the statistic (the others add nothing while their
        mode is active).
    bound : (m,) array
        Threshold ``h_j`` of output ``j`` (inf: no test).
    nu : (M, m) array
        Reference per slot (sd; 0 where the slot is off: the sums hold).
    start : int
        Samples after the start of a record before the test runs (the
        learning's start margin).
    """

    mean: np.ndarray
    scale: np.ndarray
    on: np.ndarray
    bound: np.ndarray
    nu: np.ndarray
    start: int = 0

    def increments(self, ra: np.ndarray, a: int | None) -> tuple[np.ndarray, np.ndarray]:
        """Normalised rows ``x`` ``(L, m)`` of the active mode ``a``'s residual rows
        ``ra`` ``(L, m)`` and their reference ``(m,)`` (0 and 0 where off: the sums hold)."""
        if a is None or a < 0:
            return np.zeros(ra.shape), np.zeros(ra.shape[1])
        x = (ra - self.mean[a][None]) / self.scale[a][None]
        x[:, ~self.on[a]] = 0.0
        return np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0), self.nu[a]


def steady_slots(bank, dc_min: float) -> np.ndarray:
    """``(M, m)`` monitored residual slots that keep a steady-state signature
    (``|dc_sensitivity| >= dc_min``) of some sensor bias they read: an
    observer that absorbs its sensor's bias shows nothing but model mismatch
    in its mean (the windowed test's rule, :data:`diagnosis.rewind.WINDOW_DC_MIN`)."""
    reads = np.asarray(bank.reads, dtype=bool) & bank.monitored[:, :, None]
    dc = np.nan_to_num(np.abs(np.asarray(bank.dc_sensitivity, float)) * reads)
    return (dc.max(axis=2) >= dc_min) & bank.monitored


def cusum_rows(x: np.ndarray, g0: np.ndarray, nu) -> np.ndarray:
    """Two-sided CUSUM rows ``(L, 2, m)`` of increments ``x`` ``(L, m)`` from state ``g0`` ``(2, m)``
    with reference ``nu`` (broadcast to ``x``).

    ``g_k = C_k - min(-g_0, min_{j <= k} C_j)`` with ``C`` the cumulative sum
    of the side's increments (``x - nu``, ``-x - nu``): the recursion
    ``g_k = max(0, g_{k-1} + d_k)`` in closed form, vectorised.
    """
    L, m = x.shape
    out = np.empty((L, 2, m))
    for side, d in enumerate((x - nu, -x - nu)):
        C, mn = cusum(d, 0.0, -g0[side])
        out[:, side] = C - mn
    return out


class CarriedState:
    """The CUSUM's state through a run: committed rows and their recent history."""

    def __init__(self, test: CarriedCusum, history: int):
        self.test = test
        m = test.bound.shape[0]
        self.g = np.zeros((2, m))
        self.n = max(1, int(history))
        self.ring = np.zeros((self.n, 2, m))
        self.last = -1                      # last committed sample
        self.first = 0                      # oldest sample whose state the ring holds

    def rows(self, ra: np.ndarray, a: int | None, k0: int) -> np.ndarray:
        """CUSUM rows ``(L, 2, m)`` of samples ``k0 ..`` from the committed state
        (``ra``: the active mode's residual rows; nothing before ``test.start``)."""
        x, nu = self.test.increments(ra, a)
        nu = np.broadcast_to(nu[None], x.shape).copy()
        if k0 < self.test.start:
            n0 = max(0, min(x.shape[0], self.test.start - k0))
            x[:n0] = 0.0
            nu[:n0] = 0.0
        return cusum_rows(x, self.g, nu)

    def ratio(self, G: np.ndarray) -> np.ndarray:
        """``max(g+, g-) / h`` ``(L, m)`` of CUSUM rows ``G``."""
        return G.max(axis=1) / self.test.bound[None]

    def commit(self, k0: int, G: np.ndarray) -> None:
        """Take rows ``G`` of samples ``k0 .. k0 + L - 1`` as consumed.

        Samples skipped since the last committed one (rewound at a switch:
        they added nothing) hold the state they were skipped with.
        """
        L = G.shape[0]
        if L == 0:
            return
        if self.last >= 0 and k0 > self.last + 1:
            g0 = max(self.last + 1, k0 - self.n)
            _ring_put(self.ring, g0, k0 - g0, self.g)
        self.g = G[-1].copy()
        tail = min(L, self.n)
        _ring_put(self.ring, k0 + L - tail, tail, G[L - tail:])
        self.last = k0 + L - 1
        self.first = max(self.first, self.last - self.n + 1)

    def rewind(self, s: int) -> None:
        """The state before sample ``s`` (a switch dated there: the rows since were
        read in the old mode), or the oldest one kept."""
        k = min(s - 1, self.last)
        if k == self.last:
            return
        if k < 0 and self.first == 0:
            self.g = np.zeros_like(self.g)          # before the record's start
        else:
            k = max(k, self.first)                  # else the oldest state kept
            self.g = self.ring[k % self.n].copy()
        self.last = k


def _ring_put(ring: np.ndarray, k0: int, count: int, rows) -> None:
    """``ring[(k0 + i) % n] = rows[i]`` for ``i < count <= n`` (``rows`` one row or
    ``count`` rows), as at most two slices: the per-decision commit is a few rows,
    where an index array costs more than the copy."""
    n = ring.shape[0]
    p = k0 % n
    first = min(count, n - p)
    one = rows.ndim < ring.ndim
    ring[p:p + first] = rows if one else rows[:first]
    if first < count:
        ring[:count - first] = rows if one else rows[first:]


def fold_carried(zw, cz: np.ndarray, monitored: np.ndarray) -> np.ndarray:
    """The windowed statistic ``zw`` ``(L, M, m)`` (or None) with the carried
    CUSUM's ``cz`` ``(L, m)`` (:mod:`diagnosis.carried`) folded in: slot
    ``(i, j)`` out of band when either is above 1, in every mode ``i`` (the
    carried statistic is the estimated mode sequence's, no mode's own)."""
    c = np.broadcast_to(cz[:, None, :], (cz.shape[0],) + monitored.shape)
    out = c.copy() if zw is None else np.fmax(zw, c)
    out[:, ~monitored] = np.nan
    return out


def tail_bound(g: np.ndarray, p: float) -> float:
    """Level that one run's CUSUM ``g`` ``(N,)`` exceeds with probability about ``p``.

    Excursions are the maximal stretches where ``g > 0``; their peaks above
    the :data:`POT_QUANTILE` quantile ``u`` are fitted by an exponential law
    of mean ``beta`` (peaks over threshold); with ``n_u`` such peaks per run
    the bound is ``u + beta ln(n_u / p)``. NaN with fewer than
    :data:`MIN_PEAKS` fitted peaks.
    """
    g = np.asarray(g, float)
    pos = np.concatenate([[False], g > 0, [False]])
    edges = np.flatnonzero(pos[1:] != pos[:-1])
    if edges.size < 2:
        return float("nan")
    peaks = np.maximum.reduceat(np.where(g > 0, g, 0.0), edges[::2])[:edges.size // 2]
    u = float(np.quantile(peaks, POT_QUANTILE))
    top = peaks[peaks > u]
    if top.size < MIN_PEAKS:
        return float("nan")
    beta = float(np.mean(top - u))
    return u + beta * float(np.log(top.size / p))


def learn_carried(R: np.ndarray, modes: np.ndarray, valid: np.ndarray, shift: np.ndarray, *,
                  thresholds: np.ndarray | None = None, factor: float = 1.5,
                  rate: float | None = None, start: int = 0,
                  floor: np.ndarray | None = None) -> CarriedCusum | None:
    """The carried CUSUM test from a fault-free run, as the method reads it.

    Parameters
    ----------
    R : (N, M, m) array
        Residuals of the run, as the method produced them (the rewind
        method's own record on fault-free data: its restarts where it found
        the switches).
    modes : (N,) int array
        Active mode index per sample as the method decided it (-1: none).
    valid : (N,) bool array
        Samples the CUSUM reads (after the start margin; not the samples
        from a switch's onset to its acceptance, which it rewinds).
    shift : (M, m) array
        The mean shift each slot's CUSUM is designed for (output units; the
        windowed test's thresholds); inf or NaN: the slot feeds nothing.
    thresholds : (M, m) array, optional
        The per-sample thresholds: ``h_j`` is at least what one sample at
        its threshold adds (``T_ij / s_ij - nu_ij``): no single sample the
        per-sample test lets pass crosses it.
    factor : float
        Safety factor on the run's largest CUSUM.
    rate : float, optional
        False-alarm probability per run (default
        :data:`diagnosis.thresholds.FALSE_ALARM_RATE`), split over the two
        sides and the outputs.
    start : int
        :attr:`CarriedCusum.start`.
    floor : (m,) array, optional
        Least standard deviation per output.

    Returns None when no slot is on or no sample is valid.

    Notes
    -----
    Reference ``nu_ij = shift_ij / s_ij``, the windowed test's threshold in
    standard deviations: ``g`` is the largest sum of ``x - nu`` over any
    stretch of samples ending now, so it is the windowed test ("the mean of
    the last ``Nw`` samples exceeds ``Tw``": that sum over ``Nw`` samples is
    positive) over windows of every length, carried across switches. A
    fault-free residual whose mean wanders below ``Tw`` (the windowed test's
    false-alarm bound) adds nothing on average. Threshold: module notes.
    """
    from .thresholds import FALSE_ALARM_RATE

    rate = FALSE_ALARM_RATE if rate is None else float(rate)
    R = np.asarray(R, float)
    N, M, m = R.shape
    modes = np.asarray(modes, int)
    valid = np.asarray(valid, bool) & (modes >= 0)
    shift = np.asarray(shift, float).reshape(M, m)
    on = np.isfinite(shift) & (shift > 0)
    mean, scale = np.zeros((M, m)), np.ones((M, m))
    ra = np.full((N, m), np.nan)
    ra[valid] = R[np.flatnonzero(valid), modes[valid]]
    fl = np.zeros(m) if floor is None else np.asarray(floor, float)
    for i in range(M):
        sel = valid & (modes == i)
        if sel.sum() < 2:
            on[i] = False
            continue
        with np.errstate(invalid="ignore"):
            mu, sd = np.nanmean(ra[sel], axis=0), np.nanstd(ra[sel], axis=0)
        ok = np.isfinite(mu) & np.isfinite(sd)
        mean[i] = np.where(ok, mu, 0.0)
        scale[i] = np.where(ok & (sd > fl), sd, np.maximum(fl, 1e-300))
        on[i] &= ok & (sd > 0)
    if not on.any() or not valid.any():
        return None
    nu = np.where(on, np.nan_to_num(shift, posinf=0.0) / scale, 0.0)
    test = CarriedCusum(mean, scale, on, np.full(m, np.inf), nu, int(start))
    x, ref = np.zeros((N, m)), np.zeros((N, m))
    for i in range(M):
        sel = valid & (modes == i)
        if sel.any():
            x[sel], ref[sel] = test.increments(ra[sel], i)
    G = cusum_rows(x[valid], np.zeros((2, m)), ref[valid])
    bound = np.full(m, np.inf)
    for j in range(m):
        if not on[:, j].any():
            continue
        h = 0.0
        for side in range(2):
            g = G[:, side, j]
            tb = tail_bound(g, rate / (2 * m))
            h = max(h, factor * float(g.max(initial=0.0)), 0.0 if np.isnan(tb) else tb)
        if thresholds is not None:
            one = np.asarray(thresholds, float).reshape(M, m)[:, j] / scale[:, j] - nu[:, j]
            h = max(h, float(np.max(np.where(on[:, j], one, 0.0))))
        bound[j] = h if h > 0 else np.inf
    test.bound = bound
    return test
