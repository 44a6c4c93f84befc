"""Why avoid fails on some arenas: hook the controller on seeds 1000+ and measure.

python scripts/diag_avoid.py ARENA [--seeds 1000-1011] [--jobs 2] [--set k=v ...] [--cycles N]
    [--windows]
Per run: primitive share and contact share in the last window, wheel speeds
there, the max front proximity 1 and 2 evaluations before each new contact,
the spread of the settled tournaments' fitness in the last window, and where
the robot was pressed at the end (pose, the 8 proximity readings) with what
each GO AHEAD individual commands there (12 alike: the population converged), and how many of
GO AHEAD's individuals at the end steer away from a crowded side (see steering); over all runs,
how GO AHEAD's matches between a contestant that steers and one that does not went (match_summary).
``--cycles N`` runs N cycles (the last window is the last 100); ``--windows`` prints a line per
window (floor cells, collisions, who is in control, how the commands in control curve, what each
population commands in the open, see open_kinds) and, over all runs, the windows that circle on a
spot (fewer than ClassRule.min_floor_cells cells, moving) against the others (circling_summary).
``--cover [--try "k=v ..."]...`` runs plain runs per configuration instead (no hooks) and prints
the protocol's average of the last three windows, the classes of the last window and the windows
from cycle 1000 on that cover no ground (see cover).
"""
import argparse, json
from multiprocessing import Pool
import numpy as np
from cgps.robot.controller import OnlineController
from cgps.robot.behaviours import FRONT_PROX, PROX
from cgps.robot.measures import ClassRule

CYCLES = 1100
#: Command kinds (left, right) as open_kinds and the window lines count them.
KINDS = ("straight", "curve", "spin", "back", "stop")


def kind(l, r):
    """What a command (l, r) does: "straight" (both ahead, within 1 of each other), "curve" (both
    ahead or one stopped, further apart), "spin" (opposite signs), "back" or "stop"."""
    if l == 0 and r == 0:
        return "stop"
    if l * r < 0:
        return "spin"
    if l <= 0 and r <= 0:
        return "back"
    return "straight" if abs(l - r) <= 1 and l > 0 and r > 0 else "curve"


def open_frame(speed=7):
    """A frame in the open: no proximity reading, both wheels at ``speed``."""
    f = np.zeros(20, dtype=np.int32)
    f[16:18] = speed
    return f


def open_kinds(prim, pop):
    """How many of ``pop``'s individuals command each of KINDS in the open (open_frame), and the
    distinct commands with their counts."""
    x = prim.inputs(open_frame())
    cmds = [tuple(int(v) for v in prim.action(ind.fn(x))) for ind in pop.individuals]
    counts = [sum(1 for c in cmds if kind(*c) == k) for k in KINDS]
    distinct = {}
    for c in cmds:
        distinct[c] = distinct.get(c, 0) + 1
    return counts, sorted(distinct.items(), key=lambda kv: -kv[1])


def steering(ga, pop):
    """How many of GO AHEAD's individuals steer away from a crowded side, on both sides, on one or
    on neither: fed the inputs of a clear front with the right (then the left) side crowded, a
    program steers from that side if the wheel on the other side runs slower (the robot turns away,
    as the identity program does).  Returns [both, one, neither]."""
    counts = [0, 0, 0]
    frames = []
    for ind in pop.individuals:
        counts[2 - steers(ga, ind, probe_inputs(ga))] += 1
    return counts


def probe_inputs(ga):
    """GO AHEAD's inputs for a clear front with the right side crowded (sensors 4-5 at 900), then
    the left (0-1), both wheels at 7."""
    out = []
    for crowded in ((4, 5), (0, 1)):
        f = np.zeros(20, dtype=np.int32)
        prox = f[PROX].copy()
        prox[list(crowded)] = 900
        f[PROX] = prox
        f[16:18] = 7
        out.append(ga.inputs(f))
    return out


def steers(ga, ind, probes):
    """From how many sides (0-2) individual ``ind`` turns away: the wheel on the other side slower."""
    right, left = ga.action(ind.fn(probes[0])), ga.action(ind.fn(probes[1]))
    return int(right[0] < right[1]) + int(left[1] < left[0])


def match_summary(res):
    """GO AHEAD's matches between contestants that steer from a different number of sides: how
    often the more-steering one won, with and without a bump (a mean fitness under -20) in
    either contest."""
    rows = []
    for r in res:
        for s, f in r["ga_matches"]:
            for a, b in ((0, 1), (2, 3)):
                if s[a] != s[b]:
                    hi, lo = (a, b) if s[a] > s[b] else (b, a)
                    rows.append((f[hi], f[lo]))
    if not rows:
        return "GO AHEAD matches between contestants that steer differently: none"
    m = np.array(rows)
    won, bump = m[:, 0] > m[:, 1], (m[:, 0] < -20) | (m[:, 1] < -20)
    quiet = ~bump
    return ("GO AHEAD matches between contestants that steer differently: %d, the more-steering won "
            "%.2f; without a bump in either contest %d, won %.2f (mean fitness %.1f against %.1f); "
            "with a bump %d, won %.2f" % (len(m), won.mean(), quiet.sum(), won[quiet].mean() if quiet.any() else -1,
                                          m[quiet, 0].mean() if quiet.any() else 0,
                                          m[quiet, 1].mean() if quiet.any() else 0, bump.sum(),
                                          won[bump].mean() if bump.any() else -1))


def circling(w, rule=ClassRule()):
    """Whether window ``w`` circles on a spot: moving, over fewer than the rule's floor cells."""
    return w["mm"] >= rule.min_mm and 0 < w["cells"] < rule.min_floor_cells


def window_line(w, prims):
    """One window: cycle, cells, collisions, share, the kinds of the commands in control per
    primitive (KINDS), the mean fitness per primitive, SELECT's mean reward, the open commands."""
    cm = " ".join("%s %s" % (p[:5], "/".join(str(v) for v in k)) for p, k in zip(prims, w["cmds"]))
    op = " ".join("%s %s %s" % (p[:5], "/".join(str(v) for v in k), d[:2]) for p, (k, d) in zip(prims, w["open"]))
    fit = " ".join("%.1f" % f if f is not None else "-" for f in w["fit"])
    return ("%5d%s cells %3d coll %3d share %s | in control %s | fit %s reward %.2f | open %s"
            % (w["cycle"], "*" if circling(w) else " ", w["cells"], w["collisions"],
               "/".join("%.2f" % x for x in w["share"]), cm, fit, w["reward"], op))


def circling_summary(res):
    """Over all runs' windows from cycle 1000 on: circling windows against the others: who is in
    control, the kinds of its commands, the open commands of GO AHEAD's population, and how its
    matches between a curving and a straight contestant went (in the open, KINDS)."""
    groups = {True: [], False: []}
    for r in res:
        for w in r["windows"]:
            if w["cycle"] >= 1000:
                groups[circling(w)].append(w)
    lines = []
    for circ, ws in ((True, groups[True]), (False, groups[False])):
        if not ws:
            lines.append(("circling" if circ else "other") + " windows: none")
            continue
        k = len(ws[0]["share"])
        share = [np.mean([w["share"][i] for w in ws]) for i in range(k)]
        cmds = [np.sum([w["cmds"][i] for w in ws], axis=0) for i in range(k)]
        opn = [np.sum([w["open"][i][0] for w in ws], axis=0) for i in range(k)]
        fit = [np.mean([w["fit"][i] for w in ws if w["fit"][i] is not None] or [np.nan]) for i in range(k)]
        m = [0, 0, 0.0, 0.0]  # matches curve vs straight: n, curve won, mean fits
        for w in ws:
            for p, kinds, f in w["tours"]:
                if p != 0:
                    continue
                for a, b in ((0, 1), (2, 3)):
                    if {kinds[a], kinds[b]} == {"curve", "straight"}:
                        cu, st = (a, b) if kinds[a] == "curve" else (b, a)
                        m[0] += 1
                        m[1] += f[cu] > f[st]
                        m[2] += f[cu]
                        m[3] += f[st]
        lines.append("%s windows %d: share %s; commands in control %s (%s); mean fitness %s; "
                     "GO AHEAD's population in the open %s; its matches curve vs straight %d, curve won "
                     "%.2f (mean fitness %.1f against %.1f)"
                     % ("circling" if circ else "other", len(ws), [round(x, 2) for x in share],
                        [c.tolist() for c in cmds], "/".join(KINDS), [round(x, 1) for x in fit],
                        [o.tolist() for o in opn], m[0], m[1] / max(1, m[0]),
                        m[2] / max(1, m[0]), m[3] / max(1, m[0])))
    return "\n".join(lines)


def one(args):
    arena, seed, sets, cycles = args
    LAST = (cycles - 100) * 4  # evaluations before the last window
    c = OnlineController.on_arena(arena, "avoid", seed, sets)
    env = c.env
    rec = []  # per evaluation: p, maxfront before, contact after, bumps, speeds(l,r) after
    tours = []  # (evaluation, primitive, fits)
    orig = c._settle
    probes = probe_inputs(c.primitives[0])
    ga_matches = []  # GO AHEAD's tournaments: (sides each contestant steers from, fitnesses)

    open_x = [p.inputs(open_frame()) for p in c.primitives]
    win_tours = []  # this window's tournaments: (primitive, open kinds of the 4, their fitness)

    def settle(pop, pend):
        k = c.populations.index(pop) if pop in c.populations else -1
        tours.append((c.evaluations, k, list(pend.fits)))
        if k == 0:
            ga_matches.append(([steers(c.primitives[0], pop.individuals[i], probes) for i in pend.idx],
                               list(pend.fits)))
        if k >= 0:
            win_tours.append((k, [kind(*(int(v) for v in c.primitives[k].action(
                pop.individuals[i].fn(open_x[k])))) for i in pend.idx], list(pend.fits)))
        orig(pop, pend)
    c._settle = settle
    events = []  # last window: per evaluation, what was fed and done (for the contacts' story)
    windows = []  # per window: its measures, who was in control, the kinds of the commands in
    # control per primitive, what each population commands in the open, its tournaments
    win_cmds = [[0] * len(KINDS) for _ in c.primitives]
    win_fit = [[0.0, 0] for _ in c.primitives]
    win_reward = 0.0
    for _ in range(cycles * 4):
        before = c.obs
        nwin = len(c.windows)
        s = c.step()
        win_cmds[s.primitive][KINDS.index(kind(int(s.action[0]), int(s.action[1])))] += 1
        win_fit[s.primitive][0] += s.fitness
        win_fit[s.primitive][1] += 1
        win_reward += s.reward
        if len(c.windows) > nwin:
            w = c.windows[-1]
            windows.append({"cycle": w.start_cycle, "cells": w.measures["floor_cells"],
                            "mm": w.measures["mm_travelled"], "collisions": w.measures["collisions"],
                            "share": w.primitive_share, "cmds": win_cmds,
                            "fit": [f / n if n else None for f, n in win_fit],
                            "reward": win_reward / (c.config.window_cycles * 4),
                            "open": [open_kinds(p, pop) for p, pop in zip(c.primitives, c.populations)],
                            "tours": win_tours})
            win_cmds = [[0] * len(KINDS) for _ in c.primitives]
            win_fit = [[0.0, 0] for _ in c.primitives]
            win_reward = 0.0
            win_tours = []
        if c.evaluations > LAST:
            prim = c.primitives[s.primitive]
            events.append({"p": s.primitive, "in": prim.inputs(before).tolist(),
                           "cmd": [int(s.action[0]), int(s.action[1])],
                           "spd_before": before[16:18].tolist(), "spd_after": c.obs[16:18].tolist(),
                           "contact": bool(s.info.get("in_contact", False)),
                           "bumps": int(s.info.get("bumps", 0))})
        rec.append((s.primitive, int(max(before[FRONT_PROX].tolist())),
                    bool(s.info.get("in_contact", False)), float(s.info.get("bumps", 0)),
                    float(s.action[0]), float(s.action[1]), int(max(before[PROX][6:8].tolist()))))
    ga = c.primitives[0]
    steer = steering(ga, c.populations[0])
    pressed_at = None
    if env.unwrapped.in_contact:
        x = ga.inputs(c.obs)
        pressed_at = {"pose": [round(float(v), 1) for v in env.unwrapped.pose],
                      "prox": c.obs[PROX].tolist(), "speeds": c.obs[16:18].tolist(),
                      "inputs": x.tolist(),
                      "commands": [ga.action(ind.fn(x)).astype(int).tolist()
                                   for ind in c.populations[0].individuals]}
    env.close()
    r = np.array(rec)
    prims = [p.name for p in c.primitives]
    last = r[LAST:]
    contact = r[:, 2].astype(bool)
    newc = [i for i in range(2, len(r)) if contact[i] and not contact[i - 1]]
    bumps_idx = [i for i in range(2, len(r)) if r[i, 3] > 0]
    # the story of each new contact of the last window: who was in control the evaluation
    # before and at it, what it commanded, whether the wheels were stalled (both 0) or
    # turning on the spot (l + r = 0, l != 0) before, and how long the contact lasted
    stories = []
    for i in range(1, len(events)):
        if events[i]["contact"] and not events[i - 1]["contact"]:
            j = i
            while j < len(events) and events[j]["contact"]:
                j += 1
            stories.append({"prev": events[i - 1], "at": events[i], "evals": j - i,
                            "after": events[j] if j < len(events) else None})
    out = {"seed": seed, "prims": prims, "pressed_at_end": pressed_at, "stories": stories, "steer": steer,
           "windows": windows,
           "ga_matches": ga_matches,
           "last_cmds": [e["cmd"] for e in events],
           "last_bumps": float(last[:, 3].sum()),
           "last_contact": float(last[:, 2].mean()),
           "share": [float((last[:, 0] == k).mean()) for k in range(len(prims))],
           "contact_share_by_prim": [float(last[last[:, 0] == k, 2].mean()) if (last[:, 0] == k).any() else -1
                                     for k in range(len(prims))],
           "speed_last_mean": [float(last[:, 4].mean()), float(last[:, 5].mean())],
           "speed_in_contact": [float(last[last[:, 2] > 0, 4].mean()) if (last[:, 2] > 0).any() else None,
                                float(last[last[:, 2] > 0, 5].mean()) if (last[:, 2] > 0).any() else None],
           # the front max read at the start of the contact's evaluation (1 before) and of the one before (2 before)
           "prox1_before_bump": [int(r[i, 1]) for i in bumps_idx],
           "prox2_before_bump": [int(r[i - 1, 1]) for i in bumps_idx],
           "prim_at_bump": [int(r[i, 0]) for i in bumps_idx],
           "prim_before_bump": [int(r[i - 1, 0]) for i in bumps_idx],
           "speed_before_bump": [float(r[i - 1, 4] + r[i - 1, 5]) / 2 for i in bumps_idx],
           "new_prox1": [int(r[i, 1]) for i in newc],
           "new_prox2": [int(r[i - 1, 1]) for i in newc],
           "new_prim": [int(r[i, 0]) for i in newc],
           "new_cmd_speed": [float(r[i, 4] + r[i, 5]) / 2 for i in newc],
           "pressed_prox": [int(r[i, 1]) for i in range(1, len(r)) if contact[i - 1]],
           "pressed_cmd": [[int(r[i, 0]), float(r[i, 4]), float(r[i, 5]), int(r[i, 1]), int(r[i, 6])] for i in range(LAST, len(r)) if contact[i - 1]],
           "tours_last": [(e, k, f) for e, k, f in tours if e >= LAST]}
    return out


def cover(arena, seeds, cycles, tries, jobs, start=1000):
    """``--cover``: per configuration of ``tries`` (sweep.py's --try form), plain runs (no hooks):
    the protocol's average of the last three windows (best and worst run left out), the mean of
    the runs' last three windows, learned / parked / not_learned of the last window, and the
    windows from cycle ``start`` on that cover no ground (fewer than ClassRule.min_floor_cells
    floor cells: shuttling, circling or parked on a spot), in all and per run."""
    import concurrent.futures as cf, multiprocessing as mp
    from sweep import _work, build_config, parse_try
    from cgps.robot.controller import ControllerConfig
    from cgps.robot.experiments import RunSpec
    from cgps.robot.measures import classify
    rule = ClassRule()
    jobs_ = []
    for t in tries:
        over, consts = parse_try(t)
        cfg = ControllerConfig.for_task("avoid", build_config(over)).to_dict()
        jobs_ += [(RunSpec("avoid", s, cycles, arena, cfg), consts) for s in seeds]
    n = len(seeds)
    print(f"avoid on {arena}, seeds {seeds[0]}-{seeds[-1]}, {cycles} cycles; windows covering < "
          f"{rule.min_floor_cells:g} cells from cycle {start} on", flush=True)
    with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        done = pool.map(_work, jobs_)  # in order: each configuration's line as soon as its runs are in
        for t in tries:
            _cover_line(t, [next(done) for _ in seeds], rule, start)


def _cover_line(t, runs, rule, start):
    """One --cover line: configuration ``t``'s runs."""
    from cgps.robot.measures import classify
    n = len(runs)
    if True:
        m = np.array([r["measures"][-3:] for r in runs])
        prot = np.sort(m, axis=0)[1:-1].mean(axis=0) if n > 2 else m.mean(axis=0)
        cls = [classify("avoid", r["window_measures"], r["window_s"]) for r in runs]
        stuck = [sum(1 for k, w in enumerate(r["window_measures"]) if k * 100 >= start
                     and w["floor_cells"] < rule.min_floor_cells) for r in runs]
        print(f"{t or '(defaults)':50s} protocol {'/'.join('%.1f' % v for v in prot)}  mean last3 "
              f"{m.mean():5.2f}  learned/parked/not {cls.count('learned')}/{cls.count('parked')}/"
              f"{cls.count('not_learned')}  not covering {sum(stuck)} {stuck}", flush=True)
        bad = [f"{r['seed']} {k}" for r, k in zip(runs, cls) if k != "learned"]
        if bad:
            print(f"{'':50s} not learned at the end: {', '.join(bad)}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("arena")
    ap.add_argument("--seeds", default="1000-1011")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out")
    ap.add_argument("--cycles", type=int, default=CYCLES)
    ap.add_argument("--windows", action="store_true", help="a line per window, and circling_summary")
    ap.add_argument("--cover", action="store_true", help="plain runs per --try: classes, windows not covering ground")
    ap.add_argument("--try", dest="tries", action="append", default=[])
    a = ap.parse_args()
    from sweep import seeds_of

    seeds = seeds_of(a.seeds)
    if any(s in range(12) for s in seeds):
        ap.error("seeds 0-11 are the reported ones: tune on others")
    if a.cover:
        return cover(a.arena, seeds, a.cycles, a.tries or [""], a.jobs)
    with Pool(a.jobs) as pool:
        res = pool.map(one, [(a.arena, s, a.set, a.cycles) for s in seeds])
    if a.out:
        json.dump(res, open(a.out, "w"))
    for r in res:
        if a.windows:
            print(r["seed"], "windows (* circling on a spot):")
            for w in r["windows"]:
                print("  ", window_line(w, r["prims"]))
        print(r["seed"], "bumps", r["last_bumps"], "contact %.2f" % r["last_contact"],
              "share", [round(x, 2) for x in r["share"]],
              "contact|prim", [round(x, 2) for x in r["contact_share_by_prim"]],
              "spd", [round(x, 1) for x in r["speed_last_mean"]],
              "GO AHEAD steers both/one/no side", r["steer"])
        cmd = r["last_cmds"]
        print("   last window's commands: ahead %.2f back %.2f spin %.2f (both wheels > 0, < 0, opposite)"
              % tuple(sum(1 for l, rr in cmd if t(l, rr)) / max(1, len(cmd)) for t in (
                  lambda l, rr: l > 0 and rr > 0, lambda l, rr: l < 0 and rr < 0, lambda l, rr: l * rr < 0)))
        st = r["stories"]
        if st:
            by = [sum(1 for x in st if x["at"]["p"] == k) for k in range(len(r["prims"]))]
            lens = sorted(x["evals"] for x in st)
            spin = sum(1 for x in st if x["at"]["spd_after"][0] == -x["at"]["spd_after"][1] != 0)
            print("   new contacts", len(st), "by primitive at contact", by, "evals in contact (median)",
                  lens[len(lens) // 2], "turning on the spot at the contact's end", spin)
        if r["pressed_at_end"]:
            e = r["pressed_at_end"]
            print("   pressed at the end: pose", e["pose"], "prox", e["prox"],
                  "GO AHEAD inputs", e["inputs"], "commands", sorted(set(map(tuple, e["commands"]))))
    print(match_summary(res))
    if a.windows:
        print(circling_summary(res))


if __name__ == "__main__":
    main()
