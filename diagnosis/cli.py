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
import sys

import numpy as np

from bondgraph.errors import Location, ModelError, Problem

__all__ = ["register_diagnose", "register_observer_bg", "run_diagnose", "run_observer_bg",
           "default_poles", "learn_thresholds"]


def register_diagnose(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "diagnose", help="simulate a scenario and diagnose it with the observer bank",
        description="Simulate a scenario, run the bank of Luenberger observers (one per mode "
                    "and output) on its measured outputs, and report faulty outputs and "
                    "the estimated modes.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (YAML)")
    p.add_argument("--report", metavar="DIR", help="write Figures 14-17 (PNG) and summary.json")
    from .methods import default_method_name, method_choices

    p.add_argument("--method", choices=method_choices(),
                   help=f"decision method (default: the scenario's, else 'default' = "
                        f"{default_method_name()!r})")
    p.add_argument("--poles", metavar="P1,P2,...",
                   help="observer poles for every observer, e.g. --poles=-70+1j,-70-1j,-70 (with =: the "
                        "values start with -); default: distinct real poles just faster "
                        "than the fastest mode")
    p.add_argument("--thresholds", metavar="T",
                   help="thresholds: 0.03,0.1,0.03 (per output) or i=0.03,... or closed/i=0.03,...; "
                        "default: learnt from a fault-free run of the scenario")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--check", action="store_true", help="exit 1 when a fault is found")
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
    p.add_argument("--poles", required=True, metavar="P1,P2,...",
                   help="observer poles, e.g. --poles=-70+1j,-70-1j,-70 (with =: the values "
                        "start with -)")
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
    """Thresholds from a fault-free run of ``scenario`` (same noise, another seed).

    Rule: for observer O_ij, ``factor * max |r_ij|`` (or mean + 3 sigma) over
    the samples where mode ``i`` is the true mode, outside 0.1 s after the
    start and after each switch (the observer's transient), with a floor of
    0.2 % of the output's range.
    """
    from bondgraph import simulate

    from .thresholds import thresholds_from_data

    seed = None if scenario.seed is None else scenario.seed + 1
    tr = simulate(scenario.model, scenario.t_end, scenario.dt, x0=scenario.x0,
                  mode0=scenario.mode0, inputs=scenario.inputs or None, faults=None,
                  noise=scenario.noise or None, seed=seed, states=scenario.states,
                  parameters=scenario.parameters or None)
    R = bank.residuals(tr.t, tr.u, tr.y_measured)
    quiet = tr.t >= tr.t[0] + 0.1
    for ev in tr.events:
        quiet &= ~((tr.t >= ev[0]) & (tr.t < ev[0] + 0.1))
    T = np.empty((bank.n_modes, bank.n_outputs))
    rng = np.ptp(tr.y, axis=0)
    for i, name in enumerate(bank.mode_names):
        mask = quiet & (np.asarray(tr.mode) == name)
        if mask.sum() < 10:
            mask = quiet
        T[i] = thresholds_from_data(R[:, [i], :], mask=mask, factor=factor, rule=rule)[0]
    return np.maximum(T, 0.002 * np.where(rng > 0, rng, 1.0))


def run_diagnose(args) -> int:
    import bondgraph
    from bondgraph.scenario import load_scenario

    from .bank import ObserverBank
    from bondgraph.outputs import atomic_directory, check_report_directory

    from .report import REPORT_FILES, summary_dict, write_report
    from .settings import parse_poles, parse_thresholds_text, settings_from_mapping
    from .thresholds import as_thresholds

    sc = load_scenario(args.scenario)
    inputs = [args.scenario, sc.model_path]
    if args.report:  # refused before the work, not after it
        check_report_directory(args.report, inputs, REPORT_FILES)
    st = settings_from_mapping(sc.diagnosis, sc.diagnosis_location)
    cli_loc = Location("<command line>")
    if args.poles:
        st.poles = parse_poles(args.poles, cli_loc)
    if args.thresholds:
        st.thresholds = parse_thresholds_text(args.thresholds, cli_loc)
    if args.method:
        st.method = args.method
    model = sc.model
    models = {m: bondgraph.derive_state_space(model, m, states=sc.states) for m in model.modes}
    from .completion import state_completions, state_jumps

    bank = ObserverBank(models, st.poles or None, model.automaton, dt=sc.dt,
                        completions=state_completions(model, models),
                        jumps=state_jumps(model, models))
    poles = st.poles or [f"default: {bank.pole_speed:.6g} rad/s ({bank.pole_rule})"]
    tr = sc.run()
    if st.thresholds is None:
        T = learn_thresholds(bank, sc, **st.learn)
        source = "learnt from a fault-free run"
    else:
        th = st.thresholds
        if isinstance(th, dict) and "*" in th:
            th = {m: th["*"] for m in bank.mode_names} | {k: v for k, v in th.items() if k != "*"}
        try:
            T = as_thresholds(th, bank.mode_names, bank.output_names)
        except Exception as exc:
            raise ModelError(Problem(str(exc), sc.diagnosis_location or cli_loc, code="D002")) \
                from None
        source = "given"
    res = bank.run(tr.t, tr.u, tr.y_measured, T, method=st.method, mode0=sc.mode0)
    d = summary_dict(res, tr.mode, sc.faults)
    d["poles"] = [str(p) for p in poles]
    d["thresholds_source"] = source
    if args.report:
        # built beside DIR and swapped in whole: an interrupt leaves the old
        # report or the new one, never old figures beside a new summary
        with atomic_directory(args.report, inputs, REPORT_FILES) as tmp:
            write_report(res, str(tmp), tr.mode, sc.faults)
            with open(tmp / "summary.json", "w") as fh:
                json.dump(d, fh, indent=2)
                fh.write("\n")
    if args.json:
        json.dump(d, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(f"{sc.name or args.scenario}: {len(tr.t)} samples, poles "
              f"{', '.join(str(p) for p in poles)}, thresholds {source}")
        print(res.summary(tr.mode))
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
    from .observers import check_poles

    poles = parse_poles(args.poles, Location("<command line>"))
    check_poles(poles, what=f"--poles of observer-bg (mode {mode}, output {ss.outputs[j]})")
    L = observer_gain(A, C[j], poles, mode=mode, output=ss.outputs[j])
    text = observer_model_text(model, mode, j, L)
    if args.out:
        write_text(args.out, text, [args.model])
        print(f"observer of mode {mode}, output {ss.outputs[j]}: L = "
              f"[{', '.join(f'{v:.6g}' for v in L)}] -> {args.out}")
    else:
        sys.stdout.write(text)
    return 0
