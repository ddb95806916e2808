"""The rewind run of ``hybond diagnose`` on a bundled scenario, captured for timing.

``bench_bank.py`` and ``bench_noise.py`` time that run again under other
settings (kernels on and off, parity estimates per record or per chunk): this
runs the pipeline once and returns the arguments of its last
``diagnosis.offline.run_rewind`` call (the diagnosis run; the calls before it
learn the thresholds and tests).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def captured_rewind(name: str, noise_free: bool = False, scale: float = 1.0):
    """``(run_rewind, args, kwargs)`` of scenario ``models/scenarios/<name>.yaml``'s
    diagnosis run; ``run_rewind`` is the original function (call it to time the run).

    ``noise_free``: the same scenario with its ``noise:`` removed (same plant,
    inputs and faults; the pipeline then learns and diagnoses without noise).
    ``scale``: the record ``scale`` times longer (``t_end`` scaled; faults keep
    their times)."""
    import diagnosis
    import diagnosis.offline as offline
    from bondgraph.scenario import load_scenario

    orig = offline.run_rewind
    got = []

    def grab(*args, **kwargs):
        got.append((args, kwargs))
        return orig(*args, **kwargs)

    offline.run_rewind = grab
    try:
        sc = load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml")
        if noise_free:
            sc = dataclasses.replace(sc, noise={})
        if scale != 1.0:
            sc = dataclasses.replace(sc, t_end=sc.t_end * scale)
        diagnosis.diagnose_scenario(sc)
    finally:
        offline.run_rewind = orig
    args, kwargs = got[-1]
    return orig, args, kwargs
