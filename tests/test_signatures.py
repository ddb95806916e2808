"""Fault signatures: structure (bond graph) against hand derivations, the derived
model's numbers and faultdiagnosistoolbox, on several plants."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import bondgraph
from bondgraph import signatures as S
from bondgraph.cli import main
from diagnosis.signatures import SignatureError, fault_signatures

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
BUNDLED = ["dc_motor_pump_tank", "series_rlc", "two_mass_spring_damper", "quarter_car",
           "dc_motor_inertia", "buck_converter", "dc_motor_starter", "drivetrain_clutch"]

# Two tanks joined by a switched valve (pipe resistance Rv), drain Ro from tank 2.
TWO_TANKS = """
format: hybond/1
name: two_tanks_test
parameters:
  A1: {value: 1}
  A2: {value: 0.5}
  R12: {value: 2}
  R2: {value: 3}
  Q: {value: 1}
elements:
  Qin: {type: Sf, value: Q}
  j1: {type: "0"}
  T1: {type: C, value: A1}
  v: {type: "1", switch: true}
  Rv: {type: R, value: R12}
  j2: {type: "0"}
  T2: {type: C, value: A2}
  Ro: {type: R, value: R2}
  h1: {type: De}
  h2: {type: De}
bonds:
  - Qin -> j1
  - j1 -> T1
  - j1 -> v
  - v -> Rv
  - v -> j2
  - j2 -> T2
  - j2 -> Ro
  - j1 -> h1
  - j2 -> h2
modes:
  closed: {off: [v]}
  open: {}
"""


def load(name):
    return bondgraph.load(MODELS / f"{name}.yaml")


def two_tanks():
    return bondgraph.loads(TWO_TANKS)


def names(model):
    return [f.name for f in S.fault_candidates(model)]


def test_candidates_cover_every_class():
    m = load("dc_motor_pump_tank")
    got = names(m)
    assert got[:3] == ["sensor:i", "sensor:omega", "sensor:l"]
    assert "actuator:U" in got and "switch:valve" in got
    comps = [n for n in got if n.startswith("component:")]
    assert comps == ["component:" + e for e in ("Ra", "La", "motor", "J", "fr", "pump", "tank", "Rh")]
    par = {f.target: f.parameter for f in S.fault_candidates(load("two_mass_spring_damper"))}
    assert par["k1"] == "k1"        # C of value 1/k1: its one parameter


def test_paper_system_hand_derived():
    """The ARRs of the paper's system at its three junctions (Djeziri et al.'s FSM):
    electrical {U, Ra, La, motor; i, omega}, mechanical {motor, J, fr, pump; i, omega, l},
    hydraulic {pump, tank, valve, Rh (open only); omega, l}."""
    m = load("dc_motor_pump_tank")
    nm = names(m)
    for mode, extra in (("closed", []), ("open", ["component:Rh"])):
        sm = S.structural_model(m, mode)
        det = S.detectable(sm)
        assert [n for n, d in zip(nm, det) if not d] == ([] if extra else ["component:Rh"])
        got = S.groups(S.isolability(sm), nm, det)
        assert got == [["actuator:U", "component:Ra", "component:La"],
                       ["component:J", "component:fr"],
                       ["component:tank"] + extra + ["switch:valve"]]
        # single-output residuals: sensors on their own output, all else on every output
        R = S.reachability(m, mode)
        assert np.array_equal(R[:3], np.eye(3, dtype=bool))
        for k, n in enumerate(nm[3:], start=3):
            assert R[k].all() == (n != "component:Rh" or mode == "open"), n
            if n == "component:Rh" and mode == "closed":
                assert not R[k].any()


def test_two_tanks_hand_derived():
    """Closed: two independent tanks, ARR1 {Qin, T1, h1, v}, ARR2 {T2, Ro, h2, v}, and the
    total mass balance without v; the pipe Rv carries no flow. Open: ARR1 {Qin, T1, Rv, v,
    h1, h2}, ARR2 {Rv, v, T2, Ro, h1, h2}, the two combinations without h1 or h2 and the
    total mass balance {Qin, T1, T2, Ro, h1, h2} without the pipe."""
    m = two_tanks()
    nm = names(m)
    sm = S.structural_model(m, "closed")
    det = S.detectable(sm)
    assert [n for n, d in zip(nm, det) if not d] == ["component:Rv"]
    assert S.groups(S.isolability(sm), nm, det) == [
        ["sensor:h1", "actuator:Qin", "component:T1"], ["sensor:h2", "component:T2", "component:Ro"]]
    sm = S.structural_model(m, "open")
    im = S.isolability(sm)
    assert S.groups(im, nm) == [["actuator:Qin", "component:T1"], ["component:T2", "component:Ro"]]
    h1, rv = nm.index("sensor:h1"), nm.index("component:Rv")
    assert im[h1, rv] == 0 and im[rv, h1] == 0       # mass balance / ARR without h1
    assert S.reachability(m, "closed")[nm.index("actuator:Qin")].tolist() == [True, False]
    assert S.reachability(m, "open")[nm.index("actuator:Qin")].tolist() == [True, True]


@pytest.mark.parametrize("name", BUNDLED)
def test_structure_agrees_with_the_derived_model(name):
    m = load(name)
    fs = fault_signatures(m)
    for mode, ms in fs.modes.items():
        # only a switch whose flipped mode has another state set (a clutch engaging puts
        # an inertia in derivative causality) or a causal conflict goes unchecked
        assert all(c or f.kind == "switch" for f, c in zip(fs.faults, ms.checked)), mode
        assert ms.mismatches == [], (mode, ms.mismatches)
        assert np.array_equal(ms.structural, ms.transfer)
        assert np.array_equal(ms.structural_isolability, ms.isolability)


def test_numbers_catch_what_the_structure_cannot():
    # a zero motor constant cuts the electrical side off: the paths exist, the transfer is 0
    fs = fault_signatures(load("dc_motor_pump_tank"), parameters={"k": 0.0})
    mm = fs.modes["closed"].mismatches
    assert any("actuator:U has a causal path to omega but its transfer to omega is zero" in s
               for s in mm)
    # a valve stuck closed acts like its pipe resistance going up: one direction
    fs = fault_signatures(two_tanks())
    assert ["component:Rv", "switch:v"] in fs.groups("open")
    assert any("switch:v is structurally isolable from component:Rv" in s
               for s in fs.modes["open"].mismatches)


def test_state_space_only_and_gos():
    m = load("dc_motor_pump_tank")
    ss = {md: bondgraph.derive_state_space(m, md, states="coenergy") for md in m.modes}
    fs = fault_signatures(ss)
    assert fs.fault_names[:4] == ["sensor:i", "sensor:omega", "sensor:l", "actuator:U"]
    assert "component:Rh" in fs.fault_names and fs.modes["closed"].structural is None
    ABCD = {md: s.to_numpy() for md, s in ss.items()}
    fs2 = fault_signatures(ABCD, scheme="gos")
    r = fs2.modes["open"].residuals
    assert r[0].tolist() == [False, True, True]          # sensor i: every O_ij but j = i
    assert r[3].tolist() == [True, True, True]           # actuator: every residual
    with pytest.raises(SignatureError):
        fault_signatures(ABCD, scheme="nope")


def test_sensor_placement():
    m = load("dc_motor_pump_tank")
    sm = S.structural_model(m, "closed")
    split = S.splitting_sensors(sm, ["component:J", "component:fr"], S.sensor_candidates(m))
    labels = [c.label for c, n in split]
    # measuring the torque on the inertia or on the friction separates J from fr
    assert labels[:2] == ["effort of bond b6 (j_mech -> J)", "effort of bond b7 (j_mech -> fr)"]
    # already measured quantities are never proposed
    assert all("j_mech" not in c.label or "effort" in c.label for c in S.sensor_candidates(m))
    assert not any(c.variable == "e:b10" for c in S.sensor_candidates(m))


fdt = None


@pytest.mark.parametrize("name", BUNDLED + ["two_tanks", "two_tanks_valve"])
def test_against_faultdiagnosistoolbox(name):
    global fdt
    fdt = pytest.importorskip("faultdiagnosistoolbox")
    m = two_tanks() if name == "two_tanks" else load(name)
    nm = names(m)
    for mode in m.modes:
        sm = S.structural_model(m, mode)
        dm = fdt.DiagnosisModel({"type": "MatrixStruc", "X": sm.X, "F": sm.F, "Z": sm.Z,
                                 "x": list(sm.unknowns), "f": nm, "z": list(sm.known)})
        assert np.array_equal(S.isolability(sm), dm.IsolabilityAnalysis()), mode
        df, ndf = dm.DetectabilityAnalysis()
        det = S.detectable(sm)
        assert sorted(df) == sorted(n for n, d in zip(nm, det) if d)


def test_analyze_cli(capsys):
    path = str(MODELS / "dc_motor_pump_tank.yaml")
    assert main(["analyze", path]) == 0
    out = capsys.readouterr().out
    assert "cannot tell apart: actuator:U, component:Ra, component:La" in out
    assert f"{path}:40:3: F102 info: component:Rh cannot be detected in mode closed" in out
    assert "F201 warning: cannot tell apart component:J, component:fr in any mode" in out
    assert main(["analyze", path, "--strict"]) == 1
    capsys.readouterr()
    assert main(["analyze", path, "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    f = d["files"][0]
    assert f["modes"]["closed"]["undetectable"] == ["component:Rh"]
    assert f["modes"]["open"]["residuals"]["sensor:l"] == ["l"]
    assert ["component:J", "component:fr"] in f["across_modes"]["groups"]
    assert any("b6" in s for s in f["sensors"]["component:J, component:fr"])


def test_analyze_cli_invalid(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: hybond/1\nname: x\nelements: {R1: {type: Q}}\n")
    assert main(["analyze", str(bad)]) == 2
    assert "bad.yaml:3" in capsys.readouterr().err
