"""The rocks of sand_rock grip as the sand does (plant/terrain.py rock_friction): under
the soil law a body sliding on a rock stops where Coulomb friction with the sand's
friction angle says, and each contact law gives the rocks its own sand's friction."""
import math

import pytest

from cfmmr.components.parameters import TERRAINS
from cfmmr.plant import CfmmrPlant
from cfmmr.plant._pybullet import pb
from cfmmr.plant.soil import SMALL_WHEEL_SAND
from cfmmr.plant.terrain import Rock, rock_body, rock_friction

G = 9.81
# The sand's internal friction angle: Wong, Theory of Ground Vehicles, Table 2.3 (LETE sand).
LETE_PHI_DEG = 31.1


def _slide(mu: float, v0: float) -> float:
    """Distance [m] a 1 kg box (friction 1, as the wheels) launched at v0 along x
    slides on the flat top of one wide rock with friction mu, in a world of its own."""
    c = pb.connect(pb.DIRECT)
    try:
        pb.setPhysicsEngineParameter(fixedTimeStep=1e-3, numSubSteps=0, physicsClientId=c)
        pb.setGravity(0.0, 0.0, -G, physicsClientId=c)
        # A 1 m dome 2 cm high: its top facets slope 0.2 deg, tan = 0.004 against mu ~ 0.6.
        rock = Rock(0.0, 0.0, 1.0, 0.02)
        rock_body(c, [rock], mu)
        half = 0.02
        box = pb.createMultiBody(1.0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[half] * 3,
                                                               physicsClientId=c),
                                 basePosition=[-0.02, 0.0, rock.height + half], physicsClientId=c)
        pb.changeDynamics(box, -1, lateralFriction=1.0, rollingFriction=0.0, spinningFriction=0.0,
                          restitution=0.0, physicsClientId=c)
        for _ in range(300):                        # settle on the rock
            pb.stepSimulation(physicsClientId=c)
        x0 = pb.getBasePositionAndOrientation(box, physicsClientId=c)[0][0]
        pb.resetBaseVelocity(box, [v0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
        for _ in range(2000):
            pb.stepSimulation(physicsClientId=c)
        return pb.getBasePositionAndOrientation(box, physicsClientId=c)[0][0] - x0
    finally:
        pb.disconnect(physicsClientId=c)


def test_a_box_sliding_on_a_rock_stops_where_the_sands_friction_angle_says():
    mu = rock_friction(TERRAINS["sand_rock"], SMALL_WHEEL_SAND.phi)
    v0 = 0.5
    # Coulomb: the box decelerates at tan(phi) g and stops after v0^2 / (2 tan(phi) g).
    expected = v0 ** 2 / (2.0 * math.tan(math.radians(LETE_PHI_DEG)) * G)      # 21.1 mm
    assert _slide(mu, v0) == pytest.approx(expected, rel=0.03)
    # The rigid sand's mu = 0.45 would let it slide a third further (28.3 mm).
    assert v0 ** 2 / (2.0 * TERRAINS["sand_rock"].mu * G) > 1.3 * expected


@pytest.mark.parametrize("contact,mu", [(None, math.tan(math.radians(LETE_PHI_DEG))),
                                        ("soil", math.tan(math.radians(LETE_PHI_DEG))),
                                        ("pybullet", TERRAINS["sand_rock"].mu)])
def test_the_rocks_grip_as_the_sand_of_the_contact_law(contact, mu):
    # Default (the soil law on sand_rock) and "soil": the soil's tan(phi); PyBullet's
    # rigid contact: the terrain's Coulomb mu, the friction the wheels have on its sand.
    with CfmmrPlant(terrain="sand_rock", seed=3, contact=contact) as plant:
        rock_mu = pb.getDynamicsInfo(plant._rock_body, -1, physicsClientId=plant._client)[1]
    assert rock_mu == pytest.approx(mu, rel=1e-12)
