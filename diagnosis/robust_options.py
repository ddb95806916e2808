"""Tuning of the robust decision method (:mod:`diagnosis.robust`), light to import.

The method registry and the campaign specs read this class without paying for
scipy.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ["RobustOptions"]


@dataclass
class RobustOptions:
    """Tuning of the robust method; every time is derived from the model when None.

    Attributes
    ----------
    alpha : float
        False-alarm probability per fault-free record (sets the noise factor
        and the CUSUM threshold).
    persistence : int
        Consecutive samples over the bound for an alarm.
    kappa : float
        CUSUM drift, in innovation standard deviations above the mean of
        ``|noise|`` (0.8).
    window : float or None
        Mode-cost window (s); default 3 filter time constants, at least 5 samples.
    settle : float or None
        Detection pause after a switch (s); default 5 filter time constants.
    missed_after : float or None
        A guard holding this long with the residuals staying is a missed
        switch; default 20 filter time constants.
    margin : float
        Bound factor on the first-order uncertainty term (higher-order terms).
    models : mapping of mode to bondgraph.StateSpaceModel, optional
        Symbolic models for the parameter sensitivities, when the method runs
        through :meth:`ObserverBank.run` (the bank keeps numbers only);
        without them only the noise bound applies.
    noise : mapping of output to float, optional
        Sensor noise standard deviations.
    tolerance : float, optional
        Relative tolerance on every base parameter (default: as declared).
    """

    alpha: float = 0.01
    persistence: int = 3
    kappa: float = 0.5
    window: float | None = None
    settle: float | None = None
    missed_after: float | None = None
    margin: float = 1.2
    models: Mapping | None = None
    noise: Mapping | None = None
    tolerance: float | None = None
