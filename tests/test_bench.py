"""The benchmark harness on a tiny budget: its JSON, its refusal of wrong backends, its CLI."""

import json

import numpy as np
import pytest

from cgps import Program

from cgps.bench import harness as bench, peer_deap
from cgps.machine.backends import numpy_run, reference_run
from cgps.cli import main

#: A budget of seconds: two lengths, two batch sizes, one program, one repeat.
TINY = bench.BenchConfig(lengths=(4, 16), cases=(1, 8), programs=1, repeats=1, sample_s=0.0005,
                         check_cases=8, python_max_ops=16, deap_max_ops=1 << 12,
                         compile_programs=2, decision_length=8, sim_seconds=0.05,
                         online_seconds=0.1, ceiling=False, seed=5, prepared_shapes=((16, 40),),
                         batch_programs=3, batch_length=8, batch_cases=40)


def _wrong_runner(name="wrong"):
    """A backend that is off by one on the last case: it must never be timed."""
    def make(program, n_inputs, n_outputs):
        def fn(x):
            x2 = np.atleast_2d(np.asarray(x, dtype=np.int32))
            y = numpy_run(program.words, n_inputs, n_outputs, x2)
            y[-1] += 1
            return y if np.ndim(x) == 2 else y[0]
        return fn
    return bench.Runner(name, make)


@pytest.fixture(scope="module")
def tiny_result():
    return bench.run(TINY, extra_runners=[_wrong_runner()])


def test_json_has_the_expected_sections(tiny_result, tmp_path):
    res = tiny_result
    for key in ("schema", "machine", "config", "backends", "unavailable", "ceiling", "throughput",
                "compile", "call_overhead", "control_decision", "simulation", "online", "peer",
                "prepared", "batch"):
        assert key in res, key
    for key in ("cpu", "cpu_flags", "os", "python", "numpy", "cffi", "cgps", "git"):
        assert key in res["machine"], key
    assert "python" in res["backends"] and "numpy" in res["backends"]
    # every (backend, length, cases) of the grid is there once
    grid = {(c["backend"], c["length"], c["cases"]) for c in res["throughput"]}
    for b in res["backends"]:
        for L in TINY.lengths:
            for n in TINY.cases:
                assert (b, L, n) in grid
    ok = [c for c in res["throughput"] if c["status"] == "ok"]
    assert ok
    for c in ok:
        assert c["gops"] > 0 and c["ns_per_op"] > 0 and c["repeats"] == TINY.repeats
        assert c["gops"] == pytest.approx(1 / c["ns_per_op"])
    numpy_cell = next(c for c in ok if c["backend"] == "numpy" and c["length"] == 16 and c["cases"] == 8)
    assert numpy_cell["ratio_python"] is None  # python at 16 x 8 > python_max_ops: not measured
    assert res["ceiling"]["status"] == "skipped"
    for sec in ("simulation", "online"):
        assert res[sec]["status"] in ("ok", "unavailable", "error")
        if res[sec]["status"] != "ok":
            assert res[sec]["reason"]
    path = tmp_path / "bench.json"
    bench.write_json(res, path)
    assert json.loads(path.read_text())["schema"] == bench.SCHEMA
    png = tmp_path / "bench.png"
    bench.write_chart(res, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Throughput" in bench.format_report(res)


def test_python_is_skipped_not_extrapolated_past_its_budget(tiny_result):
    cells = {(c["length"], c["cases"]): c for c in tiny_result["throughput"] if c["backend"] == "python"}
    assert cells[(4, 1)]["status"] == "ok"
    assert cells[(16, 8)]["status"] == "skipped" and "too slow" in cells[(16, 8)]["reason"]
    assert "gops" not in cells[(16, 8)]


def test_a_backend_with_wrong_outputs_is_refused_never_timed(tiny_result):
    wrong = [c for c in tiny_result["throughput"] if c["backend"] == "wrong"]
    assert len(wrong) == len(TINY.lengths) * len(TINY.cases)
    for c in wrong:
        assert c["status"] == "refused", c
        assert "differ from the reference" in c["reason"]
        assert "gops" not in c and "ns_per_op" not in c
    decision = next(r for r in tiny_result["control_decision"]["rows"] if r["backend"] == "wrong")
    assert decision["status"] == "refused"
    overhead = next(r for r in tiny_result["call_overhead"] if r["backend"] == "wrong")
    assert overhead["status"] == "refused"
    assert "wrong" in bench.format_report(tiny_result)


def test_a_backend_that_fails_to_run_is_reported_unavailable():
    def make(program, n_inputs, n_outputs):
        raise RuntimeError("no such machine")
    res = bench.run(TINY.replace(lengths=(4,), cases=(1,), deap=False, sim=False, online=False),
                    extra_runners=[bench.Runner("broken", make)])
    assert "broken" not in res["backends"]
    assert "no such machine" in res["unavailable"]["broken"]


def test_sections_without_their_piece_skip_with_a_line(monkeypatch):
    monkeypatch.setattr(peer_deap, "available", lambda: False)
    res = bench.run(TINY.replace(lengths=(4,), cases=(1,), sim=False, online=False))
    assert res["peer"]["status"] == "unavailable" and "deap" in res["peer"]["reason"]
    assert not any(c.get("peer") for c in res["throughput"])
    report = bench.format_report(res)
    assert "DEAP peer: unavailable" in report and "limit   : n/a" in report
    assert "Simulation: skipped" in report and "On-line loop: skipped" in report


NATIVE = ("jit", "interp", "simd:avx2", "simd:avx512")


def test_prepared_and_batch_rows_for_every_native_backend(tiny_result):
    here = [b for b in NATIVE if b in tiny_result["backends"]]
    assert here, "no native backend on this machine"
    prep = {r["backend"]: r for r in tiny_result["prepared"]["rows"]}
    rows = {r["backend"]: r for r in tiny_result["batch"]["rows"]}
    assert set(prep) == set(here) == set(rows)  # the python-level backends (and "wrong") take no part
    for b in here:
        p, r = prep[b], rows[b]
        assert p["status"] == "ok" and r["status"] == "ok", (p, r)
        assert p["cases_gops"] > 0 and p["array_gops"] > 0
        assert p["speedup"] == pytest.approx(p["array_call_s"] / p["cases_call_s"])
        assert r["batch_speedup"] == pytest.approx(r["loop_call_s"] / r["batch_call_s"])
        assert r["programs"] == TINY.batch_programs and r["cases"] == TINY.batch_cases
    report = bench.format_report(tiny_result)
    assert "Prepared cases: fn(cases)" in report and "Many programs per call" in report


def test_limit_isa_of_each_backend():
    from cgps.bench import sections
    lim = {"status": "ok", "isa": "avx512", "gops": {"scalar": 10.0, "avx2": 50.0, "avx512": 80.0}}
    assert sections.limit_isa("jit", lim) == "scalar"
    assert sections.limit_isa("python", lim) == "scalar"
    assert sections.limit_isa("simd:avx2", lim) == "avx2"
    assert sections.limit_isa("simd:avx512", lim) == "avx512"
    assert sections.limit_isa("numpy", lim) == "avx512"
    rec = {}
    sections.limit_share(rec, "simd:avx2", 25.0, lim)
    assert rec == {"limit_isa": "avx2", "limit_fraction": 0.5}
    assert sections.limit_isa("jit", {"status": "skipped"}) is None


def test_a_batch_with_wrong_outputs_or_errors_is_refused(monkeypatch):
    from cgps.machine import backends as B
    real = B.compile_many

    class OffByOne:
        def __init__(self, inner, where):
            self.inner, self.where = inner, where

        def __call__(self, cases):
            y = np.array(self.inner(cases))
            if self.where == "outputs":
                y[-1, -1] += 1
            return y

        def error(self, cases, target):
            e = np.array(self.inner.error(cases, target))
            if self.where == "error":
                e[0] += 1
            return e

    cfg = TINY.replace(lengths=(4,), cases=(1,), deap=False, sim=False, online=False)
    for where in ("outputs", "error"):
        monkeypatch.setattr(B, "compile_many", lambda *a, w=where, **k: OffByOne(real(*a, **k), w))
        res = bench.run(cfg)
        rows = res["batch"]["rows"]
        assert rows and all(r["status"] == "refused" for r in rows), rows
        assert all("loop_call_s" not in r for r in rows)
    monkeypatch.delattr(B, "compile_many")
    res = bench.run(cfg)
    assert res["batch"]["status"] == "unavailable" and "compile_many" in res["batch"]["reason"]
    assert "Many programs per call: unavailable" in bench.format_report(res)


def test_time_interleaved_gives_seconds_per_call_for_each():
    import time
    calls = [lambda: time.sleep(0.002), lambda: None]
    slow, fast = bench.time_interleaved(calls, repeats=3, sample_s=0.001, per=[2, 1])
    assert slow["median_s"] >= 0.001 - 1e-5      # 2 ms a call, counted as two
    assert slow["loops"] == 1 and fast["loops"] > 1 and fast["median_s"] < 0.001
    assert len(slow["samples_s"]) == 3 and slow["repeats"] == 3


def test_mismatch_reports_shape_dtype_and_values():
    want = np.array([[1], [2]], dtype=np.int32)
    assert bench._mismatch(want.copy(), want) is None
    assert "shape" in bench._mismatch(want[:1], want)
    assert "dtype" in bench._mismatch(want.astype(np.int64), want)
    assert "1 of 2 cases" in bench._mismatch(np.array([[1], [3]], dtype=np.int32), want)


def test_speeds_from_output_splits_and_scales():
    assert bench.speeds_from_output(0) == (0, 0)
    assert bench.speeds_from_output(0x7FFF7FFF) == (19, 19)
    assert bench.speeds_from_output(-1) == (-1, -1)
    assert bench.speeds_from_output(0x80000000 | 0x4000) == (-20, 10)


def test_cli_runs_and_writes_json_and_chart(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "QUICK", TINY.replace(quick=True))
    assert main(["bench", "--quick", "--out", str(tmp_path), "-q", "--no-sim",
                 "--no-online"]) == 0
    out = capsys.readouterr().out
    assert "cgps bench --quick" in out and "ns/(i*c)" in out
    res = json.loads((tmp_path / "bench.json").read_text())
    assert res["config"]["quick"] is True and res["simulation"]["status"] == "skipped"
    assert (tmp_path / "bench.png").stat().st_size > 1000


def test_cli_json_prints_the_result(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "QUICK", TINY.replace(quick=True, deap=False))
    assert main(["bench", "--quick", "--json", "--out", str(tmp_path), "-q", "--no-sim",
                 "--no-online"]) == 0
    out = capsys.readouterr().out
    res = json.loads(out)  # stdout is the JSON alone
    assert res["schema"] == bench.SCHEMA and res == json.loads((tmp_path / "bench.json").read_text())


def test_cli_shows_a_saved_run(tiny_result, tmp_path, capsys):
    path = tmp_path / "bench.json"
    bench.write_json(tiny_result, path)
    assert main(["bench", "--show", str(path)]) == 0
    assert "Throughput" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text("{}")
    assert main(["bench", "--show", str(tmp_path / "bad.json")]) == 2
    assert "cannot show" in capsys.readouterr().err


def test_cli_rejects_bad_repeats(tmp_path, capsys):
    assert main(["bench", "--quick", "--repeats", "0", "--out", str(tmp_path)]) == 2
    assert "--repeats" in capsys.readouterr().err


# ---- the DEAP peer -------------------------------------------------------

deap_needed = pytest.mark.skipif(not peer_deap.available(), reason="deap is not installed")


@deap_needed
@pytest.mark.parametrize("seed", range(6))
def test_deap_tree_computes_what_the_program_computes(seed):
    rng = np.random.default_rng(seed)
    k = 3
    pset = peer_deap.primitive_set(k)
    x = bench.make_cases(rng, 40, k)
    xu = x.view(np.uint32)
    for length in (1, 8, 24, 48):
        p = Program.random(rng, length)
        try:
            tree = peer_deap.to_tree(p, k, pset, max_nodes=20_000)
        except peer_deap.TreeTooLarge:
            continue
        f = peer_deap.compile_tree(tree, pset)
        want = np.array(reference_run(p.words, k, 1, x.tolist()), dtype=np.int64).astype(np.int32)[:, 0]
        per_case = peer_deap.signed(peer_deap.run_cases(f, [tuple(r) for r in xu.tolist()]))
        vectorised = peer_deap.signed(peer_deap.run_vectorised(f, [xu[:, i].copy() for i in range(k)], 40))
        np.testing.assert_array_equal(per_case, want)
        np.testing.assert_array_equal(vectorised, want)


@deap_needed
def test_deap_tree_of_shifts_wraps_like_the_machine():
    p = Program.from_text("r0 = r0 << 33\nr0 = r0 - r1\nr0 = r0 >> r2\nr0 = r0 * 8191")
    pset = peer_deap.primitive_set(3)
    f = peer_deap.compile_tree(peer_deap.to_tree(p, 3, pset, 100), pset)
    x = np.array([[-1, 5, 33], [2**31 - 1, -2**31, 0]], dtype=np.int32)
    want = np.array(reference_run(p.words, 3, 1, x.tolist()), dtype=np.int32)[:, 0]
    got = peer_deap.signed(peer_deap.run_cases(f, [tuple(r) for r in x.view(np.uint32).tolist()]))
    np.testing.assert_array_equal(got, want)


def test_tree_shape_counts_the_expansion_without_building_it():
    # r0 doubles its tree with every line: 2^20 leaves from 20 instructions
    p = Program.from_text("\n".join(["r0 = r0 + r0"] * 20))
    shape = peer_deap.tree_shape(p, 1)
    assert shape.effective == 20 and shape.dag_nodes == 21
    assert shape.tree_nodes == 2**21 - 1 and shape.depth == 21
    if peer_deap.available():
        with pytest.raises(peer_deap.TreeTooLarge, match="cap"):
            peer_deap.to_tree(p, 1, peer_deap.primitive_set(1), max_nodes=1000)


def test_limit_again_keeps_the_faster_of_two_sittings_per_isa():
    from cgps.bench.sections import limit_again
    first = {"status": "ok", "gops": {"scalar": 15.0, "avx512": 64.8},
             "details": {"scalar": 15.0, "avx512": 64.8}, "isa": "avx512", "machine_gops": 64.8}
    again = {"status": "ok", "gops": {"scalar": 13.0, "avx512": 86.0},
             "details": {"scalar": 13.0, "avx512": 86.0}, "isa": "avx512", "machine_gops": 86.0}
    got = limit_again(first, again)
    assert got["gops"] == {"scalar": 15.0, "avx512": 86.0}
    assert got["machine_gops"] == 86.0 and got["isa"] == "avx512"
    assert got["sittings"] == {"avx512": [64.8, 86.0], "scalar": [15.0, 13.0]}
    assert first["gops"]["avx512"] == 64.8            # the first row is not changed in place
    skipped = {"status": "skipped", "reason": "not asked for"}
    assert limit_again(skipped, skipped) is skipped
    assert limit_again(first, {"status": "unavailable", "reason": "x"}) is first
