"""Scenario files: bundled scenarios run; bad ones are located, explained errors."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bondgraph import ScenarioError
from bondgraph.faults import SensorBias, SwitchStuck
from bondgraph.scenario import load_scenario, loads_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "models" / "scenarios").glob("*.yaml"))
MODELS = ROOT / "models"

HEAD = """format: hybond-scenario/1
model: dc_motor_pump_tank.yaml
t_end: 10
dt: 1.0e-3
"""


def problems(text: str) -> list:
    with pytest.raises(ScenarioError) as exc:
        loads_scenario(text, base_dir=MODELS, file="s.yaml")
    return exc.value.problems


def one(text: str, code: str, line: int, *words: str):
    ps = problems(text)
    assert len(ps) == 1, [str(p) for p in ps]
    p = ps[0]
    assert p.code == code and p.location.file == "s.yaml" and p.location.line == line, str(p)
    text = str(p)
    for w in words:
        assert w in text, text
    return p


def test_bundled_scenarios_cover_every_fault_kind():
    names = {p.stem for p in SCENARIOS}
    assert {"paper_fault_free", "paper_bias_y1"} <= names
    kinds = {type(f).__name__ for p in SCENARIOS for f in load_scenario(p).faults}
    assert kinds == {"SensorBias", "SensorDrift", "SensorGain", "SensorStuck", "SensorDropout",
                     "ActuatorBias", "ActuatorGain", "SwitchStuck"}


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_bundled_scenario_runs(path):
    sc = load_scenario(path)
    if not path.stem.startswith("paper_"):
        # the other bundled systems (docs/models.md): they run and switch
        tr = sc.run()
        assert len(tr) == round(sc.t_end / sc.dt) + 1 and len(tr.events) >= 2
        return
    assert sc.model.name == "dc_motor_pump_tank" and sc.t_end == 10.0 and sc.dt == 1e-3
    tr = sc.run()
    assert len(tr) == 10001 and tr.events and tr.events[0][1:] == ("closed", "open")


def test_paper_bias_scenario_is_the_paper_run_with_a_bias_on_i():
    sc = load_scenario(ROOT / "models/scenarios/paper_bias_y1.yaml")
    assert sc.mode0 == "closed" and sc.x0 is None and sc.model_path.name == "dc_motor_pump_tank.yaml"
    assert sc.faults == [SensorBias("i", start=4.0, offset=0.5)]
    assert sc.faults[0].location.line is not None
    tr = sc.run()
    clean = load_scenario(ROOT / "models/scenarios/paper_fault_free.yaml").run()
    np.testing.assert_array_equal(tr.y, clean.y)
    d = tr.y_measured[:, 0] - tr.y[:, 0]
    assert np.all(d[tr.t < 4.0] == 0) and np.allclose(d[tr.t >= 4.0], 0.5)


def test_everything_a_scenario_can_say():
    sc = loads_scenario(HEAD + """
name: full
mode0: closed
states: energy
x0: {q_tank: 0.5}
parameters: {Ra: 5}
inputs:
  U: {steps: [[0, 48], [5, 24]]}
noise: {l: 0.001}
seed: 3
faults:
  - {kind: stuck, switch: valve, start: 1, end: 2, state: "on"}
diagnosis:
  thresholds: {i: 0.03}
  method: luenberger
""", base_dir=MODELS, file="s.yaml")
    assert sc.name == "full" and sc.states == "energy" and sc.x0 == {"q_tank": 0.5}
    assert sc.parameters == {"Ra": 5.0} and sc.noise == {"l": 0.001} and sc.seed == 3
    assert sc.faults == [SwitchStuck("valve", start=1.0, end=2.0, state="on")]
    assert sc.diagnosis == {"thresholds": {"i": 0.03}, "method": "luenberger"}
    assert sc.diagnosis_location.line == 17
    assert sc.diagnosis.value_location("method").line == 19
    np.testing.assert_array_equal(sc.inputs["U"](np.array([0.0, 4.999, 5.0, 9.0])),
                                  [48, 48, 24, 24])
    tr = sc.run()
    assert tr.state_names == ["p_La", "p_J", "q_tank"] and tr.x[0, 2] == 0.5
    assert np.all(tr.u[tr.t >= 5.0, 0] == 24.0)


def test_unknown_top_key_with_suggestion():
    one(HEAD + "fualts: []\n", "S011", 5, "unknown key 'fualts'", "did you mean 'faults'?")


def test_missing_keys():
    ps = problems("format: hybond-scenario/1\nmodel: dc_motor_pump_tank.yaml\n")
    assert sorted(p.message for p in ps) == ["the scenario needs 'dt'", "the scenario needs 't_end'"]
    assert {p.code for p in ps} == {"S010"}


def test_wrong_format_and_bad_numbers():
    ps = problems(HEAD.replace("hybond-scenario/1", "hybond-scenario/2").replace("dt: 1.0e-3", "dt: -1"))
    assert [(p.code, p.location.line) for p in ps] == [("S013", 1), ("S013", 4)]
    one(HEAD.replace("t_end: 10", "t_end: ten"), "S012", 3, "t_end must be a number")
    one(HEAD.replace("dt: 1.0e-3", "dt: 20"), "S013", 4, "longer than t_end")


def test_missing_model_file():
    one(HEAD.replace("dc_motor_pump_tank.yaml", "pump.yaml"), "S001", 2, "not found",
        "relative to the scenario file")


def test_model_file_problems_are_reported_with_their_own_locations(tmp_path):
    (tmp_path / "bad.yaml").write_text("format: hybond/1\nname: bad\nelements:\n  R1: {type: Q}\n")
    with pytest.raises(ScenarioError) as exc:
        loads_scenario(HEAD.replace("dc_motor_pump_tank.yaml", "bad.yaml"), base_dir=tmp_path,
                       file="s.yaml")
    ps = exc.value.problems
    assert ps[0].code == "S030" and ps[0].location.file == "s.yaml"
    assert any(str(p.location.file).endswith("bad.yaml") for p in ps[1:])


@pytest.mark.parametrize("fault, line_words", [
    ("{kind: bias, output: I, start: 4, offset: 1}", ("S020", "unknown output 'I'", "did you mean 'i'?")),
    ("{kind: bais, output: i, start: 4, offset: 1}", ("S013", "'bais' is not a kind of output fault",
                                                      "did you mean 'bias'?")),
    ("{kind: drift, input: U, start: 4, rate: 1}", ("S013", "not a kind of input fault", "bias, gain")),
    ("{kind: bias, output: i, start: 4}", ("S010", "needs 'offset'")),
    ("{kind: bias, output: i, input: U, start: 4, offset: 1}", ("S013", "exactly one of")),
    ("{kind: bias, start: 4, offset: 1}", ("S010", "exactly one of")),
    ("{kind: bias, output: i, start: 5, end: 4, offset: 1}", ("S013", "must be after start")),
    ("{kind: bias, output: i, start: 12, offset: 1}", ("S013", "after the end of the run")),
    ("{kind: stuck, switch: j_hyd, start: 1, state: off}", ("S020", "unknown switched junction 'j_hyd'",
                                                            "switched junctions are: valve")),
    ("{kind: stuck, switch: valve, start: 1, state: ajar}", ("S013", "'on' or 'off'")),
    ("{kind: dropout, output: l, start: 1, fill: hold}", ("S013", "'nan' or 'zero'")),
    ("{kind: stuck, output: l}", ("S010", "needs 'start'")),
    ("bias on i", ("S012", "a fault is a mapping")),
])
def test_fault_entries_are_checked(fault, line_words):
    code, *words = line_words
    one(HEAD + "faults:\n  - " + fault + "\n", code, 6, *words)


def test_misspelt_fault_key_is_reported_with_a_suggestion():
    ps = problems(HEAD + "faults:\n  - {kind: bias, output: i, start: 4, offest: 1}\n")
    assert {p.code for p in ps} == {"S010", "S011"}
    assert any("did you mean 'offset'?" in str(p) for p in ps)


def test_names_in_x0_inputs_noise_parameters_and_mode0():
    one(HEAD + "x0: {e_tnak: 1}\n", "S020", 5, "unknown state 'e_tnak'", "did you mean 'e_tank'?")
    one(HEAD + "inputs: {Ua: 3}\n", "S020", 5, "unknown input 'Ua'", "did you mean 'U'?")
    one(HEAD + "noise: {omgea: 0.1}\n", "S020", 5, "did you mean 'omega'?")
    one(HEAD + "noise: {l: -0.1}\n", "S013", 5, "must not be negative")
    one(HEAD + "parameters: {Rb: 3}\n", "S020", 5, "unknown parameter 'Rb'")
    one(HEAD + "mode0: opne\n", "S020", 5, "unknown mode 'opne'", "did you mean 'open'?")
    one(HEAD + "seed: -3\n", "S012", 5, "seed")
    one(HEAD + "inputs: {U: {steps: [[1, 48]]}}\n", "S013", 5, "start at time 0")
    one(HEAD + "inputs: {U: {steps: [[0, 48], [0, 2]]}}\n", "S013", 5, "must increase")


def test_every_problem_at_once_sorted_by_line():
    ps = problems(HEAD + "x0: {e_tnak: 1}\nnoise: {omgea: 0.1}\nfaults:\n  - {kind: bias, output: I, start: 4, offset: 1}\n")
    assert [p.location.line for p in ps] == [5, 6, 8]


def test_yaml_is_data_only():
    ps = problems(HEAD + "seed: !!python/object/apply:os.system ['echo hi']\n")
    assert ps[0].code == "S001" and "not allowed" in ps[0].message
    ps = problems(HEAD + "faults: [\n")
    assert ps[0].code == "S001" and "syntax" in ps[0].message


def test_a_model_file_given_as_scenario():
    text = (MODELS / "dc_motor_pump_tank.yaml").read_text()
    p = problems(text)
    assert len(p) == 1 and "model file, not a scenario" in str(p[0]) and p[0].location.line == 5


def test_not_a_mapping():
    ps = problems("- a\n- b\n")
    assert ps[0].code == "S012" and "mapping" in ps[0].message
