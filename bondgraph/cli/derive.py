"""``hybond derive FILE``: the state space of every mode (or one), symbolic or numeric.

Text and LaTeX print the matrices (symbolic unless ``--numeric``); JSON always
carries the names and the numeric matrices (parameters from the file), plus
the symbolic entries as strings. Exit status 0, or 2 when the file is invalid
or a mode cannot be derived (the message says why and where).
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np
import sympy

from ..statespace import StateSpaceModel, aux_lines
from ..limits import safe_text
from ._common import EXIT_INVALID, EXIT_OK, add_format_option, dump_json, load_model

__all__ = ["register", "run", "to_json"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "derive", help="derive the state space of each mode",
        description="Derive x' = A x + B u, y = C x + D u for every mode of a model file "
                    "(or the one given by --mode).")
    p.add_argument("file", metavar="FILE", help="model file ('-' reads stdin)")
    p.add_argument("--mode", help="derive this mode only (default: every mode)")
    p.add_argument("--states", choices=("energy", "coenergy"), default="energy",
                   help="energy states p, q (default: the bond-graph convention) or "
                        "co-energy states f, e (what simulate, scenarios and diagnose use)")
    p.add_argument("--numeric", action="store_true",
                   help="print numeric matrices (parameter values from the file)")
    p.add_argument("--expand-parameters", action="store_true",
                   help="replace derived parameters by their definitions")
    p.add_argument("--descriptor", action="store_true",
                   help="keep the descriptor form E x' = A x + B u (derivative causality)")
    add_format_option(p, ("text", "latex", "json"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..derive import derive_state_space

    model = load_model(args.file)
    if model is None:
        return EXIT_INVALID
    if args.mode is not None and args.mode not in model.modes:
        print(f"{args.file}: unknown mode {args.mode!r} (hint: the modes are "
              f"{', '.join(model.modes)})", file=sys.stderr)
        return EXIT_INVALID
    modes = [args.mode] if args.mode else list(model.modes)
    results = [derive_state_space(model, m, states=args.states,
                                  expand_parameters=args.expand_parameters,
                                  descriptor=args.descriptor) for m in modes]
    try:
        if args.format == "json":
            text = None
            data = {"model": model.name, "file": args.file,
                    "modes": [to_json(ss) for ss in results]}
        elif args.format == "latex":
            text = "\n\n".join(_latex(ss, args.numeric) for ss in results)
        else:
            text = "\n\n".join(_text(ss, args.numeric) for ss in results)
    except ValueError as exc:   # numeric evaluation: a zero divisor, say
        print(f"{args.file}: cannot evaluate the matrices numerically: {exc} (hint: give the "
              f"parameter a non-zero value, or drop --numeric)", file=sys.stderr)
        return EXIT_INVALID
    for ss in results:  # a dropped state is news: say so where a pipe does not hide it
        if ss.derivative_elements:
            print(safe_text(f"{args.file}: note: mode {ss.mode}: {', '.join(ss.derivative_elements)} "
                            "in derivative causality, not a state (its value follows the "
                            "others; see 'hybond lint', C201)"), file=sys.stderr)
    if text is None:
        dump_json(_tidy(data))
    else:
        print(text)
    return EXIT_OK


def _tidy(value: Any) -> Any:
    """Floats rounded to 15 significant digits: ``4.5200000000000005`` is
    float noise of the evaluation, not information (a double holds 15-17)."""
    if isinstance(value, float):
        return float(f"{value:.15g}")
    if isinstance(value, dict):
        return {k: _tidy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_tidy(v) for v in value]
    return value


def to_json(ss: StateSpaceModel) -> dict[str, Any]:
    """Names, numeric matrices (file values) and symbolic entries of one mode."""
    mats = _numeric_matrices(ss)
    A, B, C, D = (mats[k] for k in "ABCD")
    out: dict[str, Any] = {
        "mode": ss.mode, "state_kind": ss.state_kind, "states": ss.states,
        "state_elements": ss.state_elements, "derivative_elements": ss.derivative_elements,
        "inputs": ss.inputs, "outputs": ss.outputs, "input_values": ss.input_values,
        "A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
        "symbolic": {name: _strings(getattr(ss, name)) for name in ("A", "B", "C", "D")},
    }
    if ss.E is not None:
        out["E"] = mats["E"].tolist()
        out["symbolic"]["E"] = _strings(ss.E)
    if ss.aux:   # large loops in shared form: the auxiliaries the entries read, in order
        out["symbolic"]["aux"] = [[str(w), str(body)] for w, body in ss.aux]
    return out


def _numeric_matrices(ss: StateSpaceModel) -> dict[str, np.ndarray]:
    """Numeric matrices as derived: with E (descriptor form) when it is set."""
    if ss.E is not None:
        return dict(zip("EABCD", ss.descriptor_numpy()))
    return dict(zip("ABCD", ss.to_numpy()))


def _strings(M: sympy.Matrix) -> list[list[str]]:
    return [[str(M[i, j]) for j in range(M.shape[1])] for i in range(M.shape[0])]


#: Matrices with more entries than this are printed as their nonzero entries.
DENSE_ENTRIES = 400
#: At most this many entries are printed per matrix (the rest are counted).
MAX_ENTRIES = 2000
#: An entry whose expression tree has more nodes than this is summarised.
MAX_NODES = 5000


def _entry(expr: Any) -> str:
    """``str(expr)``, or a summary when its tree is too big to print usefully.

    The nodes are counted with an early stop, so a huge (shared) expression
    costs ``MAX_NODES`` steps, not a walk of its whole tree.
    """
    for k, _ in enumerate(sympy.preorder_traversal(expr)):
        if k >= MAX_NODES:
            return (f"<expression of more than {MAX_NODES} nodes: see --numeric, or "
                    f"bondgraph.derive_state_space in Python>")
    return str(expr)


def _sparse_lines(name: str, M: sympy.Matrix, rows: list[str], cols: list[str]) -> list[str]:
    """Nonzero entries of a large matrix, one a line, at most ``MAX_ENTRIES``."""
    entries = sorted(M.todok().items())
    out = [f"  {name} ({M.shape[0]}x{M.shape[1]}, {len(entries)} nonzero entries):"]
    for (i, j), v in entries[:MAX_ENTRIES]:
        out.append(f"    {name}[{rows[i]}, {cols[j]}] = {_entry(v)}")
    if len(entries) > MAX_ENTRIES:
        out.append(f"    ... {len(entries) - MAX_ENTRIES} more nonzero entries of {name} "
                   f"(--format json writes every entry)")
    return out


def _symbolic_text(ss: StateSpaceModel) -> str:
    """``str(ss)`` for small models; for large ones the nonzero entries, bounded.

    Printing a 4000 x 4000 matrix entry by entry took minutes (and gigabytes)
    where deriving it takes a second: large matrices are listed sparsely.
    """
    names = ["E", "A", "B", "C", "D"] if ss.E is not None else ["A", "B", "C", "D"]
    mats = {n: getattr(ss, n) for n in names}
    if all(M.shape[0] * M.shape[1] <= DENSE_ENTRIES for M in mats.values()):
        return str(ss)
    x, u, y = list(ss.states), list(ss.inputs), list(ss.outputs)
    axes = {"E": (x, x), "A": (x, x), "B": (x, u), "C": (y, x), "D": (y, u)}
    shown = MAX_ENTRIES // 20

    def listing(v: list[str]) -> str:
        return ", ".join(v[:shown]) + (f", ... ({len(v)} in all)" if len(v) > shown else "")

    out = [f"state space of {ss.model_name or 'model'}, mode {ss.mode} ({ss.state_kind} states)",
           f"  x = [{listing(x)}]", f"  u = [{listing(u)}]", f"  y = [{listing(y)}]"]
    if ss.E is not None:
        out.append("  descriptor form: E x' = A x + B u")
    for n, M in mats.items():
        out += _sparse_lines(n, M, *axes[n])
    out += aux_lines(ss.aux, MAX_ENTRIES)
    return "\n".join(out)


def _text(ss: StateSpaceModel, numeric: bool) -> str:
    if not numeric:
        return _symbolic_text(ss)
    mats = _numeric_matrices(ss)
    out = [f"state space of {ss.model_name or 'model'}, mode {ss.mode} "
           f"({ss.state_kind} states, numeric)",
           f"  x = [{', '.join(ss.states)}]", f"  u = [{', '.join(ss.inputs)}]",
           f"  y = [{', '.join(ss.outputs)}]"]
    with np.printoptions(precision=6, suppress=False, linewidth=120):
        for name, M in mats.items():
            out.append(f"  {name} ({M.shape[0]}x{M.shape[1]}):")
            out += ["    " + line for line in np.array2string(M).splitlines()] if M.size else []
    return "\n".join(out)


def _latex(ss: StateSpaceModel, numeric: bool) -> str:
    head = f"% {ss.model_name}, mode {ss.mode} ({ss.state_kind} states)"
    names = ["E", "A", "B", "C", "D"] if ss.E is not None else ["A", "B", "C", "D"]
    if not numeric and any(getattr(ss, n).shape[0] * getattr(ss, n).shape[1] > DENSE_ENTRIES
                           for n in names):
        # a large model: its nonzero entries, bounded as in the text output
        lines = [head, "\\begin{align*}"]
        for n in names:
            entries = sorted(getattr(ss, n).todok().items())
            for (i, j), v in entries[:MAX_ENTRIES]:
                body = _entry(v)
                tex = sympy.latex(v) if not body.startswith("<") else r"\text{(large)}"
                lines.append(f"{n}_{{{i + 1},{j + 1}}} &= {tex} \\\\")
            if len(entries) > MAX_ENTRIES:
                lines.append(f"% ... {len(entries) - MAX_ENTRIES} more nonzero entries of {n}")
        for w, body in ss.aux[:MAX_ENTRIES]:
            lines.append(f"{sympy.latex(w)} &= {sympy.latex(body)} \\\\")
        if len(ss.aux) > MAX_ENTRIES:
            lines.append(f"% ... {len(ss.aux) - MAX_ENTRIES} more auxiliaries")
        lines.append("\\end{align*}")
        return "\n".join(lines)
    if not numeric:
        return head + "\n" + ss.latex()
    mats = _numeric_matrices(ss)
    lines = [head]
    for name, M in mats.items():
        lines.append(f"{name} = " + sympy.latex(sympy.Matrix(M.tolist()).evalf(6)))
    return "\n".join(lines)
