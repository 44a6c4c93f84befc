"""Why hiding in the dark fails: hook the controller on seeds 1000+ and measure.

python scripts/diag_dark.py [--arena default] [--seeds 1000-1003] [--jobs 2] [--set k=v ...]

Per run (dark task, 1100 cycles): tournaments each population ran; the
primitive in control in the light and in the dark (all run, last window);
the share of dark evaluations in which the robot stood (|l|+|r| <= 2 measured);
what FIND DARK's population does in the dark (its programs run on the dark
frames met: share that stop, mean speed); how SELECT ACTION's programs choose on
light and dark frames (share choosing FIND DARK); and the spread of SELECT
ACTION's settled tournament fitness (between-individual share of its variance
from the two matches' pairs).
"""
import argparse
import json
import sys
from multiprocessing import Pool

import numpy as np

from cgps import common
from cgps.robot.behaviours import AMB
from cgps.robot.controller import ControllerConfig, OnlineController, make_env

CYCLES = 1100
LAST = 1000 * 4


def _frames_stats(c, frames_dark, frames_light):
    """FIND DARK's programs on dark frames; SELECT ACTION's choices on dark and light frames."""
    k_fd = [p.name for p in c.primitives].index("find_dark")
    fd, pop = c.primitives[k_fd], c.populations[k_fd]
    stop, speed = [], []
    for ind in pop.individuals:
        for fr in frames_dark:
            a = fd.action(ind.fn(fd.inputs(fr)))
            stop.append(abs(a[0]) + abs(a[1]) <= 2)
            speed.append(abs(a[0]) + abs(a[1]))
    choose = {}
    for name, frames in (("dark", frames_dark), ("light", frames_light)):
        ch = []
        for ind in c.select_population.individuals:
            for fr in frames:
                ch.append(c.selector.choose(ind.fn(c.selector.inputs(fr, c.last_fitness))) == k_fd)
        choose[name] = float(np.mean(ch)) if ch else -1.0
    return {"fd_stop_in_dark": float(np.mean(stop)) if stop else -1.0,
            "fd_speed_in_dark": float(np.mean(speed)) if speed else -1.0,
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
    cfg = ControllerConfig()
    if sets:
        cfg = common.override(cfg, sets)
    env = make_env(arena)
    c = OnlineController(env, "dark", cfg, seed=seed)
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


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--arena", default="default")
    ap.add_argument("--seeds", default="1000-1003")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--const", action="append", default=[])
    ap.add_argument("--brief", action="store_true")
    a = ap.parse_args(argv)
    lo, _, hi = a.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    if any(s < 12 for s in seeds):
        sys.exit("tune on seeds >= 12 only (0-11 are reported)")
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
                      round(o["last_still_in_dark"], 2), "fd stop", round(o["fd_stop_in_dark"], 2),
                      "sel fd", round(o["select_fd_light"], 2), round(o["select_fd_dark"], 2),
                      "| canon: fd stop", round(o["canon_fd_stop_in_dark"], 2), "sel fd light/dark",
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
