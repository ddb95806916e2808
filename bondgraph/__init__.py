"""hybond's modelling package: bond graphs, causality, state space, simulation.

Data flows one way: model file -> :class:`BondGraph` -> causality ->
equations -> :class:`StateSpaceModel` -> simulation. The ``diagnosis`` package
consumes the state-space models; this package never imports it.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import (CausalityError, DerivationError, HybondError, Location,  # noqa: F401
                     ModelError, Problem, ScenarioError, SimulationError)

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
# heavier ones, and ``import bondgraph`` (the CLI's start-up, ``hybond
# --help``) imports neither sympy, networkx nor numpy.
_LAZY = {
    **{name: ("model", name) for name in ("DEFAULT_MODE", "Automaton", "Bond", "BondGraph",
                                          "Element", "Guard", "Mode", "Parameter", "Signal",
                                          "Transition")},
    **{name: ("causality_result", name) for name in ("AlgebraicLoop", "CausalityResult",
                                                     "Diagnostic")},
    "StateSpaceModel": ("statespace", "StateSpaceModel"),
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
    import importlib

    if name in _LAZY:
        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(f".{mod}", __name__), attr)
        globals()[name] = value
        return value
    if not name.startswith("_"):
        # ``import bondgraph; bondgraph.model`` worked while __init__ imported
        # the submodules eagerly; keep it working.
        import importlib.util

        if importlib.util.find_spec(f"{__name__}.{name}") is not None:
            return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'bondgraph' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
