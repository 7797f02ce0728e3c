"""Wheel-terrain contact: the plant's wheels at a held slip against the closed-form
Bekker / Janosi-Hanamoto integrals with Lyasko's slip-sinkage, computed here
independently with scipy.integrate.quad of the stress distributions of
plant/soil.py's docstring; the shear-displacement state at rest and its ceiling."""
import math

import pytest
from scipy.integrate import quad

from plant_helpers import DT, L, P, R_W, SLIPS, odometry_error, torques
from cfmmr.plant import CfmmrPlant
from cfmmr.plant._pybullet import pb
from cfmmr.plant.soil import LETE_SAND, TERRAIN_SURFACES

B = P.geometry.wheel_width
G = 9.81
FRAME_MASS = P.frame.density * P.frame.height * P.frame.thickness * L


def _static_wheel_loads() -> list[float]:
    # Each axle carries its module and half the frame (and the 0.1 g link at the
    # frame centre), split over its two wheels.
    half_frame = (FRAME_MASS + 1e-4) / 2
    front = (P.inertia.m1 + half_frame) * G / 2
    rear = (P.inertia.m2 + half_frame) * G / 2
    return [front, front, rear, rear]


def _bekker_z0(soil, load: float) -> float:
    # Bekker's rigid-wheel sinkage (Wong, Theory of Ground Vehicles 4.1), D = 2 r_w.
    n = soil.n
    return (3 * load / ((3 - n) * (soil.k_c + B * soil.k_phi) * math.sqrt(2 * R_W))) ** (2 / (2 * n + 1))


def _slip_sinkage(s: float) -> float:
    # Lyasko, "Slip sinkage effect in soil-vehicle mechanics", J. Terramechanics 47
    # (2010): total over static sinkage k_s = (1 + i) / (1 - 0.5 i), slip i in [0, 1].
    i = min(abs(s), 1.0)
    return (1 + i) / (1 - 0.5 * i)


def _reference(soil, load: float, s: float, s_y: float = 0.0, rho: float = 1.0) -> tuple[float, float, float]:
    """(drawbar pull, lateral force, resisting torque) by quadrature of the stresses:
    normal pressure W / (b l) over the contact length l of the slip-sunk wheel,
    Janosi-Hanamoto shear (c + p tan phi)(1 - exp(-S x / K)), Bekker pressure
    k z^n over the sinkage; with a lateral modulus K_y = K / rho the slip vector is
    (s, rho s_y) and the shear acts along it."""
    z0 = _bekker_z0(soil, load) * _slip_sinkage(s)
    length = math.sqrt(2 * R_W * z0 - z0 * z0)
    p = load / (B * length)
    s_y = rho * s_y
    S = math.hypot(s, s_y)
    tau = lambda x: (soil.c + p * math.tan(soil.phi)) * (1 - math.exp(-S * x / soil.K))
    shear = B * quad(tau, 0.0, length)[0]
    k = soil.k_c / B + soil.k_phi
    resistance = B * quad(lambda z: k * z ** soil.n, 0.0, z0)[0]
    return shear * s / S - resistance, shear * s_y / S, R_W * shear * s / S


def _hold(plant: CfmmrPlant, v: float, wheel_rate: float, beta: float = 0.0, steps: int = 800) -> list[dict]:
    """Drive every wheel at a held spin rate with the body moving at v, at the slip
    angle beta to the heading: the velocities are reset before every physics step."""
    c, body = plant._client, plant._body
    for _ in range(100):                # settle on the normal contact first
        plant.step(1.0 / plant.physics_rate, {})
    for _ in range(steps):
        # The vertical motion (the wheels on their normal contact) stays free.
        lin, ang = pb.getBaseVelocity(body, physicsClientId=c)
        pb.resetBaseVelocity(body, [v * math.cos(beta), v * math.sin(beta), lin[2]],
                             [ang[0], ang[1], 0.0], physicsClientId=c)
        for j in plant._frame_idx:
            pb.resetJointState(body, j, pb.getJointState(body, j, physicsClientId=c)[0], 0.0,
                               physicsClientId=c)
        for j in plant._wheel_idx:
            pb.resetJointState(body, j, pb.getJointState(body, j, physicsClientId=c)[0], wheel_rate,
                               physicsClientId=c)
        plant.step(1.0 / plant.physics_rate, {})
    return plant.wheel_contacts()


def test_static_sinkage_under_the_wheel_load_is_bekkers():
    loads = _static_wheel_loads()
    with CfmmrPlant(contact="soil", terrain="sand", x0=0.0, y0=0.0) as plant:
        for _ in range(50):
            plant.step(DT, {})
        wheels = plant.wheel_contacts()
        soil = plant.surface
        centres = [st[0][2] for st in pb.getLinkStates(plant._body, plant._wheel_links,
                                                       physicsClientId=plant._client)]
    assert sum(w["load"] for w in wheels) == pytest.approx(sum(loads), rel=0.01)
    for w, load, z_c in zip(wheels, loads, centres):
        assert w["load"] == pytest.approx(load, rel=0.03)
        assert w["sinkage"] == pytest.approx(_bekker_z0(soil, load), rel=0.05)
        # The sinkage is geometric: the wheel centre sits z0 lower than on rigid ground.
        assert R_W - z_c == pytest.approx(_bekker_z0(soil, load), rel=0.05)
    assert 5e-4 < wheels[0]["sinkage"] < 5e-3          # about a millimetre on this sand


@pytest.mark.parametrize("slip", [0.05, 0.1, 0.2, 0.4, 0.6, 0.8])
def test_held_slip_drawbar_pull_and_torque_follow_the_integrals(slip):
    v = 0.1
    with CfmmrPlant(contact="soil", terrain="sand", x0=0.0, y0=0.0) as plant:
        wheels = _hold(plant, v, v / (R_W * (1 - slip)))
        soil = plant.surface
    for w in wheels:
        # The shear state's slip (2 j_x / l) has settled on the kinematic slip.
        assert w["slip"] == pytest.approx(slip, rel=1e-3)
        # The wheel has sunk k_s(s) times Bekker's static sinkage under its load.
        assert w["sinkage"] == pytest.approx(_bekker_z0(soil, w["load"]) * _slip_sinkage(slip), rel=1e-3)
        pull, _, torque = _reference(soil, w["load"], slip)
        assert w["drawbar_pull"] == pytest.approx(pull, rel=0.05, abs=0.01)
        assert w["torque"] == pytest.approx(torque, rel=0.05)
    # The small-scale sand's character: K / l = 0.04, so a wheel pulls from a few per
    # cent of slip on (cap l / 2K ~ 8 W of small-slip stiffness against a compaction
    # resistance of about 0.07 W).
    if slip >= 0.05:
        assert all(w["drawbar_pull"] > 0 for w in wheels)
    # At 80 % slip the wheel digs in: k_s = 3, and the rut's compaction resistance
    # grows as k_s^(n+1) = 7 times its static 0.07 W, so the pull falls below its peak.
    if slip == 0.8:
        assert all(w["drawbar_pull"] < 0.3 * w["load"] for w in wheels)


@pytest.mark.parametrize("beta_deg, slip", [(5.0, 0.0), (15.0, 0.0), (10.0, 0.3)])
def test_slip_angle_gives_the_predicted_lateral_force(beta_deg, slip):
    v, beta = 0.1, math.radians(beta_deg)
    v_x, v_y = v * math.cos(beta), v * math.sin(beta)
    wheel_rate = v_x / (R_W * (1 - slip))
    with CfmmrPlant(contact="soil", terrain="sand", x0=0.0, y0=0.0) as plant:
        wheels = _hold(plant, v, wheel_rate, beta)
        soil = plant.surface
        # The yaw rate is reset every step, but the side forces turn the axles by a
        # few hundredths of a degree within each step: the slip angle is taken
        # against each axle's heading now.
        headings = [plant.outputs()[f"axle{i}.phi"] for i in (1, 1, 2, 2)]
    for w, phi in zip(wheels, headings):
        s_y = -v * math.sin(beta - phi) / (R_W * wheel_rate)     # V = r omega >= v_x here
        # The shear state averages the slip over its relaxation time l / 2V (60 ms),
        # while the heading keeps turning: 3e-3 of the slip.
        assert w["slip_y"] == pytest.approx(s_y, rel=3e-3)
        pull, lateral, _ = _reference(soil, w["load"], slip, s_y, rho=soil.K / (soil.K_y or soil.K))
        assert w["lateral_force"] < 0                   # against the side-slip (+y)
        assert w["lateral_force"] == pytest.approx(lateral, rel=0.05)
        assert w["drawbar_pull"] == pytest.approx(pull, rel=0.05, abs=0.01)


@pytest.mark.parametrize("beta_deg, slip", [(5.0, 0.0), (10.0, 0.3)])
def test_a_lateral_shear_modulus_softens_the_side_force_as_the_integrals_say(beta_deg, slip):
    # lateral_shear_deformation_modulus K_y = 4 K: the shear of the slip vector
    # (s, s_y K / K_y), along it; the same held side-slip gives the quadrature's
    # smaller lateral force.
    v, beta = 0.1, math.radians(beta_deg)
    v_x = v * math.cos(beta)
    wheel_rate = v_x / (R_W * (1 - slip))
    k_y = 4 * TERRAIN_SURFACES["sand"].K
    with CfmmrPlant(contact="soil", terrain="sand", x0=0.0, y0=0.0,
                    lateral_shear_deformation_modulus=k_y) as plant:
        wheels = _hold(plant, v, wheel_rate, beta)
        soil = plant.surface
        headings = [plant.outputs()[f"axle{i}.phi"] for i in (1, 1, 2, 2)]
    assert soil.K_y == k_y and soil.K == TERRAIN_SURFACES["sand"].K      # only K_y changes
    for w, phi in zip(wheels, headings):
        s_y = -v * math.sin(beta - phi) / (R_W * wheel_rate)
        pull, lateral, _ = _reference(soil, w["load"], slip, s_y, rho=soil.K / k_y)
        _, isotropic, _ = _reference(soil, w["load"], slip, s_y)
        assert w["lateral_force"] == pytest.approx(lateral, rel=0.05)
        assert abs(w["lateral_force"]) < 0.8 * abs(isotropic)
        assert w["drawbar_pull"] == pytest.approx(pull, rel=0.05, abs=0.01)
    with pytest.raises(ValueError, match="lateral_shear_deformation_modulus must be positive"):
        CfmmrPlant(contact="soil", terrain="sand", lateral_shear_deformation_modulus=-1e-3)
    with pytest.raises(ValueError, match="terrain 'carpet' with contact 'soil' has none"):
        CfmmrPlant(contact="soil", terrain="carpet", lateral_shear_deformation_modulus=k_y)


@pytest.mark.parametrize("K", [0.002, 0.03])
def test_a_users_shear_deformation_modulus_replaces_the_published_one(K):
    # The plant's shear_deformation_modulus (an FMU parameter): a smaller K builds
    # the shear over a shorter slip, the same integrals with the user's K.
    v, slip = 0.1, 0.1
    with CfmmrPlant(contact="soil", terrain="sand", x0=0.0, y0=0.0, shear_deformation_modulus=K) as plant:
        wheels = _hold(plant, v, v / (R_W * (1 - slip)))
        soil = plant.surface
    assert soil.K == K and soil.k_phi == LETE_SAND.k_phi       # only K changes
    for w in wheels:
        pull, _, torque = _reference(soil, w["load"], slip)
        assert w["drawbar_pull"] == pytest.approx(pull, rel=0.05, abs=0.01)
        assert w["torque"] == pytest.approx(torque, rel=0.05)
    with pytest.raises(ValueError, match="shear_deformation_modulus must be positive"):
        CfmmrPlant(contact="soil", terrain="sand", shear_deformation_modulus=0.0)
    for terrain, contact in (("carpet", "soil"), ("sand", "pybullet")):    # no soil to change
        with pytest.raises(ValueError, match=f"terrain '{terrain}' with contact '{contact}' has none"):
            CfmmrPlant(contact=contact, terrain=terrain, shear_deformation_modulus=K)


@pytest.mark.parametrize("slip", [0.002, 0.01, 0.05, 0.3])
def test_carpet_creeps_linearly_then_saturates_at_mu(slip):
    v = 0.1
    with CfmmrPlant(contact="soil", terrain="carpet", x0=0.0, y0=0.0) as plant:
        wheels = _hold(plant, v, v / (R_W * (1 - slip)))
        carpet = plant.surface
    for w in wheels:
        load = w["load"]
        shear = carpet.mu * load * math.tanh(carpet.slip_stiffness * slip / carpet.mu)
        assert w["drawbar_pull"] == pytest.approx(shear - carpet.rolling_resistance * load, rel=0.02)
        assert w["torque"] == pytest.approx(R_W * shear, rel=0.02)
        if slip == 0.002:       # linear creep
            assert shear == pytest.approx(carpet.slip_stiffness * slip * load, rel=0.01)
        if slip == 0.3:         # saturated
            assert shear == pytest.approx(carpet.mu * load, rel=0.01)


def _drive(terrain: str, tau: float, steps: int) -> tuple[dict, list[dict]]:
    with CfmmrPlant(contact="soil", terrain=terrain, x0=0.0, y0=0.0) as plant:
        start = plant.outputs()
        return start, [plant.step(DT, torques(tau, tau, tau, tau)) for _ in range(steps)]


def test_same_torques_slip_and_mislead_odometry_more_on_sand_than_on_carpet():
    # 0.15 N.m per wheel for 2 s, inside the traction of both surfaces.
    ratios = {}
    results = {t: _drive(t, 0.15, 200) for t in ("carpet", "sand")}
    slip = {t: sum(abs(o[s]) for o in outs[20:] for s in SLIPS) / (4 * len(outs[20:]))
            for t, (_, outs) in results.items()}
    odo = {t: odometry_error(outs, start) for t, (start, outs) in results.items()}
    ratios["slip"] = slip["sand"] / slip["carpet"]
    ratios["odometry"] = odo["sand"] / odo["carpet"]
    print(f"sand / carpet: mean |slip| {slip['sand']:.4f} / {slip['carpet']:.4f} = {ratios['slip']:.1f}, "
          f"odometry error {odo['sand']:.4f} / {odo['carpet']:.4f} m = {ratios['odometry']:.1f}")
    assert 0.002 < slip["carpet"] < 0.02          # carpet's small creep
    # Small-slip stiffness: carpet's creep C_s W = 20 W, the sand's shear
    # (c A + W tan phi) l / 2K ~ 8 W, and the sand adds compaction resistance: the
    # same torques slip at least 20 / 8 = 2.5 times as much on sand.
    assert ratios["slip"] > 2.5 and ratios["odometry"] > 2
    # Encoders read more travel than the ground truth: odometry over-estimates on sand.
    assert results["sand"][1][-1]["x_R"] < results["carpet"][1][-1]["x_R"]


@pytest.mark.parametrize("terrain", ["carpet", "sand", "sand_rock", "rough"])
def test_robot_at_rest_with_zero_torque_stays_within_a_millimetre_for_10_s(terrain):
    with CfmmrPlant(contact="soil", terrain=terrain, seed=3, x0=-1.0, y0=-1.0) as plant:
        start = plant.outputs()
        drift = 0.0
        for _ in range(1000):
            out = plant.step(DT, {})
            for axle in ("axle1", "axle2"):
                drift = max(drift, math.hypot(out[f"{axle}.x"] - start[f"{axle}.x"],
                                              out[f"{axle}.y"] - start[f"{axle}.y"]))
    assert drift < 1e-3, drift
