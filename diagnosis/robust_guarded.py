"""Modes by the automaton's own guards on a handed-over filter's prediction, in the
robust method: the mode sequence a fault hypothesis implies where the mode tracker
cannot resolve it.

The tracker (:func:`diagnosis.robust_modes.track`) decides a switch on evidence
over a window of samples. A supply's bias that shortens a hysteretic converter's
on-time to a few samples (the buck's 106 V bias: ~9 samples at 2 MHz, against ~140
at the nominal 12 V) leaves segments shorter than that window: the tracker holds
the long mode through most of them, and the record's cost along what it tracked is
lowest at a wrong size (the buck's 106-116 V biases sized 22-25 V, although along
the plant's own modes the cost is lowest at the truth). The plant's controller,
though, switches where its guard holds, and the guard is a relation of the outputs
the hypothesis predicts.

:func:`guarded_modes` runs one filter along the record (:class:`~diagnosis.robust_filters.DFilter`
of the mode it is in, on the input the hypothesis gives), handed over at each
switch as :func:`~diagnosis.robust_accommodate.record_cost` hands it over (the mode
entered starts from the one-step prediction of the mode left), and switches where a
guard out of the current mode holds on the filter's one-step output prediction:
the step that holds the crossing (located on the guard's margin, linear between the
samples) is given to the mode entered when the crossing lies in its first half.
The prediction, not the reading, decides: on a slow ramp the noise makes a reading
cross a threshold samples early, and a fast ramp's crossing falls between two
samples that both read short of it.

Only for models whose modes share one state vector and whose guards are affine in
the outputs (else None).

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import numpy as np

from .robust_filters import start_state
from .robust_size import _guard_margins, _shared_states

__all__ = ["guarded_modes"]


def guarded_modes(dg, t, u, y, dt, ks, before, x0):
    """Mode indices (N,) from sample ``ks`` on (``before[:ks]`` before it) as the
    automaton's guards give them on a handed-over filter's one-step prediction of the
    outputs (see the module docstring), or None when the modes do not share one state
    vector or a guard is not affine in the outputs.

    ``u`` (N, p) is the input the hypothesis gives the plant (a corrected input for
    an actuator's fault), ``y`` (N, m) the readings. ``before`` (N,) mode indices
    (entries from ``ks`` on unused): the filter is handed over along them from the
    first sample, started at the known initial state ``x0`` (state name -> value),
    else at the least-squares estimate of the first sample; the run from ``ks``
    starts in mode ``before[ks]`` (>= 0) from the state they reach there.

    Parameters
    ----------
    dg : RobustDiagnoser
        The diagnoser (its filters, guards and parameters).
    t : (N,) array
        Sample times [s].
    u, y : (N, p), (N, m) arrays
        Inputs and readings, finite (missing readings filled first, as
        :meth:`~diagnosis.robust.RobustDiagnoser.run` does).
    dt : float
        Sample period [s].
    ks : int
        First sample the guards decide.
    before : (N,) int array
        Mode indices the filter is handed over along before ``ks``.
    x0 : dict or None
        Initial state (state name -> value).

    Returns
    -------
    (N,) int array or None

    Raises
    ------
    ValueError
        When ``u`` or ``y`` holds a non-finite value (a NaN would stop the filter's
        prediction, and with it every switch after it, silently).

    Notes
    -----
    A guard decides on one prediction, not on evidence over a window: a switch the
    guard's margin grazes within the noise is taken or missed by that prediction
    alone (the buck's valleys where the off mode's prediction turns back just short
    of the 0.75 A guard lose an on-time). The modes are meant for a size search
    compared by the record's cost, not reported as the mode estimate.
    """
    N, m = y.shape
    if not (np.isfinite(u).all() and np.isfinite(y).all()):
        raise ValueError("guarded_modes: non-finite input or reading; fill missing samples "
                         "first (RobustDiagnoser.run holds the last reading)")
    before = np.asarray(before)
    if _shared_states(dg) is None or not (0 <= ks < N) or before[ks] < 0:
        return None
    affine = _guard_margins(dg)[1]
    if affine is None:
        return None
    banks = dg._banks(dt)
    w = np.hstack([u, y, np.ones((N, 1))])
    x = start_state(banks[max(int(before[0]), 0)], x0, u[0], y[0])
    k = 0
    while k < ks:
        # the hand-over along the modes before ks (no mode: the last one's filter)
        nxt = np.flatnonzero(before[k + 1:ks] != before[k])
        k1 = k + 1 + int(nxt[0]) if nxt.size else ks
        a = int(before[k]) if before[k] >= 0 else a if k else 0
        x = banks[a].run(w[k:k1 + 1], x)[1][k1 - k]
        k = k1
    a0 = int(before[ks])
    est = np.full(N, -1)
    est[:ks] = before[:ks]
    a, k = a0, ks
    # the span run at a time: twice the last segment's length (at least 16 samples),
    # doubled while no guard holds (a mode's filter run past its switch is wasted)
    span = 16
    while k < N:
        hi = min(N, k + span)
        df = banks[a]
        _, xs = df.run(w[k:min(N, hi + 1)], x)      # xs[i]: the prediction of sample k + i
        yh = xs @ df.C.T + u[k:k + xs.shape[0]] @ df.D.T
        Ga, gb, dsts = affine[a]
        i = None
        if len(dsts):
            g = yh @ Ga.T + gb
            rows = np.flatnonzero((g[1:] >= 0.0).any(axis=1))
            if rows.size:
                i = 1 + int(rows[0])
        if i is None:
            n_ = hi - k
            est[k:hi] = a
            if hi >= N:
                break
            x, k, span = xs[n_], hi, 2 * span
            continue
        gi = int(np.flatnonzero(g[i] >= 0.0)[0])
        g0, g1 = float(g[i - 1, gi]), float(g[i, gi])
        tau = -g0 / (g1 - g0) if g1 > g0 and g0 < 0.0 else 0.0
        # (each mode entered holds at least its first sample: no chattering in place)
        kk = max(k + 1, k + i - (1 if tau < 0.5 else 0))
        est[k:kk] = a
        span = max(16, 2 * (kk - k))
        x = xs[kk - k]
        a, k = int(dsts[gi]), kk
    return est
