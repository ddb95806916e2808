"""Windowed evidence for a mode with the plant's tolerances as nuisance (robust method).

Over a window of samples, a mode's filter innovations ``nu[k]`` (m outputs)
are, to first order, the parameter mismatch seen through the innovation
sensitivities plus noise: ``nu[k] = S[k] theta + v[k]``, with ``S[k]`` (P, m)
the sensitivities to each uncertain parameter *scaled by its tolerance
half-width* (so ``theta_p = 1`` is a parameter at the edge of its tolerance)
and ``v`` the innovation noise (standard deviation ``sigma_j``, correlation
time ``tau_j`` samples). With a Gaussian prior ``theta ~ N(0, s^2 I)`` the
evidence of the mode over the window is (minus twice the log marginal
likelihood, up to a constant)::

    J = E - g' (G + I / s^2)^-1 g + log det(I + s^2 G)
    E = sum_k nu' W nu,  g = sum_k S W nu,  G = sum_k S W S',  W = diag(1 / (sigma^2 tau))

(the best fit of the innovations by a parameter mismatch within the
tolerances, its cost, and the Occam factor of the fit). Half the difference
``(J_a - J_b) / 2`` is the log-likelihood ratio of mode ``b`` against mode
``a`` on that window: a mode whose filter needs a mismatch far outside the
tolerances to explain the data (a valve the automaton says is open while the
plant keeps it closed) loses, even when its innovations stay inside the
worst-case bound at every sample (fast filters absorb a slow model error into
their state, a little at each sample).

Every window is read from running sums (:func:`evidence_sums`), so the cost
of a window does not depend on its length.

References
----------
D. T. Magill, "Optimal adaptive estimation of sampled stochastic processes",
IEEE Trans. Automatic Control 10(4), 1965 (multiple-model likelihoods);
D. J. C. MacKay, *Information Theory, Inference, and Learning Algorithms*,
Cambridge University Press, 2003, ch. 28 (evidence, Occam factor).
"""
from __future__ import annotations

import numpy as np

from bondgraph import compiled

__all__ = ["evidence_sums", "window_cost"]


def evidence_sums(nu: np.ndarray, S: np.ndarray, w: np.ndarray, valid=None, block: int = 1):
    """Running sums ``(E, g, G)`` of one mode over blocks of samples, each with a
    leading zero row: entry ``i`` sums samples ``[0, i * block)``.

    Parameters
    ----------
    nu : (N, m) innovations
    S : (N, P, m) sensitivities scaled by the tolerance half-widths
    w : (m,) weights ``1 / (sigma^2 tau)``
    valid : (N,) bool, optional
        Samples that count (others add nothing: missing readings).
    block : int
        Samples per block (windows then start and end on block edges); a
        last partial block is dropped.

    Returns
    -------
    E : (N // block + 1,), g : (N // block + 1, P), G : (N // block + 1, P, P)
    """
    N, m = nu.shape
    P = S.shape[1]
    b = max(1, int(block))
    nb = N // b
    sw = np.sqrt(np.asarray(w, float))
    X = nu[:nb * b] * sw[None]                         # (nb b, m) whitened
    Y = S[:nb * b] * sw[None, None, :]                 # (nb b, P, m)
    if valid is not None:
        keep = np.asarray(valid, bool)[:nb * b]
        X = np.where(keep[:, None], X, 0.0)
        Y = np.where(keep[:, None, None], Y, 0.0)
    e = (X * X).reshape(nb, b * m).sum(axis=1)
    # per block: Yb (P, b m) -> G = Yb Yb', g = Yb x
    Yb = Y.reshape(nb, b, P, m).transpose(0, 2, 1, 3).reshape(nb, P, b * m)
    Xb = X.reshape(nb, b * m, 1)
    g = np.matmul(Yb, Xb)[..., 0]
    G = np.matmul(Yb, Yb.transpose(0, 2, 1))
    E = np.concatenate([[0.0], np.cumsum(e)])
    gc = np.concatenate([np.zeros((1, P)), np.cumsum(g, axis=0)])
    Gc = np.concatenate([np.zeros((1, P, P)), np.cumsum(G, axis=0)])
    return E, gc, Gc


def window_cost(sums, k0, k1, prior: float = 1.0) -> np.ndarray:
    """``J`` of the windows ``[k0, k1)`` (arrays of block indices) from :func:`evidence_sums`.

    ``prior`` is ``s``, the prior standard deviation of each parameter in
    tolerance half-widths.
    """
    E, g, G = sums
    k0 = np.asarray(k0, np.int64).reshape(-1)
    k1 = np.asarray(k1, np.int64).reshape(-1)
    P = g.shape[1]
    if P == 0:
        return E[k1] - E[k0]
    if compiled.enabled():
        from .robust_kernels import window_costs

        # the same J by a Cholesky factorisation per window, compiled (a few
        # microseconds per window against numpy's batched LU set-up per call)
        J = window_costs(sums, k0, k1, prior * prior)
        if J is not None:
            bad = np.isnan(J)
            if bad.any():
                J[bad] = _window_cost_lu(sums, k0[bad], k1[bad], prior)
            return J
    return _window_cost_lu(sums, k0, k1, prior)


def _window_cost_lu(sums, k0, k1, prior):
    # the numpy reference: batched LU solve and log-determinant
    E, g, G = sums
    e = E[k1] - E[k0]
    P = g.shape[1]
    gg = g[k1] - g[k0]
    GG = G[k1] - G[k0]
    s2 = prior * prior
    A = GG + np.eye(P)[None] / s2
    x = np.linalg.solve(A, gg[..., None])[..., 0]
    fit = np.einsum("wp,wp->w", gg, x)
    # log det(I + s^2 G) = log det(A) + P log s^2
    _, ld = np.linalg.slogdet(A)
    return e - fit + ld + P * np.log(s2)
