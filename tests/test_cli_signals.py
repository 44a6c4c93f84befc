"""Signals stop a run between evaluations, save it, and the resumed run is the uninterrupted one.

On main before issue 15, SIGTERM exited 143 and saved nothing, and a resume
after Ctrl-C in the middle of a tournament cycle differed from the
uninterrupted run in 4 of 10 trials.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from cgps.cli import main
from cgps.gp.checkpoint import load_checkpoint
from cgps.robot.controller import OnlineController


def _signal_at(monkeypatch, evaluation: int, signum: int):
    """Make the run send itself ``signum`` during its evaluation number ``evaluation``."""
    real = OnlineController.step

    def step(self):
        if self.evaluations + 1 == evaluation:
            os.kill(os.getpid(), signum)
        return real(self)
    monkeypatch.setattr(OnlineController, "step", step)


@pytest.mark.parametrize("task, stop_at, signum", [("avoid", 50, signal.SIGTERM),
                                                    ("wall", 27, signal.SIGINT),
                                                    ("dark", 61, signal.SIGHUP)])
def test_a_signal_mid_cycle_saves_and_the_resume_is_exact(tmp_path, monkeypatch, capsys, task, stop_at, signum):
    a, b = tmp_path / "a.ckpt", tmp_path / "b.ckpt"
    assert main(["run", task, "--cycles", "30", "--arena", "empty", "-q", "--checkpoint", str(a)]) == 0
    with monkeypatch.context() as m:
        _signal_at(m, stop_at, signum)
        rc = main(["run", task, "--cycles", "30", "--arena", "empty", "-q", "--checkpoint", str(b)])
    assert rc == 128 + signum
    assert f"stopped by {signal.Signals(signum).name}" in capsys.readouterr().err
    stopped = load_checkpoint(b)["controller"]
    assert stopped["evaluations"] == stop_at and stop_at % 4  # saved between two evaluations, mid-cycle
    assert main(["run", task, "--cycles", "30", "-q", "--checkpoint", str(b)]) == 0
    assert load_checkpoint(b) == load_checkpoint(a)


def test_save_every_writes_while_running(tmp_path, monkeypatch):
    ck = tmp_path / "c.ckpt"
    saved = []
    import cgps.cli.run as R
    real = R._save
    monkeypatch.setattr(R, "_save", lambda p, c, arena: (saved.append(c.cycle), real(p, c, arena)))
    assert main(["run", "avoid", "--cycles", "12", "--arena", "empty", "-q", "--checkpoint", str(ck),
                 "--save-every", "5"]) == 0
    assert saved == [5, 10, 12]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_real_process_exits_with_the_usual_code_and_saves(tmp_path, signum):
    ck = tmp_path / "r.ckpt"
    p = subprocess.Popen([sys.executable, "-m", "cgps", "run", "avoid", "--cycles", "0", "--arena", "empty",
                          "-q", "--checkpoint", str(ck), "--save-every", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not ck.exists():
            assert p.poll() is None, p.communicate()
            assert time.monotonic() - t0 < 60, "the run never saved"
            time.sleep(0.05)
        p.send_signal(signum)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + signum, err
    assert "Traceback" not in err and f"stopped by {signal.Signals(signum).name}" in err
    assert "checkpoint:" in out
    c = load_checkpoint(ck)["controller"]
    assert c["evaluations"] > 0
    assert os.listdir(tmp_path) == ["r.ckpt"]  # no temporary file left


@pytest.mark.parametrize("stop", [37, 107, 156, 170])
def test_controller_resumed_from_any_evaluation_is_the_uninterrupted_run(stop):
    """Stops at evaluations 107, 156 and 170 (default arena, seed 3) resumed an ulp apart before
    the simulator's band cache went into its state."""
    from cgps.common import dumps, loads
    from cgps.robot.controller import make_env

    def fresh():
        return OnlineController(make_env("default"), "avoid", seed=3)
    a = fresh()
    for _ in range(200):
        a.step()
    b = fresh()
    for _ in range(stop):
        b.step()
    c = OnlineController.from_state_dict(make_env("default"), loads(dumps(b.state_dict())))
    for _ in range(200 - stop):
        c.step()
    assert loads(dumps(c.state_dict())) == loads(dumps(a.state_dict()))
