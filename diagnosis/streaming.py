"""Sample-by-sample diagnosis with any registered decision method.

:class:`Stream` advances the stacked observers one sample at a time (the
plain recursion of the offline evaluation, as one dense map) and hands the
residuals to the method's :class:`~diagnosis.methods.Stepper`; it gives the
numbers of :meth:`ObserverBank.run` (residuals to rounding, the same
decisions).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from .carried import fold_carried
from .methods import get_method
from .options import Options
from .result import DiagnosisResult, build_result
from .rewind import RewindCore

__all__ = ["Stream", "RewindStepper"]


class _Times:
    # t[k] without building an array of every past sample time
    def __init__(self, t0, dt):
        self.t0, self.dt = t0, dt

    def __getitem__(self, k):
        return self.t0 + k * self.dt


class RewindStepper:
    """The rewind method's per-sample decisions (:meth:`RewindCore.decide`)."""

    def __init__(self, bank, dt, T, *, mode0=None, options=None, reference: bool = False):
        self.core = RewindCore(bank, dt, T, options or Options(), mode0, reference=reference)
        self.history = self.core.H
        self._p = bank.n_inputs
        # the windowed test: the last Nw residual rows since the last reset
        # and their running sum (O(1) per sample)
        self._rows: deque = deque()
        self._sum = None
        self._since = 0                 # samples since the last reset, this one included
        # the parity test: the last N rows of [u, y] since the last reset, and
        # the samples since a guard last nearly held
        self._w: deque = deque(maxlen=max(1, self.core.parity.length)
                               if self.core.parity is not None else 1)
        self._quiet = 0


    def step(self, k, times, r, z, sig, X, w, window):
        core = self.core
        # the guards read the active mode's predictions (diagnosis.guards)
        clear = core.guard_row(core.guard_outputs(np.asarray(w[self._p:])[None],
                                                  np.asarray(r, float)[None])[0].tolist())
        zw = None
        if core.Nw:
            rr = np.nan_to_num(np.asarray(r, float), nan=0.0)
            self._rows.append(rr)
            self._sum = rr.copy() if self._sum is None else self._sum + rr
            self._since += 1
            if len(self._rows) > core.Nw:
                self._sum -= self._rows.popleft()
            if (len(self._rows) == core.Nw and self._since - 1 >= core.window_start()
                    and k >= core.start_settle):
                if k % core.Nw == 0:        # no drift of the running sum
                    self._sum = np.sum(self._rows, axis=0)
                zw = np.abs(self._sum / core.Nw) / core.Tw
                zw[~core.bank.monitored] = np.nan
            else:
                zw = np.full(r.shape, np.nan)
        cs = core.carried
        if cs is not None:
            # the carried CUSUM (diagnosis.carried), one row, as offline
            ra = np.asarray(r, float)[core.a if core.a is not None else 0][None]
            G = cs.rows(ra, core.a, k)
            cs.commit(k, G)
            zw = fold_carried(zw if zw is None else zw[None], cs.ratio(G),
                              core.bank.monitored)[0]
        zb = None
        pt = core.parity
        if pt is not None:
            self._w.append(np.asarray(w, float))
            nt = core.n_tr
            # on the measured outputs, as the offline driver's 'quiet'
            cm = core.guard_row(np.asarray(w[self._p:], float).tolist()) if nt else ()
            band = nt and any(n and not c for n, c in zip(cm[nt:2 * nt], cm[:nt]))
            self._quiet = 0 if band else self._quiet + 1
            zb = np.full((core.M, core.m), np.nan)
            if len(self._w) == pt.length and self._quiet >= pt.length:
                W = np.array(self._w)
                for i in range(core.M):
                    zb[i] = pt.estimates(W, i, self._p)[0]
        if core.evidence is not None:
            # the contradiction test's full-output observers, one step
            e = core.evidence.step(w)
            if np.isinf(z).any():
                e = np.full_like(e, np.nan)       # a missing sample: no evidence
            core.ev_rows = lambda k0, k1, e=e: e[None]
        out = core.decide(k, times, z, clear, window, zw,
                          None if zb is None else core.parity_fire(zb[None])[0])
        if out[2] is not None:
            self._rows.clear()          # the window restarts with the observers
            self._sum = None
            self._since = 0
            self._w.clear()
        return out

    def events(self):
        c = self.core
        return sorted(c.isolated), list(c.switches), list(c.faults)


class Stream:
    """Sample-by-sample diagnosis with the numbers of :meth:`ObserverBank.run`.

    Use ``step(u_k, y_k)`` for each new sample; it returns ``(residuals (M, m),
    alarms (m,), mode or None)``. ``result()`` assembles a
    :class:`DiagnosisResult` of everything seen so far.
    """

    def __init__(self, bank, dt, T, method, t0, x0, mode0, options):
        self.bank, self.dt, self.T = bank, dt, T
        self.method = method
        self.stepper = get_method(method).stepper(bank, dt, T, mode0=mode0, options=options)
        self.blocks = B = bank.blocks(dt)
        self.k = 0
        self.t0 = t0
        self.X = bank.initial_states(x0)
        self.w_prev = None
        self._hist = self.stepper.history
        self._buf: deque = deque(maxlen=self._hist + 1)
        self._y_last = np.zeros(bank.n_outputs)
        self._R, self._A, self._E, self._t, self._S = [], [], [], [], []
        # The stacked blocks as one dense map [x; w_prev; w] -> x_next and
        # [x; w] -> r: two small products per sample instead of einsums
        # (block-diagonal zeros add exact zeros; same numbers up to rounding).
        No, n, q = B.n_blocks, B.n, B.q
        Phi = np.zeros((No * n, No * n))
        Hd = np.zeros((No, No * n))
        for o in range(No):
            Phi[o * n:(o + 1) * n, o * n:(o + 1) * n] = B.Phi[o]
            Hd[o, o * n:(o + 1) * n] = B.h[o]
        self._step_map = np.hstack([Phi, B.Ga.reshape(No * n, q), B.Gb.reshape(No * n, q)])
        self._out_map = np.hstack([Hd, B.j])
        self._times = _Times(t0, dt)
        self._grid = bank.monitored.all()

    def step(self, u, y):
        bank = self.bank
        p, m = bank.n_inputs, bank.n_outputs
        u = np.asarray(u, float).reshape(-1)
        if u.size != p:
            u = np.broadcast_to(u, (p,))
        y = np.asarray(y, float).reshape(m)
        missing = np.isnan(y)
        any_missing = bool(missing.any())
        if any_missing:
            y = np.where(missing, self._y_last, y)
        self._y_last = y
        w = np.concatenate([u, y])
        if self.w_prev is not None:
            self.X = (self._step_map @ np.concatenate([self.X.reshape(-1), self.w_prev, w])
                      ).reshape(self.X.shape)
        self.w_prev = w
        ro = self._out_map @ np.concatenate([self.X.reshape(-1), w])
        r = ro.reshape(bank.n_modes, m) if self._grid else bank.to_grid(ro[None])[0]
        k = self.k
        self._t.append(self.t0 + k * self.dt)
        z = r / self.T
        sig = np.abs(r) > self.T
        if any_missing:
            # every residual reading a missing sensor (DOS: its own slot)
            gone = (bank.reads & missing[None, None, :]).any(axis=2) & bank.monitored
            z[gone] = np.inf
            sig |= gone
        self._S.append(sig)
        if self._hist:
            self._buf.append((k, self.X.copy(), w))
        alarm, est, new = self.stepper.step(k, self._times, r, z, sig, self.X, w, self._window)
        if new is not None:
            self.X = new
        self._R.append(r)
        self._A.append(alarm)
        self._E.append(est)
        self.k += 1
        return r, alarm, (bank.mode_names[est] if est >= 0 else None)

    def _window(self, k0, k1):
        items = [(X, w) for k, X, w in self._buf if k0 <= k <= k1]
        return np.array([X for X, _ in items]), np.array([w for _, w in items])

    def result(self) -> DiagnosisResult:
        t = np.asarray(self._t)
        R = np.array(self._R).reshape(-1, self.bank.n_modes, self.bank.n_outputs)
        sig = np.array(self._S).reshape(R.shape)
        return build_result(self.bank, t, R, self.T, np.array(self._A).reshape(len(t), -1),
                            np.array(self._E, dtype=int), self.method, sig,
                            events=self.stepper.events())
