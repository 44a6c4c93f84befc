"""The Khepera I/II serial protocol over pyserial: commands, replies, resynchronisation, retries.

Sources (what this module relies on):

- K-Team, "Khepera User Manual", version 5.02 (1999), the chapter on the
  serial communication protocol and its command list: the host sends an
  ASCII command letter, then its comma-separated decimal arguments, ended by
  a carriage return; the robot answers with the same letter in lower case,
  its values comma-separated, ended by CR LF.  The line runs 8 data bits,
  no parity, 2 stop bits, at 9600 baud by default, 19200 or 38400 selectable
  (the robot's mode setting).  The commands used here:
  B (software version: ``b,bios,protocol``), D (set speeds, pulses per 10 ms),
  E (read speeds), G (set the position counters), H (read the position
  counters), L (LED number, action: 0 off, 1 on, 2 toggle), N (8 proximity
  readings 0..1023), O (8 ambient readings 0..1023).  Any other command is
  reachable raw (``Khepera.command``/``Khepera.raw``).
- The manual's motor chapter: a speed unit is one encoder pulse (0.08 mm)
  per 10 ms, 8 mm/s; the counters count pulses.
- RoadNarrows' Khepera II Python interface (KheCmdBase.py, 2005), read as a
  second witness of the same reply formats (``b,bios,protocol``; ``e,l,r``).

Not given by the sources we read, so chosen here and configurable: the text of
the banner the robot prints when it (re)starts (RESET_BANNER matches a line
naming Khepera, BIOS or K-Team), and the timeouts.

A reply is accepted only if it is exactly the expected letter and the
expected number of decimal integers in their range; anything else is
resynchronised past or retried, and after ``retries`` attempts the error
names the command and what came back.  A malformed or truncated reply never
becomes a number.
"""

from __future__ import annotations

import re
import time
from typing import Callable, Sequence
from urllib.parse import parse_qs, urlparse

# --- the line (Khepera User Manual 5.02, serial protocol) ---------------------
#: Baud rates the robot's mode setting selects (9600 the default).
BAUD_RATES = (9600, 19200, 38400)
DEFAULT_BAUD = 9600
BYTESIZE, PARITY, STOPBITS = 8, "N", 2
#: Bits a byte takes on the line at 8N2: a start bit, 8 data bits, 2 stop bits.
BITS_PER_BYTE = 1 + BYTESIZE + STOPBITS
#: A command ends with a carriage return, a reply with CR LF.
COMMAND_END = b"\r"
REPLY_END = b"\r\n"
#: Infrared sensors (8) and the range of their 10-bit readings.
N_IR = 8
IR_MIN, IR_MAX = 0, 1023
#: The speed a D command can ask for, in pulses per 10 ms (one byte, signed).
SPEED_LIMIT = 127
#: The position counters are 32-bit signed.
COUNTER_MIN, COUNTER_MAX = -(2 ** 31), 2 ** 31 - 1
#: The base's user LEDs and the L command's actions.
LEDS = (0, 1)
LED_OFF, LED_ON, LED_TOGGLE = 0, 1, 2

# --- our choices ---------------------------------------------------------------
#: A line longer than this is noise, not a reply (the longest of the robot's,
#: N or O, is ``n`` + 8 x ``,1023`` + CR LF = 43 bytes; the simulator turret's
#: info, about 300).
MAX_LINE = 1024
#: A line that is the robot announcing a (re)start.  The manual we relied on
#: does not give its text; a line naming the robot or its BIOS is taken as one.
RESET_BANNER = re.compile(rb"khepera|bios|k-team", re.IGNORECASE)
#: Seconds to wait for one reply (each attempt).
DEFAULT_TIMEOUT_S = 0.5
#: Attempts after the first before a command fails.
DEFAULT_RETRIES = 3

_INT = re.compile(rb"[+-]?[0-9]{1,10}\Z")


class RobotError(Exception):
    """The robot did not do what a command asked (base class of the driver's errors)."""


class ProtocolError(RobotError):
    """A reply that is not the one the command expects (named, with what came back)."""


class RobotNotAnswering(RobotError):
    """No valid reply after all the attempts: the robot stopped answering."""


class RobotReset(RobotError):
    """The robot announced a (re)start: its motors stopped and its counters were cleared."""


def line_seconds(n_bytes: int, baud: int) -> float:
    """Time ``n_bytes`` take on the line at ``baud`` (8N2: 11 bits a byte)."""
    return n_bytes * BITS_PER_BYTE / baud


def open_line(url: str, timeout: float = 0.05):
    """A pyserial port for ``url``.

    ``serial:///dev/ttyUSB0?baud=38400`` (or a bare device path) opens a serial
    port at 8N2; ``tcp://HOST:PORT`` a TCP connection (a serial-to-network
    bridge, or ``cgps serve-sim``), through pyserial's ``socket://``.
    ``timeout`` is the port's read timeout (the driver keeps its own deadline).
    """
    try:
        import serial  # pyserial: the optional extra "robot"
    except ImportError:
        raise ValueError("talking to a robot needs pyserial: pip install 'cgps[robot]'") from None

    u = urlparse(url)
    query = {k: v[-1] for k, v in parse_qs(u.query).items()}
    unknown = set(query) - {"baud"}
    if unknown:
        raise ValueError(f"{url}: unknown option(s) {', '.join(sorted(unknown))} (known: baud)")
    if u.scheme == "tcp":
        if not u.hostname or not u.port:
            raise ValueError(f"{url}: a tcp URL is tcp://HOST:PORT")
        return serial.serial_for_url(f"socket://{u.hostname}:{u.port}", timeout=timeout)
    if u.scheme in ("serial", ""):
        path = u.path if u.scheme else url.split("?")[0]
        if not path:
            raise ValueError(f"{url}: a serial URL is serial:///dev/DEVICE[?baud=9600]")
        try:
            baud = int(query.get("baud", DEFAULT_BAUD))
        except ValueError:
            raise ValueError(f"{url}: baud must be one of {BAUD_RATES}") from None
        if baud not in BAUD_RATES:
            raise ValueError(f"{url}: baud must be one of {BAUD_RATES}, got {baud}")
        return serial.Serial(path, baudrate=baud, bytesize=BYTESIZE, parity=PARITY,
                             stopbits=STOPBITS, timeout=timeout)
    raise ValueError(f"{url}: the robot's URL is serial:///dev/DEVICE[?baud=N] or tcp://HOST:PORT")


def format_command(letter: str, *args: int | str) -> bytes:
    """``D,5,-5`` + CR for ``("D", 5, -5)``."""
    if len(letter) != 1 or not letter.isalpha():
        raise ValueError(f"a command is one letter, got {letter!r}")
    fields = [letter.upper()] + [str(int(a)) if not isinstance(a, str) else a for a in args]
    text = ",".join(fields)
    if any(c in text for c in "\r\n"):
        raise ValueError(f"a command's arguments hold no line ends: {text!r}")
    return text.encode("ascii") + COMMAND_END


def parse_ints(command: str, reply: bytes, n: int | None, lo: int | None = None,
               hi: int | None = None) -> list[int]:
    """The integers of a reply line (without its CR LF) to ``command``; ProtocolError if malformed.

    ``n``: how many values (None: any number); ``lo``/``hi``: their range.
    """
    letter = command[0].lower().encode()
    parts = reply.split(b",")
    if parts[0] != letter:
        raise ProtocolError(f"{command}: expected a reply starting {letter.decode()!r}, got {reply!r}")
    fields = parts[1:]
    if n is not None and len(fields) != n:
        raise ProtocolError(f"{command}: expected {n} values, got {len(fields)} in {reply!r}")
    out = []
    for f in fields:
        if not _INT.match(f):
            raise ProtocolError(f"{command}: {f!r} is not a decimal integer in {reply!r}")
        v = int(f)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ProtocolError(f"{command}: {v} is outside {lo}..{hi} in {reply!r}")
        out.append(v)
    return out


class Khepera:
    """A Khepera I or II on a serial line (or anything that speaks its protocol).

    ``line``: a pyserial port (``open_line``) or anything with ``write``,
    ``read``, ``in_waiting`` and ``reset_input_buffer``.  ``timeout``: seconds
    for each reply; ``retries``: further attempts after a bad or missing reply.
    ``on_reset``: called (with no argument) when the robot announces a restart,
    before the command under way is tried again; it may send commands.

    Every command is idempotent (speeds and counters are set, not stepped), so
    trying again is safe.  ``stats`` counts what the line did.
    """

    def __init__(self, line, *, timeout: float = DEFAULT_TIMEOUT_S, retries: int = DEFAULT_RETRIES,
                 on_reset: Callable[[], None] | None = None):
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0 s, got {timeout}")
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        self.line = line
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.on_reset = on_reset
        self._in_reset = False
        self._buf = b""
        self.stats = {"commands": 0, "retries": 0, "timeouts": 0, "bad_replies": 0,
                      "skipped_lines": 0, "resets": 0, "bytes_out": 0, "bytes_in": 0}

    @classmethod
    def open(cls, url: str, **kw) -> "Khepera":
        return cls(open_line(url), **kw)

    def close(self) -> None:
        self.line.close()

    # ---- the exchange ----------------------------------------------------
    def command(self, letter: str, *args: int | str, n: int | None = None,
                lo: int | None = None, hi: int | None = None) -> list[int]:
        """Send one command, return the integers of its reply (checked: ``n`` values in lo..hi)."""
        data = format_command(letter, *args)
        name = data[:-1].decode()
        return self._exchange(name, data, lambda reply: parse_ints(name, reply, n, lo, hi))

    def raw(self, text: str) -> bytes:
        """Send a command line as it is (CR added); return its reply line (letter checked, CR LF cut)."""
        data = text.encode("ascii") + COMMAND_END
        if not text or not text[0].isalpha() or any(c in text for c in "\r\n"):
            raise ValueError(f"a command line starts with its letter and holds no line end: {text!r}")
        letter = text[0].lower().encode()

        def check(reply: bytes) -> bytes:
            if reply[:1] != letter or (len(reply) > 1 and reply[1:2] != b","):
                raise ProtocolError(f"{text}: expected a reply starting {letter.decode()!r}, got {reply!r}")
            return reply
        return self._exchange(text, data, check)

    def _exchange(self, name: str, data: bytes, parse):
        self.stats["commands"] += 1
        last = "nothing"
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats["retries"] += 1
            self._resync()
            self.line.write(data)
            self.stats["bytes_out"] += len(data)
            try:
                reply = self._read_reply(name, data[:1].lower())
            except RobotReset:
                self.stats["resets"] += 1
                last = "a reset banner"
                if self.on_reset is not None and not self._in_reset:
                    self._in_reset = True
                    try:
                        self.on_reset()
                    finally:
                        self._in_reset = False
                continue
            if reply is None:
                self.stats["timeouts"] += 1
                last = f"no complete reply within {self.timeout:g} s"
                continue
            try:
                return parse(reply)
            except ProtocolError as e:
                self.stats["bad_replies"] += 1
                last = str(e)
        if last.startswith("no complete reply"):
            raise RobotNotAnswering(f"{name}: the robot stopped answering "
                                    f"({self.retries + 1} attempts, {last})")
        raise ProtocolError(f"{name}: no valid reply in {self.retries + 1} attempts; last: {last}")

    def _resync(self) -> None:
        """Forget whatever came before: a late reply or noise must not answer this command."""
        self._buf = b""
        try:
            self.line.reset_input_buffer()
        except Exception:  # a line that cannot flush: the letter check still guards
            pass

    def _read_reply(self, name: str, letter: bytes) -> bytes | None:
        """The next line that starts with the reply's letter (noise skipped); None on timeout.

        Raises RobotReset on a reset banner.  A line that starts with the
        letter but is malformed is returned, for the caller to reject.
        """
        deadline = time.monotonic() + self.timeout
        while True:
            while REPLY_END not in self._buf:
                if len(self._buf) > MAX_LINE:
                    self._buf = self._buf[-2:]  # a runaway line: noise
                    self.stats["skipped_lines"] += 1
                if time.monotonic() >= deadline:
                    return None
                chunk = self.line.read(max(1, min(self.line.in_waiting, MAX_LINE)))
                if chunk:
                    self.stats["bytes_in"] += len(chunk)
                    self._buf += chunk
            line, _, self._buf = self._buf.partition(REPLY_END)
            line = line.lstrip(b"\r\n\x00")
            if line[:1] == letter and (len(line) == 1 or line[1:2] == b","):
                return line  # (a reply may name the robot: B's does)
            if RESET_BANNER.search(line):
                raise RobotReset(f"{name}: the robot restarted ({line!r})")
            self.stats["skipped_lines"] += 1  # noise, a stale reply: not this command's

    # ---- the commands (Khepera User Manual 5.02) ---------------------------
    def version(self) -> tuple[str, str]:
        """B: (BIOS version, protocol version) as the robot writes them."""
        reply = self.raw("B")
        parts = reply.decode("ascii", "replace").split(",")
        if len(parts) != 3:
            raise ProtocolError(f"B: expected 'b,bios,protocol', got {reply!r}")
        return parts[1], parts[2]

    def set_speed(self, left: int, right: int) -> None:
        """D: hold the wheel speeds, in pulses per 10 ms (8 mm/s a unit)."""
        for v in (left, right):
            if int(v) != v or not -SPEED_LIMIT <= v <= SPEED_LIMIT:
                raise ValueError(f"D: a speed is an integer in +-{SPEED_LIMIT}, got {v!r}")
        self.command("D", int(left), int(right), n=0)

    def read_speed(self) -> tuple[int, int]:
        """E: the measured wheel speeds, pulses per 10 ms."""
        left, right = self.command("E", n=2, lo=-SPEED_LIMIT, hi=SPEED_LIMIT)
        return left, right

    def set_position(self, left: int, right: int) -> None:
        """G: set the position counters (pulses)."""
        for v in (left, right):
            if int(v) != v or not COUNTER_MIN <= v <= COUNTER_MAX:
                raise ValueError(f"G: a counter is a 32-bit integer, got {v!r}")
        self.command("G", int(left), int(right), n=0)

    def read_position(self) -> tuple[int, int]:
        """H: the position counters (pulses of 0.08 mm)."""
        left, right = self.command("H", n=2, lo=COUNTER_MIN, hi=COUNTER_MAX)
        return left, right

    def proximity(self) -> list[int]:
        """N: the 8 proximity readings, 0..1023 (high = near)."""
        return self.command("N", n=N_IR, lo=IR_MIN, hi=IR_MAX)

    def ambient(self) -> list[int]:
        """O: the 8 ambient light readings, 0..1023 (high = dark)."""
        return self.command("O", n=N_IR, lo=IR_MIN, hi=IR_MAX)

    def led(self, number: int, action: int) -> None:
        """L: LED ``number`` (0 or 1) off (0), on (1) or toggled (2)."""
        if number not in LEDS or action not in (LED_OFF, LED_ON, LED_TOGGLE):
            raise ValueError(f"L: LED 0 or 1, action 0 (off), 1 (on) or 2 (toggle); got {number}, {action}")
        self.command("L", number, action, n=0)

    def turret(self, turret_id: int, *fields: int | str) -> list[str]:
        """T: a message to an extension turret; the fields of its answer after ``t,id``."""
        text = ",".join(["T", str(int(turret_id))] + [str(f) for f in fields])
        reply = self.raw(text).decode("ascii", "replace").split(",")
        if len(reply) < 2 or reply[1] != str(int(turret_id)):
            raise ProtocolError(f"{text}: expected 't,{turret_id},...', got {','.join(reply)!r}")
        return reply[2:]

