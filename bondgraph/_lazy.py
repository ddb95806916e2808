"""A module imported on first attribute access (keeps sympy and networkx off the lint path).

``hybond lint`` and ``hybond check`` load, validate and assign causality
without sympy (0.6-1 s to import) or networkx: the modules on that path bind
``sympy = lazy_module("sympy", globals())`` instead of ``import sympy``. The
first attribute read imports the real module and rebinds the global to it,
so later reads cost what a plain global costs.
"""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["lazy_module"]


class _LazyModule:
    __slots__ = ("_name", "_namespace", "_as")

    def __init__(self, name: str, namespace: dict[str, Any], as_name: str):
        self._name, self._namespace, self._as = name, namespace, as_name

    def __getattr__(self, attr: str) -> Any:
        module = importlib.import_module(self._name)
        self._namespace[self._as] = module  # later reads find the module itself
        return getattr(module, attr)

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r}>"


def lazy_module(name: str, namespace: dict[str, Any], as_name: str | None = None) -> Any:
    """A stand-in for ``import name`` bound as ``as_name`` in ``namespace`` (a module's globals)."""
    return _LazyModule(name, namespace, as_name or name.rsplit(".", 1)[-1])
