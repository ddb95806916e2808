"""``hybond schema``: print the JSON Schema of the model file format."""
from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("schema", help="print the JSON Schema of model files",
                              description="Print the JSON Schema (draft 2020-12) of the "
                                          "hybond/1 model format, for editors.")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..schema import schema_text

    sys.stdout.write(schema_text())
    return 0
