"""Random switched RLC ladders: hybond's event times and samples against solve_ivp.

An ``n``-stage ladder (``Se``, then per stage a 1-junction with ``I`` and ``R``
and a 0-junction with ``C``) whose last node has a switched leak ``R_leak``:
``charge`` (leak off) until the last capacitor's effort reaches 0.8 U, then
``leak`` until it falls to 0.65 U. The reference drives the same automaton
with ``solve_ivp`` event functions on the derived matrices.
"""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings, strategies as st
from scipy.integrate import solve_ivp

import bondgraph as bg

U = 10.0


def ladder(Ls, Rs, Cs, R_leak):
    n = len(Ls)
    lines = ["format: hybond/1", f"name: ladder_{n}", "parameters:", f"  U0: {{value: {U}}}",
             f"  R_leak: {{value: {R_leak!r}}}"]
    for k in range(n):
        lines += [f"  L{k}: {{value: {Ls[k]!r}}}", f"  R{k}: {{value: {Rs[k]!r}}}",
                  f"  C{k}: {{value: {Cs[k]!r}}}"]
    lines += ["elements:", "  src: {type: Se, value: U0}"]
    bonds = []
    prev = "src"
    for k in range(n):
        lines += [f'  s{k}: {{type: "1"}}', f"  I{k}: {{type: I, value: L{k}}}",
                  f"  Rr{k}: {{type: R, value: R{k}}}", f'  n{k}: {{type: "0"}}',
                  f"  Cc{k}: {{type: C, value: C{k}}}"]
        bonds += [f"{prev} -> s{k}", f"s{k} -> I{k}", f"s{k} -> Rr{k}", f"s{k} -> n{k}",
                  f"n{k} -> Cc{k}"]
        prev = f"n{k}"
    lines += ['  sw: {type: "1", switch: true}', "  Rl: {type: R, value: R_leak}",
              "  v: {type: De}"]
    bonds += [f"{prev} -> sw", "sw -> Rl", f"{prev} -> v"]
    lines += ["bonds:"] + [f"  - {b}" for b in bonds]
    lines += ["modes:", "  charge: {off: [sw]}", "  leak: {}", "automaton:", "  initial: charge",
              "  transitions:", f'    - {{from: charge, to: leak, when: "v >= {0.8 * U}"}}',
              f'    - {{from: leak, to: charge, when: "v <= {0.65 * U}"}}']
    return "\n".join(lines) + "\n"


def reference(model, t_end):
    num = {m: bg.derive_state_space(model, m, states="coenergy").to_numpy() for m in model.modes}
    u = np.array([U])
    t, mode, events = 0.0, "charge", []
    x = np.zeros(num["charge"][0].shape[0])
    while t < t_end:
        A, B, C, _ = num[mode]
        level, direction, target = (0.8 * U, 1, "leak") if mode == "charge" else (0.65 * U, -1, "charge")
        ev = lambda t, x, C=C, level=level: C[0] @ x - level  # noqa: E731
        ev.terminal, ev.direction = True, direction
        sol = solve_ivp(lambda t, x, A=A, B=B: A @ x + B @ u, (t, t_end), x, method="DOP853",
                        rtol=1e-12, atol=1e-12, events=ev, max_step=0.05)
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            events.append(t)
            mode = target
    return events


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 3), data=st.data())
def test_random_ladder_events_match_solve_ivp(n, data):
    vals = st.floats(0.5, 2.0)
    Ls = [data.draw(vals) for _ in range(n)]
    Rs = [data.draw(vals) for _ in range(n)]
    Cs = [data.draw(vals) for _ in range(n)]
    model = bg.loads(ladder(Ls, Rs, Cs, R_leak=sum(Rs)))
    t_end = 30.0
    tr = bg.simulate(model, t_end, 0.01)
    want = [te for te in reference(model, t_end) if te < t_end - 0.05]
    got = [te for te, _, _ in tr.events if te < t_end - 0.05]
    # A drawn ladder may settle inside the hysteresis band after one switch;
    # such a draw exercises no event location, so it is discarded, not failed.
    assume(len(want) >= 2)
    assert len(got) == len(want)
    np.testing.assert_allclose(got, want, atol=1e-7)
    assert [m for _, _, m in tr.events[:2]] == ["leak", "charge"]
    # while leaking, the guarded effort stays above the lower level (it switches there)
    v = tr.column("v")
    assert v[tr.mode == "leak"].min() >= 0.65 * U - 1e-9
