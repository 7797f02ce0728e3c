"""The distribution installs, its packages import, and the CLI answers."""
import ast
import importlib
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["components", "fmus", "plant", "orchestrator", "hil", "scenarios"])
def test_sub_packages_import_and_say_what_they_hold(name):
    module = importlib.import_module(f"cfmmr.{name}")
    assert module.__doc__ and len(module.__doc__.strip()) > 20
    assert pathlib.Path(module.__file__).parent == ROOT / name  # the layout's top-level folder


def test_distribution_installs_one_import_package_listing_every_folder():
    """pyproject.toml maps the top-level folders into cfmmr; its package list must
    name every folder that holds an __init__.py, or a wheel would miss it."""
    import tomllib

    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapped = tool["package-dir"]
    on_disk = {"cfmmr"} | {
        "cfmmr." + ".".join(init.parent.relative_to(ROOT).parts)
        for top in mapped.values() if top != "cfmmr"
        for init in (ROOT / top).rglob("__init__.py") if "__pycache__" not in init.parts}
    assert set(tool["packages"]) == on_disk
    assert all(name == "cfmmr" or name.startswith("cfmmr.") for name in tool["packages"])


def _layout_rows() -> list[str]:
    """The folders named in the first column of README's Layout table."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `([^`]+)/` \|", section, re.M)


def test_readme_layout_table_matches_the_tree():
    """Every top-level package folder (pyproject.toml's package-dir) is a row of
    README's Layout table, and every row names a folder that exists."""
    import tomllib

    rows = _layout_rows()
    assert len(rows) == len(set(rows)), f"a folder listed twice: {rows}"
    mapped = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    assert sorted(set(mapped.values()) - set(rows)) == []
    assert [row for row in rows if not (ROOT / row).is_dir()] == []


def test_no_absolute_import_of_the_layout_folders_inside_the_package():
    """Inside the package, siblings are imported relatively (an FMU carries the code
    under a name of its own, cfmmr.fmus.python_fmu.vendored_name)."""
    pattern = re.compile(r"^\s*(from|import) (cfmmr|components|fmus|plant|orchestrator|hil)(\.|\s)", re.M)
    offenders = [str(p.relative_to(ROOT)) for top in ("components", "fmus", "plant", "orchestrator", "hil")
                 for p in (ROOT / top).rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []


def test_cli_version_and_help():
    out = subprocess.run([sys.executable, "-m", "cfmmr", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert re.match(r"cfmmr \d+\.\d+", out)
    out = subprocess.run([sys.executable, "-m", "cfmmr.orchestrator.cli", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "usage: cfmmr" in out


def test_cores_never_import_fmi_or_physics_engine():
    """The cores import no FMI library and no physics engine, function-level imports
    included (their docs may name them: docs/plant-pybullet.md is cited)."""
    banned = {"fmpy", "pythonfmu", "pybullet"}
    offenders = []
    for path in (ROOT / "components").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            offenders += [f"{path.relative_to(ROOT)}:{node.lineno}: {n}" for n in names
                          if n.split(".")[0] in banned]
    assert offenders == []
