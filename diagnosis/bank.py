"""The bank of Luenberger observers ``O_ij``, one per mode ``i`` and output ``j``.

Observer (Eq. 4 of the reference paper), reading the single output ``y_j``::

    xhat' = A_i xhat + B_i u + L_ij (y_j - C_ij xhat - D_ij u)
    r_ij  = y_j - C_ij xhat - D_ij u

``C_ij``/``D_ij`` are row ``j`` of ``C_i``/``D_i``. Each observer is
discretised exactly at the sample period of the data (see
:mod:`diagnosis.discretize`; first-order hold on ``u`` and ``y`` by default,
zero-order hold on request) and all observers are stacked into one
:class:`~diagnosis.lti.BlockBank`, evaluated vectorised over whole records.
"""
from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from bondgraph.errors import HybondError

from .discretize import HOLDS, discretize
from .lti import BlockBank
from .observers import UnobservableError, observer_gain
from .thresholds import as_thresholds

__all__ = ["ObserverBank", "BankError", "ModeModel"]


class BankError(HybondError):
    """Inconsistent models, poles or data given to an :class:`ObserverBank`."""


class ModeModel:
    """Numeric ``(A, B, C, D)`` of one mode with the names of its signals."""

    def __init__(self, name, A, B, C, D, states=None, inputs=None, outputs=None):
        self.name = str(name)
        self.A = np.atleast_2d(np.asarray(A, dtype=float))
        n = self.A.shape[0]
        self.B = np.asarray(B, dtype=float).reshape(n, -1)
        self.C = np.atleast_2d(np.asarray(C, dtype=float))
        p, m = self.B.shape[1], self.C.shape[0]
        self.D = np.zeros((m, p)) if D is None else np.asarray(D, dtype=float).reshape(m, p)
        if self.A.shape != (n, n) or self.C.shape[1] != n:
            raise BankError(f"mode {name!r}: inconsistent shapes A {self.A.shape}, "
                            f"B {self.B.shape}, C {self.C.shape}, D {self.D.shape}")
        self.states = list(states) if states is not None else [f"x{k + 1}" for k in range(n)]
        self.inputs = list(inputs) if inputs is not None else [f"u{k + 1}" for k in range(p)]
        self.outputs = list(outputs) if outputs is not None else [f"y{k + 1}" for k in range(m)]

    @classmethod
    def of(cls, name, model) -> "ModeModel":
        """From a ``bondgraph.StateSpaceModel`` (duck-typed) or an ``(A, B, C, D)`` tuple."""
        if hasattr(model, "to_numpy"):
            A, B, C, D = model.to_numpy()
            return cls(name, A, B, C, D, model.states, model.inputs, model.outputs)
        if isinstance(model, ModeModel):
            return model
        try:
            A, B, C, D = model
        except (TypeError, ValueError):
            raise BankError(f"mode {name!r}: expected a StateSpaceModel or an (A, B, C, D) "
                            f"tuple, got {type(model).__name__}") from None
        return cls(name, A, B, C, D)


class ObserverBank:
    """One Luenberger observer per mode and output, evaluated as one system.

    Parameters
    ----------
    models : mapping of str to StateSpaceModel or (A, B, C, D), or a sequence of StateSpaceModel
        The state-space model of every mode. All modes must share the state,
        input and output vectors (same names and order).
    poles : sequence of complex, or mapping of (mode, output) to sequence
        Observer poles: one list for every observer, or one per ``(mode,
        j)`` (``j`` an output index or name). Repeated poles are allowed.
    automaton : bondgraph.Automaton, optional
        The model's automaton; the default decision method uses its initial
        mode and guards as a prior.
    unobservable : {"error", "drop"}
        What to do with an unobservable ``(A_i, C_ij)``: raise
        :class:`~diagnosis.observers.UnobservableError`, or drop the observer
        with a warning (its residual is NaN and the pair is reported as
        "cannot be monitored").
    hold : {"foh", "zoh"}
        Inter-sample model of ``u`` and ``y`` for the exact discretisation.
    thresholds : optional
        Default thresholds for :meth:`run` (see :func:`diagnosis.as_thresholds`).

    Notes
    -----
    Observer ``O_ij`` has index ``o = i * m + j`` in the stacked system. Its
    residual is the innovation ``r_ij = y_j - C_ij xhat_ij - D_ij u``. A fault
    on the sensor ``j`` enters only the observers reading ``y_j``, whatever
    the mode: this is the structure of the paper's Table 2.

    The default inter-sample model is the first-order (triangle) hold: the
    observer integrates ``y`` interpolated linearly between samples, which is
    still causal (``xhat[k]`` needs ``y[k-1]`` and ``y[k]``). With the
    zero-order hold the discretisation error of a fast output transient is
    of the order of ``|dy/dt| dt / 2`` on the residual: 0.24 A on the current
    residual at the paper's start-up (``di/dt`` near 900 A/s, ``dt`` = 1 ms),
    eight times the threshold ``T11 = 0.03``; with the triangle hold it is
    0.003 A.

    References
    ----------
    A. Abboudi, F. Belmajdoub, JESA 54(5), 2021, Eq. (4)-(7) and (22)-(24).
    """

    def __init__(self, models, poles, automaton=None, *, unobservable: str = "error",
                 hold: str = "foh", thresholds=None):
        if unobservable not in ("error", "drop"):
            raise BankError(f"unobservable must be 'error' or 'drop', got {unobservable!r}")
        if hold not in HOLDS:
            raise BankError(f"hold must be one of {HOLDS}, got {hold!r}")
        if not isinstance(models, Mapping):
            models = {getattr(mm, "mode", f"mode{k + 1}"): mm for k, mm in enumerate(models)}
        if not models:
            raise BankError("no mode models given")
        self.models = [ModeModel.of(name, mm) for name, mm in models.items()]
        first = self.models[0]
        for mm in self.models[1:]:
            for what in ("states", "inputs", "outputs"):
                if getattr(mm, what) != getattr(first, what):
                    raise BankError(f"mode {mm.name!r} has {what} {getattr(mm, what)} but mode "
                                    f"{first.name!r} has {getattr(first, what)}; every mode of "
                                    f"a bank must share them")
            if mm.A.shape != first.A.shape or mm.B.shape != first.B.shape:
                raise BankError(f"mode {mm.name!r}: matrix shapes differ from mode {first.name!r}")
        self.mode_names = [mm.name for mm in self.models]
        self.state_names, self.input_names = first.states, first.inputs
        self.output_names = first.outputs
        self.automaton = automaton
        self.hold = hold
        self.thresholds = (None if thresholds is None else
                           as_thresholds(thresholds, self.mode_names, self.output_names))
        M, m, n = len(self.models), len(self.output_names), first.A.shape[0]
        self.n_states, self.n_inputs, self.n_outputs, self.n_modes = n, first.B.shape[1], m, M
        self.monitored = np.ones((M, m), dtype=bool)
        self._gains: dict[tuple[int, int], np.ndarray] = {}
        for i, mm in enumerate(self.models):
            for j, out in enumerate(self.output_names):
                P = self._poles_for(poles, i, j)
                try:
                    self._gains[i, j] = observer_gain(mm.A, mm.C[j], P, mode=mm.name, output=out)
                except UnobservableError as exc:
                    if unobservable == "error":
                        raise
                    warnings.warn(f"{exc} -- dropped", RuntimeWarning, stacklevel=2)
                    self.monitored[i, j] = False
        # observer index o of (i, j), -1 where dropped
        self.index = -np.ones((M, m), dtype=int)
        self.pairs = [(i, j) for i in range(M) for j in range(m) if self.monitored[i, j]]
        for o, (i, j) in enumerate(self.pairs):
            self.index[i, j] = o
        if not self.pairs:
            raise BankError("every observer was dropped: nothing can be monitored")
        self._blocks: dict[float, BlockBank] = {}

    # ------------------------------------------------------------------
    def _poles_for(self, poles, i: int, j: int):
        if isinstance(poles, Mapping):
            mode, out = self.mode_names[i], self.output_names[j]
            for key in ((mode, j), (mode, out), (i, j)):
                if key in poles:
                    return poles[key]
            raise BankError(f"no poles given for observer of mode {mode!r}, output {out!r} "
                            f"(keys are (mode, output index or name))")
        return poles

    def _mode_index(self, mode) -> int:
        if isinstance(mode, (int, np.integer)) and not isinstance(mode, bool):
            if 0 <= mode < self.n_modes:
                return int(mode)
        elif mode in self.mode_names:
            return self.mode_names.index(mode)
        raise BankError(f"unknown mode {mode!r}; modes are {', '.join(self.mode_names)}")

    def _output_index(self, j) -> int:
        if isinstance(j, (int, np.integer)) and not isinstance(j, bool):
            if 0 <= j < self.n_outputs:
                return int(j)
        elif j in self.output_names:
            return self.output_names.index(j)
        raise BankError(f"unknown output {j!r}; outputs are {', '.join(self.output_names)} "
                        f"(0-based indices 0..{self.n_outputs - 1})")

    def gain(self, mode, j) -> np.ndarray:
        """Gain ``L_ij`` (shape ``(n,)``) of the observer of ``mode`` reading output ``j``.

        ``j`` is a 0-based output index (or an output name).
        """
        i, jj = self._mode_index(mode), self._output_index(j)
        if not self.monitored[i, jj]:
            raise BankError(f"mode {self.mode_names[i]!r}, output {self.output_names[jj]!r} "
                            f"cannot be monitored (unobservable, dropped)")
        return self._gains[i, jj].copy()

    def observer_matrices(self, mode, j) -> tuple[np.ndarray, np.ndarray]:
        """``(F, G)`` of observer O_ij: ``xhat' = F xhat + G [u; y]``."""
        i, jj = self._mode_index(mode), self._output_index(j)
        mm, L = self.models[i], self.gain(i, jj)
        F = mm.A - np.outer(L, mm.C[jj])
        G = np.zeros((self.n_states, self.n_inputs + self.n_outputs))
        G[:, :self.n_inputs] = mm.B - np.outer(L, mm.D[jj])
        G[:, self.n_inputs + jj] = L
        return F, G

    def blocks(self, dt: float) -> BlockBank:
        """The stacked discrete observers for sample period ``dt`` (cached)."""
        key = round(float(dt), 15)
        if key not in self._blocks:
            No, n, q = len(self.pairs), self.n_states, self.n_inputs + self.n_outputs
            Phi, Ga, Gb = np.empty((No, n, n)), np.empty((No, n, q)), np.empty((No, n, q))
            h, jv = np.empty((No, n)), np.zeros((No, q))
            for o, (i, j) in enumerate(self.pairs):
                F, G = self.observer_matrices(i, j)
                Phi[o], Ga[o], Gb[o] = discretize(F, G, dt, self.hold)
                h[o] = -self.models[i].C[j]
                jv[o, :self.n_inputs] = -self.models[i].D[j]
                jv[o, self.n_inputs + j] = 1.0
            self._blocks[key] = BlockBank(Phi, Ga, Gb, h, jv)
        return self._blocks[key]

    # ------------------------------------------------------------------
    def prepare(self, t, u, y) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        """Check and stack the data: ``(t, dt, w, missing)``.

        ``w = [u, y]`` has shape ``(N, p+m)``. A NaN measurement (a sensor
        dropout) is replaced by the last valid value of that output (0 before
        the first) and flagged in ``missing`` ``(N, m)``: the decision rules
        treat a missing sample as one no mode explains.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        N = t.size
        if N < 2:
            raise BankError(f"need at least 2 samples, got {N}")
        dts = np.diff(t)
        dt = float(np.median(dts))
        if not dt > 0 or np.max(np.abs(dts - dt)) > 1e-6 * dt + 1e-12:
            raise BankError("samples must be uniformly spaced in time (resample first); "
                            f"steps range from {dts.min():.3g} to {dts.max():.3g} s")
        u = np.asarray(u, dtype=float)
        p, m = self.n_inputs, self.n_outputs
        if u.ndim <= 1 and u.size == p:
            u = np.broadcast_to(u.reshape(1, p), (N, p))
        u = u.reshape(N, -1) if u.ndim == 1 else u
        y = np.asarray(y, dtype=float)
        y = y.reshape(N, -1) if y.ndim == 1 else y
        if u.shape != (N, p):
            raise BankError(f"u must have shape ({N}, {p}) (inputs {', '.join(self.input_names)}), "
                            f"got {u.shape}")
        if y.shape != (N, m):
            raise BankError(f"y must have shape ({N}, {m}) (outputs {', '.join(self.output_names)}), "
                            f"got {y.shape}")
        if not np.all(np.isfinite(u)):
            raise BankError("u must be finite (NaN or inf found in the inputs)")
        if np.any(np.isinf(y)):
            raise BankError("y must not hold inf (NaN marks a missing sample)")
        missing = np.isnan(y)
        if missing.any():
            y = _hold_last(y, missing)
        return t, dt, np.hstack([u, y]), missing

    def initial_states(self, x0=None) -> np.ndarray:
        """Stacked initial observer states: ``x0`` (n,) for every observer, zeros by default."""
        x0 = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != (self.n_states,):
            raise BankError(f"x0 must have {self.n_states} entries ({', '.join(self.state_names)})")
        return np.tile(x0, (len(self.pairs), 1))

    def to_grid(self, r: np.ndarray) -> np.ndarray:
        """``(N, N_o)`` observer outputs -> ``(N, M, m)`` with NaN where not monitored.

        When every observer is kept this is a view of ``r`` (no copy).
        """
        if len(self.pairs) == self.n_modes * self.n_outputs:
            # every observer kept: o = i * m + j is a plain reshape
            return np.asarray(r, dtype=float).reshape(r.shape[0], self.n_modes, self.n_outputs)
        out = np.full((r.shape[0], self.n_modes, self.n_outputs), np.nan)
        ii, jj = zip(*self.pairs)
        out[:, list(ii), list(jj)] = r
        return out

    def residuals(self, t, u, y, x0=None) -> np.ndarray:
        """Residuals ``(N, M, m)`` of the free-running bank (no resets: the paper's bank)."""
        t, dt, w, _ = self.prepare(t, u, y)
        r, _ = self.blocks(dt).run(self.initial_states(x0), w)
        return self.to_grid(r)

    def _thresholds(self, thresholds) -> np.ndarray:
        if thresholds is None:
            if self.thresholds is None:
                raise BankError("no thresholds: pass thresholds= (e.g. the paper's Table 4, or "
                                "diagnosis.thresholds_from_data on a fault-free run)")
            return self.thresholds
        return as_thresholds(thresholds, self.mode_names, self.output_names)

    def run(self, t, u, y, thresholds=None, method: str = "default", *, x0=None, mode0=None,
            options=None):
        """Diagnose a record: residuals, signatures, isolated outputs, modes.

        Parameters
        ----------
        t : (N,) array
            Uniformly spaced sample times (s).
        u : (N, p) array or (p,) constant
            Inputs (``bank.input_names`` order).
        y : (N, m) array
            Measured outputs (``bank.output_names`` order).
        thresholds : optional
            ``T_ij``, see :func:`diagnosis.as_thresholds`; default the bank's.
        method : {"default", "paper"}
            ``"paper"``: the reference paper's rules on the free-running bank.
            ``"default"``: see :mod:`diagnosis.engine`.
        x0 : (n,) array, optional
            Initial observer state (zeros).
        mode0 : str, optional
            Known initial mode (default method; else the automaton's initial).
        options : diagnosis.engine.Options, optional

        Returns
        -------
        DiagnosisResult
        """
        from .engine import run_default, run_paper

        T = self._thresholds(thresholds)
        t, dt, w, missing = self.prepare(t, u, y)
        if method == "paper":
            return run_paper(self, t, dt, w, T, x0, missing)
        if method == "default":
            return run_default(self, t, dt, w, T, x0, mode0, options, missing)
        raise BankError(f"method must be 'default' or 'paper', got {method!r}")

    def stream(self, dt: float, thresholds=None, method: str = "default", *, t0: float = 0.0,
               x0=None, mode0=None, options=None):
        """A streaming diagnoser: ``s.step(u_k, y_k)`` per sample, same numbers as :meth:`run`."""
        from .engine import Stream

        if method not in ("default", "paper"):
            raise BankError(f"method must be 'default' or 'paper', got {method!r}")
        return Stream(self, float(dt), self._thresholds(thresholds), method, t0, x0, mode0, options)


def _hold_last(y: np.ndarray, missing: np.ndarray) -> np.ndarray:
    N = y.shape[0]
    idx = np.where(~missing, np.arange(N)[:, None], -1)
    idx = np.maximum.accumulate(idx, axis=0)
    out = np.take_along_axis(np.nan_to_num(y), np.maximum(idx, 0), axis=0)
    out[idx < 0] = 0.0
    return out
