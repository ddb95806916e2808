"""Rendered drawings (:func:`bondgraph.draw.draw`): readability measured on the
rendered text extents, and the meaning of every mark (barb, stroke, arrow,
colours) checked against hand-derived causality of the paper's model."""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

import bondgraph
from bondgraph.causality_result import CausalityResult, Diagnostic
from bondgraph.draw import DRAWING_FORMATS, bond_label, draw, save_drawing
from bondgraph.errors import HybondError, ModelError
from bondgraph.model import BondGraph, Bond, Element

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted((ROOT / "models").glob("*.yaml"))
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"

# Causal strokes of the paper's model worked out by hand (Figures 6 and 7:
# all storage in integral causality). Stroke = element receiving the effort.
#   j_el (1): flow set by La, so b2's stroke is at La, every other at j_el.
#   motor (GY): flow in on both sides, strokes at the junctions (b4, b5).
#   j_mech (1): flow set by J.  pump (TF): flow in on b8, so effort in on b9.
#   j_hyd (0): effort set by tank, so b10 at j_hyd, every other away from it.
#   valve (1) on: flow set by Rh (b12 at Rh); off: zero-flow source, both at valve.
HAND_STROKES = {"b1": "j_el", "b2": "La", "b3": "j_el", "b4": "j_el", "b5": "j_mech",
                "b6": "J", "b7": "j_mech", "b8": "j_mech", "b9": "pump", "b10": "j_hyd",
                "b11": "valve", "b12": "Rh", "b13": "j_el", "b14": "j_mech", "b15": "l"}


def hand_causality(mode: str) -> CausalityResult:
    strokes = dict(HAND_STROKES)
    if mode == "closed":
        strokes["b12"] = "valve"
    return CausalityResult(mode, strokes, states=["La", "J", "tank"],
                           off=frozenset({"valve"}) if mode == "closed" else frozenset())


@pytest.fixture(scope="module")
def paper():
    return bondgraph.load(PAPER)


# -- helpers on rendered artists ----------------------------------------------
def by_gid(fig: Figure, prefix: str) -> dict:
    ax = fig.axes[0]
    out = {}
    for a in list(ax.texts) + list(ax.lines) + list(ax.patches):
        gid = a.get_gid() or ""
        if gid.startswith(prefix):
            out[gid[len(prefix):]] = a
    return out


def display_boxes(fig: Figure) -> list:
    renderer = fig.canvas.get_renderer()
    return [(t.get_gid(), t.get_window_extent(renderer)) for t in fig.axes[0].texts]


def display_segments(fig: Figure, artist) -> list:
    ax = fig.axes[0]
    if isinstance(artist, Line2D):
        pts = ax.transData.transform(artist.get_xydata())
    else:
        pts = ax.transData.transform(artist.get_xy())
    return list(zip(pts[:-1], pts[1:]))


def box_hits_segment(box, p, q, shrink=0.5, steps=100) -> bool:
    x0, y0, x1, y1 = box.x0 + shrink, box.y0 + shrink, box.x1 - shrink, box.y1 - shrink
    for k in range(steps + 1):
        t = k / steps
        x, y = p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])
        if x0 < x < x1 and y0 < y < y1:
            return True
    return False


def _orient(p, q, r):
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def proper_cross(p1, p2, q1, q2, eps=1e-6) -> bool:
    d1, d2 = _orient(q1, q2, p1), _orient(q1, q2, p2)
    d3, d4 = _orient(p1, p2, q1), _orient(p1, p2, q2)
    return d1 * d2 < -eps and d3 * d4 < -eps


def model_modes():
    for path in BUNDLED:
        for mode in bondgraph.load(path).modes:
            yield pytest.param(path, mode, id=f"{path.stem}-{mode}")


# -- readability of every bundled model, every mode ---------------------------
@pytest.mark.parametrize("path,mode", list(model_modes()))
def test_bundled_drawing_is_readable(path, mode):
    """No two texts overlap; no mark runs through any text; no two bonds cross."""
    model = bondgraph.load(path)
    fig = draw(model, mode)
    fig.canvas.draw()
    boxes = display_boxes(fig)
    assert len(boxes) >= len(model.elements) + len(model.bonds)
    for (g1, b1), (g2, b2) in itertools.combinations(boxes, 2):
        assert not b1.overlaps(b2) or \
            min(b1.x1, b2.x1) - max(b1.x0, b2.x0) < 0.5 or \
            min(b1.y1, b2.y1) - max(b1.y0, b2.y0) < 0.5, f"{g1} overlaps {g2}"
    marks = {**by_gid(fig, "bond:"), **{f"barb:{k}": v for k, v in by_gid(fig, "barb:").items()},
             **{f"stroke:{k}": v for k, v in by_gid(fig, "stroke:").items()}}
    for name, artist in marks.items():
        for p, q in display_segments(fig, artist):
            for gid, box in boxes:
                assert not box_hits_segment(box, p, q), f"{name} runs through {gid}"
    bonds = by_gid(fig, "bond:")
    assert set(bonds) == {b.name for b in model.bonds}
    for (n1, l1), (n2, l2) in itertools.combinations(bonds.items(), 2):
        (p1, p2), = display_segments(fig, l1)
        (q1, q2), = display_segments(fig, l2)
        assert not proper_cross(p1, p2, q1, q2), f"bonds {n1} and {n2} cross"


# -- what the marks mean --------------------------------------------------------
def _data_ends(line: Line2D):
    (x0, y0), (x1, y1) = line.get_xydata()
    return (x0, y0), (x1, y1)


@pytest.mark.parametrize("mode", ["closed", "open"])
def test_strokes_sit_at_the_element_receiving_effort(paper, mode):
    fig = draw(paper, mode, causality=hand_causality(mode))
    bonds, strokes = by_gid(fig, "bond:"), by_gid(fig, "stroke:")
    labels = by_gid(fig, "element:")
    assert set(strokes) == set(HAND_STROKES)
    for b in paper.bonds:
        a, z = _data_ends(bonds[b.name])  # drawn tail -> head
        sx, sy = map(float, strokes[b.name].get_xydata().mean(axis=0))
        at = hand_causality(mode).strokes[b.name]
        expected = z if at == b.head else a
        assert math.dist((sx, sy), expected) < 1e-9, b.name
        # ...and that end is the one next to the stroke element's label.
        near = labels[at].get_position()
        far = labels[b.other(at)].get_position()
        assert math.dist(expected, near) < math.dist(expected, far)
        # The stroke is perpendicular to the bond.
        (p, q) = strokes[b.name].get_xydata()
        dot = (q[0] - p[0]) * (z[0] - a[0]) + (q[1] - p[1]) * (z[1] - a[1])
        assert abs(dot) < 1e-9


def test_scap_agrees_with_the_hand_strokes(paper):
    for mode in ("closed", "open"):
        assert bondgraph.assign_causality(paper, mode).strokes == hand_causality(mode).strokes


def test_half_arrow_at_head_on_the_left_and_full_arrow_for_detectors(paper):
    fig = draw(paper, "open", causality=hand_causality("open"))
    bonds, barbs = by_gid(fig, "bond:"), by_gid(fig, "barb:")
    for b in paper.bonds:
        a, z = _data_ends(bonds[b.name])
        barb = barbs[b.name]
        if paper.elements[b.head].is_detector:
            assert isinstance(barb, Polygon)
            tip = barb.get_xy()[0]
            assert math.dist(tip, z) < 1e-9
            assert barb.get_facecolor()[3] == 1.0  # filled: an activated bond
        else:
            assert isinstance(barb, Line2D)
            (tx, ty), (bx, by) = barb.get_xydata()
            assert math.dist((tx, ty), z) < 1e-9
            # The barb's free end is behind the head and on the left of the power direction.
            ux, uy = z[0] - a[0], z[1] - a[1]
            assert (bx - tx) * ux + (by - ty) * uy < 0
            assert ux * (by - ty) - uy * (bx - tx) > 0


def test_off_junction_is_grey_and_its_bonds_dashed(paper):
    closed = draw(paper, "closed", causality=hand_causality("closed"))
    opened = draw(paper, "open", causality=hand_causality("open"))
    cb, ob = by_gid(closed, "bond:"), by_gid(opened, "bond:")
    for name in ("b11", "b12"):  # j_hyd -> valve, valve -> Rh
        assert cb[name].get_linestyle() == "--"
        assert cb[name].get_color() == "#9a9a9a"
        assert ob[name].get_linestyle() == "-"
        assert ob[name].get_color() == "black"
    assert all(cb[b].get_linestyle() == "-" for b in cb if b not in ("b11", "b12"))
    cl, ol = by_gid(closed, "element:"), by_gid(opened, "element:")
    assert cl["valve"].get_text() == "1s" and cl["Rh"].get_color() == "#9a9a9a"
    assert cl["j_hyd"].get_color() == "black"  # still alive through tank and pump
    assert ol["Rh"].get_color() == "black"
    assert by_gid(closed, "sublabel:")["valve"].get_text() == "valve (off)"
    assert by_gid(opened, "sublabel:")["valve"].get_text() == "valve (on)"
    assert "valve off" in by_gid(closed, "title")[""].get_text()


def test_diagnostics_are_coloured(paper):
    res = hand_causality("open")
    res.diagnostics = [Diagnostic("C101", "error", "conflict", elements=("U", "j_el"),
                                  bonds=("b1",)),
                       Diagnostic("C201", "warning", "derivative causality", elements=("J",),
                                  bonds=("b6",))]
    fig = draw(paper, "open", causality=res)
    labels, bonds, strokes = by_gid(fig, "element:"), by_gid(fig, "bond:"), by_gid(fig, "stroke:")
    assert labels["U"].get_color() == labels["j_el"].get_color() == "#d62728"
    assert bonds["b1"].get_color() == strokes["b1"].get_color() == "#d62728"
    assert labels["J"].get_color() == bonds["b6"].get_color() == "#e67e00"
    assert labels["Ra"].get_color() == bonds["b3"].get_color() == "black"


def test_open_bond_without_stroke_is_still_drawn(paper):
    res = hand_causality("open")
    del res.strokes["b3"]
    fig = draw(paper, "open", causality=res)
    assert "b3" in by_gid(fig, "bond:") and "b3" not in by_gid(fig, "stroke:")


def test_options_and_errors(paper):
    fig = draw(paper, "open", causality=hand_causality("open"), bond_labels=False, title=False)
    assert by_gid(fig, "bond-label:") == {} and by_gid(fig, "title") == {}
    assert by_gid(draw(paper, "open", show_causality=False), "stroke:") == {}
    labels = by_gid(draw(paper, "closed", causality=hand_causality("closed")), "bond-label:")
    assert labels["b9"].get_text() == "9"
    with pytest.raises(ValueError, match="causality is for mode 'closed'"):
        draw(paper, "open", causality=hand_causality("closed"))
    with pytest.raises(ModelError, match="unknown mode"):
        draw(paper, "half-open")


def test_initial_mode_is_the_default(paper):
    fig = draw(paper)
    assert by_gid(fig, "sublabel:")["valve"].get_text() == "valve (off)"  # initial: closed


def test_named_bonds_are_labelled_by_name():
    m = BondGraph("named", [Element("S", "Se"), Element("R", "R")],
                  [Bond("drive", "S", "R", 0)])
    fig = draw(m, show_causality=False)
    assert by_gid(fig, "bond-label:")["drive"].get_text() == "drive"
    assert bond_label(Bond("b7", "S", "R", 6)) == "7"
    assert bond_label(Bond("b7", "S", "R", 0)) == "b7"


def test_draw_into_given_axes(paper):
    fig = Figure(figsize=(12, 5))
    ax = fig.add_subplot()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    FigureCanvasAgg(fig)
    assert draw(paper, "open", ax=ax) is fig
    assert len(by_gid(fig, "bond:")) == len(paper.bonds)


@pytest.mark.parametrize("suffix", DRAWING_FORMATS)
def test_save_drawing_formats(paper, tmp_path, suffix):
    out = save_drawing(paper, tmp_path / f"paper{suffix}", "closed")
    data = out.read_bytes()
    magic = {".png": b"\x89PNG", ".pdf": b"%PDF", ".svg": b"<?xml"}[suffix]
    assert data.startswith(magic)
    if suffix == ".svg":
        text = data.decode()
        assert 'id="bond:b1"' in text and 'id="stroke:b12"' in text


def test_save_drawing_refuses_unknown_format(paper, tmp_path):
    with pytest.raises(HybondError, match=r"\.svg, \.png, \.pdf"):
        save_drawing(paper, tmp_path / "paper.jpg")
    assert not (tmp_path / "paper.jpg").exists()


def test_pos_hints_from_the_model_file():
    text = PAPER.read_text().replace('j_hyd:  {type: "0"}', 'j_hyd:  {type: "0", pos: [12, 2]}')
    assert "pos: [12, 2]" in text
    model = bondgraph.loads(text)
    fig = draw(model, "open")
    assert by_gid(fig, "element:")["j_hyd"].get_position() == (12.0, 2.0)
    tank = by_gid(fig, "element:")["tank"].get_position()
    assert tank[1] > 2.0 and abs(tank[0] - 12.0) < 1.0  # carried along, still above


def test_tiny_models_draw():
    lone = BondGraph("lone", [Element("R1", "R")], [])
    fig = draw(lone, show_causality=False)
    assert [t.get_text() for t in fig.axes[0].texts if t.get_gid() == "element:R1"] == ["R:R1"]
    pair = BondGraph("pair", [Element("S", "Se"), Element("j", "1")], [Bond("b1", "S", "j", 0)])
    fig = draw(pair, causality=CausalityResult("default", {"b1": "j"}))
    assert set(by_gid(fig, "stroke:")) == {"b1"}


# -- random tree-shaped graphs, rendered ---------------------------------------
from hypothesis import given, settings, strategies as st  # noqa: E402

from test_draw_layout import tree_bond_graphs  # noqa: E402


@settings(max_examples=12, deadline=None)
@given(tree_bond_graphs(), st.randoms(use_true_random=False))
def test_random_trees_render_without_marks_on_labels(model, rnd):
    strokes = {b.name: rnd.choice((b.tail, b.head)) for b in model.bonds}
    fig = draw(model, causality=CausalityResult("default", strokes))
    fig.canvas.draw()
    boxes = display_boxes(fig)
    for (g1, b1), (g2, b2) in itertools.combinations(boxes, 2):
        inter_w = min(b1.x1, b2.x1) - max(b1.x0, b2.x0)
        inter_h = min(b1.y1, b2.y1) - max(b1.y0, b2.y0)
        assert inter_w < 0.5 or inter_h < 0.5, f"{g1} overlaps {g2}"
    for prefix in ("bond:", "barb:", "stroke:"):
        for name, artist in by_gid(fig, prefix).items():
            for p, q in display_segments(fig, artist):
                for gid, box in boxes:
                    assert not box_hits_segment(box, p, q), f"{prefix}{name} runs through {gid}"
