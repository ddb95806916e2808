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

__all__ = ["state_completions", "state_jumps", "union_states"]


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


def state_jumps(model, models: Mapping, values=None) -> dict:
    """``{(a, b): J}`` for :class:`~diagnosis.ObserverBank` ``jumps=``: ``x_b = J x_a`` at a switch.

    From :meth:`bondgraph.reinit.StorageMap.carry`, the simulator's rule
    (energy variables projected onto the new mode's junction constraints in
    the metric of the storage constants: momentum shared when a clutch
    engages), evaluated on unit states with zero input. Only the pairs whose
    map is not the plain continuity of same-named states.

    Notes
    -----
    The input part of the rule is ignored (a hand-over maps observer states
    only); exact for constraints between storage elements.
    """
    from bondgraph.reinit import StorageMap

    out = {}
    names = list(models)
    maps: dict = {}
    for a in names:
        for b in names:
            if a == b:
                continue
            sa, sb = models[a], models[b]
            if list(sa.state_elements) == list(sb.state_elements) and sa.state_kind == sb.state_kind:
                continue
            pv = sa.parameter_values(values)
            key = tuple(sorted((str(k), float(v)) for k, v in pv.items()))
            sm = maps.get(key)
            if sm is None:
                sm = maps[key] = StorageMap(model, pv)
            na, nb = len(sa.states), len(sb.states)
            u0 = np.zeros(len(sa.inputs))
            J = np.column_stack([sm.carry(np.eye(na)[k], sa, sb, u0) for k in range(na)]) \
                if na else np.zeros((nb, 0))
            J[np.abs(J) < 1e-14 * max(1.0, float(np.abs(J).max(initial=0.0)))] = 0.0
            cont = np.zeros((nb, na))
            for r, st in enumerate(sb.states):
                if st in sa.states:
                    cont[r, sa.states.index(st)] = 1.0
            if not np.allclose(J, cont):
                out[(a, b)] = J
    return out
