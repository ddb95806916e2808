"""The example notebook runs in a kernel (nbclient) and shows the rich displays."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bondgraph

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"


def test_example_notebook_executes_with_rich_outputs():
    nbformat = pytest.importorskip("nbformat")  # the test extra installs them
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(ROOT / "examples" / "notebook.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    kinds = [set().union(*(o.get("data", {}).keys() for o in c.outputs))
             for c in nb.cells if c.cell_type == "code"]
    assert not any(o.get("output_type") == "error" for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    model, ss, subs, tr, df, res, rdf = kinds
    assert {"text/html", "image/svg+xml"} <= model
    assert "text/latex" in ss and "text/latex" in subs
    assert {"text/html", "image/png"} <= tr
    assert "text/html" in df and "text/html" in res and "text/html" in rdf


def test_displays_directly():
    model = bondgraph.load(MODELS / "dc_motor_pump_tank.yaml")
    html = model._repr_html_()
    assert "BondGraph dc_motor_pump_tank" in html and "<svg" in html and "kg/m^3" in html
    ss = bondgraph.derive_state_space(model, "open")
    tex = ss._repr_latex_()
    assert tex.startswith("$$\\begin{aligned}") and tex.endswith("\\end{aligned}$$")
    assert ss.latex().startswith("\\begin{align*}")
    # the symbols say how to substitute (plain sympy.Symbol('Ra') is another symbol)
    assert ss.A.subs(ss.symbols["Ra"], 0) != ss.A
    tr = bondgraph.simulate(model, 0.2, 1e-3, mode0="closed")
    assert tr._repr_png_().startswith(b"\x89PNG") and "<table>" in tr._repr_html_()
    df = tr.to_dataframe()
    assert df.index.name == "t" and np.allclose(df.index, tr.t)


def test_large_models_are_summarised_not_typeset():
    from bondgraph.display import statespace_latex

    n = 40  # an RLC ladder: 80 states
    lines = ["format: hybond/1", "name: ladder", "elements:", "  U: {type: Se, value: 1}"]
    bonds = []
    prev = "U"
    for k in range(n):
        lines += [f"  s{k}: {{type: \"1\"}}", f"  R{k}: {{type: R, value: 1}}",
                  f"  L{k}: {{type: I, value: 1}}", f"  p{k}: {{type: \"0\"}}",
                  f"  C{k}: {{type: C, value: 1}}"]
        bonds += [f"  - {prev} -> s{k}", f"  - s{k} -> R{k}", f"  - s{k} -> L{k}",
                  f"  - s{k} -> p{k}", f"  - p{k} -> C{k}"]
        prev = f"p{k}"
    model = bondgraph.loads("\n".join(lines + ["bonds:"] + bonds) + "\n")
    assert model._repr_svg_() is None  # too large to draw in a cell
    tex = statespace_latex(bondgraph.derive_state_space(model))
    assert "too large to typeset" in tex and len(tex) < 400
