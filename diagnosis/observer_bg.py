"""The bond graph of one Luenberger observer (section 5.3 of the reference paper).

The observer ``O_ij`` of mode ``i`` and output ``j`` is the model's bond graph
(integral causality, mode ``i``) plus one modulated source per storage element
injecting the matching component of ``L_ij (y_j - yhat_j)``; ``yhat_j`` is the
observer graph's own detector ``j`` and ``y_j`` the measurement, a signal named
``<output>_meas``.

Physics of the injection
------------------------
A storage element's state equation is written by the variable its port
*receives*: an I integrates its effort (``dp/dt = e``), a C its flow
(``dq/dt = f``). An injection enters the state equation only as an effort at
an I (an MSe on a 1-junction shared with the I) or a flow at a C (an MSf on a
0-junction shared with the C). The paper's section 5.3 and Figures 8-11 put
an MSf at the I and an MSe at the C: with integral causality an MSf on the
I's 1-junction would impose the I's flow (derivative causality, no state),
and an MSe on the C's 0-junction would impose the C's effort. hybond follows
the physics.

Every storage bond ``X -> S`` is cut by a new junction (``X -> J_S -> S``, a
1-junction for an I, a 0-junction for a C) carrying the source, so the
injection reaches exactly one storage element whatever its neighbourhood.

For co-energy states (``f_I = p/I``, ``e_C = q/C``, the paper's ``(i,
omega, l)``) the injection is scaled by the element's value: ``e = I
L_k (y_j - yhat_j)`` gives ``df_I/dt = ... + L_k (y_j - yhat_j)``; likewise
``f = C L_k (y_j - yhat_j)`` at a C. For energy states no scaling.

The derived state matrix of the result is ``A_i - L_ij C_ij`` and its input
matrix ``[B_i - L_ij D_ij, L_ij]`` for the inputs ``[u, y_j]``.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy

from bondgraph.errors import HybondError
from bondgraph.model import BondGraph

__all__ = ["observer_bond_graph", "observer_model_text", "ObserverGraphError"]


class ObserverGraphError(HybondError):
    """The observer bond graph cannot be built (unknown mode/output, bad gain)."""


def _fmt(expr) -> str:
    if isinstance(expr, (int, float, np.floating)):
        return repr(float(expr))
    return sympy.sstr(expr)


def _q(text: str) -> str:
    # YAML double-quoted scalar: backslash and quote escaped
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def observer_model_text(model: BondGraph, mode: str, output, gain: Sequence[float] | np.ndarray,
                        states: str = "coenergy") -> str:
    """The observer bond graph as a model file (format ``hybond/1``).

    Parameters
    ----------
    model : BondGraph
    mode : str
        Mode ``i`` of the observer.
    output : int or str
        Output ``j`` (0-based index or detector name).
    gain : sequence of float
        ``L_ij`` in the state order of ``derive_state_space(model, mode,
        states=states)`` (storage elements in file order).
    states : {"coenergy", "energy"}
        State variables the gain refers to.
    """
    if states not in ("coenergy", "energy"):
        raise ObserverGraphError(f"states must be 'coenergy' or 'energy', got {states!r}")
    mode = model.resolve_mode(mode)
    outs = model.outputs
    if isinstance(output, (int, np.integer)) and not isinstance(output, bool):
        if not 0 <= output < len(outs):
            raise ObserverGraphError(f"output index {output} out of range 0..{len(outs) - 1}")
        out = outs[int(output)]
    elif output in outs:
        out = output
    else:
        raise ObserverGraphError(f"unknown output {output!r}; outputs are {', '.join(outs)}")
    storages = model.storage_elements
    gains = np.asarray(gain, dtype=float).reshape(-1)
    if gains.size != len(storages):
        raise ObserverGraphError(f"gain has {gains.size} entries but the model has "
                                 f"{len(storages)} storage elements "
                                 f"({', '.join(e.name for e in storages)})")
    taken = set(model.elements) | set(model.parameters) | set(model.signals) | set(outs)

    def fresh(base: str) -> str:
        name, k = base, 1
        while name in taken:
            k += 1
            name = f"{base}_{k}"
        taken.add(name)
        return name

    meas = fresh(f"{out}_meas")
    implicit = {p.symbol: p for p in model.parameters.values() if p.implicit}
    lines = ["format: hybond/1", f"name: {model.name}_observer_{mode}_{out}",
             f"description: {_q(f'Luenberger observer of {model.name}, mode {mode}, output {out}')}",
             "parameters:"]
    for p in model.parameters.values():
        if p.implicit:
            continue
        val = _fmt(p.value) if not p.derived else _fmt(p.expr)
        extra = f", unit: {_q(p.unit)}" if p.unit else ""
        lines.append(f"  {p.name}: {{value: {_q(val)}{extra}}}")
    gnames = []
    for e, L in zip(storages, gains):
        g = fresh(f"K_{e.name}")
        gnames.append(g)
        lines.append(f"  {g}: {{value: {float(L)!r}, description: {_q(f'observer gain on {e.name}')}}}")
    lines.append("signals:")
    lines.append(f"  {meas}: {{description: {_q(f'measured {out}')}}}")
    lines.append("elements:")

    def value_text(e) -> str | None:
        v = e.value
        if v is None:
            return None
        if v.is_Symbol and v in implicit:
            return _fmt(implicit[v].value)
        return _fmt(v)

    for e in model.elements.values():
        parts = [f"type: {_q(e.type)}"]
        vt = value_text(e)
        if vt is not None:
            parts.append(f"value: {_q(vt)}")
        if e.switch:
            parts.append("switch: true")
        lines.append(f"  {e.name}: {{{', '.join(parts)}}}")
    bonds = []
    cut = {}
    for e, g in zip(storages, gnames):
        sb = model.bonds_of(e.name)
        if len(sb) != 1:
            raise ObserverGraphError(f"storage element {e.name!r} must have exactly one bond")
        b = sb[0]
        jn = fresh(f"J_{e.name}")
        src = fresh(f"{'MSe' if e.type == 'I' else 'MSf'}_{e.name}")
        jtype = "1" if e.type == "I" else "0"
        scale = "" if states == "energy" else f"({value_text(e)})*"
        # The source's bond points into the new junction, so its variable adds
        # to the storage element's integrated one whichever way the storage
        # bond points (X -> J -> S: dq/dt = f_X + f_s; S -> J -> X: -dq/dt + f_s = f_X).
        expr = f"{scale}{g}*({meas} - {out})"
        lines.append(f"  {jn}: {{type: {_q(jtype)}}}")
        lines.append(f"  {src}: {{type: {'MSe' if e.type == 'I' else 'MSf'}, value: {_q(expr)}}}")
        cut[b.name] = (b, jn, src)
    for b in model.bonds:
        if b.name in cut:
            _, jn, src = cut[b.name]
            bonds += [(b.tail, jn), (jn, b.head), (src, jn)]
        else:
            bonds.append((b.tail, b.head))
    lines.append("bonds:")
    lines += [f"  - {t} -> {h}" for t, h in bonds]
    off = list(model.modes[mode].off)
    lines.append("modes:")
    lines.append(f"  {mode}: {{off: [{', '.join(off)}]}}")
    return "\n".join(lines) + "\n"


def observer_bond_graph(model: BondGraph, mode: str, output, gain: Sequence[float] | np.ndarray,
                        states: str = "coenergy") -> BondGraph:
    """The bond graph of observer ``O_ij`` (see the module notes).

    Parameters are those of :func:`observer_model_text`; the result is read
    back through :func:`bondgraph.loads`, so it is validated exactly like a
    model file. Its inputs are the model's inputs followed by the signal
    ``<output>_meas`` (the measured ``y_j``); its outputs are the estimates.
    """
    from bondgraph import loads

    return loads(observer_model_text(model, mode, output, gain, states))
