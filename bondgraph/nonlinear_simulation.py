"""Hybrid simulation of nonlinear bond graphs: integrated flows and automaton jumps.

The continuous flow of each mode is ``x' = f(x, u(t), t)`` of
:func:`bondgraph.derive_equations`, compiled (:class:`CompiledEquations`)
and integrated by a stiff-capable scipy integrator (LSODA by default, with
the compiled Jacobian) with inputs evaluated as functions of time; the
automaton's guards (over outputs and ``t``) are located as integrator events
on each of their relations; the same :class:`~bondgraph.trajectory.Trajectory`,
faults and noise as the linear simulator (:mod:`bondgraph.simulation`).

Conventions
-----------
* Samples on the grid ``t_k = k dt``, ``k = 0..N``, ``N = floor(t_end/dt)``.
* Inputs: a constant, a function of ``t`` (evaluated at every time the
  integrator asks, so a ``cos(t)`` input is integrated, not held), or an array
  over the grid (held between samples). Actuator-fault onsets and ends, and
  the samples where an array input changes, are break points: the integration
  restarts there.
* A guard is a boolean over relations ``lhs - rhs`` of outputs and time; each
  relation is an event function. At an event the relation takes its new side
  and the guards of the mode are evaluated; the first transition (file order)
  whose guard holds is taken. Energy variables are continuous across a switch.
  When the switch changes which storage elements are states (a clutch
  engaging puts an inertia in derivative causality), the state is carried by
  the rule of :mod:`bondgraph.reinit`, as in the linear simulator: a storage
  element that becomes a state takes its constrained value, one that stops
  being a state shares its momentum/charge by an impulsive equalisation. The
  rule needs constant storage values; with a storage law, a switch that adds
  states is refused.

Notes
-----
The integrator's tolerances (``rtol=1e-9``, ``atol=1e-12`` by default) bound
the local error; event times are located to ``~1e-12`` relative by scipy's
root finder on the dense output. Laws that are not differentiable (a
``sign`` at zero flow, a regime change at a threshold) are integrated as
they are: the integrator shortens its steps there.

References
----------
.. [1] L. F. Shampine, M. W. Reichelt, "The MATLAB ODE suite", SIAM J. Sci.
   Comput. 18(1), 1997 (event location on dense output).
.. [2] A. C. Hindmarsh, "ODEPACK, a systematized collection of ODE solvers",
   1983 (LSODA).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import scipy.integrate
import sympy

from .equation_functions import CompiledEquations
from .errors import HybondError, SimulationError
from .faults import ActuatorFault, Fault, SensorFault, SwitchStuck, add_noise, apply_sensor_faults
from .model import TIME, BondGraph, Mode, symbol
from .nonlinear import NonlinearEquations, derive_equations
from .trajectory import Trajectory
from .units import signal_units

__all__ = ["simulate_nonlinear", "NonlinearSimulator"]

_SNAP = 1e-9


def simulate_nonlinear(model: BondGraph, t_end: float, dt: float, x0=None, mode0: str | None = None,
                       inputs: Mapping | None = None, faults: Sequence[Fault] | None = None,
                       noise: Mapping[str, float] | None = None, seed: int | None = None,
                       states: str = "coenergy", *, parameters: Mapping[str, float] | None = None,
                       method: str = "LSODA", rtol: float = 1e-9, atol: float = 1e-12,
                       zeno_count: int = 50, zeno_window: float | None = None,
                       max_events: int = 1_000_000,
                       progress: Callable[[float], None] | None = None) -> Trajectory:
    """Simulate the hybrid automaton of a nonlinear ``model`` from 0 to ``t_end``.

    Parameters are those of :func:`bondgraph.simulate`, plus the integrator's
    ``method`` (a :func:`scipy.integrate.solve_ivp` method: ``LSODA``,
    ``Radau``, ``BDF`` use the Jacobian) and tolerances.

    Returns
    -------
    Trajectory

    Raises
    ------
    SimulationError
        Bad inputs or faults, Zeno behaviour, an integration failure.
    """
    sim = NonlinearSimulator(model, dt, states=states, parameters=parameters, faults=faults,
                             method=method, rtol=rtol, atol=atol, zeno_count=zeno_count,
                             zeno_window=zeno_window, max_events=max_events)
    return sim.run(t_end, x0=x0, mode0=mode0, inputs=inputs, noise=noise, seed=seed,
                   progress=progress)


class _Mode:
    """One flow mode: compiled equations, guards of its outgoing transitions."""

    def __init__(self, eqs: NonlinearEquations, cf: CompiledEquations, transitions, outputs):
        self.eqs, self.cf = eqs, cf
        self.targets = [tr.target for tr in transitions]
        rels: list[sympy.Rel] = []
        for tr in transitions:
            for r in tr.guard.relations():
                if r not in rels:
                    rels.append(r)
        self.rels = rels
        ysyms = [symbol(o) for o in outputs]
        self.ops = [type(r) for r in rels]
        h = [r.lhs - r.rhs for r in rels]
        self._h = sympy.lambdify([TIME, ysyms], h, modules="numpy") if h else None
        bsyms = [sympy.Symbol(f"b{i}") for i in range(len(rels))]
        sub = dict(zip(rels, bsyms))
        self._holds = [sympy.lambdify([bsyms], tr.guard.expr.xreplace(sub), modules="numpy")
                       for tr in transitions]

    def h(self, t: float, y: np.ndarray) -> np.ndarray:
        if self._h is None:
            return np.zeros(0)
        return np.asarray(self._h(t, y), dtype=float).reshape(len(self.rels))

    def truths(self, hv: np.ndarray) -> np.ndarray:
        out = np.empty(len(self.rels), dtype=bool)
        for i, (op, v) in enumerate(zip(self.ops, hv)):
            out[i] = (v > 0 if op is sympy.StrictGreaterThan else v >= 0 if op is sympy.GreaterThan
                      else v < 0 if op is sympy.StrictLessThan else v <= 0)
        return out

    def first_holding(self, truths: np.ndarray) -> str | None:
        for target, fn in zip(self.targets, self._holds):
            if bool(fn(list(truths))):
                return target
        return None


class NonlinearSimulator:
    """Reusable nonlinear hybrid simulator of one model at one sample time."""

    def __init__(self, model: BondGraph, dt: float, states: str = "coenergy",
                 parameters: Mapping[str, float] | None = None,
                 faults: Sequence[Fault] | None = None, method: str = "LSODA",
                 rtol: float = 1e-9, atol: float = 1e-12, zeno_count: int = 50,
                 zeno_window: float | None = None, max_events: int = 1_000_000):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise SimulationError(f"dt must be a positive number of seconds, not {dt!r}")
        if states not in ("coenergy", "energy"):
            raise SimulationError(f"states must be 'coenergy' or 'energy', not {states!r}")
        self.model, self.dt, self.states = model, float(dt), states
        self.parameters = dict(parameters or {})
        self.faults = list(faults or [])
        self.method, self.rtol, self.atol = method, float(rtol), float(atol)
        self.zeno_count, self.max_events = int(zeno_count), int(max_events)
        self.zeno_window = 10 * self.dt if zeno_window is None else float(zeno_window)
        self._modes: dict[str, _Mode] = {}
        self._flow_model = model
        self.inputs, self.outputs = list(model.inputs), list(model.outputs)
        for f in self.faults:
            if isinstance(f, SensorFault) and f.target not in self.outputs:
                raise SimulationError(f"{f.location}: {f.kind} fault on unknown output "
                                      f"{f.target!r}; outputs are {', '.join(self.outputs)}")
            if isinstance(f, ActuatorFault) and f.target not in self.inputs:
                raise SimulationError(f"{f.location}: {f.kind} fault on unknown input "
                                      f"{f.target!r}; inputs are {', '.join(self.inputs)}")
            if isinstance(f, SwitchStuck) and f.target not in model.switches:
                raise SimulationError(f"{f.location}: switch_stuck fault on {f.target!r}, "
                                      f"which is not a switched junction")

    # -- modes ------------------------------------------------------------------
    def system(self, mode: str) -> _Mode:
        m = self._modes.get(mode)
        if m is None:
            eqs = derive_equations(self._flow_model, mode, states=self.states)
            cf = CompiledEquations(eqs, self.parameters)
            base = mode.partition("[")[0]
            trs = self.model.automaton.transitions_from(base) if self.model.automaton else []
            m = self._modes[mode] = _Mode(eqs, cf, trs, self.outputs)
        return m

    def _flow_mode(self, q: str, t: float) -> str:
        """``q``, or the mode built on the fly for the switch_stuck faults active at ``t``."""
        forced = {}
        for f in self.faults:
            if isinstance(f, SwitchStuck) and f.active(t):
                forced[f.target] = f.state
        if not forced:
            return q
        base = self.model.modes[q]
        off = set(base.off)
        for j, state in forced.items():
            (off.discard if state == "on" else off.add)(j)
        if off == set(base.off):
            return q
        name = f"{q}[" + ",".join(f"{j}={s}" for j, s in sorted(forced.items())) + "]"
        if name not in self._flow_model.modes:
            modes = dict(self._flow_model.modes)
            modes[name] = Mode(name, tuple(sorted(off)), parameters=base.parameters)
            m = self._flow_model
            self._flow_model = BondGraph(m.name, m.elements, m.bonds, m.parameters, m.signals,
                                         modes, m.automaton, m.description, m.source, m.location)
        return name

    def _union(self) -> list[str]:
        from .reinit import state_union

        def states_of(mode: str):
            eqs = self.system(mode).eqs
            return eqs.states, eqs.state_elements

        return state_union(self.model, states_of)

    # -- inputs -------------------------------------------------------------------
    def _input_function(self, inputs: Mapping | None, grid: np.ndarray, u0: np.ndarray):
        const = np.array(u0, dtype=float)
        funcs: list[tuple[int, Callable]] = []
        arrays: list[tuple[int, np.ndarray]] = []
        breaks: set[float] = set()
        for name, spec in (inputs or {}).items():
            if name not in self.inputs:
                raise SimulationError(f"unknown input {name!r}; inputs are "
                                      f"{', '.join(self.inputs) or '(none)'}")
            j = self.inputs.index(name)
            if callable(spec):
                funcs.append((j, spec))
            elif np.ndim(spec) == 0:
                try:
                    const[j] = float(spec)
                except (TypeError, ValueError):
                    raise SimulationError(f"input {name!r}: {spec!r} is not a number") from None
            else:
                arr = np.asarray(spec, dtype=float).ravel()
                if arr.shape != grid.shape:
                    raise SimulationError(f"input {name!r}: array of {arr.size} values, but the "
                                          f"run has {grid.size} samples (t_end/dt + 1)")
                arrays.append((j, arr))
                change = np.flatnonzero(np.diff(arr) != 0) + 1
                breaks.update(grid[change].tolist())
        act = [f for f in self.faults if isinstance(f, ActuatorFault)]
        act_ix = [self.inputs.index(f.target) for f in act]
        for f in act:
            breaks.update(f.breakpoints)
        for f in self.faults:  # type: ignore[assignment]
            if isinstance(f, SwitchStuck):
                breaks.update(f.breakpoints)
        dt = self.dt

        def nominal(t: float) -> np.ndarray:
            u = const.copy()
            for j, fn in funcs:
                try:
                    u[j] = float(fn(t))
                except Exception as exc:  # noqa: BLE001 - user code
                    raise SimulationError(f"input {self.inputs[j]!r}: the function failed: "
                                          f"{exc}") from None
            if arrays:
                k = min(int(math.floor(t / dt + _SNAP)), grid.size - 1)
                for j, arr in arrays:
                    u[j] = arr[k]
            return u

        def applied(t: float) -> np.ndarray:
            u = nominal(t)
            for f, j in zip(act, act_ix):
                if f.active(t):
                    u[j] = f.value(u[j])
            return u
        return nominal, applied, sorted(breaks)

    # -- run ------------------------------------------------------------------------
    def run(self, t_end: float, x0=None, mode0: str | None = None, inputs: Mapping | None = None,
            noise: Mapping[str, float] | None = None, seed: int | None = None,
            progress: Callable[[float], None] | None = None) -> Trajectory:
        if not (math.isfinite(t_end) and t_end >= 0):
            raise SimulationError(f"t_end must be a non-negative number, not {t_end!r}")
        dt = self.dt
        N = int(math.floor(t_end / dt + _SNAP))
        grid = np.arange(N + 1) * dt
        q = self.model.resolve_mode(mode0)
        fm = self._flow_mode(q, 0.0)
        sys_ = self.system(fm)
        nominal, applied, breaks = self._input_function(inputs, grid,
                                                        sys_.eqs.input_vector(self.parameters))
        union = self._union()
        x = self._initial(x0, sys_)
        X = np.full((N + 1, len(union)), np.nan)
        Q = np.empty(N + 1, dtype=object)
        F = np.empty(N + 1, dtype=object)
        events: list[tuple[float, str, str]] = []
        t = 0.0
        k = 0          # next grid sample to write
        end = grid[-1]
        breaks = [b for b in breaks if 0.0 < b < end]
        truths = None
        while True:
            fm = self._flow_mode(q, t)
            sys_ = self.system(fm)
            cols = [union.index(s) for s in sys_.eqs.states]
            if truths is None:
                truths = sys_.truths(sys_.h(t, sys_.cf.g(t, x, applied(t))))
                target = sys_.first_holding(truths)
                if target is not None:
                    q, x = self._switch(events, t, q, target, x, fm, applied(t))
                    truths = None
                    continue
            # write the sample at t if t is on the grid
            while k <= N and grid[k] <= t + _SNAP * dt and abs(grid[k] - t) <= _SNAP * dt:
                X[k, cols] = x
                Q[k], F[k] = q, fm
                k += 1
            if t >= end - _SNAP * dt:
                break
            t_stop = min([b for b in breaks if b > t + _SNAP * dt] + [end])
            te, xs_t, xs, event, x_end = self._segment(sys_, t, t_stop, x, applied, truths)
            for tk, xk in zip(xs_t, xs):
                while k <= N and grid[k] <= tk + _SNAP * dt:
                    X[k, cols] = xk
                    Q[k], F[k] = q, fm
                    k += 1
            if event is None:
                # A break point (or the end): inputs or faults change here, the
                # relations are evaluated afresh.
                t, x, truths = t_stop, x_end, None
            else:
                j, xe = event
                t, x = te, xe
                truths = truths.copy()
                truths[j] = not truths[j]
                target = sys_.first_holding(truths)
                if target is not None:
                    q, x = self._switch(events, t, q, target, x, fm, applied(t))
                    truths = None
            if progress is not None:
                progress(min(t / end, 1.0) if end > 0 else 1.0)
        if progress is not None:
            progress(1.0)
        U_nom = np.array([nominal(tk) for tk in grid]).reshape(N + 1, len(self.inputs))
        U = np.array([applied(tk) for tk in grid]).reshape(N + 1, len(self.inputs))
        Y = np.empty((N + 1, len(self.outputs)))
        for name in dict.fromkeys(F.tolist()):
            rows = np.flatnonzero(F == name)
            s = self.system(name)
            c = [union.index(n) for n in s.eqs.states]
            for r in rows:
                Y[r] = s.cf.g(grid[r], X[r, c], U[r])
            self._complete(X, U, rows, c, s.eqs, union)
        Ym = add_noise(Y, self.outputs, noise, np.random.default_rng(seed)) if noise else Y
        Ym = apply_sensor_faults(grid, Ym, self.outputs, self.faults)
        return Trajectory(t=grid, x=X, u=U, u_nominal=U_nom, y=Y, y_measured=Ym,
                          mode=Q.astype(str), flow_mode=F.astype(str), events=events,
                          state_names=union, input_names=list(self.inputs),
                          output_names=list(self.outputs), faults=list(self.faults),
                          model_name=self.model.name, dt=dt, units=signal_units(self.model))

    def _segment(self, sys_: _Mode, t0: float, t1: float, x0: np.ndarray, applied, truths):
        """Integrate from ``t0`` to ``t1`` or the first relation event.

        Returns ``(t_end, sample_times, sample_states, event, x_end)`` with
        ``event`` None or ``(relation index, state at the event)``.
        """
        cf = sys_.cf
        dt = self.dt
        k0 = int(math.floor(t0 / dt + _SNAP)) + 1
        k1 = int(math.floor(t1 / dt + _SNAP))
        t_eval = np.arange(k0, k1 + 1) * dt
        t_eval = t_eval[(t_eval > t0) & (t_eval <= t1 + _SNAP * dt)]
        if t_eval.size:
            t_eval[-1] = min(t_eval[-1], t1)

        def rhs(t, x):
            return cf.f(t, x, applied(t))

        def jac(t, x):
            return cf.f_x(t, x, applied(t))

        evs = []
        for j in range(len(sys_.rels)):
            def ev(t, x, j=j):
                return float(sys_.h(t, cf.g(t, x, applied(t)))[j])
            ev.terminal = True  # type: ignore[attr-defined]
            # The relation's next crossing is towards the side it is not on.
            up = sys_.ops[j] in (sympy.GreaterThan, sympy.StrictGreaterThan)
            ev.direction = (-1.0 if truths[j] else 1.0) if up else (1.0 if truths[j] else -1.0)  # type: ignore[attr-defined]
            evs.append(ev)
        if cf.n == 0:
            x_end = np.zeros(0)
            return t1, t_eval.tolist(), [x_end] * t_eval.size, None, x_end
        kw = {"jac": jac} if self.method in ("LSODA", "Radau", "BDF") else {}
        with np.errstate(all="ignore"):
            sol = scipy.integrate.solve_ivp(rhs, (t0, t1), x0, method=self.method,
                                            t_eval=t_eval if t_eval.size else None,
                                            events=evs or None, rtol=self.rtol, atol=self.atol,
                                            dense_output=False, **kw)
        if sol.status < 0:
            raise SimulationError(f"the integration of mode {sys_.eqs.mode!r} failed at "
                                  f"t = {sol.t[-1] if sol.t.size else t0:.9g} s: {sol.message}")
        ts = sol.t if t_eval.size else np.zeros(0)
        xs = sol.y.T if t_eval.size else np.zeros((0, cf.n))
        if sol.status == 1:
            hits = [(te[0], j, ye[0]) for j, (te, ye) in enumerate(zip(sol.t_events, sol.y_events))
                    if len(te)]
            te, j, xe = min(hits, key=lambda h: h[0])
            keep = ts <= te
            return float(te), ts[keep], xs[keep], (j, np.asarray(xe, dtype=float)), xe
        x_end = sol.y[:, -1] if sol.y.size else x0
        if not t_eval.size or abs(ts[-1] - t1) > _SNAP * dt:
            # t1 is a break point between samples: integrate to it exactly.
            with np.errstate(all="ignore"):
                sol2 = scipy.integrate.solve_ivp(rhs, (t0, t1), x0, method=self.method,
                                                 rtol=self.rtol, atol=self.atol, **kw)
            x_end = sol2.y[:, -1]
        return t1, ts, xs, None, np.asarray(x_end, dtype=float)

    def _complete(self, X, U, rows, cols, eqs, union) -> None:
        """Union columns that are not states of the flow mode of ``rows``: the
        value their constraint gives (derivative causality), as in the linear
        simulator; left NaN without a storage map."""
        missing = [j for j in range(len(union)) if j not in cols]
        storage = self._storage_map() if missing and rows.size else None
        comp = storage.completion(eqs, union) if storage is not None else None
        if comp is None:
            return
        Mx, Mu = comp
        X[np.ix_(rows, missing)] = X[np.ix_(rows, cols)] @ Mx[missing].T + U[rows] @ Mu[missing].T

    def _storage_map(self):
        """:class:`~bondgraph.reinit.StorageMap` when every storage element has a
        constant value (its metric), else None (cached)."""
        if not hasattr(self, "_storage"):
            from .reinit import StorageMap

            pvals = self.model.parameter_values(self.parameters)
            linear = all(e.law is None and e.value is not None and not
                         (e.value.free_symbols - set(pvals))
                         for e in self.model.storage_elements)
            self._storage = StorageMap(self.model, pvals) if linear else None
        return self._storage

    def _switch(self, events, t, q, target, x, fm_old, u=None):
        events.append((float(t), q, target))
        n = len(events)
        if n >= self.zeno_count and t - events[n - self.zeno_count][0] <= self.zeno_window:
            raise SimulationError(
                f"Zeno behaviour: {self.zeno_count} switches between t = "
                f"{events[n - self.zeno_count][0]:.9g} s and t = {t:.9g} s; the guards "
                f"chatter or hold at once (add hysteresis to the guards)")
        if n > self.max_events:
            raise SimulationError(f"more than max_events = {self.max_events} switches")
        old = self.system(fm_old).eqs
        new = self.system(self._flow_mode(target, t)).eqs
        storage = self._storage_map()
        if storage is not None and (list(old.state_elements) != list(new.state_elements)
                                    or old.state_kind != new.state_kind):
            # the state set changes: energy variables carried as in the linear
            # simulator (bondgraph.reinit): states that appear take their
            # constrained values, an impulsive equalisation keeps momentum/charge
            uu = np.zeros(len(old.inputs)) if u is None else np.asarray(u, dtype=float)
            return target, storage.carry(np.asarray(x, dtype=float), old, new, uu)
        if list(old.state_elements) != list(new.state_elements):
            missing = sorted(set(new.state_elements) - set(old.state_elements))
            if missing:
                raise SimulationError(
                    f"switching from {q!r} to {target!r} at t = {t:.9g} s makes "
                    f"{', '.join(missing)} states that were not, and a storage element with "
                    f"a law (or a modulated value) leaves their initial values undefined "
                    f"(hint: give the storage elements constant values, or a mode where "
                    f"they stay states)")
            x = np.array([x[old.state_elements.index(e)] for e in new.state_elements])
        return target, np.array(x, dtype=float)

    def _initial(self, x0, sys_: _Mode) -> np.ndarray:
        names = list(sys_.eqs.states)
        if x0 is None:
            return np.zeros(len(names))
        if isinstance(x0, Mapping):
            unknown = set(x0) - set(names)
            if unknown:
                raise SimulationError(f"x0 names unknown state(s) {', '.join(sorted(unknown))}; "
                                      f"states of mode {sys_.eqs.mode!r} are {', '.join(names)}")
            return np.array([float(x0.get(n, 0.0)) for n in names])
        arr = np.asarray(x0, dtype=float).ravel()
        if arr.shape != (len(names),):
            raise SimulationError(f"x0 has {arr.size} values; mode {sys_.eqs.mode!r} has "
                                  f"{len(names)} states ({', '.join(names)})")
        return arr
