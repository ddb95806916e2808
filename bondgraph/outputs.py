"""Writing the files a command produces: checked first, atomic, never over an input.

Every command that writes files goes through these helpers, so that

* an output path that cannot work (its directory is missing, it is a
  directory, its name is too long) is refused before any work is done, with a
  one-line reason (:class:`OutputError`, exit status 2);
* an output that *is* one of the command's inputs is refused whatever the
  path says: files are compared by device and inode (``os.path.samefile``),
  so a hard link, a symbolic link or ``./m.yaml`` vs ``m.yaml`` are caught;
* a file is written to a temporary file in the same directory and renamed
  over the target (:func:`os.replace`) only when complete, so an interrupt
  (SIGINT, SIGTERM, a crash) leaves the old file or the new one, never a
  truncated mix, and two concurrent writers leave one complete result;
* the rename replaces a symbolic link planted at the target, never the file
  it points to;
* a report directory is built beside the target and swapped in as a whole
  (:func:`atomic_directory`): the old report or the new one, never old
  figures beside a new summary.

Notes
-----
The temporary names start with ``.`` and end in the target's suffix
(matplotlib picks the format from it). On Linux the directory swap is one
``renameat2(RENAME_EXCHANGE)`` call; elsewhere it is two renames, with the
old report kept aside until the new one is in place.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import HybondError
from .limits import safe_text

__all__ = ["OutputError", "check_output", "check_report_directory", "atomic_path", "write_text",
           "atomic_directory", "REPORT_MARKER"]

#: Written into every report directory, so that a later run knows it may
#: replace the directory as a whole.
REPORT_MARKER = ".hybond-report"


class OutputError(HybondError):
    """An output path cannot be written (or must not be: it is an input)."""


def _show(path: str | os.PathLike) -> str:
    return safe_text(repr(os.fspath(path)))


def _same_as_input(path: Path, inputs: Iterable[str | os.PathLike | None]) -> str | None:
    for p in inputs:
        if p is None or os.fspath(p) in ("-", ""):
            continue
        try:
            if os.path.samefile(path, p):
                return os.fspath(p)
        except OSError:  # either does not exist (yet)
            continue
    return None


def check_output(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (),
                 *, directory: bool = False) -> Path:
    """``path`` as a Path after checking it can be written; else :class:`OutputError`.

    Parameters
    ----------
    path : str or path-like
        The output file (``directory=True``: the output directory).
    inputs : iterable of paths
        Files the command reads; writing over any of them is refused (same
        device and inode, so links and other spellings are caught).
    """
    text = os.fspath(path)
    if not text:
        raise OutputError("the output path is empty")
    out = Path(text)
    parent = out.parent if str(out.parent) else Path(".")
    name = os.fsencode(out.name)
    try:
        name_max = os.pathconf(parent if parent.is_dir() else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(name) > name_max - 40:  # room for the temporary name's affixes
        raise OutputError(f"cannot write {_show(text)}: the file name is too long "
                          f"({len(name)} bytes; at most {name_max - 40} here)")
    if len(os.fsencode(os.path.abspath(text))) > 4000:
        raise OutputError(f"cannot write {_show(text[:100] + '...')}: the path is too long")
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise OutputError(f"cannot write {_show(text)}: the directory {_show(parent)} {what} "
                          "(hint: create it first)")
    if out.is_dir() and not directory:
        raise OutputError(f"cannot write {_show(text)}: it is a directory "
                          "(hint: give a file name)")
    if directory and out.exists() and not out.is_dir():
        raise OutputError(f"cannot write the report into {_show(text)}: it is a file, "
                          "not a directory")
    same = _same_as_input(out, inputs)
    if same is not None:
        raise OutputError(f"refusing to write {_show(text)}: it is the input file {_show(same)} "
                          "(hint: choose another output path)")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write {_show(text)}: the directory {_show(parent)} is "
                          "not writable")
    return out


def _mode_for_new_file() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = ()
                ) -> Iterator[str]:
    """Yield a temporary path to write; it becomes ``path`` when the block succeeds.

    The temporary file is in ``path``'s directory (a rename within one file
    system is atomic) and has the same suffix. On any exception, including
    KeyboardInterrupt, it is removed and ``path`` is untouched.

    Examples
    --------
    >>> with atomic_path("run.csv", inputs=["scenario.yaml"]) as tmp:  # doctest: +SKIP
    ...     trajectory.to_csv(tmp)
    """
    out = check_output(path, inputs)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem[:80]}.", suffix=f".tmp{out.suffix}",
                               dir=out.parent if str(out.parent) else ".")
    os.close(fd)
    try:
        os.chmod(tmp, _mode_for_new_file())
        yield tmp
        with open(tmp, "rb+") as fh:  # on disk before the rename makes it visible
            os.fsync(fh.fileno())
        # checked again: an input may have been linked there meanwhile
        same = _same_as_input(out, inputs)
        if same is not None:
            raise OutputError(f"refusing to write {_show(out)}: it is the input file "
                              f"{_show(same)}")
        os.replace(tmp, out)  # replaces a symlink at `out`, never its target
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_text(path: str | os.PathLike, text: str,
               inputs: Iterable[str | os.PathLike | None] = ()) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_path`."""
    with atomic_path(path, inputs) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
    return Path(path)


def _is_report(directory: Path, names: Iterable[str]) -> bool:
    entries = os.listdir(directory)
    if not entries or REPORT_MARKER in entries:
        return True
    known = set(names) | {REPORT_MARKER}
    return all(e in known for e in entries)


def check_report_directory(path: str | os.PathLike,
                           inputs: Iterable[str | os.PathLike | None] = (),
                           names: Iterable[str] = ()) -> Path:
    """The checks of :func:`atomic_directory`, for a command to run before its work."""
    inputs = list(inputs)
    parent = Path(os.fspath(path)).parent
    if str(parent) and not parent.exists() and not parent.is_symlink():
        # Parents of a report directory are created as `mkdir -p` would (the
        # README's `--report out/paper` on a fresh clone); a parent that exists
        # but is no directory is still refused by check_output.
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot create the directory {_show(parent)}: "
                              f"{exc.strerror or exc}") from None
    out = check_output(path, inputs, directory=True)
    given = [os.fspath(p) for p in inputs if p is not None and os.fspath(p) not in ("-", "")]
    if out.is_symlink():
        raise OutputError(f"refusing to write the report into {_show(out)}: it is a symbolic "
                          "link (hint: give the real directory)")
    if out.is_dir():
        real = os.path.realpath(out)
        for p in given:
            if os.path.realpath(p).startswith(real + os.sep):
                raise OutputError(f"refusing to replace the report directory {_show(out)}: it "
                                  f"holds the input {_show(p)} (hint: choose another directory)")
        if not _is_report(out, names):
            raise OutputError(f"refusing to replace {_show(out)}: it holds files a report does "
                              "not write (hint: give a new or empty directory)")
    return out


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (),
                     names: Iterable[str] = ()) -> Iterator[Path]:
    """Yield a fresh directory to fill; it replaces ``path`` as a whole on success.

    ``path`` may be missing, empty, or an earlier report (it holds
    :data:`REPORT_MARKER`, or only files named in ``names``); any other
    directory is refused, since replacing it would delete files the report
    did not write. An input file inside ``path`` is refused too. Symbolic
    links planted in ``path`` are never followed: the new report is a new
    directory, and the old one is removed with its links (not their targets).
    """
    out = check_report_directory(path, inputs, names)
    parent = out.parent if str(out.parent) else Path(".")
    new = Path(tempfile.mkdtemp(prefix=f".{out.name[:80]}.", suffix=".tmp", dir=parent))
    aside: Path | None = None    # the old report, moved out of the way
    swapped = False
    try:
        (new / REPORT_MARKER).write_text("written by hybond; the next report replaces this "
                                         "whole directory\n")
        yield new
        for entry in new.iterdir():
            if entry.is_file() and not entry.is_symlink():
                with open(entry, "rb") as fh:
                    os.fsync(fh.fileno())
        os.chmod(new, 0o777 & ~_umask())
        if not out.is_dir():
            os.rename(new, out)
        elif _exchange(new, out):
            aside = new  # `new` now names the old report
        else:  # pragma: no cover - without renameat2: two renames
            aside = Path(tempfile.mkdtemp(prefix=f".{out.name[:80]}.", suffix=".old",
                                          dir=parent))
            os.rmdir(aside)
            os.rename(out, aside)
            os.rename(new, out)
        swapped = True
    finally:
        if swapped:
            if aside is not None:
                shutil.rmtree(aside, ignore_errors=True)
        else:
            if aside is not None and aside.exists() and not out.exists():  # pragma: no cover
                os.rename(aside, out)  # interrupted between the two renames: put it back
            shutil.rmtree(new, ignore_errors=True)


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two directories atomically (Linux renameat2); False when unavailable."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc != 0:
        err = ctypes.get_errno()
        if err in (38, 22, 95):  # ENOSYS, EINVAL, EOPNOTSUPP: no exchange here
            return False
        raise OSError(err, os.strerror(err), os.fspath(b))
    return True
