"""The package's layers: every import, inside functions too, points to the module's own layer or one
below it (the README's "Layout, and where to add things" and docs/architecture.md draw them)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "drake_coop"

#: The layers from the ground up: a module may import its own layer and those before it.
LAYERS = (
    ("errors", "models"),
    ("math",),
    ("config",),
    ("robots",),
    ("systems",),
    ("diagrams",),
    ("stability",),
    ("results",),
    ("run",),
    ("io",),
    ("studies",),
    ("cli",),
)
FLOOR = {name: floor for floor, names in enumerate(LAYERS) for name in names}


def _room(module: str) -> str:
    """The top-level part of a dotted ``drake_coop`` module name: its layer's name."""
    return module.split(".")[1]


def _modules() -> list[tuple[str, Path]]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found.append((".".join(parts), path))
    return found


def _imports(path: Path):
    """Every ``drake_coop`` module ``path`` imports, with its line, wherever the import stands."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
            if node.module == "drake_coop":  # from drake_coop import <module>
                names = [f"drake_coop.{alias.name}" for alias in node.names]
        else:
            continue
        for name in names:
            if name.startswith("drake_coop."):
                yield name, node.lineno


def test_every_module_has_a_layer():
    rooms = {_room(name) for name, _ in _modules() if name != "drake_coop"}
    assert rooms <= set(FLOOR), f"modules outside every layer: {sorted(rooms - set(FLOOR))}"


@pytest.mark.parametrize("module, path", _modules(), ids=lambda value: str(value))
def test_imports_point_down(module, path):
    if module == "drake_coop":
        return
    floor = FLOOR[_room(module)]
    upward = [f"line {line}: {name}" for name, line in _imports(path)
              if FLOOR[_room(name)] > floor]
    assert not upward, f"{module} imports a higher layer: {upward}"
