"""The commands end to end on tiny budgets: run (with checkpoint and resume), show, reproduce."""

import json
import subprocess
import sys

import pytest

from cgps.cli import main


def test_run_checkpoint_resume_and_show(tmp_path, capsys):
    ck = tmp_path / "robot.ckpt"
    assert main(["run", "avoid", "--cycles", "15", "--arena", "empty", "--quiet",
                 "--checkpoint", str(ck), "--live", str(tmp_path / "live")]) == 0
    assert ck.exists()
    out = capsys.readouterr().out
    assert "15 cycles" in out
    assert main(["run", "avoid", "--cycles", "25", "--quiet", "--checkpoint", str(ck)]) == 0
    out = capsys.readouterr().out
    assert "resumed" in out and "25 cycles" in out
    assert main(["show", str(ck)]) == 0
    out = capsys.readouterr().out
    for name in ("avoid_obstacle", "go_ahead", "select_action"):
        assert f"## {name}" in out
    assert "x86-64" in out and " = r" in out


def test_show_right_after_the_start(tmp_path, capsys):
    ck = tmp_path / "early.ckpt"
    assert main(["run", "wall", "--cycles", "1", "--quiet", "--checkpoint", str(ck)]) == 0
    assert main(["show", str(ck)]) == 0
    assert "not measured yet" in capsys.readouterr().out


def test_run_refuses_bad_input(tmp_path, capsys):
    assert main(["run", "avoid", "--cycles", "-1"]) == 2
    assert "error" in capsys.readouterr().err
    bad = tmp_path / "bad.ckpt"
    bad.write_text("not a checkpoint")
    assert main(["show", str(bad)]) == 2
    assert main(["show", str(tmp_path / "missing.ckpt")]) == 2
    assert main(["reproduce", "avoid", "--executor", "dask"]) == 2
    assert "--scheduler" in capsys.readouterr().err


def test_gui_without_display_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["run", "avoid", "--gui", "--cycles", "1"]) == 2
    assert "display" in capsys.readouterr().err


def test_reproduce_end_to_end(tmp_path):
    out = tmp_path / "r"
    p = subprocess.run([sys.executable, "-m", "cgps", "reproduce", "dark", "--runs", "3",
                        "--cycles", "0", "--arena", "empty", "--jobs", "2", "--out", str(out),
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    r = json.loads((out / "results.json").read_text())
    assert r["task"] == "dark" and r["runs"] == 3 and r["cycles"] == [0]
    assert (out / "learning_curve.png").exists() and (out / "results.md").exists()
    assert "Paper average" in (out / "results.md").read_text()
