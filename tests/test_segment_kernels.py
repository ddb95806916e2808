"""diagnosis.segment_kernels against the plain recursion in numpy (the reference).

The record fit (diagnosis.robust_size) simulates one mode's segment from a state
until a guard's margin holds; the kernel must give the recursion's states and
outputs to rounding, stop at the same sample on the same guard, on random stable
systems of several sizes and on the bundled plants' modes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

import bondgraph as bg  # noqa: E402
from diagnosis.robust_filters import zoh  # noqa: E402
from diagnosis.segment_kernels import segment, segment_until  # noqa: E402

MODELS = Path(__file__).resolve().parents[1] / "models"


def _reference(Ad, Bd, C, D, x0, u):
    L, n = u.shape[0], Ad.shape[0]
    X = np.empty((L + 1, n))
    X[0] = x0
    for k in range(L):
        X[k + 1] = Ad @ X[k] + Bd @ u[k]
    return X, X[:-1] @ C.T + u @ D.T


def _close(a, b, rtol=1e-9):
    scale = max(float(np.abs(b).max(initial=0.0)), 1e-300)
    assert np.abs(a - b).max(initial=0.0) <= rtol * scale


def _random_system(rng, n, q, m):
    A = rng.normal(size=(n, n))
    A -= (np.abs(np.linalg.eigvals(A)).max() + 0.5) * np.eye(n)   # stable
    Ad, Bd = zoh(A, rng.normal(size=(n, q)), 0.05)
    return Ad, Bd, rng.normal(size=(m, n)), rng.normal(size=(m, q))


@pytest.mark.parametrize("n, q, m", [(1, 1, 1), (2, 1, 2), (3, 2, 3), (4, 0, 2), (5, 2, 1)])
def test_random_systems_equal_the_recursion(n, q, m):
    rng = np.random.default_rng(n * 10 + q)
    Ad, Bd, C, D = _random_system(rng, n, q, m)
    u = rng.normal(size=(400, q))
    x0 = rng.normal(size=n)
    X, Y = segment(Ad, Bd, C, D, x0, u)
    Xr, Yr = _reference(Ad, Bd, C, D, x0, u)
    _close(X, Xr)
    _close(Y, Yr)
    # the first sample k >= 1 where a margin Ga . y + gb >= 0: the first guard in order
    Ga = rng.normal(size=(2, m))
    gb = -np.abs(Ga @ Yr[0]) - 0.5 * np.abs(Ga).sum(axis=1)
    G = Yr @ Ga.T + gb
    hits = [(int(np.flatnonzero(G[1:, g] >= 0)[0]) + 1, g) if (G[1:, g] >= 0).any() else (400, -1)
            for g in range(2)]
    Xs, Ys, j, g, g0, g1 = segment_until(*(np.ascontiguousarray(M) for M in (Ad, Bd, C, D)),
                                         x0, np.ascontiguousarray(u), Ga, gb)
    jr, gr = min(hits)
    assert (j, g) == (jr, gr if jr < 400 else -1)
    _close(Xs[:j + 1], Xr[:j + 1])
    _close(Ys[:j], Yr[:j])
    if g >= 0:       # the margins at j - 1 and j
        assert g1 >= 0.0
        assert (g0, g1) == pytest.approx((G[j - 1, g], G[j, g]), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("file", ["buck_converter.yaml", "two_tanks_valve.yaml",
                                  "dc_motor_pump_tank.yaml", "dc_motor_starter.yaml"])
def test_bundled_modes_equal_the_recursion(file):
    model = bg.load(MODELS / file)
    rng = np.random.default_rng(5)
    for mode in model.modes:
        A, B, C, D = (np.atleast_2d(M) for M in bg.derive_state_space(model, mode).to_numpy())
        Ad, Bd = zoh(A, B, 1e-3 if "buck" not in file else 1e-6)
        u = np.abs(rng.normal(size=(300, B.shape[1]))) + 1.0
        x0 = rng.normal(size=A.shape[0])
        X, Y = segment(Ad, Bd, C, D, x0, u)
        Xr, Yr = _reference(Ad, Bd, C, D, x0, u)
        _close(X, Xr)
        _close(Y, Yr)


@pytest.mark.parametrize("n, q", [(1, 1), (2, 1), (3, 2), (4, 0)])
def test_advance_equals_the_exact_zoh(n, q):
    from diagnosis.segment_kernels import advance

    rng = np.random.default_rng(n + 7 * q)
    A = rng.normal(size=(n, n))
    A -= (np.abs(np.linalg.eigvals(A)).max() + 0.5) * np.eye(n)
    if n == 4:
        A[0, :] = 0.0          # an integrator: an eigenvalue 0 (the series of (e^s - 1)/s)
    B = rng.normal(size=(n, q))
    lc, Vc = np.linalg.eig(A)
    Vci = np.linalg.inv(Vc)
    x, ue = rng.normal(size=n), rng.normal(size=q)
    for tau in (1e-9, 1e-4, 3e-3, 0.02, 0.3):
        Ad, Bd = zoh(A, B, tau)
        got = advance(lc.astype(complex), Vc.astype(complex), Vci.astype(complex), B, x, ue, tau)
        _close(got, Ad @ x + Bd @ ue)
