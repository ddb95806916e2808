"""bondgraph.statespace_function.numpy_function: to_numpy as a function of a few parameters.

It must return the same arrays as ``to_numpy`` bit for bit (the record fit of
:mod:`diagnosis.robust_size` calls it thousands of times and its results must not
move), on models with derived parameters that read the moved ones (the paper's
``r = Cy rho g``, ``Rh = R/(rho g)``), on plain ones, and on a network solved in
shared form (auxiliaries); and raise what ``to_numpy`` raises.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import bondgraph as bg
from bondgraph.errors import ParameterError
from bondgraph.statespace_function import numpy_function

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _rc_grid import rc_grid  # noqa: E402

MODELS = Path(__file__).resolve().parents[1] / "models"


def _same(fn, ss, values, base):
    got, want = fn(values), ss.to_numpy({**base, **values})
    assert len(got) == 4
    for a, b in zip(got, want):
        assert a.shape == b.shape and a.dtype == b.dtype
        assert np.array_equal(a, b)       # bit for bit (no NaN here)


@pytest.mark.parametrize("file, mode, moved, base", [
    ("dc_motor_pump_tank.yaml", "open", ["R", "rho", "g", "Cy", "Ra"], {"k": 0.0021}),
    ("dc_motor_pump_tank.yaml", "closed", ["S", "f", "J"], {}),
    ("two_tanks_valve.yaml", "open", ["R1", "A1", "R13"], {"A2": 0.0081}),
    ("buck_converter.yaml", "on", ["R", "L", "C", "RL"], {}),
])
def test_equals_to_numpy_bit_for_bit(file, mode, moved, base):
    ss = bg.derive_state_space(bg.load(MODELS / file), mode)
    fn = numpy_function(ss, moved, base)
    rng = np.random.default_rng(7)
    for _ in range(25):
        values = {k: float(ss.parameters[k].value) * float(rng.uniform(0.3, 3.0)) for k in moved}
        _same(fn, ss, values, base)


def test_auxiliaries_of_a_shared_solve():
    model = bg.loads(rc_grid(3, seed=3))
    ss = bg.derive_state_space(model, shared=True)
    assert ss.aux
    moved = [n for n, p in model.parameters.items() if not p.derived][:4]
    fn = numpy_function(ss, moved)
    rng = np.random.default_rng(3)
    for _ in range(5):
        _same(fn, ss, {k: float(rng.uniform(0.2, 5.0)) for k in moved}, {})


def test_errors_are_to_numpys():
    ss = bg.derive_state_space(bg.load(MODELS / "dc_motor_pump_tank.yaml"), "open")
    fn = numpy_function(ss, ["rho", "R"])
    # rho = 0: Rh = R/(rho g) is no number; the same error as to_numpy's
    with pytest.raises(ParameterError) as want:
        ss.to_numpy({"rho": 0.0, "R": 9.8e3})
    with pytest.raises(ParameterError) as got:
        fn({"rho": 0.0, "R": 9.8e3})
    assert str(got.value) == str(want.value)
    # and a good point after it is still exact
    _same(fn, ss, {"rho": 998.0, "R": 1.1e4}, {})
