"""An r x r grid of RC cells joined by resistors: meshed networks with large algebraic loops.

Node ``n_i_j`` (a 0-junction) has a ground branch, a resistor ``Rg`` in series
with a capacitor ``C`` (1-junction), and a resistor ``Rl`` (1-junction) to each
right and lower neighbour; a voltage source ``U`` feeds node ``n_0_0`` through
``Rs``; ``v`` reads the effort of the far corner. No node effort is imposed by
a storage element, so the node efforts solve one resistive mesh: an algebraic
loop over the whole grid (r^2 states, about 6 r^2 bonds). Own symbols per
element (``Rg_i_j, C_i_j, Rl_...``) so the symbolic path has no repeated
factors to exploit; values drawn from ``seed``.

Used by tests/test_derive_numeric.py and benchmarks/bench_grid.py.
"""
from __future__ import annotations

import numpy as np


def rc_grid(r: int, seed: int = 0) -> str:
    """The model file (YAML text) of the ``r x r`` grid."""
    rng = np.random.default_rng(seed)
    val = lambda lo, hi: float(np.round(rng.uniform(lo, hi), 6))  # noqa: E731
    params = ["  U0: {value: 10.0}", f"  Rs: {{value: {val(0.5, 2.0)}}}"]
    els = ["  U: {type: Se, value: U0}", '  s0: {type: "1"}', "  Rsrc: {type: R, value: Rs}"]
    bonds = ["U -> s0", "s0 -> Rsrc", "s0 -> n_0_0"]
    for i in range(r):
        for j in range(r):
            c = f"{i}_{j}"
            params += [f"  Rg_{c}: {{value: {val(1.0, 5.0)}}}", f"  C_{c}: {{value: {val(0.5, 2.0)}}}"]
            els += [f'  n_{c}: {{type: "0"}}', f'  g_{c}: {{type: "1"}}',
                    f"  Rgr_{c}: {{type: R, value: Rg_{c}}}", f"  Cc_{c}: {{type: C, value: C_{c}}}"]
            bonds += [f"n_{c} -> g_{c}", f"g_{c} -> Rgr_{c}", f"g_{c} -> Cc_{c}"]
            for di, dj, tag in ((0, 1, "h"), (1, 0, "v")):
                if i + di < r and j + dj < r:
                    o = f"{i + di}_{j + dj}"
                    link = f"{tag}_{c}"
                    params.append(f"  Rl_{link}: {{value: {val(0.5, 3.0)}}}")
                    els += [f'  l_{link}: {{type: "1"}}', f"  Rlr_{link}: {{type: R, value: Rl_{link}}}"]
                    bonds += [f"n_{c} -> l_{link}", f"l_{link} -> n_{o}", f"l_{link} -> Rlr_{link}"]
    els.append("  v: {type: De}")
    bonds.append(f"n_{r - 1}_{r - 1} -> v")
    lines = ["format: hybond/1", f"name: rc_grid_{r}", "parameters:", *params, "elements:", *els,
             "bonds:", *[f"  - {b}" for b in bonds]]
    return "\n".join(lines) + "\n"
