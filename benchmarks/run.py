"""Run every benchmark in ``benchmarks/`` and record the latest numbers in the docs.

Usage (from anywhere)::

    python benchmarks/run.py                  # every benchmarks/bench_*.py
    python benchmarks/run.py --only derive    # bench_derive.py only
    python benchmarks/run.py --no-write       # print, leave docs/benchmarks.md alone

Each ``bench_<name>.py`` is run as a script in its own process (its ``main()``
prints its results on stdout, progress on stderr); progress is shown as it
comes.  Each benchmark's output is written to ``docs/benchmarks.md`` into its
own section between markers, with the date, the machine (cores, CPU model,
Python), the load average and the command, so a partial run (``--only``)
updates only its sections and keeps the others.

``bench_derive_hybond.py`` is not run on its own: it is hybond's half of
``bench_derive.py``, which runs it next to the anchors.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["discover", "machine", "update_doc", "main"]

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DOC = ROOT / "docs" / "benchmarks.md"
HELPERS = {"bench_derive_hybond"}  # run from within another benchmark
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"

_DOC_HEAD = """# Benchmarks

Latest numbers of the benchmarks in `benchmarks/` (how to run them, what each
measures and how the anchors are set up: [benchmarks/README.md](../benchmarks/README.md)).
Everything between the markers below is written by `python benchmarks/run.py`;
edit the text outside them only.

"""


def discover(only: list[str] | None = None) -> list[Path]:
    """The ``bench_*.py`` scripts to run, in name order (``only``: names without
    the ``bench_`` prefix and ``.py`` suffix)."""
    found = sorted(p for p in HERE.glob("bench_*.py") if p.stem not in HELPERS)
    if only:
        want = {o if o.startswith("bench_") else f"bench_{o}" for o in only}
        found = [p for p in found if p.stem in want]
    return found


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> str:
    """One line: cores, CPU model, OS, Python."""
    return (f"{os.cpu_count()} cores, {_cpu_model()}, {platform.system()} "
            f"{platform.release()}, Python {platform.python_version()}")


def _run_one(path: Path, timeout: float | None) -> tuple[int, str, float]:
    """Run one benchmark script; echo its output as it comes; return (rc, stdout, seconds)."""
    t0 = time.perf_counter()
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, str(path)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, text=True)
    out = []
    try:
        for line in proc.stdout:  # stderr (progress) goes straight to the terminal
            out.append(line)
            print(f"    | {line}", end="", flush=True)
            if timeout is not None and time.perf_counter() - t0 > timeout:
                raise subprocess.TimeoutExpired(proc.args, timeout)
        rc = proc.wait(timeout=None if timeout is None else max(1.0, timeout - (time.perf_counter() - t0)))
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        out.append(f"\n(stopped by benchmarks/run.py after {timeout:g} s)\n")
        rc = -9
    return rc, "".join(out), time.perf_counter() - t0


def _section(name: str, body: str) -> str:
    return f"<!-- bench:{name}:begin -->\n{body.rstrip()}\n<!-- bench:{name}:end -->"


def update_doc(doc: Path, sections: dict[str, str]) -> None:
    """Replace (or add) the named sections between the result markers of ``doc``."""
    text = doc.read_text() if doc.exists() else _DOC_HEAD + f"{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text = text.rstrip() + f"\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    block, tail = rest.split(END, 1)
    for name, body in sections.items():
        pattern = re.compile(rf"<!-- bench:{re.escape(name)}:begin -->.*?<!-- bench:{re.escape(name)}:end -->",
                             re.S)
        new = _section(name, body)
        if pattern.search(block):
            block = pattern.sub(lambda _m: new, block)
        else:
            block = block.rstrip() + "\n\n" + new + "\n"
    # Sections in name order, so the file reads the same whatever ran last.
    found = re.findall(r"(<!-- bench:(\S+?):begin -->.*?<!-- bench:\2:end -->)", block, re.S)
    block = "\n\n".join(s for s, _ in sorted(found, key=lambda f: f[1]))
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(f"{head}{BEGIN}\n{block}\n{END}{tail}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Run the benchmarks in benchmarks/ and "
                                     "record their numbers in docs/benchmarks.md.")
    parser.add_argument("--only", default="", help="comma-separated benchmark names (e.g. derive,scap)")
    parser.add_argument("--no-write", action="store_true", help="do not update docs/benchmarks.md")
    parser.add_argument("--timeout", type=float, default=None,
                        help="stop a benchmark after this many seconds (default: no limit)")
    parser.add_argument("--doc", type=Path, default=DOC, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    only = [s.strip() for s in args.only.split(",") if s.strip()]
    scripts = discover(only)
    if not scripts:
        print(f"no benchmark matches {only or 'bench_*.py'} in {HERE}", file=sys.stderr)
        return 2
    command = "python benchmarks/run.py" + (f" --only {','.join(only)}" if only else "")
    print(f"{len(scripts)} benchmark(s): {', '.join(p.name for p in scripts)}")
    print(f"machine: {machine()}")
    sections, failed = {}, []
    for i, path in enumerate(scripts, 1):
        load0 = os.getloadavg()[0]
        started = _dt.datetime.now(_dt.timezone.utc)
        print(f"[{i}/{len(scripts)}] {path.name} (load {load0:.2f}) ...", flush=True)
        rc, out, seconds = _run_one(path, args.timeout)
        load1 = os.getloadavg()[0]
        state = "ok" if rc == 0 else f"exit status {rc}"
        print(f"[{i}/{len(scripts)}] {path.name}: {state}, {seconds:.1f} s", flush=True)
        if rc != 0:
            failed.append(path.name)
        name = path.stem.removeprefix("bench_")
        # A fence longer than any backtick run in the output, so it cannot close early.
        runs = re.findall(r"`{3,}", out)
        fence = "`" * max([3] + [len(r) + 1 for r in runs])
        sections[name] = "\n".join([
            f"## `{path.name}`",
            "",
            f"Run {started:%Y-%m-%d %H:%M} UTC, {seconds:.0f} s, {state}; "
            f"load average {load0:.2f} at start, {load1:.2f} at end.  ",
            f"Machine: {machine()}.  ",
            f"Command: `{command}`",
            "",
            f"{fence}text",
            out.rstrip(),
            fence,
        ])
    if not args.no_write:
        update_doc(args.doc, sections)
        print(f"wrote {len(sections)} section(s) to {args.doc}")
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
