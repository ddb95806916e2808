"""Nonlinear simulation across switches that change the state set (clutch engage/open)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import bondgraph
from bondgraph.nonlinear import is_nonlinear

ROOT = Path(__file__).resolve().parents[1]


def test_state_set_changes_are_carried_as_in_the_linear_simulator():
    # The clutch model with its load drag written as a law: the nonlinear path
    # runs it; the linear law makes the exact linear simulator a reference.
    # Engaging makes J2 a derivative-causality element (momentum shared by an
    # impulsive equalisation), opening makes it a state again (w2 = w1 then).
    text = (ROOT / "models" / "drivetrain_clutch.yaml").read_text()
    law = text.replace("b2:     {type: R, value: b2}", 'b2:     {type: R, law: "e = b2*f"}')
    lin, nl = bondgraph.loads(text), bondgraph.loads(law)
    assert not is_nonlinear(lin) and is_nonlinear(nl)
    V = lambda t: np.where(np.asarray(t) < 1.0, 24.0, 0.0)  # noqa: E731
    a = bondgraph.simulate(lin, 1.6, 2e-3, inputs={"V": V})
    b = bondgraph.simulate(nl, 1.6, 2e-3, inputs={"V": V})
    assert [(m, n) for _, m, n in b.events] == [("open", "engaged"), ("engaged", "open")]
    np.testing.assert_allclose([e[0] for e in b.events], [e[0] for e in a.events], atol=1e-6)
    assert a.state_names == b.state_names
    # J2's column while engaged holds its constrained value in both simulators
    assert not np.isnan(b.x).any()
    assert (np.abs(a.x - b.x).max(axis=0) / np.abs(a.x).max(axis=0)).max() < 1e-6
    scale = np.abs(a.y).max(axis=0)
    assert (np.abs(a.y - b.y).max(axis=0) / scale).max() < 1e-6
    # right after engaging, the shared speed is the momentum-weighted one
    k = int(np.searchsorted(b.t, b.events[0][0]))
    w1, w2 = b.column("w1"), b.column("w2")
    assert abs(w1[k] - w2[k]) < 1e-9 * abs(w1[k])
