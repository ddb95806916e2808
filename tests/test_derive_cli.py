"""``hybond derive``: formats, mode selection, exit codes, located errors."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bondgraph.cli import main

FIXTURES = Path(__file__).parent / "fixtures" / "derive"


def run(capsys, *argv):
    code = main(["derive", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_text_every_mode(capsys, paper_model_path):
    code, out, err = run(capsys, paper_model_path, "--states", "coenergy")
    assert code == 0 and not err
    assert "mode closed (coenergy states)" in out and "mode open (coenergy states)" in out
    assert "[k/J, -f/J, -r/J]" in out and "[0, r/Ch, -1/(Ch*Rh)]" in out


def test_json_has_names_and_numeric_matrices(capsys, paper_model_path):
    code, out, _ = run(capsys, paper_model_path, "--mode", "open", "--states", "coenergy",
                       "--format", "json")
    assert code == 0
    data = json.loads(out)
    (m,) = data["modes"]
    assert data["model"] == "dc_motor_pump_tank" and m["mode"] == "open"
    assert m["states"] == ["f_La", "f_J", "e_tank"] and m["outputs"] == ["i", "omega", "l"]
    A = np.array(m["A"])
    assert A.shape == (3, 3) and A[0, 0] == pytest.approx(-4 / 55e-3)
    assert A[2, 2] == pytest.approx(-1.0)     # -1/(Rh S) with Rh = R/(rho g) = 1
    assert m["symbolic"]["A"][1][2] == "-r/J" and m["input_values"] == {"U": 48.0}


def test_latex_and_expanded_parameters(capsys, paper_model_path):
    code, out, _ = run(capsys, paper_model_path, "--mode", "open", "--states", "coenergy",
                       "--format", "latex", "--expand-parameters")
    assert code == 0
    assert r"- \frac{Cy g \rho}{J}" in out and r"\begin{matrix}" in out


def test_numeric_text(capsys):
    code, out, _ = run(capsys, FIXTURES / "rc_ladder.yaml", "--numeric")
    assert code == 0 and "(energy states, numeric)" in out
    # energy states q: A = [[-(1/R1 + 1/R2)/C1, 1/(R2 C2)], [1/(R2 C1), -1/(R2 C2)]]
    #                    = [[-1500, 250], [500, -250]]
    assert "[[-1500.   250.]" in out and "[  500.  -250.]]" in out


def test_descriptor_json(capsys):
    code, out, _ = run(capsys, FIXTURES / "parallel_capacitors.yaml", "--format", "json",
                       "--descriptor", "--states", "coenergy")
    m = json.loads(out)["modes"][0]
    assert code == 0 and m["derivative_elements"] == ["C2"]
    assert m["E"] == [[pytest.approx(4.0)]] and m["symbolic"]["E"] == [["(C1 + C2)/C1"]]


def test_underivable_mode_is_a_located_error(capsys):
    path = FIXTURES / "source_on_capacitor.yaml"
    code, out, err = run(capsys, path)
    assert code == 2 and not out
    assert f"{path}:20:3:" in err and "time derivative of input 'U'" in err
    assert "Traceback" not in err


def test_unknown_mode(capsys, paper_model_path):
    code, _, err = run(capsys, paper_model_path, "--mode", "half_open")
    assert code == 2 and "unknown mode 'half_open'" in err and "closed, open" in err


def test_invalid_file_reports_problems(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: hybond/1\nname: x\nelements:\n  a: {type: Q}\nbonds: []\n")
    code, out, err = run(capsys, bad)
    assert code == 2 and str(bad) in err and "Traceback" not in err


def test_numeric_failure_is_reported_not_raised(capsys):
    path = FIXTURES / "zero_capacitance.yaml"
    for fmt in ("text", "json"):
        code, out, err = run(capsys, path, "--numeric", "--format", fmt)
        assert code == 2 and not out and "Traceback" not in err
        assert "(C = 0)" in err and "hint:" in err
