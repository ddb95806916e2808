"""Small switched plants for the observer-bank tests, as (A, B, C, D) per mode, and an exact simulator."""
import numpy as np

from diagnosis.discretize import discretize

from _diag_paper import MODELS as PAPER


def tanks():
    """Two tanks joined by a valve (decoupling): levels h1, h2, inflow q into tank 1.

    Outputs: h1, h2 and the valve flow k (h1 - h2). Closed valve: tank 1 is a
    pure integrator no other output sees, and the valve flow is 0 (no state
    and no input reaches it: cannot be monitored there).
    """
    a1, a2, k, k2 = 1.0, 0.5, 0.3, 0.2
    Ao = np.array([[-k / a1, k / a1], [k / a2, -(k + k2) / a2]])
    Ac = np.array([[0.0, 0.0], [0.0, -k2 / a2]])
    B = np.array([[1 / a1], [0.0]])
    Co = np.array([[1.0, 0.0], [0.0, 1.0], [k, -k]])
    Cc = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    return {"open": (Ao, B, Co, None), "closed": (Ac, B, Cc, None)}


def starter():
    """DC motor with a three-stage starting resistor: 3 modes, 2 states, 2 inputs, 4 outputs.

    States i (A), omega (rad/s); inputs supply V and load torque Tl; outputs
    i, omega, the motor terminal voltage ``V - Rs_i i`` (D != 0, C depends on
    the mode) and the net shaft torque ``k i - b omega - Tl`` (D != 0).
    """
    R, L, k, J, b = 1.0, 0.05, 0.1, 0.01, 0.002
    out = {}
    for name, Rs in (("start", 4.0), ("middle", 2.0), ("run", 0.0)):
        A = np.array([[-(R + Rs) / L, -k / L], [k / J, -b / J]])
        B = np.array([[1 / L, 0.0], [0.0, -1 / J]])
        C = np.array([[1.0, 0.0], [0.0, 1.0], [-Rs, 0.0], [k, -b]])
        D = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
        out[name] = (A, B, C, D)
    return out


def redundant():
    """A position read by three redundant sensors (x' = v, v' = -v + u): DOS absorbs a
    sustained bias in the integrator, GOS sees the disagreement (a vote)."""
    A = np.array([[0.0, 1.0], [0.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    return {"m": (A, B, C, None)}


PLANTS = {"paper": (PAPER, 1e-3), "tanks": (tanks(), 1e-2), "starter": (starter(), 1e-4),
          "redundant": (redundant(), 1e-2)}


def simulate(models, modes, t, u, x0):
    """Exact sampled response of a switched linear plant to a piecewise-linear input.

    ``modes`` is the mode name at each sample (switches between samples keep
    the state); returns ``y`` (N, m) and ``x`` (N, n).
    """
    N = t.size
    dt = t[1] - t[0]
    cache = {}
    x = np.array(x0, float)
    X = np.empty((N, x.size))
    Y = None
    for k in range(N):
        A, B, C, D = models[modes[k]]
        if k:
            key = modes[k]
            if key not in cache:
                cache[key] = discretize(A, B, dt, "foh")
            Phi, Ga, Gb = cache[key]
            x = Phi @ x + Ga @ u[k - 1] + Gb @ u[k]
        X[k] = x
        Dm = np.zeros((C.shape[0], B.shape[1])) if D is None else D
        yk = C @ x + Dm @ u[k]
        if Y is None:
            Y = np.empty((N, yk.size))
        Y[k] = yk
    return Y, X


def smooth_input(N, p, dt, seed=0, scale=1.0):
    """A random piecewise-linear input with a few slow components (rad/s scale ~1/(50 dt))."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * dt
    u = np.zeros((N, p))
    for c in range(p):
        for f in rng.uniform(0.5, 3.0, size=3) / (N * dt):
            u[:, c] += scale * rng.normal() * np.sin(2 * np.pi * f * t + rng.uniform(0, 6))
        u[:, c] += scale * rng.normal()
    return t, u


def plant_matrices(models, mode):
    """``(A, B, C, D)`` of ``mode`` as float arrays, D zeros when the model has none."""
    A, B, C, D = (None if x is None else np.asarray(x, float) for x in models[mode])
    return A, B, C, np.zeros((C.shape[0], B.shape[1])) if D is None else D


def step_inputs(N, p, seed, every=40):
    """Random input steps held for ``every`` samples (ZOH-exact for discrete observers)."""
    rng = np.random.default_rng(seed)
    return np.repeat(rng.normal(scale=3.0, size=(N // every + 1, p)), every, axis=0)[:N]
