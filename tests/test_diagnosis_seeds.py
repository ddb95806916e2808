"""Failures found by running issue 9's acceptance over many noise seeds
(``benchmarks/diag_seeds.py``), each pinned on a seed that showed it.

A sensor is not declared faulty on a per-sample excursion while a guard out
of the active mode nearly holds (a switch may be under way that the switch
test cannot place yet): the latch waits, at most a window (docs/diagnosis.md,
rewind item 1). Without that rule, DC motor starter, 0.1 V bias on vt from
3 s, seed 0: once vt is latched, the resistor stage switching at 6.396 s
between two samples is restarted from fewer outputs and the current's
residual jumps before the switch is accepted: i is declared faulty at 6.398
s next to vt (7 of 20 seeds, 0-19).

Runs are the bundled scenarios, shortened past the failure (the learning run
is shortened with them, so the thresholds are those of the shortened run).
"""
from __future__ import annotations

import dataclasses
import warnings

from _diag_systems import SCEN

from bondgraph.scenario import load_scenario
from diagnosis import diagnose_scenario


def _run(name: str, seed: int, t_end: float):
    sc = load_scenario(SCEN / f"{name}.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return diagnose_scenario(dataclasses.replace(sc, seed=seed, t_end=t_end))


def test_starter_bias_names_only_the_biased_sensor_seed_0():
    run = _run("starter_bias_vt", 0, 7.0)
    res, tr = run.result, run.trajectory
    assert [n for _, n in res.isolated] == ["vt"]
    assert 3.0 <= res.isolated[0][0] <= 3.0 + 10 * run.info["time_constant"]
    # the stage switch that used to raise the alarm is found
    assert any(s.target == "start2" and abs(s.onset - 6.396) < 0.005 for s in res.switches)
