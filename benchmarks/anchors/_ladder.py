"""Shared part of the anchor adapters: the reference equations of the RLC ladder.

Every adapter runs inside its anchor's own venv, so this module may use only the
standard library and sympy (every anchor depends on sympy).

The ladder: ``Se`` (effort ``u``), then ``N`` stages, stage ``k`` = a 1-junction
carrying ``I_k`` (inertance ``L_k``, momentum ``p_k``) and ``R_k`` (resistance
``R_k``), bonded to a 0-junction carrying ``C_k`` (compliance ``C_k``,
displacement ``q_k``); the 0-junction of stage ``k`` feeds the 1-junction of
stage ``k + 1``.  All bonds point away from the source.

Notes
-----
Hand derivation, integral causality everywhere (``I`` gets effort, ``C`` gets
flow), with ``e_0 = u``, ``e_k = q_k / C_k`` and ``f_k = p_k / L_k``::

    dp_k/dt = e_{k-1} - R_k f_k - e_k            (1-junction k, effort balance)
    dq_k/dt = f_k - f_{k+1}   (f_{N+1} = 0)      (0-junction k, flow balance)

so ``2 N`` states and a banded linear system.  An adapter measured on a graph
whose equations differ from these (or that returns fewer states) would be
measuring less work than hybond does, so every adapter checks its result with
:func:`check` after timing.
"""

import json
import sys
import time

import sympy

__all__ = ["names", "expected", "check", "run"]


def names(k):
    """Symbol names of stage ``k`` (1-based): ``(L, R, C, p, q)``."""
    return (f"L_{k}", f"R_{k}", f"C_{k}", f"p_{k}", f"q_{k}")


def expected(n):
    """Reference state equations of the ``n``-stage ladder, ``{name: sympy rhs}``."""
    S = sympy.Symbol
    out = {}
    for k in range(1, n + 1):
        L, R, C, p, q = (S(s) for s in names(k))
        e_prev = S("u") if k == 1 else S(f"q_{k - 1}") / S(f"C_{k - 1}")
        f_k = p / L
        out[f"p_{k}"] = e_prev - R * f_k - q / C
        f_next = S(f"p_{k + 1}") / S(f"L_{k + 1}") if k < n else 0
        out[f"q_{k}"] = f_k - f_next
    return out


def check(n, derived):
    """Compare ``derived`` (``{state name: rhs}``, symbols named as in :func:`names`)
    with :func:`expected`; return a list of problems (empty when it matches).

    Symbols are compared by name, so an anchor that builds its own ``Symbol``
    objects (with other assumptions) still matches.
    """
    ref = expected(n)
    problems = []
    if set(derived) != set(ref):
        missing = sorted(set(ref) - set(derived))[:5]
        extra = sorted(set(derived) - set(ref))[:5]
        return [f"states differ: missing {missing}, extra {extra}"]
    plain = {}
    for state, rhs in derived.items():
        if not isinstance(rhs, sympy.Basic):  # a bare 0 from an anchor
            rhs = sympy.Integer(rhs)
        plain[state] = rhs.xreplace({s: sympy.Symbol(s.name) for s in rhs.free_symbols})
    for state, rhs in ref.items():
        if sympy.expand(plain[state] - rhs) != 0:
            problems.append(f"d{state}/dt = {plain[state]}, expected {rhs}")
            if len(problems) >= 3:
                break
    return problems


def run(build_and_derive, argv=None):
    """Command-line driver shared by the adapters.

    ``build_and_derive(n)`` builds the ladder with the anchor's API, derives its
    state equations and returns ``{state name: rhs}``.  Prints one JSON object:
    ``{"seconds", "cpu_seconds", "n_states", "n", "verified", "problems"}``
    (wall-clock and process CPU time); with ``--show`` the equations too.  ``seconds`` covers build + derive only (not the imports, not
    the 1-stage warm-up, not the check).
    """
    argv = sys.argv[1:] if argv is None else argv
    show = "--show" in argv
    args = [a for a in argv if not a.startswith("--")]
    n = int(args[0]) if args else 1
    # A 1-stage ladder first loads the modules the anchor imports lazily, so the
    # clock measures derivation, as it does for hybond (bench_derive.py).
    build_and_derive(1)
    t0, c0 = time.perf_counter(), time.process_time()
    eqs = build_and_derive(n)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    # The check's expand() is cheap next to a derivation but not free at
    # N = 1000; it is still worth it: a wrong anchor result is a wrong benchmark.
    problems = check(n, eqs)
    result = {
        "n": n,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "n_states": len(eqs),
        "verified": not problems,
        "problems": problems,
    }
    if show:
        result["equations"] = {k: str(v) for k, v in eqs.items()}
    print(json.dumps(result))
    return 0
