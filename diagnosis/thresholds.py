"""Detection thresholds ``T_ij`` (mode ``i``, output ``j``): given or learnt.

Rule for thresholds from fault-free data (:func:`thresholds_from_data`):
``T_ij = factor * max_k |r_ij[k]|`` over the samples outside the masked
transients (``rule="max"``, the default), or ``T_ij = factor * (mean + k_sigma
* std)`` of ``|r_ij|`` (``rule="sigma"``), or, for a statistic that noise
makes Gaussian (a moving mean of residuals), the larger of ``factor * max``
and a false-alarm-rate bound of the signed statistic's fitted normal law
(``rule="rate"``, :func:`rate_bound`). A floor keeps a noise-free
simulation from producing thresholds of zero.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from bondgraph.errors import HybondError

__all__ = ["ThresholdError", "as_thresholds", "thresholds_from_data", "rate_bound",
           "FALSE_ALARM_RATE"]

#: Default probability that a fault-free run of the learning run's length
#: raises an alarm of a statistic thresholded by ``rule="rate"``.
FALSE_ALARM_RATE = 0.01


class ThresholdError(HybondError):
    """Thresholds of the wrong shape, sign or keys."""


def as_thresholds(value, mode_names: Sequence[str], output_names: Sequence[str]) -> np.ndarray:
    """A ``(modes, outputs)`` float array from a scalar, an array, per-output
    list or a mapping ``{(mode, output): T}`` / ``{mode: {output: T}}``.

    Outputs and modes may be given by name or 0-based index.
    """
    M, m = len(mode_names), len(output_names)
    if isinstance(value, Mapping):
        T = np.full((M, m), np.nan)
        # {output: T} applies to every mode; {mode: {output: T}} or
        # {(mode, output): T} entries override it
        for key, v in value.items():
            if not isinstance(v, Mapping) and not isinstance(key, tuple):
                T[:, _index(key, output_names, "output")] = v
        for key, v in value.items():
            if not isinstance(v, Mapping) and not isinstance(key, tuple):
                continue
            if isinstance(v, Mapping):
                for oj, vv in v.items():
                    T[_index(key, mode_names, "mode"), _index(oj, output_names, "output")] = vv
            else:
                if not (isinstance(key, tuple) and len(key) == 2):
                    raise ThresholdError(f"threshold key {key!r} must be (mode, output)")
                T[_index(key[0], mode_names, "mode"), _index(key[1], output_names, "output")] = v
        missing = [(mode_names[i], output_names[j]) for i, j in zip(*np.nonzero(np.isnan(T)))]
        if missing:
            raise ThresholdError(f"no threshold for {', '.join(f'{a}/{b}' for a, b in missing)}")
    else:
        T = np.asarray(value, dtype=float)
        if T.ndim == 0:
            T = np.full((M, m), float(T))
        elif T.shape == (m,):
            T = np.tile(T, (M, 1))
        if T.shape != (M, m):
            raise ThresholdError(f"thresholds must have shape ({M}, {m}) (modes x outputs), "
                                 f"got {T.shape}")
    if not np.all(np.isfinite(T)) or np.any(T <= 0):
        raise ThresholdError(f"thresholds must be positive finite numbers, got {T.tolist()}")
    return T


def _index(key, names: Sequence[str], what: str) -> int:
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        if 0 <= key < len(names):
            return int(key)
    elif key in names:
        return list(names).index(key)
    raise ThresholdError(f"unknown {what} {key!r}; {what}s are {', '.join(names)}")


def rate_bound(x: np.ndarray, tests: float, rate: float = FALSE_ALARM_RATE) -> np.ndarray:
    """``|mean| + z std`` per column of the signed samples ``x`` ``(N, ...)`` (NaN ignored).

    ``z`` is the standard normal quantile of ``1 - rate / (2 tests)``: with
    ``x`` normal, a run that compares ``tests`` values (samples x slots)
    with this bound exceeds it somewhere with probability at most ``rate``
    (Bonferroni: no independence assumed, so correlated samples, as a
    moving mean's, only make it conservative).

    Notes
    -----
    A maximum over one learning run estimates a tail from the few
    independent values the run holds (a moving mean over a window as long
    as a stay holds about one per stay): the next run exceeds ``1.5 x`` that
    maximum often. The mean and standard deviation are estimated from every
    sample instead, and the tail is the normal law's.
    """
    from scipy.stats import norm

    x = np.asarray(x, dtype=float)
    z = float(norm.isf(float(rate) / (2.0 * max(float(tests), 1.0))))
    with np.errstate(invalid="ignore"):
        return np.abs(np.nanmean(x, axis=0)) + z * np.nanstd(x, axis=0)


def thresholds_from_data(residuals: np.ndarray, *, rule: str = "max", factor: float = 1.5,
                         k_sigma: float = 3.0, mask: np.ndarray | None = None,
                         floor: float = 1e-9, tests: float | None = None,
                         rate: float = FALSE_ALARM_RATE) -> np.ndarray:
    """Thresholds ``(modes, outputs)`` from fault-free residuals ``(time, modes, outputs)``.

    Parameters
    ----------
    residuals : (N, M, m) array
        Residuals of a fault-free run (NaN for observers that do not exist).
    rule : {"max", "sigma", "rate"}
        ``"rate"``: ``max(factor * max |r|, rate_bound(r, tests, rate))``
        on the *signed* residuals (:func:`rate_bound`): at least the
        maximum rule, higher where noise makes the run's maximum a poor
        estimate of the tail.
    factor : float
        Safety factor (> 1) on the statistic.
    mask : (N,) bool array, optional
        Samples to use (e.g. False during the transient right after start).
    floor : float
        Minimum threshold.
    tests : float, optional
        ``rule="rate"``: values a run compares with the thresholds (default:
        the samples used x the outputs).
    rate : float
        ``rule="rate"``: false-alarm probability per run.
    """
    S = np.asarray(residuals, dtype=float)
    if S.ndim != 3:
        raise ThresholdError(f"residuals must be (time, modes, outputs), got shape {S.shape}")
    if mask is not None:
        S = S[np.asarray(mask, dtype=bool)]
    R = np.abs(S)
    if R.shape[0] == 0:
        raise ThresholdError("no samples left to learn thresholds from")
    if rule == "max":
        stat = np.nanmax(R, axis=0)
    elif rule == "sigma":
        stat = np.nanmean(R, axis=0) + k_sigma * np.nanstd(R, axis=0)
    elif rule == "rate":
        if not 0.0 < rate < 1.0:
            raise ThresholdError(f"rate must be in (0, 1), got {rate!r}")
        n = R.shape[0] * R.shape[2] if tests is None else tests
        bound = np.nan_to_num(rate_bound(S, n, rate), nan=0.0)
        stat = np.maximum(np.nanmax(R, axis=0), bound / factor)
    else:
        raise ThresholdError(f"rule must be 'max', 'sigma' or 'rate', got {rule!r}")
    T = np.maximum(factor * np.nan_to_num(stat, nan=0.0), floor)
    return T
