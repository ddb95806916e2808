"""Bond-graph drawings as engineers draw them, with causal strokes, per mode.

Conventions
-----------
* Bond ``tail -> head``: a line with a half-arrow (one-sided barb, on the left
  of the direction of power) at ``head``.
* Causal stroke: a short bar across the bond at the end of the element that
  receives the effort, ``CausalityResult.strokes[bond]``.
* Detector bonds (to ``De``/``Df``) are activated bonds: a full arrow at the
  detector and no half-arrow; they still carry their causal stroke.
* Switched junctions read ``0s``/``1s`` with their name and state underneath.
  In a mode where one is off it is grey, its bonds are dashed grey, and so is
  every element all of whose bonds touch an off junction.
* Elements and bonds named by an error diagnostic of the causality are red,
  those of a warning (derivative causality, algebraic loop) orange.
* Optional bond labels: the bond's number in the file (1-based) or its own
  name when the file gives one, on the side opposite the barb.

Every artist has a ``gid`` (``element:<name>``, ``sublabel:<name>``,
``bond:<name>``, ``barb:<name>``, ``stroke:<name>``, ``bond-label:<name>``),
which becomes the ``id`` of the SVG group, so drawings can be restyled or
tested.
"""
from __future__ import annotations

import math
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.transforms import Bbox

from .causality_result import CausalityResult
from .errors import HybondError
from .layout import (LABEL_FONTSIZE, LABEL_PAD, SUBLABEL_FONTSIZE, bond_graph_layout,
                     element_box_size, element_label_lines, label_size)
from .model import BondGraph, DEFAULT_MODE

__all__ = ["draw", "save_drawing", "DRAWING_FORMATS", "bond_label"]

#: File suffixes :func:`save_drawing` writes.
DRAWING_FORMATS = (".svg", ".png", ".pdf")

_INK = "black"
_ERROR = "#d62728"
_WARNING = "#e67e00"
_OFF = "#9a9a9a"
_BOND_LABEL_INK = "#4a4a8a"

_BOND_LABEL_FONTSIZE = 7.5
_LEGEND_ROOM = 0.3  # inches below the drawing for the one-row colour legend
_BARB = 0.13         # inches: half-arrow and full-arrow length
_STROKE = 0.07      # inches: half length of a causal stroke
_CLEARANCE = 0.05   # inches between a label box and the bond end
_JUNCTION_ROOM = 0.21  # inches: radius of the circle a junction's bonds start on
_MARGIN = 0.3        # inches of paper around the drawing
_TITLE_FONTSIZE = 10.0
_AGG_MAX_PIXELS = 2 ** 16  # the Agg renderer's limit per image side


def bond_label(bond) -> str:
    """Text of a bond label: the file number, or the bond's own name if it has one."""
    return str(bond.index + 1) if bond.name == f"b{bond.index + 1}" else bond.name


def _involved(causality: CausalityResult | None, severity: str) -> tuple[set[str], set[str]]:
    if causality is None:
        return set(), set()
    elements: set[str] = set()
    bonds: set[str] = set()
    for d in causality.diagnostics:
        if d.severity == severity:
            elements.update(d.elements)
            bonds.update(d.bonds)
    return elements, bonds


def _line(ax: Axes, xs, ys, **style) -> Line2D:
    # add_artist, not plot: no data-limit update per line (the limits are fixed).
    line = Line2D(xs, ys, **style)
    ax.add_artist(line)
    return line


def _exit_point(c: tuple[float, float], q: tuple[float, float], box: Bbox,
                clearance: float, half_stroke: float) -> tuple[float, float]:
    """Where a bond from ``c`` (inside ``box``) towards ``q`` should start.

    Just outside the box, far enough along the bond that a causal stroke
    (``half_stroke`` either side, perpendicular to the bond) keeps
    ``clearance`` off the edge it crosses: a slanted bond leaving through the
    top edge needs more than a vertical one.
    """
    dx, dy = q[0] - c[0], q[1] - c[1]
    length = math.hypot(dx, dy)
    if length == 0:
        return c
    ux, uy = abs(dx) / length, abs(dy) / length
    tx = ((box.x1 - c[0]) / dx if dx > 0 else (box.x0 - c[0]) / dx) if dx else math.inf
    ty = ((box.y1 - c[1]) / dy if dy > 0 else (box.y0 - c[1]) / dy) if dy else math.inf
    t = max(0.0, min(tx, ty))
    # Distance along the bond beyond the edge: the stroke's corner moves
    # towards the edge by half_stroke * (component along the edge).
    along, across = (ux, uy) if tx <= ty else (uy, ux)
    extra = (clearance + half_stroke * across) / along
    extra = min(extra, 4 * (clearance + half_stroke))  # grazing exits: cap the gap
    return c[0] + (t + extra / length) * dx, c[1] + (t + extra / length) * dy


def _bond_end(c: tuple[float, float], q: tuple[float, float], box: Bbox,
              radius: float | None, clearance: float, half_stroke: float
              ) -> tuple[float, float]:
    """Start of a bond drawn from the element at ``c`` towards ``q``."""
    if radius is None:
        return _exit_point(c, q, box, clearance, half_stroke)
    dx, dy = q[0] - c[0], q[1] - c[1]
    length = math.hypot(dx, dy) or 1.0
    return c[0] + dx / length * radius, c[1] + dy / length * radius


def _frame(pos, sizes, titled: bool) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits (inches) holding every label, the margin and the title line."""
    if pos:
        x0 = min(x - sizes[n][0] / 2 for n, (x, y) in pos.items())
        x1 = max(x + sizes[n][0] / 2 for n, (x, y) in pos.items())
        y0 = min(y - sizes[n][1] / 2 for n, (x, y) in pos.items())
        y1 = max(y + sizes[n][1] / 2 for n, (x, y) in pos.items())
    else:
        x0 = y0 = 0.0
        x1 = y1 = 1.0
    top_room = 0.35 if titled else 0.0
    return (x0 - _MARGIN, x1 + _MARGIN), (y0 - _MARGIN, y1 + _MARGIN + top_room)


def draw(model: BondGraph, mode: str | None = None, causality: CausalityResult | None = None,
         ax: Axes | None = None, *, bond_labels: bool = True, show_causality: bool = True,
         title: bool = True, legend: bool = True) -> Figure:
    """Draw ``model`` in ``mode`` with its causal strokes.

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
        Mode to draw (default: the automaton's initial mode, else the first).
        Decides which switched junctions are shown off.
    causality : CausalityResult, optional
        Causality of ``mode``; computed with :func:`bondgraph.assign_causality`
        when omitted and ``show_causality`` is true.
    ax : matplotlib Axes, optional
        Draw into it (its limits and aspect are set). Default: a new figure
        sized to the drawing, 1 data unit = 1 inch, Agg canvas (no display
        needed).
    bond_labels : bool
        Write bond numbers (default True).
    show_causality : bool
        Draw causal strokes and colour diagnostics (default True).
    title : bool
        Write the model name and mode on top (default True).
    legend : bool
        Explain the colours used (default True): red for elements and bonds
        of a causality error, orange for a warning (derivative causality, an
        algebraic loop), grey dashed for what a switched junction turns off
        in this mode. Black (the plain drawing) needs no legend, so a drawing
        without diagnostics or switched-off parts has none.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ModelError
        Unknown ``mode``.
    ValueError
        ``causality`` is for another mode.

    Notes
    -----
    Layout by :func:`bondgraph.layout.bond_graph_layout` (labels never
    overlap and bonds never cross on tree-shaped graphs). The labels are drawn
    first, with boxes from the font metrics; every bond is then clipped to the
    label boxes of its two ends (bonds of a junction start on a circle around
    it), so barbs and strokes stand just off the labels whatever the font.
    Bond labels take the first free place among a few candidates beside their
    bond. Artists are added without autoscaling (the limits are set first):
    drawing time is linear in the number of bonds.
    """
    mode = model.resolve_mode(mode)
    if show_causality and causality is None:
        from .scap import assign_causality

        causality = assign_causality(model, mode)
    if causality is not None and causality.mode != mode:
        raise ValueError(f"causality is for mode {causality.mode!r}, drawing mode {mode!r}")
    if not show_causality:
        causality = None
    off = model.off_junctions(mode)
    err_el, err_bonds = _involved(causality, "error")
    warn_el, warn_bonds = _involved(causality, "warning")

    # Bonds touching an off junction carry nothing in this mode; so does an
    # element all of whose bonds are such.
    dead_bonds = {b.name for b in model.bonds if b.tail in off or b.head in off}
    dead_elements = set(off) | {n for n in model.elements
                                if model.bonds_of(n)
                                and all(b.name in dead_bonds for b in model.bonds_of(n))}

    sizes = {n: element_box_size(e) for n, e in model.elements.items()}
    pos = bond_graph_layout(model, sizes).pos
    title_text = None
    if title:
        title_text = model.name
        if len(model.modes) > 1 or mode != DEFAULT_MODE:
            title_text += f" \u2014 mode {mode}"
            if off:
                title_text += f" ({', '.join(sorted(off))} off)"
    xlim, ylim = _frame(pos, sizes, title_text is not None)
    keys = [(c, text, ls) for used, c, text, ls in (
        (err_el or err_bonds, _ERROR, "causality error", "-"),
        (warn_el or warn_bonds, _WARNING, "causality warning", "-"),
        (dead_bonds or dead_elements, _OFF, f"off in mode {mode}", "--")) if used] if legend else []
    if keys:
        ylim = (ylim[0] - _LEGEND_ROOM, ylim[1])

    if ax is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = Figure(figsize=(xlim[1] - xlim[0], ylim[1] - ylim[0]))
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, 1))
    else:
        fig = ax.figure  # type: ignore[assignment]  # an Axes of a SubFigure draws the same
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_autoscale_on(False)
    ax.set_axis_off()

    def colour(kind_err: bool, kind_warn: bool, dead: bool) -> str:
        if kind_err:
            return _ERROR
        if kind_warn:
            return _WARNING
        return _OFF if dead else _INK

    # -- labels ---------------------------------------------------------
    inks = {n: colour(n in err_el, n in warn_el, n in dead_elements) for n in model.elements}
    texts = _draw_labels(ax, model, pos, sizes, inks, off)
    if title_text:
        ax.text((xlim[0] + xlim[1]) / 2, ylim[1] - 0.12, title_text, ha="center", va="top",
                fontsize=_TITLE_FONTSIZE, color="#333333", gid="title", parse_math=False)

    inv = ax.transData.inverted()
    # Data units per inch (the axes may be the caller's, at any scale).
    (ox, _), (ix, _) = inv.transform([(0.0, 0.0), (fig.dpi, 0.0)])
    unit = abs(ix - ox)
    # Text boxes from the font metrics the layout used (the same FreeType
    # measures the renderer would return, without a text layout per label).
    boxes = {}
    for n, (w, h) in sizes.items():
        x, y = pos[n]
        hw, hh = (w / 2 - LABEL_PAD) * unit, (h / 2 - LABEL_PAD) * unit
        if len(texts[n]) == 2:  # the two lines sit 0.04 in inside the padded box
            hh = (h / 2 - 0.04) * unit
        boxes[n] = Bbox([[x - hw, y - hh], [x + hw, y + hh]])
    # Several strokes meet at a junction: bonds of a one-line junction label
    # start on a circle around it, so that their ends (and strokes) keep apart
    # whatever their directions.
    radius = {n: max(_JUNCTION_ROOM * unit, math.hypot(boxes[n].width, boxes[n].height) / 2)
              for n, e in model.elements.items() if e.is_junction and len(texts[n]) == 1}

    occupied = _Occupied(0.5 * unit)
    for box in boxes.values():
        occupied.add(box)

    # -- bonds ----------------------------------------------------------
    drawn = []
    stroke = (_STROKE + 0.01) * unit  # half length, plus its line width
    for b in model.bonds:
        if b.tail == b.head:
            continue  # a self-bond has no direction to draw; validation refuses it
        p, q = pos[b.tail], pos[b.head]
        a = _bond_end(p, q, boxes[b.tail], radius.get(b.tail), _CLEARANCE * unit, stroke)
        z = _bond_end(q, p, boxes[b.head], radius.get(b.head), _CLEARANCE * unit, stroke)
        ink = colour(b.name in err_bonds, b.name in warn_bonds, b.name in dead_bonds)
        stroke_end = None
        if causality is not None and b.name in causality.strokes:
            stroke_end = z if causality.strokes[b.name] == b.head else a
        activated = model.elements[b.head].is_detector or model.elements[b.tail].is_detector
        segments = _draw_bond(ax, b.name, a, z, ink, unit, dashed=b.name in dead_bonds,
                              activated=activated, stroke_end=stroke_end)
        drawn.append((b, (a, z), ink))
        # Bond labels keep off the marks too: dots along every segment drawn.
        dot = 0.01 * unit
        for (sx, sy), (ex, ey) in segments:
            steps = max(1, int(math.hypot(ex - sx, ey - sy) / (0.05 * unit)))
            for k in range(steps + 1):
                x, y = sx + (ex - sx) * k / steps, sy + (ey - sy) * k / steps
                occupied.add(Bbox([[x - dot, y - dot], [x + dot, y + dot]]))
    if bond_labels:
        for b, ends, ink in drawn:
            _bond_label(ax, b, ends, unit, ink if ink != _INK else _BOND_LABEL_INK, occupied)
    if keys:
        handles = [Line2D([], [], color=c, lw=1.6, ls=ls, label=text) for c, text, ls in keys]
        leg = ax.legend(handles=handles, loc="lower left", ncols=len(handles), frameon=False,
                        fontsize=_BOND_LABEL_FONTSIZE, handlelength=2.0, borderaxespad=0.2)
        leg.set_gid("legend")
    return fig


def _draw_labels(ax: Axes, model: BondGraph, pos, sizes, inks, off) -> dict[str, list]:
    """Element labels centred on their positions; switched junctions on two lines."""
    texts: dict[str, list] = {}
    for n, e in model.elements.items():
        x, y = pos[n]
        main, sub = element_label_lines(e)
        # A white box hides whatever passes behind a label (chords of cycles).
        box = dict(boxstyle="square,pad=0.12", fc="white", ec="none")
        if sub is None:
            texts[n] = [ax.text(x, y, main, ha="center", va="center", fontsize=LABEL_FONTSIZE,
                                color=inks[n], bbox=box, zorder=3, gid=f"element:{n}",
                                parse_math=False)]
            continue
        h = sizes[n][1]
        state = "off" if n in off else "on"
        texts[n] = [
            ax.text(x, y + h / 2 - 0.04, main, ha="center", va="top", fontsize=LABEL_FONTSIZE,
                    color=inks[n], bbox=box, zorder=3, gid=f"element:{n}", parse_math=False),
            ax.text(x, y - h / 2 + 0.04, f"{sub} ({state})", ha="center", va="bottom",
                    fontsize=SUBLABEL_FONTSIZE, color=inks[n], style="italic", zorder=3,
                    gid=f"sublabel:{n}", parse_math=False)]
    return texts


def _draw_bond(ax: Axes, name: str, a, z, ink: str, unit: float, *, dashed: bool,
               activated: bool, stroke_end) -> list:
    """Line ``a -> z``, its half-arrow (or full arrow) at ``z``, its stroke; the segments."""
    dx, dy = z[0] - a[0], z[1] - a[1]
    length = math.hypot(dx, dy) or 1.0
    ux, uy = dx / length, dy / length
    nx_, ny_ = -uy, ux  # left of the power direction
    segments = [(a, z)]
    _line(ax, [a[0], z[0]], [a[1], z[1]], color=ink, lw=1.3, solid_capstyle="butt",
          ls=(0, (4, 2.5)) if dashed else "-", zorder=2, gid=f"bond:{name}")
    barb = _BARB * unit
    back = (z[0] - ux * barb, z[1] - uy * barb)
    if activated:
        w = 0.45 * barb
        corners = [(back[0] + nx_ * w, back[1] + ny_ * w), (back[0] - nx_ * w, back[1] - ny_ * w)]
        ax.add_patch(Polygon([z, *corners], closed=True, fc=ink, ec=ink, lw=0.8, zorder=2,
                             gid=f"barb:{name}"))
        segments += [(z, corners[0]), (z, corners[1]), (corners[0], corners[1])]
    else:
        tip = (back[0] + nx_ * 0.7 * barb, back[1] + ny_ * 0.7 * barb)
        _line(ax, [z[0], tip[0]], [z[1], tip[1]], color=ink, lw=1.3, solid_capstyle="round",
              zorder=2, gid=f"barb:{name}")
        segments.append((z, tip))
    if stroke_end is not None:
        s = _STROKE * unit
        e0 = (stroke_end[0] + nx_ * s, stroke_end[1] + ny_ * s)
        e1 = (stroke_end[0] - nx_ * s, stroke_end[1] - ny_ * s)
        _line(ax, [e0[0], e1[0]], [e0[1], e1[1]], color=ink, lw=1.6, solid_capstyle="butt",
              zorder=2, gid=f"stroke:{name}")
        segments.append((e0, e1))
    return segments


class _Occupied:
    """Boxes already on the paper, bucketed on a grid for quick overlap queries."""

    def __init__(self, cell: float):
        self.cell = cell
        self.grid: dict[tuple[int, int], list[Bbox]] = {}

    def _cells(self, box: Bbox):
        c = self.cell
        for i in range(math.floor(box.x0 / c), math.floor(box.x1 / c) + 1):
            for j in range(math.floor(box.y0 / c), math.floor(box.y1 / c) + 1):
                yield i, j

    def add(self, box: Bbox) -> None:
        for key in self._cells(box):
            self.grid.setdefault(key, []).append(box)

    def hits(self, box: Bbox) -> bool:
        return any(box.x0 < o.x1 and o.x0 < box.x1 and box.y0 < o.y1 and o.y0 < box.y1
                   for key in self._cells(box) for o in self.grid.get(key, ()))


def _bond_label(ax: Axes, bond, ends, unit: float, ink: str, occupied: _Occupied) -> None:
    """Bond number beside the bond, on the side away from the barb if there is room.

    Tries the middle first, then points further along the bond and the barb
    side, and takes the first place whose box meets no text or mark drawn.
    """
    a, z = ends
    length = math.hypot(z[0] - a[0], z[1] - a[1]) or 1.0
    nx_, ny_ = -(z[1] - a[1]) / length, (z[0] - a[0]) / length
    t = ax.text(0.5 * (a[0] + z[0]), 0.5 * (a[1] + z[1]), bond_label(bond), ha="center",
                va="center", fontsize=_BOND_LABEL_FONTSIZE, color=ink, zorder=3,
                gid=f"bond-label:{bond.name}", parse_math=False)
    w, h = (v * unit for v in label_size(t.get_text(), _BOND_LABEL_FONTSIZE))
    # Centre far enough from the line for the box to clear it by a small gap.
    reach = abs(nx_) * w / 2 + abs(ny_) * h / 2 + 0.03 * unit
    first = None
    for side in (-1.0, 1.0):
        for f in (0.5, 0.38, 0.62, 0.28, 0.72):
            cx = a[0] + f * (z[0] - a[0]) + side * nx_ * reach
            cy = a[1] + f * (z[1] - a[1]) + side * ny_ * reach
            cand = Bbox([[cx - w / 2, cy - h / 2], [cx + w / 2, cy + h / 2]])
            first = first or (cx, cy, cand)
            if not occupied.hits(cand):
                t.set_position((cx, cy))
                occupied.add(cand)
                return
    assert first is not None  # the loop saw at least the conventional place
    cx, cy, cand = first  # crowded everywhere: keep the conventional place
    t.set_position((cx, cy))
    occupied.add(cand)


def save_drawing(model: BondGraph, path: str | Path, mode: str | None = None, *,
                 dpi: float = 150, **options) -> Path:
    """Draw ``model`` in ``mode`` and write it to ``path`` (``.svg``, ``.png`` or ``.pdf``).

    ``options`` go to :func:`draw` (``bond_labels``, ``show_causality``,
    ``title``, ``causality``). Returns the path written.

    Raises
    ------
    HybondError
        Unsupported file suffix, or a PNG too large for the Agg renderer.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in DRAWING_FORMATS:
        raise HybondError(f"cannot write a drawing to {str(path)!r}: use a file name ending "
                          f"in {', '.join(DRAWING_FORMATS)}")
    if suffix == ".png":  # refuse before drawing: a huge figure takes a while
        sizes = {n: element_box_size(e) for n, e in model.elements.items()}
        xlim, ylim = _frame(bond_graph_layout(model, sizes).pos, sizes, True)
        w, h = xlim[1] - xlim[0], ylim[1] - ylim[0]
        if max(w, h) * dpi >= _AGG_MAX_PIXELS:
            raise HybondError(
                f"the drawing is {w:.0f} x {h:.0f} in; at {dpi:g} dpi that exceeds the "
                f"{_AGG_MAX_PIXELS} pixels a side a PNG can have: write .svg or .pdf, or use "
                f"a dpi below {int(_AGG_MAX_PIXELS / max(w, h))}")
    fig = draw(model, mode, **options)
    fig.savefig(path, format=suffix[1:], dpi=dpi, facecolor="white")
    return path

