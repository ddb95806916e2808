"""Fast evaluation of a bank of independent discrete LTI blocks over long records.

Every block ``o`` (one observer) is ``x_o[k+1] = Phi_o x_o[k] + Ga_o w[k] +
Gb_o w[k+1]`` with output ``r_o[k] = h_o . x_o[k] + j_o . w[k]``; all blocks
share the input record ``w`` (shape ``(N, q)``) and the state size ``n``.

Three evaluations, giving the same numbers up to rounding:

* :meth:`BlockBank.run` (modal): each diagonalisable block is written in its
  eigen-coordinates, where the recursion decouples into first-order complex
  filters evaluated by ``scipy.signal.lfilter`` (C speed, no Python loop over
  samples). Blocks whose eigenvector matrix is ill-conditioned (repeated
  poles: Jordan blocks) use the Schur back-substitution instead.
* Schur back-substitution: in the complex Schur form of ``Phi`` the
  recursion is triangular, one scalar ``lfilter`` per coordinate from the
  last up. Unitary coordinates keep the rounding of the plain recursion for
  any ``Phi`` (Jordan blocks, strongly non-normal observers).
* :meth:`BlockBank.run_direct`: the plain recursion, one sample at a time
  (reference, streaming, short windows).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import matrix_balance
from scipy.signal import lfilter

try:
    # The C routine behind ``lfilter`` (what it calls after checking its
    # arguments): the same numbers without ~15 us of checks per call, and
    # there is one call per modal coordinate and segment.
    from scipy.signal._sigtools import _linear_filter
except ImportError:  # pragma: no cover - private scipy API moved
    _linear_filter = None

_ONE = np.ones(1)


def _kernels_enabled() -> bool:
    from bondgraph.compiled import enabled
    return enabled()


def _first_order(lm, g: np.ndarray, z0) -> np.ndarray:
    """``lfilter([1], [1, -lm], g, zi=[lm z0])[0]``: ``y[k] = lm y[k-1] + g[k]``, ``y[-1] = z0``."""
    a = np.array([1.0, -lm])
    zi = np.array([lm * z0])
    if _linear_filter is None:
        return lfilter(_ONE, a, g, zi=zi)[0]
    return _linear_filter(_ONE, a, g, -1, zi)[0]

__all__ = ["BlockBank"]

#: Condition number of the (balanced) eigenvector matrix above which a block is
#: treated as defective; rounding grows like COND_LIMIT * eps (1e-10 relative).
COND_LIMIT = 1e6


class BlockBank:
    """A stack of ``N_o`` LTI blocks of state size ``n`` sharing an input of size ``q``.

    Parameters
    ----------
    Phi : (N_o, n, n) array
    Ga, Gb : (N_o, n, q) arrays
    h : (N_o, n) array
    j : (N_o, q) array
    orders : sequence of int, optional
        Order ``r_o <= n`` of each block: only its leading ``r_o`` states
        are live, the others are padding (zero dynamics, inputs and output
        weights) and stay at zero. Default ``n`` for every block.
    """

    def __init__(self, Phi, Ga, Gb, h, j, orders=None):
        self.Phi = np.asarray(Phi, float)
        self.Ga, self.Gb = np.asarray(Ga, float), np.asarray(Gb, float)
        self.h, self.j = np.asarray(h, float), np.asarray(j, float)
        self.n_blocks, self.n = self.Phi.shape[:2]
        self.q = self.Ga.shape[2]
        self._foh = bool(np.any(self.Gb))
        n = self.n
        self.orders = (np.full(self.n_blocks, n, dtype=int) if orders is None
                       else np.asarray(orders, dtype=int).reshape(self.n_blocks))
        self._modal: list[int] = []
        self._lifted: list[int] = []
        lam, V, Vi = [], [], []
        for o in range(self.n_blocks):
            r = int(self.orders[o])
            if r == 0:
                # nothing to filter: the residual is j . w
                self._modal.append(o)
                lam.append(np.zeros(n, complex))
                V.append(np.zeros((n, n), complex))
                Vi.append(np.zeros((n, n), complex))
                continue
            # Balancing first: states of very different scales (amperes, rad/s,
            # metres) otherwise inflate the eigenvector condition number.
            Pb, (sc, _) = matrix_balance(self.Phi[o, :r, :r], permute=False, separate=True)
            w, vb = np.linalg.eig(Pb)
            if np.all(np.isfinite(vb)) and np.linalg.cond(vb) < COND_LIMIT:
                self._modal.append(o)
                lw = np.zeros(n, complex)
                lw[:r] = w
                v = np.zeros((n, n), complex)
                v[:r, :r] = sc[:, None] * vb
                vi = np.zeros((n, n), complex)
                vi[:r, :r] = np.linalg.inv(vb) / sc[None, :]
                lam.append(lw)
                V.append(v)
                Vi.append(vi)
            else:
                self._lifted.append(o)
        if self._modal:
            idx = self._modal
            self._lam = np.array(lam)                                   # (Nm, n)
            self._V = np.array(V)                                       # (Nm, n, n)
            self._Vi = np.array(Vi)
            self._hV = np.einsum("on,onm->om", self.h[idx], self._V)    # (Nm, n)
            self._ViGa = np.einsum("onm,omq->onq", self._Vi, self.Ga[idx])
            self._ViGb = np.einsum("onm,omq->onq", self._Vi, self.Gb[idx])
            # Conjugate pairs give conjugate modal coordinates: keep the one
            # with positive imaginary part and double its contribution; real
            # eigenvalues run as real filters (several times faster).
            self._coords = []
            for b, o in enumerate(idx):
                for c in range(int(self.orders[o])):
                    lm = self._lam[b, c]
                    if abs(lm.imag) <= 1e-13 * max(1.0, abs(lm)):
                        self._coords.append((b, o, c, 1.0, True))
                    elif lm.imag > 0:
                        self._coords.append((b, o, c, 2.0, False))
        self._powers: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------
    def run(self, x0: np.ndarray, w: np.ndarray, return_states: bool = False):
        """Outputs over a record and the state after its last sample.

        Parameters
        ----------
        x0 : (N_o, n) array
            States at the first sample of ``w``.
        w : (N, q) array
            Inputs at samples ``0 .. N-1``.

        Returns
        -------
        r : (N, N_o) array
            ``r[k, o] = h_o . x_o[k] + j_o . w[k]``.
        x_last : (N_o, n) array
            States at sample ``N - 1`` (the last one of ``w``).
        states : (N, N_o, n) array
            Only when ``return_states``.
        """
        w = np.asarray(w, float)
        if not return_states and _kernels_enabled():
            from .kernels import run as run_kernel  # compiled recursion (numba), same numbers
            return run_kernel(self, x0, w)
        N = w.shape[0]
        r = np.empty((N, self.n_blocks))
        x_last = np.empty((self.n_blocks, self.n))
        xs_all = np.empty((N, self.n_blocks, self.n)) if return_states else None
        if N == 0:
            return (r, np.array(x0, float), xs_all) if return_states else (r, np.array(x0, float))
        r[:] = w @ self.j.T
        if self._modal:
            self._run_modal(np.asarray(x0, float), w, r, x_last, xs_all)
        for o in self._lifted:
            xs = self._lifted_states(o, x0[o], w)
            r[:, o] += xs @ self.h[o]
            x_last[o] = xs[-1]
            if xs_all is not None:
                xs_all[:, o] = xs
        return (r, x_last, xs_all) if return_states else (r, x_last)

    def _modal_matrices(self):
        """Real-stacked input, output and state matrices of the kept coordinates.

        Row layout: a real coordinate is one row; a complex one two rows (real
        and imaginary parts), so that the inputs of every coordinate come from
        one matrix product and the outputs go back in another.
        """
        if getattr(self, "_mm", None) is not None:
            return self._mm
        rows_a, rows_b, kinds = [], [], []
        H = []                      # (No) output row per stacked row
        Vs = []                     # (No*n) state row per stacked row
        for b, o, c, mult, real in self._coords:
            a, bb, h, v = self._ViGa[b, c], self._ViGb[b, c], self._hV[b, c], self._V[b, :, c]
            hr = np.zeros(self.n_blocks)
            vr = np.zeros((self.n_blocks, self.n))
            if real:
                rows_a.append(a.real), rows_b.append(bb.real)
                hr[o] = h.real
                vr[o] = v.real
                H.append(hr), Vs.append(vr.reshape(-1))
                kinds.append((self._lam[b, c].real, True))
            else:
                rows_a += [a.real, a.imag]
                rows_b += [bb.real, bb.imag]
                hi = np.zeros(self.n_blocks)
                vi = np.zeros((self.n_blocks, self.n))
                # Re(m h z) = m (h_r z_r - h_i z_i)
                hr[o], hi[o] = mult * h.real, -mult * h.imag
                vr[o], vi[o] = mult * v.real, -mult * v.imag
                H += [hr, hi]
                Vs += [vr.reshape(-1), vi.reshape(-1)]
                kinds.append((self._lam[b, c], False))
        nr = len(rows_a)
        self._mm = (np.array(rows_a).reshape(nr, self.q), np.array(rows_b).reshape(nr, self.q),
                    kinds, np.array(H).reshape(nr, self.n_blocks).T,
                    np.array(Vs).reshape(nr, self.n_blocks * self.n).T)
        return self._mm

    def _run_modal(self, x0, w, r, x_last, xs_all, chunk: int = 1 << 15) -> None:
        """Modal evaluation by time chunks: products for the inputs and outputs,
        one first-order ``lfilter`` per kept eigen-coordinate (state carried)."""
        Ma, Mb, kinds, Hm, Vm = self._modal_matrices()
        N = w.shape[0]
        # z at sample 0 of each kept coordinate, real-stacked
        zc = []
        for b, o, c, mult, real in self._coords:
            z0 = self._Vi[b, c] @ x0[o]
            zc.append(z0.real if real else z0)
        wT = np.ascontiguousarray(w.T)
        wT = np.hstack([wT, wT[:, -1:]])                    # w[N] (unused) for g[N-1]
        Z = np.empty((Ma.shape[0], min(chunk, N)))
        out = np.empty((self.n_blocks, N))
        xs = np.empty((self.n_blocks * self.n, N)) if xs_all is not None else None
        for k0 in range(0, N, chunk):
            k1 = min(N, k0 + chunk)
            L = k1 - k0
            G = Ma @ wT[:, k0:k1]
            if self._foh:
                G += Mb @ wT[:, k0 + 1:k1 + 1]
            row = 0
            for n_c, (lm, real) in enumerate(kinds):
                z0 = zc[n_c]
                if real:
                    zz = _first_order(lm, G[row], z0)
                    Z[row, 0] = z0
                    Z[row, 1:L] = zz[:-1]
                    zc[n_c] = zz[-1]
                    row += 1
                else:
                    g = G[row] + 1j * G[row + 1]
                    zz = _first_order(lm, g, z0)
                    Z[row, 0], Z[row + 1, 0] = z0.real, z0.imag
                    Z[row, 1:L], Z[row + 1, 1:L] = zz[:-1].real, zz[:-1].imag
                    zc[n_c] = zz[-1]
                    row += 2
            out[:, k0:k1] = Hm @ Z[:, :L]
            if xs is not None:
                xs[:, k0:k1] = Vm @ Z[:, :L]
            if k1 == N:
                x_last_all = (Vm @ Z[:, L - 1]).reshape(self.n_blocks, self.n)
        idx = self._modal
        r[:, idx] += out[idx].T
        x_last[idx] = x_last_all[idx]
        if xs_all is not None:
            assert xs is not None  # allocated whenever states are asked for
            xs_all[:, idx] = xs.reshape(self.n_blocks, self.n, N)[idx].transpose(2, 0, 1)

    def _lifted_states(self, o: int, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        """States of block ``o`` at every sample, by back-substitution in Schur form.

        ``Phi = Q T Q^H`` (complex Schur: ``Q`` unitary, ``T`` upper
        triangular). In ``s = Q^H x`` the recursion is triangular: the last
        coordinate is a scalar first-order filter, each one above it a scalar
        filter driven by its input plus the coordinates below it, so every
        step is an ``lfilter`` over the whole record. Unitary changes of
        coordinates keep the rounding of the plain recursion, whatever the
        conditioning of the eigenvectors (Jordan blocks, non-normal observers
        with huge gains).
        """
        if o not in self._powers:
            from scipy.linalg import schur

            T, Q = schur(self.Phi[o].astype(complex), output="complex")
            self._powers[o] = (T, Q)
        T, Q = self._powers[o]
        n, N = self.n, w.shape[0]
        QH = Q.conj().T
        g = np.zeros((n, N), complex)
        if N > 1:
            gr = self.Ga[o] @ w[:-1].T
            if self._foh:
                gr += self.Gb[o] @ w[1:].T
            g[:, :N - 1] = QH @ gr
        s0 = QH @ np.asarray(x0, float)
        S = np.empty((n, N), complex)
        for i in range(n - 1, -1, -1):
            drive = g[i].copy()
            if i < n - 1:
                drive += T[i, i + 1:] @ S[i + 1:]
            S[i, 0] = s0[i]
            if N > 1:
                S[i, 1:] = lfilter([1.0], [1.0, -T[i, i]], drive[:N - 1], zi=[T[i, i] * s0[i]])[0]
        return (Q @ S).real.T

    # ------------------------------------------------------------------
    def step(self, x: np.ndarray, w_prev: np.ndarray, w_now: np.ndarray) -> np.ndarray:
        """States at the next sample from the states ``x`` at the previous one."""
        x_new = np.einsum("onm,om->on", self.Phi, x) + self.Ga @ w_prev
        if self._foh:
            x_new += self.Gb @ w_now
        return x_new

    def output(self, x: np.ndarray, w_now: np.ndarray) -> np.ndarray:
        """``r_o = h_o . x_o + j_o . w`` for one sample, shape ``(N_o,)``."""
        return np.einsum("on,on->o", self.h, x) + self.j @ w_now

    def run_direct(self, x0: np.ndarray, w: np.ndarray, return_states: bool = False):
        """The plain recursion (reference). Same returns as :meth:`run`,
        plus the ``(N, N_o, n)`` states when ``return_states``."""
        w = np.asarray(w, float)
        N = w.shape[0]
        r = np.empty((N, self.n_blocks))
        xs = np.empty((N, self.n_blocks, self.n)) if return_states else None
        x = np.array(x0, float)
        for k in range(N):
            if k:
                x = self.step(x, w[k - 1], w[k])
            r[k] = self.output(x, w[k])
            if xs is not None:
                xs[k] = x
        if return_states:
            return r, x, xs
        return r, x
