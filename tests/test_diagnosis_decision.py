"""Decision rules: the paper's mode vote, Table 2, thresholds, streaming = offline."""
import os

import numpy as np
import pytest

import bondgraph
from bondgraph.faults import SensorBias, SensorDropout

from diagnosis import ObserverBank, ThresholdError, as_thresholds, thresholds_from_data
from diagnosis.decision import paper_mode_identification, paper_mode_votes, table2_match

from _diag_paper import POLES, TABLE4


def test_paper_votes_and_majority():
    R = np.array([
        [[0.1, 0.5, 0.2], [0.3, 0.1, 0.1]],      # votes 0, 1, 1 -> mode 1 (V = 2 > 1.5)
        [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2]],      # all 0
        [[0.1, 0.1, 0.1], [0.1, 0.1, 0.1]],      # ties -> first mode (the paper's strict <)
        [[-0.1, 0.5, 0.9], [0.3, -0.2, 0.0]],    # |r|: votes 0, 1, 1
    ])
    votes = paper_mode_votes(R)
    np.testing.assert_array_equal(votes, [[0, 1, 1], [0, 0, 0], [0, 0, 0], [0, 1, 1]])
    np.testing.assert_array_equal(paper_mode_identification(votes), [1, 0, 0, 1])


def test_paper_fault_mode_when_no_majority():
    votes = np.array([[0, 1, 2], [0, 0, 1], [2, 2, 2], [0, 1, -1]])
    # V_c > m/2 with m = 3 needs two equal votes
    np.testing.assert_array_equal(paper_mode_identification(votes), [-1, 0, 2, -1])


def test_table2_match():
    mon = np.ones((2, 3), dtype=bool)
    S = np.zeros((4, 2, 3), dtype=bool)
    S[1, :, 0] = True                          # column of y1: isolated
    S[2, 0, 1] = True                          # one mode only: not Table 2
    S[3, :, 0] = True
    S[3, 1, 2] = True                          # two columns touched
    np.testing.assert_array_equal(table2_match(S, mon),
                                  [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0]])
    mon[1, 1] = False                          # a dropped observer does not have to fire
    S2 = np.zeros((1, 2, 3), dtype=bool)
    S2[0, 0, 1] = True
    np.testing.assert_array_equal(table2_match(S2, mon), [[0, 1, 0]])


def test_thresholds_forms():
    modes, outs = ["closed", "open"], ["i", "omega", "l"]
    np.testing.assert_array_equal(as_thresholds(0.1, modes, outs), np.full((2, 3), 0.1))
    np.testing.assert_array_equal(as_thresholds([0.03, 0.1, 0.03], modes, outs), TABLE4)
    T = as_thresholds({"closed": {"i": 1, "omega": 2, "l": 3}, "open": {0: 4, 1: 5, 2: 6}},
                      modes, outs)
    np.testing.assert_array_equal(T, [[1, 2, 3], [4, 5, 6]])
    with pytest.raises(ThresholdError, match="no threshold for open/l"):
        as_thresholds({("closed", "i"): 1, ("closed", "omega"): 1, ("closed", "l"): 1,
                       ("open", "i"): 1, ("open", "omega"): 1}, modes, outs)
    with pytest.raises(ThresholdError, match="positive"):
        as_thresholds([0.1, -1, 0.1], modes, outs)
    with pytest.raises(ThresholdError, match="unknown output 'x'"):
        as_thresholds({"closed": {"x": 1}}, modes, outs)
    with pytest.raises(ThresholdError, match=r"shape \(2, 3\)"):
        as_thresholds([[1, 2], [3, 4]], modes, outs)


def test_thresholds_from_data_rules():
    rng = np.random.default_rng(1)
    R = rng.normal(size=(10000, 2, 3)) * np.array([1.0, 2.0, 3.0])
    R[:100] = 100.0                                          # a start-up transient
    mask = np.arange(10000) >= 100
    T = thresholds_from_data(R, mask=mask, factor=1.0)
    np.testing.assert_allclose(T, np.abs(R[100:]).max(axis=0))
    Ts = thresholds_from_data(R, rule="sigma", k_sigma=3, factor=1.0, mask=mask)
    A = np.abs(R[100:])
    np.testing.assert_allclose(Ts, A.mean(0) + 3 * A.std(0))
    assert np.all(thresholds_from_data(np.zeros((5, 2, 3)), floor=1e-6) == 1e-6)
    with pytest.raises(ThresholdError, match="rule"):
        thresholds_from_data(R, rule="median")


@pytest.fixture(scope="module")
def setup():
    model = bondgraph.load(os.path.join(os.path.dirname(__file__), "..",
                                        "models", "dc_motor_pump_tank.yaml"))
    models = {m: bondgraph.derive_state_space(model, m, states="coenergy") for m in model.modes}
    return model, ObserverBank(models, POLES, model.automaton)


@pytest.mark.parametrize("method", ["default", "paper"])
def test_stream_gives_the_offline_numbers(setup, method):
    model, bank = setup
    tr = bondgraph.simulate(model, 5.0, 1e-3, faults=[SensorBias("i", start=4.0, offset=0.5)],
                            noise={"i": 0.003, "omega": 0.01, "l": 0.003}, seed=3)
    off = bank.run(tr.t, tr.u, tr.y_measured, TABLE4, method=method)
    s = bank.stream(1e-3, TABLE4, method=method)
    for k in range(len(tr.t)):
        r, alarm, mode = s.step(tr.u[k], tr.y_measured[k])
        if k in (0, 3430, 4001):
            np.testing.assert_allclose(r, off.residuals[k], rtol=1e-9, atol=1e-9)
            assert mode == off.mode_estimate_causal[k]   # live: as decided
    on = s.result()
    np.testing.assert_allclose(on.residuals, off.residuals, rtol=1e-8, atol=1e-8)
    np.testing.assert_array_equal(on.alarms, off.alarms)
    np.testing.assert_array_equal(on.signatures, off.signatures)
    assert on.mode_estimate == off.mode_estimate
    assert [n for _, n in on.isolated] == [n for _, n in off.isolated]
    np.testing.assert_allclose([t for t, _ in on.isolated], [t for t, _ in off.isolated])
    assert len(on.switches) == len(off.switches)
    if method == "default":
        assert off.isolated_outputs == ["i"] and off.discrete_faults == []
        for ev in tr.events:
            assert any(abs(s.onset - ev[0]) < 0.01 and s.target == ev[2] for s in off.switches)
        assert [(s.time, s.target) for s in on.switches] == [(pytest.approx(s.time), s.target)
                                                               for s in off.switches]


def test_dropout_is_a_fault_of_that_output(setup):
    model, bank = setup
    tr = bondgraph.simulate(model, 5.0, 1e-3, faults=[SensorDropout("omega", start=2.0)])
    assert np.isnan(tr.y_measured[-1, 1])
    for method in ("default", "paper"):
        res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4, method=method)
        assert res.isolated_outputs == ["omega"]
        assert res.isolated[0][0] == pytest.approx(2.0, abs=3e-3)


def test_no_automaton_no_mode0_decides_from_residuals(setup):
    model, bank0 = setup
    bank = ObserverBank(dict(zip(bank0.mode_names, bank0.models)), POLES)   # no automaton
    tr = bondgraph.simulate(model, 6.0, 1e-3)
    res = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    first = next(k for k, m in enumerate(res.mode_estimate) if m is not None)
    assert res.switches[0].source is None
    # at rest the modes are indistinguishable (the valve term is -l/(Rh S), l ~ 0)
    assert tr.t[first] > 0.01
    est = np.array(res.mode_estimate, dtype=object)
    decided = est != None  # noqa: E711
    assert np.mean(est[decided] == tr.mode[decided]) >= 0.99
    assert res.isolated == []


def _switched_record(seed, t_end=5.0, dt=1e-3):
    """The paper's system switched at random instants (no automaton), exactly."""
    from scipy.linalg import expm

    from _diag_paper import MODELS

    rng = np.random.default_rng(seed)
    N = int(round(t_end / dt)) + 1
    t = np.arange(N) * dt
    # level must be well above 0 for the modes to differ: start full, at rest
    times = np.sort(rng.uniform(0.4, t_end - 0.2, size=4))
    while np.min(np.diff(times)) < 0.3:
        times = np.sort(rng.uniform(0.4, t_end - 0.2, size=4))
    A = [MODELS["closed"][0], MODELS["open"][0]]
    B = MODELS["closed"][1][:, 0] * 48.0
    h = 1e-5                                    # fine exact steps, switch on that grid
    E = [expm(np.block([[a * h, B[:, None] * h], [np.zeros((1, 4))]])) for a in A]
    x = np.array([0.0, 0.0, 1.2])
    mode, k_sw = 0, 0
    Y, modes = np.empty((N, 3)), []
    steps = int(round(dt / h))
    tt = 0.0
    for k in range(N):
        Y[k] = x
        modes.append(("closed", "open")[mode])
        for _ in range(steps):
            if k_sw < len(times) and tt >= times[k_sw]:
                mode, k_sw = 1 - mode, k_sw + 1
            x = E[mode][:3, :3] @ x + E[mode][:3, 3]
            tt += h
    return t, Y, np.array(modes), times


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rewind_finds_random_switches_without_automaton(setup, seed):
    _, bank0 = setup
    bank = ObserverBank(dict(zip(bank0.mode_names, bank0.models)), POLES)   # no automaton
    t, Y, modes, times = _switched_record(seed)
    x0 = np.array([0.0, 0.0, 1.2])
    res = bank.run(t, [48.0], Y, TABLE4, mode0="closed", x0=x0)
    assert res.isolated == []
    assert len(res.switches) == len(times)
    for sw, ts in zip(res.switches, times):
        assert abs(sw.onset - ts) <= 2e-3                    # switching instant recovered
        assert 0 <= sw.time - ts <= 0.03                     # declared within 30 ms
    assert res.mode_accuracy(modes) >= 0.98
