"""Detection thresholds ``T_ij`` (mode ``i``, output ``j``): given or learnt.

Rule for thresholds from fault-free data (:func:`thresholds_from_data`):
``T_ij = factor * max_k |r_ij[k]|`` over the samples outside the masked
transients (``rule="max"``, the default), or ``T_ij = factor * (mean + k_sigma
* std)`` of ``|r_ij|`` (``rule="sigma"``). A floor keeps a noise-free
simulation from producing thresholds of zero.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from bondgraph.errors import HybondError

__all__ = ["ThresholdError", "as_thresholds", "thresholds_from_data"]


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


def thresholds_from_data(residuals: np.ndarray, *, rule: str = "max", factor: float = 1.5,
                         k_sigma: float = 3.0, mask: np.ndarray | None = None,
                         floor: float = 1e-9) -> np.ndarray:
    """Thresholds ``(modes, outputs)`` from fault-free residuals ``(time, modes, outputs)``.

    Parameters
    ----------
    residuals : (N, M, m) array
        Residuals of a fault-free run (NaN for observers that do not exist).
    rule : {"max", "sigma"}
    factor : float
        Safety factor (> 1) on the statistic.
    mask : (N,) bool array, optional
        Samples to use (e.g. False during the transient right after start).
    floor : float
        Minimum threshold.
    """
    R = np.abs(np.asarray(residuals, dtype=float))
    if R.ndim != 3:
        raise ThresholdError(f"residuals must be (time, modes, outputs), got shape {R.shape}")
    if mask is not None:
        R = R[np.asarray(mask, dtype=bool)]
    if R.shape[0] == 0:
        raise ThresholdError("no samples left to learn thresholds from")
    if rule == "max":
        stat = np.nanmax(R, axis=0)
    elif rule == "sigma":
        stat = np.nanmean(R, axis=0) + k_sigma * np.nanstd(R, axis=0)
    else:
        raise ThresholdError(f"rule must be 'max' or 'sigma', got {rule!r}")
    T = np.maximum(factor * np.nan_to_num(stat, nan=0.0), floor)
    return T
