"""Observer bond graphs: derived matrices are exactly those of the observer."""
import os

import numpy as np
import pytest
import sympy

import bondgraph

from diagnosis import ObserverBank, observer_bond_graph, observer_model_text

from _diag_paper import POLES

HERE = os.path.dirname(__file__)


@pytest.fixture(scope="module")
def paper():
    model = bondgraph.load(os.path.join(HERE, "..", "models", "dc_motor_pump_tank.yaml"))
    models = {m: bondgraph.derive_state_space(model, m, states="coenergy") for m in model.modes}
    return model, models, ObserverBank(models, POLES)


@pytest.mark.parametrize("mode", ["closed", "open"])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_state_matrix_is_A_minus_LC(paper, mode, j):
    model, models, bank = paper
    L = bank.gain(mode, j)
    og = observer_bond_graph(model, mode, j, L)
    ss = bondgraph.derive_state_space(og, mode, states="coenergy")
    A0, B0, C0, D0 = models[mode].to_numpy()
    A, B, C, D = ss.to_numpy()
    assert ss.states == models[mode].states
    assert ss.inputs == models[mode].inputs + [f"{models[mode].outputs[j]}_meas"]
    np.testing.assert_allclose(A, A0 - np.outer(L, C0[j]), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(B, np.hstack([B0 - np.outer(L, D0[j]), L[:, None]]),
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(C, C0)
    # the same observer as the bank's
    F, G = bank.observer_matrices(mode, j)
    np.testing.assert_allclose(A, F, rtol=1e-12, atol=1e-9)


def test_injections_follow_the_physics(paper):
    model, _, bank = paper
    og = observer_bond_graph(model, "closed", 0, bank.gain("closed", 0))
    types = {e.name: e.type for e in og.elements.values()}
    # efforts at the I elements (on new 1-junctions), a flow at the C (on a 0-junction)
    assert types["MSe_La"] == "MSe" and types["MSe_J"] == "MSe" and types["MSf_tank"] == "MSf"
    assert types["J_La"] == "1" and types["J_J"] == "1" and types["J_tank"] == "0"
    # co-energy scaling: the effort injected at La is La * K * (i_meas - i)
    v = og.elements["MSe_La"].value
    assert sympy.Symbol("La", real=True) in v.free_symbols
    assert {s.name for s in v.free_symbols} == {"La", "K_La", "i_meas", "i"}


def test_energy_states_gain(paper):
    model, _, _ = paper
    ssE = bondgraph.derive_state_space(model, "open", states="energy")
    A, B, C, D = ssE.to_numpy()
    from diagnosis import observer_gain
    L = observer_gain(A, C[2], POLES)
    og = observer_bond_graph(model, "open", 2, L, states="energy")
    A2 = bondgraph.derive_state_space(og, "open", states="energy").to_numpy()[0]
    np.testing.assert_allclose(A2, A - np.outer(L, C[2]), rtol=1e-10, atol=1e-8)


def test_reversed_storage_bond_and_other_model():
    # a storage bond drawn toward the junction: the injection changes sign
    text = """
format: hybond/1
name: rc
parameters: {R1: {value: 2.0}, C1: {value: 0.5}}
elements:
  E: {type: Se, value: 1}
  s: {type: "1"}
  j: {type: "0"}
  R: {type: R, value: R1}
  C: {type: C, value: C1}
  v: {type: De}
bonds:
  - E -> s
  - s -> R
  - s -> j
  - C -> j
  - j -> v
"""
    model = bondgraph.loads(text)
    ss = bondgraph.derive_state_space(model, states="coenergy")
    A, B, C, D = ss.to_numpy()
    L = np.array([3.0])
    og = observer_bond_graph(model, "default", "v", L)
    A2 = bondgraph.derive_state_space(og, states="coenergy").to_numpy()[0]
    np.testing.assert_allclose(A2, A - np.outer(L, C[0]))


def test_file_round_trip_and_errors(paper, tmp_path):
    model, _, bank = paper
    text = observer_model_text(model, "open", "l", bank.gain("open", 2))
    p = tmp_path / "obs.yaml"
    p.write_text(text)
    og = bondgraph.load(str(p))
    assert og.name == "dc_motor_pump_tank_observer_open_l"
    assert list(og.modes) == ["open"] and og.automaton is None
    with pytest.raises(Exception, match="gain has 2 entries"):
        observer_model_text(model, "open", 0, [1.0, 2.0])
    with pytest.raises(Exception, match="unknown output"):
        observer_model_text(model, "open", "pressure", [1.0, 2.0, 3.0])


@pytest.mark.parametrize("name,output,dt", [("dc_motor_pump_tank.yaml", "l", None),
                                            ("dc_motor_starter.yaml", "w", 1e-3)])
def test_observer_bg_default_poles_are_the_banks(name, output, dt, tmp_path, capsys):
    # without --poles: the bank's default-pole rule over every mode, stated
    from pathlib import Path

    from bondgraph.cli import main
    from diagnosis.observers import default_pole_speed, default_poles

    path = Path(__file__).resolve().parents[1] / "models" / name
    out = tmp_path / "obs.yaml"
    args = ["observer-bg", str(path), "--output", output, "-o", str(out)]
    assert main(args + (["--dt", str(dt)] if dt else [])) == 0
    text = capsys.readouterr().out
    assert "default poles" in text and "fastest mode eigenvalue" in text
    model = bondgraph.load(str(path))
    mode = model.resolve_mode(None)
    mats = [bondgraph.derive_state_space(model, m, states="coenergy").to_numpy()[0]
            for m in model.modes]
    w0, _ = default_pole_speed(mats, dt)
    og = bondgraph.load(str(out))
    F = bondgraph.derive_state_space(og, mode, states="coenergy").to_numpy()[0]
    want = default_poles(w0, F.shape[0])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(F).real), np.sort(want.real), rtol=1e-6)
