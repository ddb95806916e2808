"""Union-state completions from a bond graph, for the bank's hand-over.

A storage element in derivative causality in mode ``i`` is not a state there,
but its energy variable is fixed by the junction structure (a clutch engaged:
``omega_2 = omega_1``). :func:`state_completions` gives, per mode, the matrix
``Mx_i`` with ``x_U = Mx_i x_i`` over the bank's union state, from
:class:`bondgraph.reinit.StorageMap` (the simulator's own switching rule), so
that an observer handed over from that mode starts from the constrained value.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["state_completions", "union_states"]


def union_states(models: Mapping) -> list[str]:
    """Every state name of every mode, in order of first appearance (the bank's order)."""
    out: list[str] = []
    for ss in models.values():
        out += [s for s in ss.states if s not in out]
    return out


def state_completions(model, models: Mapping, values=None) -> dict:
    """``{mode: Mx}`` for :class:`~diagnosis.ObserverBank` ``completions=``.

    Parameters
    ----------
    model : bondgraph.BondGraph
    models : mapping of mode to bondgraph.StateSpaceModel
        As given to the bank (same modes, same state kind).
    values : mapping of parameter name to float, optional
        Parameter overrides (as for ``to_numpy``).

    Returns
    -------
    dict
        Only the modes whose state set differs from the union; a mode whose
        states the reinitialisation rule cannot express is left out (its
        default, the selection of its own states, applies).

    Notes
    -----
    The input part of the constraint (``Mu u``, e.g. a capacitor across a
    voltage source) is ignored: the hand-over is a map on observer states
    only. Exact for constraints between storage elements (clutches, rigid
    couplings, capacitors in parallel).
    """
    from bondgraph.reinit import StorageMap

    union = union_states(models)
    out = {}
    maps: dict = {}
    for mode, ss in models.items():
        if list(ss.states) == union:
            continue
        pv = ss.parameter_values(values)
        key = tuple(sorted((str(k), float(v)) for k, v in pv.items()))
        sm = maps.get(key)
        if sm is None:
            sm = maps[key] = StorageMap(model, pv)
        got = sm.completion(ss, union)
        if got is None:
            continue
        Mx = np.asarray(got[0], dtype=float)
        Mx[np.abs(Mx) < 1e-14 * max(1.0, float(np.abs(Mx).max()))] = 0.0
        out[mode] = Mx
    return out
