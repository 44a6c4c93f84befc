"""Batch fitting: finds an exact program, is deterministic, resumes bit for bit; the cgps fit command."""

import numpy as np
import pytest

import cgps
from cgps import cli
from cgps.gp.checkpoint import CheckpointError, load_checkpoint
from cgps.gp.fit import ERRORS, FIT_CONFIG, FitResult, Fitter, check_data, fit

#: The fastest backend here (the numpy fallback until the machine-code backends land).
BACKEND = "auto" if {"jit", "simd"} & set(cgps.available_backends()) else "numpy"


def target_data(n=300, seed=123):
    rng = np.random.default_rng(seed)
    X = rng.integers(-10, 11, size=(n, 2))
    return X, 3 * X[:, 0] + X[:, 1] ** 2


def test_finds_3x0_plus_x1_squared_for_most_seeds():
    X, y = target_data()
    results = [fit(X, y, seed=s, tournaments=TEST_BUDGET, backend=BACKEND, progress=False) for s in range(3)]
    found = [r for r in results if r.found]
    assert len(found) >= 2, [(r.error, r.tournaments) for r in results]
    for r in found:
        # exact means exact: check it independently with the reference backend
        assert np.array_equal(r.predict(X, backend="python"), y)
        assert r.tournaments <= TEST_BUDGET and r.history[-1] == (r.tournaments, 0.0)
        assert [e for _, e in r.history] == sorted((e for _, e in r.history), reverse=True)


#: Tournaments allowed per seed in the test above.
TEST_BUDGET = 10000


def test_stops_at_the_budget_and_reports():
    X, y = target_data(50)
    r = fit(X, y * 7919 + 13, seed=1, tournaments=40, backend=BACKEND, progress=False)
    assert isinstance(r, FitResult) and r.tournaments == 40 and not r.found
    assert r.error == ERRORS["sad"](r.predict(X, backend="python").astype(np.int64), y * 7919 + 13)
    g = fit(X, y, seed=1, generations=2, backend=BACKEND, progress=False)
    assert g.found or g.tournaments == 2 * (FIT_CONFIG.size // 2)


def test_same_seed_same_run():
    X, y = target_data(100)
    a = fit(X, y, seed=5, tournaments=400, backend=BACKEND, progress=False)
    b = fit(X, y, seed=5, tournaments=400, backend=BACKEND, progress=False)
    c = fit(X, y, seed=6, tournaments=400, backend=BACKEND, progress=False)
    assert (a.program, a.error, a.history, a.evaluations) == (b.program, b.error, b.history, b.evaluations)
    assert (a.program, a.history) != (c.program, c.history)


def test_backends_give_the_same_run():
    X, y = target_data(60)
    a = fit(X, y, seed=2, tournaments=150, backend="numpy", progress=False)
    b = fit(X, y, seed=2, tournaments=150, backend="python", progress=False)
    assert (a.program, a.history) == (b.program, b.history)


@pytest.mark.parametrize("n_populations", [1, 3])
def test_resume_gives_the_run_without_the_stop(tmp_path, n_populations):
    X, y = target_data(100)
    kw = dict(seed=3, backend=BACKEND, progress=False, n_populations=n_populations,
              restart_after=150, migrate_every=50)
    whole = fit(X, y * 3 + 1, tournaments=600, **kw)
    ck = tmp_path / "fit.ckpt"
    first = fit(X, y * 3 + 1, tournaments=250, checkpoint=ck, checkpoint_every=100, **kw)
    assert first.tournaments == 250 and load_checkpoint(ck)["tournaments"] == 250
    resumed = fit(X, y * 3 + 1, tournaments=600, checkpoint=ck, resume=True, **kw)
    for field in ("program", "error", "history", "tournaments", "evaluations", "restarts"):
        assert getattr(resumed, field) == getattr(whole, field), field


def test_resume_refuses_other_data(tmp_path):
    X, y = target_data(40)
    ck = tmp_path / "fit.ckpt"
    fit(X, y, tournaments=20, checkpoint=ck, backend=BACKEND, progress=False)
    with pytest.raises(CheckpointError, match="other data"):
        fit(X, y + 1, tournaments=40, checkpoint=ck, resume=True, backend=BACKEND, progress=False)
    with pytest.raises(CheckpointError, match="minimises 'sad', not 'sse'"):
        fit(X, y, tournaments=40, checkpoint=ck, resume=True, error="sse", backend=BACKEND, progress=False)


def test_errors_and_custom_error():
    pred = np.array([1, -2, 3], dtype=np.int64)
    y = np.array([1, 2, 0], dtype=np.int64)
    assert ERRORS["sad"](pred, y) == 7 and ERRORS["sse"](pred, y) == 25
    assert ERRORS["max"](pred, y) == 4 and ERRORS["misses"](pred, y) == 2
    X, yy = target_data(50)
    calls = []

    def weird(p, t):
        calls.append(1)
        return float(np.abs(p - t).max())

    r = fit(X, yy, seed=0, tournaments=30, error=weird, backend=BACKEND, progress=False)
    assert calls and r.error_name == "weird"
    with pytest.raises(ValueError, match="unknown error"):
        fit(X, yy, error="nope", progress=False)


@pytest.mark.parametrize("X, y, match", [
    (np.zeros((0, 2), int), np.zeros(0, int), "no cases"),
    (np.zeros((3, 9), int), np.zeros(3, int), "1 to 8"),
    (np.zeros((3, 2)), np.zeros(3, int), "integers"),
    (np.zeros((3, 2), int), np.zeros(3), "integers"),
    (np.zeros((3, 2), int), np.zeros(4, int), "shape"),
    (np.full((3, 2), 2**40), np.zeros(3, int), "32-bit"),
    # targets a 32-bit program can never hit, and whose int64 errors would wrap
    (np.zeros((1, 1), int), np.array([-(2**63)]), "32-bit"),
    (np.zeros((4, 1), int), np.full(4, 2**62), "32-bit"),
    (np.zeros((1, 1), int), np.array([2**31]), "32-bit"),
])
def test_bad_data(X, y, match):
    with pytest.raises((ValueError, TypeError), match=match):
        check_data(X, y)


def test_fitter_steps_one_tournament_at_a_time():
    X, y = target_data(30)
    f = Fitter(X, y, seed=0, backend=BACKEND, n_populations=2)
    f.step()
    f.step()
    assert f.tournaments == 2 and [p.tournaments for p in f.populations] == [1, 1]
    assert f.result().tournaments == 2


# ---------------------------------------------------------------------------
# cgps fit
# ---------------------------------------------------------------------------

def write_csv(path, X, y, header="a,b,y"):
    lines = [header] + [f"{a},{b},{t}" for (a, b), t in zip(X.tolist(), y.tolist())]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def test_cli_fit_prints_the_program_and_its_error(tmp_path, capsys):
    X, y = target_data(200)
    path = write_csv(tmp_path / "d.csv", X, y)
    rc = cli.main(["fit", path, "--target", "y", "--tournaments", "6000", "--seed", "0",
                   "--backend", BACKEND, "-q"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "# inputs: r0 = a, r1 = b; output: r0 -> y" in out
    assert "# error (sad): " in out
    listing = "\n".join(line for line in out.splitlines() if not line.startswith("#"))
    err = float(out.split("# error (sad): ")[1].split()[0])
    if listing.strip():
        prog = cgps.Program.from_text(listing)  # the listing is a program
        pred = cgps.compile(prog, 2, 1, backend="python")(X.astype(np.int32))[:, 0]
    else:
        assert "no effective instruction" in out
        pred = X[:, 0]
    assert np.abs(pred.astype(np.int64) - y).sum() == err


def test_cli_fit_machine_code(tmp_path, capsys):
    X, y = target_data(20)
    path = write_csv(tmp_path / "d.csv", X, y)
    rc = cli.main(["fit", path, "--target", "y", "--tournaments", "20", "--backend", BACKEND,
                   "-q", "--show-machine-code"])
    captured = capsys.readouterr()
    if "jit" in cgps.available_backends():
        assert rc == 0 and "bytes: " in captured.out
    else:
        assert rc == 2 and "no machine code" in captured.err


@pytest.mark.parametrize("content, args, match", [
    (None, [], "no such file"),
    ("", [], "is empty"),
    ("a,b,y\n", [], "no data rows"),
    ("a,b,y\n1,2,3\n", ["--target", "z"], "no column 'z'"),
    ("a,b,y\n1,2,3\n1,2.5,3\n", [], "row 3, column 'b': '2.5' is not an integer"),
    ("a,b,y\n1,x,3\n", [], "'x' is not an integer"),
    ("a,b,y\n1,2\n", [], "row 2 has 2 fields"),
    (",".join(f"c{i}" for i in range(9)) + ",y\n" + ",".join(["1"] * 10) + "\n", [], "9 input columns"),
    ("y\n1\n", [], "no input columns"),
    ("a,b,y\n99999999999,2,3\n", [], "32-bit"),
    ("a,b,y\n1,2,3\n", ["--inputs", "a,q"], "no column 'q'"),
    ("a,b,y\n1,2,3\n", ["--resume"], "--resume needs --checkpoint"),
    ("a,b,y\n1,2,3\n", ["--backend", "gpu"], "unknown --backend"),
])
def test_cli_fit_bad_files(tmp_path, capsys, content, args, match):
    path = tmp_path / "data.csv"
    if content is not None:
        path.write_text(content)
    argv = ["fit", str(path)] + (args if "--target" in args else ["--target", "y"] + args) + ["-q"]
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_errors_are_exact_at_the_ends_of_int32():
    """The largest possible errors: every term 2^32 - 1, summed exactly (in C for sad),
    and the same through the batch path, the one-by-one path and plain Python."""
    X = np.array([[-(2**31)], [2**31 - 1]] * 3, dtype=np.int64)
    y = np.array([2**31 - 1, -(2**31)] * 3)
    f = Fitter(X, y, seed=0, backend=BACKEND)
    inds = [f.populations[0].individuals[i] for i in range(4)]
    for ind in inds:
        ind.fitness = None
    errs = f.errors_of(inds)
    for ind, e in zip(inds, errs):
        pred = ind.fn(X.astype(np.int32))[:, 0]
        want = sum(abs(int(a) - int(b)) for a, b in zip(pred, y))
        assert e == float(want) and e >= 0
    ident = cgps.compile(cgps.Program.from_text("r0 = r0 | 0"), 1, 1, backend=BACKEND)
    assert ERRORS["sad"](ident(X.astype(np.int32))[:, 0], y) == 6 * (2**32 - 1)
