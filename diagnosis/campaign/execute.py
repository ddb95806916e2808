"""One run of a campaign: simulate the drawn plant, diagnose it with every diagnoser, score.

:func:`prepare` does the work shared by all runs once, in the process that
starts the campaign: a nominal (noise-free, fault-free) run per input
profile for the signal scales and the switching times, and the thresholds
of every diagnoser that learns them. Its result, a :class:`Prepared`, is
plain data and pickles; :func:`execute_run` turns it into observer banks
once per process (cached) and runs one index.

The plant of a run is the model with the drawn parameter perturbations (and
the component fault); the observers keep the nominal model. A diagnoser sees
the *commanded* input (``Trajectory.u_nominal``: an actuator fault changes
what the plant receives, not what the controller sent) and the measured
outputs ``faults(y + noise)``.

A component fault (a parameter that changes at ``t_f``) is simulated in two
pieces: the plant up to the sample of ``t_f`` and, from the state and mode
reached there, the changed plant (its input profile shifted in time). The
measurement noise of the whole run is drawn once afterwards, so it does not
depend on where the run is cut.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from bondgraph.faults import SensorFault, SwitchStuck, add_noise, apply_sensor_faults

from ..robust_stuck import configuration_key
from .draws import Nominal, RunDraw, draw_run, noise_std
from .isolability import Isolability, isolability
from .metrics import Truth, Verdict, first_indication, score_run
from .spec import DETECTABLE_METHOD, Campaign, Diagnoser, Shifted, Steps

__all__ = ["Prepared", "prepare", "execute_run", "simulate_run", "diagnosed", "stuck_effect",
           "stuck_detectability", "stuck_diagnoser", "run_noise"]

#: Observer time constants after the start and after each switch left out when learning
#: thresholds (the transients of the free-running observers), at most a tenth of the run.
LEARN_SETTLE = 5.0
#: Threshold floor, fraction of each output's nominal range.
LEARN_FLOOR = 0.002


@dataclass
class Prepared:
    """What every run needs, computed once (picklable)."""

    campaign: Campaign
    nominal: Nominal
    mode_names: list
    output_names: list
    thresholds: dict = field(default_factory=dict)   # diagnoser -> [per noise level (M, m)]
    poles: dict = field(default_factory=dict)        # diagnoser -> list of complex
    isolability: Isolability | None = None           # label groups of the signature matrix

    @property
    def key(self) -> str:
        return self.campaign.digest()


def _models(c: Campaign):
    """The nominal models of every mode (symbolic; derived once per process)."""
    got = _DERIVED.get(("models", c.digest()))
    if got is None:
        d = _derive_fn(c)
        got = {m: d(c.model, m, states=c.states) for m in c.model.modes}
        _DERIVED[("models", c.digest())] = got
    return got


#: Per process: derived models, keyed by campaign digest (a campaign's runs share them).
_DERIVED: dict = {}


def _derive_fn(c: Campaign):
    """``derive_state_space`` memoised per flow mode (its set of off junctions).

    The symbolic model of a mode does not depend on parameter values (the
    simulator substitutes them), so every run of the campaign, whatever its
    perturbed parameters, derives each flow mode once per process.
    """
    key = ("derive", c.digest())
    fn = _DERIVED.get(key)
    if fn is None:
        from bondgraph.derive import derive_state_space

        memo: dict = {}

        def fn(model, mode, states="coenergy"):
            k = (tuple(sorted(model.modes[mode].off)), mode, states)
            ss = memo.get(k)
            if ss is None:
                ss = memo[k] = derive_state_space(model, mode, states=states)
            return ss

        if len(_DERIVED) > 16:
            _DERIVED.clear()
        _DERIVED[key] = fn
    return fn


def _bank(c: Campaign, d: Diagnoser, models, poles):
    """The diagnoser's bank; ``poles=None``: the bank's default poles for the campaign's dt."""
    from diagnosis.bank import ObserverBank

    return ObserverBank(models, poles, c.model.automaton, dt=c.dt, **d.bank)


def _simulator(c: Campaign, parameters, faults):
    from bondgraph.simulation import Simulator

    return Simulator(c.model, c.dt, states=c.states, parameters=parameters or None, faults=faults,
                     derive=_derive_fn(c))


def _nominal(c: Campaign) -> Nominal:
    t_end = c.t_end[1]
    rng, peak, sw = [], [], []
    for prof in c.inputs:
        tr = _simulator(c, None, None).run(t_end, x0=c.x0, mode0=c.mode0, inputs=prof or None)
        rng.append({o: float(np.ptp(tr.y[:, j])) for j, o in enumerate(tr.output_names)})
        peak.append({n: float(np.max(np.abs(tr.u_nominal[:, j]))) for j, n in enumerate(tr.input_names)})
        sw.append([float(e[0]) for e in tr.events])
    return Nominal(rng, peak, sw)


def prepare(c: Campaign, progress=None) -> Prepared:
    """The nominal runs and the learnt thresholds of campaign ``c`` (deterministic)."""
    from diagnosis.thresholds import as_thresholds

    nominal = _nominal(c)
    models = _models(c)
    mode_names = list(models)
    first = next(iter(models.values()))
    outputs = list(first.outputs)
    p = Prepared(c, nominal, mode_names, outputs)
    learnt: dict = {}
    for d in c.diagnosers:
        poles = list(d.poles) if d.poles is not None else None
        p.poles[d.name] = poles
        if not uses_thresholds(d.method):
            # the method bounds its residuals itself: no thresholds to learn or give
            p.thresholds[d.name] = [np.ones((len(mode_names), len(outputs))) for _ in c.noise]
            continue
        if d.thresholds is not None:
            th = d.thresholds
            if isinstance(th, dict) and "*" in th:
                th = {m: th["*"] for m in mode_names} | {k: v for k, v in th.items() if k != "*"}
            T = as_thresholds(th, mode_names, outputs)
            p.thresholds[d.name] = [T for _ in c.noise]
            continue
        key = (None if poles is None else tuple(poles), json.dumps(d.bank, sort_keys=True), json.dumps(d.learn, sort_keys=True))
        if key not in learnt:
            bank = _bank(c, d, models, poles)
            learnt[key] = [_learn(c, bank, nominal, lv, d.learn) for lv in range(len(c.noise))]
            if progress:
                progress(f"thresholds of {d.name} learnt")
        p.thresholds[d.name] = learnt[key]
    robust = [d for d in c.diagnosers if d.method == DETECTABLE_METHOD]
    if robust:
        nominal.detectable = _detectable(c, robust[0], models, nominal)
        if progress:
            progress(f"minimal detectable sizes of {robust[0].name} computed")
    p.isolability = _isolability(c)
    return p


def _isolability(c: Campaign):
    """The signature matrix's label groups (None when the model has none to give)."""
    from bondgraph.errors import HybondError

    try:
        return isolability(c.model)
    except (HybondError, ValueError, np.linalg.LinAlgError):
        return None


def uses_thresholds(method: str) -> bool:
    """Whether a decision method decides on the bank's thresholds ``T``.

    A method registered with ``uses_thresholds = False`` on its options class,
    or the robust method (its bounds follow from tolerances and noise), does
    not: nothing is learnt for it and a threshold scale (ROC) would not
    change its decisions.
    """
    from diagnosis.methods import get_method

    m = get_method(method)
    if m.name == DETECTABLE_METHOD:
        return False
    return bool(getattr(m.options, "uses_thresholds", True))


def _robust_options(c: Campaign, d: Diagnoser, models, std: dict):
    """The options of a robust diagnoser: the campaign's symbolic models and the run's noise.

    ``models`` and ``noise`` are filled in unless the diagnoser gives them
    (they cannot be written in a campaign file); ``tolerance`` is the
    diagnoser's, else each parameter's declared interval.
    """
    from diagnosis.methods import get_method

    import dataclasses

    cls = get_method(d.method).options
    assert cls is not None, "the robust method has options"
    kw = dict(d.options)
    names = {f.name for f in dataclasses.fields(cls)}
    if "models" in names and "models" not in kw:
        kw["models"] = models
    if "noise" in names and "noise" not in kw:
        kw["noise"] = dict(std)
    if "off" in names and "off" not in kw:
        kw["off"] = {m: list(md.off) for m, md in c.model.modes.items()}
    if "configurations" in names and "configurations" not in kw and c.model.switches:
        # the configurations a stuck switch gives that no mode declares, derived
        # once per process as the simulator derives them
        from diagnosis.robust_stuck import stuck_configurations

        key = ("configurations", c.digest())
        if key not in _DERIVED:
            _DERIVED[key] = stuck_configurations(c.model, _derive_fn(c), states=c.states)
        kw["configurations"] = _DERIVED[key] or None
    return cls(**kw)


def _detectable(c: Campaign, d: Diagnoser, models, nominal: Nominal) -> dict:
    """``(profile, level)`` -> label -> minimal detectable size, from fault-free nominal runs.

    The robust diagnoser ``d`` runs on the nominal plant with the noise of the
    level (learning seed) and reports, per sensor and actuator, the smallest
    step it detects (:meth:`~diagnosis.robust.RobustDiagnoser.minimal_detectable`).
    """
    from diagnosis.robust import RobustDiagnoser

    out: dict = {}
    for prof in range(len(c.inputs)):
        for level in range(len(c.noise)):
            std = noise_std(c, level, prof, nominal)
            opts = _robust_options(c, d, models, std)
            rd = RobustDiagnoser(models, c.model.automaton, noise=opts.noise,
                                 tolerance=opts.tolerance, options=opts)
            ss = np.random.SeedSequence(c.seed, spawn_key=(2, level, prof))
            tr = _simulator(c, None, None).run(c.t_end[1], x0=c.x0, mode0=c.mode0,
                                               inputs=c.inputs[prof] or None, noise=std or None,
                                               seed=int(ss.generate_state(1, np.uint64)[0]))
            # told the initial state and mode, as every run's diagnoser is (observer_x0)
            res = rd.run(tr.t, tr.u_nominal, tr.y_measured, x0=_robust_x0(c), mode0=c.mode0)
            # the campaign's own onset range and classes: the sizes hold for the runs drawn
            t_end = c.t_end[1]
            w = c.onset
            onsets = (w.lo(t_end, c.dt), w.hi(t_end, c.dt)) if w is not None and \
                w.near_switch is None and w.lo is not None and w.hi is not None else None
            labels = {f"{fc.label_prefix}:{n}" for fc in c.classes for n in fc.names}
            sizes = rd.minimal_detectable(res, onsets=onsets, labels=labels)
            # where no size reaches the coverage (inf), the best onset's size scales
            # the draws (such runs are never counted as at or above detectable)
            best = {k: v for k, v in rd.minimal_detectable(
                res, onsets=onsets, worst_mode=False,
                labels={k for k, v in sizes.items() if not np.isfinite(v)}).items()} \
                if any(not np.isfinite(v) for v in sizes.values()) else {}
            out[(prof, level)] = {k: float(v) for k, v in sizes.items()} | {
                f"{k}@best": float(v) for k, v in best.items()}
    return out


def _learn(c: Campaign, bank, nominal: Nominal, level: int, learn: dict) -> np.ndarray:
    """Thresholds for noise level ``level``: the learn rule over fault-free nominal runs.

    Per observer O_ij, ``thresholds_from_data`` over the samples where mode
    ``i`` is the true mode, outside :data:`LEARN_SETTLE` slowest observer
    time constants (``bank.time_constant``; at most a tenth of the run) after
    the start and after each switch, pooled over every input profile and ``learn["runs"]``
    noise draws (the largest statistic wins); floor :data:`LEARN_FLOOR` of
    the output's nominal range.
    """
    from diagnosis.thresholds import thresholds_from_data

    M, m = bank.n_modes, bank.n_outputs
    T = np.zeros((M, m))
    floor = np.zeros(m)
    for prof in range(len(c.inputs)):
        rng = nominal.output_range[prof]
        floor = np.maximum(floor, [LEARN_FLOOR * (rng[o] if rng[o] > 0 else 1.0)
                                   for o in bank.output_names])
        std = noise_std(c, level, prof, nominal)
        for r in range(int(learn.get("runs", 1))):
            ss = np.random.SeedSequence(c.seed, spawn_key=(1, level, prof, r))
            tr = _simulator(c, None, None).run(c.t_end[1], x0=c.x0, mode0=c.mode0,
                                               inputs=c.inputs[prof] or None, noise=std or None,
                                               seed=int(ss.generate_state(1, np.uint64)[0]))
            R = bank.residuals(tr.t, tr.u_nominal, tr.y_measured, x0=observer_x0(c, bank))
            settle = min(LEARN_SETTLE * bank.time_constant, 0.1 * c.t_end[1])
            start = tr.t >= tr.t[0] + settle
            quiet = start.copy()
            for ev in tr.events:
                quiet &= ~((tr.t >= ev[0]) & (tr.t < ev[0] + settle))
            if quiet.sum() < 10:  # switches faster than the observers settle (a converter)
                quiet = start if start.sum() >= 10 else np.ones_like(start)
            modes = np.asarray(tr.mode)
            for i, name in enumerate(bank.mode_names):
                mask = quiet & (modes == name)
                if mask.sum() < 10:
                    # mode i (nearly) not visited: all quiet samples, as hybond diagnose does
                    # (the wrong-mode residual is larger: a safe side for the threshold)
                    mask = quiet
                Ti = thresholds_from_data(R[:, [i], :], mask=mask, factor=learn.get("factor", 1.5),
                                          rule=learn.get("rule", "max"))[0]
                T[i] = np.maximum(T[i], Ti)
    return np.maximum(T, floor[None, :])


def observer_x0(c: Campaign, bank):
    """The campaign's known initial state on the bank's state vector (None: rest).

    The observers start where the plant is said to start (``x0`` of the
    campaign): a diagnoser is told the initial condition, not the faults.
    """
    if not c.x0:
        return None
    return np.array([float(c.x0.get(s, 0.0)) for s in bank.state_names])


# -- per process -------------------------------------------------------------
_CACHE: dict = {}


def _banks(p: Prepared) -> dict:
    got = _CACHE.get(p.key)
    if got is None:
        _CACHE.clear()
        models = _models(p.campaign)
        got = {d.name: _bank(p.campaign, d, models, p.poles[d.name]) for d in p.campaign.diagnosers}
        _CACHE[p.key] = got
    return got


def _run_options(p: Prepared, d: Diagnoser, std: dict):
    """The diagnoser's options for a run (cached: the robust method caches its filters
    per options' models/noise, so equal options must be the same objects)."""
    key = (p.key, "options", d.name, tuple(sorted(std.items())))
    got = _CACHE.get(key)
    if got is None:
        if d.method == DETECTABLE_METHOD:
            got = _robust_options(p.campaign, d, _models(p.campaign), std)
        else:
            got = _options(d)
        _CACHE[key] = got
    return got


def configuration_name(c: Campaign, name: str) -> str:
    """The name of the switch configuration a mode name denotes.

    A declared mode's name stands for itself. ``"<mode>[<junction>=on|off,...]"``
    (the simulator's name for a mode with stuck switches forced, or a diagnoser's
    estimate of one) denotes ``<mode>``'s off junctions with those forced: it is
    the declared mode with the same off junctions when there is one, else the
    canonical ``"[<junction>=on|off,...]"`` over every switched junction (one
    name per configuration, whatever mode it was reached from). Other names
    (None, a diagnoser's own labels) are returned unchanged.
    """
    modes = c.model.modes
    if name in modes or "[" not in str(name):
        return name
    base, _, forced = str(name).partition("[")
    if base and base not in modes:
        return name
    off = set(modes[base].off) if base else set()
    for item in forced.rstrip("]").split(","):
        j, _, st = item.partition("=")
        (off.add if st.strip() == "off" else off.discard)(j.strip())
    for n, m in modes.items():
        if set(m.off) == off:
            return n
    return configuration_key(off, c.model.switches)


def _configurations(c: Campaign, names) -> list:
    """:func:`configuration_name` of every entry of a per-sample name sequence."""
    arr = np.empty(len(names), dtype=object)
    arr[:] = list(names)
    # one mapping per distinct name (a run has a handful), applied to the whole array
    keys = {v: configuration_name(c, v) for v in set(arr.tolist())}
    return [keys[v] for v in arr.tolist()]


def _physical_modes(c: Campaign, flow_mode) -> list:
    """Flow-mode names mapped to their configuration (:func:`configuration_name`):
    the declared mode with the same off junctions, else the canonical name of a
    configuration no declared mode has (a stuck switch's)."""
    return _configurations(c, [str(x) for x in flow_mode])


def simulate_run(c: Campaign, d: RunDraw):
    """``(t, u_commanded, y_measured, physical_mode)`` of a drawn run."""
    prof = c.inputs[d.input]
    if d.component is None:
        tr = _simulator(c, d.parameters, d.faults).run(d.t_end, x0=c.x0, mode0=c.mode0,
                                                      inputs=prof or None)
        t, u, y, fm = tr.t, tr.u_nominal, tr.y, np.asarray(tr.flow_mode)
        names = tr.output_names
        if any(isinstance(f, SwitchStuck) for f in d.faults):
            # a switch stuck in the state the automaton commands all along changes
            # nothing: recorded, so that such a run is not scored as a detectable miss
            d.manifested = bool(np.any(np.asarray(tr.mode).astype(str) != fm.astype(str)))
    else:
        name, value = d.component
        k = max(1, int(np.ceil(cast(float, d.onset) / c.dt - 1e-9)))
        t0 = k * c.dt
        a = _simulator(c, d.parameters, None).run(t0, x0=c.x0, mode0=c.mode0, inputs=prof or None)
        sim_b = _simulator(c, d.parameters | {name: value}, None)
        mode_b = str(a.mode[-1])
        states_b = sim_b.system(str(a.flow_mode[-1])).ss.states
        x_b = {s: float(a.x[-1, a.state_names.index(s)]) for s in states_b if s in a.state_names}
        shifted = {n: (v.shifted(t0) if isinstance(v, Steps) else Shifted(v, t0) if callable(v) else v)
                   for n, v in prof.items()}
        b = sim_b.run(d.t_end - t0, x0=x_b, mode0=mode_b, inputs=shifted or None)
        t = np.arange(len(a.t) - 1 + len(b.t)) * c.dt  # the simulator's own grid, k dt
        u = np.vstack([a.u_nominal[:-1], b.u_nominal])
        y = np.vstack([a.y[:-1], b.y])
        fm = np.concatenate([np.asarray(a.flow_mode)[:-1], np.asarray(b.flow_mode)])
        names = a.output_names
    ym = run_noise(d, y, names)
    ym = apply_sensor_faults(t, ym, names, [f for f in d.faults if isinstance(f, SensorFault)])
    return t, u, ym, _physical_modes(c, fm)


def stuck_effect(c: Campaign, d: RunDraw):
    """``(t, u, y_free, y_stuck, output_names, modes_free, commanded_stuck)``: the
    noise-free outputs of a stuck-switch run's plant without and with the stuck switch
    (same drawn parameters, inputs and grid), the fault-free plant's mode per sample,
    and the mode the automaton commands per sample on the stuck run (its guards see
    the stuck plant's state: the two mode sequences part once that state has moved
    across a guard the fault-free one does not cross, or the other way round)."""
    prof = c.inputs[d.input]
    free = _simulator(c, d.parameters, None).run(d.t_end, x0=c.x0, mode0=c.mode0,
                                                 inputs=prof or None)
    stuck = _simulator(c, d.parameters, d.faults).run(d.t_end, x0=c.x0, mode0=c.mode0,
                                                      inputs=prof or None)
    n = min(len(free.t), len(stuck.t))
    return (free.t[:n], free.u_nominal[:n], free.y[:n], stuck.y[:n], list(free.output_names),
            _physical_modes(c, np.asarray(free.flow_mode)[:n]),
            _physical_modes(c, np.asarray(stuck.mode)[:n]))


def stuck_detectability(p: Prepared, d: RunDraw) -> float | None:
    """The smallest multiple of a stuck switch's output effect the campaign's robust
    diagnoser detects in run ``d`` (:func:`diagnosis.robust_detectable.stuck_multiple`);
    None without a robust diagnoser or for another fault.

    The robust diagnoser runs on the run's fault-free record (the same plant,
    inputs and measurement noise): its mode costs' scale (noise and tolerance
    bound), window and dwell are what the stuck switch's effect is judged
    against, on the filter of the mode the fault-free plant is in (the commanded one).

    That is the mode the automaton commands only while the stuck run's commanded
    sequence is the fault-free plant's: after the two part (the stuck plant's state
    crossed a guard, or failed to), the comparison is no longer the one the mode
    test faces, so only the samples before the parting are judged. A run not
    detectable on them gets None (it counts as detectable, as without this
    criterion): the criterion never moves a run below detectable on a comparison
    it cannot make. Unless the parting falls in the record's last samples where
    the method decides nothing (:func:`diagnosis.robust_modes.undecided_tail`):
    then no decision is left after it, and the judgement on the samples before it
    is the run's.
    """
    from diagnosis.robust_detectable import stuck_multiple
    from diagnosis.robust_modes import undecided_tail

    c = p.campaign
    rd = stuck_diagnoser(p, d)
    if rd is None or not any(isinstance(f, SwitchStuck) for f in d.faults):
        return None
    t, u, y0, ys, names, modes, cmd = stuck_effect(c, d)
    res = rd.run(t, u, run_noise(d, y0, names), x0=_robust_x0(c), mode0=c.mode0)
    k_f = max(1, int(np.ceil(cast(float, d.onset) / c.dt - 1e-9)))
    idx = {n: i for i, n in enumerate(rd.mode_names)}
    part = next((k for k in range(k_f, len(modes)) if cmd[k] != modes[k]), None)
    s = stuck_multiple(rd, res, ys - y0, k_f, commanded=[idx[n] for n in modes], until=part)
    decided = len(modes) - undecided_tail(res._robust_detector["W"])
    return None if part is not None and part < decided and not s <= 1.0 else s


def stuck_diagnoser(p: Prepared, d: RunDraw):
    """The campaign's (first) robust diagnoser for run ``d``'s noise level, as
    :func:`_detectable` builds it (cached per process); None without one."""
    from diagnosis.robust import RobustDiagnoser

    c = p.campaign
    robust = [g for g in c.diagnosers if g.method == DETECTABLE_METHOD]
    if not robust:
        return None
    key = (p.key, "stuck-rd", robust[0].name, tuple(sorted(d.noise_std.items())))
    rd = _CACHE.get(key)
    if rd is None:
        opts = _run_options(p, robust[0], d.noise_std)
        rd = _CACHE[key] = RobustDiagnoser(_models(c), c.model.automaton, noise=opts.noise,
                                           tolerance=opts.tolerance, options=opts)
    return rd


def run_noise(d: RunDraw, y, names):
    """``y`` plus run ``d``'s measurement noise (the draw :func:`simulate_run` adds)."""
    return add_noise(y, names, d.noise_std, np.random.default_rng(d.noise_seed)) \
        if d.noise_std else y


def _robust_x0(c: Campaign):
    """The campaign's initial state as the robust diagnoser is told it (by state name)."""
    if not c.x0:
        return None
    return {s: float(c.x0.get(s, 0.0)) for ss in _models(c).values() for s in ss.states}


def diagnosed(result, switch_label: str) -> Verdict:
    """A :class:`~diagnosis.campaign.metrics.Verdict` from a ``DiagnosisResult``.

    Isolated outputs are the candidates ``sensor:<output>``; a discrete fault
    (automaton/residual disagreement) is ``switch_label``. A method that
    isolates among fault classes (``result.candidates``: the robust method)
    names ``result.diagnosed`` (its final best candidate: ``sensor:<o>``,
    ``actuator:<u>``, ``component:<parameter>``) from the first time it led
    the candidate set and kept the lead to the end; its isolated outputs are
    that same candidate and are not read again.
    """
    named = [(float(df.time), getattr(df, "candidate", None) or switch_label)
             for df in result.discrete_faults]
    cands = list(getattr(result, "candidates", None) or [])
    best = getattr(result, "diagnosed", None) if cands else None
    if best is not None:
        since = cands[-1][0]
        for tk, labels in reversed(cands):
            if not labels or labels[0] != best:
                break
            since = tk
        named.append((float(since), best))
    else:
        named += [(float(t), f"sensor:{o}") for t, o in result.isolated]
    return Verdict(np.asarray(result.alarms, dtype=bool), sorted(named, key=lambda p: p[0]),
                   result.mode_estimate)


def _estimate(result, d: RunDraw, in_group: bool = False) -> dict:
    """The fault-size estimate of the true candidate against the injected size.

    ``estimate`` is the last estimate of ``result.estimates`` for the run's
    true label (bias and drift in signal units, gain and parameter faults as
    relative changes, as :attr:`RunDraw.true_size`); ``estimate_error`` is
    ``|estimate - true| / |true|``. NaN when the diagnoser estimated nothing,
    estimated another candidate, or the fault has no size (stuck, dropout,
    a switch). An ``alternative`` estimate (another candidate of the final
    set under its own hypothesis) counts only when ``in_group``: the first
    named candidate is in the truth's group of the signature matrix, so that
    the truth's size is one of the sizes the diagnoser offers for what it named.
    """
    out = {"estimate": np.nan, "estimate_error": np.nan}
    if d.label is None:
        return out
    for e in reversed(list(getattr(result, "estimates", None) or [])):
        if e.get("alternative") and not in_group:
            continue
        if e.get("candidate") == d.label and e.get("kind") != "stuck":
            out["estimate"] = float(e.get("size", np.nan))
            if d.true_size:
                out["estimate_error"] = abs(out["estimate"] - d.true_size) / abs(d.true_size)
            break
    return out


def _options(d: Diagnoser):
    if not d.options:
        return None
    from diagnosis.methods import get_method

    return cast(Any, get_method(d.method).options)(**d.options)  # options given: it has a class


def _group_scores(iso, label, s: dict) -> dict:
    """``isolable`` (the truth is isolable per the signature matrix) and
    ``isolated_group`` (the first named candidate is in the truth's group:
    for an isolable truth, the truth itself)."""
    if label is None:
        return {"isolable": False, "isolated_group": False}
    first = s["first_named"]
    if iso is None:
        return {"isolable": True, "isolated_group": bool(s["isolated_first"])}
    ok = (not s["alarm_before_onset"]) and first != "none" and iso.same_group(first, label)
    return {"isolable": iso.isolable(label), "isolated_group": bool(ok)}


def execute_run(p: Prepared, run: int) -> dict:
    """Simulate, diagnose and score run ``run``; returns the rows for the store.

    Returns
    -------
    dict
        ``run`` (the draws, the simulation time), ``results`` (one dict per
        diagnoser: the metrics of :func:`score_run`, lists as JSON),
        ``indications`` (``(diagnoser, scale, first indication)`` per ROC
        threshold scale).
    """
    c = p.campaign
    banks = _banks(p)
    from bondgraph.errors import HybondError

    t0, c0 = time.perf_counter(), time.process_time()
    d = draw_run(c, run, p.nominal)
    try:
        t, u, y, phys = simulate_run(c, d)
    except HybondError as exc:
        # a drawn plant that cannot be simulated (Zeno chattering after a component
        # fault...) is recorded, not fatal to the campaign
        return {"run": d.row() | {"samples": 0, "true_switches": 0, "error": f"simulation: {exc}",
                                  "sim_seconds": time.perf_counter() - t0,
                                  "sim_cpu_seconds": time.process_time() - c0},
                "results": [], "indications": []}
    sim_s, sim_cpu = time.perf_counter() - t0, time.process_time() - c0
    if d.manifested:
        # a stuck switch that changed the plant: is its effect on the outputs detectable?
        d.detectable_size = stuck_detectability(p, d)
    truth = Truth(t, phys, d.label, d.onset, declared=frozenset(c.model.modes))
    sw = c.model.switches
    switch_label = f"switch:{sw[0]}" if len(sw) == 1 else "switch"
    results, indications = [], []
    iso = p.isolability
    for dg in c.diagnosers:
        bank, T = banks[dg.name], p.thresholds[dg.name][d.noise]
        a, ac = time.perf_counter(), time.process_time()
        x0 = observer_x0(c, bank)
        opts = _run_options(p, dg, d.noise_std)
        res = bank.run(t, u, y, T, method=dg.method, mode0=c.mode0, x0=x0, options=opts)
        v = diagnosed(res, switch_label)
        # the estimate compared as configurations too (a diagnoser naming a stuck
        # switch's configuration by another mode's name is right)
        v.mode_estimate = _configurations(c, v.mode_estimate)
        s = score_run(truth, v)
        s["seconds"], s["cpu_seconds"] = time.perf_counter() - a, time.process_time() - ac
        s |= _group_scores(iso, d.label, s)
        s |= _estimate(res, d, in_group=s["isolated_group"])
        s["named"] = json.dumps(s["named"])
        s["reid_times"] = json.dumps(s["reid_times"])
        roc = c.roc_scales if c.roc_runs is None or run < c.roc_runs else []
        if dg.roc is False or (dg.roc is None and not uses_thresholds(dg.method)):
            roc = []
        for scale in roc:
            if scale == 1.0:
                ind = s["indication"]
            else:
                r2 = bank.run(t, u, y, T * scale, method=dg.method, mode0=c.mode0, x0=x0,
                              options=opts)
                ind = first_indication(t, r2.alarms, diagnosed(r2, switch_label).named)
            indications.append((dg.name, scale, np.nan if ind is None else float(ind)))
        s["roc_cpu_seconds"] = time.process_time() - ac - s["cpu_seconds"]
        results.append({"diagnoser": dg.name} | s)
    row = d.row() | {"samples": len(t), "true_switches": results[0]["true_switches"] if results else 0,
                     "error": None, "sim_seconds": sim_s, "sim_cpu_seconds": sim_cpu,
                     "run_cpu_seconds": time.process_time() - c0}
    return {"run": row, "results": results, "indications": indications}
