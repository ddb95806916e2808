"""The bundled models: they load, and their equations are the published ones.

Each model file states its expected state equations in its header comment
(derived by hand from the reference system). Here they are written as
matrices over the parameter symbols and compared with hybond's derivation,
and checked against independent facts (transfer functions, static gains,
natural frequencies from the references).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph
from bondgraph.model import symbol

MODELS = Path(__file__).resolve().parent.parent / "models"


def _s(names):
    return sympy.symbols(names, real=True)


def _load(name):
    return bondgraph.load(MODELS / f"{name}.yaml")


@pytest.mark.parametrize("path", sorted(MODELS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_bundled_model_loads_and_validates(path):
    m = bondgraph.load(path)
    assert bondgraph.validate(m) == []
    text = path.read_text()
    assert text.startswith("#"), "bundled models start with a comment naming their reference"
    if path.name != "dc_motor_pump_tank.yaml":
        assert "Expected state equations" in text and "Reference system" in text


def _hand(name):
    if name == "series_rlc":
        R1, L1, C1 = _s("R1 L1 C1")
        A = [[-R1 / L1, -1 / C1], [1 / L1, 0]]
        return ["p_L1", "q_C1"], A, [[1], [0]], [[1 / L1, 0]]
    if name == "dc_motor_inertia":
        Ra, La, K, J, b = _s("Ra La K J b")
        A = [[-Ra / La, -K / J], [K / La, -b / J]]
        return ["p_La", "p_J"], A, [[1, 0], [0, -1]], [[1 / La, 0], [0, 1 / J]]
    if name == "two_mass_spring_damper":
        m1, m2, k1, k2, b1, b2 = _s("m1 m2 k1 k2 b1 b2")
        # rows: d p_m1, d q_k1, d p_m2, d q_k2 (header comment of the file)
        A = [[-(b1 + b2) / m1, -k1, b2 / m2, k2],
             [1 / m1, 0, 0, 0],
             [b2 / m1, 0, -b2 / m2, -k2],
             [-1 / m1, 0, 1 / m2, 0]]
        C = [[1 / m1, 0, 0, 0], [0, 0, 1 / m2, 0], [-b2 / m1, 0, b2 / m2, k2]]
        return ["p_m1", "q_k1", "p_m2", "q_k2"], A, [[0], [0], [1], [0]], C
    if name == "quarter_car":
        ms, mu, ks, bs, kt = _s("ms mu ks bs kt")
        A = [[0, -1 / mu, 0, 0],
             [kt, -bs / mu, -ks, bs / ms],
             [0, 1 / mu, 0, -1 / ms],
             [0, bs / mu, ks, -bs / ms]]
        C = [[0, 0, 0, 1 / ms], [kt, 0, 0, 0], [0, bs / mu, ks, -bs / ms]]
        return ["q_kt", "p_mu", "q_ks", "p_ms"], A, [[1], [0], [0], [0]], C
    raise KeyError(name)


@pytest.mark.parametrize("name", ["series_rlc", "dc_motor_inertia", "two_mass_spring_damper",
                                  "quarter_car"])
def test_derived_equations_match_the_hand_derivation(name):
    ss = bondgraph.derive_state_space(_load(name))
    states, A, B, C = _hand(name)
    assert ss.states == states
    for got, want in ((ss.A, A), (ss.B, B), (ss.C, C)):
        assert sympy.simplify(got - sympy.Matrix(want)) == sympy.zeros(*got.shape)
    assert ss.D == sympy.zeros(*ss.D.shape)


def _tf_at(ss, s):
    A, B, C, D = ss.to_numpy()
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def test_rlc_transfer_function_is_the_textbook_one():
    m = _load("series_rlc")
    ss = bondgraph.derive_state_space(m)
    R, L, C = (m.parameters[n].value for n in ("R1", "L1", "C1"))
    for s in (1j, 10j, 100j, 3 + 40j):
        want = C * s / (L * C * s ** 2 + R * C * s + 1)
        assert _tf_at(ss, s)[0, 0] == pytest.approx(want, rel=1e-10)
    poles = np.linalg.eigvals(ss.to_numpy()[0])
    assert np.abs(poles) == pytest.approx([100.0, 100.0])          # 1/sqrt(LC)
    assert -poles.real / np.abs(poles) == pytest.approx([0.5, 0.5])  # R/2 sqrt(C/L)


def test_dc_motor_matches_ctms_transfer_function():
    ss = bondgraph.derive_state_space(_load("dc_motor_inertia"))
    for s in (0.0, 1j, 5 + 2j):
        want = 0.01 / (0.005 * s ** 2 + 0.06 * s + 0.1001)
        assert _tf_at(ss, s)[1, 0] == pytest.approx(want, rel=1e-10)


def test_two_mass_static_deflections():
    m = _load("two_mass_spring_damper")
    ss = bondgraph.derive_state_space(m)
    A, B, _, _ = ss.to_numpy()
    x = np.linalg.solve(A, -B[:, 0])          # steady state for F = 1
    k1, k2 = m.parameters["k1"].value, m.parameters["k2"].value
    assert x[ss.states.index("q_k1")] == pytest.approx(1 / k1)
    assert x[ss.states.index("q_k2")] == pytest.approx(1 / k2)
    assert x[ss.states.index("p_m1")] == pytest.approx(0, abs=1e-12)


def test_quarter_car_modes_and_road_tracking():
    m = _load("quarter_car")
    ss = bondgraph.derive_state_space(m)
    A = ss.to_numpy()[0]
    p = {k: v.value for k, v in m.parameters.items()}
    wn = sorted(np.abs(np.linalg.eigvals(A)))
    body = np.sqrt(p["ks"] * p["kt"] / (p["ks"] + p["kt"]) / p["ms"])
    hop = np.sqrt((p["ks"] + p["kt"]) / p["mu"])
    assert wn[0] == pytest.approx(body, rel=0.1) and wn[-1] == pytest.approx(hop, rel=0.1)
    # The body follows a slow road motion: |vs/vr| -> 1 as s -> 0.
    assert abs(_tf_at(ss, 1e-4j)[0, 0]) == pytest.approx(1.0, rel=1e-3)
    assert symbol("kt") in ss.A.free_symbols
