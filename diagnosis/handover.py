"""State hand-over between observers of different modes, orders and state sets.

At a switch from mode ``a`` the physical state is continuous, so every
observer of another mode restarts from what mode ``a``'s observers know.
Observer ``o`` of mode ``i`` has its own coordinates ``z_o = W_o x_i`` over its
mode's state ``x_i`` (``W_o V_o = I``). The bank's *union state* ``x_U`` holds
every state name of every mode; ``x_i = S_i x_U`` (selection) and, on mode
``i``'s manifold, ``x_U = C_i x_i + N_i eta`` with ``C_i`` the completion (by
default ``S_i^T``; from the junction structure when a storage element is in
derivative causality in mode ``i``) and ``N_i`` the union states mode ``i``
knows nothing about. For a target ``o`` of mode ``b != a`` whose slot ``j``
has an observer ``o*`` in mode ``a``::

    x_a  = V_o* z_o*                                            what O_aj knows, first
         + (I - V_o* W_o*) [ pinv(W_a) z_a                      then all of mode a
                             + (I - pinv(W_a) W_a) S_a x_o ]    then the target's own estimate
    x_U  = C_a x_a + N_a N_a^T x_o                              states mode a does not know
    z_o <- W_o S_b x_U

or, when the switch ``a -> b`` re-initialises the state (``x_b = J_ab x_a``,
:func:`diagnosis.completion.state_jumps`), ``z_o <- W_o J_ab x_a``.

with ``W_a``/``z_a`` the stacked observers of mode ``a`` and ``x_o = C_b V_o z_o``
the target's own estimate. When every observer estimates the whole, shared
state (the paper's bank) this is the copy ``z_bj <- z_aj``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["HandoverMap"]


class HandoverMap:
    """The linear map ``X -> X'`` of a hand-over from one mode, on padded stacked states.

    Parameters
    ----------
    W, V : list of arrays
        Per observer, in its mode's coordinates: ``(r_o, n_i)``, ``(n_i, r_o)``.
    modes, slots : sequences of int
        Mode and slot (output index) of each observer.
    S, Cm, Nm : list of arrays
        Per mode: selection ``(n_i, n_U)``, completion ``(n_U, n_i)``, unknown
        union directions ``(n_U, k_i)``.
    a : int
        The mode handing over.
    """

    def __init__(self, W, V, modes, slots, S, Cm, Nm, a: int, n_pad: int, jumps=None):
        No = len(W)
        self.n_pad = n_pad
        src_a = [o for o in range(No) if modes[o] == a]
        by_slot = {slots[o]: o for o in src_a}
        self.src = np.arange(No)            # pure copies: target <- src
        self.general: list = []             # (target, [(source, K)])
        na = S[a].shape[0]
        Wa = np.vstack([W[o] for o in src_a] + [np.zeros((0, na))])
        Pinv = np.linalg.pinv(Wa) if Wa.shape[0] else np.zeros((na, 0))
        Ia = np.eye(na)
        offs = np.cumsum([0] + [W[o].shape[0] for o in src_a])
        for o in range(No):
            b = modes[o]
            ro = W[o].shape[0]
            if b == a or ro == 0:
                continue
            star = by_slot.get(slots[o])
            if star is not None and W[star].shape[0]:
                Pstar = V[star] @ W[star]
                Kstar_a = V[star]                                   # x_a from z*
            else:
                star, Pstar, Kstar_a = None, np.zeros((na, na)), None
            Rest = Ia - Pstar
            Xo = Cm[b] @ V[o]                                       # x_U own, from z_o
            J = (jumps or {}).get(b)
            if J is not None:
                G, Gn = W[o] @ J, None                              # z_o from x_a
            else:
                Wt = W[o] @ S[b]                                    # z_o from x_U
                G, Gn = Wt @ Cm[a], Wt @ Nm[a] @ Nm[a].T
            terms = []
            if star is not None:
                terms.append((star, G @ Kstar_a))
            if Pinv.shape[1]:
                Ka = G @ Rest @ Pinv
                for k, s_ in enumerate(src_a):
                    terms.append((s_, Ka[:, offs[k]:offs[k + 1]]))
            own_a = Rest @ (Ia - Pinv @ Wa) @ S[a]
            Kown = G @ own_a @ Xo + (0.0 if Gn is None else Gn @ Xo)
            terms.append((o, Kown))
            scale = max(1.0, max(float(np.abs(K).max(initial=0.0)) for _, K in terms))
            merged: dict = {}
            for s_, K in terms:
                merged[s_] = merged[s_] + K if s_ in merged else K
            terms = [(s_, K) for s_, K in merged.items()
                     if K.size and float(np.abs(K).max()) > 1e-12 * scale]
            if (len(terms) == 1 and terms[0][1].shape == (ro, ro)
                    and np.allclose(terms[0][1], np.eye(ro), rtol=0, atol=1e-12)):
                self.src[o] = terms[0][0]
            else:
                self.general.append((o, terms))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """``X`` ``(..., N_o, n_pad)`` -> handed-over copy (mode ``a``'s rows unchanged)."""
        X = np.asarray(X, float)
        out = X[..., self.src, :]           # fancy indexing: a copy
        for o, terms in self.general:
            ro = terms[0][1].shape[0] if terms else 0
            acc = np.zeros(X.shape[:-2] + (ro,))
            for s, K in terms:
                acc += X[..., s, :K.shape[1]] @ K.T
            out[..., o, :ro] = acc
            out[..., o, ro:] = 0.0
        return out
