"""RLC-ladder derivation benchmark: hybond against the Python bond-graph anchors.

The N-stage ladder (``Se``, then N times 1-junction[I, R] -> 0-junction[C],
distinct symbols per stage, ``2 N`` states) is built and its state equations
derived by hybond (load from YAML + ``derive_state_space``, via
``bench_derive_hybond.run_hybond``) and, in the same run, by each anchor with
its own API (``anchors/*.py``, run with the interpreter of the anchor's venv
made by ``setup_anchors.sh``).

Run::

    python benchmarks/bench_derive.py [--sizes 10,40,80,1000] [--timeout 120]
                                      [--anchors bondgraph,pybondgraph] [--repeat 3]
                                      [--json FILE]

Prints two tables, wall-clock and CPU seconds per tool and N, each with the
ratio fastest anchor / hybond, and hybond's growth exponent (least-squares
slope of log t over log N).

Notes
-----
Every measurement is a fresh process (so no tool profits from a cache filled
by a previous size): imports first, then a 1-stage ladder to load lazily
imported modules, then the clock runs over build (or load) + derive of N
stages only.  Each result is checked after the clock stops against the
hand-derived ladder equations (``anchors/_ladder.py``; hybond's own check for
N <= 80); a tool whose equations are wrong is reported as WRONG, never timed.
A size whose process needs more than the timeout in CPU seconds (imports and
check included; wall clock is only a backstop at 4 times that, since on a
shared machine wall time would skip sizes an anchor can do) is reported as
"> 120 s (skipped)" and the tool's larger sizes are not tried.  Results under
2 s are repeated (best of ``--repeat``, each in a new process; under 0.1 s at
least 5 runs).  Children run with one BLAS/OpenMP thread.  Both wall
and process CPU time of the timed region are reported; the CPU table is the
one to trust when the load average is above the core count.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Anchor", "ANCHORS", "Measurement", "measure_anchor", "measure_hybond",
           "growth_exponent", "format_table", "main"]

HERE = Path(__file__).resolve().parent
ANCHOR_ROOT = HERE / ".anchors"
SIZES = (10, 40, 80, 1000)
QUICK = 2.0  # seconds: below this a measurement is repeated, best kept
TINY = 0.1  # seconds: below this, at least TINY_REPEAT runs (load spikes dominate)
TINY_REPEAT = 5
WALL_FACTOR = 4  # wall-clock backstop = this many times the CPU-time limit


@dataclass(frozen=True)
class Anchor:
    """One anchor: its label in the table, venv, adapter script and best configuration."""

    name: str
    label: str
    venv: str
    script: str
    env: dict = field(default_factory=dict)

    @property
    def python(self) -> Path:
        return ANCHOR_ROOT / self.venv / "bin" / "python"


# Best configuration of each, measured on this machine (benchmarks/README.md):
# bondgraph loses most of its time to sympy cache evictions, the others do not
# profit from a larger cache.
ANCHORS = (
    Anchor("bondgraphtools", "BondGraphTools 0.4.6", "bondgraphtools", "bondgraphtools.py"),
    Anchor("bondgraph", "bondgraph 0.2.0 (cache 1e5)", "bondgraph", "bondgraph_pypi.py",
           {"SYMPY_CACHE_SIZE": "100000"}),
    Anchor("pybondgraph", "pyBondGraph 0.4.1 (Py 3.13)", "pybondgraph", "pybondgraph.py"),
)


@dataclass
class Measurement:
    """Outcome of one tool at one size: ``seconds`` or a ``status`` saying why not."""

    tool: str
    n: int
    seconds: float | None = None
    status: str = "ok"  # ok | skipped | not tried | WRONG | failed | not available
    detail: str = ""
    cpu_seconds: float | None = None

    def value(self, cpu: bool = False) -> float | None:
        return self.cpu_seconds if cpu else self.seconds

    def cell(self, timeout: float, cpu: bool = False) -> str:
        if self.status == "ok":
            t = self.value(cpu)
            return f"{t:.3g}" if t >= 0.001 else f"{t:.2e}"
        if self.status == "skipped":
            return f"> {timeout:g} s (skipped)"
        return self.status


def _child_env(extra: dict) -> dict:
    env = dict(os.environ)
    # A PYTHONPATH pointing into this repo would let hybond's `bondgraph` package
    # shadow the PyPI package of the same name inside an anchor's venv.
    env.pop("PYTHONPATH", None)
    env.setdefault("MPLBACKEND", "Agg")
    # One core per tool: the targets are per core, and BLAS threads spinning on
    # a shared 2-core machine only add noise (process time counts all threads).
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    env.update(extra)
    return env


def _cpu_limit(seconds: float):
    """``preexec_fn`` giving the child at most ``seconds`` of CPU time."""
    limit = max(1, math.ceil(seconds))

    def apply() -> None:
        # SIGXCPU at the soft limit ends the child; the hard limit (SIGKILL) is
        # only a backstop should it catch the signal.
        resource.setrlimit(resource.RLIMIT_CPU, (limit, limit + 5))

    return apply


def _run_child(cmd: list[str], env: dict, timeout: float) -> tuple[str, dict | None, str]:
    """Run one measuring process; return (status, parsed JSON line, detail).

    The limit is on the child's CPU time, not on wall-clock time: on a shared
    machine a wall-clock limit would skip an anchor at sizes it finishes within
    ``timeout`` seconds of its own work.  A wall-clock backstop of
    ``WALL_FACTOR * timeout`` keeps a starved run bounded.
    """
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True,
                              timeout=WALL_FACTOR * timeout, env=env,
                              cwd=tempfile.gettempdir(), preexec_fn=_cpu_limit(timeout))
    except subprocess.TimeoutExpired:
        return "skipped", None, f"wall-clock backstop {WALL_FACTOR * timeout:g} s"
    if proc.returncode in (-signal.SIGXCPU, -signal.SIGKILL):
        return "skipped", None, ""
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return "failed", None, f"exit {proc.returncode}: {tail}"
    return "ok", json.loads(lines[-1]), ""


def _measure(tool: str, n: int, cmd: list[str], env: dict, timeout: float,
             repeat: int) -> Measurement:
    best = best_cpu = None
    runs = 0
    while runs < max(1, repeat) or (best is not None and best < TINY and runs < TINY_REPEAT):
        runs += 1
        status, data, detail = _run_child(cmd, env, timeout)
        if status != "ok":
            if best is None:
                return Measurement(tool, n, None, status, detail)
            break
        if not data.get("verified", False):
            return Measurement(tool, n, None, "WRONG", "; ".join(data.get("problems", []))[:300])
        if data.get("n_states") != 2 * n:
            return Measurement(tool, n, None, "WRONG", f"{data.get('n_states')} states, expected {2 * n}")
        best = data["seconds"] if best is None else min(best, data["seconds"])
        cpu = data.get("cpu_seconds", data["seconds"])
        best_cpu = cpu if best_cpu is None else min(best_cpu, cpu)
        if best >= QUICK:
            break
    return Measurement(tool, n, best, cpu_seconds=best_cpu)


def measure_anchor(anchor: Anchor, n: int, timeout: float = 120.0, repeat: int = 3) -> Measurement:
    """Time ``anchor`` on the ``n``-stage ladder in a subprocess of its own venv."""
    if not anchor.python.exists():
        return Measurement(anchor.name, n, status="not available",
                           detail=f"no venv at {anchor.python.parent.parent}: run benchmarks/setup_anchors.sh")
    cmd = [str(anchor.python), str(HERE / "anchors" / anchor.script), str(n)]
    return _measure(anchor.name, n, cmd, _child_env(anchor.env), timeout, repeat)


# The hybond child: warm the imports with a 1-stage ladder, time N, check after
# the clock (hybond's own check multiplies dense sympy matrices: N <= 80 only).
_HYBOND_CHILD = """
import json, sys, time
sys.path.insert(0, {here!r})
from bench_derive_hybond import run_hybond
n = {n}
run_hybond(1)
c0 = time.process_time()
seconds = run_hybond(n)
cpu = time.process_time() - c0  # includes writing the YAML file (a few ms at N = 1000)
verified = True
problems = []
if n <= 80:
    try:
        run_hybond(n, check=True)
    except AssertionError as exc:
        verified, problems = False, [str(exc)]
print(json.dumps({{"n": n, "seconds": seconds, "cpu_seconds": cpu, "n_states": 2 * n,
                  "verified": verified, "problems": problems}}))
"""


def hybond_available() -> tuple[bool, str]:
    """Whether ``bench_derive_hybond.run_hybond`` imports (and hybond derives)."""
    probe = subprocess.run(
        [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(HERE)!r}); "
         "from bench_derive_hybond import run_hybond; run_hybond(1)"],
        capture_output=True, text=True, timeout=120, env=_child_env({}),
        cwd=tempfile.gettempdir())
    if probe.returncode == 0:
        return True, ""
    return False, (probe.stderr.strip().splitlines() or ["?"])[-1]


def measure_hybond(n: int, timeout: float = 120.0, repeat: int = 3) -> Measurement:
    """Time hybond (load YAML + derive) on the ``n``-stage ladder in a fresh process."""
    cmd = [sys.executable, "-c", _HYBOND_CHILD.format(here=str(HERE), n=n)]
    return _measure("hybond", n, cmd, _child_env({}), timeout, repeat)


def growth_exponent(points: list[tuple[int, float]]) -> float | None:
    """Least-squares slope of ``log t`` over ``log N`` (1 = linear growth)."""
    pts = [(math.log(n), math.log(t)) for n, t in points if t and t > 0]
    if len(pts) < 2:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx


def _ratio(row: dict, anchors: list[Anchor], timeout: float, cpu: bool = False) -> str:
    hy = row.get("hybond")
    if hy is None or hy.status != "ok":
        return "-"
    done = [row[a.name].value(cpu) for a in anchors if a.name in row and row[a.name].status == "ok"]
    if done:
        r = min(done) / hy.value(cpu)
        return f"{r:,.0f}x" if r >= 10 else f"{r:.2g}x"
    beyond = [a for a in anchors if a.name in row and row[a.name].status in ("skipped", "not tried")]
    if beyond:
        # Every anchor ran out of time: the ratio is at least timeout / hybond.
        return f"> {timeout / hy.value(cpu):,.0f}x"
    return "-"


def format_table(results: dict[int, dict[str, Measurement]], anchors: list[Anchor],
                 timeout: float, cpu: bool = False) -> str:
    """Markdown table of the results (one row per N): wall-clock seconds, or
    process CPU seconds with ``cpu=True``."""
    head = ["N", "states", "hybond"] + [a.label for a in anchors] + ["fastest anchor / hybond"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n, row in results.items():
        cells = [str(n), str(2 * n)]
        cells.append(row["hybond"].cell(timeout, cpu) if "hybond" in row else "-")
        cells += [row[a.name].cell(timeout, cpu) if a.name in row else "-" for a in anchors]
        cells.append(_ratio(row, anchors, timeout, cpu))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run(sizes, anchors, timeout, repeat, with_hybond=True):
    """Measure every tool at every size; return ``{N: {tool: Measurement}}``."""
    results = {n: {} for n in sizes}
    tools = []
    if with_hybond:
        ok, why = hybond_available()
        if ok:
            tools.append(("hybond", lambda n: measure_hybond(n, timeout, repeat)))
        else:
            _progress(f"hybond: not available ({why})")
            for n in sizes:
                results[n]["hybond"] = Measurement("hybond", n, status="not available", detail=why)
    for a in anchors:
        tools.append((a.name, lambda n, a=a: measure_anchor(a, n, timeout, repeat)))
    # Size by size, every tool at one size before the next size: the machine is
    # shared, and a ratio is only meaningful between numbers taken close in time.
    given_up = set()
    for n in sizes:
        for name, measure in tools:
            if name in given_up:
                results[n][name] = Measurement(name, n, status="not tried")
                continue
            t0 = time.perf_counter()
            m = measure(n)
            results[n][name] = m
            wall = time.perf_counter() - t0
            shown = m.cell(timeout) + (" s" if m.status == "ok" else "")
            _progress(f"  N={n:<5} {name:<15} {shown:<24} (process wall {wall:.1f} s, "
                      f"load {os.getloadavg()[0]:.1f}) {m.detail}")
            if m.status != "ok":
                given_up.add(name)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)),
                        help="comma-separated ladder sizes N (default %(default)s)")
    parser.add_argument("--timeout", type=float, default=120.0,
                        help="CPU seconds per measuring process (default %(default)s)")
    parser.add_argument("--anchors", default=",".join(a.name for a in ANCHORS),
                        help="comma-separated anchors to run, or 'none' (default: all)")
    parser.add_argument("--repeat", type=int, default=3,
                        help=f"best of this many runs for results under {QUICK:g} s")
    parser.add_argument("--no-hybond", action="store_true", help="measure the anchors only")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)

    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    wanted = [] if args.anchors == "none" else [s.strip() for s in args.anchors.split(",")]
    unknown = set(wanted) - {a.name for a in ANCHORS}
    if unknown:
        parser.error(f"unknown anchor(s) {sorted(unknown)}; known: {[a.name for a in ANCHORS]}")
    anchors = [a for a in ANCHORS if a.name in wanted]

    _progress(f"RLC ladder, N = {sizes}, timeout {args.timeout:g} s, load {os.getloadavg()[0]:.2f}")
    results = run(sizes, anchors, args.timeout, args.repeat, with_hybond=not args.no_hybond)

    print("RLC ladder: build (hybond: load YAML) + derive state equations, "
          "each in a fresh process, best configuration of each anchor")
    print()
    print("Wall-clock seconds:")
    print()
    print(format_table(results, anchors, args.timeout))
    print()
    print("Process CPU seconds (less sensitive to the other load on a shared machine):")
    print()
    print(format_table(results, anchors, args.timeout, cpu=True))
    print()
    for cpu, what in ((False, "wall"), (True, "CPU")):
        hy = [(n, row["hybond"].value(cpu)) for n, row in results.items()
              if "hybond" in row and row["hybond"].status == "ok"]
        k = growth_exponent(hy)
        if k is not None:
            tail = growth_exponent(hy[-2:]) if len(hy) > 2 else None
            extra = f"; N = {hy[-2][0]} -> {hy[-1][0]}: {tail:.2f}" if tail is not None else ""
            print(f"hybond growth exponent, {what} time (least squares of log t on log N, "
                  f"N = {', '.join(str(n) for n, _ in hy)}): {k:.2f}{extra}  (1 = linear)")
    problems = [m for row in results.values() for m in row.values()
                if m.status in ("WRONG", "failed")]
    for m in problems:
        print(f"{m.tool} N={m.n}: {m.status} {m.detail}")
    print(f"load average after the run: {os.getloadavg()[0]:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(
            {str(n): {t: vars(m) for t, m in row.items()} for n, row in results.items()}, indent=1))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
