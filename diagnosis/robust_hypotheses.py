"""Fault hypotheses of the robust method and their innovation responses.

A hypothesis is ``(label, kind, target)``: ``("sensor:<o>", "bias" | "drift" |
"gain", o)``, ``("actuator:<u>", "bias" | "gain", u)`` or ``("component:<p>",
"parameter", p)``. Its response is the innovation a unit fault (signal units,
relative gain or relative parameter change) leaves on one mode's filter, from
rest at the first sample of a window.
"""
from __future__ import annotations

import numpy as np

__all__ = ["hypotheses", "responses", "key_target"]


def hypotheses(dg, faults):
    hyp = []
    for o in dg.output_names:
        for kind in ("bias", "drift", "gain"):
            hyp.append((f"sensor:{o}", kind, o))
    for u in dg.input_names:
        for kind in ("bias", "gain"):
            hyp.append((f"actuator:{u}", kind, u))
    pars = []
    for f in dg.filters:
        for sn in f.sens:
            # a parameter that only sets a source value is an actuator fault
            if (np.any(sn[2]) or np.any(sn[3]) or np.any(sn[4]) or np.any(sn[5])) \
                    and sn[0] not in pars:
                pars.append(sn[0])
    for p in pars:
        hyp.append((f"component:{p}", "parameter", p))
    if faults is not None:
        allowed = {f.name if hasattr(f, "name") else str(f) for f in faults}
        hyp = [h for h in hyp if h[0] in allowed]
    return hyp


def responses(dg, df, t, u, y, xs, skip=(), sensors_only=False, only=None):
    """Innovation response of each hypothesis through filter ``df``, from rest at
    the first sample (unit size: signal units, relative gain or parameter change);
    without the ``(label, kind)`` in ``skip``, only the sensors' with
    ``sensors_only``, only ``only`` if given (see :func:`diagnosis.robust_isolate.onset_search`)."""
    L = t.shape[0]
    tt = t - t[0]
    resp = {}
    for (label, kind, target) in dg.hyp:
        if (label, kind) in skip or (sensors_only and not label.startswith("sensor:")) \
                or (only is not None and (label, kind) != only):
            continue
        if kind in ("bias", "drift", "gain") and label.startswith("sensor:"):
            j = dg.output_names.index(target)
            sgn = {"bias": np.ones(L), "drift": tt, "gain": y[:, j]}[kind]
            resp[(label, kind)] = df.sensor_response(j, sgn)
        elif label.startswith("actuator:"):
            q = dg.input_names.index(target)
            sgn = np.ones(L) if kind == "bias" else u[:, q]
            resp[(label, kind)] = df.actuator_response(q, sgn)
        elif kind == "parameter":
            if target not in df.sens:
                continue
            # per unit relative change of the parameter
            resp[(label, kind)] = df.param_response(target, xs, u) * df.sens[target][3]
    return resp


def key_target(key, hyp):
    for label, kind, target in hyp:
        if (label, kind) == key:
            return target
    raise KeyError(key)
