"""The simulated Khepera's protocol server (cgps_sim.kserver) and learning through it, end to end.

The on-line controller learns through a pseudo-terminal pair against the
server exactly as it does on the in-process environment (the same seed, the
latency model off: the same trace), also when bytes are garbled, replies are
corrupted, cut or dropped; a reset banner mid-run is survived; a robot that
stops answering ends ``cgps run`` with the checkpoint saved.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("serial")

import cgps_sim  # noqa: E402
from cgps_sim.kserver import KheperaServer, ServerConfig, ServerThread, line_seconds  # noqa: E402
from cgps.robot.controller import OnlineController, make_env  # noqa: E402
from cgps.robot.drivers import Khepera, KheperaRobotEnv, RobotNotAnswering, open_line  # noqa: E402

#: Cycles of the end-to-end run (the issue's 200; about a second through the pty).
CYCLES = 200


def sim_server(config=None, arena="default"):
    return KheperaServer(cgps_sim.KheperaEnv(arena=arena, ticks_per_step=1), config or ServerConfig())


def learn(env, cycles, seed=7, task="avoid"):
    """The controller's trace: per evaluation the frame after, the action, the primitive, the fitness, the pose."""
    c = OnlineController(env, task, seed=seed)
    out = []
    for _ in range(cycles * 4):
        s = c.step()
        out.append((tuple(c.obs.tolist()), tuple(s.action.tolist()), s.primitive, s.fitness, s.info.get("pose")))
    return out, c


@pytest.fixture(scope="module")
def in_process():
    env = make_env("default")
    trace, c = learn(env, CYCLES)
    env.close()
    return trace, [dataclasses.asdict(w) for w in c.windows]


def test_the_letters_in_khepera_units():
    s = sim_server()
    assert s.answer(b"B") == b"b,cgps_sim,1\r\n"
    assert s.answer(b"D,5,-5") == b"d\r\n" and s.held == (5, -5)
    n = s.answer(b"N").decode()
    assert n.startswith("n,") and n.endswith("\r\n")
    vals = [int(v) for v in n[2:-2].split(",")]
    assert len(vals) == 8 and all(0 <= v <= 1023 for v in vals)
    assert len(s.answer(b"O").split(b",")) == 9
    assert s.answer(b"G,100,-100") == b"g\r\n" and s.answer(b"H") == b"h,100,-100\r\n"
    assert s.answer(b"T,31,W,30") == b"t,31,w,30\r\n"
    # 30 ticks at 5 and -5 pulses per 10 ms: the counters moved by 150 pulses each
    assert s.answer(b"H") == b"h,250,-250\r\n"
    assert s.answer(b"E") == b"e,5,-5\r\n"
    assert s.answer(b"T,31,W,30") == b"t,31,w,30\r\n"  # an absolute tick: asking again does not wait again
    assert s.answer(b"L,0,1") == b"l\r\n" and s.leds == [1, 0]


@pytest.mark.parametrize("cmd, why", [
    (b"D,200,0", b"d,error: arguments must be in -127..127"), (b"D,1", b"d,error: expected 2 arguments"),
    (b"N,1", b"n,error"), (b"Q", b"q,error: command Q is not simulated"), (b"T,3,C", b"t,error: no turret 3"),
    (b"D,a,b", b"d,error: arguments must be decimal"),
])
def test_bad_commands_get_an_error_reply(cmd, why):
    assert sim_server().answer(cmd).startswith(why)


def test_learning_through_the_pty_is_the_in_process_run(in_process):
    faults = {37: "garbage", 210: "corrupt", 401: "truncate", 777: "drop", 1502: "garbage", 2600: "drop"}
    server = sim_server(ServerConfig(faults=faults))
    with ServerThread(server, pty=True, max_seconds=120) as st:
        env = KheperaRobotEnv(st.url, timeout=0.1)
        assert env.clock == "robot" and env.simulated
        trace, c = learn(env, CYCLES)
        stats = dict(env.robot.stats)
        env.close()
    assert server.stats["faults"] == len(faults)
    assert stats["retries"] >= len(faults) - 2  # garbage is skipped over without a retry
    assert trace == in_process[0]
    assert [dataclasses.asdict(w) for w in c.windows] == in_process[1]  # every window measure


def test_a_reset_banner_mid_run_is_survived():
    server = sim_server(ServerConfig(faults={301: "reset"}))
    with ServerThread(server, pty=True, max_seconds=120) as st:
        env = KheperaRobotEnv(st.url, timeout=0.1)
        trace, c = learn(env, 40)
        assert env.resets == 1
        assert env.robot.stats["resets"] == 1
        env.close()
    # the counters were given back: the distance never jumps back toward 0
    dist = np.array([t[0][18:20] for t in trace], dtype=np.int64)
    moved = np.abs(np.diff(dist, axis=0)).max()
    assert moved <= 30 * 20  # at most one evaluation at full speed between frames
    assert c.cycle == 40


def test_a_robot_that_stops_answering_raises():
    server = sim_server(ServerConfig(silent_after=150))
    with ServerThread(server, pty=True, max_seconds=60) as st:
        env = KheperaRobotEnv(st.url, timeout=0.05, retries=1)
        c = OnlineController(env, "avoid", seed=1)
        with pytest.raises(RobotNotAnswering, match="the robot stopped answering"):
            c.run(100)
        assert 0 < c.cycle < 100
        env.close()


def test_cgps_run_saves_the_checkpoint_and_exits_2_when_the_robot_stops(tmp_path, capsys):
    from cgps.cli.main import main
    from cgps.gp.checkpoint import load_checkpoint

    server = sim_server(ServerConfig(silent_after=200))
    ck = tmp_path / "run.ckpt"
    with ServerThread(server, pty=False, max_seconds=60) as st:
        code = main(["run", "avoid", "--robot", st.url, "--cycles", "100", "--checkpoint", str(ck), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "the robot failed at cycle" in err and "stopped answering" in err
    saved = load_checkpoint(ck)["controller"]
    assert 0 < saved["evaluations"] < 400


def test_cgps_run_names_an_unreachable_robot(capsys):
    from cgps.cli.main import main

    assert main(["run", "avoid", "--robot", "serial:///dev/nonexistent-khepera", "--cycles", "1"]) == 2
    assert "--robot serial:///dev/nonexistent-khepera: cannot open" in capsys.readouterr().err


def test_the_latency_model_takes_the_lines_time():
    server = sim_server(ServerConfig(baud=38400, latency=True))
    with ServerThread(server, pty=True, max_seconds=60) as st:
        r = Khepera(open_line(st.url), timeout=1.0)
        t0 = time.perf_counter()
        for _ in range(5):
            n = len(b"N\r") + 2 + 8 * 2  # the reply is at least n + 8 x ",d" + CR LF
            r.proximity()
            r.set_speed(3, 3)
        took = time.perf_counter() - t0
        r.close()
    lower = 5 * line_seconds(n + len(b"D,3,3\r") + len(b"d\r\n"), 38400)
    assert took >= lower  # a lower bound: never faster than the line


def test_faithful_mode_the_robot_moves_while_the_line_talks():
    server = sim_server(ServerConfig(baud=38400, faithful=True))
    with ServerThread(server, pty=True, max_seconds=60) as st:
        env = KheperaRobotEnv(st.url, timeout=1.0, ticks_per_step=1)
        assert env.clock == "host"
        env.reset(seed=0)
        env.robot.set_speed(5, 5)
        before = env.robot.read_position()
        for _ in range(10):  # no wait: only the exchanges' own time passes
            env.robot.proximity()
        after = env.robot.read_position()
        env.close()
    assert after[0] > before[0] and after[1] > before[1]


def test_tcp_serves_loopback_only():
    server = sim_server()
    with pytest.raises(ValueError, match="loopback"):
        server.serve_tcp(0, host="10.0.0.1")
    with ServerThread(server, pty=False, max_seconds=30) as st:
        r = Khepera(open_line(st.url), timeout=1.0)
        assert r.version() == ("cgps_sim", "1")
        r.close()


def test_cgps_serve_sim_prints_its_pty_and_answers():
    env = dict(os.environ)
    p = subprocess.Popen([sys.executable, "-m", "cgps", "serve-sim", "--pty", "--max-seconds", "60"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        first = p.stdout.readline()
        assert "serving a simulated Khepera on /dev/" in first
        path = first.split(" on ")[1].split(" ")[0]
        r = Khepera(open_line(f"serial://{path}"), timeout=2.0)
        assert r.version()[0] == "cgps_sim"
        assert len(r.proximity()) == 8
        r.close()
    finally:
        p.terminate()
        p.wait(10)


def test_the_robot_env_passes_gymnasiums_check():
    from gymnasium.utils.env_checker import check_env

    with ServerThread(sim_server(), pty=True, max_seconds=60) as st:
        env = KheperaRobotEnv(st.url, timeout=0.5)
        check_env(env, skip_render_check=True)
        env.close()
