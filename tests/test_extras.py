"""The optional extras (cfmmr/extras.py): with an extra's module made unimportable (a
finder at the head of sys.meta_path in a fresh interpreter), each command that needs
it exits 2 and names the extra before doing any work, and the quick start's
`cfmmr run` needs none of them."""
from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# argv[1]: comma-separated top-level modules to block; argv[2:]: the cfmmr command line
# ("-c CODE" instead runs CODE with the blocker in place).
BLOCKED_CLI = r'''
import sys


class Blocker:
    def __init__(self, names):
        self.names = names

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.names:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
        return None


sys.meta_path.insert(0, Blocker(set(sys.argv[1].split(","))))
if sys.argv[2] == "-c":
    exec(sys.argv[3])
    sys.exit(0)
from cfmmr.orchestrator.cli import main

sys.exit(main(sys.argv[2:]))
'''

ALL_EXTRAS = "dask,distributed,libcosimpy,matplotlib"


def blocked(modules: str, *argv: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCKED_CLI, modules, *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})


@pytest.mark.parametrize("modules, argv, message", [
    ("matplotlib", ["plot", "."], "cfmmr plot needs matplotlib: pip install 'cfmmr[plot]'"),
    ("libcosimpy", ["run", "--engine", "libcosim"],
     "cfmmr run --engine libcosim needs libcosimpy: pip install 'cfmmr[libcosim]'"),
    ("distributed", ["campaign", "table1", "--dask", "local:1", "--out", "camp"],
     "cfmmr campaign --dask needs distributed: pip install 'cfmmr[dask]'"),
    ("dask", ["campaign", "table1", "--dask", "local:1", "--out", "camp"],
     "cfmmr campaign --dask needs dask: pip install 'cfmmr[dask]'"),
    ("matplotlib", ["campaign", "table1", "--tests", "1", "--trials", "1", "--out", "camp"],
     "cfmmr campaign table1 (its Fig. 6 panels) needs matplotlib: pip install 'cfmmr[plot]'"),
])
def test_a_command_without_its_extra_exits_2_naming_it(tmp_path, modules, argv, message):
    proc = blocked(modules, *argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == message
    assert not (tmp_path / "camp").exists()   # refused before any trial ran


def test_library_functions_name_the_extra(tmp_path):
    code = ("from cfmmr.extras import MissingExtraError\n"
            "from cfmmr.orchestrator.plot import plot_run\n"
            "try:\n    plot_run('.')\n"
            "except MissingExtraError as exc:\n    print(exc.extra, exc.module, exc)\n")
    proc = blocked("matplotlib", "-c", code, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ("plot matplotlib plotting (orchestrator/plot.py) needs matplotlib: "
                                   "pip install 'cfmmr[plot]'")


def test_the_extras_are_declared_and_the_test_extra_holds_them_all():
    from cfmmr.extras import EXTRAS

    optional = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert set(optional) == set(EXTRAS) | {"test"}
    assert f"cfmmr[{','.join(sorted(EXTRAS))}]" in optional["test"]
    required = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert not [r for r in required if r.split("[")[0].split(">")[0] in {"dask", "libcosimpy", "matplotlib"}]


def test_quick_start_run_needs_no_extra(tmp_path):
    """`cfmmr run` (the README's quick start after `pip install -e .`) with every
    extra's module unimportable: the default scenario runs (shortened) to the end."""
    proc = blocked(ALL_EXTRAS, "run", "--stop-time", "0.5", "--out", "run", "-q", cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "run" / "run.json").is_file() and (tmp_path / "run" / "timeseries.parquet").is_file()
    proc = blocked(ALL_EXTRAS, "validate", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
