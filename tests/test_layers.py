"""Imports point down the layers: a module imports from its own layer or a lower one, never a higher one.

The layers, bottom up (the README's "data flows one way"):

1. ``params``, ``rotations``, ``config`` (validators), ``cli`` (argument types on them), ``outputs``, and the
   package's ``__init__`` (registration)
2. ``model``
3. ``plant``, ``control``, ``sensors``, ``trajectories``, ``faults``, ``mismatch``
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

ROOT = Path(__file__).resolve().parent.parent
LAYERS = (
    ("odquad_gym", "odquad_gym.params", "odquad_gym.rotations", "odquad_gym.config", "odquad_gym.cli",
     "odquad_gym.outputs"),
    ("odquad_gym.model",),
    ("odquad_gym.plant", "odquad_gym.control", "odquad_gym.sensors", "odquad_gym.trajectories", "odquad_gym.faults",
     "odquad_gym.mismatch"),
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
    assert found is not None, f"{module}: in no layer; add it to LAYERS (and to the README's list)"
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


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """Our modules that ``path`` imports; ``from package import submodule`` counts as the submodule."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if is_ours(alias.name))
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and is_ours(node.module):
            for alias in node.names:
                child = f"{node.module}.{alias.name}"
                found.add(child if child in known else node.module)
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
