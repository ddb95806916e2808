"""Actuator fault accommodation of the robust method (diagnosis.robust_accommodate.retrack_input).

Every mode's filter is given the commanded input, so an actuator fault misleads them
all alike: after it, no mode may explain the outputs (the starter's supply read directly
by two voltage sensors: "no mode" for the rest of the record) or the tracker follows the
mode whose error best absorbs the fault (the buck's transistor, the two tanks' valve).
Once an actuator is isolated with a size, the modes are tracked again on the input the
plant received by the estimate, the size fitted again over the whole record along the
accommodated modes until every output is explained and what is left of the fault is
within its standard error (the tolerances fitted with it, fixed by the samples before
the onset: ``remaining_fault``). A gain at or below -1 (the pump reversed) is
accommodated like any other.

Each case is one stored draw of the 1000-run campaigns (``models/campaigns/<system>_robust.yaml``,
run number in the comment), rebuilt by ``_robust_runs.campaign_run``. On main before the
accommodation (f7adcbb) their mode right after the onset was 0.00-0.74 and the starter's
supply bias was sized 17.5 % off (the first fit's window is one mode's). With the onset
scanned at every sample (kind15) its first fit is 10.4 % off yet consistent: only the
remaining fault's significance sends it to the record's fit (0.007 % off).
"""
from __future__ import annotations

import numpy as np
import pytest

from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import ActuatorBias, ActuatorGain
from diagnosis.robust_accommodate import corrected_input

STARTER_295 = {"J": 0.01987531078445281, "K": 0.09588650456451314, "La": 0.005010261603476298,
               "R1": 0.8362611930793119, "R2": 0.3863098339438645, "Ra": 0.19292349627469985,
               "Rs": 0.04909548024272083, "U0": 25.15570646265849, "b": 0.01912302128507847}
BUCK_141 = {"C": 4.8944384880113136e-05, "L": 0.0009711864417595628, "R": 5.216013069445565,
            "RL": 0.052095862962855725, "Rd": 0.048568391590143783, "Rs": 0.02891632291023632,
            "Vin": 12.240627600975786}
TANKS_544 = {"A1": 0.007813034416561788, "A2": 0.007989267718023033, "Qp": 6.285531589793251e-05,
             "R1": 10096.377700576628, "R13": 1478.2966714607207, "R2": 1574.8328650291894}
TANKS_31 = {"A1": 0.0079963731721213, "A2": 0.007605871708723048, "Qp": 6.162984463763848e-05,
            "R1": 9821.371189210437, "R13": 1510.24728623924, "R2": 1428.9726953270776}

# (system, parameters, noise seed, fault, input profile, label, true size)
CASES = [
    # run 295: the supply 11.5 V low from 1.76 s ("no mode" from there on main)
    ("dc_motor_starter", STARTER_295, 9021923968896706751,
     ActuatorBias("U", 1.7558483640015925, offset=-11.543218227336304), 1, "actuator:U",
     -11.543218227336304),
    # run 141: the supply 42 V low from 2.29 ms (the transistor's modes swapped on main)
    ("buck_converter", BUCK_141, 7794276396107064192,
     ActuatorBias("Vs", 0.0022885912889509426, offset=-41.94988352795433), 1, "actuator:Vs",
     -41.94988352795433),
    # run 31: the pump's gain -0.22 from 26.9 s (the valve's modes wrong on main)
    ("two_tanks_valve", TANKS_31, 1454360356885640211,
     ActuatorGain("Q1", 26.948353695263464, factor=-0.21777009536464842), 0, "actuator:Q1",
     -1.2177700953646484),
    # run 544: the pump's factor -1.99 from 41.7 s, estimated as a gain below -1 (the
    # pump reversed): refused before review1's M2, mode right from the onset 0.90
    ("two_tanks_valve", TANKS_544, 3195901448010790941,
     ActuatorGain("Q1", 41.6946039428775, factor=-1.99062939542806), 1, "actuator:Q1",
     -2.99062939542806),
]


@pytest.mark.parametrize("system, par, seed, fault, profile, label, size", CASES)
def test_modes_tracked_on_the_input_the_plant_received(system, par, seed, fault, profile, label,
                                                       size):
    phys, r = campaign_run(system, parameters=par, noise_seed=seed, faults=[fault],
                           onset=fault.start, input=profile)
    assert r.diagnosed == label
    assert mode_right_from(r, phys, fault.start) >= 0.99
    # no mode is reported missing after the fault (the filters explain the record)
    assert not [d for d in r.discrete_faults if d.kind == "no-mode"]
    e = r.estimates[0]
    assert e["candidate"] == label
    # accommodated, and the size returned left no significant fault over the record
    # (tested on the pass that returned it, the last one included: review1's M3)
    assert e["refit_converged"] is True
    if "window_size" in e:
        # refitted over the record: at least as close to the truth as the first fit
        assert abs(e["size"] - size) <= abs(e["window_size"] - size)
        if isinstance(fault, ActuatorBias):
            # ... and its standard error (the tolerances fitted with it) is honest
            assert abs(e["size"] - size) <= 4 * e["std"]
    if system == "dc_motor_starter":
        assert abs(e["size"] - size) <= 0.1 * abs(size)


def test_corrected_input():
    t = np.arange(6) * 0.5
    u = np.column_stack([np.full(6, 2.0), np.arange(6.0)])
    b = corrected_input(t, u, 1, {"onset": 1.0, "kind": "bias", "size": -0.5})
    np.testing.assert_array_equal(b[:, 0], u[:, 0])
    np.testing.assert_array_equal(b[:, 1], [0, 1, 1.5, 2.5, 3.5, 4.5])
    g = corrected_input(t, u, 0, {"onset": 1.2, "kind": "gain", "size": 0.25})
    np.testing.assert_array_equal(g[:, 0], [2, 2, 2, 2.5, 2.5, 2.5])
    assert u[3, 0] == 2.0 and u[2, 1] == 2.0         # the commanded input is not changed


class _Bank:
    """A mode's filter as remaining_fault reads it: its uncertain parameters and their
    innovation sensitivities (here a fixed array, whatever the states)."""

    def __init__(self, bnames, S):
        self.bnames, self._S = bnames, S

    def sensitivities(self, xs, u):
        return self._S


class _Diagnoser:
    def __init__(self, banks, prior):
        self._b = banks
        self.options = type("O", (), {"prior": prior})()

    def _banks(self, dt):
        return self._b


def _augmented(nu, R, S, idx, act, sig, tau, names, bnames, prior):
    """The reference: one least-squares solve of the stacked whitened system
    ``[r S] [d; theta] = nu`` with the prior rows ``theta / s = 0``."""
    rows, rhs = [], []
    for k, i in zip(idx, act):
        sw = 1.0 / (sig[i] * np.sqrt(tau[i]))
        Sk = np.zeros((len(names), nu.shape[2]))
        for p, n in enumerate(bnames[i]):
            Sk[names.index(n)] = S[i][k, p]
        rows.append(np.column_stack([R[i][k] * sw, (Sk * sw[None]).T]))
        rhs.append(nu[k, i] * sw)
    P = len(names)
    A = np.vstack(rows + [np.column_stack([np.zeros(P), np.eye(P) / prior])])
    b = np.concatenate(rhs + [np.zeros(P)])
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    return x[0], float(np.sqrt(cov[0, 0]))


def test_remaining_fault_is_the_augmented_least_squares():
    """remaining_fault's size and standard error are those of the joint fit of the
    fault and the tolerances (two modes, each with its own uncertain parameters),
    and samples before the onset fix a tolerance that acts as the fault does after
    it (its standard error falls by far; without them it is the prior's)."""
    from diagnosis.robust_accommodate import remaining_fault

    rng = np.random.default_rng(3)
    N, m, k1 = 400, 2, 150
    bnames = [["a", "b"], ["b", "c"]]
    names = ["a", "b", "c"]
    S = [rng.standard_normal((N, 2, m)) for _ in range(2)]
    R = [np.vstack([np.zeros((k1, m)), rng.standard_normal((N - k1, m))]) for _ in range(2)]
    # parameter b acts exactly as the fault after the onset (a supply bias and the
    # supply's tolerance)
    S[0][k1:, 1] = R[0][k1:]
    S[1][k1:, 0] = R[1][k1:]
    sig = np.array([[0.5, 1.0], [0.8, 0.3]])
    tau = np.array([[1.0, 2.0], [1.5, 1.0]])
    act_all = (np.arange(N) // 37) % 2
    theta = {"a": 0.4, "b": -0.7, "c": 0.2}
    d = 2.5
    nu = np.zeros((N, 2, m))
    for i in range(2):
        mis = sum(theta[n] * S[i][:, p] for p, n in enumerate(bnames[i]))
        nu[:, i] = d * R[i] + mis + sig[i] * rng.standard_normal((N, m))
    dg = _Diagnoser([_Bank(bnames[i], S[i]) for i in range(2)], prior=1.0)
    tr = (None, None, sig, tau, nu, None, [None, None])
    for idx in (np.arange(k1, N), np.arange(N)):
        act = act_all[idx]
        step, se, red = remaining_fault(dg, 1.0, lambda i: R[i][k1:], k1, idx, act, tr, None)
        ref, ref_se = _augmented(nu, R, S, idx, act, sig, tau, names, bnames, 1.0)
        assert step == pytest.approx(ref, rel=1e-9)
        assert se == pytest.approx(ref_se, rel=1e-9)
        assert red == pytest.approx(step * step / se / se, rel=1e-12)
        if idx[0] == k1:
            post_se = se
    assert se < 0.1 * post_se
    assert abs(step - d) < 4 * se
