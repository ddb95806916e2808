"""DXC'09 metrics on hand-made results with known answers (diagnosis.campaign.metrics)."""
import math

import numpy as np
import pandas as pd
import pytest

from diagnosis.campaign.metrics import (NONE, Truth, Verdict, confusion, detection_curve, roc,
                                        score_run, smallest_detectable, summarize)

DT = 0.01
T = np.arange(1000) * DT            # 10 s
MODES = ["a"] * 300 + ["b"] * 400 + ["a"] * 300   # switches at 3 s and 7 s


def alarms_from(k: int | None, m: int = 2, col: int = 0) -> np.ndarray:
    A = np.zeros((len(T), m), dtype=bool)
    if k is not None:
        A[k:, col] = True
    return A


def test_detection_one_sample_late():
    # a fault at t_f = 4.0 s (on the grid, sample 400), detected at sample 401
    truth = Truth(T, MODES, "sensor:y0", 4.0)
    s = score_run(truth, Verdict(alarms_from(401), [(T[401], "sensor:y0")], MODES))
    assert s["detected"] and not s["missed"] and not s["alarm_before_onset"]
    assert s["detection_delay"] == pytest.approx(DT)
    assert s["isolation_delay"] == pytest.approx(DT)
    assert s["isolated_first"] and s["isolated_exact"] and s["classification_errors"] == 0
    assert s["flips"] == 1


def test_detection_on_the_first_faulty_sample_off_grid_onset():
    # onset between samples 400 and 401: the first faulty sample is 401
    truth = Truth(T, MODES, "sensor:y0", 4.004)
    s = score_run(truth, Verdict(alarms_from(401), [(T[401], "sensor:y0")], MODES))
    assert s["detected"] and s["detection_delay"] == pytest.approx(0.006)


def test_alarm_before_onset_is_a_false_positive_not_a_detection():
    truth = Truth(T, MODES, "sensor:y0", 4.0)
    s = score_run(truth, Verdict(alarms_from(399), [(T[399], "sensor:y0")], MODES))
    assert s["alarm_before_onset"] and not s["detected"] and not s["missed"]
    assert math.isnan(s["detection_delay"])
    # named before the onset: no isolation delay, not "first named" correct
    assert math.isnan(s["isolation_delay"]) and not s["isolated_first"]
    assert s["isolated_exact"]          # the final set is still exactly the truth


def test_missed_detection():
    truth = Truth(T, MODES, "sensor:y1", 4.0)
    s = score_run(truth, Verdict(alarms_from(None), [], MODES))
    assert s["missed"] and not s["detected"] and s["first_named"] == NONE
    assert s["classification_errors"] == 1 and not s["isolated_exact"]
    assert s["flips"] == 0


def test_wrong_isolation_then_right():
    truth = Truth(T, MODES, "sensor:y1", 4.0)
    A = alarms_from(410, col=0) | alarms_from(450, col=1)
    s = score_run(truth, Verdict(A, [(T[410], "sensor:y0"), (T[450], "sensor:y1")], MODES))
    assert s["detected"] and s["detection_delay"] == pytest.approx(0.1)
    assert s["isolation_delay"] == pytest.approx(0.5)
    assert not s["isolated_first"] and not s["isolated_exact"]
    assert s["classification_errors"] == 1    # y0 extra
    assert s["first_named"] == "sensor:y0" and s["named"] == ["sensor:y0", "sensor:y1"]
    assert s["flips"] == 2


def test_fault_free_false_positive_and_its_time():
    truth = Truth(T, MODES)
    A = np.zeros((len(T), 2), dtype=bool)
    A[100:150, 1] = True                 # 50 samples raised, then cleared
    s = score_run(truth, Verdict(A, [(T[100], "sensor:y1")], MODES))
    assert s["false_positive"] and not s["faulty"]
    assert s["fp_time"] == pytest.approx(0.5)
    assert s["flips"] == 2               # raised, cleared
    assert s["classification_errors"] == 1
    clean = score_run(truth, Verdict(np.zeros((len(T), 2), bool), [], MODES))
    assert not clean["false_positive"] and clean["fp_time"] == 0.0
    assert clean["classification_errors"] == 0 and clean["isolated_exact"] is False


def test_discrete_event_without_alarm_is_an_indication():
    truth = Truth(T, MODES, "switch:v", 2.0)
    s = score_run(truth, Verdict(alarms_from(None), [(2.5, "switch:v")], MODES))
    assert s["detected"] and s["detection_delay"] == pytest.approx(0.5)
    assert s["isolated_first"] and s["isolation_delay"] == pytest.approx(0.5)


@pytest.mark.parametrize("k", [0, 1, 5, 40])
def test_mode_estimate_wrong_for_k_samples_after_each_switch(k):
    est = list(MODES)
    for s in (300, 700):
        est[s:s + k] = [MODES[s - 1]] * k
    out = score_run(Truth(T, MODES), Verdict(alarms_from(None), [], est))
    assert out["mode_accuracy"] == pytest.approx(1 - 2 * k / len(T))
    assert out["true_switches"] == 2 and out["reid_missed"] == 0
    assert out["reid_times"] == pytest.approx([k * DT, k * DT])
    assert out["mode_changes"] == 2


def test_mode_never_reidentified_and_undecided_counts_wrong():
    est = ["a"] * 1000                   # never follows the switch to b, then right again
    out = score_run(Truth(T, MODES), Verdict(alarms_from(None), [], est))
    assert out["reid_missed"] == 1 and out["reid_times"] == [0.0]
    assert out["mode_accuracy"] == pytest.approx(0.6)
    est = [None] * 10 + MODES[10:]
    out = score_run(Truth(T, MODES), Verdict(alarms_from(None), [], est))
    assert out["mode_accuracy"] == pytest.approx(0.99)
    assert out["mode_changes"] == 3      # None -> a, a -> b, b -> a


def test_mode_accuracy_before_the_fault():
    est = list(MODES)
    est[500:] = [None] * 500             # undecided after a fault at 5 s
    out = score_run(Truth(T, MODES, "sensor:y0", 5.0), Verdict(alarms_from(500), [], est))
    assert out["mode_accuracy_prefault"] == 1.0 and out["mode_accuracy"] == pytest.approx(0.5)


def _frame():
    """Six runs of diagnoser d: 2 fault-free (one false alarm), 4 faulty."""
    rows = []
    truths = [(None, None), (None, None), ("sensor:y0", 4.0), ("sensor:y0", 4.0),
              ("sensor:y1", 4.0), ("sensor:y1", 4.0)]
    verdicts = [(None, []), (100, [(1.0, "sensor:y1")]),
                (410, [(4.1, "sensor:y0")]),           # detected 0.1, right
                (None, []),                            # missed
                (390, [(3.9, "sensor:y1")]),           # alarm before onset
                (430, [(4.3, "sensor:y0")])]           # detected 0.3, wrong
    for run, ((lab, on), (k, named)) in enumerate(zip(truths, verdicts)):
        s = score_run(Truth(T, MODES, lab, on), Verdict(alarms_from(k), named, MODES))
        rows.append(s | {"run": run, "diagnoser": "d", "label": lab, "onset": on,
                         "fault_class": lab or NONE, "magnitude": None if lab is None else run * 1.0})
    return pd.DataFrame(rows)


def test_summary_rates_and_delays():
    df = _frame()
    s = summarize(df).loc["d"]
    assert s["runs"] == 6 and s["fault_free"] == 2 and s["faulty"] == 4
    assert s["false_alarm_rate"] == 0.5
    assert s["fp_time_mean"] == pytest.approx((0 + 9.0) / 2)
    assert s["missed_rate"] == 0.25 and s["alarm_before_onset_rate"] == 0.25
    assert s["detection_rate"] == 0.5
    assert s["detection_delay_median"] == pytest.approx(0.2)
    assert s["detection_delay_p95"] == pytest.approx(0.1 + 0.95 * 0.2)
    # exact: runs 2 and 4 (run 4 named the truth, if too early)
    assert s["isolation_first"] == 0.25 and s["isolation_exact"] == 0.5
    by = summarize(df, by="fault_class")
    assert by.loc[("d", "sensor:y0"), "detection_rate"] == 0.5
    assert math.isnan(by.loc[("d", NONE), "detection_rate"])


def test_confusion_matrix():
    tab = confusion(_frame(), "d")
    assert tab.loc[NONE, NONE] == 1 and tab.loc[NONE, "sensor:y1"] == 1
    assert tab.loc["sensor:y0", "sensor:y0"] == 1 and tab.loc["sensor:y0", NONE] == 1
    assert tab.loc["sensor:y1", "sensor:y0"] == 1 and tab.loc["sensor:y1", "sensor:y1"] == 1
    assert int(tab.to_numpy().sum()) == 6
    assert list(tab.index)[0] == NONE and list(tab.columns)[0] == NONE


def test_detection_curve_and_smallest_detectable():
    rows = []
    for mag, det in [(0.1, False), (0.2, False), (0.5, True), (0.6, False), (0.9, True), (1.0, True)]:
        rows.append({"diagnoser": "d", "fault_class": "bias", "faulty": True, "magnitude": mag,
                     "detected": det})
    curve = detection_curve(pd.DataFrame(rows), bins=3)   # edges 0.1, 0.4, 0.7, 1.0
    assert curve["runs"].tolist() == [2, 2, 2]
    assert curve["probability"].tolist() == [0.0, 0.5, 1.0]
    small = smallest_detectable(curve, target=0.9)
    assert small["smallest_detectable"].iloc[0] == pytest.approx(0.7)
    assert math.isnan(smallest_detectable(curve, target=1.01)["smallest_detectable"].iloc[0])


def test_roc_points():
    runs = pd.DataFrame({"run": [0, 1, 2, 3], "onset": [np.nan, np.nan, 4.0, 4.0]})
    ind = pd.DataFrame({"run": [0, 1, 2, 3] * 2, "diagnoser": "d",
                        "scale": [1.0] * 4 + [2.0] * 4,
                        "indication": [1.0, np.nan, 4.1, 3.0, np.nan, np.nan, 4.5, np.nan]})
    r = roc(ind, runs).set_index("scale")
    assert r.loc[1.0, "false_alarm_rate"] == 0.5 and r.loc[1.0, "detection_rate"] == 0.5
    assert r.loc[2.0, "false_alarm_rate"] == 0.0 and r.loc[2.0, "detection_rate"] == 0.5


def test_verdict_of_a_method_with_candidates_names_the_final_best_from_when_it_led():
    from types import SimpleNamespace

    from diagnosis.campaign.execute import diagnosed

    res = SimpleNamespace(alarms=alarms_from(400), isolated=[(4.0, "y0")], discrete_faults=[],
                          mode_estimate=MODES,
                          candidates=[(4.0, ["sensor:y0", "actuator:u"]), (4.5, ["actuator:u"]),
                                      (5.0, ["actuator:u", "component:R"])])
    res.diagnosed = res.candidates[-1][1][0]
    v = diagnosed(res, "switch:valve")
    assert v.named == [(4.5, "actuator:u")]          # led from 4.5 s on; sensor:y0 not named
    s = score_run(Truth(T, MODES, "actuator:u", 3.95), v)
    assert s["isolated_first"] and s["isolation_delay"] == pytest.approx(0.55)
    res.candidates, res.diagnosed = [], None           # a sensor-only method: isolated outputs
    assert diagnosed(res, "switch:valve").named == [(4.0, "sensor:y0")]


def test_right_group_and_isolable_from_hand_made_signature_groups():
    from diagnosis.campaign.execute import _group_scores
    from diagnosis.campaign.isolability import Isolability

    iso = Isolability(signature_names={"component:R": ["component:Rh"], "component:rho":
                                       ["component:pump", "component:Rh"],
                                       "sensor:l": ["sensor:l"]},
                      groups={"component:Rh": ["component:Rh", "switch:valve"],
                              "switch:valve": ["component:Rh", "switch:valve"]},
                      isolable_faults=["sensor:l"])
    assert iso.isolable("sensor:l") and not iso.isolable("component:R")
    assert iso.same_group("switch:valve", "component:R") and iso.same_group("component:rho",
                                                                            "component:R")
    assert not iso.same_group("sensor:l", "component:R")
    base = {"first_named": "switch:valve", "alarm_before_onset": False, "isolated_first": False}
    assert _group_scores(iso, "component:R", base) == {"isolable": False, "isolated_group": True}
    early = base | {"alarm_before_onset": True}
    assert _group_scores(iso, "component:R", early)["isolated_group"] is False


def test_missed_above_the_minimal_detectable_size_and_estimate_errors():
    rows = []
    # (kind, true size, ratio to the detectable size, missed, estimate error)
    for kind, size, ratio, missed, err in [("bias", 1.0, 0.5, True, np.nan),
                                           ("bias", 2.0, 1.0, False, 0.05),
                                           ("bias", 4.0, 2.0, False, 0.2),
                                           ("bias", 6.0, 3.0, True, np.nan),
                                           ("stuck", np.nan, np.nan, False, np.nan),
                                           ("component", -0.3, np.nan, False, 0.02)]:
        rows.append({"diagnoser": "d", "faulty": True, "false_positive": False,
                     "fp_time": np.nan, "alarm_before_onset": False, "missed": missed,
                     "detected": not missed, "detection_delay": np.nan,
                     "isolation_delay": np.nan, "isolated_first": False,
                     "isolated_exact": False, "isolated_group": False,
                     "classification_errors": 0, "mode_accuracy": 1.0, "reid_times": [],
                     "true_switches": 0, "reid_missed": 0, "flips": 0, "kind": kind,
                     "true_size": size, "size_ratio": ratio, "estimate_error": err})
    s = summarize(pd.DataFrame(rows)).loc["d"]
    # at or above: ratios 1, 2, 3 and the two classes without a reported size
    assert s["detectable_runs"] == 5 and s["missed_detectable_rate"] == pytest.approx(1 / 5)
    assert s["estimated_rate"] == pytest.approx(3 / 5)
    # bias >= 2x detectable: ratios 2 (0.2, out) and 3 (missed, NaN); component: 0.02 (in)
    assert s["estimate_within_10"] == pytest.approx(1 / 3)


def test_modes_compared_as_switch_configurations():
    # the true mode is the switch configuration: a stuck switch's mode named by the
    # simulator ("<commanded>[<junction>=<state>]") is the declared mode with the same
    # off junctions, or one canonical name when no declared mode has them (the buck's
    # transistor stuck on while the diode conducts), whatever mode it was reached from
    from types import SimpleNamespace

    from bondgraph.loader import load
    from diagnosis.campaign.execute import configuration_name

    paper = SimpleNamespace(model=load("models/dc_motor_pump_tank.yaml"))
    assert configuration_name(paper, "closed[valve=on]") == "open"
    assert configuration_name(paper, "open[valve=off]") == "closed"
    assert configuration_name(paper, "open") == "open"
    assert configuration_name(paper, None) is None
    buck = SimpleNamespace(model=load("models/buck_converter.yaml"))
    both_on = configuration_name(buck, "off[sw=on]")
    assert both_on == configuration_name(buck, "on[diode=on]") == "[diode=on,sw=on]"
    assert configuration_name(buck, both_on) == both_on
    assert configuration_name(buck, "on[sw=off]") == "[diode=off,sw=off]"
    assert configuration_name(buck, "off[diode=off,sw=on]") == "on"
    # scored: samples in a configuration no declared mode has count against an
    # estimate limited to declared modes, and are reported apart
    truth_modes = ["on"] * 600 + [both_on] * 400
    est = ["on"] * 1000
    s = score_run(Truth(T, truth_modes, "switch:sw", 6.0, declared=frozenset({"on", "off"})),
                  Verdict(alarms_from(None), [(6.1, "switch:sw")], est))
    assert s["mode_accuracy"] == pytest.approx(0.6)
    assert s["mode_accuracy_declared"] == pytest.approx(1.0)
    assert s["undeclared_fraction"] == pytest.approx(0.4)
    s = score_run(Truth(T, truth_modes, "switch:sw", 6.0, declared=frozenset({"on", "off"})),
                  Verdict(alarms_from(None), [(6.1, "switch:sw")], truth_modes))
    assert s["mode_accuracy"] == pytest.approx(1.0)
