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
import sys
from contextlib import contextmanager
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

__all__ = ["available", "enabled", "use_kernels", "kernel_dir", "import_generated"]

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


def kernel_dir() -> Path:
    """Where generated kernel sources, and numba's cache of them, are kept:
    ``HYBOND_KERNEL_DIR``, else ``$XDG_CACHE_HOME/hybond/kernels`` (``~/.cache``)."""
    env = os.environ.get("HYBOND_KERNEL_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "hybond" / "kernels"


def import_generated(prefix: str, source: str) -> ModuleType | None:
    """Import generated kernel ``source`` from a file of :func:`kernel_dir`.

    The file is named by a hash of the source and written once (whole, then
    renamed: a concurrent process never reads half of it), so that numba's
    ``cache=True`` finds the machine code of an earlier process. Returns None
    when the directory cannot be written: the caller runs its generic kernel.
    """
    import hashlib
    import tempfile

    name = f"{prefix}_{hashlib.sha256(source.encode()).hexdigest()[:20]}"
    try:
        d = kernel_dir()
        d.mkdir(parents=True, exist_ok=True)
        path = d / f"{name}.py"
        if not path.exists() or path.read_text() != source:
            fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(source)
            os.replace(tmp, path)
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            return None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # numba's cache names a function by its module
        spec.loader.exec_module(mod)
    except OSError:
        return None
    return mod
