"""Observer bank speed: the stacked, vectorised bank against per-observer loops.

Cases, all in the same run:

1. The paper's bank (2 modes x 3 outputs = 6 observers, 3 states each) over
   10^6 samples of the paper's system (1000 s at dt = 1 ms, ~540 switches,
   simulated once outside the clock):

   * ``bank.residuals`` -- the free-running bank, modal coordinates +
     ``scipy.signal.lfilter`` (what the paper's method evaluates);
   * ``bank.run(method="paper")`` and ``bank.run()`` (default method:
     segments between resets, rewind tests at the switches; its per-sample
     rules and its switch test's sums compiled, :mod:`diagnosis.rewind_kernels`,
     against the numpy
     reference path in the same run, decisions compared), the default
     method's straightforward path (every triggered test rerun, on a prefix)
     and its streaming evaluation (``bank.stream()``, per sample);
   * the stacked recursion one sample at a time (``BlockBank.run_direct``,
     also the streaming path) and a direct per-observer Python loop
     (``for each observer: for each sample: x = Phi x + ...``), both timed on
     a prefix and reported per sample.

2. The same paper bank in discrete time (``time="discrete"``, the exact ZOH
   predictor) against the continuous one on the same record: residuals
   (kernel and numpy paths) and the default method, same-run ratios; and
   the construction cost of a default-pole ``scheme="auto"`` bank.

3. Noisy bundled scenarios through ``hybond diagnose``'s pipeline (learnt
   thresholds, parity and contradiction tests): the rewind run, compiled
   rules against the numpy path, same run, decisions compared.

4. A 10-mode x 10-output bank (100 observers, 6 states, random stable
   modes) over 10^5 samples: vectorised against the per-observer loop.

Prints samples per second and the speed-up ratios, and checks that the
vectorised residuals equal the loop's (exit status 1 otherwise).

Run::

    python benchmarks/bench_bank.py [--quick]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# One core, as the target says: OpenBLAS threads on small products only
# contend (and on a shared machine are several times slower).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import bondgraph as bg  # noqa: E402
from diagnosis import ObserverBank  # noqa: E402

__all__ = ["per_observer_loop", "main"]

POLES = [-70 + 1j, -70 - 1j, -70]
TABLE4 = [[0.03, 0.1, 0.03], [0.03, 0.1, 0.03]]


def per_observer_loop(blocks, x0, w):
    """The obvious implementation: one observer after another, one sample after another."""
    N, No = w.shape[0], blocks.n_blocks
    r = np.empty((N, No))
    for o in range(No):
        Phi, Ga, Gb, h, j = (blocks.Phi[o], blocks.Ga[o], blocks.Gb[o], blocks.h[o], blocks.j[o])
        x = x0[o].copy()
        for k in range(N):
            if k:
                x = Phi @ x + Ga @ w[k - 1] + Gb @ w[k]
            r[k, o] = h @ x + j @ w[k]
    return r


CPU = {}
REF_SAMPLES = 100_000
STREAM_SAMPLES = 20_000


def _reference_run(bank, t, u, y):
    """The default method the straightforward way: every triggered switch test
    run, each by rerunning the observers (what the optimised path must equal)."""
    from diagnosis.offline import run_rewind

    return run_rewind(bank, *bank.prepare(t, u, y), bank._thresholds(TABLE4), reference=True)


def _stream(bank, u, y):
    s = bank.stream(1e-3, TABLE4)
    for k in range(len(u)):
        s.step(u[k], y[k])
    return s.result()


def _best(fn, repeat):
    """Best wall time of ``repeat`` calls; the CPU time of that call goes in CPU[fn]."""
    best, out = np.inf, None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best = wall
            CPU["last"] = cpu
    return best, out


def paper_case(n_samples: int, loop_samples: int, repeat: int) -> bool:
    model = bg.load(str(ROOT / "models" / "dc_motor_pump_tank.yaml"))
    models = {m: bg.derive_state_space(model, m, states="coenergy") for m in model.modes}
    bank = ObserverBank(models, POLES, model.automaton)
    dt = 1e-3
    print(f"simulating {n_samples} samples of the paper's system ...", file=sys.stderr)
    tr = bg.simulate(model, (n_samples - 1) * dt, dt)
    t, u, y = tr.t, tr.u, tr.y_measured
    N = len(t)
    blocks = bank.blocks(dt)
    w = np.hstack([u, y])
    X0 = bank.initial_states()
    print(f"## Paper bank: {bank.n_modes} modes x {bank.n_outputs} outputs = "
          f"{len(bank.pairs)} observers, {N} samples ({len(tr.events)} switches)\n")
    M = min(loop_samples, N)
    rows = []
    from bondgraph import compiled
    kernel = "compiled kernel" if compiled.enabled() else "numba not installed: numpy path"
    t_res, R = _best(lambda: bank.residuals(t, u, y), repeat)
    rows.append((f"bank.residuals (free-running, {kernel})", N / t_res, N / CPU["last"]))
    t_blk, _ = _best(lambda: blocks.run(X0, w), repeat)
    rows.append((f"BlockBank.run on the stacked [u, y] ({kernel} alone)", N / t_blk,
                 N / CPU["last"]))
    with compiled.use_kernels(False):
        t_mod, R_mod = _best(lambda: bank.residuals(t, u, y), repeat)
    rows.append(("bank.residuals (free-running, numpy modal path)", N / t_mod, N / CPU["last"]))
    t_pap, _ = _best(lambda: bank.run(t, u, y, TABLE4, method="paper"), repeat)
    rows.append(('bank.run(method="paper")', N / t_pap, N / CPU["last"]))
    # compiled code is loaded (or compiled, once per installation) on first use
    bank.run(t[:5000], u[:5000], y[:5000], TABLE4)
    t_def, res = _best(lambda: bank.run(t, u, y, TABLE4), repeat)
    rows.append((f"bank.run() (default method, {'compiled rules' if compiled.enabled() else kernel})",
                 N / t_def, N / CPU["last"]))
    def_cps = N / CPU["last"]
    with compiled.use_kernels(False):
        t_dref, res_ref = _best(lambda: bank.run(t, u, y, TABLE4), repeat)
    rows.append(("bank.run() (default method, numpy reference path)", N / t_dref, N / CPU["last"]))
    dref_cps = N / CPU["last"]
    Mr = min(REF_SAMPLES, N)
    t_ref, ref = _best(lambda: _reference_run(bank, t[:Mr], u[:Mr], y[:Mr]), 1)
    rows.append((f"default method, straightforward path ({Mr} samples)", Mr / t_ref,
                 Mr / CPU["last"]))
    Ms = min(STREAM_SAMPLES, N)
    t_str, on = _best(lambda: _stream(bank, u[:Ms], y[:Ms]), 1)
    rows.append((f"bank.stream() default method, one sample at a time ({Ms} samples)",
                 Ms / t_str, Ms / CPU["last"]))
    stream_cps = Ms / CPU["last"]
    t_dir, (r_dir, _) = _best(lambda: blocks.run_direct(X0, w[:M]), 1)
    rows.append((f"stacked recursion, one sample at a time ({M} samples)", M / t_dir,
                 M / CPU["last"]))
    t_obs, r_obs = _best(lambda: per_observer_loop(blocks, X0, w[:M]), 1)
    rows.append((f"per-observer Python loop ({M} samples)", M / t_obs, M / CPU["last"]))
    base = M / t_obs
    print(f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"samples/s by wall time and by this process's CPU time\n")
    print("| evaluation | samples/s (wall) | samples/s (CPU) | x per-observer loop (wall) |")
    print("|---|---:|---:|---:|")
    for name, sps, cps in rows:
        print(f"| {name} | {sps:,.0f} | {cps:,.0f} | {sps / base:,.1f} |")
    acc = res.mode_accuracy(tr.mode)
    print(f"\ndefault method on the 10^6 samples: {len(res.switches)} switches found for "
          f"{len(tr.events)} true, mode accuracy {100 * acc:.3f} %, isolated {res.isolated}")
    print(f"default method per stream sample: {1e6 * t_str / Ms:.1f} us (wall), "
          f"{1e6 / stream_cps:.1f} us (CPU); offline default vs straightforward path: "
          f"x{(N / t_def) / (Mr / t_ref):,.1f}")
    err = np.max(np.abs(R[:M].reshape(M, -1)[:, bank.index.reshape(-1)] - r_obs))
    ok = err < 1e-6 and np.allclose(r_dir, r_obs, atol=1e-8)
    kdiff = float(np.nanmax(np.abs(R - R_mod)) / np.nanmax(np.abs(R_mod)))
    ok = ok and kdiff <= 1e-9
    print(f"kernel vs numpy modal path, largest residual difference / largest residual: "
          f"{kdiff:.1e} ({'ok' if kdiff <= 1e-9 else 'WRONG'})")
    # the fast paths decide exactly what the straightforward one does
    part = bank.run(t[:Mr], u[:Mr], y[:Mr], TABLE4)
    same = (part.mode_estimate == ref.mode_estimate and part.isolated == ref.isolated
            and len(part.switches) == len(ref.switches)
            and on.mode_estimate == res.mode_estimate[:Ms])
    print(f"fast default = straightforward path and stream = offline (modes, switches, "
          f"isolation): {'ok' if same else 'WRONG'}")
    ok &= same
    same_k = _same_decisions(res, res_ref)
    print(f"default method, compiled rules vs numpy reference path: x{def_cps / dref_cps:.2f} "
          f"(CPU), decisions (modes, alarms, switches, isolation, discrete faults) "
          f"{'identical' if same_k else 'DIFFERENT'}")
    ok &= same_k
    print(f"largest |vectorised - loop| residual difference: {err:.2e} ({'ok' if ok else 'WRONG'})")
    cps = rows[0][2]
    for bound, issue in ((1e6, "first bank target"), (1e7, "issue 13")):
        print(f"target ({issue}) >= {bound:,.0f} samples/s on one core for the free-running "
              f"paper bank: {'met' if cps >= bound else 'NOT met'} ({cps:,.0f} per CPU second, "
              f"{N / t_res:,.0f} per wall second)")
    print(f"target (issue 13) >= 5,000,000 samples/s for hybond's own decision method "
          f"(bank.run() default): {'met' if def_cps >= 5e6 else 'NOT met'} ({def_cps:,.0f} per CPU "
          f"second, {N / t_def:,.0f} per wall second)")
    print()
    ok &= time_domains_case(models, model.automaton, t, u, y, repeat)
    return ok


def _same_decisions(a, b) -> bool:
    return (a.mode_estimate == b.mode_estimate and a.mode_estimate_causal == b.mode_estimate_causal
            and np.array_equal(a.alarms, b.alarms) and a.isolated == b.isolated
            and a.switches == b.switches and a.discrete_faults == b.discrete_faults)


def noisy_case(names, repeat: int) -> bool:
    """hybond's pipeline on noisy bundled scenarios (learnt thresholds, parity and
    contradiction tests): the rewind run of each, compiled rules vs the numpy path."""
    from bondgraph import compiled
    from rewind_capture import captured_rewind

    print("## Noisy scenarios: the rewind run of `hybond diagnose` (learnt thresholds), "
          "compiled rules vs numpy reference path\n")
    print("| scenario | samples | switches | compiled samples/s (CPU) | numpy samples/s (CPU) "
          "| ratio | decisions |")
    print("|---|---:|---:|---:|---:|---:|---|")
    ok = True
    for name in names:
        orig, args, kwargs = captured_rewind(name)
        n = args[1].size
        cps, out = {}, {}
        for flag in (True, False):
            with compiled.use_kernels(flag):
                _, out[flag] = _best(lambda: orig(*args, **kwargs), max(repeat, 2))
            cps[flag] = n / CPU["last"]
        same = _same_decisions(out[True], out[False])
        ok &= same
        print(f"| {name} | {n} | {len(out[True].switches)} | {cps[True]:,.0f} | {cps[False]:,.0f} "
              f"| {cps[True] / cps[False]:.2f} | {'identical' if same else 'DIFFERENT'} |")
    print()
    return ok


def time_domains_case(models, automaton, t, u, y, repeat: int) -> bool:
    """The same paper bank in continuous and discrete time (``time="discrete"``), same run.

    Also the construction of the bank (default poles, ``scheme="auto"``: both
    schemes built and scored, the residual noise model solved) against the
    paper's (given poles, DOS).
    """
    from bondgraph import compiled

    dt = float(t[1] - t[0])
    N = len(t)
    print(f"## Time domains: the paper bank, continuous (FOH) vs discrete (ZOH predictor), "
          f"{N} samples\n")
    banks = {"continuous": ObserverBank(models, POLES, automaton),
             "discrete": ObserverBank(models, POLES, automaton, dt=dt, time="discrete")}
    rows, sps = [], {}
    for name, b in banks.items():
        tr_, _ = _best(lambda: b.residuals(t, u, y), repeat)
        sps[name, "res"] = N / CPU["last"]
        with compiled.use_kernels(False):
            tm_, _ = _best(lambda: b.residuals(t, u, y), repeat)
        sps[name, "modal"] = N / CPU["last"]
        td_, _ = _best(lambda: b.run(t, u, y, TABLE4), repeat)
        sps[name, "run"] = N / CPU["last"]
    build = {}
    for name, fn in (("paper (given poles, dos)", lambda: ObserverBank(models, POLES, automaton)),
                     ("default poles, auto, discrete", lambda: ObserverBank(
                         models, None, automaton, dt=dt, time="discrete", scheme="auto"))):
        tb, _ = _best(fn, repeat)
        build[name] = CPU["last"]
    print("| evaluation | continuous samples/s (CPU) | discrete samples/s (CPU) | discrete / continuous |")
    print("|---|---:|---:|---:|")
    for key, label in (("res", "bank.residuals (compiled kernel when enabled)"),
                       ("modal", "bank.residuals (numpy modal path)"),
                       ("run", "bank.run() (default method)")):
        c, d = sps["continuous", key], sps["discrete", key]
        print(f"| {label} | {c:,.0f} | {d:,.0f} | {d / c:.2f} |")
    print()
    for name, cpu in build.items():
        print(f"bank construction, {name}: {1e3 * cpu:.1f} ms CPU")
    ratio = sps["discrete", "res"] / sps["continuous", "res"]
    ok = ratio > 0.7
    print(f"discrete free-running bank at {ratio:.2f} x the continuous one "
          f"({'ok' if ok else 'REGRESSION'}: >= 0.7 expected, same arrays with Gb = 0)\n")
    return ok


def big_case(n_samples: int, loop_samples: int, repeat: int) -> bool:
    rng = np.random.default_rng(0)
    n, p, m, M_modes = 6, 2, 10, 10
    models = {}
    for i in range(M_modes):
        # a damped chain with random couplings: every output sees every state
        A = -np.diag(np.arange(1.0, n + 1)) + 0.5 * np.diag(np.ones(n - 1), 1) \
            + 0.3 * rng.normal(size=(n, n))
        models[f"m{i}"] = (A, rng.normal(size=(n, p)), rng.normal(size=(m, n)), np.zeros((m, p)))
    poles = [complex(-8 - 4 * k, s * 1.0) for k in range(n // 2) for s in (1, -1)]
    bank = ObserverBank(models, poles)
    dt = 1e-3
    t = np.arange(n_samples) * dt
    u = rng.normal(size=(n_samples, p))
    y = np.cumsum(rng.normal(size=(n_samples, m)), axis=0) * 1e-2
    blocks = bank.blocks(dt)
    w = np.hstack([u, y])
    print(f"## Large bank: {M_modes} modes x {m} outputs = {len(bank.pairs)} observers, "
          f"{n} states, {n_samples} samples\n")
    t_res, R = _best(lambda: bank.residuals(t, u, y), repeat)
    Ml = min(loop_samples, n_samples)
    t_obs, r_obs = _best(lambda: per_observer_loop(blocks, bank.initial_states(), w[:Ml]), 1)
    print("| evaluation | samples/s | observer-samples/s | x per-observer loop |")
    print("|---|---:|---:|---:|")
    for name, sps in (("bank.residuals (vectorised)", n_samples / t_res),
                      (f"per-observer Python loop ({Ml} samples)", Ml / t_obs)):
        print(f"| {name} | {sps:,.0f} | {sps * len(bank.pairs):,.0f} | "
              f"{sps / (Ml / t_obs):,.1f} |")
    err = np.max(np.abs(R[:Ml].reshape(Ml, -1) - r_obs))
    ok = err < 1e-6 * (1 + np.abs(r_obs).max())
    print(f"\nlargest |vectorised - loop| residual difference: {err:.2e} "
          f"({'ok' if ok else 'WRONG'})\n")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="10^5 samples, one repeat")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    n = 100_000 if a.quick else 1_000_000
    rep = 1 if a.quick else a.repeat
    ok = paper_case(n, 20_000, rep)
    ok &= noisy_case(["paper_noise"] if a.quick else
                     ["paper_noise", "drivetrain_noise", "buck_noise"], rep)
    ok &= big_case(20_000 if a.quick else 100_000, 2_000, rep)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
