"""The result of a hybrid simulation: sampled states, inputs, outputs and modes.

Produced by :func:`bondgraph.simulate`; consumed by the ``diagnosis`` package,
the CLI (CSV) and the plots (the paper's Figures 12 and 13).
"""
from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .units import label

__all__ = ["Trajectory"]


@dataclass(eq=False)
class Trajectory:
    """Samples of a hybrid run on the uniform grid ``t = k dt``.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    x : ndarray, shape (n, nx)
        States, columns :attr:`state_names`. When modes have different state
        sets, the columns are the union (storage-element file order) and a
        storage element in derivative causality in the active mode holds the
        value its constraint gives.
    u : ndarray, shape (n, nu)
        Inputs applied at each sample (after actuator faults), columns
        :attr:`input_names`. Array inputs and step profiles are held between
        samples; functions of time are integrated between them (see
        :mod:`bondgraph.simulation`).
    u_nominal : ndarray, shape (n, nu)
        The inputs before actuator faults.
    y : ndarray, shape (n, ny)
        True outputs (what the guards read), columns :attr:`output_names`.
    y_measured : ndarray, shape (n, ny)
        Outputs after measurement noise and sensor faults (NaN: dropout).
    mode : ndarray of str, shape (n,)
        Automaton mode active at each sample time (after a switch that happens
        exactly at that time).
    flow_mode : ndarray of str, shape (n,)
        Mode whose dynamics drive the continuous flow; differs from
        :attr:`mode` only while a :class:`~bondgraph.faults.SwitchStuck` fault
        forces a junction (then it may be a mode built on the fly, named
        ``<mode>[<junction>=on|off]``).
    events : list of (float, str, str)
        Automaton switches ``(time, from_mode, to_mode)``, times located by root
        finding between samples.
    faults : list
        The fault objects applied.
    state_names, input_names, output_names : list of str
    model_name : str
    dt : float
    units : dict of str to str
        Units the model declares for inputs, outputs and signals (used in the
        CSV header and on plot axes: ``omega [rad/s]``).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_nominal: np.ndarray
    y: np.ndarray
    y_measured: np.ndarray
    mode: np.ndarray
    events: list[tuple[float, str, str]]
    state_names: list[str]
    input_names: list[str]
    output_names: list[str]
    faults: list = field(default_factory=list)
    # None at construction means 'same as mode' (set in __post_init__)
    flow_mode: np.ndarray = None  # type: ignore[assignment]
    model_name: str = ""
    dt: float = 0.0
    #: signal name -> unit declared in the model file (inputs, outputs, signals)
    units: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.flow_mode is None:
            self.flow_mode = self.mode

    def __len__(self) -> int:
        return len(self.t)

    @property
    def modes(self) -> list[str]:
        """Distinct automaton modes visited, in order of first visit."""
        return list(dict.fromkeys(self.mode.tolist()))

    def column(self, name: str, measured: bool = False) -> np.ndarray:
        """One signal by name: a state, an input or an output (true or measured)."""
        for names, data in ((self.output_names, self.y_measured if measured else self.y),
                            (self.state_names, self.x), (self.input_names, self.u)):
            if name in names:
                return data[:, names.index(name)]
        raise KeyError(f"no signal {name!r}; states {self.state_names}, inputs "
                       f"{self.input_names}, outputs {self.output_names}")

    # -- export -----------------------------------------------------------
    def _columns(self) -> list[tuple[str, np.ndarray]]:
        cols: list[tuple[str, np.ndarray]] = [("t", self.t)]
        cols += [(n, self.x[:, j]) for j, n in enumerate(self.state_names)]
        cols += [(n, self.u[:, j]) for j, n in enumerate(self.input_names)]
        cols += [(n, self.y[:, j]) for j, n in enumerate(self.output_names)]
        cols += [(f"{n}_measured", self.y_measured[:, j]) for j, n in enumerate(self.output_names)]
        return cols

    def to_dataframe(self):
        """A :class:`pandas.DataFrame` indexed by time ``t`` (s): states, inputs,
        true outputs, ``<output>_measured`` and ``mode`` (and ``flow_mode`` when
        it differs).

        Requires pandas (``pip install hybond[pandas]``).
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("Trajectory.to_dataframe needs pandas: pip install 'hybond[pandas]'") from exc
        data = dict(self._columns())
        data["mode"] = self.mode
        if np.any(self.flow_mode != self.mode):
            data["flow_mode"] = self.flow_mode
        return pd.DataFrame(data).set_index("t")

    # -- Jupyter ------------------------------------------------------------
    def _repr_html_(self) -> str:
        import base64

        from .display import samples_html

        summary = [("model", self.model_name), ("samples", f"{len(self.t)} (dt = {self.dt:g} s)"),
                   ("modes", " -> ".join(self.modes)), ("switches", len(self.events)),
                   ("faults", "; ".join(f.describe() for f in self.faults) or "none")]
        cols = self._columns()
        text = samples_html(f"Trajectory {self.model_name}", summary,
                            [c for c, _ in cols] + ["mode"],
                            [c for _, c in cols] + [self.mode], len(self.t))
        png = self._repr_png_()
        if png:
            text += f"<img src='data:image/png;base64,{base64.b64encode(png).decode()}'/>"
        return text

    def _repr_png_(self) -> bytes | None:
        """The :meth:`plot` figure, for runs short enough to draw quickly."""
        if len(self.t) > 200_000 or len(self.t) == 0:
            return None
        from .display import figure_png

        return figure_png(self.plot())

    def to_csv(self, path: str | Path) -> Path:
        """Write the samples as CSV (same columns as :meth:`to_dataframe`); returns the path.

        Floats are written with ``repr`` precision (round-trip exact); NaN as ``nan``.
        A header carries the unit of a column the model declares one for
        (``t [s]``, ``omega [rad/s]``, ``omega_measured [rad/s]``); other
        columns keep their plain name.
        """
        path = Path(path)
        cols = self._columns()
        diff = bool(np.any(self.flow_mode != self.mode))
        header = [self._header(c) for c, _ in cols] + ["mode"] + (["flow_mode"] if diff else [])
        data = np.column_stack([c for _, c in cols])
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for k in range(len(self.t)):
                row = [repr(float(v)) for v in data[k]] + [self.mode[k]]
                if diff:
                    row.append(self.flow_mode[k])
                w.writerow(row)
        return path

    def _header(self, column: str) -> str:
        if column == "t":
            return "t [s]"
        base = column[:-len("_measured")] if column.endswith("_measured") and \
            column[:-len("_measured")] in self.output_names else None
        return label(column, self.units, base)

    # -- pictures ---------------------------------------------------------
    def plot(self, path: str | Path | None = None, signals: Sequence[str] | None = None,
             zoom: str | None = None, bounds: Sequence[float] | None = None):
        """Draw the discrete mode and the continuous signals over time (paper Figs. 12/13).

        Parameters
        ----------
        path : str or Path, optional
            Save the figure there (PNG, SVG, PDF by extension) and close it;
            otherwise return the figure.
        signals : list of str, optional
            Outputs to draw (default: every output, true and measured when they differ).
        zoom : str, optional
            An output drawn again in its own larger panel (Figure 13: ``"l"``),
            with horizontal lines at ``bounds`` and vertical lines at the events.
        bounds : sequence of float, optional
            Reference levels for the zoom panel.

        Returns
        -------
        matplotlib.figure.Figure or None
        """
        import matplotlib
        if path is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        names = list(signals) if signals is not None else list(self.output_names)
        order = self.modes_all()
        code = {m: i for i, m in enumerate(order)}
        rows = 1 + len(names) + (1 if zoom else 0)
        heights = [1.0] + [1.4] * len(names) + ([2.6] if zoom else [])
        fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(9, 1.2 + 1.5 * sum(heights) / 1.4),
                                 gridspec_kw={"height_ratios": heights}, squeeze=False)
        axes = axes[:, 0]
        ax = axes[0]
        ax.step(self.t, [code[m] for m in self.mode], where="post", color="k", lw=1.2,
                label="automaton mode")
        if np.any(self.flow_mode != self.mode):
            fcode = {m: i for i, m in enumerate(order)}
            ax.step(self.t, [fcode[m] for m in self.flow_mode], where="post", color="tab:red",
                    lw=1, ls="--", label="flow mode")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_yticks(range(len(order)), order)
        ax.set_ylim(-0.5, len(order) - 0.5)
        ax.set_ylabel("mode")
        ax.set_title(f"{self.model_name}: discrete and continuous evolution", fontsize=10)
        for a, name in zip(axes[1:], names):
            j = self.output_names.index(name) if name in self.output_names else None
            if j is None:
                a.plot(self.t, self.column(name), lw=1)
            else:
                a.plot(self.t, self.y[:, j], lw=1, label=f"{name} (true)")
                if not np.array_equal(self.y[:, j], self.y_measured[:, j], equal_nan=True):
                    a.plot(self.t, self.y_measured[:, j], lw=0.8, alpha=0.7,
                           label=f"{name} (measured)")
                    a.legend(loc="best", fontsize=7)
            a.set_ylabel(label(name, self.units))
            a.grid(alpha=0.3)
        if zoom:
            a = axes[-1]
            a.plot(self.t, self.column(zoom), lw=1.2, color="tab:blue")
            for b in bounds or ():
                a.axhline(b, color="tab:red", ls="--", lw=0.8)
            for te, _, _ in self.events:
                a.axvline(te, color="0.6", ls=":", lw=0.8)
            a.set_ylabel(label(zoom, self.units) + " (zoom)")
            a.grid(alpha=0.3)
            vals = self.column(zoom)
            if bounds:
                lo, hi = min(bounds), max(bounds)
                span = hi - lo
                a.set_ylim(lo - 0.3 * span, hi + 0.3 * span)
            elif np.isfinite(vals).any():
                a.set_ylim(np.nanmin(vals), np.nanmax(vals))
        axes[-1].set_xlabel("t (s)")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
            return None
        return fig

    def modes_all(self) -> list[str]:
        """Automaton and flow modes seen, in order of first appearance."""
        return list(dict.fromkeys(self.mode.tolist() + self.flow_mode.tolist()))
