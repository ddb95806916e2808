"""The rewind rules compiled for a bank's shape decide as the numpy reference
on banks of other shapes than the paper's 2 modes x 3 outputs.

:func:`diagnosis.rewind_kernels._generated_rules` compiles the rules once per
``(modes, outputs, guards)`` with the sizes as constants (loops unrolled), for
records of at least ``GENERATE_FROM`` samples. The other tests run them on the
paper's bank only (compile time); here the bundled noise-free fault scenarios
of four other plants run through ``hybond diagnose``'s pipeline with
generation forced on (``GENERATE_FROM = 0``) on the Python driver (its
threshold learning too), and the diagnosis run is decided again on the numpy
reference path: identical decisions, residuals to rounding
(``test_rewind_kernels.assert_same``). The shapes used are recorded, so the
test fails if generation fell back to the generic kernel.
"""
from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("numba")

from bondgraph import compiled  # noqa: E402
from test_rewind_kernels import assert_same  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name,shape", [("two_tanks_bias_h2", (2, 2, 2)),
                                        ("drivetrain_bias_w2", (2, 3, 2)),
                                        ("buck_bias_v", (2, 2, 2)),
                                        ("starter_bias_vt", (3, 4, 4))])
def test_generated_rules_on_other_plants(monkeypatch, name, shape):
    """``shape`` (modes, outputs, guards): the tanks and the buck 2 x 2, the
    starter 3 x 4 with four guards; the drivetrain has the paper's 2 x 3 with
    its own guards and thresholds."""
    import diagnosis
    import diagnosis.offline as offline
    import diagnosis.rewind_kernels as rk
    import diagnosis.rewind_loop as rl
    from bondgraph.scenario import load_scenario

    monkeypatch.setattr(rk, "GENERATE_FROM", 0)
    # the Python driver's passes (fused rows and given rows): the loop generated
    # for a bank calls the same compiled rules, at ~20 s of compile per bank
    # (test_rewind_loop runs it on the paper's)
    monkeypatch.setattr(rl, "eligible", lambda *a, **k: False)
    shapes: list = []
    gen = rk._generated_rules

    def recorded(M, m, nt):
        fn = gen(M, m, nt)
        assert fn is not None and fn is not rk._rules, "the rules were not generated"
        shapes.append((M, m, nt))
        return fn

    monkeypatch.setattr(rk, "_generated_rules", recorded)
    orig = offline.run_rewind
    runs: list = []

    def kept(*args, **kwargs):
        runs.append((args, kwargs))
        return orig(*args, **kwargs)

    monkeypatch.setattr(offline, "run_rewind", kept)
    with compiled.use_kernels(True):
        run = diagnosis.diagnose_scenario(
            load_scenario(ROOT / "models" / "scenarios" / f"{name}.yaml"))
    assert runs and set(shapes) == {shape}
    assert run.result.isolated or run.result.switches
    # the diagnosis run (the last; the ones before learn thresholds) on the reference path
    args, kwargs = runs[-1]
    with compiled.use_kernels(False):
        ref = orig(*args, **kwargs)
    assert_same(ref, run.result)
