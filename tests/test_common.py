"""cgps.common: the JSON codec, the atomic writer, configurations as data."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field

import numpy as np
import pytest

from cgps import common
from cgps.common import ConfigError, from_dict, override, to_dict
from cgps.gp.population import GPConfig


@dataclass(frozen=True)
class Inner:
    contact_pain: float = 20.0
    """pain of a contact"""
    steps: int = 3
    on: bool = False
    span: tuple[int, int] = (1, 2)


@dataclass(frozen=True)
class Outer:
    name: str = "avoid"
    gp: GPConfig = field(default_factory=GPConfig)
    avoid: Inner = field(default_factory=Inner)
    other: Inner | None = None
    prims: tuple[str, ...] = ("a", "b")
    limit: int | None = None


def test_json_takes_numpy_and_tuples_and_nan():
    text = common.dumps({"a": np.int64(3), "b": np.float32(0.5), "c": np.arange(3), "d": (1, 2),
                         "e": np.bool_(True), "f": math.nan, "g": math.inf})
    back = common.loads(text)
    assert back["a"] == 3 and back["b"] == 0.5 and back["c"] == [0, 1, 2] and back["d"] == [1, 2]
    assert back["e"] is True and math.isnan(back["f"]) and back["g"] == math.inf


def test_json_refuses_what_it_cannot_write():
    with pytest.raises(TypeError, match="object"):
        common.dumps({"x": object()})


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path):
    p = tmp_path / "f.json"
    common.atomic_write(p, "one")
    common.atomic_write(p, b"two")
    assert p.read_text() == "two"
    assert sorted(os.listdir(tmp_path)) == ["f.json"]


def test_stale_temp_of_a_killed_writer_is_cleaned(tmp_path):
    p = tmp_path / "f.ckpt"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = tmp_path / f".f.ckpt.{dead}.0123abcd.tmp"
    stale.write_text("half")
    live = tmp_path / f".f.ckpt.{os.getpid()}.0123abcd.tmp"  # a live writer's: kept
    live.write_text("in progress")
    other = tmp_path / ".g.ckpt.1.0123abcd.tmp"  # another file's: kept
    other.write_text("x")
    common.atomic_write(p, "new")
    assert not stale.exists() and live.exists() and other.exists() and p.read_text() == "new"


def test_atomic_write_failure_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "f"
    p.write_text("old")

    def boom(*a):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        common.atomic_write(p, "new")
    assert p.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["f"]


def test_writable_problems(tmp_path):
    assert common.writable_file_problem(tmp_path / "x") is None
    assert "does not exist" in common.writable_file_problem(tmp_path / "no" / "x")
    assert "is a directory" in common.writable_file_problem(tmp_path)
    (tmp_path / "f").write_text("")
    assert "not a directory" in common.writable_file_problem(tmp_path / "f" / "x")
    assert common.writable_dir_problem(tmp_path / "a" / "b") is None
    assert "not a directory" in common.writable_dir_problem(tmp_path / "f")
    assert "not a directory" in common.writable_dir_problem(tmp_path / "f" / "sub")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_read_only_directory_is_a_problem(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert "not writable" in common.writable_file_problem(ro / "x")
        assert "not writable" in common.writable_dir_problem(ro / "out")
    finally:
        ro.chmod(0o700)


def test_to_dict_from_dict_round_trip_exactly():
    cfg = Outer(gp=GPConfig(size=24, p_mutation=0.1 + 0.2), avoid=Inner(contact_pain=1 / 3, span=(3, 9)),
                other=Inner(on=True), prims=("x",), limit=7)
    d = to_dict(cfg)
    assert common.loads(common.dumps(d)) == d
    back = from_dict(Outer, common.loads(common.dumps(d)))
    assert back == cfg and isinstance(back.gp.init_length, tuple) and back.avoid.span == (3, 9)
    assert from_dict(Outer, {}) == Outer()


def test_from_dict_refuses_unknown_names_listing_valid_ones():
    with pytest.raises(ConfigError) as e:
        from_dict(Outer, {"avoid": {"contact_pian": 3}})
    msg = str(e.value)
    assert "avoid.contact_pian" in msg and "avoid.contact_pain" in msg and "\n" not in msg


@pytest.mark.parametrize("d, word", [({"avoid": {"steps": 1.5}}, "avoid.steps"),
                                     ({"avoid": {"steps": True}}, "avoid.steps"),
                                     ({"avoid": {"on": 1}}, "avoid.on"),
                                     ({"avoid": 3}, "avoid"),
                                     ({"name": None}, "name"),
                                     ({"gp": {"size": 2}}, "size")])
def test_from_dict_refuses_wrong_types(d, word):
    with pytest.raises(ConfigError, match=word):
        from_dict(Outer, d)


def test_override_parses_by_field_type():
    cfg = override(Outer(), ["gp.size=36", "avoid.contact_pain=40", "avoid.on=true",
                             "avoid.span=2,5", "prims=a,b,c", "limit=none", "other.steps=9",
                             "gp.backend=interp"])
    assert cfg.gp.size == 36 and cfg.avoid.contact_pain == 40.0 and isinstance(cfg.avoid.contact_pain, float)
    assert cfg.avoid.on is True and cfg.avoid.span == (2, 5) and cfg.prims == ("a", "b", "c")
    assert cfg.limit is None and cfg.other == Inner(steps=9) and cfg.gp.backend == "interp"
    assert Outer().gp.size == 36 and Outer().avoid.contact_pain == 20.0  # the original is untouched


@pytest.mark.parametrize("a, word", [("gp.sise=3", "valid: gp.size"), ("nope=1", "valid: name"),
                                     ("gp.size=3.5", "integer"), ("gp.size=x", "integer"),
                                     ("avoid.on=maybe", "true or false"), ("gp=3", "section"),
                                     ("gp.size", "NAME=VALUE"), ("gp.size=2", "size must be"),
                                     ("avoid.span=1", "2 comma-separated"), ("name.x=1", "no fields"),
                                     ("avoid.contact_pain=1e", "number")])
def test_override_refuses_with_one_line(a, word):
    with pytest.raises(ConfigError, match=word) as e:
        override(Outer(), [a])
    assert "\n" not in str(e.value)


def test_field_names_are_the_leaves():
    names = common.field_names(Outer)
    assert "gp.size" in names and "avoid.contact_pain" in names and "other.steps" in names
    assert "gp" not in names and "avoid" not in names


def test_load_config_json_and_toml(tmp_path):
    cfg = Outer(avoid=Inner(contact_pain=0.1))
    j = tmp_path / "results.json"
    common.write_json(j, {"task": "avoid", "config": to_dict(cfg)})
    assert from_dict(Outer, common.load_config(j)) == cfg
    t = tmp_path / "c.toml"
    t.write_text('name = "dark"\n[gp]\nsize = 24\n[avoid]\ncontact_pain = 0.1\nspan = [2, 3]\n')
    assert from_dict(Outer, common.load_config(t)) == Outer(name="dark", gp=GPConfig(size=24),
                                                            avoid=Inner(contact_pain=0.1, span=(2, 3)))


@pytest.mark.parametrize("content, word", [("{", "not valid JSON"), ("[1]", "table"),
                                           (None, "does not exist"), ("dir", "not a regular file")])
def test_load_config_errors(tmp_path, content, word):
    p = tmp_path / "c.json"
    if content == "dir":
        p.mkdir()
    elif content is not None:
        p.write_text(content)
    with pytest.raises(ConfigError, match=word):
        common.load_config(p)
    bad = tmp_path / "c.toml"
    bad.write_text("a = [")
    with pytest.raises(ConfigError, match="TOML"):
        common.load_config(bad)


def test_gpconfig_generic_dict_is_its_own():
    """The generic to_dict writes what GPConfig.to_dict writes: one format of a config."""
    g = GPConfig(size=20, init_length=(2, 9))
    assert to_dict(g) == g.to_dict()
    assert from_dict(GPConfig, g.to_dict()) == g == dataclasses.replace(g)
