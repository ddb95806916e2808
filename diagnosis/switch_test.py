"""The switch-hypothesis test of the rewind method, and its reference rerun.

Hypothesis "the system switched from the active mode ``a`` to mode ``b`` at
sample ``s`` of the window" (somewhere in ``(t[s-1], t[s]]``): the observers
of ``b`` restart at ``s`` from ``a``'s *prior* estimate there, the state
``a``'s observers reach at ``s`` from the samples up to ``s - 1`` only,
mapped by the bank's hand-over (continuity, or the model's jump map). Its
cost is the sum of squared normalised residuals of the healthy outputs over
the window, ``a``'s before ``s`` and ``b``'s from ``s`` on.

Why the prior: an observer step ``x[s] = Phi x[s-1] + Ga w[s-1] + Gb w[s]``
with a first-order hold (``Gb != 0``) already reads ``y[s]``, a sample of
mode ``b``. When the outputs jump at a switch (per-mode ``C_i``/``D_i``, or
a state jump such as a clutch engaging) ``a``'s estimate at ``s`` is off by
``Gb`` times the jump, and a ``b`` restarted from it cannot explain the data;
restarting ``b`` one sample earlier is no better (its own step over ``(s-1,
s]`` then reads ``y[s-1]`` of mode ``a``). The prior replaces ``y[s]`` by
``y[s-1]`` in that one step (:meth:`SwitchTest.prior`): what it leaves is
``Gb (y[s] - y[s-1])`` of a continuous output, of order ``|L| dt^2 |dy/dt| / 2``.
For a predictor-form observer (``Gb`` = 0 on ``y``) the prior is the state
itself. The best
hypothesis is accepted when ``b`` explains the current sample and the cost is
below ``gain`` times the cost of staying in ``a`` and lower by ``evidence``,
or lower by ``strong_evidence`` whatever the ratio (noise), or when the
automaton's guard into ``b`` holds and the residuals do not argue against it
(cost higher by at most ``evidence``).

**Between two samples.** A state-triggered switch happens inside an
interval ``(t[s-1], t[s]]``; the sample ``s`` mixes both modes. For the best
``s`` of each mode ``b`` (and its neighbours, and the sample where the
automaton's guard into ``b`` started to hold) the test also weighs the
hypotheses "switched at ``t[s] - delta``" on a grid of ``delta`` inside the
interval, ``b`` restarted by the mixed-mode step (``a``'s prediction
propagated back by ``delta`` in ``a``, forward in ``b``,
:mod:`diagnosis.straddle`), by the same cost: a local likelihood of the
switching instant between the two modes' predictions. The accepted switch's
``onset`` is that instant (:attr:`SwitchTest.delta` before ``t[s]``).

**Taken on the guard's word.** When the automaton's guard into ``b`` holds
(on the active mode's predicted outputs, :mod:`diagnosis.guards`) and the
residuals alone do not decide, the switch is placed at the sample where
that guard started to hold, not at the least cost over the window (in noise
that minimum can sit anywhere).

Two evaluations give the same numbers up to rounding:

* :meth:`SwitchTest.superposition` (the fast path): the bank is LTI over the
  window, so the restarted observer is the running observer plus the free
  response of the state difference, one product per observer with cached
  powers ``h Phi^d``;
* :meth:`SwitchTest.rerun` (the reference, selected by ``reference=True``):
  the observers of ``b`` rerun from ``a``'s state, convolution written out.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from bondgraph import compiled

from .straddle import StraddleMaps

__all__ = ["SwitchTest", "ONE_CALL_STRADDLE"]

#: Whether the compiled switch test of a bank with straddle maps weighs every
#: hypothesis in one call (:func:`diagnosis.straddle_kernels.switch_straddle`);
#: False: one call per target mode and per refinement, every restart's terms
#: summed (the reference: the same decisions, states and accepted cost to the bit; tests).
ONE_CALL_STRADDLE = True


class SwitchTest:
    """Switch-hypothesis test over a window of observer states.

    Parameters
    ----------
    bank : ObserverBank
    blocks : diagnosis.lti.BlockBank
        The bank's discrete observers at the data's sample period.
    T : (M, m) array
        Thresholds.
    opts : Options
        ``gain``, ``evidence``, ``strong_evidence`` are read.
    H : int
        Window length in samples (the longest window is ``H + 1`` samples).
    reference : bool
        Evaluate every hypothesis by rerunning the observers (tests only).
    """

    def __init__(self, bank, blocks, T, opts, H: int, *, reference: bool = False,
                 dt: float | None = None):
        self.bank, self.blocks, self.T, self.opts, self.H = bank, blocks, T, opts, H
        self.reference = reference
        #: the switching instant inside the straddled sample interval
        #: (:mod:`diagnosis.straddle`): discrete-time banks only
        self.straddle = (StraddleMaps(bank, dt) if dt is not None
                         and getattr(bank, "time", None) == "discrete" else None)
        #: after an accepted hypothesis: how long before its sample ``s`` the
        #: switch happened (s, 0 <= delta <= dt), and the restart correction
        self.delta = 0.0
        self._corr: dict = {}
        self.M, self.m = bank.n_modes, bank.n_outputs
        self._lag_cache: dict = {}
        self._hp_cache: np.ndarray | None = None
        self._gram_cache: tuple[np.ndarray, np.ndarray] | None = None
        self._pw_cache: np.ndarray | None = None
        self._gby: np.ndarray | bool | None = None
        self._target_cache: dict = {}
        self._obs_cache: dict = {}
        self._bound_cache: dict = {}
        self._rk = None             # diagnosis.rewind_kernels, imported on first compiled use
        self._sk: Any = None        # diagnosis.straddle_kernels, likewise
        #: the test under way was fired by the trigger (not by a fresh alarm):
        #: :meth:`bound` includes ``test_bound`` (set by the rewind core)
        self.gate = False
        #: after a call: some hypothesis explains the last sample (every used
        #: residual within its threshold) at a lower cost than staying, won or not
        self.explains = False
        #: whether the compiled path runs: None asks
        #: :func:`bondgraph.compiled.enabled` at each call; the offline driver
        #: sets it once per record (it reads the environment: ~1.5 % of a
        #: noisy PWM converter's run, asked at every test)
        self.kernels: bool | None = None

    def __call__(self, a: int, ja: np.ndarray, Xw: np.ndarray, ww: np.ndarray, guard_now=()):
        """The best accepted hypothesis and the observer states at the window's end.

        ``a`` is the active mode, ``ja`` the healthy outputs it monitors,
        ``Xw`` (L, N_o, n) the observer states and ``ww`` (L, q) the inputs
        ``[u, y]`` of the window, ``guard_now`` the modes whose guard from
        ``a`` holds now. Returns ``((cost, b, s, by_prior), X)`` or None.
        """
        self.explains = False
        self._corr = {}
        self.delta = 0.0
        if self.reference:
            found = self.rerun(a, ja, Xw, ww, guard_now)
        else:
            found = self.superposition(a, ja, Xw, ww, guard_now)
        if found is not None:
            _, b, s, _ = found[0]
            c = self._corr.get(b, {}).get(s)
            self.delta = 0.0 if c is None else c[0]
        return found

    # -- fast path ---------------------------------------------------------
    def superposition(self, a, ja, Xw, ww, guard_now=()):
        """Every hypothesis by superposition (no rerun of the inputs).

        Notes
        -----
        The bank is LTI over the window (no reset inside it), so observer
        ``b`` restarted at ``s`` from ``a``'s state ``X_a[s]`` differs from
        the running observer ``b`` only by the free response of the state
        difference: ``xb_s[tau] = X_b[tau] + Phi_b^(tau-s) (X_a[s] - X_b[s])``
        and ``r_b[s, tau] = r_b[tau] + h_b Phi_b^(tau-s) (X_a[s] - X_b[s])``
        for ``tau >= s``. With the cached powers ``h Phi^d`` this is one
        ``(L, n) x (n, L)`` product per observer and a gather; the input
        convolution of :meth:`rerun` (same numbers up to rounding) is not
        needed.
        """
        kern = self.kernels
        if compiled.enabled() if kern is None else kern:
            return self._compiled(a, ja, Xw, ww, guard_now)
        bank, B = self.bank, self.blocks
        oa = bank.index[a]
        L = Xw.shape[0]
        oa_j = oa[ja]
        R = np.einsum("lon,on->lo", Xw, B.h) + ww @ B.j.T                # (L, N_o)
        za2 = ((R[:, oa_j] / self.T[a, ja]) ** 2).sum(axis=1)
        stay = za2.sum()
        if not guard_now and stay <= self.bound(a):
            # every cost is >= 0: no hypothesis can gain more than ``stay``;
            # or ``a`` explains the window as well as fault-free data do
            return None
        prefix = np.concatenate([[0.0], np.cumsum(za2)])
        hp = self._hp()
        Dc, valid, ar = self._lags(L)
        Xp = self.prior(Xw, ww)
        Xh = bank.handover(Xp, a)             # every other mode restarted from a's estimate
        best = None
        for b in range(self.M):
            ob = bank.index[b]
            if b == a or np.any(ob[ja] < 0):
                continue
            ob_j = ob[ja]
            delta = (Xh[:, ob_j] - Xw[:, ob_j]).transpose(1, 2, 0)         # (o, n, s)
            Q = np.matmul(hp[ob_j, :L], delta)                            # (o, d, s)
            rb = R[:, ob_j].T[:, None, :] + Q[:, Dc, ar]                   # (o, s, tau)
            zb2 = (rb / self.T[b, ja][:, None, None]) ** 2
            zb2 *= valid
            cost = prefix[:L] + zb2.sum(axis=(0, 2))
            zlast = zb2[:, :, -1].max(axis=0)
            cost, zlast = self.between(a, b, ja, rb, cost, zlast, prefix, Xp, ww, guard_now)
            best = self.better(best, b, cost, stay, zlast, guard_now)
        if best is None:
            return None
        return best, self._restarted(best, a, Xw, Xh)

    def _restarted(self, best, a, Xw, Xh) -> np.ndarray:
        """Observer states at the window's end after the switch ``best`` (superposition)."""
        _, b, s, _ = best
        L = Xw.shape[0]
        X = Xw[-1].copy()
        obs = self._shared_obs(a, b)
        X[obs] += np.einsum("onm,om->on", self._powers()[obs, L - 1 - s],
                            Xh[s, obs] - Xw[s, obs] + self.correction(b, s, obs))
        return X

    def _shared_obs(self, a: int, b: int) -> np.ndarray:
        """Observers of ``b`` at the outputs both ``a`` and ``b`` observe (cached)."""
        key = (a, b)
        obs = self._obs_cache.get(key)
        if obs is None:
            idx = self.bank.index
            sel = [j for j in range(self.m) if idx[a, j] >= 0 and idx[b, j] >= 0]
            obs = self._obs_cache[key] = idx[b, sel]
        return obs

    # -- compiled fast path ----------------------------------------------------
    def _compiled(self, a, ja, Xw, ww, guard_now=()):
        """:meth:`superposition` with its sums compiled (:func:`diagnosis.rewind_kernels.restart_costs`).

        The same hypotheses, costs (to rounding) and acceptance rules; no
        ``(o, s, tau)`` array, and the straddle refinement of the few samples
        around each mode's best one in one compiled call per mode
        (:func:`diagnosis.straddle_kernels.straddle_costs`). With straddle
        maps (discrete-time banks: the noisy scenarios' switch test) every
        target's costs, refinement and acceptance in one compiled call
        (:func:`diagnosis.straddle_kernels.switch_straddle`; with a hand-over
        of pure copies the window's rows too): the restart costs ranked in
        closed form over a finite window and every cost the decision reads
        summed term by term, so the same decision and costs read as those
        per-target calls (:data:`ONE_CALL_STRADDLE` False) to the bit.
        """
        rk = self._rk
        if rk is None:
            from . import rewind_kernels as rk

            self._rk = rk
        bank = self.bank
        L = Xw.shape[0]
        targets, oa_j, Ta, h, j = self._targets(a, ja)
        if self.straddle is None:
            one = self._one_call(rk, a, ja)
            if one is not None:
                # every sum of the test in one compiled call (same numbers to rounding)
                tob, tTb, program, gby = one
                stay, Xh, costs, zlasts, dl = rk.switch_window(
                    Xw, ww, h, j, oa_j, Ta, self.bound(a), bool(guard_now), gby,
                    bank.n_inputs, program, self._hp(), tob, tTb)
                if Xh is None:
                    return None
                best = None
                for i, (b, _, _) in enumerate(targets):
                    best = self.better(best, b, costs[i], stay, zlasts[i], guard_now)
                if best is None:
                    return None
                # (no straddle: no restart correction) as _restarted, compiled
                s_ = best[2]
                return best, rk.restarted_state(Xw[-1], self._powers(), self._shared_obs(a, best[1]),
                                                L - 1 - s_, dl[s_])
        pack = (self._straddle_pack(rk, a, ja) if self.straddle is not None and ONE_CALL_STRADDLE
                else None)
        if pack is not None and pack[7] is not None:
            # ... and the window's rows, the cost of staying and the hand-over
            # (pure copies, no prior correction) in the same call
            o = self.opts
            Xh, res = self._sk.switch_straddle_copies(
                Xw, ww, h, j, oa_j, Ta, self.bound(a), bool(guard_now), pack, guard_now,
                o.gain, o.evidence, o.strong_evidence)
            if res is None:
                return None
            return self._taken(a, Xw, Xh, *res)
        R, prefix = rk.window_rows(Xw, ww, h, j, oa_j, Ta)              # (L, N_o), (L + 1,)
        stay = prefix[-1]
        if not guard_now and stay <= self.bound(a):
            return None
        hp = self._hp()
        Xp = self.prior(Xw, ww)
        Xh = bank.handover(Xp, a)
        dl = Xh - Xw                                                       # (s, N_o, n)
        if pack is not None:
            # every target's costs, refinement and acceptance in one compiled
            # call (the same operations in the same order)
            o = self.opts
            return self._taken(a, Xw, Xh, *self._sk.switch_straddle(
                R, prefix, dl, Xp, ww, pack, guard_now, o.gain, o.evidence, o.strong_evidence))
        starts = np.arange(L)
        best = None
        for b, ob_j, Tb in targets:
            cost, zlast = rk.restart_costs(R, hp, ob_j, Tb, starts, dl, prefix[:L])
            if self.straddle is not None and L >= 2:
                self._between_compiled(rk, a, b, ob_j, Tb, R, dl, hp, cost, zlast, prefix, Xp,
                                       ww, guard_now)
            best = self.better(best, b, cost, stay, zlast, guard_now)
        if best is None:
            return None
        return best, self._restarted(best, a, Xw, Xh)

    def _taken(self, a, Xw, Xh, best, explains, refined):
        """The result of :func:`diagnosis.straddle_kernels.switch_straddle`
        as :meth:`_compiled` returns it (its refinement kept for :meth:`correction`)."""
        self.explains = explains
        if best is None:
            return None
        assert self.straddle is not None
        b, s = best[1], best[2]
        self._corr = {b: {} if refined is None else
                      {s: (float(self.straddle.deltas[refined[0]]), refined[1])}}
        # (numpy's products, as the per-target path: the same states to the bit)
        return best, self._restarted(best, a, Xw, Xh)

    def _straddle_pack(self, rk, a: int, ja: np.ndarray) -> tuple:
        """What :func:`diagnosis.straddle_kernels.switch_straddle` reads of the
        targets of ``a`` with the used outputs ``ja`` (cached): their modes,
        observers and thresholds, their straddle maps packed, the number of
        modes; then the hand-over's sources when it is pure copies and the
        observers do not read the new sample (else None), and the powers
        ``h Phi^d``, the observers' ``Phi`` and the Gram sums of the powers and
        of their absolute values
        (:meth:`_gram`) (:func:`~diagnosis.straddle_kernels.switch_straddle_copies`)."""
        key = ("straddle", a, ja.tobytes())
        c = self._target_cache.get(key)
        if c is not None:
            return c
        assert self.straddle is not None
        if self._sk is None:
            from . import straddle_kernels

            self._sk = straddle_kernels
        from .straddle_kernels import pack_targets

        targets = self._targets(a, ja)[0]
        o = len(ja)
        tb = np.array([t[0] for t in targets], dtype=np.int64)
        tob = np.ascontiguousarray(np.array([t[1] for t in targets], dtype=np.int64)
                                   .reshape(len(targets), o))
        tTb = np.ascontiguousarray(np.array([t[2] for t in targets], dtype=float)
                                   .reshape(len(targets), o))
        B = self.blocks
        if self._gby is None:
            self.prior(np.zeros((2, B.n_blocks, B.n)), np.zeros((2, B.Gb.shape[2])))
        self.bank.handover(np.zeros((1, B.n_blocks, B.n)), a)          # builds the map
        prog = rk.handover_program(getattr(self.bank, "_handover", {}).get(a), B.n)
        src = (prog[0] if prog is not None and not prog[1].size and self._gby is False
               else None)
        c = self._target_cache[key] = (tb, tob, tTb, *pack_targets(self.straddle, a, tb.tolist()),
                                       self.M, src, self._hp(),
                                       np.ascontiguousarray(B.Phi, dtype=float), *self._gram())
        return c

    def _one_call(self, rk, a: int, ja: np.ndarray):
        """``(tob, tTb, program, gby)`` of :func:`diagnosis.rewind_kernels.switch_window`
        for ``a`` and the used outputs ``ja`` (cached), None when the bank's
        hand-over is not a :class:`~diagnosis.handover.HandoverMap`."""
        key = ("one", a, ja.tobytes())
        c = self._target_cache.get(key, False)
        if c is not False:
            return c
        targets = self._targets(a, ja)[0]
        B = self.blocks
        n = B.n
        if self._gby is None:
            self.prior(np.zeros((1, B.n_blocks, n)), np.zeros((1, B.Gb.shape[2])))
        gby = None if self._gby is False else np.ascontiguousarray(self._gby, dtype=float)
        bank = self.bank
        bank.handover(np.zeros((1, B.n_blocks, n)), a)          # builds the map
        hmap = getattr(bank, "_handover", {}).get(a)
        program = None if hmap is None else rk.handover_program(hmap, n)
        if program is None:
            c = None
        else:
            o = len(ja)
            tob = np.ascontiguousarray(np.array([t[1] for t in targets], dtype=np.int64)
                                       .reshape(len(targets), o))
            tTb = np.ascontiguousarray(np.array([t[2] for t in targets], dtype=float)
                                       .reshape(len(targets), o))
            c = (tob, tTb, program, gby)
        self._target_cache[key] = c
        return c

    def _between_compiled(self, rk, a, b, ob_j, Tb, R, dl, hp, cost, zlast, prefix, Xp, ww,
                          guard_now) -> None:
        """:meth:`between` (in place on ``cost``, ``zlast``) with compiled sums, the samples batched."""
        assert self.straddle is not None
        L = cost.shape[0]
        s0 = int(np.argmin(cost))
        around = {s0 - 1, s0, s0 + 1}
        sc = _crossing(guard_now, b, L)
        if sc is not None:
            around.add(sc)
        ss = [s for s in sorted(around) if 1 <= s < L]
        found: dict = {}
        self._corr[b] = found
        if not ss:
            return
        maps = self.straddle.kernel_maps(a, b)
        if maps is None:
            return          # every correction is zero: no refined hypothesis costs less
        sk = self._sk
        if sk is None:
            from . import straddle_kernels as sk

            self._sk = sk
        sa = np.array(ss)
        p = self.bank.n_inputs
        # corrections (k, G, N_o, n), costs and each sample's best delta in one call
        D, c, zl, gs = sk.straddle_costs(R, hp, ob_j, Tb, sa, dl, prefix, Xp, ww[sa - 1, :p],
                                         maps)
        for i, s in enumerate(ss):
            g = int(gs[i])
            if c[i, g] < cost[s]:
                cost[s], zlast[s] = c[i, g], float(zl[i, g])
                found[s] = (float(self.straddle.deltas[g]), D[i, g])

    def _targets(self, a: int, ja: np.ndarray):
        """``([(b, ob_j, T_b)], oa_j, T_a, h, j)`` of the used outputs ``ja`` (cached per ``a``, ``ja``)."""
        key = (a, ja.tobytes())
        c = self._target_cache.get(key)
        if c is None:
            idx = self.bank.index
            out = [(b, np.ascontiguousarray(idx[b][ja], dtype=np.int64),
                    np.ascontiguousarray(self.T[b, ja], dtype=float))
                   for b in range(self.M) if b != a and not np.any(idx[b][ja] < 0)]
            B = self.blocks
            c = self._target_cache[key] = (
                out, np.ascontiguousarray(idx[a][ja], dtype=np.int64),
                np.ascontiguousarray(self.T[a, ja], dtype=float),
                np.ascontiguousarray(B.h, dtype=float), np.ascontiguousarray(B.j, dtype=float))
        return c

    # -- reference -----------------------------------------------------------
    def rerun(self, a, ja, Xw, ww, guard_now=()):
        """Reference of :meth:`superposition`: the observers of ``b`` rerun from ``a``'s state.

        Notes
        -----
        With ``g[l] = Ga w[l] + Gb w[l+1]``, observer ``b`` restarted at ``s``
        from ``a``'s state ``X_a[s]`` has, for ``tau >= s``, the residual
        ``r_b[s, tau] = h Phi^(tau-s) X_a[s] + sum_{l=s}^{tau-1} h Phi^(tau-1-l)
        g[l] + j w[tau]``: one (L, L) array per observer from the powers
        ``h Phi^d``, a reversed cumulative sum for the convolution, no loop.
        """
        bank, B = self.bank, self.blocks
        L = Xw.shape[0]
        oa = bank.index[a]
        ra = np.einsum("lon,on->lo", Xw[:, oa[ja]], B.h[oa[ja]]) + ww @ B.j[oa[ja]].T
        za2 = ((ra / self.T[a, ja]) ** 2).sum(axis=1)
        stay = za2.sum()
        if not guard_now and stay > min(self.opts.evidence, self.opts.strong_evidence) \
                and stay <= self.bound(a):
            return None             # as superposition: a explains it as fault-free data do
        prefix = np.concatenate([[0.0], np.cumsum(za2)])
        hp = self._hp()
        tau = np.arange(L)
        D = tau[None, :] - tau[:, None]                     # D[s, tau] = tau - s
        valid = D >= 0
        Dc = np.clip(D, 0, None)
        Dg = D - 1                                          # tau - 1 - l, as D[l, tau] - 1
        Dgc = np.clip(Dg, 0, None)
        gmask = Dg[:-1] >= 0
        Xh = bank.handover(self.prior(Xw, ww), a)     # b restarted from a's prior estimate
        best = None
        for b in range(self.M):
            ob = bank.index[b]
            if b == a or np.any(ob[ja] < 0):
                continue
            ob_j = ob[ja]
            # every used output at once: (outputs, s, tau) arrays
            g = (np.einsum("lq,onq->oln", ww[:-1], B.Ga[ob_j])
                 + np.einsum("lq,onq->oln", ww[1:], B.Gb[ob_j]))           # (o, L-1, n)
            P = hp[ob_j]                                                   # (o, H+1, n)
            free = np.einsum("osdn,osn->osd", P[:, Dc], Xh[:, ob_j].transpose(1, 0, 2))
            Gm = np.zeros((len(ja), L, L))
            if L > 1:
                Gm[:, :-1] = np.einsum("oldn,oln->old", P[:, Dgc[:-1]], g) * gmask[None]
            S = np.cumsum(Gm[:, ::-1], axis=1)[:, ::-1]                     # sum over l >= s
            rb = free + S + (ww @ B.j[ob_j].T).T[:, None, :]
            zb2 = np.where(valid[None], (rb / self.T[b, ja][:, None, None]) ** 2, 0.0)
            cost = prefix[:L] + zb2.sum(axis=(0, 2))
            zlast = zb2[:, :, -1].max(axis=0)
            cost, zlast = self.between(a, b, ja, rb, cost, zlast, prefix, Xh, ww, guard_now)
            best = self.better(best, b, cost, stay, zlast, guard_now)
        if best is None:
            return None
        _, b, s, _ = best
        X = Xw[-1].copy()
        sel = [j for j in range(self.m) if oa[j] >= 0 and bank.index[b, j] >= 0]
        obs = bank.index[b, sel]
        C = Xh[s, obs] + self.correction(b, s, obs)
        for tau_ in range(s + 1, L):
            C = (np.einsum("onm,om->on", B.Phi[obs], C) + B.Ga[obs] @ ww[tau_ - 1]
                 + B.Gb[obs] @ ww[tau_])
        X[obs] = C
        return best, X

    # -- shared by both paths -------------------------------------------------
    def between(self, a, b, ja, rb, cost, zlast, prefix, Xp, ww, guard_now=()):
        """``cost`` and ``zlast`` with the switching instant refined inside the straddled interval.

        For the best sample ``s*`` of mode ``b`` and its neighbours ``s``,
        the hypotheses "switched at ``t_s - delta``" for ``delta`` on the
        grid of :class:`~diagnosis.straddle.StraddleMaps` (the restart of
        ``b``'s observers corrected by the mixed-mode step): where one costs
        less than the plain restart at ``s``, ``cost[s]`` and ``zlast[s]``
        take its values and ``(s, delta, correction)`` is kept for ``b``
        (:meth:`correction`). ``rb`` ``(o, s, tau)``: the residuals of
        ``b``'s used observers restarted at each ``s`` (zero before it);
        ``Xp`` the window's states ``a``'s observers' rows of which are
        ``a``'s prior estimate.
        """
        if self.straddle is None:
            return cost, zlast
        L = cost.shape[0]
        if L < 2:
            return cost, zlast
        bank, p = self.bank, self.bank.n_inputs
        ob_j = bank.index[b][ja]
        hpw = self._hp()
        s0 = int(np.argmin(cost))
        around = {s0 - 1, s0, s0 + 1}
        sc = _crossing(guard_now, b, L)
        if sc is not None:
            around.add(sc)
        cost, zlast = cost.copy(), zlast.copy()
        found: dict = {}
        for s in sorted(around):
            if s < 1 or s >= L:
                continue
            D = self.straddle.corrections(a, b, Xp[s], ww[s - 1, :p])     # (g, N_o, n)
            n_ = L - s
            extra = np.einsum("odn,gon->god", hpw[ob_j, :n_], D[:, ob_j])  # (g, o, d)
            r = rb[:, s, s:][None] + extra
            z2 = (r / self.T[b, ja][None, :, None]) ** 2
            c = prefix[s] + z2.sum(axis=(1, 2))
            g = int(np.argmin(c))
            if c[g] < cost[s]:
                cost[s], zlast[s] = c[g], float(z2[g, :, -1].max())
                found[s] = (float(self.straddle.deltas[g]), D[g])
        self._corr[b] = found
        return cost, zlast

    def correction(self, b: int, s: int, obs) -> np.ndarray | float:
        """Restart correction of observers ``obs`` (of ``b``) for the refined hypothesis at ``s`` (or 0)."""
        c = self._corr.get(b, {}).get(s)
        if c is None:
            return 0.0
        return c[1][obs]

    def bound(self, a: int, gate: bool | None = None) -> float:
        """Cost of staying in ``a`` at or below which no switch is tested (no guard prior).

        ``gate`` (default :attr:`gate`): a test the trigger fired, which
        ``test_bound`` also gates (:class:`~diagnosis.options.Options`)."""
        o = self.opts
        g = self.gate if gate is None else gate
        sb, tb = o.stay_bound, o.test_bound
        key = (a, bool(g))
        c = self._bound_cache.get(key)
        # (per mode and gate, for these options: they are frozen, so every field
        # the bound reads is the cached one's)
        if c is not None and c[0] is o:
            return c[1]
        b = min(o.evidence, o.strong_evidence)
        if sb is not None:
            b = max(b, float(np.asarray(sb, float).reshape(-1)[a]))
        if g and tb is not None:
            b = max(b, float(np.asarray(tb, float).reshape(-1)[a]))
        self._bound_cache[key] = (o, b)
        return b

    def prior(self, Xw: np.ndarray, ww: np.ndarray) -> np.ndarray:
        """Observer states at each sample of the window before they read that sample's ``y``.

        ``Xw[s] - Gb_y (y[s] - y[s-1])``: the step into ``s`` with ``y[s]``
        held at ``y[s-1]`` (the first row is kept as it is). Equal to ``Xw``
        for observers whose step does not read the new sample (``Gb`` = 0).
        """
        B, p = self.blocks, self.bank.n_inputs
        if self._gby is None:
            g = B.Gb[:, :, p:]
            self._gby = g if np.any(g) else False
        if self._gby is False or Xw.shape[0] < 2:
            return Xw
        Xp = Xw.copy()
        Xp[1:] -= np.einsum("onm,lm->lon", self._gby, np.diff(ww[:, p:], axis=0))
        return Xp

    def better(self, best, b: int, cost: np.ndarray, stay: float, zlast: np.ndarray, guard_now):
        """``best`` or the hypothesis "switch to mode b at the argmin of ``cost``" if it wins.

        ``best`` is ``(cost, mode, start, weak)`` or None; ``zlast`` the largest
        normalised squared residual at the last sample per start.
        """
        o = self.opts
        s = int(np.argmin(cost))
        gain = stay - cost[s]
        if gain > 0 and zlast[s] <= 1.0:
            self.explains = True
        fast = cost[s] < o.gain * stay and gain > o.evidence
        # the automaton's guard holds on the predicted outputs right now:
        # take its switch unless the residuals argue against it
        strong = fast or gain > o.strong_evidence
        if not strong and b in guard_now:
            # the switch is dated where the guard's prediction crossed
            # (diagnosis.guards), not where noise puts the least cost
            sc = _crossing(guard_now, b, cost.shape[0])
            if sc is not None:
                s = sc
                gain = stay - cost[s]
        prior = b in guard_now and gain > -o.evidence
        if (strong or prior) and zlast[s] <= 1.0 and (best is None or cost[s] < best[0]):
            return (cost[s], b, s, not strong)
        return best

    def _hp(self) -> np.ndarray:
        """``h_o Phi_o^d`` for every observer and ``d = 0 .. H`` (cached)."""
        if self._hp_cache is None:
            B = self.blocks
            out = np.empty((B.n_blocks, self.H + 1, B.n))
            v = B.h.copy()
            for d in range(self.H + 1):
                out[:, d] = v
                v = np.einsum("on,onm->om", v, B.Phi)
            self._hp_cache = out
        return self._hp_cache

    def _gram(self) -> tuple[np.ndarray, np.ndarray]:
        """``G[o, m] = sum_{d < m} (h_o Phi_o^d)' (h_o Phi_o^d)`` for ``m = 0 .. H + 1``,
        ``(N_o, H + 2, n, n)``, and the same sums of ``|h_o Phi_o^d|`` (cached): a
        restart's sum of squares in closed form and the size of its rounding
        (:func:`diagnosis.straddle_kernels._quad_cost`)."""
        if self._gram_cache is None:
            from .straddle_kernels import gram

            hp = self._hp()
            self._gram_cache = (gram(hp), gram(np.abs(hp)))
        return self._gram_cache

    def _lags(self, L: int):
        """``(tau - s)`` clipped at 0, the mask ``tau >= s`` and the column of ``s``, (L, L)."""
        c = self._lag_cache.get(L)
        if c is None:
            tau = np.arange(L)
            D = tau[None, :] - tau[:, None]
            c = self._lag_cache[L] = (np.clip(D, 0, None), (D >= 0).astype(float),
                                      np.broadcast_to(tau[:, None], (L, L)))
        return c

    def _powers(self) -> np.ndarray:
        """``Phi_o^d`` for every observer and ``d = 0 .. H`` (cached)."""
        if self._pw_cache is None:
            B = self.blocks
            out = np.empty((B.n_blocks, self.H + 1, B.n, B.n))
            out[:, 0] = np.eye(B.n)
            for d in range(1, self.H + 1):
                out[:, d] = np.matmul(B.Phi, out[:, d - 1])
            self._pw_cache = out
        return self._pw_cache


def _crossing(guard_now, b: int, L: int) -> int | None:
    """Window sample where the guard into ``b`` started to hold (``guard_now``
    maps a mode to it, or to None), if inside a window of ``L`` samples."""
    if not isinstance(guard_now, dict):
        return None
    sc = guard_now.get(b)
    if sc is None or not 0 <= sc < L:
        return None
    return int(sc)
