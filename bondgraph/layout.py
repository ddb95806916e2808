"""Positions for drawing a bond graph: a main path left to right, the rest hanging off it.

Used by :mod:`bondgraph.draw`; kept apart so that the geometry can be tested
without rendering anything.

Conventions
-----------
* Coordinates are in inches, ``y`` pointing up; the first element of the main
  path of the first connected part sits at ``(0, 0)``.
* ``Element.pos`` hints are in the same unit (one unit = one inch, about the
  length of a short bond at the default 11 pt font).
"""
from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import networkx as nx
from matplotlib.textpath import TextToPath

from .elements import element_type, is_known
from .model import BondGraph, Element

__all__ = ["Layout", "bond_graph_layout", "label_size", "element_label_lines",
           "element_box_size", "LABEL_FONTSIZE", "SUBLABEL_FONTSIZE",
           "LABEL_PAD"]

_TEXT_TO_PATH = TextToPath()

#: Font size (points) of element labels.
LABEL_FONTSIZE = 11.0
#: Font size (points) of the second label line of switched junctions.
SUBLABEL_FONTSIZE = 7.5

_ROW = 0.85          # vertical distance between a node and the nodes hanging off it
_MIN_BOND = 0.55     # visible length of a bond on the main path, between label boxes
_SIBLING_GAP = 0.32  # horizontal free space between neighbouring hanging labels
_COMPONENT_GAP = 0.6  # vertical free space between unconnected parts
#: Inches of padding around a label in its box (each side).
LABEL_PAD = 0.06



def _side(etype: str) -> int:
    return element_type(etype).side if is_known(etype) else 0


def label_size(text: str, fontsize: float = LABEL_FONTSIZE) -> tuple[float, float]:
    """Width and height (inches) of ``text`` in the default sans font.

    The width is the sum of the glyph advances measured by matplotlib's
    text-to-path engine (the FreeType metrics the Agg and SVG backends use),
    without kerning, which only narrows pairs in the default font: an upper
    bound within a few percent, at the cost of one measurement per distinct
    character. The height is the font's full line height, so that rows of
    labels line up.
    """
    return (sum(_glyph_width(c, fontsize) for c in text) / 72.0, _full_height(fontsize))


@lru_cache(maxsize=4096)
def _glyph_width(char: str, fontsize: float) -> float:
    from matplotlib.font_manager import FontProperties

    w, _, _ = _TEXT_TO_PATH.get_text_width_height_descent(
        char, FontProperties(size=fontsize), ismath=False)
    return w


@lru_cache(maxsize=64)
def _full_height(fontsize: float) -> float:
    from matplotlib.font_manager import FontProperties

    _, h, _ = _TEXT_TO_PATH.get_text_width_height_descent(
        "Agjy|_", FontProperties(size=fontsize), ismath=False)
    return h / 72.0


def element_label_lines(element: Element) -> tuple[str, str | None]:
    """Main label and optional second line of an element as drawn.

    Switched junctions read ``0s`` / ``1s`` with their name underneath, so that
    mode tables (``off: [valve]``) can be matched to the drawing.
    """
    if element.is_junction and element.switch:
        return f"{element.type}s", element.name
    return element.label, None


def element_box_size(element: Element) -> tuple[float, float]:
    """Width and height (inches) of the label box of ``element``, padding included."""
    main, sub = element_label_lines(element)
    w, h = label_size(main)
    if sub is not None:
        # Reserve room for the longest second line the drawing uses ("name (off)").
        sw, sh = label_size(f"{sub} (off)", SUBLABEL_FONTSIZE)
        w, h = max(w, sw), h + sh
    return w + 2 * LABEL_PAD, h + 2 * LABEL_PAD


@dataclass(frozen=True)
class Layout:
    """Result of :func:`bond_graph_layout`.

    Attributes
    ----------
    pos : dict of str to (float, float)
        Element name -> centre of its label, inches.
    spines : tuple of tuple of str
        The main path of every connected part, left to right.
    parent : dict of str to str or None
        The layout tree: the element each element hangs from (None for the
        first element of a main path).
    extra_bonds : tuple of str
        Bonds closing a cycle of the graph (not in the layout tree); only these
        can cross other bonds.
    """

    pos: dict[str, tuple[float, float]]
    spines: tuple[tuple[str, ...], ...]
    parent: dict[str, str | None]
    extra_bonds: tuple[str, ...]


def _farthest(adj: Mapping[str, list[str]], start: str, rank: Mapping[str, tuple]
              ) -> tuple[str, dict[str, str | None]]:
    """Farthest node from ``start`` (ties broken by ``rank``) and the BFS parents."""
    parent: dict[str, str | None] = {start: None}
    dist = {start: 0}
    queue = deque([start])
    while queue:
        u = queue.popleft()
        for v in adj[u]:
            if v not in parent:
                parent[v] = u
                dist[v] = dist[u] + 1
                queue.append(v)
    best = min(dist, key=lambda n: (-dist[n], rank[n]))
    return best, parent


def _spine(model: BondGraph, adj: Mapping[str, list[str]], nodes: list[str],
           order: Mapping[str, int]) -> list[str]:
    """A longest path of the part's BFS tree, oriented source first / along power.

    Notes
    -----
    Double-sweep BFS: on a tree the node farthest from any node ends a
    diameter, and the node farthest from it ends the same diameter; two sweeps,
    linear time. Ties prefer sources so that ``Se -> 1 -> ...`` reads from the
    left as engineers draw it.
    """
    els = model.elements
    rank = {n: (0 if els[n].is_source else 1, order[n]) for n in nodes}
    start = min(nodes, key=lambda n: rank[n])
    a, _ = _farthest(adj, start, rank)
    b, parent = _farthest(adj, a, rank)
    path = [b]
    node = parent[b]
    while node is not None:
        path.append(node)
        node = parent[node]
    path.reverse()  # a ... b
    left_source = els[path[0]].is_source
    right_source = els[path[-1]].is_source
    if right_source and not left_source:
        path.reverse()
    elif left_source == right_source:
        g = model.graph
        forward = sum(1 if g.has_edge(u, v) else -1 for u, v in zip(path, path[1:]))
        if forward < 0:
            path.reverse()
    return path


def bond_graph_layout(model: BondGraph,
                      sizes: Mapping[str, tuple[float, float]] | None = None,
                      *, hints: bool = True) -> Layout:
    """Place every element of ``model`` for drawing.

    Parameters
    ----------
    model : BondGraph
    sizes : mapping of str to (float, float), optional
        Element name -> (width, height) in inches of its label box, padding
        included. Default: measured from :func:`element_label_lines` at
        :data:`LABEL_FONTSIZE`.
    hints : bool
        Honour ``Element.pos`` hints (default True).

    Returns
    -------
    Layout

    Notes
    -----
    Per connected part of the graph (treated as undirected):

    1. The main path ("spine") is a longest path of a BFS spanning tree, laid
       left to right on ``y = 0``.
    2. Every other element hangs off the spine through the BFS tree (multi-source
       BFS from the spine). The children of a spine node go up or down (I and C
       prefer up, R down, the rest to the lighter side); deeper children
       continue in the same vertical direction, one row per tree level.
    3. Each hanging subtree gets a horizontal band as wide as the larger of its
       root's label and the sum of its children's bands (a simple
       Reingold-Tilford without contour compaction); spine nodes are spaced so
       that neighbouring bands never overlap. Hence for a tree no two labels
       overlap and no two bonds cross. Bonds closing a cycle
       (:attr:`Layout.extra_bonds`) are straight chords; the spine nodes they
       pass hang their children on the other side (:func:`_make_room_for_chords`),
       so single cycles are drawn without crossings too.
    4. Parts are stacked top to bottom in file order.
    5. Hints: in BFS order from the spine start, an element with ``pos`` moves
       to it and carries everything hanging from it (on the spine: everything to
       its right) by the same offset, so a single hint on a subtree root moves
       the whole subtree. Elements without a hint keep the automatic place
       relative to their hinted ancestor.

    The cost is linear in the number of bonds.
    """
    els = model.elements
    order = {n: i for i, n in enumerate(els)}
    if sizes is None:
        sizes = {n: element_box_size(e) for n, e in els.items()}
    und = nx.Graph()
    und.add_nodes_from(els)
    und.add_edges_from((b.tail, b.head) for b in model.bonds)
    adj = {n: sorted(und.adj[n], key=order.__getitem__) for n in els}

    pos: dict[str, tuple[float, float]] = {}
    parent: dict[str, str | None] = {}
    spines: list[tuple[str, ...]] = []
    top = 0.0  # the next part goes below this y
    for comp in sorted(nx.connected_components(und), key=lambda c: min(order[n] for n in c)):
        nodes = sorted(comp, key=order.__getitem__)
        spine = _spine(model, adj, nodes, order)
        cpos, cparent = _place_part(model, adj, spine, sizes)
        ys_top = max(y + sizes[n][1] / 2 for n, (x, y) in cpos.items())
        ys_bot = min(y - sizes[n][1] / 2 for n, (x, y) in cpos.items())
        dy = 0.0 if not spines else top - _COMPONENT_GAP - ys_top
        pos.update({n: (x, y + dy) for n, (x, y) in cpos.items()})
        parent.update(cparent)
        top = ys_bot + dy
        spines.append(tuple(spine))

    if hints:
        _apply_hints(model, pos, parent, spines)

    tree_pairs = {frozenset((n, p)) for n, p in parent.items() if p is not None}
    extra = tuple(b.name for b in model.bonds
                  if frozenset((b.tail, b.head)) not in tree_pairs or b.tail == b.head)
    return Layout(pos=pos, spines=tuple(spines), parent=parent, extra_bonds=extra)


def _place_part(model: BondGraph, adj: Mapping[str, list[str]], spine: list[str],
                sizes: Mapping[str, tuple[float, float]]
                ) -> tuple[dict[str, tuple[float, float]], dict[str, str | None]]:
    """Positions of one connected part, spine start at the origin."""
    els = model.elements
    parent: dict[str, str | None] = {spine[0]: None}
    for u, v in zip(spine, spine[1:]):
        parent[v] = u
    children: dict[str, list[str]] = {n: [] for n in spine}
    queue = deque(spine)
    on_spine = set(spine)
    while queue:
        u = queue.popleft()
        for v in adj[u]:
            if v not in parent:
                parent[v] = u
                children[v] = []
                children[u].append(v)
                queue.append(v)

    # Band widths, children before parents (reverse BFS order).
    bfs = [n for n in parent]  # insertion order is BFS order after the spine
    band: dict[str, float] = {}
    for n in reversed(bfs):
        if n in on_spine:
            continue
        own = sizes[n][0] + _SIBLING_GAP
        band[n] = max(own, sum(band[c] for c in children[n]))

    # Split the children of each spine node between up (+1) and down (-1).
    side: dict[str, int] = {}
    for s in spine:
        count = {1: 0, -1: 0}
        flexible = []
        for c in children[s]:
            # Which side of the main path a hanging element prefers (its type's
            # declaration): +1 up, -1 down, 0 either.
            pref = _side(els[c].type) if not children[c] else 0
            # A preference yields once its side holds two more than the other:
            # wide one-sided fans are harder to read than a misplaced R.
            if pref and count[pref] < count[-pref] + 2:
                side[c] = pref
                count[pref] += 1
            else:
                flexible.append(c)
        for c in flexible:
            d = 1 if count[1] <= count[-1] else -1
            side[c] = d
            count[d] += 1

    _make_room_for_chords(adj, spine, parent, children, side)

    def group_width(s: str, d: int) -> float:
        return sum(band[c] for c in children[s] if side[c] == d)

    pos: dict[str, tuple[float, float]] = {}
    x = 0.0
    for i, s in enumerate(spine):
        if i:
            p = spine[i - 1]
            x += max((sizes[p][0] + sizes[s][0]) / 2 + _MIN_BOND,
                     (group_width(p, 1) + group_width(s, 1)) / 2,
                     (group_width(p, -1) + group_width(s, -1)) / 2)
        pos[s] = (x, 0.0)

    # Hanging subtrees: lay children in consecutive bands centred under the parent.
    for n in bfs:
        kids = children[n]
        if not kids:
            continue
        px, py = pos[n]
        if n in on_spine:
            groups = [[c for c in kids if side[c] == d] for d in (1, -1)]
        else:
            groups = [kids]
        for group in groups:
            if not group:
                continue
            total = sum(band[c] for c in group)
            xs, left = [], px - total / 2
            for c in group:
                xs.append(left + band[c] / 2)
                left += band[c]
            # Row height: far members of a wide fan get shallow bonds; the bond to
            # a child must reach the top of its row inside the child's own band,
            # i.e. |dx| * h / (2 row) < (band + gap) / 2 (neighbour labels sit
            # at least that far away). 1.2 is a safety factor.
            h = max(sizes[c][1] for c in group) + 0.04
            row = max([_ROW + max(0.0, (h + sizes[n][1]) / 2 - 0.35)]
                      + [1.2 * abs(x - px) * h / (band[c] + _SIBLING_GAP)
                         for c, x in zip(group, xs)])
            for c, x in zip(group, xs):
                d = side.setdefault(c, side.get(n, 1))
                pos[c] = (x, py + d * row)
    return pos, parent


def _make_room_for_chords(adj: Mapping[str, list[str]], spine: list[str],
                          parent: Mapping[str, str | None], children: dict[str, list[str]],
                          side: dict[str, int]) -> None:
    """Clear the way for bonds that close a cycle (chords of the layout tree).

    A chord from an element hanging off spine node ``i`` (on side ``d``) to
    one at spine node ``j`` runs along side ``d`` between them: the spine
    nodes strictly between ``i`` and ``j`` move their side-``d`` children to
    the other side, and at ``i`` and ``j`` the chord's subtrees go to the end
    of their group facing each other. Then a single chord, or chords over
    disjoint stretches of the spine, cross nothing; the usual drawing of a
    bridge or of two parallel branches.
    """
    index = {n: k for k, n in enumerate(spine)}
    top: dict[str, str | None] = {}  # child of the spine an element hangs under
    for n in parent:  # BFS order: parents first
        p = parent[n]
        if n in index:
            top[n] = None
        else:
            assert p is not None  # an element off the spine hangs from a parent
            top[n] = n if p in index else top[p]

    def anchor(n: str) -> str:
        if n in index:
            return n
        t = top[n]
        a = parent[t] if t is not None else None
        assert a is not None
        return a

    pinned: set[str] = set()
    for u in parent:
        for v in adj[u]:
            if parent.get(u) == v or parent.get(v) == u or not (u < v):
                continue
            i, j = index[anchor(u)], index[anchor(v)]
            if i == j:
                continue
            if i > j:
                u, v, i, j = v, u, j, i
            tops = [t for t in (top[u], top[v]) if t is not None]
            d = side[tops[0]] if tops else 1
            pinned.update(tops)
            for k in range(i + 1, j):
                for c in children[spine[k]]:
                    if c not in pinned and side[c] == d:
                        side[c] = -d
            # Chord ends face each other: last in the group at i, first at j.
            tu, tv = top[u], top[v]
            if tu is not None:
                kids = children[spine[i]]
                kids.remove(tu)
                kids.append(tu)
            if tv is not None:
                kids = children[spine[j]]
                kids.remove(tv)
                kids.insert(0, tv)


def _apply_hints(model: BondGraph, pos: dict[str, tuple[float, float]],
                 parent: Mapping[str, str | None], spines: list[tuple[str, ...]]) -> None:
    hinted = [n for n, e in model.elements.items() if e.pos is not None]
    if not hinted:
        return
    children: dict[str, list[str]] = {n: [] for n in pos}
    for n, p in parent.items():
        if p is not None:
            children[p].append(n)
    # BFS order from every spine start: ancestors are moved before descendants.
    ordering: list[str] = []
    for sp in spines:
        queue = deque([sp[0]])
        while queue:
            u = queue.popleft()
            ordering.append(u)
            queue.extend(children[u])
    for n in ordering:
        hint = model.elements[n].pos
        if hint is None:
            continue
        dx, dy = float(hint[0]) - pos[n][0], float(hint[1]) - pos[n][1]
        if dx == 0 and dy == 0:
            continue
        stack = [n]
        while stack:
            u = stack.pop()
            x, y = pos[u]
            pos[u] = (x + dx, y + dy)
            stack.extend(children[u])
