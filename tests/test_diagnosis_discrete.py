"""Discrete-time observers (ObserverBank(time="discrete")), dwell-aware default poles and the
residual noise model of scheme "auto", against independent references (python-control's c2d,
place and dlqe, Monte Carlo), on several small plants."""
import numpy as np
import pytest

import control
from diagnosis import ObserverBank
from diagnosis.bank import BankError, shortest_dwell
from diagnosis.observers import default_pole_speed, select_poles
from diagnosis.schemes import residual_noise

from _diag_plants import PLANTS
from _diag_plants import plant_matrices as _mats
from _diag_plants import step_inputs as _steps

PLANT_NAMES = sorted(PLANTS)


def _zoh_run(models, modes, dt, u, x0):
    """Exact samples of the switched plant for inputs constant between samples, switching at
    sample instants (mode ``modes[k]`` over [t_k, t_k+1)), by python-control's c2d."""
    sysd = {m: control.c2d(control.ss(*_mats(models, m)), dt, "zoh") for m in set(modes)}
    x = np.array(x0, float)
    Y = []
    for k, m in enumerate(modes):
        s = sysd[m]
        Y.append(s.C @ x + s.D @ u[k])
        x = s.A @ x + s.B @ u[k]
    return np.array(Y)


@pytest.mark.parametrize("plant", PLANT_NAMES)
def test_discrete_residuals_vanish_at_input_steps(plant):
    # a fault-free, noise-free record whose inputs step every 40 samples:
    # the discrete observers (every scheme) have residuals at rounding level,
    # the continuous ones (reading a ramp between two samples) do not
    models, dt = PLANTS[plant]
    mode = sorted(models)[0]
    A, B, C, D = _mats(models, mode)
    N = 240
    u = _steps(N, B.shape[1], seed=3)
    x0 = np.random.default_rng(4).normal(size=A.shape[0])
    y = _zoh_run(models, [mode] * N, dt, u, x0)
    t = np.arange(N) * dt
    scale = np.abs(y).max()
    for scheme in ("dos", "gos"):
        bank = ObserverBank(models, dt=dt, time="discrete", scheme=scheme)
        i = bank.mode_names.index(mode)
        xu = bank._select[i].T @ x0
        r = bank.residuals(t, u, y, x0=xu)[:, i]
        assert np.nanmax(np.abs(r)) < 1e-10 * scale, scheme
    cont = ObserverBank(models, dt=dt, scheme="dos")
    r = cont.residuals(t, u, y, x0=cont._select[cont.mode_names.index(mode)].T @ x0)
    assert np.nanmax(np.abs(r[:, cont.mode_names.index(mode)])) > 1e-6 * scale


@pytest.mark.parametrize("plant", ["paper", "starter"])
def test_discrete_gain_is_place_on_the_zoh_model(plant):
    # reference: control.c2d + control.place with the poles mapped z = exp(p dt)
    models, dt = PLANTS[plant]
    poles = [-300.0, -350.0, -400.0]
    bank = ObserverBank(models, poles, dt=dt, time="discrete")
    cont = ObserverBank(models, poles, dt=dt)
    for mode in bank.mode_names:
        A, B, C, D = _mats(models, mode)
        n = A.shape[0]
        sysd = control.c2d(control.ss(A, B, C, D), dt, "zoh")
        for j in range(C.shape[0]):
            ob = bank.observer(mode, j)
            if ob.order < n:
                continue
            z = np.exp(select_poles(poles, n).real * dt)
            L = np.asarray(control.place(sysd.A.T, sysd.C[[j]].T, z)).T[:, 0]
            np.testing.assert_allclose(bank.gain(mode, j), L, rtol=1e-6,
                                       atol=1e-9 * np.abs(L).max())
            np.testing.assert_allclose(np.sort(ob.poles_z.real), np.sort(z), rtol=1e-9)
            F, G = bank.observer_matrices(mode, j)
            np.testing.assert_allclose(F, sysd.A - np.outer(L, C[j]), atol=1e-9)
            np.testing.assert_allclose(G[:, :B.shape[1]], sysd.B - np.outer(L, D[j]),
                                       atol=1e-9 * max(1.0, np.abs(G).max()))
    assert bank.time_constant == pytest.approx(cont.time_constant, rel=1e-9)
    assert bank.hold == "zoh" and bank.time == "discrete"


@pytest.mark.parametrize("plant", ["paper", "starter"])
def test_discrete_tracker_is_dlqe_with_van_loan_noise(plant):
    models, dt = PLANTS[plant]
    mode = sorted(models)[0]
    A, B, C, D = _mats(models, mode)
    n, m = A.shape[0], C.shape[0]
    sig, q = np.linspace(0.01, 0.05, m), 3.0
    bank = ObserverBank(models, dt=dt, time="discrete", noise=sig, process_noise=q)
    Ad = control.c2d(control.ss(A, B, C, D), dt, "zoh").A
    # process noise covariance over one sample, int_0^dt e^{As} Q e^{A's} ds, in
    # the eigenbasis of A (closed form, independent of Van Loan's construction)
    lam, V = np.linalg.eig(A)
    Vi = np.linalg.inv(V)
    M = Vi @ (q ** 2 * np.eye(n)) @ Vi.conj().T
    ls = lam[:, None] + lam.conj()[None, :]
    Qd = (V @ (M * np.expm1(ls * dt) / ls) @ V.conj().T).real
    L = np.asarray(control.dlqe(Ad, np.eye(n), C, Qd, np.diag(np.square(sig)))[0])
    ob = bank.tracker(mode)
    assert ob.algorithm == "kalman" and ob.order == n
    np.testing.assert_allclose(ob.L, L, rtol=1e-5, atol=1e-9 * np.abs(L).max())


@pytest.mark.parametrize("plant", ["tanks", "starter"])
def test_discrete_handover_is_exact_at_a_sampled_switch(plant):
    # switch at a sample instant: mode a's prediction X_a[k] handed over to
    # mode b (reduced observers of other orders in the closed tanks, C and D
    # per mode in the starter) continues with residuals at rounding level
    models, dt = PLANTS[plant]
    names = sorted(models)
    a, b = names[0], names[1]
    N, ks = 200, 120
    modes = [a] * ks + [b] * (N - ks)
    A, B, C, D = _mats(models, a)
    u = _steps(N, B.shape[1], seed=5, every=30)
    x0 = np.random.default_rng(6).normal(size=A.shape[0])
    y = _zoh_run(models, modes, dt, u, x0)
    bank = ObserverBank(models, dt=dt, time="discrete", scheme="dos")
    ia, ib = bank.mode_names.index(a), bank.mode_names.index(b)
    t, dtt, w, _ = bank.prepare(np.arange(N) * dt, u, y)
    blocks = bank.blocks(dtt)
    r1, x_last = blocks.run(bank.initial_states(bank._select[ia].T @ x0), w[:ks])
    X = bank.handover(blocks.step(x_last, w[ks - 1], w[ks]), a)
    r2, _ = blocks.run(X, w[ks:])
    scale = np.abs(y).max()
    assert np.abs(bank.to_grid(r1)[:, ia]).max() < 1e-10 * scale
    assert np.nanmax(np.abs(bank.to_grid(r2)[:, ib])) < 1e-9 * scale


def test_discrete_bank_refuses_what_it_cannot_do():
    models, dt = PLANTS["paper"]
    with pytest.raises(BankError, match="dt="):
        ObserverBank(models, time="discrete")
    with pytest.raises(BankError, match="zero-order hold"):
        ObserverBank(models, dt=dt, time="discrete", hold="foh")
    with pytest.raises(BankError, match="time must be"):
        ObserverBank(models, dt=dt, time="sampled")
    bank = ObserverBank(models, dt=dt, time="discrete")
    with pytest.raises(BankError, match="designed in discrete time"):
        bank.blocks(2 * dt)


@pytest.mark.parametrize("plant", ["paper", "tanks", "starter"])
def test_default_poles_respect_the_shortest_dwell(plant):
    models, dt = PLANTS[plant]
    As = [np.asarray(m[0], float) for m in models.values()]
    w_free, _ = default_pole_speed(As, dt)
    tau_free = 1.0 / w_free
    # a dwell shorter than 20 free observer time constants makes them faster ...
    dwell = 10 * tau_free
    bank = ObserverBank(models, dt=dt, time="discrete", min_dwell=dwell)
    if bank.pole_speed < 0.1 * np.pi / dt * (1 - 1e-12):
        assert bank.time_constant == pytest.approx(0.05 * dwell, rel=1e-6)
        assert "shortest dwell" in bank.pole_rule
    # ... a long one changes nothing
    slow = ObserverBank(models, dt=dt, min_dwell=1e3 * tau_free)
    assert slow.pole_speed == pytest.approx(w_free)
    # a dwell the sampling cannot follow: capped at the Nyquist fraction, said so
    w, rule = default_pole_speed(As, dt, min_dwell=2 * dt)
    assert w == pytest.approx(0.1 * np.pi / dt) and "too slow" in rule
    with pytest.raises(Exception, match="min_dwell"):
        default_pole_speed(As, dt, min_dwell=0.0)


def test_shortest_dwell_of_a_record():
    t = np.arange(10) * 0.5
    assert shortest_dwell(t, list("aaabbaaaab")) == pytest.approx(1.0)    # the 'bb' stay
    assert shortest_dwell(t, list("aaaaaaaaaa")) is None
    assert shortest_dwell(t, [0, 0, 0, 0, 1, 1, 1, 1, 1, 1]) == pytest.approx(2.5)


@pytest.mark.parametrize("plant,time", [("paper", "discrete"), ("starter", "continuous"),
                                        ("tanks", "discrete")])
def test_residual_noise_matches_monte_carlo(plant, time):
    models, dt = PLANTS[plant]
    mode = sorted(models)[0]
    A, B, C, D = _mats(models, mode)
    sigma = np.linspace(0.5, 1.5, C.shape[0]) * 0.01
    bank = ObserverBank(models, dt=dt, time=time, scheme="gos", noise=sigma)
    i = bank.mode_names.index(mode)
    N = 6000
    rng = np.random.default_rng(7)
    y = rng.normal(size=(N, C.shape[0])) * sigma         # the plant at rest, noise only
    r = bank.residuals(np.arange(N) * dt, np.zeros(B.shape[1]), y)[1000:, i]
    for j in range(C.shape[0]):
        want = residual_noise(bank.observer(mode, j), sigma, B.shape[1], dt, bank.hold)
        assert np.std(r[:, j]) == pytest.approx(want, rel=0.08)


@pytest.mark.parametrize("plant", ["paper", "starter"])
def test_discrete_handover_applies_the_jump_map(plant):
    # a switch a -> b at a sample that re-initialises the state x_b = J x_a
    # (a clutch engaging): the hand-over applies J, and b's discrete
    # observers continue with residuals at rounding level
    models, dt = PLANTS[plant]
    a, b = sorted(models)[:2]
    A, B, C, D = _mats(models, a)
    n = A.shape[0]
    J = np.eye(n) + 0.3 * np.random.default_rng(8).normal(size=(n, n))
    N, ks = 160, 90
    u = _steps(N, B.shape[1], seed=9, every=25)
    x0 = np.random.default_rng(10).normal(size=n)
    ya = _zoh_run(models, [a] * ks, dt, u[:ks], x0)
    sa = control.c2d(control.ss(*_mats(models, a)), dt, "zoh")
    x = x0.copy()
    for k in range(ks):
        x = sa.A @ x + sa.B @ u[k]
    yb = _zoh_run(models, [b] * (N - ks), dt, u[ks:], J @ x)
    y = np.vstack([ya, yb])
    bank = ObserverBank(models, dt=dt, time="discrete", jumps={(a, b): J})
    ia, ib = bank.mode_names.index(a), bank.mode_names.index(b)
    _, _, w, _ = bank.prepare(np.arange(N) * dt, u, y)
    blocks = bank.blocks(dt)
    _, x_last = blocks.run(bank.initial_states(x0), w[:ks])
    X = bank.handover(blocks.step(x_last, w[ks - 1], w[ks]), a)
    r2, _ = blocks.run(X, w[ks:])
    assert np.abs(bank.to_grid(r2)[:, ib]).max() < 1e-9 * np.abs(y).max()


@pytest.mark.parametrize("plant", ["paper", "tanks"])
def test_discrete_bank_kernel_equals_numpy_paths(plant):
    # the compiled free-running kernel, the modal numpy path and the plain
    # recursion agree on a discrete bank (Gb = 0)
    from bondgraph import compiled

    models, dt = PLANTS[plant]
    bank = ObserverBank(models, dt=dt, time="discrete", scheme="gos")
    rng = np.random.default_rng(11)
    N = 500
    u = _steps(N, bank.n_inputs, seed=12)
    y = rng.normal(size=(N, bank.n_outputs))
    t = np.arange(N) * dt
    r_k = bank.residuals(t, u, y)
    with compiled.use_kernels(False):
        r_m = bank.residuals(t, u, y)
    _, _, w, _ = bank.prepare(t, u, y)
    r_d, _ = bank.blocks(dt).run_direct(bank.initial_states(), w)
    scale = np.nanmax(np.abs(r_m))
    np.testing.assert_allclose(r_k, r_m, atol=1e-9 * scale)
    np.testing.assert_allclose(bank.to_grid(r_d), r_m, atol=1e-9 * scale)
