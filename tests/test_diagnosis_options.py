"""Time constants of the rewind method derived from the system; options from scenario and CLI."""
import json
import os

import numpy as np
import pytest

from bondgraph.cli import main
from bondgraph.errors import ModelError
from diagnosis import ObserverBank
from diagnosis.options import MAX_WINDOW, OptionError, Options, parse_option
from diagnosis.rewind import RewindCore
from diagnosis.settings import settings_from_mapping

ROOT = os.path.join(os.path.dirname(__file__), "..")
MODEL = os.path.join(ROOT, "models", "dc_motor_pump_tank.yaml")


def test_paper_time_scale_gives_the_former_values():
    # poles -70 +- 1j, -70: tau = 1/70 s, dt = 1 ms
    o = Options().derive(1 / 70, 1e-3)
    assert o.lookback == pytest.approx(0.05) and o.dwell == pytest.approx(0.025)
    assert o.periodic == pytest.approx(0.1) and o.missed_after == pytest.approx(0.1)
    assert o.learn_margin == pytest.approx(0.1) and o.persistence == 3
    assert "3.5 tau" in o.derivation["lookback"]


@pytest.mark.parametrize("tau, dt", [(1 / 70, 1e-3), (2e-6, 5e-7), (2.2, 0.1), (1e-2, 1e-5)])
def test_derived_options_scale_with_the_observers(tau, dt):
    o = Options().derive(tau, dt)
    # the same multiples of tau at every time scale, within the window limits
    assert 4 * dt - 1e-15 <= o.lookback <= MAX_WINDOW * dt + 1e-15
    if 4 * dt <= 3.5 * tau <= MAX_WINDOW * dt:
        assert o.lookback == pytest.approx(3.5 * tau)
    else:
        assert "samples" in o.derivation["lookback"]
    assert o.periodic == pytest.approx(7 * tau) and o.missed_after == pytest.approx(7 * tau)
    assert o.persistence == max(3, int(np.ceil(0.2 * tau / dt - 1e-9)))
    # given values are kept and said to be given
    g = Options(lookback=3 * dt, persistence=5).derive(tau, dt)
    assert g.lookback == 3 * dt and g.persistence == 5 and g.derivation["lookback"] == "given"


@pytest.mark.parametrize("poles, dt", [([-70.0, -71.0, -72.0], 1e-3), ([-5e5, -5.1e5, -5.2e5], 5e-7)])
def test_core_windows_follow_the_bank(poles, dt):
    from _diag_paper import A1, A2, B, C, D

    bank = ObserverBank({"closed": (A1, B, C, D), "open": (A2, B, C, D)}, poles)
    core = RewindCore(bank, dt, np.ones((2, 3)), Options(), "closed")
    tau = bank.time_constant
    assert tau == pytest.approx(1 / min(abs(p) for p in poles), rel=1e-4)   # placed poles
    assert core.H == max(4, min(MAX_WINDOW, round(3.5 * tau / dt)))
    assert core.dwell == core.H // 2
    assert core.W == round(7 * tau / dt) and core.P == round(7 * tau / dt)


def test_option_errors():
    with pytest.raises(OptionError, match="persistence must be a whole number"):
        Options(persistence=2.5)
    with pytest.raises(OptionError, match="lookback must be > 0"):
        Options(lookback=0)
    with pytest.raises(OptionError, match="did you mean 'lookback'"):
        parse_option("lookbak=1")
    assert parse_option("persistence=4") == ("persistence", 4)
    with pytest.raises(OptionError, match="not a number"):
        parse_option("lookback=__import__('os')")


def test_scenario_diagnosis_keys_are_checked_with_their_location(tmp_path):
    from bondgraph.scenario import loads_scenario

    text = f"""format: hybond-scenario/1
model: {MODEL}
t_end: 1.0
dt: 1.0e-3
diagnosis:
  options: {{lookback: 0.02, persistance: 3}}
"""
    sc = loads_scenario(text, file="s.yaml")
    with pytest.raises(ModelError) as e:
        settings_from_mapping(sc.diagnosis, sc.diagnosis_location)
    p = e.value.problems[0]
    assert "unknown option 'persistance'" in p.message and p.location.line == 6
    sc = loads_scenario(text.replace("persistance: 3", "periodic: 0") +
                        "  scheme: gos\n  unobservable: drop\n", file="s.yaml")
    st = settings_from_mapping(sc.diagnosis, sc.diagnosis_location)
    assert st.options == {"lookback": 0.02, "periodic": 0} and st.scheme == "gos"
    with pytest.raises(ModelError, match="scheme must be one of"):
        settings_from_mapping(loads_scenario(text.split("diagnosis:")[0] + "diagnosis: {scheme: x}\n",
                                             file="s.yaml").diagnosis, None)


def test_cli_options_negative_poles_and_json(tmp_path, capsys):
    scen = tmp_path / "s.yaml"
    scen.write_text(f"""format: hybond-scenario/1
model: {MODEL}
t_end: 2.0
dt: 1.0e-3
diagnosis:
  thresholds: {{i: 0.03, omega: 0.1, l: 0.03}}
  options: {{periodic: 0.05}}
""")
    # --poles -70,-71,-72 is a value, not a flag
    code = main(["diagnose", str(scen), "--poles", "-70,-71,-72", "--option", "lookback=0.03",
                 "--json", "-q"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["poles"] == ["(-70+0j)", "(-71+0j)", "(-72+0j)"]
    assert d["options"]["lookback"] == 0.03 and d["derivation"]["lookback"] == "given"
    assert d["options"]["periodic"] == 0.05                       # from the scenario
    assert d["options"]["missed_after"] == pytest.approx(7 / 70)  # derived
    assert d["method_name"] == "rewind" and d["mode_accuracy_physical"] >= 0.99
    assert main(["diagnose", str(scen), "--option", "lookbak=1"]) == 2
    assert "did you mean 'lookback'" in capsys.readouterr().err
