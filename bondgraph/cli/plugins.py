"""The ``hybond.commands`` entry points, found without importing ``importlib.metadata``.

``importlib.metadata`` imports ``email``, ``zipfile``, ``csv``, ``pathlib`` and
more before it reads a single file: about 50-60 ms of CPU, a third of
``hybond --help`` on this machine, for what is a scan of the ``*.dist-info``
and ``*.egg-info`` folders on ``sys.path`` and one section of their
``entry_points.txt``. :func:`command_entry_points` does that scan directly,
in the same order and with the same first-distribution-wins rule as
``importlib.metadata.entry_points(group=...)``; where ``sys.path`` or
``sys.meta_path`` hold anything that scan does not cover (a zip archive, a
finder that provides distributions of its own), it asks ``importlib.metadata``.

Notes
-----
Order and deduplication follow ``importlib.metadata`` (Python 3.10-3.12):
``sys.path`` entries in order (``''`` is the working directory); in each, the
``.dist-info`` and ``.egg-info`` folders in directory listing order, those of
one name together; a distribution whose normalized name was already seen is
skipped. tests/test_cli_startup.py compares the result with
``importlib.metadata`` in the test environment.
"""
from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["GROUP", "CommandEntryPoint", "command_entry_points"]

#: The entry-point group of the command plugins.
GROUP = "hybond.commands"

_SEP = re.compile(r"[-_.]+")
_VALUE = re.compile(r"(?P<module>[\w.]+)\s*(:\s*(?P<attr>[\w.]+)\s*)?((?P<extras>\[.*\])\s*)?$")


class CommandEntryPoint:
    """One entry point: ``name`` and ``value`` (``module:attr``), loaded on demand."""

    __slots__ = ("name", "value", "_ep")

    def __init__(self, name: str, value: str, ep: Any = None):
        self.name, self.value, self._ep = name, value, ep

    def load(self) -> Callable[..., Any]:
        """Import the module and return the attribute (``ImportError`` if it is missing)."""
        if self._ep is not None:
            return self._ep.load()
        import importlib

        m = _VALUE.match(self.value)
        if m is None:
            raise ImportError(f"malformed entry point {self.value!r}")
        obj: Any = importlib.import_module(m.group("module"))
        for attr in filter(None, (m.group("attr") or "").split(".")):
            obj = getattr(obj, attr)
        return obj

    def __repr__(self) -> str:
        return f"CommandEntryPoint(name={self.name!r}, value={self.value!r})"


def command_entry_points(group: str = GROUP) -> list[CommandEntryPoint]:
    """The entry points of ``group`` of the installed distributions, first found first."""
    found = _scan(group)
    if found is None:
        from importlib.metadata import entry_points

        return [CommandEntryPoint(ep.name, ep.value, ep) for ep in entry_points(group=group)]
    return found


def _covered() -> bool:
    """Whether every distribution comes from a plain folder on ``sys.path``."""
    from importlib.machinery import PathFinder

    for finder in sys.meta_path:
        if finder is not PathFinder and getattr(finder, "find_distributions", None) is not None:
            return False
    return True


def _scan(group: str) -> list[CommandEntryPoint] | None:
    if not _covered():
        return None
    seen: set[str] = set()
    out: list[CommandEntryPoint] = []
    for root in sys.path:
        if not isinstance(root, str):
            return None
        folder = root or "."
        try:
            children = os.listdir(folder)
        except NotADirectoryError:
            return None  # a zip archive: importlib.metadata reads it
        except OSError:
            continue
        if folder.lower().endswith(".egg"):
            return None  # an old egg's own metadata: importlib.metadata reads it
        infos = [c for c in children if c.lower().endswith((".dist-info", ".egg-info"))]
        for child in _grouped(infos):
            if not child.endswith((".dist-info", ".egg-info")):
                return None  # importlib.metadata names it from its metadata file
            name = _normalized(child.rpartition(".")[0].partition("-")[0])
            if name in seen:
                continue
            seen.add(name)
            out += _read(os.path.join(folder, child, "entry_points.txt"), group)
    return out


def _grouped(children: list[str]) -> list[str]:
    """Same-name folders kept together, names in first-listed order (importlib's lookup)."""
    by: dict[str, list[str]] = {}
    for c in children:
        by.setdefault(_normalized(c.lower().rpartition(".")[0].partition("-")[0]), []).append(c)
    return [c for cs in by.values() for c in cs]


def _normalized(name: str) -> str:
    return _SEP.sub("-", name).lower().replace("-", "_")


def _read(path: str, group: str) -> list[CommandEntryPoint]:
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError:
        return []
    out = []
    section = None
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1].strip()
            continue
        if section == group:
            name, _, value = line.partition("=")
            out.append(CommandEntryPoint(name.strip(), value.strip()))
    return out
