"""Structural fault signatures of a bond graph, per mode: what each fault can reach.

Two structural views of one mode, both read from the bond graph alone (no
numbers):

* **Causal paths** (:func:`reachability`): in the causal graph of the mode's
  integral causality (every algebraic relation of the junctions, R, TF and
  GY, plus the dynamic link input -> state -> output of each storage
  element), the detectors reachable from a fault. This is what a residual
  built from a single output ``y_j`` and the known inputs sees (the
  single-output observers of the reference paper): fault ``f`` can move
  residual ``j`` iff a causal path leads from ``f`` to detector ``j``.
* **Analytical redundancy** (:func:`structural_model`, :func:`isolability`):
  the mode's equations as a bipartite structure (equations x unknowns, the
  fault of each equation, the known inputs and measurements) and its
  Dulmage-Mendelsohn over-determined part. A fault is *detectable* when its
  equation lies in the over-determined part (some analytical redundancy
  relation contains it); fault ``fi`` is *isolable from* ``fj`` when it stays
  detectable once the equations of ``fj`` are removed (a residual decoupled
  from ``fj`` sees ``fi``). This is the best any residual generator can do
  with these sensors, and what ``faultdiagnosistoolbox`` computes
  (``IsolabilityAnalysis``, mixed causality) on the same structure.

Fault classes (:func:`fault_candidates`): a sensor fault on each detector, an
actuator fault on each input (input sources and signals), a component fault
on each R, C, I, TF and GY (a change of its parameter) and a stuck switch on
each switched junction. Sensor placement (:func:`splitting_sensors`): which
extra measurement of a bond's effort or flow makes a group of faults that
cannot be told apart isolable.

Conventions
-----------
* Unknowns: ``e:<bond>``, ``f:<bond>`` for every power bond (detector bonds
  are measurements, not bonds of the structure), ``x:<C|I>`` and
  ``dx:<C|I>`` for each storage element (state and its derivative, linked
  by a differential constraint, ``faultdiagnosistoolbox``'s 3/2 entries),
  ``theta:<element>`` for each component's parameter and ``sigma:<junction>``
  for each switch state. A component or switch fault sits in the one
  equation ``theta = nominal + fault`` (``sigma = scheduled + fault``), so it
  reaches every law that reads that parameter (both laws of a TF or GY, all
  equations of a junction).
* Known: ``u:<input>`` and ``y:<detector>``.
* A modulated source reads the detectors' *true* values (as the simulator
  does): a sensor fault does not feed back through it.

Notes
-----
Structural results are generic: they hold for almost all parameter values.
A numeric check on the derived model (``diagnosis.fault_signatures``) tells
where special values cancel a path. Mixed causality (derivatives allowed) is
assumed throughout, as in continuous-time residual generation.

References
----------
M. A. Djeziri, R. Merzouki, B. Ould Bouamama, G. Dauphin-Tanguy, "Robust
fault diagnosis by using bond graph approach", IEEE/ASME Trans.
Mechatronics 12(6), 2007 (fault signature matrix from ARRs of the
diagnostic bond graph).

M. Krysander, J. Aslund, M. Nyberg, "An efficient algorithm for finding
minimal overconstrained subsystems for model-based diagnosis", IEEE Trans.
SMC-A 38(1), 2008; E. Frisk, M. Krysander, D. Jung, "A toolbox for analysis
and design of model based diagnosis systems for large scale models", IFAC
World Congress 2017 (``faultdiagnosistoolbox``).

A. L. Dulmage, N. S. Mendelsohn, "Coverings of bipartite graphs", Canad. J.
Math. 10, 1958.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np

from .model import BondGraph

__all__ = ["FaultCandidate", "StructuralModel", "SensorCandidate", "fault_candidates",
           "structural_model", "overdetermined", "detectable", "isolability",
           "reachability", "sensor_candidates", "splitting_sensors", "groups", "FAULT_KINDS"]

#: Fault classes in report order.
FAULT_KINDS = ("sensor", "actuator", "component", "switch")
_COMPONENT_TYPES = ("R", "C", "I", "TF", "GY")


@dataclass(frozen=True)
class FaultCandidate:
    """One fault hypothesis.

    Attributes
    ----------
    kind : {"sensor", "actuator", "component", "switch"}
    target : str
        Detector (output), input, element or switched junction name.
    parameter : str or None
        Component faults: the one parameter the element's value is a
        function of (``k1`` for a C of value ``1/k1``; None when it reads
        several).
    """

    kind: str
    target: str
    parameter: str | None = None

    @property
    def name(self) -> str:
        return f"{self.kind}:{self.target}"

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class SensorCandidate:
    """A measurement that could be added: the effort or flow ``variable`` (an unknown)."""

    variable: str
    label: str


@dataclass(frozen=True)
class StructuralModel:
    """The equations of one mode as an incidence structure.

    ``X[e, v]`` is 1 when unknown ``v`` appears in equation ``e`` (3 for the
    derivative and 2 for the integrated variable of a differential
    constraint); ``F[e, k]`` when fault ``k`` does, ``Z[e, z]`` for known
    variable ``z``. The shape conventions are those of
    ``faultdiagnosistoolbox.DiagnosisModel({"type": "MatrixStruc", ...})``.
    """

    mode: str
    equations: tuple[str, ...]
    unknowns: tuple[str, ...]
    known: tuple[str, ...]
    faults: tuple[FaultCandidate, ...]
    X: np.ndarray
    F: np.ndarray
    Z: np.ndarray

    def fault_index(self, fault: FaultCandidate | str) -> int:
        name = fault if isinstance(fault, str) else fault.name
        for k, f in enumerate(self.faults):
            if f.name == name:
                return k
        raise KeyError(name)

    def with_sensor(self, variable: str) -> "StructuralModel":
        """This structure plus a fault-free measurement of unknown ``variable``."""
        v = self.unknowns.index(variable)
        ne = self.X.shape[0]
        X = np.vstack([self.X, np.zeros((1, self.X.shape[1]), dtype=self.X.dtype)])
        X[ne, v] = 1
        F = np.vstack([self.F, np.zeros((1, self.F.shape[1]), dtype=self.F.dtype)])
        Z = np.hstack([self.Z, np.zeros((ne, 1), dtype=self.Z.dtype)])
        Z = np.vstack([Z, np.zeros((1, Z.shape[1]), dtype=Z.dtype)])
        Z[ne, -1] = 1
        return StructuralModel(self.mode, self.equations + (f"sensor on {variable}",),
                               self.unknowns, self.known + (f"z:{variable}",), self.faults, X, F, Z)


# -- fault classes ---------------------------------------------------------------
def fault_candidates(model: BondGraph) -> list[FaultCandidate]:
    """Every single-fault hypothesis of ``model``, in :data:`FAULT_KINDS` order, file order."""
    out = [FaultCandidate("sensor", d) for d in model.outputs]
    out += [FaultCandidate("actuator", name) for name in model.inputs]
    for e in model.elements.values():
        if e.type in _COMPONENT_TYPES:
            free = [] if e.value is None else [x.name for x in e.value.free_symbols
                                                 if x.name in model.parameters]
            par = free[0] if len(free) == 1 else None
            out.append(FaultCandidate("component", e.name, par))
    out += [FaultCandidate("switch", j) for j in model.switches]
    return out


# -- equations -------------------------------------------------------------------
class _Builder:
    def __init__(self):
        self.eqs: list[str] = []
        self.rows: list[dict[str, int]] = []
        self.frows: list[set[str]] = []
        self.zrows: list[set[str]] = []
        self.unknowns: dict[str, None] = {}
        self.known: dict[str, None] = {}

    def add(self, label, unknowns, known=(), faults=(), diff=None):
        row = {v: 1 for v in unknowns}
        if diff is not None:                     # (derivative, integrated)
            row[diff[0]], row[diff[1]] = 3, 2
        for v in row:
            self.unknowns.setdefault(v)
        for z in known:
            self.known.setdefault(z)
        self.eqs.append(label)
        self.rows.append(row)
        self.frows.append(set(faults))
        self.zrows.append(set(known))


def structural_model(model: BondGraph, mode: str | None = None,
                     faults: Sequence[FaultCandidate] | None = None) -> StructuralModel:
    """The equations of ``mode`` as a structure (see the module conventions).

    Parameters
    ----------
    model : BondGraph
    mode : str, optional
        Default: the automaton's initial mode (or the only mode).
    faults : sequence of FaultCandidate, optional
        Default :func:`fault_candidates`.
    """
    mode = model.resolve_mode(mode)
    faults = list(fault_candidates(model) if faults is None else faults)
    by_target = {(f.kind, f.target): f.name for f in faults}
    off = model.off_junctions(mode)
    power = {b.name for b in model.bonds
             if not (model.elements[b.tail].is_detector or model.elements[b.head].is_detector)}
    e = lambda b: f"e:{b}"  # noqa: E731
    fl = lambda b: f"f:{b}"  # noqa: E731
    bld = _Builder()
    outputs = set(model.outputs)
    signals = set(model.signals)
    for el in model.elements.values():
        bonds = [b for b in model.bonds_of(el.name) if b.name in power]
        t = el.type
        if t in ("Se", "Sf", "MSe", "MSf"):
            var = (e if t in ("Se", "MSe") else fl)(bonds[0].name)
            if model.is_modulated(el):
                assert el.value is not None  # a modulated source has a value
                names = {s.name for s in el.value.free_symbols}
                reads = [_detector_variable(model, d, power) for d in sorted(names & outputs)]
                sig = sorted(names & signals)
                fs = [by_target[("actuator", s)] for s in sig if ("actuator", s) in by_target]
                bld.add(f"{t}:{el.name} = modulated", [var] + reads, [f"u:{s}" for s in sig], fs)
            else:
                fs = [by_target[("actuator", el.name)]] if ("actuator", el.name) in by_target else []
                bld.add(f"{t}:{el.name} source", [var], [f"u:{el.name}"], fs)
        elif t in _COMPONENT_TYPES:
            th = f"theta:{el.name}"
            fs = [by_target[("component", el.name)]] if ("component", el.name) in by_target else []
            bld.add(f"{el.name} parameter", [th], (), fs)
            if t == "R":
                b = bonds[0].name
                bld.add(f"R:{el.name} law", [e(b), fl(b), th])
            elif t in ("C", "I"):
                b = bonds[0].name
                x, dx = f"x:{el.name}", f"dx:{el.name}"
                # C: e = q/C, dq = f; I: f = p/I, dp = e
                co, rate = (e(b), fl(b)) if t == "C" else (fl(b), e(b))
                bld.add(f"{t}:{el.name} law", [co, x, th])
                bld.add(f"{t}:{el.name} balance", [dx, rate])
                bld.add(f"{t}:{el.name} integration", [], diff=(dx, x))
            else:
                b1, b2 = bonds[0].name, bonds[1].name
                if t == "TF":
                    bld.add(f"TF:{el.name} efforts", [e(b1), e(b2), th])
                    bld.add(f"TF:{el.name} flows", [fl(b1), fl(b2), th])
                else:
                    bld.add(f"GY:{el.name} effort 1", [e(b1), fl(b2), th])
                    bld.add(f"GY:{el.name} effort 2", [e(b2), fl(b1), th])
        elif el.is_junction:
            extra, fs = [], []
            if el.switch:
                sg = f"sigma:{el.name}"
                extra = [sg]
                if ("switch", el.name) in by_target:
                    fs = [by_target[("switch", el.name)]]
                bld.add(f"{el.name} switch state", [sg], (), fs)
            bond_names = [b.name for b in bonds]
            if el.name in off:
                # off 1-junction: zero flow on every bond; off 0-junction: zero effort
                zero = fl if el.type == "1" else e
                for b in bond_names:
                    bld.add(f"{el.type}:{el.name} off ({b})", [zero(b)] + extra)
            else:
                common, summed = (e, fl) if el.type == "0" else (fl, e)
                for b in bond_names[1:]:
                    bld.add(f"{el.type}:{el.name} equal ({bond_names[0]}, {b})",
                            [common(bond_names[0]), common(b)] + extra)
                bld.add(f"{el.type}:{el.name} balance", [summed(b) for b in bond_names] + extra)
        elif el.is_detector:
            var = _detector_variable(model, el.name, power)
            fs = [by_target[("sensor", el.name)]] if ("sensor", el.name) in by_target else []
            bld.add(f"{el.type}:{el.name} measurement", [var], [f"y:{el.name}"], fs)
    unknowns = list(bld.unknowns)
    known = list(bld.known)
    ui = {v: k for k, v in enumerate(unknowns)}
    zi = {v: k for k, v in enumerate(known)}
    fi = {f.name: k for k, f in enumerate(faults)}
    ne = len(bld.eqs)
    X = np.zeros((ne, len(unknowns)), dtype=np.int64)
    F = np.zeros((ne, len(faults)), dtype=np.int64)
    Z = np.zeros((ne, len(known)), dtype=np.int64)
    for r, (row, fr, zr) in enumerate(zip(bld.rows, bld.frows, bld.zrows)):
        for v, val in row.items():
            X[r, ui[v]] = val
        for f in fr:
            F[r, fi[f]] = 1
        for z in zr:
            Z[r, zi[z]] = 1
    return StructuralModel(mode, tuple(bld.eqs), tuple(unknowns), tuple(known), tuple(faults),
                           X, F, Z)


def _detector_variable(model: BondGraph, detector: str, power: set) -> str:
    """The unknown a detector reads: its junction's common effort (De) or flow (Df)."""
    (db,) = model.bonds_of(detector)
    j = db.other(detector)
    first = next(b.name for b in model.bonds_of(j) if b.name in power)
    return ("e:" if model.elements[detector].type == "De" else "f:") + first


# -- Dulmage-Mendelsohn ------------------------------------------------------------
def overdetermined(X: np.ndarray) -> np.ndarray:
    """Rows of the structurally over-determined part ``M+`` of incidence ``X`` (sorted).

    ``M+`` is the set of equations reachable from an equation left unmatched
    by a maximum matching, along alternating paths (equation -> any of its
    unknowns -> the equation matched to that unknown).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    X = np.asarray(X)
    ne, nx_ = X.shape
    if ne == 0:
        return np.zeros(0, dtype=int)
    B = csr_matrix((X != 0).astype(np.int8))
    # row r -> matched column (or -1); Hopcroft-Karp in C
    col_of = maximum_bipartite_matching(B, perm_type="column") if nx_ else -np.ones(ne, int)
    row_of = -np.ones(nx_, dtype=int)
    matched = col_of >= 0
    row_of[col_of[matched]] = np.flatnonzero(matched)
    indptr, indices = B.indptr, B.indices
    seen = ~matched
    todo = list(np.flatnonzero(seen))
    while todo:
        r = todo.pop()
        for c in indices[indptr[r]:indptr[r + 1]]:
            m = row_of[c]
            if m >= 0 and not seen[m]:
                seen[m] = True
                todo.append(m)
    return np.flatnonzero(seen)


def detectable(sm: StructuralModel) -> np.ndarray:
    """``(nf,)`` bool: the fault's equation lies in the over-determined part."""
    plus = np.zeros(sm.X.shape[0], dtype=bool)
    plus[overdetermined(sm.X)] = True
    return np.array([bool(np.any(plus[sm.F[:, k] > 0])) for k in range(sm.F.shape[1])])


def isolability(sm: StructuralModel, among: Sequence[int] | None = None) -> np.ndarray:
    """Single-fault structural isolability: ``im[i, j] = 1`` if ``fi`` is NOT isolable from ``fj``.

    ``faultdiagnosistoolbox``'s convention (``IsolabilityAnalysis``): ones on
    the diagonal; a fault that cannot be detected has a row of ones.
    ``among`` restricts the computation to those faults (others' rows and
    columns are left 1).
    """
    nf = sm.F.shape[1]
    idx = list(range(nf)) if among is None else list(among)
    im = np.ones((nf, nf), dtype=np.int64)
    for j in idx:
        keep = np.flatnonzero(sm.F[:, j] == 0)
        plus = keep[overdetermined(sm.X[keep])]
        seen = np.any(sm.F[plus] > 0, axis=0)
        for i in idx:
            if seen[i]:
                im[i, j] = 0
    return im


def groups(im: np.ndarray, names: Sequence[str], mask: np.ndarray | None = None
           ) -> list[list[str]]:
    """Groups of faults that cannot be told apart (mutually non-isolable), size >= 2.

    ``mask`` selects the faults considered (e.g. the detectable ones).
    """
    nf = im.shape[0]
    use = np.ones(nf, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    g = nx.Graph()
    g.add_nodes_from(k for k in range(nf) if use[k])
    for i in range(nf):
        for j in range(i + 1, nf):
            if use[i] and use[j] and im[i, j] and im[j, i]:
                g.add_edge(i, j)
    out = [sorted(c) for c in nx.connected_components(g) if len(c) > 1]
    return [[names[k] for k in c] for c in sorted(out)]


# -- causal paths -----------------------------------------------------------------
def reachability(model: BondGraph, mode: str | None = None,
                 faults: Sequence[FaultCandidate] | None = None, causality=None) -> np.ndarray:
    """``(nf, m)`` bool: a causal path leads from fault ``k`` to detector ``j`` in ``mode``.

    The causal graph is that of the mode's assigned causality (integral
    preferred, :func:`bondgraph.assign_causality`), with the dynamic link
    input -> output of every storage element (in integral or derivative
    causality), so the paths cover the dynamics. A sensor fault reaches its
    own detector only (modulated sources read the true value).
    """
    from .scap import assign_causality

    mode = model.resolve_mode(mode)
    faults = list(fault_candidates(model) if faults is None else faults)
    c = causality or assign_causality(model, mode)
    g = _causal_digraph(model, c)
    outs = model.outputs
    R = np.zeros((len(faults), len(outs)), dtype=bool)
    for k, f in enumerate(faults):
        if f.kind == "sensor":
            R[k, outs.index(f.target)] = True
            continue
        node = ("fault", f.kind, f.target)
        if node not in g:
            continue
        reached = nx.descendants(g, node)
        for j, d in enumerate(outs):
            R[k, j] = ("y", d) in reached
    return R


def _causal_digraph(model: BondGraph, c) -> nx.DiGraph:
    """Signal graph: ``("e"|"f", bond)``, ``("y", detector)``, ``("fault", kind, target)``."""
    st = c.strokes
    g = nx.DiGraph()
    off = c.off
    power = {b.name for b in model.bonds
             if not (model.elements[b.tail].is_detector or model.elements[b.head].is_detector)}
    outputs = set(model.outputs)

    def inp(b, el):     # the variable element ``el`` receives on bond ``b``
        return ("e", b) if st.get(b) == el else ("f", b)

    def out(b, el):     # the variable element ``el`` imposes on bond ``b``
        return ("f", b) if st.get(b) == el else ("e", b)

    for el in model.elements.values():
        bonds = [b.name for b in model.bonds_of(el.name) if b.name in power]
        t, n = el.type, el.name
        if t in ("Se", "Sf", "MSe", "MSf"):
            o = out(bonds[0], n)
            if model.is_modulated(el):
                assert el.value is not None  # a modulated source has a value
                names = {s.name for s in el.value.free_symbols}
                for d in names & outputs:
                    g.add_edge(("true", d), o)
                for s in names & set(model.signals):
                    g.add_edge(("fault", "actuator", s), o)
            else:
                g.add_edge(("fault", "actuator", n), o)
        elif t in _COMPONENT_TYPES:
            src = ("fault", "component", n)
            ins = [inp(b, n) for b in bonds]
            outs_ = [out(b, n) for b in bonds]
            for o in outs_:
                g.add_edge(src, o)
                for i in ins:
                    # R, C, I: input -> output (statically or through the state);
                    # TF/GY: each output depends on the other port's input
                    if t in ("R", "C", "I") or i[1] != o[1]:
                        g.add_edge(i, o)
        elif el.is_junction:
            switch_src = ("fault", "switch", n) if el.switch else None
            if n in off:
                var = "f" if t == "1" else "e"
                for b in bonds:
                    if switch_src:
                        g.add_edge(switch_src, (var, b))
                continue
            strong = [b for b in bonds if (st.get(b) == n) == (t == "0")]
            if len(strong) != 1:
                continue
            s = strong[0]
            # the junction imposes the strong bond's flow (0) or effort (1) and the
            # common effort (0) or flow (1) on every other bond
            outs_ = [("f", s)] if t == "0" else [("e", s)]
            for b in bonds:
                if b == s:
                    continue
                if t == "0":
                    g.add_edge(("e", s), ("e", b))
                    g.add_edge(("f", b), ("f", s))
                    outs_.append(("e", b))
                else:
                    g.add_edge(("f", s), ("f", b))
                    g.add_edge(("e", b), ("e", s))
                    outs_.append(("f", b))
            if switch_src:
                for o in outs_:
                    g.add_edge(switch_src, o)
        elif el.is_detector:
            v = _detector_variable(model, n, power)
            kind, b = v.split(":", 1)
            g.add_edge((kind, b), ("true", n))
            g.add_edge(("true", n), ("y", n))
    return g


# -- sensor placement --------------------------------------------------------------
def sensor_candidates(model: BondGraph) -> list[SensorCandidate]:
    """Measurable variables not measured yet, one per physical quantity.

    The common effort of each 0-junction and the common flow of each
    1-junction (unless a detector already reads it), then the effort of each
    bond not at a 0-junction and the flow of each bond not at a 1-junction
    (an effort across one element between 1-junctions, a flow through one
    element between 0-junctions).
    """
    power = [b for b in model.bonds
             if not (model.elements[b.tail].is_detector or model.elements[b.head].is_detector)]
    pnames = {b.name for b in power}
    measured = {_detector_variable(model, d, pnames) for d in model.outputs}
    out, seen = [], set()
    for el in model.elements.values():
        if not el.is_junction:
            continue
        first = next((b.name for b in model.bonds_of(el.name) if b.name in pnames), None)
        if first is None:
            continue
        var = ("e:" if el.type == "0" else "f:") + first
        seen |= {("e:" if el.type == "0" else "f:") + b.name for b in model.bonds_of(el.name)}
        if var not in measured:
            what = "effort" if el.type == "0" else "flow"
            out.append(SensorCandidate(var, f"{'De' if el.type == '0' else 'Df'} on the "
                                            f"{el.type}-junction {el.name} (common {what})"))
    for b in power:
        ends = f"{b.tail} -> {b.head}"
        for kind, what in (("e", "effort"), ("f", "flow")):
            var = f"{kind}:{b.name}"
            if var in seen or var in measured:
                continue
            seen.add(var)
            out.append(SensorCandidate(var, f"{what} of bond {b.name} ({ends})"))
    return out


def splitting_sensors(sm: StructuralModel, group: Sequence[str],
                      candidates: Sequence[SensorCandidate]) -> list[tuple[SensorCandidate, int]]:
    """Candidates that make some pairs of ``group`` isolable, with the number of pairs split.

    Sorted by pairs split (most first), then candidate order. A pair counts
    as split when the two faults become mutually isolable.
    """
    idx = [sm.fault_index(n) for n in group]
    out = []
    for c in candidates:
        if c.variable not in sm.unknowns:
            continue
        im = isolability(sm.with_sensor(c.variable), among=idx)
        n = sum(1 for a in range(len(idx)) for b in range(a + 1, len(idx))
                if not im[idx[a], idx[b]] and not im[idx[b], idx[a]])
        if n:
            out.append((c, n))
    order = {id(c): k for k, c in enumerate(candidates)}
    out.sort(key=lambda cn: (-cn[1], order[id(cn[0])]))
    return out
