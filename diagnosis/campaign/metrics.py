"""Diagnosis metrics of an evaluation campaign (DXC'09), defined once.

Two layers:

* :func:`score_run` scores *one* run of *one* diagnoser: it compares what
  the diagnoser said (:class:`Verdict`: alarms, named candidates, mode
  estimate, per sample) with what happened (:class:`Truth`: the injected
  fault, its onset, the physical mode per sample) and returns a flat dict,
  one row of the campaign's result table;
* :func:`summarize`, :func:`confusion`, :func:`detection_curve`,
  :func:`smallest_detectable` and :func:`roc` aggregate those rows (a
  pandas DataFrame) overall or per group (fault class, magnitude bin, noise
  level, mismatch level).

Definitions (per run; ``t_f`` the fault onset, ``t_d`` the first indication)
------------------------------------------------------------------------
*Indication*: the first sample where the diagnoser raises any alarm
(``alarms[k].any()``) or the time of its first named candidate (an isolated
output, a discrete fault), whichever is earlier.

* **False positive** (fault-free run): any indication. **False-positive
  time**: seconds during which an alarm is raised (samples with any alarm
  times dt), DXC's "time of false positives".
* **Alarm before onset** (faulty run): ``t_d < t_f`` (DXC: a detection
  before the injection is a false positive, not a detection). Such a run is
  neither detected nor missed.
* **Missed detection** (false negative): a faulty run with no indication.
* **Detected**: a faulty run with ``t_d >= t_f``; **detection delay**
  ``t_d - t_f`` (DXC ``M_fd``). A sensor fault starting at ``t_f`` is seen
  from the first sample ``t_k >= t_f``: a detection on that sample has a
  delay in ``[0, dt)``, one sample late ``+dt``.
* **Isolation delay**: time from ``t_f`` to the first naming of the true
  candidate (DXC ``M_fi``), when that happens at or after ``t_f``.
* **Isolation, first named**: the earliest named candidate is the true one
  (and no alarm before onset). **Isolation, exact**: the set of every
  candidate named during the run is exactly ``{true}``.
* **Classification errors**: size of the symmetric difference between the
  final candidate set and the true set (DXC's classification errors /
  Kurtoglu's ``M_err``): a wrong extra candidate and a missing true one
  count one each.
* **Mode accuracy**: fraction of samples whose estimated mode is the
  *physical* mode: the switch configuration driving the dynamics (a stuck
  valve holds it; an undecided estimate, None, is wrong). Modes are compared
  as configurations (:func:`diagnosis.campaign.execute.configuration_name`);
  a stuck switch can put the plant in a configuration no declared mode has
  (a buck converter's transistor stuck on while the diode conducts): such a
  sample is right only for an estimate of that configuration.
  ``mode_accuracy_declared`` is the accuracy over the samples in a declared
  configuration and ``undeclared_fraction`` the share of the others
  (``Truth.declared`` given; NaN / 0 otherwise). **Re-identification time** after
  each physical switch at sample ``s``: ``t[k] - t[s]`` for the first ``k >=
  s`` with a correct estimate, before the next physical switch; a switch
  never re-identified in that interval counts as *not re-identified*.
* **Diagnosis flips**: the number of samples where the set of raised alarms
  differs from the previous sample's (the first sample compared with "no
  alarm"), DXC's count of changes of the diagnosis.
* **Mode changes**: changes of the mode estimate, beside the number of
  physical switches.
* **Isolation, right group** (``isolated_group``): the first named
  candidate is in the group of faults the signature matrix cannot tell
  apart from the true one (:mod:`~diagnosis.campaign.isolability`; for an
  isolable truth, the truth itself); ``isolable`` records whether the truth
  is isolable.
* **Size estimate** (``estimate``, ``estimate_error``): the diagnoser's
  estimate of the true candidate's size (``DiagnosisResult.estimates``)
  against the injected size, relative error.

Aggregates (per diagnoser and group): rates are fractions of the runs of the
right kind (false-alarm rate over fault-free runs, missed / detected /
early-alarm rates over faulty runs), delays as median and 95th percentile
(linear interpolation, :func:`numpy.percentile`) over the runs where the
delay exists.

References
----------
.. [1] T. Kurtoglu, S. Narasimhan, S. Poll, D. Garcia, L. Kuhn, J. de Kleer,
   A. van Gemund, A. Feldman, "Towards a framework for evaluating and
   comparing diagnosis algorithms", 20th International Workshop on Principles
   of Diagnosis (DX'09), Stockholm, 2009.
.. [2] DXC'09 Industrial Track, "Evaluation metrics" (detection time,
   isolation time, false positives and negatives, classification errors).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

__all__ = ["Truth", "Verdict", "score_run", "first_indication", "summarize", "confusion",
           "detection_curve", "smallest_detectable", "roc", "NONE", "SUMMARY_COLUMNS"]

#: Label of "no fault" (truth) and "nothing diagnosed" (verdict).
NONE = "none"


@dataclass
class Truth:
    """What happened in a run.

    Attributes
    ----------
    t : (N,) array
        Sample times, s (uniform).
    mode : sequence of str, length N
        Physical mode per sample (the mode driving the dynamics).
    label : str or None
        The injected fault's candidate label (``"sensor:i"``,
        ``"actuator:U"``, ``"component:Rh"``, ``"switch:valve"``); None for
        a fault-free run.
    onset : float or None
        Fault onset ``t_f``, s.
    declared : frozenset of str, optional
        The declared modes' names: a ``mode`` entry outside it is a
        configuration no declared mode has (a stuck switch's).
    """

    t: np.ndarray
    mode: Sequence
    label: str | None = None
    onset: float | None = None
    declared: frozenset | None = None


@dataclass
class Verdict:
    """What a diagnoser said about a run.

    Attributes
    ----------
    alarms : (N, m) bool array
        Alarms raised per sample (any column: "something is faulty").
    named : list of (float, str)
        Candidates named, in time order: ``(time, label)`` of the first
        naming of each label (isolated outputs ``"sensor:<output>"``,
        discrete faults ``"switch:<junction>"``, ...).
    mode_estimate : sequence of (str or None), length N
    """

    alarms: np.ndarray
    named: list = field(default_factory=list)
    mode_estimate: Sequence = ()


def first_indication(t: np.ndarray, alarms: np.ndarray, named: Sequence = ()) -> float | None:
    """Time of the first alarm or named candidate, None if there is none."""
    alarms = np.asarray(alarms, dtype=bool)
    rows = alarms.any(axis=1) if alarms.ndim == 2 else alarms
    first = None
    if rows.any():
        first = float(t[int(np.argmax(rows))])
    for time, _ in named:
        if first is None or time < first:
            first = float(time)
    return first


def _eps(t: np.ndarray) -> float:
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    return 1e-9 * dt


def _names(seq) -> np.ndarray:
    """Mode names as an object array of str (None kept): one conversion per distinct value."""
    arr = np.empty(len(seq), dtype=object)
    arr[:] = list(seq)
    if arr.size and not all(v is None or type(v) is str for v in set(arr.tolist())):
        arr[:] = [None if v is None else str(v) for v in arr]
    return arr


def _mode_scores(t: np.ndarray, true_mode: Sequence, est: Sequence, onset: float | None,
                 declared: frozenset | None = None) -> dict:
    true_arr = _names(true_mode)
    est_arr = _names(est)
    N = len(true_arr)
    if len(est_arr) != N:
        raise ValueError(f"{len(est_arr)} mode estimates for {N} samples")
    ok = est_arr == true_arr
    out: dict = {"mode_accuracy": float(ok.mean()) if N else np.nan}
    if declared is not None and N:
        names = set(true_arr.tolist())
        keep = {v: v in declared for v in names}
        dec = np.fromiter((keep[v] for v in true_arr.tolist()), dtype=bool, count=N)
        out["mode_accuracy_declared"] = float(ok[dec].mean()) if dec.any() else np.nan
        out["undeclared_fraction"] = float(1.0 - dec.mean())
    else:
        out["mode_accuracy_declared"] = out["mode_accuracy"]
        out["undeclared_fraction"] = 0.0
    if onset is not None:
        pre = t < onset - _eps(t)
        out["mode_accuracy_prefault"] = float(ok[pre].mean()) if pre.any() else np.nan
    else:
        out["mode_accuracy_prefault"] = out["mode_accuracy"]
    switches = np.flatnonzero(true_arr[1:] != true_arr[:-1]) + 1
    bounds = list(switches[1:]) + [N]
    reid = []
    missed = 0
    for s, nxt in zip(switches, bounds):
        hit = np.flatnonzero(ok[s:nxt])
        if hit.size:
            reid.append(float(t[s + hit[0]] - t[s]))
        else:
            missed += 1
    out["true_switches"] = int(switches.size)
    out["reid_times"] = reid
    out["reid_missed"] = missed
    out["reid_median"] = float(np.median(reid)) if reid else np.nan
    out["reid_max"] = float(np.max(reid)) if reid else np.nan
    out["mode_changes"] = int(np.count_nonzero(est_arr[1:] != est_arr[:-1]))
    return out


def score_run(truth: Truth, verdict: Verdict) -> dict:
    """Metrics of one run of one diagnoser (see the module docstring).

    Returns
    -------
    dict
        ``faulty``, ``indication`` (s or NaN), ``false_positive``,
        ``fp_time`` (s), ``alarm_before_onset``, ``detected``, ``missed``,
        ``detection_delay``, ``isolation_delay`` (s or NaN), ``first_named``,
        ``named`` (labels, time order), ``isolated_first``,
        ``isolated_exact``, ``classification_errors``, ``flips``,
        ``mode_accuracy``, ``mode_accuracy_prefault``, ``mode_accuracy_declared``,
        ``undeclared_fraction``, ``true_switches``,
        ``reid_times`` (list), ``reid_missed``, ``reid_median``,
        ``reid_max``, ``mode_changes``. Booleans of the kind that does not
        apply (detection on a fault-free run...) are False, delays NaN.
    """
    t = np.asarray(truth.t, dtype=float)
    alarms = np.asarray(verdict.alarms, dtype=bool)
    if alarms.ndim == 1:
        alarms = alarms[:, None]
    if alarms.shape[0] != len(t):
        raise ValueError(f"alarms have {alarms.shape[0]} rows for {len(t)} samples")
    named = sorted(((float(a), str(b)) for a, b in verdict.named), key=lambda p: p[0])
    eps = _eps(t)
    t_d = first_indication(t, alarms, named)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    faulty = truth.label is not None
    onset = cast(float, truth.onset)  # set whenever label is (a fault-free run reads no onset)
    labels = []
    for _, lab in named:
        if lab not in labels:
            labels.append(lab)
    out: dict = {"faulty": faulty, "indication": np.nan if t_d is None else t_d,
                 "named": labels, "first_named": labels[0] if labels else NONE}
    out["fp_time"] = float(np.count_nonzero(alarms.any(axis=1)) * dt) if not faulty else np.nan
    out["false_positive"] = (not faulty) and t_d is not None
    early = faulty and t_d is not None and t_d < onset - eps
    out["alarm_before_onset"] = bool(early)
    out["detected"] = bool(faulty and t_d is not None and not early)
    out["missed"] = bool(faulty and t_d is None)
    out["detection_delay"] = (cast(float, t_d) - onset) if out["detected"] else np.nan
    iso = np.nan
    if faulty:
        for time, lab in named:
            if lab == truth.label and time >= onset - eps:
                iso = time - onset
                break
    out["isolation_delay"] = iso
    truth_set = {truth.label} if faulty else set()
    out["isolated_first"] = bool(faulty and not early and labels and labels[0] == truth.label)
    out["isolated_exact"] = bool(faulty and set(labels) == truth_set)
    out["classification_errors"] = len(set(labels) ^ truth_set)
    prev = np.vstack([np.zeros((1, alarms.shape[1]), dtype=bool), alarms[:-1]])
    out["flips"] = int(np.count_nonzero(np.any(alarms != prev, axis=1)))
    out.update(_mode_scores(t, truth.mode, verdict.mode_estimate, truth.onset, truth.declared))
    return out


# -- aggregates over runs (pandas) ----------------------------------------
#: Columns of :func:`summarize`, in order.
SUMMARY_COLUMNS = ["runs", "fault_free", "false_alarm_rate", "fp_time_mean", "faulty",
                   "alarm_before_onset_rate", "missed_rate", "detection_rate",
                   "detection_delay_median", "detection_delay_p95", "isolation_delay_median",
                   "isolation_delay_p95", "isolation_first", "isolation_exact",
                   "classification_errors_mean", "mode_accuracy", "reid_median", "reid_p95",
                   "reid_missed_rate", "flips_mean", "isolation_group", "detectable_runs",
                   "missed_detectable_rate", "estimated_rate", "estimate_error_median",
                   "estimate_within_10"]


def _pct(values, q: float) -> float:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return float(np.percentile(v, q)) if v.size else np.nan


def _rate(mask) -> float:
    mask = np.asarray(mask, dtype=bool)
    return float(mask.mean()) if mask.size else np.nan


def _summary_row(g) -> dict:
    ff = g[~g["faulty"].astype(bool)]
    fy = g[g["faulty"].astype(bool)]
    reid = [x for lst in g["reid_times"] for x in (lst or [])]
    n_sw = int(g["true_switches"].sum())
    return {
        "runs": len(g), "fault_free": len(ff),
        "false_alarm_rate": _rate(ff["false_positive"]),
        "fp_time_mean": float(ff["fp_time"].mean()) if len(ff) else np.nan,
        "faulty": len(fy),
        "alarm_before_onset_rate": _rate(fy["alarm_before_onset"]),
        "missed_rate": _rate(fy["missed"]),
        "detection_rate": _rate(fy["detected"]),
        "detection_delay_median": _pct(fy["detection_delay"], 50),
        "detection_delay_p95": _pct(fy["detection_delay"], 95),
        "isolation_delay_median": _pct(fy["isolation_delay"], 50),
        "isolation_delay_p95": _pct(fy["isolation_delay"], 95),
        "isolation_first": _rate(fy["isolated_first"]),
        "isolation_exact": _rate(fy["isolated_exact"]),
        "classification_errors_mean": float(g["classification_errors"].mean()),
        "mode_accuracy": float(g["mode_accuracy"].mean()),
        "reid_median": _pct(reid, 50), "reid_p95": _pct(reid, 95),
        "reid_missed_rate": (float(g["reid_missed"].sum()) / n_sw) if n_sw else np.nan,
        "flips_mean": float(g["flips"].mean()),
        "isolation_group": _rate(fy["isolated_group"]) if "isolated_group" in fy else np.nan,
        **_detectable_scores(fy),
    }


def _detectable_scores(fy) -> dict:
    """Missed detections at or above the minimal detectable size, and size estimates.

    ``detectable_runs``: faulty runs whose size is at least the minimal
    detectable size the campaign's robust diagnoser reported
    (``size_ratio >= 1``), plus the runs without a ratio (stuck, dropout,
    switch, and classes the diagnoser reports no size for: every such run
    counts); ``missed_detectable_rate``: the
    missed share of those. ``estimated_rate``: faulty runs with a size whose
    true candidate got a size estimate; ``estimate_error_median`` (relative);
    ``estimate_within_10``: share of bias and component runs of at least
    twice the minimal detectable size (all bias/component runs when no size
    was reported) whose estimate is within 10 % of the injected size.
    """
    out = {"detectable_runs": 0, "missed_detectable_rate": np.nan, "estimated_rate": np.nan,
           "estimate_error_median": np.nan, "estimate_within_10": np.nan}
    if not len(fy) or "size_ratio" not in fy:
        return out
    ratio = fy["size_ratio"].astype(float)
    sized = fy["true_size"].notna() if "true_size" in fy else ratio.notna()
    above = (ratio >= 1.0) | ratio.isna()
    out["detectable_runs"] = int(above.sum())
    out["missed_detectable_rate"] = _rate(fy.loc[above, "missed"])
    if "estimate_error" in fy and fy["estimate_error"].notna().any():
        # (a diagnoser that never estimates a size gets no estimate figures at all)
        err = fy["estimate_error"].astype(float)
        out["estimated_rate"] = _rate(err[sized].notna())
        out["estimate_error_median"] = _pct(err, 50)
        kind = fy["kind"].astype(str)
        big = kind.isin(["bias", "component"]) & sized & ((ratio >= 2.0) | ratio.isna())
        if big.any():
            out["estimate_within_10"] = float((err[big] <= 0.1).mean())
    return out


def summarize(df, by: str | Sequence[str] | None = None):
    """Aggregate metrics per diagnoser (and per ``by`` group), one row each.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per (run, diagnoser): the columns of :func:`score_run`, a
        ``diagnoser`` column and the grouping columns.
    by : str or list of str, optional
        Extra grouping columns (``"fault_class"``, ``"noise"``,
        ``"mismatch"``, ``"magnitude_bin"``...).

    Returns
    -------
    pandas.DataFrame
        Index: ``diagnoser`` (+ ``by``); columns :data:`SUMMARY_COLUMNS`.
    """
    import pandas as pd

    keys = ["diagnoser"] + ([by] if isinstance(by, str) else list(by or []))
    rows = []
    for key, g in df.groupby(keys, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        rows.append(dict(zip(keys, key)) | _summary_row(g))
    out = pd.DataFrame(rows, columns=keys + SUMMARY_COLUMNS)
    return out.set_index(keys)


def confusion(df, diagnoser: str):
    """Confusion matrix true label -> first named candidate (counts).

    Rows: the true label (:data:`NONE` for fault-free runs); columns: the
    first candidate the diagnoser named (:data:`NONE` when it named nothing;
    a run with an alarm but no named candidate is ``"alarm"``).
    """
    import pandas as pd

    g = df[df["diagnoser"] == diagnoser]
    true = g["label"].fillna(NONE).astype(str)
    diag = g["first_named"].astype(str).where(
        (g["first_named"] != NONE) | g["indication"].isna(), "alarm")
    tab = pd.crosstab(true, diag)
    rows = sorted(tab.index, key=lambda s: (s != NONE, s))
    cols = sorted(set(tab.columns) | set(rows) - {"alarm"},
                  key=lambda s: (s == "alarm", s != NONE, s))
    return tab.reindex(index=rows, columns=cols, fill_value=0)


def detection_curve(df, bins: int = 5):
    """Detection probability against fault magnitude, per diagnoser and fault class.

    Magnitudes (``magnitude``: the size drawn, in the class's own unit) are
    split into ``bins`` equal-width bins over the class's drawn range.

    Returns
    -------
    pandas.DataFrame
        Columns ``diagnoser, fault_class, bin_low, bin_high, runs,
        detected, probability`` (``detected / runs``; alarms before onset
        count as not detected).
    """
    import pandas as pd

    fy = df[df["faulty"].astype(bool) & df["magnitude"].notna()]
    rows = []
    for (dg, cls), g in fy.groupby(["diagnoser", "fault_class"], sort=True):
        mags = g["magnitude"].to_numpy(dtype=float)
        lo, hi = float(mags.min()), float(mags.max())
        edges = np.linspace(lo, hi if hi > lo else lo + 1.0, bins + 1)
        idx = np.clip(np.searchsorted(edges, mags, side="right") - 1, 0, bins - 1)
        det = g["detected"].to_numpy(dtype=bool)
        for b in range(bins):
            sel = idx == b
            n = int(sel.sum())
            rows.append({"diagnoser": dg, "fault_class": cls, "bin_low": edges[b],
                         "bin_high": edges[b + 1], "runs": n, "detected": int(det[sel].sum()),
                         "probability": float(det[sel].mean()) if n else np.nan})
    return pd.DataFrame(rows, columns=["diagnoser", "fault_class", "bin_low", "bin_high", "runs",
                                       "detected", "probability"])


def smallest_detectable(curve, target: float = 0.9):
    """Smallest detectable fault per diagnoser and class from a :func:`detection_curve`.

    The lower edge of the lowest magnitude bin from which every (non-empty)
    bin has a detection probability of at least ``target``; NaN when even
    the largest bin does not reach it.
    """
    import pandas as pd

    rows = []
    for (dg, cls), g in curve.groupby(["diagnoser", "fault_class"], sort=True):
        g = g[g["runs"] > 0].sort_values("bin_low")
        ok = (g["probability"] >= target).to_numpy()
        low = np.nan
        for k in range(len(ok) - 1, -1, -1):
            if not ok[k]:
                break
            low = float(g["bin_low"].iloc[k])
        rows.append({"diagnoser": dg, "fault_class": cls, "smallest_detectable": low})
    return pd.DataFrame(rows, columns=["diagnoser", "fault_class", "smallest_detectable"])


def roc(indications, runs):
    """False-alarm rate and detection rate per diagnoser and threshold scale.

    Parameters
    ----------
    indications : pandas.DataFrame
        Columns ``run, diagnoser, scale, indication`` (first indication time
        with the thresholds times ``scale``; NaN for none).
    runs : pandas.DataFrame
        Columns ``run, onset`` (NaN for fault-free runs).

    Returns
    -------
    pandas.DataFrame
        ``diagnoser, scale, false_alarm_rate, detection_rate`` (a point of
        the ROC curve per scale; detection as in :func:`score_run`: an
        indication at or after the onset).
    """
    import pandas as pd

    m = indications.merge(runs[["run", "onset"]], on="run", how="left")
    rows = []
    for (dg, s), g in m.groupby(["diagnoser", "scale"], sort=True):
        ff = g[g["onset"].isna()]
        fy = g[g["onset"].notna()]
        ind, on = fy["indication"].to_numpy(float), fy["onset"].to_numpy(float)
        det = np.isfinite(ind) & (ind >= on - 1e-12)
        rows.append({"diagnoser": dg, "scale": float(s),
                     "false_alarm_rate": _rate(ff["indication"].notna()),
                     "detection_rate": float(det.mean()) if len(fy) else np.nan})
    return pd.DataFrame(rows, columns=["diagnoser", "scale", "false_alarm_rate", "detection_rate"])
