"""Observer schemes: which outputs each observer of a mode reads, and how it is built.

* ``"dos"`` (dedicated observer scheme, the reference paper's): observer
  ``O_ij`` reads the single output ``y_j``; its residual is the innovation
  ``r_ij = y_j - C_j xhat - D_j u``. A bias on sensor ``j`` enters only the
  residuals ``r_ij`` (every mode ``i``).
* ``"gos"`` (generalized observer scheme): ``O_ij`` reads every output but
  ``y_j``; its residual is the weighted sum of its innovations on the
  outputs it reads, ``r_ij = sum_{k != j} w_k (y_k - C_k xhat - D_k u)``
  (``w_k = 1 / sigma_k`` with measurement noise levels, else 1). A bias on
  sensor ``f`` enters every ``r_ij`` with ``j != f``, and not ``r_if``.
* ``"auto"``: per mode, the first of DOS, GOS whose steady-state signature
  isolates every single sensor bias there (see :func:`isolates`).

Every observer runs on the observable part of its mode's state seen from the
outputs it reads (:mod:`diagnosis.reduction`), so a residual exists for every
``(mode, output)`` pair. An output that no state and no input reaches in a
mode (a flow through a closed valve) gets an observer of order 0: the model
predicts ``y_j = 0`` there, and the residual is the measurement itself, so
the mode still explains (or not) what the sensor reads.

References
----------
P. M. Frank, "Fault diagnosis in dynamic systems using analytical and
knowledge-based redundancy", Automatica 26(3), 1990 (DOS, GOS). R. N. Clark,
"Instrument fault detection", IEEE TAES 14(3), 1978 (DOS).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from .discretize import discretize, process_noise_covariance
from .observers import default_poles, is_observable, output_gain, select_poles
from .reduction import ObservablePart, observable_part

__all__ = ["SCHEMES", "Observer", "build_observer", "reads_of", "reached", "isolates",
           "dc_sensitivity", "residual_noise", "bias_visibility"]

SCHEMES = ("dos", "gos", "auto")


@dataclass
class Observer:
    """One observer of mode ``mode`` reading outputs ``reads``, in its own coordinates ``z``.

    ``z = part.W x`` (``x`` the mode's state); ``w = [u; y]`` (all inputs,
    all outputs); residual ``r = h . z + jv . w``. Continuous time (``dt``
    None): ``z' = F z + G w``. Discrete time (``dt`` set): ``z[k+1] = F z[k]
    + G w[k]`` with ``F = Ad - L C``, ``G = [Bd - L D, L]`` on the exact
    zero-order-hold discretisation ``(Ad, Bd)`` at ``dt``.

    Attributes
    ----------
    algorithm : {"place", "acker", "kalman", "none"}
        How the gain was computed ("none": order 0, nothing to estimate).
    poles : (r,) complex array
        Eigenvalues of the observer in continuous time (rad/s): of ``F``,
        or ``log(z) / dt`` for the eigenvalues ``z`` of a discrete ``F``.
    dt : float or None
        Sample period of a discrete-time observer.
    """

    mode: int
    slot: int
    reads: tuple
    part: ObservablePart
    F: np.ndarray
    G: np.ndarray
    h: np.ndarray
    jv: np.ndarray
    L: np.ndarray
    algorithm: str
    poles: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    dt: float | None = None

    @property
    def order(self) -> int:
        return self.part.order

    @property
    def poles_z(self) -> np.ndarray:
        """Eigenvalues of the discrete observer (``exp(poles dt)``; discrete time only)."""
        if self.dt is None:
            raise ValueError("a continuous-time observer has no z-plane poles")
        return np.linalg.eigvals(self.F) if self.order else np.zeros(0, complex)

    def discrete(self, dt: float, hold: str = "foh"):
        """``(Phi, Ga, Gb)`` at sample period ``dt``: ``z[k+1] = Phi z[k] + Ga w[k] + Gb w[k+1]``.

        A continuous observer is discretised exactly for ``hold``
        (:func:`~diagnosis.discretize.discretize`); a discrete one returns its
        own matrices (``Gb = 0``) and refuses another ``dt``.
        """
        if self.dt is None:
            return discretize(self.F, self.G, dt, hold)
        if abs(dt - self.dt) > 1e-6 * self.dt:
            raise ValueError(f"observer designed in discrete time for dt = {self.dt:.6g} s, "
                             f"data sampled at {dt:.6g} s")
        return self.F, self.G, np.zeros_like(self.G)


def reached(mm, tol: float = 1e-12) -> np.ndarray:
    """Outputs some state or some input reaches in mode ``mm`` (``(m,)`` bool)."""
    sc = max(1.0, float(np.abs(mm.C).max(initial=0.0)), float(np.abs(mm.D).max(initial=0.0)))
    return (np.abs(mm.C).max(axis=1, initial=0.0) > tol * sc) | \
        (np.abs(mm.D).max(axis=1, initial=0.0) > tol * sc)


def reads_of(scheme: str, j: int, m: int) -> tuple:
    """Outputs observer ``O_ij`` reads under ``scheme`` ("dos" or "gos")."""
    if scheme == "dos":
        return (j,)
    return tuple(k for k in range(m) if k != j)


def build_observer(mm, i: int, slot: int, reads: tuple, poles, weights=None, kalman=None,
                   output_names=None, dt: float | None = None) -> Observer:
    """Reduce mode ``mm`` to what ``reads`` sees and compute the gain.

    ``poles``: a sequence (the ``order`` poles are chosen by
    :func:`~diagnosis.observers.select_poles`) or a float ``w0`` (default
    poles of that speed), in continuous time (rad/s) in both time domains.
    ``kalman``: ``(Qx, Rn)``, the intensity of a white disturbance on the
    mode's state derivatives and the covariance of the read outputs' noise.
    ``dt``: design a discrete-time observer at that sample period (see
    Notes), else a continuous-time one.

    Notes
    -----
    Discrete time: the observable part ``(A, B, C, D)`` (reduced in
    continuous time, :mod:`diagnosis.reduction`) is discretised exactly with
    a zero-order hold, ``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A s} ds B``
    (inputs piecewise constant between samples, ``y`` read at the samples),
    and the observer is the one-step predictor::

        z[k+1] = Ad z[k] + Bd u[k] + L (y[k] - C z[k] - D u[k])
        r[k]   = y[k] - C z[k] - D u[k]

    with the eigenvalues of ``Ad - L C`` placed at ``z = exp(p dt)`` for the
    continuous poles ``p`` (same time constants as the continuous design),
    or ``L`` the steady-state Kalman predictor gain (``control.dlqe``,
    process noise covariance over one sample by Van Loan's integral). It is
    exact for piecewise-constant inputs: a noise-free, fault-free record gives
    residuals at rounding level whatever the input steps. The current
    estimator ``x[k|k] = x[k|k-1] + M r[k]`` has the same residual with
    ``L = Ad M``, so the predictor form loses nothing. A sampling period that
    makes ``(Ad, C)`` lose observability (eigenvalues ``2 pi / dt`` apart,
    pathological sampling) reduces the pair once more in discrete time.
    """
    p = mm.B.shape[1]
    m = mm.C.shape[0]
    R = list(reads)
    CR, DR = mm.C[R], mm.D[R]
    part = observable_part(mm.A, CR)
    A, B, C, D = part.reduce(mm.A, mm.B, CR, DR)
    discrete = dt is not None
    dtf = 0.0 if dt is None else float(dt)
    if discrete and part.order:
        # delta form of the ZOH discretisation: Ad = I + dt Ao, Bd = dt Bo with
        # Gam = int_0^dt e^{A s} ds, Ao = Gam A / dt, Bo = Gam B / dt (exact;
        # no cancellation in Ad - I when dt is small against the dynamics)
        Ac = A
        r0 = A.shape[0]
        Phi, Gam, _ = discretize(A, np.eye(r0), dtf, "zoh")
        Ao, Bo = Gam @ A / dtf, Gam @ B / dtf
        if not is_observable(Ao, C):
            # pathological sampling: observe what the samples can see
            p2 = observable_part(Ao, C)
            part = ObservablePart(p2.W @ part.W, part.V @ p2.V, False)
            Ac, Phi = p2.W @ A @ p2.V, p2.W @ Phi @ p2.V
            Ao, Bo, C = p2.W @ Ao @ p2.V, p2.W @ Bo, C @ p2.V
        A, B = Phi, dtf * Bo
    r = part.order
    # one output read: the residual stays in its unit (the paper's r_ij)
    wts = np.ones(len(R)) if weights is None or len(R) == 1 else np.asarray(weights, float)[R]
    what = (f"output {output_names[slot]!r}" if output_names else f"output {slot}") + \
        (f" (reads {', '.join(output_names[k] for k in R)})" if output_names and len(R) > 1 else "")
    if r == 0:
        L = np.zeros((0, len(R)))
        algorithm, placed = "none", np.zeros(0, complex)
    elif kalman is not None:
        Qx, Rn = kalman
        Qz = part.W @ Qx @ part.W.T
        if discrete:
            Qz = process_noise_covariance(Ac, Qz, dtf)
        L, algorithm = output_gain(A, C, kalman=(Qz, Rn), mode=mm.name, output=what,
                                   discrete=discrete)
        placed = np.linalg.eigvals(A - L @ C)
        if discrete:
            placed = np.log(np.where(placed == 0, np.finfo(float).tiny, placed)
                            .astype(complex)) / dtf
    else:
        P = default_poles(cast(float, poles), r) if np.isscalar(poles) else select_poles(poles, r)
        if discrete:
            # eig(Ad - L C) = exp(P dt)  <=>  eig(Ao - (L/dt) C) = expm1(P dt) / dt
            Lo, algorithm = output_gain(Ao, C, np.expm1(np.asarray(P, complex) * dtf) / dtf,
                                        mode=mm.name, output=what)
            L = dtf * Lo
            placed = np.log1p(dtf * np.linalg.eigvals(Ao - Lo @ C).astype(complex)) / dtf
        else:
            L, algorithm = output_gain(A, C, P, mode=mm.name, output=what)
            placed = np.linalg.eigvals(A - L @ C)
    F = A - L @ C
    G = np.zeros((r, p + m))
    G[:, :p] = B - L @ D
    G[:, [p + k for k in R]] = L
    # innovations of the outputs read, in units of their noise (weights)
    HR = -(wts[:, None] * C)                                    # (q, r)
    JR = np.zeros((len(R), p + m))
    JR[:, :p] = -(wts[:, None] * D)
    JR[np.arange(len(R)), [p + k for k in R]] = wts
    w = (_combination(_dc(F, G, HR, JR, p, m, discrete)[:, list(R)]) if len(R) > 1
         else np.ones(len(R)))
    h, jv = w @ HR, w @ JR
    return Observer(i, slot, tuple(R), part, F, G, np.asarray(h, float).reshape(r), jv, L,
                    algorithm, placed, dtf if discrete else None)


def _dc(F, G, H, J, p: int, m: int, discrete: bool = False) -> np.ndarray:
    """Steady-state outputs ``H z + J w`` per unit constant bias on each sensor, ``(rows, m)``.

    Continuous: ``z = -F^-1 G w``; discrete: ``z = (I - F)^-1 G w``.
    """
    E = np.zeros((p + m, m))
    E[p:, :] = np.eye(m)
    if F.shape[0] == 0:
        return J @ E
    if discrete:
        return H @ np.linalg.solve(np.eye(F.shape[0]) - F, G @ E) + J @ E
    return -H @ np.linalg.solve(F, G @ E) + J @ E


def _combination(Gdc: np.ndarray) -> np.ndarray:
    """Weights ``w`` of the innovations so that no sensor's steady-state effect cancels.

    ``Gdc[:, k]`` is the steady-state innovation vector of a unit bias on the
    ``k``-th output read. The plain sum cancels on redundant sensors (an
    observer reading two sensors of the same level splits a bias on one of
    them into +b/2 and -b/2), so the columns are added with signs chosen one
    after the other to agree with the sum so far, then any column the sum is
    still (nearly) orthogonal to is added with more weight. Falls back to the
    plain sum when no bias has a steady-state effect (all absorbed).
    """
    q = Gdc.shape[0]
    nrm = np.linalg.norm(Gdc, axis=0)
    live = nrm > 1e-9 * max(1.0, float(nrm.max(initial=0.0)))
    w = np.ones(q)
    if not live.any():
        return w
    g = Gdc[:, live] / nrm[live]
    for _ in range(g.shape[1]):
        c = np.abs(w @ g) / np.linalg.norm(w)
        k = int(np.argmin(c))
        if c[k] > 0.1:
            break
        # the sum is (nearly) blind to that sensor's sustained bias: tilt it
        w = w + np.linalg.norm(w) * g[:, k]
    # every output read keeps a weight (its transients count too)
    top = np.abs(w).max()
    small = np.abs(w) < 0.1 * top
    w[small] = np.where(w[small] < 0, -0.1, 0.1) * top
    # scale: as the plain sum would be for one dominant sensor
    return w / max(np.abs(w).max(), 1e-300)


def dc_sensitivity(ob: Observer, p: int, m: int) -> np.ndarray:
    """Steady-state residual of a unit constant bias on each sensor, ``(m,)``."""
    return _dc(ob.F, ob.G, ob.h[None], ob.jv[None], p, m, ob.dt is not None)[0]


def isolates(S: np.ndarray, rtol: float = 1e-6) -> bool:
    """True when the signatures ``S`` ``(m residuals, m sensors)`` tell every sensor apart.

    A sensor bias is isolable when its column (which residuals it moves at
    steady state, ``|S| > rtol max(1, max|S|)``) is not empty and differs
    from every other sensor's column.
    """
    scale = max(1.0, float(np.abs(S).max(initial=0.0)))
    sig = np.abs(S) > rtol * scale
    cols = [tuple(sig[:, f]) for f in range(S.shape[1])]
    return all(any(c) for c in cols) and len(set(cols)) == len(cols)


def residual_noise(ob: Observer, sigma: np.ndarray, p: int, dt: float, hold: str = "foh"
                   ) -> float:
    """Steady-state standard deviation of the residual under white measurement noise.

    ``sigma`` ``(m,)`` is the noise standard deviation of each output sample;
    the inputs are noise-free. The observer runs at sample period ``dt``
    (its exact discretisation for ``hold`` when it is continuous).

    Notes
    -----
    The sampled observer is ``z[k+1] = Phi z[k] + Ga w[k] + Gb w[k+1]``,
    ``r[k] = h z[k] + jv w[k]``. In ``zeta[k] = z[k] - Gb w[k]`` it is
    ``zeta[k+1] = Phi zeta[k] + (Phi Gb + Ga) w[k]``, ``r[k] = h zeta[k] + (h
    Gb + jv) w[k]`` with ``zeta[k]`` independent of ``w[k]``, so ``var r = h P
    h^T + (h Gb + jv) S (h Gb + jv)^T`` with ``P`` the solution of the
    discrete Lyapunov equation ``P = Phi P Phi^T + (Phi Gb + Ga) S (.)^T``
    and ``S = diag(0, sigma^2)``, solved by doubling (:func:`_stein`).
    """
    q = ob.G.shape[1]
    Sw = np.zeros(q)
    Sw[p:] = np.asarray(sigma, float) ** 2
    if ob.order == 0:
        return float(np.sqrt(ob.jv ** 2 @ Sw))
    Phi, Ga, Gb = ob.discrete(dt, hold)
    Gt = Phi @ Gb + Ga
    jt = ob.h @ Gb + ob.jv
    P = _stein(Phi, (Gt * Sw[None]) @ Gt.T)
    return float(np.sqrt(max(ob.h @ P @ ob.h + jt ** 2 @ Sw, 0.0)))


def bias_visibility(S: np.ndarray, sig_r: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Steady-state visibility of a one-sigma bias on each sensor, ``(m,)``.

    ``S[j, f]`` is the steady-state residual ``j`` per unit bias on sensor
    ``f`` (:func:`dc_sensitivity`), ``sig_r[j]`` the residual's noise standard
    deviation (:func:`residual_noise`) and ``sigma[f]`` the sensor's. The
    visibility of sensor ``f`` is ``|| S[:, f] sigma_f / sig_r ||_2``: the
    shift, in residual noise sigmas, that a bias of one sensor noise sigma
    leaves on the residual vector once the observers have settled (the
    non-centrality per sample of a test for that bias on the residuals,
    correlations between residuals neglected). 0 for a sensor whose
    sustained bias every observer absorbs.
    """
    ratio = np.asarray(S, float) * np.asarray(sigma, float)[None, :] / np.maximum(
        np.asarray(sig_r, float)[:, None], np.finfo(float).tiny)
    return np.sqrt(np.sum(ratio ** 2, axis=0))


def _stein(Phi: np.ndarray, Q: np.ndarray, max_doublings: int = 64) -> np.ndarray:
    """``P = sum_k Phi^k Q Phi^kT`` (``P = Phi P Phi^T + Q``, ``Phi`` stable) by doubling.

    Smith's doubling ``P <- P + A P A^T, A <- A A`` needs ``log2`` of the
    slowest time constant in samples steps and keeps full accuracy when the
    eigenvalues of ``Phi`` are close to 1 (fast sampling), where the
    Kronecker solve of ``scipy.linalg.solve_discrete_lyapunov`` is
    ill-conditioned.
    """
    P, A = np.array(Q, float), np.array(Phi, float)
    for _ in range(max_doublings):
        P = P + A @ P @ A.T
        A = A @ A
        if not np.abs(A).max() > 1e-17:
            break
    return 0.5 * (P + P.T)
