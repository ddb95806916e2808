"""Exact discretisation of one linear mode: the continuous flow between switches.

For ``x' = A x + B u`` with ``u`` held constant over a step ``tau``,
``x(t + tau) = Phi(tau) x(t) + Gamma(tau) u`` where ``Phi, Gamma`` are blocks of
the exponential of ``[[A, B], [0, 0]] tau`` [1]_. :class:`LinearFlow` caches
them at the sample time, tabulates ``Phi^j`` and ``Gamma_j`` for whole chunks
of samples, runs the recursion under inputs that change every sample, and
gives the exact inter-sample solution used by root finding.

References
----------
.. [1] C. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Automatic Control 23(3), 395-404, 1978.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import scipy.linalg
import scipy.signal

from .statespace import StateSpaceModel

__all__ = ["LinearFlow", "CHUNK"]

CHUNK = 8192  #: longest chunk of samples tabulated at once


class LinearFlow:
    """Numeric matrices and discretisation caches of one flow mode."""

    def __init__(self, ss: StateSpaceModel, parameters: Mapping[str, float] | None, dt: float):
        self.ss = ss
        A, B, C, D = (np.asarray(M, dtype=float) for M in ss.to_numpy(parameters))
        self.A, self.B, self.C, self.D = A, B, C, D
        self.n, self.p = A.shape[0], B.shape[1]
        self.dt = dt
        n, p = self.n, self.p
        self._M = np.zeros((n + p, n + p))
        self._M[:n, :n], self._M[:n, n:] = A, B
        E = scipy.linalg.expm(self._M * dt)
        self.Phi, self.Gam = E[:n, :n], E[:n, n:]
        self._chunk: tuple[np.ndarray, np.ndarray] | None = None
        self._eig = self._eigen(E)
        self._modal = self._modal_form()

    def _eigen(self, E_dt: np.ndarray):
        # Inter-sample solutions are needed at many tau during root finding: with
        # a well-conditioned eigenbasis of [[A, B], [0, 0]] each is a few
        # multiplications instead of a Pade exponential.
        return _checked_eig(self._M, self.dt, E_dt)

    def expm(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """``Phi(tau), Gamma(tau)`` from the exponential of ``[[A, B], [0, 0]] tau``."""
        n = self.n
        if self._eig is not None:
            lam, V, Vinv = self._eig
            E = ((V * np.exp(lam * tau)) @ Vinv).real
        else:
            E = scipy.linalg.expm(self._M * tau)
        return E[:n, :n], E[:n, n:]

    def recursion(self, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``x_0 .. x_m`` of ``x_{j+1} = Phi x_j + Gamma u_j`` for the rows ``u_j`` of ``U``.

        In the eigenbasis of ``A`` (when well conditioned) every mode is a
        first-order recursion ``z_{j+1} = mu z_j + w_j``, run by
        :func:`scipy.signal.lfilter` in compiled code; otherwise a Python loop.
        """
        m, n = U.shape[0], self.n
        X = np.empty((m + 1, n))
        X[0] = x0
        if self._modal is not None and m > 8:
            mu, VA, VAinv, VG = self._modal
            W = np.einsum("kj,ij->ki", U, VG)
            z0 = VAinv @ x0
            Z = np.empty((m + 1, n), dtype=complex)
            Z[0] = z0
            for i in range(n):
                Z[1:, i] = scipy.signal.lfilter([1.0], [1.0, -mu[i]], W[:, i], zi=[mu[i] * z0[i]])[0]
            X[1:] = np.einsum("kj,ij->ki", Z[1:], VA).real
            return X
        for j in range(m):
            X[j + 1] = self.Phi @ X[j] + self.Gam @ U[j]
        return X

    def _modal_form(self):
        if self.n == 0:
            return None
        eig = _checked_eig(self.A, self.dt, self.Phi)
        if eig is None:
            return None
        lam, VA, VAinv = eig
        mu = np.exp(lam * self.dt)
        return mu, VA, VAinv, VAinv @ self.Gam

    def propagator(self, xa: np.ndarray, u: np.ndarray) -> Callable[[float], np.ndarray]:
        """``tau -> x(t_a + tau)`` from ``x(t_a) = xa`` under the constant input ``u``."""
        n = self.n
        if self._eig is not None:
            lam, V, Vinv = self._eig
            w = Vinv @ np.concatenate([xa, u])
            Vn = V[:n]
            return lambda tau: (Vn @ (np.exp(lam * tau) * w)).real
        def state(tau: float) -> np.ndarray:
            Phi, Gam = self.expm(tau)
            return Phi @ xa + Gam @ u
        return state

    def chunk(self) -> tuple[np.ndarray, np.ndarray]:
        """``Phi^j`` (m+1, n, n) and ``Gamma_j`` (m+1, n, p) for ``j = 0..m``."""
        if self._chunk is None:
            m, n, p = CHUNK, self.n, self.p
            P = np.empty((m + 1, n, n))
            G = np.empty((m + 1, n, p))
            P[0], G[0] = np.eye(n), 0.0
            P[1], G[1] = self.Phi, self.Gam
            # Doubling: with rows 0..b-1 known, Phi^(b+i) = Phi^b Phi^i and
            # Gamma_(b+i) = Gamma_b + Phi^b Gamma_i, one vectorised product per
            # doubling; rounding grows with log2(m), not with m.
            b = 2
            while b <= m:
                Pb = P[b - 1] @ self.Phi
                Gb = G[b - 1] + P[b - 1] @ self.Gam
                k = min(b, m + 1 - b)
                P[b:b + k] = np.matmul(Pb, P[:k])
                G[b:b + k] = Gb + np.matmul(Pb, G[:k])
                b *= 2
            self._chunk = (P.reshape((m + 1) * n, n), G.reshape((m + 1) * n, p))
        return self._chunk

    def outputs(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``Y = X C^T + U D^T``; ``U`` may be one input vector for every row."""
        # einsum, not X @ C.T: BLAS is slow on tall, thin products like this one
        # (1e6 x 3 times 3 x 3 takes ~1 s with OpenBLAS, ~0.05 s with einsum).
        if X.shape[0] <= 64:  # a few rows (root finding): plain products are cheapest
            return X @ self.C.T + (self.D @ U if U.ndim == 1 else U @ self.D.T)
        Y = np.einsum("kj,ij->ki", X, self.C)
        if U.ndim == 1:
            return Y + self.D @ U
        return Y + np.einsum("kj,ij->ki", U, self.D)


def _checked_eig(M: np.ndarray, dt: float, E_dt: np.ndarray):
    """``(lam, V, V^-1)`` of ``M`` if that eigenbasis is well conditioned and
    reproduces ``E_dt = expm(M dt)``, else None (a Jordan block, e.g. an
    integrator, fails the check)."""
    try:
        lam, V = np.linalg.eig(M)
        Vinv = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(Vinv)) or np.linalg.cond(V) > 1e8:
        return None
    E = ((V * np.exp(lam * dt)) @ Vinv).real
    if np.abs(E - E_dt).max() > 1e-11 * max(1.0, np.abs(E_dt).max()):
        return None
    return lam, V, Vinv
