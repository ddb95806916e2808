"""Observer-based fault diagnosis of switched linear systems.

Consumes state-space models per mode (``bondgraph.StateSpaceModel`` or plain
``(A, B, C, D)`` tuples) and measured data; never reads bond graphs itself
(:func:`observer_bond_graph` builds one from a given model).

Implements Abboudi & Belmajdoub, "Hybrid Diagnosis Method Applied to Switched
Mechatronic Systems", JESA 54(5), 2021: one Luenberger observer per mode and
output, residuals, sensor signatures (Table 2) and active-mode
identification, plus hybond's own decision method, ``"rewind"`` (see
:mod:`diagnosis.rewind`, the registry of methods :mod:`diagnosis.methods`
and ``docs/diagnosis.md``).

The names below are imported on first use (PEP 562): ``import diagnosis``
and the ``hybond`` command line (whose ``diagnose`` plugin lives in
:mod:`diagnosis.cli`) do not pay for scipy and python-control until a bank
is built.
"""
from __future__ import annotations

import importlib

__all__ = [
    "ObserverBank", "DiagnosisResult", "Switch", "DiscreteFault", "Options", "Stream",
    "observer_gain", "is_observable", "thresholds_from_data", "as_thresholds",
    "observer_bond_graph", "observer_model_text", "BankError", "UnobservableError", "PolePlacementError",
    "ThresholdError", "fault_signatures", "FaultSignatures", "SignatureError",
    "ThresholdError", "diagnose_scenario", "method_names",
]

_WHERE = {
    "ObserverBank": "bank", "BankError": "bank",
    "Options": "options", "Stream": "streaming",
    "PolePlacementError": "observers", "UnobservableError": "observers",
    "is_observable": "observers", "observer_gain": "observers",
    "observer_model_text": "observer_bg", "observer_bond_graph": "observer_bg",
    "DiagnosisResult": "result", "DiscreteFault": "result", "Switch": "result",
    "ThresholdError": "thresholds", "as_thresholds": "thresholds",
    "thresholds_from_data": "thresholds",
    "fault_signatures": "signatures", "FaultSignatures": "signatures",
    "SignatureError": "signatures",
    "diagnose_scenario": "pipeline", "method_names": "methods",
}


def __getattr__(name: str):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'diagnosis' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
