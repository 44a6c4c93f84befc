"""The Khepera serial driver (cgps.robot.drivers.khepera) against scripted lines: replies, noise, faults."""

from __future__ import annotations

import os

import numpy as np

import pytest

from cgps.robot.drivers.khepera import (BITS_PER_BYTE, Khepera, ProtocolError, RobotNotAnswering,
                                        format_command, line_seconds, open_line, parse_ints)

serial = pytest.importorskip("serial")


class ScriptedLine:
    """A fake serial port: each command written gets the next scripted answer (bytes, or a callable)."""

    def __init__(self, answers):
        self.answers = list(answers)
        self.written: list[bytes] = []
        self.pending = b""
        self.timeout = 0.0
        self.flushes = 0

    def write(self, data: bytes) -> int:
        self.written.append(data)
        a = self.answers.pop(0) if self.answers else b""
        self.pending += a(data) if callable(a) else a
        return len(data)

    @property
    def in_waiting(self) -> int:
        return len(self.pending)

    def read(self, n: int = 1) -> bytes:
        out, self.pending = self.pending[:n], self.pending[n:]
        return out

    def reset_input_buffer(self) -> None:
        self.flushes += 1
        self.pending = b""

    def close(self) -> None:
        pass


def robot(answers, **kw):
    kw.setdefault("timeout", 0.02)
    kw.setdefault("retries", 2)
    line = ScriptedLine(answers)
    return Khepera(line, **kw), line


def test_commands_are_letters_with_decimal_arguments_and_cr():
    assert format_command("D", 5, -5) == b"D,5,-5\r"
    assert format_command("n") == b"N\r"
    with pytest.raises(ValueError):
        format_command("DD")
    with pytest.raises(ValueError):
        format_command("T", "1\r2")


@pytest.mark.parametrize("reply, n, why", [
    (b"n,1,2,3", 8, "expected 8 values"),
    (b"n,1,2,3,4,5,6,7,1024", 8, "outside"),
    (b"n,1,2,3,4,5,6,7,", 8, "not a decimal integer"),
    (b"n,1,2,3,4,5,6,7,8x", 8, "not a decimal integer"),
    (b"e,12,3", 8, "expected a reply starting 'n'"),
    (b"n,1,2,3,4, 5,6,7,8", 8, "not a decimal integer"),
])
def test_a_malformed_reply_never_becomes_a_number(reply, n, why):
    with pytest.raises(ProtocolError, match=why) as e:
        parse_ints("N", reply, n, 0, 1023)
    assert "N" in str(e.value)


def test_the_readings_of_each_command():
    r, line = robot([b"n,1,2,3,4,5,6,7,1023\r\n", b"o,50,60,70,80,90,100,110,500\r\n",
                     b"e,-3,20\r\n", b"h,-2147483648,2147483647\r\n", b"d\r\n", b"g\r\n", b"l\r\n",
                     b"b,5.02,1\r\n"])
    assert r.proximity() == [1, 2, 3, 4, 5, 6, 7, 1023]
    assert r.ambient() == [50, 60, 70, 80, 90, 100, 110, 500]
    assert r.read_speed() == (-3, 20)
    assert r.read_position() == (-2147483648, 2147483647)
    r.set_speed(10, -10)
    r.set_position(0, 7)
    r.led(1, 2)
    assert r.version() == ("5.02", "1")
    assert line.written == [b"N\r", b"O\r", b"E\r", b"H\r", b"D,10,-10\r", b"G,0,7\r", b"L,1,2\r", b"B\r"]
    assert r.stats["retries"] == 0


def test_the_other_commands_are_reachable_raw():
    r, line = robot([b"k,0,0,1,1,0,0\r\n", b"i,512\r\n"])
    assert r.raw("K") == b"k,0,0,1,1,0,0"
    assert r.command("I", 2, n=1, lo=0, hi=1023) == [512]
    assert line.written == [b"K\r", b"I,2\r"]


def test_arguments_out_of_range_are_refused_before_the_line():
    r, line = robot([])
    with pytest.raises(ValueError):
        r.set_speed(128, 0)
    with pytest.raises(ValueError):
        r.set_speed(1.5, 0)
    with pytest.raises(ValueError):
        r.led(2, 1)
    assert line.written == []


def test_noise_and_stale_replies_before_the_reply_are_skipped():
    r, _ = robot([b"\x00\xff#garbage\r\ne,1,2\r\nzz\r\nn,1,2,3,4,5,6,7,8\r\n"])
    assert r.proximity() == [1, 2, 3, 4, 5, 6, 7, 8]
    assert r.stats["skipped_lines"] == 3 and r.stats["retries"] == 0


def test_a_corrupt_reply_is_tried_again():
    r, line = robot([b"n,1,2,3,4,5,6,7,8x\r\n", b"n,1,2,3,4,5,6,7,8\r\n"])
    assert r.proximity() == [1, 2, 3, 4, 5, 6, 7, 8]
    assert r.stats["bad_replies"] == 1 and len(line.written) == 2


def test_a_truncated_reply_is_tried_again_and_not_glued_to_the_next():
    r, line = robot([b"n,1,2,3", b"n,9,9,9,9,9,9,9,9\r\n"])
    assert r.proximity() == [9] * 8
    assert r.stats["timeouts"] == 1
    assert line.flushes >= 2  # the input was flushed before the second attempt


def test_a_robot_that_does_not_answer_is_named_with_its_command():
    r, line = robot([])
    with pytest.raises(RobotNotAnswering, match=r"D,3,3: the robot stopped answering \(3 attempts"):
        r.set_speed(3, 3)
    assert len(line.written) == 3


def test_a_reply_that_stays_malformed_names_what_came_back():
    r, _ = robot([b"e,1\r\n"] * 3)
    with pytest.raises(ProtocolError, match=r"E: no valid reply in 3 attempts; last: E: expected 2 values"):
        r.read_speed()


def test_a_reset_banner_restores_the_robot_and_tries_again():
    calls = []
    r, line = robot([b"\r\nKhepera II BIOS ready\r\n", b"g\r\n", b"d\r\n", b"h,5,6\r\n"])

    def restore():
        calls.append(True)
        r.set_position(100, 200)
        r.set_speed(4, 4)
    r.on_reset = restore
    assert r.read_position() == (5, 6)
    assert calls == [True]
    assert line.written == [b"H\r", b"G,100,200\r", b"D,4,4\r", b"H\r"]
    assert r.stats["resets"] == 1


def test_a_reply_that_names_the_robot_is_not_a_reset():
    r, _ = robot([b"b,Khepera II BIOS 6.0,1\r\n"])
    assert r.version() == ("Khepera II BIOS 6.0", "1")
    assert r.stats["resets"] == 0


def test_a_runaway_line_is_noise():
    r, _ = robot([b"x" * 5000 + b"\r\nh,1,2\r\n"])
    assert r.read_position() == (1, 2)


def test_line_time_at_8n2():
    assert BITS_PER_BYTE == 11
    assert line_seconds(960, 9600) == pytest.approx(1.1)


@pytest.mark.parametrize("url, why", [
    ("http://x", "serial:///dev/DEVICE"),
    ("serial:///dev/ttyUSB0?baud=1200", "baud must be one of"),
    ("serial:///dev/ttyUSB0?speed=9600", "unknown option"),
    ("tcp://localhost", "tcp://HOST:PORT"),
])
def test_bad_urls_are_named(url, why):
    with pytest.raises(ValueError, match=why):
        open_line(url)


def test_a_serial_url_opens_8n2_at_its_baud():
    master, slave = os.openpty()
    try:
        port = open_line(f"serial://{os.ttyname(slave)}?baud=38400")
        try:
            assert (port.baudrate, port.bytesize, port.parity, port.stopbits) == (38400, 8, "N", 2)
        finally:
            port.close()
        port = open_line(os.ttyname(slave))
        try:
            assert port.baudrate == 9600
        finally:
            port.close()
    finally:
        os.close(master)
        os.close(slave)


def test_a_real_robots_contact_is_estimated_from_its_own_readings():
    from cgps.robot.drivers import KheperaRobotEnv

    free = b"n,0,0,0,0,0,0,0,0\r\n"
    wall = b"n,0,0,950,1023,0,0,0,0\r\n"
    amb = b"o,450,450,450,450,450,450,450,450\r\n"

    def step(prox, speeds, counters):
        return [b"d\r\n", amb, prox, speeds, counters]
    answers = [b"b,5.02,1\r\n",                                          # B: a real robot, no turret
               b"d\r\n", b"g\r\n", amb, free, b"e,0,0\r\n", b"h,0,0\r\n"]  # reset: D, G, the frame
    answers += step(free, b"e,10,10\r\n", b"h,10,10\r\n")              # moving freely
    answers += step(wall, b"e,0,0\r\n", b"h,10,10\r\n")                # stalled at a wall: a bump
    answers += step(wall, b"e,0,0\r\n", b"h,10,10\r\n")                # still there: no new bump
    answers += step(free, b"e,-10,-10\r\n", b"h,0,0\r\n")              # backing away
    r, line = robot(answers)
    env = KheperaRobotEnv(robot=r, ticks_per_step=1)
    assert not env.simulated and env.clock == "host"
    obs, info = env.reset(seed=0)
    assert obs.tolist() == [450] * 8 + [0] * 8 + [0, 0, 0, 0]
    got = []
    for action in ([10, 10], [10, 10], [10.4, 9.6], [-10, -10]):
        obs, _, _, _, info = env.step(action)
        got.append((info["bumps"], info["in_contact"], info["collisions"]))
    assert got == [(0, False, 0), (1, True, 1), (0, True, 1), (0, False, 1)]
    assert line.written[-5] == b"D,-10,-10\r" and b"D,10,10\r" in line.written
    assert obs.dtype == np.int32 and obs[16:18].tolist() == [-10, -10]
