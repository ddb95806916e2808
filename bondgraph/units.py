"""Units of a model's signals, as declared in the model file, for labels and headers.

A detector's ``unit:`` is the unit of what it measures; a source's ``unit:``
(or the unit of the parameter its value names) is the unit of the input; a
signal's ``unit:`` its own. Nothing is inferred beyond that: a name without a
declared unit is labelled by its name alone.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # no sympy import for a label
    from .model import BondGraph

__all__ = ["signal_units", "label"]


def signal_units(model: BondGraph) -> dict[str, str]:
    """Input, output and signal name -> declared unit (names without one are left out)."""
    out: dict[str, str] = {}
    by_symbol = {p.symbol: p for p in model.parameters.values()}
    for name in list(model.inputs) + list(model.outputs):
        el = model.elements.get(name)
        if el is not None:
            unit = el.unit
            if not unit and el.value is not None and el.value in by_symbol:
                unit = by_symbol[el.value].unit  # Se {value: Ua} with Ua: {unit: V}
            if unit:
                out[name] = unit
    for name, sig in model.signals.items():
        if sig.unit:
            out[name] = sig.unit
    return out


def label(name: str, units: Mapping[str, str] | None, measured_of: str | None = None) -> str:
    """``"omega [rad/s]"`` when ``units`` knows the unit of ``name`` (or of
    ``measured_of``, for a derived column such as ``omega_measured``), else ``name``."""
    unit = (units or {}).get(measured_of or name)
    return f"{name} [{unit}]" if unit else name
