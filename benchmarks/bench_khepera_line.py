"""The decision rate through the Khepera's serial line: cgps_sim's server with the line's latency.

Run with ``python -m pytest benchmarks/bench_khepera_line.py --benchmark-enable``; in
the normal test run (``--benchmark-disable``) each runs once, as a test.  One
round is a sense-act step (N, then D: the issue's measure) or a whole sensor frame
and a decision (O, N, E, H, then D: what KheperaRobotEnv reads per evaluation),
through a pseudo-terminal, each byte taking 11 bits at the baud rate.  The bytes
of a round go into ``extra_info`` with the line time they take, so that the
measured rate can be compared with what the line alone allows.
"""

import pytest

pytest.importorskip("serial")

import cgps_sim  # noqa: E402
from cgps_sim.kserver import KheperaServer, ServerConfig, ServerThread, line_seconds  # noqa: E402
from cgps.robot.drivers import Khepera, open_line  # noqa: E402


@pytest.fixture(params=(9600, 38400), ids=lambda b: f"{b}baud")
def robot(request):
    server = KheperaServer(cgps_sim.KheperaEnv(arena="default", ticks_per_step=1),
                           ServerConfig(baud=request.param, latency=True))
    with ServerThread(server, pty=True, max_seconds=300) as st:
        r = Khepera(open_line(st.url), timeout=2.0)
        yield r, request.param
        r.close()


def _record(benchmark, r, baud, rounds_before, bytes_before):
    rounds = max(1, r.stats["commands"] - rounds_before)
    moved = r.stats["bytes_in"] + r.stats["bytes_out"] - bytes_before
    benchmark.extra_info.update({"baud": baud, "bytes_per_command": moved / rounds,
                                 "line_s_per_command": line_seconds(moved, baud) / rounds})
    stats = getattr(benchmark, "stats", None)
    if stats is not None:
        benchmark.extra_info["decisions_per_s"] = 1.0 / stats.stats.median


def test_sense_act_step(benchmark, robot):
    r, baud = robot
    c0, b0 = r.stats["commands"], r.stats["bytes_in"] + r.stats["bytes_out"]

    def step():
        r.proximity()
        r.set_speed(5, 5)
    benchmark.pedantic(step, rounds=20, iterations=1, warmup_rounds=1)
    _record(benchmark, r, baud, c0, b0)
    assert r.stats["retries"] == 0


def test_frame_and_decision(benchmark, robot):
    r, baud = robot
    c0, b0 = r.stats["commands"], r.stats["bytes_in"] + r.stats["bytes_out"]

    def step():
        r.ambient()
        r.proximity()
        r.read_speed()
        r.read_position()
        r.set_speed(5, 5)
    benchmark.pedantic(step, rounds=10, iterations=1, warmup_rounds=1)
    _record(benchmark, r, baud, c0, b0)
    assert r.stats["retries"] == 0
