"""Observer-based fault diagnosis of switched linear systems.

Consumes state-space models per mode (``bondgraph.StateSpaceModel`` or plain
``(A, B, C, D)`` tuples) and measured data; never reads bond graphs itself
(:func:`observer_bond_graph` builds one from a given model).

Implements Abboudi & Belmajdoub, "Hybrid Diagnosis Method Applied to Switched
Mechatronic Systems", JESA 54(5), 2021: one Luenberger observer per mode and
output, residuals, sensor signatures (Table 2) and active-mode
identification, plus hybond's default decision method (see
:mod:`diagnosis.engine` and ``docs/diagnosis.md``).
"""
from __future__ import annotations

from .bank import BankError, ObserverBank
from .engine import Options, Stream
from .observers import PolePlacementError, UnobservableError, is_observable, observer_gain
from .observer_bg import observer_model_text
from .result import DiagnosisResult, DiscreteFault, Switch
from .thresholds import ThresholdError, as_thresholds, thresholds_from_data

__all__ = [
    "ObserverBank", "DiagnosisResult", "Switch", "DiscreteFault", "Options", "Stream",
    "observer_gain", "is_observable", "thresholds_from_data", "as_thresholds",
    "observer_bond_graph", "observer_model_text", "BankError", "UnobservableError", "PolePlacementError",
    "ThresholdError",
]


from .observer_bg import observer_bond_graph  # noqa: E402
