"""The house plan: every sub-package names its public nouns, and imports point down."""

import ast
import importlib
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(p.parent.name for p in (SOURCE / "pfmocap").glob("*/__init__.py")
                  if p.parent.name != "data")


def _modules() -> dict[str, Path]:
    modules = {}
    for path in (SOURCE / "pfmocap").rglob("*.py"):
        name = ".".join(path.relative_to(SOURCE).with_suffix("").parts)
        modules[name.removesuffix(".__init__")] = path
    return modules


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project's modules that ``name`` imports, at its top or inside its functions."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            candidates = [base] + [f"{base}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        else:
            continue
        found |= {c for c in candidates if c in modules and c != name}
    return found


def test_no_module_imports_one_that_imports_it_back():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            here = todo.pop()
            if here == goal:
                return True
            if here not in seen:
                seen.add(here)
                todo.extend(graph[here])
        return False

    circles = sorted(f"{a} → {b} → … → {a}" for a in graph for b in graph[a]
                     if reaches(b, a))
    assert not circles, "\n".join(circles)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_sub_package_names_its_public_nouns(package):
    face = importlib.import_module(f"pfmocap.{package}")
    assert face.__doc__ and "(later)" not in face.__doc__
    assert face.__all__, f"pfmocap.{package} has no __all__"
    for name in face.__all__:
        assert getattr(face, name) is not None
    assert set(face.__all__) <= set(dir(face))
    with pytest.raises(AttributeError):
        face.no_such_noun  # noqa: B018


def test_no_function_is_longer_than_80_lines():
    long = []
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > 80:
                    long.append(f"{name}.{node.name}: {lines} lines")
    assert not long, "\n".join(long)


def test_no_two_sub_packages_import_each_other():
    """Arrows between rooms run one way (io reads into bodies, bodies never read io)."""
    modules = _modules()
    rooms: dict[str, set[str]] = {}
    for name, path in modules.items():
        room = name.split(".")[1] if "." in name else name
        rooms.setdefault(room, set()).update(
            m.split(".")[1] for m in _imports(name, path, modules) if "." in m)
    both = sorted(f"{a} ⇄ {b}" for a in rooms for b in rooms[a]
                  if a < b and a in rooms.get(b, set()))
    assert not both, "\n".join(both)
