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

import cgps_sim
from cgps_sim import khepera as K

EVAL_TICKS = 30  # docs/design.md "Time model": an evaluation is 0.3 s, 30 ticks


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


def _bare_ray_loop(env, ticks: int) -> float:
    """Seconds for the issue's yardstick: a bare loop casting 8 rays every 10 ms tick."""
    cast = env.unwrapped.world.ray_test_batch
    fr = [(0.4 + 0.001 * i, 0.4, 0.0145) for i in range(8)]
    to = [(0.45 + 0.001 * i, 0.4, 0.0145) for i in range(8)]
    t0 = time.perf_counter()
    for _ in range(ticks):
        cast(fr, to)
    return time.perf_counter() - t0


def _bench_mode(benchmark, name, steps, **kw):
    env = cgps_sim.KheperaEnv(arena=kw.pop("arena", "default"), ticks_per_step=EVAL_TICKS, **kw)
    yardstick = cgps_sim.KheperaEnv(arena="default")  # always the same world for the bare loop
    elapsed, infos, bare = [], [], []

    def run():
        b = _bare_ray_loop(yardstick, 1500)  # the machine's speed right now, before and after
        e, info = _roam(env, steps)
        b += _bare_ray_loop(yardstick, 1500)
        bare.append(3000 * K.SPEED_REGULATION_S / b)
        elapsed.append(e)
        infos.append(info)

    benchmark.pedantic(run, rounds=1 if benchmark.disabled else 5, iterations=1)
    ticks = env.unwrapped.ticks
    sim_s = steps * EVAL_TICKS * K.SPEED_REGULATION_S
    extra = {"simulated_s_per_run": sim_s, "collisions": infos[-1]["collisions"],
             "contact_s": round(infos[-1]["contact_s"], 2), "mm_travelled": round(infos[-1]["mm_travelled"]),
             "bare_8_ray_loop_rtf": round(statistics.median(bare)),
             # issue 5 measured the bare loop at about 590 x: this run's factor scaled to that machine
             "rtf_scaled_to_bare_590": round(statistics.median([sim_s / e / b * 590 for e, b in zip(elapsed, bare)]))}
    if env.unwrapped.mode == "kinematic":
        extra["overlap_queries_per_tick"] = round(env.unwrapped.exact_checks / max(ticks, 1) / len(elapsed), 3)
    _record(benchmark, name, elapsed, sim_s, extra)
    env.close()
    yardstick.close()


def test_kinematic_real_time_factor(benchmark):
    """The target is >= 1000 x real time on one core."""
    _bench_mode(benchmark, "kinematic", steps=200)


def test_kinematic_exact_overlap_every_tick(benchmark):
    """For comparison: the same without the clearance cache (a pybullet overlap query every tick)."""
    _bench_mode(benchmark, "kinematic, query every tick", steps=100, clearance_cache=False)


def test_kinematic_cluttered(benchmark):
    _bench_mode(benchmark, "kinematic, cluttered arena", steps=200, arena="cluttered")


def test_kinematic_corridors(benchmark):
    """Narrow corridors: the robot is near a wall most of the time (no free-running arcs)."""
    _bench_mode(benchmark, "kinematic, corridors arena", steps=200, arena="corridors")


def test_kinematic_open_round(benchmark):
    """Many small posts: the exact 2D distance to 24 cylinders on every near test."""
    _bench_mode(benchmark, "kinematic, open_round arena", steps=200, arena="open_round")


def test_physics_real_time_factor(benchmark):
    """The target is >= 80 x real time."""
    _bench_mode(benchmark, "physics", steps=20, mode="physics")


def test_reference_bare_ray_loop(benchmark):
    """The yardstick of issue 5: a bare loop casting 8 rays every 10 ms tick (about 590 x there)."""
    env = cgps_sim.KheperaEnv(arena="default")
    ticks = 1000
    elapsed = []

    def run():
        elapsed.append(_bare_ray_loop(env, ticks))

    benchmark.pedantic(run, rounds=1 if benchmark.disabled else 5, iterations=1)
    _record(benchmark, "bare 8-ray loop", elapsed, ticks * K.SPEED_REGULATION_S, {})
