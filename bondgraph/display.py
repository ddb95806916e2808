"""Rich display in Jupyter: HTML summaries, LaTeX matrices, SVG drawings, PNG plots.

The objects a notebook user meets (:class:`~bondgraph.BondGraph`,
:class:`~bondgraph.StateSpaceModel`, :class:`~bondgraph.trajectory.Trajectory`,
``diagnosis.DiagnosisResult``) define IPython's ``_repr_html_``,
``_repr_latex_``, ``_repr_svg_`` or ``_repr_png_`` by calling the functions
here, so that a cell ending in ``model`` shows a table and a drawing instead
of a long plain repr.

Notes
-----
Every display is bounded: a drawing is made only for models of at most
:data:`MAX_DRAWN_ELEMENTS` elements, matrices are typeset only while their
entries stay small (printing the solved-loop DAG of a 2000-stage ladder
would take minutes), tables show at most :data:`MAX_ROWS` rows. Past the
bounds the display says what was left out and how to get it.
"""
from __future__ import annotations

import html
import io
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["MAX_DRAWN_ELEMENTS", "MAX_ROWS", "MAX_TYPESET_NODES", "table_html",
           "model_html", "model_svg", "statespace_latex", "statespace_html",
           "figure_png", "samples_html", "entries_small"]

MAX_DRAWN_ELEMENTS = 150
MAX_ROWS = 12
#: Expression nodes over all entries up to which matrices are typeset.
MAX_TYPESET_NODES = 4000


def _e(value: Any) -> str:
    return html.escape(str(value))


def table_html(rows: Iterable[Sequence[Any]], header: Sequence[str] | None = None,
               caption: str | None = None) -> str:
    """A small HTML table (escaped)."""
    out = ["<table>"]
    if caption:
        out.append(f"<caption style='text-align:left'><b>{_e(caption)}</b></caption>")
    if header:
        out.append("<tr>" + "".join(f"<th style='text-align:left'>{_e(h)}</th>"
                                    for h in header) + "</tr>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td style='text-align:left'>{_e(c)}</td>"
                                    for c in row) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _names(names: Sequence[str], most: int = 12) -> str:
    shown = ", ".join(names[:most])
    return shown + (f", ... ({len(names)} in all)" if len(names) > most else "")


def model_html(model) -> str:
    """Name, counts, modes, inputs, outputs, parameters (with units) of a BondGraph."""
    rows = [("elements", len(model.elements)), ("bonds", len(model.bonds)),
            ("modes", _names(list(model.modes))),
            ("storage elements", _names([e.name for e in model.storage_elements])),
            ("inputs", _names(model.inputs)), ("outputs", _names(model.outputs))]
    params = list(model.parameters.values())
    prow = [(p.name, f"{p.value:g}" if isinstance(p.value, float) else p.value,
             p.unit or "", "" if p.expr.is_Number else str(p.expr)) for p in params[:MAX_ROWS]]
    text = table_html(rows, caption=f"BondGraph {model.name}"
                      + (f" ({model.source})" if model.source else ""))
    if prow:
        more = f" (first {MAX_ROWS} of {len(params)})" if len(params) > MAX_ROWS else ""
        text += table_html(prow, ("parameter", "value", "unit", "definition"),
                           caption="parameters" + more)
    if model.description:
        text = f"<p>{_e(model.description)}</p>" + text
    return text


def model_svg(model, mode: str | None = None) -> str | None:
    """The drawing of ``model`` (causal strokes of ``mode``) as SVG text, or None
    for models too large to draw quickly."""
    if len(model.elements) > MAX_DRAWN_ELEMENTS or not model.bonds:
        return None
    import matplotlib

    from .draw import draw

    try:
        fig = draw(model, mode)
    except Exception:  # a display must never raise; the HTML summary still shows
        return None
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        fig.savefig(buf, format="svg", facecolor="white")
    _close(fig)
    return buf.getvalue()


def _close(fig) -> None:
    try:
        import matplotlib.pyplot as plt

        plt.close(fig)
    except Exception:  # pragma: no cover
        pass


def entries_small(matrices: Iterable, most: int = MAX_TYPESET_NODES) -> bool:
    """True when the matrices' entries have at most ``most`` expression nodes in all."""
    import sympy

    count = 0
    for M in matrices:
        for v in M.values() if hasattr(M, "values") else M:
            for _ in sympy.preorder_traversal(v):
                count += 1
                if count > most:
                    return False
    return True


def statespace_latex(ss) -> str:
    """``$$\\begin{aligned} ... \\end{aligned}$$`` of a StateSpaceModel, bounded."""
    mats = [getattr(ss, n) for n in ss._matrix_names()]
    if len(ss.states) > 30 or len(getattr(ss, "aux", ())) > 30 or not entries_small(mats):
        return (r"$$\text{" + _tex_text(f"state space of {ss.model_name}, mode {ss.mode}: "
                                        f"{len(ss.states)} states, {len(ss.inputs)} inputs, "
                                        f"{len(ss.outputs)} outputs (too large to typeset; "
                                        "ss.to_numpy() gives the numbers)") + "}$$")
    return "$$" + ss.latex(environment="aligned") + "$$"


def _tex_text(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("_", r"\_"), ("%", r"\%"), ("&", r"\&"),
                 ("#", r"\#"), ("{", r"\{"), ("}", r"\}"), ("$", r"\$")):
        text = text.replace(a, b)
    return text


def statespace_html(ss) -> str:
    """Names and sizes of a StateSpaceModel (the matrices are in ``_repr_latex_``)."""
    rows = [("mode", ss.mode), ("states", f"{_names(ss.states)} ({ss.state_kind})"),
            ("inputs", _names(ss.inputs)), ("outputs", _names(ss.outputs)),
            ("symbols", _names(sorted(ss.symbols)) + "  (ss.symbols[name])")]
    if ss.derivative_elements:
        rows.append(("derivative causality", _names(ss.derivative_elements)))
    return table_html(rows, caption=f"StateSpaceModel {ss.model_name}")


def figure_png(fig) -> bytes:
    """PNG bytes of a matplotlib figure, which is then closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    _close(fig)
    return buf.getvalue()


def samples_html(title: str, summary_rows: Sequence[Sequence[Any]], columns: Sequence[str],
                 data: Sequence[Any], n: int) -> str:
    """A summary table then the first and last sample rows of a time series."""
    text = table_html(summary_rows, caption=title)
    if n == 0:
        return text
    half = MAX_ROWS // 2
    idx = list(range(n)) if n <= MAX_ROWS else list(range(half)) + [-1] + list(range(n - half, n))
    rows = []
    for k in idx:
        if k < 0:
            rows.append(["..."] * len(columns))
        else:
            rows.append([_fmt(c[k]) for c in data])
    return text + table_html(rows, columns, caption=f"samples ({n})")


def _fmt(v: Any) -> str:
    if isinstance(v, float) or (hasattr(v, "dtype") and getattr(v.dtype, "kind", "") == "f"):
        return f"{float(v):.6g}"
    return str(v)
