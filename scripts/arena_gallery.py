"""Draw generated arenas from above, side by side, with their names: docs/img/generated_arenas.png.

    python scripts/arena_gallery.py                      # the figure in docs/results.md
    python scripts/arena_gallery.py gen:5 gen:grey:7 --out /tmp/g.png
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SPECS = ("gen:rooms:1", "gen:corridors:1", "gen:open:1", "gen:cluttered:1", "gen:grey:1", "gen:1")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("specs", nargs="*", default=list(DEFAULT_SPECS), help="arena names (gen:SEED, ...)")
    p.add_argument("--out", default=str(ROOT / "docs" / "img" / "generated_arenas.png"))
    p.add_argument("--cols", type=int, default=3)
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cgps_sim import ArenaError, load_arena
    from cgps_sim.render import render_top_view

    try:
        arenas = [load_arena(s) for s in args.specs]
    except ArenaError as e:
        print(f"arena_gallery: error: {e}", file=sys.stderr)
        return 2
    cols = min(args.cols, len(arenas))
    rows = math.ceil(len(arenas) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, spec, a in zip(axes.ravel(), args.specs, arenas):
        ax.imshow(render_top_view(a, pose=(*a.start_position, a.start_heading), width_px=400))
        fam = a.description.split("(")[1].split(" ")[0] if a.description.startswith("Generated") else ""
        refl = [s.reflectivity for s in a.walls]
        ax.set_title(f"{spec} ({fam})\n{a.size[0]:g} x {a.size[1]:g} mm, walls {min(refl):.2f}-{max(refl):.2f}",
                     fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=80)
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
