"""Stuck switches in configurations the automaton does not declare (diagnosis.robust_stuck).

``stuck_configurations`` derives, from the bond graph, the configurations one stuck
junction gives that no mode declares; checked against hand derivations (the buck
converter's transistor and diode both off: no path for the inductor current, only the
capacitor discharging into the load; both on: the supply divided by the two
on-resistances; the motor starter's first section in, the second shorted).

``forced_tracking``: after a switch disagreement, the modes are tracked as the
automaton's commanded mode with the stuck junction forced. Stored draws of the buck's
1000-run campaign (``models/campaigns/buck_converter_robust.yaml``, run in the comment),
rebuilt by ``_robust_runs.campaign_run``: on main (f7adcbb) their mode right was
0.07-0.34, the plant's configuration named by no declared mode, and the stuck-on
transistor was named as the diode.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bondgraph
from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import SwitchStuck
from diagnosis.robust_stuck import configuration_key, stuck_configurations

MODELS = Path(__file__).resolve().parent.parent / "models"


def _numeric(ss):
    return [np.atleast_2d(np.asarray(M, float)) for M in ss.to_numpy({})]


def test_buck_configurations_against_hand_derivation():
    m = bondgraph.load(MODELS / "buck_converter.yaml")
    got = stuck_configurations(m)
    both_off = configuration_key({"sw", "diode"}, m.switches)
    both_on = configuration_key(set(), m.switches)
    assert set(got) == {both_off, both_on}
    v = {k: p.value for k, p in m.parameters.items()}
    L, C, R, RL, Rs, Rd = (v[k] for k in ("L", "C", "R", "RL", "Rs", "Rd"))
    # both off: the inductor has no path (derivative causality, its current 0)
    ss = got[both_off]
    assert ss.states == ["e_C"]
    A, B, Cm, D = _numeric(ss)
    np.testing.assert_allclose(A, [[-1.0 / (C * R)]], rtol=1e-12)
    np.testing.assert_allclose(B, [[0.0]], atol=1e-15)
    np.testing.assert_allclose(Cm, [[0.0], [1.0]], atol=1e-15)
    # both on: Vin Rd / (Rs + Rd) behind Rs || Rd, in series with the winding
    ss = got[both_on]
    A, B, Cm, D = _numeric(ss)
    par = Rs * Rd / (Rs + Rd)
    np.testing.assert_allclose(A, [[-(RL + par) / L, -1.0 / L], [1.0 / C, -1.0 / (R * C)]],
                               rtol=1e-12)
    np.testing.assert_allclose(B, [[Rd / ((Rs + Rd) * L)], [0.0]], rtol=1e-12, atol=1e-15)


def test_starter_configuration_against_hand_derivation():
    m = bondgraph.load(MODELS / "dc_motor_starter.yaml")
    got = stuck_configurations(m)
    key = configuration_key({"byp1"}, m.switches)      # R1 in, R2 shorted: no mode's
    assert list(got) == [key]
    v = {k: p.value for k, p in m.parameters.items()}
    A, B, Cm, D = _numeric(got[key])
    La, J, K, b, Rs, R1, Ra = (v[k] for k in ("La", "J", "K", "b", "Rs", "R1", "Ra"))
    np.testing.assert_allclose(A, [[-(Rs + R1 + Ra) / La, -K / La], [K / J, -b / J]],
                               rtol=1e-12)
    np.testing.assert_allclose(Cm, [[1, 0], [0, 1], [-Rs, 0], [-(Rs + R1), 0]],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(D, [[0], [0], [1], [1]], atol=1e-15)


@pytest.mark.parametrize("name", ["paper", "two_tanks_valve", "drivetrain_clutch"])
def test_one_switch_has_no_undeclared_configuration(name):
    sc = {"paper": "dc_motor_pump_tank"}.get(name, name)
    m = bondgraph.load(MODELS / f"{sc}.yaml")
    assert stuck_configurations(m) == {}


BUCK_6 = {"C": 4.6933126086353854e-05, "L": 0.0010376163060156686, "R": 5.135942040981904,
          "RL": 0.05151264867673251, "Rd": 0.04850638964465939, "Rs": 0.030288005901647392,
          "Vin": 12.181773796364098}
BUCK_118 = {"C": 4.482400656217928e-05, "L": 0.001021530609556553, "R": 5.066000177789679,
            "RL": 0.04820022508546994, "Rd": 0.05235280287253716, "Rs": 0.02855392281051534,
            "Vin": 11.664349228527442}

CASES = [
    # run 6: the transistor stuck on at 1.71 ms while the diode is commanded on (both on)
    ("buck_converter", BUCK_6, 6723017550565208581,
     SwitchStuck("sw", start=0.0017120376277195532, state="on"), 0, "switch:sw"),
    # run 118: the transistor stuck off at 0.28 ms (both off when the automaton commands on)
    ("buck_converter", BUCK_118, 1412497437825271517,
     SwitchStuck("sw", start=0.00027750669855038893, state="off"), 1, "switch:sw"),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label", CASES)
def test_commanded_mode_with_the_junction_forced(system, par, seed, fault, profile, label):
    from diagnosis.campaign.execute import _configurations
    from diagnosis.campaign.spec import load_campaign

    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    c = load_campaign(MODELS / "campaigns" / f"{system}_robust.yaml")
    k = int(np.searchsorted(r.t, fault.start))
    # the plant leaves the declared modes, the estimate follows it
    assert any(str(x) not in c.model.modes for x in phys[k:])
    est = _configurations(c, [str(x) for x in r.mode_estimate])
    assert mode_right_from(r, phys, fault.start, estimate=est) >= 0.99
    named = [d.candidate for d in r.discrete_faults if d.candidate]
    assert named and named[0] == label


def test_mode_plot_draws_undeclared_configurations(tmp_path):
    """The report's mode figure gives a configuration no mode declares its own row (the
    robust method names one for a stuck switch; it raised ValueError there)."""
    from diagnosis.report import plot_modes
    from diagnosis.result import DiagnosisResult

    t = np.arange(6) * 0.1
    est = ["on", "off", "on[sw=off]", "on[sw=off]", None, "on"]
    truth = ["on", "off", "on[sw=off]", "on[sw=off]", "off[diode=on]", "on"]
    res = DiagnosisResult(t=t, residuals=np.zeros((6, 2, 2)), thresholds=np.ones((2, 2)),
                          signatures=np.zeros((6, 2, 2), bool), alarms=np.zeros((6, 2), bool),
                          isolated=[], mode_estimate=est, mode_votes=np.zeros((6, 2), np.intp),
                          mode_names=["on", "off"], output_names=["iL", "v"],
                          monitored=np.ones((2, 2), bool), method="robust")
    out = plot_modes(res, tmp_path / "modes.png", true_modes=truth)
    assert Path(out).stat().st_size > 0
