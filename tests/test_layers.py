"""Imports point down the layers: a module imports from its own layer or a lower one, never a higher one.

The layers, bottom up (docs/concepts.md, "data flows one way"):

1. ``params``, ``rotations``, ``config`` (validators), ``cli`` (argument types on them), ``outputs``, ``layout``
   (the field lists of the compiled arrays), ``jit`` (the kernels' compile options), and the package's
   ``__init__`` (registration)
2. ``model`` and its compiled twin ``model_kernel``
3. ``plant``, ``control`` (with the controller's and observer's compiled twins), ``sensors`` and ``sensors_kernel``,
   ``trajectories``, ``faults``, ``mismatch``
4. ``closed_loop``, ``fast``
5. ``tasks``
6. ``envs``, ``vector``
7. ``scenarios``, ``bench``, ``soak``, ``analysis``
8. ``agents``, ``train.py``

Every import statement of every module is read with :mod:`ast`, the lazy ones inside
functions included, so an arrow upwards fails here however it is written.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = (
    ("odquad_gym", "odquad_gym.params", "odquad_gym.rotations", "odquad_gym.config", "odquad_gym.cli",
     "odquad_gym.outputs", "odquad_gym.layout", "odquad_gym.jit"),
    ("odquad_gym.model", "odquad_gym.model_kernel"),
    ("odquad_gym.plant", "odquad_gym.control", "odquad_gym.sensors", "odquad_gym.sensors_kernel",
     "odquad_gym.trajectories", "odquad_gym.faults", "odquad_gym.mismatch"),
    ("odquad_gym.closed_loop", "odquad_gym.fast"),
    ("odquad_gym.tasks",),
    ("odquad_gym.envs", "odquad_gym.vector"),
    ("odquad_gym.scenarios", "odquad_gym.bench", "odquad_gym.soak", "odquad_gym.analysis"),
    ("agents", "train"),
)
# (importing package, imported module): arrows waiting for their fix, each to be removed with it (none now)
KNOWN_EXCEPTIONS: set[tuple[str, str]] = set()


def layer_of(module: str) -> int:
    """Index into LAYERS of the longest prefix of ``module`` listed there."""
    best, found = -1, None
    for index, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, found = len(name), index
    assert found is not None, f"{module}: in no layer; add it to LAYERS (and to docs/concepts.md's list)"
    return found


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def sources() -> list[Path]:
    return sorted([*(ROOT / "odquad_gym").rglob("*.py"), *(ROOT / "agents").rglob("*.py"), ROOT / "train.py"])


def is_ours(module: str) -> bool:
    return module.split(".")[0] in ("odquad_gym", "agents")


def imported_modules(path: Path, known: set[str], importer: str | None = None) -> set[str]:
    """Our modules that ``path`` imports; ``from package import submodule`` counts as the submodule.

    A relative import (``from .config import x``, ``from . import ppo``) is resolved against
    ``importer`` (the module's dotted name; default: from ``path`` under the repository).
    """
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if is_ours(alias.name))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                importer = importer if importer is not None else module_name(path)
                package = importer.split(".") if path.name == "__init__.py" else importer.split(".")[:-1]
                base = ".".join([*package[: len(package) - node.level + 1], *([base] if base else [])])
            if not base or not is_ours(base):
                continue
            for alias in node.names:
                child = f"{base}.{alias.name}"
                found.add(child if child in known else base)
    return found


def known_exception(importer: str, imported: str) -> bool:
    return any(
        (importer == package or importer.startswith(package + ".")) and imported == target
        for package, target in KNOWN_EXCEPTIONS
    )


def test_every_module_is_in_a_layer():
    for path in sources():
        layer_of(module_name(path))


def test_no_import_points_up_the_layers():
    known = {module_name(path) for path in sources()}
    upward, excused = [], set()
    for path in sources():
        importer = module_name(path)
        for imported in sorted(imported_modules(path, known)):
            if layer_of(imported) <= layer_of(importer):
                continue
            if known_exception(importer, imported):
                excused.add(next(e for e in KNOWN_EXCEPTIONS if imported == e[1]))
                continue
            upward.append(f"{importer} (layer {layer_of(importer) + 1}) imports {imported} (layer {layer_of(imported) + 1})")
    assert not upward, "imports up the layers:\n" + "\n".join(upward)
    # an exception whose arrow is gone must go too, so that the arrow cannot come back unnoticed
    assert excused == KNOWN_EXCEPTIONS, f"no longer needed, remove from KNOWN_EXCEPTIONS: {KNOWN_EXCEPTIONS - excused}"


def test_the_checker_sees_an_upward_import(tmp_path):
    """The parser catches the forms an upward import can take (plain, from-package, lazy inside a function)."""
    module = tmp_path / "probe.py"
    module.write_text(
        "import odquad_gym.envs\n"
        "from odquad_gym import bench\n"
        "def later():\n"
        "    from agents.evaluate import compare\n"
    )
    known = {"odquad_gym.envs", "odquad_gym.bench", "agents.evaluate"}
    assert imported_modules(module, known) == known
    assert layer_of("odquad_gym.envs.record") > layer_of("odquad_gym.fast.loop_kernels") > layer_of("odquad_gym.model")


def import_graph(package: str) -> dict[str, set[str]]:
    """module -> the modules of ``package`` it imports (lazy imports included), the package's ``__init__`` left out:
    every submodule imports its package first, which is no cycle of ours."""
    paths = [path for path in sources() if module_name(path).startswith(package + ".")]
    known = {module_name(path) for path in sources()}
    return {
        module_name(path): {m for m in imported_modules(path, known) if m.startswith(package + ".")} - {module_name(path)}
        for path in paths
    }


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as [a, b, ..., a], None if there is none (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state and (cycle := visit(target)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


@pytest.mark.parametrize("package", ["agents", "odquad_gym"])
def test_no_import_cycle_within_a_package(package):
    cycle = find_cycle(import_graph(package))
    assert cycle is None, f"import cycle among {package}'s modules: " + " -> ".join(cycle)


def test_the_cycle_finder_sees_a_cycle_and_relative_imports(tmp_path):
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None
    module = tmp_path / "probe.py"
    module.write_text("from . import ppo\nfrom .config import load_config\ndef later():\n    from .ppo import build_model\n")
    known = {"agents.ppo", "agents.config"}
    assert imported_modules(module, known, importer="agents.probe") == known


def test_the_kernels_read_no_vehicle_file_at_import():
    """Offsets come from the field lists (``odquad_gym/layout.py``), never from the vehicle's parameters."""
    import os
    import subprocess
    import sys

    code = ("import odquad_gym.params as p; p.ODQuadParams.from_yaml = None; "  # a call would raise TypeError
            "import odquad_gym.envs.step_kernel, odquad_gym.fast.loop_kernels, odquad_gym.model_kernel, "
            "odquad_gym.control.controller_kernel, odquad_gym.sensors_kernel")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, env=env)
