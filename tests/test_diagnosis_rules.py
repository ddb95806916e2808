"""Decision rules on synthetic residuals and on small switched plants built from (A, B, C, D).

Each rule is checked just below and just above its threshold (0.9 T, 1.1 T),
for odd and even numbers of outputs, with feed-through (D != 0) and with 2
and 3 modes, so that the mistakes a single plant hides are caught: D
ignored, ``V_c >= m/2`` for ``V_c > m/2``, detection at 1.5 T, no observer
hand-over at a switch.
"""
import numpy as np
import pytest
from scipy.linalg import expm

from diagnosis import ObserverBank
from diagnosis.decision import paper_mode_identification, paper_mode_votes, sensor_signatures
from diagnosis.options import Options
from diagnosis.rewind import RewindCore


# -- small switched plants ------------------------------------------------------
def _plant(n_modes: int, m: int, feedthrough: bool, seed: int, same_output_map: bool = False):
    """``n_modes`` stable modes with 2 states, 1 input, ``m`` outputs (C != I).

    ``same_output_map``: one (C, D) for every mode, so the outputs are
    continuous at a switch (as in a bond graph whose detectors do not change).
    """
    rng = np.random.default_rng(seed)
    modes = {}
    C0 = rng.normal(size=(m, 2)) + np.eye(m, 2)
    D0 = (0.3 + 0.2 * rng.random((m, 1))) if feedthrough else np.zeros((m, 1))
    for i in range(n_modes):
        a = -1.0 - 1.5 * i
        A = np.array([[a, 2.0 + i], [-(2.0 + i), a - 0.5]])
        B = np.array([[1.0], [0.5 + 0.3 * i]])
        C = rng.normal(size=(m, 2)) + np.eye(m, 2)
        D = (0.3 + 0.2 * rng.random((m, 1))) if feedthrough else np.zeros((m, 1))
        modes[f"m{i}"] = (A, B, C0, D0) if same_output_map else (A, B, C, D)
    return modes


PLANTS = {
    "2 modes, 3 outputs": (2, 3, False, 1),
    "3 modes, 2 outputs, D": (3, 2, True, 2),
    "3 modes, 4 outputs, D": (3, 4, True, 3),
    "2 modes, 1 output, D": (2, 1, True, 4),
}


def _simulate(modes, schedule, t_end, dt, u=1.0, x0=(0.4, -0.2)):
    """Exact samples of a switched linear plant with constant input; the state is
    continuous at switches. ``schedule``: list of (time, mode name)."""
    names = list(modes)
    N = int(round(t_end / dt)) + 1
    t = np.arange(N) * dt
    x = np.array(x0, float)
    y = np.empty((N, next(iter(modes.values()))[2].shape[0]))
    mode = []
    disc = {}
    for k in range(N):
        cur = [mname for (ts, mname) in schedule if ts <= t[k] + 1e-12][-1]
        A, B, C, D = modes[cur]
        y[k] = C @ x + D[:, 0] * u
        mode.append(cur)
        if cur not in disc:
            M = np.zeros((3, 3))
            M[:2, :2], M[:2, 2:] = A, B
            E = expm(M * dt)
            disc[cur] = (E[:2, :2], E[:2, 2])
        Phi, G = disc[cur]
        x = Phi @ x + G * u
    assert set(mode) <= set(names)
    return t, np.full((N, 1), u), y, mode


def _bank(modes, poles=(-30.0, -35.0)):
    return ObserverBank(modes, list(poles))


# -- D != 0: the residual of the right mode is zero on exact data ---------------
@pytest.mark.parametrize("plant", [p for p in PLANTS if PLANTS[p][2]])
def test_feedthrough_enters_the_residual(plant):
    modes = _plant(*PLANTS[plant])
    bank = _bank(modes)
    for i, name in enumerate(modes):
        t, u, y, _ = _simulate(modes, [(0.0, name)], 1.0, 1e-3)
        R = bank.residuals(t, u, y, x0=np.array([0.4, -0.2]))
        # the observer of the running mode reproduces y (D u included) to rounding
        assert np.max(np.abs(R[:, i])) < 1e-4, (plant, name)   # D u is ~0.3


# -- detection: no mode explains output j, T exactly --------------------------------
def _core(bank, T=None, mode0=0, **opts):
    T = np.ones((bank.n_modes, bank.n_outputs)) if T is None else T
    opts.setdefault("persistence", 3)
    return RewindCore(bank, 1e-3, T, Options(**opts), mode0)


def _no_window(bank):
    # zero states and data: a triggered switch test sees nothing to explain
    def window(k0, k1):
        L = k1 - k0 + 1
        return (np.zeros((L, len(bank.pairs), bank.n_pad)),
                np.zeros((L, bank.n_inputs + bank.n_outputs)))
    return window


@pytest.mark.parametrize("plant", list(PLANTS))
@pytest.mark.parametrize("level, fires", [(0.9, False), (1.1, True)])
def test_rewind_detection_at_the_threshold(plant, level, fires):
    modes = _plant(*PLANTS[plant])
    bank = _bank(modes)
    M, m = bank.n_modes, bank.n_outputs
    j = m - 1                                    # the faulty output
    N = 40
    z = np.full((N, M, m), 0.05)
    z[10:, :, j] = level                         # every mode alike: a sensor fault
    # per sample (the streaming path)
    core = _core(bank, persistence=3)
    t = np.arange(N) * 1e-3
    alarms = np.array([core.decide(k, t, z[k], (), _no_window(bank))[0] for k in range(N)])
    assert alarms[:, :j].sum() == 0
    assert alarms[:, j].any() == fires
    if fires:
        assert np.flatnonzero(alarms[:, j])[0] == 12      # 3rd consecutive sample
        assert core.isolated == [(pytest.approx(0.012), bank.output_names[j])]
    # vectorised (the offline path) gives the same
    core2 = _core(bank, persistence=3)
    al2 = np.zeros((N, m), dtype=bool)
    est2 = np.full(N, -9)
    core2.rows = lambda k0, k1: np.zeros((k1 - k0, len(bank.pairs)))
    e = core2.fast_forward(0, z, np.zeros((N, 0), dtype=bool), al2, est2)
    if fires:
        assert e == 12 and not al2[:12].any()
    else:
        assert e is None and not al2.any() and (est2 == 0).all()


@pytest.mark.parametrize("plant", list(PLANTS))
def test_one_mode_explaining_an_output_is_no_fault(plant):
    # a wrong-mode observer far outside its band: the right one explains y_j
    bank = _bank(_plant(*PLANTS[plant]))
    M, m = bank.n_modes, bank.n_outputs
    z = np.full((30, M, m), 3.0)
    z[:, 0, :] = 0.9
    core = _core(bank)
    t = np.arange(30) * 1e-3
    assert not any(core.decide(k, t, z[k], (), _no_window(bank))[0].any() for k in range(30))
    z[:, 0, 0] = 1.1
    core = _core(bank)
    assert any(core.decide(k, t, z[k], (), _no_window(bank))[0][0] for k in range(30))


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_rewind_estimate_while_at_most_half_of_the_outputs_are_faulty(m):
    modes = _plant(2, m, True, 10 + m)
    bank = _bank(modes)
    core = _core(bank)
    t = np.arange(100) * 1e-3
    est = []
    for k in range(100):
        z = np.full((2, m), 0.05)
        n_bad = min(m, k // 10)                  # one more faulty output every 10 samples
        z[:, :n_bad] = 1.1
        est.append(core.decide(k, t, z, (), _no_window(bank))[1])
    est = np.array(est)
    for n_bad in range(m + 1):
        rows = est[10 * n_bad + 5: 10 * n_bad + 10]
        # the paper's assumption: more than half of the outputs faulty -> fault mode
        want = -1 if n_bad > m / 2 else 0
        assert (rows == want).all(), (m, n_bad, rows)


# -- the paper's rules ------------------------------------------------------------
@pytest.mark.parametrize("M, m", [(2, 3), (3, 2), (3, 4), (2, 1)])
def test_paper_signatures_at_the_threshold(M, m):
    T = np.linspace(0.5, 2.0, M * m).reshape(M, m)
    R = np.stack([0.9 * T, -0.9 * T, 1.1 * T, -1.1 * T])
    S = sensor_signatures(R, T)
    assert not S[:2].any() and S[2:].all()


@pytest.mark.parametrize("m", [2, 4, 6])
def test_paper_majority_with_an_even_number_of_outputs(m):
    half = [0] * (m // 2) + [1] * (m // 2)              # V_c = m/2: no majority
    more = [0] * (m // 2 + 1) + [1] * (m // 2 - 1)      # V_c = m/2 + 1
    votes = np.array([half, more, [2] * m])
    np.testing.assert_array_equal(paper_mode_identification(votes), [-1, 0, 2])


# -- hand-over at a switch, on switching plants ---------------------------------------
@pytest.mark.parametrize("same_output_map", [True, False], ids=["one C, D", "C, D per mode"])
@pytest.mark.parametrize("plant", ["3 modes, 2 outputs, D", "2 modes, 3 outputs", "3 modes, 4 outputs, D"])
def test_every_observer_restarts_from_the_new_mode_at_a_switch(plant, same_output_map):
    # per-mode C and D: the outputs jump at each switch; the hypothesis "b
    # from s" must restart b from a's estimate before it read y[s] (the prior)
    modes = _plant(*PLANTS[plant], same_output_map=same_output_map)
    names = list(modes)
    bank = _bank(modes)
    sched = [(0.0, names[0]), (0.6, names[1]), (1.2, names[-1]), (1.8, names[0])]
    t, u, y, true = _simulate(modes, sched, 2.4, 1e-3)
    changes = sum(a != b for a, b in zip(true[:-1], true[1:]))
    T = np.full((bank.n_modes, bank.n_outputs), 1e-3)
    s = bank.stream(1e-3, T, x0=np.array([0.4, -0.2]), mode0=names[0])
    seen = 0
    prev = names[0]
    for k in range(len(t)):
        _, _, mode = s.step(u[k], y[k])
        if mode is not None and mode != prev:
            # right after the decision every other mode's observers hold the
            # hand-over of the new mode's estimate
            np.testing.assert_allclose(s.X, bank.handover(s.X, mode), atol=1e-12)
            seen += 1
        prev = mode if mode is not None else prev
    assert seen == changes >= 2
    res = s.result()
    assert res.isolated == []
    assert res.mode_accuracy(true) > 0.97
    # the switching instants are found to the sample
    onsets = [sw.onset for sw in res.switches]
    want = [t[k + 1] for k in range(len(t) - 1) if true[k] != true[k + 1]]
    np.testing.assert_allclose(onsets, want, atol=1.5e-3)
    # the offline path and its reference (every test rerun) agree with the stream
    from diagnosis.offline import run_rewind

    tt, dt, w, miss = bank.prepare(t, u, y)
    for ref in (False, True):
        off = run_rewind(bank, tt, dt, w, miss, T, x0=np.array([0.4, -0.2]), mode0=names[0],
                         reference=ref)
        assert [(x.time, x.target) for x in off.switches] == \
            [(x.time, x.target) for x in res.switches]
        assert off.isolated == []


def test_summary_names_an_output_no_state_reaches():
    # a flow sensor behind a closed valve: C row zero in that mode
    modes = _plant(2, 3, False, 7)
    A, B, C, D = modes["m1"]
    C = C.copy()
    C[2] = 0.0
    modes["m1"] = (A, B, C, D)
    bank = _bank(modes)
    assert bank.reached.tolist() == [[True, True, True], [True, True, False]]
    t, u, y, true = _simulate(modes, [(0.0, "m0")], 0.3, 1e-3)
    res = bank.run(t, u, y, np.full((2, 3), 1e-2), x0=np.array([0.4, -0.2]), mode0="m0")
    assert "output y3 not reached in mode m1 (residual = measurement)" in res.summary(true)
    assert res.to_dict(true)["not_reached"] == ["m1/y3"]
