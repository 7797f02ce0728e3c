"""The plant of N axle modules (CfmmrPlant(n_axles=N), docs/plant.md "N modules"),
against numbers derived here: the spawn posture on the arc positions, a straight
chain at rest, the beam model's strain sign and size under a turning torque, the
robot's mass from the parameter set, the collision of modules that are not
neighbours (hand-built boxes and PyBullet's distance queries on folded chains), the
gauge errors drawn per frame and seed, and n_axles = 2 equal to the two-axle plant."""
from __future__ import annotations

import math

import pytest

from cfmmr.components.parameters import DEFAULT as P
from cfmmr.plant import CfmmrPlant
from cfmmr.plant._pybullet import pb
from cfmmr.plant.chains import CfmmrPlant_2axles, CfmmrPlant_4axles
from cfmmr.plant.collision import CollisionGeometry
from cfmmr.plant.urdf import body_width

L = P.geometry.frame_length
QUIET = dict(strain_noise=0.0, strain_gain_error=0.0, strain_offset=0.0, strain_drift=0.0,
             frame_thickness_error=0.0)


def spacing(out: dict, j: int) -> float:
    return math.hypot(out[f"axle{j}.x"] - out[f"axle{j + 1}.x"], out[f"axle{j}.y"] - out[f"axle{j + 1}.y"])


@pytest.mark.parametrize("n", [3, 5])
def test_a_straight_chain_at_rest_keeps_strain_zero_and_spacing_l(n):
    x0, y0, phi0 = 0.3, -0.2, 0.7
    with CfmmrPlant(n_axles=n, x0=x0, y0=y0, phi0=phi0, **QUIET) as plant:
        start = plant.outputs()
        # Spawned straight, R at (x0, y0), axle j at sigma_j = ((N + 1)/2 - j) L along phi0
        # (PyBullet keeps link poses in single precision: 1e-6 m).
        for j in range(1, n + 1):
            sigma = ((n + 1) / 2 - j) * L
            assert start[f"axle{j}.x"] == pytest.approx(x0 + sigma * math.cos(phi0), abs=1e-6)
            assert start[f"axle{j}.y"] == pytest.approx(y0 + sigma * math.sin(phi0), abs=1e-6)
            assert start[f"axle{j}.phi"] == pytest.approx(phi0, abs=1e-6)
        for _ in range(100):
            out = plant.step(0.01, {})
    # Bending strain of a straight strip is 0; settling under gravity on a spawn
    # pose in single precision bends it by a few 1e-7 at most: a tenth of the
    # gauges' own noise (P.sensing.strain_noise, 3e-6).
    strains = [v for k, v in out.items() if ".strain" in k]
    assert len(strains) == 5 * (n - 1)
    assert max(abs(s) for s in strains) < 0.1 * P.sensing.strain_noise
    # At rest: it settles on its wheels by micrometres and tens of microradians (as
    # the two-axle plant does), no more.
    for j in range(1, n):
        assert spacing(out, j) == pytest.approx(L, abs=1e-5)
    assert (out["x_R"], out["y_R"]) == pytest.approx((x0, y0), abs=1e-5)
    assert out["phi_R"] == pytest.approx(phi0, abs=1e-4)
    assert not out["collision"]


def test_a_torque_ramp_on_the_right_wheels_bends_every_frame_as_the_beam_model_says():
    # More torque on the right turns the chain left (CCW): each frame's front end
    # heads further left than its rear, phi_k - phi_k+1 > 0. The gauge strain is
    # kappa t / 2 and, over a frame, the mean curvature is the end slopes'
    # difference over L (the beam's d theta / ds = kappa), so with gauges spread
    # evenly from clamp to clamp: mean strain = (t / 2)(phi_k - phi_k+1) / L > 0.
    n, t = 3, P.frame.thickness
    with CfmmrPlant(n_axles=n, **QUIET) as plant:
        for k in range(300):
            out = plant.step(0.01, {f"axle{j}.tau_right": 0.002 * k for j in range(1, n + 1)})
    assert out["phi_R"] > 0.2                       # it turned left
    for seg in range(1, n):
        mean = sum(out[f"seg{seg}.strain{i}"] for i in range(1, 6)) / 5.0
        bend = out[f"axle{seg}.phi"] - out[f"axle{seg + 1}.phi"]
        assert bend > 0.05 and mean > 0.0
        assert mean == pytest.approx(t / 2.0 * bend / L, rel=0.05)
    assert not out["collision"]


@pytest.mark.parametrize("n", [2, 3, 6])
def test_the_robot_weighs_its_modules_and_frames(n):
    i = P.inertia
    strip = P.frame.density * P.frame.height * P.frame.thickness * L
    # The front and inner modules are the two-axle front module, the rear one the
    # rear module (components/roles.py two_axle_index); 1e-4 kg per frame separates
    # the twist joint from the middle bend joint (plant/urdf.py, no physical mass).
    expected = (n - 1) * i.m1 + i.m2 + (n - 1) * strip
    with CfmmrPlant(n_axles=n) as plant:
        assert plant._robot_mass() == pytest.approx(expected, abs=(n - 1) * 1e-4 + 1e-12)
        masses = [pb.getDynamicsInfo(plant._body, link, physicsClientId=plant._client)[0]
                  for link in plant._axle_links]
    assert masses == pytest.approx([i.m1 - 2 * i.wheel_mass] * (n - 1) + [i.m2 - 2 * i.wheel_mass])


def _geometry() -> CollisionGeometry:
    g = P.geometry
    return CollisionGeometry(g.wheel_radius, (g.body_length / 2, body_width(P) / 2, g.body_height / 2),
                             g.ground_clearance + g.body_height / 2 - g.wheel_radius, 0.01)


def _module(x: float, y: float, z: float, yaw: float):
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    d = P.geometry.half_axle_length
    wheels = [(x - s * d * math.sin(yaw), y + s * d * math.cos(yaw), z) for s in (1.0, -1.0)]
    return wheels, ((x, y, z), q)


def test_touches_of_hand_built_modules():
    geo = _geometry()
    r, (hx, hy, hz) = geo.wheel_radius, geo.half_extents
    # Side by side along x, same heading: the wheel spheres meet at |x| = 2 r_w.
    a = _module(0.0, 0.0, 0.0, 0.0)
    assert geo.touches(*a, *_module(2 * r - 1e-4, 0.0, 0.0, 0.0))
    assert not geo.touches(*a, *_module(2 * r + 1e-4, 0.0, 0.0, 0.0))
    # Crossed at one place (yaw 90 deg): no wheel reaches the other module (0.14 - hx -
    # r_w > 0 from a box, 0.14 sqrt 2 > 2 r_w between wheels), only the boxes meet;
    # lifted by more than the box height they do not.
    assert geo.touches(*a, *_module(0.0, 0.0, 2 * hz - 1e-4, math.pi / 2))
    assert not geo.touches(*a, *_module(0.0, 0.0, 2 * hz + 1e-4, math.pi / 2))
    # A box turned 45 deg reaches (hx + hy) / sqrt 2 along x: the boxes part at
    # x = hx + (hx + hy) / sqrt 2 (A's face is the separating plane).
    edge = hx + (hx + hy) / math.sqrt(2.0)
    assert geo.boxes_overlap(a[1], _module(edge - 1e-4, 0.0, 0.0, math.pi / 4)[1])
    assert not geo.boxes_overlap(a[1], _module(edge + 1e-4, 0.0, 0.0, math.pi / 4)[1])
    # Beyond apart_distance nothing touches, whatever the headings.
    far = geo.apart_distance(P.geometry.half_axle_length)
    for yaw in (0.0, 0.5, math.pi / 2, 2.0, math.pi):
        assert not geo.touches(*a, *_module(far, 0.0, 0.0, yaw))
        assert not geo.touches(*a, *_module(0.0, far, 0.0, yaw))


def _fold(plant: CfmmrPlant, angle: float) -> None:
    """Frame 1's rear clamp (at axle 2) bent by `angle`: axle 1 swings round axle 2."""
    c, body = plant._client, plant._body
    for j in plant._frame_idx:
        name = pb.getJointInfo(body, j, physicsClientId=c)[1].decode()
        pb.resetJointState(body, j, angle if name == "frame1_bend0" else 0.0, 0.0, physicsClientId=c)


def test_folded_chain_collides_where_pybullet_finds_the_end_modules_touching():
    # N = 3 folded at axle 2: axle 1 swings on a circle of radius L round axle 2 and
    # at 180 deg lies on axle 3, which is not its neighbour. PyBullet's own distance
    # query between module 1's links (box, wheels) and module 3's is the reference.
    seen = {True: 0, False: 0}
    with CfmmrPlant(n_axles=3, x0=0.0, y0=0.0) as plant:
        c, body, wl = plant._client, plant._body, plant._wheel_links
        first, third = [plant._axle_links[0], wl[0], wl[1]], [-1, wl[4], wl[5]]
        for k in range(31):
            angle = 1.6 + k * (math.pi - 1.6) / 30          # from 92 deg (apart) to 180 (on top)
            _fold(plant, angle)
            gap = min(p[8] for a in first for b in third
                      for p in pb.getClosestPoints(body, body, 1.0, linkIndexA=a, linkIndexB=b,
                                                   physicsClientId=c))
            plant._collision = False         # the latch, cleared per pose
            out = plant._measure_chain()
            if abs(gap) < 1e-3:      # Bullet's GJK distance to a box: within ~0.5 mm
                continue
            assert out["collision"] == (gap < 0.0), (angle, gap)
            seen[gap < 0.0] += 1
    assert seen[True] >= 3 and seen[False] >= 3


def test_gauge_errors_are_drawn_per_frame_and_seed():
    # Straight at t = 0, every gauge reads its own zero offset (plus one drift step):
    # frame 1 draws the two-axle plant's stream of the same seed, frame 2 another.
    def zeros(n: int, seed: int) -> list[list[float]]:
        with CfmmrPlant(n_axles=n, seed=seed, strain_noise=0.0) as plant:
            out = plant.outputs()
        if n == 2:
            return [[out[f"strain{i}"] for i in range(1, 6)]]
        return [[out[f"seg{k}.strain{i}"] for i in range(1, 6)] for k in range(1, n)]

    two, three = zeros(2, 5), zeros(3, 5)
    assert three[0] == two[0]
    assert all(abs(a - b) > 1e-9 for a, b in zip(three[0], three[1]))
    assert all(abs(a - b) > 1e-9 for a, b in zip(zeros(3, 6)[1], three[1]))
    assert zeros(3, 5) == three


def test_two_axles_through_n_axles_and_the_chain_class_are_the_two_axle_plant():
    inputs = {"axle1.tau_left": 0.3, "axle1.tau_right": 0.25, "axle2.tau_left": 0.2, "axle2.tau_right": 0.3}
    runs = []
    for make in (lambda: CfmmrPlant(seed=2, terrain="sand"), lambda: CfmmrPlant(seed=2, terrain="sand", n_axles=2),
                 lambda: CfmmrPlant_2axles(seed=2, terrain="sand")):
        with make() as plant:
            runs.append([plant.step(0.01, inputs) for _ in range(30)])
    assert runs[0] == runs[1] == runs[2]


def test_chain_state_continues_bit_identically_and_inputs_are_checked():
    drive = {f"axle{j}.tau_{s}": 0.1 * j for j in range(1, 5) for s in ("left", "right")}
    with CfmmrPlant_4axles(terrain="sand_rock", seed=1) as plant:
        for _ in range(10):
            plant.step(0.01, drive)
        state = plant.get_state()
        ahead = [plant.step(0.01, drive) for _ in range(10)]
        plant.set_state(state)
        assert [plant.step(0.01, drive) for _ in range(10)] == ahead
        with pytest.raises(ValueError, match="axle5.tau_left"):
            plant.step(0.01, {"axle5.tau_left": 0.1})
        with pytest.raises(ValueError, match="n_axles is not a parameter"):
            CfmmrPlant_4axles(n_axles=3)
    with CfmmrPlant(n_axles=3) as other, pytest.raises(ValueError, match="another plant configuration"):
        other.set_state(state)
    for bad in (1, 9, 2.5):
        with pytest.raises(ValueError, match="n_axles"):
            CfmmrPlant(n_axles=bad)
