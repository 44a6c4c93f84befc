"""Benchmarks of the memory-based learner: one tournament on a full memory, and tournaments per real-time step.

A tournament scores four world models from the cache and two new children
over the whole memory (200 events by default): its cost sets how many fit in
the 0.3 s control step on one core.  ``test_realtime_steps`` runs the learner
with ``step_budget_s`` as ``cgps run --realtime`` does and records the
tournaments per step and the worst step (extra_info).  Run with timing:

    python -m pytest benchmarks/bench_memory.py --benchmark-enable -s

(the normal test run has --benchmark-disable: each benchmark runs once.)
"""

import time

from cgps.robot.controller import make_env
from cgps.robot.learners import pace_for_realtime
from cgps.robot.learners.memory import MemoryConfig, MemoryLearner

#: Steps driven before measuring, so that the memory is full (200 events).
WARM_STEPS = 240


def _learner(**kw):
    L = MemoryLearner(make_env("default"), "avoid", MemoryConfig(tournaments_per_step=5, **kw), seed=0)
    for _ in range(WARM_STEPS):
        L.step()
    return L


def test_one_tournament_on_a_full_memory(benchmark):
    L = _learner()
    assert L.memory.n == L.memory.size
    L.errors()
    benchmark(L.learn)  # tournaments_per_step (5) tournaments
    per = benchmark.stats.stats.median / L.config.tournaments_per_step if benchmark.stats else None
    if per:
        benchmark.extra_info["seconds_per_tournament"] = per
        print(f"\none tournament on {L.memory.n} events: {per * 1e6:.0f} us")
    L.env.close()


def test_realtime_steps(benchmark):
    L = _learner()
    pace_for_realtime(L)
    steps = 20

    def run():
        t0 = L.tournaments
        L.worst_step_s = 0.0
        start = time.perf_counter()
        for _ in range(steps):
            L.step()
        return (L.tournaments - t0) / steps, L.worst_step_s, (time.perf_counter() - start) / steps

    per_step, worst, mean = benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update({"tournaments_per_step": per_step, "worst_step_s": worst,
                                 "mean_step_s": mean, "budget_s": L.config.step_budget_s})
    print(f"\nreal time: {per_step:.0f} tournaments per step, worst step {worst * 1000:.0f} ms, "
          f"mean {mean * 1000:.0f} ms (budget {L.config.step_budget_s * 1000:.0f} ms of "
          f"{L.eval_period * 1000:.0f})")
    assert per_step >= 1
    L.env.close()


def test_planning_one_step(benchmark):
    L = _learner()
    benchmark(L.predict, L.obs)  # the best model on all 81 candidate pairs: one call
    L.env.close()
