"""Default poles, pole checks and the state hand-over between observers of different orders."""
import numpy as np
import pytest

from diagnosis import ObserverBank, PolePlacementError
from diagnosis.observers import default_pole_speed, select_poles

from _diag_paper import A1, A2, B, MODELS, POLES


def test_default_poles_follow_the_rule_and_are_stated():
    rho = max(np.abs(np.linalg.eigvals(A)).max() for A in (A1, A2))
    bank = ObserverBank(MODELS, dt=1e-3)
    assert bank.pole_speed == pytest.approx(2 * rho)
    assert "fastest mode eigenvalue" in bank.pole_rule
    for i in range(2):
        for j in range(3):
            F, _ = bank.observer_matrices(i, j)
            got = np.sort(np.linalg.eigvals(F).real)
            np.testing.assert_allclose(got, -2 * rho * np.array([1.5, 1.25, 1.0]), rtol=1e-6)
    assert bank.time_constant == pytest.approx(1 / (2 * rho))
    # capped by the sample rate: at dt = 10 ms, 0.1 pi / dt = 31.4 rad/s
    slow = ObserverBank(MODELS, dt=1e-2)
    assert slow.pole_speed == pytest.approx(0.1 * np.pi / 1e-2)
    assert "Nyquist" in slow.pole_rule
    # pure integrators: only the sample rate gives a time scale
    Z = np.zeros((2, 2))
    w, rule = default_pole_speed([Z], dt=1e-3)
    assert w == pytest.approx(1e-3 * np.pi / 1e-3) and "raised" in rule
    with pytest.raises(PolePlacementError, match="no time scale"):
        ObserverBank({"a": (Z, np.ones((2, 1)), np.eye(2), None)})


@pytest.mark.parametrize("poles", [[-1, 0, -2], [-1, 1, -2], [1j, -1j, -3]])
def test_unstable_or_marginal_poles_refused(poles):
    with pytest.raises(PolePlacementError, match="not strictly stable"):
        ObserverBank(MODELS, poles)


def test_select_poles_keeps_pairs():
    p = [-70 + 1j, -70 - 1j, -60]
    assert sorted(select_poles(p, 2).tolist(), key=lambda z: z.imag) == [-70 - 1j, -70 + 1j]
    assert select_poles([-60, -70 + 1j, -70 - 1j], 1).tolist() == [-70]
    assert select_poles([-1 + 2j, -1 - 2j, -3], 1).tolist() == [-3]


def _two_state_sets():
    # mode "a": x1, x2, x3; mode "b": x1, x2 only (x3 eliminated), y3 unreached there
    A = A1
    Ab, Bb = A1[:2, :2], B[:2]
    Cb = np.eye(3)[:, :2]
    return {"a": (A, B, np.eye(3), None), "b": (Ab, Bb, Cb, None)}


def test_handover_between_orders_and_state_sets():
    bank = ObserverBank(_two_state_sets(), POLES)
    assert bank.order.tolist() == [[3, 3, 3], [2, 2, 0]]
    assert bank.monitored.all() and not bank.reached[1, 2]     # y3 = 0 in "b": order 0
    X = bank.initial_states([1.0, 2.0, 3.0])
    assert X.shape == (6, 3)
    np.testing.assert_array_equal(X[3:], [[1, 2, 0], [1, 2, 0], [0, 0, 0]])
    # from "b": x3 is unknown there, each observer of "a" keeps its own x3
    Xb = X.copy()
    Xb[3:5, :2] += [10.0, 20.0]
    Xa = X.copy()
    Xa[:3, 2] = [7.0, 8.0, 9.0]
    Y = bank.handover(np.where(np.arange(6)[:, None] >= 3, Xb, Xa), "b")
    np.testing.assert_allclose(Y[:3], [[11, 22, 7], [11, 22, 8], [11, 22, 9]])
    # from "a": the observers of "b" take the projection of a's estimate
    Xa = X.copy()
    Xa[:3] += [[1, 1, 1], [2, 2, 2], [3, 3, 3]]
    Y = bank.handover(Xa, "a")
    np.testing.assert_allclose(Y[3:], [[2, 3, 0], [3, 4, 0], [0, 0, 0]])
    np.testing.assert_array_equal(Y[:3], Xa[:3])
    # vectorised over leading axes (the engine's windows)
    W = np.stack([Xa, 2 * Xa])
    np.testing.assert_allclose(bank.handover(W, "a")[1], 2 * Y)


def test_handover_is_a_copy_for_full_order_observers():
    bank = ObserverBank(MODELS, POLES)
    X = np.arange(18.0).reshape(6, 3)
    Y = bank.handover(X, "closed")
    np.testing.assert_array_equal(Y[:3], X[:3])
    np.testing.assert_array_equal(Y[3:], X[:3])
    Y = bank.handover(X, 1)
    np.testing.assert_array_equal(Y[:3], X[3:])


def test_completion_gives_a_dependent_storage_its_constrained_value():
    # drivetrain with a clutch: engaged, J2 is in derivative causality (w2 = w1)
    import bondgraph
    from diagnosis.completion import state_completions

    model = bondgraph.load("models/drivetrain_clutch.yaml")
    models = {m: bondgraph.derive_state_space(model, m, states="coenergy") for m in model.modes}
    comp = state_completions(model, models)
    assert list(comp) == ["engaged"]
    np.testing.assert_allclose(comp["engaged"], [[1, 0], [0, 1], [0, 1]], atol=1e-12)
    bank = ObserverBank(models, dt=1e-4, completions=comp)
    plain = ObserverBank(models, dt=1e-4)
    assert bank.state_names == ["f_La", "f_J1", "f_J2"]
    i_open = bank.mode_names.index("open")
    X = bank.initial_states([1.0, 2.0, 5.0])
    eng = bank.index[bank.mode_names.index("engaged")]
    X[eng] = 0.0
    X[eng, :2] = [3.0, 4.0]                       # engaged: i = 3, w1 = 4
    Y, Y0 = bank.handover(X, "engaged"), plain.handover(X, "engaged")
    for j in range(3):
        o = bank.index[i_open, j]
        Wv = bank.projection(i_open, j)[1]          # union state the observer stands for
        x = Wv @ Y[o, :bank.order[i_open, j]]
        x0 = Wv @ Y0[o, :bank.order[i_open, j]]
        seen = np.abs(Wv).max(axis=1) > 0
        np.testing.assert_allclose(x[seen], np.array([3.0, 4.0, 4.0])[seen])   # w2 = w1
        if seen[2]:
            assert x0[2] == pytest.approx(5.0)        # without: its own estimate
    with pytest.raises(Exception, match="must have shape"):
        ObserverBank(models, dt=1e-4, completions={"engaged": np.eye(2)})


def test_jump_map_shares_momentum_when_the_clutch_engages():
    import bondgraph
    from diagnosis.completion import state_completions, state_jumps

    model = bondgraph.load("models/drivetrain_clutch.yaml")
    models = {m: bondgraph.derive_state_space(model, m, states="coenergy") for m in model.modes}
    jumps = state_jumps(model, models)
    J = jumps[("open", "engaged")]
    # the simulator's rule: w = (J1 w1 + J2 w2) / (J1 + J2), current unchanged
    J1, J2 = (float(model.element_value(e).xreplace(models["open"].parameter_values()))
              for e in ("J1", "J2"))
    np.testing.assert_allclose(J, [[1, 0, 0], [0, J1 / (J1 + J2), J2 / (J1 + J2)]], atol=1e-12)
    bank = ObserverBank(models, dt=1e-4, jumps=jumps, completions=state_completions(model, models))
    X = bank.initial_states([1.0, 300.0, 100.0])
    Y = bank.handover(X, "open")
    ie = bank.mode_names.index("engaged")
    for j in range(3):
        o = bank.index[ie, j]
        V = bank.projection(ie, j)[1]
        x = V @ Y[o, :bank.order[ie, j]]
        w = (J1 * 300.0 + J2 * 100.0) / (J1 + J2)
        np.testing.assert_allclose(x, [1.0, w, w])           # engaged: w2 = w1 = w
    with pytest.raises(Exception, match="must have shape"):
        ObserverBank(models, dt=1e-4, jumps={("open", "engaged"): np.eye(3)})
