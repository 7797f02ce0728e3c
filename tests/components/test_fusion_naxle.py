"""Tier S of an N-axle chain (components/fusion/naxle.py): the end roles are the
two-axle S bit for bit; an inner axle's pose is anchored on its rear neighbour
(else its front one) as SE(2) matrices give, and is odometry alone without either;
a closed-loop chain holds every neighbour pair at the RPS."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cfmmr.components.fusion import SensorFusion
from cfmmr.components.fusion.naxle import NaxleSensorFusion
from cfmmr.components.parameters import DEFAULT
from test_native_fusion import random_inputs, random_params

N_STEPS = 60


def _two_axle_run(rng: np.random.Generator, axle: int):
    p = random_params(rng)
    p["axle"] = axle
    core = SensorFusion(**p)
    dts = np.full(N_STEPS, 0.01)
    cols = list(core.input_names)
    u = random_inputs(rng, p, cols, N_STEPS, dts)
    p.pop("axle")
    return p, core, cols, u


def _rename(name: str, side: str) -> str:
    if name.startswith("strain"):
        return f"{side}_{name}"
    if name.startswith("n_"):
        return f"{side}_{name[2:]}"
    return name


@pytest.mark.parametrize("role,axle,side", [("front", 1, "rear"), ("rear", 2, "front")])
def test_end_roles_are_the_two_axle_s_bit_for_bit(role: str, axle: int, side: str) -> None:
    fused = 0
    for seq in range(80):
        rng = np.random.default_rng([70, seq])
        p, two, cols, u = _two_axle_run(rng, axle)
        chain = NaxleSensorFusion(role=role, **p)
        o0 = chain.outputs()
        t0 = two.outputs()
        assert {k: o0[_seg(k, side)] for k in t0} == t0
        for row in u:
            a = two.step(0.01, dict(zip(cols, row.tolist())))
            b = chain.step(0.01, {_rename(c, side): v for c, v in zip(cols, row.tolist())})
            assert {k: b[_seg(k, side)] for k in a} == a, (seq, a, b)
            fused += a["ci_omega"] < 1.0
    assert fused > 100


def _seg(name: str, side: str) -> str:
    return f"{side}_{name}" if name.startswith(("rps_", "ci_")) else name


# ------------------------------------------------------- a second implementation

def _se2(q):
    c, s = math.cos(q[2]), math.sin(q[2])
    return np.array([[c, -s, q[0]], [s, c, q[1]], [0.0, 0.0, 1.0]])


def _pose(T, ref_angle: float = 0.0):
    a = math.atan2(T[1, 0], T[0, 0])
    a = ref_angle + math.remainder(a - ref_angle, 2 * math.pi)
    return np.array([T[0, 2], T[1, 2], a])


def _sym6(P):
    return (P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2])


def _inner_case(rng: np.random.Generator, params, cooperative: bool = True):
    """An inner core whose z_RPS of t_{k-1} is stored (noise-free strains of two
    bent segments), and the inputs of its next step: neighbours where the arcs put
    them, with errors, and a covariance each."""
    L, t = params.geometry.frame_length, params.frame.thickness
    core = NaxleSensorFusion(role="inner", parameters=params, x0=0.1, y0=-0.2, phi0=0.4,
                             cooperative=cooperative)
    kf, kr = rng.uniform(-1.0, 1.0, 2)           # curvatures of the two segments [1/m]
    strains = {f"{side}_strain{j + 1}": 0.5 * t * k
               for side, k in (("front", kf), ("rear", kr)) for j in range(5)}
    core.step(0.01, {**strains, "theta_left": 0.01, "theta_right": 0.012})
    zf = np.array([core.outputs()[f"front_rps_{q}"] for q in ("x", "y", "phi")])
    zr = np.array([core.outputs()[f"rear_rps_{q}"] for q in ("x", "y", "phi")])
    # the RPS of a constant curvature is the arc's chord (independent of the fit)
    for z, k in ((zf, kf), (zr, kr)):
        th = k * L
        assert z == pytest.approx([math.sin(th) / k, (1 - math.cos(th)) / k, th], abs=1e-12)
    own = _se2(core.ekf.state[:3])
    front = _pose(own @ _se2(zf)) + rng.normal(0.0, [0.01, 0.01, 0.05])
    rear = _pose(own @ np.linalg.inv(_se2(zr))) + rng.normal(0.0, [0.01, 0.01, 0.05])
    A = rng.normal(0.0, 1.0, (2, 3, 3))
    Pf, Pr = (1e-6 * (M @ M.T + 0.2 * np.eye(3)) for M in A)
    inputs = {**strains, "theta_left": 0.02, "theta_right": 0.025}
    for side, q, P in (("front", front, Pf), ("rear", rear, Pr)):
        inputs.update({f"{side}_x": q[0], f"{side}_y": q[1], f"{side}_phi": q[2]})
        inputs.update(zip((f"{side}_P{n}" for n in ("11", "12", "13", "22", "23", "33")), _sym6(P)))
    return core, inputs, zf, zr, front, rear


def _pose_before_the_ekf_step(core: NaxleSensorFusion, inputs: dict) -> tuple[np.ndarray, tuple, dict]:
    seen = {}
    ekf_step = core.ekf.step

    def record(*args, **kwargs):
        seen["pose"] = np.array(core.ekf.state[:3])
        seen["P"] = core.ekf.pose_covariance
        return ekf_step(*args, **kwargs)

    core.ekf.step = record
    out = core.step(0.01, inputs)
    return seen["pose"], seen["P"], out


def test_inner_axle_anchors_on_its_rear_neighbour_as_se2_matrices_give() -> None:
    """The inner axle's pose at t_{k-1} is the rear neighbour's composed with the
    rear segment's z_RPS (this axle in the rear neighbour's frame), computed here
    with 3 x 3 homogeneous matrices: x_rear T(z_rear); ci_omega is 0 towards the
    rear (the RPS only) and 1 towards the front (not fused)."""
    sens = dataclasses.replace(DEFAULT.sensing, strain_noise=0.0)
    params = dataclasses.replace(DEFAULT, sensing=sens)
    rng = np.random.default_rng(72)
    for _ in range(20):
        core, inputs, zf, zr, front, rear = _inner_case(rng, params)
        pose, P, out = _pose_before_the_ekf_step(core, inputs)
        assert pose == pytest.approx(_pose(_se2(rear) @ _se2(zr), pose[2]), abs=1e-12)
        assert (out["rear_ci_omega"], out["front_ci_omega"]) == (0.0, 1.0)


def _monte_carlo_composition(rng: np.random.Generator, x: np.ndarray, Px: np.ndarray,
                             z: np.ndarray, Rz: np.ndarray, invert: bool,
                             n: int = 200_000) -> np.ndarray:
    """Covariance of the pose x T(z) (invert: x T(z)^-1) over n draws of
    x ~ N(x, Px), z ~ N(z, Rz), composed as 3 x 3 homogeneous matrices (no Jacobian)."""
    xs = rng.multivariate_normal(x, Px, n)
    zs = rng.multivariate_normal(z, Rz, n)

    def se2(q):
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        T = np.zeros((len(q), 3, 3))
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
        T[:, 0, 2], T[:, 1, 2], T[:, 2, 2] = q[:, 0], q[:, 1], 1.0
        return T

    Tz = se2(zs)
    T = se2(xs) @ (np.linalg.inv(Tz) if invert else Tz)
    mean = _pose(_se2(x) @ (np.linalg.inv(_se2(z)) if invert else _se2(z)))
    phi = np.arctan2(T[:, 1, 0], T[:, 0, 0])
    phi = mean[2] + np.remainder(phi - mean[2] + np.pi, 2 * np.pi) - np.pi
    return np.cov(np.stack([T[:, 0, 2], T[:, 1, 2], phi]))


def test_inner_axle_reports_the_covariance_of_its_composed_pose_as_a_monte_carlo_gives() -> None:
    """The inner axle's pose covariance at t_{k-1} is that of the composed pose
    x_rear T(z_rear) (docs/naxle.md 7), not its own EKF's: a Monte Carlo of the
    composition of 3 x 3 homogeneous matrices, the rear neighbour's pose drawn from
    its covariance and z_RPS from R_zeta = strain covariance + R_model (strain
    noise 0 here, so R_model = diag(rps_model_sigma^2)), gives it within 2 % of
    each element's scale. Without a rear estimate, the same for the front one's
    pose composed with the inverse of the front segment's z_RPS, x_front T(z_front)^-1.
    The heading variance is the neighbour's plus R_model's, so it exceeds both."""
    sens = dataclasses.replace(DEFAULT.sensing, strain_noise=0.0)
    params = dataclasses.replace(DEFAULT, sensing=sens)
    R_model = np.diag(np.square(sens.rps_model_sigma))
    names = ("11", "12", "13", "22", "23", "33")
    rng = np.random.default_rng(74)
    for case in range(6):
        core, inputs, zf, zr, front, rear = _inner_case(rng, params)
        side = "rear" if case % 2 == 0 else "front"
        if side == "front":
            inputs.update({f"rear_P{n}": 0.0 for n in names})
        # the neighbour 50 times less certain than _inner_case's, so that its part
        # and R_model's are of one size
        Pn = 50.0 * np.array([[inputs[f"{side}_P{min(a, b)}{max(a, b)}"] for b in "123"]
                              for a in "123"])
        inputs.update({f"{side}_P{n}": Pn[int(n[0]) - 1, int(n[1]) - 1] for n in names})
        P = _pose_before_the_ekf_step(core, inputs)[1]
        P = np.array([[P[0], P[1], P[2]], [P[1], P[3], P[4]], [P[2], P[4], P[5]]])
        x, z = (rear, zr) if side == "rear" else (front, zf)
        mc = _monte_carlo_composition(rng, x, Pn, z, R_model, invert=side == "front")
        scale = np.sqrt(np.outer(np.diag(mc), np.diag(mc)))
        assert np.abs(P - mc) / scale == pytest.approx(np.zeros((3, 3)), abs=0.02), (side, P, mc)
        assert P[2, 2] == pytest.approx(Pn[2, 2] + R_model[2, 2], rel=1e-12)


def test_inner_axle_without_a_rear_estimate_anchors_on_the_front_one_and_without_both_is_od() -> None:
    """A rear neighbour with no information (its covariance all zero, the start
    values): the front neighbour's pose composed with the inverse of the front
    segment's z_RPS, x_front T(z_front)^-1. Neither neighbour: the EKF alone,
    bit for bit the OD core (cooperative = false) on the same inputs."""
    sens = dataclasses.replace(DEFAULT.sensing, strain_noise=0.0)
    params = dataclasses.replace(DEFAULT, sensing=sens)
    rng = np.random.default_rng(73)
    for _ in range(20):
        core, inputs, zf, zr, front, rear = _inner_case(rng, params)
        inputs.update({f"rear_P{n}": 0.0 for n in ("11", "12", "13", "22", "23", "33")})
        pose, _, out = _pose_before_the_ekf_step(core, inputs)
        assert pose == pytest.approx(_pose(_se2(front) @ np.linalg.inv(_se2(zf)), pose[2]), abs=1e-12)
        assert (out["front_ci_omega"], out["rear_ci_omega"]) == (0.0, 1.0)
        seed = int(rng.integers(1 << 30))
        alone, od = (_inner_case(np.random.default_rng(seed), params, coop)[:2] for coop in (True, False))
        none = {**alone[1], **{f"{side}_P{n}": 0.0 for side in ("front", "rear")
                               for n in ("11", "12", "13", "22", "23", "33")}}
        a = alone[0].step(0.01, none)
        b = od[0].step(0.01, none)
        assert a == b


def test_roles_name_their_segment_inputs_and_outputs() -> None:
    front = NaxleSensorFusion(role="front")
    assert front.input_names[2] == "rear_strain1" and "front_x" not in front.input_names
    assert front.output_names[-4:] == ("rear_rps_x", "rear_rps_y", "rear_rps_phi", "rear_ci_omega")
    inner = NaxleSensorFusion(role="inner")
    assert inner.input_names[:3] == ("theta_left", "theta_right", "front_strain1")
    assert inner.input_names[-1] == "rear_P33"
    assert (inner.x0, inner.y0, inner.phi0) == (DEFAULT.task.x0, DEFAULT.task.y0, DEFAULT.task.phi0)
    with pytest.raises(ValueError, match="parameter role must be one of front, inner, rear"):
        NaxleSensorFusion(role="centre")
    with pytest.raises(ValueError, match="unknown input 'n_x'"):
        inner.step(0.01, {"n_x": 0.0})
    state = inner.get_state()
    inner.step(0.01, {"front_strain1": 1e-4, "front_P11": 1e-6, "front_P22": 1e-6, "front_P33": 1e-6})
    inner.set_state(state)
    assert inner.get_state() == state


def _chain_relative_errors(n: int, cooperative: bool, T: float = 10.0, dt: float = 0.01,
                           radius: float = 1.5, v: float = 0.15) -> list[float]:
    """A chain of N NaxleSensorFusion cores on a circle (every axle on it, one
    segment's arc L apart: the shape of docs/naxle.md 1), exchanging their EKF
    estimates Jacobi style, with seeded odometry biases and the noise-free strains
    of the circle. Returns, per neighbour pair, the error of axle j's estimated
    position in axle j + 1's estimated frame against the truth at T."""
    from cfmmr.components.roles import role_of_axle
    p = DEFAULT
    L, t = p.geometry.frame_length, p.frame.thickness
    r, d = p.geometry.wheel_radius, p.geometry.half_axle_length
    w = v / radius

    def truth(j: int, time: float) -> tuple[float, float, float]:
        ang = (v * time + ((n + 1) / 2 - j) * L) / radius
        return radius * math.sin(ang), -radius * math.cos(ang), ang

    cores = [NaxleSensorFusion(role=role_of_axle(j, n), cooperative=cooperative,
                               bias_seed=100 + j, **dict(zip(("x0", "y0", "phi0"), truth(j, 0.0))))
             for j in range(1, n + 1)]
    strain = 0.5 * t / radius                         # b = (t / 2) kappa on every gauge
    names = ("x", "y", "phi", "P11", "P12", "P13", "P22", "P23", "P33")
    steps = int(round(T / dt))
    for k in range(steps):
        outs = [c.outputs() for c in cores]
        for j, c in enumerate(cores):
            rate = k * dt / r
            inp = {"theta_left": (v - d * w) * rate, "theta_right": (v + d * w) * rate}
            for side, nb in (("front", j - 1), ("rear", j + 1)):
                if side in c.sides:
                    inp.update({f"{side}_{q}": outs[nb][f"ekf_{q}"] for q in names})
                    inp.update({f"{side}_strain{g + 1}": strain for g in range(5)})
            c.step(dt, inp)
    errors = []
    for j in range(n - 1):
        a, b = cores[j].outputs(), cores[j + 1].outputs()
        est = _pose(np.linalg.inv(_se2((b["x_s"], b["y_s"], b["phi_s"])))
                    @ _se2((a["x_s"], a["y_s"], a["phi_s"])))
        true = _pose(np.linalg.inv(_se2(truth(j + 2, steps * dt))) @ _se2(truth(j + 1, steps * dt)))
        errors.append(math.hypot(est[0] - true[0], est[1] - true[1]))
    return errors


@pytest.mark.parametrize("n", [3, 5])
def test_a_chain_holds_every_neighbour_pair_at_the_rps_while_odometry_drifts(n: int) -> None:
    """Closed loop: with the RPS exact (noise-free strains of the true arc) the
    cooperative chain holds each pair's relative position to well under 1 mm
    (measured at most 0.07 mm at 10 s for N = 3 and 5), while odometry alone
    drifts (1.7 to 40 mm). The whole chain's common heading is not observed by relative
    sensing (as for two axles), so the error is taken in the neighbour's frame."""
    coop = _chain_relative_errors(n, True)
    od = _chain_relative_errors(n, False)
    assert max(coop) < 1e-3, coop
    assert max(od) > 1e-2, od
