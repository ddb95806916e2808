"""Nonlinear bond graphs: laws, derivation, linearisation, equilibria, simulation.

References: hand derivations, finite-difference Jacobians of the compiled
right-hand side on random nonlinear graphs (hypothesis), and the linear
derivation (``derive_state_space``) on linear models.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph
from bondgraph.equation_functions import CompiledEquations
from bondgraph.model import symbol

MODELS = Path(__file__).resolve().parent.parent / "models"
LINEAR = ["series_rlc.yaml", "dc_motor_inertia.yaml", "two_mass_spring_damper.yaml",
          "quarter_car.yaml", "dc_motor_pump_tank.yaml"]


def _fd(fun, x0, h=1e-6):
    x0 = np.asarray(x0, dtype=float)
    f0 = fun(x0)
    J = np.zeros((f0.size, x0.size))
    for j in range(x0.size):
        step = h * max(1.0, abs(x0[j]))
        e = np.zeros_like(x0)
        e[j] = step
        J[:, j] = (fun(x0 + e) - fun(x0 - e)) / (2 * step)
    return J


# -- linear models: the nonlinear path gives the linear one -------------------------


@pytest.mark.parametrize("name", LINEAR)
@pytest.mark.parametrize("states", ["energy", "coenergy"])
def test_linear_models_linearize_equals_derive_state_space(name, states):
    m = bondgraph.load(MODELS / name)
    rng = np.random.default_rng(7)
    for mode in m.modes:
        ss = bondgraph.derive_state_space(m, mode, states=states)
        eqs = bondgraph.derive_equations(m, mode, states=states)
        assert eqs.states == ss.states and eqs.inputs == ss.inputs
        lin = bondgraph.linearize(m, mode, x0=rng.normal(size=len(ss.states)),
                                  u0=rng.normal(size=len(ss.inputs)), states=states,
                                  equations=eqs)
        for M, L in zip(ss.to_numpy(), lin.to_numpy()):
            np.testing.assert_allclose(np.asarray(L, float), np.asarray(M, float),
                                       rtol=1e-10, atol=1e-12)
        # f is exactly A x + B u (symbolically).
        A, B = ss.A, ss.B
        fx = A * sympy.Matrix(eqs.x) + B * sympy.Matrix(eqs.u)
        pv = m.parameter_values()
        pt = {s: float(v) for s, v in zip(eqs.x + eqs.u, rng.normal(size=len(eqs.x + eqs.u)))}
        for a, b in zip(eqs.f, fx):
            assert float(a.xreplace(pv).xreplace(pt)) == pytest.approx(
                float(b.xreplace(pv).xreplace(pt)), rel=1e-12, abs=1e-12)


# -- hand derivations ---------------------------------------------------------------

TANK = """format: hybond/1
name: tank
parameters: {A: 2.0, Kv: 0.5}
signals: [qin]
elements:
  P:  {type: MSf, value: qin}
  J:  {type: "0"}
  T:  {type: C, value: A}
  Ro: {type: R, law: "f = Kv*sign(e)*sqrt(abs(e))"}
  h:  {type: De}
bonds: [P -> J, J -> T, J -> Ro, J -> h]
"""


def test_orifice_tank_equations_equilibrium_and_linearisation():
    m = bondgraph.loads(TANK)
    q, qin, A, Kv = symbol("q_T"), symbol("qin"), symbol("A"), symbol("Kv")
    eqs = bondgraph.derive_equations(m)
    pt = {q: 3.0, qin: 0.2, A: 2.0, Kv: 0.5}
    assert float(eqs.f[0].xreplace(pt)) == pytest.approx(0.2 - 0.5 * math.sqrt(1.5))
    op = bondgraph.equilibrium(m, u=[0.5])
    assert op.x[0] == pytest.approx(2.0 * 1.0) and op.y[0] == pytest.approx(1.0)
    ss = bondgraph.linearize(m, u0=[0.5], states="coenergy")
    # h' = (qin - Kv sqrt(h))/A: dh'/dh = -Kv/(2 A sqrt(h)) at h = 1.
    assert float(ss.A[0, 0]) == pytest.approx(-0.5 / (2 * 2.0)) and float(ss.B[0, 0]) == 0.5


def test_resistance_causality_inverts_the_orifice_law():
    # A flow source drives the orifice: e is needed, f = Kv sign(e) sqrt|e| inverted.
    m = bondgraph.loads("""format: hybond/1
name: orifice
parameters: {Kv: 0.5}
elements:
  P:  {type: Sf, value: 0.1}
  j:  {type: "0"}
  Ro: {type: R, law: "f = Kv*sign(e)*sqrt(abs(e))"}
  p:  {type: De}
bonds: [P -> j, j -> Ro, j -> p]
""")
    assert bondgraph.assign_causality(m).ok
    eqs = bondgraph.derive_equations(m)
    cf = CompiledEquations(eqs)
    for u in (0.3, -0.2):
        y = cf.g(0.0, [], [u])[0]
        assert 0.5 * math.copysign(1, y) * math.sqrt(abs(y)) == pytest.approx(u, rel=1e-12)


@pytest.mark.parametrize("law, inverse", [
    ("f = 2*e**3", lambda f: math.copysign(abs(f / 2) ** (1 / 3), f)),
    ("f = 3*e", lambda f: f / 3),
    ("f = 2*exp(e)", lambda f: math.log(f / 2)),
    ("f = 0.3*tanh(1.7*e)", lambda f: math.atanh(f / 0.3) / 1.7),  # was seconds in sympy.solve
    ("f = sinh(e) + 1", lambda f: math.asinh(f - 1)),
    ("f = 2*sqrt(e) + 1", lambda f: ((f - 1) / 2) ** 2),
    # A monotone cubic with float coefficients: sympy's own root check ran for hours.
    ("f = 0.5*e + 1.0*e**3", lambda f: float(np.real_if_close(
        [r for r in np.roots([1.0, 0.0, 0.5, -f]) if abs(r.imag) < 1e-9][0]))),
    ("f = e**4 + e", None),          # a quartic: not solved symbolically
    ("f = 2*e**2", None),            # two real branches
])
def test_law_inversion(law, inverse):
    from bondgraph.laws import solve_law
    m = bondgraph.loads("format: hybond/1\nname: m\nelements:\n  j: {type: \"0\"}\n"
                        f"  X: {{type: R, law: \"{law}\"}}\nbonds: [j -> X]\n")
    sol = solve_law(m.elements["X"].law, "e")
    if inverse is None:
        assert sol is None
        return
    (f,) = sol.free_symbols
    for fv in (0.2, 0.25) if "tanh" in law else (1.7, 1.9) + ((-0.8,) if "exp" not in law and "sqrt" not in law else ()):
        assert float(sol.subs(f, fv)) == pytest.approx(inverse(fv), rel=1e-12)


def test_non_invertible_law_is_a_lint_error_naming_the_element():
    m = bondgraph.loads("""format: hybond/1
name: c301
parameters: {Kv: 0.5}
elements:
  P:  {type: Sf, value: 0.1}
  j:  {type: "0"}
  Ro: {type: R, law: "f = Kv*sqrt(abs(e))"}
bonds: [P -> j, j -> Ro]
""", file="c301.yaml")
    r = bondgraph.assign_causality(m)
    (d,) = r.diagnostics
    assert d.code == "C301" and d.elements == ("Ro",) and d.location.line == 7
    with pytest.raises(bondgraph.CausalityError, match="C301"):
        bondgraph.derive_equations(m)


def test_preferred_causality_follows_the_law():
    # Two tanks joined by an R whose law is written for e: SCAP has the choice
    # and picks resistance causality... but the R sits between two efforts, so
    # the graph forces conductance: the law is inverted (cubic, one real root).
    m = bondgraph.loads("""format: hybond/1
name: two_tanks
parameters: {C1: 1.0, C2: 2.0, r1: 0.5, r3: 0.2}
elements:
  J1: {type: "0"}
  J2: {type: "0"}
  T1: {type: C, value: C1}
  T2: {type: C, value: C2}
  j:  {type: "1"}
  Rc: {type: R, law: "e = r1*f + r3*f**3"}
bonds: [J1 -> T1, J2 -> T2, J1 -> j, j -> J2, j -> Rc]
""")
    eqs = bondgraph.derive_equations(m, states="coenergy")
    cf = CompiledEquations(eqs)
    x = np.array([1.3, 0.2])
    xd = cf.f(0.0, x, [])
    f = -xd[0] * 1.0        # flow out of tank 1
    assert 0.5 * f + 0.2 * f ** 3 == pytest.approx(x[0] - x[1], rel=1e-10)
    assert xd[1] * 2.0 == pytest.approx(f, rel=1e-12)


def test_nonlinear_capacitor_in_derivative_causality():
    # C1 linear and C2 nonlinear on one 0-junction, fed by a flow source:
    # (C1 + C2 + 3 b e^2) e' = u; the state is q1 = C1 e.
    m = bondgraph.loads("""format: hybond/1
name: two_caps
parameters: {C1: 1.0, C2: 0.5, b: 0.3}
elements:
  P:  {type: Sf, value: 1}
  J:  {type: "0"}
  K1: {type: C, value: C1}
  K2: {type: C, law: "q = C2*e + b*e**3"}
  v:  {type: De}
bonds: [P -> J, J -> K1, J -> K2, J -> v]
""")
    r = bondgraph.assign_causality(m)
    assert r.states == ["K1"] and r.derivative == ["K2"]
    eqs = bondgraph.derive_equations(m)
    cf = CompiledEquations(eqs)
    q1, u = 0.7, 1.3
    e = q1 / 1.0
    assert cf.f(0.0, [q1], [u])[0] == pytest.approx(1.0 * u / (1.0 + 0.5 + 0.9 * e ** 2))


def test_modulated_transformer_and_time():
    # A lever whose ratio follows a measured angle; the force source reads t.
    m = bondgraph.loads("""format: hybond/1
name: mtf
parameters: {m1: 2.0, k: 4.0, L: 0.5}
elements:
  F:  {type: MSe, value: "sin(t)"}
  j1: {type: "1"}
  M:  {type: I, value: m1}
  lever: {type: MTF, value: "L*cos(x)"}
  j0: {type: "0"}
  K:  {type: C, value: 1/k}
  x:  {type: De}
  v:  {type: Df}
bonds: [F -> j1, j1 -> M, j1 -> lever, lever -> j0, j0 -> K, j0 -> x, j1 -> v]
""")
    assert bondgraph.nonlinear.nonlinear_elements(m) == ["F", "lever"]
    eqs = bondgraph.derive_equations(m)
    p, q, t = symbol("p_M"), symbol("q_K"), symbol("t")
    # e_in = m e_out with e_out = k q; f_out = m f_in.
    mod = 0.5 * sympy.cos(4.0 * q)
    pv = m.parameter_values()
    f = [sympy.simplify(v.xreplace(pv)) for v in eqs.f]
    assert sympy.simplify(f[0] - (sympy.sin(t) - mod * 4.0 * q)) == 0
    assert sympy.simplify(f[1] - mod * p / 2.0) == 0


# -- property: linearize == finite differences on random nonlinear graphs ----------

_R_LAWS = ["f = {a}*sign(e)*sqrt(abs(e))", "f = {a}*tanh({b}*e)", "f = {a}*e + {b}*e**3",
           "f = where(e > 0, {a}*e, {b}*e)"]
_C_LAWS = ["e = q/{a} + {b}*q**3", "e = {a}*q", "e = {a}*sinh(q)"]


def _random_model(n, edges, rlaws, claws, vals):
    lines = ["format: hybond/1", "name: rnd", "signals: [w]", "elements:",
             "  P: {type: MSf, value: \"1 + 0.5*sin(t) + w\"}"]
    bonds = []
    for i in range(n):
        lines.append(f"  J{i}: {{type: \"0\"}}")
        law = _C_LAWS[claws[i] % len(_C_LAWS)].format(a=vals[i][0], b=vals[i][1])
        lines.append(f"  C{i}: {{type: C, law: \"{law}\"}}")
        lines.append(f"  h{i}: {{type: De}}")
        bonds += [f"J{i} -> C{i}", f"J{i} -> h{i}"]
    bonds.append("P -> J0")
    for k, (a, b) in enumerate(edges):
        law = _R_LAWS[rlaws[k] % len(_R_LAWS)].format(a=vals[k][2], b=vals[k][3])
        lines.append(f"  j{k}: {{type: \"1\"}}")
        lines.append(f"  R{k}: {{type: R, law: \"{law}\"}}")
        lines.append(f"  q{k}: {{type: Df}}")
        bonds += [f"J{a} -> j{k}", f"j{k} -> J{b}", f"j{k} -> R{k}", f"j{k} -> q{k}"]
    lines.append("  Rout: {type: R, law: \"f = 0.7*sign(e)*sqrt(abs(e))\"}")
    bonds.append(f"J{n - 1} -> Rout")
    lines.append("bonds:")
    lines += [f"  - {b}" for b in bonds]
    return "\n".join(lines) + "\n"


@st.composite
def _graphs(draw):
    n = draw(st.integers(2, 4))
    # A tree joining all tanks, plus maybe one extra pipe (a loop of the structure).
    edges = [(draw(st.integers(0, i - 1)), i) for i in range(1, n)]
    if draw(st.booleans()):
        a, b = draw(st.sampled_from([(i, j) for i in range(n) for j in range(i + 1, n)]))
        if (a, b) not in edges:
            edges.append((a, b))
    k = len(edges)
    rlaws = draw(st.lists(st.integers(0, 3), min_size=k, max_size=k))
    claws = draw(st.lists(st.integers(0, 2), min_size=n, max_size=n))
    vals = draw(st.lists(st.tuples(*[st.sampled_from([0.3, 0.5, 1.0, 1.7, 2.5])] * 4),
                         min_size=max(n, k), max_size=max(n, k)))
    # Distinct levels: an orifice law is not differentiable at zero pressure drop.
    x0 = draw(st.lists(st.floats(0.2, 2.0), min_size=n, max_size=n, unique=True))
    x0 = [v + 0.3 * i for i, v in enumerate(sorted(x0))]
    return n, edges, rlaws, claws, vals, x0


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(_graphs())
def test_linearize_agrees_with_finite_differences(graph):
    # Energy states: the laws are used as written (co-energy states need each C
    # law inverted, tested on linear models and Sim3Tanks).
    states = "energy"
    n, edges, rlaws, claws, vals, x0 = graph
    m = bondgraph.loads(_random_model(n, edges, rlaws, claws, vals))
    eqs = bondgraph.derive_equations(m, states=states)
    cf = CompiledEquations(eqs)
    x0, u0, t0 = np.array(x0), np.array([0.3]), 0.4
    ss = bondgraph.linearize(m, x0=x0, u0=u0, t=t0, states=states, equations=eqs)
    A, B, C, D = (np.asarray(M, dtype=float) for M in ss.to_numpy())
    np.testing.assert_allclose(A, _fd(lambda x: cf.f(t0, x, u0), x0), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(B, _fd(lambda u: cf.f(t0, x0, u), u0), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(C, _fd(lambda x: cf.g(t0, x, u0), x0), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(D, _fd(lambda u: cf.g(t0, x0, u), u0), rtol=1e-5, atol=1e-7)


# -- the format ----------------------------------------------------------------------


@pytest.mark.parametrize("element, code, fragment", [
    ('{type: TF, law: "e = f"}', "M207", "takes no 'law:'"),
    ('{type: R, value: 1, law: "e = f"}', "M207", "both"),
    ('{type: R, law: "q = f"}', "M208", "cannot read law"),
    ('{type: R, law: "e == f"}', "M208", "cannot read law"),
    ('{type: R, law: "e = zz*f"}', "M051", "unknown"),
    ('{type: C, law: "e = f"}', "M051", "unknown"),
])
def test_law_errors(element, code, fragment):
    text = f"format: hybond/1\nname: m\nelements:\n  j: {{type: \"0\"}}\n  X: {element}\n" \
           f"bonds: [j -> X]\n"
    with pytest.raises(bondgraph.ModelError) as ei:
        bondgraph.loads(text, file="m.yaml")
    assert any(p.code == code and fragment in p.message and p.line == 5
               for p in ei.value.problems), ei.value.problems


def test_parameters_per_mode():
    text = TANK.replace("bonds: [P -> J, J -> T, J -> Ro, J -> h]",
                        "bonds: [P -> J, J -> T, J -> Ro, J -> h]\nmodes:\n  a: {}\n"
                        "  clogged: {parameters: {Kv: Kv/2}}\n")
    m = bondgraph.loads(text)
    assert m.mode_parameters("clogged")["Kv"].value == 0.25
    ha = bondgraph.equilibrium(m, "a", [0.5], states="coenergy").x[0]
    hc = bondgraph.equilibrium(m, "clogged", [0.5], states="coenergy").x[0]
    assert ha == pytest.approx(1.0) and hc == pytest.approx(4.0)
    with pytest.raises(bondgraph.ModelError, match="M404.*unknown parameter 'Kw'"):
        bondgraph.loads(text.replace("{Kv: Kv/2}", "{Kw: 1}"), file="m.yaml")


def test_linear_state_space_uses_the_mode_parameters():
    m = bondgraph.load(MODELS / "series_rlc.yaml")
    p = next(n for n, q in m.parameters.items() if not q.derived)
    text = (MODELS / "series_rlc.yaml").read_text()
    assert "modes:" not in text
    text += f"modes:\n  nominal: {{}}\n  changed: {{parameters: {{{p}: 7.5}}}}\n"
    m2 = bondgraph.loads(text)
    a = bondgraph.derive_state_space(m2, "changed")
    assert a.parameter_values()[symbol(p)] == 7.5
    assert bondgraph.derive_state_space(m2, "nominal").parameter_values()[symbol(p)] == \
        m.parameters[p].value


def test_time_guards_and_integrated_time_inputs():
    text = TANK.replace("  Ro: {type: R,", "  v:  {type: \"1\", switch: true}\n  Ro: {type: R,")
    text = text.replace("J -> Ro", "J -> v, v -> Ro") + (
        "modes:\n  closed: {off: [v]}\n  open: {}\nautomaton:\n  initial: closed\n"
        "  transitions:\n    - {from: closed, to: open, when: \"t >= 1.25\"}\n")
    m = bondgraph.loads(text)
    tr = bondgraph.simulate(m, 3.0, 0.5, x0=[1.0], inputs={"qin": lambda t: np.cos(t)})
    assert [(round(t, 12), a, b) for t, a, b in tr.events] == [(1.25, "closed", "open")]
    # closed: h' = cos(t)/A integrated exactly (not held per sample).
    k = 2
    assert tr.x[k, 0] == pytest.approx(1.0 + math.sin(1.0) / 2.0, rel=1e-8)
