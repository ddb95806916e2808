"""Small helpers shared by the ``hybond`` sub-commands.

Every command that reads model files should load them through
:func:`load_model` so that an invalid file prints located problems
(``file:line:col: CODE message (hint: ...)``) and the command exits with
status 2 instead of showing a traceback.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable
from typing import IO, TYPE_CHECKING, Any

from ..errors import ModelError, Problem
from ..limits import MAX_SHOWN_PROBLEMS
if TYPE_CHECKING:  # the model module imports sympy: not on the start-up path of the CLI
    from ..model import BondGraph

__all__ = ["FORMATS", "EXIT_OK", "EXIT_FINDINGS", "EXIT_INVALID", "add_format_option",
           "problem_to_dict", "print_problems", "read_model", "load_model", "dump_json",
           "output_clashes"]

#: The ``--format`` choices every command offers at least.
FORMATS = ("text", "json")
EXIT_OK, EXIT_FINDINGS, EXIT_INVALID = 0, 1, 2


def add_format_option(parser: argparse.ArgumentParser, choices: Iterable[str] = FORMATS,
                      default: str = "text") -> None:
    """Add ``--format {text,json,...}`` to ``parser``."""
    choices = tuple(choices)
    parser.add_argument("--format", choices=choices, default=default,
                        help=f"output format (default: {default})")


def problem_to_dict(p: Problem) -> dict[str, Any]:
    """A problem as JSON-ready data (keys file, line, column, code, message, hint)."""
    return {"file": p.location.file, "line": p.location.line, "column": p.location.column,
            "code": p.code, "message": p.message, "hint": p.hint}


def print_problems(problems: Iterable[Problem], stream: IO[str] | None = None,
                   most: int = MAX_SHOWN_PROBLEMS) -> None:
    """One ``file:line:col: CODE message (hint: ...)`` line per problem.

    At most ``most`` lines, then one line counting the others (a file with
    100000 mistakes must not print 100000 lines to a terminal).
    """
    stream = stream if stream is not None else sys.stderr
    rest = 0
    for k, p in enumerate(problems):
        if k >= most:
            rest += 1
            continue
        print(str(p), file=stream)
    if rest:
        print(f"... and {rest} more problem{'s' if rest != 1 else ''} "
              "(--format json lists them all where a command offers it)", file=stream)


def read_model(path: str) -> BondGraph:
    """Load ``path`` (``-`` reads standard input); raises :class:`ModelError`."""
    from ..loader import load, loads

    if path == "-":
        return loads(sys.stdin.read(), file="<stdin>")
    return load(path)


def load_model(path: str, stream: IO[str] | None = None) -> BondGraph | None:
    """Load ``path``, or print its problems to ``stream`` (stderr) and return None.

    Callers return :data:`EXIT_INVALID` on None.
    """
    try:
        return read_model(path)
    except ModelError as exc:
        print_problems(exc.problems, stream)
        return None


def dump_json(data: Any, stream: IO[str] | None = None) -> None:
    """Write ``data`` as indented JSON followed by a newline."""
    stream = stream if stream is not None else sys.stdout
    json.dump(data, stream, indent=2, allow_nan=False)
    stream.write("\n")


def output_clashes(outputs: Iterable[str | None], inputs: Iterable[str | None]) -> str | None:
    """A one-line reason when an output path cannot be written or is an input file, else None.

    Commands write only where the user asked, and never over the model or
    scenario they read (a mistyped ``-o`` must not destroy a model file).
    """
    from ..outputs import OutputError, check_output

    inputs = list(inputs)
    for out in outputs:
        if out and out != "-":
            try:
                check_output(out, inputs)
            except OutputError as exc:
                return str(exc)
    return None
