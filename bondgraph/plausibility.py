"""Physically suspicious element values: lint warnings, not errors.

A negative resistance (or damping), a negative or zero capacitance or
inertance is accepted by the format -- an active element, a model under
construction -- but is almost always a sign slip or a missing unit. The
causality lint reports it as ``C203`` (a warning; ``--strict`` fails on it).

Notes
-----
Values are evaluated in double precision with the file's parameter values
(:meth:`~bondgraph.model.BondGraph.parameter_floats`, no sympy); an element whose value
reads outputs or signals, or cannot be evaluated, is not checked.
"""
from __future__ import annotations

import math

from .causality_result import Diagnostic
from .errors import HybondError
from .light_expressions import float_of
from .model import BondGraph, raw_field

__all__ = ["suspicious_values"]

_WHAT = {"R": "resistance (damping)", "C": "capacitance (compliance)",
         "I": "inertance (inertia, inductance)"}


def suspicious_values(model: BondGraph) -> list[Diagnostic]:
    """``C203`` warnings for R < 0, C <= 0 and I <= 0, in element order.

    Parameters
    ----------
    model : BondGraph

    Returns
    -------
    list of Diagnostic
        ``mode`` None (values do not depend on the mode).
    """
    try:
        values = model.parameter_floats()
    except (HybondError, ValueError, TypeError, ArithmeticError):
        return []  # a model whose values cannot be computed has other messages
    out = []
    for e in model.elements.values():
        value = raw_field(e, "value")  # light or sympy: no sympy built for the check
        if e.type not in _WHAT or value is None:
            continue
        try:
            v = float_of(value, values)
        except (KeyError, TypeError, ValueError, ArithmeticError, AttributeError):
            continue  # reads outputs or signals, or has no value
        if not math.isfinite(v):
            continue
        bad = v < 0 if e.type == "R" else v <= 0
        if not bad:
            continue
        sign = "negative" if v < 0 else "zero"
        hint = ("a passive element dissipates: R >= 0; check the sign and the unit"
                if e.type == "R" else
                f"a storage element needs {e.type} > 0 (its state equation divides by it); "
                "check the sign and the unit")
        out.append(Diagnostic("C203", "warning",
                              f"{e.type}:{e.name} has a {sign} {_WHAT[e.type]}: {v:g}",
                              (e.name,), (), None, e.location, hint))
    return out
