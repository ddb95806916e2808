"""``hybond diagnose`` and ``hybond observer-bg``."""
import json
import os

import pytest

import bondgraph
from bondgraph.cli import main

ROOT = os.path.join(os.path.dirname(__file__), "..")
SCEN = os.path.join(ROOT, "models", "scenarios")
MODEL = os.path.join(ROOT, "models", "dc_motor_pump_tank.yaml")
PAPER = ["--poles=-70+1j,-70-1j,-70", "--thresholds", "0.03,0.1,0.03"]


def test_diagnose_bias_report(tmp_path, capsys):
    out = tmp_path / "rep"
    code = main(["diagnose", os.path.join(SCEN, "paper_bias_y1.yaml"), *PAPER,
                 "--report", str(out), "--check"])
    text = capsys.readouterr().out
    assert code == 1                                   # a fault was found, --check
    assert "faulty output i from t = 4.002 s" in text
    assert "injected bias on i at t = 4 s: detected after 0.002 s" in text
    for name in ("residuals.png", "sensor_signature.png", "mode_signature.png", "modes.png"):
        assert (out / name).stat().st_size > 10_000
    d = json.loads((out / "summary.json").read_text())
    assert [x["output"] for x in d["isolated"]] == ["i"]
    assert d["faults"][0]["delay"] == pytest.approx(0.002, abs=1e-9)
    assert d["mode_accuracy"] >= 0.99 and d["thresholds_source"] == "given"


def _without_diagnosis(src, tmp_path):
    """A copy of a bundled scenario without its ``diagnosis:`` section."""
    text = open(src).read().split("\ndiagnosis:")[0] + "\n"
    text = text.replace("model: ../dc_motor_pump_tank.yaml", f"model: {os.path.abspath(MODEL)}")
    out = tmp_path / os.path.basename(src)
    out.write_text(text)
    return str(out)


def test_bundled_paper_scenarios_carry_the_paper_settings(capsys):
    # hybond diagnose reproduces the paper without flags: Eq. (23) poles, Table 4
    code = main(["diagnose", os.path.join(SCEN, "paper_bias_y1.yaml"), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["thresholds_source"] == "given"
    assert d["poles"] == ["(-70+1j)", "(-70-1j)", "(-70+0j)"]
    assert [x["output"] for x in d["isolated"]] == ["i"]
    assert d["isolated"][0]["time"] == pytest.approx(4.002, abs=1e-9)
    # switches dated at their onset (the rewind's estimate, refined inside the
    # straddled interval: 0.9997 when restarted at the sample); 0.9985 as
    # decided live (0.9967 before the refinement: the right restart explains
    # the new mode's samples sooner)
    assert d["mode_accuracy"] == pytest.approx(0.9999, abs=5e-5)
    assert d["mode_accuracy_causal"] == pytest.approx(0.9985, abs=5e-5)


def test_diagnose_learns_thresholds_json(tmp_path, capsys):
    scen = _without_diagnosis(os.path.join(SCEN, "paper_fault_free.yaml"), tmp_path)
    code = main(["diagnose", scen, "--json", "--poles=-70+1j,-70-1j,-70", "--check"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    # the method is named for what it does (issue 9, item 4), never "default"
    assert d["method"] == "rewind" and d["thresholds_source"] == "learnt from a fault-free run"
    assert d["isolated"] == [] and d["mode_accuracy"] >= 0.99
    # the paper's rules with the same tight thresholds blame the level sensor
    # right after a switch (both level observers leave their bands at once)
    main(["diagnose", scen, "--json", "--poles=-70+1j,-70-1j,-70", "--method", "paper"])
    d = json.loads(capsys.readouterr().out)
    assert d["isolated"] and d["isolated"][0]["output"] == "l"


def test_diagnose_scenario_settings_and_errors(tmp_path, capsys):
    good = tmp_path / "s.yaml"
    good.write_text(f"""format: hybond-scenario/1
model: {MODEL}
t_end: 1.0
dt: 1.0e-3
diagnosis:
  poles: ["-70+1j", "-70-1j", -70]
  thresholds: {{i: 0.03, omega: 0.1, l: 0.03}}
""")
    assert main(["diagnose", str(good)]) == 0
    assert "thresholds given" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"""format: hybond-scenario/1
model: {MODEL}
t_end: 1.0
dt: 1.0e-3
diagnosis:
  poles: [-70, "fast", -70]
  method: clever
""")
    assert main(["diagnose", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:6:17:" in err and "'fast' is not a number" in err
    bad.write_text(bad.read_text().replace("poles", "pols"))
    assert main(["diagnose", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'pols'" in err and f"{bad}:6:3:" in err
    assert main(["diagnose", str(good), "--thresholds", "0.03,x"]) == 2
    assert "cannot read thresholds" in capsys.readouterr().err


def test_observer_bg_command(tmp_path, capsys):
    out = tmp_path / "obs.yaml"
    assert main(["observer-bg", MODEL, "--mode", "closed", "--output", "omega",
                 "--poles=-70+1j,-70-1j,-70", "-o", str(out)]) == 0
    assert "L = [-0.0295605, 131.226, -13.002]" in capsys.readouterr().out
    og = bondgraph.load(str(out))
    ss = bondgraph.derive_state_space(og, "closed", states="coenergy")
    assert ss.inputs == ["U", "omega_meas"]
    assert main(["observer-bg", MODEL, "--output", "7", "--poles=-1,-2,-3"]) == 2
    assert "out of range" in capsys.readouterr().err
    assert main(["observer-bg", MODEL, "--output", "0", "--poles=-1,-2"]) == 2
    assert "2 poles given for 3 states" in capsys.readouterr().err


def test_observer_bg_never_overwrites_a_model_file(tmp_path, capsys):
    from pathlib import Path

    from bondgraph.cli import main

    model = Path(__file__).resolve().parents[1] / "models" / "dc_motor_pump_tank.yaml"
    before = model.read_bytes()
    args = ["observer-bg", str(model), "--mode", "closed", "--output", "0", "--poles=-70+1j,-70-1j,-70"]
    assert main(args + ["-o", str(model)]) == 2
    assert model.read_bytes() == before
    assert main(args + ["-o", str(model), "--force"]) == 2          # the input: never
    assert model.read_bytes() == before
    existing = tmp_path / "mine.yaml"
    existing.write_text("# my notes\n")
    assert main(args + ["-o", str(existing)]) == 2
    assert existing.read_text() == "# my notes\n"
    assert "--force" in capsys.readouterr().err
    assert main(args + ["-o", str(existing), "--force"]) == 0
    assert "format: hybond/1" in existing.read_text()
