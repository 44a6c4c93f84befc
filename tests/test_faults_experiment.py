"""Sensor faults through the experiment path: ``--fault`` on reproduce and run, the healthy runs beside."""

from __future__ import annotations

import json

import pytest

from cgps.cli import main
from cgps.robot import experiments as X, report
from cgps_sim import frame

IR3 = frame.NAMES.index("ir3")
TINY = ["--runs", "2", "--cycles", "20", "--arena", "default", "--jobs", "1", "--seed", "5", "-q",
        "--set", "gp.size=12", "--set", "window_cycles=20"]


@pytest.mark.parametrize("spec, words", [
    ("ir3", "SENSOR=KIND"), ("ir3=", "SENSOR=KIND"), ("=dead", "SENSOR=KIND"), ("ir3=stuck@", "SENSOR=KIND"),
    ("ir9=dead", "ir9"), ("ir3=broken", "broken"), ("ir3=stuck@soon", "soon"), ("ir3=stuck@-1", "at_s"),
    ("ir3=stuck@nan", "at_s"), ("ir3=dead,ir4=dead", "ir3=dead,ir4"),
])
@pytest.mark.parametrize("cmd", [["reproduce", "avoid"], ["run", "avoid", "--cycles", "1"]])
def test_a_bad_fault_spec_is_one_line_and_exit_2(tmp_path, capsys, cmd, spec, words):
    assert main(cmd + ["--out" if cmd[0] == "reproduce" else "--seed", str(tmp_path / "o") if cmd[0] ==
                       "reproduce" else "1", "--fault", spec]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--fault" in err and words in err, err
    assert not (tmp_path / "o" / "results.json").exists()


def test_the_same_sensor_twice_is_refused(tmp_path, capsys):
    assert main(["reproduce", "avoid", "--out", str(tmp_path), "--fault", "ir3=dead", "--fault", "ir3=noisy"]) == 2
    assert "ir3 has a fault already" in capsys.readouterr().err


def test_run_passes_the_fault_to_the_robots_world(capsys):
    assert main(["run", "avoid", "--cycles", "2", "-q", "--json", "--fault", "ir3=stuck@60",
                 "--fault", "amb0=noisy"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["faults"] == {"ir3": {"kind": "stuck", "at_s": 60.0}, "amb0": {"kind": "noisy", "at_s": 0.0}}


def test_run_spec_faults_reach_the_frames(monkeypatch):
    """A dead ir3 in a RunSpec reads 0 in every frame the learner sees; healthy, it does not."""
    seen = {}
    real = X.make_env

    def spy(arena, **kw):
        env = real(arena, **kw)
        step = env.step
        key = "faulty" if kw.get("faults") else "healthy"
        seen[key] = []

        def recording(action):
            out = step(action)
            seen[key].append(int(out[0][IR3]))
            return out
        env.step = recording
        return env
    monkeypatch.setattr(X, "make_env", spy)
    conf = X.ControllerConfig(window_cycles=10).to_dict()
    for faults in ({"ir3": {"kind": "dead", "at_s": 0.0}}, {}):
        X.run_one(X.RunSpec("avoid", 3, 10, "default", conf, faults=faults))
    assert seen["faulty"] and set(seen["faulty"]) == {0}
    assert max(seen["healthy"]) > 0


def test_reproduce_with_a_fault_puts_the_healthy_runs_beside(tmp_path, capsys):
    a, b = tmp_path / "A", tmp_path / "B"
    assert main(["reproduce", "avoid", "--out", str(a), "--fault", "ir3=dead", "--fault", "ir4=dead"] + TINY) == 0
    r = json.loads((a / "results.json").read_text())
    dead = {"kind": "dead", "at_s": 0.0}
    assert r["config"]["faults"] == {"ir3": dead, "ir4": dead}
    h = r["healthy"]
    assert h["faults"] == {} and h["seeds"] == r["config"]["seeds"] == [5, 6]
    assert set(h["measures"]) == set(r["measures"]) and len(h["classes"]) == 2
    assert len(h["per_run"]) == 2 and len(h["per_run"][0]) == len(r["per_run"][0]) == 2
    # the same seeds, another robot: with two front sensors dead the runs go elsewhere
    assert h["measures"]["mm_travelled"]["per_run"] != r["measures"]["mm_travelled"]["per_run"]
    # the healthy runs are the runs a healthy reproduce makes, figure for figure
    assert main(["reproduce", "avoid", "--out", str(b)] + TINY) == 0
    plain = json.loads((b / "results.json").read_text())
    assert plain["config"]["faults"] == {} and "healthy" not in plain
    assert h["per_run"] == plain["per_run"] and h["measures"] == plain["measures"]
    assert plain["per_run"] != r["per_run"] or plain["measures"] != r["measures"]
    md = (a / "results.md").read_text()
    assert "Sensor faults in every run and its control: ir3 dead, ir4 dead" in md
    assert "collisions, healthy" in md and "(healthy: learned" in md
    # --config results.json reruns the faulty experiment, healthy runs and all
    capsys.readouterr()
    assert main(["reproduce", "--config", str(a / "results.json"), "--out", str(tmp_path / "C"),
                 "--jobs", "1", "-q", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["avoid"]
    assert again["config"]["faults"] == r["config"]["faults"]
    assert again["per_run"] == r["per_run"] and again["healthy"]["per_run"] == h["per_run"]


def test_a_results_json_with_a_bad_fault_is_refused(tmp_path, capsys):
    p = tmp_path / "results.json"
    p.write_text(json.dumps({"task": "avoid", "config": {"runs": 1, "faults": {"ir3": "melted"}}}))
    assert main(["reproduce", "--config", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "melted" in err


def test_adapt_refuses_faults():
    with pytest.raises(ValueError, match="adapt"):
        X.reproduce("adapt", runs=1, cycles=0, faults={"ir3": "dead"}, show_progress=False)


def test_markdown_without_faults_says_nothing_of_them():
    r = X.summarize("avoid", [{"seed": 0, "measures": [3.0], "secondary": [1.0], "primitive_share": [[1.0]],
                              "primitives": ["a"]}], 0, {"controller": {"window_cycles": 100}})
    assert "Sensor faults" not in report.markdown_table(r) and "healthy" not in r


def test_a_resumed_run_keeps_its_faults(tmp_path, capsys):
    ck = str(tmp_path / "r.ckpt")
    assert main(["run", "avoid", "--cycles", "2", "-q", "--checkpoint", ck, "--fault", "ir3=dead"]) == 0
    assert main(["run", "avoid", "--cycles", "3", "-q", "--checkpoint", ck, "--fault", "ir3=noisy"]) == 2
    assert "--fault changes them" in capsys.readouterr().err
    assert main(["run", "avoid", "--cycles", "3", "-q", "--json", "--checkpoint", ck]) == 0
    out = capsys.readouterr().out
    assert json.loads(out[out.index("{"):])["faults"] == {"ir3": {"kind": "dead", "at_s": 0.0}}
