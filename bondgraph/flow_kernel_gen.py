"""The compiled hybrid run with its per-sample loop generated for one system size (numba).

:mod:`bondgraph.flow_kernel`'s scan over the samples of a chunk,
``X[k+j] = Phi^j x_k + Gamma_j u`` and ``Y = C X + D u``, loops over the
state, input and output indices with sizes known only at run time: most of
its cost is index arithmetic and reloading ``C``, ``D``, ``x_k`` and ``u``
on every sample. This module writes the same scan as straight-line code for
a given ``(n, p, m)`` -- ``x_k``, ``u``, ``C_q``, ``D_q`` held in locals for
the whole chunk, every sum written out in the loop's order (so the numbers
are the loop's, bit for bit) -- together with a copy of the driver
:func:`bondgraph.flow_kernel.run` that calls it, into one module in the
kernel cache directory (``HYBOND_KERNEL_DIR``, default
``~/.cache/hybond/kernels``), and imports it: numba caches its machine code
there like the other kernels' (compiled once per system size and
installation). Everything else (relations, event location, switches) is
:mod:`bondgraph.flow_kernel`'s own code.

Used by :mod:`bondgraph.compiled_run` for long runs with tables; where the
directory cannot be written the generic kernel runs.
"""
from __future__ import annotations

import functools
import inspect

from .compiled import import_generated

__all__ = ["driver"]

#: Largest system (states, inputs, outputs) given a generated scan.
MAX_SIZE = 12


def _scan_source(n: int, p: int, m: int, R: int) -> str:
    """``_scan_tab`` of :mod:`bondgraph.flow_kernel` written out for these sizes.

    ``R`` is the most relations of any mode; a mode with fewer skips the
    others (``nrel[q] > j``). Every sum is the loop's, in the loop's order
    (``_values_slopes_row``, ``_out_row``, ``_mask_row``, ``_graze_candidate``).
    """
    L = ["@_jit",
         "def _scan_tab(q, x0c, u, k, j0, mc, dt, X, qi, Y, C, D, P, G, nrel, ops, Hx, Hu, hb,",
         "              Sx, Su, tgt, HB, DB):",
         "    R = nrel[q]"]
    L += [f"    x{l} = x0c[{l}]" for l in range(n)]
    L += [f"    u{l} = u[{l}]" for l in range(p)]
    for o in range(m):
        L += [f"    C{o}_{i} = C[q, {o}, {i}]" for i in range(n)]
        L += [f"    D{o}_{i} = D[q, {o}, {i}]" for i in range(p)]
    for j in range(R):
        L += [f"    Hx{i}_{j} = Hx[q, {i}, {j}]" for i in range(n)]
        L += [f"    Sx{i}_{j} = Sx[q, {i}, {j}]" for i in range(n)]
        L += [f"    Hu{i}_{j} = Hu[q, {i}, {j}]" for i in range(p)]
        L += [f"    Su{i}_{j} = Su[q, {i}, {j}]" for i in range(p)]
        L += [f"    hb{j} = hb[q, {j}]", f"    op{j} = ops[q, {j}]",
              f"    ha{j} = 0.0", f"    da{j} = 0.0", f"    h{j} = 0.0", f"    d{j} = 0.0"]
    L += ["    m0 = 0",
          "    if R > 0:",
          "        if j0 == 1:",
          "            _values_slopes_row(q, X, k, u, nrel, Hx, Hu, hb, Sx, Su, HB, DB, 0)",
          "        m0 = _mask_row(q, HB, (j0 - 1) & 1, nrel, ops)",
          "        sa = (j0 - 1) & 1"]
    for j in range(R):
        L += [f"        if R > {j}:", f"            ha{j} = HB[sa, {j}]", f"            da{j} = DB[sa, {j}]"]
    L += ["    for jj in range(j0, mc + 1):",
          "        r = k + jj"]
    for i in range(n):
        terms = [f"P[q, jj, {i}, {l}] * x{l}" for l in range(n)]
        terms += [f"G[q, jj, {i}, {l}] * u{l}" for l in range(p)]
        L.append(f"        s{i} = " + " + ".join(terms))
    L += [f"        X[r, {i}] = s{i}" for i in range(n)]
    L.append("        qi[r] = q")
    for o in range(m):
        terms = [f"C{o}_{i} * s{i}" for i in range(n)] + [f"D{o}_{i} * u{i}" for i in range(p)]
        L.append(f"        Y[r, {o}] = " + (" + ".join(terms) or "0.0"))
    L += ["        if R == 0:",
          "            continue",
          "        sb = jj & 1",
          "        m1 = 0"]
    for j in range(R):
        h = " + ".join([f"s{i} * Hx{i}_{j}" for i in range(n)] + [f"hb{j}"])
        h = f"({h})" + "".join(f" + u{i} * Hu{i}_{j}" for i in range(p))
        d = " + ".join([f"s{i} * Sx{i}_{j}" for i in range(n)])
        d = f"({d})" + "".join(f" + u{i} * Su{i}_{j}" for i in range(p))
        L += [f"        if R > {j}:",
              f"            h{j} = {h}",
              f"            d{j} = {d}",
              f"            HB[sb, {j}] = h{j}",
              f"            DB[sb, {j}] = d{j}",
              f"            if _true(op{j}, h{j}):",
              f"                m1 |= {1 << j}"]
    L += ["        if tgt[q, m1] >= 0:",
          "            return SCAN_HOLD, jj"]
    for j in range(R):
        L += [f"        if R > {j}:",
              f"            if op{j} <= 1:",
              f"                ext = da{j} > 0.0 and d{j} < 0.0",
              "            else:",
              f"                ext = da{j} < 0.0 and d{j} > 0.0",
              f"            if ext and not ((m0 >> {j}) & 1) and not ((m1 >> {j}) & 1) \\",
              f"                    and abs(ha{j}) <= 2.0 * max(abs(da{j}), abs(d{j})) * dt:",
              "                return SCAN_GRAZE, jj",
              f"            ha{j} = h{j}",
              f"            da{j} = d{j}"]
    L += ["        m0 = m1",
          "    return SCAN_END, mc"]
    return "\n".join(L) + "\n"


def _source(n: int, p: int, m: int, R: int) -> str:
    from . import flow_kernel as fk

    driver = inspect.getsource(fk.run.py_func)
    return "\n".join([
        f"# Generated by bondgraph.flow_kernel_gen for n = {n}, p = {p}, m = {m}, R = {R}; safe to delete.",
        "import numba",
        "import numpy as np",
        "from bondgraph import flow_kernel as _fk",
        "",
        "globals().update({k: v for k, v in vars(_fk).items()",
        "                  if not k.startswith('__') and k not in ('run', '_scan_tab')})",
        "_jit = numba.njit(cache=True, nogil=True, error_model='numpy')",
        "",
        "",
        _scan_source(n, p, m, R),
        "",
        driver])


@functools.lru_cache(maxsize=16)
def driver(n: int, p: int, m: int, R: int):
    """:func:`bondgraph.flow_kernel.run` with the scan generated for ``(n, p, m)`` and
    at most ``R`` relations a mode,
    or None (too large, or the kernel directory cannot be written)."""
    if max(n, p, m, R) > MAX_SIZE:
        return None
    mod = import_generated("_hybond_flow", _source(n, p, m, R))
    return None if mod is None else mod.run
