"""--json: every command that prints a table can print JSON instead (issue 16)."""

from __future__ import annotations

import json

from cgps.bench import harness as bench
from cgps.cli import main

TINY = bench.BenchConfig(lengths=(4,), cases=(1,), programs=1, repeats=1, sample_s=0.0005, check_cases=8,
                         python_max_ops=16, deap_max_ops=1 << 10, compile_programs=1, decision_length=4,
                         sim_seconds=0.05, online_seconds=0.1, ceiling=False, seed=5, quick=True)


def test_bench_json(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "QUICK", TINY)
    assert main(["bench", "--quick", "--out", str(tmp_path), "-q", "--no-sim", "--no-online", "--no-deap",
                 "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["config"]["quick"] is True and res == json.loads((tmp_path / "bench.json").read_text())
    assert main(["bench", "--show", str(tmp_path / "bench.json"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == res


def test_reproduce_json(tmp_path, capsys):
    assert main(["reproduce", "dark", "--runs", "2", "--cycles", "0", "--arena", "empty", "--jobs", "1",
                 "--out", str(tmp_path), "-q", "--json", "--set", "window_cycles=10"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["dark"]["runs"] == 2 and r["dark"]["task"] == "dark"
    assert json.loads((tmp_path / "results.json").read_text())["per_run"] == r["dark"]["per_run"]
