"""Campaign files (hybond-campaign/1): validation with locations, codes and hints; schema."""
from pathlib import Path

import jsonschema
import pytest

from diagnosis.campaign.spec import CampaignError, campaign_schema, load_campaign, loads_campaign

ROOT = Path(__file__).resolve().parent.parent
CAMPAIGNS = ROOT / "models" / "campaigns"
BASE = f"""format: hybond-campaign/1
model: {ROOT / 'models' / 'dc_motor_pump_tank.yaml'}
runs: 4
t_end: 2
dt: 1.0e-3
diagnosers:
  - {{name: hybond, method: default}}
"""


def problems(text: str):
    with pytest.raises(CampaignError) as exc:
        loads_campaign(text, file="c.yaml")
    return exc.value.problems


def test_minimal_campaign_is_fault_free():
    c = loads_campaign(BASE, file="c.yaml")
    assert c.runs == 4 and c.t_end == (2.0, 2.0) and c.fault_free == 1.0 and not c.classes
    assert c.inputs == [{}] and c.noise == [{}] and c.diagnosers[0].name == "hybond"


@pytest.mark.parametrize("path", sorted(CAMPAIGNS.glob("*.yaml")), ids=lambda p: p.name)
def test_bundled_campaigns_load_and_match_the_schema(path):
    from bondgraph.yamlio import load_yaml

    c = load_campaign(path)
    assert c.runs >= 1 and c.diagnosers and c.classes
    jsonschema.validate(_plain(load_yaml(path.read_text(), str(path))), campaign_schema())


def _plain(v):
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


def test_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(campaign_schema())


def test_unknown_key_with_suggestion_and_location():
    ps = problems(BASE + "rnus: 3\n")
    assert [p.code for p in ps] == ["C011"]
    assert ps[0].line == 8 and ps[0].column == 1 and "runs" in ps[0].hint


def test_every_problem_at_once_sorted_by_line():
    text = BASE.replace("runs: 4", "runs: -1").replace("dt: 1.0e-3", "dt: fast") + """noise:
  - {i: -0.1, speed: 0.2}
faults:
  onset: {uniform: [3, 1]}
  classes:
    - {kind: bais, output: i, magnitude: [0.1, 1]}
    - {kind: bias, output: z, magnitude: [0.1, 1]}
    - {kind: bias, output: i}
"""
    ps = problems(text)
    codes = [(p.line, p.code) for p in ps]
    assert codes == sorted(codes)
    got = {p.code for p in ps}
    assert {"C012", "C013", "C020", "C010"} <= got
    msgs = " | ".join(str(p) for p in ps)
    assert "c.yaml:3:" in msgs                        # runs
    assert "'bais' is not a kind of output fault" in msgs and "did you mean 'bias'" in msgs
    assert "unknown output 'z'" in msgs and "unknown output 'speed'" in msgs
    assert "needs 'magnitude'" in msgs and "high (1) is below low (3)" in msgs


def test_model_file_problems_are_reported_in_the_model_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: hybond/1\nelements: {R1: {type: X}}\n")
    ps = problems(BASE.replace(str(ROOT / "models" / "dc_motor_pump_tank.yaml"), str(bad)))
    assert ps[0].code == "C030" and any(p.file == str(bad) for p in ps[1:])


def test_a_model_or_scenario_is_not_a_campaign():
    ps = problems((ROOT / "models" / "dc_motor_pump_tank.yaml").read_text())
    assert "model file, not a campaign" in ps[0].message
    ps = problems((ROOT / "models" / "scenarios" / "paper_fault_free.yaml").read_text())
    assert "hybond-scenario file, not a campaign" in ps[0].message


def test_bounds_are_safe_expressions_of_t_end():
    c = loads_campaign(BASE + """faults:
  onset: {uniform: ["0.25*t_end", "t_end - 10*dt"]}
  classes: [{kind: stuck, output: l}]
""", file="c.yaml")
    assert c.onset.lo(8.0, 1e-3) == 2.0 and c.onset.hi(8.0, 1e-3) == pytest.approx(7.99)
    ps = problems(BASE + """faults:
  onset: {uniform: ["__import__('os')", "t_stop"]}
  classes: [{kind: stuck, output: l}]
""")
    assert any(p.code == "C013" and "onset" in str(p) or "__import__" in str(p) for p in ps)
    assert any("t_stop" in p.message for p in problems(BASE + """faults:
  onset: {uniform: [1, "t_stop"]}
  classes: [{kind: stuck, output: l}]
"""))


def test_magnitude_relative_to_noise_needs_noise_on_the_target():
    ps = problems(BASE + """noise: [{}, {i: 0.01}]
faults:
  onset: {uniform: [0.5, 1.5]}
  classes: [{kind: bias, output: [i, l], magnitude: {range: [1, 5], relative_to: noise}}]
""")
    assert ps[0].code == "C013" and "noise level 1 has no noise on i, l" in ps[0].message


def test_component_change_of_100_percent_down_is_refused_and_names_checked():
    ps = problems(BASE + """faults:
  onset: {uniform: [0.5, 1.5]}
  classes:
    - {kind: component, parameter: [Ra, Rx], magnitude: {range: [0.1, 1.0], relative_to: nominal}}
""")
    msgs = [p.message for p in ps]
    assert any("unknown parameter 'Rx'" in m for m in msgs)
    assert any("zero or negative" in m for m in msgs)


def test_diagnoser_settings_are_checked():
    ps = problems(BASE.replace("{name: hybond, method: default}",
                               "{name: hybond, method: magic, options: {persistance: 3}}"))
    assert any(p.code == "D003" for p in ps)
    ps = problems(BASE.replace("{name: hybond, method: default}",
                               "{name: hybond, options: {persistance: 3}, bank: {hold: zoh}}"))
    assert ps[0].code == "C011" and "persistence" in ps[0].hint
    c = loads_campaign(BASE.replace("{name: hybond, method: default}",
                                    "{name: h, thresholds: 0.1, bank: {hold: zoh}, "
                                    "options: {persistence: 5}}"), file="c.yaml")
    d = c.diagnosers[0]
    assert d.thresholds == 0.1 and d.bank == {"hold": "zoh"} and d.options == {"persistence": 5}
    ps = problems(BASE + "  - {name: hybond, method: paper}\n")
    assert "two diagnosers are named 'hybond'" in ps[0].message


def test_tolerances_for_every_parameter_declared_and_detectable_magnitudes():
    c = loads_campaign(BASE + """mismatch: {tolerances: {"*": 0.05, Ra: 0.01}}
""", file="c.yaml")
    assert c.tolerances["Ra"] == (-0.01, 0.01) and c.tolerances["J"] == (-0.05, 0.05)
    assert "Rh" not in c.tolerances             # derived: it follows its base parameters
    ps = problems(BASE + "mismatch: {tolerances: declared}\n")
    assert ps[0].code == "C013" and "declares no parameter tolerance" in ps[0].message
    faults = """faults:
  onset: {uniform: [0.5, 1.5]}
  classes: [{kind: bias, output: i, magnitude: {range: [1, 2], relative_to: detectable}}]
"""
    ps = problems(BASE + faults)
    assert ps[0].code == "C013" and "method 'robust'" in ps[0].message
    c = loads_campaign(BASE.replace("{name: hybond, method: default}",
                                    "{name: r, method: robust, options: {tolerance: 0.05}}")
                       + faults, file="c.yaml")
    assert c.classes[0].relative_to == "detectable" and c.diagnosers[0].options == {"tolerance": 0.05}
    assert c.diagnosers[0].roc is None
    ps = problems(BASE.replace("{name: hybond, method: default}", "{name: r, method: robust}")
                  + faults.replace("{kind: bias, output: i,", "{kind: component, parameter: Ra,"))
    assert ps[0].code == "C013" and "sign: positive" in ps[0].hint
    ps = problems(BASE.replace("{name: hybond, method: default}", "{name: h, roc: 3}"))
    assert ps[0].code == "C012" and "roc must be true or false" in ps[0].message
