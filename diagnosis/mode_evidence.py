"""Mode evidence from one full-output observer per mode (a multiple-model filter bank).

The bank's residual observers are built to isolate sensors: under DOS,
observer ``O_ij`` reads output ``y_j`` only. Fast enough poles let it absorb
a mismatch of the mode's dynamics into the states ``y_j`` does not measure
(on the paper's motor-pump-tank, at the default poles, the level observer
explains the open valve's outflow by a slower pump): the residuals of both
modes are then nearly equal and say little about the mode. A **full-output
observer** of mode ``i`` (:meth:`ObserverBank.tracker`, reading every
output) has no such freedom: the states it could trade against each other
are measured too, so a wrong mode leaves a bias in its innovations
``e_i = y - C_i xhat_i - D_i u`` of the size of the mismatch over the gain.

:class:`ModeEvidence` runs every mode's tracker **free** on the data (never
reset at a switch: each one is a stable LTI filter of ``(u, y)``, so its
innovations do not depend on the decisions taken, and offline they are
evaluated for the whole record at once). Normalised by their fault-free rms
in their own mode (learnt, :func:`diagnosis.contradiction.learn_bounds`),
their squares give the per-sample evidence of the contradiction test
(:mod:`diagnosis.contradiction`): the log-likelihood ratio of two gaussian
models with the log-variance term left out, as for the residuals.

Notes
-----
Each tracker is stacked as ``m`` blocks of a :class:`~diagnosis.lti.BlockBank`
(block ``(i, j)``: tracker ``i``'s state, output weight ``C_i[j]``, feed-through
``-D_i[j]`` on ``u`` and ``+1`` on ``y_j``): the offline evaluation is the
bank's own vectorised run, the streaming one the same recursion one sample at
a time (the numbers agree to rounding). Trackers start from zero states; the
rules read their evidence only after the learning's start margin.
Limits: a faulty sensor biases every tracker (each reads all outputs), so the
evidence is not used once a sensor is declared faulty.
"""
from __future__ import annotations

import numpy as np

from .lti import BlockBank

__all__ = ["ModeEvidence"]


class ModeEvidence:
    """Innovations of every mode's full-output observer, over a record or sample by sample.

    Parameters
    ----------
    bank : ObserverBank
    dt : float
        Sample period (s).
    """

    def __init__(self, bank, dt: float):
        self.M, self.m, self.p = bank.n_modes, bank.n_outputs, bank.n_inputs
        q = self.p + self.m
        obs = [bank.tracker(i) for i in range(self.M)]
        n = max(1, max(ob.order for ob in obs))
        No = self.M * self.m
        Phi, Ga, Gb = np.zeros((No, n, n)), np.zeros((No, n, q)), np.zeros((No, n, q))
        h, jv = np.zeros((No, n)), np.zeros((No, q))
        orders = []
        for i, ob in enumerate(obs):
            mm = bank.models[i]
            r = ob.order
            if r:
                P_, A_, B_ = bank._discrete(ob, dt)
            V = ob.part.V if r else np.zeros((mm.A.shape[0], 0))
            for j in range(self.m):
                o = i * self.m + j
                orders.append(r)
                if r:
                    Phi[o, :r, :r], Ga[o, :r], Gb[o, :r] = P_, A_, B_
                    h[o, :r] = -(mm.C[j] @ V)
                jv[o, :self.p] = -mm.D[j]
                jv[o, self.p + j] = 1.0
        self.blocks = BlockBank(Phi, Ga, Gb, h, jv, orders=orders)
        self._x = np.zeros((No, n))
        self._w_prev: np.ndarray | None = None

    def rows(self, w: np.ndarray) -> np.ndarray:
        """Innovations ``(N, M, m)`` of the trackers over a record ``w = [u, y]`` ``(N, p + m)``."""
        r, _ = self.blocks.run(np.zeros_like(self._x), np.asarray(w, float))[:2]
        return r.reshape(-1, self.M, self.m)

    def step(self, w: np.ndarray) -> np.ndarray:
        """Innovations ``(M, m)`` at the next sample ``w = [u, y]`` (streaming)."""
        w = np.asarray(w, float)
        if self._w_prev is not None:
            self._x = self.blocks.step(self._x, self._w_prev, w)
        self._w_prev = w
        return self.blocks.output(self._x, w).reshape(self.M, self.m)
