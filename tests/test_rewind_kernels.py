"""The rewind method's compiled fast path equals its numpy reference path.

``diagnosis.rewind_kernels`` (the per-sample rules and the observers'
recursion, compiled) must decide exactly what the numpy path decides
(``bondgraph.compiled.use_kernels(False)``): the same mode estimates
(dated and causal), alarms, isolations, switches and discrete faults, and
residuals equal to rounding. Checked rule by rule on random decision states
(the kernel's ``fast_forward`` against ``RewindCore.fast_forward``), on
bundled scenarios of three systems through the CLI's pipeline, on the
paper's bank with the paper's thresholds, and on random switched systems.
"""
from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from bondgraph import compiled  # noqa: E402
from test_bank_kernel import random_bank  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
POLES = [-70 + 1j, -70 - 1j, -70]
TABLE4 = [[0.03, 0.1, 0.03], [0.03, 0.1, 0.03]]


def assert_same(ref, fast):
    """Identical decisions; residuals to rounding."""
    assert fast.mode_estimate == ref.mode_estimate
    assert fast.mode_estimate_causal == ref.mode_estimate_causal
    assert np.array_equal(fast.alarms, ref.alarms)
    assert fast.isolated == ref.isolated
    assert fast.switches == ref.switches
    assert fast.discrete_faults == ref.discrete_faults
    assert np.array_equal(fast.signatures, ref.signatures)
    R0, R1 = np.asarray(ref.residuals), np.asarray(fast.residuals)
    ok = np.isfinite(R0)
    assert np.array_equal(ok, np.isfinite(R1))
    scale = max(1.0, float(np.abs(R0[ok]).max(initial=0.0)))
    assert float(np.abs(R1[ok] - R0[ok]).max(initial=0.0)) <= 1e-9 * scale
    # the paper's votes (least |r| per output) wherever no two modes tie to
    # rounding (identical observers at a reset tie exactly in one path only)
    a = np.sort(np.abs(np.where(np.isfinite(R0), R0, np.inf)), axis=1)
    clear = (a[:, 1] - a[:, 0] > 1e-9 * scale) if a.shape[1] > 1 else np.ones(a[:, 0].shape, bool)
    assert np.array_equal(np.asarray(fast.mode_votes)[clear], np.asarray(ref.mode_votes)[clear])


def both_paths(run, *args, **kwargs):
    with compiled.use_kernels(False):
        ref = run(*args, **kwargs)
    with compiled.use_kernels(True):
        fast = run(*args, **kwargs)
    assert_same(ref, fast)
    return ref


@pytest.fixture(scope="module")
def paper():
    import bondgraph as bg
    from diagnosis import ObserverBank

    model = bg.load(str(ROOT / "models" / "dc_motor_pump_tank.yaml"))
    models = {m: bg.derive_state_space(model, m, states="coenergy") for m in model.modes}
    return model, ObserverBank(models, POLES, model.automaton)


# -- rule by rule ---------------------------------------------------------------
def _random_core(bank, rng, dt=1e-3, T=None):
    """A RewindCore of ``bank`` in a random decision state, with every optional rule on
    (thresholds ``T``, default Table 4)."""
    from diagnosis.options import Options
    from diagnosis.rewind import RewindCore

    M, m = bank.n_modes, bank.n_outputs
    bound = rng.uniform(0.5, 30.0, size=(M, M))
    if rng.random() < 0.3:
        bound[rng.integers(M), rng.integers(M)] = np.inf
    opts = Options(contradiction={"bound": bound, "scale": rng.uniform(0.3, 3.0, size=(M, m))},
                   stay_bound=list(rng.uniform(0.0, 2.0, size=M)),
                   persistence=int(rng.integers(1, 5)), periodic=float(rng.choice([0.0, 0.05])))
    core = RewindCore(bank, dt, np.asarray(TABLE4) if T is None else T, opts,
                      None if rng.random() < 0.2 else 0)
    if core.a is not None:
        core.a = int(rng.integers(M))
    core.latched = rng.random(m) < 0.2
    core.cnt = rng.integers(0, 4, size=m)
    core.pmem = rng.random(m) < 0.2
    core.hrun = rng.integers(0, core.H + 3, size=m)
    core.ema = rng.normal(scale=0.3, size=m)
    nt = core.n_tr
    core.eruns = rng.integers(0, 4, size=nt)
    core.runs = rng.integers(0, core.W + 2, size=nt)
    core.veto = rng.random(nt) < 0.3
    core.cD = rng.normal(size=M)
    core.cmin = np.minimum(core.cD, rng.normal(size=M))
    core.cnear = rng.integers(-1, 50, size=M)
    core.cnlast = rng.random(M) < 0.5
    core.last_reset = int(rng.integers(0, 300))
    core.czero = np.full(M, core.last_reset)
    return core


def _random_rows(core, bank, rng, L, scale, p_extra):
    """Random rules input for ``L`` rows from ``core``'s state: the raw residual
    rows, the first row ``k0``, residual rows (some all zero, maybe a NaN), guard
    rows in runs (clear implies near; exact in between), and, each with
    probability ``p_extra``, windowed statistics and parity faults."""
    M, m, nt = core.M, core.m, core.n_tr
    N = core.last_reset + 400 + L
    raw = rng.normal(scale=0.05 * scale, size=(N, len(bank.pairs)))
    k0 = core.last_reset + int(rng.integers(0, 400))
    r = rng.normal(scale=scale, size=(L, M, m)) * (rng.random((L, 1, 1)) < 0.5)
    if rng.random() < 0.2:
        r[rng.integers(L), rng.integers(M), rng.integers(m)] = np.nan
    near = np.repeat(rng.random((L // 7 + 1, nt)) < 0.4, 7, axis=0)[:L]
    exact = near & (rng.random((L, nt)) < 0.8)
    clear = np.hstack([exact & (rng.random((L, nt)) < 0.8), near, exact])
    zw = (rng.uniform(0, 1.3, size=(L, M, m)) if rng.random() < p_extra else None)
    if zw is not None:
        zw[rng.random(zw.shape) < 0.3] = np.nan
    pf = (rng.random((L, m)) < 0.01) if rng.random() < p_extra else None
    return raw, k0, r, clear, zw, pf


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), L=st.integers(1, 300), scale=st.sampled_from([0.3, 1.0, 3.0]))
def test_kernel_rules_equal_fast_forward(paper, seed, L, scale):
    """Random residual rows, guard rows, windowed statistics, parity names and states:
    the first decision row, the alarms and every counter the rules carry are equal."""
    from diagnosis import rewind_kernels as rk

    _, bank = paper
    rng = np.random.default_rng(seed)
    core = _random_core(bank, rng)
    m = core.m
    raw, k0, r, clear, zw, pf = _random_rows(core, bank, rng, L, scale, 0.5)
    outs = []
    # the compiled loop, and the rules compiled for the bank's shape (generated)
    for fn in ("numpy", "kernel", "generated"):
        c = copy.deepcopy(core)
        c.rows = lambda a, b: raw[a:b]
        al = np.zeros((L, m), dtype=bool)
        es = np.full(L, -7)
        if fn == "numpy":
            e = c.fast_forward(k0, r.copy(), clear, al, es, zw, pf)
        else:
            e = rk.fast_forward(c, k0, r.copy(), clear, al, es, zw, pf, rows=raw,
                                generated=fn == "generated")
        outs.append((e, al, es, c))
    (e0, a0, s0, c0) = outs[0]
    for e1, a1, s1, c1 in outs[1:]:
        assert e1 == e0
        assert np.array_equal(a1, a0) and np.array_equal(s1, s0)
        for name in ("cnt", "pmem", "hrun", "ema", "eruns", "runs", "cD", "cmin", "czero",
                     "cnear", "cnlast"):
            assert np.array_equal(np.asarray(getattr(c1, name)),
                                  np.asarray(getattr(c0, name))), name


def _decided(core, k0, r, clear, zw, pf, raw, lite: bool, generated: bool = False):
    """The offline driver's loop over rows ``r`` from sample ``k0``: the rules up to
    each decision row, then ``decide`` there (``lite``: the compiled rules with
    ``lite_out``, then ``decide_test`` at the rows they hand back). The switch
    test is a stub that accepts a switch to the next mode on a fixed set of
    samples (the same in both loops) and records each call."""
    from diagnosis import rewind_kernels as rk
    from diagnosis.result import Switch

    L, M, m = r.shape
    calls = []
    c = copy.deepcopy(core)
    c.rows = lambda a, b: raw[a:b]

    def hypothesis(k, t, healthy, window, guard_now=(), gate=False):
        calls.append((k, dict(guard_now) if isinstance(guard_now, dict) else guard_now,
                      healthy.tobytes(), gate))
        if k % 3 or k - c.last_reset < c.dwell:
            return None
        b = (c.a + 1) % M
        c.switches.append(Switch(float(k), float(k), str(c.a), str(b)))
        c._enter(b, k)
        return np.zeros((1, 1))

    c._hypothesis = hypothesis
    X0 = c.bank.initial_states()
    q = c.p + m

    def window(k0, k1):          # (the contradiction test's switch reads the last states)
        return np.broadcast_to(X0, (k1 - k0 + 1,) + X0.shape).copy(), np.zeros((k1 - k0 + 1, q))

    al = np.zeros((L, m), dtype=bool)
    es = np.full(L, -7)
    lo = np.zeros(M + 1, dtype=np.int64)
    t = np.arange(k0 + L, dtype=float)
    s = 0
    while s < L:
        zw_s = None if zw is None else zw[s:]
        pf_s = None if pf is None else pf[s:]
        if lite:
            e = rk.fast_forward(c, k0 + s, r[s:].copy(), clear[s:], al[s:], es[s:], zw_s, pf_s,
                                rows=raw, lite_out=lo, generated=generated)
        else:
            e = c.fast_forward(k0 + s, r[s:].copy(), clear[s:], al[s:], es[s:], zw_s, pf_s)
        if e is None:
            break
        s += e
        k = k0 + s
        if lite and lo[0]:
            gnow = {b: int(v) for b, v in enumerate(lo[1:].tolist()) if v >= 0}
            es[s], new = c.decide_test(k, t, clear[s], window, gnow)
        else:
            al[s], es[s], new = c.decide(k, t, r[s], clear[s], window,
                                         None if zw is None else zw[s],
                                         None if pf is None else pf[s])
        s += 1
    return calls, al, es, c


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), L=st.integers(1, 400), scale=st.sampled_from([0.1, 0.3, 1.0]))
def test_lite_rules_decide_as_decide(paper, seed, L, scale):
    """The compiled rules applying decide's common rows themselves (``lite_out``)
    and ``decide_test`` at the rows they hand back: the same switch tests (sample,
    guard crossings, weighed slots), alarms, estimates, switches, isolations,
    faults and carried counters as ``decide`` at every decision row, on random
    decision states and rows of the paper's bank and of random affine-guard banks."""
    rng = np.random.default_rng(seed)
    if rng.random() < 0.3:
        bank = _affine_bank(rng, seed)[0]
        core = _random_core(bank, rng, dt=1e-2, T=rng.uniform(0.05, 0.5, size=(2, 2)))
    else:
        bank = paper[1]
        core = _random_core(bank, rng)
    if rng.random() < 0.5:
        core.hc = None                   # (and with the contradiction test on)
    if rng.random() < 0.5:
        core.P = int(rng.integers(5, 60))
    raw, k0, r, clear, zw, pf = _random_rows(core, bank, rng, L, scale, 0.3)
    ref = _decided(core, k0, r, clear, zw, pf, raw, lite=False)
    # (the rules generated for a shape on the paper's bank only: the affine banks'
    # shape would compile one more module for the same source, CI time)
    new = _decided(core, k0, r, clear, zw, pf, raw, lite=True,
                   generated=seed % 2 == 0 and bank is paper[1])
    assert new[0] == ref[0]
    assert np.array_equal(new[1], ref[1]) and np.array_equal(new[2], ref[2])
    c0, c1 = ref[3], new[3]
    assert c1.switches == c0.switches and c1.isolated == c0.isolated
    assert c1.faults == c0.faults and c1.a == c0.a and c1.last_reset == c0.last_reset
    for name in ("cnt", "latched", "pmem", "hrun", "ema", "eruns", "runs", "veto", "cD", "cmin",
                 "czero", "cnear", "cnlast"):
        assert np.array_equal(np.asarray(getattr(c1, name)), np.asarray(getattr(c0, name))), name


def test_rules_are_generated_for_the_bank_shape():
    """The shape-specialised rules exist (the tests above would pass on the loop
    kernel if generation fell back): the kernel's own source, sizes as constants."""
    from diagnosis import rewind_kernels as rk

    for shape in ((2, 3, 2), (2, 2, 3), (1, 1, 0)):
        src = rk._rules_source(*shape)
        assert src is not None
        assert f"_M = {shape[0]}" in src and f"_NT = {shape[2]}" in src and "nt = _NT" in src
        assert rk._generated_rules(*shape) not in (None, rk._rules)


def _states_case(rng, No, n, q, foh, orders, unread, N, generated: bool):
    from diagnosis import rewind_kernels as rk

    bank = random_bank(rng, No, n, q, foh, orders, unread)
    w = rng.normal(size=(N, q))
    x0 = rng.normal(size=(No, n))
    for o in range(No):
        x0[o, orders[o]:] = 0.0
    r_ref, x_ref, xs_ref = bank.run_direct(x0, w, return_states=True)
    if not generated:
        bank._rk_generated = None           # the compiled loop instead of generated code
    r, x, xs = rk.run_states(bank, x0, w, generated=True)
    assert (getattr(bank, "_rk_generated", None) is not None) == generated
    scale = max(np.abs(r_ref).max(), 1e-300)
    assert np.abs(r - r_ref).max() <= 1e-9 * scale
    xscale = max(np.abs(xs_ref).max(), 1.0)
    assert np.abs(xs - xs_ref).max() <= 1e-9 * xscale
    assert np.abs(x - x_ref).max() <= 1e-9 * xscale
    # one step (the offline driver's step past a chunk's end or a reset)
    if N >= 2:
        x1 = rk.step_states(bank, xs_ref[-2], w[-2], w[-1])
        assert np.abs(x1 - bank.step(xs_ref[-2], w[-2], w[-1])).max() <= 1e-12 * xscale
        assert np.abs(x1 - xs_ref[-1]).max() <= 1e-9 * xscale


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(No=st.integers(1, 4), n=st.integers(1, 3), q=st.integers(1, 3), foh=st.booleans(),
       seed=st.integers(0, 2**31 - 1), data=st.data())
def test_recursion_with_states_equals_the_reference(No, n, q, foh, seed, data):
    """The compiled loop with states (padding orders, unread inputs) against the plain recursion."""
    rng = np.random.default_rng(seed)
    orders = [data.draw(st.integers(0, n)) for _ in range(No)]
    unread = rng.random((No, q)) < data.draw(st.sampled_from([0.0, 0.5]))
    _states_case(rng, No, n, q, foh, orders, unread, data.draw(st.integers(1, 300)), False)


def test_generated_recursion_with_states_equals_the_reference():
    """Straight-line code generated for one bank structure (full, reduced and
    empty blocks, unread inputs; compiled once, then cached)."""
    rng = np.random.default_rng(3)
    unread = np.array([[False, True, False], [True, False, False], [False, False, True]])
    _states_case(rng, 3, 3, 3, True, [3, 1, 0], unread, 257, True)


# -- whole runs ---------------------------------------------------------------
def test_paper_bank_with_the_papers_thresholds(paper):
    """The benchmark's configuration (bench_bank.py), 40 s with ~20 switches."""
    import bondgraph as bg

    model, bank = paper
    tr = bg.simulate(model, 40.0, 1e-3)
    ref = both_paths(bank.run, tr.t, tr.u, tr.y_measured, TABLE4)
    assert len(ref.switches) >= 15


@pytest.mark.parametrize("name,t_end", [("paper_noise_bias_l", 7.0), ("drivetrain_bias_w2", None),
                                        ("buck_noise", 1.2e-3)])
def test_bundled_scenarios(monkeypatch, name, t_end):
    """The CLI's pipeline (learnt thresholds, parity and contradiction tests, noise):
    every rewind run of the diagnosis decided identically by both paths."""
    import diagnosis
    import diagnosis.offline as offline
    from bondgraph.scenario import load_scenario

    orig = offline.run_rewind
    calls = []

    def checked(*args, **kwargs):
        calls.append(1)
        return both_paths(orig, *args, **kwargs)

    monkeypatch.setattr(offline, "run_rewind", checked)
    sc = load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml")
    if t_end is not None:
        sc = dataclasses.replace(sc, t_end=t_end)
    run = diagnosis.diagnose_scenario(sc)
    assert calls
    assert run.result.switches or run.result.isolated


@st.composite
def switched_systems(draw):
    n = draw(st.integers(1, 3))
    m = draw(st.integers(1, 3))
    p = draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    models = {}
    for name in ("a", "b"):
        A = -np.diag(rng.uniform(0.5, 3.0, size=n)) + 0.5 * rng.normal(size=(n, n))
        A -= max(0.0, np.linalg.eigvals(A).real.max() + 0.3) * np.eye(n)
        models[name] = (A, rng.normal(size=(n, p)), rng.normal(size=(m, n)),
                        np.zeros((m, p)) if rng.random() < 0.5 else rng.normal(size=(m, p)))
    return models, seed, draw(st.booleans()), draw(st.booleans())


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sys_=switched_systems())
def test_random_switched_systems(sys_):
    """Random 2-mode systems switching every 0.25-0.6 s, with noise or a sensor bias."""
    from _diag_plants import simulate, smooth_input

    from diagnosis import ObserverBank

    models, seed, noisy, biased = sys_
    rng = np.random.default_rng(seed)
    dt, N = 1e-2, 600
    t, u = smooth_input(N, models["a"][1].shape[1], dt, seed=seed)
    modes, k = [], 0
    while len(modes) < N:
        modes += [("a", "b")[k % 2]] * int(rng.integers(25, 60))
        k += 1
    modes = modes[:N]
    y, _ = simulate(models, modes, t, u, np.zeros(models["a"][0].shape[0]))
    if noisy:
        y = y + rng.normal(scale=0.01 * (1 + np.abs(y).std(axis=0)), size=y.shape)
    if biased:
        j = int(rng.integers(y.shape[1]))
        y[N // 2:, j] += 0.5 * (1 + np.abs(y[:, j]).std())
    bank = ObserverBank(models, [-8.0, -9.0, -10.0][:models["a"][0].shape[0]], dt=dt,
                        time="discrete")
    with compiled.use_kernels(False):
        R = bank.residuals(t, u, y)
    T = 1.5 * np.nanmax(np.abs(R[: N // 2]), axis=0) + 1e-3
    both_paths(bank.run, t, u, y, T, mode0="a")


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), M=st.integers(1, 3), m=st.integers(1, 3))
def test_signatures_and_votes_equal_the_reference(seed, M, m):
    """Ties, NaN (missing observers) and exact threshold values included."""
    from diagnosis import rewind_kernels as rk
    from diagnosis.decision import paper_mode_votes, sensor_signatures

    rng = np.random.default_rng(seed)
    R = np.round(rng.normal(size=(200, M, m)), 1)
    R[rng.random(R.shape) < 0.1] = np.nan
    T = np.round(rng.uniform(0, 1, size=(M, m)), 1)
    sig, votes = rk.signatures_votes(R, T)
    assert np.array_equal(sig, sensor_signatures(R, T))
    assert np.array_equal(votes, paper_mode_votes(R))


def test_straddle_maps_are_kept_across_runs(monkeypatch):
    """A second bank of the same matrices reuses the restart corrections (no
    matrix exponential), with the same numbers; other matrices get their own."""
    import diagnosis.straddle as sd
    from _diag_plants import tanks

    from diagnosis import ObserverBank

    def bank(k=0.3):
        m = tanks()
        A = np.array(m["open"][0]) * (k / 0.3)
        return ObserverBank({"open": (A,) + m["open"][1:], "closed": m["closed"]},
                            [-2.0, -2.5], dt=0.1, time="discrete")

    sd._EF.clear()
    first = sd.StraddleMaps(bank(), 0.1).corrections(0, 1, np.ones((6, 2)), np.ones(1))
    calls = []
    real = sd.discretize
    monkeypatch.setattr(sd, "discretize", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = sd.StraddleMaps(bank(), 0.1).corrections(0, 1, np.ones((6, 2)), np.ones(1))
    assert not calls and np.array_equal(first, again)
    other = sd.StraddleMaps(bank(0.4), 0.1).corrections(0, 1, np.ones((6, 2)), np.ones(1))
    assert calls and not np.array_equal(first, other)


# -- the switch test's compiled sums ------------------------------------------
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sys_=switched_systems(), at=st.integers(-6, 20), prior=st.booleans())
def test_compiled_switch_test_equals_superposition(sys_, at, prior):
    """SwitchTest with compiled sums (restart_costs, batched straddle corrections)
    against its numpy superposition: same hypothesis, costs and states to rounding."""
    _compare_switch_tests(sys_, at, prior)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sys_=switched_systems(), at=st.integers(-6, 20), prior=st.booleans())
def test_one_call_switch_test_equals_superposition(sys_, at, prior):
    """Continuous-time observers (no straddle maps): the switch test's sums,
    prior, hand-over and restarted states in one compiled call
    (rewind_kernels.switch_window, restarted_state) against the numpy superposition."""
    _compare_switch_tests(sys_, at, prior, time="continuous")


def test_compiled_switch_test_accepts_the_same_switch():
    # a plain switch a -> b 8 samples into the window is accepted by both paths
    rng = np.random.default_rng(5)
    A = np.array([[-1.0, 0.4], [-0.3, -2.0]])
    models = {"a": (A, rng.normal(size=(2, 1)), np.eye(2), np.zeros((2, 1))),
              "b": (A - 1.5 * np.eye(2), rng.normal(size=(2, 1)), np.eye(2), np.zeros((2, 1)))}
    assert _compare_switch_tests((models, 5, False, False), 8, False)
    assert _compare_switch_tests((models, 5, True, False), 8, True)
    # continuous-time observers (no straddle refinement): the same one-pass kernel
    assert _compare_switch_tests((models, 5, False, False), 8, False, time="continuous")
    assert _compare_switch_tests((models, 5, True, False), 8, True, time="continuous")


def _compare_switch_tests(sys_, at, prior, time="discrete") -> bool:
    """Both paths of the switch test on a record switching a -> b at sample 80; True if one was accepted."""
    from _diag_plants import simulate, smooth_input

    from diagnosis import ObserverBank
    from diagnosis.options import Options
    from diagnosis.rewind import RewindCore

    models, seed, noisy, _ = sys_
    rng = np.random.default_rng(seed)
    dt, N, ks = 1e-2, 120, 80
    t, u = smooth_input(N, models["a"][1].shape[1], dt, seed=seed)
    y, _ = simulate(models, ["a"] * ks + ["b"] * (N - ks), t, u, np.zeros(models["a"][0].shape[0]))
    if noisy:
        y = y + rng.normal(scale=0.01 * (1 + np.abs(y).std(axis=0)), size=y.shape)
    poles = [-8.0, -9.0, -10.0][:models["a"][0].shape[0]]
    bank = (ObserverBank(models, poles, dt=dt, time="discrete") if time == "discrete"
            else ObserverBank(models, poles))
    T = np.full((2, y.shape[1]), 0.05 * (1 + np.abs(y).std()))
    core = RewindCore(bank, dt, T, Options(), "a")
    test = core.switch_test
    # the refinement is exercised too (discrete time)
    assert (test.straddle is not None) == (time == "discrete")
    _, tt, w, _ = bank.prepare(t, u, y)
    _, _, xs = core.blocks.run(bank.initial_states(), w, return_states=True)
    k = ks + max(at, -core.H // 2)
    k0 = max(0, k - core.H)
    ja = np.flatnonzero(bank.index[0] >= 0)
    guard = {1: min(max(ks - k0 + int(rng.integers(-2, 3)), 0), k - k0)} if prior else {}
    out = {}
    for flag in (False, True):
        with compiled.use_kernels(flag):
            found = test(0, ja, xs[k0:k + 1], w[k0:k + 1], guard)
            out[flag] = (found, test.delta, test.explains)
    if time == "discrete":
        # the straddle path's one compiled call (straddle_kernels.switch_straddle)
        # against its per-target calls (every term summed): the same decision,
        # refinement and states to the bit, the cost to rounding (closed form)
        import diagnosis.switch_test as stm

        try:
            stm.ONE_CALL_STRADDLE = False
            with compiled.use_kernels(True):
                found = test(0, ja, xs[k0:k + 1], w[k0:k + 1], guard)
        finally:
            stm.ONE_CALL_STRADDLE = True
        _same_decision((found, test.delta, test.explains), out[True])
    (f0, d0, e0), (f1, d1, e1) = out[False], out[True]
    assert (f0 is None) == (f1 is None) and e0 == e1
    if f0 is not None:
        (c0, b0, s0, p0), X0 = f0
        (c1, b1, s1, p1), X1 = f1
        assert (b0, s0, p0, d0) == (b1, s1, p1, d1)
        assert abs(c1 - c0) <= 1e-9 * (1.0 + abs(c0))
        assert np.allclose(X1, X0, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(X0).max()))
    return f0 is not None


def _same_decision(a, b) -> None:
    (fa, da, ea), (fb, db, eb) = a, b
    assert (fa is None) == (fb is None) and (da, ea) == (db, eb)
    if fa is not None:
        assert fa[0][1:] == fb[0][1:] and fa[1].tobytes() == fb[1].tobytes()
        assert np.float64(fa[0][0]).tobytes() == np.float64(fb[0][0]).tobytes()


def _one_call_and_per_target(test, ja, Xw, ww, guard):
    """The straddle switch test of ``a`` = 0 by its one compiled call and by its
    per-target calls (every term summed): ``(found, cost bytes, states bytes,
    delta, explains)`` of each."""
    import diagnosis.switch_test as stm

    out = []
    try:
        for one in (False, True):
            stm.ONE_CALL_STRADDLE = one
            with compiled.use_kernels(True):
                f = test(0, ja, Xw, ww, guard)
            out.append((None if f is None else f[0][1:],
                        None if f is None else np.float64(f[0][0]).tobytes(),
                        None if f is None else f[1].tobytes(), test.delta, test.explains))
    finally:
        stm.ONE_CALL_STRADDLE = True
    return out


@pytest.mark.parametrize("plant", ["tanks", "starter"])
def test_one_call_switch_test_reads_the_full_sums_at_a_tie(plant):
    """A target mode that equals the active one (every restart is staying, the
    state changes are zero) on a window whose only residual is the last
    sample's: every restart costs exactly what staying costs, so no hypothesis
    explains the window better (``explains`` False) and the guard's switch is
    taken at exactly that cost. The closed form alone (S2 / t^2 against the
    sum of (R / t)^2) broke the tie either way (review15 M1); the one call
    sums the costs the decision reads term by term: the per-target calls' bits."""
    from _diag_plants import PLANTS

    from diagnosis import ObserverBank
    from diagnosis.options import Options
    from diagnosis.rewind import RewindCore

    m = next(iter(PLANTS[plant][0].values()))
    dt = 1e-2
    bank = ObserverBank({"a": m, "b": m}, [-8.0, -9.0], dt=dt, time="discrete")
    p, q = bank.n_inputs, bank.n_outputs
    ja = np.flatnonzero(bank.index[0] >= 0)
    L = 40
    for r in (7e-4, 1e-3, 3e-3, 0.011, 0.013):
        for t in (0.3, 0.7, 3.0):
            core = RewindCore(bank, dt, np.full((2, q), t), Options(), "a")
            B = core.blocks
            ww = np.zeros((L, p + q))
            ww[-1, p] = r
            ref, one = _one_call_and_per_target(core.switch_test, ja,
                                                np.zeros((L, B.n_blocks, B.n)), ww, {1: L - 3})
            assert ref == one
            # the guard's switch at exactly the cost of staying, which nothing beats
            assert ref[0] == (1, L - 3, True) and not ref[4]
            assert np.frombuffer(ref[1])[0] == (r / t) ** 2


@pytest.mark.parametrize("plant", ["tanks", "starter", "paper"])
def test_one_call_switch_test_reads_the_full_sums_after_a_large_transient(plant):
    """The target's observers far off (their free response from a state up to
    1e8 thresholds tall, in noise): the restart from the active mode's state
    cancels it, and the closed form's expanded square loses every digit of the
    cost (on the paper's bank it accepted a switch of cost -2730, on the
    starter's it moved the switching instant). The one call sums the costs the
    decision reads term by term: the same decision, cost, instant and states
    as the per-target calls, to the bit, at every size."""
    from _diag_plants import PLANTS, simulate, smooth_input

    from diagnosis import ObserverBank
    from diagnosis.options import Options
    from diagnosis.rewind import RewindCore

    models, dt = PLANTS[plant]
    names = list(models)
    rng = np.random.default_rng(3)
    N, ks = 160, 100
    t, u = smooth_input(N, models[names[0]][1].shape[1], dt, seed=3)
    y, _ = simulate(models, [names[0]] * ks + [names[1]] * (N - ks), t, u,
                    np.zeros(models[names[0]][0].shape[0]))
    sd = 0.01 * (1 + np.abs(y).std(axis=0))
    y = y + rng.normal(scale=sd, size=y.shape)
    n = models[names[0]][0].shape[0]
    bank = ObserverBank(models, [-8.0, -9.0, -10.0][:n], dt=dt, time="discrete")
    T = np.broadcast_to(3 * sd, (len(names), y.shape[1])).copy()
    core = RewindCore(bank, dt, T, Options(), names[0])
    B = core.blocks
    _, _, w, _ = bank.prepare(t, u, y)
    _, _, xs = B.run(bank.initial_states(), w, return_states=True)
    k = ks + 20
    k0 = max(0, k - core.H)
    ob = bank.index[1][bank.index[1] >= 0]
    ja = np.flatnonzero(bank.index[0] >= 0)
    x0 = rng.normal(size=(ob.size, B.n))
    x0 /= np.abs(np.einsum("on,on->o", B.h[ob], x0)).max() / T[1, 0]
    found = []
    for A in (1e2, 1e6, 1e8):
        Xw = xs[k0:k + 1].copy()
        v = A * x0
        for l in range(Xw.shape[0]):
            Xw[l, ob] += v
            v = np.einsum("onm,om->on", B.Phi[ob], v)
        ref, one = _one_call_and_per_target(core.switch_test, ja, Xw, w[k0:k + 1], ())
        assert ref == one
        found.append(ref[:2])
    # the full sums do not see the transient: the same switch and cost at every size
    assert found[0][0] is None or all(f[0] == found[0][0] for f in found)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), L=st.integers(1, 60), n=st.integers(1, 4),
       o=st.integers(1, 3), scale=st.sampled_from([1e-3, 1.0, 1e3]),
       big=st.sampled_from([0.0, 1e4, 1e8]))
def test_closed_form_restart_costs_equal_the_sums(seed, L, n, o, scale, big):
    """straddle_kernels._quad_cost from _suffix_sums and gram (a restart's sum
    of squares in closed form) against rewind_kernels._restart_sum (every
    term): from every start, with or without a straddle-like correction of the
    state change, the two are within _gamma times the terms' size _quad_cost
    reports (what decides which costs the switch test sums again), also when
    the rows are a large transient the restart cancels (``big`` thresholds:
    R = -hp . d + noise, every digit of the expanded square lost); the last
    sample's term to the bit."""
    from diagnosis import rewind_kernels as rk
    from diagnosis import straddle_kernels as sk

    rng = np.random.default_rng(seed)
    No = 4
    # stable observers of any spectrum (complex pairs, non-normal), hp[d] = h Phi^d
    Phi = np.empty((No, n, n))
    for b in range(No):
        A = rng.normal(size=(n, n))
        Phi[b] = A * (rng.uniform(0.3, 0.999) / max(np.abs(np.linalg.eigvals(A)).max(), 1e-9))
    hp = np.empty((No, L + 3, n))
    v = rng.normal(size=(No, n))
    for d in range(L + 3):
        hp[:, d] = v
        v = np.einsum("on,onm->om", v, Phi)
    R = scale * rng.normal(size=(L, No))
    dl = scale * rng.normal(size=(L, No, n)) * rng.uniform(0, 3, size=(L, 1, 1))
    if big:
        s0 = int(rng.integers(L))
        dl[s0] *= big
        R[s0:] -= np.einsum("odn,on->do", hp[:, :L - s0], dl[s0])
    obj = rng.integers(0, No, size=o).astype(np.int64)
    Tb = rng.uniform(0.1, 2.0, size=o) * scale
    G, Ga = sk.gram(hp), sk.gram(np.abs(hp))
    S2, Wv, Wa = np.empty((L, o)), np.empty((L, o, n)), np.empty((L, o, n))
    sk._suffix_sums(R, Phi, hp, obj, S2, Wv, Wa)
    gam = sk._gamma(L, o, n)
    for s in range(L):
        for d in (dl[s], dl[s] + 0.1 * scale * rng.normal(size=(No, n))):
            want = rk._restart_sum(R, hp, obj, Tb, s, np.ascontiguousarray(d))
            got = sk._quad_cost(R, hp, G, Ga, obj, Tb, s, np.ascontiguousarray(d), S2, Wv, Wa)
            # the exact sum (fractions would do; long double suffices here)
            ex = sum(float(np.sum(((R[s:, ob].astype(np.longdouble)
                                    + hp[ob, :L - s].astype(np.longdouble) @ d[ob]) / t) ** 2))
                     for ob, t in zip(obj, Tb))
            bound = gam * got[2]
            assert abs(got[0] - ex) <= bound / 8 and abs(want[0] - ex) <= bound / 8
            assert got[1] == want[1]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), L=st.integers(1, 40), n=st.integers(1, 3),
       bad=st.sampled_from([None, np.nan, np.inf, -np.inf]), tie=st.booleans())
def test_switch_tests_restart_costs_sum_every_term_on_a_non_finite_window(seed, L, n, bad, tie):
    """straddle_kernels._target_costs (the one compiled call's restart costs of a
    target from every start) against rewind_kernels._restart_costs: the same
    bits when a row or state change is not finite (every term summed: inf - inf
    in the closed form); otherwise within the reported error, and after
    _exact_near_min the first least cost and its value are the full sums' to the
    bit (with ``tie``: state changes zero, so that costs tie exactly)."""
    from diagnosis import rewind_kernels as rk
    from diagnosis import straddle_kernels as sk

    rng = np.random.default_rng(seed)
    No, o = 4, 2
    Phi = 0.9 * np.broadcast_to(np.eye(n), (No, n, n)).copy() + 0.05 * rng.normal(size=(No, n, n))
    hp = np.empty((No, L + 2, n))
    v = rng.normal(size=(No, n))
    for d in range(L + 2):
        hp[:, d] = v
        v = np.einsum("on,onm->om", v, Phi)
    R = rng.normal(size=(L, No))
    dl = rng.normal(size=(L, No, n)) * (0.0 if tie else 1.0)
    if bad is not None:
        (R if seed % 2 else dl)[(int(rng.integers(L)),) + ((int(rng.integers(No)),) if seed % 2
                                                          else (int(rng.integers(No)), 0))] = bad
    obj = rng.choice(No, size=o, replace=False).astype(np.int64)
    Tb = rng.uniform(0.1, 2.0, size=o)
    base = np.cumsum(rng.uniform(size=L + 1)) * (0.0 if tie else 1.0)
    want = np.empty(L), np.empty(L)
    rk._restart_costs(R, hp, obj, Tb, np.arange(L), dl, base[:L], *want)
    quad = sk._all_finite(R, dl, dl, R)
    assert quad == (bad is None)
    if bad is not None:
        # the refinement's prior states and held inputs are checked too (review15 L2)
        fin = np.zeros((L, No, n)), np.zeros((L, No))
        for X in (np.zeros((L, No, n)), np.zeros((L, 3))):
            X.flat[int(rng.integers(X.size))] = bad
            assert not sk._all_finite(fin[1], fin[0], X, fin[1]) if X.ndim == 3 \
                else not sk._all_finite(fin[1], fin[0], fin[0], X)
    got = np.empty(L), np.empty(L)
    err, ex = np.empty(L), np.empty(L, dtype=bool)
    sk._target_costs(quad, R, Phi, hp, sk.gram(hp), sk.gram(np.abs(hp)), obj, Tb, dl, base,
                     *got, err, ex, np.empty((L, o)), np.empty((L, o, n)), np.empty((L, o, n)))
    assert ex.all() != quad
    if quad:
        assert np.all(np.abs(got[0] - want[0]) <= err)
    else:
        assert got[0].tobytes() == want[0].tobytes()
    assert got[1].tobytes() == want[1].tobytes()
    sk._exact_near_min(*got, err, ex, L, R, hp, obj, Tb, dl, base, 0, False)
    k = int(np.argmin(want[0]))
    assert int(np.argmin(got[0])) == k and ex[k]
    assert got[0][ex].tobytes() == want[0][ex].tobytes()


def test_batched_straddle_corrections_equal_one_at_a_time():
    """StraddleMaps.corrections_at (several samples) = corrections per sample."""
    from _diag_plants import PLANTS

    from diagnosis import ObserverBank
    from diagnosis.straddle import StraddleMaps

    for plant in ("starter", "paper"):
        models, dt = PLANTS[plant]
        bank = ObserverBank(models, dt=dt, time="discrete", scheme="dos")
        sm = StraddleMaps(bank, dt)
        rng = np.random.default_rng(1)
        X = rng.normal(size=(4,) + bank.initial_states().shape)
        U = rng.normal(size=(4, bank.n_inputs))
        for a in range(bank.n_modes):
            for b in range(bank.n_modes):
                if a == b:
                    continue
                got = sm.corrections_at(a, b, X, U)
                want = np.stack([sm.corrections(a, b, X[i], U[i]) for i in range(4)])
                assert np.abs(want).max() > 0 and np.allclose(got, want, rtol=1e-12, atol=1e-14)


_AFFINE = ["y1 >= 0.1 + 0.2", "0.7 * y2 + 0.1 <= 0.35", "-y1 < -0.25", "y2 / 3 > 0.1",
           "2.5 * y1 - 0.3 >= 0.45", "y2 < 1"]


def _affine_bank(rng, seed):
    """A random 2-mode, 2-output bank whose three guards are random single comparisons."""
    from bondgraph.expressions import parse_guard
    from bondgraph.model import Automaton, Guard, Transition
    from diagnosis import ObserverBank

    models = {}
    for name in ("a", "b"):
        A = -np.diag(rng.uniform(1.0, 3.0, size=2))
        models[name] = (A, rng.normal(size=(2, 1)), rng.normal(size=(2, 2)), np.zeros((2, 1)))
    texts = list(rng.choice(_AFFINE, size=3, replace=False))
    edges = [("a", "b"), ("b", "a"), ("a", "b")]
    auto = Automaton("a", tuple(Transition(s, d, Guard(g, parse_guard(g, ["y1", "y2"])))
                                for (s, d), g in zip(edges, texts)))
    bank = ObserverBank(models, [-8.0, -9.0], dt=1e-2, time="discrete", automaton=auto,
                        scheme=("dos" if seed % 2 else "gos"))
    return bank, models


@pytest.mark.parametrize("plant", ["paper", "affine"])
def test_fused_rows_equal_the_stored_rows(paper, plant):
    """The rules computing each normalised row and guard row themselves from
    the raw residuals and the measurements (``fast_forward(raw=, Y=)``, the
    offline path) stop at the same row with the same alarms, estimates and
    counters as the rules on :func:`chunk_rows`'s stored rows, and hand that
    row to the decision: random decision states, residual scales and guards
    (both exact and rounding-close), on two plants."""
    from diagnosis import rewind_kernels as rk

    banks = ([paper[1]] if plant == "paper" else
             [_affine_bank(np.random.default_rng(seed), seed)[0] for seed in range(4)])
    stops = 0
    for seed in range(24):
        rng = np.random.default_rng(1000 + seed)
        bank = banks[seed % len(banks)]
        core = (_random_core(bank, rng) if plant == "paper" else
                _random_core(bank, rng, dt=1e-2, T=rng.uniform(0.05, 0.5, size=(2, 2))))
        core.hc = None                    # the contradiction test reads stored rows
        assert rk.fused_rows(core)
        L = int(rng.integers(1, 300))
        scale = float(rng.choice([0.003, 0.03, 0.1]))
        N = core.last_reset + 400 + L
        raw = rng.normal(scale=scale, size=(N, len(bank.pairs)))
        raw[rng.random(raw.shape) < 0.01] = np.nan
        k0 = core.last_reset + int(rng.integers(0, 400))
        rr = np.ascontiguousarray(raw[k0:k0 + L])
        Y = rng.choice(np.concatenate([[0.3, 0.25, 0.26 / 0.7, 1.0, 0.0, 3.0],
                                       rng.normal(scale=2.0, size=6)]), size=(L, bank.n_outputs))
        zw = rng.uniform(0, 1.3, size=(L, core.M, core.m)) if seed % 3 == 0 else None
        outs = []
        for fused in (False, True):
            c = copy.deepcopy(core)
            al = np.zeros((L, c.m), dtype=bool)
            es = np.full(L, -7)
            buf = (np.full((c.M, c.m), -1.0), np.zeros(3 * c.n_tr, dtype=bool))
            z, clear = rk.chunk_rows(c, rr, Y)
            if fused:
                # (every other seed the outputs read inside wider rows, as the
                # offline driver's w: yoff input columns first)
                yoff = seed // 2 % 2 * 2
                Yw = np.hstack([rng.normal(size=(L, yoff)), Y])
                e = rk.fast_forward(c, k0, None, None, al, es, zw, rows=raw, raw=rr, Y=Yw,
                                    row_out=buf, yoff=yoff,
                                    generated=seed % 2 == 0 and plant == "paper")
            else:
                e = rk.fast_forward(c, k0, z, clear, al, es, zw, rows=raw)
            outs.append((e, al, es, c, buf, z, clear))
        (e0, a0, s0, c0, _, z, clear), (e1, a1, s1, c1, buf, _, _) = outs
        assert e1 == e0
        assert np.array_equal(a1, a0) and np.array_equal(s1, s0)
        for name in ("cnt", "pmem", "hrun", "ema", "eruns", "runs"):
            assert np.array_equal(np.asarray(getattr(c1, name)), np.asarray(getattr(c0, name)))
        if e1 is not None:
            stops += 1
            assert np.array_equal(buf[0], z[e1], equal_nan=True)
            assert np.array_equal(buf[1], clear[e1])
    assert stops > 0                      # the decision row handed over was checked


@pytest.mark.parametrize("seed", range(4))
def test_compiled_chunk_rows_equal_the_numpy_guards(seed):
    """Normalised rows and guard rows (tightened, relaxed, as written) of the
    active mode's predictions, bit for bit: random single-comparison guards
    (decimal constants whose printed form is not their float, rationals,
    negated outputs), rows placed exactly on the guards' constants, NaN
    residuals (the measurement is read); a guard that is not a single
    comparison of ``c y + b`` sides (two outputs, a product, ``and``) leaves
    the numpy path."""
    from bondgraph.expressions import parse_guard
    from bondgraph.model import Automaton, Guard, Transition
    from diagnosis import ObserverBank
    from diagnosis import rewind_kernels as rk
    from diagnosis.options import Options
    from diagnosis.rewind import RewindCore

    rng = np.random.default_rng(seed)
    bank, models = _affine_bank(rng, seed)
    T = rng.uniform(0.05, 0.5, size=(2, 2))
    core = RewindCore(bank, 1e-2, T, Options(), "a")
    L = 400
    consts = np.array([0.3, 0.29, 0.31, 0.25, 0.24, 0.26, 0.26 / 0.7, 0.3 / 2.5, 0.74 / 2.5, 1.0,
                       0.99, 0.27])
    Y = rng.choice(np.concatenate([consts, rng.normal(scale=0.5, size=12)]), size=(L, 2))
    r = np.where(rng.random((L, len(bank.pairs))) < 0.5, 0.0,
                 rng.normal(scale=0.1, size=(L, len(bank.pairs))))
    r[rng.random(r.shape) < 0.05] = np.nan
    for a in (None, 0, 1):
        core.a = a
        z, clear = rk.chunk_rows(core, r, Y)
        R = bank.to_grid(r)
        assert np.array_equal(z, R / T[None], equal_nan=True)
        assert np.array_equal(clear, core.guard_rows(core.guard_outputs(Y, R)))
    # the relaxed guards on the measured outputs of a window (_check_automaton)
    nt = core.n_tr
    held = checks = 0
    for lo in range(0, L, 23):
        Yw = Y[lo:lo + int(rng.choice([1, 2, 40]))]
        for sel in [[n] for n in range(nt)] + [list(range(nt))]:
            ref = any(bool(core.guards.near[n](Yw).any()) for n in sel)
            assert rk.guards_hold(core, Yw, [nt + n for n in sel]) is ref
            held += ref
            checks += 1
    assert 0 < held < checks              # both outcomes were checked
    for text in ("y1 * y2 >= 1", "y1 >= 0.5 and y2 < 2", "y1 <= y2 * 0.5 + 0.05"):
        other = Automaton("a", (Transition("a", "b", Guard(text, parse_guard(text, ["y1", "y2"]))),))
        bank2 = ObserverBank(models, [-8.0, -9.0], dt=1e-2, time="discrete", automaton=other)
        assert rk.chunk_rows(RewindCore(bank2, 1e-2, T, Options(), "a"), r, Y) is None
        assert rk.guards_hold(RewindCore(bank2, 1e-2, T, Options(), "a"), Y, [1]) is None


@pytest.mark.parametrize("plant", ["paper", "affine"])
def test_one_row_decision_helpers_equal_the_array_rules(paper, plant):
    """The per-sample decision's one-row rules on Python scalars
    (``RewindCore._suspect_row``, ``_contra_row``) equal the array rules they
    stand for (``suspect``, ``_contra`` on a one-row chunk): random out-of-band
    patterns, latched sensors, CUSUM states, start margins and guard rows, on
    the paper's bank (DOS) and random 2-mode banks under DOS and GOS."""
    banks = ([paper[1]] if plant == "paper" else
             [_affine_bank(np.random.default_rng(seed), seed)[0] for seed in range(4)])
    hits = suspects = 0
    for seed in range(60):
        rng = np.random.default_rng(2000 + seed)
        bank = banks[seed % len(banks)]
        core = (_random_core(bank, rng) if plant == "paper" else
                _random_core(bank, rng, dt=1e-2, T=rng.uniform(0.05, 0.5, size=(2, 2))))
        if core.a is None:
            core.a = 0
        M, m, nt = core.M, core.m, core.n_tr
        fire = rng.random((M, m)) < rng.choice([0.2, 0.5, 0.8])
        row = core._suspect_row(fire)
        assert row == core.suspect(fire[None])[0].tolist()
        assert core._suspect_row(fire.tolist()) == row        # the decision's nested lists
        suspects += any(row)
        core.cmargin = int(rng.choice([0, 50]))
        k = core.last_reset + int(rng.integers(0, 100))
        rn = rng.normal(scale=float(rng.choice([0.3, 3.0, 30.0])), size=(M, m))
        if seed % 5 == 0:
            rn[rng.integers(M), rng.integers(m)] = np.inf
        clear = (rng.random(3 * nt) < 0.5).tolist()
        healthy = core.usable()
        s0, h0 = core._contra(k, rn[None], np.asarray(clear, dtype=bool)[None], healthy)
        s1, h1 = core._contra_row(k, rn, clear, healthy)
        assert h1 == bool(h0[0])
        assert list(s1) == list(s0)
        for b in s0:
            for x0, x1 in zip(s0[b], s1[b]):
                assert x1[0] == x0[0] or (np.isnan(x0[0]) and np.isnan(x1[0]))
        hits += h1
    assert hits > 0 and suspects > 0           # both outcomes were checked
