"""The line between the world and the onboard software, kept by imports (DESIGN.md, issue 15).

Every module's imports are read with ``ast`` -- module level and function local alike -- and resolved to the
modules they name.  The rules:

- ``rocky7/world`` imports no ``rocky7/rover`` module;
- ``rocky7/rover`` imports from ``rocky7/world`` only the sensor-readings module (``rocky7.world.readings``);
- ``rocky7/hardware`` (the physics and hardware both sides share) imports neither;
- no import cycle passes through both ``rocky7/world`` and ``rocky7/rover``.

The checker is tested on synthetic package trees first, so it can fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parent.parent
ALLOWED_WORLD_FOR_ROVER = frozenset({"rocky7.world.readings"})


def _module_name(root: Path, f: Path) -> str:
    parts = list(f.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


Graph = dict[str, dict[str, int]]  # module -> {module it imports: line of the first such import}


def import_graph(root: Path, package: str = "rocky7") -> Graph:
    """Module -> module it imports, within ``package`` under ``root`` (every ``import`` statement anywhere in
    the file, including inside functions); ``from P import n`` names the module ``P.n`` when that is one."""
    files = sorted((root / package).rglob("*.py"))
    modules = {_module_name(root, f): f for f in files}
    g: Graph = {m: {} for m in modules}
    for name, f in modules.items():
        is_pkg = f.name == "__init__.py"
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    here = name.split(".") if is_pkg else name.split(".")[:-1]
                    up = here[: len(here) - (node.level - 1)]
                    base = ".".join(up + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for t in targets:
                while t and t not in modules:  # "import rocky7.world.camera as c" names the module itself
                    t = t.rpartition(".")[0]
                if t and t != name:
                    g[name].setdefault(t, node.lineno)
    return g


def _in(mod: str, pkg: str) -> bool:
    return mod == pkg or mod.startswith(pkg + ".")


def cycles(g: Graph) -> list[set[str]]:
    """The strongly connected components of more than one module (scipy's csgraph)."""
    names = sorted(g)
    index = {m: i for i, m in enumerate(names)}
    rows = [index[a] for a in names for _ in g[a]]
    cols = [index[b] for a in names for b in g[a]]
    adj = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    _, label = connected_components(adj, directed=True, connection="strong")
    comps: dict[int, set[str]] = {}
    for m, lab in zip(names, label):
        comps.setdefault(int(lab), set()).add(m)
    return [c for c in comps.values() if len(c) > 1]


def line_violations(g: Graph, package: str = "rocky7",
                    allowed: frozenset[str] = ALLOWED_WORLD_FOR_ROVER) -> list[str]:
    """Every import that crosses the line, and every cycle through both sides, in words."""
    world, rover, hardware = f"{package}.world", f"{package}.rover", f"{package}.hardware"
    out = []
    for a, b, line in sorted((a, b, line) for a in g for b, line in g[a].items()):
        if _in(a, world) and _in(b, rover):
            out.append(f"{a} (line {line}) imports {b}: the world imports no onboard module")
        elif _in(a, rover) and _in(b, world) and b not in allowed:
            out.append(f"{a} (line {line}) imports {b}: the rover imports from the world only "
                       f"{', '.join(sorted(allowed))}")
        elif _in(a, hardware) and (_in(b, world) or _in(b, rover)):
            out.append(f"{a} (line {line}) imports {b}: hardware definitions import neither side")
    for comp in cycles(g):
        if any(_in(m, world) for m in comp) and any(_in(m, rover) for m in comp):
            out.append("import cycle through the world and the rover: " + ", ".join(sorted(comp)))
    return out


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
        for parent in p.relative_to(tmp_path).parents:
            init = tmp_path / parent / "__init__.py"
            if parent != Path(".") and not init.exists():
                init.write_text("")
    return tmp_path


def test_the_project_keeps_the_line():
    g = import_graph(ROOT)
    assert "rocky7.world.sim" in g and "rocky7.rover.executive" in g  # the graph saw the project
    assert "rocky7.hardware.vehicle" in g["rocky7.rover.executive"]
    assert line_violations(g) == []


def test_a_function_local_world_to_rover_import_is_found(tmp_path):
    root = _tree(tmp_path, {
        "pkg/world/camera.py": "def f():\n    from pkg.rover.vision import pipeline\n    return pipeline\n",
        "pkg/rover/vision/pipeline.py": "X = 1\n",
    })
    v = line_violations(import_graph(root, "pkg"), "pkg", frozenset({"pkg.world.readings"}))
    assert v == ["pkg.world.camera (line 2) imports pkg.rover.vision.pipeline: the world imports no onboard "
                 "module"]


def test_the_rover_may_import_the_readings_and_nothing_else_of_the_world(tmp_path):
    root = _tree(tmp_path, {
        "pkg/world/readings.py": "from dataclasses import dataclass\n",
        "pkg/world/terrain.py": "T = 0\n",
        "pkg/rover/estimation.py": "from pkg.world.readings import Fix\nimport pkg.world.terrain as t\n",
        "pkg/rover/nav.py": "from ..world import readings\nfrom . import estimation\n",
    })
    g = import_graph(root, "pkg")
    assert set(g["pkg.rover.nav"]) == {"pkg.world.readings", "pkg.rover.estimation"}
    v = line_violations(g, "pkg", frozenset({"pkg.world.readings"}))
    assert v == ["pkg.rover.estimation (line 2) imports pkg.world.terrain: the rover imports from the world only "
                 "pkg.world.readings"]


def test_a_cycle_through_both_sides_is_found(tmp_path):
    root = _tree(tmp_path, {
        "pkg/world/readings.py": "def f():\n    import pkg.rover.calibration\n",
        "pkg/rover/calibration.py": "from pkg.world import readings\n",
        "pkg/hardware/vehicle.py": "from pkg.rover import calibration\n",
    })
    v = line_violations(import_graph(root, "pkg"), "pkg", frozenset({"pkg.world.readings"}))
    assert "import cycle through the world and the rover: pkg.rover.calibration, pkg.world.readings" in v
    assert any(s.startswith("pkg.world.readings (line 2) imports pkg.rover.calibration") for s in v)
    assert any(s.startswith("pkg.hardware.vehicle (line 1) imports pkg.rover.calibration") for s in v)
    assert len(v) == 3


@pytest.mark.parametrize("text", ["import os\n", "from pkg.hardware import vehicle\n", "from pkg.world.readings import X\n"])
def test_a_clean_tree_passes(tmp_path, text):
    root = _tree(tmp_path, {"pkg/rover/a.py": text, "pkg/hardware/vehicle.py": "", "pkg/world/readings.py": "X = 1\n",
                            "pkg/world/sim.py": "from pkg.hardware.vehicle import *\n"})
    assert line_violations(import_graph(root, "pkg"), "pkg", frozenset({"pkg.world.readings"})) == []
