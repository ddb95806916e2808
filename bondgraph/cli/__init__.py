"""The ``hybond`` command line.

Sub-commands are plugins found through the ``hybond.commands`` entry-point
group, so that ``bondgraph`` never imports ``diagnosis`` while ``hybond
diagnose`` still exists. Each entry point is a ``register(subparsers)``
function that adds its parser and sets ``func(args) -> int`` as default.

Exit status follows linter conventions: 0 success, 1 findings (lint errors,
faults detected where asked), 2 unreadable or invalid input and tool errors
(never 1: a crash must not look like findings), 130 interrupted by SIGINT,
143 terminated by SIGTERM; no traceback in any case.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import traceback

from ..errors import HybondError, ModelError
from ..limits import safe_text
from ._common import print_problems
from .plugins import command_entry_points

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FINDINGS", "EXIT_INVALID",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED"]

EXIT_OK, EXIT_FINDINGS, EXIT_INVALID = 0, 1, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143

_ORDER = ["check", "lint", "schema", "derive", "draw", "simulate", "diagnose", "observer-bg"]

#: One-line help of the bundled commands, for ``hybond --help`` without importing
#: them (each plugin's own ``register`` says the same; tests/test_cli_startup.py
#: checks that they agree).
SUMMARIES = {
    "check": "validate model files",
    "lint": "causality lint of model files (every mode)",
    "schema": "print the JSON Schema of model (or scenario) files",
    "derive": "derive the state space of each mode",
    "draw": "draw a bond graph with causal strokes (SVG, PNG or PDF)",
    "simulate": "simulate a scenario (model, faults, noise)",
    "diagnose": "simulate a scenario and diagnose it with the observer bank",
    "observer-bg": "write the bond graph of one observer as a model file",
    "analyze": "fault signatures: detectable and isolable faults, sensor placement",
    "campaign": "run a Monte Carlo evaluation campaign (DXC metrics, report)",
}


def build_parser(command: str | None = None, *, lazy: bool = False) -> argparse.ArgumentParser:
    """The ``hybond`` parser with every sub-command plugin registered.

    With ``lazy``, only the plugin of ``command`` is imported; the other
    bundled commands get a placeholder with their one-line help, so that
    ``hybond --help`` and ``hybond lint FILE`` do not import what they do not
    use (sympy, numpy, scipy ... cost about a second of start-up).
    """
    parser = argparse.ArgumentParser(
        prog="hybond",
        description="Bond-graph modelling, causality lint, state-space derivation, "
                    "simulation and fault diagnosis of switched systems.")
    from .. import __version__
    parser.add_argument("--version", action="version", version=f"hybond {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    eps = sorted(command_entry_points(),
                 key=lambda ep: (_ORDER.index(ep.name) if ep.name in _ORDER else 99, ep.name))
    for ep in eps:
        if lazy and ep.name != command and ep.name in SUMMARIES:
            sub.add_parser(ep.name, help=SUMMARIES[ep.name], add_help=False)
            continue
        try:
            register = ep.load()
        except ImportError as exc:  # a plugin whose package is missing
            sub.add_parser(ep.name, help=f"(unavailable: {exc})")
            continue
        register(sub)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The sub-command named on the command line (the first word that is not an
    option: the top-level options take no value)."""
    for a in argv:
        if a == "--":
            return None
        if not a.startswith("-"):
            return a
    return None


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that ``finally`` blocks (temporary
    output files) run before the process ends."""


def _on_sigterm(signum, frame):  # pragma: no cover - exercised by subprocess tests
    raise _Terminated


def main(argv: list[str] | None = None) -> int:
    """Run one sub-command; returns the exit status.

    0 ok, 1 findings, 2 invalid input or a tool error (ruff's and flake8's
    convention: a crashing ``hybond lint`` must not look like a lint
    failure), 130 interrupted (SIGINT), 143 terminated (SIGTERM). Errors are
    one line each, never a traceback (``HYBOND_TRACEBACK=1`` shows it for a
    tool error).
    """
    command = "hybond"
    previous = None
    try:
        _robust_streams()
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _on_sigterm)
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(_command_of(argv), lazy=True)
        args = parser.parse_args(argv)
        command = f"hybond {args.command}" if getattr(args, "command", None) else "hybond"
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_INVALID
        return int(args.func(args) or 0)
    except ModelError as exc:
        print_problems(exc.problems)
        return EXIT_INVALID
    except HybondError as exc:
        where = f"{exc.location}: " if exc.location is not None else ""
        print(safe_text(f"{where}{command}: error: {exc}"), file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated:
        print(f"{command}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except BrokenPipeError:
        # the reader went away (``hybond derive m.yaml | head``): not an error;
        # stdout is pointed at devnull so that the exit flush stays quiet
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_OK
    except MemoryError:
        print(f"{command}: error: out of memory (hint: a smaller model, a shorter run or a "
              "longer dt)", file=sys.stderr)
        return EXIT_INVALID
    except Exception as exc:  # a bug: report it in one line, exit as a tool error
        if os.environ.get("HYBOND_TRACEBACK"):
            traceback.print_exc()
        print(safe_text(f"{command}: internal error: {type(exc).__name__}: {exc}"[:2000])
              + " (this is a bug in hybond; please report it with the input file; "
              "HYBOND_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return EXIT_INVALID
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _robust_streams() -> None:
    """Never crash on printing: unencodable characters (a non-UTF-8 locale, file
    names with undecodable bytes) are written as backslash escapes."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # pragma: no cover - a detached stream
                pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
