"""Diagnosis settings: observer poles, thresholds and method, from text or a scenario.

A scenario file may hold a ``diagnosis:`` mapping (kept raw, with its
locations, by :mod:`bondgraph.scenario`)::

    diagnosis:
      poles: [-70+1j, -70-1j, -70]      # or strings "-70+1j"
      thresholds: {i: 0.03, omega: 0.1, l: 0.03}   # or one number, or mode -> {output: T}
      method: rewind                     # rewind (hybond's own, the default) or paper
      learn: {factor: 1.5, rule: max}    # when thresholds are absent
      options: {lookback: 2.0e-6}        # the method's tuning (default: derived from the system)
      scheme: dos                        # observer scheme (dos, gos, auto)
      unobservable: error                # or drop

Poles are parsed with Python's ``complex()`` (a number parser, no
evaluation of code). Every error names the file, line and column.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from bondgraph.errors import Location, ModelError, Problem
from bondgraph.limits import short_repr

#: Observer schemes of :class:`~diagnosis.ObserverBank` (``scheme=``).
SCHEMES = ("dos", "gos", "auto")

__all__ = ["Settings", "parse_poles", "parse_thresholds_text", "settings_from_mapping",
           "options_from_mapping", "DIAGNOSIS_KEYS", "SCHEMES"]

DIAGNOSIS_KEYS = ("poles", "thresholds", "method", "learn", "options", "scheme", "unobservable")


@dataclass
class Settings:
    """Resolved diagnosis settings (None: use the defaults)."""

    poles: list | None = None
    thresholds: object = None
    #: a registered method name; "rewind" is hybond's own and the default
    #: ("default" is still accepted and names it)
    method: str = "rewind"
    learn: dict = field(default_factory=lambda: {"factor": 1.5, "rule": "max"})
    options: dict = field(default_factory=dict)
    scheme: str | None = None
    unobservable: str | None = None


def _complex(item, where: Location, what: str) -> complex:
    if isinstance(item, bool):
        raise ModelError(Problem(f"{what}: expected a number, got {short_repr(item)}", where,
                                 code="D001"))
    if isinstance(item, (int, float, complex)):
        return complex(item)
    if isinstance(item, str):
        try:
            return complex(item.replace(" ", "").replace("i", "j"))
        except ValueError:
            pass
    raise ModelError(Problem(f"{what}: {short_repr(item)} is not a number", where,
                             "write poles as numbers or strings such as '-70+1j'", "D001"))


def parse_poles(text: str, where: Location = Location()) -> list[complex]:
    """``"-70+1j,-70-1j,-70"`` -> ``[(-70+1j), (-70-1j), (-70+0j)]``."""
    items = [s for s in text.replace(";", ",").split(",") if s.strip()]
    if not items:
        raise ModelError(Problem("no poles given", where, "e.g. --poles=-70+1j,-70-1j,-70", "D001"))
    return [_complex(s.strip(), where, "pole") for s in items]


def parse_thresholds_text(text: str, where: Location = Location()):
    """``"0.03,0.1,0.03"`` (per output, all modes), ``"0.05"`` (all), or
    ``"closed/i=0.03,open/i=0.04,..."`` / ``"i=0.03,omega=0.1"``."""
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise ModelError(Problem("no thresholds given", where, code="D002"))
    try:
        if all("=" not in s for s in items):
            vals = [float(s) for s in items]
            return vals[0] if len(vals) == 1 else vals
        out: dict = {}
        for s in items:
            key, val = (p.strip() for p in s.split("=", 1))
            if "/" in key:
                mode, o = key.split("/", 1)
                out.setdefault(mode, {})[o] = float(val)
            else:
                out.setdefault("*", {})[key] = float(val)
        return out
    except ValueError:
        raise ModelError(Problem(f"cannot read thresholds {short_repr(text)}", where,
                                 "use 0.03,0.1,0.03 or i=0.03,omega=0.1 or closed/i=0.03", "D002")
                         ) from None


def settings_from_mapping(raw, where: Location | None) -> Settings:
    """Validate a scenario's ``diagnosis:`` mapping (a located YamlMap or a dict)."""
    where = where or Location()
    s = Settings()
    if raw is None:
        return s
    vloc = getattr(raw, "value_location", lambda k: where)
    kloc = getattr(raw, "key_location", lambda k: where)
    problems = [Problem(f"unknown key {short_repr(k)} in diagnosis", kloc(k),
                        f"known keys: {', '.join(DIAGNOSIS_KEYS)}", "D000")
                for k in raw if k not in DIAGNOSIS_KEYS]
    if problems:
        raise ModelError(problems)
    if "poles" in raw:
        p, loc = raw["poles"], vloc("poles")
        if isinstance(p, str):
            s.poles = parse_poles(p, loc)
        elif isinstance(p, list) and p:
            iloc = getattr(p, "item_location", lambda k: loc)
            s.poles = [_complex(x, iloc(k), "pole") for k, x in enumerate(p)]
        else:
            raise ModelError(Problem("poles must be a non-empty list of numbers", loc, code="D001"))
    if "thresholds" in raw:
        th, loc = raw["thresholds"], vloc("thresholds")
        if isinstance(th, str):
            s.thresholds = parse_thresholds_text(th, loc)
        elif isinstance(th, bool) or not isinstance(th, (int, float, list, dict)):
            raise ModelError(Problem("thresholds must be a number, a list per output or a "
                                     "mapping", loc, code="D002"))
        elif _nodes(th, 10_000) > 10_000:  # a table per mode and output is small
            raise ModelError(Problem("thresholds: more than 10000 values", loc,
                                     "give one number per mode and output", "D002"))
        else:
            s.thresholds = _plain(th)
    if "method" in raw:
        from .methods import UnknownMethodError, get_method

        try:
            get_method(raw["method"])
        except UnknownMethodError as exc:
            raise ModelError(Problem(str(exc), vloc("method"), code="D003")) from None
        s.method = raw["method"]
    if "learn" in raw:
        lr, loc = raw["learn"], vloc("learn")
        if not isinstance(lr, dict) or set(lr) - {"factor", "rule"}:
            raise ModelError(Problem("learn must be a mapping with factor and/or rule", loc,
                                     code="D004"))
        factor, rule = lr.get("factor", 1.5), lr.get("rule", "max")
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not factor > 0:
            raise ModelError(Problem(f"learn: factor must be a positive number, got "
                                     f"{short_repr(factor)}", loc, code="D004"))
        if not isinstance(rule, str) or rule not in ("max", "sigma"):
            raise ModelError(Problem(f"learn: rule must be 'max' or 'sigma', got "
                                     f"{short_repr(rule)}", loc, code="D004"))
        s.learn.update(_plain(lr))
    if "options" in raw:
        s.options = options_from_mapping(raw["options"], vloc("options"))
    for key, choices in (("scheme", SCHEMES), ("unobservable", ("error", "drop"))):
        if key in raw:
            if raw[key] not in choices:
                raise ModelError(Problem(f"{key} must be one of {', '.join(choices)}, got "
                                         f"{short_repr(raw[key])}", vloc(key), code="D005"))
            setattr(s, key, raw[key])
    return s


def options_from_mapping(raw, where: Location) -> dict:
    """Validate ``diagnosis: options:`` (name -> number) against :class:`Options`."""
    from .options import OptionError, Options

    if not isinstance(raw, dict):
        raise ModelError(Problem("options must be a mapping of option names to numbers", where,
                                 f"options are {', '.join(Options.names())}", "D006"))
    kloc = getattr(raw, "key_location", lambda k: where)
    vloc = getattr(raw, "value_location", lambda k: where)
    out = {}
    problems = []
    for k, v in raw.items():
        if k not in Options.names():
            problems.append(Problem(f"unknown option {short_repr(k)}", kloc(k),
                                    f"options are {', '.join(Options.names())}", "D006"))
            continue
        try:
            Options(**{k: v})
        except (OptionError, TypeError) as exc:
            problems.append(Problem(str(exc), vloc(k), code="D006"))
            continue
        out[k] = v
    if problems:
        raise ModelError(problems)
    return out


def _nodes(v, most: int) -> int:
    """Values in ``v`` counted as a tree, stopping past ``most``."""
    count, stack = 0, [v]
    while stack and count <= most:
        x = stack.pop()
        count += 1
        if isinstance(x, dict):
            stack.extend(x.values())
        elif isinstance(x, list):
            stack.extend(x)
    return count


def _plain(v, memo: dict | None = None):
    # memo by id: YAML aliases share one value, and an alias bomb's 10**9
    # leaves are 90 distinct lists; copying them as a tree would never end.
    memo = {} if memo is None else memo
    if isinstance(v, (dict, list)):
        if id(v) in memo:
            return memo[id(v)]
        out: dict | list
        if isinstance(v, dict):
            d: dict = {}
            out = memo[id(v)] = d
            d.update((k, _plain(x, memo)) for k, x in v.items())
        else:
            out = []
            memo[id(v)] = out
            out.extend(_plain(x, memo) for x in v)
        return out
    return v
