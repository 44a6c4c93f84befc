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
    with pytest.raises(CheckpointError, match="is a directory"):
        load_checkpoint(d)


def test_overwrites_keep_one_file(tmp_path):
    path = tmp_path / "run.ckpt"
    for i in range(5):
        save_checkpoint(path, {"i": i})
    assert load_checkpoint(path) == {"i": 4}
    assert os.listdir(tmp_path) == ["run.ckpt"]


# ---- issue 15: a checkpoint from someone else is refused or loaded, never obeyed ----------
def _pop_state(size=4, backend="numpy"):
    rng = np.random.default_rng(2)
    pop = Population(2, 1, GPConfig(size=size, backend=backend), rng)
    for _ in range(6):
        pop.tournament(lambda ind: float(len(ind.program)), rng)
    pop.select(rng)  # a prefetch in the state
    return pop.state_dict()


def _write_raw(path, state):
    path.write_bytes(C.encode(state))  # a valid checksum over whatever the state is
    return path


def test_a_bit_generator_name_is_never_looked_up_on_numpy(tmp_path, monkeypatch):
    """Today's main calls getattr(np.random, name)(): 'test' ran numpy's test suite."""
    called = []
    monkeypatch.setattr(np.random, "test", lambda *a, **k: called.append(1), raising=False)
    for name in ("test", "seed", "default_rng", "__class__", 3, None):
        with pytest.raises(CheckpointError, match="bit_generator"):
            C.rng_from_state({"bit_generator": name, "state": {}})
    assert called == []


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["config"].__setitem__("size", 10**9), "state.config"),
    (lambda d: d["individuals"][0].__setitem__("words", [2**70]), "state.individuals[0].words[0]"),
    (lambda d: d["individuals"][0].__setitem__("words", [1.9]), "state.individuals[0].words[0]"),
    (lambda d: d["individuals"][0].__setitem__("words", [True]), "state.individuals[0].words[0]"),
    (lambda d: d["individuals"][0].__setitem__("words", ["5"]), "state.individuals[0].words[0]"),
    (lambda d: d["individuals"][0].__setitem__("words", []), "state.individuals[0].words"),
    (lambda d: d["individuals"][0].__setitem__("words", [8 << 10]), "state.individuals[0].words[0]"),
    (lambda d: d.__setitem__("tournaments", -1), "state.tournaments"),
    (lambda d: d.__setitem__("individuals", {"a": 1}), "state.individuals"),
    (lambda d: d.__setitem__("config", [1]), "state.config"),
    (lambda d: d["individuals"].pop(), "state.individuals"),
    (lambda d: d["prefetch"].__setitem__("indices", [0, 1, 2, 99]), "state.prefetch.indices"),
    (lambda d: d["prefetch"].__setitem__("u", [0.5] * 8), "state.prefetch.u"),
    (lambda d: d.__setitem__("n_inputs", 9), "state.n_inputs"),
    (lambda d: d.pop("next_id"), "state.next_id"),
    (lambda d: d.__setitem__("next_id", 0), "state.next_id"),
    (lambda d: d.__setitem__("extra", 0), "state.extra"),
    (lambda d: d["individuals"][1].__setitem__("id", d["individuals"][0]["id"]), "state.individuals"),
    (lambda d: d["individuals"][0].__setitem__("fitness", "1"), "state.individuals[0].fitness"),
    (lambda d: d["config"].__setitem__("backend", "os.system"), "state.config"),
])
def test_population_states_are_validated_field_by_field(tmp_path, mutate, field):
    d = _pop_state()
    mutate(d)
    p = _write_raw(tmp_path / "c", d)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(p, C.POPULATION_STATE)
    msg = str(e.value)
    assert f"field {field}" in msg and "\n" not in msg


def test_a_sound_population_state_passes_and_loads(tmp_path):
    d = _pop_state()
    p = _write_raw(tmp_path / "c", d)
    assert Population.from_state_dict(load_checkpoint(p, C.POPULATION_STATE)).state_dict() == d


def test_only_regular_files_are_read(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(CheckpointError, match="not a regular file"):  # did hang on today's main
        load_checkpoint(fifo)
    with pytest.raises(CheckpointError, match="not a regular file"):
        load_checkpoint("/dev/zero")


def test_size_limit(tmp_path, monkeypatch):
    p = tmp_path / "big"
    save_checkpoint(p, {"x": "y" * 5000})
    monkeypatch.setattr(C, "MAX_BYTES", 1000)
    with pytest.raises(CheckpointError, match="more than the 1000"):
        C.read_limited(p, limit=C.MAX_BYTES)


def test_stale_temporary_files_are_cleaned_by_the_next_save(tmp_path):
    path = tmp_path / "run.ckpt"
    (tmp_path / ".run.ckpt.999999999.deadbeef.tmp").write_bytes(b"half a checkpoint")
    save_checkpoint(path, {"i": 1})
    assert os.listdir(tmp_path) == ["run.ckpt"]


def test_fitter_states_are_validated(tmp_path):
    from cgps.gp.fit import Fitter
    X = np.arange(20, dtype=np.int32).reshape(10, 2)
    y = X[:, 0].astype(np.int64) * 2
    f = Fitter(X, y, seed=1, config=GPConfig(size=8, backend="numpy"))
    for _ in range(10):
        f.step()
    d = f.state_dict()
    validate_ok = C.validate(d, C.FITTER_STATE)
    assert validate_ok is None
    for mutate, field in [(lambda s: s.__setitem__("evaluations", -3), "state.evaluations"),
                          (lambda s: s["rng"].__setitem__("bit_generator", "test"), "state.rng"),
                          (lambda s: s.__setitem__("populations", []), "state.populations"),
                          (lambda s: s.__setitem__("history", [[1, -1.0]]), "state.history[0][1]"),
                          (lambda s: s.__setitem__("data_sha256", "x"), "state.data_sha256")]:
        s = f.state_dict()
        mutate(s)
        with pytest.raises(CheckpointError, match=rf"field {__import__('re').escape(field)}"):
            C.validate(s, C.FITTER_STATE)


def test_kill_9_while_writing_leaves_a_whole_file_and_no_temp_after_the_next_save(tmp_path):
    """kill -9 at random moments of a writer (real processes): the old or the new file, whole;
    the temporary file a killed write leaves is removed by the next save (9 of 30 stayed before)."""
    import signal
    import subprocess
    import sys
    import time
    path = tmp_path / "run.ckpt"
    save_checkpoint(path, {"i": -1, "pad": ""})
    code = ("import sys; from cgps.gp.checkpoint import save_checkpoint\n"
            "i = 0\n"
            "while True:\n"
            "    save_checkpoint(sys.argv[1], {'i': i, 'pad': 'x' * 4_000_000}); i += 1\n")
    rng = np.random.default_rng(0)
    for trial in range(4):
        p = subprocess.Popen([sys.executable, "-c", code, str(path)])
        time.sleep(0.4 + 0.3 * rng.random())
        p.send_signal(signal.SIGKILL)
        p.wait()
        state = load_checkpoint(path)  # whole: the checksum holds
        assert isinstance(state["i"], int)
    save_checkpoint(path, {"i": "last"})
    assert os.listdir(tmp_path) == ["run.ckpt"] and load_checkpoint(path) == {"i": "last"}
