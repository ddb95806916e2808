"""Hostile and huge inputs end in a located error, quickly, never in a traceback or a hang.

The corpus ``tests/fixtures/hostile/`` holds small hostile files (alias bombs
in every field, names that are not identifiers, numbers beyond the float
range, tags, recursion, bytes that are not UTF-8); the large ones (thousands
of errors, 100000-arrow bond strings) are generated here so that the
repository stays small. Each case must finish in well under 5 s of CPU time
(CPU, not wall time: the suite runs on shared machines).
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bondgraph import HybondError, ModelError, loads
from bondgraph.cli import main
from bondgraph.limits import MAX_SHOWN_PROBLEMS, closest, read_source, short_repr
from bondgraph.loader import load
from bondgraph.scenario import load_scenario

HOSTILE = Path(__file__).parent / "fixtures" / "hostile"
MODELS = Path(__file__).resolve().parent.parent / "models"
RLC = (MODELS / "series_rlc.yaml").read_text()
MODEL_FILES = sorted(p for p in HOSTILE.glob("*.yaml") if not p.name.startswith("sc_"))
SCENARIO_FILES = sorted(HOSTILE.glob("sc_*.yaml"))
LIMIT_S = 5.0


def _located(problems, path: str) -> None:
    assert problems
    for p in problems:
        assert p.location.file == path, str(p)
        assert p.location.line is not None, str(p)
        assert p.code, str(p)
        assert "\n" not in str(p)
        assert len(str(p)) < 1000, str(p)[:200]


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_hostile_model_files_give_located_errors(path):
    t0 = time.process_time()
    with pytest.raises(ModelError) as info:
        load(path)
    assert time.process_time() - t0 < LIMIT_S
    _located(info.value.problems, str(path))


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.name)
def test_hostile_scenario_files_give_located_errors(path):
    t0 = time.process_time()
    try:
        sc = load_scenario(path)
    except ModelError as exc:
        _located([p for p in exc.problems if p.location.file == str(path)], str(path))
    else:  # valid as a file: the run itself must fail with a located error
        with pytest.raises(HybondError) as info:
            sc.run()
        assert info.value.location is not None and info.value.location.line is not None
    assert time.process_time() - t0 < LIMIT_S


def _bomb() -> list:
    a: list = ["lol"] * 10
    for _ in range(8):
        a = [a] * 10  # 10**9 leaves in 90 distinct lists, as YAML aliases build it
    return a


def test_short_repr_of_a_bomb_is_short_and_quick():
    t0 = time.process_time()
    text = short_repr(_bomb())
    assert time.process_time() - t0 < 0.1 and len(text) <= 80
    assert short_repr("x" * 10**6).endswith("...") or len(short_repr("x" * 10**6)) <= 80
    assert "digits" in short_repr(10**5000) and short_repr(10**50).count("...") == 1


@pytest.mark.parametrize("raw", [{"method": "B"}, {"poles": "B"}, {"thresholds": "B"},
                                 {"thresholds": {"i": "B"}}, {"learn": {"factor": "B"}},
                                 {"learn": {"rule": "B"}}])
def test_diagnosis_settings_refuse_bombs_quickly(raw):
    from diagnosis.settings import settings_from_mapping

    bomb = _bomb()
    raw = {k: ({kk: bomb for kk in v} if isinstance(v, dict) else bomb) for k, v in raw.items()}
    t0 = time.process_time()
    with pytest.raises(ModelError) as info:
        settings_from_mapping(raw, None)
    assert time.process_time() - t0 < 1.0
    assert len(str(info.value)) < 400


def _with_elements(extra_params: str = "", extra_bonds: str = "") -> str:
    text = RLC.replace("elements:", extra_params + "elements:")
    return text + extra_bonds


@pytest.mark.parametrize("case", ["dangling", "unknown_parameters", "unknown_keys"])
def test_thousands_of_errors_stay_linear_and_capped(case):
    n = 3000
    if case == "dangling":
        text = _with_elements(extra_bonds="".join(f"  - j1 -> X{i}\n" for i in range(n)))
    elif case == "unknown_parameters":
        text = _with_elements("".join(f"  P{i}: {{value: Q{i}*2}}\n" for i in range(n)))
    else:
        text = _with_elements("".join(f"  P{i}: {{value: 1, colour: red}}\n" for i in range(n)))
    t0 = time.process_time()
    with pytest.raises(ModelError) as info:
        loads(text, file="many.yaml")
    assert time.process_time() - t0 < LIMIT_S
    assert len(info.value.problems) >= n
    message = str(info.value)
    assert message.count("\n") <= MAX_SHOWN_PROBLEMS + 2
    assert f"and {len(info.value.problems) - MAX_SHOWN_PROBLEMS} more problems" in message


@pytest.mark.parametrize("bond", ["->" * 100_000 + " x y", "a->" * 50_000 + " b c",
                                  "a" + " ->" * 50_000, "a -> " * 30_000 + "b"])
def test_long_bond_strings_do_not_backtrack(bond):
    t0 = time.process_time()
    with pytest.raises(ModelError) as info:
        loads(RLC + f"  - {bond}\n", file="arrows.yaml")
    assert time.process_time() - t0 < 2.0
    assert any(p.code == "M301" for p in info.value.problems)
    assert len(str(info.value)) < 2000


def test_long_names_are_cut_in_messages():
    text = RLC.replace("name: series_rlc", "name: " + "n-" * 50_000)
    with pytest.raises(ModelError) as info:
        loads(text, file="long.yaml")
    assert len(str(info.value)) < 1000


def test_name_ending_in_a_newline_is_refused():
    text = RLC.replace("R1: {type: R, value: R1}", '"R1\\n": {type: R, value: R1}')
    with pytest.raises(ModelError) as info:
        loads(text.replace("j1 -> R1", 'j1 -> "R1\\n"'), file="nl.yaml")
    assert any(p.code == "M020" and "R1\\n" in p.message for p in info.value.problems)


def test_suggestions_have_a_budget():
    # without a budget: 3000 x 3000 difflib comparisons
    assert closest("R_1", ["R1", "C1"]) == "R1"
    assert closest("x" * 500, ["x"]) is None


def test_fifo_directory_and_huge_files_are_refused(tmp_path):
    fifo = tmp_path / "model.yaml"
    os.mkfifo(fifo)
    t0 = time.process_time()
    with pytest.raises(ModelError, match="FIFO"):
        load(fifo)  # opening a FIFO for reading blocks without a writer
    with pytest.raises(ModelError, match="directory"):
        load(tmp_path)
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(65 * 1024 * 1024)  # sparse: no disk used
    with pytest.raises(ModelError, match="too large"):
        load(big)
    assert time.process_time() - t0 < 1.0
    with pytest.raises(ModelError, match="S001") as info:
        load_scenario(fifo)
    assert info.value.problems[0].location.file == str(fifo)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file(tmp_path):  # pragma: no cover - CI runs as a user
    p = tmp_path / "m.yaml"
    p.write_text(RLC)
    p.chmod(0)
    with pytest.raises(ModelError, match="M000"):
        load(p)


def test_not_utf8_is_located(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_bytes(b"format: hybond/1\nname: \xff\n")
    with pytest.raises(ModelError) as info:
        read_source(str(p))
    loc = info.value.problems[0].location
    assert (loc.line, loc.column) == (2, 7)


def test_too_many_faults_and_samples_are_refused(tmp_path):
    faults = "".join(f"  - {{kind: bias, output: i, start: {0.001 * k}, offset: 1}}\n"
                     for k in range(1, 1002))
    p = tmp_path / "s.yaml"
    p.write_text(f"format: hybond-scenario/1\nmodel: {MODELS / 'series_rlc.yaml'}\n"
                 f"t_end: 2\ndt: 1e-3\nfaults:\n{faults}")
    t0 = time.process_time()
    with pytest.raises(ModelError, match="at most 1000"):
        load_scenario(p)
    assert time.process_time() - t0 < LIMIT_S
    import bondgraph

    with pytest.raises(HybondError, match="limit"):
        bondgraph.simulate(bondgraph.load(MODELS / "series_rlc.yaml"), 1e7, 1e-6)


# -- the command line ----------------------------------------------------------------

def test_check_and_lint_over_the_corpus_exit_2_with_located_lines(tmp_path):
    # a file name holding a newline must not forge a finding line, and one
    # with bytes that are not UTF-8 must print (escaped), not crash
    forged = tmp_path / "x.yaml\nfake.yaml:1:1: C101 error: forged"
    forged.write_text("format: hybond/1\nname: 1\n")
    undecodable = os.fsencode(tmp_path) + b"/m\xff.yaml"
    with open(undecodable, "w") as fh:
        fh.write("format: hybond/1\n")
    files = [os.fsencode(p) for p in MODEL_FILES] + [os.fsencode(forged), undecodable]
    for command in (b"check", b"lint"):
        r = subprocess.run([os.fsencode(sys.executable), b"-m", b"bondgraph", command, *files],
                           capture_output=True, timeout=120)
        out, err = r.stdout.decode("utf-8"), r.stderr.decode("utf-8")
        assert r.returncode == 2, err[-2000:]
        assert "Traceback" not in out + err
        for line in out.splitlines():
            assert line.startswith((str(HOSTILE), str(tmp_path))) or "checked" in line, line
        assert "m\\udcff.yaml" in out
        assert "x.yaml\\nfake.yaml" in out
    # the peak resident memory of every child process so far (these two runs
    # over the whole corpus included) stayed under 1 GB
    import resource
    assert resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss < 1024 * 1024  # kB


def test_every_scenario_of_the_corpus_exits_2_in_process(capsys):
    for path in SCENARIO_FILES:
        t0 = time.process_time()
        assert main(["simulate", "-q", str(path)]) == 2, path
        assert time.process_time() - t0 < LIMIT_S
        err = capsys.readouterr().err
        assert err and "Traceback" not in err
        for line in err.splitlines():
            assert line.startswith(str(path)) or line.startswith(str(MODELS)), line


def test_a_crash_exits_2_not_1_and_prints_one_line(monkeypatch, capsys):
    import bondgraph.cli.check as check

    def boom(args):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(check, "run", boom)
    assert main(["check", str(MODELS / "series_rlc.yaml")]) == 2
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: boom\\nsecond line" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_keyboard_interrupt_exits_130(monkeypatch, capsys):
    import bondgraph.cli.check as check

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(check, "run", interrupted)
    assert main(["check", str(MODELS / "series_rlc.yaml")]) == 130
    assert "Traceback" not in capsys.readouterr().err


# ``abs`` is a function of the expression language now (a reserved name): numpy's
# ``absolute`` stands for the names lambdify could confuse.
@pytest.mark.parametrize("name", ["greater_equal", "absolute", "less_equal", "select"])
def test_outputs_named_like_numpy_functions(name):
    import re

    import numpy as np

    import bondgraph
    from diagnosis.guards import GuardSet

    text = re.sub(r"\bl\b", name, (MODELS / "dc_motor_pump_tank.yaml").read_text())
    model = loads(text, file="numpy_names.yaml")
    guard = model.automaton.transitions[0].guard
    assert guard.compile(model.outputs)(np.array([0.0, 0.0, 2.0])) is True
    tr = bondgraph.simulate(model, 4.0, 1e-3, mode0="closed")
    assert len(tr.events) >= 1
    gs = GuardSet.from_automaton(model.automaton, list(model.modes), model.outputs)
    assert gs.row(np.array([0.0, 0.0, 2.0])) is not None  # the bank's guard rows
