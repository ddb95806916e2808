"""The compiled chunk loop of the offline rewind driver (``diagnosis.rewind_loop``)
decides exactly as the Python driver it replaces.

Each run is made three times: with the loop (kernels on), with the loop
switched off (``rewind_loop.eligible`` false: the Python driver with the
same kernels) and on the numpy reference path. The first two must agree to
the bit (residuals, alarms, estimates, switches, faults, isolations); the
reference to rounding (``test_rewind_kernels.assert_same``). The cases reach
every way back to Python: a sensor bias (a fresh alarm: ``decide`` runs, the
sensor latches, the loop resumes with it latched), an automaton without an
edge the residuals take or whose guard never holds (discrete faults), a bank
without an automaton, and random two-mode banks with random affine guards.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("numba")

from bondgraph import compiled  # noqa: E402
from test_rewind_kernels import POLES, TABLE4, _AFFINE, assert_same  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _bitwise(a, b):
    assert_same(a, b)
    assert np.array_equal(np.asarray(a.residuals), np.asarray(b.residuals), equal_nan=True)
    assert np.array_equal(np.asarray(a.mode_votes), np.asarray(b.mode_votes))
    assert a.switches == b.switches and a.discrete_faults == b.discrete_faults


def three_ways(monkeypatch, run, *args, **kwargs):
    """``run`` with the loop, without it, and on the reference path; returns the
    loop's result and its calls (True: handed back to Python inside the record)."""
    import diagnosis.rewind_loop as rl

    calls: list = []
    ran: list = []
    orig = rl.Loop.run

    def counted(self, *a, **k):
        out = orig(self, *a, **k)
        ran.append(out is not None)
        calls.append(out is not None and out[3] is not None)
        return out

    with monkeypatch.context() as mp:
        mp.setattr(rl.Loop, "run", counted)
        with compiled.use_kernels(True):
            fast = run(*args, **kwargs)
    with monkeypatch.context() as mp:
        mp.setattr(rl, "eligible", lambda *a, **k: False)
        with compiled.use_kernels(True):
            slow = run(*args, **kwargs)
    with compiled.use_kernels(False):
        ref = run(*args, **kwargs)
    _bitwise(slow, fast)
    assert_same(ref, fast)
    assert any(ran), "the compiled loop never ran a chunk"
    return fast, calls


@pytest.fixture(scope="module")
def plant():
    import bondgraph as bg

    model = bg.load(str(ROOT / "models" / "dc_motor_pump_tank.yaml"))
    models = {m: bg.derive_state_space(model, m, states="coenergy") for m in model.modes}
    tr = bg.simulate(model, 30.0, 1e-3)
    return model, models, tr


def _automaton(kind: str, outputs):
    from bondgraph.expressions import parse_guard
    from bondgraph.model import Automaton, Guard, Transition

    def tr(s, d, g):
        return Transition(s, d, Guard(g, parse_guard(g, list(outputs))))

    if kind == "no_return":          # the switch back is none of the automaton's
        return Automaton("closed", (tr("closed", "open", "l >= 1.5"),))
    if kind == "no_edges":           # an automaton without transitions: every switch unexpected
        return Automaton("closed", ())
    if kind == "shifted":            # the guard into open never holds on the data
        return Automaton("closed", (tr("closed", "open", "l >= 1.9"),
                                    tr("open", "closed", "l <= 0.8")))
    raise ValueError(kind)


@pytest.mark.parametrize("case", ["paper", "bias", "no_return", "shifted", "no_edges",
                                  "no_automaton"])
def test_loop_equals_the_python_driver_on_the_paper_plant(monkeypatch, plant, case):
    from diagnosis import ObserverBank

    model, models, tr = plant
    y = tr.y_measured.copy()
    auto = model.automaton
    mode0 = None
    if case == "bias":
        y[12000:, 0] += 0.3
    elif case in ("no_return", "shifted", "no_edges"):
        auto = _automaton(case, models["open"].outputs)
    elif case == "no_automaton":
        auto, mode0 = None, "closed"
    bank = ObserverBank(models, POLES, auto)
    res, calls = three_ways(monkeypatch, bank.run, tr.t, tr.u, y, TABLE4, mode0=mode0)
    assert calls and calls[0] is not None        # the loop ran
    assert len(res.switches) >= 10
    if case == "bias":
        assert res.isolated and any(calls)       # handed back at the alarm, then resumed
        assert len(calls) >= 2
    if case in ("no_return", "shifted"):
        assert res.discrete_faults
    if case == "no_edges":
        assert len(res.discrete_faults) >= len(res.switches) >= 10


def test_loop_generated_for_the_bank(monkeypatch, plant):
    """The loop compiled with the rules and the recursion generated for the bank
    (records of at least GENERATE_FROM samples), here forced on a short one."""
    import diagnosis.rewind_kernels as rk
    from diagnosis import ObserverBank

    model, models, tr = plant
    monkeypatch.setattr(rk, "GENERATE_FROM", 1000)
    bank = ObserverBank(models, POLES, model.automaton)
    res, calls = three_ways(monkeypatch, bank.run, tr.t, tr.u, tr.y_measured, TABLE4)
    assert calls and len(res.switches) >= 10


def test_python_driver_when_the_generated_loop_is_unavailable(monkeypatch, plant):
    """No generated loop (a read-only kernel directory): the record runs on the
    Python driver with the same decisions, not an error."""
    import diagnosis.rewind_kernels as rk
    import diagnosis.rewind_loop as rl
    from diagnosis import ObserverBank

    model, models, tr = plant
    monkeypatch.setattr(rk, "GENERATE_FROM", 1000)
    bank = ObserverBank(models, POLES, model.automaton)
    with compiled.use_kernels(True):
        want = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    monkeypatch.setattr(rl, "_generated_drive", lambda *a, **k: None)
    with compiled.use_kernels(True):
        got = bank.run(tr.t, tr.u, tr.y_measured, TABLE4)
    _bitwise(want, got)


def _affine_case(seed: int, biased: bool):
    """A random continuous two-mode bank with random affine guards and a record
    that switches at random samples: ``(bank, t, u, y, T)``."""
    from _diag_plants import simulate, smooth_input

    from bondgraph.expressions import parse_guard
    from bondgraph.model import Automaton, Guard, Transition
    from diagnosis import ObserverBank

    rng = np.random.default_rng(seed)
    models = {}
    for name in ("a", "b"):
        A = -np.diag(rng.uniform(1.0, 3.0, size=2)) + 0.3 * rng.normal(size=(2, 2))
        A -= max(0.0, np.linalg.eigvals(A).real.max() + 0.5) * np.eye(2)
        models[name] = (A, rng.normal(size=(2, 1)), rng.normal(size=(2, 2)), np.zeros((2, 1)))
    texts = list(rng.choice(_AFFINE, size=3, replace=False))
    edges = [("a", "b"), ("b", "a"), ("a", "b")]
    auto = Automaton("a", tuple(Transition(s, d, Guard(g, parse_guard(g, ["y1", "y2"])))
                                for (s, d), g in zip(edges, texts)))
    dt, N = 1e-2, 3000
    t, u = smooth_input(N, 1, dt, seed=seed)
    modes, k = [], 0
    while len(modes) < N:
        modes += [("a", "b")[k % 2]] * int(rng.integers(60, 200))
        k += 1
    y, _ = simulate(models, modes[:N], t, u, np.zeros(2))
    y = y + rng.normal(scale=0.002, size=y.shape)
    if biased:
        y[N // 2:, int(rng.integers(2))] += 0.5 * (1 + np.abs(y).std())
    bank = ObserverBank(models, [-8.0, -9.0], automaton=auto)
    with compiled.use_kernels(False):
        R = bank.residuals(t, u, y)
    T = 1.5 * np.nanmax(np.abs(R[: N // 4]), axis=0) + 1e-3
    return bank, t, u, y, T


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), biased=st.booleans())
def test_loop_on_random_affine_banks(monkeypatch, seed, biased):
    """Random continuous two-mode banks with random affine guards over a record
    that switches at random samples (the guards may or may not agree: faults)."""
    bank, t, u, y, T = _affine_case(seed, biased)
    res, calls = three_ways(monkeypatch, bank.run, t, u, y, T)
    assert calls


@pytest.mark.parametrize("case", ["paper", "affine"])
def test_a_switch_on_a_chunks_last_row_keeps_its_hand_over(monkeypatch, plant, case):
    """A switch accepted on the last row of a chunk hands the observers over as
    a switch anywhere else does: the next chunk starts from the handed-over
    states, not from a step of the states before the switch. With chunks of
    one sample every switch is on a chunk's last row; chunk boundaries change
    no number (the chunk-end step is the recursion's own), so the record gives
    the default chunks' result to the bit, with the compiled loop and with the
    Python driver."""
    import diagnosis.offline as off
    import diagnosis.rewind_loop as rl
    from diagnosis import ObserverBank

    if case == "paper":
        model, models, tr = plant
        bank = ObserverBank(models, POLES, model.automaton)
        n = 5000                # (its first two switches)
        args = (tr.t[:n], tr.u[:n], tr.y_measured[:n], TABLE4)
    else:
        bank, t, u, y, T = _affine_case(3, False)
        n = 1500
        args = (t[:n], u[:n], y[:n], T)
    ran: list = []
    orig = rl.Loop.run

    def counted(self, *a, **k):
        out = orig(self, *a, **k)
        ran.append(out is not None)
        return out

    with compiled.use_kernels(True):
        want = bank.run(*args)
        with monkeypatch.context() as mp:
            mp.setattr(off, "CHUNK", 1)
            mp.setattr(rl.Loop, "run", counted)
            loop = bank.run(*args)
            mp.setattr(rl, "eligible", lambda *a, **k: False)
            driver = bank.run(*args)
    assert any(ran), "the compiled loop never ran a chunk"
    assert len(want.switches) >= 2
    _bitwise(want, loop)
    _bitwise(want, driver)
