"""The JSON Schema (draft 2020-12) of the ``hybond/1`` model format.

The schema lets editors validate and complete model files as they are typed.
It is deliberately weaker than the loader: references between names, port
counts, expressions and guards are checked by :func:`bondgraph.load` only.
The schema file ships with the package as ``bondgraph/model.schema.json``.
"""
from __future__ import annotations

import json
from functools import lru_cache
from importlib.resources import files
from typing import Any

__all__ = ["SCHEMA_RESOURCE", "schema_text", "load_schema"]

#: File name of the schema inside the ``bondgraph`` package.
SCHEMA_RESOURCE = "model.schema.json"


def schema_text() -> str:
    """The schema as JSON text."""
    return files("bondgraph").joinpath(SCHEMA_RESOURCE).read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def _cached() -> str:
    return schema_text()


def load_schema() -> dict[str, Any]:
    """The schema as a fresh dict."""
    return json.loads(_cached())
