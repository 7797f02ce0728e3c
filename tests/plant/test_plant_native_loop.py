"""CfmmrPlant.step's physics steps in C (plant/_contact.c steps) against the Python
loop they replace (CfmmrPlant._steps_python): the same pybullet calls with the same
values, so every output of every control step has the same bits, on every terrain
and plant configuration that changes what a physics step calls."""
import math

import pytest

from cfmmr.plant import CfmmrPlant, PlantModel
from cfmmr.plant.cfmmr_plant import _native_steps

pytestmark = pytest.mark.skipif(_native_steps is None, reason="plant/_contact.c not built")

CONFIGS = {
    "default": {},
    # no motor line and the springs in PyBullet's PD plugin: no getJointStates at all
    "ideal drive, PD springs": dict(model=PlantModel(motor="ideal", springs="pd_plugin")),
    "rigid contact": dict(model=PlantModel(contact="pybullet")),
}


def _drive(native: bool, terrain: str, torque: bool, n_axles: int = 2, **kwargs) -> list[tuple]:
    with CfmmrPlant(terrain=terrain, seed=3, n_axles=n_axles, **kwargs) as plant:
        plant.native_loop = native
        if torque:      # a held external torque: the contact's sum, or its own call
            plant.set_axle_torque(1, (0.0, 0.02, 0.05))
        rows = []
        for k in range(150):
            out = plant.step(0.01, {n: 0.25 * math.sin(0.05 * k + i) for i, n in enumerate(plant.input_names)})
            rows.append(tuple(out.values()))
        return rows


@pytest.mark.parametrize("terrain", ["carpet", "sand", "sand_rock"])
@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_the_c_loop_gives_the_python_loops_bits(terrain, config):
    kwargs = CONFIGS[config]
    for torque in (False, True):
        c, py = _drive(True, terrain, torque, **kwargs), _drive(False, terrain, torque, **kwargs)
        assert c == py, (terrain, config, torque)
        # and the drive moved the robot (the comparison is not of a robot at rest)
        assert c[0] != c[-1]


def test_the_c_loop_gives_the_python_loops_bits_for_three_axles():
    assert _drive(True, "sand", True, n_axles=3) == _drive(False, "sand", True, n_axles=3)


def test_the_contact_laws_python_reference_keeps_the_python_loop(monkeypatch):
    calls = []
    with CfmmrPlant(terrain="sand", seed=3) as plant:
        plant._contact.native = False
        monkeypatch.setattr(plant, "_steps_python", lambda n, tau: calls.append(n))
        plant.step(0.01, {})
    assert calls == [10]
