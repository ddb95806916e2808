"""Which sensor: a windowed parity test of a step bias on each sensor, isolated by direction.

A sensor bias that every observer absorbs in steady state (an output that
integrates, as a tank level with a closed valve: a constant bias is then
indistinguishable from the initial level) leaves only a short transient on
the observers' residuals, often below their thresholds. The model still tells
it apart from a plant motion: the *jump* of the measurement at the onset is
something no trajectory of the mode does. This module tests for it over a
window of ``N = 2 h`` samples of the data of the active mode, as a parity
test with an unknown initial state:

* the window's outputs are ``Y = O x0 + T_u U + b s_f + noise`` (``O`` the
  observability matrix of the mode's exact discretisation over ``N``
  samples, ``T_u`` its input-to-output Toeplitz matrix, ``s_f`` a unit step
  on output ``f`` starting at the window's middle, sample ``h``);
* whitened by the sensors' noise levels (``S = diag(1/sigma)``) and
  projected orthogonally to ``S O`` (the unknown state: ``P``), the residual
  ``e = P S (Y - T_u U)`` holds noise and the fault only; the bias
  direction of sensor ``f`` is ``d_f = P S s_f``;
* for each candidate ``f`` the least-squares size is ``b_f = d_f' e /
  d_f' d_f`` (output units) and the energy it explains (the GLR statistic)
  ``lambda_f = b_f^2 d_f' d_f``.

Every quantity is a fixed linear function of the window's samples (an FIR
filter of ``[u, y]``), evaluated for every sample in one pass.

Decision (:func:`isolate_rows`): a candidate *passes* when ``|b_f|`` exceeds
its threshold (learnt on a fault-free run, :func:`learn_parity`, as the
residual thresholds are: ``factor * max |b_f|``, floored). The candidate of
largest ``lambda`` is named when it passes, together with every other
candidate that passes and explains the window within ``nu_g`` of it
(``nu_g`` the largest ``lambda_g`` the fault-free run reached: the energy
noise alone puts on that direction). Two sensors whose directions the model
cannot tell apart (parallel ``d_f``) are so named as a group; sensors whose
directions differ (any DOS-like coupling) are named alone.

Notes
-----
The test holds the active mode fixed over the window: windows reaching
before the last switch the decision side accepted are not evaluated (the
caller passes the segment start). It needs no settling time after a switch
(the initial state is projected out, not estimated). It reads the commanded
inputs and the measured outputs only, so it is the same for any observer
scheme (DOS, GOS) and any number of outputs.

References
----------
J. Gertler, *Fault Detection and Diagnosis in Engineering Systems*, Marcel
Dekker 1998, ch. 6 (parity relations over a window) and 7 (directional
residuals). A. S. Willsky, H. L. Jones, IEEE TAC 21(1), 1976 (GLR for
jumps).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import fft as _fft
from scipy.signal import oaconvolve

from .discretize import discretize

__all__ = ["ParityTest", "learn_parity", "isolate_rows", "named", "chunk_estimates",
           "RecordNamed", "parity_from_run", "MAX_HALF"]

#: Longest half window (samples): the Toeplitz matrices grow as its square.
MAX_HALF = 400

#: Whether :func:`chunk_estimates` honours a ``memo`` (whole-record estimates per
#: mode, sliced per chunk). False gives the per-chunk reference (tests, benchmarks).
WHOLE_RECORD = True


@dataclass
class ParityTest:
    """Windowed parity test of a step bias on each sensor, for every mode of a bank.

    Parameters
    ----------
    wy : (M, N, m, m) array
        ``wy[i, s, c, f]``: weight of output ``c`` at window sample ``s`` in
        the bias estimate of sensor ``f`` (mode ``i``).
    wu : (M, N, p, m) array
        The same for the inputs.
    energy : (M, m) array
        ``d_f' d_f`` per mode and sensor (0: the bias of ``f`` has no
        direction left once the state is projected out; never named).
    half : int
        Samples of the window after the onset (``N = 2 half``); the
        decision comes ``half`` samples after the onset at the earliest.
    thresholds, noise_energy : (M, m) arrays or None
        Learnt by :func:`learn_parity`: the bias thresholds (output units)
        and the largest ``lambda`` of the fault-free run (``nu``).
    """

    wy: np.ndarray
    wu: np.ndarray
    energy: np.ndarray
    half: int
    dt: float
    thresholds: np.ndarray | None = field(default=None, repr=False)
    noise_energy: np.ndarray | None = field(default=None, repr=False)
    #: the weights' spectra per (mode, FFT length), for :meth:`record_estimates`
    _spectra: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def length(self) -> int:
        return 2 * self.half

    @classmethod
    def of_bank(cls, bank, dt: float, half: int, scale) -> "ParityTest | None":
        """The test for every mode of ``bank`` at sample period ``dt``.

        ``scale`` ``(m,)``: noise standard deviation of each sensor (the
        whitening); ``half`` the samples after the onset. None when the
        window is shorter than needed to see a jump (``half < 2``).
        """
        half = int(min(half, MAX_HALF))
        if half < 2:
            return None
        N, m, p = 2 * half, bank.n_outputs, bank.n_inputs
        scale = np.asarray(scale, float).reshape(m)
        M = bank.n_modes
        wy, wu = np.zeros((M, N, m, m)), np.zeros((M, N, p, m))
        energy = np.zeros((M, m))
        hold = getattr(bank, "hold", "zoh")
        for i, mm in enumerate(bank.models):
            O, Tu = _window_matrices(mm.A, mm.B, mm.C, mm.D, dt, N, hold)
            Sv = np.tile(1.0 / scale, N)                     # whitening, sample-major
            SO = Sv[:, None] * O
            if SO.size and np.abs(SO).max() > 0:
                U, sv, _ = np.linalg.svd(SO, full_matrices=False)
                Q = U[:, sv > sv.max() * max(SO.shape) * np.finfo(float).eps * 1e3]
            else:
                Q = np.zeros((N * m, 0))
            for f in range(m):
                s = np.zeros((N, m))
                s[half:, f] = 1.0
                d = Sv * s.reshape(-1)
                d = d - Q @ (Q.T @ d)                        # P S s_f
                e2 = float(d @ d)
                if e2 <= 1e-12 * N / scale[f] ** 2:
                    continue
                energy[i, f] = e2
                a = Sv * d / e2                              # b_f = a . (Y - Tu U)
                wy[i, :, :, f] = a.reshape(N, m)
                wu[i, :, :, f] = -(Tu.T @ a).reshape(N, p)
        return cls(wy, wu, energy, half, float(dt))

    def estimates(self, w: np.ndarray, mode: int, p: int) -> np.ndarray:
        """Bias estimates ``b_f`` ``(L - N + 1, m)`` of every full window of the rows ``w`` ``(L, p + m)``.

        Row ``r`` of the result is the window ``w[r : r + N]`` (onset at
        ``r + half``, decided at ``r + N - 1``).
        """
        N = self.length
        m = self.wy.shape[3]
        if w.shape[0] < N:
            return np.zeros((0, m))
        if w.shape[0] < 4 * N:
            W = sliding_window_view(w, N, axis=0)              # (L', q, N)
            out = np.einsum("lcs,scf->lf", W[:, p:, :], self.wy[mode], optimize=True)
            if p:
                out += np.einsum("lcs,scf->lf", W[:, :p, :], self.wu[mode], optimize=True)
            return out
        # long records: one correlation per channel (overlap-add convolution)
        out = np.zeros((w.shape[0] - N + 1, m))
        for c in range(w.shape[1]):
            k = self.wu[mode][:, c, :] if c < p else self.wy[mode][:, c - p, :]
            if np.any(k):
                out += oaconvolve(w[:, c][:, None], k[::-1], mode="valid", axes=0)
        return out

    def record_estimates(self, w: np.ndarray, mode: int, p: int) -> np.ndarray:
        """:meth:`estimates` of a whole record, by overlap-save FFT blocks.

        The same windows and weights as :meth:`estimates` (equal to rounding):
        every channel's correlation summed in the frequency domain, the
        weights' spectra computed once per mode and kept (they do not depend
        on the data); blocks of a fixed FFT length, so that memory stays
        bounded on long records. Records shorter than ``4 N`` take
        :meth:`estimates` itself.
        """
        N = self.length
        L, q = w.shape
        m = self.wy.shape[3]
        if L < 4 * N:
            return self.estimates(w, mode, p)
        # one block for a record up to 16384 samples (or 8 N), else blocks of that length
        nfft = _fft.next_fast_len(min(max(8 * N, 16384), L), real=True)
        Kf = self._spectra.get((mode, nfft))
        if Kf is None:
            if len(self._spectra) > 32:                     # many record lengths: bounded
                self._spectra.clear()
            K = np.concatenate([self.wu[mode].transpose(1, 0, 2),
                                self.wy[mode].transpose(1, 0, 2)])[:q]   # (q, N, m)
            # correlation = product with the conjugate spectrum (no wrap-around
            # reaches the valid rows: a block holds nfft >= N + its rows - 1 samples)
            Kf = self._spectra[(mode, nfft)] = np.conj(_fft.rfft(K, nfft, axis=1)).transpose(1, 0, 2)
        R = L - N + 1
        Lb = nfft - N + 1                                   # valid output rows per block
        out = np.empty((R, m))
        for r0 in range(0, R, Lb):
            Wf = _fft.rfft(w[r0:r0 + nfft], nfft, axis=0)   # (nf, q), zero-padded at the end
            S = np.matmul(Wf[:, None, :], Kf)[:, 0, :]      # (nf, m): sum over channels
            n_out = min(Lb, R - r0)
            out[r0:r0 + n_out] = _fft.irfft(S, nfft, axis=0)[:n_out]
        return out

    def rows(self, w: np.ndarray, k_seg: int, k: int, e: int, mode: int | None, p: int,
             start: int = 0, memo: dict | None = None) -> np.ndarray:
        """Bias estimates decided at samples ``k .. e - 1`` ``(e - k, m)``, NaN where
        the window would reach before ``k_seg`` (the last reset) or ``start``.

        ``w`` is the whole record ``(N_samples, p + m)``. With ``memo`` (a dict
        kept for that record), each mode's estimates are computed once over
        the whole record (:meth:`estimates`, on first use) and sliced: the
        same windows, rounded as one long correlation instead of one per call.
        """
        m = self.wy.shape[3]
        out = np.full((e - k, m), np.nan)
        if mode is None or mode < 0:
            return out
        N = self.length
        lo = max(k_seg, start, k - N + 1)
        if e - lo < N:
            return out
        if memo is None:
            b = self.estimates(w[lo:e], mode, p)               # windows ending lo+N-1 .. e-1
        else:
            full = memo.get(mode)
            if full is None:
                # one correlation over the record: per call, the FFT set-up of
                # every channel dominated (chunks are a few windows long)
                full = memo[mode] = self.record_estimates(w, mode, p)
            b = full[lo:e - N + 1]                             # row r: window w[r : r + N]
        out[lo + N - 1 - k:] = b
        return out


def _window_matrices(A, B, C, D, dt, N, hold):
    """``O`` ``(N m, n)`` and ``T_u`` ``(N m, N p)`` of ``y_k = C x_k + D u_k`` sampled at ``dt``.

    ``x[k+1] = Phi x[k] + Ga u[k] + Gb u[k+1]`` (exact for ``hold``).
    """
    n, p, m = A.shape[0], B.shape[1], C.shape[0]
    O = np.zeros((N * m, n))
    Tu = np.zeros((N * m, N * p))
    if n:
        Phi, Ga, Gb = discretize(A, B, dt, hold)
        CP = np.zeros((N, m, n))
        CP[0] = C
        for k in range(1, N):
            CP[k] = CP[k - 1] @ Phi
        O[:] = CP.reshape(N * m, n)
        # block (k, l) of T_u: C Phi^(k-1-l) Ga for l < k, plus C Phi^(k-l) Gb for
        # 0 < l <= k (the first-order hold reads u[l] on step l - 1 -> l too)
        Ma = np.concatenate([np.zeros((1, m, p)), CP[:N - 1] @ Ga])   # index j + 1
        Mb = CP[:N] @ Gb                                            # C Phi^j Gb
        k, l = np.arange(N)[:, None], np.arange(N)[None, :]
        blocks = np.where((l < k)[..., None, None], Ma[np.clip(k - l, 0, N - 1)], 0.0)
        blocks += np.where(((l > 0) & (l <= k))[..., None, None],
                           Mb[np.clip(k - l, 0, N - 1)], 0.0)
        Tu = blocks.transpose(0, 2, 1, 3).reshape(N * m, N * p)
    Tu[np.arange(N * m)[:, None], np.repeat(np.arange(N), m)[:, None] * p + np.arange(p)[None]] += \
        np.tile(D, (N, 1))
    return O, Tu


def learn_parity(test: ParityTest, w: np.ndarray, modes: np.ndarray, p: int, *,
                 factor: float = 1.5, floor=None, skip: int = 0) -> ParityTest:
    """Thresholds of ``test`` from a fault-free record ``w`` with known mode indices ``modes``.

    Per mode and sensor: ``factor * max |b_f|`` over the windows that lie
    in one stay of that mode (and after the first ``skip`` samples), at
    least ``floor`` ``(m,)`` (output units); ``noise_energy`` the largest
    ``lambda_f = b_f^2 d_f' d_f`` there. A mode without a full window in the
    record takes the largest threshold of the other modes; a sensor without
    a direction (``energy`` 0) gets an infinite threshold.
    """
    M, m = test.energy.shape
    N = test.length
    modes = np.asarray(modes)
    bmax = np.full((M, m), np.nan)
    cuts = [0, *(np.flatnonzero(modes[1:] != modes[:-1]) + 1).tolist(), modes.size]
    for k0, k1 in zip(cuts[:-1], cuts[1:]):
        i = int(modes[k0])
        k0 = max(k0, skip)
        if i < 0 or k1 - k0 < N:
            continue
        b = np.abs(test.estimates(w[k0:k1], i, p)).max(axis=0)
        bmax[i] = np.fmax(bmax[i], b)
    if np.isnan(bmax).all():
        return test
    for i in range(M):
        if np.isnan(bmax[i]).all():
            bmax[i] = np.nanmax(bmax, axis=0)
    fl = np.zeros(m) if floor is None else np.asarray(floor, float)
    T = np.maximum(factor * bmax, fl[None])
    T = np.where(test.energy > 0, T, np.inf)
    nu = np.where(test.energy > 0, bmax ** 2 * test.energy, np.inf)
    test.thresholds, test.noise_energy = T, nu
    return test


def isolate_rows(b: np.ndarray, energy: np.ndarray, thresholds: np.ndarray,
                 noise_energy: np.ndarray, excluded: np.ndarray | None = None) -> np.ndarray:
    """Sensors named at each row from the bias estimates ``b`` ``(L, m)`` of one mode.

    ``energy``, ``thresholds``, ``noise_energy`` ``(m,)`` of that mode
    (:class:`ParityTest`); ``excluded`` ``(m,)`` sensors no longer
    candidates (already faulty). NaN rows name nobody. Returns ``(L, m)``
    bool: the best-explaining candidate when it passes its threshold, with
    every candidate that passes too and explains within its noise energy of
    it (an ambiguous group); nobody otherwise.
    """
    b = np.asarray(b, float)
    L, m = b.shape
    cand = np.isfinite(thresholds) & (energy > 0)
    if excluded is not None:
        cand &= ~np.asarray(excluded, bool)
    out = np.zeros((L, m), dtype=bool)
    if not cand.any():
        return out
    bb = np.where(np.isfinite(b), b, 0.0)
    lam = np.where(cand[None], bb ** 2 * energy[None], -np.inf)
    passes = (np.abs(bb) > thresholds[None]) & cand[None] & np.isfinite(b)
    rows = np.flatnonzero(passes.any(axis=1))
    if rows.size == 0:
        return out
    lr, pr = lam[rows], passes[rows]
    best = np.argmax(lr, axis=1)
    top = lr[np.arange(rows.size), best]
    ok = pr[np.arange(rows.size), best]
    group = pr & (lr >= top[:, None] - noise_energy[None]) & ok[:, None]
    out[rows] = group
    return out


def named(test: ParityTest, zb: np.ndarray, active: int, excluded: np.ndarray) -> np.ndarray:
    """Sensors the parity test names at each row, ``(L, m)`` bool.

    ``zb`` ``(L, M, m)``: bias estimates of every mode (:func:`chunk_estimates`;
    NaN rows name nobody). The active mode's direction fit names the
    candidates (:func:`isolate_rows`); a sensor stays named only if **no other
    mode explains its jump** either (its estimate there passes that mode's
    threshold, or the mode cannot see it): a window from a mode the decision
    side has not switched to yet is explained by that mode, so it is no
    sensor fault (Table 2 read as a test, as for the residuals).
    """
    assert test.thresholds is not None and test.noise_energy is not None
    T, E, nu = test.thresholds, test.energy, test.noise_energy
    za = zb[:, active]
    with np.errstate(invalid="ignore"):
        if not (np.abs(za) > T[active][None]).any():      # the common case: quiet
            return np.zeros(za.shape, dtype=bool)
    out = isolate_rows(za, E[active], T[active], nu[active], excluded)
    if not out.any():
        return out
    for i in range(E.shape[0]):
        if i != active:
            with np.errstate(invalid="ignore"):
                out &= (np.abs(zb[:, i]) > T[i][None]) | (E[i] == 0)[None]
    return out


def chunk_estimates(test: ParityTest, w: np.ndarray, k_seg: int, k: int, e: int, p: int,
                    quiet: np.ndarray | None = None, active: int | None = None,
                    memo: dict | None = None) -> np.ndarray:
    """Bias estimates of every mode decided at samples ``k .. e - 1``, ``(e - k, M, m)``.

    With ``active``, the other modes only where the active mode's estimate
    passes a threshold (NaN elsewhere: what :func:`named` reads). ``memo``:
    see :meth:`ParityTest.rows` (one dict per record ``w``).

    NaN where the window reaches before the last reset ``k_seg`` or holds a
    sample where ``quiet`` ``(N_samples,)`` is False (a guard of the
    automaton is within its tolerance band there: the mode over the window
    is uncertain).
    """
    M, m = test.energy.shape
    if not WHOLE_RECORD:
        memo = None
    if active is None:
        out = np.stack([test.rows(w, k_seg, k, e, i, p, memo=memo) for i in range(M)], axis=1)
    else:
        # the other modes are read only where the active mode names a sensor
        # (:func:`named`): evaluated on the rows where one passes its threshold
        out = np.full((e - k, M, m), np.nan)
        out[:, active] = test.rows(w, k_seg, k, e, active, p, memo=memo)
        _mask_guard_bands(out, test.length, quiet, w.shape[0], k, e)
        assert test.thresholds is not None
        with np.errstate(invalid="ignore"):
            need = np.flatnonzero((np.abs(out[:, active]) > test.thresholds[active][None]).any(axis=1))
        if need.size:
            r0, r1 = int(need[0]), int(need[-1]) + 1      # one pass over the span
            for i in range(M):
                if i != active:
                    out[r0:r1, i] = test.rows(w, k_seg, k + r0, k + r1, i, p, memo=memo)
        return out
    _mask_guard_bands(out, test.length, quiet, w.shape[0], k, e)
    return out


class RecordNamed:
    """The sensors :func:`named` names from :func:`chunk_estimates` (with a
    record's ``memo``), read per chunk without re-estimating or masking.

    Every quantity :func:`named` reads at a row is a function of that row and
    the active mode only: the whole-record estimates of each mode
    (:meth:`ParityTest.record_estimates`), the guard-band mask (the window
    ending at the row holds a sample where ``quiet`` is False: one pass over
    the record here) and the thresholds; the segment start ``k_seg`` only
    blanks the rows whose window reaches before it, and :func:`isolate_rows`
    and the other modes' test work row by row. So :meth:`rows` gives the same
    names from the same numbers, with the per-chunk work of
    :func:`chunk_estimates` (a NaN array, the window slice, the guard-band
    sums) gone; with compiled kernels the active mode's test is one compiled
    pass over the chunk's rows (:func:`diagnosis.offline_kernels.named_rows`),
    the same operations as :func:`isolate_rows`.

    Parameters
    ----------
    test : ParityTest
        With learnt thresholds.
    w : (N_samples, p + m) array
        The record.
    p : int
        Number of inputs (the first columns of ``w``).
    quiet : (N_samples,) bool array or None
        As for :func:`chunk_estimates`.
    memo : dict
        The record's whole-record estimates per mode (shared with
        :func:`chunk_estimates`, filled on first use).
    kernel : bool
        Whether the active mode's test runs compiled.
    """

    def __init__(self, test: ParityTest, w: np.ndarray, p: int, quiet: np.ndarray | None,
                 memo: dict, kernel: bool = False):
        assert test.thresholds is not None and test.noise_energy is not None
        self.test, self.w, self.p, self.memo = test, w, p, memo
        n, N = w.shape[0], test.length
        self.noisy = None
        if quiet is not None:
            # the window ending at row r (samples max(0, r - N + 1) .. r) holds
            # a sample in a guard's band (_mask_guard_bands' rows)
            bad = np.concatenate([[0], np.cumsum(~quiet[:n])])
            rows = np.arange(n)
            self.noisy = (bad[rows + 1] - bad[np.maximum(rows - N + 1, 0)]) > 0
        self._kernel: tuple | None = None
        if kernel:
            from .offline_kernels import explained_rows, named_rows

            self._kernel = (named_rows, explained_rows)
        self._cand = np.isfinite(test.thresholds) & (test.energy > 0)
        self._blind = test.energy == 0

    def _full(self, mode: int) -> np.ndarray:
        full = self.memo.get(mode)
        if full is None:
            full = self.memo[mode] = self.test.record_estimates(self.w, mode, self.p)
        return full

    def rows(self, k_seg: int, k: int, e: int, mode: int) -> np.ndarray:
        """``(e - k, m)`` bool: what ``named(test, chunk_estimates(test, w, k_seg, k, e,
        p, quiet, active=mode, memo=memo), mode, excluded)`` gives with no
        sensor excluded (the offline driver asks only then)."""
        test = self.test
        T, E, nu = test.thresholds, test.energy, test.noise_energy
        assert T is not None and nu is not None
        N, m = test.length, E.shape[1]
        out = np.zeros((e - k, m), dtype=bool)
        # rows whose window reaches before the segment's start (or the
        # record's) name nobody
        k0 = max(k, k_seg + N - 1, N - 1)
        if k0 >= e:
            return out
        full = self._full(mode)
        if self._kernel is not None:
            named_rows, explained_rows = self._kernel
            if not named_rows(full, N, k, k0, e, self.noisy, T[mode], E[mode], nu[mode],
                              self._cand[mode], out):
                return out
            # a sensor stays named only if no other mode explains its jump (named)
            for i in range(E.shape[0]):
                if i != mode and not explained_rows(self._full(i), N, k, k0, e, T[i],
                                                    self._blind[i], out):
                    break
            return out
        za = full[k0 - N + 1:e - N + 1].copy()
        if self.noisy is not None:
            za[self.noisy[k0:e]] = np.nan
        with np.errstate(invalid="ignore"):
            if not (np.abs(za) > T[mode][None]).any():
                return out
        out[k0 - k:] = isolate_rows(za, E[mode], T[mode], nu[mode])
        hit = np.flatnonzero(out.any(axis=1))
        for i in range(E.shape[0]):
            if i != mode and hit.size:
                zi = self._full(i)[k + hit - N + 1]
                with np.errstate(invalid="ignore"):
                    out[hit] &= (np.abs(zi) > T[i][None]) | (E[i] == 0)[None]
        return out


def _mask_guard_bands(out, N, quiet, n_samples, k, e) -> None:
    if quiet is not None:
        lo = max(0, k - N + 1)
        bad = np.concatenate([[0], np.cumsum(~quiet[lo:e])])
        rows = np.arange(k, e)
        first = np.maximum(rows - N + 1, lo)
        noisy = (bad[rows + 1 - lo] - bad[first - lo]) > 0
        out[noisy] = np.nan


def parity_from_run(bank, dt: float, half: int, u: np.ndarray, y: np.ndarray, modes, *,
                    guard_tolerance: float = 0.02, factor: float = 1.5,
                    floor_fraction: float = 0.002) -> ParityTest | None:
    """The parity test of ``bank`` learnt on a fault-free run (inputs ``u``, outputs ``y``, mode names ``modes``).

    The whitening is the bank's noise per sensor (``bank.noise``), or
    ``floor_fraction`` of the output's range in the run where it has none;
    thresholds as :func:`learn_parity` (``factor``, floor ``floor_fraction``
    of the range, as the residual thresholds), over windows in one stay of a
    mode where no guard of the automaton is within its tolerance band
    (true relaxed by ``guard_tolerance``, false tightened by it, as the
    decision side reads them: a switch may be under way). None when the
    window is too short (:meth:`ParityTest.of_bank`).
    """
    y = np.asarray(y, float)
    m = bank.n_outputs
    rng = np.ptp(y, axis=0)
    rng = np.where(rng > 0, rng, 1.0)
    noise = np.zeros(m) if bank.noise is None else np.asarray(bank.noise, float)
    scale = np.where(noise > 0, noise, floor_fraction * rng)
    test = ParityTest.of_bank(bank, dt, half, scale)
    if test is None:
        return None
    names = list(bank.mode_names)
    labels, inv = np.unique(np.asarray(modes).astype(str), return_inverse=True)
    idx = np.array([names.index(x) if x in names else -1 for x in labels.tolist()],
                   dtype=int)[inv.reshape(-1)]
    if bank.automaton is not None:
        from .guards import GuardSet

        g = GuardSet.from_automaton(bank.automaton, names, bank.output_names, guard_tolerance)
        if g.edges:
            near = np.column_stack([f(y) for f in g.near])
            clear = np.column_stack([f(y) for f in g.clear])
            band = (near & ~clear).any(axis=1)
            idx = np.where(band, -1, idx)      # windows holding such a sample are not learnt
    w = np.hstack([np.asarray(u, float).reshape(y.shape[0], -1), y])
    test = learn_parity(test, w, idx, bank.n_inputs, factor=factor,
                        floor=floor_fraction * rng)
    return test if test.thresholds is not None else None
