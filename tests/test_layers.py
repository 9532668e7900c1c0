"""The package's modules form layers, and a module never imports from a layer above its own:
the physics does not know about scenes, files or the command line, and the solvers do not
know about the simulation that drives them. Read from the source (``ast``), so that an
import inside a function counts too."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rheosph"

#: bottom to top; a module may import from its own layer and the layers below it
LAYERS = [
    {"_numba", "errors", "state", "linalg", "threads"},
    {"kernels", "rheology", "neighbors", "diagnostics"},
    {"sph"},
    {"boundary", "pressure", "viscosity", "probes"},
    {"scene"},
    {"timestep"},
    {"simulation", "warmup"},  # warmup records the kernels a Simulation compiles
    {"io", "surface", "render", "rheometer"},
    {"cli", "sweep"},  # the applications: the sweep runs cases through the CLI's run
]
LEVEL = {name: k for k, layer in enumerate(LAYERS) for name in layer}


def _top(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path):
    """(line, top-level rheosph module) of every import of rheosph in the file."""
    pkg = list(path.relative_to(SRC).parts[:-1])
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                target = pkg[:len(pkg) - node.level + 1] + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "rheosph":
                target = node.module.split(".")[1:]
            else:
                continue
            names = [target[0]] if target else [a.name for a in node.names]  # "from . import x"
            for name in names:
                yield node.lineno, name
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "rheosph" and len(parts) > 1:
                    yield node.lineno, parts[1]


FILES = sorted(p for p in SRC.rglob("*.py") if p.relative_to(SRC).as_posix() != "__init__.py")


def test_every_module_has_a_layer():
    missing = {_top(p) for p in FILES} - set(LEVEL)
    assert not missing, f"add these modules to LAYERS: {sorted(missing)}"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.relative_to(SRC).as_posix())
def test_module_imports_only_from_its_layer_or_below(path):
    own = _top(path)
    up = [(line, name) for line, name in _imports(path)
          if name != own and name in LEVEL and LEVEL[name] > LEVEL[own]]
    assert not up, f"{path.relative_to(SRC)} ({own}, layer {LEVEL[own]}) imports from above: " + ", ".join(
        f"{name} (layer {LEVEL[name]}) at line {line}" for line, name in up)
