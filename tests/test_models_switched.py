"""The bundled switched systems: derivation per mode against the hand derivation.

Each model's header states its state equations per mode (derived by hand
from the reference system) and its transfer functions. Here both are written
over the parameter symbols and compared with hybond's derivation: the
matrices in co-energy states, the transfer functions G(s) = C (sI - A)^-1 B + D
of the co-energy and of the energy derivation (G does not depend on the
choice of states, so this also checks the energy-state derivation), and the
simulated automaton against the switching facts stated in the headers.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy

import bondgraph

MODELS = Path(__file__).resolve().parent.parent / "models"
s = sympy.Symbol("s")


def _sym(names):
    return sympy.symbols(names, real=True)


def _two_tanks():
    A1, A2, R1, R13, R2 = _sym("A1 A2 R1 R13 R2")
    closed = dict(states=["e_T1", "e_T2"],
                  A=[[-1 / (A1 * R1), 0], [0, -1 / (A2 * R2)]], B=[[1 / A1], [0]],
                  C=[[1, 0], [0, 1]], D=[[0], [0]],
                  G=[[R1 / (A1 * R1 * s + 1)], [0]])
    den = (A1 * A2 * R1 * R2 * R13 * s ** 2 + (A1 * R1 * (R2 + R13) + A2 * R2 * (R1 + R13)) * s
           + R1 + R2 + R13)
    opn = dict(states=["e_T1", "e_T2"],
               A=[[-1 / (A1 * R1) - 1 / (A1 * R13), 1 / (A1 * R13)],
                  [1 / (A2 * R13), -1 / (A2 * R13) - 1 / (A2 * R2)]],
               B=[[1 / A1], [0]], C=[[1, 0], [0, 1]], D=[[0], [0]],
               G=[[R1 * (A2 * R2 * R13 * s + R2 + R13) / den], [R1 * R2 / den]])
    return {"closed": closed, "open": opn}


def _drivetrain():
    Ra, La, K, J1, b1, J2, b2 = _sym("Ra La K J1 b1 J2 b2")
    den_o = (La * s + Ra) * (J1 * s + b1) + K ** 2
    opn = dict(states=["f_La", "f_J1", "f_J2"],
               A=[[-Ra / La, -K / La, 0], [K / J1, -b1 / J1, 0], [0, 0, -b2 / J2]],
               B=[[1 / La], [0], [0]], C=sympy.eye(3).tolist(), D=[[0], [0], [0]],
               G=[[(J1 * s + b1) / den_o], [K / den_o], [0]])
    Jt, bt = J1 + J2, b1 + b2
    den_e = (La * s + Ra) * (Jt * s + bt) + K ** 2
    eng = dict(states=["f_La", "f_J1"],
               A=[[-Ra / La, -K / La], [K / Jt, -bt / Jt]],
               B=[[1 / La], [0]], C=[[1, 0], [0, 1], [0, 1]], D=[[0], [0], [0]],
               G=[[(Jt * s + bt) / den_e], [K / den_e], [K / den_e]], derivative=["J2"])
    return {"open": opn, "engaged": eng}


def _buck():
    L, RL, C, R, Rs, Rd = _sym("L RL C R Rs Rd")
    den = L * C * R * s ** 2 + (L + (Rs + RL) * R * C) * s + R + Rs + RL
    on = dict(states=["f_L", "e_C"],
              A=[[-(Rs + RL) / L, -1 / L], [1 / C, -1 / (C * R)]], B=[[1 / L], [0]],
              C=[[1, 0], [0, 1]], D=[[0], [0]],
              G=[[(R * C * s + 1) / den], [R / den]])
    off = dict(states=["f_L", "e_C"],
               A=[[-(Rd + RL) / L, -1 / L], [1 / C, -1 / (C * R)]], B=[[0], [0]],
               C=[[1, 0], [0, 1]], D=[[0], [0]], G=[[0], [0]])
    return {"on": on, "off": off}


def _starter():
    Rs, R1, R2, Ra, La, K, J, b = _sym("Rs R1 R2 Ra La K J b")
    out = {}
    for mode, Rst in (("start1", R1 + R2), ("start2", R2), ("run", 0)):
        Rtot = Rs + Rst + Ra
        den = (La * s + Rtot) * (J * s + b) + K ** 2
        out[mode] = dict(states=["f_La", "f_J"],
                         A=[[-Rtot / La, -K / La], [K / J, -b / J]], B=[[1 / La], [0]],
                         C=[[1, 0], [0, 1], [-Rs, 0], [-(Rs + Rst), 0]], D=[[0], [0], [1], [1]],
                         G=[[(J * s + b) / den], [K / den], [1 - Rs * (J * s + b) / den],
                            [1 - (Rs + Rst) * (J * s + b) / den]])
    return out


HAND = {"two_tanks_valve": _two_tanks, "drivetrain_clutch": _drivetrain,
        "buck_converter": _buck, "dc_motor_starter": _starter}
CASES = [(name, mode) for name, f in HAND.items() for mode in f()]


@pytest.fixture(scope="module")
def models():
    return {name: bondgraph.load(MODELS / f"{name}.yaml") for name in HAND}


def _zero(M) -> bool:
    # Entries are rational functions of s and the parameters: one that vanishes
    # at several random rational points is identically zero (Schwartz-Zippel),
    # and exact rational evaluation is much faster than cancelling symbolically.
    M = sympy.Matrix(M)
    syms = sorted(M.free_symbols, key=str)
    rng = np.random.default_rng(9)
    for _ in range(3):
        point = {x: sympy.Rational(int(rng.integers(1, 10 ** 6)), int(rng.integers(1, 10 ** 4)))
                 for x in syms}
        if any(v.xreplace(point) != 0 for v in M):
            return False
    return True


@pytest.mark.parametrize("name,mode", CASES, ids=[f"{n}:{m}" for n, m in CASES])
def test_mode_matches_the_hand_derivation(models, name, mode):
    want = HAND[name]()[mode]
    ss = bondgraph.derive_state_space(models[name], mode, states="coenergy")
    assert ss.states == want["states"]
    assert ss.derivative_elements == want.get("derivative", [])
    for key in "ABCD":
        assert _zero(getattr(ss, key) - sympy.Matrix(want[key])), (key, getattr(ss, key))


@pytest.mark.parametrize("name,mode", CASES, ids=[f"{n}:{m}" for n, m in CASES])
def test_transfer_function_matches_and_does_not_depend_on_the_states(models, name, mode):
    want = sympy.Matrix(HAND[name]()[mode]["G"])
    for states in ("coenergy", "energy"):
        ss = bondgraph.derive_state_space(models[name], mode, states=states)
        assert _zero(ss.transfer_function(s) - want), (states, ss.transfer_function(s))


def test_headers_state_reference_equations_and_purpose():
    for name in HAND:
        text = (MODELS / f"{name}.yaml").read_text()
        for part in ("Reference system", "Expected state equations", "Transfer function",
                     "What it exercises"):
            assert part in text, (name, part)


def test_every_switched_model_passes_check_and_has_scenarios():
    scen = MODELS / "scenarios"
    for name in HAND:
        m = bondgraph.load(MODELS / f"{name}.yaml")
        assert bondgraph.validate(m) == [] and len(m.modes) >= 2 and m.automaton is not None
        used = [p for p in scen.glob("*.yaml") if f"../{name}.yaml" in p.read_text()]
        assert len(used) >= 3, name


def test_starter_has_three_modes_even_outputs_and_feedthrough(models):
    m = models["dc_motor_starter"]
    assert len(m.modes) >= 3
    for mode in m.modes:
        ss = bondgraph.derive_state_space(m, mode, states="coenergy")
        A, B, C, D = ss.to_numpy()
        assert C.shape[0] % 2 == 0 and C.shape != (A.shape[0],) * 2 and np.any(D != 0)


# -- the switching behaviour the headers state --------------------------------------------

def test_two_tanks_valve_cycles():
    tr = bondgraph.simulate(bondgraph.load(MODELS / "two_tanks_valve.yaml"), 120.0, 0.1,
                            x0={"e_T1": 0.35})
    t = np.array([e[0] for e in tr.events])
    assert [e[1] for e in tr.events[:2]] == ["closed", "open"] and len(t) >= 6
    assert np.diff(t[::2]).mean() == pytest.approx(36.7, abs=1.0)
    assert 0.399 < tr.y[:, 0].max() <= 0.40 + 1e-9 and tr.y[:, 0].min() >= 0.30 - 1e-3


def test_drivetrain_engagement_keeps_angular_momentum(models):
    tr = bondgraph.simulate(models["drivetrain_clutch"], 1.0, 5e-4)
    (t_e, a, b), = [e for e in tr.events if e[2] == "engaged"][:1]
    assert (a, b) == ("open", "engaged")
    k = int(np.ceil(t_e / 5e-4))
    J1, J2 = 2e-3, 5e-4
    # the load was at rest: the common speed is J1 w1 / (J1 + J2) just after
    w1_before = 350.0
    assert tr.y[k, 2] == pytest.approx(tr.y[k, 1], rel=1e-9)
    assert tr.y[k, 1] == pytest.approx(J1 * w1_before / (J1 + J2), rel=2e-3)


def test_buck_switching_frequency_and_mean_output(models):
    tr = bondgraph.simulate(models["buck_converter"], 5e-3, 5e-7, x0={"f_L": 0.75, "e_C": 5.0})
    t = np.array([e[0] for e in tr.events if e[2] == "off"])
    f = 1 / np.diff(t[-10:]).mean()
    assert 4e3 < f < 8e3                          # "~5.9 kHz"
    assert tr.y[:, 0].min() > 0.7 and tr.y[:, 0].max() < 1.3     # continuous conduction
    assert tr.y[len(tr.t) // 2:, 1].mean() == pytest.approx(5.0, abs=0.05)


def test_starter_sequence(models):
    U = lambda t: np.where((t < 4.0) | (t >= 5.5), 24.0, 0.0)  # noqa: E731
    tr = bondgraph.simulate(models["dc_motor_starter"], 9.0, 1e-3, inputs={"U": U})
    assert [(a, b) for _, a, b in tr.events] == [
        ("start1", "start2"), ("start2", "run"), ("run", "start1"),
        ("start1", "start2"), ("start2", "run")]
    # the output that reads the input directly: vs = U - Rs i
    np.testing.assert_allclose(tr.y[:, 2], tr.u[:, 0] - 0.05 * tr.y[:, 0], atol=1e-9)
