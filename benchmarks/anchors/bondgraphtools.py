"""Anchor adapter: BondGraphTools 0.4.6 (P. Cudmore et al.), in its own venv.

Builds the N-stage RLC ladder with the documented API (``bgt.new``, ``bgt.add``,
``bgt.connect``; ``Se`` without a value becomes the control variable ``u_0``;
parameter values are sympy symbols) and derives the equations with
``BondGraph.system_model()``, the documented reduced symbolic form
``L x + F(x) = 0`` over ``x = (dx, e, f, x, u)``.  Its first ``n_states`` rows
are the state equations ``dx_i + ... = 0``.  ``constitutive_relations`` returns
the same rows after a per-row ``simplify()``; ``system_model()`` skips that and
is the faster documented path (about 10 % at N = 10).  sympy's cache size makes
no measurable difference here (the time goes to element-wise sparse-matrix
writes in ``smith_normal_form``/``augmented_rref``), so the default is kept.

Usage: ``python bondgraphtools.py N [--show]``; prints one JSON line (see
``_ladder.run``).
"""

import contextlib
import io

import sympy

with contextlib.redirect_stdout(io.StringIO()):
    # The package prints a warning about its optional simulator on import.
    import BondGraphTools as bgt

import _ladder


def build(n):
    model = bgt.new(name="ladder")
    upstream = bgt.new("Se", name="Se")
    bgt.add(model, upstream)
    for k in range(1, n + 1):
        L, R, C, _, _ = (sympy.Symbol(s) for s in _ladder.names(k))
        one = bgt.new("1", name=f"one_{k}")
        zero = bgt.new("0", name=f"zero_{k}")
        inertia = bgt.new("I", name=f"I_{k}", value=L)
        resistor = bgt.new("R", name=f"R_{k}", value=R)
        capacitor = bgt.new("C", name=f"C_{k}", value=C)
        bgt.add(model, one, zero, inertia, resistor, capacitor)
        bgt.connect(upstream, one)
        bgt.connect(one, inertia)
        bgt.connect(one, resistor)
        bgt.connect(one, zero)
        bgt.connect(zero, capacitor)
        upstream = zero
    return model


def build_and_derive(n):
    model = build(n)
    coords, mappings, linear_op, nonlinear_op, constraints = model.system_model()
    n_states = len(mappings[0])
    rows = linear_op[:n_states, :] * sympy.Matrix(coords) + nonlinear_op[:n_states, :]
    # Rename BondGraphTools' coordinates (x_i, u_0) to the ladder's names, so the
    # check compares like with like; this is bookkeeping outside the anchor's work
    # but cheap, and kept inside the timing to be conservative.
    rename = {}
    for x_name, (component, _) in model.state_vars.items():
        kind, k = component.name.split("_")
        rename[sympy.Symbol(x_name)] = sympy.Symbol(("p_" if kind == "I" else "q_") + k)
    for u_name in model.control_vars:
        rename[sympy.Symbol(u_name)] = sympy.Symbol("u")
    equations = {}
    for i in range(n_states):
        dx = coords[i]
        row = rows[i, 0]
        if row.coeff(dx) != 1 or constraints:
            raise RuntimeError(f"unexpected reduced form at row {i}: {row}; {constraints}")
        rhs = (dx - row).expand()
        state = rename[sympy.Symbol(dx.name[1:])]
        equations[state.name] = rhs.xreplace(rename)
    return equations


if __name__ == "__main__":
    raise SystemExit(_ladder.run(build_and_derive))
