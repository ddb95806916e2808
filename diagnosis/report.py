"""Figures and JSON summary of a diagnosis run (the paper's Figures 14-17).

* ``residuals.png`` (Figure 14): every residual ``r_ij`` with its band ``+-T_ij``.
* ``sensor_signature.png`` (Figure 15): ``S_ij = |r_ij| > T_ij`` per observer
  and the outputs declared faulty.
* ``mode_signature.png`` (Figure 16): per output, the mode whose residual is
  the smallest (the paper's ``S_j``).
* ``modes.png`` (Figure 17): real (when known) and estimated modes.
* ``residuals.csv``, ``decisions.csv``: the per-sample residuals and decisions
  (:func:`write_csvs`).
"""
from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from typing import IO, Union

import numpy as np

from bondgraph.units import label

from .result import DiagnosisResult

#: Where a figure goes: a path, or a binary file object (a notebook's buffer).
Target = Union[str, "os.PathLike[str]", IO[bytes]]

__all__ = ["plot_residuals", "plot_sensor_signature", "plot_mode_signature", "plot_modes",
           "write_report", "write_csvs", "summary_dict", "REPORT_FILES"]

#: Every file a report directory holds (``hybond diagnose --report`` replaces
#: a directory holding only these as a whole).
REPORT_FILES = ("residuals.png", "sensor_signature.png", "mode_signature.png", "modes.png",
                "summary.json", "residuals.csv", "decisions.csv")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _label(res: DiagnosisResult, i: int, j: int) -> str:
    return f"r{i + 1}{j + 1}  ({res.mode_names[i]}, {res.output_names[j]})"


def plot_residuals(res: DiagnosisResult, path: Target, zoom: float | None = None,
                   units: Mapping[str, str] | None = None) -> Target:
    """Figure 14: one panel per observer, residual and ``+-T`` band.

    ``zoom`` (a multiple of ``T``) clips the vertical axis so the thresholds
    stay readable next to large transients. ``units``: output name -> unit
    (a residual is in its output's unit), e.g. :attr:`Trajectory.units`.
    """
    plt = _plt()
    M, m = len(res.mode_names), len(res.output_names)
    fig, axes = plt.subplots(m, M, figsize=(5.5 * M, 2.2 * m), sharex=True, squeeze=False)
    first = {name: time for time, name in reversed(res.isolated)}
    for i in range(M):
        for j in range(m):
            ax = axes[j, i]
            T = res.thresholds[i, j]
            if res.monitored[i, j]:
                ax.plot(res.t, res.residuals[:, i, j], lw=0.8, color="tab:blue",
                        label=f"r{i + 1}{j + 1}")
            else:
                ax.text(0.5, 0.5, "cannot be monitored", transform=ax.transAxes, ha="center")
            ax.axhline(T, color="tab:red", ls="--", lw=0.8, label="+-T")
            ax.axhline(-T, color="tab:red", ls="--", lw=0.8)
            name = res.output_names[j]
            if name in first and len(res.t):
                # the decision latches: the output stays faulty even when the
                # residual settles back (an observer absorbs a constant bias)
                ax.axvspan(first[name], res.t[-1], color="tab:red", alpha=0.10, lw=0,
                           label=f"{name} declared faulty (latched) from {first[name]:.4g} s")
                ax.axvline(first[name], color="tab:red", lw=1.0)
            ax.legend(loc="upper left", fontsize=6, framealpha=0.8)
            unit = (units or {}).get(name)
            ax.set_ylabel(f"r{i + 1}{j + 1} ({name})" + (f" [{unit}]" if unit else ""), fontsize=8)
            if zoom:
                ax.set_ylim(-zoom * T, zoom * T)
            ax.set_title(_label(res, i, j) + f", T = {T:g}" + (f" {unit}" if unit else ""),
                         fontsize=9)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"Residuals and thresholds ({res.method} method)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sensor_signature(res: DiagnosisResult, path: Target) -> Target:
    """Figure 15: ``S_ij`` per observer (0/1), then the per-output alarms
    (shaded from the isolation on: a declared output stays faulty)."""
    plt = _plt()
    M, m = len(res.mode_names), len(res.output_names)
    rows = M * m + m
    fig, axes = plt.subplots(rows, 1, figsize=(9, 0.75 * rows + 1), sharex=True, squeeze=False)
    k = 0
    for i in range(M):
        for j in range(m):
            ax = axes[k, 0]
            ax.step(res.t, res.signatures[:, i, j].astype(int), where="post", lw=0.9)
            ax.set_ylim(-0.2, 1.2)
            ax.set_yticks([0, 1])
            ax.set_ylabel(f"S{i + 1}{j + 1}", rotation=0, ha="right", va="center")
            k += 1
    first = {name: time for time, name in res.isolated}
    for j in range(m):
        ax = axes[k, 0]
        name = res.output_names[j]
        if name in first:
            # the output stays faulty once declared, even when its residual
            # settles back (an observer absorbs a constant bias)
            ax.axvspan(first[name], res.t[-1], color="tab:red", alpha=0.12, lw=0)
        ax.step(res.t, res.alarms[:, j].astype(int), where="post", lw=0.9, color="tab:red")
        ax.set_ylim(-0.2, 1.2)
        ax.set_yticks([0, 1])
        ax.set_ylabel(f"{res.output_names[j]}\nfaulty", rotation=0, ha="right", va="center")
        k += 1
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"Sensor signature ({res.method} method)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_mode_signature(res: DiagnosisResult, path: Target) -> Target:
    """Figure 16: per output, the mode with the smallest residual."""
    plt = _plt()
    m = len(res.output_names)
    fig, axes = plt.subplots(m, 1, figsize=(9, 1.3 * m + 1), sharex=True, squeeze=False)
    for j in range(m):
        ax = axes[j, 0]
        v = res.mode_votes[:, j].astype(float)
        v[v < 0] = np.nan
        ax.step(res.t, v + 1, where="post", lw=0.9)
        ax.set_yticks(range(1, len(res.mode_names) + 1))
        ax.set_yticklabels(res.mode_names)
        ax.set_ylim(0.5, len(res.mode_names) + 0.5)
        ax.set_ylabel(f"S_{j + 1} ({res.output_names[j]})")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle("Mode signature: mode of the smallest |r_ij| per output")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_modes(res: DiagnosisResult, path: Target,
               true_modes: Sequence[str] | None = None) -> Target:
    """Figure 17: real and estimated modes (undecided drawn as a gap).

    A configuration no mode declares (a stuck switch's, ``"<mode>[<junction>=on|off]"``:
    the simulator's physical mode, the robust method's estimate) gets a row of its own
    above the declared modes."""
    plt = _plt()
    names = list(res.mode_names)
    seen = [str(m) for m in res.mode_estimate if m is not None]
    if true_modes is not None:
        seen += [str(m) for m in true_modes]
    names += sorted(set(seen) - set(names))
    fig, ax = plt.subplots(figsize=(9, 3))
    if true_modes is not None:
        real = np.array([names.index(str(m)) + 1 for m in true_modes], float)
        ax.step(res.t, real, where="post", lw=2.5, color="tab:gray", alpha=0.6, label="physical")
    est = np.array([names.index(str(m)) + 1 if m is not None else np.nan
                    for m in res.mode_estimate], float)
    ax.step(res.t, est, where="post", lw=1.0, color="tab:blue", label="estimated")
    ax.set_yticks(range(1, len(names) + 1))
    ax.set_yticklabels(names)
    ax.set_ylim(0.5, len(names) + 0.5)
    ax.set_xlabel("t (s)")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    acc = f", accuracy {100 * res.mode_accuracy(true_modes):.2f} %" if true_modes is not None else ""
    ax.set_title(f"Real vs estimated modes ({res.method} method{acc})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary_dict(res: DiagnosisResult, true_modes=None, faults=(), commanded_modes=None) -> dict:
    """:meth:`DiagnosisResult.to_dict` plus detection delays of the known sensor faults.

    ``true_modes``: physical modes, ``commanded_modes``: the automaton's.
    """
    d = res.to_dict(true_modes, commanded_modes)
    delays = []
    for f in faults:
        target = getattr(f, "target", None)
        if isinstance(target, str) and target in res.output_names:
            delays.append({"fault": getattr(f, "kind", type(f).__name__), "output": target,
                           "start": float(f.start),
                           "delay": res.detection_delay(target, float(f.start))})
    d["faults"] = delays
    if true_modes is not None:
        wrong = [m != str(tm) for m, tm in zip(res.mode_estimate, true_modes)]
        d["mode_wrong_samples"] = int(sum(wrong))
    return d


def write_report(res: DiagnosisResult, directory: str, true_modes=None, faults=(),
                 prefix: str = "", commanded_modes=None,
                 units: Mapping[str, str] | None = None) -> dict:
    """Write the four figures, the two CSV files and ``summary.json`` into
    ``directory``; returns the summary. ``units``: output name -> unit, on the
    residual axes and in the CSV headers (:attr:`Trajectory.units`)."""
    os.makedirs(directory, exist_ok=True)
    p = lambda name: os.path.join(directory, prefix + name)  # noqa: E731
    plot_residuals(res, p("residuals.png"), units=units)
    plot_sensor_signature(res, p("sensor_signature.png"))
    plot_mode_signature(res, p("mode_signature.png"))
    plot_modes(res, p("modes.png"), true_modes)
    write_csvs(res, directory, true_modes, prefix, units)
    d = summary_dict(res, true_modes, faults, commanded_modes)
    with open(p("summary.json"), "w") as fh:
        json.dump(d, fh, indent=2)
        fh.write("\n")
    return d


def write_csvs(res: DiagnosisResult, directory: str, true_modes=None, prefix: str = "",
               units: Mapping[str, str] | None = None) -> None:
    """``residuals.csv`` (``t`` and every ``r_<mode>_<output>``) and ``decisions.csv``
    (``t``, ``faulty_<output>`` as 0/1, ``mode_estimate`` (empty: undecided) and,
    when known, ``mode_true``), the columns of :meth:`DiagnosisResult.to_dataframe`
    without pandas. Time in s (header ``t [s]``); residuals in their output's
    unit, named in the header when ``units`` has it (``r_closed_omega [rad/s]``)."""
    import csv

    M, m = len(res.mode_names), len(res.output_names)
    with open(os.path.join(directory, prefix + "residuals.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t [s]"] + [label(f"r_{a}_{b}", units, b)
                                for a in res.mode_names for b in res.output_names])
        flat = res.residuals.reshape(len(res.t), M * m)
        for k in range(len(res.t)):
            w.writerow([repr(float(res.t[k]))] + [repr(float(v)) for v in flat[k]])
    with open(os.path.join(directory, prefix + "decisions.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t [s]"] + [f"faulty_{b}" for b in res.output_names] + ["mode_estimate"]
                   + (["mode_true"] if true_modes is not None else []))
        true = list(true_modes) if true_modes is not None else None
        for k in range(len(res.t)):
            row = [repr(float(res.t[k]))] + [int(a) for a in res.alarms[k]]
            row.append(res.mode_estimate[k] or "")
            if true is not None:
                row.append(str(true[k]))
            w.writerow(row)
