"""The distribution installs, its packages import, and the CLI answers."""
import importlib
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["components", "fmus", "plant", "orchestrator", "hil"])
def test_top_level_packages_import_and_say_what_they_hold(name):
    module = importlib.import_module(name)
    assert module.__doc__ and len(module.__doc__.strip()) > 20


def test_cli_version_and_help():
    out = subprocess.run([sys.executable, "-m", "orchestrator.cli", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert re.match(r"cfmmr \d+\.\d+", out)
    out = subprocess.run([sys.executable, "-m", "orchestrator.cli", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "usage: cfmmr" in out


def test_cores_never_import_fmi_or_physics_engine():
    pattern = re.compile(r"fmpy|pythonfmu|pybullet")
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "components").rglob("*.py")
                 if pattern.search(p.read_text())]
    assert offenders == []
