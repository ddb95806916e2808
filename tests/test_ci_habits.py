"""What a CI relies on: the pre-commit pattern, SARIF links and URIs, anchors that exist."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from bondgraph.cli import main
from bondgraph.lint import doc_path
from bondgraph.scap import CODES
from bondgraph.validation import CODES as MODEL_CODES

ROOT = Path(__file__).resolve().parent.parent


def test_pre_commit_pattern_takes_models_and_skips_scenarios_and_campaigns():
    hooks = yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())
    assert {h["id"] for h in hooks} >= {"hybond-lint", "hybond-lint-strict", "hybond-lint-system"}
    for hook in hooks:
        exclude = re.compile(hook["exclude"])
        taken = [p.relative_to(ROOT).as_posix() for p in ROOT.glob("models/**/*.yaml")
                 if not exclude.search(p.relative_to(ROOT).as_posix())]
        assert taken and all(t.count("/") == 1 for t in taken), taken  # models/<file> only
        assert exclude.search("models/scenarios/paper_bias_y1.yaml")
        assert exclude.search(".github/workflows/ci.yml")
    # what the hook takes is what lint accepts without an error
    assert main(["lint", *[str(ROOT / t) for t in taken]]) in (0, 1)


def test_lint_skips_scenario_files_with_a_note(capsys):
    scenarios = sorted(str(p) for p in (ROOT / "models" / "scenarios").glob("*.yaml"))[:3]
    assert main(["lint", str(ROOT / "models" / "series_rlc.yaml"), *scenarios]) == 0
    out, err = capsys.readouterr()
    assert err.count("note: skipped") == 3 and "1 file checked" in out


def test_sarif_links_to_anchors_that_exist_and_uses_relative_uris(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert main(["lint", "--format", "sarif", "tests/fixtures/causality/se_se.yaml",
                 str(ROOT / "tests/fixtures/causality/sf_0_sf.yaml"),
                 str(ROOT / "tests/fixtures/hostile/bomb_name.yaml")]) == 2
    log = json.loads(capsys.readouterr().out)
    driver = log["runs"][0]["tool"]["driver"]
    # no home declared and no base configured: no invented URL, the
    # repository-relative path is in the help text
    monkeypatch.delenv("HYBOND_DOCS_URL", raising=False)
    assert main(["lint", "--format", "sarif", "tests/fixtures/causality/se_se.yaml"]) == 1
    bare = json.loads(capsys.readouterr().out)["runs"][0]["tool"]["driver"]
    if "informationUri" not in bare:  # the metadata of this checkout declares no home
        assert all("helpUri" not in r and doc_path(r["id"]) in r["help"]["text"]
                   for r in bare["rules"])
    assert "OWNER" not in json.dumps(log)
    monkeypatch.setenv("HYBOND_DOCS_URL", "https://example.org/hybond/docs-mirror/")
    assert main(["lint", "--format", "sarif", "tests/fixtures/causality/se_se.yaml",
                 str(ROOT / "tests/fixtures/causality/sf_0_sf.yaml"),
                 str(ROOT / "tests/fixtures/hostile/bomb_name.yaml")]) == 2
    log = json.loads(capsys.readouterr().out)
    driver = log["runs"][0]["tool"]["driver"]
    assert driver["informationUri"].startswith("https://")
    codes = {r["id"] for r in driver["rules"]}
    assert any(c.startswith("M") for c in codes) and any(c.startswith("C") for c in codes)
    for rule in driver["rules"]:
        assert rule["helpUri"] == "https://example.org/hybond/docs-mirror/" + doc_path(rule["id"])
    for res in log["runs"][0]["results"]:
        art = res["locations"][0]["physicalLocation"]["artifactLocation"]
        assert not art["uri"].startswith(("/", "file:")), art
        assert art["uriBaseId"] == "%SRCROOT%"


@pytest.mark.parametrize("code", sorted(CODES) + sorted(MODEL_CODES))
def test_every_documentation_link_has_its_anchor(code):
    page, anchor = doc_path(code).split("#")
    assert f'<a id="{anchor}"></a>' in (ROOT / page).read_text()


def test_markdown_links_to_anchors_resolve():
    # every [text](file.md#anchor) and (#anchor) in docs/ and the README points somewhere
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    ids: dict[Path, set[str]] = {}
    for page in pages:
        text = page.read_text()
        found = set(re.findall(r'<a id="([^"]+)"></a>', text))
        for head in re.findall(r"^#+ (.+)$", text, re.M):  # GitHub heading anchors
            found.add(re.sub(r"[^\w\- ]", "", head.strip().lower()).replace(" ", "-"))
        ids[page.resolve()] = found
    for page in pages:
        for target, anchor in re.findall(r"\]\(([^)#\s]*)#([^)\s]+)\)", page.read_text()):
            dest = (page.parent / target).resolve() if target else page.resolve()
            if dest in ids:
                assert anchor in ids[dest], f"{page.name}: {target}#{anchor}"
