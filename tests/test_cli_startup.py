"""Start-up of the command line: ``import bondgraph.cli`` and ``hybond --help`` import
no heavy library (sympy, numpy, networkx, scipy), and the placeholder help of the
lazily loaded commands says what each command's own parser says."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from bondgraph.cli import SUMMARIES, build_parser

HEAVY = ("sympy", "numpy", "networkx", "scipy", "matplotlib", "numba", "yaml")


def _imported_after(code: str) -> list[str]:
    probe = (f"import sys\n{code}\n"
             f"print(__import__('json').dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_of_the_cli_is_light():
    assert _imported_after("import bondgraph.cli") == []
    assert _imported_after("import bondgraph") == []


def test_help_imports_nothing_heavy():
    code = ("import contextlib, io\nfrom bondgraph.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass")
    assert _imported_after(code) == []


def test_lazy_attributes_of_the_package_still_resolve():
    code = "import bondgraph\nbondgraph.BondGraph\nbondgraph.model.symbol\nbondgraph.StateSpaceModel"
    assert "sympy" in _imported_after(code)


def _help_of(parser) -> dict[str, str]:
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {c.dest: c.help for c in sub._choices_actions}


def test_summaries_match_the_plugins_own_help():
    full = _help_of(build_parser())
    for name, text in SUMMARIES.items():
        if name in full and not full[name].startswith("(unavailable"):
            assert full[name] == text, name
    lazy = _help_of(build_parser("lint", lazy=True))
    assert lazy == full


@pytest.mark.parametrize("argv", [["lint", "--help"], ["check", "--help"]])
def test_command_help_is_the_full_parser(argv, capsys):
    from bondgraph.cli import main

    with pytest.raises(SystemExit):
        main(argv)
    assert "--format" in capsys.readouterr().out


def test_plugin_scan_equals_importlib_metadata(tmp_path, monkeypatch):
    """The entry-point scan of the CLI finds what importlib.metadata finds, in its
    order, first distribution of a name winning (a shadowed copy later on the path)."""
    from importlib.metadata import entry_points

    from bondgraph.cli.plugins import command_entry_points

    def pairs(eps):
        return [(e.name, e.value) for e in eps]

    assert pairs(command_entry_points()) == pairs(entry_points(group="hybond.commands"))
    for folder, dist, value in [("a", "Extra_Tool-1.0.dist-info", "extra.cli:reg"),
                                ("b", "extra.tool-2.0.dist-info", "shadowed.cli:reg"),
                                ("b", "other-0.1.egg-info", "other.cli:reg")]:
        d = tmp_path / folder / dist
        d.mkdir(parents=True)
        (d / "entry_points.txt").write_text(
            "# comment\n[console_scripts]\nx = y:z\n\n[hybond.commands]\n"
            f"{dist[:5].lower()} = {value}\n")
    monkeypatch.syspath_prepend(str(tmp_path / "b"))
    monkeypatch.syspath_prepend(str(tmp_path / "a"))
    got = pairs(command_entry_points())
    assert got == pairs(entry_points(group="hybond.commands"))
    assert ("extra", "extra.cli:reg") in got and ("extra", "shadowed.cli:reg") not in got
    assert ("other", "other.cli:reg") in got


def test_help_does_not_import_importlib_metadata():
    code = ("import contextlib, io\nfrom bondgraph.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
            "import sys\nassert 'importlib.metadata' not in sys.modules, 'imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
