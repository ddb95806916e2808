"""Campaign files (``hybond-campaign/1``): what to draw per run, which diagnosers to compare.

A campaign names a model, the run settings (duration, sample time, initial
mode and state), and distributions drawn per run: input profile, noise
level, plant mismatch (parameters perturbed within tolerances while the
observers keep the nominal model), fault class, target, magnitude (absolute
or relative to the signal or the noise), onset (uniform or near the nominal
mode switches) and duration; then the diagnosers compared on the same runs
(method, poles, bank settings, thresholds given or learnt). The format is
documented in ``docs/evaluation.md``.

It is validated as strictly as model and scenario files, with the same
reader (:mod:`bondgraph.yamlio`: YAML 1.2 data only, duplicate keys refused,
every value located) and the same checks as scenario files (the scenario
reader's number, name, input-profile and noise checks): every problem at
once, ``file:line:col: CODE message (hint: ...)``. Bounds of time ranges may
be expressions of ``t_end`` and ``dt`` (``"0.8*t_end"``), parsed by the
whitelist parser of :mod:`bondgraph.expressions`; nothing is evaluated as
code.

Codes: ``C001`` YAML or file, ``C010`` missing key, ``C011`` unknown key,
``C012`` wrong kind of value, ``C013`` value out of range, ``C020`` unknown
name, ``C030`` the model file has problems (they follow, located in the model
file), ``D0xx`` a diagnoser's settings (:mod:`diagnosis.settings`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from bondgraph.errors import Location, ModelError, Problem
from bondgraph.model import BondGraph
from bondgraph.scenario import _Reader as _ScenarioReader  # the project's scenario checks
from bondgraph.yamlio import YamlMap, YamlSeq, load_yaml

__all__ = ["FORMAT", "Campaign", "FaultClass", "Diagnoser", "Steps", "CampaignError",
           "load_campaign", "loads_campaign", "campaign_schema", "TOP_KEYS"]

FORMAT = "hybond-campaign/1"
TOP_KEYS = ("format", "name", "description", "model", "runs", "seed", "t_end", "dt", "mode0",
            "states", "x0", "inputs", "noise", "mismatch", "faults", "diagnosers", "metrics")
FAULT_KEYS = ("fault_free", "onset", "duration", "classes")
CLASS_KEYS = ("name", "kind", "output", "input", "parameter", "switch", "magnitude", "sign",
              "onset", "duration", "state", "weight")
DIAGNOSER_KEYS = ("name", "method", "poles", "thresholds", "learn", "options", "bank", "roc")
METRIC_KEYS = ("roc_scales", "roc_runs", "magnitude_bins", "pod_target")
#: target key -> kind -> (magnitude required, allowed ``relative_to``)
KINDS: dict[str, dict[str, tuple[bool, tuple[str, ...]]]] = {
    "output": {"bias": (True, ("absolute", "signal", "noise", "detectable")),
               "drift": (True, ("absolute", "signal", "noise", "detectable")),
               "gain": (True, ("absolute", "detectable")), "stuck": (False, ()),
               "dropout": (False, ())},
    "input": {"bias": (True, ("absolute", "signal", "detectable")),
              "gain": (True, ("absolute", "detectable"))},
    "parameter": {"component": (True, ("nominal", "absolute", "detectable"))},
    "switch": {"stuck": (False, ())},
}
#: The method whose minimal detectable sizes ``relative_to: detectable`` reads
#: (:meth:`diagnosis.robust.RobustDiagnoser.minimal_detectable`).
DETECTABLE_METHOD = "robust"
_TARGET_WORD = {"output": "sensor", "input": "actuator", "parameter": "component",
                "switch": "switch"}


class CampaignError(ModelError):
    """A campaign file is invalid; same contract as :class:`~bondgraph.errors.ModelError`."""


class Steps:
    """A piecewise-constant input profile ``[(t0 = 0, v0), (t1, v1), ...]`` (picklable)."""

    def __init__(self, steps):
        self.steps = [(float(a), float(b)) for a, b in steps]
        self._t = np.array([s[0] for s in self.steps])
        self._v = np.array([s[1] for s in self.steps])

    def __call__(self, t):
        idx = np.searchsorted(self._t, np.asarray(t, dtype=float), side="right") - 1
        return self._v[np.clip(idx, 0, len(self._v) - 1)]

    def shifted(self, t0: float) -> "Shifted":
        return Shifted(self, t0)

    def __eq__(self, other):
        return isinstance(other, Steps) and self.steps == other.steps

    def __repr__(self) -> str:
        return f"Steps({self.steps})"


class Shifted:
    """``f(t + t0)``: an input profile seen from a later start (picklable)."""

    def __init__(self, fn, t0: float):
        self.fn, self.t0 = fn, float(t0)

    def __call__(self, t):
        return self.fn(np.asarray(t, dtype=float) + self.t0)


@dataclass(frozen=True)
class Bound:
    """A number or an expression of ``t_end`` and ``dt``."""

    value: float | None = None
    expr: Any = None
    text: str | None = None

    def __call__(self, t_end: float, dt: float) -> float:
        if self.expr is None:
            return float(cast(float, self.value))  # a Bound holds a value or an expr
        from bondgraph.expressions import evaluate_float

        return evaluate_float(self.expr, {"t_end": t_end, "dt": dt})

    def __str__(self) -> str:
        return self.text if self.text is not None else f"{self.value:g}"


@dataclass(frozen=True)
class Window:
    """``uniform: [lo, hi]`` or ``near_switch: width`` (onset) / ``[lo, hi]`` (duration)."""

    lo: Bound | None = None
    hi: Bound | None = None
    near_switch: float | None = None


@dataclass(frozen=True)
class FaultClass:
    """One entry of ``faults.classes``.

    ``target`` is ``"output"``, ``"input"``, ``"parameter"`` or ``"switch"``;
    ``names`` the targets drawn from (uniformly). ``magnitude`` ``(lo, hi)``
    of the size (always >= 0; ``sign`` gives the direction) in the unit of
    ``relative_to``: ``absolute`` (output/input units, units/s for a drift,
    the deviation ``|factor - 1|`` for a gain), ``signal`` (fraction of the
    nominal range of the output, or of the input's largest nominal value;
    per second for a drift), ``noise`` (multiples of the run's noise
    standard deviation on that output; per second for a drift), ``nominal``
    (relative change of the parameter: ``p (1 +- m)``), ``detectable``
    (multiples of the minimal detectable size the campaign's robust
    diagnoser reports for that sensor, actuator or parameter,
    :meth:`diagnosis.robust.RobustDiagnoser.minimal_detectable`, on a
    fault-free run of the same noise level: a bias ``m S``, a drift ``m S_d``
    with ``S_d`` its reported drift rate (``m S`` per second when it reports
    none), a gain ``1 +- m S / range`` with ``range`` the output's nominal
    range or the input's largest nominal value, a component ``p + m S
    p_nominal`` with ``S`` the reported relative step).
    """

    name: str
    target: str
    kind: str
    names: tuple[str, ...]
    magnitude: tuple[float, float] | None = None
    relative_to: str = "absolute"
    sign: str = "both"
    onset: Window | None = None
    duration: Window | None = None
    states: tuple[str, ...] = ("on", "off")
    weight: float = 1.0

    @property
    def label_prefix(self) -> str:
        return _TARGET_WORD[self.target]


@dataclass(frozen=True)
class Diagnoser:
    """A diagnoser compared in the campaign.

    ``thresholds`` is None when learnt (``learn`` then holds ``factor``,
    ``rule``, ``runs``); ``poles`` None: the default poles of the package.
    ``roc`` False: no ROC reruns for this diagnoser (None: rerun when the
    method decides on the bank's thresholds; the robust method sets its
    own bounds, a threshold scale would not change it).
    """

    name: str
    method: str = "default"
    poles: tuple | None = None
    thresholds: Any = None
    learn: dict = field(default_factory=lambda: {"factor": 1.5, "rule": "max", "runs": 1})
    options: dict = field(default_factory=dict)
    bank: dict = field(default_factory=dict)
    roc: bool | None = None


@dataclass(eq=False)
class Campaign:
    """A validated campaign file (see the module docstring)."""

    model: BondGraph
    model_path: Path
    runs: int
    seed: int
    dt: float
    t_end: tuple[float, float]
    diagnosers: list[Diagnoser]
    name: str = ""
    description: str | None = None
    mode0: str | None = None
    states: str = "coenergy"
    x0: dict | None = None
    inputs: list[dict] = field(default_factory=lambda: [{}])
    noise: list[Any] = field(default_factory=lambda: [{}])
    tolerances: dict[str, tuple[float, float]] = field(default_factory=dict)
    mismatch_levels: list[float] = field(default_factory=lambda: [0.0])
    fault_free: float = 0.0
    onset: Window | None = None
    duration: Window | None = None
    classes: list[FaultClass] = field(default_factory=list)
    roc_scales: list[float] = field(default_factory=list)
    roc_runs: int | None = None
    magnitude_bins: int = 5
    pod_target: float = 0.9
    source: str | None = None
    text: str = ""

    def digest(self) -> str:
        """SHA-256 of the campaign text and of its model file (what a store is tied to)."""
        h = hashlib.sha256(self.text.encode())
        h.update(self.model_path.read_bytes() if self.model_path else b"")
        return h.hexdigest()

    def with_runs(self, runs: int, seed: int | None = None) -> "Campaign":
        """A copy with another number of runs (and seed)."""
        return dataclasses.replace(self, runs=int(runs), seed=self.seed if seed is None else int(seed),
                                   text=self.text + f"\n# runs={runs} seed={seed}")


def load_campaign(path: str | os.PathLike[str]) -> Campaign:
    """Load and validate a campaign file; the model path is relative to the file.

    Raises
    ------
    CampaignError
        Every problem of the file (and of its model file), sorted by line.
    """
    name = os.fspath(path)
    try:
        text = Path(name).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CampaignError(Problem(f"file is not UTF-8 text ({exc.reason})",
                                    Location(name, 1, 1), code="C001")) from None
    except OSError as exc:
        raise CampaignError(Problem(f"cannot read campaign: {exc.strerror or exc}",
                                    Location(name), code="C001", hint="check the path")) from None
    return loads_campaign(text, base_dir=Path(name).resolve().parent, file=name)


def loads_campaign(text: str, base_dir: str | os.PathLike[str] | None = None,
                   file: str | None = None) -> Campaign:
    """Validate campaign text; ``model:`` is resolved against ``base_dir`` (default: cwd)."""
    try:
        doc = load_yaml(text, file)
    except ModelError as exc:
        raise CampaignError([_recode(p) for p in exc.problems]) from None
    c = _Reader(file, Path(base_dir) if base_dir is not None else Path.cwd()).read_campaign(doc)
    c.text = text
    return c


def _recode(p: Problem) -> Problem:
    code = p.code
    if code is None or code.startswith("M"):
        code = "C001" if code is None else code
    elif code.startswith("S"):
        code = "C" + code[1:]
    return Problem(p.message, p.location, p.hint, code)


def _kind(v: Any) -> str:
    from bondgraph.scenario import _kind as k

    return k(v)


class _Reader(_ScenarioReader):
    """The scenario reader's checks, with campaign codes and campaign sections."""

    def problem(self, message: str, loc: Location, code: str, hint: str | None = None) -> None:
        super().problem(message, loc, "C" + code[1:] if code.startswith("S") else code, hint)

    # -- helpers ------------------------------------------------------------
    def seq(self, m: YamlMap, key: str, what: str, hint: str | None = None) -> YamlSeq | None:
        v = m.get(key)
        if v is None:
            return None
        if not isinstance(v, YamlSeq) or not v:
            self.problem(f"{what} must be a non-empty list, got {_kind(v)}", m.value_location(key),
                         "C012", hint)
            return None
        return v

    def pair(self, v: Any, loc: Location, what: str, *, nonneg=True, allow_expr=False,
             hint: str | None = None) -> tuple[Bound, Bound] | None:
        hint = hint or f"{what}: [low, high]"
        if not isinstance(v, list) or len(v) != 2:
            self.problem(f"{what} must be a [low, high] pair, got {_kind(v)}", loc, "C012", hint)
            return None
        out = []
        for k, item in enumerate(v):
            iloc = v.item_location(k) if isinstance(v, YamlSeq) else loc
            b = self.bound(item, iloc, what, allow_expr)
            if b is None:
                return None
            out.append(b)
        lo, hi = out
        if lo.expr is None and hi.expr is None:
            # no expression: both are numbers
            lv, hv = cast(float, lo.value), cast(float, hi.value)
            if nonneg and lv < 0:
                self.problem(f"{what} must not be negative, got {lv:g}", loc, "C013", hint)
                return None
            if hv < lv:
                self.problem(f"{what}: high ({hv:g}) is below low ({lv:g})", loc,
                             "C013", hint)
                return None
        return lo, hi

    def bound(self, item: Any, loc: Location, what: str, allow_expr: bool) -> Bound | None:
        if isinstance(item, bool) or not isinstance(item, (int, float, str)):
            self.problem(f"{what}: expected a number, got {_kind(item)}", loc, "C012")
            return None
        if isinstance(item, str):
            if not allow_expr:
                self.problem(f"{what}: expected a number, got text {item!r}", loc, "C012")
                return None
            from bondgraph.expressions import parse_expression

            try:
                expr = parse_expression(item, {"t_end", "dt"}, location=loc, kind="run setting")
            except ModelError as exc:
                for p in exc.problems:
                    self.problem(p.message, p.location, "C013",
                                 p.hint or "bounds may use t_end and dt, e.g. '0.8*t_end'")
                return None
            return Bound(expr=expr, text=item)
        if not np.isfinite(item):
            self.problem(f"{what}: {item} is not finite", loc, "C013")
            return None
        return Bound(value=float(item))

    def names_of(self, m: YamlMap, key: str, choices, what: str) -> tuple[str, ...]:
        v, loc = m[key], m.value_location(key)
        if v == "*":
            return tuple(choices)
        items = list(v) if isinstance(v, list) else [v]
        out = []
        for k, item in enumerate(items):
            iloc = v.item_location(k) if isinstance(v, YamlSeq) else loc
            if not isinstance(item, str):
                self.problem(f"{key} must be a name, a list of names or '*', got {_kind(item)}",
                             iloc, "C012")
                continue
            if item not in choices:
                self.problem(f"unknown {what} {item!r}", iloc, "C020",
                             _suggest(item, choices) or f"{what}s are: {', '.join(choices) or '(none)'}")
                continue
            out.append(item)
        if not out and not self.problems:
            self.problem(f"{key}: no {what} named", loc, "C013", f"name one, or '*' for all")
        return tuple(out)

    # -- the file -------------------------------------------------------------
    def read_campaign(self, doc: Any) -> Campaign:
        top = Location(self.file, 1, 1)
        if not isinstance(doc, YamlMap):
            raise CampaignError(Problem(f"a campaign is a mapping, got {_kind(doc)}", top,
                                        code="C012", hint="start from models/campaigns/paper.yaml"))
        fmt = doc.get("format")
        if isinstance(fmt, str) and fmt != FORMAT and fmt.startswith("hybond"):
            what = "a model file" if fmt.startswith("hybond/") else f"a {fmt.split('/')[0]} file"
            raise CampaignError(Problem(
                f"this is {what}, not a campaign", doc.value_location("format"), code="C013",
                hint="write a campaign that names the model ('model: <file>'), see "
                     "docs/evaluation.md or models/campaigns/paper.yaml"))
        self.keys(doc, TOP_KEYS, "the campaign")
        if fmt is None:
            self.problem("missing 'format'", top, "C010", f"add 'format: {FORMAT}'")
        elif fmt != FORMAT:
            self.problem(f"unsupported format {fmt!r}", doc.value_location("format"), "C013",
                         f"this version reads '{FORMAT}'")
        model, model_path = self.model(doc, top)
        runs = self.count(doc, "runs", top, required=True)
        seed = doc.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            self.problem(f"seed must be a non-negative integer, got {seed!r}",
                         doc.value_location("seed"), "C012")
            seed = 0
        dt = self.number(doc, "dt", "the campaign", positive=True, required=True)
        t_end = self.t_end(doc, top)
        if t_end is not None and dt is not None and dt > t_end[0]:
            self.problem(f"dt ({dt:g}) is longer than t_end ({t_end[0]:g})",
                         doc.value_location("dt"), "C013", "choose dt much shorter than the run")
        states = doc.get("states", "coenergy")
        if states not in ("coenergy", "energy"):
            self.problem(f"states must be 'coenergy' or 'energy', not {states!r}",
                         doc.value_location("states"), "C013")
            states = "coenergy"
        name, desc = doc.get("name"), doc.get("description")
        for key, v in (("name", name), ("description", desc)):
            if v is not None and not isinstance(v, str):
                self.problem(f"{key} must be text, got {_kind(v)}", doc.value_location(key), "C012")
        c: dict[str, Any] = dict(mode0=None, x0=None, inputs=[{}], noise=[{}], tolerances={}, mismatch_levels=[0.0],
                 fault_free=0.0, onset=None, duration=None, classes=[], diagnosers=[])
        if model is not None:
            if doc.get("mode0") is not None:
                c["mode0"] = self.name(doc, "mode0", list(model.modes), "mode")
            c["x0"] = self.x0(doc, model, states)
            c["inputs"] = self.profiles(doc, model)
            c["noise"] = self.noise_levels(doc, model)
            c["tolerances"], c["mismatch_levels"] = self.mismatch(doc, model)
            self.fault_section(doc, model, c)
            c["diagnosers"] = self.diagnosers(doc, model, top)
            if (any(fc.relative_to == "detectable" for fc in c["classes"])
                    and not any(d.method == DETECTABLE_METHOD for d in c["diagnosers"])):
                self.problem("magnitudes relative_to: detectable need a diagnoser with method "
                             f"{DETECTABLE_METHOD!r} (it reports the minimal detectable sizes)",
                             doc.value_location("faults"), "C013",
                             f"add {{name: robust, method: {DETECTABLE_METHOD}}} to diagnosers")
        metrics = self.metrics(doc)
        if self.problems:
            raise CampaignError(sorted(self.problems, key=lambda p: (
                p.location.file != self.file, p.location.line or 0, p.location.column or 0)))
        stem = Path(self.file).stem if self.file else "campaign"
        return Campaign(model=model, model_path=model_path, runs=cast(int, runs), seed=seed,
                        dt=cast(float, dt),
                        t_end=t_end, name=name or stem, description=desc, states=states,
                        source=self.file, **c, **metrics)

    def model(self, doc, top):
        before = len(self.problems)
        model, path = super().model(doc, top)
        self.problems[before:] = [_recode(p) if p.code and p.code.startswith("S") else p
                                  for p in self.problems[before:]]
        return model, path

    def count(self, m: YamlMap, key: str, where: Location, required=False, minimum=1) -> int | None:
        if key not in m:
            if required:
                self.problem(f"the campaign needs {key!r}", where, "C010", f"add '{key}: 100'")
            return None
        v = m[key]
        if isinstance(v, bool) or not isinstance(v, int):
            self.problem(f"{key} must be an integer, got {_kind(v)}", m.value_location(key), "C012")
            return None
        if v < minimum:
            self.problem(f"{key} must be at least {minimum}, got {v}", m.value_location(key), "C013")
            return None
        return v

    def t_end(self, doc: YamlMap, top: Location):
        v = doc.get("t_end")
        if isinstance(v, YamlMap):
            self.keys(v, ("uniform",), "t_end")
            if "uniform" not in v:
                self.problem("t_end needs 'uniform: [low, high]' or a number", doc.value_location("t_end"),
                             "C010")
                return None
            p = self.pair(v["uniform"], v.value_location("uniform"), "t_end")
            if p is None:
                return None
            lo, hi = cast(float, p[0].value), cast(float, p[1].value)  # no expression allowed
            if lo <= 0:
                self.problem(f"t_end must be positive, got {lo:g}", v.value_location("uniform"), "C013")
                return None
            return lo, hi
        x = self.number(doc, "t_end", "the campaign", positive=True, required=True)
        return None if x is None else (x, x)

    def profiles(self, doc: YamlMap, model: BondGraph) -> list[dict]:
        seq = self.seq(doc, "inputs", "inputs",
                       "a list of input profiles, e.g. [{U: 48}, {U: {steps: [[0, 48], [5, 40]]}}]")
        if seq is None:
            return [{}]
        out = []
        for k, item in enumerate(seq):
            if not isinstance(item, YamlMap):
                self.problem(f"input profile {k + 1} must map input names to values, got "
                             f"{_kind(item)}", cast(YamlSeq, seq).item_location(k), "C012")
                continue
            prof = self.inputs(_wrap("inputs", item), model)
            out.append({n: (Steps(v.steps) if callable(v) else v) for n, v in prof.items()})
        return out or [{}]

    def noise_levels(self, doc: YamlMap, model: BondGraph) -> list:
        seq = self.seq(doc, "noise", "noise",
                       "a list of noise levels: {} (none), {i: 0.01, ...} (std per output) or "
                       "{relative: 0.002} (of each output's nominal range)")
        if seq is None:
            return [{}]
        out: list = []
        for k, item in enumerate(seq):
            loc = cast(YamlSeq, seq).item_location(k)
            if not isinstance(item, YamlMap):
                self.problem(f"noise level {k + 1} must be a mapping, got {_kind(item)}", loc, "C012")
                continue
            if "relative" in item:
                self.keys(item, ("relative",), f"noise level {k + 1}")
                v = self.number(item, "relative", f"noise level {k + 1}", nonneg=True)
                out.append({"relative": v or 0.0})
                continue
            out.append(self.noise(_wrap("noise", item), model))
        return out or [{}]

    def mismatch(self, doc: YamlMap, model: BondGraph):
        raw = doc.get("mismatch")
        if raw is None:
            return {}, [0.0]
        if not isinstance(raw, YamlMap):
            self.problem(f"mismatch must be a mapping, got {_kind(raw)}", doc.value_location("mismatch"),
                         "C012", "mismatch: {tolerances: {Ra: 0.02}, levels: [0, 1]}")
            return {}, [0.0]
        self.keys(raw, ("tolerances", "levels"), "mismatch")
        tol: dict[str, tuple[float, float]] = {}
        t = raw.get("tolerances")
        base = [p for p, par in model.parameters.items() if not getattr(par, "derived", False)]
        hint = "tolerances: {Ra: 0.02, La: 0.02}, {'*': 0.05} or declared"
        if t == "declared":
            # the intervals of the model file (``tolerance:`` per parameter), relative
            for p in base:
                iv, v = model.parameters[p].tolerance, float(model.parameters[p].value)
                if iv is not None and v != 0 and iv[1] > iv[0]:
                    tol[p] = ((iv[0] - v) / abs(v), (iv[1] - v) / abs(v))
            if not tol:
                self.problem("tolerances: declared, but the model declares no parameter "
                             "tolerance", raw.value_location("tolerances"), "C013",
                             "add 'tolerance: 5%' to parameters of the model, or give them here")
        elif not isinstance(t, YamlMap) or not t:
            self.problem("mismatch needs 'tolerances': parameter -> relative half-width",
                         raw.value_location("tolerances") if "tolerances" in raw else raw.location,
                         "C010" if t is None else "C012", hint)
        else:
            free = [p for p, par in model.parameters.items()]
            widths: dict[str, float] = {}
            for key in t:
                if key != "*" and key not in model.parameters:
                    self.problem(f"unknown parameter {key!r}", t.key_location(key), "C020",
                                 _suggest(key, free) or f"parameters are: {', '.join(free)}")
                    continue
                w = self.number(t, key, "tolerances", nonneg=True)
                if w is not None and w >= 1:
                    self.problem(f"tolerance of {key} must be below 1 (a relative half-width), "
                                 f"got {w:g}", t.value_location(key), "C013", "0.02 is +-2 %")
                elif w is not None:
                    widths[key] = w
            # '*': every base (not derived) parameter, in file order; named ones override
            if "*" in widths:
                for p in base:
                    if float(model.parameters[p].value) != 0:
                        tol[p] = (-widths["*"], widths["*"])
            for key, w in widths.items():
                if key != "*":
                    tol[key] = (-w, w)
            tol = {p: tol[p] for p in free if p in tol}
        levels = [1.0]
        if "levels" in raw:
            seq = self.seq(raw, "levels", "mismatch levels", "levels: [0, 0.5, 1]")
            levels = []
            for k, item in enumerate(seq or []):
                if isinstance(item, bool) or not isinstance(item, (int, float)) or not 0 <= item <= 1:
                    self.problem(f"a mismatch level is a fraction of the tolerances in [0, 1], "
                                 f"got {item!r}", cast(YamlSeq, seq).item_location(k), "C013")
                    continue
                levels.append(float(item))
            levels = levels or [1.0]
        return tol, levels

    def window(self, m: YamlMap, key: str, what: str, onset: bool) -> Window | None:
        v, loc = m[key], m.value_location(key)
        if onset:
            hint = "onset: {uniform: [2, '0.8*t_end']} or {near_switch: 0.05}"
            if not isinstance(v, YamlMap) or len(v) != 1 or not set(v) <= {"uniform", "near_switch"}:
                self.problem("onset must be {uniform: [low, high]} or {near_switch: seconds}", loc,
                             "C012", hint)
                return None
            if "near_switch" in v:
                w = self.number(v, "near_switch", "onset", nonneg=True, required=True)
                return None if w is None else Window(near_switch=w)
            p = self.pair(v["uniform"], v.value_location("uniform"), "onset", allow_expr=True,
                          hint=hint)
            return None if p is None else Window(*p)
        p = self.pair(v, loc, what, allow_expr=True, hint=f"{key}: [0.1, 1.0] (seconds)")
        return None if p is None else Window(*p)

    def fault_section(self, doc: YamlMap, model: BondGraph, c: dict) -> None:
        raw = doc.get("faults")
        if raw is None:
            c["fault_free"] = 1.0
            return
        if not isinstance(raw, YamlMap):
            self.problem(f"faults must be a mapping, got {_kind(raw)}", doc.value_location("faults"),
                         "C012", "faults: {fault_free: 0.2, onset: {uniform: [2, 8]}, classes: [...]}")
            return
        self.keys(raw, FAULT_KEYS, "faults")
        ff = self.number(raw, "fault_free", "faults", nonneg=True)
        if ff is not None and ff > 1:
            self.problem(f"fault_free is a probability, got {ff:g}", raw.value_location("fault_free"),
                         "C013")
            ff = None
        c["onset"] = self.window(raw, "onset", "onset", True) if "onset" in raw else None
        c["duration"] = self.window(raw, "duration", "duration", False) if "duration" in raw else None
        seq = self.seq(raw, "classes", "fault classes",
                       "classes: [{kind: bias, output: '*', magnitude: [0.1, 1.0]}]")
        classes = []
        for k, item in enumerate(seq or []):
            fc = self.fault_class(item, cast(YamlSeq, seq).item_location(k), model, c)
            if fc is not None:
                classes.append(fc)
        if not classes and ff is not None and ff < 1:
            if seq is None and "classes" not in raw:
                self.problem("faults needs 'classes' (or fault_free: 1)", raw.location, "C010")
        c["classes"] = classes
        c["fault_free"] = (0.0 if classes else 1.0) if ff is None else ff
        names = [fc.name for fc in classes]
        for k, fc in enumerate(classes):
            if names.index(fc.name) != k:
                self.problem(f"two fault classes are named {fc.name!r}", cast(YamlSeq, seq).item_location(k),
                             "C013", "give each class its own 'name'")
        if classes and any(fc.onset is None for fc in classes) and c["onset"] is None:
            self.problem("faults need an 'onset' (here or in every class)", raw.location, "C010",
                         "onset: {uniform: [2, '0.8*t_end']}")

    def fault_class(self, m: Any, loc: Location, model: BondGraph, c: dict) -> FaultClass | None:
        if not isinstance(m, YamlMap):
            self.problem(f"a fault class is a mapping, got {_kind(m)}", loc, "C012",
                         "e.g. {kind: bias, output: '*', magnitude: [0.1, 1.0]}")
            return None
        targets = [k for k in KINDS if k in m]
        if len(targets) != 1:
            self.problem("a fault class names exactly one of 'output' (sensor), 'input' "
                         "(actuator), 'parameter' (component) or 'switch' (discrete)", loc,
                         "C010" if not targets else "C013")
            return None
        tk = targets[0]
        kinds = KINDS[tk]
        kind = m.get("kind", "component" if tk == "parameter" else None)
        if kind not in kinds:
            listed = f"{tk} faults: {', '.join(kinds)}"
            if kind is None:
                self.problem("a fault class needs 'kind'", loc, "C010", listed)
            else:
                self.problem(f"{kind!r} is not a kind of {tk} fault", m.value_location("kind"),
                             "C013", _suggest(kind, kinds) or listed)
            return None
        self.keys(m, ("name", "kind", tk, "magnitude", "sign", "onset", "duration", "weight")
                  + (("state",) if tk == "switch" else ()), f"a {kind} fault class on an {tk}")
        choices = {"output": model.outputs, "input": model.inputs,
                   "parameter": list(model.parameters), "switch": model.switches}[tk]
        names = self.names_of(m, tk, choices, {"output": "output", "input": "input",
                                               "parameter": "parameter",
                                               "switch": "switched junction"}[tk])
        need_mag, rels = kinds[kind]
        mag, rel = None, "absolute" if tk != "parameter" else "nominal"
        if "magnitude" in m:
            if not need_mag:
                self.problem(f"a {kind} fault on an {tk} has no magnitude", m.key_location("magnitude"),
                             "C011", "remove 'magnitude'")
            else:
                mag, rel = self.magnitude(m, rels, rel)
        elif need_mag:
            self.problem(f"a {kind} fault class needs 'magnitude'", loc, "C010",
                         "magnitude: [0.1, 1.0] or {range: [0.01, 0.1], relative_to: signal}")
        if rel == "noise":
            for lv, level in enumerate(c["noise"]):
                zero = [o for o in names if not (level.get("relative") or level.get(o, 0.0))]
                if zero:
                    self.problem(f"magnitude relative to the noise, but noise level {lv + 1} has no "
                                 f"noise on {', '.join(zero)}", m.value_location("magnitude"), "C013",
                                 "give every noise level a positive std on these outputs, or use "
                                 "relative_to: signal")
                    break
        sign = m.get("sign", "both")
        if sign not in ("both", "positive", "negative"):
            self.problem(f"sign must be both, positive or negative, not {sign!r}",
                         m.value_location("sign"), "C013")
            sign = "both"
        weight = self.number(m, "weight", "a fault class", positive=True)
        states = ("on", "off")
        if tk == "switch" and "state" in m:
            st = m["state"]
            sts = list(st) if isinstance(st, list) else [st]
            if not sts or any(s not in ("on", "off") for s in sts):
                self.problem(f"state must be on, off or [on, off], not {st!r}", m.value_location("state"),
                             "C013")
            else:
                states = tuple(sts)
        onset = self.window(m, "onset", "onset", True) if "onset" in m else None
        duration = self.window(m, "duration", "duration", False) if "duration" in m else None
        name = m.get("name")
        if name is not None and not isinstance(name, str):
            self.problem(f"name must be text, got {_kind(name)}", m.value_location("name"), "C012")
            name = None
        if not names:
            return None
        if tk == "parameter" and rel == "detectable" and sign != "positive":
            self.problem("a component change in multiples of the minimal detectable step may exceed "
                         "100 % downwards", m.value_location("magnitude"), "C013",
                         "add 'sign: positive' (a clogged pipe, a worn bearing: the value grows)")
        if (tk == "parameter" and rel == "nominal" and mag is not None and mag[1] >= 1
                and sign != "positive"):
            self.problem(f"a relative change of {mag[1]:g} downwards makes the parameter zero or "
                         "negative", m.value_location("magnitude"), "C013",
                         "keep the range below 1, or sign: positive")
        default_name = "component" if tk == "parameter" else f"{_TARGET_WORD[tk]} {kind}"
        return FaultClass(name=name or default_name, target=tk, kind=kind, names=names, magnitude=mag,
                          relative_to=rel, sign=sign, onset=onset, duration=duration, states=states,
                          weight=weight or 1.0)

    def magnitude(self, m: YamlMap, rels, default: str):
        v, loc = m["magnitude"], m.value_location("magnitude")
        hint = ("magnitude: [0.1, 1.0] (absolute) or {range: [0.01, 0.1], relative_to: "
                + "|".join(rels) + "}")
        rel = default
        if isinstance(v, YamlMap):
            self.keys(v, ("range", "relative_to"), "magnitude")
            rel = v.get("relative_to", default)
            if rel not in rels:
                self.problem(f"relative_to must be one of {', '.join(rels)} here, not {rel!r}",
                             v.value_location("relative_to"), "C013", hint)
                rel = default
            if "range" not in v:
                self.problem("magnitude needs 'range: [low, high]'", loc, "C010", hint)
                return None, rel
            v, loc = v["range"], v.value_location("range")
        p = self.pair(v, loc, "magnitude", hint=hint)
        if p is None:
            return None, rel
        return (p[0].value, p[1].value), rel

    def diagnosers(self, doc: YamlMap, model: BondGraph, top: Location) -> list[Diagnoser]:
        from diagnosis.settings import settings_from_mapping

        if "diagnosers" not in doc:
            self.problem("the campaign needs 'diagnosers'", top, "C010",
                         "diagnosers: [{name: hybond, method: default}, {name: paper, method: paper}]")
            return []
        seq = self.seq(doc, "diagnosers", "diagnosers")
        out: list[Diagnoser] = []
        for k, item in enumerate(seq or []):
            loc = cast(YamlSeq, seq).item_location(k)
            if not isinstance(item, YamlMap):
                self.problem(f"a diagnoser is a mapping, got {_kind(item)}", loc, "C012")
                continue
            self.keys(item, DIAGNOSER_KEYS, "a diagnoser")
            name = item.get("name")
            if not isinstance(name, str) or not name.strip():
                self.problem("a diagnoser needs a 'name' (text)", item.value_location("name")
                             if "name" in item else loc, "C010" if name is None else "C012")
                continue
            if any(d.name == name for d in out):
                self.problem(f"two diagnosers are named {name!r}", item.value_location("name"), "C013")
                continue
            raw = YamlMap({key: item[key] for key in ("poles", "thresholds", "method") if key in item})
            raw.location = item.location
            raw.key_locations = {key: item.key_location(key) for key in raw}
            raw.value_locations = {key: item.value_location(key) for key in raw}
            learn = {"factor": 1.5, "rule": "max", "runs": 1}
            if "learn" in item:
                learn.update(self.learn(item))
            try:
                st = settings_from_mapping(raw, item.location)
            except ModelError as exc:
                self.problems.extend(exc.problems)
                continue
            if st.thresholds is not None and "learn" in item:
                self.problem("a diagnoser has given thresholds or learns them, not both",
                             item.key_location("learn"), "C013", "remove 'learn' or 'thresholds'")
            # (the allowed names come from the diagnosis API itself, imported only when used)
            options = self.kwargs(item, "options", lambda: _option_names(st.method), "options")
            bank = self.kwargs(item, "bank", _bank_names, "bank")
            roc = item.get("roc")
            if roc is not None and not isinstance(roc, bool):
                self.problem(f"roc must be true or false, got {_kind(roc)}", item.value_location("roc"),
                             "C012")
                roc = None
            out.append(Diagnoser(name=name, method=st.method,
                                 poles=None if st.poles is None else tuple(st.poles),
                                 thresholds=st.thresholds, learn=learn, options=options, bank=bank,
                                 roc=roc))
        return out

    def learn(self, item: YamlMap) -> dict:
        lr, loc = item["learn"], item.value_location("learn")
        out: dict = {}
        if not isinstance(lr, YamlMap):
            self.problem("learn must be a mapping {factor, rule, runs}", loc, "C012")
            return out
        self.keys(lr, ("factor", "rule", "runs"), "learn")
        f = self.number(lr, "factor", "learn", positive=True)
        if f is not None:
            out["factor"] = f
        if "rule" in lr:
            if lr["rule"] not in ("max", "sigma"):
                self.problem(f"rule must be max or sigma, not {lr['rule']!r}", lr.value_location("rule"),
                             "C013")
            else:
                out["rule"] = lr["rule"]
        r = self.count(lr, "runs", loc)
        if r is not None:
            out["runs"] = r
        return out

    def kwargs(self, item: YamlMap, key: str, allowed, what: str) -> dict:
        raw = item.get(key)
        if raw is None:
            return {}
        if not isinstance(raw, YamlMap):
            self.problem(f"{what} must be a mapping, got {_kind(raw)}", item.value_location(key), "C012")
            return {}
        allowed = allowed()
        self.keys(raw, allowed, f"a diagnoser's {what}")
        out = {}
        for k in raw:
            v = raw[k]
            if k in allowed:
                if isinstance(v, (YamlMap, YamlSeq)):
                    self.problem(f"{what}.{k} must be a plain value", raw.value_location(k), "C012")
                    continue
                out[k] = v
        return out

    def metrics(self, doc: YamlMap) -> dict:
        raw = doc.get("metrics")
        out: dict[str, Any] = {"roc_scales": [], "roc_runs": None, "magnitude_bins": 5,
                               "pod_target": 0.9}
        if raw is None:
            return out
        if not isinstance(raw, YamlMap):
            self.problem(f"metrics must be a mapping, got {_kind(raw)}", doc.value_location("metrics"),
                         "C012")
            return out
        self.keys(raw, METRIC_KEYS, "metrics")
        if "roc_scales" in raw:
            seq = self.seq(raw, "roc_scales", "roc_scales", "roc_scales: [0.5, 0.75, 1, 1.5, 2, 3]")
            scales = []
            for k, s in enumerate(seq or []):
                if isinstance(s, bool) or not isinstance(s, (int, float)) or not s > 0:
                    self.problem(f"a threshold scale is a positive number, got {s!r}",
                                 cast(YamlSeq, seq).item_location(k), "C013")
                else:
                    scales.append(float(s))
            out["roc_scales"] = sorted(set(scales))
        # the ROC reruns cost one decision pass per scale: a subsample of runs may do
        out["roc_runs"] = self.count(raw, "roc_runs", raw.location)
        b = self.count(raw, "magnitude_bins", raw.location)
        if b is not None:
            out["magnitude_bins"] = b
        p = self.number(raw, "pod_target", "metrics", positive=True)
        if p is not None:
            if p > 1:
                self.problem(f"pod_target is a probability, got {p:g}", raw.value_location("pod_target"),
                             "C013")
            else:
                out["pod_target"] = p
        return out


def _wrap(key: str, item: YamlMap) -> YamlMap:
    m = YamlMap({key: item})
    m.location = item.location
    m.key_locations = {key: item.location}
    m.value_locations = {key: item.location}
    return m


def _suggest(word, choices):
    from bondgraph.scenario import _suggest as s

    return s(word, choices)


def _option_names(method: str) -> tuple[str, ...]:
    """Tuning fields of the decision method (its options dataclass in the registry)."""
    from diagnosis.methods import get_method

    cls = get_method(method).options
    return tuple(f.name for f in dataclasses.fields(cls)) if cls is not None else ()


def _bank_names() -> tuple[str, ...]:
    from diagnosis.bank import ObserverBank

    sig = inspect.signature(ObserverBank.__init__)
    return tuple(p.name for p in sig.parameters.values()
                 if p.kind == p.KEYWORD_ONLY and p.name not in ("thresholds", "dt"))


def campaign_schema() -> dict:
    """The JSON Schema (draft 2020-12) of ``hybond-campaign/1``.

    Weaker than :func:`load_campaign` (names, ranges against the model and
    expressions are checked by the loader only), for editors.
    """
    num = {"type": "number"}
    bound = {"oneOf": [num, {"type": "string", "description": "expression of t_end and dt"}]}
    pair = {"type": "array", "items": num, "minItems": 2, "maxItems": 2}
    bpair = {"type": "array", "items": bound, "minItems": 2, "maxItems": 2}
    names = {"oneOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}, "minItems": 1}]}
    steps = {"type": "object", "properties": {"steps": {"type": "array", "items": pair}},
             "required": ["steps"], "additionalProperties": False}
    onset = {"oneOf": [
        {"type": "object", "properties": {"uniform": bpair}, "required": ["uniform"],
         "additionalProperties": False},
        {"type": "object", "properties": {"near_switch": {"type": "number", "minimum": 0}},
         "required": ["near_switch"], "additionalProperties": False}]}
    magnitude = {"oneOf": [pair, {"type": "object", "properties": {
        "range": pair, "relative_to": {"enum": ["absolute", "signal", "noise", "nominal",
                                             "detectable"]}},
        "required": ["range"], "additionalProperties": False}]}
    cls = {"type": "object", "properties": {
        "name": {"type": "string"}, "kind": {"enum": ["bias", "drift", "gain", "stuck", "dropout",
                                                      "component"]},
        "output": names, "input": names, "parameter": names, "switch": names,
        "magnitude": magnitude, "sign": {"enum": ["both", "positive", "negative"]},
        "onset": onset, "duration": bpair, "weight": {"type": "number", "exclusiveMinimum": 0},
        "state": {"oneOf": [{"enum": ["on", "off"]}, {"type": "array", "items": {"enum": ["on", "off"]}}]}},
        "additionalProperties": False,
        "oneOf": [{"required": [k]} for k in ("output", "input", "parameter", "switch")]}
    diag = {"type": "object", "properties": {
        "name": {"type": "string"}, "method": {"type": "string"},
        "poles": {"type": "array", "items": {"type": ["number", "string"]}},
        "thresholds": {"type": ["number", "array", "object", "string"]},
        "learn": {"type": "object", "properties": {"factor": num, "rule": {"enum": ["max", "sigma"]},
                                                    "runs": {"type": "integer", "minimum": 1}},
                  "additionalProperties": False},
        "options": {"type": "object"}, "bank": {"type": "object"}, "roc": {"type": "boolean"}},
        "required": ["name"], "additionalProperties": False}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://hybond.example/schema/hybond-campaign-1.json",
        "title": "hybond campaign (hybond-campaign/1)",
        "type": "object",
        "required": ["format", "model", "runs", "t_end", "dt", "diagnosers"],
        "additionalProperties": False,
        "properties": {
            "format": {"const": FORMAT}, "name": {"type": "string"},
            "description": {"type": "string"}, "model": {"type": "string"},
            "runs": {"type": "integer", "minimum": 1}, "seed": {"type": "integer", "minimum": 0},
            "t_end": {"oneOf": [{"type": "number", "exclusiveMinimum": 0},
                                {"type": "object", "properties": {"uniform": pair},
                                 "required": ["uniform"], "additionalProperties": False}]},
            "dt": {"type": "number", "exclusiveMinimum": 0}, "mode0": {"type": "string"},
            "states": {"enum": ["coenergy", "energy"]},
            "x0": {"type": "object", "additionalProperties": num},
            "inputs": {"type": "array", "minItems": 1, "items": {
                "type": "object", "additionalProperties": {"oneOf": [num, steps]}}},
            "noise": {"type": "array", "minItems": 1, "items": {
                "type": "object", "additionalProperties": {"type": "number", "minimum": 0}}},
            "mismatch": {"type": "object", "properties": {
                "tolerances": {"oneOf": [{"const": "declared"}, {
                    "type": "object", "additionalProperties": {"type": "number", "minimum": 0,
                                                               "maximum": 1}}]},
                "levels": {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1}}},
                "required": ["tolerances"], "additionalProperties": False},
            "faults": {"type": "object", "properties": {
                "fault_free": {"type": "number", "minimum": 0, "maximum": 1}, "onset": onset,
                "duration": bpair, "classes": {"type": "array", "items": cls, "minItems": 1}},
                "additionalProperties": False},
            "diagnosers": {"type": "array", "items": diag, "minItems": 1},
            "metrics": {"type": "object", "properties": {
                "roc_scales": {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}},
                "roc_runs": {"type": "integer", "minimum": 1},
                "magnitude_bins": {"type": "integer", "minimum": 1},
                "pod_target": {"type": "number", "exclusiveMinimum": 0, "maximum": 1}},
                "additionalProperties": False},
        },
    }


def schema_text() -> str:
    """:func:`campaign_schema` as indented JSON text."""
    return json.dumps(campaign_schema(), indent=2) + "\n"
