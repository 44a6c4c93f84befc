"""``cgps compare TASK``: the on-line GP, the memory-based GP and PPO side by side, one table and one plot."""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from . import checks
from .errors import UsageError

#: The tasks with a learning threshold (cgps.bench.compare.threshold).
TASKS = ("avoid", "wall")


def run(args: argparse.Namespace) -> int:
    from ..bench import compare as K

    checks.at_least(args.runs, 1, "--runs")
    checks.at_least(args.cycles, 0, "--cycles")
    checks.seed(args.seed)
    checks.at_least(args.jobs, 1, "--jobs")
    checks.arena(args.arena)
    checks.output_dir(args.out, "--out")
    if args.ppo_runs is not None:
        checks.at_least(args.ppo_runs, 1, "--ppo-runs")
    learners = [s.strip() for s in args.learners.split(",") if s.strip()]
    bad = [name for name in learners if name not in K.LEARNERS]
    if bad or not learners:
        raise UsageError(f"--learners: choose from {', '.join(K.LEARNERS)} (comma-separated), got {args.learners!r}")
    from .. import common
    from ..bench.peer_ppo import PPOConfig

    try:
        ppo_config = common.override(PPOConfig(), args.ppo_set or [])
    except ValueError as e:
        raise UsageError(f"--ppo-set: {checks._one_line(e)}") from None
    try:
        cmp = K.compare(args.task, runs=args.runs, cycles=args.cycles, seed=args.seed, arena=args.arena,
                        jobs=args.jobs, learners=learners, ppo_runs=args.ppo_runs,
                        show_progress=args.progress, ppo_config=ppo_config)
    except (ValueError, RuntimeError, OSError) as e:
        raise UsageError(checks._one_line(e)) from None
    command = "cgps " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["compare"] \
        else f"cgps compare {args.task} --runs {args.runs} --cycles {args.cycles} --seed {args.seed}"
    paths = K.write(cmp, args.out, command)
    print(paths["md"].read_text())
    print("written: " + ", ".join(str(p) for p in paths.values()))
    return 0


def register(sub) -> None:
    d = sub.add_parser("compare", help="on-line GP, memory GP and PPO on one task: one table, one plot",
                       description="Runs each learner on the same seeds and robot time and reports "
                                   "the robot time to learn, the collisions from cycle 200 on, the "
                                   "final window and the wall time; each learner's results.json too.")
    d.add_argument("task", choices=TASKS, help="the task")
    d.add_argument("--out", default="runs/compare", help="output directory")
    d.add_argument("--runs", type=int, default=12, help="runs per learner")
    d.add_argument("--ppo-runs", type=int, default=None, help="runs of PPO (default: --runs)")
    d.add_argument("--cycles", type=int, default=1000,
                   help="tournament cycles of robot time learned (one more window is measured)")
    d.add_argument("--seed", type=int, default=0, help="seed of the first run, then +1, +2, ...")
    d.add_argument("--arena", default="default", help="arena name or JSON file")
    d.add_argument("--jobs", type=int, default=os.cpu_count() or 2, help="local worker processes")
    d.add_argument("--learners", default="online,memory,ppo",
                   help="which learners, comma-separated (online, memory, ppo)")
    d.add_argument("--ppo-set", action="append", metavar="NAME=VALUE",
                   help="a setting of the PPO peer (cgps.bench.peer_ppo.PPOConfig: n_steps, batch_size, "
                        "learning_rate, n_epochs, gamma, gae_lambda, clip_range, ent_coef, log_std_init, "
                        "net_arch, normalize_reward); repeatable")
    d.set_defaults(func=run)
