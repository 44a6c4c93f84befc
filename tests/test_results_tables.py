"""scripts/results_tables.py: docs/results.md's tables from results.json files."""

import importlib.util
import json
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parent.parent / "scripts" / "results_tables.py"


@pytest.fixture(scope="module")
def T():
    spec = importlib.util.spec_from_file_location("results_tables", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _results(task="avoid", cycles=(0, 100, 200)):
    n = len(cycles)
    runs = [[30.0 - 10 * i + r for i in range(n)] for r in range(3)]
    return {
        "task": task, "metric": "collisions", "runs": 3, "counted_runs": 1, "cycles": list(cycles),
        "average": [31.0, 21.0, 11.0][:n], "best": [30.0, 20.0, 10.0][:n], "worst": [32.0, 22.0, 12.0][:n],
        "per_run": runs,
        "stats": {"median": [31.0, 21.0, 11.0][:n], "ci95_low": [30.0, 20.0, 10.0][:n],
                  "ci95_high": [32.0, 22.0, 12.0][:n]},
        "config": {"arena": "empty"},
        "measures": {"contact_s": {"per_run": [[1.0, 2.0, 3.5][:n]] * 3, "median": [1.0, 2.0, 3.5][:n]}},
        "classes": ["learned", "parked", "not_learned"],
        "controls": {"stats": {"median": [40.0, 41.0, 42.0][:n]}, "classes": ["not_learned"] * 3},
    }


def test_a_table_per_task_with_the_paper_and_the_controls(T, tmp_path):
    (tmp_path / "avoid").mkdir()
    (tmp_path / "avoid" / "results.json").write_text(json.dumps(_results()))
    out = T.table(tmp_path / "avoid" / "results.json")
    lines = out.splitlines()
    assert lines[0] == "#### empty, avoid: collisions per 100 cycles"
    assert lines[4] == "| 0 | 31 | 30 | 32 | 31 [30, 32] | 40 | 1 | 30.25 |"  # Table 2's 30.25 as printed
    assert lines[6] == "| 200 | 11 | 10 | 12 | 11 [10, 12] | 42 | 3.5 | 13.25 |"
    assert "learned 1, parked 1, not_learned 1 of 3 (learning off: learned 0, parked 0)" in out


def test_every_keeps_the_last_window_and_bad_input_is_one_line(T, tmp_path, capsys):
    p = tmp_path / "results.json"
    p.write_text(json.dumps(_results(cycles=(0, 100, 200))))
    rows = [ln for ln in T.table(p, every=200).splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert [r.split(" | ")[0] for r in rows] == ["| 0", "| 200"]
    assert T.main([str(tmp_path)]) == 0 and "#### empty, avoid" in capsys.readouterr().out
    assert T.main([str(tmp_path / "nothing")]) == 2
    assert "no results.json" in capsys.readouterr().err
    assert T.main(["--every", "150", str(tmp_path)]) == 2
