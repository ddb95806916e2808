"""Fuzzing (hypothesis): mutated model and scenario files never crash or hang any stage.

Each example takes a bundled file, mutates its text (lines deleted, duplicated
or swapped, characters replaced, hostile snippets inserted) and runs it
through the loader, lint, derive and the command line. The only outcomes
allowed are a result or a :class:`~bondgraph.HybondError` whose problems are
located in the file; the command line exits 0, 1 or 2, never with a
traceback; each example stays under a second of CPU time and grows the
process's resident memory by less than 1 GB (peak from ``getrusage``, one
system call, no tracing overhead; an example that sets no new peak stayed below
an earlier one). Example counts are
small so that the suite stays fast; the hostile corpus
(``test_hostile_inputs.py``) covers the known worst cases deterministically.
"""
from __future__ import annotations

import resource
import time
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bondgraph
from bondgraph import HybondError, ModelError
from bondgraph.cli import main
from bondgraph.lint import lint_model
from bondgraph.scenario import loads_scenario

MODELS = Path(__file__).resolve().parent.parent / "models"
SOURCES = {p.name: p.read_text() for p in (MODELS / "series_rlc.yaml",
                                           MODELS / "dc_motor_pump_tank.yaml")}
SCENARIO = (MODELS / "scenarios" / "paper_bias_y1.yaml").read_text()
SNIPPETS = ["&a [x, *a]", "*nowhere", "!!python/object:os.system", "1e999", "-" + "9" * 400,
            ".nan", "'R1\\n'", '"\\u2028"', "{<<: {a: 1}}", "[" * 80, "a -> -> b",
            "value: 1/0", "value: sqrt(-1)", "value: exp(exp(100))", "type: Q", "off: [j]",
            "when: 'l >= '", "switch: maybe", "\t", "\x00", "x" * 3000]
CPU_LIMIT_S = 1.0
MEMORY_LIMIT_KB = 1024 * 1024  # 1 GB (ru_maxrss is in kB on Linux)


def _peak_kb() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _current_kb() -> int:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * resource.getpagesize() // 1024
    except OSError:  # not Linux: the peak alone (weaker, never wrong)
        return _peak_kb()


def _memory_now() -> tuple[int, int]:
    return _current_kb(), _peak_kb()


def _within_memory(before: tuple[int, int]) -> None:
    # a new peak was reached during the example: it used (peak - resident
    # before); no new peak: it stayed below the old one (not measurable, passes)
    current, peak = before
    after = _peak_kb()
    assert after <= peak or after - current < MEMORY_LIMIT_KB
FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def mutated(draw, text: str) -> str:
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        k = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "char", "snippet", "indent"]))
        if op == "delete":
            del lines[k]
        elif op == "duplicate":
            lines.insert(k, lines[k])
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[k], lines[j] = lines[j], lines[k]
        elif op == "char" and lines[k]:
            i = draw(st.integers(0, len(lines[k]) - 1))
            ch = draw(st.sampled_from(list(":-[]{}'\"#&*!|>%@`,?0 \t")))
            lines[k] = lines[k][:i] + ch + lines[k][i + 1:]
        elif op == "snippet":
            i = draw(st.integers(0, len(lines[k])))
            lines[k] = lines[k][:i] + draw(st.sampled_from(SNIPPETS)) + lines[k][i:]
        else:
            lines[k] = "  " + lines[k]
    return "\n".join(lines) + "\n"


def _located(exc: HybondError, file: str) -> None:
    problems = getattr(exc, "problems", None)
    if problems is None:  # a runtime error (derivation): one line, no location needed
        assert "\n" not in str(exc).strip() or len(str(exc)) < 5000
        return
    for p in problems:
        assert p.location.file == file and p.code, str(p)


@FUZZ
@given(st.sampled_from(sorted(SOURCES)).flatmap(
    lambda name: st.tuples(st.just(name), mutated(SOURCES[name]))))
def test_mutated_models_load_lint_and_derive_or_fail_cleanly(case):
    name, text = case
    t0, m0 = time.process_time(), _memory_now()
    try:
        model = bondgraph.loads(text, file=name)
    except ModelError as exc:
        _located(exc, name)
    else:
        lint_model(model)
        for mode in model.modes:
            try:
                bondgraph.derive_state_space(model, mode)
            except HybondError as exc:
                _located(exc, name)
    assert time.process_time() - t0 < CPU_LIMIT_S * max(1, len(text) / 2000)
    _within_memory(m0)


@FUZZ
@given(mutated(SCENARIO))
def test_mutated_scenarios_read_or_fail_cleanly(text):
    t0, m0 = time.process_time(), _memory_now()
    try:
        loads_scenario(text, base_dir=MODELS / "scenarios", file="s.yaml")
    except ModelError as exc:
        for p in exc.problems:
            assert p.location.file in ("s.yaml", str(MODELS / "dc_motor_pump_tank.yaml")), str(p)
            assert p.code, str(p)
    assert time.process_time() - t0 < CPU_LIMIT_S
    _within_memory(m0)


@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(mutated(SOURCES["series_rlc.yaml"]), st.sampled_from(["check", "lint", "derive"]))
def test_mutated_models_through_the_command_line(tmp_path_factory, text, command):
    path = tmp_path_factory.mktemp("fuzz") / "m.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    t0, m0 = time.process_time(), _memory_now()
    code = main([command, str(path)])
    assert code in (0, 1, 2)
    assert time.process_time() - t0 < 5.0
    _within_memory(m0)


@FUZZ
@given(st.text(max_size=300))
def test_arbitrary_text_is_refused_or_loaded(text):
    try:
        bondgraph.loads(text, file="t.yaml")
    except ModelError as exc:
        _located(exc, "t.yaml")
