"""Importing the plant's parameter modules does not load PyBullet: the package's
public names load their modules on first use (plant/__init__.py), and they are
the same objects as the modules' own."""
from __future__ import annotations

import subprocess
import sys


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sys.modules))"],
                         check=True, capture_output=True, text=True).stdout
    return set(out.split())


def test_the_scenario_checks_imports_load_no_pybullet():
    loaded = _modules_after("import cfmmr.plant.model, cfmmr.plant.soil, cfmmr.orchestrator.validate_cfmmr")
    assert "pybullet" not in loaded
    assert "cfmmr.plant.cfmmr_plant" not in loaded


def test_the_package_names_are_the_modules_objects():
    import cfmmr.plant as plant
    from cfmmr.plant import cfmmr_plant, model

    assert plant.CfmmrPlant is cfmmr_plant.CfmmrPlant
    assert plant.PlantModel is model.PlantModel
    assert (plant.INPUTS, plant.OUTPUTS, plant.DIAGNOSTICS) == (cfmmr_plant.INPUTS, cfmmr_plant.OUTPUTS,
                                                                cfmmr_plant.DIAGNOSTICS)
    assert set(plant.__all__) <= set(dir(plant))
    try:
        plant.NoSuchName
    except AttributeError as exc:
        assert "NoSuchName" in str(exc)
    else:
        raise AssertionError("an unknown name must raise AttributeError")
