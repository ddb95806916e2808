"""What ``hybond diagnose`` does, as one function: scenario in, diagnosis out.

:func:`diagnose_scenario` simulates a scenario, builds the observer bank
(default poles when none are given), learns thresholds from a fault-free run
when none are given (:func:`learn_thresholds`), and runs the decision method
on the measured outputs with the **commanded** inputs (an actuator fault
changes what the plant receives, not what the diagnoser knows was sent).
The CLI wraps it; tests and scripts call it to get exactly the CLI's numbers.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from bondgraph.errors import Location, ModelError, Problem

from .settings import Settings, settings_from_mapping

if TYPE_CHECKING:
    from bondgraph.trajectory import Trajectory

    from .bank import ObserverBank
    from .result import DiagnosisResult

__all__ = ["diagnose_scenario", "learn_thresholds", "stay_bounds", "learning_run", "initial_state",
           "initial_estimate", "residuals_with_handover", "shortest_dwell", "windowed_means",
           "DiagnosisRun", "resolve_settings"]


@dataclass
class DiagnosisRun:
    """Everything a scenario diagnosis produced.

    Attributes
    ----------
    result : DiagnosisResult
    trajectory : bondgraph.Trajectory
        The simulated run (``u`` applied, ``u_nominal`` commanded, ``mode``
        commanded by the automaton, ``flow_mode`` physical).
    bank : ObserverBank
    settings : Settings
        The resolved settings (scenario's ``diagnosis:`` then overrides).
    info : dict
        ``poles`` (text), ``pole_rule``, ``time_constant`` (s),
        ``thresholds_source``, ``learning`` (how thresholds were learnt),
        ``options`` (name -> value used), ``derivation`` (name -> how),
        ``method`` (canonical name), ``scheme``.
    """

    result: DiagnosisResult
    trajectory: Trajectory
    bank: ObserverBank
    settings: Settings
    info: dict = field(default_factory=dict)

    def summary_dict(self) -> dict:
        """The CLI's JSON summary: :func:`diagnosis.report.summary_dict` plus ``info``."""
        from .report import summary_dict

        tr = self.trajectory
        d = summary_dict(self.result, tr.flow_mode, self.scenario_faults, tr.mode)
        d.update(self.info)
        return d

    scenario_faults: list = field(default_factory=list)

    def __iter__(self):
        # ``res, tr, info = diagnose_scenario(sc)``
        return iter((self.result, self.trajectory, self.info))


def resolve_settings(scenario, **overrides) -> Settings:
    """The scenario's ``diagnosis:`` settings with ``overrides`` (None: keep) applied."""
    st = settings_from_mapping(scenario.diagnosis, scenario.diagnosis_location)
    for key, value in overrides.items():
        if value is None:
            continue
        if key == "options":
            st.options = {**st.options, **dict(value)}
        elif key == "learn":
            st.learn = {**st.learn, **dict(value)}
        elif hasattr(st, key):
            setattr(st, key, value)
        else:
            raise TypeError(f"unknown setting {key!r}")
    return st


def diagnose_scenario(scenario, *, poles=None, thresholds=None, method: str | None = None,
                      options: Mapping | None = None, scheme: str | None = None,
                      unobservable: str | None = None, learn: Mapping | None = None,
                      progress: Callable[[str, float], None] | None = None) -> DiagnosisRun:
    """Simulate ``scenario`` and diagnose it as ``hybond diagnose`` does.

    Parameters
    ----------
    scenario : bondgraph.scenario.Scenario
    poles, thresholds, method, options, scheme, unobservable, learn : optional
        Override the scenario's ``diagnosis:`` keys (docs/diagnosis.md);
        ``options`` are merged key by key.
    progress : callable, optional
        ``progress(phase, fraction)`` with phases ``"simulate"``,
        ``"learn"`` and ``"diagnose"``.

    Returns
    -------
    DiagnosisRun
    """
    import bondgraph

    from .bank import ObserverBank
    from .methods import get_method
    from .options import OptionError, Options
    from .thresholds import as_thresholds

    from .bank import ModeModel

    st = resolve_settings(scenario, poles=poles, thresholds=thresholds, method=method,
                          options=options, scheme=scheme, unobservable=unobservable, learn=learn)
    where = scenario.diagnosis_location or Location(scenario.source or "<scenario>")
    dm = get_method(st.method)
    model = scenario.model
    models = {m: bondgraph.derive_state_space(model, m, states=scenario.states)
              for m in model.modes}
    values = dict(scenario.parameters or {})
    # the observers use the scenario's parameter values, as the plant does
    # (a scenario that overrides a parameter is not a model mismatch)
    numeric = {}
    for m, ss in models.items():
        A, B, C, D = ss.to_numpy(values or None)
        numeric[m] = ModeModel(m, A, B, C, D, states=ss.states, inputs=ss.inputs,
                               outputs=ss.outputs)
    tick = (lambda phase: (lambda f: progress(phase, f))) if progress else (lambda phase: None)
    # the fault-free learning run first: its shortest dwell bounds the
    # method's time constants (a fast switching system)
    lrun = (learning_run(scenario, progress=tick("learn"))
            if st.thresholds is None and getattr(dm.options, "from_scenario", None) is None
            else None)
    dwell = None
    if lrun is not None:
        lmodes = lrun.flow_mode if getattr(lrun, "flow_mode", None) is not None else lrun.mode
        dwell = shortest_dwell(lrun.t, lmodes)
    kw: dict[str, Any] = {}
    # DOS by default, for every method. "auto" (GOS where DOS absorbs a
    # sustained bias; the rewind reads it through bank.reads) does better in
    # noise (paper mode 99.78 %, starter without alarm) but with thresholds
    # learnt on noise-free data it alarms i and l at the paper's open ->
    # closed switch: --scheme auto selects it (docs/models.md, "Acceptance")
    scheme = st.scheme if st.scheme is not None else "dos"
    kw["scheme"] = scheme
    if st.unobservable is not None:
        kw["unobservable"] = st.unobservable
    if scenario.noise:
        # measurement noise per output: GOS residuals weigh each sensor by 1/sigma
        outs = models[next(iter(models))].outputs
        kw["noise"] = [float(scenario.noise.get(o, 0.0)) for o in outs]
    from .completion import state_completions, state_jumps

    # a storage element in derivative causality is handed over at its
    # constrained value (the bond graph's state completions), and the state
    # jumps at a switch as the simulator carries it (jump maps)
    # hybond's methods run discrete-time observers on the exact ZOH model (no
    # residual transient at an input step); the paper's keep its continuous
    # observers (its reproduction). min_dwell (dwell-aware default poles) is
    # not passed: with this decision side it loses the two tanks' bias and the
    # buck converter's switches (docs/diagnosis.md)
    kw["time"] = "continuous" if dm.name == "paper" else "discrete"
    bank = ObserverBank(numeric, st.poles or None, model.automaton, dt=scenario.dt,
                        completions=state_completions(model, models, values or None),
                        jumps=state_jumps(model, models, values or None), **kw)
    tau = float(bank.time_constant)
    # a method whose options come from the scenario itself (robust: noise,
    # tolerances; no learnt thresholds) builds them there
    own = getattr(dm.options, "from_scenario", None)
    try:
        if own is not None:
            mopts = own(scenario, models, st.options)
            opts = Options().derive(tau, scenario.dt)
        else:
            opts = mopts = Options(**st.options).derive(tau, scenario.dt, dwell=dwell)
    except (OptionError, ValueError) as exc:
        raise ModelError(Problem(str(exc), where, code="D006")) from None
    tr = scenario.run(progress=tick("simulate"))
    learning = None
    if own is not None and not getattr(mopts, "uses_thresholds", True):
        T = np.ones((len(bank.mode_names), len(bank.output_names)))   # placeholder
        source = "not used (bounds from the tolerances and the noise)"
    elif st.thresholds is None:
        nw = (max(1, int(round(opts.window / scenario.dt)))
              if dm.options is Options and opts.window else None)
        H = (max(2, int(round(opts.lookback / scenario.dt)))
             if dm.options is Options and opts.lookback else None)
        T, learning = learn_thresholds(bank, scenario, margin=opts.learn_margin,
                                       run=lrun, window=nw, stay_window=H, **st.learn)
        if "stay_bound" in learning:
            opts = opts.with_stay_bound(np.asarray(learning.pop("stay_bound")))
        if "test_bound" in learning:
            opts = opts.with_test_bound(np.asarray(learning.pop("test_bound")))
        if "contradiction" in learning:
            opts = opts.with_contradiction(learning.pop("contradiction"))
        if "carried" in learning:
            opts = opts.with_carried(learning.pop("carried"))
        if nw:
            settle = [learning["margin"].get(m, opts.learn_margin) for m in bank.mode_names]
            opts = opts.with_window_thresholds(np.asarray(learning.pop("window_thresholds")),
                                               np.asarray(settle, float))
            # the parity bias test over 2 windows (a jump no mode explains:
            # a bias every observer absorbs, diagnosis.isolation)
            from .isolation import parity_from_run

            lr = lrun if lrun is not None else learning_run(scenario)
            lm = lr.flow_mode if getattr(lr, "flow_mode", None) is not None else lr.mode
            pt = parity_from_run(bank, scenario.dt, nw, lr.u, lr.y_measured, lm,
                                 guard_tolerance=opts.guard_tolerance)
            if pt is not None:
                opts = opts.with_parity(pt)
            if scenario.noise:
                # the windowed test's mean carried across switches
                # (diagnosis.carried), learnt on the method's own fault-free
                # record; in noise only (without noise the run repeats itself
                # and the windowed test's maximum rule holds)
                ct = carried_from_method(bank, scenario, lr, T, opts)
                if ct is not None:
                    opts = opts.with_carried(ct)
        source = "learnt from a fault-free run"
    else:
        th = st.thresholds
        if isinstance(th, dict) and "*" in th:
            th = {m: th["*"] for m in bank.mode_names} | {k: v for k, v in th.items() if k != "*"}
        try:
            T = as_thresholds(th, bank.mode_names, bank.output_names)
        except Exception as exc:
            raise ModelError(Problem(str(exc), where, code="D002")) from None
        source = "given"
    if progress:
        progress("diagnose", 0.0)
    # the commanded input: what the controller sent, not what a faulty
    # actuator applied (else an actuator fault is invisible by construction)
    u_cmd = tr.u_nominal if getattr(tr, "u_nominal", None) is not None else tr.u
    x0 = initial_state(bank, scenario, u_cmd[0], tr.y_measured[0])
    res = bank.run(tr.t, u_cmd, tr.y_measured, T, method=st.method, mode0=scenario.mode0,
                   options=opts if dm.options is Options else mopts, x0=x0)
    if progress:
        progress("diagnose", 1.0)
    poles_text = ([str(p) for p in st.poles] if st.poles else
                  [f"default: {bank.pole_speed:.6g} rad/s ({bank.pole_rule})"])
    info = {
        "poles": poles_text,
        "pole_rule": bank.pole_rule,
        "time_constant": tau,
        "thresholds_source": source,
        "thresholds": T.tolist(),
        "method_name": dm.name,
        "scheme": getattr(bank, "scheme", None),
    }
    if dm.options is Options:
        info["options"] = {k: v for k, v in opts.as_dict().items()}
        info["derivation"] = dict(opts.derivation)
        if opts.window_thresholds is not None:
            info["window_thresholds"] = np.asarray(opts.window_thresholds).tolist()
        from .isolation import ParityTest

        if isinstance(opts.parity, ParityTest):
            # the parity bias test (diagnosis.isolation): window and learnt bias thresholds
            info["parity"] = {"window_samples": int(opts.parity.length),
                              "thresholds": np.asarray(opts.parity.thresholds).tolist()}
        from .carried import CarriedCusum

        if isinstance(opts.carried, CarriedCusum):
            # the carried CUSUM (diagnosis.carried): per output its bound, per
            # slot its reference (sd of the residual)
            info["carried"] = {"bounds": opts.carried.bound.tolist(),
                               "reference_sd": opts.carried.nu.tolist()}
    if dwell is not None:
        info["shortest_dwell"] = dwell
    if learning is not None:
        info["learning"] = learning
    run = DiagnosisRun(res, tr, bank, st, info)
    run.scenario_faults = list(scenario.faults)
    return run


def carried_from_method(bank, scenario, run, T, opts):
    """The carried CUSUM test (:mod:`diagnosis.carried`) learnt on the rewind
    method's own diagnosis of the fault-free run ``run`` with thresholds ``T``
    and options ``opts`` (everything else learnt): the residuals it reads are
    the method's, restarted where the method found the switches (their
    restart errors are part of the fault-free statistic), and the active mode
    is the one it decided at each sample. The samples from each switch's
    onset to its acceptance are left out (the test rewinds them), and the
    start margin. None without a windowed test.
    """
    from .carried import learn_carried, steady_slots
    from .rewind import WINDOW_DC_MIN

    if opts.window_thresholds is None or not opts.window:
        return None
    dt = scenario.dt
    u = run.u_nominal if getattr(run, "u_nominal", None) is not None else run.u
    res = bank.run(run.t, u, run.y_measured, T, method="rewind", mode0=scenario.mode0,
                   options=opts, x0=initial_state(bank, scenario, u[0], run.y_measured[0]))
    names = list(bank.mode_names)
    est = np.array([names.index(x) if x in names else -1 for x in res.mode_estimate_causal])
    t = np.asarray(res.t, float)
    valid = t >= t[0] + float(opts.learn_margin or 0.0)
    for sw in res.switches:
        k1 = int(np.searchsorted(t, sw.time + 0.5 * dt))
        k0 = int(np.searchsorted(t, sw.onset - 1e-6 * dt))
        valid[k0:k1] = False
    Tw = np.asarray(opts.window_thresholds, float)
    shift = np.where(steady_slots(bank, WINDOW_DC_MIN), Tw, np.inf)
    return learn_carried(np.asarray(res.residuals, float), est, valid, shift, thresholds=T,
                         start=int(round(float(opts.learn_margin or 0.0) / dt)))


def initial_state(bank, scenario, u0, y0) -> np.ndarray:
    """Observer initial state (union coordinates): the scenario's ``x0`` where
    it names a state (the rest 0), else :func:`initial_estimate`."""
    if scenario.x0:
        x = np.zeros(bank.n_states)
        for name, v in scenario.x0.items():
            if name in bank.state_names:
                x[bank.state_names.index(name)] = float(v)
        return x
    return initial_estimate(bank, scenario.mode0, u0, y0)


def residuals_with_handover(bank, t, u, y, modes, x0=None) -> np.ndarray:
    """Residuals ``(N, M, m)`` of the bank with the observers handed over at
    the known switches of ``modes``, for threshold learning.

    At a switch ``a -> b`` at sample ``s`` the observers are handed over as
    the rewind method does at a switch it finds: ``b``'s restart from ``a``'s
    prior estimate at ``s`` (the step into ``s`` with ``y[s]`` held at
    ``y[s-1]``, :meth:`~diagnosis.switch_test.SwitchTest.prior`), every
    other mode's from ``b``'s. The restart is at the sample, not at the
    instant inside the interval before it that the method estimates
    (:mod:`diagnosis.straddle`): the thresholds then cover a restart error
    of up to one sample interval, a bound on the method's own error when it
    finds the right sample (learning at the true instant gives thresholds
    the method's estimate cannot meet: a false alarm on the buck
    converter's v).
    """
    t, dt, w, _ = bank.prepare(t, u, y)
    B = bank.blocks(dt)
    names = bank.mode_names
    idx = np.array([names.index(str(mm)) if str(mm) in names else -1 for mm in modes])
    N = t.size
    out = np.empty((N, len(bank.pairs)))
    X = bank.initial_states(x0)
    k0 = 0
    for ks in [*(np.flatnonzero(idx[1:] != idx[:-1]) + 1).tolist(), N]:
        r, x_last = B.run(X, w[k0:ks])[:2]
        out[k0:ks] = r
        if ks < N:
            a, b = int(idx[ks - 1]), int(idx[ks])
            held = w[ks].copy()
            held[bank.n_inputs:] = w[ks - 1, bank.n_inputs:]
            prior = B.step(x_last, w[ks - 1], held)
            X = B.step(x_last, w[ks - 1], w[ks])
            if a >= 0 and b >= 0:
                X_b = bank.handover(prior, a)
                ob = bank.index[b][bank.index[b] >= 0]
                X[ob] = X_b[ob]
                X = bank.handover(X, b)
            elif a >= 0:
                X = bank.handover(prior, a)
        k0 = ks
    return bank.to_grid(out)


def initial_estimate(bank, mode, u0, y0) -> np.ndarray:
    """Observer initial state (union coordinates) fitted to the first sample.

    The least-squares (minimum-norm) solution of ``C_i x = y0 - D_i u0`` in
    the initial mode ``i`` (``mode``, else the automaton's initial mode,
    else the first): the observers start where the first measurement puts
    them, not at zero, so a plant that does not start at rest raises no
    start-up alarm. Zero where a measurement is missing or a state is not
    seen. At rest (``y0 = D u0``) this is ``x0 = 0``.
    """
    names = bank.mode_names
    if mode is None and bank.automaton is not None and bank.automaton.initial in names:
        mode = bank.automaton.initial
    i = names.index(mode) if mode in names else 0
    mm = bank.models[i]
    u0 = np.asarray(u0, float).reshape(-1)
    y0 = np.asarray(y0, float).reshape(-1)
    ok = np.isfinite(y0)
    x_i = np.zeros(mm.A.shape[0])
    if ok.any() and mm.A.shape[0]:
        x_i = np.linalg.lstsq(mm.C[ok], (y0 - mm.D @ u0)[ok], rcond=None)[0]
    return bank._select[i].T @ x_i


#: Least samples per mode for a threshold statistic; fewer and the margin shrinks.
MIN_LEARN_SAMPLES = 20


def learning_run(scenario, progress=None):
    """The fault-free run thresholds are learnt from: ``scenario`` without its
    faults, same noise, seed + 1 (a record the diagnosis never sees)."""
    from bondgraph import simulate

    seed = None if scenario.seed is None else scenario.seed + 1
    return simulate(scenario.model, scenario.t_end, scenario.dt, x0=scenario.x0,
                    mode0=scenario.mode0, inputs=scenario.inputs or None, faults=None,
                    noise=scenario.noise or None, seed=seed, states=scenario.states,
                    parameters=scenario.parameters or None, progress=progress)


def shortest_dwell(t, modes) -> float | None:
    """Shortest complete stay in a mode between two switches of ``modes`` (s); None without two switches."""
    modes = np.asarray(modes)
    ch = np.flatnonzero(modes[1:] != modes[:-1]) + 1
    if ch.size < 2:
        return None
    t = np.asarray(t, float)
    return float(np.min(np.diff(t[ch])))


def windowed_means(R: np.ndarray, window: int, resets) -> np.ndarray:
    """Moving means of ``R`` ``(N, ...)`` over ``window`` samples, restarted at
    each sample of ``resets``; NaN where fewer than ``window`` samples since
    the last restart (the statistic of the rewind method's windowed test)."""
    N = R.shape[0]
    out = np.full(R.shape, np.nan)
    bounds = [0, *sorted(int(x) for x in resets if 0 < x < N), N]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < window:
            continue
        c = np.zeros((b - a + 1,) + R.shape[1:])
        np.cumsum(np.nan_to_num(R[a:b]), axis=0, out=c[1:])
        out[a + window - 1:b] = (c[window:] - c[:-window]) / window
    mask = np.isnan(R)
    out[mask] = np.nan
    return out


def stay_bounds(R: np.ndarray, T: np.ndarray, modes, names, H: int, resets,
                use: np.ndarray) -> np.ndarray:
    """Per mode, the largest cost of staying the switch test computes on fault-free data.

    The rewind method's switch test at sample ``k`` weighs the window from
    the last switch or ``H`` samples back, ``max(k - H, reset) .. k``
    (:meth:`diagnosis.rewind.RewindCore._hypothesis`); its cost of staying
    in the active mode ``i`` is the sum of the squared normalised residuals
    ``(R[:, i, :] / T[i])^2`` over that window. Here the same window at
    every sample ``k`` of a fault-free run where ``i`` is the physical mode
    (``modes[k] == names[i]`` and ``use[k]``), ``reset`` the last of the
    run's switches ``resets`` (first samples of a new mode) at or before
    ``k``: a window ends at a switch's first sample at the earliest, as the
    method's does after a switch it accepts. Where the stays are longer than
    ``H`` this is the largest cost over ``H + 1`` consecutive samples of the
    mode (every shorter window lies in one of those); where they are shorter
    (a PWM converter switching every few tens of samples) it is the largest
    over the windows the stays allow, which the method's own windows, also
    ending at its switches, do not outgrow on fault-free data. 0 for a mode
    the run never visits.
    """
    N = R.shape[0]
    idx = np.arange(N)
    last = np.zeros(N, dtype=np.int64)
    rs = np.asarray([int(x) for x in resets if 0 < x < N], dtype=np.int64)
    last[rs] = rs
    np.maximum.accumulate(last, out=last)
    start = np.maximum(idx - int(H), last)
    bound = np.zeros(len(names))
    for i, name in enumerate(names):
        z2 = np.nansum((R[:, i, :] / T[i]) ** 2, axis=1)
        c = np.concatenate([[0.0], np.cumsum(z2)])
        sel = (np.asarray(modes) == name) & use
        if sel.any():
            bound[i] = float(np.max((c[idx + 1] - c[start])[sel]))
    return bound


def learn_thresholds(bank, scenario, factor: float = 1.5, rule: str = "max", *,
                     margin: float | None = None, progress=None, floor_fraction: float = 0.002,
                     run=None, window: int | None = None, stay_window: int | None = None):
    """Thresholds from a fault-free run of ``scenario`` (same noise, another seed).

    Rule: for observer O_ij, ``factor * max |r_ij|`` (or mean + 3 sigma,
    ``rule="sigma"``) over the samples where mode ``i`` is the physical mode,
    leaving out ``margin`` seconds after the start and after each switch
    (the observers' transients; default ``7 tau``, ``tau`` the bank's
    slowest observer time constant), with a floor of ``floor_fraction`` of
    the output's range. A mode whose samples the margin would use up (a
    fast switching system: dwell shorter than the margin) is learnt with the
    margin halved until ``MIN_LEARN_SAMPLES`` remain (down to no margin
    after its switches); a mode never visited takes, per output, the largest
    threshold of the visited modes.

    With ``window`` (samples), the thresholds of the rewind method's
    windowed test are learnt by the same rule on the moving means of the
    same residuals (restarted at each switch, as the method restarts them):
    ``info["window_thresholds"]`` (M, m), inf for a mode whose stays are
    shorter than the window (no windowed test there).

    ``run``: the fault-free trajectory (:func:`learning_run`), simulated here
    when not given.

    With ``stay_window`` (samples, the switch search's ``H``): per mode,
    the largest sum of squared normalised residuals over ``H + 1``
    consecutive samples of that mode (``info["stay_bound"]``): the cost of
    staying that fault-free data reach, below which the rewind method does
    not test a switch (:attr:`diagnosis.Options.stay_bound`); the largest
    cost of staying over the switch test's own window (from the last switch
    or ``H`` samples back, :func:`stay_bounds`; ``info["test_bound"]``,
    :attr:`diagnosis.Options.test_bound`); and the
    contradiction test's noise scales and CUSUM bounds
    (``info["contradiction"]``, :func:`diagnosis.contradiction.learn_bounds`).

    Returns
    -------
    T : (M, m) array
    info : dict
        ``margin`` (s) per mode actually used, ``samples`` per mode, notes.

    Raises
    ------
    ModelError
        The run is too short to learn from (with a hint).
    """
    from .thresholds import thresholds_from_data

    tau = float(bank.time_constant) or scenario.dt
    margin = 7.0 * tau if margin is None else float(margin)
    tr = learning_run(scenario, progress) if run is None else run
    t = tr.t
    after_start = t >= t[0] + margin
    if after_start.sum() < MIN_LEARN_SAMPLES:
        raise ModelError(Problem(
            f"cannot learn thresholds: the run lasts {t[-1] - t[0]:.4g} s but the observers "
            f"settle in {margin:.4g} s (7 observer time constants, tau = {tau:.4g} s); fewer "
            f"than {MIN_LEARN_SAMPLES} samples are left",
            Location(scenario.source or "<scenario>"),
            "lengthen t_end, give thresholds (diagnosis: thresholds: or --thresholds), use "
            "faster observer poles, or set --option learn_margin=...", "D007"))
    x0 = initial_state(bank, scenario, tr.u[0], tr.y_measured[0])
    modes = np.asarray(tr.flow_mode if getattr(tr, "flow_mode", None) is not None else tr.mode)
    # residuals of observers handed over at the run's true switches, as the
    # method hands them over at the switches it finds
    R = residuals_with_handover(bank, t, tr.u, tr.y_measured, modes, x0)
    switch_times = [ev[0] for ev in tr.events]
    RW = None
    if window:
        resets = np.flatnonzero(modes[1:] != modes[:-1]) + 1
        RW = windowed_means(R, int(window), resets)
    T = np.full((bank.n_modes, bank.n_outputs), np.nan)
    TW = np.full((bank.n_modes, bank.n_outputs), np.inf)
    used, counts, notes = {}, {}, []
    for i, name in enumerate(bank.mode_names):
        in_mode = (modes == name) & after_start
        if not in_mode.any():
            continue
        mk = margin
        while True:
            mask = in_mode.copy()
            if mk > 0:
                for te in switch_times:
                    mask &= ~((t >= te) & (t < te + mk))
            if mask.sum() >= MIN_LEARN_SAMPLES or mk == 0.0:
                break
            mk = mk / 2 if mk > 4 * scenario.dt else 0.0
        if not mask.any():
            continue
        if mk < margin:
            notes.append(f"mode {name}: dwell shorter than the margin, learnt with {mk:.3g} s "
                         f"after each switch")
        used[name], counts[name] = mk, int(mask.sum())
        T[i] = thresholds_from_data(R[:, [i], :], mask=mask, factor=factor, rule=rule)[0]
        if RW is not None:
            wm = mask & np.isfinite(RW[:, i]).all(axis=1)
            if wm.sum() >= MIN_LEARN_SAMPLES:
                # in measurement noise the moving mean is near normal, and one
                # run holds about one independent value of it per stay: its
                # maximum is a poor tail estimate; the bound holds a
                # false-alarm rate over a run as long as this one (every
                # sample, every output). Without noise the run repeats
                # itself: its maximum is the tail
                TW[i] = thresholds_from_data(RW[:, [i], :], mask=wm, factor=factor,
                                             rule="rate" if rule == "max" and scenario.noise
                                             else rule,
                                             tests=t.size * bank.n_outputs)[0]
            else:
                notes.append(f"mode {name}: stays shorter than the window ({window} samples): "
                             f"no windowed test there")
    if np.isnan(T).all():
        raise ModelError(Problem("cannot learn thresholds: no mode of the bank occurs in the "
                                 "fault-free run", Location(scenario.source or "<scenario>"),
                                 "give thresholds (diagnosis: thresholds:)", "D007"))
    for i, name in enumerate(bank.mode_names):
        if np.isnan(T[i]).any():
            T[i] = np.nanmax(T, axis=0)
            notes.append(f"mode {name} never occurs in the fault-free run: the largest "
                         f"threshold of the other modes per output")
    rng = np.ptp(tr.y, axis=0)
    T = np.maximum(T, floor_fraction * np.where(rng > 0, rng, 1.0))
    # an output that is not monitored in a mode keeps a positive finite T
    T = np.where(np.isfinite(T) & (T > 0), T, 1.0)
    info = {"margin": used, "samples": counts, "rule": rule, "factor": factor, "notes": notes}
    if stay_window:
        resets = np.flatnonzero(modes[1:] != modes[:-1]) + 1
        bound = np.zeros(bank.n_modes)
        for i, name in enumerate(bank.mode_names):
            z2 = np.nansum((R[:, i, :] / T[i]) ** 2, axis=1)[:, None]
            Lw = int(stay_window) + 1
            cs = windowed_means(z2, Lw, resets)[:, 0] * Lw
            sel = (modes == name) & after_start & np.isfinite(cs)
            if sel.any():
                bound[i] = float(np.max(cs[sel]))
        info["stay_bound"] = bound
        # the same cost over the switch test's own window (from the last switch
        # or H samples back): the gate of the tests the trigger fires, which a
        # mode whose stays are shorter than H + 1 samples also gets
        info["test_bound"] = stay_bounds(R, T, modes, bank.mode_names, int(stay_window), resets,
                                         after_start)
        # the contradiction test's CUSUM bounds (diagnosis.contradiction)
        from .contradiction import learn_bounds

        # its evidence: every mode's full-output observer, run free on the
        # learning data (diagnosis.mode_evidence: the single-output residuals
        # of a fast bank can carry no mode information); not restarted at
        # the switches, so no margin after them
        from .mode_evidence import ModeEvidence

        _, _, wl, _ = bank.prepare(t, tr.u, tr.y_measured)
        E = ModeEvidence(bank, scenario.dt).rows(wl)
        ones = np.ones((bank.n_modes, bank.n_outputs))
        info["contradiction"] = dict(learn_bounds(
            E, ones, modes, bank.mode_names, ones.astype(bool),
            int(round(margin / scenario.dt)), factor, switch_margin=0), evidence="trackers")
    if RW is not None and window:
        # floor as for T, scaled like a mean of the window (never zero)
        TW = np.where(np.isfinite(TW), np.maximum(TW, floor_fraction / np.sqrt(window) *
                                                  np.where(rng > 0, rng, 1.0)), TW)
        info["window_thresholds"] = TW
        info["window"] = int(window)
    return T, info
