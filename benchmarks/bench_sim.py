"""Benchmarks of the simulated Khepera: real-time factors of kinematic and physics mode (recorded in extra_info).

The workload is the learner's: 10 ms ticks, one step = one 0.3 s evaluation
(30 ticks, collisions checked every tick), all 16 light and proximity
sensors read once per step. The driver mixes random speeds (a random
program's) with a simple obstacle avoider so that the robot roams the arena
and keeps meeting walls. Run with timing:

    python -m pytest benchmarks/bench_sim.py --benchmark-enable -s

(the normal test run has --benchmark-disable: each benchmark runs once.)
"""
import statistics
import time

import numpy as np

import sim
from sim import khepera as K
from sim.world import RAY_MASK

EVAL_TICKS = 30  # DESIGN.md "Time model": an evaluation is 0.3 s, 30 ticks


def _driver(seed):
    rng = np.random.default_rng(seed)

    def act(obs):
        if rng.random() < 0.5:
            return rng.uniform(-20, 20, 2)
        prox = obs[K.PROXIMITY].astype(float) / 1023.0
        left, right = prox[0:3].sum(), prox[3:6].sum()
        return np.clip([16 + 25 * (left - right) - 10 * right, 16 - 25 * (left - right) - 10 * left], -20, 20)

    return act


def _roam(env, steps, seed=0):
    obs, _ = env.reset(seed=seed)
    act = _driver(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, _, _, _, info = env.step(act(obs))
    return time.perf_counter() - t0, info


def _record(benchmark, name, elapsed, sim_s, extra):
    rtf = [sim_s / e for e in elapsed]
    benchmark.extra_info["real_time_factor"] = statistics.median(rtf)
    benchmark.extra_info.update(extra)
    print(f"\n{name}: real-time factor median {statistics.median(rtf):.0f} x over {len(rtf)} runs; {extra}")


def _bench_mode(benchmark, name, steps, **kw):
    env = sim.KheperaEnv(arena=kw.pop("arena", "default"), ticks_per_step=EVAL_TICKS, **kw)
    elapsed, infos = [], []

    def run():
        e, info = _roam(env, steps)
        elapsed.append(e)
        infos.append(info)

    benchmark.pedantic(run, rounds=1 if benchmark.disabled else 5, iterations=1)
    ticks = env.unwrapped.ticks
    extra = {"simulated_s_per_run": steps * EVAL_TICKS * K.SPEED_REGULATION_S, "collisions": infos[-1]["collisions"]}
    if env.unwrapped.mode == "kinematic":
        extra["overlap_queries_per_tick"] = round(env.unwrapped.exact_checks / max(ticks, 1) / len(elapsed), 3)
    _record(benchmark, name, elapsed, steps * EVAL_TICKS * K.SPEED_REGULATION_S, extra)
    env.close()


def test_kinematic_real_time_factor(benchmark):
    """The target is >= 1000 x real time on one core."""
    _bench_mode(benchmark, "kinematic", steps=200)


def test_kinematic_exact_overlap_every_tick(benchmark):
    """For comparison: the same without the clearance cache (a pybullet overlap query every tick)."""
    _bench_mode(benchmark, "kinematic, query every tick", steps=100, clearance_cache=False)


def test_kinematic_cluttered(benchmark):
    _bench_mode(benchmark, "kinematic, cluttered arena", steps=200, arena="cluttered")


def test_physics_real_time_factor(benchmark):
    """The target is >= 80 x real time."""
    _bench_mode(benchmark, "physics", steps=20, mode="physics")


def test_reference_bare_ray_loop(benchmark):
    """The yardstick of issue 5: a bare loop casting 8 rays every 10 ms tick (about 590 x there)."""
    env = sim.KheperaEnv(arena="default")
    c = env.unwrapped.world.client
    fr = [(0.4 + 0.001 * i, 0.4, 0.0145) for i in range(8)]
    to = [(0.45 + 0.001 * i, 0.4, 0.0145) for i in range(8)]
    ticks = 1000
    elapsed = []

    def run():
        t0 = time.perf_counter()
        for _ in range(ticks):
            c.rayTestBatch(fr, to, collisionFilterMask=RAY_MASK)
        elapsed.append(time.perf_counter() - t0)

    benchmark.pedantic(run, rounds=1 if benchmark.disabled else 5, iterations=1)
    _record(benchmark, "bare 8-ray loop", elapsed, ticks * K.SPEED_REGULATION_S, {})
