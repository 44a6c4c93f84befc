"""``cgps arenas [NAME]``: the arenas there are (built-in and generated), or one of them described, as JSON or drawn."""

from __future__ import annotations

import argparse

#: Width (px) of the top view ``--png`` draws.
PNG_WIDTH_PX = 600


def listing() -> str:
    """The built-in arenas (name, size, first sentence) and the generated ones' syntax and families."""
    import cgps_sim
    from cgps_sim.arenagen import FAMILY_DESCRIPTIONS, RESERVED_SEEDS, SPEC_SYNTAX

    lines = ["Built-in arenas (cgps_sim/arenas/):"]
    for name in cgps_sim.list_arenas():
        a = cgps_sim.load_arena(name)
        first = a.description.split(": ")[0].split(". ")[0].rstrip(".")
        lines.append(f"  {name:11s} {f'{a.size[0]:g} x {a.size[1]:g} mm':16s} {first}")
    lines += ["", f"Generated arenas, one per seed: {SPEC_SYNTAX}; gen:SEED draws the family too.",
              "Families:"]
    lines += [f"  {k:11s} {v}" for k, v in FAMILY_DESCRIPTIONS.items()]
    lines += [f"Seeds {RESERVED_SEEDS.start}-{RESERVED_SEEDS.stop - 1} are kept for reporting "
              f"(scripts/held_out.py): tune on others.",
              "", "Any arena JSON file works too (format: cgps_sim/arena.py). `cgps arenas NAME` describes one."]
    return "\n".join(lines)


def describe(name: str, arena) -> str:
    """One arena in a few lines: size, solids, dark share of the reachable floor and the dark chance level."""
    from cgps_sim import khepera as K
    from cgps_sim.arena import reachable_floor

    from ..robot.paper import TABLE3_MAX

    cells = reachable_floor(arena, K.BODY_RADIUS_MM)
    share = float(arena.in_dark_points(cells).mean()) if len(cells) else 0.0
    refl = [s.reflectivity for s in arena.solids] or [1.0]
    boxes = sum(o.shape == "box" for o in arena.obstacles)
    return "\n".join([
        f"{name}: {arena.size[0]:g} x {arena.size[1]:g} mm",
        arena.description,
        f"{len(arena.walls)} walls, {boxes} boxes, {len(arena.obstacles) - boxes} posts "
        f"(reflectivity {min(refl):.2f}-{max(refl):.2f}), {len(arena.lamps)} lamps, {len(arena.dark_areas)} dark areas",
        f"dark share of the reachable floor {share:.1%} "
        f"(a random walker's seconds in the dark per {TABLE3_MAX} s window: {TABLE3_MAX * share:.1f})",
        f"start [{arena.start_position[0]:g}, {arena.start_position[1]:g}], "
        f"heading {round(arena.start_heading * 180 / 3.141592653589793) % 360} degrees",
    ])


def run(args: argparse.Namespace) -> int:
    from . import checks

    if args.name is None:
        if args.json or args.png:
            from .errors import UsageError
            raise UsageError("--json and --png need an arena NAME")
        print(listing())
        return 0
    checks.arena(args.name)
    checks.output_file(args.json if args.json != "-" else None, "--json")
    checks.output_file(args.png, "--png")
    import cgps_sim
    from cgps_sim.arena import arena_to_dict

    from ..common import dumps, write_json

    arena = cgps_sim.load_arena(args.name)
    if args.json == "-":
        print(dumps(arena_to_dict(arena), indent=1))
    elif args.json:
        write_json(args.json, arena_to_dict(arena))
    if args.png:
        from cgps_sim.render import render_top_view, save_png

        save_png(args.png, render_top_view(arena, pose=(*arena.start_position, arena.start_heading),
                                           width_px=PNG_WIDTH_PX))
    if args.json != "-":
        print(describe(args.name, arena))
        for flag, path in (("json", args.json), ("png", args.png)):
            if path:
                print(f"written: {path}")
    return 0


def register(sub) -> None:
    d = sub.add_parser("arenas", help="list the arenas (built-in and generated), or describe, save or draw one",
                       description="Without NAME: the built-in arenas and the generated ones' syntax "
                                   "(gen:SEED, gen:FAMILY:SEED). With NAME: its size, solids, dark share and "
                                   "chance level; --json writes it as an arena file, --png draws it.")
    d.add_argument("name", nargs="?", default=None, metavar="NAME",
                   help="a built-in arena, gen:SEED, gen:FAMILY:SEED or an arena JSON file")
    d.add_argument("--json", default=None, metavar="FILE", help="write the arena as JSON to FILE (- : stdout)")
    d.add_argument("--png", default=None, metavar="FILE", help="draw the arena from above to FILE")
    d.set_defaults(func=run)
