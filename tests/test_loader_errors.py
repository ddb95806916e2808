"""Every invalid fixture reports exactly the problems written at its end.

Each ``tests/fixtures/loader/bad_*.yaml`` ends with ``# expect: CODE line:col``
lines (worked out by reading the file, one per mistake planted in it). The
loader must report all of them, in one ModelError, sorted by line, and
nothing else.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

import bondgraph
from bondgraph import ModelError
from bondgraph.validation import CODES

FIXTURES = Path(__file__).parent / "fixtures" / "loader"
BAD = sorted(FIXTURES.glob("bad_*.yaml")) + [FIXTURES / "missing_required.yaml"]
_EXPECT = re.compile(r"^# expect: (M\d{3}) (\d+):(\d+)", re.M)


def _expected(path: Path) -> list[tuple[str, int, int]]:
    return [(c, int(line), int(col)) for c, line, col in _EXPECT.findall(path.read_text())]


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.name)
def test_fixture_reports_exactly_the_planted_problems(path):
    expected = _expected(path)
    assert expected, "fixture without expectations"
    with pytest.raises(ModelError) as ei:
        bondgraph.load(path)
    problems = ei.value.problems
    got = [(p.code, p.line, p.column) for p in problems]
    assert sorted(got) == sorted(expected)
    assert [p.line for p in problems] == sorted(p.line for p in problems)
    for p in problems:
        assert p.file == str(path)
        assert p.code in CODES
        assert p.hint, f"problem without a hint: {p}"
        assert "\n" not in p.message


def test_error_text_is_file_line_col_code_message_hint():
    path = FIXTURES / "bad_format_and_name.yaml"
    with pytest.raises(ModelError) as ei:
        bondgraph.load(path)
    first = str(ei.value).splitlines()[1]
    assert first == (f"{path}:2:9: M011 unsupported format 'hybond/2' "
                     "(hint: this version of hybond reads 'format: hybond/1')")


def test_unreadable_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError) as ei:
        bondgraph.load(tmp_path / "missing.yaml")
    assert ei.value.problems[0].code == "M000"
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ModelError) as ei:
        bondgraph.load(bad)
    assert ei.value.problems[0].code == "M001"


@pytest.mark.parametrize("text, code", [
    ("[1, 2]", "M014"), ("just text", "M014"), ("", "M014"), ("42", "M014"),
])
def test_document_that_is_not_a_mapping(text, code):
    with pytest.raises(ModelError) as ei:
        bondgraph.loads(text)
    assert [p.code for p in ei.value.problems] == [code]


def test_every_code_is_documented():
    doc = (Path(__file__).resolve().parent.parent / "docs" / "model-format.md").read_text()
    documented = set(re.findall(r'^\| <a id="m\d{3}"></a>(M\d{3}) \|', doc, re.M))
    assert documented == set(CODES)
    for code in CODES:  # the anchors SARIF's helpUri points at
        assert f'<a id="{code.lower()}"></a>{code}' in doc
