"""Trajectory export and pictures."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import bondgraph as bg
from bondgraph.faults import SensorDropout, SwitchStuck

PAPER = Path(__file__).resolve().parents[1] / "models" / "dc_motor_pump_tank.yaml"


@pytest.fixture(scope="module")
def tr():
    return bg.simulate(bg.load(PAPER), 5.0, 1e-2, faults=[SensorDropout("omega", start=1.0, end=2.0)])


def test_csv_round_trip_is_exact(tr, tmp_path):
    p = tr.to_csv(tmp_path / "r.csv")
    rows = list(csv.reader(p.open()))
    assert rows[0][-1] == "mode" and len(rows) == len(tr) + 1
    data = np.array([[float(v) for v in r[:-1]] for r in rows[1:]])
    np.testing.assert_array_equal(data[:, 0], tr.t)
    np.testing.assert_array_equal(data[:, 1:4], tr.x)
    np.testing.assert_array_equal(data[:, 5:8], tr.y)
    np.testing.assert_array_equal(data[:, 8:11], tr.y_measured)  # NaN compares equal here
    assert [r[-1] for r in rows[1:]] == list(tr.mode)


def test_dataframe(tr):
    # pandas is in the test extra: a missing pandas must fail here, not skip
    df = tr.to_dataframe()
    assert df.index.name == "t" and np.array_equal(df.index.to_numpy(), tr.t)
    assert list(df.columns) == ["f_La", "f_J", "e_tank", "U", "i", "omega", "l",
                                "i_measured", "omega_measured", "l_measured", "mode"]
    assert df["omega_measured"].isna().sum() == 100
    assert set(df["mode"]) == {"closed", "open"}


def test_column_lookup(tr):
    np.testing.assert_array_equal(tr.column("l"), tr.y[:, 2])
    np.testing.assert_array_equal(tr.column("e_tank"), tr.x[:, 2])
    np.testing.assert_array_equal(tr.column("U"), tr.u[:, 0])
    assert np.isnan(tr.column("omega", measured=True)[150])
    with pytest.raises(KeyError, match="no signal"):
        tr.column("h")
    assert tr.modes == ["closed", "open"]


def test_plot_returns_a_figure_with_mode_and_output_panels(tr):
    fig = tr.plot(zoom="l", bounds=[0.8, 1.5])
    axes = fig.get_axes()
    assert len(axes) == 5
    assert [t.get_text() for t in axes[0].get_yticklabels()] == ["closed", "open"]
    # units from the model's detectors
    assert axes[1].get_ylabel() == "i [A]" and axes[-1].get_ylabel() == "l [m] (zoom)"
    import matplotlib.pyplot as plt
    plt.close(fig)


def test_plot_shows_flow_mode_under_a_stuck_switch(tmp_path):
    t = bg.simulate(bg.load(PAPER), 10.0, 1e-2, faults=[SwitchStuck("valve", start=4.0)])
    fig = t.plot()
    labels = [l.get_label() for l in fig.get_axes()[0].get_lines()]
    assert labels == ["automaton mode", "flow mode"]
    import matplotlib.pyplot as plt
    plt.close(fig)
    p = tmp_path / "s.png"
    t.plot(p)
    assert p.read_bytes()[:4] == b"\x89PNG"
