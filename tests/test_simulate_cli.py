"""``hybond simulate``: CSV, plot, progress bar, exit codes."""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest

import bondgraph as bg
from bondgraph.cli import main
from bondgraph.cli.simulate import ProgressBar, guard_levels

ROOT = Path(__file__).resolve().parents[1]
BIAS = ROOT / "models" / "scenarios" / "paper_bias_y1.yaml"


def test_csv_and_plot(tmp_path, capsys):
    out, png = tmp_path / "run.csv", tmp_path / "run.png"
    assert main(["simulate", str(BIAS), "-o", str(out), "--plot", str(png), "--zoom", "l"]) == 0
    text = capsys.readouterr().out
    assert "paper_bias_y1: 10001 samples, 4 switches" in text and "bias on i" in text
    assert "t = 3.4230135" in text
    rows = list(csv.reader(out.open()))
    # units as the model declares them (U's from its parameter Ua); states have none
    assert rows[0] == ["t [s]", "f_La", "f_J", "e_tank", "U [V]", "i [A]", "omega [rad/s]",
                       "l [m]", "i_measured [A]", "omega_measured [rad/s]", "l_measured [m]",
                       "mode"]
    assert len(rows) == 10002
    data = np.array([[float(v) for v in r[:-1]] for r in rows[1:]])
    k = int(np.argmax(data[:, 0] >= 4.0))
    assert np.all(data[:k, 8] == data[:k, 5]) and np.allclose(data[k:, 8] - data[k:, 5], 0.5)
    assert {r[-1] for r in rows[1:]} == {"closed", "open"}
    assert png.stat().st_size > 20_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_overrides_and_quiet(capsys):
    assert main(["simulate", str(BIAS), "--t-end", "2", "--dt", "0.01", "-q"]) == 0
    assert capsys.readouterr().out == ""


def test_invalid_scenario_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: hybond-scenario/1\nmodel: x.yaml\nt_end: 1\ndt: 0.1\n")
    assert main(["simulate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2:8: S001" in err and "traceback" not in err.lower()


def test_zeno_exit_2(tmp_path, capsys):
    text = (ROOT / "models" / "dc_motor_pump_tank.yaml").read_text().replace('"l <= 0.8"', '"l < 1.5"')
    (tmp_path / "m.yaml").write_text(text)
    (tmp_path / "s.yaml").write_text("format: hybond-scenario/1\nmodel: m.yaml\nt_end: 10\ndt: 1e-3\n")
    assert main(["simulate", str(tmp_path / "s.yaml")]) == 2
    assert "Zeno" in capsys.readouterr().err


def test_bad_zoom(capsys):
    assert main(["simulate", str(BIAS), "--zoom", "h"]) == 2
    assert "not an output" in capsys.readouterr().err


def test_progress_bar_text():
    s = io.StringIO()
    bar = ProgressBar(stream=s, width=10, label="run ")
    for f in (0.0, 0.5, 0.5, 1.0):
        bar(f)
    text = s.getvalue()
    assert text.count("\r") == 3 and "[#####.....]  50%" in text and text.endswith("s\n")


def test_progress_flag_draws_on_stderr(capsys):
    assert main(["simulate", str(BIAS), "--progress", "--t-end", "1"]) == 0
    assert "100%" in capsys.readouterr().err


def test_guard_levels_of_the_paper():
    assert guard_levels(bg.load(ROOT / "models" / "dc_motor_pump_tank.yaml"), "l") == [0.8, 1.5]
    assert guard_levels(bg.load(ROOT / "models" / "dc_motor_pump_tank.yaml"), "i") == []


@pytest.mark.parametrize("fmt", ["svg"])
def test_plot_other_format(tmp_path, fmt):
    p = tmp_path / f"run.{fmt}"
    assert main(["simulate", str(BIAS), "--t-end", "1", "-q", "--plot", str(p)]) == 0
    assert p.read_text().lstrip().startswith("<?xml")


def test_output_over_an_input_file_is_refused(capsys):
    from bondgraph.cli import main

    scenario = ROOT / "models" / "scenarios" / "paper_fault_free.yaml"
    before = scenario.read_bytes()
    assert main(["simulate", str(scenario), "-o", str(scenario)]) == 2
    assert "refusing to write" in capsys.readouterr().err
    assert scenario.read_bytes() == before
