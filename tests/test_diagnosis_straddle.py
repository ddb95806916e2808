"""A switch between two samples (diagnosis.straddle, switch_test's refinement) and guards read on
the active mode's predictions (diagnosis.guards), on several small switched plants.

References: the exact sampled response of each plant (python-control's c2d over the two parts of
the straddled interval), and, for the guard, the first sample where the measured output holds it.
"""
import numpy as np
import pytest
import sympy

import control
from bondgraph.model import Automaton, Guard, Transition, symbol
from diagnosis import ObserverBank
from diagnosis.guards import predicted_outputs, prediction_slots
from diagnosis.offline import run_rewind
from diagnosis.straddle import StraddleMaps

from _diag_plants import PLANTS
from _diag_plants import plant_matrices as _mats
from _diag_plants import step_inputs as _steps

SWITCHED = sorted(p for p, (models, _) in PLANTS.items() if len(models) > 1)


def _c2d(models, mode, h):
    return control.c2d(control.ss(*_mats(models, mode)), h, "zoh")


def _straddled(models, a, b, dt, u, x0, ks, delta):
    """Exact samples (inputs constant between samples) of a switch a -> b at t[ks] - delta."""
    N = u.shape[0]
    da, db = _c2d(models, a, dt), _c2d(models, b, dt)
    x = np.array(x0, float)
    Y = []
    for k in range(N):
        s = da if k < ks else db
        Y.append(s.C @ x + s.D @ u[k])
        if k + 1 == ks:
            p1, p2 = _c2d(models, a, dt - delta), _c2d(models, b, delta)
            x = p2.A @ (p1.A @ x + p1.B @ u[k]) + p2.B @ u[k]
        else:
            x = s.A @ x + s.B @ u[k]
    return np.array(Y)


@pytest.mark.parametrize("plant", SWITCHED)
def test_restart_inside_the_straddled_interval_is_exact(plant):
    # a switch 0.3 dt after a sample: the restart at the sample (a's prediction
    # handed over) leaves a transient; propagated back by delta in a and
    # forward in b it continues at rounding level (C and D per mode in the
    # starter, reduced observers of other orders in the tanks)
    models, dt = PLANTS[plant]
    names = sorted(models)
    a, b = names[0], names[1]
    N, ks, delta = 160, 100, 0.7 * dt
    A, B, _, _ = _mats(models, a)
    u = _steps(N, B.shape[1], seed=3, every=30)
    x0 = np.random.default_rng(4).normal(size=A.shape[0])
    y = _straddled(models, a, b, dt, u, x0, ks, delta)
    bank = ObserverBank(models, dt=dt, time="discrete", scheme="dos")
    ia, ib = bank.mode_names.index(a), bank.mode_names.index(b)
    t, dtt, w, _ = bank.prepare(np.arange(N) * dt, u, y)
    blocks = bank.blocks(dtt)
    _, x_last = blocks.run(bank.initial_states(bank._select[ia].T @ x0), w[:ks])
    Xs = blocks.step(x_last, w[ks - 1], w[ks])                    # a's prediction at ks
    plain = bank.handover(Xs, a)
    corr = StraddleMaps(bank, dtt).corrections(ia, ib, Xs, u[ks - 1], [delta])[0]
    r_plain = bank.to_grid(blocks.run(plain, w[ks:])[0])[:, ib]
    r_mixed = bank.to_grid(blocks.run(plain + corr, w[ks:])[0])[:, ib]
    scale = np.abs(y).max()
    assert np.nanmax(np.abs(r_mixed)) < 1e-8 * scale
    assert np.nanmax(np.abs(r_plain)) > 1e-5 * scale
    # at delta = 0 there is nothing to correct
    zero = StraddleMaps(bank, dtt).corrections(ia, ib, Xs, u[ks - 1], [0.0])[0]
    assert np.abs(zero).max() == 0.0


@pytest.mark.parametrize("plant", ["starter", "paper"])
def test_rewind_dates_a_switch_between_samples(plant):
    # noise-free record, switch 0.8 dt before a sample: the rewind finds it,
    # dates it inside the interval within the grid's resolution, latches
    # nothing; the reference path (observers rerun) agrees
    models, dt = PLANTS[plant]
    names = sorted(models)
    a, b = names[0], names[1]
    N, ks, delta = 700, 420, 0.8 * dt
    A, B, _, _ = _mats(models, a)
    u = _steps(N, B.shape[1], seed=8, every=70)
    x0 = np.random.default_rng(9).normal(size=A.shape[0])
    y = _straddled(models, a, b, dt, u, x0, ks, delta)
    t = np.arange(N) * dt
    bank = ObserverBank(models, dt=dt, time="discrete", scheme="dos")
    T = 1e-3 * np.ptp(y, axis=0) + 1e-9
    res = bank.run(t, u, y, thresholds=T, method="rewind", mode0=a,
                   x0=bank._select[bank.mode_names.index(a)].T @ x0)
    t_star = t[ks] - delta
    assert [(s.source, s.target) for s in res.switches] == [(a, b)]
    assert abs(res.switches[0].onset - t_star) <= dt / 8
    assert res.isolated == []
    ref = run_rewind(bank, *bank.prepare(t, u, y), bank._thresholds(T), mode0=a,
                     x0=bank._select[bank.mode_names.index(a)].T @ x0, reference=True)
    assert [(s.source, s.target) for s in ref.switches] == [(a, b)]
    assert abs(ref.switches[0].onset - res.switches[0].onset) < 1e-9


def test_guards_read_the_active_modes_predictions():
    models, dt = PLANTS["starter"]
    dos = ObserverBank(models, dt=dt, time="discrete", scheme="dos")
    gos = ObserverBank(models, dt=dt, time="discrete", scheme="gos")
    sd = prediction_slots(dos.reads, dos.monitored, dos.order)
    sg = prediction_slots(gos.reads, gos.monitored, gos.order)
    # DOS: residual j is y_j's innovation (but where the observer has no
    # dynamics: the run mode's terminal voltage reads the input only)
    assert np.array_equal(sd, dos.order > 0) and sd.sum() == 11
    assert not sg.any()                     # GOS: no residual is one output's innovation
    rng = np.random.default_rng(0)
    Y = rng.normal(size=(5, 4))
    R = rng.normal(size=(5, 3, 4))
    R[2, 1, 3] = np.nan
    P = predicted_outputs(Y, R, sd, 1)
    want = Y - R[:, 1]
    want[2, 3] = Y[2, 3]                    # no residual: the measurement
    assert np.allclose(P, want)
    assert predicted_outputs(Y, R, sd, None) is Y
    assert np.array_equal(predicted_outputs(Y, R, sg, 1), Y)


def _guarded(models, a, b, j, level, dt, u, x0):
    """Exact samples of a switch a -> b when output j of mode a reaches ``level`` (rising),
    the instant found by bisection inside the sample interval."""
    N = u.shape[0]
    A, B, C, D = _mats(models, a)
    da, db = _c2d(models, a, dt), _c2d(models, b, dt)
    x = np.array(x0, float)
    Y, mode, t_star = [], a, None
    for k in range(N):
        s = da if mode == a else db
        Y.append(s.C @ x + s.D @ u[k])
        nxt = s.A @ x + s.B @ u[k]
        yj = C[j] @ nxt + D[j] @ u[min(k + 1, N - 1)]
        if mode == a and yj >= level:
            lo, hi = 0.0, dt
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                p = _c2d(models, a, mid)
                if C[j] @ (p.A @ x + p.B @ u[k]) + D[j] @ u[k] >= level:
                    hi = mid
                else:
                    lo = mid
            p1, p2 = _c2d(models, a, hi), _c2d(models, b, dt - hi)
            nxt = p2.A @ (p1.A @ x + p1.B @ u[k]) + p2.B @ u[k]
            t_star, mode = k * dt + hi, b
        x = nxt
    return np.array(Y), t_star


def _weak_level():
    """A tank filling, its outlet opening at the guard: the level's slope changes by 5 %."""
    B, C = np.array([[1.0]]), np.array([[1.0]])
    return {"closed": (np.array([[0.0]]), B, C, None), "open": (np.array([[-0.002]]), B, C, None)}


def _weak_cart():
    """A cart at ~1 m/s whose drag rises by 4 % past a position (position and speed read)."""
    B, C = np.array([[0.0], [1.0]]), np.eye(2)
    A = {c: np.array([[0.0, 1.0], [0.0, -c]]) for c in (0.5, 0.52)}
    return {"smooth": (A[0.5], B, C, None), "rough": (A[0.52], B, C, None)}


CASES = {
    # switches the residuals show: tank 2 starts filling; the current drops
    "tanks": (PLANTS["tanks"][0], 1e-2, "closed", "open", 0, 0.5, 5e-3, [0.005], [0.4703, 0.2],
              None, 700),
    "starter": (PLANTS["starter"][0], 1e-4, "start", "middle", 1, 0.5, 0.05, [6.0, 0.0],
                [0.0, 0.0], None, 650),
    # switches the residuals hardly show in the noise: taken on the guard's word
    "level": (_weak_level(), 1e-2, "closed", "open", 0, 0.5, 5e-3, [0.005], [0.4703], [-2.0],
              700),
    "cart": (_weak_cart(), 1e-2, "smooth", "rough", 0, 1.0, 0.5, [0.5], [0.0037, 1.0],
             [-5.0, -6.0], 200),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_switch_is_dated_where_the_predicted_guard_holds(case):
    # a state-triggered switch in noise: the measured output holds the guard
    # (3 samples in a row) long before the state does; the guards read the
    # active mode's one-step predictions, and a switch taken on the guard's
    # word is dated where the prediction started to hold it
    models, dt, a, b, j, level, sigma, u0, x0, poles, N = CASES[case]
    u = np.tile(np.asarray(u0, float), (N, 1))
    y, t_star = _guarded(models, a, b, j, level, dt, u, x0)
    assert t_star is not None
    ym = y + sigma * np.random.default_rng(1).normal(size=y.shape)
    t = np.arange(N) * dt
    name = f"y{j + 1}"
    guard = Guard(f"{name} >= {level}", sympy.Ge(symbol(name), level))
    auto = Automaton(a, (Transition(a, b, guard),))
    bank = ObserverBank(models, poles, dt=dt, time="discrete", scheme="dos", automaton=auto)
    T = np.full(y.shape[1], 6.0 * sigma)
    x0u = bank._select[bank.mode_names.index(a)].T @ np.asarray(x0, float)
    res = bank.run(t, u, ym, thresholds=T, method="rewind", mode0=a, x0=x0u)
    sw = [s for s in res.switches if (s.source, s.target) == (a, b)]
    assert sw, res.switches
    err = abs(sw[0].onset - t_star)
    held = np.convolve(ym[:, j] >= level, np.ones(3), "valid") == 3
    early = t_star - t[int(np.flatnonzero(held)[0])]
    assert err <= 2 * dt or err < early / 2, (err / dt, early / dt)
    assert res.isolated == []



@pytest.mark.parametrize("plant", SWITCHED)
def test_compiled_straddle_costs_equal_the_batched_corrections(plant):
    """diagnosis.straddle_kernels.straddle_costs (the switch test's refinement in one call)
    against StraddleMaps.corrections_at and rewind_kernels.restart_costs on the same window:
    the same corrections, costs, last-sample maxima and best delta per sample."""
    from diagnosis import rewind_kernels as rk
    from diagnosis import straddle_kernels as sk

    models, dt = PLANTS[plant]
    for scheme in ("dos", "gos"):
        bank = ObserverBank(models, dt=dt, time="discrete", scheme=scheme)
        sm = StraddleMaps(bank, dt)
        rng = np.random.default_rng(len(plant))
        L, No, n = 12, *bank.initial_states().shape
        Xp = rng.normal(size=(L, No, n))
        dl = rng.normal(size=(L, No, n))
        R = rng.normal(size=(L, No))
        hp = rng.normal(size=(No, L + 2, n))
        prefix = np.concatenate([[0.0], np.cumsum(rng.uniform(size=L))])
        U = rng.normal(size=(L, bank.n_inputs))
        sa = np.array([1, 5, 6, L - 1])
        for a in range(bank.n_modes):
            for b in range(bank.n_modes):
                ob = bank.index[b]
                if a == b or np.any(ob < 0):
                    continue
                Tb = rng.uniform(0.5, 2.0, size=ob.size)
                maps = sm.kernel_maps(a, b)
                assert maps is not None
                D, c, zl, best = sk.straddle_costs(R, hp, ob, Tb, sa, dl, prefix, Xp, U[sa - 1],
                                                   maps)
                want = sm.corrections_at(a, b, Xp[sa], U[sa - 1])
                assert np.abs(want).max() > 0
                assert np.allclose(D, want, rtol=1e-12, atol=1e-14 * np.abs(want).max())
                k, G = want.shape[:2]
                dlt = (dl[sa][:, None] + want).reshape((k * G,) + dl.shape[1:])
                c0, z0 = rk.restart_costs(R, hp, ob, Tb, np.repeat(sa, G), dlt,
                                          np.repeat(prefix[sa], G))
                assert np.allclose(c, c0.reshape(k, G), rtol=1e-12)
                assert np.allclose(zl, z0.reshape(k, G), rtol=1e-12)
                assert np.array_equal(best, c0.reshape(k, G).argmin(axis=1))
