"""No import cycles among the modules of cfmmr: static analysis of every module's
source (the package list and folder mapping of pyproject.toml), imports inside
functions included, relative imports resolved against the importing module.

An edge A -> B means that executing A's imports may initialise B: ``import x.y.z``
and ``from x.y import z`` reach every package on the dotted path and the module
itself. An import of one of the importer's own ancestor packages is not an edge:
Python has initialised every ancestor before it runs the module's body. Nor is an
import under ``if TYPE_CHECKING:``, which never runs (annotations only).
"""
from __future__ import annotations

import ast
import pathlib
import tomllib

from cfmmr.orchestrator.graph_cycles import cycle_in, strongly_connected

ROOT = pathlib.Path(__file__).resolve().parents[1]


def package_modules(root: pathlib.Path = ROOT) -> dict[str, pathlib.Path]:
    """Every module of the distribution, by dotted name, from pyproject.toml."""
    tool = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = tool["package-dir"]
    modules: dict[str, pathlib.Path] = {}
    for package in tool["packages"]:
        top = max((k for k in mapping if package == k or package.startswith(k + ".")), key=len)
        folder = root / mapping[top] / pathlib.Path(*package[len(top):].strip(".").split(".") if package != top else ())
        for path in folder.glob("*.py"):
            modules[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return modules


def _ancestors(name: str) -> set[str]:
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def _with_packages(name: str) -> set[str]:
    """The module and every package on its dotted path."""
    return _ancestors(name) | {name}


def _type_checking_only(tree: ast.AST) -> set[int]:
    """The ids of the nodes inside ``if TYPE_CHECKING:`` bodies (never executed)."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and (
                (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING")
                or (isinstance(node.test, ast.Attribute) and node.test.attr == "TYPE_CHECKING")):
            skipped |= {id(inner) for statement in node.body for inner in ast.walk(statement)}
    return skipped


def imported(name: str, path: pathlib.Path, modules: dict[str, pathlib.Path]) -> set[str]:
    """The package modules that `name` (at `path`) imports, anywhere in its source
    except type-only blocks."""
    is_package = path.stem == "__init__"
    found: set[str] = set()
    tree = ast.parse(path.read_text(), str(path))
    type_only = _type_checking_only(tree)
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                found |= _with_packages(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found |= _with_packages(target)
            found |= {f"{target}.{alias.name}" for alias in node.names}
    return {m for m in found if m in modules} - _ancestors(name) - {name}


def import_graph(modules: dict[str, pathlib.Path]) -> dict[str, set[str]]:
    return {name: imported(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle per strongly connected component of more than one module,
    in a stable order (the validator's graph algorithm, orchestrator/graph_cycles.py)."""
    ordered = {v: sorted(graph[v]) for v in sorted(graph)}
    components = [c for c in strongly_connected(ordered) if len(c) > 1]
    return sorted(cycle_in(c, ordered) for c in components)


def test_the_analysis_sees_relative_function_level_and_ancestor_imports(tmp_path):
    """The analysis itself, on a tiny package: a cycle made only by a function-level
    relative import is found; importing one's own parent package is no edge, nor is
    an import that only type checkers run."""
    (tmp_path / "pyproject.toml").write_text(
        '[tool.setuptools]\npackages = ["p", "p.sub"]\n[tool.setuptools.package-dir]\n"p" = "src"\n')
    (tmp_path / "src" / "sub").mkdir(parents=True)
    (tmp_path / "src" / "__init__.py").write_text("from .a import f\n")
    (tmp_path / "src" / "a.py").write_text("from . import b\ndef f():\n    pass\n")
    (tmp_path / "src" / "b.py").write_text("def g():\n    from .a import f\n    from . import sub\n")
    (tmp_path / "src" / "sub" / "__init__.py").write_text("")
    (tmp_path / "src" / "sub" / "c.py").write_text("from .. import a\nfrom . import d\nimport p.sub\n")
    (tmp_path / "src" / "sub" / "d.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .c import X\nelse:\n    from .. import b\n")
    modules = package_modules(tmp_path)
    assert set(modules) == {"p", "p.a", "p.b", "p.sub", "p.sub.c", "p.sub.d"}
    graph = import_graph(modules)
    assert graph["p.sub.c"] == {"p.a", "p.sub.d"}  # p and p.sub are its ancestors
    assert graph["p.b"] == {"p.a", "p.sub"}
    assert graph["p.sub.d"] == {"p.b"}  # the type-only import of c is no edge, the else branch is
    assert cycles(graph) == [["p.a", "p.b", "p.a"]]


def test_no_import_cycles_among_the_package_modules():
    found = cycles(import_graph(package_modules()))
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_validation_reaches_neither_the_master_nor_the_scenario_loader():
    """`cfmmr validate`'s modules (orchestrator/validate*.py and the modelDescription view
    they read) import no master and no scenario loader, even through function-level
    imports: the scenario loader calls validation, never the reverse."""
    graph = import_graph(package_modules())
    seen, todo = set(), ["cfmmr.orchestrator.validate"]
    while todo:
        for module in graph[todo.pop()] - seen:
            seen.add(module)
            todo.append(module)
    assert "cfmmr.orchestrator.model_view" in seen
    assert not {m for m in seen if m == "cfmmr.orchestrator.master" or m.startswith("cfmmr.orchestrator.scenario")}
