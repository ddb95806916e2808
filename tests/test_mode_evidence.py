"""Full-output observers per mode as mode evidence (diagnosis.mode_evidence).

Two plants of tests/_diag_plants (the starter: 3 modes, 4 outputs, C != I,
D != 0; the two tanks: a mode where tank 1 decouples): the record
evaluation equals the sample-by-sample one and the innovations of
ObserverBank.track; on data of one mode that mode's tracker is the one with
white innovations, the other modes' carry the mismatch.
"""
import numpy as np
import pytest

from diagnosis import ObserverBank
from diagnosis.mode_evidence import ModeEvidence

from _diag_plants import PLANTS, simulate, smooth_input


@pytest.mark.parametrize("plant", ["starter", "tanks"])
def test_rows_equal_steps_and_track(plant):
    models, dt = PLANTS[plant]
    bank = ObserverBank(models, dt=dt)
    names = list(models)
    n = 400
    t, u = smooth_input(n, models[names[0]][1].shape[1], dt, seed=2)
    modes = [names[0]] * (n // 2) + [names[-1]] * (n - n // 2)
    y, _ = simulate(models, modes, t, u, np.zeros(models[names[0]][0].shape[0]))
    _, _, w, _ = bank.prepare(t, u, y)
    ev = ModeEvidence(bank, dt)
    E = ev.rows(w)
    assert E.shape == (n, bank.n_modes, bank.n_outputs)
    st = ModeEvidence(bank, dt)
    S = np.array([st.step(w[k]) for k in range(n)])
    np.testing.assert_allclose(S, E, rtol=1e-9, atol=1e-9 * np.abs(E).max())
    _, innov = bank.track(t, u, y)
    ok = np.isfinite(innov)
    np.testing.assert_allclose(E[ok], innov[ok], rtol=1e-9, atol=1e-9 * np.abs(E).max())


@pytest.mark.parametrize("plant", ["starter", "tanks"])
def test_the_true_mode_has_the_smallest_innovations(plant):
    models, dt = PLANTS[plant]
    bank = ObserverBank(models, dt=dt)
    tau = bank.time_constant
    n = int(round(40 * tau / dt))
    rng = np.random.default_rng(0)
    for i, mode in enumerate(bank.mode_names):
        t, u = smooth_input(n, models[mode][1].shape[1], dt, seed=i)
        x0 = rng.normal(size=models[mode][0].shape[0])
        y, _ = simulate(models, [mode] * n, t, u, x0)
        _, _, w, _ = bank.prepare(t, u, y)
        E = ModeEvidence(bank, dt).rows(w)[n // 2:]     # after the trackers settled
        e2 = (E ** 2).sum(axis=2).mean(axis=0)          # (M,) mean squared innovation
        assert int(np.argmin(e2)) == i, (mode, e2)
        # noise-free data of its own mode: the tracker's innovations are at
        # the level of the input's sampling (piecewise linear, ZOH observers),
        # every other mode's carry the mismatch
        assert e2[i] <= 1e-4 * np.sort(e2)[1], (mode, e2)
