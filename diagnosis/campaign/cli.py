"""``hybond campaign FILE [--workers N] [--dask ADDRESS|local] [--out DIR] [--resume]`` (plugin).

Runs an evaluation campaign, streams every finished run to
``DIR/results.sqlite`` and writes ``DIR/report.md`` with its PNG plots.
Progress (runs done, rate, ETA) goes to stderr; the overall metric table to
stdout (``--format json``: the summary as JSON). ``hybond campaign --schema``
prints the JSON Schema of campaign files. Exit status: 0 done, 2 invalid
input (a campaign file problem, a store of another campaign in DIR),
130 interrupted (the finished runs are kept: ``--resume``).
"""
from __future__ import annotations

import argparse
import json
import sys

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "campaign", help="run a Monte Carlo evaluation campaign (DXC metrics, report)",
        description="Draw runs from a campaign file (faults, magnitudes, onsets, noise, plant "
                    "mismatch), simulate and diagnose each with every diagnoser of the file, "
                    "score them with DXC'09 metrics, store the results and write a report.")
    p.add_argument("campaign", metavar="FILE", nargs="?", help="campaign file (hybond-campaign/1)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes (default 1: this process); Dask workers with --dask local")
    p.add_argument("--dask", metavar="ADDRESS|local",
                   help="run on a Dask cluster: 'local' (a LocalCluster of N workers) or a "
                        "scheduler address (needs pip install 'hybond[dask]')")
    p.add_argument("--out", metavar="DIR", help="output directory (default: campaign-<name>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the results in DIR (same campaign), skipping finished runs")
    p.add_argument("--runs", type=int, metavar="N", help="override the campaign's number of runs")
    p.add_argument("--no-report", action="store_true", help="store the results only")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--format", choices=("text", "json"), default="text",
                   help="summary on stdout (default: text)")
    p.add_argument("--schema", action="store_true",
                   help="print the JSON Schema of campaign files and exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from bondgraph.errors import HybondError

    from .spec import load_campaign, schema_text

    if args.schema:
        sys.stdout.write(schema_text())
        return 0
    if not args.campaign:
        print("hybond campaign: error: FILE is required (or --schema)", file=sys.stderr)
        return 2
    if args.workers < 1:
        print("hybond campaign: error: --workers must be at least 1", file=sys.stderr)
        return 2
    if args.runs is not None and args.runs < 1:
        print("hybond campaign: error: --runs must be at least 1", file=sys.stderr)
        return 2
    try:
        import pandas  # noqa: F401
    except ImportError:
        print("hybond campaign: error: campaigns need pandas: pip install 'hybond[pandas]'",
              file=sys.stderr)
        return 2
    c = load_campaign(args.campaign)
    out = args.out or f"campaign-{c.name}"
    from .runner import run_campaign

    try:
        res = run_campaign(c, out, workers=args.workers, dask=args.dask, resume=args.resume,
                           runs=args.runs, progress=not args.quiet, report=not args.no_report)
    except KeyboardInterrupt:
        print(f"\nhybond campaign: interrupted; finished runs are kept in {out}/ "
              f"(continue with --resume --out {out})", file=sys.stderr)
        return 130
    except HybondError:
        raise
    summary = res.summary()
    if args.format == "json":
        rows = json.loads(summary.reset_index().to_json(orient="records"))
        json.dump({"out": str(out), "runs": len(res.runs), "summary": rows}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        from .report import _table

        print(_table(summary))
        where = f"{out}/report.md" if not args.no_report else f"{out}/results.sqlite"
        print(f"results: {out}/results.sqlite; report: {where}")
    return 0
