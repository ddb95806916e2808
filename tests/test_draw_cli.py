"""``hybond draw``: outputs, exit status and error messages."""
from __future__ import annotations

from pathlib import Path

import pytest

from bondgraph.cli import main

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "models" / "dc_motor_pump_tank.yaml"


def test_draw_svg_and_png(tmp_path, capsys):
    for suffix, magic in ((".svg", b"<?xml"), (".png", b"\x89PNG")):
        out = tmp_path / f"paper{suffix}"
        assert main(["draw", str(PAPER), "--mode", "open", "-o", str(out)]) == 0
        assert out.read_bytes().startswith(magic)
        assert capsys.readouterr().out.strip() == str(out)


def test_all_modes_writes_one_file_per_mode(tmp_path, capsys):
    assert main(["draw", str(PAPER), "--all-modes", "-o", str(tmp_path / "p.png")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p_closed.png", "p_open.png"]


def test_options_reach_the_drawing(tmp_path):
    out = tmp_path / "bare.svg"
    assert main(["draw", str(PAPER), "--no-bond-labels", "--no-causality", "-o", str(out)]) == 0
    text = out.read_text()
    assert 'id="bond:b1"' in text
    assert 'id="stroke:' not in text and 'id="bond-label:' not in text


def test_invalid_model_exits_2_with_location(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: hybond/1\nname: bad\nelements:\n  a: {type: Q}\nbonds: []\n")
    out = tmp_path / "bad.svg"
    assert main(["draw", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:4:" in err and "'Q'" in err
    assert not out.exists()


@pytest.mark.parametrize("args,message", [
    (["--mode", "shut"], "unknown mode 'shut' (hint: modes are closed, open)"),
    (["-o", "x.jpg"], "must end in .svg, .png, .pdf"),
])
def test_bad_arguments_exit_2(tmp_path, capsys, args, message):
    argv = ["draw", str(PAPER)] + args
    if "-o" not in args:
        argv += ["-o", str(tmp_path / "x.svg")]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_missing_file_and_unwritable_output_exit_2(tmp_path, capsys):
    assert main(["draw", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "x.svg")]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert main(["draw", str(PAPER), "-o", str(tmp_path / "no" / "dir" / "x.svg")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_causality_errors_are_reported_but_drawn(tmp_path, capsys):
    # Two effort sources on one 0-junction: a causal conflict, drawn in red.
    model = tmp_path / "conflict.yaml"
    model.write_text("format: hybond/1\nname: conflict\nelements:\n"
                     "  E1: {type: Se, value: 1}\n  E2: {type: Se, value: 2}\n"
                     "  j: {type: \"0\"}\n  C1: {type: C, value: 1}\n"
                     "bonds:\n  - E1 -> j\n  - E2 -> j\n  - j -> C1\n")
    out = tmp_path / "conflict.svg"
    assert main(["draw", str(model), "-o", str(out)]) == 0
    assert "causality error" in capsys.readouterr().err
    assert "#d62728" in out.read_text()


def test_entry_point_is_installed():
    from importlib.metadata import entry_points

    from bondgraph.cli.draw import register

    (ep,) = [ep for ep in entry_points(group="hybond.commands") if ep.name == "draw"]
    assert ep.load() is register


@pytest.mark.parametrize("dpi", ["0", "-3", "abc", "inf", "nan", "1e9"])
def test_bad_dpi_is_a_usage_error(tmp_path, capsys, dpi):
    with pytest.raises(SystemExit) as exc:
        main(["draw", str(PAPER), "--dpi", dpi, "-o", str(tmp_path / "x.png")])
    assert exc.value.code == 2
    assert "expected a positive number" in capsys.readouterr().err


def test_too_large_png_is_refused_with_a_way_out(tmp_path, capsys):
    stages = 150  # a ladder about 220 inches wide
    lines = ["format: hybond/1", "name: ladder", "elements:", "  U: {type: Se, value: 1}"]
    bonds = []
    prev = "U"
    for k in range(stages):
        lines += [f"  s{k}: {{type: \"1\"}}", f"  R{k}: {{type: R, value: 1}}"]
        bonds += [f"  - {prev} -> s{k}", f"  - s{k} -> R{k}"]
        prev = f"s{k}"
    path = tmp_path / "ladder.yaml"
    path.write_text("\n".join(lines + ["bonds:"] + bonds) + "\n")
    assert main(["draw", str(path), "--no-causality", "--dpi", "600",
                 "-o", str(tmp_path / "l.png")]) == 2
    err = capsys.readouterr().err
    assert "write .svg or .pdf" in err and "dpi below" in err
    assert not (tmp_path / "l.png").exists()
