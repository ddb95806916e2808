"""State hand-over between observers of different modes, orders and state sets.

At a switch from mode ``a`` the physical state is continuous, so every
observer of another mode restarts from what mode ``a``'s observers know. Each
observer ``o`` has its own coordinates ``z_o = W_o x`` over the bank's *union
state* ``x`` (every state name of every mode; a mode's state is a selection of
it), with ``V_o`` such that ``W_o V_o = I``. For a target ``o`` of mode
``b != a`` with the same slot ``j`` as ``a``'s observer ``o*``::

    xhat = V_o* z_o*                                   what O_aj knows, first
         + (I - V_o* W_o*) pinv(W_a) z_a               then all of mode a
         + (I - V_o* W_o*) (I - P_a) V_o z_o           then the target's own estimate
    z_o <- W_o xhat

with ``W_a``/``z_a`` the stacked observers of mode ``a`` and ``P_a =
pinv(W_a) W_a``. When every observer estimates the whole, shared state (the
paper's bank) this is the copy ``z_bj <- z_aj``; a state that mode ``a`` does
not have (a storage element in derivative causality there) or does not see
keeps the target's own estimate.
"""
from __future__ import annotations

import numpy as np

__all__ = ["HandoverMap"]


class HandoverMap:
    """The linear map ``X -> X'`` of a hand-over from one mode, on padded stacked states.

    Parameters
    ----------
    W, V : list of arrays
        Per observer ``(r_o, n_U)`` and ``(n_U, r_o)``.
    modes, slots : sequences of int
        Mode and slot (output index) of each observer.
    a : int
        The mode handing over.
    """

    def __init__(self, W, V, modes, slots, a: int, n_pad: int):
        No = len(W)
        self.n_pad = n_pad
        src_a = [o for o in range(No) if modes[o] == a]
        by_slot = {slots[o]: o for o in src_a}
        self.src = np.arange(No)            # pure copies: target <- src
        self.general: list = []             # (target, [(source, K)])
        if src_a:
            Wa = np.vstack([W[o] for o in src_a]) if src_a else np.zeros((0, W[0].shape[1]))
            Pa_inv = np.linalg.pinv(Wa) if Wa.shape[0] else np.zeros((Wa.shape[1], 0))
            Pa = Pa_inv @ Wa
        else:
            Wa = Pa_inv = Pa = None
        offs = np.cumsum([0] + [W[o].shape[0] for o in src_a])
        for o in range(No):
            if modes[o] == a:
                continue
            ro = W[o].shape[0]
            if ro == 0:
                continue
            star = by_slot.get(slots[o])
            nU = W[o].shape[1]
            I = np.eye(nU)
            if star is not None:
                Pstar = V[star] @ W[star]
                Kstar = W[o] @ V[star]
                rest = W[o] @ (I - Pstar)
            else:
                Pstar, Kstar, rest = np.zeros((nU, nU)), None, W[o]
            terms = []
            if Kstar is not None and Kstar.size:
                terms.append((star, Kstar))
            if Pa_inv is not None:
                Ka = rest @ Pa_inv
                for k, s in enumerate(src_a):
                    terms.append((s, Ka[:, offs[k]:offs[k + 1]]))
                Kown = rest @ (I - Pa) @ V[o]
            else:
                Kown = rest @ V[o]
            terms.append((o, Kown))
            scale = max(1.0, max(float(np.abs(K).max(initial=0.0)) for _, K in terms))
            terms = [(s, K) for s, K in terms if float(np.abs(K).max(initial=0.0)) > 1e-12 * scale]
            if (len(terms) == 1 and terms[0][1].shape == (ro, ro)
                    and np.allclose(terms[0][1], np.eye(ro), rtol=0, atol=1e-12)
                    and W[terms[0][0]].shape[0] == ro):
                self.src[o] = terms[0][0]
            else:
                self.general.append((o, terms))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """``X`` ``(..., N_o, n_pad)`` -> handed-over copy (mode ``a``'s rows unchanged)."""
        X = np.asarray(X, float)
        out = X[..., self.src, :]           # fancy indexing: a copy
        for o, terms in self.general:
            ro = terms[0][1].shape[0]
            acc = np.zeros(X.shape[:-2] + (ro,))
            for s, K in terms:
                acc += X[..., s, :K.shape[1]] @ K.T
            out[..., o, :ro] = acc
            out[..., o, ro:] = 0.0
        return out
