"""CfmmrPlant.step's physics steps in C against the Python loop they replace
(CfmmrPlant._steps_python): through pybullet's Python functions (plant/_contact.c
steps: the same calls with the same values) and through PyBullet's C API
(plant/_contact.c steps_capi: the same commands with the same values), so every
output of every control step has the same bits, on every terrain and plant
configuration that changes what a physics step calls."""
import math
import sys

import pytest
from external import missing

from cfmmr.plant import CfmmrPlant, PlantModel
from cfmmr.plant.cfmmr_plant import _capi_steps, _native_steps

pytestmark = pytest.mark.skipif(_native_steps is None, reason="plant/_contact.c not built")

CONFIGS = {
    "default": {},
    # no motor line and the springs in PyBullet's PD plugin: no getJointStates at all
    "ideal drive, PD springs": dict(model=PlantModel(motor="ideal", springs="pd_plugin")),
    "rigid contact": dict(model=PlantModel(contact="pybullet")),
}


def _drive(loop: str, terrain: str, torque: bool, n_axles: int = 2, **kwargs) -> list[tuple]:
    """150 control steps of a sine drive with the physics steps in `loop`: "capi"
    (steps_capi), "c" (steps) or "python" (_steps_python)."""
    with CfmmrPlant(terrain=terrain, seed=3, n_axles=n_axles, **kwargs) as plant:
        if loop == "capi" and plant._capi_status is None:
            pytest.fail("the C API loop was not verified for this plant (plant/pybullet_capi.py)")
        plant.native_loop = loop != "python"
        plant.c_api = loop == "capi"
        if torque:      # a held external torque: the contact's sum, or its own call
            plant.set_axle_torque(1, (0.0, 0.02, 0.05))
        rows = []
        for k in range(150):
            out = plant.step(0.01, {n: 0.25 * math.sin(0.05 * k + i) for i, n in enumerate(plant.input_names)})
            rows.append(tuple(out.values()))
        return rows


@pytest.fixture(scope="module")
def capi() -> None:
    """The C API loop where this platform's pybullet allows it (Linux, its extension's
    symbol table: the PyPI wheels)."""
    if _capi_steps is None or not sys.platform.startswith("linux"):
        pytest.skip("the C API loop is built for Linux only")
    from cfmmr.plant import pybullet_capi

    if not pybullet_capi.bind():
        missing("this pybullet's extension has no symbol table for getPhysicsClient (a stripped build): "
                "the plant keeps the slower Python API loop")


@pytest.mark.parametrize("loop", ["c", "capi"])
@pytest.mark.parametrize("terrain", ["carpet", "sand", "sand_rock"])
@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_the_c_loops_give_the_python_loops_bits(terrain, config, loop, request):
    if loop == "capi":
        request.getfixturevalue("capi")
    kwargs = CONFIGS[config]
    for torque in (False, True):
        rows, py = _drive(loop, terrain, torque, **kwargs), _drive("python", terrain, torque, **kwargs)
        assert rows == py, (terrain, config, torque)
        # and the drive moved the robot (the comparison is not of a robot at rest)
        assert py[0] != py[-1]


@pytest.mark.parametrize("loop", ["c", "capi"])
def test_the_c_loops_give_the_python_loops_bits_for_three_axles(loop, request):
    if loop == "capi":
        request.getfixturevalue("capi")
    assert _drive(loop, "sand", True, n_axles=3) == _drive("python", "sand", True, n_axles=3)


def test_the_contact_laws_python_reference_keeps_the_python_loop(monkeypatch):
    calls = []
    with CfmmrPlant(terrain="sand", seed=3) as plant:
        plant._contact.native = False
        monkeypatch.setattr(plant, "_steps_python", lambda n, tau: calls.append(n))
        plant.step(0.01, {})
    assert calls == [10]
