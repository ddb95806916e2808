"""SCAP on minimal hand-checked bond graphs (one per diagnostic) and the paper's model."""
from __future__ import annotations

from pathlib import Path

import pytest

from bondgraph import BondGraph, Element, Mode, ModelError, assign_causality, load
from bondgraph.model import make_bonds


def bg(spec: str, bonds: str, modes: dict[str, tuple[str, ...]] | None = None) -> BondGraph:
    """``bg("U:Se j:1 R1:R", "U>j j>R1")``: elements ``name:type`` (``name:1s`` is a
    switched 1-junction), bonds ``tail>head``."""
    elements = []
    for item in spec.split():
        name, kind = item.split(":")
        elements.append(Element(name, kind.rstrip("s"), switch=kind.endswith("s")))
    pairs = [tuple(p.split(">")) for p in bonds.split()]
    return BondGraph("t", elements, make_bonds(pairs),
                     modes=[Mode(k, v) for k, v in (modes or {}).items()])


ROOT = Path(__file__).resolve().parent.parent


def paper() -> BondGraph:
    """The paper's model as shipped in models/ (bond numbers as in Figures 6, 7)."""
    return load(ROOT / "models" / "dc_motor_pump_tank.yaml")


def paper_by_hand() -> BondGraph:
    return bg("U:Se j_el:1 Ra:R La:I motor:GY j_mech:1 J:I fr:R pump:TF j_hyd:0 tank:C "
              "valve:1s Rh:R i:Df omega:Df l:De",
              "U>j_el j_el>La j_el>Ra j_el>motor motor>j_mech j_mech>J j_mech>fr "
              "j_mech>pump pump>j_hyd j_hyd>tank j_hyd>valve valve>Rh j_el>i "
              "j_mech>omega j_hyd>l",
              modes={"closed": ("valve",), "open": ()})


def codes(result) -> list[str]:
    return [d.code for d in result.diagnostics]


# -- the paper's model (Abboudi & Belmajdoub 2021, Figures 6 and 7) ---------
@pytest.mark.parametrize("mode", ["closed", "open"])
def test_paper_model_all_integral(mode):
    r = assign_causality(paper(), mode)
    assert r.mode == mode
    assert r.states == ["La", "J", "tank"]
    assert r.derivative == [] and r.algebraic_loops == [] and r.diagnostics == []
    assert r.ok
    # Hand-drawn strokes of Figure 6: Se imposes effort on the electrical
    # 1-junction, La sets the current, the GY turns it into the torque on the
    # mechanical junction where J sets the speed, the TF passes the speed to
    # the pump flow, the tank sets the level.
    expect = {"b1": "j_el", "b2": "La", "b3": "j_el", "b4": "j_el", "b5": "j_mech",
              "b6": "J", "b7": "j_mech", "b8": "j_mech", "b9": "pump", "b10": "j_hyd",
              "b11": "valve", "b13": "j_el", "b14": "j_mech", "b15": "l"}
    assert {k: v for k, v in r.strokes.items() if k != "b12"} == expect
    # Closed valve: the off 1-junction imposes zero flow on Rh, which answers
    # with its effort; open: the level drives Rh, which answers with the flow.
    assert r.strokes["b12"] == ("valve" if mode == "closed" else "Rh")
    assert r.off == (frozenset({"valve"}) if mode == "closed" else frozenset())


def test_paper_model_file_matches_the_hand_built_graph():
    for mode in ("closed", "open"):
        a, b = assign_causality(paper(), mode), assign_causality(paper_by_hand(), mode)
        assert (a.strokes, a.states, a.diagnostics) == (b.strokes, b.states, b.diagnostics)


def test_default_mode_and_unknown_mode():
    assert assign_causality(paper()).mode == "closed"           # the automaton's initial
    assert assign_causality(paper_by_hand()).mode == "closed"   # no automaton: the first
    with pytest.raises(ModelError, match="unknown mode"):
        assign_causality(paper(), "ajar")


def test_effort_setter_helper():
    m = paper()
    r = assign_causality(m, "open")
    assert r.effort_setter("b1", m) == "U"
    assert r.effort_setter(m.bond("b6"), m) == "j_mech"


# -- storage ----------------------------------------------------------------
def test_two_capacitors_on_one_0_junction():
    r = assign_causality(bg("U:Se j:1 R1:R j0:0 C1:C C2:C", "U>j j>R1 j>j0 j0>C1 j0>C2"))
    assert r.states == ["C1"] and r.derivative == ["C2"]
    assert r.strokes["b5"] == "C2"          # C2 receives the effort of C1
    (d,) = r.diagnostics
    assert (d.code, d.severity) == ("C201", "warning")
    assert d.elements == ("C2", "C1") and d.bonds == ("b5",)
    assert "C:C1" in d.message and "derivative" in d.message
    assert r.ok


def test_two_inertias_on_one_1_junction():
    r = assign_causality(bg("U:Se j:1 I1:I I2:I R1:R", "U>j j>I1 j>I2 j>R1"))
    assert r.states == ["I1"] and r.derivative == ["I2"]
    assert r.strokes["b3"] == "j"           # I2 receives the flow of I1
    (d,) = r.diagnostics
    assert d.code == "C201" and d.elements == ("I2", "I1")


def test_capacitor_on_an_effort_source_depends_on_it():
    r = assign_causality(bg("U:Se j:0 C1:C", "U>j j>C1"))
    assert r.derivative == ["C1"] and r.states == []
    (d,) = r.diagnostics
    assert d.code == "C201" and d.elements == ("C1", "U") and "Se:U" in d.message


def test_derivative_dependency_through_transformer_and_resistor_network():
    # I2 sits on a 1-junction whose flow is set through a TF by I1.
    r = assign_causality(bg("U:Se a:1 I1:I R1:R t:TF b:1 I2:I",
                            "U>a a>I1 a>R1 a>t t>b b>I2"))
    assert r.states == ["I1"] and r.derivative == ["I2"]
    assert r.diagnostics[0].elements == ("I2", "I1")


# -- algebraic loops --------------------------------------------------------
def test_se_1_se_chain_zero_one_two_resistors():
    # zero R: nothing sets the common flow of the two effort sources
    r0 = assign_causality(bg("U1:Se j:1 U2:Se", "U1>j j>U2"))
    assert codes(r0) == ["C104"] and not r0.ok
    assert r0.diagnostics[0].elements == ("j", "U1", "U2")
    # one R sets the flow: f = (U1 - U2) / R
    r1 = assign_causality(bg("U1:Se j:1 R1:R U2:Se", "U1>j j>R1 j>U2"))
    assert r1.diagnostics == [] and r1.strokes["b2"] == "R1"
    # two R: each computes from the other -> algebraic loop
    r2 = assign_causality(bg("U1:Se j:1 R1:R R2:R U2:Se", "U1>j j>R1 j>R2 j>U2"))
    assert codes(r2) == ["C202"] and r2.ok
    (loop,) = r2.algebraic_loops
    assert loop.resistors == ("R1", "R2") and set(loop.bonds) == {"b2", "b3"}
    assert r2.diagnostics[0].severity == "warning"
    assert "R:R1" in r2.diagnostics[0].message and "R:R2" in r2.diagnostics[0].message


def test_resistive_divider_loop_se_0_r_1_r():
    # Se -1- R1 ; 1 -> 0 ; 0 - R2, R3 : the parallel R's fix the 0-junction
    # effort only together with R1.
    r = assign_causality(bg("U:Se a:1 R1:R b:0 R2:R R3:R", "U>a a>R1 a>b b>R2 b>R3"))
    (loop,) = r.algebraic_loops
    assert loop.resistors == ("R1", "R2", "R3")
    assert codes(r) == ["C202"]


def test_wheatstone_bridge_has_one_loop_with_the_five_resistors():
    # Se feeding a bridge of R1..R4 with R5 across the middle (effort nodes
    # as 0-junctions, branch currents as 1-junctions, ground node removed).
    m = bg("U:Se s:1 a:0 b:0 c:0 ja:1 R1:R jb:1 R2:R jm:1 R5:R jc:1 R3:R jd:1 R4:R",
           "U>s s>a a>ja ja>R1 ja>b a>jb jb>R2 jb>c b>jm jm>R5 jm>c b>jc jc>R3 c>jd jd>R4")
    r = assign_causality(m)
    assert r.derivative == [] and all(d.code == "C202" for d in r.diagnostics)
    assert len(r.algebraic_loops) == 1
    assert set(r.algebraic_loops[0].resistors) == {"R1", "R2", "R3", "R4", "R5"}


def test_resistor_with_forced_causality_is_no_loop():
    r = assign_causality(bg("U:Se j:1 R1:R R2:R I1:I", "U>j j>R1 j>R2 j>I1"))
    assert r.diagnostics == [] and r.algebraic_loops == []


# -- conflicts --------------------------------------------------------------
def test_two_effort_sources_on_one_0_junction():
    r = assign_causality(bg("U1:Se j:0 U2:Se C1:C", "U1>j U2>j j>C1"))
    assert codes(r).count("C101") == 1 and not r.ok
    d = next(d for d in r.diagnostics if d.code == "C101")
    assert d.elements[:3] == ("j", "U1", "U2") and set(d.bonds) == {"b1", "b2"}
    assert d.hint and "Se:U1" in d.message and "Se:U2" in d.message
    assert r.derivative == ["C1"]           # C1 still sees a fixed effort
    assert set(r.strokes) == {"b1", "b2", "b3"}


def test_two_flow_sources_on_one_1_junction():
    r = assign_causality(bg("F1:Sf j:1 F2:Sf R1:R", "F1>j F2>j j>R1"))
    assert codes(r) == ["C102"]
    assert r.diagnostics[0].elements[:3] == ("j", "F1", "F2")


def test_conflict_through_a_transformer_chain():
    # U1's effort reaches the 0-junction through two TFs, U2 imposes it directly.
    r = assign_causality(bg("U1:Se t1:TF t2:TF j:0 U2:Se R1:R",
                            "U1>t1 t1>t2 t2>j U2>j j>R1"))
    (d,) = r.diagnostics
    assert d.code == "C101"
    assert "through TF:t2, TF:t1" in d.message
    assert set(d.elements) == {"j", "U1", "U2", "t1", "t2"}


def test_conflict_through_a_gyrator_at_1_junction():
    # Se through a GY is a flow source: two flow setters on one 1-junction.
    r = assign_causality(bg("U:Se g:GY j:1 F:Sf R1:R", "U>g g>j F>j j>R1"))
    assert codes(r) == ["C102"] and "GY:g" in r.diagnostics[0].message


def test_under_determined_0_junction():
    r = assign_causality(bg("F1:Sf j:0 F2:Sf", "F1>j j>F2"))
    assert codes(r) == ["C103"]


def test_junctions_overdetermined_through_two_ports():
    # Two junctions whose efforts are both fixed, joined by a TF: the conflict
    # shows at the junction reached second, naming the TF path.
    r = assign_causality(bg("U1:Se a:0 t:TF b:0 U2:Se", "U1>a a>t t>b U2>b"))
    assert codes(r) == ["C101"] and "through TF:t" in r.diagnostics[0].message
    # Effort fixed on one side, flow on the other of a GY: two flow setters.
    r = assign_causality(bg("U1:Se a:0 g:GY b:1 F:Sf", "U1>a a>g g>b F>b"))
    # Which of the two junctions reports it depends on propagation order.
    assert codes(r) in (["C101"], ["C102"]) and "through GY:g" in r.diagnostics[0].message


def test_two_port_conflict():
    # A TF across two bonds of the same 0-junction gets the junction's effort
    # on both sides.
    r = assign_causality(bg("U:Se a:0 t:TF", "U>a a>t t>a"))
    assert codes(r) == ["C105"] and r.diagnostics[0].elements[0] == "t"
    assert "effort imposed on both sides" in r.diagnostics[0].message


def test_sources_fighting_through_a_two_port():
    r = assign_causality(bg("U1:Se t:TF U2:Se", "U1>t t>U2"))
    assert codes(r) == ["C106"] and "through TF:t" in r.diagnostics[0].message
    assert r.diagnostics[0].elements == ("U2", "U1", "t")
    r = assign_causality(bg("U:Se g:GY F:Sf", "U>g g>F"))
    assert codes(r) == ["C106"] and "GY:g" in r.diagnostics[0].message
    r = assign_causality(bg("U:Se g:GY U2:Se", "U>g g>U2"))   # GY turns e into f: fine
    assert r.diagnostics == []


def test_source_against_source():
    r = assign_causality(bg("U1:Se U2:Se", "U1>U2"))
    assert codes(r) == ["C106"] and set(r.diagnostics[0].elements) == {"U1", "U2"}
    r = assign_causality(bg("U:Se F:Sf", "U>F"))        # consistent: Se sets e, Sf sets f
    assert r.diagnostics == [] and r.strokes["b1"] == "F"


def test_source_shorted_by_off_switched_junction():
    m = bg("U:Se v:0s C1:C", "U>v v>C1", modes={"on": (), "off": ("v",)})
    on, off = assign_causality(m, "on"), assign_causality(m, "off")
    assert codes(on) == ["C201"]            # C1 on the source: dependent, not wrong
    # Off, the junction also freezes C1 at zero effort (derivative causality).
    assert codes(off) == ["C107", "C201"] and not off.ok
    d = off.diagnostics[0]
    assert d.elements[:2] == ("U", "v") and "off 0-junction v" in d.message
    assert off.diagnostics[1].elements == ("C1", "v")
    # An effort source on an off 1-junction just sees zero flow: fine.
    m = bg("U:Se v:1s R1:R", "U>v v>R1", modes={"off": ("v",)})
    assert assign_causality(m).diagnostics == []


def test_source_shorted_through_a_junction_by_off_switch():
    # U sets the effort of j, the off 0-junction v imposes zero effort on j too.
    m = bg("U:Se j:0 v:0s R1:R", "U>j j>v v>R1", modes={"off": ("v",), "on": ()})
    assert codes(assign_causality(m, "off")) == ["C107"]
    assert assign_causality(m, "on").diagnostics == []


def test_wrong_number_of_bonds():
    r = assign_causality(bg("U:Se j:1 R1:R C1:C", "U>j j>R1 R1>C1 j>C1"))
    assert [d.code for d in r.diagnostics if d.code == "C108"] == ["C108", "C108"]
    r = assign_causality(bg("U:Se t:TF", "U>t"))
    assert codes(r) == ["C108"]


# -- detectors --------------------------------------------------------------
def test_detector_strokes():
    r = assign_causality(bg("U:Se j:1 R1:R f:Df k:0 C1:C e:De",
                            "U>j j>R1 j>k k>C1 j>f k>e"))
    assert r.strokes["b5"] == "j"           # Df: stroke at the junction end
    assert r.strokes["b6"] == "e"           # De receives the effort
    assert r.states == ["C1"] and r.diagnostics == []


def test_every_bond_has_a_stroke_even_in_junction_structure_loops():
    # Two bonds between the same pair of junctions: a loop of the junction
    # structure that only step 4 can close.
    m = BondGraph("loop", [Element("U", "Se"), Element("a", "1"), Element("b", "0"),
                           Element("R1", "R"), Element("C1", "C")],
                  make_bonds([("U", "a"), ("a", "b"), ("a", "b"), ("b", "C1"), ("a", "R1")]))
    r = assign_causality(m)
    assert set(r.strokes) == {"b1", "b2", "b3", "b4", "b5"}
    assert r.states == ["C1"]


def test_junction_structure_loop_is_one_loop():
    # Two TFs in parallel between a 0- and a 1-junction: efforts and flows of
    # the loop form two cycles over the same bonds, reported as one loop.
    r = assign_causality(bg("a:0 b:1 t1:TF t2:TF", "a>t1 t1>b a>t2 t2>b"))
    (loop,) = r.algebraic_loops
    assert loop.resistors == () and loop.bonds == ("b1", "b2", "b3", "b4")
    (d,) = r.diagnostics
    assert d.code == "C202" and "junction structure" in d.message and r.ok


def test_off_junctions_agreeing_on_a_zero_are_no_conflict():
    # Two adjacent off 0-junctions both impose zero effort on their common
    # bond; two off 0-junctions both impose zero effort on the 0-junction j.
    m = bg("a:0s b:0s R1:R R2:R", "a>b a>R1 b>R2", modes={"off": ("a", "b")})
    r = assign_causality(m)
    assert r.ok and r.diagnostics == []
    m = bg("v1:0s j:0 v2:0s R1:R R2:R C1:C",
           "v1>j j>v2 v1>R1 v2>R2 j>C1", modes={"off": ("v1", "v2")})
    r = assign_causality(m)
    assert r.ok and [d.code for d in r.diagnostics] == ["C201"]   # C1 frozen at zero
    # ... but a source meeting an off junction's zero is shorted.
    m = bg("U:Se j:0 v:0s R1:R", "U>j j>v v>R1", modes={"off": ("v",)})
    assert [d.code for d in assign_causality(m).diagnostics] == ["C107"]


def test_strokes_behave_as_the_dict_they_build():
    # CausalityResult.strokes from assign_causality is a Strokes (a dict made
    # on first read): a mapping equal to that dict, mutable, pickled and
    # copied as a plain dict.
    import pickle

    from bondgraph.causality_result import Strokes

    m = BondGraph("rc", [Element("U", "Se"), Element("j", "1"), Element("R1", "R"),
                         Element("j0", "0"), Element("C1", "C"), Element("v", "De")],
                  make_bonds([("U", "j"), ("j", "R1"), ("j", "j0"), ("j0", "C1"), ("j0", "v")]))
    r = assign_causality(m)
    want = {"b1": "j", "b2": "R1", "b3": "j", "b4": "j0", "b5": "v"}
    assert isinstance(r.strokes, Strokes) and len(r.strokes) == 5
    assert r.strokes == want and want == r.strokes and not r.strokes != want
    assert repr(r.strokes) == repr(want) and list(r.strokes.items()) == list(want.items())
    assert "b5" in r.strokes and r.strokes.get("b9") is None and r.strokes["b4"] == "j0"
    assert type(r.strokes.copy()) is dict and pickle.loads(pickle.dumps(r.strokes)) == want
    assert r.effort_setter("b1", m) == "U"
    del r.strokes["b5"]
    r.strokes["b1"] = "U"
    assert len(r.strokes) == 4 and "b5" not in r.strokes
    assert dict(r.strokes) == {"b1": "U", "b2": "R1", "b3": "j", "b4": "j0"}
