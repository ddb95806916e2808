"""Monte Carlo of the robust method against hybond's rewind method and the paper's rules.

    python benchmarks/bench_robust.py [--runs N] [--plants a,b] [--methods robust,rewind,paper]

Per plant (the paper's system and the four bundled switched systems, each on
its bundled noisy scenario: duration, dt, initial state, inputs, noise levels)
and run: parameters drawn within +-5 % (uniform, every base parameter; the
diagnosers keep the nominal ones, the robust one is told 5 %), and a fault
class drawn uniformly among: none, a sensor bias / a sensor drift / a stuck
sensor on each output, an actuator bias on each input, a stuck switch (when
the model has one). Magnitudes are drawn between 1 and 4 times the minimal
detectable size the robust method reports for that class
(``RobustDiagnoser.minimal_detectable`` on a fault-free run, the mode where
the class shows least), random sign. Onset uniform in the middle half.

Printed per plant and method: false alarms (fault-free runs with an alarm),
alarms before onset, missed detections, isolation right (first-named =
injected class, or, for a class the signature matrix calls non-isolable, a
member of its group), mode right (samples, physical mode), bias estimate
error, and samples/s (CPU) of the robust method with and without noise.
The rewind/paper methods run with thresholds learnt on a nominal fault-free
run with the same noise (max rule x 1.5, the CLI's rule), and their verdict is
the first isolated output (sensor:<o>) or the first discrete fault
(switch:<j>). Long: a benchmark, not a test.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bondgraph  # noqa: E402
from bondgraph.faults import (ActuatorBias, SensorBias, SensorDrift, SensorStuck,  # noqa: E402
                              SwitchStuck)
from diagnosis import ObserverBank, fault_signatures, thresholds_from_data  # noqa: E402
from diagnosis.campaign.execute import _physical_modes  # noqa: E402
from diagnosis.robust import RobustDiagnoser  # noqa: E402

PLANTS = {
    # plant: its bundled noisy fault-free scenario (duration, dt, x0, inputs, noise)
    "dc_motor_pump_tank": "paper_noise",
    "two_tanks_valve": "two_tanks_noise",
    "drivetrain_clutch": "drivetrain_noise",
    "buck_converter": "buck_noise",
    "dc_motor_starter": "starter_noise",
}


def setup(name, noise_scale=1.0):
    from bondgraph.scenario import load_scenario

    sc = load_scenario(ROOT / "models" / "scenarios" / f"{PLANTS[name]}.yaml")
    m = sc.model
    ss = {md: bondgraph.derive_state_space(m, md, states=sc.states) for md in m.modes}
    noise = {k: v * noise_scale for k, v in sc.noise.items()}
    return sc, m, ss, sc.t_end, sc.dt, noise, sc.x0


def minimal_sizes(D, r0, m):
    """The robust method's minimal detectable sizes (its own report)."""
    return D.minimal_detectable(r0)


def draw(m, rng, sizes, t_end):
    kinds = ["none"] + [("sensor", o) for o in m.outputs] + [("drift", o) for o in m.outputs]
    kinds += [("stuck", o) for o in m.outputs] + [("actuator", u) for u in m.inputs]
    kinds += [("switch", s) for s in m.switches]
    k = kinds[rng.integers(len(kinds))]
    onset = float(rng.uniform(0.25, 0.75) * t_end)
    if k == "none":
        return [], "none", onset, 0.0, 0.0
    cls, tgt = k
    scale = float(rng.uniform(1.0, 4.0)) * float(rng.choice([-1, 1]))
    if cls == "sensor":
        size = scale * sizes[f"sensor:{tgt}"]
        return [SensorBias(tgt, onset, offset=size)], f"sensor:{tgt}", onset, size, abs(scale)
    if cls == "drift":
        size = scale * sizes[f"sensor:{tgt}/drift"]
        return [SensorDrift(tgt, onset, rate=size)], f"sensor:{tgt}", onset, 0.0, abs(scale)
    if cls == "actuator":
        size = scale * sizes[f"actuator:{tgt}"]
        return [ActuatorBias(tgt, onset, offset=size)], f"actuator:{tgt}", onset, size, abs(scale)
    if cls == "stuck":
        return [SensorStuck(tgt, onset)], f"sensor:{tgt}", onset, 0.0, np.inf
    return [SwitchStuck(tgt, 0.0, state="off")], f"switch:{tgt}", 0.0, 0.0, np.inf


def verdict_classic(r):
    if r.discrete_faults:
        return "switch:?", r.discrete_faults[0].time
    if r.isolated:
        return f"sensor:{r.isolated[0][1]}", r.isolated[0][0]
    return None, None


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=40, help="runs per plant")
    ap.add_argument("--plants", default=",".join(PLANTS))
    ap.add_argument("--methods", default="robust,paper")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--noise-scale", type=float, default=1.0,
                    help="scale of the scenario's noise levels (1: as in the scenario)")
    args = ap.parse_args(argv)
    methods = args.methods.split(",")
    for name in args.plants.split(","):
        sc, m, ss, t_end, dt, noise, x0 = setup(name, args.noise_scale)
        sim = dict(x0=x0, mode0=sc.mode0, inputs=sc.inputs or None)
        D = RobustDiagnoser(ss, m.automaton, noise=noise, tolerance=0.05,
                            parameters=sc.parameters or None)
        fs = fault_signatures(m)
        par = {f.name: f"component:{f.parameter}" for f in fs.faults if f.kind == "component"}
        groups = [{par.get(x, x) for x in g} for g in fs.groups()]
        tr0 = bondgraph.simulate(m, t_end, dt, noise=noise, seed=1, parameters=sc.parameters or None,
                                 **sim)
        r0 = D.run(tr0.t, tr0.u_nominal, tr0.y_measured)
        sizes = minimal_sizes(D, r0, m)
        # same-run speed anchor: the robust method on the noise-free record
        c0 = time.process_time()
        trq = bondgraph.simulate(m, t_end, dt, seed=1, parameters=sc.parameters or None, **sim)
        c0 = time.process_time()
        D.run(trq.t, trq.u_nominal, trq.y)
        quiet_rate = len(trq.t) / max(time.process_time() - c0, 1e-9)
        bank = ObserverBank(ss, None, m.automaton, dt=dt, scheme="dos") \
            if "rewind" in methods or "paper" in methods else None
        if bank is not None:
            mask = tr0.t > tr0.t[0] + 0.1 * t_end
            R = bank.residuals(tr0.t, tr0.u_nominal, tr0.y_measured)
            T = thresholds_from_data(R, mask=mask, factor=1.5)
        rng = np.random.default_rng(args.seed)
        base = {k: (sc.parameters or {}).get(k, p.value) for k, p in m.parameters.items()
                if not p.derived}
        stats = {me: {"fa": [0, 0], "early": 0, "missed": [0, 0], "iso": [0, 0], "mode": [0, 0],
                      "est": [], "cpu": 0.0, "n": 0, "byclass": {}} for me in methods}
        shown = {k: f"{v:.3g}" for k, v in sizes.items()}
        print(f"\n{name}: {args.runs} runs, {t_end} s at dt {dt} s, noise {noise}, "
              f"tolerance 5 %;\n  minimal detectable sizes (robust, worst mode): {shown}")
        t_start = time.time()
        for run in range(args.runs):
            faults, label, onset, size, scale = draw(m, rng, sizes, t_end)
            pert = {k: v * (1 + rng.uniform(-0.05, 0.05)) for k, v in base.items()}
            try:
                tr = bondgraph.simulate(m, t_end, dt, faults=faults, noise=noise, seed=100 + run,
                                        parameters=pert, **sim)
            except Exception as exc:  # noqa: BLE001 - a drawn plant that cannot be simulated
                print(f"  run {run}: not simulated ({exc})")
                continue
            # a stuck switch's configuration ("on[sw=off]") is the declared mode with
            # the same open junctions (as the campaigns score it)
            phys = np.asarray(_physical_modes(SimpleNamespace(model=m), tr.flow_mode), dtype=object)
            for me in methods:
                st = stats[me]
                c0 = time.process_time()
                if me == "robust":
                    r = D.run(tr.t, tr.u_nominal, tr.y_measured)
                    verdict = r.diagnosed
                    if any(d.kind == "missed-switch" for d in r.discrete_faults) and \
                            (verdict is None or not r.alarms.any()):
                        verdict = f"switch:{m.switches[0]}" if m.switches else verdict
                    det_t = (float(tr.t[np.argmax(r.alarms.any(axis=1))]) if r.alarms.any()
                             else (r.discrete_faults[0].time if r.discrete_faults else None))
                else:
                    r = bank.run(tr.t, tr.u_nominal, tr.y_measured, thresholds=T, method=me)
                    verdict, det_t = verdict_classic(r)
                    if verdict == "switch:?" and m.switches:
                        verdict = f"switch:{m.switches[0]}"
                st["cpu"] += time.process_time() - c0
                st["n"] += len(tr.t)
                ok = np.asarray(r.mode_estimate, dtype=object) == phys
                st["mode"][0] += int(ok.sum())
                st["mode"][1] += ok.size
                if label == "none":
                    st["fa"][1] += 1
                    st["fa"][0] += det_t is not None
                    continue
                cls = type(faults[0]).__name__
                bc = st["byclass"].setdefault(cls, [0, 0, 0, 0, 0])  # runs, missed, isolated, mode
                bc[0] += 1
                bc[3] += int(ok.sum())
                bc[4] += ok.size
                if det_t is not None and det_t < onset - 1e-9 and not label.startswith("switch"):
                    st["early"] += 1
                st["missed"][1] += 1
                if det_t is None:
                    st["missed"][0] += 1
                    bc[1] += 1
                    continue
                st["iso"][1] += 1
                grp = next((g for g in groups if label in g), {label})
                right = verdict in grp
                st["iso"][0] += right
                bc[2] += right
                if me == "robust" and size and scale >= 2.0 and r.estimates \
                        and r.estimates[0]["candidate"] == label:
                    e = r.estimates[0]
                    val = e["size"] if e["kind"] == "bias" else e.get("equivalent_bias")
                    if val is not None:
                        st["est"].append(abs(val - size) / abs(size))
            if (run + 1) % 20 == 0:
                print(f"  {run + 1}/{args.runs} runs, {time.time() - t_start:.0f} s", flush=True)
        print(f"  {'method':8} {'false alarms':>13} {'early':>6} {'missed':>10} {'isolation':>10} "
              f"{'mode right':>11} {'size err <=10% (>=2x min)':>26} {'samples/s CPU':>14}")
        for me, st in stats.items():
            fa = f"{st['fa'][0]}/{st['fa'][1]}"
            mi = f"{st['missed'][0]}/{st['missed'][1]}"
            iso = f"{st['iso'][0]}/{st['iso'][1]}"
            mo = f"{100 * st['mode'][0] / max(st['mode'][1], 1):.2f} %"
            e = np.asarray(st["est"])
            est = (f"{int((e <= 0.1).sum())}/{e.size} (median {100 * np.median(e):.1f} %)"
                   if e.size else "-")
            print(f"  {me:8} {fa:>13} {st['early']:>6} {mi:>10} {iso:>10} {mo:>11} {est:>26} "
                  f"{st['n'] / max(st['cpu'], 1e-9):>14,.0f}")
            per = ", ".join(f"{k} {v[1]}/{v[0]} missed, {v[2]} isolated, mode {100 * v[3] / max(v[4], 1):.1f} %"
                            for k, v in sorted(st["byclass"].items()))
            print(f"           by class: {per}")
        print(f"  robust on the noise-free record: {quiet_rate:,.0f} samples/s (same run)")


if __name__ == "__main__":
    main()
