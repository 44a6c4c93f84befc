"""Helpers below every layer: one JSON codec, one atomic writer, configurations as data.

This module imports nothing from cgps's layers (tests/test_layers.py checks
it), so the machine, the GP engine, the robot, the bench and the command
line all use the same three things:

- ``dumps``/``loads``: JSON that takes numpy scalars and arrays, tuples and
  dataclasses, with NaN and infinities allowed (Python's JSON dialect).
- ``atomic_write``: a temporary file in the target's directory, fsync'ed and
  renamed over the target, so a reader sees the old file or the new one,
  never half of one; the temporary files of earlier writes that were killed
  are removed.
- ``to_dict``/``from_dict``/``override``/``load_config``: a configuration
  is a tree of frozen dataclasses; it is written out as a nested dict,
  read back exactly, changed by ``section.field=value`` assignments typed
  by the fields, and loaded from a ``results.json`` (its ``config`` key) or
  a TOML file.  Every mistake is a ``ConfigError`` of one line.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import types
import typing
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np


class ConfigError(ValueError):
    """A configuration that cannot be used: one line saying which setting and why."""


# ---- JSON ---------------------------------------------------------------------
def to_jsonable(o: Any) -> Any:
    """``o`` as plain JSON types: numpy scalars and arrays, tuples and dataclasses converted."""
    if isinstance(o, dict):
        return {str(k) if not isinstance(k, str) else k: to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return to_dict(o)
    if isinstance(o, Path):
        return str(o)
    return o


def dumps(obj: Any, *, indent: int | None = None, compact: bool = False,
          fallback: Callable[[Any], Any] | None = None) -> str:
    """JSON text of ``obj`` (numpy values, tuples and dataclasses allowed; NaN written as NaN).

    Any other type is a TypeError, or ``fallback(value)`` when given (e.g. ``repr``
    for a report that must be written whatever it holds).
    """
    def default(o: Any) -> Any:
        j = to_jsonable(o)
        if j is o:
            if fallback is not None:
                return fallback(o)
            raise TypeError(f"{type(o).__name__} is not JSON-able")
        return j
    seps = (",", ":") if compact else None
    return json.dumps(obj, default=default, indent=indent, separators=seps, allow_nan=True)


def loads(text: str | bytes) -> Any:
    """The value of JSON text (what ``dumps`` wrote)."""
    return json.loads(text)


# ---- files ------------------------------------------------------------------
def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return pid > 0 and not isinstance(pid, bool)
    return True


def _temp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")


def clean_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that killed writes of ``path`` left behind; returns them.

    A temporary file carries its writer's process id, so one whose writer is
    gone is stale, and one of a live writer (another process writing the same
    file now) is left alone.
    """
    path = Path(path)
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.(\d+)\.[0-9a-f]{{8}}\.tmp$")
    removed = []
    try:
        names = os.listdir(path.parent if str(path.parent) else ".")
    except OSError:
        return removed
    for name in names:
        m = pattern.match(name)
        if m and not _pid_alive(int(m.group(1))):
            stale = path.with_name(name)
            try:
                stale.unlink()
                removed.append(stale)
            except OSError:
                pass
    return removed


def atomic_write(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename); returns the path.

    The directory must exist.  A crash at any moment leaves the old file or
    the new one, complete; the temporary files of earlier killed writes are
    removed first.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode()
    clean_stale_temps(path)
    tmp = _temp_name(path)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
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
        dfd = os.open(path.parent if str(path.parent) else ".", os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a platform without directory fds
        return path
    try:
        os.fsync(dfd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dfd)
    return path


def write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 1,
               fallback: Callable[[Any], Any] | None = None) -> Path:
    """``obj`` as JSON text at ``path``, written atomically (parents made); see ``dumps``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, dumps(obj, indent=indent, fallback=fallback) + "\n")


def writable_file_problem(path: str | os.PathLike) -> str | None:
    """Why a file cannot be written at ``path`` (None if it can), without writing anything.

    The parent directory must exist and be a writable directory, and the
    path itself must not be a directory (nor anything but a regular file).
    """
    p = Path(path)
    if str(path) == "":
        return "the path is empty"
    if p.is_dir():
        return f"{path} is a directory, not a file"
    if p.exists() and not p.is_file():
        return f"{path} is not a regular file"
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        return f"the directory {parent} does not exist"
    if not parent.is_dir():
        return f"{parent} is not a directory"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"the directory {parent} is not writable"
    if p.exists() and not os.access(p, os.W_OK):
        # rename over a read-only file works, but the user marked it read-only
        return f"{path} is not writable"
    return None


def writable_dir_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be used as an output directory (None if it can; it may be made)."""
    p = Path(path)
    if str(path) == "":
        return "the path is empty"
    if p.exists():
        if not p.is_dir():
            return f"{path} exists and is not a directory"
        if not os.access(p, os.W_OK | os.X_OK):
            return f"the directory {path} is not writable"
        return None
    # the nearest existing ancestor must be a writable directory (parents are made)
    q = p.parent
    while not q.exists() and q != q.parent:
        q = q.parent
    if not q.is_dir():
        return f"{q} is not a directory, so {path} cannot be made"
    if not os.access(q, os.W_OK | os.X_OK):
        return f"the directory {q} is not writable, so {path} cannot be made"
    return None


# ---- configurations as data -------------------------------------------------
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_optional(tp: Any) -> tuple[bool, Any]:
    """(whether None is allowed, the type without None)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) < len(typing.get_args(tp)):
            return True, (args[0] if len(args) == 1 else typing.Union[tuple(args)])
    return False, tp


def _dataclass_of(tp: Any) -> type | None:
    _, inner = _is_optional(tp)
    return inner if isinstance(inner, type) and dataclasses.is_dataclass(inner) else None


def to_dict(cfg: Any) -> dict[str, Any]:
    """A frozen dataclass tree as a nested JSON-able dict (tuples become lists)."""
    if not (dataclasses.is_dataclass(cfg) and not isinstance(cfg, type)):
        raise TypeError(f"to_dict takes a dataclass instance, got {type(cfg).__name__}")
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        out[f.name] = to_dict(v) if dataclasses.is_dataclass(v) and not isinstance(v, type) \
            else to_jsonable(v)
    return out


def field_names(cls: type, prefix: str = "") -> list[str]:
    """The dotted names of every setting of a config class (leaves of the tree)."""
    names = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        sub = _dataclass_of(hints[f.name])
        if sub is not None:
            names += field_names(sub, f"{prefix}{f.name}.")
        else:
            names.append(prefix + f.name)
    return names


def _valid_list(cls: type, prefix: str = "") -> str:
    return ", ".join(field_names(cls, prefix))


def _coerce(value: Any, tp: Any, name: str) -> Any:
    """``value`` (from JSON or TOML) as the field type ``tp``; ConfigError if it is not one."""
    optional, tp = _is_optional(tp)
    if value is None:
        if optional:
            return None
        raise ConfigError(f"{name} cannot be None")
    sub = _dataclass_of(tp)
    if sub is not None:
        if dataclasses.is_dataclass(value) and isinstance(value, sub):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{name} must be a table of settings, got {type(value).__name__}")
        return from_dict(sub, value, prefix=f"{name}.")
    origin = typing.get_origin(tp)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{name} must be a list, got {type(value).__name__}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{name}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{name} must have {len(args)} items, got {len(value)}")
        return tuple(_coerce(v, a, f"{name}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if tp is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise ConfigError(f"{name} must be true or false, got {value!r}")
    if tp is int:
        if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
            return int(value)
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
            return float(value)
        raise ConfigError(f"{name} must be a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{name} must be a string, got {value!r}")
    return value  # a type this helper does not know: taken as given


def from_dict(cls: type, d: dict[str, Any], *, prefix: str = "") -> Any:
    """The config ``to_dict`` wrote (exactly); missing fields take their defaults.

    Unknown names are refused with a ConfigError that lists the valid ones;
    a value of the wrong type is refused naming the field.
    """
    if not isinstance(d, dict):
        raise ConfigError(f"{prefix.rstrip('.') or cls.__name__} must be a table of settings, "
                          f"got {type(d).__name__}")
    hints = _hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = [k for k in d if k not in known]
    if unknown:
        raise ConfigError(f"unknown setting {prefix}{unknown[0]}; valid: {_valid_list(cls, prefix)}")
    kw = {k: _coerce(v, hints[k], prefix + k) for k, v in d.items()}
    try:
        return cls(**kw)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{prefix.rstrip('.') or cls.__name__}: {e}") from None


_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}


def parse_value(text: str, tp: Any, name: str) -> Any:
    """The text of a ``--set`` value as the field type ``tp``."""
    optional, inner = _is_optional(tp)
    s = text.strip()
    if optional and s.lower() in ("none", "null"):
        return None
    if _dataclass_of(inner) is not None:
        raise ConfigError(f"{name} is a section, not a setting; set its fields "
                          f"({_valid_list(_dataclass_of(inner), name + '.')})")
    origin = typing.get_origin(inner)
    if origin is tuple:
        if s.startswith("["):
            try:
                items = loads(s)
            except ValueError:
                raise ConfigError(f"{name}: {text!r} is not a list") from None
        else:
            items = [] if not s else [x.strip() for x in s.split(",")]
        args = typing.get_args(inner)
        elems = [args[0]] * len(items) if len(args) == 2 and args[1] is Ellipsis else list(args)
        if len(elems) != len(items):
            raise ConfigError(f"{name} takes {len(elems)} comma-separated values, got {len(items)}")
        return tuple(v if not isinstance(v, str) else parse_value(v, t, f"{name}[{i}]")
                     for i, (v, t) in enumerate(zip(items, elems)))
    if inner is bool:
        if s.lower() in _TRUE:
            return True
        if s.lower() in _FALSE:
            return False
        raise ConfigError(f"{name} must be true or false, got {text!r}")
    if inner is int:
        if re.fullmatch(r"[+-]?[0-9]+", s):
            return int(s)
        raise ConfigError(f"{name} must be an integer, got {text!r}")
    if inner is float:
        try:
            if not re.fullmatch(r"[0-9eE.+\-a-zA-Z]+", s):
                raise ValueError
            return float(s)
        except ValueError:
            raise ConfigError(f"{name} must be a number, got {text!r}") from None
    return text


def override(cfg: Any, assignments: Iterable[str]) -> Any:
    """A copy of the dataclass tree ``cfg`` with ``name=value`` assignments applied in order.

    ``name`` is dotted (``gp.size``, ``avoid.contact_pain``); the value is
    parsed by the field's type (int, float, bool, str, tuples as ``a,b``,
    ``none`` for optional fields).  A section that is None is made from its
    class's defaults before its field is set.  Unknown names are refused
    with a ConfigError listing the valid ones.
    """
    for a in assignments:
        name, eq, text = a.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ConfigError(f"--set takes NAME=VALUE, got {a!r}")
        cfg = _assign(cfg, name.split("."), text, "")
    return cfg


def _assign(cfg: Any, parts: Sequence[str], text: str, prefix: str) -> Any:
    cls = type(cfg)
    hints = _hints(cls)
    head = parts[0]
    if head not in hints or head not in {f.name for f in dataclasses.fields(cls)}:
        raise ConfigError(f"unknown setting {prefix}{'.'.join(parts)}; valid: {_valid_list(cls, prefix)}")
    tp = hints[head]
    name = prefix + head
    if len(parts) == 1:
        value = parse_value(text, tp, name)
    else:
        sub = _dataclass_of(tp)
        if sub is None:
            raise ConfigError(f"unknown setting {prefix}{'.'.join(parts)}; {name} has no fields")
        current = getattr(cfg, head)
        if current is None:
            current = sub()
        value = _assign(current, parts[1:], text, name + ".")
    try:
        return dataclasses.replace(cfg, **{head: value})
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{name}={text}: {e}") from None


#: The largest config file read (a results.json holds every run's figures too).
MAX_CONFIG_BYTES = 64 << 20


def load_config(path: str | os.PathLike) -> dict[str, Any]:
    """The settings in a config file: a ``results.json`` (its ``config`` key) or a TOML file.

    Returns the nested dict (give it to ``from_dict``); ConfigError if the
    file cannot be read or parsed.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {path} " + ("is not a regular file" if p.exists()
                                                    else "does not exist"))
    try:
        if p.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"config file {path} is larger than {MAX_CONFIG_BYTES >> 20} MiB")
        raw = p.read_bytes()
    except OSError as e:
        raise ConfigError(f"cannot read config file {path}: {e.strerror}") from None
    if p.suffix.lower() == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib  # type: ignore[no-redef]
            except ImportError:
                raise ConfigError("reading TOML needs Python 3.11 or the tomli package") from None
        try:
            d = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as e:
            raise ConfigError(f"config file {path} is not valid TOML: {e}") from None
        except RecursionError:
            raise ConfigError(f"config file {path} is nested too deeply") from None
    else:
        try:
            d = loads(raw)
        except (UnicodeDecodeError, ValueError) as e:
            raise ConfigError(f"config file {path} is not valid JSON: {str(e).splitlines()[0]}") from None
        except RecursionError:
            raise ConfigError(f"config file {path} is nested too deeply") from None
    if not isinstance(d, dict):
        raise ConfigError(f"config file {path} does not hold a table of settings")
    if "config" in d and isinstance(d["config"], dict):
        d = d["config"]
    return d
