"""Stuck switches of the robust method: the plant in the configuration the
automaton's commanded mode has with one junction forced.

A switch stuck on or off leaves the plant, whenever the automaton commands a
mode whose state of that junction differs, in another configuration of the
junctions: another declared mode, or one no mode declares (a converter's
transistor stuck off while the diode is commanded off: no path for the
inductor current). The first pass of the mode tracking
(:func:`diagnosis.robust_modes.track`) knows the declared modes only; it
reports the disagreement (a ``missed-switch`` or ``unexpected-switch``) and
then follows whichever declared mode explains the data least badly.

After such a discrete fault, :func:`forced_tracking` tests, for every
switched junction and either state, the hypothesis that the junction has
been stuck there since before it: the automaton's commanded mode is followed
on the measured outputs (its guards read them as the plant's controller
does), the configuration is that mode with the junction forced, and each
configuration's filter (a declared mode's, or one derived from the bond graph
for a configuration no mode declares, :func:`stuck_configurations`) gives the
cost of every sample. The hypothesis of least cost replaces the first pass
from there when the data prefer it by a chi-square margin; the mode estimate
then names each sample's configuration (``"<mode>[<junction>=on|off]"`` where
it is not a declared mode), and the discrete fault names the junction.

The functions take the :class:`~diagnosis.robust.RobustDiagnoser` as ``dg``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .robust_filters import DFilter, ModeFilter, start_state
from .robust_modes import guard_functions, undecided_tail
from .robust_options import RobustError

__all__ = ["stuck_configurations", "configuration_key", "forced_tracking", "commanded_since"]


def configuration_key(off, switches) -> str:
    """The canonical name ``"[j1=on|off,...]"`` of the configuration whose
    turned-off junctions are ``off``, over every switched junction (sorted), as
    :func:`diagnosis.campaign.execute.configuration_name` names it."""
    return "[" + ",".join(f"{j}={'off' if j in off else 'on'}" for j in sorted(switches)) + "]"


def stuck_configurations(model, derive=None, states: str = "coenergy") -> dict:
    """The derived models of the configurations one stuck junction gives from a
    declared mode and no mode declares: ``{canonical name: StateSpaceModel}``
    (:func:`configuration_key`).

    Each is derived as the simulator derives a stuck switch's flow mode (a mode
    added to a copy of the model, the file's model untouched); a configuration
    that cannot be derived (a causality conflict) is left out.

    Parameters
    ----------
    model : bondgraph.BondGraph
    derive : callable, optional
        ``derive(model, mode, states=...)`` (default
        :func:`bondgraph.derive_state_space`; a campaign passes its memoised one).
    states : str
        State variables, as the mode models the diagnoser is given.
    """
    from bondgraph.errors import HybondError
    from bondgraph.model import Mode

    if derive is None:
        from bondgraph.derive import derive_state_space as derive
    switches = list(getattr(model, "switches", ()) or ())
    modes = dict(getattr(model, "modes", {}) or {})
    declared = {frozenset(m.off) for m in modes.values()}
    want: dict = {}
    for m in modes.values():
        for j in switches:
            off = frozenset(m.off) ^ {j}
            if off not in declared:
                want.setdefault(configuration_key(off, switches), off)
    out = {}
    for name, off in sorted(want.items()):
        extra = dict(modes)
        extra[name] = Mode(name, tuple(sorted(off)), description="a stuck switch's configuration")
        try:
            out[name] = derive(dataclasses.replace(model, modes=extra), name, states=states)
        except HybondError:
            continue
    return out


def _parse(name: str) -> frozenset:
    """The turned-off junctions of a canonical configuration name."""
    items = [it.partition("=") for it in name.strip("[]").split(",") if it]
    return frozenset(j.strip() for j, _, st in items if st.strip() == "off")


def _extra_filters(dg, dt):
    """``{off set: (DFilter, innovation std)}`` of the configurations no mode
    declares (``options.configurations``), cached per sample period."""
    key = ("stuck-configurations", round(dt, 15))
    if key not in dg._cache:
        got = {}
        # innovation std under the sensor noise, as RobustDiagnoser._noise_stats
        p, m = len(dg.input_names), len(dg.output_names)
        L = int(min(20000, max(4000, 40 / (dg.rho * dt))))
        v = np.random.default_rng(7).standard_normal((L, m)) * dg.noise_std
        w = np.hstack([np.zeros((L, p)), v, np.zeros((L, 1))])
        for name, ss in (getattr(dg.options, "configurations", None) or {}).items():
            if list(getattr(ss, "outputs", dg.output_names)) != dg.output_names:
                continue
            try:
                f = ModeFilter(name, ss, dg.params, dg._tol, dg.noise_std, None, dg.rho)
                df = DFilter(f, dt, dg.rho)
            except (RobustError, ValueError, np.linalg.LinAlgError):
                continue            # no stable observer of that configuration
            sig = df.innovations(w)[L // 10:].std(axis=0)
            got[_parse(name)] = (df, sig)
        dg._cache[key] = got
    return dg._cache[key]


def _commanded(gl, G, c0, ks, N):
    """The automaton's commanded mode from sample ``ks`` (mode ``c0`` there) with
    its guards read on the measured outputs (``G[r]``: guard ``r`` holds), a guard
    taken at the first sample it holds: (N,) mode indices (-1 before ``ks``)."""
    cmd = np.full(N, -1, dtype=np.int64)
    c, k = c0, ks
    while k < N:
        nxt, tgt = N, None
        for r, (src, dst, _) in enumerate(gl):
            if src != c:
                continue
            hit = np.flatnonzero(G[r, k + 1:])
            if hit.size and k + 1 + int(hit[0]) < nxt:
                nxt, tgt = k + 1 + int(hit[0]), dst
        cmd[k:nxt] = c
        if tgt is None:
            break
        c, k = tgt, nxt
    return cmd


def commanded_since(dg, t, y, est, dfaults, W, settle, missed):
    """Where a switch disagreement's hypotheses start, and the automaton's commanded
    mode from there: ``(trig, kf, k0, cmd)`` or None (no automaton guards, no
    missed or unexpected switch naming a junction, or no mode at ``k0``).

    ``trig`` is the first such discrete fault of ``dfaults`` and ``kf`` its sample;
    ``k0`` the start of the first pass's segment that holds the last sample before
    the disagreement could have begun (a missed switch is reported once its guard
    has held ``missed`` samples, a switch the residuals found up to ``2 W + settle``
    after it: the commanded mode is known there, the first pass followed the
    plant), or of one of the two segments before it (the first pass may have
    followed the plant into the mode its data resemble already); ``cmd`` (N,) the
    commanded mode from ``k0`` on, each guard read on the measured outputs and
    taken at the first sample it holds, as the plant's controller takes it (a guard
    that holds at a crossing holds for one sample when the switch turns the signal
    back: no persistence can be asked; the noise moves the crossing by its size
    over the signal's slope), -1 before ``k0``."""
    gl = guard_functions(dg)
    trig = next((d for d in dfaults if d.kind in ("missed-switch", "unexpected-switch")
                 and (d.candidate or "").startswith("switch:")), None)
    if not gl or trig is None:
        return None
    N = y.shape[0]
    est = np.asarray(est)
    kf = min(N - 1, int(np.searchsorted(t, trig.time)))
    kb = max(0, kf - missed - 2 * W - settle)
    cut = np.flatnonzero(est[1:kb + 1] != est[:kb]) + 1
    k0 = int(cut[-3]) if cut.size >= 3 else 0
    if est[k0] < 0:
        return None
    G = np.zeros((len(gl), N), dtype=bool)
    for r, (_, _, fn) in enumerate(gl):
        G[r] = np.broadcast_to(np.asarray(fn(y.T), dtype=bool), (N,))
    return trig, kf, k0, _commanded(gl, G, int(est[k0]), k0, N)


def forced_tracking(dg, t, u, y, missing, x0, dt, est, switches, dfaults, csamp, expl, W,
                    settle, missed):
    """The mode estimate under the best stuck-switch hypothesis after the first
    switch disagreement of ``dfaults`` (see the module docstring): ``(names,
    switches, discrete faults)`` with ``names`` (N,) mode or configuration names,
    or None when no hypothesis beats the first pass ``est`` (mode indices, -1: no
    mode) by the margin, or the automaton or the modes' junctions are not known.

    The hypothesis stands when its log-likelihood ratio against the first pass
    (half the difference of their costs) is above ``log(N / alpha)``, the level
    at which :func:`~diagnosis.robust_modes.verified` corrects the first pass.
    """
    from .result import DiscreteFault, Switch

    off_by = getattr(dg.options, "off", None)
    got = commanded_since(dg, t, y, est, dfaults, W, settle, missed)
    if not off_by or got is None:
        return None
    trig, kf, k0, cmd = got
    names = dg.mode_names
    if any(n not in off_by for n in names):
        return None
    N, m = y.shape
    est = np.asarray(est)
    offs = [frozenset(off_by[n]) for n in names]
    extra = _extra_filters(dg, dt)
    junctions = sorted(set().union(*offs, *extra.keys()) | {trig.candidate.split(":", 1)[1]})
    # per-sample costs of every configuration's filter: a declared mode's from the
    # first pass, the others' on the same terms (capped, noise plus tolerances)
    cfgs = list(offs)
    cols = [csamp[:, i] for i in range(len(offs))]
    ok = [expl[:, i].all(axis=1) for i in range(len(offs))]
    from scipy.special import ndtri

    c = float(-ndtri(dg.options.alpha / (2.0 * max(N, 1))))
    w = np.hstack([u, y, np.ones((N, 1))])
    for o, (df, sig) in extra.items():
        if o in cfgs:
            continue
        nu, xs = df.run(w, start_state(df, x0, u[0], y[0]))
        Ub = dg.options.margin * df.bound(xs, u)
        zc = np.minimum((nu / (np.maximum(sig, 1e-300)[None] + Ub)) ** 2, 25.0)
        zc[missing] = 25.0
        cfgs.append(o)
        cols.append(zc.sum(axis=1))
        ok.append((np.abs(nu) <= Ub + c * sig[None]).all(axis=1))
    cost = np.column_stack(cols)                        # (N, configurations)
    rng = np.arange(k0, N)
    first = np.where(est[k0:] >= 0, csamp[rng, np.maximum(est[k0:], 0)], 25.0 * m)
    first_ci = np.where(est[k0:] >= 0, est[k0:], -1)
    # the first pass up to the stuck onset k1, the commanded mode with the junction
    # forced from k1 on: the onset that explains the record best (running sums)
    head = np.concatenate([[0.0], np.cumsum(first)])
    best = None
    for j in junctions:
        for state in ("on", "off"):
            col = []
            for oc in offs:
                o = (oc - {j}) if state == "on" else (oc | {j})
                col.append(cfgs.index(o) if o in cfgs else -1)
            ci = np.array(col)[cmd[k0:]]
            if (ci < 0).any():
                continue
            ch = cost[rng, ci]
            tail = np.concatenate([np.cumsum(ch[::-1])[::-1], [0.0]])
            tot = head + tail                            # onset at k0 + i, i = 0..L
            i1 = int(np.argmin(tot[:kf - k0 + 1]))
            if best is None or tot[i1] < best[0]:
                best = (float(tot[i1]), j, state, i1, ci, ch)
    if best is None:
        return None
    _, j, state, i1, ci, ch = best
    ci = np.concatenate([first_ci[:i1], ci[i1:]])
    ch = np.concatenate([first[:i1], ch[i1:]])
    diff = ci != first_ci
    nd = int(diff.sum())
    if nd == 0:
        return None
    gain = float(ch[diff].sum() - first[diff].sum())
    # the hypothesis must explain the record (as an accommodation must: every output
    # explained by the active configuration's filter on more than 99 % of the
    # samples from the stuck onset's settling, away from its switches and the
    # undecided tail): a continuous fault no configuration explains (a winding
    # resistance a thousand times nominal) is no stuck switch, whichever
    # configuration's costs are the least bad
    okm = np.column_stack(ok)
    quiet = np.zeros(N - k0, dtype=bool)
    quiet[min(N - k0, i1 + settle):max(0, N - k0 - undecided_tail(W))] = True
    for ch_ in np.flatnonzero(ci[1:] != ci[:-1]) + 1:
        quiet[ch_:ch_ + settle] = False
    qi = np.flatnonzero(quiet)
    if not qi.size or float(np.mean(~okm[k0 + qi, ci[qi]])) > 0.01:
        return None
    # the log-likelihood ratio of the two sequences against the false-alarm level
    # over the record, as the windowed evidence checks the first pass's modes
    # (robust_modes.verified)
    if -0.5 * gain <= math.log(max(N, 2) / dg.options.alpha):
        return None
    ks = k0 + i1
    cfg = [cfgs[i] for i in ci[i1:]]
    decl = {o: n for n, o in zip(names, offs)}
    out = [names[i] if i >= 0 else None for i in est[:ks]]
    out += [decl.get(o) or f"{names[c]}[{j}={state}]" for o, c in zip(cfg, cmd[ks:])]
    ts = float(t[ks])
    sw = [s for s in switches if s.time < ts]
    for k in range(ks + 1, N):
        if out[k] != out[k - 1]:
            sw.append(Switch(float(t[k]), float(t[k]), out[k - 1], out[k]))
    forced = any(o != offs[c] for o, c in zip(cfg, cmd[ks:]))
    df_out = list(dfaults)
    if forced and trig.candidate != f"switch:{j}":
        # the junction whose forced state explains the data is the one stuck (a
        # disagreement between two modes that differ in two junctions named the first)
        df_out[df_out.index(trig)] = DiscreteFault(
            trig.time, trig.kind, f"{j} stuck {state}: the data follow the automaton's "
            f"commanded mode with {j} forced {state}", f"switch:{j}")
    return out, sw, df_out
