"""``hybond lint``: per-mode merging, formats, filters and exit status."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from bondgraph import load, loads
from bondgraph.cli import main
from bondgraph.lint import filter_diagnostics, format_text, lint_model, summary, to_json, to_sarif

ROOT = Path(__file__).resolve().parent.parent
FIX = ROOT / "tests" / "fixtures" / "causality"
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"

# fixture -> the codes it must produce (every mode merged), hand-checked
EXPECTED = {
    "two_se_on_0.yaml": ["C101"],
    "two_sf_on_1.yaml": ["C102"],
    "sf_0_sf.yaml": ["C103"],
    "se_1_se.yaml": ["C104"],
    "two_port_loop.yaml": ["C105"],
    "se_se.yaml": ["C106"],
    "switched_short.yaml": ["C107"],
    "tf_chain_conflict.yaml": ["C101"],
    "two_c_on_0.yaml": ["C201"],
    "two_i_on_1.yaml": ["C201"],
    "se_1_rr_se.yaml": ["C202"],
    "resistive_loop.yaml": ["C202"],
    "se_1_r_se.yaml": [],
}


def run(capsys, *argv):
    code = main(["lint", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_every_fixture_is_covered():
    assert {p.name for p in FIX.glob("*.yaml")} == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_fixture_codes(name):
    diags = lint_model(load(FIX / name))
    assert [d.code for d in diags] == EXPECTED[name]
    for d in diags:
        assert d.location.file == str(FIX / name) and d.location.line and d.location.column
        assert d.hint and d.elements


def test_paper_model_is_clean_in_both_modes(capsys):
    assert lint_model(load(PAPER)) == []
    code, out, _ = run(capsys, PAPER)
    assert code == 0 and out.strip() == "1 file checked: no problems"


def test_finding_of_one_mode_is_labelled_with_it():
    (d,) = lint_model(load(FIX / "switched_short.yaml"))
    assert d.mode == "off" and d.elements[:2] == ("U", "v")
    assert format_text(d).endswith("[mode off]")
    # the element U is on line 6 of the fixture, column 3
    assert format_text(d).startswith(f"{FIX / 'switched_short.yaml'}:6:3: C107 error: ")


def test_finding_of_every_mode_is_merged():
    text = (FIX / "two_c_on_0.yaml").read_text() + "modes:\n  a: {}\n  b: {}\n"
    (d,) = lint_model(loads(text, file="m.yaml"))
    assert d.code == "C201" and d.mode is None
    assert not format_text(d).endswith("]")


def test_findings_differing_between_modes_are_kept_apart():
    # C2 shares C1's effort while the switched 1-junction is on; off, the
    # junction imposes zero flow on C2, which keeps its charge (integral).
    text = """
format: hybond/1
name: split
elements:
  U:  {type: Se, value: 1}
  j:  {type: "1"}
  R1: {type: R, value: 1}
  k:  {type: "0"}
  C1: {type: C, value: 1}
  s:  {type: "1", switch: true}
  C2: {type: C, value: 1}
bonds:
  - U -> j
  - j -> R1
  - j -> k
  - k -> C1
  - k -> s
  - s -> C2
modes:
  on: {}
  off: {off: [s]}
"""
    diags = lint_model(loads(text, file="split.yaml"))
    assert [(d.code, d.mode) for d in diags] == [("C201", "on")]


def test_text_output_and_exit_status(capsys):
    code, out, _ = run(capsys, FIX / "two_se_on_0.yaml", FIX / "two_c_on_0.yaml")
    lines = out.strip().splitlines()
    assert code == 1
    assert lines[0].startswith(f"{FIX / 'two_se_on_0.yaml'}:7:3: C101 error: 0-junction j")
    assert ": C201 warning: C:C2 is in derivative causality" in lines[1]
    assert lines[-1] == "2 files checked: 1 error, 1 warning"


def test_warnings_alone_exit_0_and_strict_makes_them_errors(capsys):
    code, out, _ = run(capsys, FIX / "se_1_rr_se.yaml")
    assert code == 0 and " C202 warning: " in out
    code, out, _ = run(capsys, "--strict", FIX / "se_1_rr_se.yaml")
    assert code == 1 and " C202 error: " in out


def test_select_and_ignore(capsys):
    files = [FIX / "two_se_on_0.yaml", FIX / "two_c_on_0.yaml", FIX / "se_1_rr_se.yaml"]
    code, out, _ = run(capsys, "--format", "json", "--select", "C2", *files)
    assert code == 0 and [d["code"] for d in json.loads(out)] == ["C201", "C202"]
    code, out, _ = run(capsys, "--format", "json", "--ignore", "C101,c202", *files)
    assert code == 0 and [d["code"] for d in json.loads(out)] == ["C201"]
    code, out, _ = run(capsys, "--format", "json", "--select", "C1", "--select", "C202", *files)
    assert code == 1 and [d["code"] for d in json.loads(out)] == ["C101", "C202"]


def test_json_format(capsys):
    code, out, _ = run(capsys, "--format", "json", FIX / "switched_short.yaml", PAPER)
    data = json.loads(out)
    assert code == 1
    (d,) = data
    assert {"file", "line", "column", "code", "severity", "message", "mode",
            "elements"} <= set(d)
    assert d["file"] == str(FIX / "switched_short.yaml")
    assert (d["line"], d["column"], d["code"], d["severity"], d["mode"]) == (6, 3, "C107",
                                                                             "error", "off")
    assert d["elements"][:2] == ["U", "v"] and d["hint"]


def test_invalid_and_unreadable_files_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: hybond/1\nname: x\nelements:\n  U: {type: Sx}\nbonds: []\n")
    code, out, _ = run(capsys, bad, FIX / "two_se_on_0.yaml")
    assert code == 2
    assert out.splitlines()[0].startswith(f"{bad}:4:")
    assert " error: " in out.splitlines()[0] and "C101" in out   # the valid file is linted too
    code, out, _ = run(capsys, "--format", "json", tmp_path / "missing.yaml")
    assert code == 2 and json.loads(out)[0]["code"] == "M000"
    assert "Traceback" not in out


def test_sarif_2_1_0(capsys):
    code, out, _ = run(capsys, "--format", "sarif", FIX / "switched_short.yaml",
                       FIX / "two_c_on_0.yaml")
    log = json.loads(out)
    assert code == 1 and log["version"] == "2.1.0" and "sarif-2.1.0" in log["$schema"]
    (run_,) = log["runs"]
    rules = run_["tool"]["driver"]["rules"]
    assert [r["id"] for r in rules] == ["C107", "C201"]
    assert rules[0]["name"] == "SourceShortedByASwitchedJunctionThatIsOff"
    assert rules[1]["defaultConfiguration"]["level"] == "warning"
    res = run_["results"]
    assert [(r["ruleId"], r["level"], r["ruleIndex"]) for r in res] == [("C107", "error", 0),
                                                                       ("C201", "warning", 1)]
    loc = res[0]["locations"][0]["physicalLocation"]
    assert loc["region"] == {"startLine": 6, "startColumn": 3}
    assert loc["artifactLocation"]["uri"].endswith("tests/fixtures/causality/switched_short.yaml")
    assert "[mode off]" in res[0]["message"]["text"] and res[0]["properties"]["mode"] == "off"


def test_sarif_matches_the_published_schema_shape():
    # Required members of SARIF 2.1.0 (OASIS standard, sections 3.13-3.27),
    # written out because the schema itself is not vendored.
    import jsonschema

    schema = {
        "type": "object", "required": ["version", "runs"],
        "properties": {
            "version": {"const": "2.1.0"},
            "runs": {"type": "array", "items": {
                "type": "object", "required": ["tool"],
                "properties": {
                    "tool": {"type": "object", "required": ["driver"], "properties": {
                        "driver": {"type": "object", "required": ["name"]}}},
                    "results": {"type": "array", "items": {
                        "type": "object", "required": ["message"],
                        "properties": {
                            "level": {"enum": ["none", "note", "warning", "error"]},
                            "message": {"type": "object", "required": ["text"]},
                            "locations": {"type": "array", "items": {"type": "object"}},
                            "ruleIndex": {"type": "integer", "minimum": 0}}}}}}}}}
    diags = lint_model(load(FIX / "se_1_rr_se.yaml"))
    jsonschema.validate(to_sarif(diags), schema)
    jsonschema.validate(to_sarif([]), schema)


def test_filter_and_summary_helpers():
    diags = lint_model(load(FIX / "two_c_on_0.yaml"))
    assert filter_diagnostics(diags, strict=True)[0].severity == "error"
    assert filter_diagnostics(diags, select=["C1"]) == []
    assert summary([], 3) == "3 files checked: no problems"
    assert to_json(diags)[0]["bonds"] == ["b5"]


def test_hybond_lint_is_a_subcommand(capsys):
    with pytest.raises(SystemExit):
        main(["lint", "--help"])
    assert "--strict" in capsys.readouterr().out


def test_pre_commit_hooks_run_hybond_lint(capsys):
    import yaml

    hooks = yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())
    assert {h["id"] for h in hooks} == {"hybond-lint", "hybond-lint-strict", "hybond-lint-system"}
    for h in hooks:
        assert h["language"] in ("python", "system") and "yaml" in h["types"]
        prog, cmd, *flags = h["entry"].split()
        assert (prog, cmd) == ("hybond", "lint")
        # pre-commit appends the staged file names to the entry
        code = main([cmd, *flags, str(FIX / "se_1_rr_se.yaml")])
        assert code == (1 if "--strict" in flags else 0)
    capsys.readouterr()


def test_sarif_uri_of_stdin_is_a_valid_uri_reference(capsys, monkeypatch):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO((FIX / "se_1_rr_se.yaml").read_text()))
    code, out, _ = run(capsys, "--format", "sarif", "-")
    (res,) = json.loads(out)["runs"][0]["results"]
    assert code == 0
    assert res["locations"][0]["physicalLocation"]["artifactLocation"]["uri"] == "%3Cstdin%3E"
    assert res["message"]["text"].endswith("(a parasitic storage)")
    assert ". Fix: " in res["message"]["text"]


def test_unknown_code_in_select_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["lint", "--select", "C1,X99", str(PAPER)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "unknown code 'X99'" in err and "C101" in err
    with pytest.raises(SystemExit):
        main(["lint", "--ignore", ",", str(PAPER)])
    assert "expected comma-separated codes" in capsys.readouterr().err
