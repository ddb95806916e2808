"""Campaign runner: same figures run by run for 1 process, a pool and Dask; kill + resume; report."""
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from diagnosis.campaign import load_campaign, open_results, run_campaign
from diagnosis.campaign.draws import draw_run
from diagnosis.campaign.execute import prepare, simulate_run
from diagnosis.campaign.store import StoreError

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"
RLC = ROOT / "models" / "series_rlc.yaml"


def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / f"{name}.yaml"
    p.write_text(text)
    return p


SMALL = f"""format: hybond-campaign/1
name: small
model: {PAPER}
runs: 5
seed: 11
t_end: 1.2
dt: 2.0e-3
mode0: closed
x0: {{e_tank: 1.45}}          # close to the opening level: switches within the run
noise: [{{}}, {{i: 0.002, omega: 0.02, l: 0.0005}}]
mismatch: {{tolerances: {{Ra: 0.01, J: 0.01}}, levels: [0, 1]}}
faults:
  fault_free: 0.2
  onset: {{uniform: [0.3, "0.8*t_end"]}}
  classes:
    - {{kind: bias, output: "*", magnitude: {{range: [0.01, 0.1], relative_to: signal}}}}
    - {{kind: component, parameter: R, magnitude: [0.2, 0.5]}}
    - {{kind: stuck, switch: valve, onset: {{near_switch: 0.1}}}}
diagnosers:
  - {{name: paper, method: paper, poles: ["-70+1j", "-70-1j", -70], thresholds: {{i: 0.03, omega: 0.1, l: 0.03}}}}
  - {{name: hybond, method: default}}
  - {{name: robust, method: robust, options: {{tolerance: 0.01}}}}
metrics: {{roc_scales: [1, 2]}}
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    path = _write(tmp, "small", SMALL)
    res = run_campaign(load_campaign(path), tmp / "w1", workers=1, progress=False, report=True)
    return path, tmp, res


def _same(a, b):
    ra, xa = a.comparable()
    rb, xb = b.comparable()
    pd.testing.assert_frame_equal(ra, rb, check_exact=True)
    pd.testing.assert_frame_equal(xa, xb, check_exact=True)
    pd.testing.assert_frame_equal(a.indications, b.indications, check_exact=True)


def test_results_shape_and_report(small):
    path, tmp, res = small
    assert len(res.runs) == 5 and len(res.results) == 15
    assert list(res.results["diagnoser"][:3]) == ["paper", "hybond", "robust"]
    assert set(res.indications["scale"]) == {1.0, 2.0}
    assert set(res.indications["diagnoser"]) == {"paper", "hybond"}   # robust: its own bounds
    s = res.summary()
    assert set(s.index) == {"paper", "hybond", "robust"}
    md = (tmp / "w1" / "report.md").read_text()
    assert "## Overall" in md and "| hybond |" in md and "confusion.png" in md
    for png in ("confusion.png", "roc.png", "delays.png"):
        assert (tmp / "w1" / png).stat().st_size > 5000


def test_process_pool_gives_the_same_figures_run_by_run(small):
    path, tmp, res1 = small
    res2 = run_campaign(load_campaign(path), tmp / "w2", workers=2, progress=False, report=False)
    _same(res1, res2)


def test_dask_local_cluster_gives_the_same_figures_run_by_run(small):
    pytest.importorskip("dask.distributed")
    path, tmp, res1 = small
    res3 = run_campaign(load_campaign(path), tmp / "dask", workers=2, dask="local", progress=False,
                        report=False)
    _same(res1, res3)


def test_kill_midway_then_resume_gives_the_same_results(small):
    path, tmp, res1 = small
    out = tmp / "killed"
    cmd = [sys.executable, "-m", "bondgraph", "campaign", str(path), "--out", str(out),
           "--no-report", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    db = out / "results.sqlite"
    # Wall-clock bound, generous: on a loaded machine the subprocess takes
    # minutes to import, compile and store its first two runs.
    deadline = time.monotonic() + 480
    n = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if db.exists():
            try:
                with sqlite3.connect(db) as con:
                    n = con.execute("SELECT count(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                n = 0
            if n >= 2:
                break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(signal.SIGKILL)          # no clean-up: as a crash or a killed job
    proc.wait()
    assert n >= 2, "the campaign stored fewer than 2 runs in 480 s"
    with sqlite3.connect(db) as con:
        stored = con.execute("SELECT count(*) FROM runs").fetchone()[0]
    assert 2 <= stored < 5
    with pytest.raises(StoreError, match="--resume"):
        run_campaign(load_campaign(path), out, progress=False, report=False)
    res = run_campaign(load_campaign(path), out, resume=True, progress=False, report=False)
    _same(res1, res)


def test_resume_refuses_another_campaign(small, tmp_path):
    path, tmp, _ = small
    other = _write(tmp_path, "other", SMALL.replace("seed: 11", "seed: 12"))
    with pytest.raises(StoreError, match="another campaign"):
        run_campaign(load_campaign(other), tmp / "w1", resume=True, progress=False, report=False)


def test_draws_are_per_run_not_per_order(small):
    path, _, _ = small
    c = load_campaign(path)
    p = prepare(c)
    a = [draw_run(c, k, p.nominal).row() for k in range(5)]
    b = [draw_run(c, k, p.nominal).row() for k in reversed(range(5))][::-1]
    assert a == b
    assert len({r["noise_seed"] for r in a}) == 5


@pytest.mark.parametrize("model", [PAPER, RLC], ids=["paper", "rlc"])
def test_component_fault_split_run_equals_one_run_when_nothing_changes(model, tmp_path):
    """The two-piece simulation of a component fault is exact: with the parameter unchanged
    it gives the one-piece run (same samples, modes and noise)."""
    import bondgraph

    m = bondgraph.load(model)
    par = next(iter(m.parameters))
    out = m.outputs[0]
    text = f"""format: hybond-campaign/1
model: {model}
runs: 1
t_end: 1.0
dt: 1.0e-3
noise: [{{{out}: 0.01}}]
faults:
  fault_free: 0
  onset: {{uniform: [0.4, 0.6]}}
  classes: [{{kind: component, parameter: {par}, magnitude: [0.1, 0.1]}}]
diagnosers: [{{name: d, method: paper, thresholds: 1.0}}]
"""
    c = load_campaign(_write(tmp_path, "c", text))
    p = prepare(c)
    d = draw_run(c, 0, p.nominal)
    assert d.component is not None and d.kind == "component"
    pv = float(m.parameters[par].value)
    d.component = (par, pv)                          # no change at the onset
    t, u, y, modes = simulate_run(c, d)
    d.component, d.label = None, None
    t1, u1, y1, modes1 = simulate_run(c, d)
    np.testing.assert_array_equal(t, t1)
    np.testing.assert_allclose(y, y1, rtol=1e-9, atol=1e-9)
    assert modes == modes1


def test_cli_schema_and_bad_input(tmp_path, capsys):
    from bondgraph.cli import main

    assert main(["campaign", "--schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["properties"]["format"]["const"] == "hybond-campaign/1"
    bad = _write(tmp_path, "bad", SMALL.replace("runs: 5", "runs: five"))
    assert main(["campaign", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:4:7: C012 runs must be an integer, got text" in err


def test_a_run_that_cannot_be_simulated_is_recorded_not_fatal(small, monkeypatch, tmp_path):
    from bondgraph.errors import SimulationError
    from diagnosis.campaign import execute

    path, _, _ = small
    real = execute.simulate_run

    def flaky(c, d):
        if d.run == 1:
            raise SimulationError("Zeno behaviour: 50 switches (test)")
        return real(c, d)

    monkeypatch.setattr(execute, "simulate_run", flaky)
    res = run_campaign(load_campaign(path), tmp_path / "o", runs=2, progress=False, report=True)
    assert res.runs["error"].isna().tolist() == [True, False] and "Zeno" in res.runs["error"][1]
    assert sorted(set(res.results["run"])) == [0]
    assert "1 run(s) failed" in (tmp_path / "o" / "report.md").read_text()


ROBUST = f"""format: hybond-campaign/1
name: robust_small
model: {PAPER}
runs: 4
seed: 5
t_end: 1.0
dt: 2.0e-3
mode0: closed
x0: {{e_tank: 1.45}}
noise: [{{i: 0.02, omega: 0.2, l: 0.002}}]
mismatch: {{tolerances: {{"*": 0.02}}}}
faults:
  fault_free: 0.0
  onset: {{uniform: [0.3, 0.6]}}
  classes:
    - {{kind: bias, output: "*", magnitude: {{range: [2, 3], relative_to: detectable}}}}
    - {{kind: component, parameter: Ra, magnitude: {{range: [0.3, 0.4], relative_to: nominal}}}}
diagnosers:
  - {{name: robust, method: robust, options: {{tolerance: 0.02}}}}
  - {{name: paper, method: paper, poles: ["-70+1j", "-70-1j", -70], thresholds: {{i: 0.1, omega: 0.5, l: 0.03}}}}
metrics: {{roc_scales: [1, 2]}}
"""


def test_robust_diagnoser_sizes_relative_to_its_minimal_detectable_size(tmp_path):
    c = load_campaign(_write(tmp_path, "robust", ROBUST))
    res = run_campaign(c, tmp_path / "out", progress=False, report=False)
    sizes = json.loads(res.meta["prepared"])["detectable"]["0,0"]
    # the classes the campaign draws (sizes for its own onset range), not the others
    assert {"sensor:i", "sensor:omega", "sensor:l", "sensor:l/drift", "component:Ra"} <= set(sizes)
    assert "actuator:U" not in sizes
    assert all(v > 0 for v in sizes.values())
    runs = res.runs.set_index("run")
    for _, r in runs.iterrows():
        if r["kind"] == "bias":   # the drawn multiple of the size the robust method reported
            assert r["detectable_size"] == pytest.approx(sizes[r["label"]])
            assert r["size_ratio"] == pytest.approx(r["magnitude"]) and 2 <= r["magnitude"] <= 3
        else:                     # a component: relative change from nominal (Ra = 4 ohm)
            assert r["true_size"] == pytest.approx(r["value"] / 4.0 - 1.0)
    rob = res.results[res.results["diagnoser"] == "robust"]
    assert {"estimate", "estimate_error", "isolable", "isolated_group"} <= set(rob.columns)
    # no ROC reruns for a method that sets its own bounds; the paper's rules have them
    assert set(res.indications["diagnoser"]) == {"paper"}
    s = res.summary()
    assert "missed_detectable_rate" in s.columns and s.loc["robust", "detectable_runs"] >= 1


STUCK = """format: hybond-campaign/1
name: stuck_{name}
model: {model}
runs: 1
seed: 3
t_end: {t_end}
dt: {dt}
mode0: closed
x0: {x0}
faults:
  fault_free: 0
  onset: {{uniform: [0.1, 0.2]}}
  classes:
    - {{kind: stuck, switch: valve}}
diagnosers:
  - {{name: paper, method: paper, thresholds: 1.0}}
"""


@pytest.mark.parametrize("name, model, t_end, dt, x0", [
    ("paper", PAPER, 1.2, 2.0e-3, "{e_tank: 1.45}"),
    ("tanks", ROOT / "models" / "two_tanks_valve.yaml", 60.0, 0.1, "{e_T1: 0.35, e_T2: 0.0}")])
def test_a_stuck_switch_that_never_acts_is_below_detectable(name, model, t_end, dt, x0,
                                                            tmp_path):
    """A valve stuck closed before the automaton opens it changes the plant (counted
    like any fault); stuck in its last state once the automaton holds it there to
    the end, it changes nothing: the run is recorded with a size ratio of 0 (not a
    detectable miss)."""
    from dataclasses import replace

    from bondgraph.faults import SwitchStuck

    c = load_campaign(_write(tmp_path, name, STUCK.format(name=name, model=model, t_end=t_end,
                                                           dt=dt, x0=x0)))
    p = prepare(c)
    d0 = draw_run(c, 0, p.nominal)
    d0.faults = []
    _, _, _, modes = simulate_run(c, d0)
    assert "open" in modes                        # the fault-free valve opens
    last = modes[-1]                              # the valve's last state, held from k_last
    k_last = max(k for k in range(len(modes)) if k == 0 or modes[k - 1] != last)
    assert 0 < k_last < len(modes) - 10
    early = replace(d0, faults=[SwitchStuck("valve", start=0.0, state="off")],
                    label="switch:valve", kind="stuck", state="off", onset=0.0)
    st = "on" if last == "open" else "off"
    late = replace(d0, faults=[SwitchStuck("valve", start=(k_last + 5) * dt, state=st)],
                   label="switch:valve", kind="stuck", state=st, onset=(k_last + 5) * dt)
    simulate_run(c, early)
    simulate_run(c, late)
    assert early.manifested is True and early.row()["size_ratio"] is None
    assert late.manifested is False and late.row()["size_ratio"] == 0.0
    assert d0.manifested is None


@pytest.mark.parametrize("name, model, t_end, dt, x0, noise", [
    ("paper", PAPER, 2.0, 2.0e-3, "{e_tank: 1.45}", "{i: 0.002, omega: 0.02, l: 0.0005}"),
    ("tanks", ROOT / "models" / "two_tanks_valve.yaml", 60.0, 0.1, "{e_T1: 0.35, e_T2: 0.0}",
     "{h1: 0.001, h2: 0.001}")])
def test_a_stuck_switch_is_detectable_when_its_effect_outlasts_the_mode_test(
        name, model, t_end, dt, x0, noise, tmp_path):
    """A stuck switch's detectability is derived from the model and the scenario: the
    valve stuck closed through its first commanded opening changes the outputs by far
    more than the robust diagnoser's mode test lets through (size ratio >= 1); stuck
    for only a sample past the commanded opening, it changed the plant (manifested)
    by less; in a record that ends two samples after the commanded opening, it
    changed the plant but no decision could see it (ratio 0). The criterion's linear
    decomposition is checked against the robust diagnoser run on the stuck record
    itself: the commanded mode's cost on it leads by the switch margin (over the
    mode test's window or a longer one, on `persistence` samples) exactly when the
    multiple is at most 1."""
    from dataclasses import replace

    from bondgraph.faults import SwitchStuck
    from diagnosis.campaign.execute import (_robust_x0, run_noise, stuck_detectability,
                                            stuck_diagnoser, stuck_effect)
    from diagnosis.robust_modes import switch_margin, windowed

    text = STUCK.format(name=name, model=model, t_end=t_end, dt=dt, x0=x0).replace(
        "  - {name: paper, method: paper, thresholds: 1.0}",
        "  - {name: robust, method: robust, options: {tolerance: 0.02}}").replace(
        "faults:", f"noise: [{noise}]\nfaults:")
    c = load_campaign(_write(tmp_path, name, text))
    p = prepare(c)
    d0 = draw_run(c, 0, p.nominal)
    d0.faults = []
    _, _, _, modes = simulate_run(c, d0)
    k1 = next(k for k in range(len(modes)) if modes[k] != modes[0])   # the first opening
    assert modes[0] == "closed" and 10 < k1 < len(modes) - 50
    long = replace(d0, faults=[SwitchStuck("valve", start=0.0, state="off")],
                   label="switch:valve", kind="stuck", state="off", onset=0.0)
    brief = replace(d0, faults=[SwitchStuck("valve", start=0.0, end=(k1 + 0.5) * dt,
                                            state="off")],
                    label="switch:valve", kind="stuck", state="off", onset=0.0)
    late = replace(long, t_end=(k1 + 2) * dt)
    rd = stuck_diagnoser(p, long)
    for d in (long, brief, late):
        simulate_run(c, d)
        assert d.manifested is True
        d.detectable_size = stuck_detectability(p, d)
        # the stuck record's own commanded-mode cost, against the fault-free record's
        t, u, y0, ys, names, cmd, cmd_stuck = stuck_effect(c, d)
        x0_ = _robust_x0(c)
        free = rd.run(t, u, run_noise(d, y0, names), x0=x0_, mode0=c.mode0)
        det = free._robust_detector
        W, scale = det["W"], det["scale"]
        est = np.array([rd.mode_names.index(n) for n in cmd])   # the commanded modes
        rows = np.arange(len(t))
        nu_s = rd.run(t, u, run_noise(d, ys, names), x0=x0_, mode0=c.mode0).residuals[rows, est]
        nu_0 = free.residuals[rows, est]
        # the filters are linear: the stuck record's innovation is the fault-free one
        # plus the commanded filter's response to the effect, exactly
        q = np.minimum(((nu_s - nu_0) / scale[rows, est]) ** 2, 25.0).sum(axis=1)[:, None]
        # where the tracker may decide: W samples in, settle after a commanded switch
        sw = np.flatnonzero(np.diff(est) != 0) + 1
        since = rows - np.array([max([0] + [k for k in sw if k <= j]) for j in rows])
        # ... and not in the last 2 W samples, where the detector decides nothing
        may = (since >= det["settle"]) & (rows >= W) & (rows < len(t) - 2 * W)
        # the comparison holds while the stuck run's automaton commands what the
        # fault-free plant does; after the two part only the stuck record can tell
        part = next((k for k in range(len(t)) if cmd_stuck[k] != cmd[k]), None)
        if part is not None:
            may &= rows < part
        P = rd.options.persistence
        seen, first_seen = False, len(t)
        for L in (W * 2 ** i for i in range(20) if W * 2 ** i <= len(t)):
            over = may & (windowed(q, L)[:, 0] > switch_margin(L, len(names)))
            held = np.flatnonzero(np.convolve(over, np.ones(P), "valid") == P)
            seen |= bool(held.size)
            if held.size:
                first_seen = min(first_seen, int(held[0]) + P - 1)
        if d.size_ratio is None:          # not detectable before the parting: not judged
            assert part is not None and part < len(t) - 2 * W and not seen
        else:
            assert seen == (d.size_ratio >= 1.0)
        if d is long:
            k_seen, W_long = first_seen, W
        # no decision sample before the onset's first window: nothing to judge
        from diagnosis.robust_detectable import stuck_multiple
        assert stuck_multiple(rd, free, ys - y0, 0, commanded=est, until=0) == float("inf")
    # brief: below detectable, or (its small state change moved a later guard crossing
    # by a sample, so the command sequences part) not judged after the parting
    assert long.size_ratio >= 1.0
    assert brief.size_ratio is None or 0.0 < brief.size_ratio < long.size_ratio
    assert late.size_ratio == 0.0
    # a record that ends W samples after the first decision that sees the stuck valve
    # on the long record: the lead over the margin is there, but in the record's last
    # 2 W samples, which the method leaves undecided (its detector is closed there, as
    # the other classes' sizes assume): not detectable. Judged with decisions up to
    # the record's end (no undecided tail), the same run counts as detectable
    import diagnosis.robust_modes as robust_modes

    assert k1 < k_seen < len(modes) - 2 * W_long
    tail = replace(long, t_end=(k_seen + W_long) * dt)
    simulate_run(c, tail)
    tail.detectable_size = stuck_detectability(p, tail)
    assert tail.size_ratio == 0.0
    kept = robust_modes.undecided_tail
    try:
        robust_modes.undecided_tail = lambda W: 0
        tail.detectable_size = stuck_detectability(p, tail)
    finally:
        robust_modes.undecided_tail = kept
    assert tail.size_ratio >= 1.0
