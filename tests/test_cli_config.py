"""Configuration as data on the command line: --set, --config (results.json or TOML), reproduced bit for bit."""

from __future__ import annotations

import json

from cgps.cli import main


def _figures(path):
    """results.json without the wall-clock times (the only thing a rerun may change)."""
    r = json.loads(path.read_text())
    for k in ("wall_seconds", "run_wall_seconds", "jobs"):
        r["config"].pop(k, None)
    for c in r.get("controls", {}).values() if isinstance(r.get("controls"), dict) else ():
        if isinstance(c, dict):
            c.pop("wall_seconds", None)
    return r


def test_reproduce_config_results_json_reproduces_bit_for_bit(tmp_path, capsys):
    a, b = tmp_path / "A", tmp_path / "B"
    assert main(["reproduce", "avoid", "--runs", "2", "--cycles", "20", "--arena", "empty", "--jobs", "1",
                 "--seed", "7", "--out", str(a), "-q", "--set", "gp.size=12", "--set", "window_cycles=20",
                 "--set", "avoid_obstacle.contact_pain=41.5"]) == 0
    ra = json.loads((a / "results.json").read_text())
    c = ra["config"]["controller"]
    assert c["gp"]["size"] == 12 and c["window_cycles"] == 20
    assert c["avoid_obstacle"]["contact_pain"] == 41.5  # a reward-shaping number reaches the run
    assert "null" not in json.dumps(ra["config"])  # the whole configuration resolved, no nulls
    # the task, runs, cycles, seed, arena and controller all come from the file
    assert main(["reproduce", "--config", str(a / "results.json"), "--out", str(b), "--jobs", "1", "-q"]) == 0
    assert _figures(b / "results.json") == _figures(a / "results.json")
    assert ra["per_run"] == json.loads((b / "results.json").read_text())["per_run"]
    # and a flag beside the file wins over it: another seed is another experiment
    capsys.readouterr()
    assert main(["reproduce", "--config", str(a / "results.json"), "--out", str(tmp_path / "C"),
                 "--jobs", "1", "-q", "--seed", "8", "--json"]) == 0
    rc = json.loads(capsys.readouterr().out)["avoid"]
    assert rc["config"]["seeds"] == [8, 9] and rc["config"]["controller"]["gp"]["size"] == 12


def test_run_takes_a_toml_config_and_set(tmp_path, capsys):
    t = tmp_path / "c.toml"
    t.write_text("[controller]\nslow_factor = 5\n[controller.gp]\nsize = 16\n")
    assert main(["run", "avoid", "--cycles", "2", "--arena", "empty", "-q", "--json", "--config", str(t),
                 "--set", "gp.p_mutation=0.25"]) == 0
    cfg = json.loads(capsys.readouterr().out)["config"]
    assert cfg["gp"]["size"] == 16 and cfg["slow_factor"] == 5 and cfg["gp"]["p_mutation"] == 0.25


def test_set_help_lists_the_names(capsys):
    assert main(["run", "avoid", "--set", "help"]) == 2
    err = capsys.readouterr().err
    assert "gp.size" in err and "window_cycles" in err and len(err.strip().splitlines()) == 1


def test_a_results_json_with_an_unknown_setting_is_refused(tmp_path, capsys):
    p = tmp_path / "results.json"
    p.write_text(json.dumps({"task": "avoid", "config": {"runs": 1, "controller": {"gp": {"sise": 3}}}}))
    assert main(["reproduce", "--config", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "gp.sise" in err and "gp.size" in err
