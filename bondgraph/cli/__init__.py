"""The ``hybond`` command line.

Sub-commands are plugins found through the ``hybond.commands`` entry-point
group, so that ``bondgraph`` never imports ``diagnosis`` while ``hybond
diagnose`` still exists. Each entry point is a ``register(subparsers)``
function that adds its parser and sets ``func(args) -> int`` as default.

Exit status follows linter conventions: 0 success, 1 findings (lint errors,
faults detected where asked), 2 unreadable or invalid input.
"""
from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points

from ..errors import HybondError, ModelError

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FINDINGS", "EXIT_INVALID"]

EXIT_OK, EXIT_FINDINGS, EXIT_INVALID = 0, 1, 2

_ORDER = ["check", "lint", "schema", "derive", "draw", "simulate", "diagnose", "observer-bg"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hybond",
        description="Bond-graph modelling, causality lint, state-space derivation, "
                    "simulation and fault diagnosis of switched systems.")
    from .. import __version__
    parser.add_argument("--version", action="version", version=f"hybond {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    eps = sorted(entry_points(group="hybond.commands"),
                 key=lambda ep: (_ORDER.index(ep.name) if ep.name in _ORDER else 99, ep.name))
    for ep in eps:
        try:
            register = ep.load()
        except ImportError as exc:  # a plugin whose package is missing
            sub.add_parser(ep.name, help=f"(unavailable: {exc})")
            continue
        register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INVALID
    try:
        return int(args.func(args) or 0)
    except ModelError as exc:
        for p in exc.problems:
            print(f"{p}", file=sys.stderr)
        return EXIT_INVALID
    except HybondError as exc:
        print(f"hybond {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
