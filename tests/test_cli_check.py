"""``hybond check``: summaries, located errors, exit status, JSON."""
from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from bondgraph.cli import main

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"
BAD = ROOT / "tests" / "fixtures" / "loader" / "bad_modes.yaml"


def test_valid_file_summary(capsys):
    assert main(["check", str(PAPER)]) == 0
    out = capsys.readouterr().out.strip()
    assert out == (f"{PAPER}: ok: dc_motor_pump_tank: 16 elements, 15 bonds, 2 modes, "
                   "3 storage elements")


def test_invalid_file_lists_every_problem_and_exits_2(capsys):
    assert main(["check", str(BAD)]) == 2
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 15 and lines[-1] == f"{BAD}: invalid: 14 problems"
    assert lines[0].startswith(f"{BAD}:19:3: M403 mode 'on' lists 'valve' twice (hint: ")
    for line in lines[:-1]:
        assert line.startswith(f"{BAD}:") and " M" in line and "(hint: " in line


def test_several_files_one_bad_exits_2(capsys):
    assert main(["check", str(PAPER), str(BAD), str(PAPER)]) == 2
    out = capsys.readouterr().out
    assert out.count(": ok: ") == 2 and "invalid: 14 problems" in out


def test_json(capsys):
    assert main(["check", "--format", "json", str(PAPER), str(BAD)]) == 2
    data = json.loads(capsys.readouterr().out)
    assert data["valid"] is False
    good, bad = data["files"]
    assert good["valid"] and good["elements"] == 16 and good["bonds"] == 15
    assert good["modes"] == ["closed", "open"] and good["storage_elements"] == ["La", "J", "tank"]
    assert good["outputs"] == ["i", "omega", "l"] and good["problems"] == []
    assert not bad["valid"] and len(bad["problems"]) == 14
    assert set(bad["problems"][0]) == {"file", "line", "column", "code", "message", "hint"}
    assert bad["problems"][0]["line"] == 19


def test_missing_file_is_invalid_input(capsys, tmp_path):
    assert main(["check", str(tmp_path / "nope.yaml")]) == 2
    assert "M000 cannot read file" in capsys.readouterr().out


def test_stdin(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdin", io.StringIO(PAPER.read_text()))
    assert main(["check", "-"]) == 0
    assert capsys.readouterr().out.startswith("-: ok: dc_motor_pump_tank")


def test_console_script_end_to_end():
    exe = Path(sys.executable).with_name("hybond")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bondgraph"]
    r = subprocess.run([*cmd, "check", str(BAD)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr + r.stdout
    assert f"{BAD}:26:48: M051 unknown output 'zz'" in r.stdout


def test_common_load_model_prints_problems(capsys):
    from bondgraph.cli._common import load_model
    assert load_model(str(BAD)) is None
    err = capsys.readouterr().err
    assert err.count("\n") == 14 and "M501 unknown initial mode 'of'" in err
    assert load_model(str(PAPER)).name == "dc_motor_pump_tank"


@pytest.mark.parametrize("fmt", ["text", "json"])
def test_all_bundled_models_check(fmt, capsys):
    paths = sorted(str(p) for p in (ROOT / "models").glob("*.yaml"))
    assert main(["check", "--format", fmt, *paths]) == 0
