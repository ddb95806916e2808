"""A switch between two samples: the observers' restart at the sample that straddles it.

A state-triggered switch (a guard crossed by the continuous state) happens
at an instant ``t* = t_s - delta`` inside a sample interval ``(t_{s-1},
t_s]``, not at a sample. The sample ``s`` then mixes both modes: the plant ran
``t_s - delta - t_{s-1}`` in the old mode ``a`` and ``delta`` in the new mode
``b``. Restarting ``b``'s observers at ``s`` from ``a``'s prediction there (the
hypothesis ``delta = 0``) leaves them a state error of order ``|A_b - A_a|
delta |x|`` (plus the input's effect), which decays only with the observer
time constant: several samples of residual transient, enough to latch a
sensor right after a switch (a resistor stage of a motor starter, the
current 9 A before the switch: a 1 A error on the current estimate).

The exact restart for a hypothesised ``delta`` (zero-order-hold inputs,
``u`` constant over the interval, the discrete-time predictor observers of
``ObserverBank(time="discrete")``): ``a``'s prediction ``xhat_a[s]`` is
propagated *back* by ``delta`` in mode ``a`` to the switching instant, mapped
into ``b`` (continuity, or the model's jump map ``J``), and forward by
``delta`` in mode ``b``::

    x(t*)   = e^{-A_a delta} xhat_a[s] - int_0^delta e^{-A_a r} dr B_a u
    x_b[s]  = e^{A_b delta} J x(t*) + int_0^delta e^{A_b r} dr B_b u

so the restart differs from the ``delta = 0`` one by ``Delta(delta) =
E(delta) xhat_a[s] + F(delta) u``, ``E = e^{A_b delta} J e^{-A_a delta} - J``,
``F = int_0^delta e^{A_b r} dr B_b - e^{A_b delta} J int_0^delta e^{-A_a r} dr
B_a``, projected into each observer's coordinates (``z_o += W_o Delta``).
``xhat_a[s]`` is the least-squares state of mode ``a`` from its observers.

:class:`StraddleMaps` precomputes ``E`` and ``F`` on a grid of ``delta`` (the
midpoints of ``steps`` equal parts of the sample interval);
the switch test (:mod:`diagnosis.switch_test`) picks the ``delta`` that
minimises the same local cost (sum of squared normalised residuals) as the
switching sample itself: a local likelihood between the two modes'
predictions around the straddling sample.

Limits: exact for the discrete-time bank and inputs constant between samples
(the scenarios' steps); not used for a continuous-time bank (its observers
integrate interpolated samples: no sample-exact restart to correct). States
the old mode does not know (no completion) are not corrected.
"""
from __future__ import annotations

import numpy as np

from .discretize import discretize

__all__ = ["StraddleMaps", "STEPS"]

#: Grid of the switching instant inside the straddled interval (fractions of dt).
STEPS = 8

#: StraddleMaps._ef's results by matrices and grid (bounded; cleared when full)
_EF: dict = {}


class StraddleMaps:
    """Restart corrections of a switch ``a -> b`` at ``t_s - delta``, on a grid of ``delta``.

    Parameters
    ----------
    bank : ObserverBank
        A discrete-time bank (``time="discrete"``).
    dt : float
        Sample period (s).
    steps : int
        Grid ``delta_g = (g + 1/2) dt / steps``, ``g = 0 .. steps - 1``: the
        midpoints of ``steps`` equal parts of the interval (``delta = 0`` is
        the plain restart at the sample).
    """

    def __init__(self, bank, dt: float, steps: int = STEPS):
        self.bank, self.dt, self.steps = bank, float(dt), int(steps)
        # midpoints of ``steps`` equal sub-intervals: never exactly on a sample
        # (the sample itself is the plain restart), at most dt / (2 steps) off
        self.deltas = self.dt * (np.arange(self.steps) + 0.5) / self.steps
        self._cache: dict = {}

    def _maps(self, a: int, b: int):
        key = (a, b)
        c = self._cache.get(key)
        if c is not None:
            return c
        bank = self.bank
        na = bank.models[a].A.shape[0]
        src = [o for o, (i, _) in enumerate(bank.pairs) if i == a and bank.observers[o].order]
        tgt = [o for o, (i, _) in enumerate(bank.pairs) if i == b and bank.observers[o].order]
        Wa = (np.vstack([bank.observers[o].part.W for o in src]) if src else np.zeros((0, na)))
        Pa = np.linalg.pinv(Wa) if Wa.size else np.zeros((na, 0))
        J = bank._jumps.get(a, {}).get(b)
        if J is None:
            # continuity: b's states from a's through the union (completion)
            J = bank._select[b] @ bank._complete[a]
        E, F = self._ef(a, b, J, self.deltas)
        orders = [bank.observers[o].order for o in src]
        c = self._cache[key] = (src, orders, Pa, J, E, F, tgt,
                                [bank.observers[o].part.W for o in tgt])
        return c

    def _ef(self, a: int, b: int, J: np.ndarray, deltas) -> tuple[np.ndarray, np.ndarray]:
        """``E(delta)``, ``F(delta)`` (module notes) for each ``delta`` of ``deltas``."""
        ma, mb = self.bank.models[a], self.bank.models[b]
        # 4 matrix exponentials per delta (~0.2 s a run of the paper's
        # system): kept across runs of the same matrices (a campaign builds a
        # new bank per run), the same numbers
        key = tuple(np.ascontiguousarray(x, dtype=float).tobytes() + repr(np.shape(x)).encode()
                    for x in (ma.A, ma.B, mb.A, mb.B, J, np.asarray(deltas, float)))
        hit = _EF.get(key)
        if hit is not None:
            return hit[0].copy(), hit[1].copy()
        E = np.zeros((len(deltas), mb.A.shape[0], ma.A.shape[0]))
        F = np.zeros((len(deltas), mb.A.shape[0], ma.B.shape[1]))
        for g, d in enumerate(deltas):
            if d <= 0:
                continue
            back, gback, _ = discretize(-ma.A, ma.B, float(d), "zoh")
            fwd, gfwd, _ = discretize(mb.A, mb.B, float(d), "zoh")
            E[g] = fwd @ J @ back - J
            F[g] = gfwd - fwd @ J @ gback
        if len(_EF) >= 256:
            _EF.clear()
        _EF[key] = (E.copy(), F.copy())
        return E, F

    def corrections_at(self, a: int, b: int, Xs: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`corrections` on the grid at several samples at once: ``Xs``
        ``(k, N_o, n_pad)``, ``U`` ``(k, p)``; returns ``(k, G, N_o, n_pad)``
        (the same products, batched: the switch test weighs a few samples
        around its best one)."""
        src, orders, Pa, J, E, F, tgt, Wt = self._maps(a, b)
        out = np.zeros((Xs.shape[0], E.shape[0]) + Xs.shape[1:])
        if not src or not tgt:
            return out
        gather = self._gather(a, b, src, orders)
        xa = Xs[:, gather[0], gather[1]] @ Pa.T                          # (k, n_a)
        D = np.einsum("gij,kj->kgi", E, xa) + (np.asarray(U, float) @ F.transpose(0, 2, 1)
                                               ).transpose(1, 0, 2)     # (k, G, n_b)
        for o, W in zip(tgt, Wt):
            out[:, :, o, :W.shape[0]] = D @ W.T
        return out

    def kernel_maps(self, a: int, b: int):
        """The maps of :meth:`corrections_at` as contiguous arrays for
        :func:`diagnosis.straddle_kernels.straddle_costs` (cached): ``(g0, g1,
        Pa^T, E, F, tgt, orders, W)`` with ``W`` ``(len(tgt), r_max, n_b)`` the
        target observers' projections, zero-padded; None when ``a`` or ``b`` has
        no observer with states (every correction is zero)."""
        key = ("kernel", a, b)
        if key in self._cache:
            return self._cache[key]
        src, orders, Pa, J, E, F, tgt, Wt = self._maps(a, b)
        out = None
        if src and tgt:
            g0, g1 = self._gather(a, b, src, orders)
            rmax = max(W.shape[0] for W in Wt)
            Wp = np.zeros((len(tgt), rmax, E.shape[1]))
            for i, W in enumerate(Wt):
                Wp[i, :W.shape[0]] = W
            c = np.ascontiguousarray
            out = (c(g0, dtype=np.int64), c(g1, dtype=np.int64), c(Pa.T, dtype=float),
                   c(E, dtype=float), c(F, dtype=float), c(np.asarray(tgt), dtype=np.int64),
                   c([W.shape[0] for W in Wt], dtype=np.int64), Wp)
        self._cache[key] = out
        return out

    def _gather(self, a: int, b: int, src, orders):
        key = ("gather", a, b)
        g = self._cache.get(key)
        if g is None:
            g = self._cache[key] = (np.array([o for o, r in zip(src, orders) for _ in range(r)],
                                             dtype=np.intp),
                                    np.array([i for r in orders for i in range(r)], dtype=np.intp))
        return g

    def corrections(self, a: int, b: int, Xs: np.ndarray, u: np.ndarray,
                    deltas=None) -> np.ndarray:
        """``(G, N_o, n_pad)``: what to add to the restarted states at ``s`` per ``delta``.

        ``Xs`` ``(N_o, n_pad)``: the stacked observer states at ``s`` (``a``'s
        rows are its prediction there); ``u`` ``(p,)``: the input held over
        the straddled interval (``u[s-1]``); ``deltas`` (s, each in ``[0,
        dt]``): the grid :attr:`deltas` when None. Only ``b``'s observers get
        a correction (the others are handed over from ``b``'s on acceptance).
        """
        src, orders, Pa, J, E, F, tgt, Wt = self._maps(a, b)
        if deltas is not None:
            E, F = self._ef(a, b, J, np.atleast_1d(np.asarray(deltas, float)))
        out = np.zeros((E.shape[0],) + Xs.shape)
        if not src or not tgt:
            return out
        zA = np.concatenate([Xs[o, :r] for o, r in zip(src, orders)])
        xa = Pa @ zA
        D = E @ xa + F @ np.asarray(u, float)                   # (G, n_b)
        for o, W in zip(tgt, Wt):
            out[:, o, :W.shape[0]] = D @ W.T
        return out
