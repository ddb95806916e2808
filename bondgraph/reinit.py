"""State re-initialisation at a mode switch: energy variables and storage constraints.

When a switch changes which storage elements are states, the state of the new
mode is computed from the energy variables (momenta ``p`` of I, displacements
``q`` of C) of *every* storage element, not copied by position.

The rule
--------
1. Energy variables of the old mode: its states, plus those of its storage
   elements in derivative causality, from the old mode's constraints.
2. If the new mode has the same storage elements as states, they are kept as
   they are (energy variables are continuous).
3. Otherwise the new mode's junction structure constrains the energy
   variables, ``K z + L u = 0`` (e.g. two capacitors joined on a 0-junction:
   ``q1/C1 = q2/C2``). The new ``z`` is the projection of the old one onto
   that set in the metric of the storage constants,
   ``W = diag(1/C, 1/I)``::

       z+ = z- - W^-1 K^T (K W^-1 K^T)^+ (K z- + L u)

   The jump ``z+ - z-`` is then in the range of ``W^-1 K^T``, which is exactly
   the impulse that a power-conserving junction structure can carry: charge
   (momentum) is conserved over the elements the constraint joins, e.g.
   ``q1 + q2`` for the two capacitors, and the dissipated energy is the
   classical one of the impulsive equalisation. An off junction acts as a zero
   flow (effort) source, so a storage element it blocks loses its energy
   variable entirely (an inertia stopped by a closing valve).

Notes
-----
``K, L`` are found numerically and independently of causality: with every
storage element's co-energy given (``e_C = q/C``, ``f_I = p/I``), the linear
equations of the bond graph in the bond efforts and flows, ``G w = H z + J u``,
are consistent iff ``N^T (H z + J u) = 0`` for a basis ``N`` of the left null
space of ``G``. Modulated sources, resistors with a nonlinear ``law:`` and
modulated two-ports (MTF, MGY) are left free (no equation), which may make the
constraint set larger than the true one; switched systems with modulated
sources in a derivative-causality loop are not supported by this rule. Storage
elements need constant values (``W``): the nonlinear simulator uses this map
only when no storage element has a law.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import sympy

from .elements import element_type
from .errors import HybondError
from .model import BondGraph
from .statespace import StateSpaceModel

__all__ = ["StorageMap", "storage_constraints"]


def storage_constraints(model: BondGraph, off: frozenset[str], values: Mapping,
                        inputs: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``K, L`` with ``K z + L u = 0`` the constraints on the storage energy variables.

    Parameters
    ----------
    model : BondGraph
    off : frozenset of str
        Switched junctions off in the mode.
    values : mapping
        Parameter symbol -> number (:meth:`BondGraph.parameter_values`).
    inputs : sequence of str
        Input order of ``u``.

    Returns
    -------
    K : ndarray, shape (r, n_storage)
        Columns: :attr:`BondGraph.storage_elements` in file order; rows are
        orthonormal combinations of the junction-structure equations.
    L : ndarray, shape (r, n_inputs)
    """
    bonds = model.bonds
    bix = {b.name: i for i, b in enumerate(bonds)}
    storage = [e.name for e in model.storage_elements]
    six = {n: i for i, n in enumerate(storage)}
    uix = {n: i for i, n in enumerate(inputs)}
    rows_w, rows_z, rows_u = [], [], []

    def E(b):
        return 2 * bix[b.name]

    def F(b):
        return 2 * bix[b.name] + 1

    def eq(w, z=None, u=None):
        rows_w.append(w)
        rows_z.append(z or {})
        rows_u.append(u or {})

    def val(el) -> float:
        if el.law is not None:
            raise _NotConstant(el.name)
        try:
            return float(model.element_value(el.name).xreplace(values))
        except TypeError:  # modulated (reads states, outputs or signals)
            raise _NotConstant(el.name) from None

    ctx = _RowContext(E, F, eq, val, six, uix, off)
    for el in model.elements.values():
        bs = model.bonds_of(el.name)
        if not bs:
            continue
        # The element's law as linear rows, from its declaration.
        rows = element_type(el.type).constraints
        if rows is not None:
            try:
                rows(ctx, el, bs)
            except _NotConstant:
                # a nonlinear law or a modulated two-port: left free, as a
                # modulated source (its relation is not a linear row)
                continue
    ne = len(rows_w)
    G = np.zeros((ne, 2 * len(bonds)))
    H = np.zeros((ne, len(storage)))
    J = np.zeros((ne, len(inputs)))
    for r, (w, z, u) in enumerate(zip(rows_w, rows_z, rows_u)):
        for c, v in w.items():
            G[r, c] += v
        for c, v in z.items():
            H[r, c] -= v  # G w - H' z = ...: move to the left-hand side
        for c, v in u.items():
            J[r, c] -= v
    # Consistency of G w + H z + J u = 0 in w: N^T (H z + J u) = 0.
    Uu, sv, _ = np.linalg.svd(G, full_matrices=True)
    tol = max(G.shape) * np.finfo(float).eps * (sv[0] if sv.size else 0.0) * 1e3
    rank = int(np.sum(sv > tol))
    Nl = Uu[:, rank:]
    K, L = Nl.T @ H, Nl.T @ J
    keep = np.linalg.norm(K, axis=1) > 1e-9 * max(1.0, np.abs(K).max(initial=0.0))
    K, L = K[keep], L[keep]
    if K.shape[0]:
        # An orthonormal row basis (drops duplicates).
        Uk, sk, Vk = np.linalg.svd(np.hstack([K, L]), full_matrices=False)
        r = int(np.sum(sk > 1e-9 * sk[0]))
        KL = Vk[:r]
        K, L = KL[:, :len(storage)], KL[:, len(storage):]
    return K, L


class _NotConstant(Exception):
    """An element whose relation is not a constant-coefficient row."""


class _RowContext:
    """What a type's ``constraints`` function writes with (see :mod:`bondgraph.elements`)."""

    __slots__ = ("E", "F", "eq", "val", "six", "uix", "off")

    def __init__(self, E, F, eq, val, six, uix, off):
        self.E, self.F, self.eq, self.val = E, F, eq, val
        self.six, self.uix, self.off = six, uix, off


class StorageMap:
    """Energy variables of all storage elements, and the switch rule of the module doc."""

    def __init__(self, model: BondGraph, values: Mapping):
        self.model = model
        self.values = values
        self.storage = [e.name for e in model.storage_elements]
        self.k = np.array([float(model.element_value(n).xreplace(values)) for n in self.storage])
        self._constraints: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def _ix(self, ss: StateSpaceModel) -> list[int]:
        return [self.storage.index(e) for e in ss.state_elements]

    def _scale(self, ss: StateSpaceModel) -> np.ndarray:
        """Energy variable per state: ``z = scale * x``."""
        if ss.state_kind == "energy":
            return np.ones(len(ss.states))
        return self.k[self._ix(ss)]

    def constraints(self, ss: StateSpaceModel) -> tuple[np.ndarray, np.ndarray]:
        mode = self._mode_off(ss)
        key = (mode, tuple(ss.inputs))
        if key not in self._constraints:
            self._constraints[key] = storage_constraints(self.model, mode, self.values, ss.inputs)
        return self._constraints[key]

    def _mode_off(self, ss: StateSpaceModel) -> frozenset[str]:
        m = self.model.modes.get(ss.mode)
        if m is not None:
            return frozenset(m.off)
        # A mode built on the fly for a stuck switch: name "<mode>[j=on,...]".
        base, _, forced = ss.mode.partition("[")
        off = set(self.model.modes[base].off)
        for item in forced.rstrip("]").split(","):
            j, _, state = item.partition("=")
            (off.discard if state == "on" else off.add)(j)
        return frozenset(off)

    def _shift(self, ss: StateSpaceModel) -> np.ndarray | None:
        """Numeric ``S`` of shifted states ``x~ = x - S u`` (None: not shifted)."""
        S = getattr(ss, "shift", None)
        if S is None:
            return None
        values = self.values
        if getattr(ss, "aux", None):   # a large loop in shared form: its auxiliaries' values
            from .statespace import _float_sum
            values = dict(values)
            memo: dict = {}
            for w, body in ss.aux:
                values[w] = _float_sum(body, values, memo)
        return np.array([[float(sympy.sympify(S[i, j]).xreplace(values))
                          for j in range(S.shape[1])] for i in range(S.shape[0])], dtype=float)

    def energy(self, x: np.ndarray, ss: StateSpaceModel, u: np.ndarray) -> np.ndarray:
        """All storage energy variables from the states ``x`` of ``ss`` (and ``u``)."""
        z = np.zeros(len(self.storage))
        ix = self._ix(ss)
        S = self._shift(ss)
        if S is not None:  # shifted states: the physical ones are x~ + S u
            x = np.asarray(x, dtype=float) + S @ np.asarray(u, dtype=float)
        z[ix] = self._scale(ss) * x
        dep = [i for i in range(len(self.storage)) if i not in ix]
        if dep:
            K, L = self.constraints(ss)
            if K.shape[0]:
                rhs = -(K[:, ix] @ z[ix] + L @ u)
                z[dep] = np.linalg.lstsq(K[:, dep], rhs, rcond=None)[0]
        return z

    def carry(self, x: np.ndarray, old: StateSpaceModel, new: StateSpaceModel,
              u: np.ndarray) -> np.ndarray:
        """State of mode ``new`` right after switching from ``old`` in state ``x``."""
        if list(old.state_elements) == list(new.state_elements) and \
                old.state_kind == new.state_kind and list(old.states) == list(new.states):
            return np.array(x, dtype=float, copy=True)
        z = self.energy(x, old, u)
        if set(new.state_elements) != set(old.state_elements):
            K, L = self.constraints(new)
            if K.shape[0]:
                Winv = np.diag(self.k)
                r = K @ z + L @ u
                z = z - Winv @ K.T @ np.linalg.pinv(K @ Winv @ K.T) @ r
        x_new = z[self._ix(new)] / self._scale(new)
        S = self._shift(new)
        return x_new - S @ np.asarray(u, dtype=float) if S is not None else x_new

    def completion(self, ss: StateSpaceModel, union: Sequence[str]) -> tuple[np.ndarray, np.ndarray] | None:
        """Linear maps ``(Mx, Mu)``: union-state values ``= Mx x + Mu u`` in mode ``ss``.

        Union states (named ``p_/q_/f_/e_<element>``) that are not states of
        ``ss`` get their constrained value; None when a name is not understood.
        """
        n, p = len(ss.states), len(ss.inputs)
        Mz_x = np.zeros((len(self.storage), n))
        Mz_u = np.zeros((len(self.storage), p))
        for j in range(n):  # z is linear in (x, u): evaluate on unit vectors
            e = np.zeros(n)
            e[j] = 1.0
            Mz_x[:, j] = self.energy(e, ss, np.zeros(p))
        for j in range(p):
            e = np.zeros(p)
            e[j] = 1.0
            Mz_u[:, j] = self.energy(np.zeros(n), ss, e)
        Mx = np.zeros((len(union), n))
        Mu = np.zeros((len(union), p))
        for r, name in enumerate(union):
            prefix, _, el = name.partition("_")
            if el not in self.storage:
                return None
            i = self.storage.index(el)
            scale = 1.0 if prefix in ("p", "q") else 1.0 / self.k[i]
            Mx[r], Mu[r] = scale * Mz_x[i], scale * Mz_u[i]
        return Mx, Mu


def state_union(model: BondGraph,
                states_of: Callable[[str], tuple[Sequence[str], Sequence[str]]]) -> list[str]:
    """States of every declared mode, in storage-element file order.

    ``states_of(mode)`` gives a mode's ``(states, state_elements)``; a mode it
    cannot derive (:class:`HybondError`) adds no column: it fails when (if) it
    is entered, with its own message. Shared by the linear and the nonlinear
    simulator so both name the union's columns alike.
    """
    order = {e.name: i for i, e in enumerate(model.storage_elements)}
    names: dict[str, int] = {}
    for mode in model.modes:
        try:
            states, elements = states_of(mode)
        except HybondError:
            continue
        for s, el in zip(states, elements):
            names.setdefault(s, order.get(el, len(order)))
    return sorted(names, key=lambda s: names[s])
