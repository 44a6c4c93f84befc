"""``cgps reproduce TASK``: the paper's protocol, its tables beside ours, plots."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..common import ConfigError
from ..robot import paper
from ..robot.learners import LEARNERS
from . import checks, config

TASK_CHOICES = ("avoid", "dark", "wall", "all", "adapt")


#: The protocol's settings a --config file may give beside the controller's (cgps.robot.experiments).
PROTOCOL_KEYS = ("task", "runs", "cycles", "seed", "arena", "learner", "faults")
#: The adapt protocol's settings a --config file (its results.json) may give.
ADAPT_KEYS = ("changes", "after_cycles")


def protocol_from_file(path: str) -> dict:
    """The protocol a file describes: a ``results.json`` of an earlier reproduce, or TOML.

    From results.json: its task, the number of its runs, the cycles learned,
    the first seed, the arena and the controller's whole configuration (so
    the same experiment runs again).  From TOML: ``task``, ``runs``,
    ``cycles``, ``seed``, ``arena`` at the top and the controller's settings
    under ``[controller]`` (all optional).
    """
    from ..common import load_config, loads

    d = load_config(path)  # checks the file, takes results.json's "config"
    out: dict = {}
    if not str(path).lower().endswith(".toml"):
        top = loads(Path(path).read_bytes())  # load_config read it already: sound JSON
        if "task" in top:
            out["task"] = top["task"]
        if "seeds" in d:
            out["runs"] = len(d["seeds"])
        if "cycles_learned" in d:
            out["cycles"] = d["cycles_learned"]
    for k in PROTOCOL_KEYS + ADAPT_KEYS:
        if k in d:
            out[k] = d[k]
    out["controller"] = config.controller_section(d) if "controller" in d else {}
    for k, v in out.items():
        want = str if k in ("task", "arena", "learner") else dict if k in ("controller", "faults") \
            else list if k == "changes" else int
        if not isinstance(v, want) or isinstance(v, bool):
            raise ConfigError(f"config file {path}: {k} must be {want.__name__}, got {v!r}")
    return out


def run(args: argparse.Namespace) -> int:
    from ..common import from_dict
    from .errors import UsageError
    from ..robot.experiments import reproduce
    from ..robot.learners import config_class
    from ..robot.report import write_report

    proto = {"task": None, "runs": paper.RUNS, "cycles": paper.CYCLES, "seed": 0, "arena": "default",
             "learner": "online", "faults": {}}
    if args.faults is not None:
        args.faults = checks.faults(args.faults)
    controller = None
    if args.config:
        f = protocol_from_file(args.config)
        controller = f.pop("controller")
        proto.update(f)
    for k in PROTOCOL_KEYS:  # a flag given on the command line wins over the file
        if getattr(args, k) is not None:
            proto[k] = getattr(args, k)
    if proto["learner"] not in LEARNERS:
        raise UsageError(f"unknown learner {proto['learner']!r}; choose from {', '.join(LEARNERS)}")
    args.learner = proto["learner"]
    base = None if controller is None else from_dict(config_class(args.learner), controller)
    if proto["task"] is None:
        raise UsageError("give the task (avoid, dark, wall, all, adapt) or a --config results.json")
    if proto["task"] not in TASK_CHOICES:
        raise UsageError(f"unknown task {proto['task']!r}; choose from {', '.join(TASK_CHOICES)}")
    cfg = config.override_only(args, base, cls=config_class(args.learner))
    changes, after = _adapt_options(args, proto)
    checks.at_least(proto["runs"], 1, "--runs")
    checks.at_least(proto["cycles"], 0, "--cycles")
    checks.seed(proto["seed"])
    checks.at_least(args.jobs, 1, "--jobs")
    if args.executor == "dask" and not args.scheduler:
        raise UsageError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    checks.arena(proto["arena"])
    checks.output_dir(args.out, "--out")
    if args.executor == "dask":
        checks.scheduler(args.scheduler)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        done = reproduce(proto["task"], runs=proto["runs"], cycles=proto["cycles"], seed=proto["seed"],
                         arena=proto["arena"], jobs=args.jobs, executor=args.executor,
                         scheduler=args.scheduler, config=cfg, show_progress=args.progress,
                         learner=args.learner, faults=proto["faults"], changes=changes,
                         after_cycles=after)
    except (ValueError, RuntimeError, OSError) as e:
        raise UsageError(checks._one_line(e)) from None
    if args.json:
        from ..common import dumps
        for task, (results, raw) in done.items():
            d = out / task if len(done) > 1 else out
            write_report(d, results, raw, walls=_walls(proto["arena"]))
        print(dumps({task: results for task, (results, raw) in done.items()}, indent=1))
        return 0
    several = len(done) > 1
    summary = []
    for task, (results, raw) in done.items():
        d = out / task if several else out
        paths = write_report(d, results, raw, walls=_walls(proto["arena"]))
        summary.append(paths["md"].read_text())
        print(paths["md"].read_text())
        print("written: " + ", ".join(str(p) for p in paths.values()) + "\n")
    if several:
        (out / "results.md").write_text("\n".join(summary))
        print(f"all tables: {out / 'results.md'}")
    return 0


def _adapt_options(args: argparse.Namespace, proto: dict):
    """The adapt protocol's changes and cycles after them, from --lift/--move/--fault/--after-cycles
    (or the --config file's); None where not given.  For adapt, --fault is a change: the sensors
    break after learning.  Other tasks refuse the adapt flags."""
    from .errors import UsageError
    from ..robot.adapt import as_changes

    flags = [f"--lift {a}" for a in args.lift or ()] + [f"--move {m}".rstrip() for m in args.move or ()]
    if proto["task"] != "adapt":
        if flags or args.after_cycles is not None:
            raise UsageError(f"{(flags or ['--after-cycles'])[0]}: a change of the world is for the adapt task, "
                             f"not {proto['task']}")
        return None, None
    specs = [f"lift:{a}" for a in args.lift or ()] + [f"move:{m}" if m else "move" for m in args.move or ()]
    if proto["faults"]:
        late = [s for s, f in proto["faults"].items() if f.get("at_s", 0.0)]
        if late:
            raise UsageError(f"--fault {late[0]}: with adapt a fault strikes at the change, give no @SECONDS")
        specs.append("fault:" + ",".join(f"{s}={f['kind']}" for s, f in proto["faults"].items()))
        proto["faults"] = {}
    try:
        changes = as_changes(specs) if specs else (as_changes(proto["changes"]) if "changes" in proto else None)
    except ValueError as e:
        raise UsageError(checks._one_line(e)) from None
    after = args.after_cycles if args.after_cycles is not None else proto.get("after_cycles")
    if after is not None:
        checks.at_least(after, 1, "--after-cycles")
    return changes, after


def _walls(arena: str):
    """The arena's drawing for the trajectory plots (None if the sim cannot give it)."""
    from ..robot.report import arena_drawing

    try:
        return arena_drawing(arena)
    except Exception:
        return None


def register(sub) -> None:
    d = sub.add_parser("reproduce", help="run the paper's experiments and compare with its tables",
                       description="The paper's protocol: RUNS runs of CYCLES tournament cycles "
                                   "with different seeds, the best and the worst not counted; "
                                   "writes results.json, results.md and PNG plots.")
    d.add_argument("task", nargs="?", default=None, metavar="TASK",
                   help=f"the task: {', '.join(TASK_CHOICES)} (all: avoid, dark and wall); "
                        f"with --config, the file's")
    d.add_argument("--out", default="runs", help="output directory")
    d.add_argument("--runs", type=int, default=None,
                   help=f"runs per task (default {paper.RUNS}, or the --config file's)")
    d.add_argument("--cycles", type=int, default=None,
                   help=f"tournament cycles learned (default {paper.CYCLES}, or the --config file's; "
                        f"one more window is measured)")
    d.add_argument("--seed", type=int, default=None,
                   help="seed of the first run, then +1, +2, ... (default 0, or the --config file's)")
    d.add_argument("--arena", default=None,
                   help="arena name, gen:SEED (a generated arena) or JSON file (default: default, or the --config file's)")
    d.add_argument("--jobs", type=int, default=os.cpu_count() or 2,
                   help="local worker processes (default: the number of cores)")
    d.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local processes, or a Dask distributed cluster")
    d.add_argument("--scheduler", default=None, help="Dask scheduler address (with --executor dask)")
    d.add_argument("--json", action="store_true", help="print the results as JSON, not tables")
    d.add_argument("--learner", choices=LEARNERS, default=None,
                   help="online: the paper's GP; memory: world models evolved on remembered events "
                        "(default online, or the --config file's)")
    d.add_argument("--fault", dest="faults", action="append", default=None, metavar="SPEC",
                   help=f"a sensor fault in every run, repeatable: {checks.FAULT_SPEC}; the same seeds "
                        f"also learn healthy, beside (default: none, or the --config file's); with adapt, "
                        f"a change: the sensors break after learning")
    from ..robot.adapt import AFTER_CYCLES, DEFAULT_CHANGES

    a = d.add_argument_group("adapt", "the changes of the world after learning (task adapt; default: "
                                      + ", ".join(DEFAULT_CHANGES) + "); given ones replace the default")
    a.add_argument("--lift", action="append", default=None, metavar="ARENA",
                   help="lift the learned robot to ARENA (a name or JSON file), repeatable: one change each")
    a.add_argument("--move", action="append", nargs="?", const="", default=None, metavar="I:DX:DY[,...]",
                   help="move obstacles of the learning arena (index or name, mm) together, repeatable; "
                        "without a value the default moves")
    a.add_argument("--after-cycles", dest="after_cycles", type=int, default=None, metavar="N",
                   help=f"cycles each robot runs after a change (default {AFTER_CYCLES}); with adapt, "
                        f"--fault SPEC is a change too: the sensors break after learning")
    config.add_options(d)
    d.set_defaults(func=run)
