"""``hybond diagnose`` and ``hybond observer-bg`` (entry-point plugins).

``hybond diagnose SCENARIO [--report DIR]`` simulates the scenario, runs the
observer bank on the measured outputs and prints a short summary; with
``--report`` it writes the paper's Figures 14-17 as PNG and ``summary.json``.
Exit status: 0 done (1 with ``--check`` when a fault is found), 2 invalid input.

``hybond observer-bg MODEL --mode M --output j --poles ... -o out.yaml``
writes the bond graph of observer O_ij as a model file.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import time

import numpy as np

from bondgraph.errors import Location, ModelError, Problem

__all__ = ["register_diagnose", "register_observer_bg", "run_diagnose", "run_observer_bg",
           "default_poles", "learn_thresholds"]


#: ``--poles -70,-71``: argparse takes a value starting with "-" for an
#: option unless it looks like a negative number; pole lists do.
_NUMBERS = re.compile(r"^-\.?\d[0-9.eE+\-ijJ,; ]*$")


def _accept_negative_lists(p: argparse.ArgumentParser) -> None:
    p._negative_number_matcher = _NUMBERS


def register_diagnose(subparsers: argparse._SubParsersAction) -> None:
    from .methods import default_method_name, method_choices
    from .settings import SCHEMES

    p = subparsers.add_parser(
        "diagnose", help="simulate a scenario and diagnose it with the observer bank",
        description="Simulate a scenario, run the bank of Luenberger observers (one per mode "
                    "and output) on its measured outputs with the commanded inputs, and "
                    "report faulty outputs and the estimated modes. Every setting defaults "
                    "to the scenario's diagnosis: section, else to values derived from the "
                    "system (docs/diagnosis.md).")
    _accept_negative_lists(p)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (YAML)")
    p.add_argument("--report", metavar="DIR", help="write Figures 14-17 (PNG) and summary.json")
    p.add_argument("--method", choices=method_choices(),
                   help=f"decision method (default: the scenario's, else "
                        f"{default_method_name()!r}; 'default' is an alias of it)")
    p.add_argument("--poles", metavar="P1,P2,...",
                   help="observer poles for every observer, e.g. --poles -70+1j,-70-1j,-70; "
                        "default: derived from the modes' eigenvalues and the sample period")
    p.add_argument("--thresholds", metavar="T",
                   help="thresholds: 0.03,0.1,0.03 (per output) or i=0.03,... or closed/i=0.03,...; "
                        "default: learnt from a fault-free run of the scenario")
    p.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="a tuning option of the method (repeatable), e.g. --option lookback=2e-6; "
                        "default: derived from the observers' time constant (docs/diagnosis.md)")
    p.add_argument("--scheme", choices=SCHEMES, help="observer scheme (default: the scenario's, "
                                                     "else dos)")
    p.add_argument("--unobservable", choices=("error", "drop"),
                   help="kept for compatibility, no effect: an unobservable pair always gets an "
                        "observer of its observable part (docs/diagnosis.md)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--check", action="store_true", help="exit 1 when a fault is found")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", action="store_true",
                     help="show progress on stderr (default: only when stderr is a terminal)")
    bar.add_argument("-q", "--quiet", action="store_true", help="no progress")
    p.set_defaults(func=run_diagnose)


def register_observer_bg(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "observer-bg", help="write the bond graph of one observer as a model file",
        description="Build the bond graph of the Luenberger observer of one mode and output "
                    "(modulated sources inject L (y - yhat) at the storage elements) and "
                    "write it as a hybond model file.")
    p.add_argument("model", metavar="MODEL", help="model file (YAML)")
    p.add_argument("--mode", help="mode of the observer (default: the initial mode)")
    p.add_argument("--output", required=True, help="output: 0-based index or detector name")
    _accept_negative_lists(p)
    p.add_argument("--poles", metavar="P1,P2,...",
                   help="observer poles, e.g. --poles -70+1j,-70-1j,-70 (default: the bank's "
                        "default poles, 2 x the fastest mode eigenvalue modulus of the model; "
                        "the rule is printed)")
    p.add_argument("--dt", type=float, metavar="SECONDS",
                   help="sample period the observer will run at: bounds the default poles "
                        "to [0.001, 0.1] x pi/dt, as hybond diagnose does")
    p.add_argument("-o", "--out", metavar="YAML", help="output file (default: stdout)")
    p.add_argument("--force", action="store_true",
                   help="replace OUT if it exists (never allowed for the input model)")
    p.set_defaults(func=run_observer_bg)


def default_poles(models) -> list[complex]:
    """Distinct real poles just faster than the fastest mode: ``-r (1 + 0.05 k)``.

    ``r`` is the largest eigenvalue modulus of the mode matrices (the paper's
    choice, -70 for a fastest mode at -72.7, is of that size).
    """
    r = max(float(np.max(np.abs(np.linalg.eigvals(mm.to_numpy()[0])))) for mm in models.values())
    n = next(iter(models.values())).A.shape[0]
    r = r if r > 0 else 1.0
    return [complex(-r * (1 + 0.05 * k)) for k in range(n)]


def learn_thresholds(bank, scenario, factor: float = 1.5, rule: str = "max") -> np.ndarray:
    """Thresholds from a fault-free run (:func:`diagnosis.pipeline.learn_thresholds`)."""
    from .pipeline import learn_thresholds as learn

    return learn(bank, scenario, factor, rule)[0]


class _Progress:
    """One progress line per phase on stderr (simulate, learn, diagnose)."""

    LABELS = {"simulate": "simulating ", "learn": "fault-free run for thresholds ",
              "diagnose": "diagnosing "}

    def __init__(self, name: str):
        from bondgraph.cli.simulate import ProgressBar

        self._bar_type, self.name = ProgressBar, name
        self.phase: str | None = None
        self.bar: ProgressBar | None = None
        self.t0 = 0.0

    def __call__(self, phase: str, fraction: float) -> None:
        if phase != self.phase:
            self.phase = phase
            self.t0 = time.perf_counter()
            if phase == "diagnose":
                sys.stderr.write(f"{self.name}: {self.LABELS[phase]}...")
                sys.stderr.flush()
                return
            self.bar = self._bar_type(label=f"{self.name}: {self.LABELS[phase]}")
        if phase == "diagnose":
            if fraction >= 1.0:
                sys.stderr.write(f" {time.perf_counter() - self.t0:.1f} s\n")
            return
        if self.bar is not None:
            self.bar(fraction)


def run_diagnose(args) -> int:
    from bondgraph.scenario import load_scenario

    from .options import OptionError, parse_option
    from .pipeline import diagnose_scenario
    from .report import write_report
    from .settings import options_from_mapping, parse_poles, parse_thresholds_text

    from bondgraph.outputs import atomic_directory, check_report_directory

    from .report import REPORT_FILES

    sc = load_scenario(args.scenario)
    inputs = [args.scenario, sc.model_path]
    if args.report:  # refused before the work, not after it
        check_report_directory(args.report, inputs, REPORT_FILES)
    cli_loc = Location("<command line>")
    # a method whose options come from the scenario (robust) checks its own names
    from .methods import get_method
    from .pipeline import resolve_settings

    ocls = get_method(args.method or resolve_settings(sc).method).options
    own = getattr(ocls, "option_names", None)
    options = {}
    for text in args.option:
        try:
            name, value = parse_option(text, own() if own else None)
        except OptionError as exc:
            raise ModelError(Problem(str(exc), cli_loc, "e.g. --option lookback=0.05", "D006")) \
                from None
        options[name] = value
    if not own:
        options = options_from_mapping(options, cli_loc)
    show = not args.quiet and (args.progress or sys.stderr.isatty())
    name = sc.name or args.scenario
    run = diagnose_scenario(
        sc, poles=parse_poles(args.poles, cli_loc) if args.poles else None,
        thresholds=parse_thresholds_text(args.thresholds, cli_loc) if args.thresholds else None,
        method=args.method, options=options or None, scheme=args.scheme,
        unobservable=args.unobservable, progress=_Progress(name) if show else None)
    res, tr = run.result, run.trajectory
    d = run.summary_dict()
    if args.report:
        # built beside DIR and swapped in whole: an interrupt leaves the old
        # report or the new one, never old figures beside a new summary
        with atomic_directory(args.report, inputs, REPORT_FILES) as tmp:
            write_report(res, str(tmp), tr.flow_mode, sc.faults, commanded_modes=tr.mode,
                         units=tr.units)
            with open(tmp / "summary.json", "w") as fh:
                json.dump(d, fh, indent=2)
                fh.write("\n")
    if args.json:
        json.dump(d, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        info = run.info
        print(f"{name}: {len(tr.t)} samples, poles {', '.join(info['poles'])}, thresholds "
              f"{info['thresholds_source']}")
        if "derivation" in info:
            o, how = info["options"], info["derivation"]
            timing = ", ".join(f"{k} {o[k]:.4g}{'' if k == 'persistence' else ' s'}"
                               + (" (given)" if how.get(k) == "given" else "")
                               for k in ("lookback", "dwell", "periodic", "missed_after",
                                         "persistence"))
            print(f"  {info['method_name']} method, observer time constant tau = "
                  f"{info['time_constant']:.4g} s: {timing}")
        if "parity" in info:
            print(f"  parity bias test over windows of {info['parity']['window_samples']} "
                  f"samples (a jump no mode explains; thresholds learnt)")
        for note in info.get("learning", {}).get("notes", []):
            print(f"  thresholds: {note}")
        print(res.summary(tr.flow_mode, tr.mode))
        for f in d["faults"]:
            delay = "not detected" if f["delay"] is None else f"detected after {f['delay']:.4g} s"
            print(f"  injected {f['fault']} on {f['output']} at t = {f['start']:g} s: {delay}")
        if args.report:
            print(f"  report written to {args.report}/")
    found = bool(res.isolated or res.discrete_faults)
    return 1 if (args.check and found) else 0


def run_observer_bg(args) -> int:
    import bondgraph
    from bondgraph.cli._common import read_model

    from .observer_bg import observer_model_text
    from .observers import observer_gain
    from .settings import parse_poles

    from pathlib import Path

    from bondgraph.outputs import check_output, write_text

    # a model file is something the user wrote: never replace it by accident
    # (compared by inode: a hard link to the model is the model)
    if args.out:
        check_output(args.out, [args.model])
        if Path(args.out).exists() and not args.force:
            print(f"hybond observer-bg: error: {args.out!r} exists; pass --force to replace it",
                  file=sys.stderr)
            return 2
    model = read_model(args.model)
    mode = model.resolve_mode(args.mode)
    out = int(args.output) if args.output.isdigit() else args.output
    ss = bondgraph.derive_state_space(model, mode, states="coenergy")
    A, B, C, D = ss.to_numpy()
    if isinstance(out, int):
        if not 0 <= out < len(ss.outputs):
            raise ModelError(Problem(f"output index {out} out of range 0..{len(ss.outputs) - 1}",
                                     Location(args.model), code="D010"))
        j = out
    elif out in ss.outputs:
        j = ss.outputs.index(out)
    else:
        raise ModelError(Problem(f"unknown output {out!r}; outputs are {', '.join(ss.outputs)}",
                                 Location(args.model), code="D010"))
    from .observers import check_poles, default_pole_speed
    from .observers import default_poles as rule_poles

    if args.dt is not None and not (np.isfinite(args.dt) and args.dt > 0):
        raise ModelError(Problem(f"--dt must be a positive sample period (s), got {args.dt}",
                                 Location("<command line>"), code="D010"))
    if args.poles:
        poles = parse_poles(args.poles, Location("<command line>"))
        check_poles(poles, what=f"--poles of observer-bg (mode {mode}, output {ss.outputs[j]})")
        rule = "given"
    else:
        # the observer bank's rule: one speed from every mode's dynamics
        mats = [bondgraph.derive_state_space(model, m_, states="coenergy").to_numpy()[0]
                for m_ in model.modes]
        w0, rule = default_pole_speed(mats, args.dt)
        poles = [complex(p) for p in rule_poles(w0, A.shape[0])]
        rule = (f"default poles {', '.join(f'{p.real:.6g}' for p in poles)} rad/s: "
                f"w0 = {w0:.6g} rad/s ({rule})")
    L = observer_gain(A, C[j], poles, mode=mode, output=ss.outputs[j])
    text = observer_model_text(model, mode, j, L)
    if args.out:
        write_text(args.out, text, [args.model])
        print(f"observer of mode {mode}, output {ss.outputs[j]}: L = "
              f"[{', '.join(f'{v:.6g}' for v in L)}] -> {args.out}")
        if rule != "given":
            print(rule)
    else:
        sys.stdout.write(text)
        if rule != "given":
            print(rule, file=sys.stderr)
    return 0
