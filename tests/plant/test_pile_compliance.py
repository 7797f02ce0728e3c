"""Carpet's pile under N modules (plant/cfmmr_plant.py `_set_pile_compliance`,
PlantModel.pile_compliance).

A chain of N axles on frames rigid in vertical bending rests on 2N wheels, N - 2
supports more than statics needs. With the pile's compliance (the default from three
axles on) the chain at rest is a rigid body on equal springs, so the axles' loads
follow two equilibria alone: they sum to the weight W, and their moment about the
chain's middle equals the weight's, F_j = W / N + M x_j / sum(x_j^2), linear in the
axle's position x_j. W and M come from the links' masses and centres, not from the
contact. Each wheel sinks F / k_n into the pile. Two axles are statically
determinate: the default keeps their rigid contact, bit for bit.
"""
from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from cfmmr.plant.cfmmr_plant import CfmmrPlant
from cfmmr.plant.model import PlantModel, uses_pile_compliance
from cfmmr.plant.soil import CARPET


def _at_rest(n_axles: int, pile: str = "auto", seconds: float = 2.0) -> CfmmrPlant:
    plant = CfmmrPlant(terrain="carpet", seed=0, n_axles=n_axles, model=PlantModel(pile_compliance=pile))
    zero = dict.fromkeys(plant.input_names, 0.0)
    for _ in range(int(round(seconds * 100))):
        plant.step(0.01, zero)
    return plant


def _wheel_loads(plant: CfmmrPlant) -> np.ndarray:
    """Normal force of the ground on each wheel [N]: axle 1 left, axle 1 right, ..."""
    return np.array([sum(cp[9] for cp in pb.getContactPoints(plant._body, plant._plane, link, -1,
                                                             physicsClientId=plant._client))
                     for link in plant._wheel_links])


def _weight_and_moment(plant: CfmmrPlant) -> tuple[float, float, np.ndarray]:
    """(W, M, x): the robot's weight, its moment about the chain's middle along the
    chain's axis, and each axle's position on that axis, from the links' masses and
    centres of mass."""
    c, body = plant._client, plant._body
    g = plant.model.gravity
    links = range(-1, pb.getNumJoints(body, physicsClientId=c))
    mass = [pb.getDynamicsInfo(body, link, physicsClientId=c)[0] for link in links]
    com = [np.array(pb.getBasePositionAndOrientation(body, physicsClientId=c)[0]) if link < 0
           else np.array(pb.getLinkState(body, link, computeForwardKinematics=1, physicsClientId=c)[0])
           for link in links]
    # axle 1 .. N; the base (link -1) is axle N, its inertial origin at C_N
    axles = [com[0] if link < 0 else
             np.array(pb.getLinkState(body, link, computeForwardKinematics=1, physicsClientId=c)[4])
             for link in plant._axle_links]
    middle = 0.5 * (axles[0] + axles[-1])
    axis = (axles[0] - axles[-1]) / np.linalg.norm(axles[0] - axles[-1])
    x = np.array([(a - middle) @ axis for a in axles])
    weight = g * sum(mass)
    moment = g * sum(m * ((p - middle) @ axis) for m, p in zip(mass, com))
    return weight, moment, x


@pytest.mark.parametrize("n_axles", [3, 4, 5])
def test_a_chain_at_rest_is_a_rigid_body_on_equal_springs(n_axles):
    plant = _at_rest(n_axles)
    try:
        per_axle = _wheel_loads(plant).reshape(n_axles, 2).sum(axis=1)
        weight, moment, x = _weight_and_moment(plant)
        statics = weight / n_axles + moment / float(x @ x) * x
        assert per_axle.sum() == pytest.approx(weight, rel=1e-3)
        assert per_axle == pytest.approx(statics, abs=0.02 * weight / n_axles)
        # the front module is the lightest: it carries the least
        assert np.argmin(per_axle) == 0
    finally:
        plant.close()


def test_each_wheel_sinks_its_load_over_the_pile_stiffness():
    plant = _at_rest(4)
    try:
        loads = _wheel_loads(plant)
        r_w = plant.parameters.geometry.wheel_radius
        z = np.array([pb.getLinkState(plant._body, link, computeForwardKinematics=1,
                                      physicsClientId=plant._client)[4][2] for link in plant._wheel_links])
        assert r_w - z == pytest.approx(loads / CARPET.normal_stiffness, abs=5e-5)   # about 1 mm each
        assert np.all(r_w - z > 5e-4)
    finally:
        plant.close()


def test_the_default_turns_it_on_from_three_axles():
    assert [uses_pile_compliance("auto", n) for n in (2, 3, 8)] == [False, True, True]
    assert uses_pile_compliance("on", 2) and not uses_pile_compliance("off", 4)
    with pytest.raises(ValueError, match="pile_compliance"):
        PlantModel(pile_compliance="soft")


def test_two_axles_keep_the_rigid_contact_bit_for_bit():
    runs = []
    for pile in ("auto", "off"):
        with CfmmrPlant(terrain="carpet", seed=3, model=PlantModel(pile_compliance=pile)) as plant:
            tau = dict.fromkeys(plant.input_names, 0.2)
            tau["axle1.tau_left"] = 0.05
            runs.append([plant.step(0.01, tau) for _ in range(150)])
    assert runs[0] == runs[1]


def test_two_axles_are_statically_determinate():
    """The pile changes how two axles sit, not what they carry: the loads at rest with
    and without it agree (four wheels, the frame's torsion joint)."""
    loads = []
    for pile in ("on", "off"):
        plant = _at_rest(2, pile)
        try:
            loads.append(_wheel_loads(plant))
        finally:
            plant.close()
    assert loads[0] == pytest.approx(loads[1], abs=0.2)
