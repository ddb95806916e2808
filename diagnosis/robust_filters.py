"""Per-mode filters of the robust method (:mod:`diagnosis.robust`).

``ModeFilter`` holds one mode's numeric model and its sensitivities to each
base parameter (central differences of the derived matrices); ``DFilter`` is
its discrete-time full-output observer at a sample period (ZOH-exact), with
the innovations, the tolerances' bound, the windowed evidence and the
innovation responses to sensor, actuator and parameter faults, all by modal
first-order filters (:mod:`diagnosis.robust_kernels`).
"""
from __future__ import annotations

import math

import numpy as np

from .discretize import discretize
from .robust_kernels import evidence_running, modal, modal_run, signed_spread, spread
from .robust_options import RobustError

__all__ = ["ModeFilter", "DFilter", "numeric_abcd", "input_values", "parameter_value", "zoh",
           "predictor_gain", "start_state"]


class ModeFilter:
    def __init__(self, name, ss, params, tol, noise_std, dt, rho):
        self.name = name
        A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in numeric_abcd(ss, params))
        self.A, self.B, self.C, self.D = A, B, C, D
        n, p, m = A.shape[0], B.shape[1], C.shape[0]
        self.n, self.p, self.m = n, p, m
        self.u0 = input_values(ss, params)
        self.states = list(getattr(ss, "states", None) or [])
        # sensitivities to each base parameter (those with a tolerance enter the bound)
        self.sens = []
        names = [k for k, pp in getattr(ss, "parameters", {}).items() if not pp.derived]
        for k in names:
            lo, hi = tol.get(k, (None, None))
            v0 = float(parameter_value(ss, k, params))
            h = 1e-6 * (abs(v0) or 1.0)
            hi_m = numeric_abcd(ss, {**params, k: v0 + h})
            lo_m = numeric_abcd(ss, {**params, k: v0 - h})
            dA, dB, dC, dD = ((np.atleast_2d(a) - np.atleast_2d(b)) / (2 * h)
                              for a, b in zip(hi_m, lo_m))
            du = (input_values(ss, {**params, k: v0 + h})
                  - input_values(ss, {**params, k: v0 - h})) / (2 * h)
            delta = 0.0 if lo is None else max(hi - v0, v0 - lo)
            if np.any(dA) or np.any(dB) or np.any(dC) or np.any(dD) or (delta and np.any(du)):
                self.sens.append((k, delta, dA, dB, dC, dD, du, v0))
        self.noise = noise_std

    def without_output(self, j):
        return _without(self, j)


def _without(f, j):
    """A copy of a :class:`ModeFilter` that does not read output ``j``."""
    import copy

    g = copy.copy(f)
    g.C, g.D = np.delete(f.C, j, 0), np.delete(f.D, j, 0)
    g.m = f.m - 1
    g.noise = np.delete(np.asarray(f.noise), j) if np.ndim(f.noise) else f.noise
    g.sens = [(k, dl, dA, dB, np.delete(dC, j, 0), np.delete(dD, j, 0), du, v0)
              for (k, dl, dA, dB, dC, dD, du, v0) in f.sens]
    return g


def numeric_abcd(ss, params):
    if hasattr(ss, "to_numpy"):
        known = {k: v for k, v in (params or {}).items() if k in ss.parameters}
        return ss.to_numpy(known)
    if hasattr(ss, "A") and hasattr(ss, "D"):      # diagnosis.bank.ModeModel
        return ss.A, ss.B, ss.C, ss.D
    return tuple(np.asarray(M, float) for M in ss)


def input_values(ss, params):
    if hasattr(ss, "input_vector"):
        known = {k: v for k, v in (params or {}).items() if k in ss.parameters}
        return np.asarray(ss.input_vector(known), float)
    return np.zeros(np.atleast_2d(numeric_abcd(ss, params)[1]).shape[1])


def parameter_value(ss, name, params):
    if name in (params or {}):
        return params[name]
    return ss.parameters[name].value


def zoh(A, B, dt):
    """Exact ZOH discretisation ``(Ad, Bd)`` (inputs held over each sample period)."""
    Ad, Bd, _ = discretize(A, B, dt, "zoh")
    return Ad, Bd


def predictor_gain(Ad, C, rho, dt, mode, partial=False):
    """Predictor gain ``L`` placing ``Ad - L C`` at ``exp(-rho (1 + 0.1 k) dt)``.

    ``partial``: when the pair is not observable, place the observable part
    only and leave the unobservable one open loop (``L`` zero on it; its
    estimate is then a model prediction, meant for short horizons).
    """
    import control

    n = Ad.shape[0]
    if n == 0:
        return np.zeros((0, C.shape[0]))
    poles = [math.exp(-rho * (1.0 + 0.1 * k) * dt) for k in range(n)]
    if partial:
        O = np.vstack([C @ np.linalg.matrix_power(Ad, k) for k in range(n)])
        _, sv, Vt = np.linalg.svd(O)
        r = int(np.sum(sv > 1e-9 * max(sv[0], 1e-300))) if sv.size else 0
        if 0 < r < n:
            T = Vt                       # rows: observable directions first
            Az, Cz = T @ Ad @ T.T, C @ T.T
            L1 = np.asarray(control.place(Az[:r, :r].T, Cz[:, :r].T, poles[:r])).T
            Lz = np.vstack([L1, np.zeros((n - r, C.shape[0]))])
            return T.T @ Lz
    try:
        return np.asarray(control.place(Ad.T, C.T, poles)).T
    except Exception:   # noqa: BLE001 - python-control raises several kinds
        try:
            from scipy.linalg import solve_discrete_are

            R = np.eye(C.shape[0])
            P = solve_discrete_are(Ad.T, C.T, np.eye(n) * rho * dt, R)
            return Ad @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        except Exception as exc:  # noqa: BLE001
            raise RobustError(f"mode {mode!r}: no stable full-output observer ({exc}); "
                              "the outputs do not make the state detectable") from None


class DFilter:
    """One mode's discrete-time full-output observer at a sample period (ZOH-exact).

    ``xhat[k+1] = Ad xhat[k] + Bd u[k] + L nu[k]``, ``nu[k] = y[k] - C xhat[k] - D u[k]``:
    exact for inputs held over each sample (the simulator's piecewise-constant
    inputs), so an input step leaves no transient in the innovations. Every
    evaluation (filter, sensitivities, fault responses) shares ``Phi = Ad - L C``
    and runs by modal first-order filters (:func:`diagnosis.robust_kernels.modal_run`).
    """

    def __init__(self, f, dt, rho, partial=False):
        self.f = f
        n, p, m = f.n, f.p, f.m
        self.n, self.p, self.m = n, p, m
        Ad, Bd = zoh(f.A, f.B, dt)
        self.Ad, self.Bd, self.C, self.D = Ad, Bd, f.C, f.D
        L = self.L = predictor_gain(Ad, f.C, rho, dt, f.name, partial)
        self.Phi = Ad - L @ f.C
        self.md = modal(self.Phi)
        q = p + m + 1
        G = np.zeros((n, q))
        G[:, :p] = Bd - L @ f.D
        G[:, p:p + m] = L
        self.Gw = G
        self.Hm = np.vstack([-f.C, np.eye(n)])
        self.Jm = np.vstack([np.hstack([-f.D, np.eye(m), np.zeros((m, 1))]), np.zeros((n, q))])
        self.BL = Bd - L @ f.D
        # sensitivities, driven by v = [xhat; u; 1]: discrete derivatives of the
        # discretisation along each parameter's direction (central differences)
        self.sens = {}
        self.raw = {}          # raw discrete derivatives (dAd, dBd, dC, dD, du, value)
        for (k, delta, dA, dB, dC, dD, du, v0) in f.sens:
            eps = 1e-6 * max(1.0, float(np.abs(f.A).max(initial=0.0)) * dt) / max(
                float(np.abs(dA).max(initial=0.0)) * dt + float(np.abs(dB).max(initial=0.0)) * dt,
                1e-300) if (np.any(dA) or np.any(dB)) else 1.0
            if np.any(dA) or np.any(dB):
                hp, lp = zoh(f.A + eps * dA, f.B + eps * dB, dt), zoh(f.A - eps * dA,
                                                                         f.B - eps * dB, dt)
                dAd, dBd = (hp[0] - lp[0]) / (2 * eps), (hp[1] - lp[1]) / (2 * eps)
            else:
                dAd, dBd = np.zeros_like(Ad), np.zeros_like(Bd)
            self.raw[k] = (dAd, dBd, dC, dD, du, v0)
            G2 = np.hstack([dAd - L @ dC, dBd - L @ dD, (self.BL @ du).reshape(-1, 1)])
            J2 = np.hstack([dC, dD, (f.D @ du).reshape(-1, 1)])
            self.sens[k] = (delta, G2, J2, v0)
        bs = [(k, v) for k, v in self.sens.items() if v[0] > 0]
        self.bnames = [k for k, _ in bs]
        self.bdelta = np.array([v[0] for _, v in bs])
        self.bG = np.array([v[1] for _, v in bs]).reshape(len(bs), n, n + p + 1)
        self.bJ = np.array([v[2] for _, v in bs]).reshape(len(bs), m, n + p + 1)

    def x0(self, u0, y0):
        """Least-squares initial estimate: ``C x = y0 - D u0`` first, near equilibrium."""
        n = self.n
        if n == 0:
            return np.zeros(0)
        f = self.f
        sa = float(np.abs(f.A).max(initial=0.0)) or 1.0
        sc = float(np.abs(f.C).max(initial=0.0)) or 1.0
        M = np.vstack([1e3 * f.C / sc, f.A / sa])
        rhs = np.concatenate([1e3 * (y0 - f.D @ u0) / sc, -(f.B @ u0) / sa])
        return np.linalg.lstsq(M, rhs, rcond=None)[0]

    def run(self, w, x0=None):
        """Innovations (N, m) and state estimates (N, n) for ``w = [u, y, 1]``."""
        r = modal_run(self.md, self.Phi, self.Gw[None], self.Hm, self.Jm[None], w, x0)[:, 0]
        return r[:, :self.m], r[:, self.m:]

    def innovations(self, w):
        return self.run(w)[0]

    def sensitivities(self, xs, u):
        """``delta_k s_k`` (N, P, m): the innovation's sensitivity to each uncertain
        parameter, scaled by its tolerance half-width (signed; ``bnames`` order)."""
        N = xs.shape[0]
        if not self.bnames:
            return np.zeros((N, 0, self.m))
        v = np.hstack([xs, u, np.ones((N, 1))])
        return signed_spread(self.md, self.Phi, self.bG, self.C, self.bJ, self.bdelta, v)

    def evidence(self, xs, u, nu, weights, valid, blk):
        """``(bound (N, m), (E, g, G) running sums per block)`` in one compiled pass
        (:func:`diagnosis.robust_kernels.evidence_running`), or None without numba."""
        N = xs.shape[0]
        if not self.bnames:
            return None
        v = np.hstack([xs, u, np.ones((N, 1))])
        # the bound and evidence_sums' running sums in one compiled pass
        return evidence_running(self.md, self.bG, self.C, self.bJ, self.bdelta, v, nu, weights,
                                valid, blk)

    def bound(self, xs, u):
        """``sum_k |delta_k| |s_k|`` (N, m): first-order innovation spread of the tolerances."""
        N = xs.shape[0]
        if not self.bnames:
            return np.zeros((N, self.m))
        v = np.hstack([xs, u, np.ones((N, 1))])
        if self.md is None:
            rs = modal_run(None, self.Phi, self.bG, self.C, self.bJ, v)
            return np.abs(rs).transpose(0, 2, 1) @ self.bdelta
        return spread(self.md, self.bG, self.C, self.bJ, self.bdelta, v)

    def sensor_response(self, j, sig):
        L = sig.shape[0]
        w = np.zeros((L, self.p + self.m + 1))
        w[:, self.p + j] = sig
        return self.innovations(w)

    def actuator_response(self, q, sig):
        """Innovation response to a fault ``sig`` added to input ``q`` of the plant."""
        # e = x - xhat: e[k+1] = Phi e + (Bd - L D)_q s, nu = C e + D_q s
        return modal_run(self.md, self.Phi, self.BL[:, [q]][None], self.C, self.D[:, [q]][None],
                         sig.reshape(-1, 1))[:, 0]

    def param_response(self, name, xs, u):
        """Innovation response to a unit step of a parameter from the window start."""
        _, G2, J2, _ = self.sens[name]
        v = np.hstack([xs, u, np.ones((xs.shape[0], 1))])
        return modal_run(self.md, self.Phi, G2[None], self.C, J2[None], v)[:, 0]


def start_state(df, x0, u0, y0):
    """A filter's initial state: the known ``x0`` where it names every state of
    the mode, else the least-squares estimate from the first sample."""
    names = df.f.states
    if x0 and names and all(s in x0 for s in names):
        return np.array([float(x0[s]) for s in names])
    return df.x0(u0, y0)
