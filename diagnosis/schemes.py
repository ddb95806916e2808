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
``(mode, output)`` pair. An output that no state and no input reaches in a
mode (a flow through a closed valve) gets an observer of order 0: the model
predicts ``y_j = 0`` there, and the residual is the measurement itself, so
the mode still explains (or not) what the sensor reads.

References
----------
P. M. Frank, "Fault diagnosis in dynamic systems using analytical and
knowledge-based redundancy", Automatica 26(3), 1990 (DOS, GOS). R. N. Clark,
"Instrument fault detection", IEEE TAES 14(3), 1978 (DOS).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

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


def reads_of(scheme: str, j: int, m: int) -> tuple:
    """Outputs observer ``O_ij`` reads under ``scheme`` ("dos" or "gos")."""
    if scheme == "dos":
        return (j,)
    return tuple(k for k in range(m) if k != j)


def build_observer(mm, i: int, slot: int, reads: tuple, poles, weights=None, kalman=None,
                   output_names=None) -> Observer:
    """Reduce mode ``mm`` to what ``reads`` sees and compute the gain.

    ``poles``: a sequence (the ``order`` poles are chosen by
    :func:`~diagnosis.observers.select_poles`) or a float ``w0`` (default
    poles of that speed). ``kalman``: ``(Qx, Rn)`` covariances over the
    mode's states and the read outputs.
    """
    p = mm.B.shape[1]
    m = mm.C.shape[0]
    R = list(reads)
    CR, DR = mm.C[R], mm.D[R]
    part = observable_part(mm.A, CR)
    A, B, C, D = part.reduce(mm.A, mm.B, CR, DR)
    r = part.order
    # one output read: the residual stays in its unit (the paper's r_ij)
    wts = np.ones(len(R)) if weights is None or len(R) == 1 else np.asarray(weights, float)[R]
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
            P = default_poles(cast(float, poles), r) if np.isscalar(poles) else select_poles(poles, r)
            L, algorithm = output_gain(A, C, P, mode=mm.name, output=what)
        placed = np.linalg.eigvals(A - L @ C)
    F = A - L @ C
    G = np.zeros((r, p + m))
    G[:, :p] = B - L @ D
    G[:, [p + k for k in R]] = L
    # innovations of the outputs read, in units of their noise (weights)
    HR = -(wts[:, None] * C)                                    # (q, r)
    JR = np.zeros((len(R), p + m))
    JR[:, :p] = -(wts[:, None] * D)
    JR[np.arange(len(R)), [p + k for k in R]] = wts
    w = _combination(_dc(F, G, HR, JR, p, m)[:, list(R)]) if len(R) > 1 else np.ones(len(R))
    h, jv = w @ HR, w @ JR
    return Observer(i, slot, tuple(R), part, F, G, np.asarray(h, float).reshape(r), jv, L,
                    algorithm, placed)


def _dc(F, G, H, J, p: int, m: int) -> np.ndarray:
    """Steady-state outputs ``H z + J w`` per unit constant bias on each sensor, ``(rows, m)``."""
    E = np.zeros((p + m, m))
    E[p:, :] = np.eye(m)
    if F.shape[0] == 0:
        return J @ E
    return -H @ np.linalg.solve(F, G @ E) + J @ E


def _combination(Gdc: np.ndarray) -> np.ndarray:
    """Weights ``w`` of the innovations so that no sensor's steady-state effect cancels.

    ``Gdc[:, k]`` is the steady-state innovation vector of a unit bias on the
    ``k``-th output read. The plain sum cancels on redundant sensors (an
    observer reading two sensors of the same level splits a bias on one of
    them into +b/2 and -b/2), so the columns are added with signs chosen one
    after the other to agree with the sum so far, then any column the sum is
    still (nearly) orthogonal to is added with more weight. Falls back to the
    plain sum when no bias has a steady-state effect (all absorbed).
    """
    q = Gdc.shape[0]
    nrm = np.linalg.norm(Gdc, axis=0)
    live = nrm > 1e-9 * max(1.0, float(nrm.max(initial=0.0)))
    w = np.ones(q)
    if not live.any():
        return w
    g = Gdc[:, live] / nrm[live]
    for _ in range(g.shape[1]):
        c = np.abs(w @ g) / np.linalg.norm(w)
        k = int(np.argmin(c))
        if c[k] > 0.1:
            break
        # the sum is (nearly) blind to that sensor's sustained bias: tilt it
        w = w + np.linalg.norm(w) * g[:, k]
    # every output read keeps a weight (its transients count too)
    top = np.abs(w).max()
    small = np.abs(w) < 0.1 * top
    w[small] = np.where(w[small] < 0, -0.1, 0.1) * top
    # scale: as the plain sum would be for one dominant sensor
    return w / max(np.abs(w).max(), 1e-300)


def dc_sensitivity(ob: Observer, p: int, m: int) -> np.ndarray:
    """Steady-state residual of a unit constant bias on each sensor, ``(m,)``."""
    return _dc(ob.F, ob.G, ob.h[None], ob.jv[None], p, m)[0]


def isolates(S: np.ndarray, rtol: float = 1e-6) -> bool:
    """True when the signatures ``S`` ``(m residuals, m sensors)`` tell every sensor apart.

    A sensor bias is isolable when its column (which residuals it moves at
    steady state, ``|S| > rtol max(1, max|S|)``) is not empty and differs
    from every other sensor's column.
    """
    scale = max(1.0, float(np.abs(S).max(initial=0.0)))
    sig = np.abs(S) > rtol * scale
    cols = [tuple(sig[:, f]) for f in range(S.shape[1])]
    return all(any(c) for c in cols) and len(set(cols)) == len(cols)
