"""Observer schemes: which outputs each observer of a mode reads, and how it is built.

* ``"dos"`` (dedicated observer scheme, the reference paper's): observer
  ``O_ij`` reads the single output ``y_j``; its residual is the innovation
  ``r_ij = y_j - C_j xhat - D_j u``. A bias on sensor ``j`` enters only the
  residuals ``r_ij`` (every mode ``i``).
* ``"gos"`` (generalized observer scheme): ``O_ij`` reads every output but
  ``y_j``; its residual is the weighted sum of its innovations on the
  outputs it reads, ``r_ij = sum_{k != j} w_k (y_k - C_k xhat - D_k u)``
  (``w_k = 1 / sigma_k`` with measurement noise levels, else 1). A bias on
  sensor ``f`` enters every ``r_ij`` with ``j != f``, and not ``r_if``.
* ``"auto"``: per mode, the first of DOS, GOS whose steady-state signature
  isolates every single sensor bias there (see :func:`isolates`).

Every observer runs on the observable part of its mode's state seen from the
outputs it reads (:mod:`diagnosis.reduction`), so a residual exists for every
``(mode, output)`` pair whose outputs some state or input reaches.

References
----------
P. M. Frank, "Fault diagnosis in dynamic systems using analytical and
knowledge-based redundancy", Automatica 26(3), 1990 (DOS, GOS). R. N. Clark,
"Instrument fault detection", IEEE TAES 14(3), 1978 (DOS).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .observers import default_poles, output_gain, select_poles
from .reduction import ObservablePart, observable_part

__all__ = ["SCHEMES", "Observer", "build_observer", "reads_of", "reached", "isolates"]

SCHEMES = ("dos", "gos", "auto")


@dataclass
class Observer:
    """One observer of mode ``mode`` reading outputs ``reads``, in its own coordinates ``z``.

    ``z = part.W x`` (``x`` the mode's state); ``z' = F z + G w`` with ``w =
    [u; y]`` (all inputs, all outputs); residual ``r = h . z + jv . w``.

    Attributes
    ----------
    algorithm : {"place", "acker", "kalman", "none"}
        How the gain was computed ("none": order 0, nothing to estimate).
    poles : (r,) complex array
        Eigenvalues of ``F`` (placed, or the Kalman filter's).
    """

    mode: int
    slot: int
    reads: tuple
    part: ObservablePart
    F: np.ndarray
    G: np.ndarray
    h: np.ndarray
    jv: np.ndarray
    L: np.ndarray
    algorithm: str
    poles: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))

    @property
    def order(self) -> int:
        return self.part.order


def reached(mm, tol: float = 1e-12) -> np.ndarray:
    """Outputs some state or some input reaches in mode ``mm`` (``(m,)`` bool)."""
    sc = max(1.0, float(np.abs(mm.C).max(initial=0.0)), float(np.abs(mm.D).max(initial=0.0)))
    return (np.abs(mm.C).max(axis=1, initial=0.0) > tol * sc) | \
        (np.abs(mm.D).max(axis=1, initial=0.0) > tol * sc)


def reads_of(scheme: str, j: int, reach: np.ndarray) -> tuple:
    """Outputs observer ``O_ij`` reads under ``scheme`` ("dos" or "gos"); () if none."""
    if scheme == "dos":
        return (j,) if reach[j] else ()
    return tuple(k for k in range(reach.size) if k != j and reach[k])


def build_observer(mm, i: int, slot: int, reads: tuple, poles, weights=None, kalman=None,
                   output_names=None) -> Observer:
    """Reduce mode ``mm`` to what ``reads`` sees and compute the gain.

    ``poles``: a sequence (the ``order`` poles are chosen by
    :func:`~diagnosis.observers.select_poles`) or a float ``w0`` (default
    poles of that speed). ``kalman``: ``(Qx, Rn)`` covariances over the
    mode's states and the read outputs.
    """
    n, p = mm.A.shape[0], mm.B.shape[1]
    m = mm.C.shape[0]
    R = list(reads)
    CR, DR = mm.C[R], mm.D[R]
    part = observable_part(mm.A, CR)
    A, B, C, D = part.reduce(mm.A, mm.B, CR, DR)
    r = part.order
    wts = np.ones(len(R)) if weights is None else np.asarray(weights, float)[R]
    what = (f"output {output_names[slot]!r}" if output_names else f"output {slot}") + \
        (f" (reads {', '.join(output_names[k] for k in R)})" if output_names and len(R) > 1 else "")
    if r == 0:
        L = np.zeros((0, len(R)))
        algorithm, placed = "none", np.zeros(0, complex)
    else:
        if kalman is not None:
            Qx, Rn = kalman
            Qz = part.W @ Qx @ part.W.T
            L, algorithm = output_gain(A, C, kalman=(Qz, Rn), mode=mm.name, output=what)
        else:
            P = default_poles(poles, r) if np.isscalar(poles) else select_poles(poles, r)
            L, algorithm = output_gain(A, C, P, mode=mm.name, output=what)
        placed = np.linalg.eigvals(A - L @ C)
    F = A - L @ C
    G = np.zeros((r, p + m))
    G[:, :p] = B - L @ D
    G[:, [p + k for k in R]] = L
    # residual: weighted innovation of the outputs read
    h = -(wts @ C) if R else np.zeros(r)
    jv = np.zeros(p + m)
    if R:
        jv[:p] = -(wts @ D)
        jv[[p + k for k in R]] = wts
    return Observer(i, slot, tuple(R), part, F, G, np.asarray(h, float).reshape(r), jv, L,
                    algorithm, placed)


def dc_sensitivity(ob: Observer, p: int, m: int) -> np.ndarray:
    """Steady-state residual of a unit constant bias on each sensor, ``(m,)``."""
    E = np.zeros((p + m, m))
    E[p:, :] = np.eye(m)
    if ob.order == 0:
        return ob.jv @ E
    return -ob.h @ np.linalg.solve(ob.F, ob.G @ E) + ob.jv @ E


def isolates(S: np.ndarray, reach: np.ndarray, rtol: float = 1e-6) -> bool:
    """True when the signatures ``S`` ``(m residuals, m sensors)`` tell every reached sensor apart.

    A sensor bias is isolable when its column (which residuals it moves at
    steady state, ``|S| > rtol max|S|``) is not empty and differs from
    every other reached sensor's column.
    """
    scale = float(np.abs(S).max(initial=0.0))
    if scale == 0.0:
        return False
    sig = np.abs(S) > rtol * scale
    cols = [tuple(sig[:, f]) for f in range(S.shape[1]) if reach[f]]
    return all(any(c) for c in cols) and len(set(cols)) == len(cols)
