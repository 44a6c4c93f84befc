"""The package's layers: imports run one way, cli -> bench -> robot -> gp -> machine; cgps_sim apart.

Every import statement in every module (top level or inside a function) is
read with ``ast``, so a lazy import that crosses a layer upward fails here
as surely as one at the top of a file.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Lowest first: a layer may import itself and the layers below it.
LAYERS = ("machine", "gp", "robot", "bench", "cli")


def imported_modules(path: Path, package: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in the file at ``path`` (module of ``package``)."""
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from . import x`` may name submodules: count each as an import of it.
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names] if not node.module else []
            out.append((node.lineno, mod))
    return out


def modules(top: str):
    for path in sorted((ROOT / top).rglob("*.py")):
        # A relative import counts from the package that holds the file (for
        # an __init__.py, the package itself).
        yield path, ".".join(path.relative_to(ROOT).parts[:-1])


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "cgps" or len(parts) < 2 or parts[1] not in LAYERS:
        return None
    return LAYERS.index(parts[1])


def violations(top: str = "cgps") -> list[str]:
    bad = []
    for path, package in modules(top):
        own = layer_of(package)
        for line, mod in imported_modules(path, package):
            if top == "cgps_sim":
                if mod == "cgps" or mod.startswith("cgps."):
                    bad.append(f"{path.relative_to(ROOT)}:{line} imports {mod}")
                continue
            if own is None:
                continue  # cgps/__init__.py and __main__.py sit above the layers and re-export
            target = layer_of(mod)
            if target is not None and target > own:
                bad.append(f"{path.relative_to(ROOT)}:{line} ({LAYERS[own]}) imports {mod} ({LAYERS[target]})")
            if package.startswith("cgps.") and (mod == "cgps_sim" or mod.startswith("cgps_sim.")) \
                    and own < LAYERS.index("robot"):
                bad.append(f"{path.relative_to(ROOT)}:{line} ({LAYERS[own]}) imports the simulator {mod}")
    return bad


def test_common_sits_below_every_layer():
    """cgps/common.py (shared helpers) imports nothing from cgps: every layer may use it."""
    path = ROOT / "cgps" / "common.py"
    bad = [f"cgps/common.py:{line} imports {mod}" for line, mod in imported_modules(path, "cgps")
           if mod == "cgps" or mod.startswith("cgps.") or mod.startswith("cgps_sim")]
    assert bad == []


def test_a_wrong_import_in_common_is_caught(tmp_path, monkeypatch):
    (tmp_path / "cgps").mkdir()
    (tmp_path / "cgps" / "common.py").write_text("from .gp import fit\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    with pytest.raises(AssertionError):
        test_common_sits_below_every_layer()


def test_cgps_layers_import_only_downward():
    assert violations("cgps") == []


def test_the_simulator_never_imports_cgps():
    assert violations("cgps_sim") == []


def test_a_wrong_import_is_caught(tmp_path, monkeypatch):
    """The check itself can fail: machine importing robot is reported."""
    fake = tmp_path / "cgps" / "machine"
    fake.mkdir(parents=True)
    (tmp_path / "cgps" / "__init__.py").write_text("")
    (fake / "__init__.py").write_text("")
    (fake / "bad.py").write_text("def f():\n    from ..robot import controller\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    found = violations("cgps")
    assert len(found) == 1 and "imports cgps.robot" in found[0]


@pytest.mark.parametrize("name", ["Program", "compile", "available_backends", "fit", "Population",
                                  "GPConfig", "save_checkpoint", "load_checkpoint", "BackendUnavailable"])
def test_public_names_stay_on_the_package(name):
    import cgps
    assert hasattr(cgps, name)
