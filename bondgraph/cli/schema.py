"""``hybond schema [--scenario]``: print the JSON Schema of model files (or scenario files)."""
from __future__ import annotations

import argparse
import sys
from importlib.resources import files

__all__ = ["register", "run", "SCENARIO_SCHEMA_RESOURCE", "scenario_schema_text"]

#: File name of the scenario schema inside the ``bondgraph`` package.
SCENARIO_SCHEMA_RESOURCE = "scenario.schema.json"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("schema", help="print the JSON Schema of model (or scenario) files",
                              description="Print the JSON Schema (draft 2020-12) of the "
                                          "hybond/1 model format, or with --scenario of the "
                                          "hybond-scenario/1 format, for editors.")
    p.add_argument("--scenario", action="store_true",
                   help="the schema of scenario files (hybond-scenario/1)")
    p.set_defaults(func=run)


def scenario_schema_text() -> str:
    """The scenario schema as JSON text (weaker than the loader: names and
    references are checked by :func:`bondgraph.scenario.load_scenario`)."""
    return files("bondgraph").joinpath(SCENARIO_SCHEMA_RESOURCE).read_text(encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    if getattr(args, "scenario", False):
        sys.stdout.write(scenario_schema_text())
        return 0
    from ..schema import schema_text

    sys.stdout.write(schema_text())
    return 0
