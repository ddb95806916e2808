"""One faulty run of a bundled noisy scenario for the robust method's tests.

Shared by ``tests/test_robust_onset.py`` and ``tests/test_robust_drift_onset.py``:
the plant's base parameters drawn within +-5 % (the tolerance the diagnoser is
given), the scenario's noise, one fault; the diagnoser keeps the nominal model.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import bondgraph
from bondgraph.scenario import load_scenario
from diagnosis.robust import RobustDiagnoser

MODELS = Path(__file__).resolve().parent.parent / "models"
_CACHE: dict = {}


def setup(scenario: str):
    """``(scenario, RobustDiagnoser)`` of ``models/scenarios/<scenario>.yaml`` (cached)."""
    if scenario not in _CACHE:
        sc = load_scenario(MODELS / "scenarios" / f"{scenario}.yaml")
        m = sc.model
        ss = {md: bondgraph.derive_state_space(m, md, states="coenergy") for md in m.modes}
        _CACHE[scenario] = (sc, RobustDiagnoser(ss, m.automaton, noise=sc.noise, tolerance=0.05))
    return _CACHE[scenario]


def fault_free_record(scenario: str, seed: int):
    """``(scenario, diagnoser, trajectory)``: a fault-free record of a plant off nominal
    (base parameters within +-5 %, drawn from ``seed``; the scenario's noise)."""
    sc, D = setup(scenario)
    m = sc.model
    rng = np.random.default_rng(seed)
    par = {k: p.value * (1 + rng.uniform(-0.05, 0.05)) for k, p in m.parameters.items()
           if not p.derived}
    tr = bondgraph.simulate(m, sc.t_end, sc.dt, x0=sc.x0, noise=sc.noise, seed=seed,
                            parameters=par, mode0=sc.mode0)
    return sc, D, tr


def faulty_run(scenario: str, fault, seed: int):
    """``(scenario, trajectory, result)``: ``fault`` on a plant off nominal (seed ``seed``)."""
    sc, D = setup(scenario)
    m = sc.model
    rng = np.random.default_rng(seed)
    par = {k: p.value * (1 + rng.uniform(-0.05, 0.05)) for k, p in m.parameters.items()
           if not p.derived}
    tr = bondgraph.simulate(m, sc.t_end, sc.dt, x0=sc.x0, faults=[fault], noise=sc.noise,
                            seed=seed, parameters=par, mode0=sc.mode0)
    return sc, tr, D.run(tr.t, tr.u_nominal, tr.y_measured, x0=sc.x0, mode0=sc.mode0)


def campaign_run(system: str, *, parameters: dict, noise_seed: int, faults=(), component=None,
                 onset=None, input: int = 0):
    """``(physical modes, result)`` of one run of ``models/campaigns/<system>_robust.yaml``
    rebuilt from its stored draw (the plant's ``parameters``, the noise seed, the faults
    or a ``component`` ``(parameter, value)`` stepped at ``onset``), diagnosed by the
    campaign's robust diagnoser exactly as ``hybond campaign`` does (no minimal
    detectable sizes computed: the draw is given)."""
    from diagnosis.campaign import execute as ex
    from diagnosis.campaign.draws import RunDraw
    from diagnosis.campaign.spec import load_campaign

    key = ("campaign", system)
    if key not in _CACHE:
        c = load_campaign(MODELS / "campaigns" / f"{system}_robust.yaml")
        models = ex._models(c)
        dg = next(d for d in c.diagnosers if d.method == "robust")
        _CACHE[key] = (c, dg, models, ex._bank(c, dg, models, None))
    c, dg, models, bank = _CACHE[key]
    std = dict(c.noise[0])
    d = RunDraw(run=0, t_end=float(c.t_end[input]), input=input, noise=0, noise_std=std, mismatch=1.0,
                parameters=dict(parameters), noise_seed=int(noise_seed), faults=list(faults),
                component=component, onset=onset)
    t, u, y, phys = ex.simulate_run(c, d)
    opts = ex._robust_options(c, dg, models, std)
    ones = np.ones((len(bank.mode_names), y.shape[1]))     # the method bounds itself
    res = bank.run(t, u, y, ones, method="robust", mode0=c.mode0, x0=ex.observer_x0(c, bank),
                   options=opts)
    return phys, res


def mode_right_from(r, phys, start: float, estimate=None) -> float:
    """The share of samples from ``start`` on whose mode estimate (``estimate``,
    default ``r.mode_estimate``) names the plant's physical mode ``phys``."""
    est = np.array([str(m) for m in (r.mode_estimate if estimate is None else estimate)],
                   dtype=object)
    truth = np.array([str(m) for m in phys], dtype=object)
    k = int(np.searchsorted(r.t, start))
    return float(np.mean(est[k:] == truth[k:]))
