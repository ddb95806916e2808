"""Issue 9 "Done when", on every bundled switched system (the paper's included).

With ``hybond diagnose``'s defaults — default poles, thresholds learnt from a
fault-free run, the scenario's measurement noise — on each system of
docs/models.md:

* ``no_alarm``: no alarm (sensor or discrete) on the fault-free run;
* ``mode``: estimated mode = physical mode on >= 99 % of the samples;
* ``bias``: a single sensor bias of 5 noise sigmas is isolated to the right
  output, and only to it, within 10 observer time constants of its onset.

The runs are the bundled scenarios (``tests/_diag_systems.py`` lists them;
``python tests/_diag_systems.py`` prints the numbers as a table).
CHECKS holds the (system, check) pairs this suite asserts; the pairs of
issue 9 not in it are not met yet (docs/models.md, "Acceptance", has the
numbers).
"""
from __future__ import annotations

import warnings

import pytest

from _diag_systems import SYSTEMS, bias_numbers, fault_free_numbers

ALL = ("no_alarm", "mode", "bias")
CHECKS = {
    "dc_motor_pump_tank": ("no_alarm", "mode", "bias"),
    "two_tanks_valve": ("no_alarm", "mode", "bias"),
    "drivetrain_clutch": ("no_alarm", "mode", "bias"),
    "buck_converter": ("no_alarm", "mode", "bias"),
    "dc_motor_starter": ("no_alarm", "mode", "bias"),
}
CASES = [(s, c) for s in SYSTEMS for c in CHECKS.get(s, ())]

_cache: dict = {}


def _numbers(system: str, which) -> dict:
    # one diagnosis per scenario for the whole module
    key = (system, which.__name__)
    if key not in _cache:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            _cache[key] = which(system)
    return _cache[key]


@pytest.mark.parametrize("system,check", CASES, ids=[f"{s}:{c}" for s, c in CASES])
def test_issue9_done_when(system, check):
    d = _numbers(system, bias_numbers if check == "bias" else fault_free_numbers)
    if check == "no_alarm":
        assert d["false_alarms"] == [], d
    elif check == "mode":
        assert d["accuracy"] >= 0.99, d
    else:
        assert d["bias_alarms_before"] == [], d
        assert d["delay"] is not None and d["delay_taus"] <= 10.0, d
        assert d["wrong_outputs"] == [], d


def test_every_bundled_switched_linear_system_is_in_the_acceptance():
    """Every bundled switched LINEAR model is in the acceptance.

    Issue 9 is about switched linear models. A nonlinear model (sim3tanks:
    orifice laws, 4 valve configurations that are fault modes, no automaton,
    no fault-free scenario) is diagnosed through per-mode linearisation
    (``bondgraph.linearize_all_modes``); the scenario pipeline
    (``diagnose_scenario``) derives linear state spaces and refuses it with a
    clear error, and its operating-point offsets are not modelled by the
    bank, so it is outside this acceptance (docs/models.md, "Acceptance").
    """
    from pathlib import Path

    import bondgraph
    from bondgraph.nonlinear import is_nonlinear

    models = Path(__file__).resolve().parent.parent / "models"
    loaded = {p.stem: bondgraph.load(p) for p in models.glob("*.yaml")}
    switched = {n for n, m in loaded.items() if len(m.modes) > 1}
    linear = {n for n in switched if not is_nonlinear(loaded[n])}
    assert linear == set(SYSTEMS)
    # the exclusion is only for nonlinear models, and says so in the docs
    excluded = switched - linear
    doc = (models.parent / "docs" / "models.md").read_text()
    assert all(n in doc for n in excluded)
