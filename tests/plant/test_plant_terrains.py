"""Terrains: sand slips, rocks strike (docs/plant-pybullet.md 1, 3.2, pitfalls 4, 7, 8)."""
import math

from cfmmr.plant._pybullet import pb
import pytest

from plant_helpers import DT, torques
from cfmmr.plant import CfmmrPlant, PlantModel


def _drive(terrain: str, tau: float, steps: int, seed: int = 0,
           contact: str | None = None) -> tuple[dict, list[dict]]:
    with CfmmrPlant(terrain=terrain, seed=seed, x0=0.0, y0=0.0, contact=contact) as plant:
        start = plant.outputs()
        outs = [plant.step(DT, torques(tau, tau, tau, tau)) for _ in range(steps)]
    return start, outs


def test_sand_rolling_resistance_slows_the_robot():
    # Coast-down check of pitfall 7 for the rigid contact's rolling friction: equal
    # torques, sand travels clearly less.
    _, carpet = _drive("carpet", 0.15, 100, contact="pybullet")
    _, sand = _drive("sand", 0.15, 100, contact="pybullet")
    assert sand[-1]["x_R"] < 0.7 * carpet[-1]["x_R"]
    # The soil law: the compaction resistance (about 0.07 W) against carpet's 0.016 W.
    _, soil = _drive("sand", 0.15, 100)
    assert soil[-1]["x_R"] < 0.85 * carpet[-1]["x_R"]


def test_rocks_are_real_transient_disturbances():
    _, sand = _drive("sand", 0.12, 300)
    _, rocks = _drive("sand_rock", 0.12, 300)
    assert rocks[-1]["rock_strike_steps"] > 0 and sand[-1]["rock_strike_steps"] == 0
    heading = lambda outs: max(abs(o["phi_R"]) for o in outs)
    assert heading(sand) < math.radians(0.05)
    assert heading(rocks) > math.radians(0.2)
    # A strike jolts the frame: off-tracking spikes where flat sand has none.
    assert max(abs(o["off_tracking"]) for o in rocks) > 10 * max(abs(o["off_tracking"]) for o in sand)


def test_rocks_are_one_static_mesh_and_depend_on_the_seed():
    with CfmmrPlant(terrain="sand_rock", seed=1) as a, CfmmrPlant(terrain="sand_rock", seed=2) as b:
        assert len(a.rocks) == a.terrain.rocks
        assert a.rocks != b.rocks
        assert pb.getNumBodies(physicsClientId=a._client) == 3     # plane, rock mesh, robot
        assert pb.getDynamicsInfo(a._rock_body, -1, physicsClientId=a._client)[0] == 0.0
    with CfmmrPlant(terrain="sand_rock", seed=1) as c:
        assert c.rocks == a.rocks


@pytest.mark.parametrize("contact", ["soil", "pybullet"])
def test_ground_friction_values_come_from_the_terrain_or_the_contact_law(contact):
    from cfmmr.plant import PlantModel
    with CfmmrPlant(terrain="sand_rock", model=PlantModel(contact=contact)) as plant:
        c = plant._client
        info = pb.getDynamicsInfo(plant._plane, -1, physicsClientId=c)
        if contact == "soil":
            # The soil law replaces the ground's contact at the wheels (normal force
            # included): no wheel touches the plane in PyBullet, yet the wheels carry
            # the robot; the rocks stay rigid, gripping as the soil's sand: tan(phi)
            # (tests/plant/test_plant_rock_friction.py).
            for _ in range(20):
                plant.step(0.01, {})
            for link in plant._wheel_links:
                assert pb.getContactPoints(plant._body, plant._plane, link, -1, physicsClientId=c) == ()
            assert sum(w["load"] for w in plant.wheel_contacts()) == pytest.approx(
                plant._robot_mass() * 9.81, rel=0.01)
        else:
            assert info[1] == pytest.approx(plant.terrain.mu)
            assert info[6] == pytest.approx(plant.terrain.rolling_friction)
        rock = pb.getDynamicsInfo(plant._rock_body, -1, physicsClientId=c)
        assert rock[1] == pytest.approx(math.tan(plant.surface.phi) if contact == "soil" else plant.terrain.mu)
        wheel = pb.getDynamicsInfo(plant._body, plant._wheel_idx[0], physicsClientId=c)
        assert wheel[1] == 1.0 and wheel[6] == 0.0


@pytest.mark.parametrize("terrain, contact", [("carpet", "soil"), ("carpet", "pybullet"),
                                              ("sand", "pybullet")])
def test_coast_down_deceleration_is_the_rolling_resistance(terrain, contact):
    """Pitfall 7's check: with zero torque the robot decelerates at
    a = rolling_friction m g / (r_w m_eff), m_eff = m + 4 J_w / r_w^2 (the rolling
    friction torque rf N acts on each wheel; the wheels' spin inertia is reflected)."""
    import numpy as np
    from cfmmr.plant import PlantModel
    from plant_helpers import L, P, R_W
    with CfmmrPlant(terrain=terrain, x0=0.0, y0=0.0, model=PlantModel(contact=contact)) as plant:
        for _ in range(100):
            plant.step(DT, torques(0.25, 0.25, 0.25, 0.25))
        xs = [plant.step(DT, torques(0, 0, 0, 0))["x_R"] for _ in range(40)]
    v = np.diff(xs) / DT
    a = np.polyfit(np.arange(len(v)) * DT, v, 1)[0]
    m = P.inertia.m1 + P.inertia.m2 + P.frame.density * P.frame.height * P.frame.thickness * L
    m_eff = m + 4 * P.inertia.J_w / R_W ** 2
    # The carpet's creep law carries the same rolling resistance c_rr = rf / r_w.
    rf = plant.terrain.rolling_friction if contact == "pybullet" else plant.surface.rolling_resistance * R_W
    assert a == pytest.approx(-rf * m * 9.81 / (R_W * m_eff), rel=0.01)


def test_rough_heightfield_matches_its_data_and_twists_the_frame():
    # An ideal drive (no motor line): the robot reaches the speed at which the bumps
    # twist the frame within the 2 s.
    with CfmmrPlant(terrain="rough", seed=3, x0=0.0, y0=0.0, model=PlantModel(motor="ideal")) as plant:
        g, c = plant.ground, plant._client
        n = g.heights.shape[0]
        coords = [(k - (n - 1) / 2.0) * g.cell for k in range(n)]
        for i, j in ((10, 200), (120, 121), (57, 33)):
            hit = pb.rayTest([coords[i], coords[j], 1.0], [coords[i], coords[j], -1.0],
                             physicsClientId=c)[0]
            assert hit[0] == g.field_body
            assert hit[3][2] == pytest.approx(g.heights[j, i], abs=1e-6)
        assert g.heights.max() - g.heights.min() == pytest.approx(2 * plant.terrain.roughness, rel=0.05)
        outs = [plant.step(DT, torques(0.1, 0.1, 0.1, 0.1)) for _ in range(200)]
    assert max(abs(o["frame_twist"]) for o in outs) > 0.01
    assert max(abs(o["off_tracking"]) for o in outs) > 0.01
