"""Checkpoints: a JSON-able state dict written atomically with a checksum and a format version.

The file is one header line, ``cgps-checkpoint <version> <length> <sha256>``,
then ``length`` bytes of JSON (the state).  Writing goes to a temporary file
in the same directory, which is flushed, fsync'ed and then renamed over the
old checkpoint (``os.replace`` is atomic), so a crash while writing leaves
the old checkpoint intact.  Reading refuses, with a ``CheckpointError`` that
says which, a file that is missing, not a checkpoint, of another format
version, truncated, or corrupted (checksum mismatch).

What goes in the state is the caller's: ``Population.state_dict()``, random
generator states (``rng_state``), counters, an environment's state...
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: The magic word that starts every checkpoint file.
MAGIC = b"cgps-checkpoint"
#: The version of the file layout this module writes and reads.
FORMAT_VERSION = 1


class CheckpointError(Exception):
    """A checkpoint that cannot be used: the message says why (missing, truncated, ...)."""


def _default(o: Any) -> Any:
    # numpy scalars and arrays are common in states: store them as plain JSON
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"checkpoint state must be JSON-able; {type(o).__name__} is not")


def encode(state: dict[str, Any]) -> bytes:
    """The bytes of a checkpoint file holding ``state``."""
    if not isinstance(state, dict):
        raise TypeError(f"checkpoint state must be a dict, got {type(state).__name__}")
    payload = json.dumps(state, default=_default, separators=(",", ":"), allow_nan=True).encode()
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
        state = json.loads(payload)
    except ValueError as e:  # pragma: no cover - the checksum matched what we wrote
        raise CheckpointError(f"{name} is corrupted: {e}") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{name} is corrupted: the state is not a dict")
    return state


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> None:
    """Write ``state`` (a JSON-able dict) to ``path`` atomically.

    numpy scalars and arrays are stored as plain numbers and lists.
    """
    data = encode(state)
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a platform without directory fds
        return
    try:
        os.fsync(dfd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dfd)


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The state saved in ``path``; CheckpointError if missing, truncated, corrupted or incompatible."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {os.fspath(path)} does not exist") from None
    except OSError as e:
        raise CheckpointError(f"checkpoint {os.fspath(path)} cannot be read: {e.strerror}") from None
    return decode(data, f"checkpoint {os.fspath(path)}")


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The full state of ``rng`` (JSON-able), for ``rng_from_state``."""
    return rng.bit_generator.state


def rng_from_state(state: dict[str, Any]) -> np.random.Generator:
    """A generator in exactly the state ``rng_state`` recorded (same bit generator kind)."""
    try:
        kind = getattr(np.random, state["bit_generator"])
        bg = kind()
        bg.state = state
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise CheckpointError(f"bad random generator state: {e}") from None
    return np.random.Generator(bg)
