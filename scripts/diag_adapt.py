"""What the learning robot does after a change that its frozen twin does not: the churn, measured.

python scripts/diag_adapt.py [--change lift:black] [--seeds 1000-1011] [--jobs 2] [--after 200]
    [--force go_ahead|avoid_obstacle] [--freeze POP[,POP]] [--set NAME=VALUE ...]
    [--after-set NAME=VALUE ...] [--reseed K[:POP,POP]] [--fresh]

Each seed learns avoidance for 1000 cycles on the default arena; the learned state then goes
into the changed world twice, learning on and learning off (cgps.robot.adapt's learning and
frozen robots, the same start).  Every evaluation after the change is recorded: the
primitive in control, whether its contestant is a child born after the change that has not
finished a tournament yet (``untested``: fitness None), and the collisions in it (the
honest counter).  Printed per robot, summed over the seeds: evaluations, the share by
untested children, collisions per 100 evaluations while an untested child / any other
individual drives, the share of GO AHEAD in control; and the same split by window of
``--window`` cycles; the collisions per 100 evaluations while each primitive drives, and the
collisions of each run.  Counterfactuals: ``--force`` makes SELECT ACTION pick one primitive
after the change (both robots: what the split costs); ``--freeze`` turns learning off in some
populations of the learning robot alone (which population's learning costs or helps);
``--set`` changes the controller's settings for the whole run (learning before the change too);
``--after-set`` those of the learning robot alone, from the change on (what it learned before is
the defaults'); ``--reseed K`` puts K new random programs into each population (or the ones named)
of the learning robot at the change (diversity back, by hand).  Also printed: per window the runs
`learned` by the class rule (cgps.robot.measures) and each population's distinct programs /
behaviours (cgps.robot.adapt.diversity, on the probe frames) at the change and at the end;
``--fresh`` adds a fresh robot (random programs, learning on) in the changed world.
"""
import argparse
import dataclasses
import json
import sys
from multiprocessing import get_context
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from cgps import common  # noqa: E402
from cgps.robot import adapt as A  # noqa: E402
from cgps.robot.controller import ControllerConfig, OnlineController, make_env  # noqa: E402
from cgps.robot.measures import MEASURES, ClassRule, classify  # noqa: E402


def _record(ctrl, after_cycles: int, window: int, frames: list | None = None) -> list[dict]:
    """Per window: evaluations, untested-child evaluations, collisions by each, GO AHEAD's share,
    the class (the class rule on the window's honest measures); ``frames`` gets probe frames."""
    at = [p.tournaments for p in ctrl.populations]
    seen: list = []
    orig = ctrl._score_primitive

    def hook(p, pend, ind, ev, fit):
        seen.append((p, ind.fitness is None and ind.born > at[p]))
        return orig(p, pend, ind, ev, fit)

    ctrl._score_primitive = hook
    tally = A._Tally(ctrl)
    rule = ClassRule()
    rows = []
    acc = dict.fromkeys(MEASURES, 0.0)
    every = max(1, after_cycles * 4 // A.PROBE_FRAMES)
    for k in range(after_cycles * 4):
        if k % (window * 4) == 0:
            rows.append({"evals": 0, "untested": 0, "coll_untested": 0.0, "coll_other": 0.0, "go_ahead": 0,
                         "coll_go_ahead": 0.0, "reward": 0.0})
        rows[-1]["reward"] += ctrl.step().reward
        d = tally.step()
        c = d["collisions"]
        for m in MEASURES:
            acc[m] += d[m]
        if (k + 1) % (window * 4) == 0:
            rows[-1]["class"] = classify("avoid", [acc], ctrl.window_seconds, rule)
            rows[-1].update(mm=acc["mm_travelled"], cells=acc["floor_cells"], contact_s=acc["contact_s"])
            acc = dict.fromkeys(MEASURES, 0.0)
        if frames is not None and (k + 1) % every == 0 and len(frames) < A.PROBE_FRAMES:
            frames.append(ctrl.obs.copy())
        p, untested = seen[-1]
        r = rows[-1]
        r["evals"] += 1
        r["untested"] += untested
        r["coll_untested" if untested else "coll_other"] += c
        ga = ctrl.primitives[p].name == "go_ahead"
        r["go_ahead"] += ga
        r["coll_go_ahead"] += c * ga
    return rows


def _forced(ctrl, name: str) -> None:
    """SELECT ACTION's choice replaced by primitive ``name`` (a counterfactual split: all to it)."""
    k = [p.name for p in ctrl.primitives].index(name)
    ctrl.selector.choose = lambda outputs: k


def _frozen_pops(ctrl, names: str) -> None:
    """Learning off in the populations ``names`` (comma list; select_action too) alone: their
    tournaments are scored, never settled, as in the frozen robot."""
    pops = dict(zip(A._names(ctrl), A._pops(ctrl)))
    off = {id(pops[n]) for n in names.split(",")}
    orig = ctrl._settle

    def settle(pop, pend):
        if id(pop) in off:
            pop.score(pend.idx, pend.fits)
        else:
            orig(pop, pend)

    ctrl._settle = settle


def _reseeded(ctrl, spec: str, seed: int) -> None:
    """``spec`` K[:POP,POP]: K individuals at random places of each population named (default all)
    get new random programs (Population.reseed), from a generator of their own."""
    k, _, names = spec.partition(":")
    rng = np.random.default_rng([seed, 7])
    for name, pop in zip(A._names(ctrl), A._pops(ctrl)):
        if not names or name in names.split(","):
            pop.reseed(rng.choice(len(pop.individuals), int(k), replace=False), rng)


def _after_config(ctrl, sets) -> None:
    """The learning robot's settings from the change on: ``sets`` applied to its config."""
    ctrl.config = common.override(ctrl.config, sets)
    for pop in ctrl.populations:  # a population keeps its own GPConfig: gp.* reaches it here
        pop.config = ctrl.config.gp
    ctrl.select_population.config = ctrl.config.select_gp


def one(args):
    seed, change, after, window, force, freeze, sets, after_sets, reseed, fresh = args
    env = make_env("default")
    try:
        cfg = common.override(ControllerConfig(), sets)
        ctrl = OnlineController(env, "avoid", cfg, seed=seed)
        before: list = []
        A._per_cycle(ctrl, 1000, before)
        state = ctrl.state_dict()
        out = {}
        frames: list = []
        for arm, learn in (("frozen", False), ("learning", True)):
            c = A._restore(env, state, learn=learn)
            A.parse_change(change).apply(c)
            if force:
                _forced(c, force)
            if learn:
                if freeze:
                    _frozen_pops(c, freeze)
                if after_sets:
                    _after_config(c, after_sets)
                if reseed:
                    _reseeded(c, reseed, seed)
                at_change = A.diversity(c, before + frames)
            out[arm] = _record(c, after, window, frames if not learn else None)
        out["diversity"] = {"learned": A.diversity(ctrl, before + frames), "at_change": at_change,
                            "end": A.diversity(c, before + frames)}
        if fresh:
            c = A._restore(env, state)
            A.parse_change(change).apply(c)
            f = OnlineController(env, "avoid", cfg, seed=seed + A.FRESH_SEED_OFFSET, _reset=False)
            f.obs, f.counter = c.obs, c.counter
            out["fresh"] = _record(f, after, window)
        return seed, out
    finally:
        env.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--change", default="lift:black")
    ap.add_argument("--seeds", default="1000-1011")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--after", type=int, default=200)
    ap.add_argument("--window", type=int, default=100)
    ap.add_argument("--force", default=None, choices=("go_ahead", "avoid_obstacle"),
                    help="after the change SELECT ACTION always picks this primitive (both robots)")
    ap.add_argument("--freeze", default=None,
                    help="comma list of populations (go_ahead, avoid_obstacle, select_action) whose learning "
                         "is off in the learning robot too")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a controller setting for the whole run (repeatable), as cgps run --set")
    ap.add_argument("--after-set", action="append", default=[], metavar="NAME=VALUE",
                    help="a setting of the learning robot from the change on (repeatable)")
    ap.add_argument("--reseed", default=None, metavar="K[:POP,POP]",
                    help="at the change, K new random programs in each population (or those named) of the "
                         "learning robot")
    ap.add_argument("--fresh", action="store_true", help="also a fresh robot (random programs) after the change")
    ap.add_argument("--json", default=None, help="write the per-seed records here")
    a = ap.parse_args(argv)
    from sweep import seeds_of

    seeds = seeds_of(a.seeds)
    if min(seeds) < 1000:
        ap.error("diagnose on seeds >= 1000 (0-11 are the reported ones)")
    if a.reseed is not None:
        k, _, names = a.reseed.partition(":")
        if not k.isdigit() or not 0 < int(k) <= ControllerConfig().gp.size:
            ap.error(f"--reseed {a.reseed}: K must be 1..{ControllerConfig().gp.size}")
        bad = set(filter(None, names.split(","))) - {"go_ahead", "avoid_obstacle", "select_action"}
        if bad:
            ap.error(f"--reseed {a.reseed}: unknown populations {sorted(bad)}")
    try:
        for sets in (a.set, a.set + a.after_set):
            common.override(ControllerConfig(), tuple(sets))
    except (ValueError, TypeError, KeyError) as e:
        ap.error(f"--set/--after-set: {e}")
    jobs = [(s, a.change, a.after, a.window, a.force, a.freeze, tuple(a.set), tuple(a.after_set), a.reseed,
             a.fresh) for s in seeds]
    with get_context("spawn").Pool(max(1, min(a.jobs, 2))) as pool:
        res = dict(pool.map(one, jobs))
    if a.json:
        Path(a.json).write_text(json.dumps(res))
    print(f"{a.change}, seeds {a.seeds}, {a.after} cycles after the change, summed over {len(seeds)} seeds"
          + (f", SELECT ACTION forced to {a.force}" if a.force else "")
          + (f", learning off in {a.freeze} of the learning robot" if a.freeze else "")
          + "".join(f", --set {x}" for x in a.set) + "".join(f", --after-set {x}" for x in a.after_set)
          + (f", --reseed {a.reseed}" if a.reseed else ""))
    for arm in ("learning", "frozen") + (("fresh",) if a.fresh else ()):
        for w in range(len(next(iter(res.values()))[arm])):
            t = {k: sum(r[arm][w][k] for r in res.values()) for k in res[seeds[0]][arm][w] if k != "class"}
            other = t["evals"] - t["untested"]
            print(f"{arm:9s} cycles {w * a.window}-{(w + 1) * a.window}: {t['evals']} evaluations, untested "
                  f"children drive {100 * t['untested'] / t['evals']:.1f} %; collisions per 100 evaluations "
                  f"untested {100 * t['coll_untested'] / max(1, t['untested']):.2f}, others "
                  f"{100 * t['coll_other'] / max(1, other):.2f}; all {100 * (t['coll_untested'] + t['coll_other']) / t['evals']:.2f}; "
                  f"GO AHEAD in control {100 * t['go_ahead'] / t['evals']:.1f} %, collisions per 100 evaluations "
                  f"GO AHEAD {100 * t['coll_go_ahead'] / max(1, t['go_ahead']):.2f}, AVOID "
                  f"{100 * (t['coll_untested'] + t['coll_other'] - t['coll_go_ahead']) / max(1, t['evals'] - t['go_ahead']):.2f}")
        per = sorted(sum(r[arm][w]["coll_untested"] + r[arm][w]["coll_other"] for w in range(len(r[arm])))
                     for r in res.values())
        print(f"{arm:9s} collisions per run over the {a.after} cycles, sorted: {per}")
        wins = len(res[seeds[0]][arm])
        per_w = [[r[arm][w]["coll_untested"] + r[arm][w]["coll_other"] for r in res.values()] for w in range(wins)]
        print(f"{arm:9s} per window: median collisions " + " / ".join(f"{np.median(x):g}" for x in per_w)
              + "; median task reward per evaluation " + " / ".join(
                  f"{np.median([r[arm][w]['reward'] / r[arm][w]['evals'] for r in res.values()]):.3f}"
                  for w in range(wins))
              + "; runs learned (class rule) " + " / ".join(
                  str(sum(r[arm][w].get("class") == "learned" for r in res.values())) for w in range(wins))
              + "; first window learned at " + ", ".join(
                  str(next((w * a.window for w in range(wins) if r[arm][w].get("class") == "learned"), "-"))
                  for r in res.values()))
    for when in ("learned", "at_change", "end"):
        d = [r["diversity"][when] for r in res.values()]
        print(f"distinct programs / behaviours of {ControllerConfig().gp.size}, median, "
              f"{ {'learned': 'after learning', 'at_change': 'learning robot at the change', 'end': 'at the end'}[when]}: "
              + ", ".join(f"{n} {np.median([x[n]['programs'] for x in d]):g} / "
                          f"{np.median([x[n]['behaviours'] for x in d]):g}" for n in d[0]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
