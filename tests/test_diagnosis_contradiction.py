"""The rewind method's contradiction test (diagnosis.contradiction): a mode the data contradict is left.

paper_noise seed 14 is the grazing case of issue 9: the tank level only
touches the valve's 0.8 m guard, no guard run of GUARD_HOLD samples, the
estimate stayed "open" to the end (55.4 % of samples right). At the default
poles (145 rad/s) the single-output residuals of both modes are nearly
equal there; the test reads the full-output observers' innovations
(diagnosis.mode_evidence) and also undoes a switch the automaton's guard
took too early. Runs at the default poles. Two plants:
the paper's (same numbers offline and streaming where the test switches)
and the drivetrain (bounds learnt in both directions, nothing changed).
"""
import dataclasses
import pathlib

import numpy as np

from bondgraph.scenario import load_scenario
from diagnosis import diagnose_scenario
from diagnosis.bank import ObserverBank
from diagnosis.contradiction import cusum, increments

SC = pathlib.Path(__file__).resolve().parents[1] / "models" / "scenarios"


def _run(monkeypatch, name, seed, **change):
    seen = {}
    orig = ObserverBank.run

    def run(self, t, u, y, T, **kw):
        seen.update(bank=self, t=t, u=u, y=y, T=T, kw=kw)
        return orig(self, t, u, y, T, **kw)

    monkeypatch.setattr(ObserverBank, "run", run)
    sc = load_scenario(SC / name)
    # at the default poles (the paper's -70 the scenario carries is dropped)
    diag = {k: v for k, v in (sc.diagnosis or {}).items() if k != "poles"}
    sc = dataclasses.replace(sc, seed=seed, diagnosis=diag, **change)
    return diagnose_scenario(sc, method="rewind"), seen


def _streamed(seen):
    kw = seen["kw"]
    t, u, y = seen["t"], seen["u"], seen["y"]
    s = seen["bank"].stream(float(t[1] - t[0]), seen["T"], method=kw["method"], x0=kw["x0"],
                            mode0=kw["mode0"], options=kw["options"])
    for k in range(t.size):
        s.step(u[k], y[k])
    return s.result()


def _physical_switches(modes):
    m = np.array([str(x) for x in modes])
    return np.flatnonzero(m[1:] != m[:-1]) + 1


def test_cusum_chunked_equals_sequential():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(300, 2, 3))
    scale = np.abs(rng.normal(size=(2, 3))) + 1.0
    use = np.array([True, False, True])
    x = increments(z, 0, 1, use, scale)
    D, mn = cusum(x, 0.0, 0.0)
    d, m_ = 0.0, 0.0
    for k in range(0, 300, 7):            # in chunks, state carried
        Dc, mc = cusum(x[k:k + 7], d, m_)
        np.testing.assert_array_equal(Dc, D[k:k + 7])
        np.testing.assert_array_equal(mc, mn[k:k + 7])
        d, m_ = Dc[-1], mc[-1]
    S = D - mn
    ref, s = [], 0.0
    for v in x:
        s = max(0.0, s + v)
        ref.append(s)
    np.testing.assert_allclose(S, ref, atol=1e-12)


def test_grazing_guard_corrected_by_the_data(monkeypatch):
    run, _ = _run(monkeypatch, "paper_noise.yaml", 14)
    res, tr = run.result, run.trajectory
    assert res.mode_accuracy(tr.flow_mode) >= 0.99          # was 0.554 (stuck open)
    assert not res.isolated
    ks = _physical_switches(tr.flow_mode)
    t_last = float(tr.t[ks[-1]])                              # open -> closed, grazing 0.8 m
    cor = [s for s in res.switches if s.source == "open" and s.target == "closed"
           and not s.by_prior and abs(s.onset - t_last) < 0.15]
    assert cor, res.switches


def test_contradiction_switches_offline_equal_streaming(monkeypatch):
    # seed 3 over 5.5 s: the test takes both switches (closed -> open, open -> closed)
    run, seen = _run(monkeypatch, "paper_noise.yaml", 3, t_end=5.5)
    res, tr = run.result, run.trajectory
    assert res.mode_accuracy(tr.flow_mode) >= 0.99
    st = _streamed(seen)
    assert st.mode_estimate == res.mode_estimate
    assert [(s.time, s.onset, s.target, s.by_prior) for s in st.switches] == \
        [(s.time, s.onset, s.target, s.by_prior) for s in res.switches]
    assert len([s for s in res.switches if not s.by_prior]) >= 2


def test_drivetrain_bounds_learnt_both_ways(monkeypatch):
    run, seen = _run(monkeypatch, "drivetrain_noise.yaml", 3)
    hc = seen["kw"]["options"].contradiction
    b = np.asarray(hc["bound"])
    assert np.isfinite(b[0, 1]) and np.isfinite(b[1, 0]) and np.isinf(np.diag(b)).all()
    assert np.all(np.asarray(hc["scale"]) > 0)
    res, tr = run.result, run.trajectory
    assert res.mode_accuracy(tr.flow_mode) >= 0.99 and not res.isolated


def test_cusum_columns_equal_one_column_at_a_time():
    # carried.cusum_rows runs this CUSUM on (L, 2, m) columns with one state each
    rng = np.random.default_rng(1)
    x = rng.normal(size=(120, 3))
    d0, m0 = rng.normal(size=3), -np.abs(rng.normal(size=3))
    D, mn = cusum(x, d0, m0)
    for j in range(3):
        Dj, mj = cusum(x[:, j], d0[j], m0[j])
        np.testing.assert_array_equal(D[:, j], Dj)
        np.testing.assert_array_equal(mn[:, j], mj)
