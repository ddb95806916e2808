"""Exact discretisation of a continuous LTI system driven by sampled inputs.

Convention: ``x' = F x + G w`` with ``w`` the sampled input, sample period ``dt``.

* ``hold="zoh"``: ``w`` is held constant over ``[t_k, t_k+1)``:
  ``x[k+1] = Phi x[k] + Gz w[k]``.
* ``hold="foh"``: ``w`` is interpolated linearly between ``w[k]`` and
  ``w[k+1]`` (the triangle hold):
  ``x[k+1] = Phi x[k] + Ga w[k] + Gb w[k+1]``.

Both are exact for inputs of that shape and come from one matrix exponential
of an augmented matrix (Van Loan's construction).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["discretize", "process_noise_covariance", "HOLDS"]

HOLDS = ("foh", "zoh")


def discretize(F: np.ndarray, G: np.ndarray, dt: float, hold: str = "foh"
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Ga, Gb)`` such that ``x[k+1] = Phi x[k] + Ga w[k] + Gb w[k+1]``.

    For ``hold="zoh"``, ``Gb`` is zero.

    Notes
    -----
    With ``M = [[F, G, 0], [0, 0, I/dt], [0, 0, 0]] * dt``, ``expm(M) =
    [[Phi, G1, G2], ...]`` where ``G1 = int_0^dt e^{F s} ds G`` and ``G2 =
    int_0^dt e^{F (dt - s)} (s/dt) ds G``. A ramp input
    ``w(t_k + s) = w_k + (w_{k+1} - w_k) s/dt`` then gives
    ``x[k+1] = Phi x[k] + (G1 - G2) w[k] + G2 w[k+1]``.
    """
    if hold not in HOLDS:
        raise ValueError(f"hold must be one of {HOLDS}, got {hold!r}")
    if not dt > 0:
        raise ValueError(f"sample period must be positive, got {dt}")
    F = np.asarray(F, dtype=float)
    G = np.asarray(G, dtype=float)
    n, q = G.shape
    if hold == "zoh":
        M = np.zeros((n + q, n + q))
        M[:n, :n], M[:n, n:] = F * dt, G * dt
        E = expm(M)
        return E[:n, :n], E[:n, n:], np.zeros((n, q))
    M = np.zeros((n + 2 * q, n + 2 * q))
    M[:n, :n], M[:n, n:n + q] = F * dt, G * dt
    M[n:n + q, n + q:] = np.eye(q)
    E = expm(M)
    Phi, G1, G2 = E[:n, :n], E[:n, n:n + q], E[:n, n + q:]
    return Phi, G1 - G2, G2


def process_noise_covariance(F: np.ndarray, Q: np.ndarray, dt: float) -> np.ndarray:
    """Covariance ``Qd`` over one sample of a continuous white disturbance of intensity ``Q``.

    ``x' = F x + w`` with ``E[w(t) w(s)^T] = Q delta(t - s)`` gives
    ``x[k+1] = Phi x[k] + w_k`` with ``Qd = E[w_k w_k^T] = int_0^dt e^{F s} Q
    e^{F^T s} ds``.

    Notes
    -----
    Van Loan's construction: with ``M = [[-F, Q], [0, F^T]] dt``, ``expm(M) =
    [[., E12], [0, E22]]`` and ``Qd = E22^T E12``.

    References
    ----------
    C. F. Van Loan, "Computing integrals involving the matrix exponential",
    IEEE TAC 23(3), 1978.
    """
    F = np.atleast_2d(np.asarray(F, dtype=float))
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -F * dt, np.asarray(Q, float) * dt, F.T * dt
    E = expm(M)
    Qd = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)
