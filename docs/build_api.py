"""Build the API reference from the docstrings: ``python docs/build_api.py [OUT_DIR]`` (default docs/api).

pdoc (the ``docs`` extra) documents every module of cgps and cgps_sim. Each
is named here because pdoc follows a package's ``__all__``, which names the
package's API and not its submodules (a module that pdoc also reaches from
its package is documented once).
"""
from __future__ import annotations

import pkgutil
import sys
from pathlib import Path

PACKAGES = ("cgps", "cgps_sim")
#: Modules left out: the ``python -m cgps`` entry point (it runs the CLI when imported).
SKIP = {"cgps.__main__"}


def modules() -> list[str]:
    import importlib

    out = []
    for name in PACKAGES:
        pkg = importlib.import_module(name)
        out.append(name)
        out += [m.name for m in pkgutil.walk_packages(pkg.__path__, prefix=f"{name}.")
                if m.name not in SKIP and not m.name.rsplit(".", 1)[-1].startswith("_")]
    return out


def build(out_dir: str | Path) -> list[str]:
    """Write the HTML reference to out_dir; returns the modules documented."""
    try:
        import pdoc
    except ImportError:
        raise SystemExit("the API reference needs pdoc: pip install -e '.[docs]'") from None
    import warnings

    mods = modules()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*a module with this name has already been added")
        pdoc.pdoc(*mods, output_directory=Path(out_dir))
    return mods


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else str(Path(__file__).resolve().parent / "api")
    mods = build(out)
    print(f"{out}: {len(mods)} modules")
