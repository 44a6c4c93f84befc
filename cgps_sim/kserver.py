"""A simulated Khepera on a serial line: the K-Team protocol answered from a KheperaEnv.

The protocol is the one of K-Team's "Khepera User Manual" (version 5.02, the
chapter on the serial protocol): a command letter and comma-separated decimal
arguments ended by CR; the reply is the letter in lower case and its values,
ended by CR LF; 8 data bits, no parity, 2 stop bits.  Answered here: B, D, E,
G, H, L, N, O, and T for the simulator's own turret (below); the values are in
the robot's units (pulses per 10 ms, pulses, 10-bit readings), read from the
pybullet world.  A command this robot does not know, or bad arguments, get
``<letter>,error: <why>``: the manual's error reply is not modelled, and a
host that parses strictly rejects it.

Time.  The robot's clock counts 10 ms ticks (the speed regulation period).

- Virtual clock (default): the world moves only when the host waits on the
  robot's clock through the simulator turret (``T,31,W,t``: until tick t, the
  speeds held), so one wait is one ``KheperaEnv.step`` of its ticks and a run
  is deterministic: the same seed gives the in-process environment's trace.
- ``latency``: each command and reply also takes its real time on the line
  (11 bits a byte at 8N2), and a wait takes its real time (the simulator
  turret's exchanges, an observer's channel, take none).  At 9600 baud an N
  and a D exchange take about 70 ms: a sense-act loop near 14 Hz; near 55 Hz
  at 38400.  The world still moves only during the waits.
- ``faithful``: the robot's clock is the wall clock, as on the hardware: the
  world is brought up to date (whole ticks) whenever a command arrives, so the
  robot keeps moving while the line talks, and the host paces itself with its
  own clock.  Implies ``latency``.

The simulator turret (id SIM_TURRET, one of the user turret ids 24..31), an
extension no real Khepera has, the way a lab adds an overhead tracker:
``T,31,K`` the clock (virtual or wall), ``T,31,C`` the robot's ticks,
``T,31,W,t`` wait until tick t, ``T,31,R,seed`` put the robot back at the
start (seed -1: no new seed), ``T,31,I`` what an observer of the arena sees:
the environment's info as ``key=value`` fields (floats exact, tuples joined
by ``;``), its per-step bumps and dark time as running totals.  Each
is idempotent (absolute ticks, running totals), as a command tried again
after a lost reply must be.

Faults for tests: ``faults`` maps the number of a command (1 for the first
received) to "garbage" (noise bytes and a line before the reply), "corrupt"
(a digit of the reply replaced), "truncate" (the reply cut, no CR LF), "drop"
(no reply) or "reset" (the robot restarts: motors stopped, counters cleared,
a banner instead of the reply).

Only loopback addresses are served; every loop is bounded by a stop event
and an optional deadline.
"""

from __future__ import annotations

import ipaddress
import os
import select
import socket
import threading
import time
from dataclasses import dataclass, field

# --- the line (Khepera User Manual 5.02, serial protocol) ---------------------
BAUD_RATES = (9600, 19200, 38400)
#: 8N2: a start bit, 8 data bits, 2 stop bits.
BITS_PER_BYTE = 11
#: The speed regulation period: one tick of the robot's clock (User Manual, motors).
TICK_S = 0.01
#: A D command's speeds and the counters' range.
SPEED_LIMIT = 127
COUNTER_MIN, COUNTER_MAX = -(2 ** 31), 2 ** 31 - 1
#: The simulator's turret id (the user range of turret ids is 24..31).
SIM_TURRET = 31
#: What the robot prints when it restarts (the real text is not in the manual we used).
BANNER = b"\r\nKhepera (cgps_sim) BIOS restarted\r\n"
#: What B answers: the BIOS field names the simulator, so that a host can find its turret.
VERSION = (b"cgps_sim", b"1")
MAX_LINE = 128
FAULTS = ("garbage", "corrupt", "truncate", "drop", "reset")


def line_seconds(n_bytes: int, baud: int) -> float:
    return n_bytes * BITS_PER_BYTE / baud


@dataclass
class ServerConfig:
    """How the simulated robot behaves on its line."""

    baud: int = 9600
    """Line speed (9600, 19200 or 38400): the latency model's rate."""
    latency: bool = False
    """Commands, replies and waits take their real time on the line."""
    faithful: bool = False
    """The robot's clock is the wall clock: it keeps moving while the line talks."""
    faults: dict[int, str] = field(default_factory=dict)
    """Command number (1-based) -> a fault of FAULTS, for tests."""
    silent_after: int | None = None
    """The robot stops answering after this many commands (None: never), for tests."""

    def __post_init__(self):
        if self.baud not in BAUD_RATES:
            raise ValueError(f"baud must be one of {BAUD_RATES}, got {self.baud}")
        bad = {k: v for k, v in self.faults.items() if v not in FAULTS}
        if bad:
            raise ValueError(f"unknown faults {bad}; known: {', '.join(FAULTS)}")
        if self.faithful:
            self.latency = True


class _Error(Exception):
    pass


class KheperaServer:
    """The protocol over one simulated robot (``env``: a cgps_sim.KheperaEnv).

    ``answer(line)`` is the robot's side of one exchange (the faults and the
    latency model aside); ``serve_fd``/``serve_tcp`` run it on a line.
    """

    def __init__(self, env, config: ServerConfig | None = None):
        self.env = env
        self.config = config or ServerConfig()
        self.held = (0, 0)
        self.leds = [0, 0]
        self.received = 0
        self.stats = {"commands": 0, "faults": 0, "ticks": 0}
        self._t0 = time.monotonic()
        self._ticks_done = 0
        self._reset_world(None)

    # ---- the world -------------------------------------------------------
    def _reset_world(self, seed):
        self.frame, info = self.env.reset(seed=seed)
        self.frame = [int(v) for v in self.frame]
        self.held = (0, 0)
        self._info = dict(info)
        self._dark_ticks = 0
        self._t0 = time.monotonic()
        self._ticks_done = 0

    def _advance(self, n: int) -> None:
        if n <= 0:
            return
        env = self.env
        env.ticks_per_step = int(n)
        obs, _, _, _, info = env.step(self.held)
        self.frame = [int(v) for v in obs]
        self._info = dict(info)
        self._dark_ticks += round(float(info.get("dark_time", 0.0)) / TICK_S)
        self._ticks_done += n
        self.stats["ticks"] += n

    def _catch_up(self) -> None:
        """Faithful mode: bring the world up to the wall clock, in whole ticks."""
        if self.config.faithful:
            due = int((time.monotonic() - self._t0) / TICK_S)
            self._advance(due - self._ticks_done)

    def _restart(self) -> None:
        """A reset of the robot's processor: motors stopped, counters cleared (the world stays)."""
        self._catch_up()
        self.held = (0, 0)
        self.env.enc_l = self.env.enc_r = 0
        self.frame[18] = self.frame[19] = 0
        self.frame[16] = self.frame[17] = 0

    # ---- the protocol ------------------------------------------------------
    def answer(self, line: bytes) -> bytes:
        """The reply (with CR LF) to one command line (without its CR)."""
        self.stats["commands"] += 1
        text = line.decode("ascii", "replace").strip()
        letter = text[:1].upper()
        if not letter.isalpha():
            return b"?,error: no command letter\r\n"
        args = text.split(",")[1:]
        try:
            values = self._do(letter, args)
        except _Error as e:
            return f"{letter.lower()},error: {e}\r\n".encode()
        out = ",".join([letter.lower()] + [str(v) for v in values])
        return out.encode("ascii") + b"\r\n"

    def _ints(self, args, n, lo, hi):
        if len(args) != n:
            raise _Error(f"expected {n} arguments, got {len(args)}")
        try:
            vals = [int(a) for a in args]
        except ValueError:
            raise _Error(f"arguments must be decimal integers, got {args}") from None
        if any(not lo <= v <= hi for v in vals):
            raise _Error(f"arguments must be in {lo}..{hi}, got {vals}")
        return vals

    def _do(self, letter: str, args: list[str]) -> list:
        self._catch_up()
        f = self.frame
        if letter == "B":
            return [VERSION[0].decode(), VERSION[1].decode()]
        if letter == "D":
            left, right = self._ints(args, 2, -SPEED_LIMIT, SPEED_LIMIT)
            self.held = (left, right)
            return []
        if letter == "E":
            self._ints(args, 0, 0, 0)
            return f[16:18]
        if letter == "G":
            left, right = self._ints(args, 2, COUNTER_MIN, COUNTER_MAX)
            self.env.enc_l, self.env.enc_r = left, right
            f[18], f[19] = left, right
            return []
        if letter == "H":
            self._ints(args, 0, 0, 0)
            return f[18:20]
        if letter == "N":
            self._ints(args, 0, 0, 0)
            return f[8:16]
        if letter == "O":
            self._ints(args, 0, 0, 0)
            return f[0:8]
        if letter == "L":
            number, action = self._ints(args, 2, 0, 2)
            if number > 1:
                raise _Error(f"LED {number}: the base has LEDs 0 and 1")
            self.leds[number] = (1 - self.leds[number]) if action == 2 else action
            return []
        if letter == "T":
            return self._turret(args)
        raise _Error(f"command {letter} is not simulated")

    def _turret(self, args: list[str]) -> list:
        if not args or args[0] != str(SIM_TURRET):
            raise _Error(f"no turret {args[0] if args else '(none)'} (the simulator's is {SIM_TURRET})")
        sub = args[1].upper() if len(args) > 1 else ""
        rest = args[2:]
        head = [SIM_TURRET, sub.lower()]
        if sub == "K":
            return head + ["wall" if self.config.faithful else "virtual"]
        if sub == "C":
            return head + [self._ticks_done]
        if sub == "W":
            # until an absolute tick, so that a command tried again does not wait twice
            (until,) = self._ints(rest, 1, 0, COUNTER_MAX)
            if self.config.faithful:
                raise _Error("the clock is the wall clock: wait on your own")
            n = until - self._ticks_done
            if self.config.latency and n > 0:
                time.sleep(n * TICK_S)
            self._advance(n)
            return head + [self._ticks_done]
        if sub == "R":
            (seed,) = self._ints(rest, 1, -1, 2 ** 63 - 1)
            self._reset_world(None if seed < 0 else seed)
            return head
        if sub == "I":
            # the env's info as key=value fields; the per-step bumps and dark time as running
            # totals (collisions, dark_ticks), so that reading twice changes nothing
            fields = [f"dark_ticks={self._dark_ticks}"]
            for k, v in self._info.items():
                if k in ("bumps", "dark_time"):
                    continue
                if isinstance(v, (tuple, list)):
                    v = ";".join(repr(float(x)) for x in v)
                elif isinstance(v, bool):
                    v = "True" if v else "False"
                elif isinstance(v, (int, float)):
                    v = repr(v)
                else:
                    v = str(v).replace(",", "_").replace("=", "_").replace(";", "_")
                fields.append(f"{k}={v}")
            return head + fields
        raise _Error(f"turret {SIM_TURRET} knows K, C, W, R, I; got {sub or '(nothing)'}")

    # ---- one exchange on the line, with the faults and the latency model ----
    def exchange(self, line: bytes) -> bytes:
        """What goes back on the line for one received command line (maybe nothing)."""
        self.received += 1
        cfg = self.config
        if cfg.silent_after is not None and self.received > cfg.silent_after:
            return b""
        # the simulator's turret stands for an observer (a tracker over the arena), not for
        # the robot's line: its bytes take no line time
        line_time = cfg.latency and not line.upper().startswith(b"T,%d," % SIM_TURRET)
        if line_time:  # the command's bytes arrive over the line (its CR included)
            time.sleep(line_seconds(len(line) + 1, cfg.baud))
        fault = cfg.faults.get(self.received)
        if fault == "reset":
            self.stats["faults"] += 1
            self._restart()
            return BANNER
        reply = self.answer(line)
        if fault:
            self.stats["faults"] += 1
            if fault == "drop":
                return b""
            if fault == "garbage":
                reply = b"\x00\xff\x13#%\r\n" + b"zq,1,\xfe\r\n" + reply
            elif fault == "corrupt":
                digits = [k for k, c in enumerate(reply) if 48 <= c <= 57]
                if digits:
                    k = digits[len(digits) // 2]
                    reply = reply[:k] + b"x" + reply[k + 1:]
                else:
                    reply = reply[:1] + b",x" + reply[1:]
            elif fault == "truncate":
                reply = reply[:max(1, len(reply) // 2)]
        if line_time:
            time.sleep(line_seconds(len(reply), cfg.baud))
        return reply

    # ---- serving a line ------------------------------------------------------
    def serve_fd(self, fd: int, stop: threading.Event, deadline: float | None = None,
                 write_fd: int | None = None) -> None:
        """Answer the commands that arrive on ``fd`` until ``stop`` is set, the deadline
        (time.monotonic()) passes, or the other end closes."""
        wfd = fd if write_fd is None else write_fd
        buf = b""
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            ready, _, _ = select.select([fd], [], [], 0.05)
            if not ready:
                continue
            try:
                chunk = os.read(fd, 1024)
            except OSError:  # the pty's other side went away
                return
            if not chunk:
                return
            buf += chunk
            while b"\r" in buf:
                line, _, buf = buf.partition(b"\r")
                line = line.strip(b"\n\x00 ")
                if not line:
                    continue
                out = self.exchange(line)
                if out:
                    _write_all(wfd, out)
            if len(buf) > MAX_LINE:
                buf = b""

    def serve_tcp(self, port: int, host: str = "127.0.0.1", stop: threading.Event | None = None,
                  deadline: float | None = None, ready: threading.Event | None = None,
                  bound: list | None = None) -> None:
        """Serve one host at a time on ``host:port`` (loopback only) until stopped."""
        if not ipaddress.ip_address(socket.gethostbyname(host)).is_loopback:
            raise ValueError(f"the simulated robot serves loopback addresses only, not {host}")
        stop = stop or threading.Event()
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as srv:
            srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            srv.bind((host, port))
            srv.listen(1)
            srv.settimeout(0.1)
            if bound is not None:
                bound.append(srv.getsockname()[1])
            if ready is not None:
                ready.set()
            while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
                try:
                    conn, _ = srv.accept()
                except socket.timeout:
                    continue
                with conn:
                    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self.serve_fd(conn.fileno(), stop, deadline)


def _write_all(fd: int, data: bytes) -> None:
    while data:
        n = os.write(fd, data)
        data = data[n:]


def open_pty() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path) of a new pseudo-terminal in raw mode.

    The caller keeps the slave fd open while serving, so that a host closing
    and reopening the path does not end the line."""
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


class ServerThread:
    """A server running in a thread (for tests and tools): ``with ServerThread(...) as s: s.url``.

    ``pty=True``: on a pseudo-terminal (``s.path``, ``s.url`` a serial URL);
    else on TCP 127.0.0.1 (``port`` 0: any free one).  It stops on exit, or
    by itself after ``max_seconds``.
    """

    def __init__(self, server: KheperaServer, *, pty: bool = True, port: int = 0,
                 max_seconds: float | None = 600.0):
        self.server = server
        self.pty = pty
        self.stop = threading.Event()
        self.deadline = None if max_seconds is None else time.monotonic() + max_seconds
        self._fds = ()
        if pty:
            master, slave, path = open_pty()
            self._fds = (master, slave)
            self.path = path
            self.url = f"serial://{path}?baud={server.config.baud}"
            target, kw = server.serve_fd, {"fd": master, "stop": self.stop, "deadline": self.deadline}
        else:
            self._ready = threading.Event()
            self._bound: list = []
            target, kw = server.serve_tcp, {"port": port, "stop": self.stop, "deadline": self.deadline,
                                            "ready": self._ready, "bound": self._bound}
        self.thread = threading.Thread(target=target, kwargs=kw, daemon=True, name="kserver")

    def __enter__(self) -> "ServerThread":
        self.thread.start()
        if not self.pty:
            if not self._ready.wait(10.0):
                raise RuntimeError("the simulated robot's TCP server did not start")
            self.port = self._bound[0]
            self.url = f"tcp://127.0.0.1:{self.port}"
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(5.0)
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass
