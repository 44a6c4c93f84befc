"""Why wall following fails: hook the controller on seeds 1000+ and measure (docs/results.md).

    python scripts/diag_wall.py control --arena default --seeds 1000-1011
    python scripts/diag_wall.py select --arena cluttered --seeds 1000-1011 --choose rule
    python scripts/diag_wall.py hand --arena cluttered --seeds 1000-1002
    python scripts/diag_wall.py score --arena default --seeds 1000-1003
    python scripts/diag_wall.py signal --arena default --seeds 1000,1003,1008,1011
    python scripts/diag_wall.py exits --arena default --seeds 1000-1011
    python scripts/diag_wall.py memory --arena cluttered --seeds 1000-1003 [--cycles 1000]

``control`` (wall task, learning as configured): per run, in the first and the
last window, the band exits split by the primitive in control when the robot
left the band, SEEK OBSTACLE's share of control, mm in the band, mm along it
(cgps.robot.measures, ``mm_along_band``) and seconds in contact.

``select``: SELECT ACTION's choice replaced by a fixed one while the primitives
learn (``rule``: AVOID OBSTACLE when SELECT ACTION's proximity input, the
summed front proximity >> 6, exceeds ``--threshold``, else SEEK OBSTACLE;
``seek``; ``avoid``); per arena the paper's protocol of the exits at 0 and at
1000, the runs learned, the medians of the last window and SELECT ACTION's
reward per evaluation there (what its tournaments would have preferred).

``hand``: a hand-written follower, no learning (SEEK = the constant right curve
(8, 4), AVOID = the spin (-6, 6), switched as ``rule``); the measures of
cycles 100-200: what the class rule asks is within reach of a simple follower.

``score``: fixed behaviours, no learning (the follower = the identity program
on SEEK OBSTACLE's "follow" inputs; standing; spinning; shuttling to and fro;
straight ahead; a circle); 2 x 400 evaluations from each seed's start, the
second window's exits, mm along the band, collisions, and the mean per
evaluation of what each would be paid: SEEK's fitness in the configured mode
and in "front" mode, AVOID's, SELECT ACTION's wall reward.  Can one
evaluation's pay rank a follower above a stander, spinner or shuttler?

``signal`` (learning as configured): each SELECT ACTION individual's summed
reward over its 10 evaluations against the share of them SEEK OBSTACLE had;
the correlation, the means with SEEK in control under / over half the time,
the spread, and the share of periods charged an exit or a bump.  How well can
a tournament tell a SEEK-chooser from an AVOID-chooser?

``exits`` (learning as configured): every exit from the band in the first
and the last window, by where the robot was the evaluation before (the
nearest solid: "tip" when the centre was past a box's edges, i.e. going
round an outer corner or a wall's free end; "post" a cylinder; "face" beside
a flat side; "inner" when a second solid was within the band too), by the
primitive in control and whether SELECT ACTION had just switched, and what
the sensors read before (side: the nearer side's larger reading; "lost":
every front sensor read 0); per run, each population's settled tournaments.

``memory`` (the memory learner, ``--learner memory``'s MemoryConfig, ``--set`` its fields):
per run and window, the measures (exits, mm in and along the band, contact, floor cells), the
share of control steps ending in the band, and of the pairs driven: ahead (l + r > 0, |l - r| <=
10), arcs and pivots (|l - r| > 10), backing, standing; the nearer side's free space (the model's
free_left / free_right) at the control step before each exit, the wall view's recalled ``lost``
(steps since a side saw the wall, 0 past ``recall_steps``) at the step that exited and how many
steps in a row before it the sides saw nothing; at the steps with a recalled lost side
(``just_lost``), per kind of pair (toward the lost side, ahead, away, pivot/back/stand) its share
of the pairs driven, the realised reward that followed and the planner's best predicted value of
that kind; and how the planner's prediction
of the chosen pair compares with the target that followed (corr, bias) and with straight ahead.

``--set k=v`` overrides ControllerConfig fields as the CLI's ``--set`` does.
Seeds 0-11 and the reserved generated arenas are refused (scripts/sweep.py).
"""
from __future__ import annotations

import argparse
import collections
import json
from dataclasses import replace as dataclasses_replace
import sys
from multiprocessing import get_context

import numpy as np

from cgps import common
from cgps.robot.behaviours import (FRONT_PROX, SELECT_PROX_SHIFT, AvoidObstacle, Evaluation, SeekObstacle,
                                   SeekObstacleConfig)
from cgps.robot.controller import TOURNAMENT_SIZE, ControllerConfig, OnlineController, make_env
from cgps.robot.measures import MeasureCounter, classify

CYCLES = 1100
WINDOW = 100 * TOURNAMENT_SIZE  # evaluations per window
HAND_SEEK, HAND_AVOID = (8.0, 4.0), (-6.0, 6.0)


def _rule(obs, threshold: int) -> int:
    """0 (AVOID) when SELECT ACTION's proximity input exceeds ``threshold``, else 1 (SEEK)."""
    return 0 if (sum(obs[FRONT_PROX].tolist()) >> SELECT_PROX_SHIFT) > threshold else 1


def _controller(arena, seed, sets):
    config = common.override(ControllerConfig(), sets) if sets else None
    return OnlineController(make_env(arena), "wall", config, seed=seed)


def run_control(args):
    arena, seed, sets = args
    c = _controller(arena, seed, sets)
    names = [p.name for p in c.primitives]
    exits, share = collections.defaultdict(collections.Counter), collections.defaultdict(collections.Counter)
    last = 0.0
    for i in range(CYCLES * TOURNAMENT_SIZE):
        st = c.step()
        w = i // WINDOW
        exits[w][names[st.primitive]] += st.info["band_exits"] - last
        last = st.info["band_exits"]
        share[w][names[st.primitive]] += 1
    c.env.close()
    out = []
    for w in (0, len(c.windows) - 1):
        m = c.windows[w].measures
        out.append({"exits": dict(exits[w]), "seek": share[w]["seek_obstacle"] / WINDOW,
                    **{k: m[k] for k in ("band_exits", "mm_in_band", "mm_along_band", "contact_s")}})
    return seed, out


def run_select(args):
    arena, seed, sets, choose, threshold = args
    c = _controller(arena, seed, sets)
    pick = c._choose_primitive
    fixed = {"seek": 1, "avoid": 0}

    def choose_fixed(obs):
        pick(obs)  # SELECT ACTION's bookkeeping goes on; its choice is overridden
        c._choice = _rule(obs, threshold) if choose == "rule" else fixed[choose]
        return c._choice

    c._choose_primitive = choose_fixed
    rewards = []
    for _ in range(CYCLES * TOURNAMENT_SIZE):
        rewards.append(c.step().reward)
    c.env.close()
    ws = [w.measures for w in c.windows]
    return seed, ws, classify("wall", ws, c.window_seconds), float(np.mean(rewards[-WINDOW:]))


def run_hand(args):
    arena, seed, threshold = args
    env = make_env(arena)
    obs, info = env.reset(seed=seed)
    obs = np.asarray(obs, dtype=np.int32)
    counter = MeasureCounter()
    counter.rebase(info)
    for i in range(2 * WINDOW):
        if i == WINDOW:
            counter.take()
        a = np.array(HAND_AVOID if _rule(obs, threshold) == 0 else HAND_SEEK, dtype=np.float32)
        after, _, _, _, info = env.step(a)
        after = np.asarray(after, dtype=np.int32)
        counter.update(info, obs, after, 0.3, float(env.unwrapped.wall_band_mm))
        obs = after
    env.close()
    return seed, counter.take()


SCORED = {
    "stand": lambda seek, obs, i: (0.0, 0.0),
    "spin": lambda seek, obs, i: (-6.0, 6.0),
    "shuttle": lambda seek, obs, i: (7.0, 7.0) if i % 2 else (-8.0, -8.0),
    "straight": lambda seek, obs, i: (8.0, 8.0),
    "circle": lambda seek, obs, i: (2.0, 10.0),
}


def _follower(seek, obs, i):
    """The identity program on the "follow" inputs: r0, r1 to the motors."""
    return tuple(seek.action(seek.inputs(obs)[:2]))


def run_score(args):
    arena, seed, sets, name = args
    config = common.override(ControllerConfig(), sets) if sets else ControllerConfig()
    follow = SeekObstacle(dataclasses_replace(config.seek_obstacle, mode="follow"))
    seek, front = SeekObstacle(config.seek_obstacle), SeekObstacle(SeekObstacleConfig(mode="front"))
    avoid = AvoidObstacle(config.avoid_obstacle)
    from cgps.robot.tasks import WallFollowing
    task = WallFollowing(config.wall_task)
    act = _follower if name == "follower" else SCORED[name]
    env = make_env(arena)
    obs, info = env.reset(seed=seed)
    obs = np.asarray(obs, dtype=np.int32)
    counter = MeasureCounter()
    counter.rebase(info)
    pay = collections.defaultdict(float)
    for i in range(2 * WINDOW):
        if i == WINDOW:
            counter.take()
        a = np.array(act(follow, obs, i), dtype=np.float32)
        after, _, _, _, info = env.step(a)
        after = np.asarray(after, dtype=np.int32)
        ev = Evaluation(obs, after, a, info)
        for k, f in (("seek", seek.fitness), ("seek_front", front.fitness), ("avoid", avoid.fitness),
                     ("select", lambda e: task.observe(e)[0])):
            pay[k] += f(ev) / (2 * WINDOW)
        counter.update(info, obs, after, 0.3, float(env.unwrapped.wall_band_mm))
        obs = after
    env.close()
    return name, counter.take(), dict(pay)


def run_signal(args):
    arena, seed, sets = args
    c = _controller(arena, seed, sets)
    seek = [p.name for p in c.primitives].index("seek_obstacle")
    rewards, shares, hit, acc, n, h = [], [], [], 0.0, 0, False
    for _ in range(CYCLES * TOURNAMENT_SIZE):
        st = c.step()
        acc += st.reward
        n += st.primitive == seek
        h = h or st.measure > 0 or st.info.get("bumps", 0) > 0
        if c._sel_left == 0:  # the SELECT ACTION individual's period ends
            rewards.append(acc)
            shares.append(n / c.config.slow_factor)
            hit.append(h)
            acc, n, h = 0.0, 0, False
    c.env.close()
    return seed, rewards, shares, hit


def _where(arena, x, y, reach):
    """Where the centre (x, y) is: (kind, the nearest solid's name) -- see ``exits``."""
    ds = []
    for s, (cyl, cx, cy, c, sn, hx, hy) in zip(arena.solids, arena._solid_params):
        dx, dy = x - cx, y - cy
        if cyl:
            ds.append((float(np.hypot(dx, dy)) - hx, "post", s.name))
            continue
        qx, qy = abs(c * dx + sn * dy) - hx, abs(c * dy - sn * dx) - hy
        if qx > 0.0 and qy > 0.0:
            ds.append((float(np.hypot(qx, qy)), "tip", s.name))
        else:
            ds.append((max(qx, qy), "face", s.name))
    ds.sort()
    kind = "inner" if len(ds) > 1 and ds[1][0] <= reach and ds[0][1] != "tip" else ds[0][1]
    return kind, ds[0][2]


def run_exits(args):
    arena, seed, sets = args
    c = _controller(arena, seed, sets)
    names = [p.name for p in c.primitives]
    geo = c.env.unwrapped.arena
    reach = float(c.env.unwrapped.wall_band_mm) + float(c.env.unwrapped.spec_robot.body_radius_mm)
    rows = []  # (window, kind, solid, primitive, switched, side reading, front reading, lost)
    prev_info, prev_p, last = None, None, 0
    n = CYCLES * TOURNAMENT_SIZE
    for i in range(n):
        obs = c.obs
        st = c.step()
        if st.info["band_exits"] > last and prev_info is not None:
            x, y = prev_info["pose"][0], prev_info["pose"][1]
            kind, solid = _where(geo, x, y, reach)
            pr = obs[FRONT_PROX].tolist()
            rows.append((i // WINDOW, kind, solid, names[st.primitive], st.primitive != prev_p,
                         max(max(pr[0], pr[1]), max(pr[4], pr[5])), max(pr[2], pr[3]), not any(pr)))
        last, prev_info, prev_p = st.info["band_exits"], st.info, st.primitive
    tourn = {p.name: pop.tournaments for p, pop in zip(c.primitives, c.populations)}
    tourn["select_action"] = c.select_population.tournaments
    c.env.close()
    return seed, rows, tourn, (n // WINDOW) - 1


def run_memory(args):
    """The memory learner on the wall task, hooked: per window what it did and predicted."""
    from cgps.robot.learners import memory as M

    arena, seed, sets, cycles = args
    cfg = common.override(M.MemoryConfig(), sets) if sets else None
    env = make_env(arena)
    lr = M.MemoryLearner(env, "wall", cfg, seed=seed)
    band = float(env.unwrapped.wall_band_mm)
    steps = []  # per control step: cycle, pair, predicted (chosen, ahead), free (l, r, f, b), in band, exited
    orig_choose, orig_observe = lr._choose, lr.task.observe
    cand = lr.candidates
    straight = cand[:, 0] == cand[:, 1]   # the fastest straight pair (drive "turn": its one)
    ahead = int(np.flatnonzero(straight & (cand[:, 0] == cand[straight, 0].max()))[0])

    def choose(obs, u, positions):
        c, explored = orig_choose(obs, u, positions)
        w = lr.scales()[positions] if lr.config.learn else None
        pred = None
        if w is not None:
            out = np.stack([lr.predict(obs, lr.population.individuals[i]) for i in positions])
            if lr._plan_gate is not None:
                out = out * lr._plan_gate(lr._cases)
            cols = lr._cases if lr.features is None else lr.features(lr._cases)
            pred = M.predict_with(w, cols, out).mean(axis=0)
            if lr.config.predict == "pain":
                pred = pred + lr._plan_pleasure
        steps.append({"cycle": lr.cycle, "pair": cand[c].tolist(), "explored": explored,
                      "free": list(M.free_space(obs)), "lost": int(lr._cases[c][M.LOST_COLUMN]),
                      "pred": None if pred is None else (float(pred[c]), float(pred[ahead])),
                      "cat": _lost_cat(cand[c], steps_lost := int(lr._cases[c][M.LOST_COLUMN])),
                      "cat_best": None if pred is None or not steps_lost else {
                          k: float(pred[sel].max()) if (sel := np.array([_lost_cat(p, steps_lost) == k
                                                                         for p in cand])).any() else None
                          for k in LOST_CATS}})
        return c, explored

    def observe(ev):
        r = orig_observe(ev)
        d = ev.info.get("wall_distance")
        if steps:
            steps[-1]["inside"] = d is not None and float(d) <= band
            steps[-1]["d"] = None if d is None else float(d)
            steps[-1]["exit"] = bool(r[1])
            steps[-1]["u"] = r[0]
        return r

    lr._choose, lr.task.observe = choose, observe
    lr.run(cycles)
    env.close()
    # each step's realised discounted utility over the horizon (what the model's target holds)
    u = np.array([s.get("u", 0.0) for s in steps])
    H, disc = lr.config.horizon, lr.config.discount
    real = np.array([sum(disc ** j * u[i + j] for j in range(H) if i + j < len(u)) for i in range(len(u))])
    rows = []
    for w, win in enumerate(lr.windows):
        idx = [i for i, s in enumerate(steps) if w * 100 <= s["cycle"] < (w + 1) * 100]
        if not idx:
            continue
        ss = [steps[i] for i in idx]
        pr = np.array([s["pair"] for s in ss])
        turn = np.abs(pr[:, 0] - pr[:, 1])
        fwd = pr.sum(axis=1)
        m = win.measures or {}
        pre = [min(steps[i - 1]["free"][0], steps[i - 1]["free"][1]) for i in idx if steps[i].get("exit") and i]
        pp = [(steps[i]["pred"][0], real[i], steps[i]["pred"][1]) for i in idx if steps[i]["pred"] is not None]
        pp = np.array(pp) if pp else np.zeros((0, 3))
        rows.append({
            "w": w, "exits": m.get("band_exits", win.measure), "in_band_mm": round(m.get("mm_in_band", 0)),
            "along": round(m.get("mm_along_band", 0)), "contact": round(m.get("contact_s", 0), 1),
            "cells": m.get("floor_cells"), "mm": round(m.get("mm_travelled", 0)),
            "in_band": round(float(np.mean([s.get("inside", False) for s in ss])), 2),
            "ahead": round(float(((fwd > 0) & (turn <= 10)).mean()), 2),
            "turning": round(float((turn > 10).mean()), 2), "back": round(float(((fwd < 0) & (turn <= 10)).mean()), 2),
            "stand": round(float(((fwd == 0) & (turn == 0)).mean()), 2),
            "top": [(list(t), n) for t, n in collections.Counter(map(tuple, pr.tolist())).most_common(3)],
            "near_side_before_exit": collections.Counter(
                "<= 0" if v <= 0 else "1-40" if v <= 40 else "41-58" if v <= 58 else "59-61" if v <= 61 else "62-63"
                for v in pre).most_common(),
            "blind_in_band": _blind(steps, idx),
            "lost_before_exit": collections.Counter(
                _age(abs(steps[i]["lost"])) for i in idx if steps[i].get("exit")).most_common(),
            "blind_steps_before_exit": collections.Counter(
                _age(_blind_run(steps, i)) for i in idx if steps[i].get("exit")).most_common(),
            "just_lost": _just_lost(steps, idx, real),
            "pred_chosen": round(float(pp[:, 0].mean()), 1) if len(pp) else None,
            "real_chosen": round(float(pp[:, 1].mean()), 1) if len(pp) else None,
            "corr": round(float(np.corrcoef(pp[:, 0], pp[:, 1])[0, 1]), 2) if len(pp) > 2 and pp[:, 0].std() > 0 else None,
            "pred_ahead": round(float(pp[:, 2].mean()), 1) if len(pp) else None})
    return seed, rows, classify("wall", [w.measures for w in lr.windows], 120.0)


def _blind(steps, idx):
    """Per band of the wall distance after the step before (mm), the share of the control steps
    whose frame saw nothing on the sides and in front (free space 62-63: readings under about 10)."""
    out = {}
    for lo, hi in ((0, 25), (25, 30), (30, 35), (35, 40), (40, 50)):
        fr = [min(steps[i]["free"][:3]) >= 62 for i in idx if i and steps[i - 1].get("d") is not None
              and lo <= steps[i - 1]["d"] < hi]
        if fr:
            out[f"{lo}-{hi}"] = round(float(np.mean(fr)), 2)
    return out


#: What a pair does relative to the side the wall was lost on (``_lost_cat``).
LOST_CATS = ("toward", "ahead", "away", "pivot/back/stand")


def _lost_cat(pair, lost: int) -> str | None:
    """Forward and turning toward the side the wall was last seen on (|l - r| > 5), ahead, away;
    or not forward; None while no wall is recalled."""
    if not lost:
        return None
    l, r = int(pair[0]), int(pair[1])
    if l + r <= 0 or abs(l - r) >= 30:
        return "pivot/back/stand"
    toward = (r - l) if lost > 0 else (l - r)
    return "toward" if toward > 5 else "away" if toward < -5 else "ahead"


def _just_lost(steps, idx, real):
    """At the control steps with a recalled lost side: per kind of pair (LOST_CATS) its share of
    the pairs driven, the realised discounted reward that followed, and the planner's best
    predicted value of that kind (the mean over the steps)."""
    js = [i for i in idx if steps[i]["cat"] is not None]
    out = {"n": len(js)}
    for k in LOST_CATS:
        ch = [i for i in js if steps[i]["cat"] == k]
        best = [steps[i]["cat_best"][k] for i in js if steps[i]["cat_best"] and steps[i]["cat_best"][k] is not None]
        out[k] = (round(len(ch) / max(1, len(js)), 2), round(float(np.mean(real[ch])), 1) if ch else None,
                  round(float(np.mean(best)), 1) if best else None)
    return out


def _blind_run(steps, i) -> int:
    """How many control steps in a row up to step i (its own frame, the one before its move) the
    sides saw nothing (free space >= 62)."""
    n = 0
    while i - n >= 0 and min(steps[i - n]["free"][:2]) >= 62:
        n += 1
    return n


def _age(j: int) -> str:
    """A count of control steps as a range (the ``memory`` listing's lost / blind columns)."""
    for lo, hi in ((0, 0), (1, 2), (3, 5), (6, 10), (11, 30)):
        if lo <= j <= hi:
            return str(lo) if lo == hi else f"{lo}-{hi}"
    return "> 30"


def _bucket(reading: int) -> str:
    """A proximity reading as a range, for the ``exits`` listing."""
    for hi in (0, 20, 100, 300, 700):
        if reading <= hi:
            return f"<= {hi}"
    return "> 700"


def _trimmed(v):
    v = sorted(v)
    return float(np.mean(v[1:-1])) if len(v) > 2 else float(np.mean(v))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("control", "select", "hand", "score", "signal", "exits", "memory"))
    ap.add_argument("--arena", default="cluttered")
    ap.add_argument("--seeds", default="1000-1011")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--choose", choices=("rule", "seek", "avoid"), default="rule")
    ap.add_argument("--threshold", type=int, default=8)
    ap.add_argument("--cycles", type=int, default=CYCLES, help="memory: tournament cycles")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    a = ap.parse_args(argv)
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from sweep import REPORTED_SEEDS, seeds_of
    from cgps_sim.arenagen import is_reserved

    seeds = seeds_of(a.seeds)
    if set(seeds) & set(REPORTED_SEEDS) or is_reserved(a.arena):
        ap.error("seeds 0-11 and the reserved generated arenas are for reporting: diagnose on others")
    sets = list(a.sets)
    with get_context("spawn").Pool(a.jobs) as pool:
        if a.mode == "control":
            for seed, (w0, wl) in pool.map(run_control, [(a.arena, s, sets) for s in seeds]):
                print(f"{a.arena} {seed}: " + " -> ".join(
                    f"exits {w['band_exits']:.0f} (by {', '.join(f'{k} {v:.0f}' for k, v in w['exits'].items())}), "
                    f"SEEK {100 * w['seek']:.0f} %, in band {w['mm_in_band']:.0f}, along {w['mm_along_band']:.0f}, "
                    f"contact {w['contact_s']:.1f} s" for w in (w0, wl)))
        elif a.mode == "memory":
            for seed, rows, cls in pool.map(run_memory, [(a.arena, s, sets, a.cycles) for s in seeds]):
                print(f"{a.arena} {seed}: {cls}")
                for r in rows:
                    print("  " + json.dumps(r))
        elif a.mode == "select":
            res = pool.map(run_select, [(a.arena, s, sets, a.choose, a.threshold) for s in seeds])
            e0, el = (_trimmed([r[1][j]["band_exits"] for r in res]) for j in (0, -1))
            med = {k: float(np.median([r[1][-1][k] for r in res])) for k in ("mm_in_band", "mm_along_band",
                                                                               "contact_s")}
            cls = [r[2] for r in res]
            print(f"{a.arena}, SELECT ACTION fixed to {a.choose} (threshold {a.threshold}): exits {e0:.1f} -> "
                  f"{el:.1f}; learned {cls.count('learned')}/{len(res)}; last window medians: in band "
                  f"{med['mm_in_band']:.0f} mm, along {med['mm_along_band']:.0f} mm, contact {med['contact_s']:.1f} s; "
                  f"SELECT ACTION's reward per evaluation {np.median([r[3] for r in res]):.2f}")
        elif a.mode == "score":
            names = ("follower",) + tuple(SCORED)
            res = pool.map(run_score, [(a.arena, s, sets, n) for n in names for s in seeds])
            for n in names:
                rs = [r for r in res if r[0] == n]
                m = {k: float(np.mean([r[1][k] for r in rs])) for k in ("band_exits", "mm_along_band", "collisions")}
                p = {k: float(np.mean([r[2][k] for r in rs])) for k in rs[0][2]}
                print(f"{a.arena} {n:9s}: exits {m['band_exits']:4.1f}, along {m['mm_along_band']:5.0f} mm, "
                      f"collisions {m['collisions']:5.1f} a window; pay per evaluation: SEEK {p['seek']:6.1f} "
                      f"(front mode {p['seek_front']:6.1f}), AVOID {p['avoid']:6.1f}, SELECT ACTION {p['select']:6.1f}")
        elif a.mode == "signal":
            res = pool.map(run_signal, [(a.arena, s, sets) for s in seeds])
            r = np.concatenate([np.asarray(x[1]) for x in res])
            sh = np.concatenate([np.asarray(x[2]) for x in res])
            hit = np.concatenate([np.asarray(x[3]) for x in res])
            print(f"{a.arena}, seeds {a.seeds}, {len(r)} SELECT ACTION periods: corr(reward, SEEK share) "
                  f"{np.corrcoef(r, sh)[0, 1]:.2f}; mean reward SEEK < half {r[sh < 0.5].mean():.1f}, "
                  f">= half {r[sh >= 0.5].mean():.1f}; sd {r.std():.0f}; periods with an exit or a bump "
                  f"{hit.mean():.2f}")
        elif a.mode == "exits":
            res = pool.map(run_exits, [(a.arena, s, sets) for s in seeds])
            for seed, rows, tourn, lw in res:
                print(f"{a.arena} {seed}: tournaments {tourn}; exits first {sum(r[0] == 0 for r in rows)}, "
                      f"last {sum(r[0] == lw for r in rows)}")
            for label, w in (("first window", 0), ("last window", None)):
                rs = [r for _, rows, _, lw in res for r in rows if r[0] == (lw if w is None else w)]
                if not rs:
                    continue
                print(f"-- {label}: {len(rs)} exits over {len(res)} runs")
                for key, f in (("where", lambda r: r[1]), ("solid", lambda r: r[2]),
                               ("by", lambda r: r[3] + (" just switched" if r[4] else "")),
                               ("sensors before", lambda r: "lost (all 0)" if r[7] else
                                ("wall ahead (front > 300)" if r[6] > 300 else
                                 (f"side {_bucket(r[5])}"))),
                               ("SEEK's exits, where", lambda r: r[1] if r[3] == "seek_obstacle" else None),
                               ("SEEK's exits, side", lambda r: _bucket(r[5]) if r[3] == "seek_obstacle"
                                else None)):
                    cnt = collections.Counter(f(r) for r in rs)
                    cnt.pop(None, None)
                    print(f"   {key}: " + ", ".join(f"{k} {100 * v / len(rs):.0f} %" for k, v in cnt.most_common()))
        else:
            for seed, m in pool.map(run_hand, [(a.arena, s, a.threshold) for s in seeds]):
                print(f"{a.arena} {seed}, hand follower, cycles 100-200: exits {m['band_exits']:.0f}, in band "
                      f"{m['mm_in_band']:.0f} mm, along {m['mm_along_band']:.0f} mm, contact {m['contact_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
