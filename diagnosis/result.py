"""The outcome of a diagnosis run: residuals, signatures, isolations, modes."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .mode_estimate import ModeEstimate

__all__ = ["DiagnosisResult", "Switch", "DiscreteFault", "build_result"]


@dataclass(frozen=True)
class Switch:
    """A mode change found by the residuals.

    ``time`` is when it was declared (causal), ``onset`` the estimated
    switching instant (the rewind of the rewind method; equal to ``time``
    for the paper's rule).
    """

    time: float
    onset: float
    source: str | None
    target: str
    #: taken on the automaton's word (its guard held) rather than on the
    #: residuals' evidence: its onset is where the guard started to hold on
    #: the active mode's predicted outputs (diagnosis.guards), not dated by
    #: the residuals
    by_prior: bool = False


@dataclass(frozen=True)
class DiscreteFault:
    """A disagreement between the automaton and the residuals."""

    time: float
    kind: str          # "unexpected-switch" or "missed-switch"
    message: str
    #: the fault candidate this disagreement names (``"switch:<junction>"``), when the
    #: method knows which junction's state is at odds with the automaton
    candidate: str | None = None


@dataclass(eq=False)
class DiagnosisResult:
    """Everything :meth:`diagnosis.ObserverBank.run` computed.

    Attributes
    ----------
    t : (N,) array
    residuals : (N, M, m) array
        ``residuals[k, i, j] = r_ij[k] = y_j[k] - C_ij xhat_ij[k] - D_ij u[k]``,
        the innovation of observer O_ij (mode ``i``, output ``j``, 0-based).
        NaN for an observer that cannot be built (unobservable, dropped).
    thresholds : (M, m) array
    signatures : (N, M, m) bool array
        Sensor signatures ``S_ij = |r_ij| > T_ij`` (the paper's Figure 15).
    alarms : (N, m) bool array
        Output ``j`` declared faulty at sample ``k`` by the method's rule.
    isolated : list of (float, str)
        First time each output was declared faulty, in time order.
    mode_estimate : sequence of (str or None)
        Estimated active mode per sample; None where undecided (the paper's
        "fault mode"). :func:`build_result` (the paper's and the rewind
        methods) stores a :class:`~diagnosis.mode_estimate.ModeEstimate`:
        mode indices (``.indices``, -1 where undecided) and the names table,
        read as the list of names (indexing, iteration, ``==``,
        ``np.asarray``, ``.tolist()``), the names made on first read. A method that dates the switches it finds (``onset``
        of :class:`Switch`, the rewind method's estimated switching instant)
        gives the samples from the onset to the decision the mode it
        switched to: the mode the method concludes the system was in at each
        sample, once the record is diagnosed.
    reached : (M, m) bool array or None
        False where no state and no input reaches output ``j`` in mode ``i``
        (a flow through a closed valve): the residual there is the
        measurement itself (``ObserverBank.reached``).
    mode_estimate_causal : sequence of (str or None)
        The estimate as decided at each sample, with the data up to it (what
        a streaming diagnoser shows live); equal to ``mode_estimate`` for
        methods that do not date their switches.
    mode_votes : (N, m) int array
        Per-output mode signature (the paper's Figure 16): index of the mode
        whose residual is the smallest for output ``j``; -1 where the output
        gives no vote.
    switches : list of Switch
    discrete_faults : list of DiscreteFault
    mode_names, output_names : list of str
    monitored : (M, m) bool array
        False for observers dropped as unobservable ("cannot be monitored").
    method : str
    candidates : list of (float, list of str)
        Methods that isolate among fault classes (``"robust"``): the
        candidate set at each time it was evaluated, best first, labels
        ``"sensor:<output>"``, ``"actuator:<input>"``, ``"component:<parameter>"``,
        ``"switch:<junction>"``; it shrinks as evidence accumulates. Empty
        for the sensor-only methods.
    estimates : list of dict
        Estimated fault of the isolated candidate first: ``candidate``,
        ``kind`` (bias, drift, gain, parameter, stuck), ``size`` (signal
        units, or a relative change for gain and parameter faults), ``std``,
        ``uncertainty_bound`` (what the parameter tolerances could add),
        ``onset`` (s). An actuator's size refitted over the whole record
        after its accommodation keeps the first fit's as ``window_size``,
        ``window_std``, ``window_uncertainty_bound``; its ``std`` then counts
        the tolerances (fitted with it as a nuisance) and its bound is 0.
        An accommodated actuator's ``refit_converged`` says whether the size
        left no significant fault over the record on the pass that returned it.
        A parameter's size fitted over the record (``source: "record fit"``,
        :func:`diagnosis.robust_size.record_size`) keeps the window's the same
        way, with the bound 0 (the tolerances are fitted with it). A sensor's
        kind judged over the record (``source: "record fit"``,
        :func:`diagnosis.robust_kind.record_kind`) keeps the window's kind as
        ``window_kind`` and its size, std and bound as above; its ``std`` is the
        noise's and its bound the distance to the window's estimate converted to
        the new kind.
        Then, with ``alternative: True``, the size of every
        other candidate of the final set under its own hypothesis (the
        candidates the data cannot tell apart: which one is the fault is not
        known, its size if it is that one is).
    """

    t: np.ndarray
    residuals: np.ndarray
    thresholds: np.ndarray
    signatures: np.ndarray
    alarms: np.ndarray
    isolated: list
    mode_estimate: Sequence
    mode_votes: np.ndarray
    mode_names: list
    output_names: list
    monitored: np.ndarray
    method: str
    switches: list = field(default_factory=list)
    discrete_faults: list = field(default_factory=list)
    candidates: list = field(default_factory=list)
    estimates: list = field(default_factory=list)
    mode_estimate_causal: Sequence = field(default_factory=list)
    reached: np.ndarray | None = None

    @property
    def diagnosed(self) -> str | None:
        """The first-named candidate at the end (None when nothing was isolated)."""
        if self.candidates and self.candidates[-1][1]:
            return self.candidates[-1][1][0]
        return None

    @property
    def isolated_outputs(self) -> list[str]:
        return [name for _, name in self.isolated]

    def mode_accuracy(self, true_modes, causal: bool = False) -> float:
        """Fraction of samples whose estimated mode equals ``true_modes``
        (``causal``: the estimate as decided at each sample)."""
        true_modes = list(true_modes)
        est = self.mode_estimate_causal if causal and self.mode_estimate_causal else \
            self.mode_estimate
        if len(true_modes) != len(est):
            raise ValueError(f"{len(true_modes)} true modes for {len(est)} samples")
        ok = sum(1 for a, b in zip(est, true_modes) if a == str(b))
        return ok / max(1, len(true_modes))

    def detection_delay(self, output: str, start: float) -> float | None:
        """Time from ``start`` to the isolation of ``output`` (None if never)."""
        for time, name in self.isolated:
            if name == output and time >= start - 1e-12:
                return time - start
        return None

    def false_alarms(self, faulty: set[str] | None = None, before: float | None = None) -> list:
        """Isolations of outputs not in ``faulty`` (or earlier than ``before``)."""
        faulty = faulty or set()
        return [(t, n) for t, n in self.isolated
                if n not in faulty or (before is not None and t < before)]

    def to_dict(self, true_modes=None, commanded_modes=None) -> dict:
        """A JSON-ready summary (no per-sample arrays).

        ``true_modes`` are the physical modes (the dynamics that ran,
        ``Trajectory.flow_mode``), ``commanded_modes`` the automaton's
        (``Trajectory.mode``). They differ under a discrete fault (a valve
        stuck closed while the automaton opens it). ``mode_accuracy`` is
        against the physical mode; ``mode_accuracy_physical`` and
        ``mode_accuracy_commanded`` name both; ``mode_accuracy_causal`` is
        the physical one of ``mode_estimate_causal``.
        """
        out = {
            "method": self.method,
            "samples": int(len(self.t)),
            "modes": list(self.mode_names),
            "outputs": list(self.output_names),
            "thresholds": {f"{m}/{o}": float(self.thresholds[i, j])
                           for i, m in enumerate(self.mode_names)
                           for j, o in enumerate(self.output_names)},
            "isolated": [{"time": float(t), "output": n} for t, n in self.isolated],
            "switches": [{"time": s.time, "onset": s.onset, "from": s.source, "to": s.target}
                         for s in self.switches],
            "discrete_faults": [{"time": d.time, "kind": d.kind, "message": d.message}
                                for d in self.discrete_faults],
            "undecided_fraction": _undecided(self.mode_estimate),
            "not_monitored": [f"{self.mode_names[i]}/{self.output_names[j]}"
                              for i, j in zip(*np.nonzero(~self.monitored))],
        }
        if self.reached is not None:
            out["not_reached"] = [f"{self.mode_names[i]}/{self.output_names[j]}"
                                  for i, j in zip(*np.nonzero(~np.asarray(self.reached)))]
        if self.candidates:
            out["candidates"] = [{"time": float(t), "candidates": list(c)}
                                 for t, c in self.candidates]
            out["estimates"] = [dict(e) for e in self.estimates]
        if true_modes is not None:
            out["mode_accuracy"] = self.mode_accuracy(true_modes)
            out["mode_accuracy_physical"] = out["mode_accuracy"]
            # as decided sample by sample (switches not dated back to their onset)
            out["mode_accuracy_causal"] = self.mode_accuracy(true_modes, causal=True)
        if commanded_modes is not None:
            out["mode_accuracy_commanded"] = self.mode_accuracy(commanded_modes)
        return out

    def to_dataframe(self, true_modes=None):
        """Per-sample residuals and decisions as a :class:`pandas.DataFrame` indexed by ``t`` (s).

        Columns: ``r_<mode>_<output>`` (residual of observer O_ij, the output's
        unit), ``above_<mode>_<output>`` (``|r| > T``, the sensor signature),
        ``faulty_<output>`` (the method's alarm), ``mode_estimate`` (None
        where undecided) and, given ``true_modes``, ``mode_true``.
        Requires pandas.
        """
        import pandas as pd

        data: dict = {"t": self.t}
        for i, mode in enumerate(self.mode_names):
            for j, out in enumerate(self.output_names):
                data[f"r_{mode}_{out}"] = self.residuals[:, i, j]
        for i, mode in enumerate(self.mode_names):
            for j, out in enumerate(self.output_names):
                data[f"above_{mode}_{out}"] = self.signatures[:, i, j]
        for j, out in enumerate(self.output_names):
            data[f"faulty_{out}"] = self.alarms[:, j]
        data["mode_estimate"] = list(self.mode_estimate)
        if true_modes is not None:
            data["mode_true"] = [str(m) for m in true_modes]
        return pd.DataFrame(data).set_index("t")

    def _repr_html_(self) -> str:
        import base64
        import io

        from bondgraph.display import table_html

        rows = [("method", self.method), ("samples", len(self.t)),
                ("faulty outputs", ", ".join(f"{n} from {t:.4g} s" for t, n in self.isolated)
                 or "none"),
                ("mode switches found", len(self.switches)),
                ("discrete faults", "; ".join(d.message for d in self.discrete_faults) or "none")]
        text = table_html(rows, caption="DiagnosisResult")
        if 0 < len(self.t) <= 200_000:
            from .report import plot_residuals

            buf = io.BytesIO()
            plot_residuals(self, buf)
            text += f"<img src='data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}'/>"
        return text

    def summary(self, true_modes=None, commanded_modes=None) -> str:
        """A few human-readable lines (modes as in :meth:`to_dict`)."""
        d = self.to_dict(true_modes, commanded_modes)
        lines = [f"diagnosis ({self.method}): {d['samples']} samples, modes "
                 f"{', '.join(self.mode_names)}, outputs {', '.join(self.output_names)}"]
        if self.isolated:
            for t, n in self.isolated:
                lines.append(f"  faulty output {n} from t = {t:.4g} s")
        else:
            lines.append("  no faulty output")
        if d["not_monitored"]:
            lines.append(f"  cannot be monitored: {', '.join(d['not_monitored'])}")
        for i, j in zip(*np.nonzero(~np.asarray(self.reached))) if self.reached is not None \
                else ():
            lines.append(f"  output {self.output_names[j]} not reached in mode "
                         f"{self.mode_names[i]} (residual = measurement)")
        lines.append(f"  {len(self.switches)} mode switch(es) found, undecided on "
                     f"{100 * d['undecided_fraction']:.2f} % of samples")
        phys, cmd = d.get("mode_accuracy_physical"), d.get("mode_accuracy_commanded")
        if phys is not None and cmd is not None and list(true_modes) == list(commanded_modes):
            lines.append(f"  estimated mode = physical mode (= commanded mode) on "
                         f"{100 * phys:.2f} % of samples")
        else:
            if phys is not None:
                lines.append(f"  estimated mode = physical mode on {100 * phys:.2f} % of samples")
            if cmd is not None:
                lines.append(f"  estimated mode = commanded mode on {100 * cmd:.2f} % of samples")
        for f in self.discrete_faults:
            lines.append(f"  discrete fault at t = {f.time:.4g} s: {f.message}")
        if self.candidates:
            t0, c0 = self.candidates[0]
            t1, c1 = self.candidates[-1]
            lines.append(f"  candidates at t = {t0:.4g} s: {', '.join(c0) or 'none'}; at "
                         f"t = {t1:.4g} s: {', '.join(c1) or 'none'}")
        for e in self.estimates:
            lines.append(f"  {'or, if it is' if e.get('alternative') else 'estimate:'} "
                         f"{e['candidate']} {e['kind']} {e['size']:.4g} "
                         f"+- {2 * e['std']:.2g} (2 sigma; tolerances up to "
                         f"{e['uncertainty_bound']:.2g}) from t = {e['onset']:.4g} s")
        return "\n".join(lines)


def build_result(bank, t, R, T, alarms, est, method: str, sig=None, votes=None,
                 events: tuple | None = None) -> DiagnosisResult:
    """Assemble a :class:`DiagnosisResult` from a method's per-sample decisions.

    ``est`` (N,) holds mode indices, -1 where undecided. ``events`` is
    ``(isolated, switches, discrete_faults)`` as the method found them; None
    derives the isolations from the Table 2 matches of the signatures and the
    switches from the changes of the estimate (the paper's rules), with no
    discrete faults.
    """
    from .decision import first_times, paper_mode_votes, sensor_signatures, table2_match

    if sig is None:
        sig = sensor_signatures(R, T)
    names = bank.mode_names
    if events is None:
        events = (first_times(t, table2_match(sig, bank.monitored), bank.output_names),
                  _estimate_switches(t, est, names), [])
    isolated, switches, faults = events
    # index arrays + the names table: names made only when read (diagnosis.mode_estimate)
    causal = ModeEstimate(est, names)
    dated = _dated(t, est, switches, names)
    return DiagnosisResult(
        t=t, residuals=R, thresholds=T, signatures=sig, alarms=alarms, isolated=list(isolated),
        mode_estimate=causal if dated is None else ModeEstimate(dated, names),
        mode_estimate_causal=causal,
        reached=None if getattr(bank, "reached", None) is None else np.asarray(bank.reached).copy(),
        mode_votes=paper_mode_votes(R) if votes is None else votes, mode_names=list(names),
        output_names=list(bank.output_names), monitored=bank.monitored.copy(), method=method,
        switches=list(switches), discrete_faults=list(faults))


def _undecided(est: Sequence) -> float:
    """Fraction of samples of ``est`` with no mode (0 for an empty estimate)."""
    if not len(est):
        return 0.0
    if isinstance(est, ModeEstimate):
        return float(np.mean(est.indices < 0))
    return float(np.mean([m is None for m in est]))


def _dated(t, est, switches, names):
    """``est`` with each switch's samples from its onset to its decision given
    its target mode (None when no switch is dated earlier than its decision)."""
    moved = [sw for sw in switches if sw.onset < sw.time and sw.source is not None]
    if not moved:
        return None
    out = np.array(est, copy=True)
    # every switch's sample range at once (the same floats as one by one)
    on = np.array([sw.onset for sw in moved], dtype=float)
    at = np.array([sw.time for sw in moved], dtype=float)
    k0s = np.searchsorted(t, on - 1e-12 * np.maximum(1.0, np.abs(on))).tolist()
    k1s = np.searchsorted(t, at - 1e-12 * np.maximum(1.0, np.abs(at))).tolist()
    pos = {n: i for i, n in reversed(list(enumerate(names)))}     # first index, as .index
    for sw, k0, k1 in zip(moved, k0s, k1s):
        if k1 <= k0:
            continue
        src, dst = pos[sw.source], pos[sw.target]
        seg = out[k0:k1]
        seg[seg == src] = dst           # only what the decision then revised
    return out


def _estimate_switches(t, est, names) -> list:
    """Switches as the changes between consecutive decided samples of ``est``."""
    known = np.flatnonzero(est >= 0)
    ek = est[known]
    ch = np.flatnonzero(ek[1:] != ek[:-1])
    return [Switch(float(t[known[c + 1]]), float(t[known[c + 1]]), names[ek[c]], names[ek[c + 1]])
            for c in ch]
