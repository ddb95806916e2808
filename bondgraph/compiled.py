"""Whether hybond's compiled kernels are used, and the switch that forces the reference path.

The hot loops of simulation and diagnosis have two implementations: the plain
numpy *reference* path, always available, and a compiled *kernel* (numba,
the optional extra ``hybond[fast]``) tested against it. Kernels are used when
numba imports and the switch allows them:

* environment variable ``HYBOND_KERNELS``: ``0``, ``off``, ``false`` or
  ``reference`` force the reference path everywhere; ``1``, ``on`` or unset
  use the kernels when numba is installed;
* :func:`use_kernels` (a context manager, or a plain call) overrides the
  environment in this process, e.g. to compare both paths in a test.

Nothing here imports numba: :func:`available` only asks whether it can be
imported, so ``hybond check``/``lint`` never pay for it.

Notes
-----
Why numba (see ``docs/benchmarks.md``): it is mature and widely used in
scientific Python, compiles plain Python loops over numpy arrays through
LLVM, needs no C toolchain on the user's machine (wheels for every common
platform), and caches compiled code on disk (``cache=True``), so a kernel is
compiled once per installation rather than once per process.
"""
from __future__ import annotations

import importlib.util
import os
from contextlib import contextmanager
from collections.abc import Iterator

__all__ = ["available", "enabled", "use_kernels"]

_OFF = {"0", "off", "false", "no", "reference"}
_override: bool | None = None
_available: bool | None = None


def available() -> bool:
    """numba can be imported (checked once, without importing it)."""
    global _available
    if _available is None:
        _available = importlib.util.find_spec("numba") is not None
    return _available


def enabled() -> bool:
    """Kernels are to be used: numba is available and neither the environment
    (``HYBOND_KERNELS``) nor :func:`use_kernels` forces the reference path."""
    if _override is not None:
        return _override and available()
    if os.environ.get("HYBOND_KERNELS", "").strip().lower() in _OFF:
        return False
    return available()


@contextmanager
def _restoring(previous: bool | None) -> Iterator[None]:
    global _override
    try:
        yield
    finally:
        _override = previous


def use_kernels(flag: bool | None):
    """Force kernels on (``True``, if numba is available), off (``False``: the
    reference path) or back to the environment's choice (``None``).

    Works as a plain call or as a context manager that restores the previous
    setting::

        with use_kernels(False):
            reference = simulate(...)
    """
    global _override
    previous = _override
    _override = flag
    return _restoring(previous)
