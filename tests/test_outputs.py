"""Outputs are checked first, written atomically and never over an input.

Interrupt tests run the real command in a subprocess and send SIGINT or
SIGTERM while it is writing: the file (or report directory) that existed
before is still complete afterwards, or the new one is, never a mix.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bondgraph.cli import main
from diagnosis.report import REPORT_FILES
from bondgraph.outputs import (REPORT_MARKER, OutputError, atomic_directory, atomic_path,
                               check_output, write_text)

MODELS = Path(__file__).resolve().parent.parent / "models"


def test_output_paths_that_cannot_work_are_refused_before_any_work(tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        check_output(tmp_path / "missing" / "run.csv")
    with pytest.raises(OutputError, match="is a directory"):
        check_output(tmp_path)
    with pytest.raises(OutputError, match="too long"):
        check_output(tmp_path / ("x" * 300 + ".csv"))
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        check_output(tmp_path / "file" / "run.csv")
    with pytest.raises(OutputError, match="empty"):
        check_output("")


def test_an_input_is_never_an_output_whatever_the_path_says(tmp_path, monkeypatch):
    model = tmp_path / "m.yaml"
    model.write_text("data")
    os.link(model, tmp_path / "hard.csv")
    os.symlink(model, tmp_path / "soft.csv")
    monkeypatch.chdir(tmp_path)
    for out in ("hard.csv", "soft.csv", "./m.yaml", str(model), "sub/../m.yaml"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(OutputError, match="input"):
            check_output(out, inputs=["m.yaml"])
    assert model.read_text() == "data"


def test_atomic_path_leaves_the_old_file_on_any_exception(tmp_path):
    out = tmp_path / "run.csv"
    out.write_text("old, complete\n")
    for exc in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(exc):
            with atomic_path(out) as tmp:
                Path(tmp).write_text("half")
                raise exc
        assert out.read_text() == "old, complete\n"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    write_text(out, "new\n")
    assert out.read_text() == "new\n"


def test_a_planted_symlink_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / "out.csv"
    link.symlink_to(victim)
    write_text(link, "new")
    assert victim.read_text() == "precious"
    assert not link.is_symlink() and link.read_text() == "new"


def test_report_directory_is_replaced_as_a_whole(tmp_path):
    rep = tmp_path / "report"
    with atomic_directory(rep, names=["a.txt", "b.txt"]) as d:
        (d / "a.txt").write_text("1")
        (d / "b.txt").write_text("1")
    assert (rep / REPORT_MARKER).exists()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (rep / "b.txt").unlink()
    (rep / "b.txt").symlink_to(victim)  # planted
    with pytest.raises(KeyboardInterrupt):
        with atomic_directory(rep, names=["a.txt", "b.txt"]) as d:
            (d / "a.txt").write_text("2")
            raise KeyboardInterrupt
    assert (rep / "a.txt").read_text() == "1"  # old report, whole
    with atomic_directory(rep, names=["a.txt", "b.txt"]) as d:
        (d / "a.txt").write_text("2")
        (d / "b.txt").write_text("2")
    assert victim.read_text() == "precious"
    assert not (rep / "b.txt").is_symlink() and (rep / "b.txt").read_text() == "2"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_report_directory_refuses_foreign_files_and_inputs(tmp_path):
    rep = tmp_path / "mine"
    rep.mkdir()
    (rep / "thesis.tex").write_text("precious")
    with pytest.raises(OutputError, match="files a report does not write"):
        with atomic_directory(rep, names=["summary.json"]):
            pass
    (rep / "thesis.tex").unlink()
    scenario = rep / "summary.json"
    scenario.write_text("input")
    with pytest.raises(OutputError, match="holds the input"):
        with atomic_directory(rep, inputs=[scenario], names=["summary.json"]):
            pass
    assert scenario.read_text() == "input"


# -- commands -------------------------------------------------------------------------

def _scenario(tmp_path: Path, t_end: float = 0.05, dt: float = 1e-3,
              model: Path = MODELS / "series_rlc.yaml") -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(f"format: hybond-scenario/1\nmodel: {model}\nt_end: {t_end}\ndt: {dt}\n")
    return p


def test_commands_refuse_hard_links_to_their_inputs(tmp_path, capsys):
    model = tmp_path / "m.yaml"
    model.write_text((MODELS / "series_rlc.yaml").read_text())
    before = model.read_text()
    sc = tmp_path / "s.yaml"
    sc.write_text(f"format: hybond-scenario/1\nmodel: {model}\nt_end: 0.01\ndt: 1e-3\n")
    os.link(model, tmp_path / "m.csv")
    os.link(model, tmp_path / "m.svg")
    os.link(model, tmp_path / "m_default.svg")
    assert main(["simulate", "-q", str(sc), "-o", str(tmp_path / "m.csv")]) == 2
    assert main(["draw", str(model), "-o", str(tmp_path / "m.svg")]) == 2
    assert main(["draw", str(model), "--all-modes", "-o", str(tmp_path / "m.svg")]) == 2
    assert main(["draw", str(tmp_path / "m.svg"), "-o", str(tmp_path / "m.svg")]) == 2
    err = capsys.readouterr().err
    assert err.count("input file") >= 4 and "Traceback" not in err
    assert model.read_text() == before


def test_missing_directory_and_directory_outputs_are_clear_errors(tmp_path, capsys):
    sc = _scenario(tmp_path)
    for out in (tmp_path / "no" / "run.csv", tmp_path, tmp_path / ("x" * 300 + ".csv")):
        assert main(["simulate", "-q", str(sc), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "is a directory" in err and "too long" in err


def _written(p: Path) -> bool:
    try:
        return p.stat().st_size > 0
    except FileNotFoundError:   # renamed into place between the listing and the stat
        return False


def _wait_for_temp(directory: Path, proc: subprocess.Popen, timeout: float = 240.0) -> bool:
    """Wait until the command writes its temporary file or exits.

    The deadline is generous because a loaded machine (a parallel suite beside
    other jobs) takes a minute or more to import and compile before it writes;
    a command that exited first is the "finished before the signal" case. With
    the 300 s of ``communicate`` after it, it stays inside pytest's 600 s timeout.
    """
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if any(p.name.startswith(".") and _written(p) for p in directory.iterdir()):
            return True
        if proc.poll() is not None:
            return True
        time.sleep(0.02)
    return False


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_simulate_keeps_a_complete_csv(tmp_path, sig, code):
    sc = _scenario(tmp_path, t_end=10, dt=1e-4)  # 100001 rows: about a second of CSV writing
    out = tmp_path / "run.csv"
    old = "t,old\n0.0,complete\n"
    out.write_text(old)
    proc = subprocess.Popen([sys.executable, "-m", "bondgraph", "simulate", "-q", str(sc),
                             "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert _wait_for_temp(tmp_path, proc), "the command never started writing"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)   # a loaded machine compiles slowly
    assert "Traceback" not in err
    text = out.read_text()
    if proc.returncode == code:
        assert text == old
    else:  # finished just before the signal: the new file, complete
        assert proc.returncode == 0, err
        assert text.count("\n") == 100002
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "s.yaml"]


def test_interrupted_report_is_old_or_new_never_a_mix(tmp_path):
    sc = _scenario(tmp_path, t_end=0.5, dt=1e-3, model=MODELS / "dc_motor_pump_tank.yaml")
    rep = tmp_path / "report"
    rep.mkdir()  # an earlier report (its files only)
    for name in REPORT_FILES:
        (rep / name).write_text("{}" if name.endswith(".json") else f"old {name}")
    before = {p.name: p.read_bytes() for p in rep.iterdir()}
    proc = subprocess.Popen([sys.executable, "-m", "bondgraph", "diagnose", str(sc),
                             "--report", str(rep)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    # the figures are drawn into a directory beside the report
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60 and not any(
            p.is_dir() and p.name.startswith(".report.") and any(p.glob("*.png"))
            for p in tmp_path.iterdir()):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)   # a loaded machine compiles slowly
    assert "Traceback" not in err
    after = {p.name: p.read_bytes() for p in rep.iterdir()}
    if proc.returncode == 130:
        assert after == before
    else:
        assert proc.returncode == 0, err
        assert set(after) == set(REPORT_FILES) | {REPORT_MARKER}
        assert all(after[n] != before[n] for n in REPORT_FILES)
    json.loads(after["summary.json"])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_observer_bg_refuses_unstable_poles(capsys):
    assert main(["observer-bg", str(MODELS / "series_rlc.yaml"), "--output", "i",
                 "--poles=70,71"]) == 2
    assert "not strictly stable" in capsys.readouterr().err


def test_report_directory_parents_are_created_like_mkdir_p(tmp_path):
    # The README's `hybond diagnose ... --report out/paper` on a fresh clone.
    from bondgraph.outputs import check_report_directory

    out = check_report_directory(tmp_path / "out" / "paper", [], REPORT_FILES)
    assert (tmp_path / "out").is_dir() and not out.exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        check_report_directory(tmp_path / "file" / "paper", [], REPORT_FILES)
    assert (tmp_path / "file").read_text() == "x"
