"""Scenario files: a model, a run, measurement noise and injected faults.

A scenario (format ``hybond-scenario/1``, documented in
``docs/scenario-format.md``) names the model file, the duration and sample
time, the initial mode and state, input overrides, measurement noise and a list
of faults. It is validated as strictly as a model file: every problem is
reported at once, as ``file:line:col: CODE message (hint: ...)``, unknown keys
come with a suggestion, and nothing in it is ever evaluated as code.

Codes: ``S001`` YAML or file, ``S010`` missing key, ``S011`` unknown key,
``S012`` wrong kind of value, ``S013`` value out of range, ``S020`` unknown
name (output, input, switch, mode, state, parameter), ``S030`` the model file
has problems (its own problems follow, located in the model file).
"""
from __future__ import annotations

import math
import os
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import (Location, ModelError, ParameterError, Problem, ScenarioError,
                     SimulationError, with_location)
from .faults import (ACTUATOR_KINDS, SENSOR_KINDS, Fault, SwitchStuck)
from .limits import MAX_FAULTS, MAX_SAMPLES, closest, read_source, short_repr, suggestion_budget
from .model import BondGraph
from .yamlio import YamlMap, YamlSeq, load_yaml

__all__ = ["Scenario", "load_scenario", "loads_scenario", "FORMAT", "TOP_KEYS"]

FORMAT = "hybond-scenario/1"
TOP_KEYS = ("format", "name", "description", "model", "t_end", "dt", "mode0", "x0", "states",
            "parameters", "inputs", "noise", "seed", "faults", "diagnosis")
_COMMON_FAULT_KEYS = ("kind", "start", "end", "description")
#: Scenario fault kind -> its own keys (besides the target and the window).
_SENSOR_KEYS = {"bias": ("offset",), "drift": ("rate",), "gain": ("factor",),
                "stuck": ("value",), "dropout": ("fill",)}
_ACTUATOR_KEYS = {"bias": ("offset",), "gain": ("factor",)}
_REQUIRED = {"offset", "rate", "factor"}
_TARGETS = ("output", "input", "switch")


@dataclass(eq=False)
class Scenario:
    """A validated scenario file.

    Attributes
    ----------
    model : BondGraph
    model_path : Path
    name : str
    t_end, dt : float
        Duration and sample time, s.
    mode0 : str or None
    x0 : dict of str to float or None
        State name -> initial value (states of ``mode0``).
    states : {"coenergy", "energy"}
    parameters : dict of str to float
        Parameter overrides.
    inputs : dict
        Input name -> constant or function of time (from ``steps`` tables).
    noise : dict of str to float
        Output name -> standard deviation.
    seed : int or None
    faults : list of Fault
    diagnosis : dict or None
        The raw ``diagnosis:`` mapping (for the diagnosis package to validate),
        with located values (:class:`~bondgraph.yamlio.YamlMap`).
    diagnosis_location : Location or None
    source : str or None
        Path of the scenario file.
    locations : dict of str to Location
        Where each top-level key's value is in the scenario file (runtime
        errors, such as an override that divides by zero, point there).
    """

    model: BondGraph
    model_path: Path
    t_end: float
    dt: float
    name: str = ""
    description: str | None = None
    mode0: str | None = None
    x0: dict[str, float] | None = None
    states: str = "coenergy"
    parameters: dict[str, float] = field(default_factory=dict)
    inputs: dict[str, Any] = field(default_factory=dict)
    noise: dict[str, float] = field(default_factory=dict)
    seed: int | None = None
    faults: list[Fault] = field(default_factory=list)
    diagnosis: dict | None = None
    diagnosis_location: Location | None = None
    source: str | None = None
    locations: dict[str, Location] = field(default_factory=dict)

    def run(self, progress: Callable[[float], None] | None = None, **kwargs):
        """Simulate the scenario (:func:`bondgraph.simulate`); returns a Trajectory."""
        from .simulation import simulate

        try:
            return simulate(self.model, self.t_end, self.dt, x0=self.x0, mode0=self.mode0,
                            inputs=self.inputs or None, faults=self.faults,
                            noise=self.noise or None, seed=self.seed, states=self.states,
                            parameters=self.parameters or None, progress=progress, **kwargs)
        except ParameterError as exc:
            # an override is the likely cause: point at it, else at the model
            if self.parameters and "parameters" in self.locations:
                exc.location = self.locations["parameters"]
            raise with_location(exc, Location(str(self.model_path))) from None
        except SimulationError as exc:
            auto = self.model.automaton
            raise with_location(exc, auto.location if auto is not None and auto.location.file
                                else Location(self.source)) from None


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Load and validate a scenario file; the model path is relative to the file.

    Raises
    ------
    ScenarioError
        Every problem of the file (and of its model file), sorted by line.
    """
    name = os.fspath(path)
    text = read_source(name, what="scenario", read_code="S001", text_code="S001",
                       error=ScenarioError)
    return loads_scenario(text, base_dir=Path(name).resolve().parent, file=name)


def loads_scenario(text: str, base_dir: str | os.PathLike[str] | None = None,
                   file: str | None = None) -> Scenario:
    """Validate scenario text; ``model:`` is resolved against ``base_dir`` (default: cwd)."""
    with suggestion_budget():
        try:
            doc = load_yaml(text, file)
        except ModelError as exc:
            raise ScenarioError([_with_code(p, "S001") for p in exc.problems]) from None
        return _Reader(file, Path(base_dir) if base_dir is not None else Path.cwd()).read(doc)


def _listing(names: Collection[str], most: int = 20) -> str:
    """The first names, comma-separated (hints stay short for huge models)."""
    shown = [str(n) for _, n in zip(range(most), names)]
    return ", ".join(shown) + (", ..." if len(names) > most else "")


def _with_code(p: Problem, code: str) -> Problem:
    return Problem(p.message, p.location, p.hint, code)


def _suggest(word: Any, choices: Collection[str]) -> str | None:
    if not isinstance(word, str):
        return None
    low = word.lower()
    same_case = next((c for c in choices if c.lower() == low), None)
    close = same_case or closest(word, choices)
    return f"did you mean {close!r}?" if close else None


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return "nothing" if value is None else type(value).__name__


class _Reader:
    def __init__(self, file: str | None, base: Path):
        self.file, self.base = file, base
        self.problems: list[Problem] = []

    def problem(self, message: str, loc: Location, code: str, hint: str | None = None) -> None:
        self.problems.append(Problem(message, loc, hint=hint, code=code))

    def keys(self, m: YamlMap, allowed: Collection[str], what: str) -> None:
        for k in m:
            if k not in allowed:
                hint = _suggest(k, allowed) or f"{what} keys are: {_listing(allowed)}"
                self.problem(f"unknown key {k!r} in {what}", m.key_location(k), "S011", hint)

    def number(self, m: YamlMap, key: str, what: str, *, positive=False, nonneg=False,
               required=False) -> float | None:
        if key not in m or m[key] is None:
            if required:
                self.problem(f"{what} needs {key!r}", m.location, "S010",
                             f"add '{key}: <number>'")
            return None
        v, loc = m[key], m.value_location(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.problem(f"{key} must be a number, got {_kind(v)}", loc, "S012",
                         "write a plain number such as 1e-3")
            return None
        try:
            v = float(v)
        except OverflowError:  # an integer beyond the float range
            v = math.inf if v > 0 else -math.inf
        if not math.isfinite(v):
            self.problem(f"{key} must be finite, got {short_repr(m[key])}", loc, "S013",
                         "numbers must stay within about +-1e308")
            return None
        if positive and v <= 0:
            self.problem(f"{key} must be positive, got {v:g}", loc, "S013")
            return None
        if nonneg and v < 0:
            self.problem(f"{key} must not be negative, got {v:g}", loc, "S013")
            return None
        return v

    def name(self, m: YamlMap, key: str, choices: Collection[str], what: str) -> str | None:
        v, loc = m[key], m.value_location(key)
        if not isinstance(v, str):
            self.problem(f"{key} must be a name, got {_kind(v)}", loc, "S012")
            return None
        if v not in choices:
            hint = _suggest(v, choices) or (f"{what}s are: {_listing(choices)}" if choices
                                            else f"the model has no {what}")
            self.problem(f"unknown {what} {short_repr(v)}", loc, "S020", hint)
            return None
        return v

    # -- the file ---------------------------------------------------------
    def read(self, doc: Any) -> Scenario:
        top = Location(self.file, 1, 1)
        if not isinstance(doc, YamlMap):
            raise ScenarioError(Problem(f"a scenario is a mapping, got {_kind(doc)}", top, code="S012",
                                        hint="start from models/scenarios/paper_fault_free.yaml"))
        fmt = doc.get("format")
        if isinstance(fmt, str) and fmt.startswith("hybond/"):
            raise ScenarioError(Problem(
                "this is a model file, not a scenario", doc.value_location("format"), code="S013",
                hint="write a scenario that names it ('model: <this file>'), see "
                     "docs/scenario-format.md or models/scenarios/paper_fault_free.yaml"))
        self.keys(doc, TOP_KEYS, "the scenario")
        if fmt is None:
            self.problem("missing 'format'", top, "S010", f"add 'format: {FORMAT}'")
        elif fmt != FORMAT:
            self.problem(f"unsupported format {short_repr(fmt)}", doc.value_location("format"), "S013",
                         f"this version reads '{FORMAT}'")
        model, model_path = self.model(doc, top)
        t_end = self.number(doc, "t_end", "the scenario", positive=True, required=True)
        dt = self.number(doc, "dt", "the scenario", positive=True, required=True)
        if t_end is not None and dt is not None and dt > t_end:
            self.problem(f"dt ({dt:g}) is longer than t_end ({t_end:g})", doc.value_location("dt"),
                         "S013", "choose dt much shorter than the run")
        elif t_end is not None and dt is not None and t_end / dt + 1 > MAX_SAMPLES:
            self.problem(f"t_end / dt gives {t_end / dt + 1:.3g} samples, more than the limit of "
                         f"{MAX_SAMPLES:.0e}", doc.value_location("t_end"), "S013",
                         "shorten t_end or lengthen dt (a long campaign is many scenarios)")
        states = doc.get("states", "coenergy")
        if states not in ("coenergy", "energy"):
            self.problem(f"states must be 'coenergy' or 'energy', not {short_repr(states)}",
                         doc.value_location("states"), "S013")
            states = "coenergy"
        name = doc.get("name")
        if name is not None and not isinstance(name, str):
            self.problem(f"name must be text, got {_kind(name)}", doc.value_location("name"), "S012")
            name = None
        desc = doc.get("description")
        if desc is not None and not isinstance(desc, str):
            self.problem("description must be text", doc.value_location("description"), "S012")
            desc = None
        mode0 = x0 = None
        parameters: dict[str, float] = {}
        inputs: dict[str, Any] = {}
        noise: dict[str, float] = {}
        faults: list[Fault] = []
        if model is not None:
            if doc.get("mode0") is not None:
                mode0 = self.name(doc, "mode0", list(model.modes), "mode")
            x0 = self.x0(doc, model, states)
            parameters = self.parameters(doc, model)
            inputs = self.inputs(doc, model)
            noise = self.noise(doc, model)
            faults = self.faults(doc, model, t_end)
        seed = doc.get("seed")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
            self.problem(f"seed must be a non-negative integer, got {short_repr(seed)}",
                         doc.value_location("seed"), "S012")
            seed = None
        diag = doc.get("diagnosis")
        if diag is not None and not isinstance(diag, YamlMap):
            self.problem(f"diagnosis must be a mapping, got {_kind(diag)}",
                         doc.value_location("diagnosis"), "S012")
            diag = None
        if self.problems:
            raise ScenarioError(sorted(self.problems, key=lambda p: (
                p.location.file != self.file, p.location.line or 0, p.location.column or 0)))
        stem = Path(self.file).stem if self.file else "scenario"
        # no problems: every required part was read
        assert model is not None and model_path is not None and t_end is not None and dt is not None
        return Scenario(model=model, model_path=model_path, t_end=t_end, dt=dt,
                        name=name or stem, description=desc, mode0=mode0, x0=x0, states=states,
                        parameters=parameters, inputs=inputs, noise=noise, seed=seed,
                        faults=faults, diagnosis=diag,
                        diagnosis_location=doc.key_location("diagnosis") if diag is not None else None,
                        source=self.file, locations=dict(doc.value_locations))

    def model(self, doc: YamlMap, top: Location) -> tuple[BondGraph | None, Path | None]:
        from .loader import load

        if "model" not in doc:
            self.problem("missing 'model'", top, "S010",
                         "add 'model: <path of the model file, relative to this file>'")
            return None, None
        ref, loc = doc["model"], doc.value_location("model")
        if not isinstance(ref, str) or not ref.strip():
            self.problem(f"model must be a file path, got {_kind(ref)}", loc, "S012")
            return None, None
        path = (self.base / ref) if not Path(ref).is_absolute() else Path(ref)
        if not path.is_file():
            self.problem(f"model file {ref!r} not found (looked for {path})", loc, "S001",
                         "the path is relative to the scenario file")
            return None, None
        try:
            return load(path), path
        except ModelError as exc:
            self.problem(f"the model file {ref!r} has {len(exc.problems)} problem(s)", loc, "S030",
                         f"run 'hybond check {path}'")
            self.problems.extend(exc.problems)
            return None, None

    def x0(self, doc: YamlMap, model: BondGraph, states: str) -> dict[str, float] | None:
        raw = doc.get("x0")
        if raw is None:
            return None
        if not isinstance(raw, YamlMap):
            self.problem(f"x0 must map state names to numbers, got {_kind(raw)}",
                         doc.value_location("x0"), "S012", "e.g. x0: {e_tank: 1.0}")
            return None
        prefix = {"I": "f_", "C": "e_"} if states == "coenergy" else {"I": "p_", "C": "q_"}
        names = [prefix[e.type] + e.name for e in model.storage_elements]
        out = {}
        known = set(names)
        for key in raw:
            if key not in known:
                hint = _suggest(key, names) or f"{states} states are: {_listing(names)}"
                self.problem(f"unknown state {key!r} in x0", raw.key_location(key), "S020", hint)
                continue
            v = self.number(raw, key, "x0")
            if v is not None:
                out[key] = v
        return out

    def parameters(self, doc: YamlMap, model: BondGraph) -> dict[str, float]:
        raw = doc.get("parameters")
        if raw is None:
            return {}
        if not isinstance(raw, YamlMap):
            self.problem(f"parameters must map names to numbers, got {_kind(raw)}",
                         doc.value_location("parameters"), "S012")
            return {}
        out = {}
        for key in raw:
            if key not in model.parameters:
                self.problem(f"unknown parameter {key!r}", raw.key_location(key), "S020",
                             _suggest(key, model.parameters) or
                             f"parameters are: {_listing(model.parameters)}")
                continue
            v = self.number(raw, key, "parameters")
            if v is not None:
                out[key] = v
        return out

    def inputs(self, doc: YamlMap, model: BondGraph) -> dict[str, Any]:
        raw = doc.get("inputs")
        if raw is None:
            return {}
        if not isinstance(raw, YamlMap):
            self.problem(f"inputs must map input names to values, got {_kind(raw)}",
                         doc.value_location("inputs"), "S012")
            return {}
        out: dict[str, Any] = {}
        for key in raw:
            if key not in model.inputs:
                self.problem(f"unknown input {key!r}", raw.key_location(key), "S020",
                             _suggest(key, model.inputs) or
                             f"inputs are: {_listing(model.inputs) or '(none)'}")
                continue
            v, loc = raw[key], raw.value_location(key)
            if isinstance(v, YamlMap):
                self.keys(v, ("steps",), f"input {key!r}")
                fn = self.steps(v, key) if "steps" in v else None
                if "steps" not in v:
                    self.problem(f"input {key!r} needs 'steps'", loc, "S010",
                                 "steps: [[0, 48], [5, 24]] holds 48 from t = 0, 24 from t = 5")
                if fn is not None:
                    out[key] = fn
                continue
            num = self.number(raw, key, "inputs")
            if num is not None:
                out[key] = num
        return out

    def steps(self, m: YamlMap, name: str):
        seq, loc = m["steps"], m.value_location("steps")
        hint = "steps: [[0, 48], [5, 24]] holds 48 from t = 0, 24 from t = 5"
        if not isinstance(seq, YamlSeq) or not seq:
            self.problem(f"steps of input {name!r} must be a list of [time, value] pairs",
                         loc, "S012", hint)
            return None
        times: list[float] = []
        values: list[float] = []
        for i, item in enumerate(seq):
            iloc = seq.item_location(i)
            ok = (isinstance(item, list) and len(item) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in item))
            if not ok:
                self.problem(f"step {i + 1} of input {name!r} must be [time, value] numbers",
                             iloc, "S012", hint)
                return None
            if times and item[0] <= times[-1]:
                self.problem(f"step times of input {name!r} must increase", iloc, "S013", hint)
                return None
            times.append(float(item[0]))
            values.append(float(item[1]))
        if times[0] != 0.0:
            self.problem(f"steps of input {name!r} must start at time 0", seq.item_location(0),
                         "S013", hint)
            return None
        t_arr, v_arr = np.array(times), np.array(values)

        def held(t):
            idx = np.searchsorted(t_arr, np.asarray(t, dtype=float), side="right") - 1
            return v_arr[np.clip(idx, 0, len(v_arr) - 1)]
        held.steps = list(zip(times, values))  # type: ignore[attr-defined]
        return held

    def noise(self, doc: YamlMap, model: BondGraph) -> dict[str, float]:
        raw = doc.get("noise")
        if raw is None:
            return {}
        if not isinstance(raw, YamlMap):
            self.problem(f"noise must map output names to standard deviations, got {_kind(raw)}",
                         doc.value_location("noise"), "S012", "e.g. noise: {i: 0.01, l: 0.001}")
            return {}
        out = {}
        for key in raw:
            if key not in model.outputs:
                self.problem(f"unknown output {key!r} in noise", raw.key_location(key), "S020",
                             _suggest(key, model.outputs) or f"outputs are: {_listing(model.outputs)}")
                continue
            v = self.number(raw, key, "noise", nonneg=True)
            if v is not None:
                out[key] = v
        return out

    def faults(self, doc: YamlMap, model: BondGraph, t_end: float | None) -> list[Fault]:
        raw = doc.get("faults")
        if raw is None:
            return []
        if not isinstance(raw, YamlSeq):
            self.problem(f"faults must be a list, got {_kind(raw)}", doc.value_location("faults"),
                         "S012", "write one '- {kind: bias, output: i, start: 4, offset: 0.5}' per fault")
            return []
        if len(raw) > MAX_FAULTS:
            self.problem(f"{len(raw)} faults: at most {MAX_FAULTS} in one scenario",
                         raw.item_location(MAX_FAULTS), "S013",
                         "split the campaign into several scenarios")
            return []
        out = []
        for i, item in enumerate(raw):
            f = self.fault(item, raw.item_location(i), model, t_end)
            if f is not None:
                out.append(f)
        return out

    def fault(self, m: Any, loc: Location, model: BondGraph, t_end: float | None) -> Fault | None:
        if not isinstance(m, YamlMap):
            self.problem(f"a fault is a mapping, got {_kind(m)}", loc, "S012",
                         "e.g. {kind: bias, output: i, start: 4, offset: 0.5}")
            return None
        targets = [k for k in _TARGETS if k in m]
        if len(targets) != 1:
            self.problem("a fault names exactly one of 'output' (sensor), 'input' (actuator) "
                         "or 'switch' (discrete)", loc, "S010" if not targets else "S013")
            return None
        target_key = targets[0]
        kind = m.get("kind")
        kinds = {"output": _SENSOR_KEYS, "input": _ACTUATOR_KEYS, "switch": {"stuck": ("state",)}}[target_key]
        if kind is None:
            self.problem("a fault needs 'kind'", loc, "S010", f"{target_key} faults: {_listing(kinds)}")
            return None
        if not isinstance(kind, str) or kind not in kinds:
            self.problem(f"{short_repr(kind)} is not a kind of {target_key} fault", m.value_location("kind"),
                         "S013", _suggest(kind, kinds) or f"{target_key} faults: {_listing(kinds)}")
            return None
        own = kinds[kind]
        self.keys(m, _COMMON_FAULT_KEYS + (target_key,) + own, f"a {kind} fault on an {target_key}")
        choices = {"output": model.outputs, "input": model.inputs, "switch": model.switches}[target_key]
        target = self.name(m, target_key, choices, {"output": "output", "input": "input",
                                                    "switch": "switched junction"}[target_key])
        start = self.number(m, "start", "a fault", nonneg=True, required=True)
        end = self.number(m, "end", "a fault", nonneg=True)
        if start is not None and end is not None and end <= start:
            self.problem(f"end ({end:g}) must be after start ({start:g})", m.value_location("end"),
                         "S013")
            return None
        if start is not None and t_end is not None and start >= t_end:
            self.problem(f"the fault starts at {start:g} s, at or after the end of the run "
                         f"({t_end:g} s)", m.value_location("start"), "S013",
                         "start it earlier or lengthen t_end")
        params: dict[str, Any] = {}
        for key in own:
            if key in ("fill", "state"):
                continue
            v = self.number(m, key, f"a {kind} fault", required=key in _REQUIRED)
            if key in _REQUIRED and v is None:
                return None
            if v is not None:
                params[key] = v
        if "fill" in own and "fill" in m:
            fill = m["fill"]
            if fill not in ("nan", "zero"):
                self.problem(f"fill must be 'nan' or 'zero', not {short_repr(fill)}",
                             m.value_location("fill"), "S013")
                return None
            params["fill"] = fill
        if target_key == "switch":
            state = m.get("state")
            if state not in ("on", "off"):
                self.problem(f"a stuck switch is 'on' or 'off', not {short_repr(state)}",
                             m.value_location("state") if "state" in m else loc, "S013" if "state" in m else "S010",
                             "state: off  # the valve does not open")
                return None
            params["state"] = state
        if target is None or start is None:
            return None
        kinds_of: dict[str, dict[str, Any]] = {"output": SENSOR_KINDS, "input": ACTUATOR_KINDS,
                                               "switch": {"stuck": SwitchStuck}}
        cls = kinds_of[target_key][kind]
        return cls(target, start=start, end=end, location=loc, **params)
