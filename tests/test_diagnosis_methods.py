"""The registry of decision methods (diagnosis.methods)."""
import numpy as np
import pytest

from diagnosis import ObserverBank
from diagnosis.bank import BankError
from diagnosis.methods import (DecisionMethod, UnknownMethodError, default_method_name, get_method,
                               method_choices, method_names, register_method, unregister_method)
from diagnosis.paper_method import PaperStepper, run_paper


def _bank():
    # a small switched plant: two first-order modes, two outputs (one with feed-through)
    A1, A2 = np.array([[-2.0]]), np.array([[-5.0]])
    B = np.array([[1.0]])
    C = np.array([[1.0], [0.5]])
    D = np.array([[0.0], [0.2]])
    return ObserverBank({"a": (A1, B, C, D), "b": (A2, B, C, D)}, [-20.0])


def test_builtins_and_the_default_alias():
    assert method_names()[:2] == ["rewind", "paper"]
    assert default_method_name() == "rewind"
    assert get_method("default") is get_method("rewind") is get_method(None)
    assert {"rewind", "paper", "default"} <= set(method_choices())
    with pytest.raises(UnknownMethodError, match="method must be one of 'rewind', 'paper'"):
        get_method("magic")


def test_results_name_the_method_for_what_it_is_never_default():
    # issue 9, item 4: "default" is accepted (old scenario files) but every
    # user-visible output (result, summary, JSON, figures) says "rewind"
    bank = _bank()
    t = np.arange(100) * 1e-2
    u = np.ones((100, 1))
    y = np.column_stack([0.5 * (1 - np.exp(-2 * t)), 0.25 * (1 - np.exp(-2 * t)) + 0.2])
    for asked in (None, "default", "rewind"):
        res = bank.run(t, u, y, 0.05, method=asked, mode0="a")
        assert res.method == "rewind"
        assert "(rewind)" in res.summary() and "default" not in res.summary()
        assert res.to_dict()["method"] == "rewind"
        s = bank.stream(1e-2, 0.05, method=asked, mode0="a")
        for k in range(5):
            s.step(u[k], y[k])
        assert s.result().method == "rewind"
    from diagnosis.settings import Settings

    assert Settings().method == "rewind"


def test_a_registered_method_runs_offline_and_streaming():
    calls = []

    def run(bank, t, dt, w, missing, T, **kw):
        calls.append(kw["label"])
        return run_paper(bank, t, dt, w, missing, T, **kw)

    register_method(DecisionMethod("copy-of-paper", "the paper's rules again", run, PaperStepper,
                                   aliases=("cp",)))
    try:
        with pytest.raises(ValueError, match="already registered"):
            register_method(DecisionMethod("cp", "clash", run, PaperStepper))
        with pytest.raises(ValueError, match="reserved"):
            register_method(DecisionMethod("default", "clash", run, PaperStepper))
        bank = _bank()
        t = np.arange(200) * 1e-2
        u = np.ones((200, 1))
        y = np.column_stack([0.5 * (1 - np.exp(-2 * t)), 0.25 * (1 - np.exp(-2 * t)) + 0.2])
        res = bank.run(t, u, y, 0.05, method="cp")
        ref = bank.run(t, u, y, 0.05, method="paper")
        # an alias runs the method, and the result names it canonically
        assert calls == ["copy-of-paper"] and res.method == "copy-of-paper"
        np.testing.assert_array_equal(res.alarms, ref.alarms)
        s = bank.stream(1e-2, 0.05, method="copy-of-paper")
        for k in range(200):
            s.step(u[k], y[k])
        np.testing.assert_array_equal(s.result().alarms, ref.alarms)
        assert "copy-of-paper" in method_names()
    finally:
        unregister_method("copy-of-paper")
    assert "cp" not in method_choices()
    with pytest.raises(BankError, match="method must be one of"):
        _bank().stream(1e-2, 0.05, method="cp")
