"""The package's layers (docs/architecture.md): every module imports only from its own layer or below.

Every import statement counts, at module level or inside a function (a lazy import is still a
dependency). A new module must be placed in :data:`LAYERS`, so its place is decided, not implied.
"""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "taichi_sph"

#: Lowest first; a module's layer is that of its top-level name under taichi_sph.
LAYERS = [
    ("base", {"units", "backend", "errors", "reduce", "registry"}),
    ("physics modules", {"kernels", "eos", "gravity", "neighbours", "particles"}),
    ("hydro", {"hydro"}),
    ("system", {"physics", "params", "system", "integrators"}),
    ("io and analysis", {"io", "analysis"}),
    ("initial-condition builders", {"ic"}),
    ("run", {"scene", "run"}),
    ("recipes", {"recipes"}),
    ("applications", {"cli", "sweep", "render", "__init__", "__main__"}),
]
LAYER_OF = {name: k for k, (_, names) in enumerate(LAYERS) for name in names}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        yield path, parts


def _imported(path, parts):
    """Top-level taichi_sph names imported by the module at ``path`` (``parts`` under the package)."""
    package = parts[:-1]  # the package a relative import starts from (an __init__'s own)
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                bits = alias.name.split(".")
                if bits[0] == "taichi_sph":
                    yield node.lineno, bits[1] if len(bits) > 1 else "__init__"
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                bits = (node.module or "").split(".")
                if bits[0] != "taichi_sph":
                    continue
                target = bits[1:]
            else:
                if node.level - 1 > len(package):
                    raise AssertionError(f"{path}: relative import beyond the package")
                base = list(package[: len(package) - (node.level - 1)])
                target = base + (node.module.split(".") if node.module else [])
            if target:
                yield node.lineno, target[0]
            else:  # "from . import backend" at the package root
                for alias in node.names:
                    yield node.lineno, alias.name


def test_every_module_has_a_layer():
    missing = sorted({parts[0] for _, parts in _modules()} - set(LAYER_OF))
    assert not missing, f"modules with no layer in tests/test_layers.py and docs/architecture.md: {missing}"


def test_no_module_imports_from_a_layer_above_it():
    upward = []
    for path, parts in _modules():
        own = LAYER_OF[parts[0]]
        for line, name in _imported(path, parts):
            if LAYER_OF.get(name, -1) > own:
                upward.append(f"{path.relative_to(PACKAGE.parent)}:{line} ({LAYERS[own][0]}) imports "
                              f"{name} ({LAYERS[LAYER_OF[name]][0]})")
    assert not upward, "imports from a higher layer:\n" + "\n".join(upward)


def test_the_check_sees_an_upward_import(tmp_path):
    """The checker itself: a lazy import of the run layer from a physics module is caught."""
    fake = tmp_path / "eos" / "bad.py"
    fake.parent.mkdir()
    fake.write_text("def f():\n    from ..run.simulation import Simulation\n    from . import base\n")
    names = [name for _, name in _imported(fake, ("eos", "bad"))]
    assert names == ["run", "eos"]
    assert LAYER_OF["run"] > LAYER_OF["eos"]
