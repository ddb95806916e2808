"""The compiled path of :meth:`bondgraph.simulation.Simulator.run`: when it applies, its tables, the call.

:func:`plan` decides once per simulator whether a run can be done by the
kernel of :mod:`bondgraph.flow_kernel` and stacks the numeric data of every
mode (discretisation tables, guard maps, truth tables of the guards,
inter-sample solutions); :func:`run` does one run with it. The reference path
stays in :mod:`bondgraph.simulation` and is used whenever a condition fails.

Conditions (everything else runs on the reference path)
--------------------------------------------------------
* kernels enabled (:mod:`bondgraph.compiled`: numba installed, not switched off);
* no actuator, discrete (stuck switch) faults: sensor faults and noise are
  applied to the outputs afterwards and are fine;
* inputs constant over the run (constants or the model's source values);
* every declared mode derivable with the same states (the same storage
  elements in integral causality), so that states carry over unchanged;
* every guard affine in the outputs, at most 12 relations per mode;
* the inter-sample solution of each mode available in compiled form:
  ``||[[A, B], [0, 0]] dt||_1 <= 1`` (Taylor series) or a well-conditioned
  eigenbasis (as checked by :class:`~bondgraph.flow.LinearFlow`).
"""
from __future__ import annotations

import numpy as np

from .errors import HybondError, SimulationError
from .faults import SensorFault
from .flow import CHUNK

__all__ = ["plan", "run", "Plan", "MAX_RELATIONS"]

MAX_RELATIONS = 12
_TABLE_BYTES = 64 << 20   # above this the kernel runs the plain recursion instead of the tables
_PAUSE = 1 << 18          # samples between progress reports
#: Runs at least this long use the scan generated for the system's size
#: (bondgraph.flow_kernel_gen: the same numbers, ~2.5x faster; compiled once per
#: size and installation, which costs more than a short run).
GENERATE_FROM = 500_000


class Plan:
    """Stacked numeric data of every mode for :func:`bondgraph.flow_kernel.run`."""

    def __init__(self, names, union, arrays, use_tab):
        self.names = names
        self.index = {m: i for i, m in enumerate(names)}
        self.union = union
        self.arrays = arrays
        self.use_tab = use_tab


def plan(sim) -> Plan | None:
    """The kernel's data for ``sim`` (a Simulator), or None when a condition fails."""
    if any(not isinstance(f, SensorFault) for f in sim.faults):
        return None
    names = list(sim.model.modes)
    try:
        systems = [sim.system(m) for m in names]
    except HybondError:
        return None
    union = sim._state_union()
    ref = systems[0].ss
    for s in systems:
        if (list(s.ss.states) != union or list(s.ss.state_elements) != list(ref.state_elements)
                or s.ss.state_kind != ref.state_kind):
            return None
    n, p = systems[0].n, systems[0].p
    if n == 0:
        return None
    M = len(names)
    guards = [sim.guards(m, m) for m in names]
    R = max([len(g.rel_fns) for g in guards] + [1])
    if R > MAX_RELATIONS:
        return None
    for g in guards:
        if g and not g.affine:
            return None
        if g and any(t not in names for t in g.targets):
            return None
    dt = sim.dt
    m_out = systems[0].C.shape[0]
    nrel = np.zeros(M, np.int64)
    ops = np.zeros((M, R), np.int64)
    Hx, Hu, hb = np.zeros((M, n, R)), np.zeros((M, p, R)), np.zeros((M, R))
    Sx, Su = np.zeros((M, n, R)), np.zeros((M, p, R))
    tgt = -np.ones((M, 1 << R), np.int64)
    pkind = np.zeros(M, np.int64)
    Maug = np.zeros((M, n + p, n + p))
    lam = np.zeros((M, n + p), complex)
    V = np.zeros((M, n + p, n + p), complex)
    Vinv = np.zeros((M, n + p, n + p), complex)
    Phi, Gam = np.zeros((M, n, n)), np.zeros((M, n, p))
    C, D = np.zeros((M, m_out, n)), np.zeros((M, m_out, p))
    code = {">=": 0, ">": 1, "<=": 2, "<": 3}
    for q, (s, g) in enumerate(zip(systems, guards)):
        Phi[q], Gam[q], C[q], D[q] = s.Phi, s.Gam, s.C, s.D
        Maug[q] = s._M
        if np.abs(s._M * dt).sum(axis=0).max() <= 1.0:
            pkind[q] = 0
        elif s._eig is not None:
            pkind[q] = 1
            lam[q], V[q], Vinv[q] = s._eig
        else:
            return None
        if not g:
            continue
        r = len(g.rel_fns)
        nrel[q] = r
        ops[q, :r] = [code[o] for o in g.rel_ops]
        Acoef, b = g._affine
        CA = s.C.T @ Acoef                      # the maps of CompiledGuards.values/slopes
        Hx[q, :, :r], Hu[q, :, :r], hb[q, :r] = CA, s.D.T @ Acoef, b
        Sx[q, :, :r], Su[q, :, :r] = s.A.T @ CA, s.B.T @ CA
        # Truth table of the guards: every combination of relation truths at once,
        # through the guards' own boolean functions.
        combos = ((np.arange(1 << r)[:, None] >> np.arange(r)[None, :]) & 1).astype(bool)
        hold = g.holds(combos)
        first = np.where(hold.any(axis=1), np.argmax(hold, axis=1), -1)
        tgt[q, :1 << r] = [names.index(g.targets[c]) if c >= 0 else -1 for c in first]
    use_tab = M * (CHUNK + 1) * n * (n + p) * 8 <= _TABLE_BYTES
    if use_tab:
        P = np.empty((M, CHUNK + 1, n, n))
        G = np.empty((M, CHUNK + 1, n, p))
        for q, s in enumerate(systems):
            Pq, Gq = s.chunk()
            P[q], G[q] = Pq.reshape(CHUNK + 1, n, n), Gq.reshape(CHUNK + 1, n, p)
    else:
        P, G = np.zeros((1, 1, 1, 1)), np.zeros((1, 1, 1, 1))
    arrays = dict(P=P, G=G, Phi=Phi, Gam=Gam, pkind=pkind, Maug=Maug, lam=lam, V=V, Vinv=Vinv,
                  nrel=nrel, ops=ops, Hx=Hx, Hu=Hu, hb=hb, Sx=Sx, Su=Su, tgt=tgt, C=C, D=D)
    return Plan(names, union, arrays, use_tab)


def run(sim, pl: Plan, N: int, U_nom: np.ndarray, x: np.ndarray, q0: str, progress, zeno_error):
    """One run on the kernel: ``(X, mode codes, Y, events)``; raises like the reference.

    ``Y`` are the true outputs, each sample with the output map of its mode
    (inputs are constant: ``U`` is ``U_nom[0]`` on every row)."""
    from . import flow_kernel as fk

    a = pl.arrays
    n = x.shape[0]
    X = np.empty((N + 1, n))
    Y = np.empty((N + 1, a["C"].shape[1]))
    qi = np.empty(N + 1, np.int32)
    ev_t, ev_a, ev_b = np.empty(64), np.empty(64, np.int32), np.empty(64, np.int32)
    st = np.array([0.0, 0.0, 1.0, 0.0])
    u = np.ascontiguousarray(U_nom[0], dtype=float)
    x = np.array(x, dtype=float)
    window = sim.zeno_window
    g_stop = N + 1 if progress is None else _PAUSE
    kern = fk.run  # the generic kernel; long runs take the generated scan
    if N >= GENERATE_FROM and pl.use_tab:
        from .flow_kernel_gen import driver
        kern = driver(n, u.shape[0], Y.shape[1], a["Hx"].shape[2]) or fk.run
    while True:
        status, ev_t, ev_a, ev_b = kern(
            N, sim.dt, u, x, pl.index[q0], a["P"], a["G"], pl.use_tab, CHUNK, a["Phi"], a["Gam"],
            a["pkind"], a["Maug"], a["lam"], a["V"], a["Vinv"], a["nrel"], a["ops"], a["Hx"],
            a["Hu"], a["hb"], a["Sx"], a["Su"], a["tgt"], a["C"], a["D"], X, qi, Y, ev_t, ev_a, ev_b, st,
            sim.zeno_count, window, sim.max_events, g_stop)
        if status != fk.PAUSED:
            break
        q0 = pl.names[qi[int(st[1]) - 1]]
        progress(min(1.0, (st[1] - 1) / N))
        g_stop += _PAUSE
    nev = int(st[3])
    names = pl.names
    events = [(float(ev_t[i]), names[ev_a[i]], names[ev_b[i]]) for i in range(nev)]
    if status == fk.ZENO:
        raise zeno_error(events)
    if status == fk.MAX_EVENTS:
        raise SimulationError(f"more than max_events = {sim.max_events} switches by "
                              f"t = {events[-1][0]:.9g} s")
    if status == fk.NO_ROOT:
        raise SimulationError(f"a switching instant could not be located after t = {st[0]:.9g} s "
                              f"(root finding did not converge)")
    return X, qi, Y, events


def mode_names(pl: Plan, qi: np.ndarray) -> np.ndarray:
    """``np.array(names)[qi]`` without a gather of strings: one compiled copy of code points."""
    from . import flow_kernel as fk

    table = np.array(pl.names, dtype=str)
    L = max(table.dtype.itemsize // 4, 1)
    codes = np.ascontiguousarray(table).view(np.uint32).reshape(len(pl.names), L)
    out = np.empty((qi.shape[0], L), np.uint32)
    fk.fill_modes(qi, codes, out)
    return out.view(table.dtype).reshape(qi.shape[0])

