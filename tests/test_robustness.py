"""Hostile input (issue 15): every bad input class gives a clear error, never a crash.

The API probes assert the exception type and that its message is one line;
the CLI probes run ``cgps.cli.main`` in-process and assert exit code 2, one
line on stderr and no traceback (an exception escaping main fails the test
as a crash).  Each class below failed on main before issue 15 (a traceback,
a hang, a silent acceptance, or work done before a path error).
"""

from __future__ import annotations

import json
import os
import socket
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pytest

from cgps import Program
from cgps.cli import main
from cgps.common import dumps
from cgps.gp import checkpoint as C

# ---- the API ----------------------------------------------------------------------

BAD_WORDS = [([1.0], TypeError), ([1.5], TypeError), (["5"], TypeError), ([True], TypeError),
             ([np.bool_(True)], TypeError), ([Decimal(5)], TypeError), ([Fraction(5)], TypeError),
             ([b"\x05"], TypeError), (b"\x05\x00\x00\x00", TypeError), ([None], TypeError),
             (None, TypeError), (5, TypeError), ("5", TypeError), ([np.float64(1)], TypeError),
             (np.array([1.0]), TypeError), (np.array([True]), TypeError), ([2**70], ValueError),
             ([-1], ValueError), ([], ValueError), ([0] * 257, ValueError), ([8 << 10], ValueError),
             ([1 << 23], ValueError), ([[1]], TypeError), (np.zeros((2, 2), np.int64), ValueError)]


@pytest.mark.parametrize("words, exc", BAD_WORDS, ids=[repr(w)[:30] for w, _ in BAD_WORDS])
def test_program_takes_only_integer_words(words, exc):
    with pytest.raises(exc) as e:
        Program(words)
    assert "\n" not in str(e.value)


def test_program_still_takes_ints_of_every_kind():
    assert Program([5, np.int32(5), np.uint64(5)]) == Program(np.array([5, 5, 5], np.uint32))


BAD_TEXT = [(None, TypeError), (5, TypeError), (b"r0 = r0 + 1", TypeError), (["r0 = r0 + 1"], TypeError),
            ("r0 = r0 + \u0661", ValueError),  # Arabic-Indic one
            ("r0 = r0 + \uff11", ValueError),  # fullwidth one
            ("r0 = r0 + \u0967", ValueError),  # Devanagari one
            ("r\u0660 = r0 + 1", ValueError), ("", ValueError), ("r9 = r0 + 1", ValueError)]


@pytest.mark.parametrize("text, exc", BAD_TEXT, ids=[repr(t)[:30] for t, _ in BAD_TEXT])
def test_from_text_takes_only_ascii_text(text, exc):
    with pytest.raises(exc) as e:
        Program.from_text(text)
    assert "\n" not in str(e.value)


def _api_cases():
    from cgps import GPConfig, Population, fit
    X, y = [[1], [2]], [1, 2]
    gp = GPConfig(size=4, backend="interp")
    cases = {}
    for v in (None, 3, "3", 1.5, [1]):
        cases[f"Program.random rng={v!r}"] = (lambda v=v: Program.random(v, length=3), TypeError)
    for v in (3, "3", 1.5, [1]):
        cases[f"Population rng={v!r}"] = (lambda v=v: Population(2, 1, gp, v), TypeError)
    for v in (2**70, True, 3, "36", 36.0):
        cases[f"GPConfig size={v!r}"] = (lambda v=v: GPConfig(size=v), ValueError)
    cases["GPConfig p_mutation=True"] = (lambda: GPConfig(p_mutation=True), ValueError)
    for v in (1.5, "3", True):
        cases[f"fit tournaments={v!r}"] = (lambda v=v: fit(X, y, tournaments=v, progress=False), TypeError)
    for v, exc in ((True, TypeError), ([], TypeError), (-1, ValueError), (1.0, TypeError)):
        cases[f"fit seed={v!r}"] = (lambda v=v: fit(X, y, tournaments=2, seed=v, progress=False), exc)
    cases["load_checkpoint None"] = (lambda: C.load_checkpoint(None), (TypeError, C.CheckpointError))
    return cases


API_CASES = _api_cases()


@pytest.mark.parametrize("name", list(API_CASES))
def test_public_api_refuses_bad_arguments(name):
    f, exc = API_CASES[name]
    with pytest.raises(exc) as e:
        f()
    assert "\n" not in str(e.value)


# ---- the CLI ----------------------------------------------------------------------

def cli(capsys, *argv):
    """Run ``cgps argv`` in-process: (exit code, stdout, stderr); an escaping exception is a crash."""
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_clear(rc, err, word=None):
    assert rc == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "error" in lines[0]
    if word is not None:
        assert word in lines[0], lines[0]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A set of hostile files and paths, made once."""
    d = tmp_path_factory.mktemp("hostile")
    f = {"dir": d, "file": d / "a-file", "missing_dir": d / "nodir" / "r.ckpt",
         "under_file": d / "a-file" / "r.ckpt"}
    f["file"].write_text("x")
    deep = d / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    f["deep"] = deep
    (d / "notjson.json").write_text("{not json")
    f["notjson"] = d / "notjson.json"
    arena_dir = d / "arena_dir.json"
    arena_dir.mkdir()
    f["arena_dir"] = arena_dir
    fifo = d / "fifo"
    os.mkfifo(fifo)
    f["fifo"] = fifo
    csv = d / "data.csv"
    csv.write_text("a,b,y\n1,2,3\n4,5,9\n")
    f["csv"] = csv
    return f


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed again: nothing listens there


CLI_CASES = {
    # -- run: paths it writes, checked before the first evaluation
    "run --checkpoint in a missing directory": (["run", "avoid", "--checkpoint", "{missing_dir}"], "does not exist"),
    "run --checkpoint under a file": (["run", "avoid", "--checkpoint", "{under_file}"], "not a directory"),
    "run --checkpoint is a directory": (["run", "avoid", "--checkpoint", "{dir}"], "directory"),
    "run --live is a file": (["run", "avoid", "--live", "{file}"], "not a directory"),
    "run --live under a file": (["run", "avoid", "--live", "{under_file}"], "not a directory"),
    "run --video is a directory": (["run", "avoid", "--video", "{dir}"], "directory"),
    "run --video in a missing directory": (["run", "avoid", "--video", "{dir}/nodir/v.gif"], "does not exist"),
    "run --seed -1": (["run", "avoid", "--seed", "-1"], "--seed"),
    "run --seed 2**64": (["run", "avoid", "--seed", str(2**64)], "--seed"),
    "run --seed x": (["run", "avoid", "--seed", "x"], "--seed"),
    "run --cycles -1": (["run", "avoid", "--cycles", "-1"], "--cycles"),
    "run --save-every -1": (["run", "avoid", "--save-every", "-1", "--checkpoint", "{dir}/s.ckpt"], "--save-every"),
    "run --save-every without --checkpoint": (["run", "avoid", "--save-every", "5"], "--checkpoint"),
    "run unknown task": (["run", "fly"], "invalid choice"),
    "run unknown option": (["run", "avoid", "--colour"], "unrecognized"),
    "run -q with -v": (["run", "avoid", "-q", "-v"], "contradict"),
    # -- arenas
    "run --arena unknown name": (["run", "avoid", "--arena", "nowhere"], "unknown arena"),
    "run --arena a directory": (["run", "avoid", "--arena", "{arena_dir}"], "directory"),
    "run --arena a FIFO": (["run", "avoid", "--arena", "{fifo}"], "not a regular file"),
    "run --arena nested 100000 deep": (["run", "avoid", "--arena", "{deep}"], "arena"),
    "run --arena not JSON": (["run", "avoid", "--arena", "{notjson}"], "arena"),
    # -- configuration
    "run --set unknown name": (["run", "avoid", "--set", "gp.sise=3"], "valid: "),
    "run --set wrong type": (["run", "avoid", "--set", "gp.size=big"], "integer"),
    "run --set out of range": (["run", "avoid", "--set", "gp.size=2"], "size"),
    "run --set no =": (["run", "avoid", "--set", "gp.size"], "NAME=VALUE"),
    "run --set with a newline": (["run", "avoid", "--set", "gp\nsize=3"], "gp\\nsize"),
    "run --arena with control characters": (["run", "avoid", "--arena", "a\x1b[31mred\rb"], "unknown arena"),
    "run --set a section": (["run", "avoid", "--set", "gp=3"], "section"),
    "run --config missing": (["run", "avoid", "--config", "{dir}/none.toml"], "does not exist"),
    "run --config not JSON": (["run", "avoid", "--config", "{notjson}"], "not valid JSON"),
    "run --config a FIFO": (["run", "avoid", "--config", "{fifo}"], "not a regular file"),
    "run --config nested deep": (["run", "avoid", "--config", "{deep}"], "config"),
    # -- show
    "show a missing checkpoint": (["show", "{dir}/none.ckpt"], "does not exist"),
    "show a text file": (["show", "{file}"], "not a cgps checkpoint"),
    "show a directory": (["show", "{dir}"], "directory"),
    "show a FIFO": (["show", "{fifo}"], "not a regular file"),
    "show /dev/zero": (["show", "/dev/zero"], "not a regular file"),
    "show --seed -1": (["show", "--seed", "-1"], "--seed"),
    "show --cycles -5": (["show", "--cycles", "-5"], "--cycles"),
    # -- replay, export (their checkpoints come through the same loader)
    "replay a missing checkpoint": (["replay", "{dir}/none.ckpt"], "does not exist"),
    "replay /dev/zero": (["replay", "/dev/zero"], "not a regular file"),
    "export a FIFO": (["export", "{fifo}", "--c", "{dir}/x.c"], "not a regular file"),
    # -- demo
    "demo --length 0": (["demo", "--length", "0"], "--length"),
    "demo --length 257": (["demo", "--length", "257"], "--length"),
    "demo --seed -1": (["demo", "--seed", "-1"], "--seed"),
    # -- fit
    "fit --seed -1": (["fit", "{csv}", "--target", "y", "--seed", "-1"], "--seed"),
    "fit --checkpoint in a missing directory": (["fit", "{csv}", "--target", "y", "--checkpoint", "{missing_dir}"],
                                                "does not exist"),
    "fit --tournaments 0": (["fit", "{csv}", "--target", "y", "--tournaments", "0"], "--tournaments"),
    "fit --save-every 0": (["fit", "{csv}", "--target", "y", "--save-every", "0"], "--save-every"),
    "fit a missing CSV": (["fit", "{dir}/none.csv", "--target", "y"], "no such file"),
    "fit a directory as CSV": (["fit", "{dir}", "--target", "y"], "cannot read"),
    "fit no such column": (["fit", "{csv}", "--target", "z"], "no column"),
    "fit --resume without --checkpoint": (["fit", "{csv}", "--target", "y", "--resume"], "--checkpoint"),
    # -- reproduce
    "reproduce --out is a file": (["reproduce", "avoid", "--out", "{file}", "--cycles", "0"], "not a directory"),
    "reproduce --out under a file": (["reproduce", "avoid", "--out", "{under_file}", "--cycles", "0"],
                                     "not a directory"),
    "reproduce --runs 0": (["reproduce", "avoid", "--runs", "0"], "--runs"),
    "reproduce --seed -1": (["reproduce", "avoid", "--seed", "-1"], "--seed"),
    "reproduce --jobs 0": (["reproduce", "avoid", "--jobs", "0"], "--jobs"),
    "reproduce without a task": (["reproduce"], "task"),
    "reproduce unknown task": (["reproduce", "fly"], "unknown task"),
    "reproduce --arena a directory": (["reproduce", "avoid", "--arena", "{arena_dir}"], "directory"),
    "reproduce --executor dask, no scheduler": (["reproduce", "avoid", "--executor", "dask"], "--scheduler"),
    "reproduce an unreachable scheduler": (["reproduce", "avoid", "--cycles", "0", "--executor", "dask",
                                            "--scheduler", "tcp://127.0.0.1:{port}"], "no scheduler"),
    "reproduce a malformed scheduler": (["reproduce", "avoid", "--executor", "dask", "--scheduler", "http://x"],
                                        "tcp://"),
    "reproduce --config not JSON": (["reproduce", "--config", "{notjson}"], "not valid JSON"),
    "reproduce --set unknown": (["reproduce", "avoid", "--set", "nope=1"], "valid: "),
    # -- bench
    "bench --backends nope": (["bench", "--backends", "nope", "--out", "{dir}/b"], "nope"),
    "bench --backends empty": (["bench", "--backends", ",", "--out", "{dir}/b"], "none given"),
    "bench --seed -1": (["bench", "--seed", "-1", "--out", "{dir}/b"], "--seed"),
    "bench --out is a file": (["bench", "--out", "{file}"], "not a directory"),
    # -- the command itself
    "no command": ([], "required"),
    "unknown command": (["fly"], "invalid choice"),
}


@pytest.mark.parametrize("name", list(CLI_CASES))
def test_cli_bad_input_is_one_line_and_exit_2(name, files, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    argv, word = CLI_CASES[name]
    subs = {k: str(v) for k, v in files.items()} | {"port": str(_free_port())}
    rc, out, err = cli(capsys, *[a.format(**subs) for a in argv])
    assert_clear(rc, err, word)


def test_version_and_help_exit_0(capsys):
    from cgps import __version__
    rc, out, err = cli(capsys, "--version")
    assert rc == 0 and __version__ in out
    for cmd in ("demo", "fit", "run", "reproduce", "show", "bench"):
        rc, out, err = cli(capsys, cmd, "--help")
        assert rc == 0 and "-v, --verbose" in out and "-q, --quiet" in out, cmd
        assert "default" in out, cmd


# ---- hostile run checkpoints ----------------------------------------------------------

@pytest.fixture(scope="module")
def run_ckpt(tmp_path_factory):
    """A sound 'cgps run' checkpoint, stopped mid-cycle (made once)."""
    from cgps.cli.run import _save
    from cgps.robot.controller import OnlineController, make_env

    p = tmp_path_factory.mktemp("ck") / "run.ckpt"
    ctrl = OnlineController(make_env("empty"), "avoid", seed=4)
    for _ in range(4 * 12 + 2):
        ctrl.step()
    _save(str(p), ctrl, "empty")
    ctrl.env.close()
    return C.load_checkpoint(p)


def test_a_sound_run_checkpoint_passes_the_schema(run_ckpt):
    from cgps.cli.run import RUN_STATE
    C.validate(run_ckpt, RUN_STATE)


def test_a_pain_gated_run_checkpoint_passes_the_schema(tmp_path):
    # ControllerConfig.pain_gate adds the bump history to the state: `cgps run --checkpoint` must take it
    from cgps.cli.run import RUN_STATE, _save
    from cgps.robot.controller import ControllerConfig, OnlineController, make_env

    ctrl = OnlineController(make_env("empty"), "avoid", ControllerConfig(pain_gate=10), seed=4)
    for _ in range(4 * 3 + 1):
        ctrl.step()
    p = tmp_path / "gated.ckpt"
    _save(str(p), ctrl, "empty")
    ctrl.env.close()
    state = C.load_checkpoint(p)
    assert "bumps" in state["controller"]
    C.validate(state, RUN_STATE)


def _set(path, value):
    def f(d):
        *head, last = path
        for k in head:
            d = d[k]
        d[last] = value
    return f


RUN_MUTATIONS = {
    "rng named test": (_set(["controller", "rng", "bit_generator"], "test"), "state.controller.rng"),
    "env rng named test": (_set(["controller", "env", "rng", "bit_generator"], "test"), "state.controller.env.rng"),
    "population of 10**9": (_set(["controller", "populations", 0, "config", "size"], 10**9),
                            "state.controller.populations[0].config"),
    "word 2**70": (_set(["controller", "populations", 0, "individuals", 0, "words", 0], 2**70),
                   "state.controller.populations[0].individuals[0].words[0]"),
    "word 1.9": (_set(["controller", "populations", 0, "individuals", 0, "words", 0], 1.9),
                 "state.controller.populations[0].individuals[0].words[0]"),
    "negative evaluations": (_set(["controller", "evaluations"], -4), "state.controller.evaluations"),
    "missing arena": (lambda d: d.pop("arena"), "state.arena"),
    "arena not a string": (_set(["arena"], {"walls": []}), "state.arena"),
    "a list where a dict belongs": (_set(["controller", "window_acc"], [1, 2]), "state.controller.window_acc"),
    "index out of range": (_set(["controller", "choice"], 9), "state.controller.choice"),
    "pending index out of range": (_set(["controller", "select_pending"], {"idx": [0, 1, 2, 999], "fits": []}),
                                   "state.controller.select_pending"),
    "unknown task": (_set(["controller", "task"], "fly"), "state.controller.task"),
    "obs of strings": (_set(["controller", "obs"], ["1"]), "state.controller.obs[0]"),
    "bool as count": (_set(["controller", "evaluations"], True), "state.controller.evaluations"),
    "another kind": (_set(["kind"], "cgps-fit"), None),
}


@pytest.mark.parametrize("name", list(RUN_MUTATIONS))
def test_hostile_run_checkpoints_are_refused_naming_the_field(name, run_ckpt, tmp_path, capsys, monkeypatch):
    called = []
    monkeypatch.setattr(np.random, "test", lambda *a, **k: called.append(1), raising=False)
    mutate, field = RUN_MUTATIONS[name]
    d = json.loads(json.dumps(run_ckpt))
    mutate(d)
    p = tmp_path / "bad.ckpt"
    p.write_bytes(C.encode(d))  # a valid checksum over a hostile state
    rc, out, err = cli(capsys, "show", p)
    assert_clear(rc, err, None if field is None else f"field {field}")
    rc, out, err = cli(capsys, "run", "avoid", "--cycles", "1", "--checkpoint", p)
    assert_clear(rc, err)
    assert called == []


def test_a_sound_checkpoint_resumes_through_show(run_ckpt, tmp_path, capsys):
    p = tmp_path / "ok.ckpt"
    p.write_bytes(C.encode(run_ckpt))
    rc, out, err = cli(capsys, "show", p)
    assert rc == 0 and "## select_action" in out, err


def test_resume_refuses_settings_that_contradict_the_checkpoint(run_ckpt, tmp_path, capsys):
    p = tmp_path / "ok.ckpt"
    p.write_bytes(C.encode(run_ckpt))
    for extra, word in ((["--seed", "5"], "seed 4"), (["--arena", "default"], "arena 'empty'"),
                        (["--set", "gp.size=24"], "settings")):
        rc, out, err = cli(capsys, "run", "avoid", "--cycles", "13", "--checkpoint", p, *extra)
        assert_clear(rc, err, word)
    rc, out, err = cli(capsys, "run", "dark", "--cycles", "13", "--checkpoint", p)
    assert_clear(rc, err, "'avoid' run")
    # the same values as the checkpoint's are no contradiction
    rc, out, err = cli(capsys, "run", "avoid", "--cycles", "13", "--checkpoint", p, "-q",
                       "--seed", "4", "--arena", "empty")
    assert rc == 0, err


def test_fit_resume_refuses_another_seed(files, tmp_path, capsys):
    ck = tmp_path / "fit.ckpt"
    rc, out, err = cli(capsys, "fit", files["csv"], "--target", "y", "--tournaments", "20", "-q",
                       "--checkpoint", ck, "--seed", "3")
    assert rc == 0 and ck.exists(), err
    rc, out, err = cli(capsys, "fit", files["csv"], "--target", "y", "--tournaments", "40", "-q",
                       "--checkpoint", ck, "--resume", "--seed", "4")
    assert_clear(rc, err, "seed 3")
    rc, out, err = cli(capsys, "fit", files["csv"], "--target", "y", "--tournaments", "40", "-q",
                       "--checkpoint", ck)
    assert_clear(rc, err, "--resume")
    rc, out, err = cli(capsys, "fit", files["csv"], "--target", "y", "--tournaments", "40", "-q",
                       "--checkpoint", ck, "--resume", "--json")
    assert rc == 0 and json.loads(out)["seed"] == 3, err


def test_json_output_of_run(tmp_path, capsys):
    rc, out, err = cli(capsys, "run", "avoid", "--cycles", "3", "--arena", "empty", "--json", "-q")
    assert rc == 0, err
    r = json.loads(out)
    assert r["cycles"] == 3 and r["task"] == "avoid" and r["config"]["gp"]["size"] > 0


def test_broken_pipe_is_no_traceback(tmp_path):
    """``cgps demo | head -1``: the reader leaves early; no BrokenPipeError traceback."""
    import subprocess
    import sys
    p = subprocess.run(f"{sys.executable} -m cgps demo --length 200 | head -1", shell=True,
                       capture_output=True, text=True, timeout=120)
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr
    assert p.stdout.startswith("# a random program")


def test_dumps_of_a_state_round_trips_nan():
    s = {"f": float("nan"), "g": [float("-inf")]}
    back = json.loads(dumps(s))
    assert back["f"] != back["f"] and back["g"] == [float("-inf")]


def test_the_simulators_state_never_names_a_numpy_function(monkeypatch):
    """cgps_sim's set_state looked the generator's name up on numpy.random ('test' ran its tests)."""
    from cgps_sim import KheperaEnv
    called = []
    monkeypatch.setattr(np.random, "test", lambda *a, **k: called.append(1), raising=False)
    env = KheperaEnv("empty")
    env.reset(seed=1)
    st = env.get_state()
    st["rng"]["bit_generator"] = "test"
    with pytest.raises(ValueError, match="bit_generator"):
        env.set_state(st)
    env.close()
    assert called == []


def test_scheduler_check_passes_a_real_scheduler_and_refuses_a_silent_server(monkeypatch):
    """A server that accepts and never speaks Dask held the client for good (found while testing)."""
    import threading
    from cgps.cli import checks
    from cgps.cli.errors import UsageError
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        checks.scheduler(cluster.scheduler_address)
    monkeypatch.setattr(checks, "SCHEDULER_TIMEOUT_S", 0.5)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held = []
    threading.Thread(target=lambda: held.append(srv.accept()), daemon=True).start()
    try:
        with pytest.raises(UsageError, match="scheduler"):
            checks.scheduler(f"tcp://127.0.0.1:{srv.getsockname()[1]}")
    finally:
        srv.close()


# ---- random values for every option (hypothesis) -------------------------------------------
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_VALUES = st.one_of(st.text(max_size=12), st.integers(-2**70, 2**70).map(str),
                    st.floats(allow_nan=True).map(str),
                    st.sampled_from(["", "-", "--", "=", "a=b", "gp.size=", "gp.size=1e9", ".", "/", "/dev/zero",
                                     "/dev/null", "nan", "-1", "0", "1" * 40, "\x00", "\udcff", "é", "١"]))
class _Reached(Exception):
    pass


#: (argv before the option, options whose value is fuzzed); budgets fixed small so a valid value runs fast
_FUZZ = [(["run", "avoid", "--cycles", "1", "-q"], ["--seed", "--arena", "--set", "--config", "--learner"]),
         (["demo"], ["--seed", "--length"]),
         (["reproduce", "dark", "--runs", "1", "--cycles", "0", "--jobs", "1", "-q", "--set", "window_cycles=1"],
          ["--seed", "--arena", "--set", "--executor", "--scheduler", "--config"]),
         (["show", "--cycles", "1"], ["--seed", "--task"])]


@settings(max_examples=80, deadline=None, suppress_health_check=list(HealthCheck))
@given(case=st.sampled_from([(i, o) for i, (_, opts) in enumerate(_FUZZ) for o in opts]), value=_VALUES)
def test_random_option_values_never_crash(case, value, tmp_path_factory, monkeypatch):
    import cgps.robot.experiments as E

    def reached(*a, **k):  # the values passed every check: the experiment itself is not the point here
        raise _Reached
    monkeypatch.setattr(E, "reproduce", reached)
    i, opt = case
    out = tmp_path_factory.mktemp("fz")
    argv = list(_FUZZ[i][0]) + [opt, value]
    if argv[0] == "reproduce":
        argv += ["--out", str(out)]
    if "\x00" in value:  # argv cannot hold a NUL; the OS refuses it before cgps sees it
        return
    import contextlib
    import io
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except _Reached:
            rc = 0
    assert rc in (0, 2), (argv, err.getvalue())
    assert "Traceback" not in err.getvalue()
    if rc == 2:
        assert len([ln for ln in err.getvalue().splitlines() if ln.strip()]) == 1, err.getvalue()
