"""The snippets of docs/using-fmus.md work as written (run against the FMUs built
for this session, placed where `cfmmr build` puts them)."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "using-fmus.md"
SNIPPETS = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_the_doc_has_the_fmpy_and_libcosim_snippets() -> None:
    assert len(SNIPPETS) == 3
    assert "simulate_fmu" in SNIPPETS[0] and "FMU2Slave" in SNIPPETS[1] and "CosimExecution" in SNIPPETS[2]


@pytest.mark.parametrize("index", range(len(SNIPPETS)))
def test_snippet_runs(index: int, built_fmu, tmp_path: Path) -> None:
    out = tmp_path / "build" / "fmus"
    out.mkdir(parents=True)
    for name in ("KinematicController", "DynamicController", "SensorFusion", "CfmmrPlant"):
        if name in SNIPPETS[index]:
            shutil.copy(built_fmu(name), out / f"{name}.fmu")
    res = subprocess.run([sys.executable, "-c", SNIPPETS[index]], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    numbers = re.findall(r"-?\d+\.\d+(?:e-?\d+)?", res.stdout)
    assert numbers, res.stdout
    assert all(abs(float(x)) < 100 for x in numbers)
