"""The robust method: tolerance + noise bounds, modes, GLR isolation, on two plants."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bondgraph
from bondgraph.faults import ActuatorBias, SensorBias, SensorStuck, SwitchStuck
from diagnosis import ObserverBank, fault_signatures
from diagnosis.robust import RobustDiagnoser, RobustOptions, relative_tolerances

MODELS = Path(__file__).resolve().parent.parent / "models"
# the paper's motor-pump-tank (5 s of it, its paper_noise.yaml noise / 10) and two tanks with
# a switched valve (its bundled two_tanks_noise.yaml: 120 s at dt 0.1 s, 1 mm noise)
PLANTS = ("dc_motor_pump_tank", "two_tanks_valve")
_CACHE: dict = {}


def setup(name):
    from bondgraph.scenario import load_scenario

    if name in _CACHE:
        return _CACHE[name]
    if name == "dc_motor_pump_tank":
        sc = load_scenario(MODELS / "scenarios" / "paper_noise.yaml")
        noise = {k: v / 10 for k, v in sc.noise.items()}
        t_end, dt, x0 = 5.0, sc.dt, sc.x0
    else:
        sc = load_scenario(MODELS / "scenarios" / "two_tanks_noise.yaml")
        noise, t_end, dt, x0 = sc.noise, sc.t_end, sc.dt, sc.x0
    m = sc.model
    ss = {md: bondgraph.derive_state_space(m, md, states="coenergy") for md in m.modes}
    D = RobustDiagnoser(ss, m.automaton, noise=noise, tolerance=0.05)
    _CACHE[name] = (m, ss, noise, t_end, dt, x0, D)
    return _CACHE[name]


def perturbed(m, rng, tol=0.05):
    return {k: p.value * (1 + rng.uniform(-tol, tol)) for k, p in m.parameters.items()
            if not p.derived}


def run(name, faults, seed):
    m, ss, noise, t_end, dt, x0, D = setup(name)
    rng = np.random.default_rng(seed)
    tr = bondgraph.simulate(m, t_end, dt, x0=x0, faults=faults, noise=noise, seed=seed,
                            parameters=perturbed(m, rng))
    return tr, D.run(tr.t, tr.u_nominal, tr.y_measured), D


@pytest.mark.parametrize("name", PLANTS)
def test_fault_free_within_tolerances_no_alarm(name):
    for seed in (1,):
        tr, r, _ = run(name, [], seed)
        assert not r.alarms.any(), (name, seed)
        # the tanks' valve switches are found ~1 s (10 samples) late: 94-95 % there
        assert r.mode_accuracy(tr.mode) >= (0.99 if name == "dc_motor_pump_tank" else 0.93)
        assert r.candidates == [] and r.discrete_faults == []


@pytest.mark.parametrize("name", PLANTS)
def test_sensor_bias_isolated_and_estimated(name):
    m, ss, noise, t_end, dt, x0, D = setup(name)
    tr0, r0, _ = run(name, [], 3)
    for j, o in enumerate(m.outputs):
        # three times the largest fault-free bound of that output: well above detectable
        size = 3.0 * float(np.max(r0.bounds[len(tr0.t) // 2:, :, j]))
        tr, r, _ = run(name, [SensorBias(o, t_end / 2, offset=size)], 3)
        assert r.alarms[:, j].any() and not r.alarms[tr.t < t_end / 2].any(), o
        assert r.diagnosed == f"sensor:{o}", (o, r.candidates[-1])
        e = r.estimates[0]
        assert e["candidate"] == f"sensor:{o}"
        if e["kind"] == "bias":
            assert e["size"] == pytest.approx(size, rel=0.1)


def test_actuator_fault_names_its_group():
    m, ss, noise, t_end, dt, x0, D = setup("dc_motor_pump_tank")
    fs = fault_signatures(m)
    group = next(g for g in fs.groups() if "actuator:U" in g)
    par = {f.name: f"component:{f.parameter}" for f in fs.faults if f.kind == "component"}
    allowed = {par.get(g, g) for g in group}
    tr, r, _ = run("dc_motor_pump_tank", [ActuatorBias("U", 3.0, offset=-12.0)], 4)
    assert not r.alarms[tr.t < 3.0].any() and r.alarms.any()
    assert r.diagnosed in allowed, (r.diagnosed, allowed)
    assert r.isolated == []          # not blamed on a sensor


def test_stuck_sensor_and_stuck_valve():
    tr, r, _ = run("dc_motor_pump_tank", [SensorStuck("l", 3.0)], 5)
    assert r.diagnosed == "sensor:l" and r.estimates[0]["kind"] == "stuck"
    assert 3.0 <= r.isolated[0][0] < 3.1
    tr, r, _ = run("dc_motor_pump_tank", [SwitchStuck("valve", 0.0, state="off")], 6)
    assert any(d.kind == "missed-switch" for d in r.discrete_faults)
    phys = np.asarray(tr.flow_mode)
    assert np.mean(np.asarray(r.mode_estimate, dtype=object) == phys) >= 0.99


def test_registered_and_noise_from_data():
    m, ss, noise, t_end, dt, x0, D = setup("dc_motor_pump_tank")
    rng = np.random.default_rng(7)
    tr = bondgraph.simulate(m, 4.0, dt, noise=noise, seed=7, parameters=perturbed(m, rng))
    bank = ObserverBank(ss, [-70 + 1j, -70 - 1j, -70], m.automaton)
    r = bank.run(tr.t, tr.u_nominal, tr.y_measured, thresholds=1.0, method="robust",
                 options=RobustOptions(models=ss, tolerance=0.05))   # noise estimated
    assert r.method == "robust" and not r.alarms.any()
    assert r.mode_accuracy(tr.mode) >= 0.99
    assert "robust" in __import__("diagnosis.methods", fromlist=["x"]).method_names()
    tol = relative_tolerances(ss["open"], 0.05)
    assert tol["Ra"] == pytest.approx((3.8, 4.2))


@pytest.mark.parametrize("name", PLANTS)
def test_minimal_detectable_sizes(name):
    tr, r, D = run(name, [], 8)
    outs, ins = D.output_names, D.input_names
    comp = next(h[0] for h in D.hyp if h[1] == "parameter")
    labels = {f"sensor:{o}" for o in outs} | {f"actuator:{u}" for u in ins} | {comp}
    md = D.minimal_detectable(r, labels=labels, n_onsets=8)
    best = D.minimal_detectable(r, worst_mode=False, labels=labels, n_onsets=8)
    assert {f"sensor:{o}" for o in outs} | {f"sensor:{o}/drift" for o in outs} \
        | {f"sensor:{o}/gain" for o in outs} | {f"actuator:{u}" for u in ins} \
        | {f"actuator:{u}/gain" for u in ins} | {comp} == set(md)
    # at least the noise bound, finite for every sensor, and the worst mode never
    # below the best one
    sig = D.filters[0].noise
    for j, o in enumerate(outs):
        assert np.isfinite(md[f"sensor:{o}"]) and md[f"sensor:{o}"] >= 3 * sig[j]
        assert np.isfinite(md[f"sensor:{o}/drift"])
    assert all(md[k] >= best[k] for k in md)
    # by construction: a bias of the reported size, at an onset in the range, is detected
    m, *_ = setup(name)
    j = len(outs) - 1
    onset = float(tr.t[0] + 0.5 * (tr.t[-1] - tr.t[0]))
    trf, rf, _ = run(name, [SensorBias(outs[j], onset, offset=1.02 * md[f"sensor:{outs[j]}"])], 8)
    hit = np.flatnonzero(rf.alarms.any(axis=1))
    assert hit.size and trf.t[hit[0]] >= onset


@pytest.mark.parametrize("scenario, faulty", [("two_tanks_noise", None), ("buck_bias_v", "v")])
def test_diagnose_scenario_builds_robust_options(scenario, faulty):
    # `hybond diagnose --method robust`: noise and parameters from the scenario, no
    # learnt thresholds
    from bondgraph.scenario import load_scenario
    from diagnosis.pipeline import diagnose_scenario

    sc = load_scenario(MODELS / "scenarios" / f"{scenario}.yaml")
    res, tr, info = diagnose_scenario(sc, method="robust", options={"tolerance": 0.05})
    assert res.method == "robust" and info["thresholds_source"].startswith("not used")
    assert res.mode_accuracy(tr.flow_mode) >= 0.99
    if faulty is None:
        assert not res.alarms.any() and res.discrete_faults == []
    else:
        assert res.diagnosed == f"sensor:{faulty}"
    with pytest.raises(Exception, match="unknown option"):
        diagnose_scenario(sc, method="robust", options={"lookback": 3})


def test_modal_run_equals_the_recursion():
    from diagnosis.robust_kernels import modal, modal_run

    rng = np.random.default_rng(0)
    for n, P, q, r in ((3, 4, 5, 2), (1, 1, 2, 3), (4, 2, 3, 1)):
        Phi = np.diag(rng.uniform(0.2, 0.95, n))
        T = rng.standard_normal((n, n)) + 3 * np.eye(n)
        Phi = T @ Phi @ np.linalg.inv(T)
        G, H = rng.standard_normal((P, n, q)), rng.standard_normal((r, n))
        J, w, x0 = rng.standard_normal((P, r, q)), rng.standard_normal((200, q)), rng.standard_normal(n)
        ref = modal_run(None, Phi, G, H, J, w, x0)
        got = modal_run(modal(Phi), Phi, G, H, J, w, x0)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)
        # the compiled modal recursion (kernels on) does lfilter's operations (the
        # numpy path): the same numbers, from rest and from x0
        from bondgraph import compiled

        rest = modal_run(modal(Phi), Phi, G, H, J, w)
        with compiled.use_kernels(False):
            np.testing.assert_array_equal(modal_run(modal(Phi), Phi, G, H, J, w, x0), got)
            np.testing.assert_array_equal(modal_run(modal(Phi), Phi, G, H, J, w), rest)


@pytest.mark.parametrize("name", PLANTS)
def test_mode_tracking_kernel_equals_plain_python(name):
    from bondgraph import compiled

    if not compiled.enabled():
        pytest.skip("numba not installed: the plain loop is the only path")
    m, ss, noise, t_end, dt, x0, D = setup(name)
    tr, r, D = run(name, [SensorBias(m.outputs[-1], 0.5 * t_end, offset=0.05)], 9)
    with compiled.use_kernels(False):
        r2 = D.run(tr.t, tr.u_nominal, tr.y_measured)
    assert r2.mode_estimate == r.mode_estimate
    assert [(s.time, s.source, s.target) for s in r2.switches] == \
        [(s.time, s.source, s.target) for s in r.switches]
    assert (r2.alarms == r.alarms).all()


# a switch stuck in the state the automaton would only reach later: the plant switches
# while the guard is far from holding (the paper's valve opens below l = 1.5, the tanks'
# valve below h1 = 0.40)
@pytest.mark.parametrize("name, onset", [("dc_motor_pump_tank", 2.0), ("two_tanks_valve", 8.0)])
def test_switch_stuck_on_names_its_junction(name, onset):
    m, ss, noise, t_end, dt, x0, _ = setup(name)
    off = {md: list(m.modes[md].off) for md in m.modes}
    D = RobustDiagnoser(ss, m.automaton, noise=noise, tolerance=0.05,
                        options=RobustOptions(off=off))
    rng = np.random.default_rng(12)
    tr = bondgraph.simulate(m, t_end, dt, x0=x0, noise=noise, seed=12, parameters=perturbed(m, rng),
                            faults=[SwitchStuck("valve", onset, state="on")])
    r = D.run(tr.t, tr.u_nominal, tr.y_measured)
    named = [d for d in r.discrete_faults if d.candidate == "switch:valve"]
    assert named and onset <= named[0].time < onset + 0.1 * t_end, r.discrete_faults
    # the plant stays in the mode it switched to: the guard back is ignored
    assert r.mode_accuracy(tr.flow_mode) >= 0.97
    # fault-free, the same diagnoser names nothing
    tr0 = bondgraph.simulate(m, t_end, dt, x0=x0, noise=noise, seed=12, parameters=perturbed(m, rng))
    assert D.run(tr0.t, tr0.u_nominal, tr0.y_measured).discrete_faults == []


@pytest.mark.parametrize("name", PLANTS)
def test_known_initial_state_and_mode(name):
    from diagnosis.robust import RobustError

    m, ss, noise, t_end, dt, x0, D = setup(name)
    tr, r, _ = run(name, [], 13)
    first = tr.x[0]
    x0d = {s: float(first[tr.state_names.index(s)]) for s in tr.state_names}
    r2 = D.run(tr.t, tr.u_nominal, tr.y_measured, x0=x0d, mode0=m.automaton.initial)
    assert not r2.alarms.any() and r2.mode_estimate[0] == m.automaton.initial
    # every filter starts at the given state: the first innovation is the noise alone
    sig = np.asarray([noise[o] for o in D.output_names])
    assert np.all(np.abs(r2.residuals[0]) <= 5 * sig + 1e-12)
    other = next(md for md in m.modes if md != m.automaton.initial)
    # told the wrong initial mode, the tracker starts there and leaves it
    r3 = D.run(tr.t, tr.u_nominal, tr.y_measured, mode0=other)
    assert r3.switches and r3.switches[0].source == other
    with pytest.raises(RobustError, match="mode0"):
        D.run(tr.t, tr.u_nominal, tr.y_measured, mode0="nowhere")


def test_window_evidence_is_the_regularised_fit():
    """window_cost = min_theta |x - S theta|^2 + |theta|^2 / s^2 + log det(I + s^2 G), per
    block-aligned window; the compiled one-pass sums equal the numpy reference."""
    from diagnosis.robust_evidence import evidence_sums, window_cost
    from diagnosis.robust_kernels import modal

    rng = np.random.default_rng(3)
    N, P, m, blk, s = 60, 3, 2, 4, 0.7
    nu, S, w = rng.standard_normal((N, m)), rng.standard_normal((N, P, m)), rng.uniform(1, 2, m)
    sums = evidence_sums(nu, S, w, None, blk)
    k0, k1 = 2, 11                                   # blocks: samples [8, 44)
    x = (nu[8:44] * np.sqrt(w)).reshape(-1)
    A = (S[8:44] * np.sqrt(w)).transpose(0, 2, 1).reshape(-1, P)
    th = np.linalg.solve(A.T @ A + np.eye(P) / s**2, A.T @ x)
    ref = np.sum((x - A @ th) ** 2) + th @ th / s**2 + np.linalg.slogdet(np.eye(P) + s**2 * A.T @ A)[1]
    assert np.isclose(window_cost(sums, [k0], [k1], s)[0], ref)
    # the compiled per-window Cholesky (kernels on) against the numpy LU reference,
    # many windows, one parameter to several
    from bondgraph import compiled

    for Pn in (1, 3, 6):
        Sn = 20 * rng.standard_normal((N, Pn, m))
        sn = evidence_sums(nu, Sn, w, None, blk)
        a0 = np.arange(0, 12)
        a1 = np.minimum(a0 + 1 + a0 % 4, N // blk)
        fast = window_cost(sn, a0, a1, s)
        with compiled.use_kernels(False):
            slow = window_cost(sn, a0, a1, s)
        np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-9 * np.abs(slow).max())
    # the one-pass kernel (bound + running sums) against modal_run + evidence_sums,
    # with an invalid sample and a last partial block
    from diagnosis.robust_kernels import evidence_running, modal_run

    n, q = 2, 3
    Phi = np.diag([0.9, 0.5])
    Gs, H, J = rng.standard_normal((P, n, q)), rng.standard_normal((m, n)), rng.standard_normal((P, m, q))
    delta, v = rng.uniform(0.1, 1, P), rng.standard_normal((N, q))
    valid = np.ones(N - 2, bool)
    valid[5] = False
    got = evidence_running(modal(Phi), Gs, H, J, delta, v[:-2], nu[:-2], w, valid, blk)
    if got is None:
        pytest.skip("numba not installed")
    Sref = modal_run(modal(Phi), Phi, Gs, H, J, v[:-2]) * delta[None, :, None]
    bound, sums_k = got
    np.testing.assert_allclose(bound, np.abs(Sref).sum(axis=1), rtol=1e-12, atol=1e-12)
    for a_k, a_ref in zip(sums_k, evidence_sums(nu[:-2], Sref, w, valid, blk)):
        np.testing.assert_allclose(a_k, a_ref, rtol=1e-10, atol=1e-10)


# a switch stuck in the state it has, so that the plant misses the switch its guard
# commands later; at the scenarios' full noise (the fast filters absorb the slow model
# error the wrong mode leaves: only the windowed evidence tells the modes apart)
@pytest.mark.parametrize("name, scen, onset, state", [
    ("dc_motor_pump_tank", "paper_noise", 1.0, "off"),
    ("dc_motor_pump_tank", "paper_noise", 1.0, "on"),
    ("two_tanks_valve", "two_tanks_noise", 5.0, "off")])
def test_stuck_switch_found_by_the_windowed_evidence(name, scen, onset, state):
    from bondgraph.scenario import load_scenario

    sc = load_scenario(MODELS / "scenarios" / f"{scen}.yaml")
    m = sc.model
    _, ss, *_ = setup(name)
    off = {md: list(m.modes[md].off) for md in m.modes}
    D = RobustDiagnoser(ss, m.automaton, noise=sc.noise, tolerance=0.05,
                        options=RobustOptions(off=off))
    rng = np.random.default_rng(2)
    par = perturbed(m, rng)
    tr = bondgraph.simulate(m, sc.t_end, sc.dt, x0=sc.x0, noise=sc.noise, seed=2, parameters=par,
                            faults=[SwitchStuck("valve", onset, state=state)])
    x0 = {s: float(tr.x[0, tr.state_names.index(s)]) for s in tr.state_names}
    r = D.run(tr.t, tr.u_nominal, tr.y_measured, x0=x0, mode0=m.automaton.initial)
    named = [d for d in r.discrete_faults if d.candidate == "switch:valve"]
    assert named and named[0].time >= onset, r.discrete_faults
    assert r.mode_accuracy(tr.flow_mode) >= 0.99
    if state == "off":
        # fault-free, the same plant and noise: no discrete fault, the modes right
        tr0 = bondgraph.simulate(m, sc.t_end, sc.dt, x0=sc.x0, noise=sc.noise, seed=2, parameters=par)
        r0 = D.run(tr0.t, tr0.u_nominal, tr0.y_measured, x0=x0, mode0=m.automaton.initial)
        assert r0.discrete_faults == [] and not r0.alarms.any()
        assert r0.mode_accuracy(tr0.flow_mode) >= 0.99


def test_stuck_clutch_ends_the_trackers_flipping():
    """A clutch stuck open when its guard commands engaging: the guard in and the guard
    back out both hold, the tracker flips every settling time; the windowed evidence over
    the flipping keeps the mode the data prefer and names the clutch (the drivetrain,
    its bundled noisy scenario)."""
    from bondgraph.scenario import load_scenario

    sc = load_scenario(MODELS / "scenarios" / "drivetrain_noise.yaml")
    m = sc.model
    ss = {md: bondgraph.derive_state_space(m, md, states="coenergy") for md in m.modes}
    off = {md: list(m.modes[md].off) for md in m.modes}
    D = RobustDiagnoser(ss, m.automaton, noise=sc.noise, tolerance=0.05,
                        options=RobustOptions(off=off))
    par = perturbed(m, np.random.default_rng(4))
    t_end = min(sc.t_end, 2.0)                       # its first engaging and opening
    tr0 = bondgraph.simulate(m, t_end, sc.dt, x0=sc.x0, parameters=par)
    onset = float(tr0.events[0][0]) - 0.01           # just before it would engage
    tr = bondgraph.simulate(m, t_end, sc.dt, x0=sc.x0, noise=sc.noise, seed=4, parameters=par,
                            faults=[SwitchStuck("clutch", onset, state="off")])
    r = D.run(tr.t, tr.u_nominal, tr.y_measured, mode0=m.automaton.initial)
    named = [d for d in r.discrete_faults if d.candidate == "switch:clutch"]
    assert named and named[0].time >= onset, r.discrete_faults
    assert r.mode_accuracy(tr.flow_mode) >= 0.99
