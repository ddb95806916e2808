"""Causality lint of model files: every mode, merged, filtered, formatted.

Conventions
-----------
* A finding that holds in every mode of a model is reported once with
  ``mode=None``; one that holds only in some modes is reported once per mode
  that shows it.
* Codes: ``C1xx`` errors, ``C2xx`` warnings (``bondgraph.scap.CODES``; see
  ``docs/lint-codes.md``), ``C203`` (physically suspicious values) from
  :mod:`bondgraph.plausibility`; a file that cannot be loaded yields its loader
  problems (``M...`` codes) as errors.
* Text format: ``file:line:col: CODE severity: message [mode M]``, 1-based
  positions, then one summary line. JSON: a list of objects with the keys
  ``file, line, column, code, severity, message, mode, elements`` (plus
  ``bonds`` and ``hint``). SARIF: version 2.1.0, one run, one rule per code.
"""
from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Sequence
from typing import Any
from urllib.parse import quote

from .causality_result import Diagnostic
from .errors import Location, Problem
from .limits import safe_text
from .model import BondGraph
from .plausibility import suspicious_values
from .scap import CODES, assign_causality

__all__ = ["lint_model", "problem_diagnostic", "filter_diagnostics", "format_text",
           "to_json", "to_sarif", "summary", "DOCS", "MODEL_DOCS", "doc_path", "doc_url"]

#: Where each code is documented (``#c101`` anchors), relative to the repository.
DOCS = "docs/lint-codes.md"
#: Where the model-file codes (M...) are documented (``#m001`` anchors).
MODEL_DOCS = "docs/model-format.md"
#: Environment variable naming the documentation base of SARIF links
#: (``https://github.com/<owner>/hybond/blob/v0.1.0``, a mirror, an intranet copy).
DOCS_URL_VARIABLE = "HYBOND_DOCS_URL"


def doc_path(code: str) -> str:
    """Repository-relative documentation of ``code`` with its anchor: ``docs/lint-codes.md#c201``."""
    return f"{MODEL_DOCS if code.upper().startswith('M') else DOCS}#{code.lower()}"


def home_url() -> str | None:
    """The project's home page as the installed distribution declares it
    (``[project.urls]`` ``Repository``/``Homepage``/``Source``), else None."""
    try:
        from importlib.metadata import PackageNotFoundError, metadata
        urls = metadata("hybond").get_all("Project-URL") or []
    except (ImportError, PackageNotFoundError):  # pragma: no cover - not installed
        return None
    found = {}
    for entry in urls:
        label, _, url = entry.partition(",")
        found[label.strip().lower()] = url.strip()
    for key in ("repository", "source", "homepage"):
        if found.get(key, "").startswith(("https://", "http://")):
            return found[key].rstrip("/")
    return None


def docs_base(version: str) -> str | None:
    """Base URL the documentation paths are appended to, or None when unknown.

    ``$HYBOND_DOCS_URL`` when set; else ``<home>/blob/v<version>`` for a home
    on GitHub declared in the package metadata. No base is guessed: without
    one, SARIF carries the repository-relative documentation path in the
    rule's help text and no ``helpUri`` (which SARIF requires absolute).
    """
    import os

    base = os.environ.get(DOCS_URL_VARIABLE, "").strip()
    if base:
        return base.rstrip("/")
    home = home_url()
    if home and home.startswith("https://github.com/"):
        return f"{home}/blob/v{version}"
    return None


def doc_url(code: str, version: str) -> str | None:
    """Absolute documentation URL of ``code`` for the released ``version`` (None: no base)."""
    base = docs_base(version)
    return f"{base}/{doc_path(code)}" if base else None


def _artifact_uri(file: str | None) -> tuple[str, bool]:
    """(URI, relative to the working directory?): code-scanning UIs match
    repository-relative paths; an absolute path under the working directory
    is made relative, one outside it stays an absolute ``file://`` URI."""
    import os
    from pathlib import Path

    if not file or file == "<stdin>":
        return quote((file or "<string>").replace("\\", "/"), safe="/:"), False
    path = Path(file)
    if path.is_absolute():
        try:
            rel = path.relative_to(Path.cwd())
        except ValueError:
            return path.as_uri(), False
        return quote(rel.as_posix(), safe="/"), True
    return quote(os.path.normpath(file).replace("\\", "/"), safe="/"), True


def lint_model(model: BondGraph) -> list[Diagnostic]:
    """Causality diagnostics of every mode of ``model``, merged across modes.

    Returns
    -------
    list of Diagnostic
        Sorted by file position, then code, then mode order. ``mode`` is None
        for a finding shown by every mode, else the mode's name. Locations
        without a file get ``model.source``.
    """
    modes = list(model.modes)
    seen: dict[tuple, list[str]] = {}
    first: dict[tuple, Diagnostic] = {}
    for mode in modes:
        for d in assign_causality(model, mode).diagnostics:
            key = (d.code, d.severity, d.message, d.elements, d.bonds, d.hint)
            shown = seen.setdefault(key, [])
            if mode not in shown:
                shown.append(mode)
            first.setdefault(key, d)
    out: list[Diagnostic] = []
    for key, shown in seen.items():
        d = first[key]
        if d.location.file is None and model.source is not None:
            d = dataclasses.replace(d, location=dataclasses.replace(d.location, file=model.source))
        if len(shown) == len(modes):
            out.append(dataclasses.replace(d, mode=None))
        else:
            out.extend(dataclasses.replace(d, mode=m) for m in shown)
    for d in suspicious_values(model):  # mode-independent warnings (C203)
        if d.location.file is None and model.source is not None:
            d = dataclasses.replace(d, location=dataclasses.replace(d.location, file=model.source))
        out.append(d)
    order = {m: i for i, m in enumerate(modes)}
    out.sort(key=lambda d: (d.location.line or 0, d.location.column or 0, d.code,
                            -1 if d.mode is None else order[d.mode]))
    return out


def problem_diagnostic(p: Problem, file: str | None = None) -> Diagnostic:
    """A loader problem (invalid file) as an error diagnostic."""
    loc = p.location if p.location.file or file is None else dataclasses.replace(p.location, file=file)
    return Diagnostic(p.code or "M000", "error", p.message, location=loc, hint=p.hint)


def _matches(code: str, prefixes: Sequence[str]) -> bool:
    return any(code.upper().startswith(p.upper()) for p in prefixes)


def filter_diagnostics(diagnostics: Iterable[Diagnostic], select: Sequence[str] = (),
                       ignore: Sequence[str] = (), strict: bool = False) -> list[Diagnostic]:
    """Keep codes matching a ``select`` prefix (all when empty), drop ``ignore`` prefixes.

    ``strict`` turns warnings into errors. Prefixes match like ruff's:
    ``C2`` selects ``C201`` and ``C202``.
    """
    out = []
    for d in diagnostics:
        if select and not _matches(d.code, select):
            continue
        if ignore and _matches(d.code, ignore):
            continue
        if strict and d.severity == "warning":
            d = dataclasses.replace(d, severity="error")
        out.append(d)
    return out


def _where(loc: Location) -> str:
    line = loc.line if loc.line is not None else 1
    col = loc.column if loc.column is not None else 1
    return f"{loc.file or '<string>'}:{line}:{col}"


def format_text(d: Diagnostic) -> str:
    """``file:line:col: CODE severity: message [mode M]``."""
    text = f"{_where(d.location)}: {d.code} {d.severity}: {d.message}"
    # one finding, one line: a file name holding a newline cannot forge another
    return safe_text(text + (f" [mode {d.mode}]" if d.mode is not None else ""))


def summary(diagnostics: Sequence[Diagnostic], n_files: int) -> str:
    """One line: how many files, errors, warnings and infos."""
    counts = {s: sum(d.severity == s for d in diagnostics) for s in ("error", "warning", "info")}
    files = f"{n_files} file{'s' if n_files != 1 else ''} checked"
    if not diagnostics:
        return f"{files}: no problems"
    parts = [f"{n} {s}{'s' if n != 1 else ''}" for s, n in counts.items() if n]
    return f"{files}: " + ", ".join(parts)


def to_json(diagnostics: Iterable[Diagnostic]) -> list[dict[str, Any]]:
    """JSON-ready list (keys file, line, column, code, severity, message, mode,
    elements, bonds, hint)."""
    return [{"file": d.location.file, "line": d.location.line, "column": d.location.column,
             "code": d.code, "severity": d.severity, "message": d.message, "mode": d.mode,
             "elements": list(d.elements), "bonds": list(d.bonds), "hint": d.hint}
            for d in diagnostics]


_LEVEL = {"error": "error", "warning": "warning", "info": "note"}


def _pascal(title: str) -> str:
    """SARIF rule names are identifiers: ``effort conflict at a 0-junction`` ->
    ``EffortConflictAtA0Junction``."""
    words = re.findall(r"[A-Za-z0-9]+", title.split("(")[0])
    return "".join(w[:1].upper() + w[1:] for w in words)


def _rule_titles() -> dict[str, tuple[str, str]]:
    from .validation import CODES as MODEL_CODES

    titles = {c: ("error", t) for c, t in MODEL_CODES.items()}
    titles.update(CODES)
    return titles


def to_sarif(diagnostics: Sequence[Diagnostic], version: str | None = None) -> dict[str, Any]:
    """A SARIF 2.1.0 log with one run: a rule per code used, a result per diagnostic.

    Notes
    -----
    The mode and the elements go into each result's ``properties``; the hint
    into the message (code-scanning UIs show only the message). Positions are
    1-based as SARIF requires; a finding without a line has no ``region``.
    """
    if version is None:
        from . import __version__ as version
    assert version is not None
    titles = _rule_titles()
    used = sorted({d.code for d in diagnostics})
    rules = []
    for code in used:
        level, title = titles.get(code, ("error", code))
        rule: dict[str, Any] = {"id": code, "name": _pascal(title),
                                "shortDescription": {"text": title},
                                "help": {"text": f"{title}; see {doc_path(code)}"},
                                "defaultConfiguration": {"level": _LEVEL[level]}}
        url = doc_url(code, version)
        if url:
            rule["helpUri"] = url
        rules.append(rule)
    index = {c: i for i, c in enumerate(used)}
    results = []
    for d in diagnostics:
        text = d.message + (f" [mode {d.mode}]" if d.mode else "")
        if d.hint:
            text += f". Fix: {d.hint}"
        uri, relative = _artifact_uri(d.location.file)
        artifact: dict[str, Any] = {"uri": uri}
        if relative:
            artifact["uriBaseId"] = "%SRCROOT%"
        phys: dict[str, Any] = {"artifactLocation": artifact}
        if d.location.line is not None:
            region = {"startLine": d.location.line}
            if d.location.column is not None:
                region["startColumn"] = d.location.column
            phys["region"] = region
        results.append({"ruleId": d.code, "ruleIndex": index[d.code],
                        "level": _LEVEL[d.severity], "message": {"text": text},
                        "locations": [{"physicalLocation": phys}],
                        "properties": {"mode": d.mode, "elements": list(d.elements),
                                       "bonds": list(d.bonds)}})
    driver: dict[str, Any] = {"name": "hybond", "version": version, "rules": rules}
    home = home_url()
    if home:
        driver["informationUri"] = home
    elif docs_base(version):
        driver["informationUri"] = f"{docs_base(version)}/README.md"
    return {"$schema": "https://json.schemastore.org/sarif-2.1.0.json", "version": "2.1.0",
            "runs": [{"tool": {"driver": driver}, "results": results}]}
