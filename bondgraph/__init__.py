"""hybond's modelling package: bond graphs, causality, state space, simulation.

Data flows one way: model file -> :class:`BondGraph` -> causality ->
equations -> :class:`StateSpaceModel` -> simulation. The ``diagnosis`` package
consumes the state-space models; this package never imports it.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import (CausalityError, DerivationError, HybondError, Location,  # noqa: F401
                     ModelError, Problem, ScenarioError, SimulationError)
from .model import (DEFAULT_MODE, Automaton, Bond, BondGraph, Element, Guard,  # noqa: F401
                    Mode, Parameter, Signal, Transition)
from .causality_result import AlgebraicLoop, CausalityResult, Diagnostic  # noqa: F401
from .statespace import StateSpaceModel  # noqa: F401

__all__ = [
    "__version__", "load", "loads", "validate", "assign_causality", "derive_state_space",
    "derive_all_modes", "simulate", "derive_equations", "equilibrium", "linearize",
    "linearize_all_modes", "BondGraph", "Element", "Bond", "Parameter", "Signal",
    "Mode", "Guard", "Transition", "Automaton", "DEFAULT_MODE", "StateSpaceModel",
    "CausalityResult", "Diagnostic", "AlgebraicLoop", "Location", "Problem", "HybondError",
    "ModelError", "CausalityError", "DerivationError", "SimulationError", "ScenarioError",
]

# Stages live in their own modules (named for what they hold, never for the
# function they export, so a submodule import cannot shadow the function);
# import them lazily so that a light use (loading a file) does not pay for the
# heavier ones.
_LAZY = {
    "load": ("loader", "load"),
    "loads": ("loader", "loads"),
    "validate": ("validation", "validate"),
    "assign_causality": ("scap", "assign_causality"),
    "derive_state_space": ("derive", "derive_state_space"),
    "derive_all_modes": ("derive", "derive_all_modes"),
    "simulate": ("simulation", "simulate"),
    "derive_equations": ("nonlinear", "derive_equations"),
    "equilibrium": ("operating_point", "equilibrium"),
    "linearize": ("operating_point", "linearize"),
    "linearize_all_modes": ("operating_point", "linearize_all_modes"),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(f".{mod}", __name__), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'bondgraph' has no attribute {name!r}")
