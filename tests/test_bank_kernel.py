"""The compiled observer-bank recursion (diagnosis.kernels) against the numpy paths of BlockBank.

Random stable banks (hypothesis: block count, state size, padding orders,
first- or zero-order hold) and the paper's bank: the kernel's residuals and
final states equal the plain recursion (``run_direct``, the reference) and the
modal path to 1e-9 relative; the paper's decisions are identical on both paths.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import bondgraph as bg
from bondgraph import compiled
from diagnosis.lti import BlockBank

pytest.importorskip("numba")

PAPER = Path(__file__).resolve().parents[1] / "models" / "dc_motor_pump_tank.yaml"


def random_bank(rng, No, n, q, foh, orders, unread=None):
    Phi = np.zeros((No, n, n))
    for o in range(No):
        r = orders[o]
        M = rng.normal(size=(r, r))
        rho = max(np.abs(np.linalg.eigvals(M)).max(), 1e-9) if r else 1.0
        Phi[o, :r, :r] = 0.95 * M / rho
    Ga = rng.normal(size=(No, n, q))
    Gb = rng.normal(size=(No, n, q)) if foh else np.zeros((No, n, q))
    h = rng.normal(size=(No, n))
    for o in range(No):  # padding states: no dynamics, no input, no output weight
        Ga[o, orders[o]:] = Gb[o, orders[o]:] = 0.0
        h[o, orders[o]:] = 0.0
    j = rng.normal(size=(No, q))
    if unread is not None:  # input columns a block does not read (an observer of y_j)
        for M in (Ga, Gb):
            M[unread[:, None, :].repeat(n, axis=1)] = 0.0
        j[unread] = 0.0
    return BlockBank(Phi, Ga, Gb, h, j, orders=orders)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(No=st.integers(1, 5), n=st.integers(1, 4), q=st.integers(1, 3), foh=st.booleans(),
       seed=st.integers(0, 2**31 - 1), data=st.data())
def test_random_banks_equal_the_reference(No, n, q, foh, seed, data):
    rng = np.random.default_rng(seed)
    orders = [data.draw(st.integers(0, n)) for _ in range(No)]
    unread = rng.random((No, q)) < data.draw(st.sampled_from([0.0, 0.5]))
    bank = random_bank(rng, No, n, q, foh, orders, unread)
    N = data.draw(st.integers(1, 400))
    w = rng.normal(size=(N, q))
    x0 = rng.normal(size=(No, n))
    for o in range(No):
        x0[o, orders[o]:] = 0.0
    r_ref, x_ref = bank.run_direct(x0, w)
    with compiled.use_kernels(False):
        r_mod, x_mod = bank.run(x0, w)
    with compiled.use_kernels(True):
        r_k, x_k = bank.run(x0, w)
    scale = max(np.abs(r_ref).max(), 1e-300)
    assert np.abs(r_k - r_ref).max() <= 1e-9 * scale
    assert np.abs(r_k - r_mod).max() <= 1e-9 * scale
    np.testing.assert_allclose(x_k, x_ref, rtol=1e-9, atol=1e-9 * max(np.abs(x_ref).max(), 1.0))


def test_paper_bank_residuals_and_decisions_equal_the_reference():
    import diagnosis

    model = bg.load(PAPER)
    tr = bg.simulate(model, 20.0, 1e-3, noise={"i": 0.01, "omega": 0.1, "l": 0.001}, seed=1)
    models = {m: bg.derive_state_space(model, m, states="coenergy") for m in model.modes}
    bank = diagnosis.ObserverBank(models, [-30, -40, -50], model.automaton, dt=1e-3)
    T = [[0.03, 0.3, 0.003], [0.03, 0.3, 0.003]]
    out = {}
    for flag in (False, True):
        with compiled.use_kernels(flag):
            out[flag] = (bank.residuals(tr.t, tr.u, tr.y_measured),
                         bank.run(tr.t, tr.u, tr.y_measured, thresholds=T, method="paper"))
    (R0, d0), (R1, d1) = out[False], out[True]
    assert np.nanmax(np.abs(R1 - R0)) <= 1e-9 * np.nanmax(np.abs(R0))
    np.testing.assert_array_equal(d1.signatures, d0.signatures)
    np.testing.assert_array_equal(d1.alarms, d0.alarms)
    np.testing.assert_array_equal(d1.mode_votes, d0.mode_votes)
    assert d1.mode_estimate == d0.mode_estimate and d1.isolated == d0.isolated


def test_states_requested_use_the_reference_path():
    rng = np.random.default_rng(0)
    bank = random_bank(rng, 2, 3, 2, True, [3, 2])
    w = rng.normal(size=(50, 2))
    with compiled.use_kernels(True):
        r, x_last, xs = bank.run(np.zeros((2, 3)), w, return_states=True)
    assert xs.shape == (50, 2, 3)
    r_ref, _ = bank.run_direct(np.zeros((2, 3)), w)
    np.testing.assert_allclose(r, r_ref, rtol=1e-9, atol=1e-12)


def test_non_finite_inputs_spread_as_in_the_reference():
    # A block that does not read a column still gets NaN from it in the
    # reference (0 * NaN); the kernel keeps that on records with NaN or inf.
    rng = np.random.default_rng(3)
    unread = np.array([[False, True], [True, False]])
    bank = random_bank(rng, 2, 2, 2, True, [2, 2], unread)
    w = rng.normal(size=(30, 2))
    w[10, 1] = np.nan
    r_ref, x_ref = bank.run_direct(np.zeros((2, 2)), w)
    with compiled.use_kernels(True):
        r_k, x_k = bank.run(np.zeros((2, 2)), w)
    np.testing.assert_array_equal(np.isnan(r_k), np.isnan(r_ref))
    np.testing.assert_allclose(r_k[:10], r_ref[:10], rtol=1e-9, atol=1e-12)


def test_specialised_kernel_equals_the_generic_one(monkeypatch):
    from diagnosis import kernels

    rng = np.random.default_rng(5)
    unread = np.array([[False, True, False], [True, False, False]])
    bank = random_bank(rng, 2, 3, 3, True, [3, 2], unread)
    w = rng.normal(size=(200, 3))
    with compiled.use_kernels(True):
        r_g, x_g = bank.run(np.zeros((2, 3)), w)
        monkeypatch.setattr(kernels, "LOOP_SPECIALISE_FROM", 0)
        monkeypatch.setattr(kernels, "GENERATE_UP_TO", 0)  # the loop, not the generated code
        r_s, x_s = bank.run(np.zeros((2, 3)), w)
    np.testing.assert_array_equal(r_s, r_g)  # the same sums, term for term
    np.testing.assert_array_equal(x_s, x_g)


def test_generated_kernel_equals_the_reference(monkeypatch, tmp_path):
    # The straight-line kernel generated for a bank's structure (shifted
    # state z = x - Gb w), on the stacked record and on u, y read in place.
    from diagnosis import kernels

    monkeypatch.setenv("HYBOND_KERNEL_DIR", str(tmp_path))
    monkeypatch.setattr(kernels, "SPECIALISE_FROM", 0)
    rng = np.random.default_rng(7)
    unread = np.array([[False, True, False], [True, False, False]])
    bank = random_bank(rng, 2, 3, 3, True, [3, 2], unread)
    w = rng.normal(size=(300, 3))
    x0 = rng.normal(size=(2, 3))
    x0[1, 2] = 0.0
    r_ref, x_ref = bank.run_direct(x0, w)
    with compiled.use_kernels(True):
        r_k, x_k = bank.run(x0, w)
    r_s, x_s = kernels.run_split(bank, x0, w[:, :1], w[:, 1:])
    assert list(tmp_path.glob("_hybond_bank_*.py"))  # the generated source was used
    scale = np.abs(r_ref).max()
    for r, x in ((r_k, x_k), (r_s, x_s)):
        assert np.abs(r - r_ref).max() <= 1e-9 * scale
        np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-9 * np.abs(x_ref).max())


@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 3000), dt=st.sampled_from([1e-3, 1e-5, 0.1, 3.7e-4]),
       t0=st.sampled_from([0.0, 12.5, -3.0, 1e4]), jitter=st.booleans())
def test_uniform_step_equals_numpys_median(n, dt, t0, jitter):
    from diagnosis.kernels import uniform_step

    t = t0 + np.arange(n) * dt
    if jitter:  # more distinct steps than the table holds: numpy's route
        t = t + np.random.default_rng(n).uniform(0, 1e-3 * dt, n)
    dts = np.diff(t)
    assert uniform_step(t) == (float(np.median(dts)), float(dts.min()), float(dts.max()))


def test_prepare_compiled_equals_the_reference():
    """``ObserverBank.prepare`` stacking and checking in one compiled pass: the
    same ``w`` and ``missing`` (plain, constant input, missing samples), the same
    errors (a non-finite input first, then an infinite output), on two plants."""
    from _diag_plants import starter, tanks

    import diagnosis

    rng = np.random.default_rng(5)
    banks = [diagnosis.ObserverBank(tanks(), [-1.0, -2.0]),
             diagnosis.ObserverBank(starter(), [-300.0, -400.0])]
    for bank in banks:
        p, m, N = bank.n_inputs, bank.n_outputs, 40
        t = np.arange(N) * 1e-3
        u, y = rng.normal(size=(N, p)), rng.normal(size=(N, m))
        cases = {"plain": (u, y), "constant input": (u[0], y)}
        yn = y.copy()
        yn[[0, 7, 8], 0] = np.nan
        cases["missing"] = (u, yn)
        ui = u.copy()
        ui[3, 0] = np.inf
        yi = y.copy()
        yi[5, m - 1] = -np.inf
        cases["inf input"], cases["inf output"] = (ui, y), (u, yi)
        cases["both"] = (np.where(np.isinf(ui), np.nan, ui), yi)
        for name, (uu, yy) in cases.items():
            got = {}
            for flag in (False, True):
                with compiled.use_kernels(flag):
                    try:
                        got[flag] = bank.prepare(t, uu, yy)
                    except diagnosis.BankError as exc:
                        got[flag] = str(exc)
            ref, new = got[False], got[True]
            if isinstance(ref, str):
                assert new == ref, name
                continue
            assert not isinstance(new, str), name
            assert new[1] == ref[1]
            for a, b in zip(new[2:], ref[2:]):
                assert a.dtype == b.dtype and np.array_equal(a, b), name


@settings(max_examples=400, deadline=None)
@given(r=st.floats(allow_nan=True, allow_infinity=True),
       T=st.floats(allow_nan=True, allow_infinity=True), near=st.integers(-3, 3))
def test_fire_comparison_equals_the_normalised_residual_test(r, T, near):
    """The compiled rules test ``|r| > |T|`` where the reference tests
    ``|r / T| > 1`` (rewind_kernels._rules, the modes not active): the same
    bit for every pair of floats (a correctly rounded quotient of ``|r| > |T|``
    is at least ``1 + ulp(T) / T``, never rounded to 1), ``r`` also a few
    ulps from ``T``."""
    with np.errstate(all="ignore"):
        if near and np.isfinite(T):
            r = float(T)
            for _ in range(abs(near)):
                r = float(np.nextafter(r, np.inf if near > 0 else -np.inf))
        ref = bool(abs(np.float64(r) / np.float64(T)) > 1.0)
    assert (abs(r) > abs(T)) is ref
