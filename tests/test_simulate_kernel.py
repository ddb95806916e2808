"""The compiled simulation kernel against the reference (numpy) path of Simulator.run.

Same run, both paths, on the paper's system, its compound and non-affine
guard spellings, a guard that holds only between samples, and random switched
ladders (hypothesis): states equal to 1e-9 relative, event times to 1e-9 s,
the same modes at every sample and the same switches.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import bondgraph as bg
from bondgraph import SimulationError, compiled, compiled_run
from bondgraph.faults import ActuatorGain, SensorBias
from bondgraph.simulation import Simulator

pytest.importorskip("numba")

PAPER = Path(__file__).resolve().parents[1] / "models" / "dc_motor_pump_tank.yaml"


def both(model, t_end, dt, **kw):
    """(reference, kernel) trajectories of the same run; checks that the kernel ran."""
    run_kw = {k: kw.pop(k) for k in ("x0", "mode0", "inputs", "noise", "seed", "progress")
              if k in kw}
    with compiled.use_kernels(False):
        ref = Simulator(model, dt, **kw).run(t_end, **run_kw)
    with compiled.use_kernels(True):
        sim = Simulator(model, dt, **kw)
        fast = sim.run(t_end, **run_kw)
        assert sim._plan is not None, "the kernel did not apply"
    return ref, fast


def assert_same(ref, fast):
    assert [e[1:] for e in fast.events] == [e[1:] for e in ref.events]
    np.testing.assert_allclose([e[0] for e in fast.events], [e[0] for e in ref.events],
                               rtol=0, atol=1e-9)
    assert np.array_equal(fast.mode, ref.mode)
    assert np.array_equal(fast.flow_mode, ref.flow_mode)
    scale = np.maximum(np.abs(ref.x).max(axis=0), 1e-300)
    assert np.all(np.abs(fast.x - ref.x) <= 1e-9 * scale)
    yscale = np.maximum(np.abs(ref.y).max(axis=0), 1e-300)
    assert np.all(np.abs(fast.y - ref.y) <= 1e-9 * yscale)
    np.testing.assert_array_equal(fast.u, ref.u)
    np.testing.assert_array_equal(fast.t, ref.t)
    assert fast.state_names == ref.state_names and fast.output_names == ref.output_names


@pytest.fixture(scope="module")
def paper():
    return bg.load(PAPER)


@pytest.mark.parametrize("t_end, dt", [(10.0, 1e-3), (60.0, 2e-3), (2.0, 1e-5)])
def test_paper_runs_equal_the_reference(paper, t_end, dt):
    ref, fast = both(paper, t_end, dt)
    assert len(ref.events) >= (2 if t_end > 5 else 0)
    assert_same(ref, fast)


@pytest.mark.parametrize("guard", ["l >= 1.5 and i < 20", "not (l < 1.5)",
                                   "l >= 1.5 or omega > 1000", "2*l - 3 >= 0"])
def test_guard_spellings_equal_the_reference(paper, guard):
    model = bg.loads(PAPER.read_text().replace('"l >= 1.5"', f'"{guard}"'))
    assert_same(*both(model, 10.0, 1e-3))


def test_non_affine_guard_runs_on_the_reference_path(paper, monkeypatch):
    model = bg.loads(PAPER.read_text().replace('"l >= 1.5"', '"l*l >= 2.25"'))
    with compiled.use_kernels(True):
        sim = Simulator(model, 1e-3)
        tr = sim.run(10.0)
    assert sim._plan is None and len(tr.events) == 4


def test_guard_true_only_between_two_samples(paper):
    # omega peaks near 72.8 at t = 0.40 s; dt = 0.15 s misses the peak: the graze search
    text = PAPER.read_text().replace('"l >= 1.5"', '"omega >= 72.5"')
    model = bg.loads(text.replace('"l <= 0.8"', '"omega <= 10"'))
    ref, fast = both(model, 3.0, 0.15)
    assert ref.events and ref.events[0][1:] == ("closed", "open")
    assert_same(ref, fast)


def test_sensor_faults_noise_and_x0_equal_the_reference(paper):
    faults = [SensorBias("l", start=2.0, offset=0.1)]
    ref, fast = both(paper, 10.0, 1e-3, faults=faults, x0={"e_tank": 1.0}, mode0="open",
                     noise={"i": 0.01}, seed=3)
    assert_same(ref, fast)
    np.testing.assert_allclose(fast.y_measured, ref.y_measured, rtol=1e-9, atol=1e-9)


def test_progress_reports_and_same_result(paper):
    seen = []
    ref, fast = both(paper, 300.0, 1e-3, progress=seen.append)
    assert_same(ref, fast)
    assert seen and seen[-1] == 1.0 and len(seen) >= 3


def test_zeno_same_error_on_both_paths(paper):
    text = PAPER.read_text().replace('"l >= 1.5"', '"l >= 0.0"').replace('"l <= 0.8"', '"l <= 1"')
    model = bg.loads(text)
    msgs = []
    for flag in (False, True):
        with compiled.use_kernels(flag):
            with pytest.raises(SimulationError, match="Zeno") as exc:
                Simulator(model, 1e-3).run(1.0)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_switch_forces_the_reference_path(paper, monkeypatch):
    called = []
    monkeypatch.setattr(compiled_run, "run", lambda *a, **k: called.append(1))
    monkeypatch.setenv("HYBOND_KERNELS", "0")
    assert not compiled.enabled()
    bg.simulate(paper, 1.0, 1e-3)
    monkeypatch.setenv("HYBOND_KERNELS", "1")
    assert compiled.enabled()
    with compiled.use_kernels(False):
        bg.simulate(paper, 1.0, 1e-3)
    assert not called


def test_varying_inputs_and_actuator_faults_run_on_the_reference_path(paper, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("kernel used")
    monkeypatch.setattr(compiled_run, "run", boom)
    n = 1001
    bg.simulate(paper, 1.0, 1e-3, inputs={"U": np.linspace(40, 48, n)})
    fault = ActuatorGain("U", start=0.5, factor=0.5)
    bg.simulate(paper, 1.0, 1e-3, faults=[fault])


# -- random switched ladders ----------------------------------------------------
def ladder(Ls, Rs, Cs, R_leak, hi, lo, guard_kind):
    n = len(Ls)
    lines = ["format: hybond/1", f"name: ladder_{n}", "parameters:", "  U0: {value: 10.0}",
             f"  R_leak: {{value: {R_leak!r}}}"]
    for k in range(n):
        lines += [f"  L{k}: {{value: {Ls[k]!r}}}", f"  R{k}: {{value: {Rs[k]!r}}}",
                  f"  C{k}: {{value: {Cs[k]!r}}}"]
    lines += ["elements:", "  src: {type: Se, value: U0}"]
    bonds, prev = [], "src"
    for k in range(n):
        lines += [f'  s{k}: {{type: "1"}}', f"  I{k}: {{type: I, value: L{k}}}",
                  f"  Rr{k}: {{type: R, value: R{k}}}", f'  n{k}: {{type: "0"}}',
                  f"  Cc{k}: {{type: C, value: C{k}}}"]
        bonds += [f"{prev} -> s{k}", f"s{k} -> I{k}", f"s{k} -> Rr{k}", f"s{k} -> n{k}",
                  f"n{k} -> Cc{k}"]
        prev = f"n{k}"
    lines += ['  sw: {type: "1", switch: true}', "  Rl: {type: R, value: R_leak}",
              "  v: {type: De}", "  i0: {type: Df}"]
    bonds += [f"{prev} -> sw", "sw -> Rl", f"{prev} -> v", "s0 -> i0"]
    up = {"plain": f"v >= {hi!r}", "and": f"v >= {hi!r} and i0 < 1000",
          "or": f"v > {hi!r} or i0 < -1000", "scaled": f"2*v - {2 * hi!r} >= 0"}[guard_kind]
    lines += ["bonds:"] + [f"  - {b}" for b in bonds]
    lines += ["modes:", "  charge: {off: [sw]}", "  leak: {}", "automaton:", "  initial: charge",
              "  transitions:", f'    - {{from: charge, to: leak, when: "{up}"}}',
              f'    - {{from: leak, to: charge, when: "v <= {lo!r}"}}']
    return "\n".join(lines) + "\n"


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 3), data=st.data())
def test_random_ladders_equal_the_reference(n, data):
    vals = st.floats(0.3, 3.0)
    Ls = [data.draw(vals) for _ in range(n)]
    Rs = [data.draw(vals) for _ in range(n)]
    Cs = [data.draw(vals) for _ in range(n)]
    hi = data.draw(st.floats(6.0, 9.0))
    lo = data.draw(st.floats(3.0, 5.5))
    kind = data.draw(st.sampled_from(["plain", "and", "or", "scaled"]))
    dt = data.draw(st.sampled_from([0.003, 0.01, 0.05, 0.2]))
    model = bg.loads(ladder(Ls, Rs, Cs, sum(Rs) * data.draw(st.floats(0.5, 2.0)), hi, lo, kind))
    ref, fast = both(model, 40.0, dt, states=data.draw(st.sampled_from(["coenergy", "energy"])))
    assert_same(ref, fast)


def test_large_system_uses_the_recursion_and_equals_the_reference(monkeypatch):
    # tables too large for memory: the kernel runs the plain recursion instead
    monkeypatch.setattr(compiled_run, "_TABLE_BYTES", 0)
    model = bg.loads(ladder([1.0, 0.5], [1.0, 2.0], [1.0, 0.7], 2.0, 7.0, 4.0, "plain"))
    ref, fast = both(model, 40.0, 0.01)
    assert len(ref.events) >= 2
    assert_same(ref, fast)


def test_model_without_automaton(paper):
    still = dataclasses.replace(paper, automaton=None)
    assert_same(*both(still, 5.0, 1e-3))


def test_generated_scan_equals_the_loop_bit_for_bit(paper, monkeypatch, tmp_path):
    # bondgraph.flow_kernel_gen writes the kernel's per-sample scan out for one
    # system size; run both scans on the same chunk of the paper's system (the
    # driver of the generated module is flow_kernel.run's own source).
    import importlib.util
    import itertools

    from bondgraph import flow_kernel as fk, flow_kernel_gen as gen

    monkeypatch.setenv("HYBOND_KERNEL_DIR", str(tmp_path))
    sim = Simulator(paper, 1e-3)
    pl = compiled_run.plan(sim)
    a = pl.arrays
    n, p, m = a["Phi"].shape[1], a["Gam"].shape[2], a["C"].shape[1]
    src = gen._source(n, p, m, a["Hx"].shape[2])
    path = tmp_path / "scan_test.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("_hybond_scan_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    u = np.ones(p) * 12.0
    R = max(a["Hx"].shape[2], 1)
    kinds = set()
    # states [f_La, f_J, e_tank]: mid-range level, and next to each guard (1.5, 0.8)
    for q, x0c in itertools.product(range(len(pl.names)), (np.array([12.0, 20.0, 1.0]),
                                                           np.array([12.0, 20.0, 1.4999]),
                                                           np.array([12.0, 20.0, 0.8001]))):
        out = []
        for scan in (fk._scan_tab, mod._scan_tab):
            X, Y = np.zeros((600, n)), np.zeros((600, m))
            qi = np.zeros(600, np.int32)
            HB, DB = np.zeros((2, R)), np.zeros((2, R))
            X[0] = x0c
            res = scan(q, x0c, u, 0, 1, 512, 1e-3, X, qi, Y, a["C"], a["D"], a["P"], a["G"],
                       a["nrel"], a["ops"], a["Hx"], a["Hu"], a["hb"], a["Sx"], a["Su"],
                       a["tgt"], HB, DB)
            out.append((res, X, Y, qi, HB, DB))
        (r0, *arr0), (r1, *arr1) = out
        assert r0 == r1
        kinds.add(r0[0])
        for A0, A1 in zip(arr0, arr1):
            np.testing.assert_array_equal(A0, A1)
    assert {fk.SCAN_END, fk.SCAN_HOLD} <= kinds, kinds  # a chunk without and one with a switch
