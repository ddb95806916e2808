"""Inputs that are functions of time, integrated between samples (linear flows).

Between two samples ``t_k`` and ``t_k + h`` the exact solution of
``x' = A x + B u(t)`` is

    x(t_k + h) = Phi(h) x(t_k) + int_0^h e^{A (h - s)} B u(t_k + s) ds.

Holding ``u(t_k)`` over the step (zero-order hold) makes a first-order error
in the integral when ``u`` varies (5.6e-3 at ``dt = 1e-2`` on an RC driven by
``cos t``). Here ``u`` over the step is replaced by the quadratic through its
values at the three Gauss-Legendre nodes ``s_i = sigma_i h`` of the step, and
that quadratic is integrated *exactly* against the exponential kernel:

    x(t_k + h) = Phi x(t_k) + sum_i G_i u(t_k + sigma_i h).

The gains ``G_i`` come from one matrix exponential (the input polynomial's
coefficients appended as states, [1]_). The nodes lie strictly inside the
step, so a right-continuous step function whose jumps fall on samples is
integrated exactly as the zero-order hold does, and a smooth input with a
local error of order ``h^7`` (the node polynomial is orthogonal to the
quadratics; measured: 1e-11 against ``solve_ivp`` on the RC at ``dt = 1e-2``).

References
----------
.. [1] C. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Automatic Control 23(3), 395-404, 1978.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg

__all__ = ["NODES", "node_gains", "poly_coefficients", "poly_propagator", "is_piecewise_constant"]

#: Gauss-Legendre nodes of the unit interval (fractions of the step).
NODES = np.array([0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0])
# c = VINV u: coefficients of c0 + c1 tau + c2 tau^2 through the nodes
_VINV = np.linalg.inv(np.vander(NODES, 3, increasing=True))


def _augmented(A: np.ndarray, B: np.ndarray, h: float) -> np.ndarray:
    """``[[A h, B h, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]]``.

    With states ``(x, v0, v1, v2)`` in the step fraction ``tau = s / h``:
    ``v0 = c0 + c1 tau + c2 tau^2`` is the input, ``v1 = v0'``, ``v2 = v1'``.
    """
    n, p = B.shape
    M = np.zeros((n + 3 * p, n + 3 * p))
    M[:n, :n], M[:n, n:n + p] = A * h, B * h
    M[n:n + p, n + p:n + 2 * p] = np.eye(p)
    M[n + p:n + 2 * p, n + 2 * p:] = np.eye(p)
    return M


def node_gains(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``Phi(h)`` (n, n) and the node gains ``G`` (3, n, p) of one step of length ``h``."""
    n, p = B.shape
    E = scipy.linalg.expm(_augmented(A, B, h))
    # monomial kernels int_0^1 e^{A h (1 - tau)} B h tau^j dtau: K_j = j! E_0,(j+1)
    K = np.stack([E[:n, n:n + p], E[:n, n + p:n + 2 * p], 2.0 * E[:n, n + 2 * p:]])
    G = np.einsum("jnp,ji->inp", K, _VINV)
    return E[:n, :n], G


def poly_coefficients(u_nodes: np.ndarray) -> np.ndarray:
    """``(3, p)`` coefficients ``c_j`` of ``u(tau) = sum_j c_j tau^j`` through the node values."""
    return _VINV @ u_nodes


def poly_propagator(A: np.ndarray, B: np.ndarray, h: float, xa: np.ndarray,
                    u_nodes: np.ndarray) -> tuple[Callable[[float], np.ndarray],
                                                  Callable[[float], np.ndarray]]:
    """``(state, input)``: ``s -> x(t_a + s)`` and ``s -> u(t_a + s)`` for ``0 <= s <= h``.

    The input is the quadratic through ``u_nodes`` (3, p), the state its exact
    response from ``x(t_a) = xa``; used to locate guard crossings inside a step.
    """
    n, p = B.shape
    M = _augmented(A, B, h)
    c = poly_coefficients(u_nodes)
    z0 = np.concatenate([xa, c[0], c[1], 2.0 * c[2]])

    def state(s: float) -> np.ndarray:
        if s == 0.0:
            return np.array(xa, dtype=float)
        return (scipy.linalg.expm(M * (s / h)) @ z0)[:n]

    def inp(s: float) -> np.ndarray:
        tau = s / h
        return c[0] + c[1] * tau + c[2] * tau * tau

    return state, inp


def is_piecewise_constant(fn: object) -> bool:
    """A step profile (scenario ``steps:``, a campaign's ``Steps``): held, not integrated.

    Such a callable carries its steps as a ``steps`` attribute (a wrapper
    shifting one in time, as ``fn``).
    """
    seen = 0
    while fn is not None and seen < 8:
        if getattr(fn, "steps", None) is not None:
            return True
        fn = getattr(fn, "fn", None)
        seen += 1
    return False
