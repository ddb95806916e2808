"""Hybrid simulation of the paper's system, checked against independent references."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

import bondgraph as bg
from bondgraph import SimulationError, StateSpaceModel
from bondgraph.simulation import Simulator

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"

# Table 3 of the paper.
Ua, Ra, La, J, f, k, g, S, Cy, R, rho = 48, 4, 55e-3, 43e-6, 26e-5, 0.002, 9.8, 1, 1.59e-6, 9.8e3, 1e3
r, Rh = Cy * rho * g, R / (rho * g)


def paper_matrices(mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (12)-(13) (open, mode 2) and (19)-(20) (closed, mode 1), by hand."""
    A = np.array([[-Ra / La, -k / La, 0], [k / J, -f / J, -r / J], [0, r / S, -1 / (Rh * S)]])
    if mode == "closed":
        A[2, 2] = 0.0
    return A, np.array([[1 / La], [0.0], [0.0]])


def paper_derive(model, mode, states="coenergy"):
    """A hand-built derive: the paper's matrices as a StateSpaceModel."""
    assert states == "coenergy"
    A, B = paper_matrices(mode)
    return StateSpaceModel(A=sympy.Matrix(A), B=sympy.Matrix(B), C=sympy.eye(3),
                           D=sympy.zeros(3, 1), states=["f_La", "f_J", "e_tank"], inputs=["U"],
                           outputs=["i", "omega", "l"], mode=mode, state_kind="coenergy",
                           state_elements=["La", "J", "tank"], input_values={"U": 48.0},
                           model_name="paper-by-hand")


def reference_run(t_end=10.0, x0=(0.0, 0.0, 0.0), u=Ua):
    """Independent hybrid run: solve_ivp with terminal event functions, fine tolerances."""
    t, x, mode, events = 0.0, np.array(x0, float), "closed", []
    pieces = []
    while t < t_end:
        A, B = paper_matrices(mode)
        if mode == "closed":
            ev = lambda t, x: x[2] - 1.5  # noqa: E731
            ev.direction = 1
        else:
            ev = lambda t, x: x[2] - 0.8  # noqa: E731
            ev.direction = -1
        ev.terminal = True
        sol = solve_ivp(lambda t, x: A @ x + B[:, 0] * u, (t, t_end), x, events=ev,
                        method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True,
                        max_step=0.01)  # short steps: accurate dense output
        pieces.append((t, sol.t[-1], sol.sol))
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            new = "open" if mode == "closed" else "closed"
            events.append((t, mode, new))
            mode = new
    return events, pieces


@pytest.fixture(scope="module")
def paper():
    return bg.load(PAPER)


@pytest.fixture(scope="module")
def run10(paper):
    return bg.simulate(paper, 10.0, 1e-3)


def test_paper_level_stays_in_band_once_reached(run10):
    l = run10.column("l")
    t_first = run10.events[0][0]  # the level first reaches 1.5 here (located switch)
    assert 3.0 < t_first < 4.0 and l[run10.t < t_first].max() < 1.5
    after = l[run10.t >= t_first]
    assert after.min() >= 0.8 - 1e-9 and after.max() <= 1.5 + 1e-9
    # and it really goes down to 0.8 and back up: the band is used, not a corner of it
    assert after.min() < 0.8005 and after.max() > 1.4995


def test_paper_modes_alternate_like_figure_12(run10):
    ev = run10.events
    assert [(a, b) for _, a, b in ev] == [("closed", "open"), ("open", "closed")] * 2
    times = [te for te, _, _ in ev]
    assert np.all(np.diff(times) > 0.5)
    # the sampled mode agrees with the events
    for te, a, b in ev:
        kk = int(math.floor(te / run10.dt))
        assert run10.mode[kk] == a and run10.mode[kk + 1] == b
    assert run10.mode[0] == "closed" and run10.mode[-1] == "closed"
    # the level at an event equals the guard threshold (located, not "first sample after")
    for te, a, _ in ev:
        kk = int(math.floor(te / run10.dt))
        assert run10.column("l")[kk] < 1.5 if a == "closed" else run10.column("l")[kk] > 0.8


def test_event_times_agree_with_solve_ivp_events(run10):
    ref, _ = reference_run()
    assert [(a, b) for _, a, b in ref] == [(a, b) for _, a, b in run10.events]
    got = np.array([te for te, _, _ in run10.events])
    want = np.array([te for te, _, _ in ref])
    assert np.max(np.abs(got - want)) < 1e-6


def test_samples_agree_with_solve_ivp(run10):
    _, pieces = reference_run()
    for ta, tb, sol in pieces:
        sel = (run10.t > ta + 1e-9) & (run10.t < tb - 1e-9)
        np.testing.assert_allclose(run10.x[sel], sol(run10.t[sel]).T, rtol=1e-7, atol=1e-8)


def test_mode_equilibria_agree_with_state_space(paper):
    # A run pinned to one mode (no automaton) settles at -A^-1 B u of that mode.
    import dataclasses
    still = dataclasses.replace(paper, automaton=None)
    for mode in ("closed", "open"):
        tr = bg.simulate(still, 60.0, 1e-2, mode0=mode)
        assert set(tr.mode) == {mode}
        A, B = paper_matrices(mode)
        x_eq = -np.linalg.solve(A, B[:, 0] * Ua)
        np.testing.assert_allclose(tr.x[-1], x_eq, rtol=1e-9, atol=1e-9)
        ss = bg.derive_state_space(paper, mode, states="coenergy")
        An, Bn, _, _ = ss.to_numpy()
        np.testing.assert_allclose(x_eq, -np.linalg.solve(An, Bn @ ss.u0), rtol=1e-12, atol=1e-12)
    # hand values: closed mode, i = U/Ra, omega = 0, k i = r l
    closed = -np.linalg.solve(*[m for m in paper_matrices("closed")][:1], paper_matrices("closed")[1][:, 0] * Ua)
    np.testing.assert_allclose(closed, [Ua / Ra, 0.0, k * Ua / Ra / r], atol=1e-9)


def test_hand_built_derive_gives_the_same_run(paper, run10):
    by_hand = bg.simulate(paper, 10.0, 1e-3, derive=paper_derive)
    np.testing.assert_allclose(by_hand.x, run10.x, rtol=1e-9, atol=1e-12)
    assert [e[1:] for e in by_hand.events] == [e[1:] for e in run10.events]
    np.testing.assert_allclose([e[0] for e in by_hand.events], [e[0] for e in run10.events],
                               atol=1e-9)


def test_energy_states_give_the_same_physics(paper, run10):
    tr = bg.simulate(paper, 10.0, 1e-3, states="energy")
    assert tr.state_names == ["p_La", "p_J", "q_tank"]
    np.testing.assert_allclose(tr.x, run10.x * [La, J, S], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(tr.y, run10.y, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose([e[0] for e in tr.events], [e[0] for e in run10.events], atol=1e-9)


def test_trajectory_shapes_and_names(run10):
    n = 10001
    assert run10.t.shape == (n,) and run10.x.shape == (n, 3) and run10.y.shape == (n, 3)
    assert run10.u.shape == (n, 1) and np.all(run10.u == 48.0)
    assert run10.state_names == ["f_La", "f_J", "e_tank"]
    assert run10.output_names == ["i", "omega", "l"] and run10.input_names == ["U"]
    np.testing.assert_allclose(run10.t, np.arange(n) * 1e-3)
    np.testing.assert_array_equal(run10.y, run10.y_measured)
    assert run10.model_name == "dc_motor_pump_tank"


def test_guard_already_true_switches_at_once(paper):
    tr = bg.simulate(paper, 0.5, 1e-3, x0={"e_tank": 2.0})
    assert tr.events[0] == (0.0, "closed", "open")
    assert tr.mode[0] == "open"


def test_zeno_is_reported_not_hung(paper):
    text = PAPER.read_text().replace('"l <= 0.8"', '"l < 1.5"')
    model = bg.loads(text)
    with pytest.raises(SimulationError, match="Zeno"):
        bg.simulate(model, 10.0, 1e-3)


def test_guards_that_hold_together_are_zeno(paper):
    text = PAPER.read_text().replace('"l <= 0.8"', '"l >= 0"').replace('"l >= 1.5"', '"l >= 0"')
    with pytest.raises(SimulationError, match="Zeno"):
        bg.simulate(bg.loads(text), 1.0, 1e-3)


def test_compound_guard_located_on_the_relation_that_flips(paper):
    # "l >= 1.5 and i < 20": i stays below 20, so the switch is where l crosses 1.5
    text = PAPER.read_text().replace('"l >= 1.5"', '"l >= 1.5 and i < 20"')
    tr = bg.simulate(bg.loads(text), 10.0, 1e-3)
    ref, _ = reference_run()
    assert abs(tr.events[0][0] - ref[0][0]) < 1e-6


def test_array_and_function_inputs_zero_order_hold(paper):
    t_end, dt = 10.0, 1e-3
    n = int(round(t_end / dt)) + 1
    base = bg.simulate(paper, t_end, dt)
    arr = bg.simulate(paper, t_end, dt, inputs={"U": np.full(n, 48.0)})
    np.testing.assert_allclose(arr.x, base.x, rtol=1e-12, atol=1e-12)
    # a step down at 5 s, given as a scalar-only function: the motor slows, the level drops
    step = bg.simulate(paper, t_end, dt, inputs={"U": lambda t: 48.0 if t < 5.0 else 0.0})
    np.testing.assert_allclose(step.x[:5000], base.x[:5000], rtol=1e-9, atol=1e-12)
    assert np.all(step.u[5000:] == 0.0)
    assert abs(step.column("i")[-1]) < 0.5
    # the step is a break point of the input: compare with solve_ivp after 5 s
    k5 = 5000
    A, B = paper_matrices(step.mode[k5])
    sol = solve_ivp(lambda t, x: A @ x, (5.0, 5.2), step.x[k5], rtol=1e-12, atol=1e-12,
                    t_eval=step.t[k5:k5 + 201], method="DOP853")
    if not any(5.0 < te < 5.2 for te, _, _ in step.events):
        np.testing.assert_allclose(step.x[k5:k5 + 201], sol.y.T, rtol=1e-8, atol=1e-10)


def test_bad_arguments_are_clear_errors(paper):
    with pytest.raises(SimulationError, match="dt"):
        bg.simulate(paper, 1.0, 0.0)
    with pytest.raises(SimulationError, match="t_end"):
        bg.simulate(paper, -1.0, 1e-3)
    with pytest.raises(SimulationError, match="unknown input"):
        bg.simulate(paper, 1.0, 1e-3, inputs={"V": 3.0})
    with pytest.raises(SimulationError, match="samples"):
        bg.simulate(paper, 1.0, 1e-3, inputs={"U": [1.0, 2.0]})
    with pytest.raises(SimulationError, match="x0"):
        bg.simulate(paper, 1.0, 1e-3, x0=[1.0, 2.0])
    with pytest.raises(SimulationError, match="unknown state"):
        bg.simulate(paper, 1.0, 1e-3, x0={"l": 1.0})
    with pytest.raises(SimulationError, match="mode"):
        bg.simulate(paper, 1.0, 1e-3, mode0="ajar")


def test_simulator_reuse_gives_identical_runs(paper):
    sim = Simulator(paper, 1e-3)
    a, b = sim.run(5.0), sim.run(5.0)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.events == b.events


def test_off_grid_dt_ratio_and_long_step(paper):
    # a coarse step (0.05 s, events strictly between samples) still locates the events
    tr = bg.simulate(paper, 10.0, 0.05)
    ref, _ = reference_run()
    np.testing.assert_allclose([e[0] for e in tr.events], [e[0] for e in ref], atol=1e-6)


def test_varying_input_matches_scipy_dlsim(paper):
    # a random input held on the grid (ZOH): hybond's modal recursion against
    # scipy.signal's own ZOH discretisation and simulation of the closed mode
    from scipy.signal import cont2discrete, dlsim
    dt, n = 1e-3, 1001
    u = 48.0 + np.random.default_rng(3).normal(0.0, 5.0, n)
    tr = bg.simulate(paper, 1.0, dt, inputs={"U": u})
    assert tr.events == []
    A, B = paper_matrices("closed")
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, np.eye(3), np.zeros((3, 1))), dt, method="zoh")
    _, _, xs = dlsim((Ad, Bd, Cd, Dd, dt), u[:, None], x0=np.zeros(3))
    np.testing.assert_allclose(tr.x, xs, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(tr.u[:, 0], u)


def test_modal_recursion_equals_the_plain_loop(paper):
    sim = Simulator(paper, 1e-3)
    u = 48.0 + np.sin(np.arange(5001) * 1e-2) * 10
    fast = sim.run(5.0, inputs={"U": u})
    for s in sim._systems.values():
        s._modal = None  # force the per-step loop
    slow = sim.run(5.0, inputs={"U": u})
    np.testing.assert_allclose(fast.x, slow.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose([e[0] for e in fast.events], [e[0] for e in slow.events], atol=1e-10)


@pytest.mark.parametrize("guard", ["l*l >= 2.25", "not (l < 1.5)", "l >= 1.5 or omega > 1000",
                                   "1.5 <= l", "2*l - 3 >= 0"])
def test_equivalent_guards_switch_at_the_same_instant(paper, run10, guard):
    # non-affine (lambdified), negated, compound and rearranged spellings of "l >= 1.5"
    model = bg.loads(PAPER.read_text().replace('"l >= 1.5"', f'"{guard}"'))
    tr = bg.simulate(model, 10.0, 1e-3)
    assert [e[1:] for e in tr.events] == [e[1:] for e in run10.events]
    np.testing.assert_allclose([e[0] for e in tr.events], [e[0] for e in run10.events], atol=1e-9)


def test_zeno_limits_are_configurable(paper):
    # the paper's switches (3.42, 4.51, 7.11, 8.19 s) are legitimate with the defaults...
    assert len(bg.simulate(paper, 10.0, 1e-3).events) == 4
    # ... but 3 switches within 4 s are "Zeno" for a stricter setting
    with pytest.raises(SimulationError, match="3 switches between t = 3.42"):
        bg.simulate(paper, 10.0, 1e-3, zeno_count=3, zeno_window=4.0)
    assert len(bg.simulate(paper, 10.0, 1e-3, zeno_count=3, zeno_window=3.0).events) == 4
    with pytest.raises(SimulationError, match="max_events = 2"):
        bg.simulate(paper, 10.0, 1e-3, max_events=2)


def test_parameter_overrides_reach_the_dynamics_and_derived_parameters(paper):
    import dataclasses
    still = dataclasses.replace(paper, automaton=None)
    tr = bg.simulate(still, 60.0, 1e-2, parameters={"Ra": 8.0})
    np.testing.assert_allclose(tr.x[-1], [Ua / 8.0, 0.0, k * Ua / 8.0 / r], rtol=1e-8, atol=1e-9)
    # R is a base parameter of Rh = R/(rho g): doubling R doubles Rh in the open mode
    tr = bg.simulate(still, 60.0, 1e-2, mode0="open", parameters={"R": 2 * R})
    A, B = paper_matrices("open")
    A[2, 2] = -1.0 / (2 * Rh * S)
    np.testing.assert_allclose(tr.x[-1], -np.linalg.solve(A, B[:, 0] * Ua), rtol=1e-8)


def test_guard_true_only_between_two_samples_is_found(paper):
    # omega peaks at 72.80 near t = 0.40 s; with dt = 0.15 s no sample sees it above
    # W, halfway between the best sample and the peak: the switch must still happen
    # at the first crossing, as solve_ivp's event function finds it.
    import dataclasses
    coarse = bg.simulate(dataclasses.replace(paper, automaton=None), 1.0, 0.15)
    best = coarse.column("omega").max()
    A, B = paper_matrices("closed")
    fine = solve_ivp(lambda t, x: A @ x + B[:, 0] * Ua, (0, 1.0), np.zeros(3), method="DOP853",
                     rtol=1e-12, atol=1e-12, dense_output=True, max_step=1e-3)
    tt = np.linspace(0.3, 0.5, 20001)
    peak = fine.sol(tt)[1].max()
    assert peak - best > 0.05
    W = best + 0.5 * (peak - best)
    ev = lambda t, x: x[1] - W  # noqa: E731
    ev.terminal, ev.direction = True, 1
    ref = solve_ivp(lambda t, x: A @ x + B[:, 0] * Ua, (0, 1.0), np.zeros(3), method="DOP853",
                    rtol=1e-12, atol=1e-12, events=ev, max_step=1e-3).t_events[0][0]
    text = PAPER.read_text().replace('"l >= 1.5"', f'"omega >= {float(W):.12f}"')
    model = bg.loads(text.replace('"l <= 0.8"', '"omega <= 10"'))
    tr = bg.simulate(model, 1.0, 0.15)
    assert tr.events and tr.events[0][1:] == ("closed", "open")
    assert abs(tr.events[0][0] - ref) < 1e-7
