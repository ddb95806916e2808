"""``hybond lint FILE...``: causality lint of model files, for people and for CI.

Exit status: 0 no errors (warnings allowed), 1 lint errors (warnings too with
``--strict``), 2 a file could not be read or is not a valid model (its
problems are reported as ``M...`` errors in every format). Scenario and
campaign files (``format: hybond-scenario/1``...) are skipped with a note on
stderr: a broad pre-commit pattern must not make them lint errors.
"""
from __future__ import annotations

import argparse
import sys

from ..errors import ModelError
from ..limits import MAX_SHOWN_PROBLEMS, safe_text
from ..lint import (filter_diagnostics, format_text, lint_model, problem_diagnostic, summary,
                    to_json, to_sarif)
from ._common import EXIT_FINDINGS, EXIT_INVALID, EXIT_OK, add_format_option, dump_json, read_model

__all__ = ["register", "run"]


def _codes(text: str) -> list[str]:
    """``C1,c201`` -> ``["C1", "C201"]``; a prefix matching no code is an error."""
    from ..scap import CODES
    from ..validation import CODES as MODEL_CODES

    known = sorted(CODES) + sorted(MODEL_CODES)
    out = [c.strip().upper() for c in text.split(",") if c.strip()]
    for c in out:
        if not any(k.startswith(c) for k in known):
            raise argparse.ArgumentTypeError(
                f"unknown code {c!r}; causality codes are {', '.join(sorted(CODES))} "
                "(docs/lint-codes.md), model codes M000-M999 (hybond check)")
    if not out:
        raise argparse.ArgumentTypeError("expected comma-separated codes, e.g. C1,C201")
    return out


def _other_hybond_format(exc: ModelError) -> str | None:
    """``"hybond-scenario/1"`` when the only trouble is that the file is another
    hybond format (scenario, campaign), else None."""
    for p in exc.problems:
        if p.code == "M011":
            fmt = p.message.removeprefix("unsupported format ").strip("'\"")
            if fmt.startswith("hybond-") and "/" in fmt:
                return fmt
    return None


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "lint", help="causality lint of model files (every mode)",
        description="Assign causality in every mode of each model file and report "
                    "conflicts, under-determined junctions, derivative causality and "
                    "algebraic loops. Codes: docs/lint-codes.md.",
        epilog="exit status: 0 no errors, 1 lint errors, 2 unreadable or invalid file")
    p.add_argument("files", nargs="+", metavar="FILE", help="model files ('-' reads stdin)")
    add_format_option(p, ("text", "json", "sarif"))
    p.add_argument("--strict", action="store_true", help="treat warnings as errors")
    p.add_argument("--select", action="append", type=_codes, default=[], metavar="CODES",
                   help="only these codes or code prefixes, comma-separated (e.g. C1,C201)")
    p.add_argument("--ignore", action="append", type=_codes, default=[], metavar="CODES",
                   help="leave out these codes or code prefixes, comma-separated")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    select = [c for group in args.select for c in group]
    ignore = [c for group in args.ignore for c in group]
    found = []
    invalid = False
    skipped = 0
    for path in args.files:
        try:
            model = read_model(path)
        except ModelError as exc:
            other = _other_hybond_format(exc)
            if other is not None:  # a scenario or campaign matched by a broad file pattern
                print(safe_text(f"{path}: note: skipped, a {other} file is not a model "
                                "(lint reads hybond/1 model files)"), file=sys.stderr)
                skipped += 1
                continue
            invalid = True
            found += [problem_diagnostic(p, path) for p in exc.problems]
            continue
        found += filter_diagnostics(lint_model(model), select, ignore, args.strict)
    if args.format == "json":
        dump_json(to_json(found))
    elif args.format == "sarif":
        dump_json(to_sarif(found))
    else:
        out = sys.stdout
        per_file: dict[str | None, int] = {}
        for d in found:
            n = per_file[d.location.file] = per_file.get(d.location.file, 0) + 1
            if n <= MAX_SHOWN_PROBLEMS:
                print(format_text(d), file=out)
        for file, n in per_file.items():
            if n > MAX_SHOWN_PROBLEMS:
                print(safe_text(f"{file or '<string>'}: ... and {n - MAX_SHOWN_PROBLEMS} more "
                                "findings (--format json lists them all)"), file=out)
        print(summary(found, len(args.files) - skipped), file=out)
    if invalid:
        return EXIT_INVALID
    return EXIT_FINDINGS if any(d.severity == "error" for d in found) else EXIT_OK
