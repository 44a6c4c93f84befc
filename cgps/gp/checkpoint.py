"""Checkpoints: a JSON-able state dict written atomically with a checksum and a format version.

The file is one header line, ``cgps-checkpoint <version> <length> <sha256>``,
then ``length`` bytes of JSON (the state).  Writing goes through
``cgps.common.atomic_write`` (a temporary file in the same directory,
fsync'ed and renamed over the old checkpoint), so a crash while writing
leaves the old checkpoint intact.  Reading refuses, with a
``CheckpointError`` that says which, a file that is missing, not a regular
file, too large, not a checkpoint, of another format version, truncated, or
corrupted (checksum mismatch).

A checksum only says the file is the one written, not that its writer was
friendly: ``load_checkpoint(path, schema)`` then checks the state field by
field against a schema (types, bounds on sizes, lengths and indices, names
from fixed lists) and names the first field that breaks it.  The schemas of
the GP engine's states are here (``POPULATION_STATE``, ``FITTER_STATE``);
the controller's is built from them by its caller.

What goes in the state is the caller's: ``Population.state_dict()``, random
generator states (``rng_state``), counters, an environment's state...
"""

from __future__ import annotations

import hashlib
import math
import os
import stat
from typing import Any, Callable, Sequence

import numpy as np

from ..common import atomic_write, dumps, loads
from ..machine import isa

#: The magic word that starts every checkpoint file.
MAGIC = b"cgps-checkpoint"
#: The version of the file layout this module writes and reads.
FORMAT_VERSION = 1
#: The largest checkpoint read (a controller's five populations of 256-instruction
#: programs take about 1 MiB; a fitting run's, a few).
MAX_BYTES = 256 << 20
#: The largest population a checkpoint may hold (Table 1's is 36; GPConfig's bound).
MAX_POPULATION = 100_000
#: The random bit generators a checkpoint may name (numpy's; never looked up by a name from the file).
BIT_GENERATORS = {"PCG64": np.random.PCG64, "PCG64DXSM": np.random.PCG64DXSM,
                  "MT19937": np.random.MT19937, "Philox": np.random.Philox, "SFC64": np.random.SFC64}


class CheckpointError(Exception):
    """A checkpoint that cannot be used: the message says why (missing, truncated, ...)."""


def encode(state: dict[str, Any]) -> bytes:
    """The bytes of a checkpoint file holding ``state``."""
    if not isinstance(state, dict):
        raise TypeError(f"checkpoint state must be a dict, got {type(state).__name__}")
    try:
        payload = dumps(state, compact=True).encode()
    except TypeError as e:
        raise TypeError(f"checkpoint state must be JSON-able; {e}") from None
    digest = hashlib.sha256(payload).hexdigest()
    header = b"%s %d %d %s\n" % (MAGIC, FORMAT_VERSION, len(payload), digest.encode())
    return header + payload


def decode(data: bytes, name: str = "checkpoint") -> dict[str, Any]:
    """The state in the bytes of a checkpoint file; CheckpointError if they are not a sound one."""
    nl = data.find(b"\n")
    if nl < 0:
        if data and MAGIC.startswith(data[:len(MAGIC)]):  # a prefix of the magic, or the magic itself
            raise CheckpointError(f"{name} is truncated: its header line is incomplete")
        raise CheckpointError(f"{name} is not a cgps checkpoint (no {MAGIC.decode()} header)")
    fields = data[:nl].split(b" ")
    if fields[0] != MAGIC:
        raise CheckpointError(f"{name} is not a cgps checkpoint (no {MAGIC.decode()} header)")
    try:
        version = int(fields[1])
    except (IndexError, ValueError):
        raise CheckpointError(f"{name} is corrupted: its header line is malformed") from None
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{name} has format version {version}, which this cgps does not read "
                              f"(it reads version {FORMAT_VERSION})")
    try:
        _, _, length_s, digest_s = fields
        length = int(length_s)
        digest = digest_s.decode("ascii")
        if length < 0 or len(digest) != 64:
            raise ValueError
    except (ValueError, UnicodeDecodeError):
        raise CheckpointError(f"{name} is corrupted: its header line is malformed") from None
    payload = data[nl + 1:]
    if len(payload) < length:
        raise CheckpointError(f"{name} is truncated: {len(payload)} of {length} bytes of state")
    if len(payload) > length:
        raise CheckpointError(f"{name} is corrupted: {len(payload) - length} bytes after the state")
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CheckpointError(f"{name} is corrupted: checksum mismatch")
    try:
        state = loads(payload)
    except (ValueError, UnicodeDecodeError) as e:  # a checksum over bytes that are not JSON
        raise CheckpointError(f"{name} is not a JSON state: {str(e).splitlines()[0]}") from None
    except RecursionError:
        raise CheckpointError(f"{name} is refused: the state is nested too deeply") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{name} is corrupted: the state is not a dict")
    return state


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> None:
    """Write ``state`` (a JSON-able dict) to ``path`` atomically.

    numpy scalars and arrays are stored as plain numbers and lists.
    """
    atomic_write(path, encode(state))


def read_limited(path: str | os.PathLike, what: str = "checkpoint", limit: int = MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; CheckpointError otherwise.

    The file is opened without blocking and checked on its descriptor, so a
    FIFO, a device (/dev/zero) or a directory is refused without being read.
    """
    name = f"{what} {os.fspath(path)}"
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise CheckpointError(f"{name} does not exist") from None
    except IsADirectoryError:
        raise CheckpointError(f"{name} is a directory, not a file") from None
    except OSError as e:
        raise CheckpointError(f"{name} cannot be read: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise CheckpointError(f"{name} is a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise CheckpointError(f"{name} is not a regular file")
        if st.st_size > limit:
            raise CheckpointError(f"{name} is {st.st_size} bytes, more than the {limit} a {what} may have")
        chunks, total = [], 0
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            total += len(b)
            if total > limit:
                raise CheckpointError(f"{name} grew past the {limit} bytes a {what} may have")
            chunks.append(b)
        return b"".join(chunks)
    except OSError as e:
        raise CheckpointError(f"{name} cannot be read: {e.strerror}") from None
    finally:
        os.close(fd)


def load_checkpoint(path: str | os.PathLike, schema: "Schema | None" = None) -> dict[str, Any]:
    """The state saved in ``path``; CheckpointError if missing, truncated, corrupted or incompatible.

    With ``schema`` the state is validated against it after the checksum
    (``validate``): a state that breaks it is refused naming the field.
    """
    name = f"checkpoint {os.fspath(path)}"
    state = decode(read_limited(path), name)
    if schema is not None:
        validate(state, schema, name)
    return state


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The full state of ``rng`` (JSON-able), for ``rng_from_state``."""
    return rng.bit_generator.state


def rng_from_state(state: dict[str, Any]) -> np.random.Generator:
    """A generator in exactly the state ``rng_state`` recorded (same bit generator kind).

    The kind is one of BIT_GENERATORS: a name from the file is looked up in
    that fixed table, never on a module.
    """
    if not isinstance(state, dict):
        raise CheckpointError(f"bad random generator state: a dict expected, got {type(state).__name__}")
    kind = BIT_GENERATORS.get(state.get("bit_generator")) if isinstance(state.get("bit_generator"), str) else None
    if kind is None:
        raise CheckpointError(f"bad random generator state: bit_generator {state.get('bit_generator')!r} "
                              f"is not one of {', '.join(BIT_GENERATORS)}")
    try:
        bg = kind()
        bg.state = state
    except (KeyError, TypeError, ValueError, OverflowError, IndexError) as e:
        raise CheckpointError(f"bad random generator state: {type(e).__name__}: {e}") from None
    return np.random.Generator(bg)


# ---- schemas ------------------------------------------------------------------
class Schema:
    """What a value in a state must be; ``check(value, where)`` raises _Bad naming the field."""

    def check(self, v: Any, where: str) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class _Bad(Exception):
    def __init__(self, where: str, why: str):
        super().__init__(f"field {where}: {why}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


class Int(Schema):
    """An integer (never a bool or a float) in [lo, hi]."""

    def __init__(self, lo: int | None = None, hi: int | None = None):
        self.lo, self.hi = lo, hi

    def check(self, v, where):
        if not _is_int(v):
            raise _Bad(where, f"an integer expected, got {_show(v)}")
        if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
            raise _Bad(where, f"{v} is outside {self.lo if self.lo is not None else '-inf'}.."
                              f"{self.hi if self.hi is not None else 'inf'}")


class Float(Schema):
    """A number (int or float, never a bool); ``finite``: no NaN or infinity; bounds inclusive."""

    def __init__(self, lo: float | None = None, hi: float | None = None, *, finite: bool = False):
        self.lo, self.hi, self.finite = lo, hi, finite

    def check(self, v, where):
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise _Bad(where, f"a number expected, got {_show(v)}")
        if _is_int(v) and abs(v) > 2**1023:
            raise _Bad(where, "the number is too large")
        if self.finite and not math.isfinite(v):
            raise _Bad(where, f"a finite number expected, got {v}")
        if v == v and ((self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi)):
            raise _Bad(where, f"{v} is outside [{self.lo}, {self.hi}]")


class Str(Schema):
    """A string, one of ``choices`` if given, at most ``max_len`` characters."""

    def __init__(self, choices: Sequence[str] | None = None, max_len: int = 4096):
        self.choices, self.max_len = choices, max_len

    def check(self, v, where):
        if not isinstance(v, str):
            raise _Bad(where, f"a string expected, got {_show(v)}")
        if len(v) > self.max_len:
            raise _Bad(where, f"a string of {len(v)} characters (at most {self.max_len})")
        if self.choices is not None and v not in self.choices:
            raise _Bad(where, f"{v!r} is not one of {', '.join(map(str, self.choices))}")


class Bool(Schema):
    def check(self, v, where):
        if not isinstance(v, bool):
            raise _Bad(where, f"true or false expected, got {_show(v)}")


class Const(Schema):
    def __init__(self, value: Any):
        self.value = value

    def check(self, v, where):
        if v != self.value or type(v) is not type(self.value):
            raise _Bad(where, f"{self.value!r} expected, got {_show(v)}")


class Optional(Schema):
    """None or ``inner``."""

    def __init__(self, inner: Schema):
        self.inner = inner

    def check(self, v, where):
        if v is not None:
            self.inner.check(v, where)


class List(Schema):
    """A list of ``item``, its length in [min_len, max_len]."""

    def __init__(self, item: Schema, min_len: int = 0, max_len: int = 1 << 24):
        self.item, self.min_len, self.max_len = item, min_len, max_len

    def check(self, v, where):
        if not isinstance(v, list):
            raise _Bad(where, f"a list expected, got {_show(v)}")
        if not self.min_len <= len(v) <= self.max_len:
            raise _Bad(where, f"a list of {len(v)} items, {self.min_len} to {self.max_len} expected")
        for i, x in enumerate(v):
            self.item.check(x, f"{where}[{i}]")


class Tuple(Schema):
    """A list of fixed length whose items have a schema each."""

    def __init__(self, *items: Schema):
        self.items = items

    def check(self, v, where):
        if not isinstance(v, list) or len(v) != len(self.items):
            raise _Bad(where, f"a list of {len(self.items)} items expected, got {_show(v)}")
        for i, (x, s) in enumerate(zip(v, self.items)):
            s.check(x, f"{where}[{i}]")


class Dict(Schema):
    """A dict with exactly these fields (``optional`` ones may be missing; ``extra``: others allowed).

    ``then(value, where)`` runs after the fields pass, for rules that tie
    fields together (an index below a size); it raises ``_Bad`` via ``fail``.
    """

    def __init__(self, fields: dict[str, Schema], *, optional: Sequence[str] = (), extra: bool = False,
                 then: Callable[[dict, str], None] | None = None):
        self.fields, self.optional, self.extra, self.then = fields, set(optional), extra, then

    def check(self, v, where):
        if not isinstance(v, dict):
            raise _Bad(where, f"a dict expected, got {_show(v)}")
        for k, s in self.fields.items():
            if k not in v:
                if k in self.optional:
                    continue
                raise _Bad(f"{where}.{k}", "missing")
            s.check(v[k], f"{where}.{k}")
        if not self.extra:
            unknown = [k for k in v if k not in self.fields]
            if unknown:
                raise _Bad(f"{where}.{unknown[0]}", "not a field of this state")
        if self.then is not None:
            self.then(v, where)


class AnyDict(Schema):
    """A dict whose content another layer checks (an environment's state); keys are strings."""

    def check(self, v, where):
        if not isinstance(v, dict):
            raise _Bad(where, f"a dict expected, got {_show(v)}")


class Custom(Schema):
    """A value checked by a function that raises ValueError/TypeError with the reason."""

    def __init__(self, fn: Callable[[Any], Any]):
        self.fn = fn

    def check(self, v, where):
        try:
            self.fn(v)
        except CheckpointError as e:
            raise _Bad(where, str(e)) from None
        except (ValueError, TypeError, KeyError, OverflowError) as e:
            raise _Bad(where, str(e).splitlines()[0] if str(e) else type(e).__name__) from None


def fail(where: str, why: str) -> None:
    """Refuse the field ``where`` of a state (for ``Dict(then=...)`` rules)."""
    raise _Bad(where, why)


def _show(v: Any) -> str:
    r = repr(v)
    return f"{type(v).__name__} {r[:40] + '...' if len(r) > 40 else r}"


def validate(state: Any, schema: Schema, name: str = "checkpoint") -> None:
    """CheckpointError naming the first field of ``state`` that breaks ``schema``."""
    try:
        schema.check(state, "state")
    except _Bad as e:
        raise CheckpointError(f"{name} is refused: {e}") from None
    except RecursionError:
        raise CheckpointError(f"{name} is refused: the state is nested too deeply") from None


def _gp_config(d: Any) -> None:
    from .population import GPConfig  # the population's own rules, at check time

    cfg = GPConfig.from_dict(d)
    if cfg.size > MAX_POPULATION:
        raise ValueError(f"size {cfg.size} exceeds {MAX_POPULATION}")


def _rng(d: Any) -> None:
    rng_from_state(d)


#: A random generator's state (rng_state); the kind from BIT_GENERATORS, the rest checked by numpy.
RNG_STATE = Custom(_rng)
def _word(w: Any) -> None:
    if not _is_int(w):
        raise TypeError(f"an instruction word must be an integer, got {_show(w)}")
    why = isa.word_error(w)
    if why:
        raise ValueError(f"word {w}: {why}")


def _sha256_hex(s: Any) -> None:
    if not (isinstance(s, str) and len(s) == 64 and all(c in "0123456789abcdef" for c in s)):
        raise ValueError(f"a sha256 in hex expected, got {_show(s)}")


#: One instruction word: an integer that isa accepts.
WORD = Custom(_word)
#: A program: 1 to 256 words.
WORDS = List(WORD, 1, isa.MAX_LENGTH)
#: A fitness or an error: any number, NaN and infinities included.
NUMBER = Float()
#: A count: a non-negative integer below 2**62.
COUNT = Int(0, 2**62)


def _population_rules(d: dict, where: str) -> None:
    size = d["config"].get("size", 36)
    if len(d["individuals"]) != size:
        fail(f"{where}.individuals", f"{len(d['individuals'])} individuals, config.size is {size}")
    ids = [e["id"] for e in d["individuals"]]
    if len(set(ids)) != len(ids):
        fail(f"{where}.individuals", "two individuals share an id")
    if max(ids) >= d["next_id"]:
        fail(f"{where}.next_id", f"{d['next_id']} is not above every id (the largest is {max(ids)})")
    pf = d["prefetch"]
    if pf is not None:
        idx = pf["indices"]
        if len(set(idx)) != 4 or max(idx) >= size:
            fail(f"{where}.prefetch.indices", f"4 distinct positions below {size} expected, got {idx}")


#: ``Population.state_dict()``.
POPULATION_STATE = Dict({
    "kind": Const("cgps.Population"),
    "version": Const(1),
    "n_inputs": Int(1, isa.N_REGISTERS),
    "n_outputs": Int(1, isa.N_REGISTERS),
    "config": Custom(_gp_config),
    "tournaments": COUNT,
    "next_id": COUNT,
    "prefetch": Optional(Dict({"indices": List(Int(0, MAX_POPULATION), 4, 4),
                               "u": List(Float(0.0, 1.0, finite=True), 9, 9)})),
    "individuals": List(Dict({"words": WORDS, "fitness": Optional(NUMBER), "id": COUNT,
                              "born": COUNT, "parents": List(COUNT, 0, 2)}, optional=("parents",)),
                        4, MAX_POPULATION),
}, then=_population_rules)


def _fitter_rules(d: dict, where: str) -> None:
    n = d["n_populations"]
    for k in ("last_improved", "pop_best", "populations"):
        if len(d[k]) not in (n, 0) or (k == "populations" and len(d[k]) != n):
            fail(f"{where}.{k}", f"{len(d[k])} items, n_populations is {n}")
    for i, p in enumerate(d["populations"]):
        if p["n_outputs"] != 1:
            fail(f"{where}.populations[{i}].n_outputs", "a fitting run's programs have one output")


#: The names of the errors ``cgps.gp.fit`` knows (a checkpoint of a custom error names it too).
ERROR_NAME = Str(max_len=200)

#: ``Fitter.state_dict()`` (cgps.gp.fit).
FITTER_STATE = Dict({
    "kind": Const("cgps.Fitter"),
    "data_sha256": Custom(_sha256_hex),
    "error": ERROR_NAME,
    "seed": Optional(Int(0, 2**128)),
    "n_populations": Int(1, 1024),
    "restart_after": Optional(Int(1, 2**62)),
    "migrate_every": Int(1, 2**62),
    "config": Custom(_gp_config),
    "rng": RNG_STATE,
    "tournaments": COUNT,
    "evaluations": COUNT,
    "restarts": COUNT,
    "best_error": Float(0.0),
    "best_program": Optional(WORDS),
    "history": List(Tuple(COUNT, Float(0.0))),
    "last_improved": List(COUNT),
    "pop_best": List(Float(0.0)),
    "populations": List(POPULATION_STATE, 1, 1024),
}, then=_fitter_rules)
