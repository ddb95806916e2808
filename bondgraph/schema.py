"""The JSON Schema (draft 2020-12) of the ``hybond/1`` model format.

The schema lets editors validate and complete model files as they are typed.
It is deliberately weaker than the loader: references between names, port
counts, expressions and guards are checked by :func:`bondgraph.load` only.
The schema file ships with the package as ``bondgraph/model.schema.json``;
its element part (``$defs/element``) is generated from the element registry
(:func:`bondgraph.elements.element_schema`), so a registered type is in the
schema :func:`schema_text` prints. ``python -m bondgraph.schema`` rewrites the
shipped file from the registry of built-in types.
"""
from __future__ import annotations

import json
import keyword
import sys
from functools import lru_cache
from importlib.resources import files
from typing import Any

from .elements import element_schema
from .expressions import CONDITIONALS, CONSTANTS, FUNCTIONS, MULTI_FUNCTIONS

__all__ = ["SCHEMA_RESOURCE", "schema_text", "load_schema", "shipped_schema_text"]

#: File name of the schema inside the ``bondgraph`` package.
SCHEMA_RESOURCE = "model.schema.json"


def shipped_schema_text() -> str:
    """The schema file as shipped."""
    return files("bondgraph").joinpath(SCHEMA_RESOURCE).read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def _shipped() -> str:
    return shipped_schema_text()


def _build() -> dict[str, Any]:
    schema = json.loads(_shipped())
    schema["$defs"]["element"] = element_schema()
    # Names an expression reserves, from the whitelist parser.
    schema["$defs"]["name"]["not"]["enum"] = [*FUNCTIONS, *MULTI_FUNCTIONS, *CONDITIONALS,
                                              *CONSTANTS, *keyword.kwlist]
    return schema


def schema_text() -> str:
    """The schema as JSON text, its element part from the current registry."""
    return json.dumps(_build(), indent=2, ensure_ascii=False) + "\n"


def load_schema() -> dict[str, Any]:
    """The schema as a fresh dict."""
    return _build()


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    path = files("bondgraph").joinpath(SCHEMA_RESOURCE)
    text = schema_text()
    with open(str(path), "w", encoding="utf-8") as fh:
        fh.write(text)
    sys.stdout.write(f"wrote {path}\n")
