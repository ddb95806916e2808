"""Tuning of the rewind method (:mod:`diagnosis.rewind`)."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Options"]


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

