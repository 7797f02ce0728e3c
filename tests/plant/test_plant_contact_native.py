"""The contact law in C (plant/_contact.c) against its Python reference
(WheelTerrainContact._apply_python): the same plant driven by either gives the same
bits, on every terrain with a law, through slip, rocks and wheel lift-off.

The C law is an optional extension (setup.py): without a C compiler at install the
plant runs the Python law. The extension is ours, so a missing one is not an
external tool: outside CI the comparison skips with the reason, under CI=true
(.ci/run builds it) it fails."""
import math
import os

import pytest

from cfmmr.plant import CfmmrPlant
from cfmmr.plant import contact
from external import missing



def _native_or_skip() -> None:
    if contact._native is None:
        missing("plant/_contact.c is not built here (no C compiler at pip install)")


def _drive(terrain: str, native: bool, steps: int, n_axles: int = 2,
           **plant_kwargs) -> tuple[list[dict], list[list[dict]]]:
    outs, contacts = [], []
    with CfmmrPlant(terrain=terrain, seed=3, x0=-1.0, y0=-1.0, contact="soil", n_axles=n_axles,
                    **plant_kwargs) as plant:
        plant._contact.native = native
        for i in range(steps):
            # Saturating, reversing and turning torques: slip up to spinning, side-slip.
            a = 0.6 * math.sin(i / 25.0)
            tau = (a + 0.3, 0.2 - a, 0.35 * math.cos(i / 40.0), a) + (0.25 - a, a) * (n_axles - 2)
            outs.append(plant.step(0.01, dict(zip(plant.input_names, tau))))
            contacts.append(plant.wheel_contacts())
    return outs, contacts


@pytest.mark.parametrize("terrain", ["carpet", "sand", "sand_rock"])
def test_c_law_gives_the_python_laws_bits(terrain):
    _native_or_skip()
    c_outs, c_contacts = _drive(terrain, True, 400)
    py_outs, py_contacts = _drive(terrain, False, 400)
    assert c_contacts == py_contacts
    assert c_outs == py_outs
    # The drive exercised the law: real slip, and on sand_rock wheels on rocks.
    assert max(abs(w["slip"]) for ws in py_contacts for w in ws) > 0.3
    if terrain == "sand_rock":
        assert py_outs[-1]["rock_strike_steps"] > 0


def test_c_law_gives_the_python_laws_bits_for_a_chain_of_three_axles():
    _native_or_skip()
    c_outs, c_contacts = _drive("sand", True, 200, n_axles=3)
    py_outs, py_contacts = _drive("sand", False, 200, n_axles=3)
    assert len(py_contacts[-1]) == 6
    assert c_contacts == py_contacts
    assert c_outs == py_outs


def test_c_law_gives_the_python_laws_bits_with_a_lateral_modulus_of_its_own():
    _native_or_skip()
    c_outs, c_contacts = _drive("sand", True, 300, lateral_shear_deformation_modulus=0.005)
    py_outs, py_contacts = _drive("sand", False, 300, lateral_shear_deformation_modulus=0.005)
    assert c_contacts == py_contacts
    assert c_outs == py_outs
    # and the modulus acts: the isotropic sand's side forces are not these
    _, iso_contacts = _drive("sand", True, 300)
    assert [w["lateral_force"] for w in iso_contacts[-1]] != [w["lateral_force"] for w in c_contacts[-1]]


def test_c_law_refuses_malformed_arguments():
    _native_or_skip()
    from array import array

    params = array("d", [0.0] * contact._native.PARAM_COUNT)
    hist, last = array("d", [0.0] * 24), array("d", [0.0] * 28)
    state = ((0.0, 0.0, 0.06), (0.0, 0.0, 0.0, 1.0), (), (), (), (), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for count in (0, 3, 18):        # two wheels per axle, 1 to 8 axles
        with pytest.raises(ValueError, match="2 link states per axle"):
            contact._native.apply([state] * count, params, hist, last)
    with pytest.raises(ValueError, match="computeLinkVelocity"):
        contact._native.apply([state[:4]] * 4, params, hist, last)
    with pytest.raises(ValueError, match="hist must be an array"):
        contact._native.apply([state] * 4, params, array("d", [0.0] * 23), last)
    with pytest.raises(ValueError, match="params must be an array"):
        contact._native.apply([state] * 4, array("f", [0.0] * contact._native.PARAM_COUNT), hist, last)
