"""Checkpoints: round trip, atomic writes, and refusal of damaged or incompatible files."""

import os

import numpy as np
import pytest

from cgps.gp import checkpoint as C
from cgps.gp.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from cgps.gp.population import GPConfig, Population


def _state():
    rng = np.random.default_rng(1)
    pop = Population(2, 1, GPConfig(backend="numpy"), rng)
    for _ in range(20):
        pop.tournament(lambda ind: float(len(ind.program)), rng)
    return {"population": pop.state_dict(), "rng": C.rng_state(rng), "counter": 20,
            "values": [1.5, -0.0, None, float("-inf"), 2**70], "env": {"pose": [0.1, 0.2, 3.0]}}


def test_round_trip(tmp_path):
    state = _state()
    path = tmp_path / "run.ckpt"
    save_checkpoint(path, state)
    back = load_checkpoint(path)
    assert back == state
    pop = Population.from_state_dict(back["population"])
    assert pop.state_dict() == state["population"]
    assert [f.name for f in tmp_path.iterdir()] == ["run.ckpt"]  # no temporary file left


def test_numpy_values_are_stored_as_plain_json(tmp_path):
    path = tmp_path / "c"
    save_checkpoint(path, {"a": np.int64(3), "b": np.float32(0.5), "c": np.arange(3), "d": np.bool_(True)})
    assert load_checkpoint(path) == {"a": 3, "b": 0.5, "c": [0, 1, 2], "d": True}
    with pytest.raises(TypeError, match="JSON-able"):
        save_checkpoint(path, {"a": object()})
    with pytest.raises(TypeError, match="dict"):
        save_checkpoint(path, [1, 2])
    assert load_checkpoint(path)["a"] == 3  # a refused write leaves the old file


def test_rng_state_resumes_exactly():
    rng = np.random.default_rng(5)
    rng.random(7)
    again = C.rng_from_state(C.rng_state(rng))
    assert np.array_equal(rng.random(100), again.random(100))
    mt = np.random.Generator(np.random.MT19937(3))
    assert C.rng_from_state(C.rng_state(mt)).integers(0, 1000, 5).tolist() == mt.integers(0, 1000, 5).tolist()
    with pytest.raises(CheckpointError, match="random generator"):
        C.rng_from_state({"bit_generator": "NoSuchGenerator"})


def test_a_crash_while_writing_leaves_the_old_checkpoint(tmp_path, monkeypatch):
    path = tmp_path / "run.ckpt"
    save_checkpoint(path, {"generation": 1})

    def crash(fd):
        raise OSError("disk on fire")

    monkeypatch.setattr(C.os, "fsync", crash)
    with pytest.raises(OSError, match="disk on fire"):
        save_checkpoint(path, {"generation": 2})
    monkeypatch.undo()
    assert load_checkpoint(path) == {"generation": 1}
    assert [f.name for f in tmp_path.iterdir()] == ["run.ckpt"]


def test_truncated_files_are_refused(tmp_path):
    data = C.encode(_state())
    path = tmp_path / "t"
    cuts = sorted(set(np.linspace(1, len(data) - 1, 40).astype(int).tolist()) | {10, 40, len(data) - 1})
    for n in cuts:
        path.write_bytes(data[:n])
        with pytest.raises(CheckpointError, match="truncated"):
            load_checkpoint(path)


def test_bit_flips_are_refused(tmp_path):
    data = C.encode(_state())
    path = tmp_path / "f"
    rng = np.random.default_rng(2)
    positions = rng.integers(0, len(data), 60).tolist() + list(range(0, 90, 3))
    for pos in positions:
        bad = bytearray(data)
        bad[pos] ^= 1 << int(rng.integers(0, 8))
        path.write_bytes(bytes(bad))
        with pytest.raises(CheckpointError):
            load_checkpoint(path)
    nl = data.index(b"\n")
    bad = bytearray(data)
    bad[nl + 20] ^= 0x04  # a flip inside the state
    path.write_bytes(bytes(bad))
    with pytest.raises(CheckpointError, match="checksum"):
        load_checkpoint(path)


def test_incompatible_version_is_refused(tmp_path):
    data = C.encode({"a": 1})
    path = tmp_path / "v"
    path.write_bytes(data.replace(b"cgps-checkpoint 1 ", b"cgps-checkpoint 2 ", 1))
    with pytest.raises(CheckpointError, match="format version 2"):
        load_checkpoint(path)


def test_other_files_are_refused(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nothing")
    p = tmp_path / "x.json"
    p.write_text('{"a": 1}\n')
    with pytest.raises(CheckpointError, match="not a cgps checkpoint"):
        load_checkpoint(p)
    p.write_bytes(b"")
    with pytest.raises(CheckpointError, match="not a cgps checkpoint"):
        load_checkpoint(p)
    p.write_bytes(C.encode({"a": 1}) + b"junk")
    with pytest.raises(CheckpointError, match="after the state"):
        load_checkpoint(p)
    body = b'[1, 2]'
    import hashlib
    p.write_bytes(b"cgps-checkpoint 1 %d %s\n" % (len(body), hashlib.sha256(body).hexdigest().encode()) + body)
    with pytest.raises(CheckpointError, match="not a dict"):
        load_checkpoint(p)
    d = tmp_path / "dir"
    d.mkdir()
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(d)


def test_overwrites_keep_one_file(tmp_path):
    path = tmp_path / "run.ckpt"
    for i in range(5):
        save_checkpoint(path, {"i": i})
    assert load_checkpoint(path) == {"i": 4}
    assert os.listdir(tmp_path) == ["run.ckpt"]
