"""Issue 9, bugs 5b, 5c and 5e through ``diagnose_scenario`` (what ``hybond diagnose`` runs),
each on two bundled systems (short runs: every test well under 2 s).

* 5c: the observers read the *commanded* input, so an actuator fault shows in
  the residuals (fed the applied input it is invisible by construction);
* 5b: under a discrete fault the mode accuracy is reported against the
  physical mode and against the commanded one, both named;
* 5e: a scenario diagnosis reports its progress, phase by phase;
* 5d: benchmarks/seeds.py (figures over many seeds) runs and summarises right.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from bondgraph.scenario import loads_scenario
from diagnosis.pipeline import diagnose_scenario

SCEN = Path(__file__).resolve().parent.parent / "models" / "scenarios"


def _scenario(name: str, **override):
    """A bundled scenario with some top-level keys replaced (shorter runs)."""
    text = (SCEN / f"{name}.yaml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.split(":", 1)[0]
        lines.append(f"{key}: {override.pop(key)}" if key in override else line)
    assert not override, override
    return loads_scenario("\n".join(lines) + "\n", base_dir=SCEN, file=f"{name}.yaml")


def _diagnose(sc, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return diagnose_scenario(sc, **kw)


# 5c: an actuator fault (supply 6 V low; pump at 80 %) must be seen, after its onset
ACTUATOR = {
    "paper_actuator_bias": ({"t_end": 5.6}, 5.0),        # thresholds of the scenario (Table 4)
    "two_tanks_pump_gain": ({}, 60.0),                   # learnt thresholds, noise
}


@pytest.mark.parametrize("name", list(ACTUATOR))
def test_observers_read_the_commanded_input_so_an_actuator_fault_shows(name):
    override, onset = ACTUATOR[name]
    run = _diagnose(_scenario(name, **override))
    tr = run.trajectory
    assert (tr.u != tr.u_nominal).any()                  # the fault is in the applied input
    iso = run.result.isolated
    assert iso, f"{name}: the actuator fault is invisible (observers fed the applied input?)"
    assert all(t >= onset for t, _ in iso), iso           # and nothing before it


# 5b: a valve / clutch stuck while the automaton commands it to move
DISCRETE = {
    "paper_valve_stuck_closed": {"t_end": 7.0},
    "drivetrain_clutch_stuck_open": {"t_end": 3.0},
}


@pytest.mark.parametrize("name", list(DISCRETE))
def test_mode_accuracy_is_reported_against_the_physical_and_the_commanded_mode(name):
    run = _diagnose(_scenario(name, **DISCRETE[name]))
    tr = run.trajectory
    assert list(tr.flow_mode) != list(tr.mode)           # the discrete fault did act
    d = run.summary_dict()
    phys, cmd = d["mode_accuracy_physical"], d["mode_accuracy_commanded"]
    assert d["mode_accuracy"] == phys
    assert phys == pytest.approx(run.result.mode_accuracy(tr.flow_mode))
    assert cmd == pytest.approx(run.result.mode_accuracy(tr.mode))
    # the estimate follows the physics, not the automaton's command
    assert phys > cmd
    text = run.result.summary(tr.flow_mode, tr.mode)
    assert "estimated mode = physical mode on" in text
    assert "estimated mode = commanded mode on" in text


# 5e: progress, phase by phase, ending at 1.0 (learnt thresholds: a learning run too)
@pytest.mark.parametrize("name, override", [("two_tanks_noise", {"t_end": 60}),
                                            ("drivetrain_noise", {"t_end": 1.5})])
def test_scenario_diagnosis_reports_progress(name, override):
    seen: dict = {}
    _diagnose(_scenario(name, **override),
              progress=lambda phase, f: seen.setdefault(phase, []).append(f))
    assert set(seen) == {"learn", "simulate", "diagnose"}, seen
    for phase, fr in seen.items():
        assert fr == sorted(fr) and 0.0 <= fr[0] and fr[-1] == pytest.approx(1.0), (phase, fr)


# 5d: figures over many seeds (benchmarks/seeds.py, what the docs quote): a
# row is the diagnosis of its seed, the summary's median / worst those of the rows
def _seeds_module():
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "seeds.py"
    spec = importlib.util.spec_from_file_location("_hybond_seeds", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name, override", [("two_tanks_noise", {"t_end": 60}),
                                            ("drivetrain_noise", {"t_end": 1.5})])
def test_figures_over_seeds_replace_the_seed_and_summarise(name, override):
    seeds = _seeds_module()
    sc = _scenario(name, **override)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rows = [seeds.one(sc, s, "rewind") for s in (0, 1)]
    assert [r["seed"] for r in rows] == [0, 1]
    again = _diagnose(_scenario(name, **override, seed=1))
    assert rows[1]["physical"] == pytest.approx(again.result.mode_accuracy(again.trajectory.flow_mode))
    acc = [r["physical"] for r in rows]
    s = seeds.summarise(rows)
    assert s["runs"] == 2 and s["mode_physical_worst"] == min(acc)
    assert s["mode_physical_median"] == pytest.approx(sum(acc) / 2)
    assert s["mode_physical_worst_seed"] == int(acc.index(min(acc)))
