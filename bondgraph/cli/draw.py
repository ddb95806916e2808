"""``hybond draw FILE [--mode M | --all-modes] -o out.svg|png|pdf``.

Exit status: 0 drawing written (causality errors are drawn in red and
reported on stderr, they do not fail the command: ``hybond lint`` does that),
2 unreadable or invalid model, unknown mode, or unwritable output.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..outputs import atomic_path, check_output
from ._common import EXIT_INVALID, EXIT_OK

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``draw`` sub-command to ``subparsers``."""
    p = subparsers.add_parser(
        "draw", help="draw a bond graph with causal strokes (SVG, PNG or PDF)",
        description="Draw the bond graph of FILE as engineers draw it: half-arrows for power "
                    "direction, causal strokes, detectors as activated bonds, switched "
                    "junctions shown off in the chosen mode, causality errors in red.")
    p.add_argument("file", metavar="FILE", help="model file (YAML)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--mode", "-m", metavar="M",
                       help="mode to draw (default: the automaton's initial mode)")
    which.add_argument("--all-modes", action="store_true",
                       help="one drawing per mode, named OUT_<mode>.<suffix>")
    p.add_argument("-o", "--output", metavar="OUT", required=True,
                   help="output file; the suffix (.svg, .png, .pdf) picks the format")
    p.add_argument("--no-bond-labels", action="store_true", help="omit bond numbers")
    p.add_argument("--no-causality", action="store_true",
                   help="omit causal strokes (draw the acausal bond graph)")
    p.add_argument("--dpi", type=_positive, default=150.0, help="resolution of PNG output (150, at most 2400)")
    p.set_defaults(func=run)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 2400:
        raise argparse.ArgumentTypeError(f"expected a positive number up to 2400, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hybond draw``; see the module docstring for the exit status."""
    from ..draw import DRAWING_FORMATS, save_drawing
    from ..loader import load

    out = Path(args.output)
    if out.suffix.lower() not in DRAWING_FORMATS:
        print(f"hybond draw: error: cannot write {args.output!r}: the output name must end "
              f"in {', '.join(DRAWING_FORMATS)}", file=sys.stderr)
        return EXIT_INVALID
    try:
        model = load(args.file)
    except OSError as exc:
        print(f"{args.file}: error: cannot read the model file: {exc.strerror or exc}",
              file=sys.stderr)
        return EXIT_INVALID
    if args.mode is not None and args.mode not in model.modes:
        print(f"{args.file}: error: unknown mode {args.mode!r} (hint: modes are "
              f"{', '.join(model.modes)})", file=sys.stderr)
        return EXIT_INVALID
    if args.all_modes:
        jobs = [(m, out.with_name(f"{out.stem}_{m}{out.suffix}")) for m in model.modes]
    else:
        jobs = [(model.resolve_mode(args.mode), out)]
    for _, path in jobs:  # every drawing checked before any is drawn
        check_output(path, [args.file])

    options = dict(bond_labels=not args.no_bond_labels, show_causality=not args.no_causality)
    for mode, path in jobs:
        causality = None
        if not args.no_causality:
            from ..scap import assign_causality

            causality = assign_causality(model, mode)
            errors = [d for d in causality.diagnostics if d.severity == "error"]
            if errors:
                print(f"{args.file}: {len(errors)} causality error(s) in mode {mode} drawn in "
                      f"red; run 'hybond lint {args.file}' for details", file=sys.stderr)
        try:
            with atomic_path(path, [args.file]) as tmp:
                save_drawing(model, tmp, mode, dpi=args.dpi, causality=causality, **options)
        except OSError as exc:
            print(f"hybond draw: error: cannot write {str(path)!r}: {exc.strerror or exc}",
                  file=sys.stderr)
            return EXIT_INVALID
        print(path)
    return EXIT_OK
