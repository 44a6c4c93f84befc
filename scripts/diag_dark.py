"""Why hiding in the dark fails: hook the controller on seeds 1000+ and measure.

python scripts/diag_dark.py [--arena default] [--seeds 1000-1003] [--jobs 2] [--set k=v ...]

Per run (dark task, 1100 cycles): tournaments each population ran; the
primitive in control in the light and in the dark (all run, last window);
the share of dark evaluations in which the robot stood (|l|+|r| <= 2 measured);
what FIND DARK's population does in the dark and in the light (its programs run
on the dark and the light frames met: share that stop, mean speed); how SELECT ACTION's programs choose on
light and dark frames (share choosing FIND DARK); and the spread of SELECT
ACTION's settled tournament fitness (between-individual share of its variance
from the two matches' pairs).

Other measurements (``--mode``; each over seeds, the second half of CYCLES cycles):

- ``hand``: FIND DARK's population all the hand-made program
  (cgps.robot.behaviours.HAND_FIND_DARK), SELECT ACTION's all "choose FIND DARK",
  learning off: what the inputs and outputs allow (seconds in the dark per window; the plain
  light inputs, ``find_dark.follow_in_light=false``, which the program is written for).
- ``exits``: per contestant stint (its evaluations in a row) that starts in the
  dark, whether the robot leaves the dark during it, for untried individuals
  (never won a match: fresh offspring) and tried ones, per primitive.
- ``matches``: FIND DARK's matches where both contestants were mostly in the dark
  and one ended more evaluations standing (measured |l|+|r| <= 2): how often the
  stiller won; and how many matches were between a contestant in the dark and one
  in the light.
- ``compete``: half of FIND DARK's population the hand-made program, learning on,
  SELECT ACTION fixed to FIND DARK: how often it wins its matches against other
  programs, and how many copies are left after each 100 cycles.
- ``forget``: at each spell in the light of 30 s or more (second half), what FIND DARK's
  population does on a canonical dark frame (share standing) and what SELECT ACTION's chooses
  (share choosing FIND DARK on a light and a dark frame), when the spell starts and when it ends:
  whether the populations lose the task while the robot is in the light.
- ``light``: what the robot does in the light: the lengths of its spells in the
  light (s), its measured speed and time in contact there.
- ``seek``: the light, second half: the share of FIND DARK in control there; SELECT ACTION's
  matches whose two 3 s stints were both in the light (how many, how many decided by less than
  0.5 of reward, how often the contestant with more FIND DARK in control won); the mm each stint
  got closer to the nearest dark area (straight line, from the arena's geometry) with FIND DARK
  mostly in control or not, and the correlation of a stint's reward with that and with the change
  of the mean ambient reading; per primitive in the light, the mm closer per evaluation, the
  measured speed (|l| + |r|) and the share of evaluations ending in contact.
- ``history``: per window, the seconds in the dark, FIND DARK's programs standing on a canonical
  dark and a canonical light frame, and SELECT ACTION's choosing FIND DARK: when the populations
  settle, and on what.
- ``cover``: finding the dark where the light has no gradient.  From the arena's geometry: the
  reachable floor (GEO_GRID_MM cells, cgps_sim.arena.reachable_floor), each cell's distance along
  the floor to the nearest dark area (a flood fill), the start's (``geo_start_mm``) against the
  straight line (``line_start_mm``), and the noise-free mean ambient reading at the floor's cells
  binned by that distance (``amb_by_geo``: whether the light says anything on the way there).  From
  the run: the first entry into the dark (s) and, in the light before it (the whole run if never),
  the FLOOR_CELL_MM floor cells covered of those reachable, the nearest the robot got (along the
  floor), and per primitive in control the evaluations, the measured speed (|l| + |r|), the
  share in contact, the new cells entered per minute, the mm gained along the floor per
  evaluation and the share ``following`` (ending near the wall follower's line, FOLLOWING_NEAR,
  and driving ahead, FOLLOWING_SPEED); per window before the first entry, the nearest the robot
  got (mm along the floor) and the new cells entered (``nearest_new_by_window``).
- ``follower``: ``cover`` for the wall follower alone: FIND DARK's population all the identity
  program (IDENTITY: with ``find_dark.follow_in_light`` its light inputs are a wall follower's
  motors), SELECT ACTION fixed on FIND DARK, learning off.
- ``stand``: where the robot stands in the dark in the last window (the parked runs: in the
  dark but more than 20 % of the time against a wall).  Per run: the seconds in the dark and in
  contact while dark; per evaluation in the dark the clearance (mm from the body's edge to the
  nearest solid, from the arena's geometry) and the commanded |l| + |r| while in contact (a
  program pushing into the wall, or one that stood); the primitive in control while pressed;
  and from the geometry the reachable dark floor's share at least STAND_FREE_MM clear of every
  solid (whether the dark place has room to stand free at all).
- ``plain``: the runs alone (the seconds in the dark per window; the last line gives
  the paper's protocol at cycle 1000 with ``--cycles 1100``, as ``cgps reproduce dark``
  without its controls).
"""
import argparse
import json
import sys
from multiprocessing import Pool

import numpy as np

from cgps.gp.population import Population
from cgps.machine.program import Program
from cgps.robot.behaviours import AMB, FIND_DARK_FOLLOW, HAND_FIND_DARK, follow_closeness
from cgps.robot.controller import OnlineController

CYCLES = 1100
LAST = 1000 * 4


def _frames_stats(c, frames_dark, frames_light):
    """FIND DARK's programs on dark frames; SELECT ACTION's choices on dark and light frames."""
    k_fd = [p.name for p in c.primitives].index("find_dark")
    fd, pop = c.primitives[k_fd], c.populations[k_fd]
    stop, speed, stop_l, speed_l = [], [], [], []
    for ind in pop.individuals:
        for frames, st, spd in ((frames_dark, stop, speed), (frames_light, stop_l, speed_l)):
            for fr in frames:
                a = fd.action(ind.fn(fd.inputs(fr)))
                st.append(abs(a[0]) + abs(a[1]) <= 2)
                spd.append(abs(a[0]) + abs(a[1]))
    choose = {}
    for name, frames in (("dark", frames_dark), ("light", frames_light)):
        ch = []
        for ind in c.select_population.individuals:
            for fr in frames:
                ch.append(c.selector.choose(ind.fn(c.selector.inputs(fr, c.last_fitness))) == k_fd)
        choose[name] = float(np.mean(ch)) if ch else -1.0
    return {"fd_stop_in_dark": float(np.mean(stop)) if stop else -1.0,
            "fd_speed_in_dark": float(np.mean(speed)) if speed else -1.0,
            "fd_stop_in_light": float(np.mean(stop_l)) if stop_l else -1.0,
            "fd_speed_in_light": float(np.mean(speed_l)) if speed_l else -1.0,
            "select_fd_dark": choose["dark"], "select_fd_light": choose["light"]}


def _consts(consts):
    from cgps.robot import behaviours, tasks
    mods = {"behaviours": behaviours, "tasks": tasks}
    for item in consts:
        k, _, v = item.partition("=")
        mod, name = k.split(".", 1)
        if not hasattr(mods[mod], name):
            raise SystemExit(f"unknown constant {k}")
        old = getattr(mods[mod], name)
        setattr(mods[mod], name, type(old)(json.loads(v)) if not isinstance(old, bool) else v == "true")


def _frame(amb):
    """A canonical frame: every ambient sensor at ``amb``, nothing in IR range, standing."""
    f = np.zeros(20, dtype=np.int32)
    f[AMB] = amb
    return f


def one(args):
    arena, seed, sets, consts = args
    _consts(consts)
    c = OnlineController.on_arena(arena, "dark", seed, sets)
    env = c.env
    sel_t = []
    orig = c._settle

    def settle(pop, pend):
        if pop is c.select_population:
            sel_t.append(list(pend.fits))
        orig(pop, pend)
    c._settle = settle
    rec = []
    rng = np.random.default_rng(seed)
    frames_dark, frames_light = [], []
    for _ in range(CYCLES * 4):
        s = c.step()
        dark = bool(s.info.get("in_dark", False))
        sp = c.obs[16:18].tolist()
        rec.append((s.primitive, dark, abs(sp[0]) + abs(sp[1]) <= 2, float(np.mean(c.obs[AMB]))))
        if c.evaluations > LAST and rng.random() < 0.05:
            (frames_dark if dark else frames_light).append(c.obs.copy())
    env.close()
    r = np.array(rec, dtype=float)
    k_fd = [p.name for p in c.primitives].index("find_dark")
    out = {"seed": seed, "tournaments": {p.name: pop.tournaments for p, pop in zip(c.primitives, c.populations)}}
    out["tournaments"]["select"] = c.select_population.tournaments
    out["dark_s"] = [round(w.measure, 1) for w in c.windows]
    for lab, rr in (("all", r), ("last", r[LAST:])):
        d = rr[:, 1] > 0
        out[f"{lab}_dark_share"] = float(d.mean())
        out[f"{lab}_fd_in_light"] = float((rr[~d, 0] == k_fd).mean()) if (~d).any() else -1
        out[f"{lab}_fd_in_dark"] = float((rr[d, 0] == k_fd).mean()) if d.any() else -1
        out[f"{lab}_still_in_dark"] = float(rr[d, 2].mean()) if d.any() else -1
    out["amb_light_dark"] = [float(np.median(r[r[:, 1] == 0, 3])) if (r[:, 1] == 0).any() else -1,
                             float(np.median(r[r[:, 1] > 0, 3])) if (r[:, 1] > 0).any() else -1]
    out.update(_frames_stats(c, frames_dark[:20], frames_light[:20]))
    canon = {k: v for k, v in _frames_stats(c, [_frame(480)], [_frame(95)]).items()}
    out.update({"canon_" + k: v for k, v in canon.items()})
    f = np.array(sel_t)  # (n, 4) select tournaments' fitness
    out["select_fit_mean_sd"] = [float(f.mean()), float(f.std())] if len(f) else None
    return out


def _controller(arena, seed, sets):
    c = OnlineController.on_arena(arena, "dark", seed, sets)
    return c.env, c


def _fill(c, pop_index, programs):
    """Population ``pop_index`` (None: SELECT ACTION's) made of ``programs`` (as many as its size)."""
    old = c.select_population if pop_index is None else c.populations[pop_index]
    new = Population(old.n_inputs, old.n_outputs, old.config, programs=programs)
    if pop_index is None:
        c.select_population = new
    else:
        c.populations[pop_index] = new


def _fd_index(c):
    return [p.name for p in c.primitives].index("find_dark")


def _fix_select_on_find_dark(c):
    """SELECT ACTION always choosing FIND DARK (r[k] = 1 > 0 = the others)."""
    k, n = _fd_index(c), c.selector.n_outputs
    text = "".join(f"r{i} = r{i} ^ r{i}\n" for i in range(n) if i != k) + f"r{k} = r{k} ^ r{k}\nr{k} = r{k} + 1\n"
    _fill(c, None, [Program.from_text(text)] * c.select_population.config.size)


#: The hand-made program is written for the plain light inputs.
HAND_SETS = ["find_dark.follow_in_light=false"]


def mode_hand(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, HAND_SETS + sets + ["learn=false"])
    k = _fd_index(c)
    _fill(c, k, [Program.from_text(HAND_FIND_DARK)] * c.populations[k].config.size)
    _fix_select_on_find_dark(c)
    c.run(cycles)
    env.close()
    return {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows]}


def mode_exits(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    names = [p.name for p in c.primitives]
    stints, cur, state = [], [None], [False]
    orig = c._score_primitive

    def score(p, pend, ind, ev, fit):
        key = (p, id(pend), len(pend.fits))
        if cur[0] != key:
            cur[0] = key
            stints.append([p, ind.fitness is None, state[0], False, c.evaluations])
        d = bool(ev.info.get("in_dark", False))
        if stints[-1][2] and not d:
            stints[-1][3] = True
        state[0] = d
        orig(p, pend, ind, ev, fit)
    c._score_primitive = score
    c.run(cycles)
    env.close()
    half = c.evaluations // 2
    out = {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows]}
    for i, nm in enumerate(names):
        for untried in (False, True):
            s_ = [x for x in stints if x[4] > half and x[0] == i and x[1] == untried and x[2]]
            out[f"{nm}_{'untried' if untried else 'tried'}"] = [len(s_), sum(x[3] for x in s_)]
    return out


def mode_matches(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    k = _fd_index(c)
    where = {}
    orig_score, orig_settle = c._score_primitive, c._settle
    out = {"seed": seed, "dark_dark": 0, "stiller_won": 0, "stiller_lost": 0, "light_light": 0, "mixed": 0,
           "mixed_dark_won": 0}

    def score(p, pend, ind, ev, fit):
        if p == k:
            w = where.setdefault(id(pend), [])
            if len(w) <= len(pend.fits):
                w.append([0, 0, 0])  # evaluations in the dark, evaluations, evaluations ending standing
            sp = ev.after[16:18].tolist()
            w[-1][0] += bool(ev.info.get("in_dark", False))
            w[-1][1] += 1
            w[-1][2] += abs(sp[0]) + abs(sp[1]) <= 2
        orig_score(p, pend, ind, ev, fit)

    def settle(pop, pend):
        w = where.pop(id(pend), None)
        if pop is c.populations[k] and w is not None and c.evaluations > cycles * 2:
            for a, b in ((0, 1), (2, 3)):
                da, db = w[a][0] * 2 > w[a][1], w[b][0] * 2 > w[b][1]
                a_won = pend.fits[a] >= pend.fits[b]
                if da and db:
                    out["dark_dark"] += 1
                    if w[a][2] != w[b][2]:
                        out["stiller_won" if (w[a][2] > w[b][2]) == a_won else "stiller_lost"] += 1
                elif not da and not db:
                    out["light_light"] += 1
                else:
                    out["mixed"] += 1
                    out["mixed_dark_won"] += a_won == da
        orig_settle(pop, pend)
    c._score_primitive, c._settle = score, settle
    c.run(cycles)
    env.close()
    out["dark_s"] = [round(w.measure, 1) for w in c.windows]
    return out


def mode_compete(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, HAND_SETS + sets)
    k = _fd_index(c)
    hand = Program.from_text(HAND_FIND_DARK)
    _fill(c, k, [hand if i % 2 == 0 else ind.program for i, ind in enumerate(c.populations[k].individuals)])
    _fix_select_on_find_dark(c)
    out = {"seed": seed, "hand_won": 0, "hand_lost": 0, "copies": []}
    orig = c._settle

    def settle(pop, pend):
        if pop is c.populations[k]:
            for a, b in ((0, 1), (2, 3)):
                ha = pop.individuals[pend.idx[a]].program == hand
                hb = pop.individuals[pend.idx[b]].program == hand
                if ha != hb:
                    out["hand_won" if (pend.fits[a] >= pend.fits[b]) == ha else "hand_lost"] += 1
        orig(pop, pend)
    c._settle = settle
    for _ in range(cycles // 100):
        c.run(100)
        out["copies"].append(sum(ind.program == hand for ind in c.populations[k].individuals))
    env.close()
    out["dark_s"] = [round(w.measure, 1) for w in c.windows]
    return out


def mode_light(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    rec = []
    for _ in range(cycles * 4):
        s = c.step()
        sp = c.obs[16:18].tolist()
        rec.append((bool(s.info.get("in_dark", False)), bool(s.info.get("in_contact", False)),
                    abs(sp[0]) + abs(sp[1])))
    env.close()
    r = rec[len(rec) // 2:]
    light = [q for q in r if not q[0]]
    spells, n = [], 0
    for q in r:
        if not q[0]:
            n += 1
        elif n:
            spells.append(round(n * c.eval_period))
            n = 0
    return {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows],
            "light_share": round(len(light) / len(r), 2),
            "light_speed": round(float(np.mean([q[2] for q in light])), 1) if light else -1,
            "light_contact": round(float(np.mean([q[1] for q in light])), 2) if light else -1,
            "light_spells_s": spells + ([f"{round(n * c.eval_period)}+"] if n else [])}


def mode_forget(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    was, start, spells = True, None, []
    for _ in range(cycles * 4):
        s = c.step()
        d = bool(s.info.get("in_dark", False))
        if was and not d:
            start = (c.evaluations, _frames_stats(c, [_frame(480)], [_frame(95)]))
        elif d and not was and start is not None:
            length = (c.evaluations - start[0]) * c.eval_period
            if start[0] > cycles * 2 and length >= 30:
                spells.append((length, start[1], _frames_stats(c, [_frame(480)], [_frame(95)])))
            start = None
        was = d
    if start is not None and start[0] > cycles * 2 and (c.evaluations - start[0]) * c.eval_period >= 30:
        spells.append(((c.evaluations - start[0]) * c.eval_period, start[1],
                       _frames_stats(c, [_frame(480)], [_frame(95)])))
    env.close()
    out = {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows], "spells": len(spells)}
    for key in ("fd_stop_in_dark", "select_fd_light", "select_fd_dark"):
        out[key + "_start_end"] = [round(sum(sp[1][key] for sp in spells), 2), round(sum(sp[2][key] for sp in spells), 2)]
    out["spell_s"] = [round(sp[0]) for sp in spells]
    return out


def mode_plain(args):
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    c.run(cycles)
    env.close()
    return {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows]}


def _dark_distance(env, x, y):
    """Straight-line distance (mm) from (x, y) to the nearest dark area's edge (negative inside)."""
    arena = env.unwrapped.arena
    pt = np.array([[x, y]], dtype=float)
    return float(min(a.signed_distance(pt)[0] for a in arena.dark_areas))


def mode_seek(args):
    """What happens in the light, second half: see the docstring (``--mode seek``)."""
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    k = _fd_index(c)
    half = cycles * 2
    matches = []   # (share FIND DARK a, share b, reward a, reward b, amb change a, b, closer a, b)
    cur = []       # the stints of the SELECT ACTION tournament under way
    per_prim = {i: [[], [], []] for i in range(len(c.primitives))}  # speed, mm closer, in contact
    orig_settle = c._settle

    def settle(pop, pend):
        if pop is c.select_population and len(cur) >= 4 and c.evaluations > half:
            for a, b in ((0, 1), (2, 3)):
                sa, sb = cur[-4 + a], cur[-4 + b]
                if sa["light"] and sb["light"]:
                    matches.append((sa["fd"], sb["fd"], pend.fits[a], pend.fits[b], sa["amb"], sb["amb"],
                                    sa["closer"], sb["closer"]))
        orig_settle(pop, pend)
    c._settle = settle
    rec = []
    d0 = None
    st = None
    for _ in range(cycles * 4):
        fresh = c._sel_left == 0
        if fresh:
            st = {"fd": 0, "n": 0, "light": True, "amb0": float(np.mean(c.obs[AMB])), "d0": d0}
        s = c.step()
        pose = s.info.get("pose")
        d1 = _dark_distance(env, pose[0], pose[1]) if pose is not None else None
        dark = bool(s.info.get("in_dark", False))
        st["fd"] += s.primitive == k
        st["n"] += 1
        st["light"] &= not dark
        if c._sel_left == 0:  # the stint ended
            st["fd"] /= st["n"]
            st["amb"] = float(np.mean(c.obs[AMB])) - st["amb0"]
            st["closer"] = (st["d0"] - d1) if st["d0"] is not None and d1 is not None else 0.0
            cur.append(st)
            del cur[:-8]
        if c.evaluations > half and not dark and d0 is not None and d1 is not None:
            sp = c.obs[16:18].tolist()
            per_prim[s.primitive][0].append(abs(sp[0]) + abs(sp[1]))
            per_prim[s.primitive][1].append(d0 - d1)
            per_prim[s.primitive][2].append(bool(s.info.get("in_contact", False)))
        rec.append((s.primitive, dark))
        d0 = d1
    env.close()
    r = rec[len(rec) // 2:]
    light = [q for q in r if not q[1]]
    out = {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows],
           "light_evals": len(light), "fd_share_light": round(float(np.mean([q[0] == k for q in light])), 2)
           if light else -1, "select_matches_light": len(matches)}
    m = np.array(matches) if matches else np.zeros((0, 8))
    diff = m[:, 0] != m[:, 1]
    if diff.any():
        more_fd_won = ((m[diff, 0] > m[diff, 1]) == (m[diff, 2] >= m[diff, 3]))
        out["more_fd_won"] = [int(more_fd_won.sum()), int(diff.sum())]
    out["coin_matches"] = [int((np.abs(m[:, 2] - m[:, 3]) < 0.5).sum()), len(m)]
    if len(m):
        fit = np.concatenate([m[:, 2], m[:, 3]])
        closer = np.concatenate([m[:, 6], m[:, 7]])
        amb = np.concatenate([m[:, 4], m[:, 5]])
        fdsh = np.concatenate([m[:, 0], m[:, 1]])
        out["stint_closer_mm_fd_hi_lo"] = [round(float(closer[fdsh > 0.5].mean()), 1) if (fdsh > 0.5).any() else None,
                                         round(float(closer[fdsh <= 0.5].mean()), 1) if (fdsh <= 0.5).any() else None]
        out["corr_fit_closer"] = round(float(np.corrcoef(fit, closer)[0, 1]), 2) if closer.std() > 0 and fit.std() > 0 else None
        out["corr_fit_amb"] = round(float(np.corrcoef(fit, amb)[0, 1]), 2) if amb.std() > 0 and fit.std() > 0 else None
        out["stint_fit_sd"] = round(float(fit.std()), 2)
    for i, p in enumerate(c.primitives):
        v = per_prim[i][1]
        out[f"closer_mm_per_eval_{p.name}"] = round(float(np.mean(v)), 2) if v else None
        out[f"light_speed_{p.name}"] = round(float(np.mean(per_prim[i][0])), 1) if v else None
        out[f"light_contact_{p.name}"] = round(float(np.mean(per_prim[i][2])), 2) if v else None
        out[f"light_evals_{p.name}"] = len(v)
    return out


def mode_history(args):
    """Per window: the seconds in the dark, FIND DARK's programs standing on a canonical dark and
    a canonical light frame, SELECT ACTION's choosing FIND DARK (``--mode history``)."""
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    rows = []
    for _ in range(cycles // c.config.window_cycles):
        c.run(c.config.window_cycles)
        fs = _frames_stats(c, [_frame(480)], [_frame(95)])
        rows.append([round(c.windows[-1].measure), round(fs["fd_stop_in_dark"], 2), round(fs["fd_stop_in_light"], 2),
                     round(fs["select_fd_dark"], 2)])
    env.close()
    return {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows],
            "dark_fdstop_dark_fdstop_light_selfd": rows}


#: Grid step (mm) of ``--mode cover``'s floor: the distance along the floor to the dark is a flood
#: fill over these cells (8-neighbour steps, 1 or sqrt 2 cells long).
GEO_GRID_MM = 20.0
#: Upper edges (mm along the floor to the dark) of ``amb_by_geo``'s bins.
GEO_BINS_MM = (0.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, float("inf"))


def _geo_map(env):
    """{(i, j): mm along the floor to the nearest dark area} over the reachable floor (cells of
    GEO_GRID_MM, centres (i + 0.5, j + 0.5) x the grid), and the reachable centres (n, 2)."""
    import heapq
    import math

    from cgps_sim.arena import reachable_floor

    u = env.unwrapped
    arena = u.arena
    radius = float(getattr(getattr(u, "spec_robot", None), "body_radius_mm", 27.5))
    g = GEO_GRID_MM
    pts = reachable_floor(arena, radius, g, start=(u.pose[0], u.pose[1]))
    cells = {(int(x // g), int(y // g)) for x, y in pts}
    dark = arena.in_dark_points(pts) if len(pts) else np.zeros(0, dtype=bool)
    dist = {}
    heap = [(0.0, c) for c, d in zip(((int(x // g), int(y // g)) for x, y in pts), dark) if d]
    heapq.heapify(heap)
    steps = [(di, dj, g * math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    while heap:
        d, c = heapq.heappop(heap)
        if c in dist:
            continue
        dist[c] = d
        for di, dj, w in steps:
            n = (c[0] + di, c[1] + dj)
            if n in cells and n not in dist:
                heapq.heappush(heap, (d + w, n))
    return dist, pts


def _geo_at(dist, x, y):
    """The distance along the floor at (x, y): its cell's, else the nearest reachable cell's within 2."""
    g = GEO_GRID_MM
    i, j = int(x // g), int(y // g)
    for r in range(3):
        best = [dist[(i + di, j + dj)] for di in range(-r, r + 1) for dj in range(-r, r + 1)
                if (i + di, j + dj) in dist]
        if best:
            return min(best)
    return None


def _amb_by_geo(env, dist, pts):
    """The noise-free mean ambient reading (8 sensors, the room light dimmed by the dark areas, the
    lamps; heading 0) at the reachable floor's cells, median per GEO_BINS_MM bin of the distance
    along the floor: {bin's upper edge: [median reading, cells]}."""
    u = env.unwrapped
    g = GEO_GRID_MM
    rng = np.random.default_rng(0)
    pick = pts[rng.permutation(len(pts))[:1500]]
    rows = []
    for x, y in pick:
        d = dist.get((int(x // g), int(y // g)))
        if d is None:
            continue
        amb, _ = u._clean_sensor_values(float(x), float(y), 0.0)
        rows.append((d, float(np.mean(amb))))
    out, lo = {}, -1.0
    for hi in GEO_BINS_MM:
        v = [a for d, a in rows if lo < d <= hi]
        if v:
            out[str(hi)] = [round(float(np.median(v)), 1), len(v)]
        lo = hi
    return out


def mode_cover(args):
    """Finding the dark on a floor without a light gradient: see the docstring (``--mode cover``)."""
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    return _cover(env, c, seed, cycles)


#: ``--mode cover``'s "following" share: evaluations ending near the wall follower's line (SEEK
#: OBSTACLE's follow_closeness at least this) and driving ahead (measured l + r at least
#: FOLLOWING_SPEED units).
FOLLOWING_NEAR = 0.5
FOLLOWING_SPEED = 6


#: ``--mode follower``: FIND DARK's population all this program (the identity: its inputs are its
#: motors, so that with ``find_dark.follow_in_light`` it is the wall follower of the light).
IDENTITY = "r0 = r0 + 0\n"


def mode_follower(args):
    """``--mode cover`` for the identity FIND DARK, SELECT ACTION fixed on it, learning off: how far
    the wall follower alone gets along the floor (``--mode follower``)."""
    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets + ["learn=false"])
    k = _fd_index(c)
    _fill(c, k, [Program.from_text(IDENTITY)] * c.populations[k].config.size)
    _fix_select_on_find_dark(c)
    return _cover(env, c, seed, cycles)


def _cover(env, c, seed, cycles):
    from cgps.robot.measures import FLOOR_CELL_MM

    f = FIND_DARK_FOLLOW
    u = env.unwrapped
    dist, pts = _geo_map(env)
    x0, y0 = u.pose[0], u.pose[1]
    out = {"seed": seed, "geo_start_mm": round(_geo_at(dist, x0, y0) or -1.0),
           "line_start_mm": round(min(a.signed_distance(np.array([[x0, y0]]))[0] for a in u.arena.dark_areas))}
    out["amb_by_geo"] = _amb_by_geo(env, dist, pts)
    reach_cells = {(int(x // FLOOR_CELL_MM), int(y // FLOOR_CELL_MM)) for x, y in pts}
    names = [p.name for p in c.primitives]
    per = {n: [0, 0.0, 0, 0, 0.0, 0] for n in names}  # evaluations, speed, contact, new cells, mm gained, following
    seen, first, nearest, g0 = set(), None, out["geo_start_mm"], out["geo_start_mm"]
    per_window = []  # before the first entry: per window, the nearest (mm along the floor) and new cells
    w_evals = c.config.window_cycles * 4
    for i in range(cycles * 4):
        s = c.step()
        if s.info.get("in_dark", False) and first is None:
            first = round(c.evaluations * c.eval_period)
        if first is not None:
            continue
        if i % w_evals == 0:
            per_window.append([10 ** 9, 0])
        pose = s.info.get("pose")
        cell = (int(pose[0] // FLOOR_CELL_MM), int(pose[1] // FLOOR_CELL_MM))
        g1 = _geo_at(dist, pose[0], pose[1])
        sp = c.obs[16:18].tolist()
        q = per[names[s.primitive]]
        q[0] += 1
        q[1] += abs(sp[0]) + abs(sp[1])
        q[2] += bool(s.info.get("in_contact", False))
        q[3] += cell not in seen
        near = follow_closeness(c.obs, f.follow_target, f.follow_front, f.follow_tolerance, f.follow_floor)
        q[5] += near is not None and near >= FOLLOWING_NEAR and sp[0] + sp[1] >= FOLLOWING_SPEED
        if g1 is not None and g0 is not None:
            q[4] += g0 - g1
            nearest = min(nearest, g1)
            per_window[-1][0] = min(per_window[-1][0], round(g1))
        per_window[-1][1] += cell not in seen
        seen.add(cell)
        g0 = g1
    env.close()
    out["first_dark_s"] = first
    out["light_s"] = round(sum(q[0] for q in per.values()) * c.eval_period)
    out["cells_covered"] = [len(seen & reach_cells), len(reach_cells)]
    out["nearest_mm"] = round(nearest)
    out["nearest_new_by_window"] = per_window
    minutes = c.eval_period / 60.0
    for n, (k, spd, con, new, gain, fol) in per.items():
        out[f"{n}_evals"] = k
        if k:
            out[f"{n}_speed"] = round(spd / k, 1)
            out[f"{n}_contact"] = round(con / k, 2)
            out[f"{n}_new_cells_per_min"] = round(new / (k * minutes), 2)
            out[f"{n}_mm_gained_per_eval"] = round(gain / k, 2)
            out[f"{n}_following"] = round(fol / k, 2)
    out["dark_s"] = [round(w.measure, 1) for w in c.windows]
    return out


#: ``--mode stand``: a pose this clear (mm from the body's edge to the nearest solid) stands free.
STAND_FREE_MM = 10.0


def mode_stand(args):
    """Where the robot stands in the dark, last window: see the docstring (``--mode stand``)."""
    from cgps_sim.arena import clearances_2d

    arena, seed, sets, cycles = args
    env, c = _controller(arena, seed, sets)
    u = env.unwrapped
    radius = float(getattr(getattr(u, "spec_robot", None), "body_radius_mm", 27.5))
    _, pts = _geo_map(env)
    dark_pts = pts[u.arena.in_dark_points(pts)] if len(pts) else pts
    free = clearances_2d(u.arena, dark_pts) - radius >= STAND_FREE_MM if len(dark_pts) else np.zeros(0, bool)
    names = [p.name for p in c.primitives]
    last = (cycles - c.config.window_cycles) * 4
    rows = []  # in the dark: clearance, in contact, commanded |l| + |r|, primitive
    for i in range(cycles * 4):
        s = c.step()
        if i < last or not s.info.get("in_dark", False):
            continue
        x, y = s.info["pose"][0], s.info["pose"][1]
        cl = float(clearances_2d(u.arena, np.array([[x, y]]))[0]) - radius
        rows.append((cl, bool(s.info.get("in_contact", False)), abs(int(s.action[0])) + abs(int(s.action[1])),
                     s.primitive))
    env.close()
    out = {"seed": seed, "dark_s": [round(w.measure, 1) for w in c.windows],
           "dark_room_free_share": round(float(free.mean()), 2) if len(free) else -1}
    r = rows
    out["dark_evals"] = len(r)
    if r:
        pressed = [q for q in r if q[1]]
        out["contact_share_in_dark"] = round(len(pressed) / len(r), 2)
        out["clearance_mm_median"] = round(float(np.median([q[0] for q in r])), 1)
        out["free_share_in_dark"] = round(float(np.mean([q[0] >= STAND_FREE_MM for q in r])), 2)
        if pressed:
            out["pressed_commanded_median"] = float(np.median([q[2] for q in pressed]))
            out["pressed_by"] = {n: sum(q[3] == k for q in pressed) for k, n in enumerate(names)}
    return out


MODES = {"plain": mode_plain, "hand": mode_hand, "forget": mode_forget, "exits": mode_exits, "matches": mode_matches, "compete": mode_compete,
         "light": mode_light, "seek": mode_seek, "history": mode_history, "cover": mode_cover,
         "follower": mode_follower,
         "stand": mode_stand}


def run_mode(a, seeds):
    """Run ``a.mode`` on ``seeds``; print each run and the sums of the counts."""
    cycles = a.cycles or (200 if a.mode == "hand" else CYCLES)
    total, last = {}, []
    with Pool(a.jobs) as pool:
        for o in pool.imap(MODES[a.mode], [(a.arena, s, list(a.set), cycles) for s in seeds]):
            print(json.dumps(o), flush=True)
            last.append(o["dark_s"][-1])
            for key, v in o.items():
                if key in ("seed", "dark_s", "copies", "light_spells_s", "spell_s", "dark_fdstop_dark_fdstop_light_selfd",
                       "amb_by_geo", "first_dark_s", "pressed_by", "nearest_new_by_window") or isinstance(v, str):
                    continue
                if isinstance(v, list):
                    t = total.setdefault(key, [0, 0])
                    t[0] += v[0]
                    t[1] += v[1]
                else:
                    total[key] = round(total.get(key, 0) + v, 2)
    print("sums:", json.dumps(total))
    v = sorted(last)
    print("last window: mean", round(float(np.mean(last)), 1), "protocol (best and worst left out)",
          round(float(np.mean(v[1:-1])), 1) if len(v) > 2 else "", "median", round(float(np.median(last)), 1),
          ">=60:", sum(x >= 60 for x in last), "of", len(last))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--arena", default="default")
    ap.add_argument("--seeds", default="1000-1003")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--const", action="append", default=[])
    ap.add_argument("--brief", action="store_true")
    ap.add_argument("--mode", choices=sorted(MODES), help="another measurement (see the docstring)")
    ap.add_argument("--hand", action="store_const", const="hand", dest="mode", help="the same as --mode hand")
    ap.add_argument("--cycles", type=int, default=0, help="cycles per run (default 1100; --mode hand 200)")
    a = ap.parse_args(argv)
    from sweep import seeds_of

    seeds = seeds_of(a.seeds)
    if any(s < 12 for s in seeds):
        sys.exit("tune on seeds >= 12 only (0-11 are reported)")
    if a.mode:
        run_mode(a, seeds)
        return
    sets = list(a.set)
    last, last3, canon_stop, canon_l, canon_d = [], [], [], [], []
    with Pool(a.jobs) as pool:
        for o in pool.imap(one, [(a.arena, s, sets, a.const) for s in seeds]):
            last.append(o["dark_s"][-1])
            last3.append(float(np.mean(o["dark_s"][-3:])))
            canon_stop.append(o["canon_fd_stop_in_dark"])
            canon_l.append(o["canon_select_fd_light"])
            canon_d.append(o["canon_select_fd_dark"])
            if a.brief:
                print(o["seed"], o["dark_s"][-1], o["tournaments"], "fd light/dark (last)",
                      round(o["last_fd_in_light"], 2), round(o["last_fd_in_dark"], 2), "still in dark",
                      round(o["last_still_in_dark"], 2), "fd stop dark/light", round(o["fd_stop_in_dark"], 2),
                      round(o["fd_stop_in_light"], 2), "fd speed light", round(o["fd_speed_in_light"], 1),
                      "sel fd", round(o["select_fd_light"], 2), round(o["select_fd_dark"], 2),
                      "| canon: fd stop dark/light", round(o["canon_fd_stop_in_dark"], 2),
                      round(o["canon_fd_stop_in_light"], 2), "sel fd light/dark",
                      round(o["canon_select_fd_light"], 2), round(o["canon_select_fd_dark"], 2), flush=True)
            else:
                print(json.dumps(o), flush=True)
    v = sorted(last)
    print("canon means: fd stop", round(float(np.mean(canon_stop)), 2), "select fd light", round(float(np.mean(canon_l)), 2),
          "dark", round(float(np.mean(canon_d)), 2), "switch (dark - light)", round(float(np.mean(canon_d) - np.mean(canon_l)), 2))
    print("last window: mean", round(float(np.mean(v)), 1), "protocol", round(float(np.mean(v[1:-1])), 1)
          if len(v) > 2 else "", "median", round(float(np.median(v)), 1), ">=60:", sum(x >= 60 for x in v),
          "| last 3 windows: mean", round(float(np.mean(last3)), 1))


if __name__ == "__main__":
    main()
