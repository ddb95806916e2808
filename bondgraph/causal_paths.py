"""Causal paths of an assigned bond graph: algebraic loops and dependencies.

Used by :mod:`bondgraph.scap` once every bond has a stroke. The *signal graph*
has two nodes per bond, its effort ``2 b`` and its flow ``2 b + 1``, and an
edge ``u -> v`` when an element computes ``v`` from ``u`` with an algebraic
(zero-order) relation:

* 0-junction with strong bond ``s``: ``e_s -> e_b`` and ``f_b -> f_s`` for every
  other bond ``b``; 1-junction: ``f_s -> f_b`` and ``e_b -> e_s``;
* R receiving effort ``e -> f``, receiving flow ``f -> e``;
* TF with effort in on bond ``i``: ``e_i -> e_o``, ``f_o -> f_i``;
  GY receiving both efforts: ``e_1 -> f_2``, ``e_2 -> f_1`` (else the reverse);
* sources, storage elements (states and their derivatives), off junctions and
  detectors compute nothing algebraically: no edge into their outputs.

Notes
-----
An algebraic loop is a strongly connected component of more than one node
(Tarjan's algorithm, iterative, linear time): its equations must be solved
together. Components rather than single cycles are reported because that is
what a derivation has to solve as one block.

References
----------
R. E. Tarjan, "Depth-first search and linear graph algorithms", SIAM J.
Comput. 1(2), 1972.

J. van Dijk, P. C. Breedveld, "Simulation of system models containing
zero-order causal paths", J. Franklin Inst. 328(5/6), 1991.
"""
from __future__ import annotations

from collections.abc import Sequence

from .elements import element_type

__all__ = ["CausalGraph"]


class CausalGraph:
    """The signal graph of an assigned bond graph (integer indices).

    Parameters
    ----------
    inc : sequence of list of int
        Bonds of each element (detector bonds left out).
    st : sequence of int
        Element index at the stroke end of each bond (-1 if open).
    types : sequence of str
        Element types.
    off : sequence of bool
        Off switched junctions.
    tail, head : sequence of int
        Bond ends.
    """

    def __init__(self, inc: Sequence[list[int]], st: Sequence[int], types: Sequence[str],
                 off: Sequence[bool], tail: Sequence[int], head: Sequence[int]):
        self.st, self.types, self.tail, self.head, self.off = st, types, tail, head, off
        adj: list[list[int]] = [[] for _ in range(2 * len(st))]
        self.adj = adj
        specs = {t: element_type(t) for t in set(types)}
        # Elements whose outputs are not computed algebraically from other bonds.
        self.origin = [specs[t].origin for t in types]
        self.resistor = [specs[t].category == "resistor" for t in types]
        for n, bonds in enumerate(inc):
            # The edges of an algebraic element come from its declaration.
            # Every bond in ``inc`` has its stroke once SCAP has run (step 4).
            edges = specs[types[n]].edges
            if edges is None or off[n] or not bonds:
                continue
            edges(adj, n, bonds, st)

    def components(self) -> list[list[int]]:
        """Strongly connected components of more than one node (Tarjan, iterative)."""
        adj = self.adj
        n = len(adj)
        index = [0] * n              # 0: not visited yet; visit numbers start at 1
        low = [0] * n
        on_stack = [False] * n
        stack: list[int] = []
        out: list[list[int]] = []
        counter = 1
        for root in range(n):
            if index[root] or not adj[root]:
                continue
            index[root] = low[root] = counter
            counter += 1
            stack.append(root)
            on_stack[root] = True
            # The recursion as two parallel stacks: node and next-edge position.
            call, pos = [root], [0]
            while call:
                v = call[-1]
                i = pos[-1]
                nbrs = adj[v]
                if i < len(nbrs):
                    w = nbrs[i]
                    pos[-1] = i + 1
                    if not index[w]:
                        index[w] = low[w] = counter
                        counter += 1
                        stack.append(w)
                        on_stack[w] = True
                        call.append(w)
                        pos.append(0)
                    elif on_stack[w] and index[w] < low[v]:
                        low[v] = index[w]
                    continue
                call.pop()
                pos.pop()
                if call and low[v] < low[call[-1]]:
                    low[call[-1]] = low[v]
                if low[v] == index[v]:
                    k = len(stack) - 1
                    while stack[k] != v:
                        k -= 1
                    comp = stack[k:]
                    del stack[k:]
                    for w in comp:
                        on_stack[w] = False
                    if len(comp) > 1:
                        out.append(comp)
        return out

    def algebraic_loops(self) -> list[tuple[list[int], list[int]]]:
        """``(R elements, bonds)`` of each algebraic loop, file order, sorted by first bond."""
        # The efforts and the flows of a loop of the junction structure alone
        # form two components over the same bonds: merge components that
        # share a bond (union-find over bonds).
        parent: dict[int, int] = {}

        def find(b: int) -> int:
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            return b

        for comp in self.components():
            bonds_c = {v // 2 for v in comp}
            for b in bonds_c:
                parent.setdefault(b, b)
            first = find(next(iter(bonds_c)))
            for b in bonds_c:
                parent[find(b)] = first
        groups: dict[int, list[int]] = {}
        for b in parent:
            groups.setdefault(find(b), []).append(b)
        loops = []
        for members in groups.values():
            bonds = sorted(members)
            rs = set()
            for b in bonds:
                for n in (self.tail[b], self.head[b]):
                    if self.resistor[n]:
                        rs.add(n)
            loops.append((sorted(rs), bonds))
        loops.sort(key=lambda lp: lp[1][0])
        return loops

    def dependencies(self, bond: int, element: int) -> list[int]:
        """Sources, storage and off junctions the input of ``element`` on ``bond`` comes from.

        The input is the effort when ``element`` has the stroke, else the flow.
        Returns element indices in file order, ``element`` itself left out.
        """
        st = self.st
        start = 2 * bond + (0 if st[bond] == element else 1)
        radj: list[list[int]] | None = getattr(self, "_radj", None)
        if radj is None:
            radj = [[] for _ in self.adj]
            for u, vs in enumerate(self.adj):
                for v in vs:
                    radj[v].append(u)
            self._radj = radj
        seen = {start}
        todo = [start]
        found = set()
        while todo:
            v = todo.pop()
            preds = radj[v]
            if preds:
                for u in preds:
                    if u not in seen:
                        seen.add(u)
                        todo.append(u)
                continue
            b = v // 2
            # Effort of b comes from the end without the stroke, flow from the other.
            src = st[b] if v % 2 else (self.head[b] if st[b] == self.tail[b] else self.tail[b])
            if src != element and (self.off[src] or self.origin[src]):
                found.add(src)
        return sorted(found)
