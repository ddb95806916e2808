"""Units on axes and in CSV headers, the drawing's colour legend, bounded derive output."""
from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

import numpy as np
import bondgraph as bg
from bondgraph.cli import main
from bondgraph.draw import draw
from bondgraph.units import label, signal_units

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"
sys.path.insert(0, str(ROOT / "benchmarks"))


def test_units_come_from_detectors_sources_parameters_and_signals():
    m = bg.load(PAPER)
    assert signal_units(m) == {"U": "V", "i": "A", "omega": "rad/s", "l": "m"}
    servo = bg.load(ROOT / "models" / "hydraulic_servo.yaml")
    assert signal_units(servo)["p"] == "Pa"
    sig = bg.loads("""
format: hybond/1
name: sig
elements:
  V: {type: MSe, value: K*w}
  s: {type: "1"}
  R: {type: R, value: 1}
  i: {type: Df}
parameters: {K: 2}
signals: {w: {unit: rad/s}}
bonds: [V -> s, s -> R, s -> i]
""")
    assert signal_units(sig) == {"w": "rad/s"}
    assert label("omega", {"omega": "rad/s"}) == "omega [rad/s]"
    assert label("x", {}) == "x" and label("y_measured", {"y": "V"}, "y") == "y_measured [V]"


def test_report_csvs_and_residual_axes_carry_units(tmp_path):
    from diagnosis.report import plot_residuals, write_csvs
    from diagnosis.result import DiagnosisResult

    N = 5
    res = DiagnosisResult(
        t=np.arange(N) * 0.1, residuals=np.zeros((N, 1, 2)), thresholds=np.ones((1, 2)),
        signatures=np.zeros((N, 1, 2), bool), alarms=np.zeros((N, 2), bool),
        mode_votes=np.zeros((N, 2), int), mode_estimate=["m"] * N, isolated=[],
        mode_names=["m"], output_names=["omega", "n"], monitored=np.ones((1, 2), bool),
        method="test")
    write_csvs(res, str(tmp_path), units={"omega": "rad/s"})
    head = next(csv.reader((tmp_path / "residuals.csv").open()))
    assert head == ["t [s]", "r_m_omega [rad/s]", "r_m_n"]
    head = next(csv.reader((tmp_path / "decisions.csv").open()))
    assert head[0] == "t [s]" and head[1:3] == ["faulty_omega", "faulty_n"]
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    seen = {}
    orig = plt.Figure.savefig

    def grab(fig, *a, **k):
        seen["labels"] = [ax.get_ylabel() for ax in fig.get_axes()]
        return orig(fig, *a, **k)
    plt.Figure.savefig = grab
    try:
        plot_residuals(res, str(tmp_path / "r.png"), units={"omega": "rad/s"})
    finally:
        plt.Figure.savefig = orig
    assert seen["labels"] == ["r11 (omega) [rad/s]", "r12 (n)"]


def test_legend_explains_the_colours_used(tmp_path):
    m = bg.load(ROOT / "models" / "drivetrain_clutch.yaml")
    texts = lambda fig: [t.get_text() for t in fig.axes[0].get_legend().get_texts()]  # noqa: E731
    # open: the clutch junction is off (grey, dashed); engaged: J2 in derivative causality
    assert texts(draw(m, "open")) == ["off in mode open"]
    assert texts(draw(m, "engaged")) == ["causality warning"]
    # nothing to explain: no legend; legend=False: none either
    rlc = bg.load(ROOT / "models" / "series_rlc.yaml")
    assert draw(rlc).axes[0].get_legend() is None
    assert draw(m, "open", legend=False).axes[0].get_legend() is None


def test_derive_text_of_a_large_model_is_bounded(tmp_path, capsys, monkeypatch):
    from bench_derive_hybond import ladder_yaml

    import bondgraph.cli.derive as D

    path = tmp_path / "ladder.yaml"
    path.write_text(ladder_yaml(40, output=True))
    monkeypatch.setattr(D, "MAX_ENTRIES", 50)
    t0 = time.process_time()
    assert main(["derive", str(path)]) == 0
    out = capsys.readouterr().out
    assert time.process_time() - t0 < 30
    assert "A (80x80, 198 nonzero entries):" in out
    assert "A[p_L_1, p_L_1] = -R_1/L_1" in out and "148 more nonzero entries of A" in out
    assert out.count("\n") < 4 * 50 + 20
    assert main(["derive", "--format", "latex", str(path)]) == 0
    tex = capsys.readouterr().out
    assert "\\begin{align*}" in tex and "148 more nonzero entries of A" in tex
    # a small model keeps the dense matrices
    assert main(["derive", str(PAPER), "--mode", "open"]) == 0
    assert "A (3x3):" in capsys.readouterr().out


def test_entry_summary_stops_early():
    import sympy

    from bondgraph.cli.derive import MAX_NODES, _entry
    x = sympy.Symbol("x")
    big = sympy.Add(*[x ** k for k in range(MAX_NODES)], evaluate=False)
    assert _entry(big).startswith("<expression of more than")
    assert _entry(x + 1) == "x + 1"
