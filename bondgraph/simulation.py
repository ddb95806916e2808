"""Hybrid simulation of a switched bond graph: linear flows and automaton jumps.

The continuous flow of each mode is its derived state space
``x' = A x + B u, y = C x + D u``, advanced by the exact discretisation of the
mode (zero-order hold of the inputs); the discrete jumps are the automaton's
transitions, whose guards read the *true* outputs. Switching instants are
located by root finding between samples and the step restarts from them.

Conventions
-----------
* Samples on the uniform grid ``t_k = k dt``, ``k = 0..N``, ``N = floor(t_end/dt)``.
* An input given as an array over the samples, or as a step profile (a
  scenario's ``steps:``), is held: its value at ``t_k`` on ``[t_k, t_k+1)``.
  An input given as any other function of time is *integrated*: over each
  step it is the quadratic through its values at the step's three
  Gauss-Legendre nodes, integrated exactly against the mode's exponential
  (:mod:`bondgraph.smooth_inputs`; local error of order ``dt^7`` for a smooth
  input, a jump that falls on a sample is taken exactly as held). The
  onset/end times of actuator and discrete faults are break points, honoured
  exactly (not rounded to the grid).
* A guard holds at ``t`` when its boolean expression over the outputs at ``t``
  is true; the switch happens at the first instant it holds. Guards are checked
  at every sample and located between the last sample where no guard held and
  the first where one does; an affine guard that holds only between two samples
  is found from the sign change of its slope (constant inputs).
* Energy variables are continuous across a switch (see :func:`carry_state`).

Notes
-----
Between break points the input ``u`` is constant, so the grid recursion
``x_{k+1} = Phi x_k + Gamma u`` has the closed form
``x_{k+j} = Phi^j x_k + Gamma_j u`` with ``Gamma_j = sum_{i<j} Phi^i Gamma``:
both are tabulated once per (mode, dt) for a chunk of ``j = 0..m`` and a whole
chunk of samples is one matrix product. Guards are evaluated on the chunk
vectorised; the chunk is cut at the first sample where one holds, and the
crossing of the relation that flipped is refined with Brent's method on
``lhs - rhs`` along the exact inter-sample solution
``x(t_k + tau) = Phi(tau) x_k + Gamma(tau) u``, where ``Phi(tau), Gamma(tau)``
come from the matrix exponential of ``[[A, B], [0, 0]] tau`` [1]_.
The flow of one mode lives in :mod:`bondgraph.flow`, the compiled guards in
:mod:`bondgraph.guards`, the state carried across switches in
:mod:`bondgraph.reinit`; this module runs the automaton.

References
----------
.. [1] C. Van Loan, "Computing integrals involving the matrix exponential",
   IEEE Trans. Automatic Control 23(3), 395-404, 1978.
.. [2] M. Abboudi, F. Belmajdoub, "Hybrid Diagnosis Method Applied to Switched
   Mechatronic Systems", JESA 54(5), 2021, section 3.1 and Figures 5, 12, 13.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import scipy.optimize

from . import compiled
from .errors import HybondError, ModelError, SimulationError
from .faults import (ActuatorFault, Fault, SensorFault, SwitchStuck, add_noise,
                     apply_sensor_faults)
from .flow import CHUNK, LinearFlow
from .guards import CompiledGuards
from .limits import MAX_SAMPLES
from .model import BondGraph, Mode
from .reinit import StorageMap, state_union
from .smooth_inputs import NODES, is_piecewise_constant, node_gains, poly_propagator
from .statespace import StateSpaceModel
from .trajectory import Trajectory
from .units import signal_units

__all__ = ["simulate", "Simulator", "DeriveFn", "InputSpec"]

#: ``derive(model, mode, states=...) -> StateSpaceModel``.
DeriveFn = Callable[..., StateSpaceModel]
#: A constant, a function of time, or an array over the sample grid.
InputSpec = float | Callable[[Any], Any] | Sequence[float] | np.ndarray

_CHUNK_FIRST = 256  # first chunk after a start, switch or break point (then doubled)
_SNAP = 1e-9  # fraction of dt under which a time is taken to be on the grid
_UNSET = object()


def simulate(model: BondGraph, t_end: float, dt: float, x0: Sequence[float] | Mapping[str, float] | None = None,
             mode0: str | None = None, inputs: Mapping[str, InputSpec] | None = None,
             faults: Sequence[Fault] | None = None, noise: Mapping[str, float] | None = None,
             seed: int | None = None, states: str = "coenergy", *,
             derive: DeriveFn | None = None, parameters: Mapping[str, float] | None = None,
             zeno_count: int = 50, zeno_window: float | None = None, max_events: int = 1_000_000,
             progress: Callable[[float], None] | None = None) -> Trajectory:
    """Simulate the hybrid automaton of ``model`` from 0 to ``t_end``.

    Parameters
    ----------
    model : BondGraph
    t_end, dt : float
        Duration and sample time, s.
    x0 : sequence of float or mapping, optional
        Initial state of ``mode0`` (state-name order, or name -> value; missing
        names are 0). Default: rest.
    mode0 : str, optional
        Initial automaton mode; default the automaton's initial mode.
    inputs : mapping, optional
        Input name -> constant, function of ``t`` (called with an array of
        sample times when it accepts one, else per sample), or array over the
        ``N + 1`` samples. Inputs not named keep the model's source values
        (:attr:`StateSpaceModel.u0`).
    faults : sequence of Fault, optional
        See :mod:`bondgraph.faults`.
    noise : mapping, optional
        Output name -> standard deviation of gaussian measurement noise.
    seed : int, optional
        Seed of the noise generator.
    states : {"coenergy", "energy"}
        State variables: co-energy (the paper's ``(i, omega, l)``), the default
        here, in scenarios and in diagnosis (what sensors measure and initial
        conditions are given in), or energy (p, q; the default of
        :func:`bondgraph.derive_state_space` and ``hybond derive``).
    derive : callable, optional
        ``derive(model, mode, states=...) -> StateSpaceModel``; default
        :func:`bondgraph.derive_state_space`.
    parameters : mapping, optional
        Parameter name -> value overriding the model's.
    zeno_count, zeno_window : int, float
        Raise :class:`SimulationError` when ``zeno_count`` switches happen within
        ``zeno_window`` seconds (default ``10 dt``): chattering or a pair of
        guards true at once.
    max_events : int
        Upper bound on the number of switches.
    progress : callable, optional
        Called with the fraction of ``t_end`` done, now and then.

    Returns
    -------
    Trajectory

    Raises
    ------
    SimulationError
        Zeno behaviour, unknown names, bad inputs, a guard that cannot be located.
    """
    if derive is None:
        from .nonlinear import is_nonlinear
        if is_nonlinear(model):
            # Nonlinear laws: integrated flows beside the exact linear path.
            from .nonlinear_simulation import simulate_nonlinear
            return simulate_nonlinear(model, t_end, dt, x0, mode0, inputs, faults, noise, seed,
                                      states, parameters=parameters, zeno_count=zeno_count,
                                      zeno_window=zeno_window, max_events=max_events,
                                      progress=progress)
    sim = Simulator(model, dt, states=states, derive=derive, parameters=parameters,
                    faults=faults, zeno_count=zeno_count, zeno_window=zeno_window,
                    max_events=max_events)
    return sim.run(t_end, x0=x0, mode0=mode0, inputs=inputs, noise=noise, seed=seed,
                   progress=progress)


class Simulator:
    """Reusable hybrid simulator of one model at one sample time.

    :func:`simulate` builds one per call; build it yourself to run several
    scenarios on the same model and dt without re-deriving the modes.
    """

    def __init__(self, model: BondGraph, dt: float, states: str = "coenergy",
                 derive: DeriveFn | None = None, parameters: Mapping[str, float] | None = None,
                 faults: Sequence[Fault] | None = None, zeno_count: int = 50,
                 zeno_window: float | None = None, max_events: int = 1_000_000):
        if not (isinstance(dt, (int, float)) and _finite(dt) and dt > 0):
            raise SimulationError(f"dt must be a positive number of seconds, not {dt!r}")
        if states not in ("coenergy", "energy"):
            raise SimulationError(f"states must be 'coenergy' or 'energy', not {states!r}")
        if zeno_count < 2:
            raise SimulationError("zeno_count must be at least 2")
        self.model, self.dt, self.states = model, float(dt), states
        if derive is None:
            try:
                from .derive import derive_state_space
            except ImportError as exc:  # pragma: no cover - until the derivation lands
                raise SimulationError("simulation needs bondgraph.derive_state_space "
                                      "(or pass derive=...)") from exc
            derive = derive_state_space
        self._derive: Callable[..., StateSpaceModel] = derive
        self.parameters = dict(parameters or {})
        self.faults = list(faults or [])
        self.zeno_count, self.max_events = int(zeno_count), int(max_events)
        self.zeno_window = 10 * self.dt if zeno_window is None else float(zeno_window)
        self._pvals = model.parameter_values(self.parameters)
        self._systems: dict[str, LinearFlow] = {}
        self._guards: dict[tuple[str, str], CompiledGuards] = {}
        self._flow_model = model
        self._storage = StorageMap(model, self._pvals)
        self._progress: Callable[[float], None] | None = None
        self._n_steps = 1
        self._plan: Any = _UNSET   # data of the compiled path (bondgraph.compiled_run)
        self._check_faults()

    # -- modes ------------------------------------------------------------
    def _check_faults(self) -> None:
        first = self.system(self.model.resolve_mode(None))
        outputs, inputs = first.ss.outputs, first.ss.inputs
        for f in self.faults:
            if isinstance(f, SensorFault) and f.target not in outputs:
                raise SimulationError(f"{f.location}: {f.kind} fault on unknown output {f.target!r}; "
                                      f"outputs are {', '.join(outputs)}")
            if isinstance(f, ActuatorFault) and f.target not in inputs:
                raise SimulationError(f"{f.location}: {f.kind} fault on unknown input {f.target!r}; "
                                      f"inputs are {', '.join(inputs)}")
            if isinstance(f, SwitchStuck) and f.target not in self.model.switches:
                raise SimulationError(f"{f.location}: switch_stuck fault on {f.target!r}, which is "
                                      f"not a switched junction; switches are "
                                      f"{', '.join(self.model.switches) or '(none)'}")

    def system(self, mode: str) -> LinearFlow:
        """The numeric system of flow mode ``mode`` (derived once)."""
        sys_ = self._systems.get(mode)
        if sys_ is None:
            ss = self._derive(self._flow_model, mode, states=self.states)
            sys_ = LinearFlow(ss, self.parameters, self.dt)
            if self._systems:
                ref = next(iter(self._systems.values())).ss
                if list(ss.inputs) != list(ref.inputs) or list(ss.outputs) != list(ref.outputs):
                    raise SimulationError(f"modes {ref.mode!r} and {mode!r} have different "
                                          f"inputs or outputs")
            self._systems[mode] = sys_
        return sys_

    def flow_mode(self, mode: str, t: float) -> str:
        """Mode of the continuous flow at ``t``: ``mode`` with stuck switches forced."""
        forced = {f.target: f.state for f in self.faults
                  if isinstance(f, SwitchStuck) and f.active(t)}
        if not forced:
            return mode
        turned_off = set(self.model.modes[mode].off)
        for j, state in forced.items():
            (turned_off.discard if state == "on" else turned_off.add)(j)
        off = frozenset(turned_off)
        if off == frozenset(self.model.modes[mode].off):
            return mode
        for m in self._flow_model.modes.values():
            if frozenset(m.off) == off:
                return m.name
        # A combination no declared mode has: add it to a copy of the model, so
        # that derivation sees an ordinary mode (the user's model is untouched).
        name = mode + "[" + ",".join(f"{j}={s}" for j, s in sorted(forced.items())) + "]"
        modes = dict(self._flow_model.modes)
        modes[name] = Mode(name, tuple(sorted(off)), description="built for a stuck-switch fault")
        self._flow_model = dataclasses.replace(self._flow_model, modes=modes)
        return name

    def guards(self, mode: str, flow: str) -> CompiledGuards:
        key = (mode, flow)
        g = self._guards.get(key)
        if g is None:
            aut = self.model.automaton
            trs = aut.transitions_from(mode) if aut is not None else []
            g = CompiledGuards(trs, self.system(flow).ss.outputs, self._pvals)
            self._guards[key] = g
        return g

    # -- run --------------------------------------------------------------
    def run(self, t_end: float, x0=None, mode0: str | None = None,
            inputs: Mapping[str, InputSpec] | None = None, noise: Mapping[str, float] | None = None,
            seed: int | None = None, progress: Callable[[float], None] | None = None) -> Trajectory:
        """Simulate from 0 to ``t_end``; see :func:`simulate`."""
        if not (isinstance(t_end, (int, float)) and _finite(t_end) and t_end > 0):
            raise SimulationError(f"t_end must be a positive number of seconds, not {t_end!r}")
        dt = self.dt
        if t_end / dt + 1 > MAX_SAMPLES:  # refused before any array is allocated
            raise SimulationError(f"t_end / dt = {t_end / dt:.3g} samples, more than the limit "
                                  f"of {MAX_SAMPLES:.0e} (bondgraph.limits.MAX_SAMPLES); "
                                  "shorten the run or lengthen dt")
        N = int(math.floor(t_end / dt + 1e-9))
        if N < 1:
            raise SimulationError(f"t_end ({t_end}) is shorter than one sample (dt = {dt})")
        t_grid = np.arange(N + 1, dtype=float)
        t_grid *= dt  # in place: the same k * dt, one array
        try:
            q = self.model.resolve_mode(mode0)
        except ModelError as exc:
            raise SimulationError(str(exc)) from None
        # x0 is a state of mode0; a stuck switch active at 0 carries it to the
        # flow mode like any change of dynamics.
        cur = q
        sys0 = self.system(cur)
        in_names, out_names = list(sys0.ss.inputs), list(sys0.ss.outputs)
        # the source values with this run's parameter overrides (not the file's)
        try:
            u_src = sys0.ss.input_vector(self.parameters)
        except ValueError as exc:
            raise SimulationError(str(exc)) from None
        U_nom, u_const = _input_table(inputs, in_names, u_src, t_grid)
        # functions of time integrated between samples (arrays and steps held)
        smooth = {} if u_const else {
            in_names.index(n): fn for n, fn in (inputs or {}).items()
            if callable(fn) and not is_piecewise_constant(fn)
            and not np.all(U_nom[:, in_names.index(n)] == U_nom[0, in_names.index(n)])}
        act = [f for f in self.faults if isinstance(f, ActuatorFault)]
        act_ix = [in_names.index(f.target) for f in act]
        breaks = sorted({b for f in self.faults if not isinstance(f, SensorFault)
                         for b in f.breakpoints if 0 < b < N * dt})
        x = _initial_state(x0, sys0)
        if u_const and not act and not breaks and compiled.enabled():
            pl = self._compiled_plan()
            if pl is not None:
                return self._run_compiled(pl, N, t_grid, U_nom, x, q, in_names, out_names, noise,
                                          seed, progress)
        union = self._state_union()
        rec = _Recorder(N, union, self._storage)
        events: list[tuple[float, str, str]] = []

        def u_rows(k0: int, m: int) -> np.ndarray:
            # Inputs of samples k0..k0+m-1, all before the next break point, so
            # the actuator faults active at k0 are those of every row.
            U = U_nom[k0:k0 + m].copy()
            for f, j in zip(act, act_ix):
                if f.active(k0 * dt):
                    U[:, j] = f.value(U[:, j])
            return U

        def u_at(t: float) -> np.ndarray:
            k = min(int(math.floor(t / dt + _SNAP)), N)
            u = U_nom[k].copy()
            if smooth and t != k * dt:
                for j, fn in smooth.items():
                    u[j] = _call_on_grid(in_names[j], fn, np.array([t]))[0]
            for f, j in zip(act, act_ix):
                if f.active(t):
                    u[j] = f.value(u[j])
            return u

        def nodes_of(base: np.ndarray, tn: np.ndarray, t0: float) -> np.ndarray:
            # inputs at the Gauss nodes tn (m, 3) of steps that all start at or
            # after t0 and end before the next break point: held columns keep
            # their sample value, functions of time are called, the actuator
            # faults active at t0 apply (they switch only at break points)
            Un = np.repeat(base[:, None, :], 3, axis=1)
            for j, fn in smooth.items():
                Un[:, :, j] = _call_on_grid(in_names[j], fn, tn.ravel()).reshape(tn.shape)
            for f, j in zip(act, act_ix):
                if f.active(t0):
                    Un[:, :, j] = np.asarray(f.value(Un[:, :, j].ravel())).reshape(tn.shape)
            return Un

        def grid_nodes(k0: int, m: int) -> np.ndarray:
            """Node inputs (m, 3, p) of the grid steps k0 .. k0 + m - 1."""
            tn = (np.arange(k0, k0 + m, dtype=float)[:, None] + NODES[None, :]) * dt
            return nodes_of(U_nom[k0:k0 + m], tn, k0 * dt)

        def step_nodes(t0: float, h: float) -> np.ndarray:
            """Node inputs (3, p) of the step [t0, t0 + h] (off the grid)."""
            k = min(int(math.floor(t0 / dt + _SNAP)), N)
            return nodes_of(U_nom[k:k + 1], (t0 + NODES * h)[None, :], t0)[0]

        self._progress, self._n_steps = progress, N
        t, g = 0.0, 0  # current time; next grid sample to write
        fresh = True   # just arrived at t by a start, switch or break point
        next_report = 0.0
        while True:
            if fresh:
                if abs(t - g * dt) <= _SNAP * dt:
                    t = g * dt
                fm = self.flow_mode(q, t)
                u = u_at(t)
                if fm != cur:
                    x = self._storage.carry(x, self.system(cur).ss, self.system(fm).ss, u)
                    cur = fm
                sys_, guards = self.system(fm), self.guards(q, fm)
                # A guard of the mode just entered may hold already: switch at once.
                if guards:
                    hit = guards.holds(guards.truths(guards.values(sys_, x[None, :], u)))[0]
                    if hit.any():
                        q = self._switch(events, t, q, guards.targets[int(np.argmax(hit))])
                        continue
                if t == g * dt:
                    rec.write(g, x[None, :], u[None, :], sys_, q, fm)
                    g += 1
                fresh = False
            if g > N:
                break
            if progress is not None and t >= next_report:
                progress(t / (N * dt))
                next_report = t + 0.02 * N * dt
            nb = next((b for b in breaks if b > t + _SNAP * dt), math.inf)
            if t == (g - 1) * dt:
                steps = N - (g - 1)
                if nb < math.inf:  # grid points strictly before the break point
                    steps = min(steps, int(math.ceil((nb - t) / dt - _SNAP)) - 1)
                if steps >= 1:
                    w, x, ev = self._advance(sys_, guards, x, g - 1, steps, u if u_const else None,
                                             u_rows, rec, q, fm, grid_nodes if smooth else None)
                    g += w
                    if ev is None:
                        t = (g - 1) * dt
                        u = u_at(t)
                    else:
                        t, target, x = ev
                        q = self._switch(events, t, q, target)
                        fresh = True
                    continue
            # A partial step, from t to the next grid point or break point.
            t_to = min(g * dt, nb)
            x_new, ev = self._partial(sys_, guards, x, u, t_to - t,
                                      step_nodes(t, t_to - t) if smooth else None)
            if ev is None:
                x, t = x_new, t_to
            else:
                tau, target, x = ev
                t = t + tau
                q = self._switch(events, t, q, target)
            fresh = True
        if progress is not None:
            progress(1.0)

        U = U_nom.copy()
        for f, j in zip(act, act_ix):
            on = f.active(t_grid)
            U[on, j] = f.value(U[on, j])
        Y = self._outputs(rec, U)
        Ym = add_noise(Y, out_names, noise, np.random.default_rng(seed)) if noise else Y
        Ym = apply_sensor_faults(t_grid, Ym, out_names, self.faults)  # a copy
        return Trajectory(t=t_grid, x=rec.X, u=U, u_nominal=U_nom, y=Y, y_measured=Ym,
                          mode=rec.mode_array(rec.qi), flow_mode=rec.mode_array(rec.fi),
                          events=events, state_names=union, input_names=in_names,
                          output_names=out_names, faults=list(self.faults),
                          model_name=self.model.name, dt=dt, units=signal_units(self.model))

    def _compiled_plan(self):
        if self._plan is _UNSET:
            from . import compiled_run
            self._plan = compiled_run.plan(self)
        return self._plan

    def _run_compiled(self, pl, N: int, t_grid: np.ndarray, U_nom: np.ndarray, x: np.ndarray,
                      q: str, in_names: list[str], out_names: list[str], noise, seed,
                      progress) -> Trajectory:
        """:meth:`run` on the compiled kernel (:mod:`bondgraph.compiled_run`): same results."""
        from . import compiled_run

        X, qi, Y, events = compiled_run.run(self, pl, N, U_nom, x, q, progress, self._zeno_error)
        if progress is not None:
            progress(1.0)
        U = U_nom.copy()
        Ym = add_noise(Y, out_names, noise, np.random.default_rng(seed)) if noise else Y
        Ym = apply_sensor_faults(t_grid, Ym, out_names, self.faults)  # a copy
        # flow_mode is mode itself: without stuck switches they are equal
        mode = compiled_run.mode_names(pl, qi)
        return Trajectory(t=t_grid, x=X, u=U, u_nominal=U_nom, y=Y, y_measured=Ym,
                          mode=mode, flow_mode=mode, events=events,
                          state_names=list(pl.union), input_names=in_names,
                          output_names=out_names, faults=list(self.faults),
                          model_name=self.model.name, dt=self.dt,
                          units=signal_units(self.model))

    # -- pieces of the run --------------------------------------------------
    def _outputs(self, rec: "_Recorder", U: np.ndarray) -> np.ndarray:
        """True outputs of every sample, each with the output map of its flow mode."""
        used = [self.system(name) for name in rec.names]
        first = used[0]
        cols = rec.columns(first)
        same = all(np.array_equal(s.C, first.C) and np.array_equal(s.D, first.D)
                   and rec.columns(s) == cols for s in used[1:])
        if same:  # one output map for all (the paper's modes): no row gathering
            X = rec.X if cols == list(range(len(rec.union))) else rec.X[:, cols]
            return first.outputs(X, U)
        Y = np.empty((rec.X.shape[0], first.C.shape[0]))
        for name, rows in rec.rows_by_flow_mode().items():
            s = self.system(name)
            Y[rows] = s.outputs(rec.X[rows][:, rec.columns(s)], U[rows])
        return Y

    def _state_union(self) -> list[str]:
        """States of every declared mode, in storage-element file order."""
        def states_of(m: str):
            ss = self.system(m).ss
            return ss.states, ss.state_elements

        return state_union(self.model, states_of)

    def _switch(self, events: list, t: float, q: str, target: str) -> str:
        events.append((float(t), q, target))
        n = len(events)
        if n >= self.zeno_count and t - events[n - self.zeno_count][0] <= self.zeno_window:
            raise self._zeno_error(events)
        if n > self.max_events:
            raise SimulationError(f"more than max_events = {self.max_events} switches by "
                                  f"t = {t:.9g} s")
        return target

    def _zeno_error(self, events: list) -> SimulationError:
        n, t = len(events), events[-1][0]
        seen = sorted({m for _, a, b in events[-self.zeno_count:] for m in (a, b)})
        return SimulationError(
            f"Zeno behaviour: {self.zeno_count} switches between t = "
            f"{events[n - self.zeno_count][0]:.9g} s and t = {t:.9g} s among modes "
            f"{', '.join(seen)}; the guards chatter or hold at once (add hysteresis "
            f"to the guards, or raise zeno_count / lower zeno_window)")

    def _advance(self, sys_: LinearFlow, guards: CompiledGuards, x: np.ndarray, k0: int, steps: int,
                 u_const: np.ndarray | None, u_rows, rec: "_Recorder", q: str, fm: str,
                 grid_nodes: Callable[[int, int], np.ndarray] | None = None):
        """Whole grid steps from sample ``k0`` (written); returns ``(written, x, event)``.

        ``event`` is ``(time, target, state at that time)`` or None.
        ``grid_nodes(k, m)``: the inputs at the Gauss nodes of steps ``k .. k + m - 1``
        when some input is integrated (a function of time), else None.
        """
        dt, n = self.dt, sys_.n
        done = 0
        # Chunks grow from short (a switch may come soon: little is computed in
        # vain) to long (few Python round trips on a long quiet stretch).
        cap = _CHUNK_FIRST
        while done < steps:
            mc = min(cap, steps - done)
            cap = min(2 * cap, CHUNK)
            k = k0 + done
            if u_const is not None:
                P, G = sys_.chunk()
                X = (P[:(mc + 1) * n] @ x + G[:(mc + 1) * n] @ u_const).reshape(mc + 1, n)
                U = u_const
            elif grid_nodes is not None:
                U = u_rows(k, mc + 1)
                Un = grid_nodes(k, mc)
                X = _node_recursion(sys_, self._gains(sys_, dt), x, Un)
            else:
                U = u_rows(k, mc + 1)
                X = sys_.recursion(x, U[:mc])
            if guards:
                graze = U.ndim == 1 and guards.affine
                if graze:
                    H, Dh = guards.values_and_slopes(sys_, X, U)
                else:
                    H = guards.values(sys_, X, U)
                T = guards.truths(H)
                hold = np.asarray(guards.holds(T).any(axis=1))
                hold[0] = False  # no guard held at the written sample
                r = int(np.argmax(hold)) if hold.any() else mc + 1
                if graze:
                    # A guard may hold only between two samples (a peak of the
                    # signal crossing the level): look before the first sample
                    # where one holds.
                    gz = self._graze(sys_, guards, X, U, H, Dh, T, r - 1)
                    if gz is not None:
                        j, tau, target, xe = gz
                        if j > 0:
                            rec.write(k + 1, X[1:j + 1], U, sys_, q, fm)
                        return done + j, xe, ((k + j) * dt + tau, target, xe)
                if r <= mc:
                    if r > 1:
                        rec.write(k + 1, X[1:r], U if U.ndim == 1 else U[1:r], sys_, q, fm)
                    ua = U if U.ndim == 1 else U[r - 1]
                    tau, target, xe = self._locate(sys_, guards, X[r - 1], ua, dt,
                                                   T[r - 1], T[r],
                                                   Un[r - 1] if grid_nodes is not None else None)
                    return done + r - 1, xe, ((k + r - 1) * dt + tau, target, xe)
            rec.write(k + 1, X[1:], U if U.ndim == 1 else U[1:], sys_, q, fm)
            x = X[mc].copy()
            done += mc
            if self._progress is not None:
                self._progress((k + mc) / self._n_steps)
        return done, x, None

    def _graze(self, sys_: LinearFlow, guards: CompiledGuards, X: np.ndarray, u: np.ndarray,
               H: np.ndarray, Dh: np.ndarray, T: np.ndarray, upto: int):
        """First guard that holds strictly between two samples where it does not.

        For an affine relation ``h``, ``h' = a C (A x + B u)`` is affine in the
        state too; an interval where ``h'`` changes sign towards the true side
        while ``h`` is false at both ends (and close enough to the level for the
        slope to reach it) holds an extremum, found with Brent's method on
        ``h'``; if the extremum is on the true side, the crossing before it is
        the candidate switching instant. Intervals ``0 .. upto - 1`` are searched.
        Returns ``(interval, tau, target, state)`` or None.
        """
        if upto <= 0:
            return None
        dt = self.dt
        D = Dh[:upto + 1]
        cands = []
        for j, op in enumerate(guards.rel_ops):
            up = op in (">=", ">")
            a, b = D[:-1, j], D[1:, j]
            ext = (a > 0) & (b < 0) if up else (a < 0) & (b > 0)
            false_both = ~T[:upto, j] & ~T[1:upto + 1, j]
            near = np.abs(H[:upto, j]) <= 2.0 * np.maximum(np.abs(a), np.abs(b)) * dt
            cands += [(int(i), j, up) for i in np.flatnonzero(ext & false_both & near)]
        for i, j, up in sorted(cands):
            state = sys_.propagator(X[i], u)
            slope = lambda tau: float(guards.slopes(sys_, state(tau)[None, :], u)[0, j])  # noqa: E731
            level = lambda tau: float(guards.values(sys_, state(tau)[None, :], u)[0, j])  # noqa: E731
            t_ext = scipy.optimize.brentq(slope, 0.0, dt, xtol=1e-14 * dt, rtol=8.9e-16)
            h_ext = level(t_ext)
            if (h_ext < 0) if up else (h_ext > 0):
                continue
            tau = scipy.optimize.brentq(level, 0.0, t_ext, xtol=1e-14 * dt, rtol=8.9e-16) \
                if level(0.0) * h_ext < 0 else t_ext
            xe = state(tau)
            Tc = guards.truths(guards.values(sys_, xe[None, :], u))[0]
            Tc[j] = True
            hit = guards.holds(Tc[None, :])[0]
            if hit.any():
                return i, tau, guards.targets[int(np.argmax(hit))], xe
        return None

    def _partial(self, sys_: LinearFlow, guards: CompiledGuards, x: np.ndarray, u: np.ndarray, h: float,
                 nodes: np.ndarray | None = None):
        """One step of length ``h`` (off the grid); returns ``(x, event)``, event ``(tau, target, x)``.

        ``nodes``: the inputs at the step's Gauss nodes (3, p) when some input is
        integrated; ``u`` is then the input at the start of the step.
        """
        if nodes is None:
            Phi, Gam = sys_.expm(h)
            x_new = Phi @ x + Gam @ u
            U: np.ndarray = u
        else:
            Phi, G = node_gains(sys_.A, sys_.B, h)
            x_new = Phi @ x + np.einsum("inp,ip->n", G, nodes)
            _, inp = poly_propagator(sys_.A, sys_.B, h, x, nodes)
            U = np.vstack([u, inp(h)])
        if guards:
            X = np.vstack([x, x_new])
            T = guards.truths(guards.values(sys_, X, U))
            if guards.holds(T[1:])[0].any():
                return None, self._locate(sys_, guards, x, u, h, T[0], T[1], nodes)
        return x_new, None

    def _gains(self, sys_: LinearFlow, h: float) -> np.ndarray:
        """Node gains (3, n, p) of a grid step of ``sys_`` (cached per flow)."""
        cache = self.__dict__.setdefault("_node_gains", {})
        G = cache.get(id(sys_))
        if G is None:
            G = cache[id(sys_)] = node_gains(sys_.A, sys_.B, h)[1]
        return G

    def _locate(self, sys_: LinearFlow, guards: CompiledGuards, xa: np.ndarray, u: np.ndarray, h: float,
                Ta: np.ndarray, Tb: np.ndarray,
                nodes: np.ndarray | None = None) -> tuple[float, str, np.ndarray]:
        """First instant in ``(0, h]`` where a guard holds, from state ``xa`` under input ``u``.

        Every relation whose truth flips over the interval is solved for its
        crossing with Brent's method; at each crossing, in time order, the
        guards are evaluated with that relation on its new side. With
        ``nodes`` (inputs at the step's Gauss nodes) the input varies over the
        step as in :mod:`bondgraph.smooth_inputs`.
        """
        if nodes is None:
            state = sys_.propagator(xa, u)
            inp: Callable[[float], np.ndarray] = lambda tau: u  # noqa: E731
        else:
            state, inp = poly_propagator(sys_.A, sys_.B, h, xa, nodes)

        def h_rel(tau: float, j: int) -> float:
            return float(guards.values(sys_, state(tau)[None, :], inp(tau))[0, j])

        roots = []
        for j in map(int, np.flatnonzero(Ta != Tb)):
            fa, fb = h_rel(0.0, j), h_rel(h, j)
            if fa == 0.0:
                roots.append((0.0, j))
            elif fa * fb > 0:  # flipped on strictness only: at the end
                roots.append((h, j))
            else:
                tau = scipy.optimize.brentq(h_rel, 0.0, h, args=(j,), xtol=1e-14 * max(h, 1e-300),
                                            rtol=8.9e-16, maxiter=200)
                roots.append((tau, j))
        for tau, j in sorted(roots):
            xe = state(tau) if tau > 0 else xa.copy()
            T = guards.truths(guards.values(sys_, xe[None, :], inp(tau)))[0]
            T[j] = Tb[j]
            hit = guards.holds(T[None, :])[0]
            if hit.any():
                return tau, guards.targets[int(np.argmax(hit))], xe
        hit = guards.holds(Tb[None, :])[0]  # defensive: the end holds by construction
        return h, guards.targets[int(np.argmax(hit))], state(h)


class _Recorder:
    """Output arrays of a run, filled sample by sample or chunk by chunk."""

    def __init__(self, N: int, union: list[str], storage: "StorageMap"):
        self.union = union
        self.X = np.full((N + 1, len(union)), np.nan)
        self.qi = np.zeros(N + 1, dtype=np.int32)
        self.fi = np.zeros(N + 1, dtype=np.int32)
        self.names: list[str] = []
        self._code: dict[str, int] = {}
        self._maps: dict[str, tuple] = {}
        self._storage = storage

    def code(self, name: str) -> int:
        c = self._code.get(name)
        if c is None:
            c = self._code[name] = len(self.names)
            self.names.append(name)
        return c

    def columns(self, sys_: LinearFlow) -> list[int]:
        return [self.union.index(s) for s in sys_.ss.states]

    def write(self, k: int, X: np.ndarray, U: np.ndarray, sys_: LinearFlow, q: str, fm: str) -> None:
        m = self._maps.get(fm)
        if m is None:
            cols = self.columns(sys_)
            identity = cols == list(range(len(self.union)))
            # Columns of the union that are not states of this mode take the
            # value their constraint gives (derivative causality).
            extra = self._storage.completion(sys_.ss, self.union) if not identity else None
            m = self._maps[fm] = (identity, cols, extra)
        identity, cols, extra = m
        rows = slice(k, k + X.shape[0])
        if identity:
            self.X[rows] = X
        else:
            vals = np.full((X.shape[0], len(self.union)), np.nan)
            if extra is not None:
                Mx, Mu = extra
                vals[:] = X @ Mx.T + (Mu @ U if U.ndim == 1 else U @ Mu.T)
            vals[:, cols] = X
            self.X[rows] = vals
        self.qi[rows] = self.code(q)
        self.fi[rows] = self.code(fm)

    def rows_by_flow_mode(self) -> dict[str, np.ndarray]:
        out = {}
        for name, c in self._code.items():
            rows = np.flatnonzero(self.fi == c)
            if rows.size:
                out[name] = rows
        return out

    def mode_array(self, idx: np.ndarray) -> np.ndarray:
        return np.array(self.names, dtype=str)[idx]


def _initial_state(x0, sys_: LinearFlow) -> np.ndarray:
    names = list(sys_.ss.states)
    if x0 is None:
        return np.zeros(len(names))
    if isinstance(x0, Mapping):
        unknown = set(x0) - set(names)
        if unknown:
            raise SimulationError(f"x0 names unknown state(s) {', '.join(sorted(unknown))}; "
                                  f"states of mode {sys_.ss.mode!r} are {', '.join(names)}")
        return np.array([float(x0.get(n, 0.0)) for n in names])
    arr = np.asarray(x0, dtype=float).ravel()
    if arr.shape != (len(names),):
        raise SimulationError(f"x0 has {arr.size} values; mode {sys_.ss.mode!r} has "
                              f"{len(names)} states ({', '.join(names)})")
    if not np.all(np.isfinite(arr)):
        raise SimulationError("x0 must be finite")
    return arr


def _node_recursion(sys_: LinearFlow, G: np.ndarray, x0: np.ndarray, Un: np.ndarray) -> np.ndarray:
    """``x_0 .. x_m`` of ``x_{j+1} = Phi x_j + sum_i G_i u_{j,i}`` (inputs at the Gauss nodes).

    As :meth:`LinearFlow.recursion`: modal first-order recursions run by
    :func:`scipy.signal.lfilter` when the eigenbasis is well conditioned.
    """
    import scipy.signal

    m, n = Un.shape[0], sys_.n
    Dk = np.einsum("kip,inp->kn", Un, G)          # the input's contribution per step
    X = np.empty((m + 1, n))
    X[0] = x0
    modal = sys_._modal
    if modal is not None and m > 8:
        mu, VA, VAinv, _ = modal
        W = Dk @ VAinv.T
        z0 = VAinv @ x0
        Z = np.empty((m, n), dtype=complex)
        for i in range(n):
            Z[:, i] = scipy.signal.lfilter([1.0], [1.0, -mu[i]], W[:, i], zi=[mu[i] * z0[i]])[0]
        X[1:] = (Z @ VA.T).real
        return X
    for j in range(m):
        X[j + 1] = sys_.Phi @ X[j] + Dk[j]
    return X


def _input_table(inputs: Mapping[str, InputSpec] | None, names: list[str], u0: np.ndarray,
                 t: np.ndarray) -> tuple[np.ndarray, bool]:
    """Nominal inputs on the grid, shape (N+1, p), and whether they are all constant."""
    U = np.repeat(np.asarray(u0, dtype=float).reshape(1, -1), len(t), axis=0)
    const = True
    for name, spec in (inputs or {}).items():
        if name not in names:
            raise SimulationError(f"unknown input {name!r}; inputs are {', '.join(names) or '(none)'}")
        j = names.index(name)
        if callable(spec):
            U[:, j] = _call_on_grid(name, spec, t)
            const = const and bool(np.all(U[:, j] == U[0, j]))
        elif np.ndim(spec) == 0:
            try:
                U[:, j] = float(spec)  # type: ignore[arg-type]  # a 0-d array or a number
            except (TypeError, ValueError):
                raise SimulationError(f"input {name!r}: {spec!r} is not a number") from None
        else:
            arr = np.asarray(spec, dtype=float).ravel()
            if arr.shape != t.shape:
                raise SimulationError(f"input {name!r}: array of {arr.size} values, but the run "
                                      f"has {t.size} samples (t_end/dt + 1)")
            U[:, j] = arr
            const = const and bool(np.all(arr == arr[0]))
    if not np.all(np.isfinite(U)):
        raise SimulationError("inputs must be finite numbers")
    return U, const


def _call_on_grid(name: str, fn: Callable, t: np.ndarray) -> np.ndarray:
    # Try the vectorised call first; a scalar-only function (if t < 1: ...) fails
    # or answers with a scalar, then it is called per sample.
    try:
        v = np.asarray(fn(t), dtype=float)
        if v.shape == t.shape:
            return v
    except Exception:  # noqa: BLE001 - any failure means "not vectorised"
        pass
    try:
        return np.array([float(fn(tk)) for tk in t.tolist()])
    except Exception as exc:  # noqa: BLE001 - user code
        raise SimulationError(f"input {name!r}: the function failed: {exc}") from None


def _finite(v: float) -> bool:
    """``math.isfinite`` that says False for an int beyond the float range."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False
