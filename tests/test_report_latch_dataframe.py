"""Issue 14 leftovers pinned by tests: the residual figure shows that a detection
latches, and ``DiagnosisResult.to_dataframe`` is indexed by time."""
from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")


def _result(isolated):
    from diagnosis.result import DiagnosisResult

    N = 6
    alarms = np.zeros((N, 2), bool)
    alarms[2:, 0] = True  # omega faulty from t = 0.2 s on, the residual back to 0
    return DiagnosisResult(
        t=np.arange(N) * 0.1, residuals=np.zeros((N, 1, 2)), thresholds=np.ones((1, 2)),
        signatures=np.zeros((N, 1, 2), bool), alarms=alarms,
        mode_votes=np.zeros((N, 2), int), mode_estimate=["m"] * N, isolated=isolated,
        mode_names=["m"], output_names=["omega", "n"], monitored=np.ones((1, 2), bool),
        method="test")


def test_residual_figure_shows_the_latched_detection(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from diagnosis.report import plot_residuals

    seen = {}
    orig = plt.Figure.savefig

    def grab(fig, *a, **k):
        seen["axes"] = [([t.get_text() for t in ax.get_legend().get_texts()],
                         [p.get_x() for p in ax.patches]) for ax in fig.get_axes()]
        return orig(fig, *a, **k)

    monkeypatch.setattr(plt.Figure, "savefig", grab)
    plot_residuals(_result([(0.2, "omega")]), str(tmp_path / "r.png"))
    (omega_labels, omega_spans), (n_labels, n_spans) = seen["axes"]
    # the omega panel: a shaded span from the isolation time to the end, said latched
    assert any("latched" in s and "0.2" in s for s in omega_labels), omega_labels
    assert omega_spans and np.isclose(min(omega_spans), 0.2)
    # the n panel: never declared, nothing shaded, no latch in its legend
    assert not n_spans and not any("latched" in s for s in n_labels)


def test_diagnosis_result_dataframe_is_indexed_by_time():
    pytest.importorskip("pandas")
    res = _result([(0.2, "omega")])
    df = res.to_dataframe(true_modes=["m"] * 6)
    assert df.index.name == "t" and np.allclose(df.index, res.t)
    assert "t" not in df.columns
    assert {"r_m_omega", "r_m_n", "above_m_omega", "faulty_omega", "mode_estimate",
            "mode_true"} <= set(df.columns)
    assert df["faulty_omega"].tolist() == [False, False, True, True, True, True]
