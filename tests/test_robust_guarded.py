"""Modes by the automaton's guards on a handed-over filter's prediction
(``diagnosis.robust_guarded.guarded_modes``) and the supply bias's size they give the
rival (``diagnosis.robust_accommodate.guarded_size``).

A supply's bias that shortens the hysteretic buck converter's on-time to ~9 samples
leaves segments shorter than the mode tracker's window: along the modes it tracks,
the record's cost was lowest near 24 V for the 106-116 V biases (campaign runs 220,
259: sized 24.9 and 22.1 V on main 0953aab, 77-81 % off). Along the modes the guards
give on the biased input's prediction, the cost is lowest within a few per cent of
the truth, and below the tracked modes' best: that size is reported (the modes stay
the tracked ones).
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, fault_free_record, setup
from bondgraph.faults import ActuatorBias

BUCK_220 = {"C": 4.7714841671243834e-05, "L": 0.0010012169700938155, "R": 5.098307375103829,
            "RL": 0.04923155710361096, "Rd": 0.04922031943951873, "Rs": 0.02870167946505859,
            "Vin": 11.586037457150628}
BUCK_259 = {"C": 4.756604362497936e-05, "L": 0.0009655805054298336, "R": 4.840284190808291,
            "RL": 0.05128999553968825, "Rd": 0.04961675373282303, "Rs": 0.028632976978943965,
            "Vin": 12.478354315351723}


# the floor per plant, with the filters the diagnoser runs on the record (its run
# sets their rate to a fifth of the sample rate on a slow plant: the tanks' 0.45 ->
# 2 rad/s, the buck's 9.3e3 -> 4e5): the tanks' guarded modes miss 2 of the valve's
# 6 switches on this record (95.7 % of samples; 99.6 % with the slower filters a
# diagnoser has before its first run); the buck's 58 switches include valleys where
# the off mode's prediction turns back short of the 0.75 A guard (one on-time held
# off, ~140 samples at 12 V; 98.1 %)
@pytest.mark.parametrize("scenario, floor", [("two_tanks_noise", 0.95), ("buck_noise", 0.97)])
def test_guarded_modes_follow_a_fault_free_plant(scenario, floor):
    """On a fault-free record of a plant off nominal (the scenario's noise), the guards
    on the filter's prediction give the plant's own modes on most samples."""
    from diagnosis.robust_guarded import guarded_modes

    sc, D, tr = fault_free_record(scenario, 5)
    dt = float(tr.t[1] - tr.t[0])
    a0 = D.mode_names.index(sc.mode0)
    # (the filters as the diagnoser configures them for this sample rate, as in
    # rival_input: guarded_modes is called inside a run)
    D.run(tr.t, tr.u_nominal, tr.y_measured, x0=sc.x0, mode0=sc.mode0)
    est = guarded_modes(D, tr.t, tr.u_nominal, tr.y_measured, dt, 0, np.full(len(tr.t), a0), sc.x0)
    assert est is not None and (est >= 0).all()
    truth = np.array([D.mode_names.index(str(x)) for x in tr.mode])
    assert np.count_nonzero(np.diff(truth)) >= 6
    assert np.mean(est == truth) >= floor
    # started later, handed over along the plant's modes before: those kept, and the
    # rest as good
    k = len(est) // 2
    later = guarded_modes(D, tr.t, tr.u_nominal, tr.y_measured, dt, k, truth, sc.x0)
    assert (later[:k] == truth[:k]).all() and np.mean(later[k:] == truth[k:]) >= floor


def test_guarded_modes_need_one_state_vector():
    """The drivetrain's modes do not share one state vector (the clutch engaged merges
    the two shafts): no hand-over, no guarded modes."""
    from diagnosis.robust_guarded import guarded_modes

    sc, D = setup("drivetrain_noise")
    N = 50
    t = np.arange(N) * 1e-3
    u = np.zeros((N, len(D.input_names)))
    y = np.zeros((N, len(D.output_names)))
    assert guarded_modes(D, t, u, y, 1e-3, 0, np.zeros(N, int), None) is None


def test_guarded_modes_refuse_a_non_finite_record():
    """A NaN would stop the filter's prediction and every switch after it, silently."""
    from diagnosis.robust_guarded import guarded_modes

    sc, D = setup("two_tanks_noise")
    N = 50
    t = np.arange(N) * 1.0
    u = np.zeros((N, len(D.input_names)))
    y = np.zeros((N, len(D.output_names)))
    y[N // 2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        guarded_modes(D, t, u, y, 1.0, 0, np.zeros(N, int), None)


@pytest.mark.parametrize("par, seed, onset, size", [
    (BUCK_220, 8661183385735815985, 0.00184805317177403, 106.061109372314),
    (BUCK_259, 7903642501040222928, 0.00210215124133288, 115.113438120316),
])
def test_a_large_supply_bias_sized_along_the_guards(par, seed, onset, size):
    phys, r = campaign_run("buck_converter", parameters=par, noise_seed=seed,
                           faults=[ActuatorBias("Vs", onset, offset=size)], onset=onset, input=0)
    assert r.diagnosed == "actuator:Vs"
    e = r.estimates[0]
    assert (e["candidate"], e["kind"], e["source"]) == ("actuator:Vs", "bias", "record fit")
    assert e["size"] == pytest.approx(size, rel=0.05)
    # the bound is the distance to the tracked modes' size (far off: main's estimate)
    assert e["uncertainty_bound"] > 0.5 * size
    assert abs(e["size"] - size) <= e["uncertainty_bound"]
