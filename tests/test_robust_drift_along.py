"""A sensor drift that began before the switches it made in the estimate (two plants).

A drift on a reading the guards read moves the tracker's switches (a level read low
closes the two tanks' valve early in the estimate, and the paper's valve too), and
its excess reaches the detector's bound long after its onset: the detector's onset
then lies in a mode segment that began after the drift, and the onset search along
that one segment dates the drift at the segment's start (session 17's code: 102.3 s
for tanks run 323's drift from 95.05 s; the paper's runs 236 and 355 named
``switch:valve`` first). ``robust_along.drift_along`` scores "output j drifts
from k" along the estimate's own modes.

Checked on campaign draws of the two tanks and the paper (the run number in the
comment), rebuilt by ``_robust_runs.campaign_run``:

* the likelihood is exact: its cost equals the one of the reading corrected by the
  fitted drift, every mode's filter run on it again from its start state, each
  sample scored by its estimated mode (the filters are linear and time-invariant,
  and a sensor fault adds to the reading whatever the plant does);
* the onset found lies before the start of the segment the detector's onset is in
  (out of the one-segment search's reach) and within two samples of the truth;
* the drift is named first, its onset and rate reported.
"""
from __future__ import annotations

import numpy as np
import pytest

import diagnosis.robust as robust
import diagnosis.robust_along as robust_along
from _robust_runs import campaign_run, mode_right_from
from bondgraph.faults import SensorDrift
from diagnosis.robust_filters import start_state

TANKS_323 = {"A1": 0.008092827099235384, "A2": 0.0074899052059429405, "Qp": 5.993306445865518e-05,
             "R1": 9805.051902154451, "R13": 1571.3150006404971, "R2": 1489.6357126209473}
TANKS_994 = {"A1": 0.007786784206415708, "A2": 0.00803841856361869, "Qp": 5.895519564774164e-05,
             "R1": 9618.204978411244, "R13": 1481.770082037729, "R2": 1522.2912270607758}
PAPER_236 = {"Cy": 1.5723871950047756e-06, "J": 4.241442524885124e-05, "La": 0.05595657862747142,
             "R": 9896.323706944237, "Ra": 3.893473697137354, "S": 0.9508473013408532,
             "Ua": 47.29041489332309, "f": 0.00027160721999468397, "g": 9.394024216196506,
             "k": 0.0020067176054378607, "rho": 981.7402683256855}

# (system, parameters, noise seed, output, onset, rate, input profile)
CASES = [
    # run 323: h1 drifts -52.7 mm/s from 95.05 s
    ("two_tanks_valve", TANKS_323, 3671789452402615691, "h1", 95.0480145552191,
     -0.0527413702732595, 0),
    # run 994: h1 drifts -22.1 mm/s from 56.67 s
    ("two_tanks_valve", TANKS_994, 7872972044841303581, "h1", 56.6735879241278,
     -0.0220646036644681, 0),
    # run 236: the level drifts -1.26 m/s from 6.254 s
    ("paper", PAPER_236, 5605313558365099541, "l", 6.25412610393508, -1.25659283375027, 1),
]


@pytest.mark.parametrize("system, par, seed, output, onset, rate, profile", CASES)
def test_a_drift_is_scored_along_the_modes_it_moved(monkeypatch, system, par, seed, output,
                                                    onset, rate, profile):
    seen: dict = {}
    track, along = robust.track, robust_along.drift_along

    def spy_track(dg, t, u, y, missing, x0, mode0, dt):
        seen.setdefault("record", (t, u, y, x0))
        return track(dg, t, u, y, missing, x0, mode0, dt)

    def spy_along(dg, t, u, nu, sig, tau, U, ia, states, banks, k0, kd, W, settle, **kw):
        out = along(dg, t, u, nu, sig, tau, U, ia, states, banks, k0, kd, W, settle, **kw)
        if kw.get("gate", True) and not kw.get("rivals") and "gate" not in seen:
            seen["gate"] = (None if out is None else dict(out), ia.copy(), k0, banks, nu, sig, U, dg.output_names)
        return out

    monkeypatch.setattr(robust, "track", spy_track)
    monkeypatch.setattr(robust_along, "drift_along", spy_along)
    phys, r = campaign_run(system, parameters=par, noise_seed=seed,
                           faults=[SensorDrift(output, onset, rate=rate)], input=profile)
    out, ia, k0, banks, nu, sig, U, names = seen["gate"]
    assert out is not None and out["candidate"] == f"sensor:{output}"
    t, u, y, x0 = seen["record"]
    dt = float(np.median(np.diff(t)))
    kt = int(np.searchsorted(t, onset))

    # the case this is about: the detector's onset in a segment begun after the drift
    s0 = int(np.flatnonzero(ia[:k0] != ia[k0])[-1]) + 1
    assert kt < s0
    # ... and the drift's onset found before that segment, within two samples
    assert out["k"] < s0 and abs(out["onset"] - onset) <= 2 * dt

    # exact: the cost is the corrected reading's, every filter run on it again
    j = list(names).index(output)
    k, d, Ns = out["k"], out["size"], out["Ns"]
    y2 = np.array(y, float)
    y2[k:, j] -= d * (t[k:] - t[k])
    w2 = np.hstack([u, y2, np.ones((t.size, 1))])
    ie = ia[:Ns]
    wts = 1.0 / (sig[ie] + U[np.arange(Ns), ie]) ** 2
    nu2 = np.stack([df.run(w2, start_state(df, x0, u[0], y2[0]))[0] for df in banks], axis=1)
    J = float(np.sum(nu2[np.arange(Ns), ie] ** 2 * wts))
    assert out["J"] == pytest.approx(J, rel=1e-9)
    # the first pass's innovations are the same filters on the faulty reading
    w1 = np.hstack([u, y, np.ones((t.size, 1))])
    nu1 = np.stack([df.run(w1, start_state(df, x0, u[0], y[0]))[0] for df in banks], axis=1)
    assert np.allclose(nu1, nu, rtol=0, atol=1e-12 * np.abs(nu).max())

    # named first, dated and sized
    assert r.diagnosed == f"sensor:{output}", r.candidates
    e = r.estimates[0]
    assert e["candidate"] == f"sensor:{output}" and e["kind"] == "drift"
    assert abs(e["onset"] - onset) <= 2 * dt
    assert e["size"] == pytest.approx(rate, rel=0.1)
    assert mode_right_from(r, phys, 0.0) >= 0.97
