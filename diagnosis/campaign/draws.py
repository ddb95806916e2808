"""What one run of a campaign is: the draws, from the run's own seed.

Seeds are per run, never per worker: run ``k`` of a campaign with seed ``s``
draws everything from ``numpy.random.SeedSequence(s, spawn_key=(0, k))``
(what ``SeedSequence(s).spawn(k + 1)[k]`` gives, without spawning the
others), so a run's draws and its noise are the same whichever worker runs
it, in whatever order. Threshold learning uses ``spawn_key=(1, level,
profile, r)``.

Order of the draws (fixed, each from the run's generator): run length,
input profile, noise level, mismatch level, one uniform in [-1, 1] per
toleranced parameter (file order), faulty or not, then for a faulty run the
class (by weight), the target, the magnitude, its sign, the onset, the
duration, the stuck state; last the seed of the measurement noise.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from bondgraph.faults import (ActuatorBias, ActuatorGain, Fault, SensorBias, SensorDrift,
                              SensorDropout, SensorGain, SensorStuck, SwitchStuck)

from .spec import Bound, Campaign, FaultClass, Window

__all__ = ["RunDraw", "Nominal", "draw_run", "run_seed_sequence", "noise_std"]


@dataclass
class Nominal:
    """Signal scales of the nominal plant, per input profile (noise-free, fault-free run).

    Attributes
    ----------
    output_range : list of dict
        Per profile, output name -> ``max - min`` over the run.
    input_peak : list of dict
        Per profile, input name -> ``max |u|``.
    switches : list of list of float
        Per profile, the times of the automaton's switches.
    detectable : dict
        ``(profile, noise level)`` -> candidate label -> the minimal
        detectable step size the campaign's robust diagnoser reports on a
        fault-free nominal run (signal units); empty when no class draws
        magnitudes ``relative_to: detectable``.
    """

    output_range: list
    input_peak: list
    switches: list
    detectable: dict = field(default_factory=dict)


@dataclass
class RunDraw:
    """Everything drawn for one run (the ``runs`` row of the store)."""

    run: int
    t_end: float
    input: int
    noise: int
    noise_std: dict
    mismatch: float
    parameters: dict
    noise_seed: int
    fault_class: str = "none"
    kind: str | None = None
    target: str | None = None
    label: str | None = None
    magnitude: float | None = None
    relative_to: str | None = None
    value: float | None = None
    onset: float | None = None
    end: float | None = None
    state: str | None = None
    faults: list = field(default_factory=list)
    component: tuple | None = None   # (parameter, plant value after the onset)
    true_size: float | None = None   # what a size estimate is compared with (see fault_size)
    # minimal detectable size of the class, same unit; for a stuck switch, the smallest
    # multiple of the run's own output effect the robust diagnoser's mode test detects
    # (diagnosis.robust_detectable.stuck_multiple; None without a robust diagnoser, or
    # where the commanded modes part before the effect shows)
    detectable_size: float | None = None
    # a stuck switch: whether the plant's switch state ever differed from the commanded
    # one within the record (set by the simulation; None before it or for other faults)
    manifested: bool | None = None

    @property
    def size_ratio(self) -> float | None:
        """``|true_size| / detectable_size`` (None without a reported size).

        A stuck switch the automaton never commanded out of its stuck state
        within the record changed nothing in the plant: its ratio is 0 (below
        any detectable size), so it is not counted among the detectable misses.
        A stuck switch that did change the plant has the ratio ``1 / s``, ``s``
        the smallest multiple of its effect on the outputs the robust
        diagnoser's mode test tells from the commanded mode (``detectable_size``):
        at least 1 when the effect itself does; None (the run counts) without a
        robust diagnoser or where the stuck run's commanded modes part from the
        fault-free plant's before the effect shows.
        """
        if self.manifested is False:
            return 0.0
        if self.manifested and self.detectable_size is not None:
            s = float(self.detectable_size)
            return float("inf") if s <= 0.0 else (1.0 / s if np.isfinite(s) else 0.0)
        if self.true_size is None or not self.detectable_size:
            return None
        return abs(self.true_size) / self.detectable_size

    def row(self) -> dict:
        """The draws as a flat, JSON-ready row."""
        import json

        return {"run": self.run, "t_end": self.t_end, "input": self.input, "noise": self.noise,
                "noise_std": json.dumps(self.noise_std, sort_keys=True), "mismatch": self.mismatch,
                "parameters": json.dumps(self.parameters, sort_keys=True),
                "noise_seed": str(self.noise_seed), "fault_class": self.fault_class,
                "kind": self.kind, "target": self.target, "label": self.label,
                "magnitude": self.magnitude, "relative_to": self.relative_to, "value": self.value,
                "onset": self.onset, "end": self.end, "state": self.state,
                "true_size": self.true_size, "detectable_size": self.detectable_size,
                "size_ratio": self.size_ratio}


def run_seed_sequence(seed: int, run: int) -> np.random.SeedSequence:
    """The seed sequence of run ``run`` (child ``run`` of ``SeedSequence(seed)``)."""
    return np.random.SeedSequence(seed, spawn_key=(0, int(run)))


def noise_std(campaign: Campaign, level: int, profile: int, nominal: Nominal) -> dict:
    """Output name -> standard deviation of noise level ``level`` (relative ones resolved)."""
    lv = campaign.noise[level]
    if "relative" in lv:
        rng = nominal.output_range[profile]
        return {o: float(lv["relative"]) * float(rng[o]) for o in campaign.model.outputs
                if lv["relative"] * rng[o] > 0}
    return {o: float(v) for o, v in lv.items() if v > 0}


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(lo) if hi <= lo else float(rng.uniform(lo, hi))


def _onset(rng, w: Window, t_end: float, dt: float, switches) -> float:
    if w.near_switch is not None:
        sw = [s for s in switches if s < t_end]
        if sw:
            s = sw[int(rng.integers(len(sw)))]
            t = s + _uniform(rng, -w.near_switch, w.near_switch)
        else:  # no nominal switch in this run: anywhere in the middle 80 %
            t = _uniform(rng, 0.1 * t_end, 0.9 * t_end)
    else:
        lo, hi = cast(Bound, w.lo), cast(Bound, w.hi)  # a window without near_switch has both
        t = _uniform(rng, lo(t_end, dt), hi(t_end, dt))
    return float(min(max(t, dt), t_end - 2 * dt))


def draw_run(campaign: Campaign, run: int, nominal: Nominal) -> RunDraw:
    """The draws of run ``run`` (see the module docstring for the order)."""
    c = campaign
    rng = np.random.default_rng(run_seed_sequence(c.seed, run))
    dt = c.dt
    t_end = _uniform(rng, *c.t_end)
    t_end = max(round(t_end / dt), 2) * dt
    profile = int(rng.integers(len(c.inputs)))
    level = int(rng.integers(len(c.noise)))
    mismatch = float(c.mismatch_levels[int(rng.integers(len(c.mismatch_levels)))])
    pvals = {name: float(p.value) for name, p in c.model.parameters.items()}
    params = {}
    for name, (lo, hi) in c.tolerances.items():
        u = float(rng.uniform(-1.0, 1.0))
        if mismatch > 0 and hi > lo:
            # u in [-1, 1] onto the relative interval [lo, hi] (symmetric: u * width)
            params[name] = pvals[name] * (1.0 + mismatch * (lo + 0.5 * (u + 1.0) * (hi - lo)))
    std = noise_std(c, level, profile, nominal)
    d = RunDraw(run=run, t_end=t_end, input=profile, noise=level, noise_std=std,
                mismatch=mismatch, parameters=params, noise_seed=0)
    faulty = c.classes and float(rng.random()) >= c.fault_free
    if faulty:
        w = np.array([fc.weight for fc in c.classes], dtype=float)
        fc = c.classes[int(rng.choice(len(c.classes), p=w / w.sum()))]
        _draw_fault(rng, d, fc, c, nominal, pvals)
    d.noise_seed = int(rng.integers(0, 2**63 - 1))
    return d


def _draw_fault(rng, d: RunDraw, fc: FaultClass, c: Campaign, nominal: Nominal, pvals) -> None:
    target = fc.names[int(rng.integers(len(fc.names)))]
    m = None
    if fc.magnitude is not None:
        m = _uniform(rng, *fc.magnitude)
    negative = {"both": bool(rng.random() < 0.5), "positive": False, "negative": True}[fc.sign]
    window = fc.onset or c.onset
    onset = _onset(rng, cast(Window, window), d.t_end, c.dt, nominal.switches[d.input])
    dur = fc.duration or c.duration
    end = None
    if dur is not None:
        length = _uniform(rng, cast(Bound, dur.lo)(d.t_end, c.dt), cast(Bound, dur.hi)(d.t_end, c.dt))
        end = onset + length if onset + length < d.t_end - c.dt else None
        if end is not None and end <= onset:
            end = None
    state = fc.states[int(rng.integers(len(fc.states)))] if fc.target == "switch" else None
    d.fault_class, d.kind, d.target = fc.name, fc.kind, target
    d.label = f"{fc.label_prefix}:{target}"
    d.magnitude, d.relative_to, d.onset, d.end, d.state = m, (fc.relative_to if m is not None else None), \
        onset, end, state
    sgn = -1.0 if negative else 1.0
    mag = cast(float, m)  # drawn above for every kind that reads it
    # the reported minimal detectable size of this label (when the campaign computed them)
    raw = nominal.detectable.get((d.input, d.noise), {})
    # a class no size detects at the reported coverage (inf) is drawn relative to the
    # size of the onset that reveals it best ("<label>@best"); its runs are then never
    # counted at or above the detectable size (detectable_size inf, ratio 0)
    sizes: Any = {k: (raw.get(f"{k}@best", v) if not np.isfinite(v) else v)
             for k, v in raw.items() if not k.endswith("@best")}
    det = sizes.get(d.label)
    if fc.kind == "drift" and f"{d.label}/drift" in sizes:
        det = sizes[f"{d.label}/drift"]      # the reported drift rate
    if fc.relative_to == "detectable" and det is None:
        raise KeyError(f"no minimal detectable size for {d.label}")
    if fc.target == "output":
        rng_o = nominal.output_range[d.input].get(target, 1.0) or 1.0
        scale = {"absolute": 1.0, "signal": nominal.output_range[d.input].get(target, 1.0),
                 "noise": d.noise_std.get(target, 0.0), "detectable": det}[fc.relative_to]
        gdet = sizes.get(f"{d.label}/gain") if fc.kind == "gain" else None
        if fc.relative_to == "detectable" and fc.kind == "gain":
            # the reported gain size (a gain error g moves a reading y by g y), else
            # a gain error of g on a signal of range R moves it by g R
            scale = gdet if gdet is not None and np.isfinite(gdet) else det / rng_o
        cls = {"bias": SensorBias, "drift": SensorDrift, "gain": SensorGain, "stuck": SensorStuck,
               "dropout": SensorDropout}[fc.kind]
        kw: dict = {}
        if fc.kind in ("bias", "drift"):
            d.value = sgn * mag * scale
            kw = {"offset": d.value} if fc.kind == "bias" else {"rate": d.value}
        elif fc.kind == "gain":
            d.value = 1.0 + sgn * mag * (scale if fc.relative_to == "detectable" else 1.0)
            kw = {"factor": d.value}
        d.faults = [cls(target, start=onset, end=end, **kw)]
        if fc.kind in ("bias", "drift"):
            d.true_size = d.value
        elif fc.kind == "gain":
            d.true_size = kw["factor"] - 1.0
        if det is not None:
            d.detectable_size = det if fc.kind != "gain" else (
                gdet if gdet is not None and np.isfinite(gdet) else det / rng_o)
    elif fc.target == "input":
        peak = nominal.input_peak[d.input].get(target, 1.0) or 1.0
        if fc.kind == "bias":
            scale = {"absolute": 1.0, "signal": nominal.input_peak[d.input].get(target, 1.0),
                     "detectable": det}[fc.relative_to]
            d.value = sgn * mag * scale
            d.faults = [ActuatorBias(target, start=onset, end=end, offset=d.value)]
            d.true_size = d.value
            d.detectable_size = det
        else:
            # the reported gain size, else the bias size over the input's peak
            gdet = sizes.get(f"{d.label}/gain", None if det is None else det / peak)
            g = gdet if fc.relative_to == "detectable" else 1.0
            d.value = 1.0 + sgn * mag * g
            d.faults = [ActuatorGain(target, start=onset, end=end, factor=d.value)]
            d.true_size = d.value - 1.0
            d.detectable_size = gdet
    elif fc.target == "parameter":
        base = d.parameters.get(target, pvals[target])
        if fc.relative_to == "detectable":   # m reported relative steps from nominal
            d.value = base + sgn * mag * cast(float, det) * pvals[target]
        else:
            d.value = base * (1.0 + sgn * mag) if fc.relative_to == "nominal" else base + sgn * mag
        d.component = (target, d.value)
        d.end = None  # a component fault persists (a worn part does not heal)
        # size = relative change from the nominal value (what the observers assume)
        d.true_size = (d.value - pvals[target]) / pvals[target] if pvals[target] else None
        d.detectable_size = det
    else:
        d.faults = [SwitchStuck(target, start=onset, end=end, state=cast(str, state))]
    key = d.label + {"drift": "/drift", "gain": "/gain"}.get(fc.kind, "")
    if key not in raw:
        key = d.label
    if d.detectable_size is not None and key in raw and not np.isfinite(raw[key]):
        d.detectable_size = float("inf")


def faults_of(d: RunDraw) -> list[Fault]:
    """The simulator's faults of a run (the component fault is not one: see execute)."""
    return list(d.faults)
