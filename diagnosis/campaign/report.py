"""The report of a campaign: Markdown tables and PNG plots in the output directory.

``report.md`` holds the metric tables (overall, per fault class, per noise
level, per mismatch level), the smallest detectable fault per class and
links to the plots: ``confusion.png`` (true -> first named candidate, one
heat map per diagnoser), ``detection_vs_magnitude.png`` (one panel per fault
class with a magnitude), ``roc.png`` (detection rate against false-alarm
rate over the threshold scales), ``delays.png`` (detection, isolation and
mode re-identification delays).
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import confusion, detection_curve, roc, smallest_detectable

__all__ = ["write_report", "markdown_tables", "TABLE_COLUMNS"]

#: Columns of the report's tables: (summary column, header, format).
TABLE_COLUMNS = [
    ("runs", "runs", "d"), ("false_alarm_rate", "false alarms", "%"),
    ("fp_time_mean", "FP time (s)", "s"), ("alarm_before_onset_rate", "alarm before onset", "%"),
    ("missed_rate", "missed", "%"), ("detection_rate", "detected", "%"),
    ("detection_delay_median", "det. delay med (s)", "s"),
    ("detection_delay_p95", "det. delay p95 (s)", "s"),
    ("isolation_first", "isolated (first)", "%"), ("isolation_exact", "isolated (exact)", "%"),
    ("isolation_delay_median", "iso. delay med (s)", "s"), ("mode_accuracy", "mode acc.", "%"),
    ("reid_median", "re-id med (s)", "s"), ("flips_mean", "flips", "f"),
]

#: Columns of the robustness table (issue 11's criteria), per fault class.
ROBUST_COLUMNS = [
    ("runs", "runs", "d"), ("false_alarm_rate", "false alarms", "%"),
    ("alarm_before_onset_rate", "alarm before onset", "%"), ("missed_rate", "missed", "%"),
    ("detectable_runs", "runs >= detectable", "d"),
    ("missed_detectable_rate", "missed >= detectable", "%"),
    ("isolation_first", "isolated (first)", "%"), ("isolation_group", "right group", "%"),
    ("mode_accuracy", "mode acc.", "%"), ("estimated_rate", "size estimated", "%"),
    ("estimate_error_median", "size error med", "%"),
    ("estimate_within_10", "size within 10 %", "%"),
]


def _fmt(v, how: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if how == "d":
        return f"{int(v)}"
    if how == "%":
        return f"{100 * v:.1f} %"
    if how == "s":
        return f"{v:.3g}"
    return f"{v:.2f}"


def _table(summary, cols=TABLE_COLUMNS) -> str:
    keys = list(summary.index.names)
    head = "| " + " | ".join(keys + [h for _, h, _ in cols]) + " |"
    sep = "|" + "|".join(["---"] * len(keys) + ["---:"] * len(cols)) + "|"
    lines = [head, sep]
    for idx, row in summary.iterrows():
        idx = idx if isinstance(idx, tuple) else (idx,)
        lines.append("| " + " | ".join([str(i) for i in idx] + [_fmt(row[c], f) for c, _, f in cols])
                     + " |")
    return "\n".join(lines)


def markdown_tables(results) -> dict[str, str]:
    """The report's tables as Markdown: ``overall``, ``fault_class``, ``noise``, ``mismatch``."""
    df = results.results
    out = {"overall": _table(results.summary())}
    for by in ("fault_class", "noise", "mismatch"):
        if by in df and df[by].nunique() > 1:
            out[by] = _table(results.summary(by))
    if "size_ratio" in df and ("isolated_group" in df or "estimate_error" in df):
        out["robustness"] = _table(results.summary(["fault_class", "isolable"]), ROBUST_COLUMNS)
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _confusion_png(results, path: Path) -> None:
    plt = _plt()
    ds = results.diagnosers
    tabs = [confusion(results.results, d) for d in ds]
    w = max(4.0, 0.55 * max(t.shape[1] for t in tabs) + 2.5)
    h = max(3.5, 0.45 * max(t.shape[0] for t in tabs) + 2.0)
    fig, axes = plt.subplots(1, len(ds), figsize=(w * len(ds), h), squeeze=False)
    for ax, d, tab in zip(axes[0], ds, tabs):
        M = tab.to_numpy(dtype=float)
        share = M / np.maximum(M.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, cmap="Blues", vmin=0, vmax=1, aspect="auto")
        for i in range(M.shape[0]):
            for j in range(M.shape[1]):
                if M[i, j]:
                    ax.text(j, i, f"{int(M[i, j])}", ha="center", va="center", fontsize=8,
                            color="white" if share[i, j] > 0.6 else "black")
        ax.set_xticks(range(M.shape[1]), tab.columns, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(M.shape[0]), tab.index, fontsize=8)
        ax.set_xlabel("first candidate named")
        ax.set_ylabel("injected fault")
        ax.set_title(d)
    fig.suptitle("Confusion: injected fault -> first candidate named (counts; colour: row share)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _detection_png(results, path: Path, bins: int) -> bool:
    plt = _plt()
    curve = detection_curve(results.results, bins=bins)
    if curve.empty:
        return False
    classes = list(dict.fromkeys(curve["fault_class"]))
    units = (results.results.dropna(subset=["magnitude"]).groupby("fault_class")["relative_to"]
             .first().to_dict())
    n = len(classes)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, cls in zip(axes.ravel(), classes):
        g = curve[curve["fault_class"] == cls]
        for d in results.diagnosers:
            gd = g[(g["diagnoser"] == d) & (g["runs"] > 0)]
            mid = 0.5 * (gd["bin_low"] + gd["bin_high"])
            ax.plot(mid, gd["probability"], "o-", label=d)
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(cls, fontsize=10)
        unit = units.get(cls) or "absolute"
        ax.set_xlabel(f"magnitude ({unit})", fontsize=9)
        ax.set_ylabel("P(detect)", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Detection probability against fault magnitude")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _roc_png(results, path: Path) -> bool:
    if results.indications.empty:
        return False
    plt = _plt()
    r = roc(results.indications, results.runs)
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    for d in results.diagnosers:
        g = r[r["diagnoser"] == d].sort_values("scale")
        ax.plot(g["false_alarm_rate"], g["detection_rate"], "o-", label=d)
        for _, row in g.iterrows():
            ax.annotate(f"x{row['scale']:g}", (row["false_alarm_rate"], row["detection_rate"]),
                        textcoords="offset points", xytext=(4, -10), fontsize=7)
    ax.plot([0, 1], [0, 1], color="0.8", lw=0.8, ls="--")
    ax.set_xlim(-0.03, 1.03)
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("false-alarm rate (fault-free runs)")
    ax.set_ylabel("detection rate (faulty runs)")
    ax.set_title("ROC over the threshold scale")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _delays_png(results, path: Path) -> None:
    plt = _plt()
    df = results.results
    what = [("detection_delay", "detection delay (s)"), ("isolation_delay", "isolation delay (s)"),
            ("reid_times", "mode re-identification (s)")]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, (col, label) in zip(axes, what):
        vals: dict[str, np.ndarray] = {}
        for d in results.diagnosers:
            g = df[df["diagnoser"] == d][col]
            v = [x for lst in g for x in lst] if col == "reid_times" else list(g.dropna())
            vals[d] = np.asarray([x for x in v if np.isfinite(x)], dtype=float)
        allv = np.concatenate(list(vals.values())) if vals else np.array([])
        if allv.size:
            # the axis follows the data (micro-seconds on a converter, seconds on tanks)
            hi = float(np.percentile(allv, 99)) or float(allv.max()) or 1.0
            edges = np.linspace(0, hi, 31)
            for d, arr in vals.items():
                ax.hist(np.clip(arr, 0, hi), bins=edges, histtype="step", lw=1.5,
                        label=f"{d} (n={arr.size})")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "none", ha="center", transform=ax.transAxes)
        ax.set_xlabel(label + " (clipped at p99)")
        ax.set_ylabel("runs" if col != "reid_times" else "switches")
        ax.grid(alpha=0.3)
    fig.suptitle("Delay histograms")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _stuck_lines(runs) -> list:
    """Per stuck-switch class, how many runs count at or above the detectable size.

    A stuck switch has no size: a run counts when its effect on the outputs
    (stuck minus fault-free trajectory of the run's plant) adds more than the
    robust mode test's switch margin to the commanded mode's cost over the
    test's window or a longer one (size ratio >= 1,
    :func:`diagnosis.robust_detectable.stuck_multiple`).
    """
    if "label" not in runs or "size_ratio" not in runs:
        return []
    st = runs[runs["label"].fillna("").astype(str).str.startswith("switch:")]
    if not len(st):
        return []
    out = ["Stuck switches have no size: a run counts at or above the detectable size when the "
           "switch changed the plant and its effect on the outputs (stuck minus fault-free "
           "trajectory of the run's plant) adds more than the robust mode test's switch margin "
           "to the commanded mode's cost over its window or a longer one, on `persistence` "
           "samples (size ratio = 1 / the "
           "smallest multiple of the effect that does; docs/robust-diagnosis.md, step 6):", ""]
    for (label, state), g in st.groupby([st["label"], st["state"].fillna("-")], sort=True):
        r = g["size_ratio"].astype(float)
        never = int((r == 0).sum())
        out.append(f"* {label} stuck {state}: {len(g)} runs, {never} that never changed the "
                   f"plant or whose effect no multiple makes visible within the record "
                   f"(ratio 0), {int((r >= 1).sum())} "
                   f"detectable, {int(((r > 0) & (r < 1)).sum())} with an effect below the "
                   f"margin, {int(r.isna().sum())} not judged (no robust diagnoser)")
    return out + [""]


def write_report(results, out) -> Path:
    """Write ``report.md`` and its PNG plots into directory ``out``; returns the Markdown path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = results.meta
    df = results.results
    bins = int(meta.get("magnitude_bins", 5))
    target = float(meta.get("pod_target", 0.9))
    _confusion_png(results, out / "confusion.png")
    has_det = _detection_png(results, out / "detection_vs_magnitude.png", bins)
    has_roc = _roc_png(results, out / "roc.png")
    _delays_png(results, out / "delays.png")
    tabs = markdown_tables(results)
    name = meta.get("name", "campaign")
    lines = [f"# Campaign {name}", "",
             f"{len(results.runs)} runs of `{meta.get('source')}` "
             f"({int((~df['faulty']).sum() / max(len(results.diagnosers), 1))} fault-free), "
             f"diagnosers: {', '.join(results.diagnosers)}. Wall time "
             f"{float(meta.get('wall_seconds', 'nan')):.1f} s (last session; workers "
             f"{meta.get('workers')}, dask {meta.get('dask')}).", "",
             "Metric definitions: docs/evaluation.md (DXC'09, Kurtoglu et al. 2009).", ""]
    failed: Any = results.runs[results.runs["error"].notna()] if "error" in results.runs else []
    if len(failed):
        lines += [f"**{len(failed)} run(s) failed** and are left out of every table "
                  f"(first: run {int(failed['run'].iloc[0])}: {failed['error'].iloc[0]}).", ""]
    lines += [
             "## Overall", "", tabs["overall"], ""]
    titles = {"fault_class": "Per fault class", "noise": "Per noise level (index in the campaign's list)",
              "mismatch": "Per mismatch level (fraction of the tolerances)"}
    for key, title in titles.items():
        if key in tabs:
            lines += [f"## {title}", "", tabs[key], ""]
    if "robustness" in tabs:
        lines += ["## Missed detections at or above the minimal detectable size, isolation "
                  "against the signature matrix, size estimates", "",
                  "`isolable`: the signature matrix isolates the class (else `right group` is the "
                  "criterion); `runs >= detectable`: runs whose size is at least the minimal "
                  "detectable size the robust diagnoser reports (runs of classes without a size "
                  "all count); size errors are relative to the injected size.", "",
                  tabs["robustness"], ""]
        prep_d = json.loads(meta.get("prepared", "{}")).get("detectable") or {}
        if prep_d:
            lines += ["Minimal detectable sizes reported (input profile, noise level: label "
                      "size, signal units):", ""]
            for key, sizes in prep_d.items():
                lines.append(f"* {key}: " + ", ".join(f"{k} {v:.4g}" for k, v in sizes.items()))
            lines.append("")
        lines += _stuck_lines(results.runs)
    if has_det:
        small = smallest_detectable(detection_curve(df, bins=bins), target)
        lines += [f"## Smallest detectable fault (detection probability >= {100 * target:g} % "
                  "from this magnitude up)",
                  "", "| diagnoser | fault class | from |", "|---|---|---:|"]
        for _, r in small.iterrows():
            lines.append(f"| {r['diagnoser']} | {r['fault_class']} | "
                         f"{_fmt(r['smallest_detectable'], 's')} |")
        lines += ["", "![detection vs magnitude](detection_vs_magnitude.png)", ""]
    lines += ["## Confusion matrices", "", "![confusion](confusion.png)", ""]
    if has_roc:
        r = roc(results.indications, results.runs)
        lines += ["## ROC over the threshold scale", "", "| diagnoser | scale | false alarms | detected |",
                  "|---|---:|---:|---:|"]
        for _, row in r.iterrows():
            lines.append(f"| {row['diagnoser']} | {row['scale']:g} | {_fmt(row['false_alarm_rate'], '%')} | "
                         f"{_fmt(row['detection_rate'], '%')} |")
        lines += ["", "![ROC](roc.png)", ""]
    lines += ["## Delays", "", "![delays](delays.png)", ""]
    prep = json.loads(meta.get("prepared", "{}"))
    if prep.get("thresholds"):
        lines += ["## Thresholds used (per noise level; modes x outputs)", ""]
        for d, Ts in prep["thresholds"].items():
            lines.append(f"* {d}: " + "; ".join(
                f"level {k}: {np.array2string(np.asarray(T), precision=4, separator=', ')}"
                .replace("\n", "") for k, T in enumerate(Ts)))
        lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
