"""``hybond simulate SCENARIO [-o run.csv] [--plot run.png]``: run a scenario file.

Prints a one-line summary (samples, switches, faults) and writes the samples
as CSV and/or a picture of the discrete and continuous evolution. A plain
progress bar goes to stderr on long runs (at least ``--progress-min`` samples)
when stderr is a terminal, or always with ``--progress``.
Exit status 0 on success, 2 for an invalid scenario or a run that cannot
proceed (Zeno behaviour...).
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import IO

import sympy

from ..model import BondGraph
from ..scenario import load_scenario
from ..outputs import atomic_path, check_output
from ._common import EXIT_OK

__all__ = ["register", "run", "ProgressBar", "guard_levels"]

_MAX_EVENTS_SHOWN = 20


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate", help="simulate a scenario (model, faults, noise)",
        description="Simulate a hybond scenario file (see docs/scenario-format.md): the "
                    "hybrid automaton of the model with its faults and measurement noise.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (YAML)")
    p.add_argument("-o", "--output", metavar="CSV", help="write the samples as CSV")
    p.add_argument("--plot", metavar="PNG", help="draw modes and outputs (PNG, SVG or PDF)")
    p.add_argument("--zoom", metavar="OUTPUT",
                   help="add a large panel of one output with its guard levels (paper Fig. 13)")
    p.add_argument("--t-end", type=float, metavar="S", help="override the scenario's duration")
    p.add_argument("--dt", type=float, metavar="S", help="override the scenario's sample time")
    p.add_argument("--seed", type=int, help="override the scenario's noise seed")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", action="store_true", help="always show the progress bar")
    bar.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--progress-min", type=int, default=200_000, metavar="N",
                   help="show the bar on a terminal from N samples on (default 200000)")
    p.set_defaults(func=run)


class ProgressBar:
    """``[#####.....]  52%  1.3 s`` redrawn in place on a stream (stderr by default)."""

    def __init__(self, stream: IO[str] | None = None, width: int = 30, label: str = ""):
        self.stream = stream or sys.stderr
        self.width, self.label = width, label
        self.t0 = time.perf_counter()
        self._last = -1

    def __call__(self, fraction: float) -> None:
        pct = int(max(0.0, min(1.0, fraction)) * 100)
        if pct == self._last:
            return
        self._last = pct
        n = pct * self.width // 100
        elapsed = time.perf_counter() - self.t0
        self.stream.write(f"\r{self.label}[{'#' * n}{'.' * (self.width - n)}] {pct:3d}%  "
                          f"{elapsed:.1f} s")
        if pct >= 100:
            self.stream.write("\n")
        self.stream.flush()


def guard_levels(model: BondGraph, output: str) -> list[float]:
    """Constant thresholds the automaton's guards compare ``output`` with (``l >= 1.5`` -> 1.5)."""
    levels: set[float] = set()
    if model.automaton is None:
        return []
    sym = sympy.Symbol(output, real=True)
    values = model.parameter_values()
    for tr in model.automaton.transitions:
        for rel in tr.guard.relations():
            h = (rel.lhs - rel.rhs).xreplace(values)
            if h.free_symbols == {sym} and sympy.degree(h, sym) == 1:
                levels.add(float(sympy.solve(h, sym)[0]))
    return sorted(levels)


def run(args: argparse.Namespace) -> int:
    sc = load_scenario(args.scenario)
    inputs = [args.scenario, sc.model_path]
    for path in (args.output, args.plot):  # refused before the run, not after it
        if path:
            check_output(path, inputs)
    if args.t_end is not None:
        sc.t_end = args.t_end
    if args.dt is not None:
        sc.dt = args.dt
    if args.seed is not None:
        sc.seed = args.seed
    if args.zoom is not None and args.zoom not in sc.model.outputs:
        print(f"hybond simulate: error: --zoom {args.zoom!r} is not an output; outputs are "
              f"{', '.join(sc.model.outputs)}", file=sys.stderr)
        return 2
    samples = int(sc.t_end / sc.dt) + 1
    show = not args.quiet and (args.progress or (sys.stderr.isatty() and samples >= args.progress_min))
    progress = ProgressBar(label=f"{sc.name} ") if show else None
    t0 = time.perf_counter()
    tr = sc.run(progress=progress)
    elapsed = time.perf_counter() - t0
    # written aside and renamed when complete: an interrupt or a concurrent
    # run leaves a complete file, old or new
    if args.output:
        with atomic_path(args.output, inputs) as tmp:
            tr.to_csv(tmp)
    if args.plot:
        levels = guard_levels(sc.model, args.zoom) if args.zoom else None
        with atomic_path(args.plot, inputs) as tmp:
            tr.plot(tmp, zoom=args.zoom, bounds=levels)
    if not args.quiet:
        faults = "; ".join(f.describe() for f in tr.faults) or "none"
        print(f"{sc.name}: {len(tr)} samples, {len(tr.events)} switches, modes "
              f"{' -> '.join(tr.modes)}, faults: {faults} ({elapsed:.2f} s)")
        for te, a, b in tr.events[:_MAX_EVENTS_SHOWN]:
            print(f"  t = {te:.9f} s: {a} -> {b}")
        if len(tr.events) > _MAX_EVENTS_SHOWN:
            print(f"  ... {len(tr.events) - _MAX_EVENTS_SHOWN} more switches (see the CSV)")
        for what, path in (("samples", args.output), ("plot", args.plot)):
            if path:
                print(f"wrote {what} to {path}")
    return EXIT_OK
