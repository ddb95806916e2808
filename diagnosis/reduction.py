"""The part of a mode's state that a set of outputs sees: observability staircase.

An observer reading outputs ``y_R = C_R x + D_R u`` of ``x' = A x + B u`` can
only estimate the *observable part* of the state. With an orthonormal basis
``Q`` of the row space of the observability matrix (in balanced coordinates),
``z = W x`` with ``W = Q^T S^-1`` obeys exactly::

    z' = (W A V) z + (W B) u,      y_R = (C_R V) z + D_R u,      V = S Q

because the unobservable subspace ``ker W`` is ``A``-invariant and ``C_R``
vanishes on it (Kalman's canonical decomposition). So an observer of ``z``
has the residual of a full observer of the minimal system from ``u`` to
``y_R``: the residual keeps its meaning when ``(A, C_R)`` is not observable.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import matrix_balance

__all__ = ["ObservablePart", "observable_part"]


class ObservablePart:
    """``z = W x`` and ``x`` (observable component) ``= V z``; ``W V = I_r``.

    Attributes
    ----------
    W : (r, n) array
    V : (n, r) array
    order : int
        ``r``, the dimension of the observable subspace (0 when ``C_R = 0``).
    full : bool
        ``r == n``; then ``W = V = I`` exactly (no change of coordinates).
    """

    def __init__(self, W: np.ndarray, V: np.ndarray, full: bool):
        self.W, self.V, self.full = W, V, full
        self.order = W.shape[0]

    def reduce(self, A, B, C, D):
        """``(W A V, W B, C V, D)``: the observable subsystem."""
        return self.W @ A @ self.V, self.W @ B, C @ self.V, D


def observable_part(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> ObservablePart:
    """Observable subspace of ``(A, C)`` by the orthogonal staircase (Arnoldi on ``A^T``).

    Parameters
    ----------
    A : (n, n) array
    C : (q, n) array
        The rows of the outputs read (q may be 0).
    tol : float
        Relative rank tolerance: a new direction counts when its singular
        value exceeds ``tol`` times the norm of the balanced ``A`` (or of the
        normalised ``C`` for the first block).

    Returns
    -------
    ObservablePart

    Notes
    -----
    Algorithm: balance ``A`` (diagonal ``S``, so that states in amperes,
    rad/s and metres do not fool the rank decision), normalise the rows of
    ``C S``, take an orthonormal basis of their span by SVD, then repeatedly
    multiply the last block by ``A_s^T``, orthogonalise against every
    direction so far (twice, classical Gram-Schmidt with reorthogonalisation)
    and keep the SVD directions above tolerance, until no new direction
    appears (at most ``n`` steps). No power ``A^k`` is formed: this is the
    numerically sound staircase of Van Dooren, not a rank of the
    observability matrix.

    References
    ----------
    P. Van Dooren, "The generalized eigenstructure problem in linear system
    theory", IEEE TAC 26(1), 1981. R. E. Kalman, "Mathematical description of
    linear dynamical systems", SIAM J. Control 1(2), 1963.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    C = np.asarray(C, dtype=float).reshape(-1, n)
    if n == 0:
        return ObservablePart(np.zeros((0, 0)), np.zeros((0, 0)), True)
    As, (s, _) = matrix_balance(A, permute=False, separate=True)
    Cs = C * s[None, :]
    nrm = np.linalg.norm(Cs, axis=1)
    Cs = Cs[nrm > 0] / nrm[nrm > 0, None]
    Q = np.zeros((n, 0))
    if Cs.shape[0]:
        U, sv, _ = np.linalg.svd(Cs.T, full_matrices=False)
        Q = U[:, sv > tol * max(1.0, sv[0])]
    block = Q
    scale = max(np.linalg.norm(As, 2), np.finfo(float).tiny)
    while block.shape[1] and Q.shape[1] < n:
        Y = As.T @ block
        for _ in range(2):
            Y = Y - Q @ (Q.T @ Y)
        U, sv, _ = np.linalg.svd(Y, full_matrices=False)
        new = U[:, sv > tol * scale]
        if not new.shape[1]:
            break
        # guard the basis against the rounding of the projections
        new = new - Q @ (Q.T @ new)
        new, _ = np.linalg.qr(new)
        Q = np.hstack([Q, new])
        block = new
    r = Q.shape[1]
    if r == n:
        return ObservablePart(np.eye(n), np.eye(n), True)
    return ObservablePart(Q.T / s[None, :], s[:, None] * Q, False)
