"""The switch test's straddle refinement compiled (numba): one call per target mode.

:meth:`diagnosis.switch_test.SwitchTest.between` weighs, for a few samples
``s`` of the window (the best one of a target mode ``b``, its neighbours, the
sample where the automaton's guard into ``b`` started to hold), the
hypotheses "switched at ``t_s - delta``" on the grid of
:class:`~diagnosis.straddle.StraddleMaps`: the restart of ``b``'s observers at
``s`` corrected by ``W_o (E(delta) xhat_a[s] + F(delta) u[s-1])``, ``xhat_a[s]``
the least-squares state of ``a`` from its observers' prior states (gather,
``Pa``). :func:`straddle_costs` computes those corrections and the cost of
every ``(s, delta)`` hypothesis (the sums of
:func:`diagnosis.rewind_kernels.restart_costs`) in one pass, and picks each
sample's best ``delta``; the batched numpy path
(:meth:`StraddleMaps.corrections_at` and ``restart_costs``, which the
compiled switch test ran before) and :meth:`SwitchTest.between` (the numpy
superposition, the reference of ``tests/test_rewind_kernels.py``) give the
same numbers up to rounding (the same products summed in another order).
"""
from __future__ import annotations

import numba
import numpy as np

from .rewind_kernels import _restart_sum

__all__ = ["straddle_costs"]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _straddle(R, hp, obj, Tb, sa, dl, prefix, Xp, U, g0, g1, PaT, E, F, tgt, torder, Wt,
              D, cost, zlast, best):  # pragma: no cover
    # D[i, g] (N_o, n): the restart correction of hypothesis (sa[i], delta_g);
    # cost[i, g], zlast[i, g] as restart_costs with start sa[i] and states
    # dl[sa[i]] + D[i, g]; best[i] the first g of least cost (numpy's argmin)
    n = hp.shape[2]
    na = PaT.shape[1]
    nb = E.shape[1]
    p = F.shape[2]
    G = E.shape[0]
    xa = np.empty(na)
    Db = np.empty(nb)
    dlt = np.empty(dl.shape[1:])
    for i in range(sa.shape[0]):
        s = sa[i]
        for q in range(na):
            v = 0.0
            for r in range(g0.shape[0]):
                v += Xp[s, g0[r], g1[r]] * PaT[r, q]
            xa[q] = v
        for g in range(G):
            for q in range(nb):
                v = 0.0
                for c in range(na):
                    v += E[g, q, c] * xa[c]
                for c in range(p):
                    v += U[i, c] * F[g, q, c]
                Db[q] = v
            for t in range(tgt.shape[0]):
                o = tgt[t]
                for r in range(torder[t]):
                    v = 0.0
                    for q in range(nb):
                        v += Db[q] * Wt[t, r, q]
                    D[i, g, o, r] = v
            for o in range(dl.shape[1]):
                for l in range(n):
                    dlt[o, l] = dl[s, o, l] + D[i, g, o, l]
            c_, zl = _restart_sum(R, hp, obj, Tb, s, dlt)
            cost[i, g] = prefix[s] + c_
            zlast[i, g] = zl
        b = 0
        for g in range(1, G):
            # numpy's argmin: the first least value; a NaN wins where it first occurs
            cb = cost[i, b]
            if cb != cb:
                break
            cg = cost[i, g]
            if cg != cg or cg < cb:
                b = g
        best[i] = b


def straddle_costs(R: np.ndarray, hp: np.ndarray, obj: np.ndarray, Tb: np.ndarray,
                   sa: np.ndarray, dl: np.ndarray, prefix: np.ndarray, Xp: np.ndarray,
                   U: np.ndarray, maps: tuple):
    """The straddle hypotheses of the samples ``sa`` ``(k,)`` of one target mode.

    ``R`` ``(L, N_o)``, ``hp``, ``obj``, ``Tb``, ``prefix`` ``(>= L,)`` as for
    :func:`diagnosis.rewind_kernels.restart_costs`; ``dl`` ``(L, N_o, n)`` the
    plain restart's state changes, ``Xp`` ``(L, N_o, n)`` the window's prior
    states, ``U`` ``(k, p)`` the inputs held over each straddled interval
    (``u[s - 1]``), ``maps`` :meth:`StraddleMaps.kernel_maps`. Returns ``(D,
    cost, zlast, best)``: the corrections ``(k, G, N_o, n)`` (zero outside
    ``b``'s observers), the costs and last-sample maxima ``(k, G)`` and each
    sample's least-cost grid index ``(k,)``.
    """
    g0, g1, PaT, E, F, tgt, torder, Wt = maps
    k = sa.shape[0]
    G = E.shape[0]
    D = np.zeros((k, G) + dl.shape[1:])
    cost = np.empty((k, G))
    zlast = np.empty((k, G))
    best = np.empty(k, dtype=np.int64)
    _straddle(R, hp, obj, Tb, np.ascontiguousarray(sa, np.int64),
              np.ascontiguousarray(dl, dtype=float), np.ascontiguousarray(prefix, dtype=float),
              np.ascontiguousarray(Xp, dtype=float), np.ascontiguousarray(U, dtype=float),
              g0, g1, PaT, E, F, tgt, torder, Wt, D, cost, zlast, best)
    return D, cost, zlast, best
