"""Observer gains: pole placement (single and multi-output), Kalman, default poles.

One Luenberger observer reads the outputs ``y_R`` (one output for the
paper's scheme, several for the generalized and full-output observers); its
gain ``L`` places the eigenvalues of ``A - L C_R`` at the requested poles, or
is the steady-state Kalman gain for given noise levels. Every function says
which algorithm produced the gain (``"place"``, ``"acker"``, ``"kalman"``).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bondgraph.errors import HybondError

__all__ = ["UnobservableError", "PolePlacementError", "is_observable", "observer_gain",
           "output_gain", "kalman_gain", "check_poles", "select_poles", "default_pole_speed",
           "default_poles"]


class UnobservableError(HybondError):
    """A pair ``(A_i, C_ij)`` is not observable: no gain can place all poles."""

    def __init__(self, mode: str, output: str, rank: int, n: int):
        self.mode, self.output, self.rank, self.n = mode, output, rank, n
        super().__init__(
            f"mode {mode!r}, output {output!r}: (A, C) is not observable "
            f"(observability rank {rank} < {n} states); this output cannot be monitored "
            f"by its own observer in this mode (hint: pass unobservable='drop' to "
            f"skip it with a warning, or measure another variable)")


class PolePlacementError(HybondError):
    """Pole placement did not reach the requested poles (numerically)."""


def observability_rank(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> int:
    """Rank of the observability matrix ``[C; CA; ...; CA^(n-1)]``.

    Notes
    -----
    Each block row is normalised to unit norm before the SVD, so that a
    badly scaled model (states of very different magnitudes, as currents,
    speeds and levels) is not declared unobservable by a tolerance relative to
    its largest row.
    """
    n = A.shape[0]
    rows, M = [], np.atleast_2d(C).astype(float)
    for _ in range(n):
        for r in M:
            nrm = np.linalg.norm(r)
            rows.append(r / nrm if nrm > 0 else r)
        M = M @ A
    O = np.array(rows)
    s = np.linalg.svd(O, compute_uv=False)
    return int(np.sum(s > tol * max(1.0, s[0]))) if s.size else 0


def is_observable(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> bool:
    """True when ``(A, C)`` is observable (see :func:`observability_rank`)."""
    return observability_rank(A, C, tol) == A.shape[0]


def observer_gain(A: np.ndarray, C: np.ndarray, poles: Sequence[complex], *,
                  mode: str = "?", output: str = "?") -> np.ndarray:
    """Gain ``L`` (shape ``(n,)``) with ``eig(A - L C) = poles`` for one output row ``C``.

    Parameters
    ----------
    A : (n, n) array
    C : (n,) or (1, n) array
        The row of the measured output.
    poles : sequence of n complex
        Closed under conjugation. Repeated poles are allowed.
    mode, output : str
        Names used in error messages.

    Returns
    -------
    L : (n,) float array

    Raises
    ------
    UnobservableError
        If ``(A, C)`` is not observable.
    PolePlacementError
        If the placed poles miss the requested ones by more than 1e-3 relative.

    Notes
    -----
    By duality ``L = place(A^T, C^T, poles)^T``. ``control.place`` (the
    Kautsky-Nichols-Van Dooren algorithm of scipy) refuses a pole repeated more
    often than the number of outputs (1 here), so repeated poles go through
    Ackermann's formula (``control.acker``). With one output the gain is
    unique, so both give the same answer when both apply.
    """
    return _siso_gain(A, C, poles, mode=mode, output=output)[0]


def _siso_gain(A, C, poles, *, mode="?", output="?", check_observable=True):
    """:func:`observer_gain` and the name of the algorithm that gave it."""
    import control

    A = np.asarray(A, dtype=float)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = A.shape[0]
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (n,):
        raise PolePlacementError(f"mode {mode!r}, output {output!r}: {poles.size} poles "
                                 f"given for {n} states")
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise PolePlacementError(f"mode {mode!r}, output {output!r}: poles must be closed "
                                 f"under complex conjugation, got {list(poles)}")
    if check_observable:
        rank = observability_rank(A, C)
        if rank < n:
            raise UnobservableError(mode, output, rank, n)
    repeated = len(np.unique(np.round(poles, 12))) < n
    algorithm = "acker"
    if repeated:
        L = np.asarray(control.acker(A.T, C.T, poles)).T
    else:
        try:
            L = np.asarray(control.place(A.T, C.T, poles)).T
            algorithm = "place"
        except (ValueError, np.linalg.LinAlgError):
            L = np.asarray(control.acker(A.T, C.T, poles)).T
    L = np.real(L).reshape(n)
    want = poles
    scale = max(1.0, float(np.max(np.abs(want))))
    # Single-output placement of clustered poles is ill-conditioned (a pole of
    # multiplicity k is only placed to ~eps^(1/k)): refuse only a clear miss.
    # The bank uses the gain actually computed, so its observers have the
    # placed poles, whatever their small distance to the requested ones.
    tol = 1e-3
    got = np.linalg.eigvals(A - np.outer(L, C[0]))
    if not repeated and _pole_distance(got, want) > tol * scale:
        # the iterative placement can stall on single-output problems: the
        # gain is unique, so Ackermann's formula is a valid second opinion
        L2 = np.real(np.asarray(control.acker(A.T, C.T, poles)).T).reshape(n)
        got2 = np.linalg.eigvals(A - np.outer(L2, C[0]))
        if _pole_distance(got2, want) < _pole_distance(got, want):
            L, got, algorithm = L2, got2, "acker"
    if _pole_distance(got, want) > tol * scale:
        raise PolePlacementError(f"mode {mode!r}, output {output!r}: placed poles {got} differ "
                                 f"from the requested {want} (ill-conditioned placement: "
                                 f"spread the poles or move them closer to the model's)")
    return L, algorithm


def _pole_distance(got: np.ndarray, want: np.ndarray) -> float:
    """Largest distance between matched poles (optimal one-to-one matching)."""
    from scipy.optimize import linear_sum_assignment

    D = np.abs(got[:, None] - want[None, :])
    r, c = linear_sum_assignment(D)
    return float(D[r, c].max())


def check_poles(poles, *, what: str = "observer") -> np.ndarray:
    """The poles as a complex array, refused unless strictly stable and closed under conjugation.

    Raises
    ------
    PolePlacementError
        A pole with a real part >= 0 (an unstable or marginal observer never
        forgets its initial error, so its residual has no meaning), or a
        set not closed under conjugation.
    """
    p = np.asarray(poles, dtype=complex).reshape(-1)
    if not np.all(np.isfinite(p)):
        raise PolePlacementError(f"{what}: poles must be finite numbers, got {list(p)}")
    bad = p[p.real >= 0]
    if bad.size:
        raise PolePlacementError(
            f"{what}: pole(s) {', '.join(f'{b:g}' for b in bad)} not strictly stable; an "
            f"observer's poles must have negative real parts (continuous time, rad/s), e.g. "
            f"-{max(1.0, float(np.abs(p).max())):g}")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj())):
        raise PolePlacementError(f"{what}: poles must be closed under complex conjugation, "
                                 f"got {list(p)}")
    return p


def select_poles(poles, r: int) -> np.ndarray:
    """``r`` poles out of the requested ones for an observer of order ``r``.

    The fastest first (largest ``|Re|``), a conjugate pair kept together;
    when one slot is left for a pair, the pair's real part is used. With
    fewer poles than ``r`` the list is extended by its last pole moved 5 %
    faster each time (distinct poles, well-conditioned placement).
    """
    p = np.asarray(poles, dtype=complex).reshape(-1)
    if r == p.size:
        return p
    if r > p.size:
        last = p[np.argmax(np.abs(p.real))] if p.size else -1.0
        ext = [complex(last.real * 1.05 ** (k + 1)) for k in range(r - p.size)]
        return np.concatenate([p, ext])
    order = sorted(range(p.size), key=lambda k: (p[k].real, -abs(p[k].imag)))
    out: list[complex] = []
    used = set()
    for k in order:
        if len(out) == r:
            break
        if k in used:
            continue
        used.add(k)
        if abs(p[k].imag) <= 1e-12 * max(1.0, abs(p[k])):
            out.append(complex(p[k].real))
            continue
        mate = next((q for q in order if q not in used and abs(p[q] - p[k].conjugate()) <= 1e-9 *
                     max(1.0, abs(p[k]))), None)
        if mate is not None:
            used.add(mate)
        if len(out) + 2 <= r:
            out += [p[k], p[k].conjugate()]
        else:
            out.append(complex(p[k].real))
    return np.asarray(out, dtype=complex)


#: Default observer speed: this multiple of the fastest mode eigenvalue modulus ...
SPEED_FACTOR = 2.0
#: ... at least so fast that the observer time constant is this fraction of the
#: shortest dwell in a mode (5 time constants, a 1 % settling, within a
#: quarter of the dwell) when the dwell is known ...
DWELL_FRACTION = 0.05
#: ... at most this fraction of the Nyquist rate ``pi / dt`` ...
NYQUIST_FRACTION = 0.1
#: ... and at least this fraction of it (a model whose modes are all much
#: slower than the sampling, e.g. pure integrators).
NYQUIST_FLOOR = 1e-3


def default_pole_speed(As, dt: float | None = None, min_dwell: float | None = None
                       ) -> tuple[float, str]:
    """Speed ``w0`` (rad/s) of the default observer poles, and the rule as a sentence.

    ``w0 = SPEED_FACTOR * rho`` with ``rho`` the largest eigenvalue modulus of
    every mode matrix in ``As`` (the fastest natural dynamics of the system);
    raised to ``1 / (DWELL_FRACTION * min_dwell)`` when the shortest dwell
    in a mode ``min_dwell`` (s) is given, so that the observers settle
    within a quarter of every dwell (a fast switching system: a buck
    converter switching every 70 us whose natural dynamics take 100 us);
    clipped to ``[NYQUIST_FLOOR, NYQUIST_FRACTION] * pi / dt`` when the
    sample period ``dt`` is known (the sampling bounds the bandwidth: when the
    cap binds, the dwell cannot be met and the rule says so). One speed for
    the whole bank, so that the observers of different modes are compared at
    the same bandwidth. With default poles the slowest observer time
    constant is ``1 / w0`` (:func:`default_poles`).

    Raises
    ------
    PolePlacementError
        When every mode matrix is zero and neither a sample period nor a
        dwell is given (no time scale at all), or ``min_dwell`` is not a
        positive number.
    """
    rho = 0.0
    for A in As:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        if A.size:
            rho = max(rho, float(np.max(np.abs(np.linalg.eigvals(A)))))
    w = SPEED_FACTOR * rho
    parts = [f"{SPEED_FACTOR:g} x the fastest mode eigenvalue modulus {rho:.4g} rad/s"]
    dwell_bound = False
    if min_dwell is not None:
        if not (np.isfinite(min_dwell) and min_dwell > 0):
            raise PolePlacementError(f"min_dwell must be a positive time (s), got {min_dwell!r}")
        wd = 1.0 / (DWELL_FRACTION * float(min_dwell))
        if wd > w:
            w, dwell_bound = wd, True
            parts.append(f"raised to 1/({DWELL_FRACTION:g} x the shortest dwell "
                         f"{min_dwell:.4g} s) = {wd:.4g} rad/s (settles within a quarter "
                         f"of every dwell)")
        else:
            parts.append(f"settles within a quarter of the shortest dwell {min_dwell:.4g} s")
    if dt is not None and dt > 0:
        nyq = np.pi / dt
        lo, hi = NYQUIST_FLOOR * nyq, NYQUIST_FRACTION * nyq
        if w > hi:
            w = hi
            parts.append(f"capped at {NYQUIST_FRACTION:g} x the Nyquist rate pi/dt = {nyq:.4g} rad/s"
                         + (" (the sampling is too slow to settle within the dwell)"
                            if dwell_bound else ""))
        elif w < lo:
            w = lo
            parts.append(f"raised to {NYQUIST_FLOOR:g} x the Nyquist rate pi/dt = {nyq:.4g} rad/s")
        else:
            parts.append(f"within [{NYQUIST_FLOOR:g}, {NYQUIST_FRACTION:g}] x pi/dt")
    if not w > 0:
        raise PolePlacementError("no observer poles given and no time scale to derive them from "
                                 "(every mode matrix is zero and no sample period dt): pass "
                                 "poles=[...] or dt=")
    return w, "; ".join(parts)


def default_poles(w0: float, r: int) -> np.ndarray:
    """``r`` distinct real poles ``-w0 (1 + 0.5 k / (r - 1))``, ``k = 0 .. r-1``.

    Real poles: no overshoot in the residual transients; spread over
    ``[w0, 1.5 w0]``: distinct, so single-output placement stays well
    conditioned for the small orders of bond-graph modes.
    """
    if r <= 0:
        return np.zeros(0, dtype=complex)
    k = np.arange(r)
    return (-w0 * (1.0 + 0.5 * k / max(1, r - 1))).astype(complex)


def output_gain(A: np.ndarray, C: np.ndarray, poles=None, *, kalman=None,
                mode: str = "?", output: str = "?", discrete: bool = False
                ) -> tuple[np.ndarray, str]:
    """Gain ``L`` (``(n, q)``) of an observer reading the ``q`` rows of ``C``, and its algorithm.

    Parameters
    ----------
    A : (n, n) array
    C : (q, n) array
        ``(A, C)`` must be observable (reduce it first, see
        :mod:`diagnosis.reduction`).
    poles : sequence of n complex, optional
        Placed poles (strictly stable, see :func:`check_poles`).
    kalman : (Qn, Rn), optional
        Process noise covariance ``(n, n)`` (on ``x'``) and measurement noise
        covariance ``(q, q)``: the steady-state Kalman gain
        (``control.lqe``) instead of pole placement.
    discrete : bool
        With ``kalman``: ``A`` is a discrete transition matrix and ``Qn`` the
        process noise covariance over one sample; the gain is the
        steady-state Kalman predictor gain (``control.dlqe``). Pole
        placement is the same in both time domains (``poles`` in the plane
        of ``A``).

    Returns
    -------
    L : (n, q) array
    algorithm : {"place", "acker", "kalman"}

    Notes
    -----
    One output: :func:`observer_gain` (KNV ``place``, Ackermann for repeated
    poles or as a second opinion). Several outputs: ``control.place``
    (Kautsky-Nichols-Van Dooren, robust eigenstructure assignment) on the
    dual; a pole repeated more often than ``rank C`` cannot be placed by it
    and is moved apart by 0.1 % (reported in the placed poles).
    """
    import control

    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    C = np.asarray(C, dtype=float).reshape(-1, n)
    q = C.shape[0]
    if kalman is not None:
        Qn, Rn = kalman
        lqe = control.dlqe if discrete else control.lqe
        L = np.asarray(lqe(A, np.eye(n), C, np.asarray(Qn, float),
                           np.asarray(Rn, float))[0], dtype=float).reshape(n, q)
        return L, "kalman"
    if q == 1:
        L, alg = _siso_gain(A, C, poles, mode=mode, output=output, check_observable=False)
        return L.reshape(n, 1), alg
    p = np.asarray(poles, dtype=complex)
    if p.shape != (n,):
        raise PolePlacementError(f"mode {mode!r}, {output}: {p.size} poles given for {n} states")
    rank = np.linalg.matrix_rank(C)
    _, counts = np.unique(np.round(p, 9), return_counts=True)
    if counts.max() > rank:
        # KNV places a pole at most rank(C) times: spread the repeats apart
        seen: dict = {}
        out = []
        for z in p:
            key = np.round(z, 9)
            c = seen.get(key, 0)
            seen[key] = c + 1
            out.append(z * (1 + 1e-3 * c) if z.imag == 0 else z + 1e-3 * c * z.real)
        p = np.asarray(out)
    if rank < q:
        # redundant sensors: place on the row space of C (C = U_r C_r), L = L_r U_r^T
        U, sv, _ = np.linalg.svd(C, full_matrices=False)
        Ur = U[:, :rank]
        Cr = Ur.T @ C
        if rank == 1:
            Lr, _ = _siso_gain(A, Cr, p, mode=mode, output=output, check_observable=False)
            L = Lr.reshape(n, 1) @ Ur.T
            got = np.linalg.eigvals(A - L @ C)
            return L, "acker" if len(np.unique(np.round(p, 12))) < n else "place"
        L = np.asarray(control.place(A.T, Cr.T, p), dtype=float).T @ Ur.T
    else:
        L = np.asarray(control.place(A.T, C.T, p), dtype=float).T
    got = np.linalg.eigvals(A - L @ C)
    if _pole_distance(got, p) > 1e-3 * max(1.0, float(np.max(np.abs(p)))):
        raise PolePlacementError(f"mode {mode!r}, {output}: placed poles {got} differ from the "
                                 f"requested {p} (ill-conditioned placement: spread the poles)")
    return L, "place"


def kalman_gain(A, C, Qn, Rn) -> np.ndarray:
    """Steady-state Kalman gain ``(n, q)`` (``control.lqe`` with ``G = I``)."""
    return output_gain(A, C, kalman=(Qn, Rn))[0]
