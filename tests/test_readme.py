"""The README is correct: its Python blocks run, its shell commands parse (the cheap ones run), the API docs build.

Every ```python block runs as it stands, in a fresh namespace, in a temporary
directory.  Every ``cgps ...`` command in a ```bash block is parsed by the
real argument parser (an option that no longer exists fails here); the bash
blocks marked ``<!-- test: run -->`` on the line before them (cheap ones,
with nothing to fill in) run whole, in a temporary directory.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
FENCE = re.compile(r"^(<!-- test: run -->\n)?```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(lang: str, marked: bool = False) -> list[str]:
    return [body for mark, kind, body in FENCE.findall(README.read_text()) if kind == lang and (mark or not marked)]


def _id(block: str) -> str:
    first = next((ln for ln in block.splitlines() if ln.strip() and not ln.startswith("#")), "")
    return first[:40]


def commands(block: str) -> list[str]:
    """The shell commands of a block: one a line (comments dropped), split at && ."""
    out = []
    for line in block.splitlines():
        line = line.split(" #", 1)[0].strip() if not line.startswith("#") else ""
        out += [c.strip().rstrip("&").strip() for c in line.split("&&") if c.strip()]
    return out


def test_the_readme_has_the_blocks_it_should():
    assert len(blocks("python")) >= 4 and len(blocks("bash")) >= 2 and len(blocks("bash", marked=True)) >= 1
    cgps_cmds = [c for b in blocks("bash") for c in commands(b) if c.startswith("cgps ")]
    assert any(c.startswith("cgps replay") for c in cgps_cmds)
    assert any("--video" in c for c in cgps_cmds)


@pytest.mark.parametrize("block", blocks("python"), ids=_id)
def test_python_block_runs(block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if "imageio" in block or "--video" in block:
        pytest.importorskip("imageio")
    exec(compile(block, str(README), "exec"), {"__name__": "__readme__"})


@pytest.mark.parametrize("cmd", [c for b in blocks("bash") for c in commands(b) if c.startswith("cgps ")])
def test_cgps_commands_parse(cmd):
    from cgps.cli.main import build_parser

    args = build_parser().parse_args(shlex.split(cmd)[1:])
    assert callable(args.func)


@pytest.mark.parametrize("block", blocks("bash", marked=True), ids=_id)
def test_cheap_bash_block_runs(block, tmp_path):
    if "--video" in block:
        pytest.importorskip("imageio")
    cgps = shutil.which("cgps", path=os.path.dirname(sys.executable)) or shutil.which("cgps")
    if cgps is None:
        pytest.skip("the cgps command is not installed")
    env = dict(os.environ, PATH=os.path.dirname(cgps) + os.pathsep + os.environ.get("PATH", ""))
    out = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]


def test_cgps_help_lists_every_command():
    from cgps.cli.main import COMMANDS

    out = subprocess.run([sys.executable, "-m", "cgps", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0
    for c in COMMANDS:
        name = c.__name__.rsplit(".", 1)[-1].replace("_", "-")
        assert name in out.stdout
        assert f"`cgps {name}" in README.read_text(), f"the README does not mention cgps {name}"


def test_demo_shows_inputs_and_no_constant(capsys):
    from cgps.cli.main import main

    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "# inputs:" in out
    rows = dict(re.findall(r"^\s*(\w+): (\[.*\])$", out, re.M))
    assert "python" in rows and len(set(eval(rows["python"]))) > 1
    assert len(set(rows.values())) == 1  # every backend agrees


def test_api_reference_builds(tmp_path):
    pytest.importorskip("pdoc")
    out = subprocess.run([sys.executable, str(ROOT / "docs" / "build_api.py"), str(tmp_path)],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    for page in ("cgps.html", "cgps_sim.html", "cgps_sim/tasks.html", "cgps_sim/render.html",
                 "cgps/machine/backends.html", "cgps/cli/replay.html"):
        assert (tmp_path / page).is_file(), page
    assert "KheperaAvoidEnv" in (tmp_path / "cgps_sim" / "tasks.html").read_text()


def test_docstrings_cite_design_notes_that_exist():
    assert (ROOT / "docs" / "design.md").is_file() and (ROOT / "LICENSE").is_file()
    bad = []
    files = [p for d in ("cgps", "cgps_sim", "csrc", "benchmarks", "scripts") for p in (ROOT / d).rglob("*")
             if p.suffix in (".py", ".c", ".h")]
    for path in files:
        text = path.read_text()
        if re.search(r"(?<!docs/)DESIGN\.md", text):
            bad.append(str(path.relative_to(ROOT)))
    assert bad == []
