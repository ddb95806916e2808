"""What ``hybond diagnose SCENARIO`` does with its defaults, as numbers (issue 9 acceptance).

Shared by ``tests/test_diagnosis_systems.py`` and ``python tests/_diag_systems.py``
(which prints the acceptance table of every bundled switched system).
The pipeline is the CLI's: default poles, thresholds learnt from a
fault-free run of the scenario (another seed), the commanded input, the
scenario's noise; the estimated mode is compared with the *physical* mode
(``Trajectory.flow_mode``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "models" / "scenarios"

#: system -> (fault-free scenario, 5-sigma sensor-bias scenario, biased output)
SYSTEMS = {
    "dc_motor_pump_tank": ("paper_noise", "paper_noise_bias_l", "l"),
    "two_tanks_valve": ("two_tanks_noise", "two_tanks_bias_h2", "h2"),
    "drivetrain_clutch": ("drivetrain_noise", "drivetrain_bias_w2", "w2"),
    "buck_converter": ("buck_noise", "buck_bias_v", "v"),
    "dc_motor_starter": ("starter_noise", "starter_bias_vt", "vt"),
}


@dataclass
class Run:
    """One diagnosed scenario."""

    name: str
    result: object
    trajectory: object
    poles: list
    thresholds: np.ndarray
    tau: float                  # slowest observer time constant 1 / min |Re p|, s
    info: dict = field(default_factory=dict)
    cpu: float = 0.0            # CPU seconds of the diagnosis (learning + run), simulation included

    @property
    def physical_accuracy(self) -> float:
        return self.result.mode_accuracy(self.trajectory.flow_mode)

    @property
    def causal_accuracy(self) -> float:
        """As decided at each sample (switches not dated back to their onset)."""
        return self.result.mode_accuracy(self.trajectory.flow_mode, causal=True)

    @property
    def alarms(self) -> list:
        return list(self.result.isolated) + [(d.time, d.kind) for d in self.result.discrete_faults]


def diagnose(scenario: str | Path) -> Run:
    """``hybond diagnose SCENARIO`` with its defaults, in process.

    At the **true defaults**: a ``poles:`` or ``thresholds:`` the
    scenario's ``diagnosis:`` gives is dropped (``poles=None`` alone would
    keep it: ``resolve_settings`` skips None), so ``paper_noise.yaml`` runs
    at the default pole rule (145 rad/s), not at the paper's -70 it carries
    for the reproduction. The scenario's own seed; ``benchmarks/diag_seeds.py``
    measures the same over many seeds (docs/models.md, "Acceptance").
    """
    import diagnosis
    from bondgraph.scenario import load_scenario

    path = Path(scenario)
    if not path.suffix:
        path = SCEN / f"{scenario}.yaml"
    sc = load_scenario(path)
    sc = dataclasses.replace(sc, diagnosis={k: v for k, v in (sc.diagnosis or {}).items()
                                            if k not in ("poles", "thresholds")})
    fn = getattr(diagnosis, "diagnose_scenario", None)
    if fn is not None:              # the CLI's own pipeline, when the engine exposes it
        import time

        c0 = time.process_time()
        res, tr, info = fn(sc, poles=None, thresholds=None)
        return Run(path.stem, res, tr, list(info["poles"]), np.asarray(info["thresholds"]),
                   float(info["time_constant"]), info, time.process_time() - c0)
    return _mirror_cli(sc, path.stem)


def _mirror_cli(sc, name: str) -> Run:
    # The body of diagnosis.cli.run_diagnose (without printing), for as long
    # as the CLI has no Python entry point.
    import bondgraph
    from diagnosis.bank import ObserverBank
    from diagnosis.cli import learn_thresholds
    from diagnosis.settings import settings_from_mapping

    st = settings_from_mapping(sc.diagnosis, sc.diagnosis_location)
    st.poles = st.thresholds = None
    model = sc.model
    models = {m: bondgraph.derive_state_space(model, m, states=sc.states) for m in model.modes}
    kw = {}
    # the hand-over at a switch: derivative-causality states and the state jumps
    from diagnosis import completion
    kw["completions"] = completion.state_completions(model, models)
    if hasattr(completion, "state_jumps"):
        kw["jumps"] = completion.state_jumps(model, models)
    bank = ObserverBank(models, st.poles or None, model.automaton, dt=sc.dt, **kw)
    tr = sc.run()
    T = learn_thresholds(bank, sc, **st.learn)
    u = getattr(tr, "u_nominal", None)      # the commanded input (issue 9, 5c)
    u = tr.u if u is None else u
    x0 = np.zeros(bank.n_states)            # the scenario's initial state, as the plant's
    for k, v in (sc.x0 or {}).items():
        x0[bank.state_names.index(k)] = v
    res = bank.run(tr.t, u, tr.y_measured, T, method=st.method, mode0=sc.mode0, x0=x0)
    return Run(name, res, tr, [bank.pole_speed], T, bank.time_constant)


def fault_free_numbers(system: str) -> dict:
    """Alarms and mode accuracy on the system's fault-free scenario."""
    a = diagnose(SYSTEMS[system][0])
    return {"system": system, "samples": len(a.trajectory.t),
            "switches": len(a.trajectory.events), "tau": a.tau, "poles": a.poles,
            "false_alarms": a.alarms, "accuracy": a.physical_accuracy,
            "causal_accuracy": a.causal_accuracy, "cpu": a.cpu}


def bias_numbers(system: str) -> dict:
    """Isolation of the 5-sigma sensor bias: delay (s and observer time constants)."""
    _, biased, output = SYSTEMS[system]
    b = diagnose(biased)
    start = _bias_start(biased)
    cpu_b = b.cpu
    delay = b.result.detection_delay(output, start)
    return {"system": system, "output": output, "start": start, "tau": b.tau,
            "bias_accuracy": b.physical_accuracy,
            "delay": delay, "delay_taus": None if delay is None else delay / b.tau,
            "wrong_outputs": [n for t, n in b.result.isolated if n != output],
            "bias_alarms_before": [x for x in b.alarms if x[0] < start], "cpu_bias": cpu_b}


def acceptance(system: str) -> dict:
    """The numbers of issue 9's "Done when" for one system."""
    return fault_free_numbers(system) | bias_numbers(system)


def _bias_start(scenario: str) -> float:
    from bondgraph.scenario import load_scenario

    sc = load_scenario(SCEN / f"{scenario}.yaml")
    return min(f.start for f in sc.faults)


def _fmt(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    return str(v)


if __name__ == "__main__":  # pragma: no cover - the report table
    import sys
    import time

    names = sys.argv[1:] or list(SYSTEMS)
    print("| system | samples | switches | tau_obs (s) | alarms fault-free | mode acc. fault-free "
          "(causal) | mode acc. biased | isolation delay (s) | delay / tau | other outputs "
          "| CPU s per run (fault-free, biased) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in names:
        d = acceptance(n)
        print(f"| {n} | {d['samples']} | {d['switches']} | {_fmt(d['tau'])} | "
              f"{len(d['false_alarms'])} {d['false_alarms'][:3]} | {100 * d['accuracy']:.2f} % "
              f"({100 * d['causal_accuracy']:.2f} %) | "
              f"{100 * d['bias_accuracy']:.2f} % | {_fmt(d['delay'])} | {_fmt(d['delay_taus'])} | "
              f"{d['wrong_outputs'][:3]} | {d['cpu']:.2f}, {d['cpu_bias']:.2f} |", flush=True)
