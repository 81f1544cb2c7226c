"""The layering rule: scripts/ -> learners/ -> grasp_env/, grasp_env free of torch, learners free of pybullet,
and no import circle inside a package; and the size rule: no module over MAX_MODULE_LINES lines, no package folder
with more than MAX_MODULES_PER_FOLDER modules.

The imports are checked two ways: what a fresh interpreter holds after importing every module of a package
(``sys.modules``), and the module graph parsed from the sources with ``ast`` (every import statement, those
inside functions and ``TYPE_CHECKING`` blocks included, since each is a dependency of the module).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("grasp_env", "learners")
#: A module past this many lines is two things sharing a room (DESIGN.md): split it.
MAX_MODULE_LINES = 700
#: A folder of more modules than this (its __init__ not counted) wants sub-packages.
MAX_MODULES_PER_FOLDER = 12

IMPORT_ALL = """
import importlib, json, pkgutil, sys
package = importlib.import_module(sys.argv[1])
names = [m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
for name in names:
    importlib.import_module(name)
print(json.dumps({"imported": names, "modules": sorted(sys.modules)}))
"""


def modules_after_importing(package: str) -> tuple[list[str], set[str]]:
    """(the package's modules, every top-level module in ``sys.modules``) after a fresh interpreter imported
    all of the package."""
    run = subprocess.run(
        [sys.executable, "-c", IMPORT_ALL, package], capture_output=True, text=True, cwd=REPO, timeout=300
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout.strip().splitlines()[-1])
    return result["imported"], {name.split(".")[0] for name in result["modules"]}


def module_files(package: str) -> dict[str, Path]:
    """Module name -> source file, for every ``.py`` file of a package (``__init__`` as the package)."""
    out = {}
    for path in sorted((REPO / package).rglob("*.py")):
        parts = path.relative_to(REPO).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imported_names(module: str, path: Path) -> set[str]:
    """Absolute names of every module (or module attribute) ``module`` imports, anywhere in its source."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def import_graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports (``from a import b`` counts as a.b when that is
    a module, else as a)."""
    files = module_files(package)
    return {
        module: {name for name in imported_names(module, path) if name in files and name != module}
        for module, path in files.items()
    }


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return circles


def test_the_circle_finder_finds_circles_and_only_circles():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"e"}, "e": {"d"}, "f": {"a"}, "g": set()}
    assert sorted(import_circles(graph)) == [["a", "b", "c"], ["d", "e"]]
    assert import_circles({"a": {"b"}, "b": set()}) == []


def test_relative_and_from_imports_resolve_to_modules(tmp_path):
    source = tmp_path / "mod.py"
    source.write_text(
        "from . import sibling\nfrom ..other import thing\nimport pkg.a as a\n"
        "def f():\n    from pkg.sub import helper\n"
    )
    names = imported_names("pkg.sub.mod", source)
    assert {"pkg.sub.sibling", "pkg.other", "pkg.other.thing", "pkg.a", "pkg.sub.helper"} <= names


def test_importing_all_of_learners_leaves_pybullet_out():
    imported, loaded = modules_after_importing("learners")
    assert "learners.training.train" in imported and "learners.experiment.run" in imported
    assert "torch" in loaded  # the learner is torch ...
    assert "pybullet" not in loaded and "pybullet_utils" not in loaded  # ... reaching the simulator via grasp_env


def test_importing_all_of_grasp_env_leaves_torch_and_learners_out():
    imported, loaded = modules_after_importing("grasp_env")
    assert {"grasp_env.objects.bodies", "grasp_env.store.reader", "grasp_env.testing"} <= set(imported)
    assert "pybullet" in loaded
    assert "torch" not in loaded and "learners" not in loaded


@pytest.mark.parametrize("package", ["grasp_env", "learners"])
def test_ray_is_imported_only_when_the_ray_backend_is_used(package):
    imported, loaded = modules_after_importing(package)
    assert any(name.endswith(".workers") or name == "learners.evaluation.closed_loop" for name in imported)
    assert "ray" not in loaded


def test_no_arrow_points_up():
    """grasp_env imports neither learners nor scripts; learners does not import scripts."""
    for package, above in (("grasp_env", ("learners", "scripts")), ("learners", ("scripts",))):
        for module, path in module_files(package).items():
            upward = {name for name in imported_names(module, path) if name.split(".")[0] in above}
            assert not upward, f"{module} imports {sorted(upward)}"


@pytest.mark.parametrize("package", ["grasp_env", "learners"])
def test_no_import_circle_inside_a_package(package):
    assert import_circles(import_graph(package)) == []


def long_modules(root: Path, packages: tuple[str, ...], limit: int) -> dict[str, int]:
    """Path (relative to ``root``) -> lines, of every module of ``packages`` longer than ``limit`` lines."""
    lengths = {
        path.relative_to(root).as_posix(): len(path.read_text().splitlines())
        for package in packages
        for path in sorted((root / package).rglob("*.py"))
    }
    return {path: lines for path, lines in lengths.items() if lines > limit}


def crowded_folders(root: Path, packages: tuple[str, ...], limit: int) -> dict[str, list[str]]:
    """Folder (relative to ``root``) -> its modules, of every folder of ``packages`` (at any depth) that holds more
    than ``limit`` modules besides its ``__init__.py``."""
    folders = {path.parent for package in packages for path in (root / package).rglob("*.py")}
    crowded = {}
    for folder in sorted(folders):
        modules = sorted(path.name for path in folder.glob("*.py") if path.name != "__init__.py")
        if len(modules) > limit:
            crowded[folder.relative_to(root).as_posix()] = modules
    return crowded


def test_the_size_checks_name_the_offending_files_and_folders(tmp_path):
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "long.py").write_text("x = 1\n" * 4)
    (tmp_path / "pkg" / "short.py").write_text("x = 1\n" * 3)
    for name in ("__init__", "a", "b", "c"):
        (tmp_path / "pkg" / "sub" / f"{name}.py").write_text("")
    assert long_modules(tmp_path, ("pkg",), 3) == {"pkg/long.py": 4}
    assert crowded_folders(tmp_path, ("pkg",), 2) == {"pkg/sub": ["a.py", "b.py", "c.py"]}
    assert crowded_folders(tmp_path, ("pkg",), 3) == {}  # __init__.py is the package, not one of its modules


def test_no_module_is_longer_than_the_limit():
    long = long_modules(REPO, PACKAGES, MAX_MODULE_LINES)
    assert not long, f"modules over {MAX_MODULE_LINES} lines (split them): " + ", ".join(
        f"{path} ({lines} lines)" for path, lines in long.items()
    )


def test_no_package_folder_holds_more_modules_than_the_limit():
    crowded = crowded_folders(REPO, PACKAGES, MAX_MODULES_PER_FOLDER)
    assert not crowded, f"folders of more than {MAX_MODULES_PER_FOLDER} modules (give them sub-packages): " + "; ".join(
        f"{folder} ({len(modules)}: {', '.join(modules)})" for folder, modules in crowded.items()
    )


@pytest.mark.parametrize("package", ["grasp_env.sim", "grasp_env.envs", "grasp_env.collection"])
def test_a_lazy_package_lists_the_same_names_for_type_checkers_and_at_run_time(package):
    """A lazy package states its exports twice (the TYPE_CHECKING imports for type checkers, ``_EXPORTS`` for
    ``__getattr__``): both must name the same modules and names, ``__all__`` all of them, and each must resolve."""
    import importlib

    path = REPO / Path(*package.split(".")) / "__init__.py"
    checked: dict[str, set[str]] = {}
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for statement in node.body:
                assert isinstance(statement, ast.ImportFrom) and statement.module
                checked.setdefault(statement.module, set()).update(alias.name for alias in statement.names)
    module = importlib.import_module(package)
    exported = {name: set(names) for name, names in module._EXPORTS.items()}
    assert checked == exported
    assert sorted(module.__all__) == sorted(name for names in exported.values() for name in names)
    for name in module.__all__:
        assert getattr(module, name) is getattr(
            importlib.import_module(next(m for m, names in exported.items() if name in names)), name
        )
