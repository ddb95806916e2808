"""Start-up and lint throughput of the ``hybond`` command line.

CPU seconds (user + system of the child process, best of ``--repeat``) of:

* ``python -c pass`` (the interpreter's own start-up, the floor);
* ``hybond --help``;
* ``hybond check`` and ``hybond lint`` on the paper's model;
* ``hybond lint`` on 1000 model files in one call (copies of the bundled
  models, so every file is parsed, validated and linted);

and, as an anchor doing comparable work where installed, ``ruff check`` on one
Python file (a linter's start-up) -- not the same analysis, only the order of
magnitude a CI step or a pre-commit hook expects.

Run::

    python benchmarks/bench_startup.py [--repeat 3] [--files 1000]
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"


def cpu(cmd: list[str], repeat: int) -> tuple[float, int]:
    best, rc = float("inf"), 0
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        p = subprocess.run(cmd, capture_output=True, cwd=ROOT)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        best = min(best, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
        rc = p.returncode
    return best, rc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--files", type=int, default=1000)
    args = ap.parse_args(argv)
    hybond = [sys.executable, "-m", "bondgraph"]
    models = sorted((ROOT / "models").glob("*.yaml"))
    rows = [("python -c pass", [sys.executable, "-c", "pass"], None),
            ("hybond --help", hybond + ["--help"], 0.15),
            ("hybond check (paper model)", hybond + ["check", str(PAPER)], None),
            ("hybond lint (paper model)", hybond + ["lint", str(PAPER)], 0.4)]
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k in range(args.files):
            dst = Path(tmp) / f"m{k:04d}.yaml"
            shutil.copyfile(models[k % len(models)], dst)
            files.append(str(dst))
        rows.append((f"hybond lint ({args.files} files, one call)", hybond + ["lint", *files], 5.0))
        print("| command | CPU s | exit | target |")
        print("|---|---:|---:|---|")
        results = {}
        for label, cmd, bound in rows:
            t, rc = cpu(cmd, 1 if len(cmd) > 100 else args.repeat)
            results[label] = t
            target = "" if bound is None else f"< {bound} s: {'met' if t < bound else 'NOT met'}"
            print(f"  {label}: {t:.3f} s", file=sys.stderr)
            print(f"| {label} | {t:.3f} | {rc} | {target} |")
        ruff = shutil.which("ruff")
        if ruff:
            t, rc = cpu([ruff, "check", "--no-cache", str(ROOT / "bondgraph" / "errors.py")], args.repeat)
            print(f"| anchor: ruff check (one Python file) | {t:.3f} | {rc} | |")
        else:
            print("| anchor: ruff check | not installed | | |")
    base = results["python -c pass"]
    print()
    print(f"interpreter start-up alone: {base:.3f} s; hybond --help costs "
          f"{results['hybond --help'] - base:.3f} s on top of it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
