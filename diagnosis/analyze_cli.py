"""``hybond analyze MODEL...``: which faults the model's sensors can detect and isolate.

Per mode and across modes: the residuals each fault class moves (single-output
observers, or ``--scheme gos``), the detectable and isolable faults, the groups
that cannot be told apart, and which added measurement would split each group.
Structural (bond graph) and numeric (derived model) answers are compared.

Diagnostics, linter style (``file:line:col: CODE message``):

* ``F101`` warning: a fault no mode can detect;
* ``F102`` info: a fault one mode cannot detect (another can);
* ``F201`` warning: faults that cannot be told apart in any mode, with the
  measurements that would split them;
* ``F202`` info: the same within one mode;
* ``F301`` warning: the structure and the derived model disagree: a causal
  path whose transfer is zero at these parameter values, or two faults the
  structure would separate that act along one direction in the derived
  equations (a valve stuck closed and its resistance going to infinity).
  The numeric answer is the one reported.

Exit status: 0 (1 with ``--strict`` when a warning is found), 2 unreadable or
invalid model.
"""
from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported lazily at run time (CLI start-up)
    from .signatures import FaultSignatures

__all__ = ["register", "run", "analyze_model"]

_SEV = {"F101": "warning", "F102": "info", "F201": "warning", "F202": "info", "F301": "warning"}


def register(subparsers: argparse._SubParsersAction) -> None:
    from bondgraph.cli._common import add_format_option

    p = subparsers.add_parser(
        "analyze", help="fault signatures: detectable and isolable faults, sensor placement",
        description="Fault signature matrix of every mode (sensor, actuator, component and "
                    "stuck-switch faults), detectability and isolability per mode and across "
                    "modes, groups of faults that cannot be told apart and the added sensors "
                    "that would split them. Structural (bond graph) and checked on the "
                    "derived model.",
        epilog="exit status: 0 no errors, 1 errors (or warnings with --strict), 2 invalid model")
    p.add_argument("files", nargs="+", metavar="MODEL", help="model files ('-' reads stdin)")
    add_format_option(p)
    p.add_argument("--scheme", choices=("dos", "gos"), default="dos",
                   help="residuals: single-output observers (dos, the paper's) or observers "
                        "reading all outputs but one (gos)")
    p.add_argument("--strict", action="store_true", help="exit 1 on warnings too")
    p.set_defaults(func=run)


def analyze_model(model, scheme: str = "dos") -> tuple[FaultSignatures, list[dict]]:
    """``(FaultSignatures, diagnostics)`` of a loaded model."""
    from .signatures import fault_signatures

    fs = fault_signatures(model, scheme=scheme)
    names = fs.fault_names
    file = model.source or "<model>"
    diags: list[dict] = []

    def loc(fault_name):
        kind, target = fault_name.split(":", 1)
        el = model.elements.get(target)
        where = el.location if el is not None else model.location
        return where.line or 1, where.column or 1

    def add(code, message, fault_name=None, hint=None, mode=None):
        line, col = loc(fault_name) if fault_name else (1, 1)
        diags.append({"file": file, "line": line, "column": col, "code": code,
                      "severity": _SEV[code], "message": message, "hint": hint, "mode": mode})

    det_all = fs.detectable()
    for a, n in enumerate(names):
        if not det_all[a]:
            add("F101", f"{n} cannot be detected in any mode", n,
                "add a sensor downstream of it (see the causal paths in hybond draw)")
    for mode, ms in fs.modes.items():
        for a, n in enumerate(names):
            if det_all[a] and not ms.detectable[a]:
                add("F102", f"{n} cannot be detected in mode {mode}", n, mode=mode)
        for msg in ms.mismatches:
            add("F301", f"mode {mode}: {msg}", msg.split(" ", 1)[0],
                "the derived model's answer is used; the structure is only an upper bound", mode)
    across = fs.groups()
    for g in across:
        add("F201", f"cannot tell apart {', '.join(g)} in any mode", g[0], _hint(fs, g))
    for mode in fs.modes:
        for g in fs.groups(mode):
            if g not in across:
                add("F202", f"cannot tell apart {', '.join(g)} in mode {mode}", g[0],
                    _hint(fs, g, mode), mode)
    diags.sort(key=lambda d: (d["line"], d["column"], d["code"]))
    return fs, diags


def _hint(fs, group, mode=None) -> str:
    split = fs.splitting_sensors(group, mode)
    if not split:
        return "no single added effort or flow measurement splits them"
    full = len(group) * (len(group) - 1) // 2
    best = [c.label for c, n in split if n == split[0][1]][:3]
    how = "splits them" if split[0][1] == full else f"splits {split[0][1]} of {full} pairs"
    return f"a sensor on {' or '.join(best)} {how}"


def _table(fs, mode) -> list[str]:
    ms = fs.modes[mode]
    w = max(len(n) for n in fs.fault_names) + 2
    head = " " * (w + 4) + "  ".join(fs.outputs)
    rows = [head]
    for n, row, det in zip(fs.fault_names, ms.residuals, ms.detectable):
        cells = "  ".join(("x" if v else ".").center(len(o)) for v, o in zip(row, fs.outputs))
        rows.append(f"    {n.ljust(w)}{cells}" + ("" if det else "   (undetectable)"))
    return rows


def run(args: argparse.Namespace) -> int:
    from bondgraph.cli._common import EXIT_FINDINGS, EXIT_INVALID, EXIT_OK, dump_json, read_model
    from bondgraph.errors import HybondError, ModelError
    from bondgraph.lint import problem_diagnostic

    results: list[tuple[str, FaultSignatures, list]] = []
    invalid, all_diags = False, []
    for path in args.files:
        try:
            model = read_model(path)
            fs, diags = analyze_model(model, args.scheme)
        except ModelError as exc:
            invalid = True
            for p in exc.problems:
                d = problem_diagnostic(p, path)
                print(str(p), file=sys.stderr) if args.format == "text" else None
                all_diags.append({"file": path, "line": d.location.line, "column": d.location.column,
                                  "code": p.code, "severity": "error", "message": p.message,
                                  "hint": p.hint, "mode": None})
            continue
        except HybondError as exc:
            invalid = True
            print(f"{path}: error: {exc}", file=sys.stderr)
            continue
        results.append((path, fs, diags))
        all_diags += diags
    if args.format == "json":
        dump_json({"files": [{"file": p, **fs.to_dict(),
                              "sensors": {", ".join(g): [c.label for c, _ in fs.splitting_sensors(g)]
                                          for g in fs.groups()},
                              "diagnostics": d} for p, fs, d in results],
                   "diagnostics": all_diags})
    else:
        for path, fs, diags in results:
            _print_text(path, fs, diags)
    if invalid:
        return EXIT_INVALID
    if any(d["severity"] == "error" for d in all_diags):
        return EXIT_FINDINGS
    if args.strict and any(d["severity"] == "warning" for d in all_diags):
        return EXIT_FINDINGS
    return EXIT_OK


def _print_text(path, fs, diags) -> None:
    out = sys.stdout
    print(f"{path}: {len(fs.faults)} fault classes, outputs {', '.join(fs.outputs)}, "
          f"{len(fs.modes)} mode(s), residuals of the {fs.scheme.upper()} scheme", file=out)
    for mode in fs.modes:
        det = fs.detectable(mode)
        print(f"  mode {mode}: residual moved by each fault (x)", file=out)
        for row in _table(fs, mode):
            print(row, file=out)
        print(f"    detectable {int(det.sum())}/{len(det)}; isolable: "
              f"{', '.join(fs.isolable(mode)) or 'none'}", file=out)
        for g in fs.groups(mode):
            print(f"    cannot tell apart: {', '.join(g)}", file=out)
    det = fs.detectable()
    print(f"  across modes: detectable {int(det.sum())}/{len(det)}; isolable: "
          f"{', '.join(fs.isolable()) or 'none'}", file=out)
    for g in fs.groups():
        print(f"    cannot tell apart: {', '.join(g)}", file=out)
    for d in diags:
        hint = f" (hint: {d['hint']})" if d["hint"] else ""
        print(f"{d['file']}:{d['line']}:{d['column']}: {d['code']} {d['severity']}: "
              f"{d['message']}{hint}", file=out)
    n = {s: sum(1 for d in diags if d["severity"] == s) for s in ("error", "warning", "info")}
    print(f"{n['error']} error(s), {n['warning']} warning(s), {n['info']} note(s)", file=out)
