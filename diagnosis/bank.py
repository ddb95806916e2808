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

from collections.abc import Mapping

import numpy as np

from bondgraph.errors import HybondError

from .discretize import HOLDS
from .handover import HandoverMap
from .lti import BlockBank, _kernels_enabled
from .observers import check_poles, default_pole_speed
from .schemes import (SCHEMES, Observer, bias_visibility, build_observer, dc_sensitivity,
                      isolates, reached, reads_of, residual_noise)
from .thresholds import as_thresholds

__all__ = ["ObserverBank", "BankError", "ModeModel", "TIMES", "shortest_dwell"]

#: Time domains of the observers: continuous (integrating the interpolated
#: samples, the paper's) or discrete (on the exact zero-order-hold model).
TIMES = ("continuous", "discrete")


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
        The state-space model of every mode. All modes share the input and
        output vectors (same names and order); their states may differ (a
        storage element in derivative causality in one mode): the bank's
        state is the union of every mode's state names (``state_names``).
    poles : sequence of complex, or mapping of (mode, output) to sequence, optional
        Observer poles (continuous time, rad/s, strictly stable): one list for
        every observer, or one per ``(mode, j)`` (``j`` an output index or
        name). An observer of order ``r`` smaller than the list takes ``r``
        of them (:func:`~diagnosis.observers.select_poles`). Repeated poles
        are allowed. None: the default poles, see Notes.
    automaton : bondgraph.Automaton, optional
        The model's automaton; the default decision method uses its initial
        mode and guards as a prior.
    scheme : {"dos", "gos", "auto"}
        Which outputs observer ``O_ij`` reads (:mod:`diagnosis.schemes`):
        ``y_j`` only (the paper's DOS), every output but ``y_j`` (GOS), or
        per mode the one whose steady-state signature of every single sensor
        bias stands out most against the residual noise (see Notes).
        ``scheme_of[i]`` records what mode ``i`` uses, ``scheme_reason[i]``
        why.
    dt : float, optional
        Sample period the bank will run at (s): bounds the default poles;
        needed by ``time="discrete"``.
    time : {"continuous", "discrete"}
        Time domain of the observers (see Notes). ``"continuous"`` (the
        paper's observers, integrating the samples interpolated by ``hold``);
        ``"discrete"``: observers designed on the exact zero-order-hold
        discretisation at ``dt`` (inputs piecewise constant between samples,
        ``y`` read at the samples), with no residual transient at an input
        step. Poles are given in continuous time (rad/s) in both cases.
    min_dwell : float, optional
        Shortest time (s) the system stays in a mode (e.g.
        :func:`shortest_dwell` of a learning run): the default poles are made
        fast enough to settle within a quarter of it where the sampling
        allows (:func:`~diagnosis.observers.default_pole_speed`).
    noise : sequence of float, optional
        Measurement noise standard deviation per output: GOS residual weights
        ``1 / sigma`` and, with ``process_noise``, the full-output observers'
        Kalman gains.
    process_noise : float or sequence, optional
        Standard deviation of a white disturbance on each (union) state
        derivative; with ``noise`` the full-output observers get the
        steady-state Kalman gain (``control.lqe``) instead of placed poles.
    completions : mapping of mode to (n_U, n_i) array, optional
        The union state as a linear function of each mode's state, ``x_U =
        Mx_i x_i`` (a storage element in derivative causality in mode ``i``
        is a combination of that mode's states): the hand-over out of that
        mode then gives every other mode's observers the constrained value
        instead of their own estimate. :func:`diagnosis.completion.state_completions`
        computes them from a bond graph. Default: the selection of the
        mode's own states (other states unknown there).
    jumps : mapping of (mode a, mode b) to (n_b, n_a) array, optional
        State re-initialisation at a switch ``a -> b``, ``x_b = J x_a`` (the
        momentum shared when a clutch engages): the hand-over then applies it
        instead of continuity. :func:`diagnosis.completion.state_jumps`
        computes them from a bond graph.
    unobservable : {"error", "drop"}
        Kept for compatibility and no longer needed (either value gives the
        same bank): an unobservable ``(A_i, C_ij)`` gets an observer of its
        observable part, and every ``(mode, output)`` pair has a residual.
    hold : {"foh", "zoh"}, optional
        Inter-sample model of ``u`` and ``y`` for the exact discretisation of
        continuous-time observers (default ``"foh"``); a discrete-time bank
        is ``"zoh"`` by construction.
    thresholds : optional
        Default thresholds for :meth:`run` (see :func:`diagnosis.as_thresholds`).

    Notes
    -----
    Observer ``O_ij`` has index ``o = index[i, j]`` in the stacked system
    (``i * m + j`` when every pair is monitored). Its residual is the
    innovation ``r_ij = y_j - C_ij xhat_ij - D_ij u`` (DOS), or the weighted
    innovations of the outputs it reads (GOS). ``reads[i, j, f]`` says
    whether residual ``(i, j)`` reads sensor ``f``: a bias on sensor ``f``
    moves exactly those residuals; ``dc_sensitivity[i, j, f]`` is its
    steady-state effect per unit bias.

    **Reduced observers.** Each observer runs on the observable part of its
    mode's state seen from the outputs it reads (orthogonal staircase,
    :mod:`diagnosis.reduction`): order ``r <= n_i``, exact residual of the
    minimal system from ``u`` to those outputs. ``order[i, j]`` holds it. An
    output that no state and no input reaches in mode ``i``
    (``reached[i, j]`` False: a flow through a closed valve) cannot be
    estimated there; its residual is the measurement itself (order 0: the
    model says ``y_j = 0`` in that mode), so that mode still explains a
    zero reading and a bias on that sensor still shows.

    **Default poles** (``poles=None``): ``r`` distinct real poles
    ``-w0 (1 + 0.5 k / (r - 1))`` with ``w0 = 2 rho``, ``rho`` the largest
    eigenvalue modulus of every mode matrix (the fastest natural dynamics),
    raised to ``20 / min_dwell`` when ``min_dwell`` is given (time constant
    5 % of the shortest dwell: settled within a quarter of it), clipped to
    ``[1e-3, 0.1] * pi / dt`` when ``dt`` is given
    (:func:`~diagnosis.observers.default_pole_speed`). ``pole_speed`` holds
    ``w0`` (rad/s), ``pole_rule`` the rule as a sentence, and
    ``time_constant`` the slowest observer time constant ``1 / min |Re p|``
    over the bank, the time scale the decision defaults derive from.

    **Discrete time** (``time="discrete"``): each (reduced) observer is the
    one-step predictor on the exact ZOH model ``Ad = e^{A dt}``, ``Bd =
    int_0^dt e^{A s} ds B``::

        xhat[k+1] = Ad xhat[k] + Bd u[k] + L (y[k] - C xhat[k] - D u[k])
        r[k]      = y[k] - C xhat[k] - D u[k]

    with ``eig(Ad - L C) = exp(p dt)`` for the continuous poles ``p`` (so
    ``time_constant`` is the same as in continuous time), placed on the
    delta form ``(Ad - I)/dt`` for accuracy at fast sampling; the trackers'
    Kalman gains come from ``control.dlqe``. Stacked, this is the same
    :class:`~diagnosis.lti.BlockBank` with ``Gb = 0``; the observer states
    at sample ``k`` are predictions from the samples before ``k``, so a
    hand-over at ``k`` carries no measurement of the new mode. Exact for
    inputs that are constant between samples (commanded steps): a
    fault-free, noise-free record gives residuals at rounding level at every
    input step, where the continuous observers reading a ramp between two
    samples make a transient. A mode switch between two samples still makes
    a one-sample transient (the switching instant is not sampled).

    **Scheme ``auto``**: per mode, DOS and GOS are built; a scheme is scored
    by the weakest sensor's steady-state visibility, ``min_f || dc_sensitivity[i,
    :, f] sigma_f / sigma_r[i, :] ||`` (:func:`~diagnosis.schemes.bias_visibility`:
    the residual shift, in residual noise sigmas, of a one-sigma sustained
    bias; ``sigma_r`` the residuals' noise from ``noise``, 1 per output
    without it; needs ``dt``). Schemes that isolate every single sensor bias
    structurally come first; GOS replaces DOS only when it is
    ``AUTO_MARGIN`` times more visible (DOS absorbs a sustained bias into
    the estimate of a state the sensor alone measures: a level read by its
    own sensor). ``visibility[i]`` holds the chosen scheme's score per
    sensor. Without ``dt``: the first structurally isolating scheme.

    **Full-output observers** (``tracker(mode)``): one per mode, reading every
    output, for state estimation and mode tracking; ``tracker_algorithm[i]``
    says whether its gain is placed or Kalman.

    **Hand-over** (:meth:`handover`): at a switch the observers of the other
    modes restart from the estimate of the mode handing over, projected into
    their own coordinates (:mod:`diagnosis.handover`).

    ``algorithm[i, j]`` records the gain algorithm of each observer
    (``"place"``, ``"acker"``, ``"kalman"``, ``"none"`` for order 0).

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
    P. M. Frank, Automatica 26(3), 1990 (observer schemes).
    """

    def __init__(self, models, poles=None, automaton=None, *, scheme: str = "dos",
                 dt: float | None = None, noise=None, process_noise=None, completions=None,
                 jumps=None, time: str = "continuous", min_dwell: float | None = None,
                 unobservable: str = "error", hold: str | None = None, thresholds=None):
        if unobservable not in ("error", "drop"):
            raise BankError(f"unobservable must be 'error' or 'drop', got {unobservable!r}")
        if time not in TIMES:
            raise BankError(f"time must be one of {', '.join(TIMES)}, got {time!r}")
        if time == "discrete":
            if dt is None or not (np.isfinite(dt) and dt > 0):
                raise BankError("time='discrete' needs the sample period: pass dt= (s)")
            if hold not in (None, "zoh"):
                raise BankError(f"a discrete-time bank reads the inputs as piecewise constant "
                                f"between samples (zero-order hold); hold={hold!r} is for "
                                f"time='continuous'")
            hold = "zoh"
        hold = "foh" if hold is None else hold
        if hold not in HOLDS:
            raise BankError(f"hold must be one of {HOLDS}, got {hold!r}")
        if scheme not in SCHEMES:
            raise BankError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
        if not isinstance(models, Mapping):
            models = {getattr(mm, "mode", f"mode{k + 1}"): mm for k, mm in enumerate(models)}
        if not models:
            raise BankError("no mode models given")
        self.models = [ModeModel.of(name, mm) for name, mm in models.items()]
        first = self.models[0]
        for mm in self.models[1:]:
            for what in ("inputs", "outputs"):
                if getattr(mm, what) != getattr(first, what):
                    raise BankError(f"mode {mm.name!r} has {what} {getattr(mm, what)} but mode "
                                    f"{first.name!r} has {getattr(first, what)}; every mode of "
                                    f"a bank must share them")
            if mm.B.shape[1] != first.B.shape[1] or mm.C.shape[0] != first.C.shape[0]:
                raise BankError(f"mode {mm.name!r}: matrix shapes differ from mode {first.name!r}")
            if len(set(mm.states)) != len(mm.states):
                raise BankError(f"mode {mm.name!r}: repeated state names {mm.states}")
        self.mode_names = [mm.name for mm in self.models]
        union: list[str] = []
        for mm in self.models:
            union += [s for s in mm.states if s not in union]
        self.state_names, self.input_names = union, first.inputs
        self.output_names = first.outputs
        self.automaton = automaton
        self.hold = hold
        self.time = time
        self.dt = None if dt is None else float(dt)
        self.scheme = scheme
        self.thresholds = (None if thresholds is None else
                           as_thresholds(thresholds, self.mode_names, self.output_names))
        M, m, nU, p = len(self.models), len(self.output_names), len(union), first.B.shape[1]
        self.n_states, self.n_inputs, self.n_outputs, self.n_modes = nU, p, m, M
        # selection of each mode's states in the union state
        self._select = []
        for mm in self.models:
            S = np.zeros((mm.A.shape[0], nU))
            S[np.arange(mm.A.shape[0]), [union.index(s) for s in mm.states]] = 1.0
            self._select.append(S)
        # union state from each mode's state (hand-over sources)
        self._complete = [S.T.copy() for S in self._select]
        # union states a mode knows nothing about (none once completed)
        self._unknown = [np.eye(nU)[:, S.sum(axis=0) == 0] for S in self._select]
        for key, Mx in (completions or {}).items():
            i = self._mode_index(key)
            Mx = np.asarray(Mx, dtype=float)
            ni = self.models[i].A.shape[0]
            if Mx.shape != (nU, ni):
                raise BankError(f"completions[{key!r}] must have shape ({nU}, {ni}) (union "
                                f"states {', '.join(union)} from the states of mode "
                                f"{self.models[i].name!r}), got {Mx.shape}")
            if not np.allclose(self._select[i] @ Mx, np.eye(ni)):
                raise BankError(f"completions[{key!r}] must keep the mode's own states "
                                f"(its rows of {', '.join(self.models[i].states)} = identity)")
            self._complete[i] = Mx
            self._unknown[i] = np.zeros((nU, 0))
        self._jumps: dict = {}
        for (ka, kb), J in (jumps or {}).items():
            ia, ib = self._mode_index(ka), self._mode_index(kb)
            J = np.asarray(J, dtype=float)
            shape = (self.models[ib].A.shape[0], self.models[ia].A.shape[0])
            if J.shape != shape:
                raise BankError(f"jumps[({ka!r}, {kb!r})] must have shape {shape} (states of "
                                f"{self.models[ib].name!r} from those of {self.models[ia].name!r}),"
                                f" got {J.shape}")
            self._jumps.setdefault(ia, {})[ib] = J
        self.noise = None if noise is None else _per_output(noise, m, "noise")
        if process_noise is not None and self.noise is None:
            raise BankError("process_noise needs noise= (measurement noise per output) for a "
                            "Kalman gain")
        self.process_noise = (None if process_noise is None else
                              np.broadcast_to(np.asarray(process_noise, float), (nU,)).copy())
        # default poles: one speed for the whole bank
        self.pole_speed: float | None
        self.min_dwell = None if min_dwell is None else float(min_dwell)
        if poles is None:
            self.pole_speed, self.pole_rule = default_pole_speed(
                [mm.A for mm in self.models], dt, self.min_dwell)
        else:
            self.pole_speed, self.pole_rule = None, "given"
        weights = None if self.noise is None else 1.0 / np.where(self.noise > 0, self.noise, 1.0)
        self.reached = np.array([reached(mm) for mm in self.models])       # (M, m)
        self.monitored = np.zeros((M, m), dtype=bool)
        self.scheme_of: list[str] = []
        self.isolating: list[bool] = []
        built: dict[tuple[int, int], Observer] = {}
        self.visibility = np.full((M, m), np.nan)
        self.scheme_reason: list[str] = []
        sigma = self.noise if self.noise is not None else np.ones(m)
        for i, mm in enumerate(self.models):
            cands = [scheme] if scheme != "auto" else ["dos", "gos"]
            built_i = [self._scheme_observers(i, mm, c, poles, weights, sigma) for c in cands]
            k = 0 if scheme != "auto" else _pick_scheme(built_i, dt is not None)
            sch, obs, ok, vis = built_i[k]
            self.scheme_of.append(sch)
            self.isolating.append(ok)
            self.visibility[i] = vis
            if scheme == "auto":
                self.scheme_reason.append(_reason(built_i, k, dt is not None))
            for j, ob in obs.items():
                built[i, j] = ob
                self.monitored[i, j] = True
        self.pairs = [(i, j) for i in range(M) for j in range(m) if self.monitored[i, j]]
        self.index = -np.ones((M, m), dtype=int)
        for o, (i, j) in enumerate(self.pairs):
            self.index[i, j] = o
        if not self.pairs:
            raise BankError("no observer could be built: nothing can be monitored")
        self.observers = [built[ij] for ij in self.pairs]
        self.order = np.zeros((M, m), dtype=int)
        self.algorithm = np.full((M, m), "", dtype=object)
        self.reads = np.zeros((M, m, m), dtype=bool)
        self.dc_sensitivity = np.full((M, m, m), np.nan)
        for (i, j), ob in zip(self.pairs, self.observers):
            self.order[i, j] = ob.order
            self.algorithm[i, j] = ob.algorithm
            self.reads[i, j, list(ob.reads)] = True
            self.dc_sensitivity[i, j] = dc_sensitivity(ob, p, m)
        self.n_pad = max(1, int(self.order.max()))
        slow = [float(np.min(-ob.poles.real)) for ob in self.observers if ob.order]
        self.time_constant = 1.0 / min(slow) if slow else 0.0
        self._gains = {ij: ob.L for ij, ob in zip(self.pairs, self.observers)}
        self._poles_arg, self._dt = poles, dt
        self._trackers: dict[int, Observer] = {}
        self._handover: dict[int, HandoverMap] = {}
        self._blocks: dict[float, BlockBank] = {}

    def _scheme_observers(self, i, mm, sch, poles, weights, sigma):
        """``(scheme, {j: Observer}, isolates, visibility)`` of mode ``i`` under scheme ``sch``.

        ``visibility`` ``(m,)``: :func:`~diagnosis.schemes.bias_visibility` of
        a one-sigma bias on each sensor (NaN without a sample period).
        """
        p, m = self.n_inputs, self.n_outputs
        obs = {}
        ddt = self.dt if self.time == "discrete" else None
        for j in range(m):
            R = reads_of(sch, j, m)
            if poles is None:
                P = self.pole_speed
            else:
                P = check_poles(self._poles_for(poles, i, j),
                                what=f"mode {mm.name!r}, output {self.output_names[j]!r}")
            obs[j] = build_observer(mm, i, j, R, P, weights, None, self.output_names, dt=ddt)
        S = np.zeros((m, m))
        for j, ob in obs.items():
            S[j] = dc_sensitivity(ob, p, m)
        vis = np.full(m, np.nan)
        if self.dt is not None:
            sig_r = np.array([residual_noise(obs[j], sigma, p, self.dt, self.hold)
                              for j in range(m)])
            vis = bias_visibility(S, sig_r, sigma)
        return sch, obs, isolates(S), vis

    # -- coordinates -----------------------------------------------------
    def projection(self, mode, j) -> tuple[np.ndarray, np.ndarray]:
        """``(W, V)`` of observer O_ij over the union state: ``z = W x``, ``W V = I``.

        ``V z`` is the union state the observer's estimate stands for (with
        the mode's completion: states the mode does not have take their
        constrained value).
        """
        i, jj = self._mode_index(mode), self._output_index(j)
        ob = self._observer(i, jj)
        return ob.part.W @ self._select[i], self._complete[i] @ ob.part.V

    def handover(self, X: np.ndarray, from_mode) -> np.ndarray:
        """Observer states after a switch out of ``from_mode``: every other mode's
        observers restart from what ``from_mode``'s observers estimate.

        Parameters
        ----------
        X : (..., N_o, n_pad) array
            Stacked (padded) observer states, as :meth:`initial_states` and
            :class:`~diagnosis.lti.BlockBank` hold them; leading axes (e.g.
            time) are mapped alike.
        from_mode : str or int

        Returns
        -------
        array like ``X`` (a new array): the observers of ``from_mode``
        unchanged, every other observer set to the projection of the
        hand-over estimate into its own coordinates (see
        :mod:`diagnosis.handover`; a copy ``z_bj = z_aj`` when all observers
        estimate the same full state).
        """
        a = self._mode_index(from_mode)
        H = self._handover.get(a)
        if H is None:
            W = [ob.part.W for ob in self.observers]
            V = [ob.part.V for ob in self.observers]
            H = self._handover[a] = HandoverMap(
                W, V, [i for i, _ in self.pairs], [j for _, j in self.pairs], self._select,
                self._complete, self._unknown, a, self.n_pad, self._jumps.get(a))
        return H(X)

    def sensors_matching(self, fired, mode) -> list[int]:
        """Sensors whose single-bias signature in ``mode`` is exactly the residuals ``fired``.

        ``fired`` ``(m,)`` bool: which residual slots ``j`` of ``mode`` are
        above threshold. Sensor ``f``'s signature is the set of monitored
        residuals that read it (``reads[i, :, f]``): ``{f}`` under DOS (the
        paper's Table 2 column), every slot but ``f`` under GOS. Returns the
        matching sensor indices (empty: no single sensor bias explains the
        pattern). Decision rules read a GOS mode through this, never as
        "slot j fired -> sensor j".
        """
        i = self._mode_index(mode)
        fired = np.asarray(fired, dtype=bool).reshape(self.n_outputs)
        mon = self.monitored[i]
        sig = self.reads[i] & mon[:, None]                      # (slot j, sensor f)
        return [f for f in range(self.n_outputs)
                if sig[:, f].any() and np.array_equal(sig[:, f], fired & mon)]

    def state_estimate(self, X: np.ndarray, mode) -> np.ndarray:
        """Union-state estimate ``(..., n_U)`` from the observers of ``mode`` (least squares)."""
        i = self._mode_index(mode)
        os_ = [o for o, (ii, _) in enumerate(self.pairs) if ii == i]
        W = np.vstack([self.projection(*self.pairs[o])[0] for o in os_])
        Z = np.concatenate([np.asarray(X)[..., o, :self.observers[o].order] for o in os_], axis=-1)
        return Z @ np.linalg.pinv(W).T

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

    def _observer(self, i: int, j: int) -> Observer:
        if not self.monitored[i, j]:
            raise BankError(f"mode {self.mode_names[i]!r}, output {self.output_names[j]!r} "
                            f"cannot be monitored")
        return self.observers[self.index[i, j]]

    def observer(self, mode, j) -> Observer:
        """The :class:`~diagnosis.schemes.Observer` O_ij (order, outputs read, gain, algorithm)."""
        return self._observer(self._mode_index(mode), self._output_index(j))

    def gain(self, mode, j) -> np.ndarray:
        """Gain of the observer of ``mode`` for output ``j``, in the mode's state coordinates.

        ``j`` is a 0-based output index (or an output name). Shape ``(n_i,)``
        for an observer reading one output (DOS), ``(n_i, q)`` for one
        reading ``q`` outputs (GOS). For a reduced observer it is ``V L``:
        the injection its correction makes on the mode's state.
        """
        i, jj = self._mode_index(mode), self._output_index(j)
        ob = self._observer(i, jj)
        L = ob.part.V @ ob.L
        return L[:, 0].copy() if L.shape[1] == 1 else L

    def observer_matrices(self, mode, j) -> tuple[np.ndarray, np.ndarray]:
        """``(F, G)`` of observer O_ij in its own coordinates: ``z' = F z + G [u; y]``
        (``time="continuous"``), or ``z[k+1] = F z[k] + G [u[k]; y[k]]`` (``"discrete"``)."""
        ob = self.observer(mode, j)
        return ob.F.copy(), ob.G.copy()

    def tracker(self, mode) -> Observer:
        """The full-output observer of ``mode`` (reads every output).

        Its gain is the steady-state Kalman gain (``control.lqe``) when the
        bank has ``noise`` and ``process_noise``, else placed poles (the
        bank's poles or default poles). For state estimation and mode
        tracking: :meth:`track`.
        """
        i = self._mode_index(mode)
        ob = self._trackers.get(i)
        if ob is None:
            mm = self.models[i]
            R = tuple(range(self.n_outputs))
            kal = None
            if self.process_noise is not None:
                Qx = np.diag((self._select[i] @ self.process_noise) ** 2)
                assert self.noise is not None  # process_noise needs noise (checked above)
                Rn = np.diag(np.maximum(self.noise[list(R)], 1e-300) ** 2)
                kal = (Qx, Rn)
            P: float | np.ndarray | None
            if self._poles_arg is None:
                P = self.pole_speed
            elif isinstance(self._poles_arg, Mapping):
                P = self.pole_speed if self.pole_speed is not None else default_pole_speed(
                    [m_.A for m_ in self.models], self._dt, self.min_dwell)[0]
            else:
                P = check_poles(self._poles_arg, what=f"mode {mm.name!r}, full-output observer")
            ob = self._trackers[i] = build_observer(
                mm, i, -1, R, P, None, kal, self.output_names,
                dt=self.dt if self.time == "discrete" else None)
        return ob

    @property
    def tracker_algorithm(self) -> list[str]:
        """Gain algorithm of each mode's full-output observer."""
        return [self.tracker(i).algorithm for i in range(self.n_modes)]

    def track(self, t, u, y, x0=None):
        """Run every mode's full-output observer over a record.

        Returns
        -------
        states : (N, M, n_U) array
            Union-state estimate of each mode's observer (NaN for states the
            mode does not have or its outputs do not see).
        innovations : (N, M, m) array
            ``y - C_i xhat - D_i u``.
        """
        t, dt, w, _ = self.prepare(t, u, y)
        N, M, m, p = t.size, self.n_modes, self.n_outputs, self.n_inputs
        states = np.full((N, M, self.n_states), np.nan)
        innov = np.full((N, M, m), np.nan)
        x0 = np.zeros(self.n_states) if x0 is None else np.asarray(x0, float).reshape(-1)
        for i in range(M):
            ob = self.tracker(i)
            r = max(1, ob.order)
            Phi, Ga, Gb = (np.zeros((1, r, r)), np.zeros((1, r, w.shape[1])),
                           np.zeros((1, r, w.shape[1])))
            if ob.order:
                Phi[0], Ga[0], Gb[0] = self._discrete(ob, dt)
            B = BlockBank(Phi, Ga, Gb, np.zeros((1, r)), np.zeros((1, w.shape[1])))
            z0 = np.zeros((1, r))
            z0[0, :ob.order] = ob.part.W @ (self._select[i] @ x0)
            Z = B.run(z0, w, return_states=True)[2][:, 0, :ob.order]
            x = Z @ ob.part.V.T                                  # (N, n_i) observable part
            mm = self.models[i]
            R = list(ob.reads)
            innov[:, i, R] = w[:, p + np.array(R)] - x @ mm.C[R].T - w[:, :p] @ mm.D[R].T
            seen = np.abs(ob.part.V).max(axis=1) > 0 if not ob.part.full else np.ones(
                mm.A.shape[0], bool)
            cols = [self.state_names.index(s) for s in mm.states]
            xs = np.where(seen[None], x, np.nan)
            states[:, i, cols] = xs
        return states, innov

    def _discrete(self, ob: Observer, dt: float):
        try:
            return ob.discrete(dt, self.hold)
        except ValueError:
            raise BankError(f"the bank's observers are designed in discrete time for dt = "
                            f"{self.dt:.6g} s; the data are sampled every {dt:.6g} s (build the "
                            f"bank with dt={dt:.6g}, or time='continuous')") from None

    def blocks(self, dt: float) -> BlockBank:
        """The stacked discrete observers for sample period ``dt`` (cached).

        Observers of order ``r < n_pad`` are padded with zero states (zero
        dynamics, no input, no output weight): they stay at zero.
        """
        key = round(float(dt), 15)
        if key not in self._blocks:
            No, n, q = len(self.pairs), self.n_pad, self.n_inputs + self.n_outputs
            Phi, Ga, Gb = np.zeros((No, n, n)), np.zeros((No, n, q)), np.zeros((No, n, q))
            h, jv = np.zeros((No, n)), np.zeros((No, q))
            orders = []
            for o, ob in enumerate(self.observers):
                r = ob.order
                orders.append(r)
                if r:
                    Phi[o, :r, :r], Ga[o, :r], Gb[o, :r] = self._discrete(ob, dt)
                    h[o, :r] = ob.h
                jv[o] = ob.jv
            self._blocks[key] = BlockBank(Phi, Ga, Gb, h, jv, orders=orders)
        return self._blocks[key]

    # ------------------------------------------------------------------
    def prepare(self, t, u, y) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        """Check and stack the data: ``(t, dt, w, missing)``.

        ``w = [u, y]`` has shape ``(N, p+m)``. A NaN measurement (a sensor
        dropout) is replaced by the last valid value of that output (0 before
        the first) and flagged in ``missing`` ``(N, m)``: the decision rules
        treat a missing sample as one no mode explains.
        """
        if _kernels_enabled():
            # stacked and checked in one compiled pass (the same values and errors)
            from .kernels import stacked

            t, dt, u, y = self._shaped(t, u, y)
            w, flags = stacked(u, y)
            if not flags:
                return t, dt, w, np.zeros(y.shape, dtype=bool)
            self._values_checked(u, y)          # raises (inputs first, as below)
            missing = np.isnan(y)
            y = _hold_last(y, missing)
            return t, dt, np.hstack([u, y]), missing
        t, dt, u, y, missing = self._checked(t, u, y)
        return t, dt, np.hstack([u, y]), missing

    def _checked(self, t, u, y):
        """:meth:`prepare` without the stacking: ``(t, dt, u, y, missing)``."""
        t, dt, u, y = self._shaped(t, u, y)
        self._values_checked(u, y)
        missing = np.isnan(y)
        if missing.any():
            y = _hold_last(y, missing)
        return t, dt, u, y, missing

    @staticmethod
    def _values_checked(u, y) -> None:
        """The values :meth:`prepare` refuses: a non-finite input, an infinite output."""
        if not np.all(np.isfinite(u)):
            raise BankError("u must be finite (NaN or inf found in the inputs)")
        if np.any(np.isinf(y)):
            raise BankError("y must not hold inf (NaN marks a missing sample)")

    def _shaped(self, t, u, y):
        """``(t, dt, u, y)``: the sample times checked uniform, ``u`` and ``y``
        as ``(N, p)`` and ``(N, m)`` float arrays (values not checked)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        N = t.size
        if N < 2:
            raise BankError(f"need at least 2 samples, got {N}")
        if _kernels_enabled():
            from .kernels import uniform_step  # one pass, no full-size diff (same numbers)
            dt, lo, hi = uniform_step(t)
        else:
            dts = np.diff(t)
            dt, lo, hi = float(np.median(dts)), float(dts.min()), float(dts.max())
        # max |step - dt| is at the smallest or the largest step (rounding is monotone)
        if not dt > 0 or max(abs(hi - dt), abs(lo - dt)) > 1e-6 * dt + 1e-12:
            raise BankError("samples must be uniformly spaced in time (resample first); "
                            f"steps range from {lo:.3g} to {hi:.3g} s")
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
        return t, dt, u, y

    def initial_states(self, x0=None) -> np.ndarray:
        """Stacked, padded initial observer states ``(N_o, n_pad)``.

        ``x0`` is the union state (``state_names``, zeros by default), projected
        into each observer's coordinates (a copy of ``x0`` for a full-order
        observer of a mode with every state).
        """
        x0 = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        if x0.shape != (self.n_states,):
            raise BankError(f"x0 must have {self.n_states} entries ({', '.join(self.state_names)})")
        X = np.zeros((len(self.pairs), self.n_pad))
        for o, ((i, _), ob) in enumerate(zip(self.pairs, self.observers)):
            X[o, :ob.order] = ob.part.W @ (self._select[i] @ x0)
        return X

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
        t, dt, u, y, _ = self._checked(t, u, y)
        blocks, X0 = self.blocks(dt), self.initial_states(x0)
        if _kernels_enabled():
            from .kernels import run_split  # reads u and y in place: no stacked copy
            r, _ = run_split(blocks, X0, u, y)
        else:
            r, _ = blocks.run(X0, np.hstack([u, y]))
        return self.to_grid(r)

    def _thresholds(self, thresholds) -> np.ndarray:
        if thresholds is None:
            if self.thresholds is None:
                raise BankError("no thresholds: pass thresholds= (e.g. the paper's Table 4, or "
                                "diagnosis.thresholds_from_data on a fault-free run)")
            return self.thresholds
        return as_thresholds(thresholds, self.mode_names, self.output_names)

    def run(self, t, u, y, thresholds=None, method: str | None = None, *, x0=None, mode0=None,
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
        method : str, optional
            A registered decision method (:mod:`diagnosis.methods`):
            ``"rewind"`` (hybond's own and the default; ``"default"`` and
            None name it, see :mod:`diagnosis.rewind`) or ``"paper"`` (the
            reference paper's rules on the free-running bank). The result's
            ``method`` is the canonical name (never ``"default"``).
        x0 : (n,) array, optional
            Initial observer state (zeros).
        mode0 : str, optional
            Known initial mode (default method; else the automaton's initial).
        options : optional
            The method's tuning (:class:`diagnosis.Options` for ``"rewind"``).

        Returns
        -------
        DiagnosisResult
        """
        from .methods import UnknownMethodError, get_method

        try:
            dm = get_method(method)
        except UnknownMethodError as exc:
            raise BankError(str(exc)) from None
        T = self._thresholds(thresholds)
        t, dt, w, missing = self.prepare(t, u, y)
        # results, summaries and figures name the method for what it is
        return dm.run(self, t, dt, w, missing, T, x0=x0, mode0=mode0, options=options,
                      label=dm.name)

    def stream(self, dt: float, thresholds=None, method: str | None = None, *, t0: float = 0.0,
               x0=None, mode0=None, options=None):
        """A streaming diagnoser: ``s.step(u_k, y_k)`` per sample, same numbers as :meth:`run`."""
        from .methods import UnknownMethodError, get_method
        from .streaming import Stream

        try:
            name = get_method(method).name
        except UnknownMethodError as exc:
            raise BankError(str(exc)) from None
        return Stream(self, float(dt), self._thresholds(thresholds), name, t0, x0, mode0, options)


#: ``scheme="auto"`` leaves DOS (the paper's scheme) for GOS only when GOS keeps
#: the weakest sensor bias this many times more visible.
AUTO_MARGIN = 1.5


def _pick_scheme(built, have_noise_model: bool) -> int:
    """Index of the scheme ``auto`` takes among ``built`` (DOS first, then GOS).

    The schemes that isolate every single sensor bias structurally come
    first; among them (or among all when none does) the one whose weakest
    sensor bias keeps the largest steady-state visibility against the
    residual noise; DOS on ties. Without a sample period (no noise model of
    the residuals) the first structurally isolating scheme, else DOS.
    """
    iso = [k for k, b in enumerate(built) if b[2]]
    if not have_noise_model:
        return iso[0] if iso else 0
    pool = iso or list(range(len(built)))
    score = [float(np.min(built[k][3])) for k in pool]
    best = max(range(len(pool)), key=lambda q: (score[q], -pool[q]))
    # DOS (the paper's) unless the other keeps a clearly better signature
    if pool[best] != 0 and 0 in pool and score[best] <= AUTO_MARGIN * score[pool.index(0)]:
        return 0
    return pool[best]


def _reason(built, k: int, have_noise_model: bool) -> str:
    """Why ``auto`` took ``built[k]``, one sentence."""
    parts = []
    for sch, _, ok, vis in built:
        v = ("" if not have_noise_model else
             f", weakest 1-sigma bias {np.min(vis):.3g} residual sigmas")
        parts.append(f"{sch}: {'isolates' if ok else 'does not isolate'}{v}")
    return f"{built[k][0]} ({'; '.join(parts)})"


def shortest_dwell(t, modes) -> float | None:
    """Shortest time spent in one mode between two switches of a record (s).

    ``modes`` is the mode at each sample (names or indices, e.g. a
    simulated run's ``flow_mode``). The first and last stays are censored by
    the record's ends and count only when no complete stay exists. None
    when the record never switches. For
    ``ObserverBank(..., min_dwell=...)`` from a learning run.
    """
    t = np.asarray(t, float).reshape(-1)
    modes = np.asarray(modes)
    if t.size < 2:
        return None
    ks = np.flatnonzero(modes[1:] != modes[:-1]) + 1
    if ks.size == 0:
        return None
    edges = np.concatenate([[0], ks, [t.size - 1]])
    stays = np.diff(t[edges])
    inner = stays[1:-1]
    return float(inner.min() if inner.size else stays.max())


def _per_output(v, m: int, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(m, float(a[0]))
    if a.shape != (m,) or np.any(~np.isfinite(a)) or np.any(a < 0):
        raise BankError(f"{what} must be one non-negative number or one per output ({m}), got {v!r}")
    return a


def _hold_last(y: np.ndarray, missing: np.ndarray) -> np.ndarray:
    N = y.shape[0]
    idx = np.where(~missing, np.arange(N)[:, None], -1)
    idx = np.maximum.accumulate(idx, axis=0)
    out = np.take_along_axis(np.nan_to_num(y), np.maximum(idx, 0), axis=0)
    out[idx < 0] = 0.0
    return out
