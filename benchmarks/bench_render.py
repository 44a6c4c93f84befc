"""Benchmark of the top-view renderer: frames per second of `env.render()` in rgb_array mode.

The workload is a video's: one frame per 0.3 s step of a robot roaming the
default arena (the path grows by one segment a frame, collisions are
marked), 600 px wide; the background is drawn once, before the timing.
The goal (issue 16) is 100 frames/s or more on one core. Run with timing:

    python -m pytest benchmarks/bench_render.py --benchmark-enable -s

(the normal test run has --benchmark-disable: each benchmark runs once.)
"""
import statistics
import time

import numpy as np

import cgps_sim
from cgps_sim import khepera as K
from cgps_sim.render import TopView

FRAMES = 200


def _roaming_env(arena: str, seed: int = 0):
    env = cgps_sim.KheperaEnv(arena=arena, ticks_per_step=30, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)

    def step():
        nonlocal obs
        prox = obs[K.PROXIMITY].astype(float) / 1023.0
        left, right = prox[0:3].sum(), prox[3:6].sum()
        act = [16 + 25 * (left - right) + rng.normal(0, 4), 16 - 25 * (left - right) + rng.normal(0, 4)]
        obs, *_ = env.step(np.clip(act, -20, 20))

    env.render()  # the background
    return env, step


def _fps(benchmark, arena: str):
    env, step = _roaming_env(arena)
    times = []

    def frames():
        t = 0.0
        for _ in range(FRAMES):
            step()
            t0 = time.perf_counter()
            img = env.render()
            t += time.perf_counter() - t0
        times.append(t)
        return img

    img = benchmark.pedantic(frames, rounds=3, iterations=1)
    assert img.shape == (480 if arena == "default" else 600, 600, 3)
    fps = [FRAMES / t for t in times]
    benchmark.extra_info["frames_per_s"] = statistics.median(fps)
    t0 = time.perf_counter()
    TopView(env.unwrapped.arena)
    benchmark.extra_info["background_s"] = time.perf_counter() - t0
    print(f"\nrender {arena}: {statistics.median(fps):.0f} frames/s (median of {len(fps)} x {FRAMES} frames), "
          f"background {benchmark.extra_info['background_s']:.2f} s once")
    env.close()


def test_render_fps_default(benchmark):
    _fps(benchmark, "default")


def test_render_fps_cluttered(benchmark):
    _fps(benchmark, "cluttered")
