"""Monte Carlo of the robust method against hybond's rewind method and the paper's rules.

    python benchmarks/bench_robust.py [--runs N] [--plants a,b] [--methods robust,rewind,paper]

Per plant and run (the plant's bundled noisy scenario: duration, dt, initial
state, noise levels): parameters drawn within +-5 % (uniform, every base
parameter; the diagnosers keep the nominal ones), and a
fault class drawn uniformly among: none, a sensor bias on each output, an
actuator bias on each input, a stuck sensor, a stuck switch (when the model
has one). Magnitudes are drawn between 1.5 and 4 times the minimal detectable
size the robust method reports for that class (its fault-free bound divided by
the class's steady innovation gain). Onset uniform in the middle half.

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

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bondgraph  # noqa: E402
from bondgraph.faults import ActuatorBias, SensorBias, SensorStuck, SwitchStuck  # noqa: E402
from diagnosis import ObserverBank, fault_signatures, thresholds_from_data  # noqa: E402
from diagnosis.robust import RobustDiagnoser  # noqa: E402

PLANTS = {
    # plant: its bundled noisy fault-free scenario (duration, dt, x0, noise level)
    "dc_motor_pump_tank": "paper_noise",
    "two_tanks_valve": "two_tanks_noise",
}


def setup(name, noise_scale=1.0):
    from bondgraph.scenario import load_scenario

    sc = load_scenario(ROOT / "models" / "scenarios" / f"{PLANTS[name]}.yaml")
    m = sc.model
    ss = {md: bondgraph.derive_state_space(m, md, states="coenergy") for md in m.modes}
    noise = {k: v * noise_scale for k, v in sc.noise.items()}
    return m, ss, sc.t_end, sc.dt, noise, sc.x0


def minimal_sizes(D, r0, m):
    """The robust method's minimal detectable sizes (its own report)."""
    md = D.minimal_detectable(r0)
    return {tuple(k.split(":", 1)): v for k, v in md.items()}


def draw(m, rng, sizes, t_end):
    kinds = ["none"] + [("sensor", o) for o in m.outputs] + [("actuator", u) for u in m.inputs]
    kinds += [("stuck", o) for o in m.outputs[:1]] + [("switch", s) for s in m.switches]
    k = kinds[rng.integers(len(kinds))]
    onset = float(rng.uniform(0.3, 0.7) * t_end)
    if k == "none":
        return [], "none", onset, 0.0
    cls, tgt = k
    if cls == "sensor":
        size = float(rng.uniform(1.5, 4.0) * sizes[("sensor", tgt)] * rng.choice([-1, 1]))
        return [SensorBias(tgt, onset, offset=size)], f"sensor:{tgt}", onset, size
    if cls == "actuator":
        size = float(rng.uniform(1.5, 4.0) * sizes[("actuator", tgt)] * rng.choice([-1, 1]))
        return [ActuatorBias(tgt, onset, offset=size)], f"actuator:{tgt}", onset, size
    if cls == "stuck":
        return [SensorStuck(tgt, onset)], f"sensor:{tgt}", onset, 0.0
    return [SwitchStuck(tgt, 0.0, state="off")], f"switch:{tgt}", 0.0, 0.0


def verdict_classic(r):
    if r.discrete_faults:
        return "switch:?", r.discrete_faults[0].time
    if r.isolated:
        return f"sensor:{r.isolated[0][1]}", r.isolated[0][0]
    return None, None


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--plants", default=",".join(PLANTS))
    ap.add_argument("--methods", default="robust,rewind,paper")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--noise-scale", type=float, default=1.0,
                    help="scale of the scenario's noise levels (1: as in the scenario)")
    args = ap.parse_args(argv)
    methods = args.methods.split(",")
    for name in args.plants.split(","):
        m, ss, t_end, dt, noise, x0 = setup(name, args.noise_scale)
        D = RobustDiagnoser(ss, m.automaton, noise=noise, tolerance=0.05)
        fs = fault_signatures(m)
        par = {f.name: f"component:{f.parameter}" for f in fs.faults if f.kind == "component"}
        groups = [{par.get(x, x) for x in g} for g in fs.groups()]
        tr0 = bondgraph.simulate(m, t_end, dt, x0=x0, noise=noise, seed=1)
        r0 = D.run(tr0.t, tr0.u_nominal, tr0.y_measured)
        sizes = minimal_sizes(D, r0, m)
        bank = ObserverBank(ss, None, m.automaton, dt=dt) if "rewind" in methods or "paper" in methods \
            else None
        if bank is not None:
            quiet = tr0.t > tr0.t[0] + 0.1 * t_end
            R = bank.residuals(tr0.t, tr0.u_nominal, tr0.y_measured)
            T = thresholds_from_data(R, mask=quiet, factor=1.5)
        rng = np.random.default_rng(args.seed)
        base = {k: p.value for k, p in m.parameters.items() if not p.derived}
        stats = {me: {"fa": [0, 0], "early": 0, "missed": [0, 0], "iso": [0, 0], "mode": [],
                      "est": [], "cpu": 0.0, "n": 0} for me in methods}
        print(f"\n{name}: {args.runs} runs, {t_end} s at dt {dt} s, noise {noise}, "
              f"tolerance 5 %; minimal detectable sizes {sizes}")
        t_start = time.time()
        for run in range(args.runs):
            faults, label, onset, size = draw(m, rng, sizes, t_end)
            pert = {k: v * (1 + rng.uniform(-0.05, 0.05)) for k, v in base.items()}
            tr = bondgraph.simulate(m, t_end, dt, x0=x0, faults=faults, noise=noise,
                                    seed=100 + run, parameters=pert)
            phys = np.asarray(tr.flow_mode)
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
                st["mode"].append(float(np.mean(np.asarray(r.mode_estimate, dtype=object) == phys)))
                if label == "none":
                    st["fa"][1] += 1
                    st["fa"][0] += det_t is not None
                    continue
                if det_t is not None and det_t < onset - 1e-9 and not label.startswith("switch"):
                    st["early"] += 1
                st["missed"][1] += 1
                if det_t is None:
                    st["missed"][0] += 1
                    continue
                st["iso"][1] += 1
                grp = next((g for g in groups if label in g), {label})
                st["iso"][0] += verdict in grp
                if me == "robust" and label.split(":")[0] in ("sensor", "actuator") and size \
                        and r.estimates and r.estimates[0]["candidate"] == label:
                    e = r.estimates[0]
                    val = e["size"] if e["kind"] == "bias" else e.get("equivalent_bias")
                    if val is not None:
                        st["est"].append(abs(val - size) / abs(size))
            if (run + 1) % 10 == 0:
                print(f"  {run + 1}/{args.runs} runs, {time.time() - t_start:.0f} s", flush=True)
        print(f"  {'method':8} {'false alarms':>13} {'early':>6} {'missed':>10} {'isolation':>10} "
              f"{'mode (median, worst)':>22} {'bias est err (median)':>22} {'samples/s CPU':>14}")
        for me, st in stats.items():
            fa = f"{st['fa'][0]}/{st['fa'][1]}"
            mi = f"{st['missed'][0]}/{st['missed'][1]}"
            iso = f"{st['iso'][0]}/{st['iso'][1]}"
            mo = f"{100 * np.median(st['mode']):.2f} %, {100 * np.min(st['mode']):.2f} %"
            est = f"{100 * np.median(st['est']):.1f} % (n={len(st['est'])})" if st["est"] else "-"
            print(f"  {me:8} {fa:>13} {st['early']:>6} {mi:>10} {iso:>10} {mo:>22} {est:>22} "
                  f"{st['n'] / max(st['cpu'], 1e-9):>14,.0f}")


if __name__ == "__main__":
    main()
