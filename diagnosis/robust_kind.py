"""A sensor fault's kind, bias or gain, judged over the whole record, in the robust
method.

The isolation's fit (:func:`diagnosis.robust_isolate.isolate`) reads a sensor's
fault on one mode's window, which ends at the next estimated switch, and reports
the longest window's kind that explains it. On a reading that stays near one level
over that window (a tank's level between two valve switches, a level near zero
under a large bias, a converter's current within its hysteresis band) a bias ``b``
and a gain ``g`` are nearly one regressor (``g x`` with ``x`` nearly constant is
``b = g xbar``), and the window may hold the wrong one: the two tanks' level biases
of 0.26-2.7 m were reported as gains of -35 to +23 (their equivalent biases 1-14 %
off), the buck's output-voltage gain of +110 % as a bias of 5.7 V. The record is
not so ambiguous: from the onset to its end the level moves (the valve's cycles),
and the wrong kind's corrected reading leaves innovations the right one does not.

:func:`record_kind` acts only when the window's estimate leaves the record after
its onset unexplained at the noise level: its cost (the filters on the corrected
reading along the modes the diagnosis tracked, handed over at each switch, each
sample scored as the tracker scores it, :func:`~diagnosis.robust_accommodate.reading_cost`)
above one per output sample by the false-alarm level. Then each other kind the
sensor's hypotheses hold (bias, drift, gain) is fitted over the record from the
onset, from the window's size converted to it (the same mean level removed after
the onset: ``(1 + g) xbar = xbar + b``, ``b = r tbar``, ``xbar`` the true signal's
mean, ``tbar`` the mean time since the onset), on a multiplicative grid of factors
``2^k``, ``k = -3..3`` (of the factor ``1 + g`` for a gain, which keeps its sign),
refined by bounded Brent. The best of them (the simplest of those within the level
below of the best: a bias before a drift before a gain, the isolation's rule)
replaces the window's estimate when its
log-likelihood ratio over the record exceeds ``log(N / alpha)`` (the level of
:func:`~diagnosis.robust_accommodate.rival_input`) against both the window's
estimate and the window's kind refitted over the record, and its corrected reading
is consistent (the accommodation's test,
:func:`~diagnosis.robust_accommodate.consistent_reading`). Its std is the record
cost's curvature's (``2 / C''``: twice a negative log-likelihood, noise only); its
bound how far the window's estimate, converted to the new kind, lies from it.

Where the window's estimate explains the record, its kind and size stand: the
record's cost carries the slow offset the tolerances leave, which the window's
baseline removes (on the paper, whose window estimates cost the record 0.34-0.42
per output sample, sensor biases refitted over the record were 2-19 % off, three
read as gains). Nor is the size refitted when the kind stands.

Limits: the modes are those tracked on the window's estimate (the record fit does
not track them again); the fault is taken to persist from the onset to the end of
the record (an intermittent one that ends is fitted as its average); only for
models whose modes share one state vector (the record's likelihood is that of one
filter handed over at the switches; on the drivetrain, whose engaged clutch merges
the inertias, each mode's filter runs free and its transients after a switch, not
the kinds, decide: a speed bias of -306 rad/s fitted as a gain of -1).

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import math

import numpy as np

from .robust_accommodate import consistent_reading, reading_cost

__all__ = ["record_kind"]

# the isolation's order of simplicity (robust_isolate.isolate's kind rule)
_KINDS = ("bias", "drift", "gain")


def _start(kind, e, t, y, j, k1):
    """Estimate ``e``'s size converted to ``kind`` over the record from sample ``k1``
    (the same mean level removed from output ``j``'s reading), or None."""
    d = float(e["size"])
    tbar = float(np.mean(t[k1:] - t[k1]))
    ybar = float(np.mean(y[k1:, j]))
    # the mean fault the estimate removes from the reading after the onset, and the
    # true signal's mean under it
    if e["kind"] == "bias":
        level = d
    elif e["kind"] == "drift":
        level = d * tbar
    else:
        if 1.0 + d == 0.0:
            return None
        level = ybar * d / (1.0 + d)
    xbar = ybar - level
    if kind == "bias":
        s = level
    elif kind == "drift":
        s = level / tbar if tbar > 0.0 else math.nan
    else:
        s = level / xbar if xbar != 0.0 else math.nan
    return s if math.isfinite(s) and s != 0.0 else None


def record_kind(dg, t, u, y, missing, dt, est, e, x0, mode0, settle):
    """Sensor estimate ``e`` fitted again over the record from its onset, in each kind
    its hypotheses hold (see the module docstring): a new estimate (a copy of ``e``
    with ``kind``, ``size``, ``std`` from the record and the window's kept as
    ``window_kind``, ``window_size``, ``window_std``, ``window_uncertainty_bound``,
    ``source: "record fit"``), or None when the window's estimate stands.

    ``est`` (N,) the modes the diagnosis tracked (indices, <0: none), along which
    the record is scored; ``x0`` the plant's known initial state, if any; ``mode0``
    the known initial mode and ``settle`` the detector's settling (samples), for the
    consistency test's tracking.
    """
    from scipy.optimize import minimize_scalar

    if len({tuple(getattr(b.f, "states", ()) or ()) for b in dg._banks(dt)}) != 1:
        # the record's likelihood under the modes is that of one filter handed over at
        # the switches; where the modes do not share one state vector each mode's
        # filter runs free, and its transients after a switch would decide
        return None
    if not e or e.get("kind") not in _KINDS or "source" in e \
            or not str(e.get("candidate", "")).startswith("sensor:") \
            or not math.isfinite(float(e.get("size", math.nan))):
        return None
    lab = e["candidate"]
    name = lab.split(":", 1)[1]
    j = dg.output_names.index(name)
    N = t.size
    k1 = int(np.searchsorted(t, e["onset"]))
    if N - k1 < 3:
        return None

    def cost_of(kind, s):
        got = reading_cost(dg, t, u, y, missing, dt, j,
                           {"onset": e["onset"], "kind": kind, "size": s}, est, k1, x0,
                           handover=True)
        return math.inf if got is None else float(got.sum())

    from scipy.special import ndtri

    ce = cost_of(e["kind"], float(e["size"]))
    # only where the window's estimate leaves the record after the onset unexplained
    # at the noise level (one per output sample, by the false-alarm level): where it
    # explains it, its kind is the window's likelihood ratio's and its size the
    # window's (the record's cost carries the tolerances' slow offset that the
    # window's baseline removes: the paper's sensor biases, whose window estimates
    # cost the record 0.34-0.42 per output sample, refitted there 2-19 % off and
    # three of them as gains)
    nm = float((N - k1) * y.shape[1])
    if not ce > nm + float(-ndtri(dg.options.alpha)) * math.sqrt(2.0 * nm):
        return None
    def fit(kind, s0):
        """``(size, cost, cost function, start)`` of ``kind`` over the record, or None."""
        memo: dict = {}

        def cost(s):
            if s not in memo:
                memo[s] = cost_of(kind, s)
            return memo[s]

        # multiplicative in the size, and for a gain in its factor 1 + g (the reading's
        # sign kept: a factor through 0 would be a reading of nothing)
        if kind == "gain":
            if 1.0 + s0 == 0.0:
                return None
            grid = sorted((1.0 + s0) * 2.0 ** k - 1.0 for k in range(-3, 4))
        else:
            grid = sorted(s0 * 2.0 ** k for k in range(-3, 4))
        i = int(np.argmin([cost(s) for s in grid]))
        lo, hi = grid[max(0, i - 1)], grid[min(len(grid) - 1, i + 1)]
        scale = max(abs(grid[i]), abs(1.0 + grid[i]) if kind == "gain" else 0.0)
        minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-4 * scale, "maxiter": 15})
        s = min(memo, key=lambda s_: memo[s_])
        return (s, memo[s], cost, s0) if math.isfinite(memo[s]) else None

    # every other kind the sensor's hypotheses hold (a bias and a gain are the pair a
    # steady reading confuses; a drift read as a gain too, tanks runs 665 and 946)
    others = [k for k in _KINDS if k != e["kind"]]
    fits = {}
    for kind in others:
        s0 = _start(kind, e, t, y, j, k1) if (lab, kind, name) in dg.hyp else None
        got = None if s0 is None else fit(kind, s0)
        if got is not None:
            fits[kind] = got
    if not fits:
        return None
    level = math.log(max(N, 2) / dg.options.alpha)
    cbest = min(f_[1] for f_ in fits.values())
    if not 0.5 * (ce - cbest) > level:
        return None
    # ... and against the window's kind refitted over the record (a size alone that
    # the record moves is not the window's kind rejected)
    own = fit(e["kind"], float(e["size"]))
    if own is not None and not 0.5 * (own[1] - cbest) > level:
        return None
    near = [k for k in _KINDS if k in fits and 0.5 * (fits[k][1] - cbest) <= level]
    kind = near[0]
    s, c, cost, s0 = fits[kind]
    if s == 0.0:
        # a gain's grid holds 0 when 1 + s0 is a power of two: a size of nothing is
        # the fault-free reading, no fault of this kind (and no curvature step)
        return None
    h = 1e-3 * abs(s)
    curv = (cost(s + h) - 2.0 * c + cost(s - h)) / (h * h)
    std = math.sqrt(2.0 / curv) if curv > 0.0 else math.nan
    out = {k: v for k, v in e.items() if k not in ("equivalent_bias", "reading_share")}
    out.update(kind=kind, size=s)
    # ... and its corrected reading consistent (the accommodation's test): where no
    # kind explains the record along the modes (a gain that puts the level below
    # zero, misleading the valve's guard), the fits compare misfits, not kinds
    if consistent_reading(dg, t, u, y, missing, x0, mode0, dt, j, out, settle) is None:
        return None
    # the std is the noise's alone (the tolerances enter the record's cost only through
    # its weights); the bound is how far the window's estimate, converted to this kind,
    # lies from the record's: the tolerances' and the window's share between them
    # (the window's own fit kept where an accommodation's re-fit already replaced it)
    for k_, v in (("window_kind", e["kind"]), ("window_size", e["size"]),
                  ("window_std", e["std"]), ("window_uncertainty_bound", e["uncertainty_bound"])):
        out.setdefault(k_, v)
    out.update(kind=kind, size=float(s), std=std, uncertainty_bound=abs(float(s) - s0),
               unit="relative change" if kind == "gain" else "signal units",
               source="record fit")
    if kind == "gain" and 1.0 + s != 0.0:
        share = s / (1.0 + s)
        out.update(equivalent_bias=share * float(np.mean(y[k1:, j])), reading_share=share)
    return out
