"""``hybond check FILE...``: validate model files and summarise them.

One line per valid file (elements, bonds, modes, storage elements); every
problem of an invalid file as ``file:line:col: CODE message (hint: ...)``.
Exit status 0 when every file is valid, 2 otherwise.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from ..errors import ModelError
from ..limits import safe_text
from ..model import BondGraph
from ._common import (EXIT_INVALID, EXIT_OK, add_format_option, dump_json, problem_to_dict,
                      print_problems, read_model)

__all__ = ["register", "run", "summary"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("check", help="validate model files",
                              description="Validate hybond model files and print a summary "
                                          "of each; exit 2 if any file is invalid.")
    p.add_argument("files", nargs="+", metavar="FILE", help="model files ('-' reads stdin)")
    add_format_option(p)
    p.set_defaults(func=run)


def summary(model: BondGraph) -> dict[str, Any]:
    """Counts and names describing ``model`` (the JSON form of a valid file)."""
    return {"name": model.name, "elements": len(model.elements), "bonds": len(model.bonds),
            "modes": list(model.modes),
            "storage_elements": [e.name for e in model.storage_elements],
            "inputs": model.inputs, "outputs": model.outputs, "parameters": len(model.parameters),
            "switches": model.switches}


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _text(model: BondGraph) -> str:
    return (f"ok: {model.name}: {_plural(len(model.elements), 'element')}, "
            f"{_plural(len(model.bonds), 'bond')}, {_plural(len(model.modes), 'mode')}, "
            f"{_plural(len(model.storage_elements), 'storage element')}")


def run(args: argparse.Namespace) -> int:
    results = []
    status = EXIT_OK
    for path in args.files:
        try:
            model = read_model(path)
        except ModelError as exc:
            status = EXIT_INVALID
            results.append({"file": path, "valid": False,
                            "problems": [problem_to_dict(p) for p in exc.problems]})
            if args.format == "text":
                print_problems(exc.problems, sys.stdout)
                print(safe_text(f"{path}: invalid: {_plural(len(exc.problems), 'problem')}"))
            continue
        results.append({"file": path, "valid": True, **summary(model), "problems": []})
        if args.format == "text":
            print(safe_text(f"{path}: {_text(model)}"))
    if args.format == "json":
        dump_json({"valid": status == EXIT_OK, "files": results})
    return status
