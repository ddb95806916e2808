"""Tuning of the rewind method (:mod:`diagnosis.rewind`), derived from the system.

Every time constant of the method is a multiple of the bank's slowest
observer time constant ``tau = 1 / min |Re p|`` over all observer poles
(``ObserverBank.time_constant``; with default poles it follows from the
modes' eigenvalues and the sample period) and is rounded to whole samples of
the data's period ``dt``. An observer's error decays like ``exp(-t / tau)``:

=================  ===========================  ==================================================
option             default                      why
=================  ===========================  ==================================================
``lookback``       ``3.5 tau``                  the window of the switch search: a state
                                                mismatch has decayed to ``exp(-3.5)`` = 3 % of its
                                                size, so what the window cannot see no longer
                                                matters; 4 to ``MAX_WINDOW`` samples
``dwell``          ``lookback / 2``             evidence needed after a switch before the next
                                                one (noise on a few samples is no switch)
``periodic``       ``7 tau``                    the switch test also runs this often
                                                (``exp(-7)`` < 0.1 %: a mismatch that slow to
                                                show would be noise)
``missed_after``   ``7 tau``                    a guard holding this long without a switch is a
                                                missed switch
``persistence``    ``max(3, ceil(0.2 tau/dt))`` samples of "no mode explains output j" before
                                                an alarm: samples closer than a fraction of
                                                ``tau`` are correlated, so the count covers the
                                                same fraction of ``tau`` at any sample rate
``learn_margin``   ``7 tau``                    threshold learning leaves out this long after the
                                                start (the observers' initial transient)
``window``         ``2 tau``                    the windowed sensor test: moving mean of each
                                                residual over this long (at least 4 samples), so a
                                                bias that the per-sample threshold (noise peaks)
                                                hides shows once the noise is averaged out; the
                                                observers' errors are correlated over ~``tau``
=================  ===========================  ==================================================

With the shortest dwell of the learning run (``derive(..., dwell=...)``,
a fast switching system) ``dwell`` and ``window`` are also kept within half
of it and ``periodic`` within it: a switch test that waits longer than a
mode lasts, or a window longer than a stay, sees nothing.

The other options are dimensionless (fractions of a threshold, cost ratios)
or per sample (``smoothing`` filters white measurement noise, which is white
at any rate). On the paper's system (poles -70 +- 1j, -70; ``tau`` = 1/70 s,
``dt`` = 1 ms) this gives 50 ms, 25 ms, 0.1 s, 0.1 s, 3 samples, 0.1 s.
"""
from __future__ import annotations

import math
from typing import Any
from dataclasses import dataclass, field, fields, replace

from bondgraph.limits import short_repr

__all__ = ["Options", "OptionError", "MAX_WINDOW", "DERIVED", "parse_option"]

#: Longest switch-search window in samples: the test costs ~ window^2 per
#: candidate mode, so a lookback of more samples is shortened (and says so).
MAX_WINDOW = 400
#: Multiples of the slowest observer time constant.
LOOKBACK_TAU = 3.5
SETTLE_TAU = 7.0
PERSISTENCE_TAU = 0.2
#: Options derived from the system when not given.
WINDOW_TAU = 2.0
DERIVED = ("lookback", "dwell", "periodic", "missed_after", "persistence", "learn_margin",
           "window")
#: Fields that are not settable numbers (set by the pipeline).
_INTERNAL = ("derivation", "window_thresholds", "window_settle", "stay_bound", "test_bound",
             "parity", "contradiction", "carried")


class OptionError(ValueError):
    """An option of the wrong name, type or range."""


@dataclass(frozen=True)
class Options:
    """Tuning of the rewind method; None means "derived from the system" (module notes).

    Attributes
    ----------
    persistence : int or None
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
    lookback : float or None
        Rewind window (s) of the switching-time search.
    dwell : float or None
        Least time (s) after a switch before the next one can be accepted.
    gain : float
        Accept a switch whose cost is below ``gain`` times the cost of staying.
    strong_evidence : float
        A decrease of the cost that accepts a switch whatever the ratio (in
        noise, where both costs carry the same noise energy and the ratio
        stays near 1).
    guard_tolerance : float
        Relative tolerance on the guards' constants.
    missed_after : float or None
        Seconds a guard must hold clearly before a missed switch is reported.
    periodic : float or None
        The switch test also runs every ``periodic`` seconds (0: never), so a
        switch whose evidence builds up too slowly to trigger a test (in
        noise) is still found.
    learn_margin : float or None
        Threshold learning (``hybond diagnose`` without thresholds) leaves out
        this many seconds after the start of the record.
    window : float or None
        Length (s) of the moving mean of the windowed sensor test.
    window_thresholds : (M, m) array or None
        Thresholds of the windowed statistic (learnt with the per-sample ones
        from a fault-free run, :func:`diagnosis.pipeline.learn_thresholds`);
        None: no windowed test.
    window_settle : (M,) array or None
        Seconds after a switch into each mode before the windowed test runs
        there: the margin the learning left out after the switches (the
        windowed thresholds know nothing of the observers' transient).
    stay_bound : (M,) array or None
        Per mode, the largest cost of staying (sum of squared normalised
        residuals over a switch-search window) in a fault-free run: a window
        whose cost of staying is no larger is explained by the active mode as
        well as fault-free data ever is, and no switch test runs there
        unless the automaton's guard holds (the switch test's trigger in
        noise). Learnt with the thresholds; None: no such bound.
    test_bound : (M,) array or None
        Per mode, the largest cost of staying over the switch test's own
        window (from the last switch or ``lookback`` back,
        :func:`diagnosis.pipeline.stay_bounds`) in a fault-free run (at least
        ``stay_bound``: it also covers the windows of stays shorter than the
        lookback). A test the trigger fires (the smoothed residual, the
        guards' nearness, the periodic test) runs only above it unless the
        automaton's guard holds: measurement noise alone then fires it
        rarely. The test at a fresh alarm (a switch that would explain it) is
        not gated by it. Learnt with the thresholds; None: no such gate.
    contradiction : (M, M) array or None
        ``[a, b]``: the largest CUSUM of ``sum_j (z_aj^2 - z_bj^2)`` (the
        evidence for mode ``b`` against the active mode ``a``, normalised
        residuals) that fault-free data of mode ``a`` reach, times the
        learning factor; a larger one switches ``a -> b`` on the data's word
        (the estimate the data contradict, :class:`diagnosis.rewind.RewindCore`).
        Learnt with the thresholds; None (given thresholds): no such test.
    carried : CarriedCusum or None
        The learnt sequential test of each output's residual mean carried
        across switches (:mod:`diagnosis.carried`); None: no such test.
    derivation : dict
        After :meth:`derive`: option name -> how its value was obtained.
    """

    persistence: int | None = None
    trigger: float = 0.2
    smoothing: float = 0.5
    evidence: float = 0.1
    lookback: float | None = None
    gain: float = 0.5
    strong_evidence: float = 4.0
    guard_tolerance: float = 0.02
    missed_after: float | None = None
    periodic: float | None = None
    dwell: float | None = None
    learn_margin: float | None = None
    window: float | None = None
    window_thresholds: object = field(default=None, compare=False, repr=False)
    window_settle: object = field(default=None, compare=False, repr=False)
    stay_bound: object = field(default=None, compare=False, repr=False)
    test_bound: object = field(default=None, compare=False, repr=False)
    #: the learnt parity bias test (diagnosis.isolation.ParityTest), or None
    parity: object = field(default=None, compare=False, repr=False)
    contradiction: object = field(default=None, compare=False, repr=False)
    carried: object = field(default=None, compare=False, repr=False)
    derivation: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        for f in fields(self):
            if f.name in _INTERNAL:
                continue
            v = getattr(self, f.name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise OptionError(f"option {f.name} must be a finite number, got {short_repr(v)}")
            if f.name == "persistence" and (int(v) != v or v < 1):
                raise OptionError(f"option persistence must be a whole number of samples >= 1, "
                                  f"got {short_repr(v)}")
            if v < 0 or (v == 0 and f.name not in ("periodic", "evidence", "guard_tolerance",
                                                   "dwell", "learn_margin")):
                raise OptionError(f"option {f.name} must be > 0, got {v!r}")
        if self.smoothing > 1:
            raise OptionError(f"option smoothing must be in (0, 1], got {self.smoothing!r}")

    @classmethod
    def names(cls) -> list[str]:
        """Names of the settable options."""
        return [f.name for f in fields(cls) if f.name not in _INTERNAL]

    def derive(self, tau: float, dt: float, dwell: float | None = None) -> "Options":
        """These options with every None filled from ``tau`` (s) and ``dt`` (s).

        ``tau`` is the slowest observer time constant (``bank.time_constant``);
        without one (no observer has dynamics) ``tau`` is taken as ``dt``.
        ``dwell`` (s, optional): the shortest stay in a mode seen in a
        fault-free run; the search dwell and the window stay within half of
        it, the periodic test within it.
        ``derivation`` says, per option, what was given or how it was derived.
        """
        how = dict(self.derivation)
        tau_s = f"tau = {tau:.4g} s" if tau > 0 else f"tau = dt = {dt:.4g} s (no observer dynamics)"
        tau = tau if tau > 0 else dt
        vals: dict[str, Any] = {}
        for name in DERIVED:
            if getattr(self, name) is not None:
                how.setdefault(name, "given")
        if self.lookback is None:
            lb = LOOKBACK_TAU * tau
            note = f"{LOOKBACK_TAU:g} tau ({tau_s})"
            if lb > MAX_WINDOW * dt:
                lb = MAX_WINDOW * dt
                note += f", shortened to {MAX_WINDOW} samples"
            elif lb < 4 * dt:
                lb = 4 * dt
                note += ", lengthened to 4 samples"
            vals["lookback"], how["lookback"] = lb, note
        lookback = vals.get("lookback", self.lookback)
        assert lookback is not None  # given, or derived just above
        if self.dwell is None:
            vals["dwell"], how["dwell"] = lookback / 2, "lookback / 2"
        for name in ("periodic", "missed_after", "learn_margin"):
            if getattr(self, name) is None:
                vals[name], how[name] = SETTLE_TAU * tau, f"{SETTLE_TAU:g} tau ({tau_s})"
        if self.window is None:
            vals["window"] = max(WINDOW_TAU * tau, 4 * dt)
            how["window"] = f"max({WINDOW_TAU:g} tau, 4 samples) ({tau_s})"
        if dwell is not None and dwell > 0:
            # a fast switching system: nothing may wait longer than a stay
            for name, cap in (("dwell", dwell / 2), ("window", dwell / 2), ("periodic", dwell)):
                if name in vals and vals[name] > cap:
                    vals[name] = max(cap, dt if name != "window" else 4 * dt)
                    how[name] += f", kept within {'half ' if cap < dwell else ''}the shortest " \
                                 f"dwell of the learning run ({dwell:.4g} s)"
        if self.persistence is None:
            vals["persistence"] = max(3, math.ceil(PERSISTENCE_TAU * tau / dt - 1e-9))
            how["persistence"] = f"max(3, ceil({PERSISTENCE_TAU:g} tau / dt)) samples"
        return replace(self, **vals, derivation=how)

    def as_dict(self) -> dict:
        """Option name -> value (None where still to be derived)."""
        return {n: getattr(self, n) for n in self.names()}

    def with_window_thresholds(self, Tw, settle=None) -> "Options":
        """These options with the windowed test's thresholds ``Tw`` (M, m) and
        settling times ``settle`` (M,) (s)."""
        return replace(self, window_thresholds=Tw, window_settle=settle,
                       derivation=dict(self.derivation))

    def with_parity(self, test) -> "Options":
        """These options with a learnt parity bias test (:class:`~diagnosis.isolation.ParityTest`)."""
        return replace(self, parity=test, derivation=dict(self.derivation))

    def with_contradiction(self, bound) -> "Options":
        """These options with the learnt ``(M, M)`` CUSUM bounds of the contradiction test."""
        return replace(self, contradiction=bound, derivation=dict(self.derivation))

    def with_carried(self, test) -> "Options":
        """These options with a learnt carried CUSUM test (:class:`~diagnosis.carried.CarriedCusum`)."""
        return replace(self, carried=test, derivation=dict(self.derivation))

    def with_stay_bound(self, bound) -> "Options":
        """These options with the learnt per-mode bound of the cost of staying."""
        return replace(self, stay_bound=bound, derivation=dict(self.derivation))

    def with_test_bound(self, bound) -> "Options":
        """These options with the learnt per-mode gate of the triggered switch tests."""
        return replace(self, test_bound=bound, derivation=dict(self.derivation))


def parse_option(text: str, names=None) -> tuple[str, float]:
    """``"lookback=2e-6"`` -> ``("lookback", 2e-06)`` (numbers only, no evaluation).

    ``names``: the option names of the method (default :class:`Options`'s).
    """
    if "=" not in text:
        raise OptionError(f"option {short_repr(text)}: expected name=value (e.g. lookback=0.05)")
    name, val = (s.strip() for s in text.split("=", 1))
    known = list(Options.names() if names is None else names)
    if name not in known:
        import difflib

        close = difflib.get_close_matches(name, known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise OptionError(f"unknown option {short_repr(name)}{hint}; options are {', '.join(known)}")
    try:
        v = float(val)
    except ValueError:
        raise OptionError(f"option {name}: {short_repr(val)} is not a number") from None
    if name == "persistence" and v == int(v):
        v = int(v)
    return name, v
