"""Adaptation against controls: collisions after a change of the world, learning robot vs frozen, fresh, unchanged.

The paper: "When the robot is placed into a different environment, it takes
about two additional minutes until it has adapted its behavior".  Each seed
learns collision avoidance for ``cycles`` cycles; the learned state is then
copied into four robots per change (lift to another arena; obstacles moved):

- ``learning``: the learned robot after the change, learning on;
- ``frozen``: the same robot after the change, learning off;
- ``fresh``: random initial programs put into the changed world, learning on;
- ``unchanged``: the learned robot, learning on, with no change at all.

Each runs ``after_cycles`` more cycles; results.json gives their collisions
per window (docs/design.md's honest collisions) and their medians over seeds.
A run's recovery (the first 100-cycle window, sliding by ADAPT_STEP, at or
below the class rule's collision bound) is counted only for seeds whose
robot had ``learned`` before the change.
"""

from __future__ import annotations

import copy
import time
from typing import Any, Sequence

import numpy as np

from . import paper
from .controller import TOURNAMENT_SIZE, ControllerConfig, OnlineController, env_eval_period, make_env
from .measures import ClassRule, classify

#: The arena the robot is lifted to, and the obstacle moves of the second change
#: (index, dx mm, dy mm), made together in the learning arena.
ADAPT_ARENA = "cluttered"
ADAPT_MOVES = ((0, 0.0, 120.0), (1, 0.0, -100.0))
#: Sliding-window step (cycles) when looking for the recovery after a change.
ADAPT_STEP = 10
#: Cycles run after each change, by each of the four robots.
AFTER_CYCLES = 300
#: The robots compared after a change.
ARMS = ("learning", "frozen", "fresh", "unchanged")
#: Seed offset of the fresh robot's random programs (a different draw from the learned one's).
FRESH_SEED_OFFSET = 100_000


def _changes(adapt_arena: str):
    def lift(ctrl):
        ctrl.lift_to(adapt_arena)

    def move(ctrl):
        for i, dx, dy in ADAPT_MOVES:
            try:
                ctrl.move_obstacle(i, dx, dy)
            except ValueError:  # it would land on the robot: move it the other way
                ctrl.move_obstacle(i, -dx, -dy)
    return (("lift to " + adapt_arena, lift),
            ("move obstacles " + ", ".join(f"{i} by ({dx:+.0f}, {dy:+.0f}) mm" for i, dx, dy in ADAPT_MOVES),
             move))


def _per_cycle(ctrl: OnlineController, cycles: int) -> list[float]:
    """Run ``cycles`` cycles; the collisions of each (the env's honest counter)."""
    out = []
    last = ctrl.counter.state_dict()["acc"]["collisions"]
    for _ in range(cycles):
        ctrl.run(1)
        now = ctrl.counter.state_dict()["acc"]["collisions"]
        out.append(now - last if now >= last else now)
        last = now
    return out


def _windows(pc: Sequence[float], window: int) -> list[float]:
    return [float(np.sum(pc[i:i + window])) for i in range(0, len(pc) - window + 1, window)]


def _recovery(pc: Sequence[float], window: int, bound: float) -> int | None:
    for off in range(0, len(pc) - window + 1, ADAPT_STEP):
        if float(np.sum(pc[off:off + window])) <= bound:
            return off
    return None


def adapt_one(seed: int, cycles: int, arena: str, config: dict, adapt_arena: str = ADAPT_ARENA,
              after_cycles: int = AFTER_CYCLES) -> dict[str, Any]:
    """One seed: learn, then each change with the four robots (picklable arguments, JSON-able result)."""
    t0 = time.perf_counter()
    cfg = ControllerConfig.from_dict(config)
    env = make_env(arena)
    rule = ClassRule()
    try:
        ctrl = OnlineController(env, "avoid", cfg, seed=seed)
        ctrl.run(cycles)
        window = ctrl.config.window_cycles
        before = ctrl.windows[-1].measures if ctrl.windows else None
        learned = before is not None and classify("avoid", [before], ctrl.window_seconds, rule) == "learned"
        state = ctrl.state_dict()
        events = []
        for name, change in _changes(adapt_arena):
            arms = {}
            for arm in ARMS:
                if arm == "fresh":
                    d = copy.deepcopy(state)
                    c = OnlineController.from_state_dict(env, d)  # the changed world is the learned one's
                    change(c)
                    fresh = OnlineController(env, "avoid", cfg, seed=seed + FRESH_SEED_OFFSET, _reset=False)
                    fresh.obs, fresh.counter = c.obs, c.counter
                    c = fresh
                else:
                    d = copy.deepcopy(state)
                    if arm == "frozen":
                        d["config"]["learn"] = False
                    c = OnlineController.from_state_dict(env, d)
                    if arm != "unchanged":
                        change(c)
                arms[arm] = _per_cycle(c, after_cycles)
            rec = _recovery(arms["learning"], window, rule.avoid_max_collisions)
            events.append({"event": name, "per_cycle": arms,
                           "windows": {a: _windows(v, window) for a, v in arms.items()},
                           "recovery_cycles": rec if learned else None})
        return {"seed": seed, "learned_before": learned, "before": before, "events": events,
                "wall_seconds": time.perf_counter() - t0}
    finally:
        env.close()


def _adapt_star(args):
    return adapt_one(*args)


def reproduce_adapt(*, runs: int = 12, cycles: int = paper.CYCLES, seed: int = 0, arena: str = "default",
                    jobs: int = 2, executor: str = "local", scheduler: str | None = None,
                    config: ControllerConfig | None = None, show_progress: bool = True,
                    adapt_arena: str = ADAPT_ARENA, after_cycles: int = AFTER_CYCLES):
    """The adaptation protocol over ``runs`` seeds; (results dict, raw runs)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    cconf = ControllerConfig.for_task("avoid", config)
    args = [(s, cycles, arena, cconf.to_dict(), adapt_arena, after_cycles) for s in range(seed, seed + runs)]
    t0 = time.perf_counter()
    if jobs <= 1 or runs == 1:
        raw = [_adapt_star(a) for a in args]
    else:
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            raw = list(pool.map(_adapt_star, args))
    env = make_env(arena)
    cycle_s = TOURNAMENT_SIZE * env_eval_period(env)
    env.close()
    meta = {"cycle_s": cycle_s, "arena": arena, "adapt_arena": adapt_arena, "seed": seed, "cycles_learned": cycles,
            "after_cycles": after_cycles, "controller": cconf.to_dict(), "jobs": jobs,
            "wall_seconds": round(time.perf_counter() - t0, 2), "seeds": [r["seed"] for r in raw]}
    return summarize_adapt(raw, meta), raw


def summarize_adapt(raw: list[dict], config: dict) -> dict[str, Any]:
    """results.json of ``reproduce adapt``: per change, collisions per window after it, per robot."""
    window = config["controller"]["window_cycles"]
    learned = [i for i, r in enumerate(raw) if r["learned_before"]]
    events = []
    for k, ev in enumerate(raw[0]["events"]):
        arms = {}
        for arm in ARMS:
            per = [r["events"][k]["windows"][arm] for r in raw]
            arr = np.asarray(per, dtype=float)
            arms[arm] = {"per_run": per, "median": np.median(arr, axis=0).tolist(),
                         "median_learned": (np.median(arr[learned], axis=0).tolist() if learned else None)}
        rec = [raw[i]["events"][k]["recovery_cycles"] for i in learned]
        ok = [c for c in rec if c is not None]
        first = {a: arms[a]["median"][0] for a in ARMS}
        events.append({
            "event": ev["event"], "arms": arms,
            "windows_after": [i * window for i in range(len(arms["learning"]["median"]))],
            "recovery_cycles_learned_runs": rec,
            "recovered_runs": len(ok), "learned_runs": len(learned),
            "median_recovery_cycles": float(np.median(ok)) if ok else None,
            "beats_frozen_and_fresh_first_window": bool(first["learning"] < first["frozen"]
                                                        and first["learning"] < first["fresh"]),
        })
    return {"task": "adapt", "metric": "collisions", "runs": len(raw), "learned_runs": len(learned),
            "learned_seeds": [raw[i]["seed"] for i in learned], "events": events,
            "paper_seconds": paper.ADAPT_SECONDS, "config": config,
            "before": [r["before"] for r in raw]}
