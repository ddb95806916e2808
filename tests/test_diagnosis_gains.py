"""Observer gains: the paper's Eq. (24), pole placement, observability."""
import warnings

import numpy as np
import pytest

import diagnosis
from diagnosis import ObserverBank, UnobservableError, observer_gain
from diagnosis.observers import PolePlacementError, is_observable

from _diag_paper import A1, A2, B, MODELS, POLES

# The lead's control.place values (mode 1 = closed, mode 2 = open).
LEAD = {
    ("closed", 0): [131.23, -370162.5, 25947.8],
    ("closed", 1): [-0.02956, 131.23, -13.002],
    ("closed", 2): [-168.27, 251362.5, 131.23],
    ("open", 0): [130.23, -364581.3, 24848.9],
    ("open", 1): [-0.02947, 130.23, -12.626],
    ("open", 2): [-168.27, 251362.5, 130.23],
}
# As printed in Eq. (24): (scale, digits as text).
PRINTED = {
    ("closed", 0): (1e2, ["1.3", "-3701", "259.3"]),
    ("closed", 1): (1.0, ["-0.03", "131.2", "-12.9"]),
    ("closed", 2): (1e2, ["-1.6", "2512.3", "1.31"]),
    ("open", 0): (1e2, ["1.3", "-3645.2", "248.3"]),
    ("open", 1): (1.0, ["-0.03", "130.2", "-12.6"]),
    ("open", 2): (1e2, ["-1.6", "2512.3", "1.3"]),
}


@pytest.fixture(scope="module")
def bank():
    return ObserverBank(MODELS, POLES)


@pytest.mark.parametrize("key", sorted(LEAD))
def test_gains_match_reference_values(bank, key):
    np.testing.assert_allclose(bank.gain(*key), LEAD[key], rtol=2e-4, atol=1e-5)


def _printed_ok(value: float, scale: float, text: str) -> bool:
    """Equal to the printed digits: rounded or truncated, or within 0.1 %."""
    printed = float(text)
    v = value / scale
    decimals = len(text.split(".")[1]) if "." in text else 0
    unit = 10.0 ** -decimals
    return abs(v - printed) <= unit or abs(v - printed) <= 1e-3 * abs(printed)


# The one printed entry that is neither rounding nor truncation of hybond's
# (and python-control's) value: L12[2] = -13.002, printed -12.9 (0.8 %).
DISCREPANT = {(("closed", 1), 2): 0.01}


@pytest.mark.parametrize("key", sorted(PRINTED))
def test_gains_match_the_paper_to_its_printed_precision(bank, key):
    scale, texts = PRINTED[key]
    L = bank.gain(*key)
    for c, (v, txt) in enumerate(zip(L, texts)):
        if (key, c) in DISCREPANT:
            assert not _printed_ok(v, scale, txt)
            assert abs(v / scale - float(txt)) <= DISCREPANT[key, c] * abs(float(txt))
        else:
            assert _printed_ok(v, scale, txt), (key, v / scale, txt)


def test_known_discrepancies_are_truncation():
    # -1.68 printed -1.6: truncation, not rounding; 259.48 printed 259.3: 0.07 %.
    L13 = ObserverBank(MODELS, POLES).gain("closed", 2)
    assert L13[0] / 100 == pytest.approx(-1.6827, abs=1e-3)
    L11 = ObserverBank(MODELS, POLES).gain("closed", 0)
    assert abs(L11[2] / 100 - 259.3) / 259.3 < 1e-3


@pytest.mark.parametrize("A", [A1, A2])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_placed_poles(A, j):
    L = observer_gain(A, np.eye(3)[j], POLES)
    got = np.linalg.eigvals(A - np.outer(L, np.eye(3)[j]))
    for p in POLES:
        assert np.min(np.abs(got - p)) < 1e-5


def test_gain_by_output_name_and_errors(bank):
    np.testing.assert_array_equal(bank.gain("open", "y2"), bank.gain("open", 1))
    with pytest.raises(diagnosis.BankError, match="unknown output"):
        bank.gain("open", 3)
    with pytest.raises(diagnosis.BankError, match="unknown mode"):
        bank.gain("ajar", 0)


@pytest.mark.parametrize("poles", [[-70, -70, -70], [-5, -5, -80], [-30 + 2j, -30 - 2j, -30]])
def test_repeated_and_close_poles(poles):
    for j in range(3):
        L = observer_gain(A1, np.eye(3)[j], poles)
        # characteristic polynomial: exact test, insensitive to the
        # ill-conditioning of a multiple root
        got = np.poly(A1 - np.outer(L, np.eye(3)[j]))
        np.testing.assert_allclose(got, np.poly(poles).real, rtol=1e-7)


def test_repeated_poles_bank_runs_and_agrees_with_direct_loop():
    bank = ObserverBank(MODELS, [-70, -70, -70])
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 1e-3
    y = np.cumsum(rng.normal(size=(2000, 3)), axis=0) * 1e-3
    blocks = bank.blocks(1e-3)
    assert blocks._lifted, "a triple pole must take the exact lifted path"
    w = np.hstack([np.full((2000, 1), 48.0), y])
    r1, x1 = blocks.run(bank.initial_states(), w)
    r2, x2 = blocks.run_direct(bank.initial_states(), w)
    np.testing.assert_allclose(r1, r2, rtol=1e-9, atol=1e-9 * np.abs(r2).max())
    np.testing.assert_allclose(x1, x2, rtol=1e-9, atol=1e-9 * np.abs(x2).max())
    assert bank.residuals(t, [48.0], y).shape == (2000, 2, 3)


def test_unobservable_pair_gets_a_reduced_observer():
    # the level alone cannot see the current when the tank is decoupled:
    # its observer runs on the part of the state the level sees (order 1)
    A = A1.copy()
    A[2, 1] = 0.0
    models = {"closed": (A, B, np.eye(3), None), "open": (A2, B, np.eye(3), None)}
    for kw in ({}, {"unobservable": "drop"}, {"unobservable": "error"}):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            bank = ObserverBank(models, POLES, **kw)
        assert bank.monitored.all()
        assert bank.order.tolist() == [[3, 3, 1], [3, 3, 3]]
    assert not is_observable(A, np.eye(3)[[2]])
    # the fastest of the given poles for an order-1 observer
    F, _ = bank.observer_matrices("closed", 2)
    np.testing.assert_allclose(np.linalg.eigvals(F), [-70.0])
    t = np.arange(500) * 1e-3
    res = bank.run(t, [48.0], np.zeros((500, 3)), [[0.03, 0.1, 0.03]] * 2, method="paper")
    assert np.all(np.isfinite(res.residuals))
    assert "cannot be monitored" not in res.summary()
    # the observer function itself still refuses an unobservable pair
    with pytest.raises(UnobservableError, match="'y3'"):
        observer_gain(A, np.eye(3)[2], POLES, output="y3")


def test_unreached_output_residual_is_the_measurement():
    # an output no state and no input reaches in a mode: the model says it is
    # 0 there, its residual is the measurement itself (order 0)
    C = np.eye(3)
    C[2] = 0.0
    models = {"closed": (A1, B, C, None), "open": (A2, B, np.eye(3), None)}
    bank = ObserverBank(models, POLES)
    assert bank.monitored.all() and not bank.reached[0, 2] and bank.reached.sum() == 5
    assert bank.order[0, 2] == 0 and bank.algorithm[0, 2] == "none"
    t = np.arange(500) * 1e-3
    y = np.random.default_rng(0).normal(size=(500, 3))
    res = bank.run(t, [48.0], y, [[0.03, 0.1, 0.03]] * 2, method="paper")
    np.testing.assert_array_equal(res.residuals[:, 0, 2], y[:, 2])


def test_bad_poles():
    with pytest.raises(PolePlacementError, match="2 poles given for 3 states"):
        observer_gain(A1, np.eye(3)[0], [-1, -2])
    with pytest.raises(PolePlacementError, match="conjugation"):
        observer_gain(A1, np.eye(3)[0], [-1 + 1j, -2, -3])


def test_poles_per_observer():
    poles = {(m, j): [-20 - 10 * j, -21 - 10 * j, -22 - 10 * j] for m in MODELS for j in range(3)}
    bank = ObserverBank(MODELS, poles)
    F, _ = bank.observer_matrices("open", 2)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(F).real), [-42, -41, -40], atol=1e-6)
    with pytest.raises(diagnosis.BankError, match="no poles given"):
        ObserverBank(MODELS, {("open", 0): [-1, -2, -3]})


def test_inconsistent_models_refused():
    with pytest.raises(diagnosis.BankError, match="must share them"):
        ObserverBank({"a": (A1, B, np.eye(3), None), "b": (A1[:2, :2], B[:2], np.eye(2), None)},
                     [-1, -2, -3])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(diagnosis.BankError, match="StateSpaceModel"):
            ObserverBank({"a": "not a model"}, POLES)
