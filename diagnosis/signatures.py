"""Fault signatures per mode: structural (from the bond graph) checked on the derived model.

:func:`fault_signatures` answers, for every mode of a switched model and
every single fault (sensor, actuator, component, stuck switch):

* which residuals it moves: ``transfer[f, j]``, the fault's transfer to
  output ``j`` is nonzero, which is exactly when it moves the residual
  ``r_ij`` of the single-output observer of mode ``i`` and output ``j``
  (scheme ``"dos"``, the reference paper's), or, for the generalized
  scheme (``"gos"``: observer ``O_ij`` reads every output but ``y_j``, its
  residual is its innovation), when it moves some output other than
  ``y_j`` (a sensor fault on ``y_k``: every ``O_ij`` with ``j != k``);
* which faults can be told apart with these sensors at all (numeric
  isolability, any residual generator), and which cannot (groups);
* with a bond graph, the same from the structure (causal paths,
  Dulmage-Mendelsohn, :mod:`bondgraph.signatures`) and every disagreement
  between structure and numbers (a cancellation at these parameter values).

Conventions
-----------
Fault directions on ``x' = A x + B u, y = C x + D u`` of mode ``i``: a
sensor fault on ``y_j`` enters ``y`` as ``e_j``; an actuator fault on input
``p`` as the column ``(B_p, D_p)``; a component fault as the range of
``d[A B; C D]/d theta`` (central difference on the parameter the element's
value is, relative step 1e-6) applied to a generic excitation ``[x; u]``
(one fault signal, as the parameter is one unknown); a stuck switch as the
difference of the matrices with that junction flipped, likewise. ``im[a, b] = 1`` when
fault ``a`` is NOT isolable from fault ``b`` (``faultdiagnosistoolbox``'s
convention, ones on the diagonal).

Notes
-----
The transfer ``G_f(s) = C (sI - A)^-1 B_f + D_f`` is evaluated at four
complex frequencies spread over the modes' spectrum; an entry counts as
nonzero above 1e-9 of the size its terms could have. Isolability of ``a``
from ``b``: ``rank [G_b G_a] > rank G_b`` at some frequency (Nyberg's rank
condition for linear residual generation), with rows scaled per output and
columns per fault. For the DOS residual the observer gain does not matter:
``r_ij = (det(sI - A) / det(sI - A + L c_j)) (y_j - yhat_j)`` in transfer
terms, a nonzero factor. Across modes a fault is detectable when it is in
some mode and ``a`` is isolable from ``b`` when it is in some mode the
system visits (the automaton's modes).

References
----------
M. Nyberg, "Criterions for detectability and strong detectability of faults
in linear systems", Int. J. Control 75(7), 2002.

M. A. Djeziri, R. Merzouki, B. Ould Bouamama, G. Dauphin-Tanguy, "Robust
fault diagnosis by using bond graph approach", IEEE/ASME Trans.
Mechatronics 12(6), 2007.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from bondgraph.errors import HybondError
from bondgraph.signatures import FaultCandidate

if TYPE_CHECKING:
    from bondgraph.model import BondGraph

__all__ = ["fault_signatures", "FaultSignatures", "ModeSignatures", "SignatureError"]

_SCHEMES = ("dos", "gos")


class SignatureError(HybondError):
    """A model that fault signatures cannot be computed for."""


@dataclass
class ModeSignatures:
    """Signatures of one mode.

    Attributes
    ----------
    mode : str
    transfer : (nf, m) bool array
        Numeric: the fault's transfer to output ``j`` is nonzero.
    residuals : (nf, m) bool array
        The fault moves residual ``r_ij`` of the scheme (DOS: ``transfer``).
    isolability : (nf, nf) int array
        Numeric isolability with every output, ``im[a, b] = 1`` if ``a`` is
        not isolable from ``b``.
    detectable : (nf,) bool array
    checked : (nf,) bool array
        False where the numeric direction could not be formed (a component
        whose value is a compound expression, a switch whose flipped mode
        cannot be derived); those rows take the structural answer.
    structural : (nf, m) bool array or None
        Causal paths fault -> detector (bond graph given).
    structural_isolability : (nf, nf) int array or None
    structural_detectable : (nf,) bool array or None
    mismatches : list of str
        Where structure and numbers disagree.
    """

    mode: str
    transfer: np.ndarray
    residuals: np.ndarray
    isolability: np.ndarray
    detectable: np.ndarray
    checked: np.ndarray
    structural: np.ndarray | None = None
    structural_isolability: np.ndarray | None = None
    structural_detectable: np.ndarray | None = None
    mismatches: list = field(default_factory=list)


@dataclass
class FaultSignatures:
    """:func:`fault_signatures`' result: per mode and across modes."""

    faults: list[FaultCandidate]
    outputs: list[str]
    modes: dict[str, ModeSignatures]
    scheme: str = "dos"
    model_name: str = ""
    model: BondGraph | None = None

    def splitting_sensors(self, group: Sequence[str], mode: str | None = None) -> list:
        """Added measurements that split ``group``: ``[(SensorCandidate, pairs split)]``.

        Structural (needs the bond graph). Across modes (``mode`` None) a
        pair is split when it is in some mode; the count is the best mode's.
        """
        from bondgraph import signatures as S

        if self.model is None:
            return []
        cands = S.sensor_candidates(self.model)
        modes = [mode] if mode is not None else list(self.modes)
        best: dict = {}
        for md in modes:
            sm = S.structural_model(self.model, md, self.faults)
            for c, n in S.splitting_sensors(sm, group, cands):
                if n > best.get(c.variable, (None, 0))[1]:
                    best[c.variable] = (c, n)
        order = {c.variable: k for k, c in enumerate(cands)}
        return sorted(best.values(), key=lambda cn: (-cn[1], order[cn[0].variable]))

    @property
    def fault_names(self) -> list[str]:
        return [f.name for f in self.faults]

    def isolability(self, mode: str | None = None) -> np.ndarray:
        """``im`` of one mode, or across modes (not isolable in any mode)."""
        if mode is not None:
            return self.modes[mode].isolability
        return np.min(np.stack([ms.isolability for ms in self.modes.values()]), axis=0)

    def detectable(self, mode: str | None = None) -> np.ndarray:
        if mode is not None:
            return self.modes[mode].detectable
        return np.any(np.stack([ms.detectable for ms in self.modes.values()]), axis=0)

    def groups(self, mode: str | None = None) -> list[list[str]]:
        """Detectable faults that cannot be told apart (size >= 2), one mode or across modes."""
        from bondgraph.signatures import groups

        return groups(self.isolability(mode), self.fault_names, self.detectable(mode))

    def isolable(self, mode: str | None = None) -> list[str]:
        """Detectable faults isolable from every other fault."""
        im, det = self.isolability(mode), self.detectable(mode)
        nf = len(self.faults)
        return [self.faults[a].name for a in range(nf)
                if det[a] and all(not im[a, b] for b in range(nf) if b != a)]

    def to_dict(self) -> dict:
        names = self.fault_names

        def part(mode):
            det = self.detectable(mode)
            d = {"detectable": [n for n, x in zip(names, det) if x],
                 "undetectable": [n for n, x in zip(names, det) if not x],
                 "isolable": self.isolable(mode), "groups": self.groups(mode)}
            if mode is not None:
                ms = self.modes[mode]
                d["residuals"] = {n: [o for o, x in zip(self.outputs, row) if x]
                                  for n, row in zip(names, ms.residuals)}
                d["mismatches"] = list(ms.mismatches)
            return d

        return {"model": self.model_name, "scheme": self.scheme, "faults": names,
                "outputs": list(self.outputs),
                "modes": {m: part(m) for m in self.modes}, "across_modes": part(None)}


def fault_signatures(model, *, scheme: str = "dos", faults: Sequence | None = None,
                     parameters: Mapping[str, float] | None = None) -> FaultSignatures:
    """Fault signatures of every mode, structural and numeric.

    Parameters
    ----------
    model : bondgraph.BondGraph, or mapping of mode name to StateSpaceModel or (A, B, C, D)
        A bond graph gives the structural part too (causal paths and
        analytical redundancy) and the component and switch faults; state
        space models alone give sensor, actuator and (for a
        ``StateSpaceModel``) parameter faults.
    scheme : {"dos", "gos"}
        Residuals of the single-output observers (the paper's) or of the
        generalized scheme (observer ``O_ij`` reads all outputs but ``y_j``).
    faults : sequence of bondgraph.signatures.FaultCandidate, optional
        Default: every candidate of the model.
    parameters : mapping, optional
        Parameter values overriding the model's (numeric part).

    Returns
    -------
    FaultSignatures
    """
    if scheme not in _SCHEMES:
        raise SignatureError(f"scheme must be one of {', '.join(_SCHEMES)}, got {scheme!r}")
    bg = model if hasattr(model, "elements") and hasattr(model, "bonds") else None
    if bg is not None:
        from bondgraph import derive_state_space
        from bondgraph import signatures as S

        cands = list(S.fault_candidates(bg) if faults is None else faults)
        ss = {m: derive_state_space(bg, m, states="coenergy") for m in bg.modes}
    else:
        if not isinstance(model, Mapping) or not model:
            raise SignatureError("expected a BondGraph or a mapping mode -> state-space model")
        ss = dict(model)
        cands = list(faults) if faults is not None else _ss_candidates(ss)
    first = next(iter(ss.values()))
    outputs = list(getattr(first, "outputs", None) or
                   [f"y{k + 1}" for k in range(np.atleast_2d(_abcd(first, parameters)[2]).shape[0])])
    mats = {m: _abcd(s, parameters) for m, s in ss.items()}
    rho = max(max(1.0, float(np.max(np.abs(np.linalg.eigvals(A))))) if A.size else 1.0
              for A, *_ in mats.values())
    svals = rho * np.array([0.37 + 0.61j, 1.13 + 0.29j, 0.071 + 0.17j, 2.9 + 1.7j])
    out = {}
    for mode, (A, B, C, D) in mats.items():
        dirs = [_direction(f, mode, ss, mats, bg, parameters, outputs) for f in cands]
        checked = np.array([d is not None for d in dirs])
        G = [None if d is None else _transfer(A, C, d[0], d[1], svals) for d in dirs]
        transfer = np.array([_nonzero_rows(A, C, d, g, svals) if d is not None
                             else np.zeros(len(outputs), bool) for d, g in zip(dirs, G)])
        im = _isolability(G)
        det = np.array([g is not None and np.any(np.abs(g) > 0) and bool(t.any())
                        for g, t in zip(G, transfer)])
        ms = ModeSignatures(mode, transfer, transfer.copy(), im, det, checked)
        if bg is not None:
            from bondgraph import signatures as S

            sm = S.structural_model(bg, mode, cands)
            ms.structural = S.reachability(bg, mode, cands)
            ms.structural_isolability = S.isolability(sm)
            ms.structural_detectable = S.detectable(sm)
            _compare(ms, cands, outputs)
        if scheme == "gos":
            ms.residuals = _gos(ms.transfer, cands, outputs)
        out[mode] = ms
    return FaultSignatures(cands, outputs, out, scheme, getattr(bg, "name", "") or "", bg)


# -- numeric helpers ----------------------------------------------------------------
def _abcd(s, parameters):
    if hasattr(s, "to_numpy"):
        if parameters:
            known = {k: v for k, v in parameters.items() if k in s.parameters}
            return tuple(np.atleast_2d(M) for M in s.to_numpy(known))
        return tuple(np.atleast_2d(M) for M in s.to_numpy())
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in s)
    return A, B, C, D


def _ss_candidates(ss) -> list[FaultCandidate]:
    first = next(iter(ss.values()))
    A, B, C, D = _abcd(first, None)
    outs = list(getattr(first, "outputs", None) or [f"y{k + 1}" for k in range(C.shape[0])])
    ins = list(getattr(first, "inputs", None) or [f"u{k + 1}" for k in range(B.shape[1])])
    out = [FaultCandidate("sensor", o) for o in outs] + [FaultCandidate("actuator", u) for u in ins]
    if hasattr(first, "parameters"):
        used = set()
        for s in ss.values():
            for M in (s.A, s.B, s.C, s.D):
                used |= {x.name for x in M.free_symbols}
            for _, body in getattr(s, "aux", ()):   # large loops in shared form
                used |= {x.name for x in body.free_symbols}
        out += [FaultCandidate("component", p, p) for p in first.parameters if p in used]
    return out


def _direction(f: FaultCandidate, mode, ss, mats, bg, parameters, outputs):
    """``(Bf, Df)`` of fault ``f`` in ``mode``, or None when it cannot be formed."""
    A, B, C, D = mats[mode]
    n, m = A.shape[0], C.shape[0]
    first = ss[mode]
    if f.kind == "sensor":
        Df = np.zeros((m, 1))
        Df[outputs.index(f.target), 0] = 1.0
        return np.zeros((n, 1)), Df
    if f.kind == "actuator":
        ins = list(getattr(first, "inputs", None) or [f"u{k + 1}" for k in range(B.shape[1])])
        if f.target not in ins:
            return None
        p = ins.index(f.target)
        return B[:, [p]], D[:, [p]]
    if f.kind == "component":
        par = f.parameter
        if par is None or not hasattr(first, "parameters") or par not in first.parameters:
            return None
        base = dict(parameters or {})
        v0 = float(first.parameter_values(base)[first.parameters[par].symbol])
        h = 1e-6 * (abs(v0) if v0 != 0 else 1.0)
        try:
            hi = _abcd(first, {**base, par: v0 + h})
            lo = _abcd(first, {**base, par: v0 - h})
        except ValueError:
            return None
        W = np.block([[(hi[0] - lo[0]) / (2 * h), (hi[1] - lo[1]) / (2 * h)],
                      [(hi[2] - lo[2]) / (2 * h), (hi[3] - lo[3]) / (2 * h)]]) * abs(v0 or 1.0)
        return _range(W, n)
    if f.kind == "switch" and bg is not None:
        flipped = _flipped(bg, mode, f.target, parameters)
        if flipped is None:
            return None
        A2, B2, C2, D2 = flipped
        if A2.shape != A.shape:
            return None
        W = np.block([[A2 - A, B2 - B], [C2 - C, D2 - D]])
        return _range(W, n)
    return None


def _range(W: np.ndarray, n: int):
    """``W v`` at a generic excitation ``v = [x; u]``, split into ``(Bf, Df)``.

    A parameter (or switch state) is one unknown: its change enters every
    law that reads it multiplied by the signals there, one fault signal
    ``delta theta`` along ``W [x; u]``. A generic ``[x; u]`` (fixed
    pseudo-random, unit entries) stands for the operating point, as in the
    structural analysis, where ``theta`` is a single unknown.
    """
    v = np.random.default_rng(20211).uniform(0.5, 1.5, W.shape[1])
    d = (W @ v).reshape(-1, 1)
    return d[:n], d[n:]


def _flipped(bg, mode, junction, parameters):
    """``(A, B, C, D)`` of ``mode`` with switched ``junction`` flipped, or None."""
    import dataclasses

    from bondgraph import derive_state_space
    from bondgraph.model import Mode

    off = set(bg.modes[mode].off) ^ {junction}
    name = next((m for m, md in bg.modes.items() if set(md.off) == off), None)
    try:
        if name is None:
            name = "__stuck__"
            bg = dataclasses.replace(bg, modes={**bg.modes, name: Mode(name, tuple(sorted(off)))})
        return _abcd(derive_state_space(bg, name, states="coenergy"), parameters)
    except (HybondError, ValueError):
        return None


def _transfer(A, C, Bf, Df, svals) -> np.ndarray:
    """``G(s)`` stacked over ``svals``: ``(len(svals), m, k)``."""
    n = A.shape[0]
    out = []
    for s in svals:
        X = np.linalg.solve(s * np.eye(n) - A, Bf.astype(complex)) if n else np.zeros((0, Bf.shape[1]))
        out.append(C @ X + Df)
    return np.array(out)


def _nonzero_rows(A, C, d, G, svals) -> np.ndarray:
    Bf, Df = d
    n = A.shape[0]
    big = np.zeros(C.shape[0])
    for k, s in enumerate(svals):
        inv = np.linalg.norm(np.linalg.inv(s * np.eye(n) - A), 2) if n else 0.0
        scale = (np.linalg.norm(C, axis=1) * inv * np.linalg.norm(Bf) + np.linalg.norm(Df, axis=1))
        big = np.maximum(big, np.linalg.norm(G[k], axis=1) / np.maximum(scale, 1e-300))
    return big > 1e-9


def _isolability(G: list) -> np.ndarray:
    """Numeric ``im`` from the transfers (None: unknown -> not isolable)."""
    nf = len(G)
    im = np.ones((nf, nf), dtype=np.int64)
    live = [g for g in G if g is not None]
    if not live:
        return im
    S = len(live[0])
    # rows scaled per output (units), columns per fault
    rows = np.zeros((S, live[0].shape[1]))
    for g in live:
        rows = np.maximum(rows, np.linalg.norm(g, axis=2))
    rows[rows == 0] = 1.0
    Gs = [None if g is None else _unit_cols(g / rows[:, :, None]) for g in G]

    def rank(M):
        if M.size == 0:
            return 0
        s = np.linalg.svd(M, compute_uv=False)
        return int(np.sum(s > 1e-8 * max(1.0, s[0]))) if s[0] > 1e-12 else 0

    for a in range(nf):
        Ga = Gs[a]
        if Ga is None:
            continue
        for b in range(nf):
            if a == b:
                continue
            for k in range(S):
                Gsb = Gs[b]
                Gb = Gsb[k] if Gsb is not None else np.zeros((rows.shape[1], 0))
                if rank(np.hstack([Gb, Ga[k]])) > rank(Gb):
                    im[a, b] = 0
                    break
    return im


def _unit_cols(g: np.ndarray) -> np.ndarray:
    nrm = np.linalg.norm(g, axis=1, keepdims=True)
    return g / np.where(nrm > 0, nrm, 1.0)


def _gos(transfer: np.ndarray, cands, outputs) -> np.ndarray:
    """GOS residuals: ``O_ij`` reads every output but ``y_j``."""
    nf, m = transfer.shape
    res = np.zeros_like(transfer)
    for a, f in enumerate(cands):
        for j in range(m):
            if f.kind == "sensor":
                res[a, j] = f.target != outputs[j]
            else:
                res[a, j] = bool(np.any(np.delete(transfer[a], j)))
    return res


def _compare(ms: ModeSignatures, cands, outputs) -> None:
    st, st_iso, st_det = ms.structural, ms.structural_isolability, ms.structural_detectable
    assert st is not None and st_iso is not None and st_det is not None  # set by the caller
    for a, f in enumerate(cands):
        if not ms.checked[a]:
            # no numeric direction: take the structure, say so once
            ms.transfer[a] = st[a]
            ms.residuals[a] = st[a]
            ms.detectable[a] = st_det[a]
            ms.isolability[a, :] = st_iso[a, :]
            ms.isolability[:, a] = st_iso[:, a]
            continue
        for j, o in enumerate(outputs):
            if st[a, j] != ms.transfer[a, j]:
                what = "has a causal path to" if st[a, j] else "has no causal path to"
                ms.mismatches.append(f"{f.name} {what} {o} but its transfer to {o} is "
                                     f"{'zero' if st[a, j] else 'nonzero'}")
        if st_det[a] != ms.detectable[a]:
            ms.mismatches.append(f"{f.name} is structurally "
                                 f"{'' if st_det[a] else 'un'}detectable but "
                                 f"numerically {'' if ms.detectable[a] else 'un'}detectable")
    nf = len(cands)
    for a in range(nf):
        for b in range(nf):
            if a != b and ms.checked[a] and ms.checked[b] and \
                    st_iso[a, b] != ms.isolability[a, b]:
                ms.mismatches.append(
                    f"{cands[a].name} is structurally "
                    f"{'not ' if st_iso[a, b] else ''}isolable from "
                    f"{cands[b].name} but numerically {'not ' if ms.isolability[a, b] else ''}"
                    f"isolable")
