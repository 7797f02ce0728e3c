"""SensorFusion: tier S of one axle (docs/algorithms.md 6, docs/interfaces.md SensorFusion).

EKF (6.1, ekf.py) + relative position sensor (6.2, rps.py, reference-paper eq. 21)
+ distributed covariance intersection (6.3, ci.py), core shape of docs/core-api.md.

Order inside one step (inputs sampled at t_k) and why
-----------------------------------------------------
Under the Jacobi exchange the neighbour's n_* read at t_k are its ekf_* outputs of
its previous step, i.e. its estimate at t_{k-1}. Our own EKF state before the step
is also the estimate at t_{k-1}, and the strains of t_{k-1} are kept from the
previous step. So the step first fuses at t_{k-1}, where all three agree in time,
and then runs the EKF over [t_{k-1}, t_k]:

1. z_RPS from this step's strains (rps_* outputs, kept for the next step).
2. cooperative only: tier 2 at t_{k-1} with zeta = z_RPS(t_{k-1}) for axle 1,
   (-)z_RPS for axle 2 (pose of this axle in the neighbour's frame, 6.3), in the
   form chosen by ``ci_form`` (DEFAULT.sensing.ci_form):
   - "relative" (default): CI (6.3 weights, golden section on det) of the
     odometry-relative pose z_odo = (-)x_j (+) a (covariance from both EKFs) with
     zeta; b = x_j (+) z_CI; the EKF pose moves by its Kalman share
     Pa (Pa + Pb)^-1 (b (-) a) of the correction; the EKF covariance is kept (a
     relative measurement cannot shrink the pair's common, unobservable drift).
     ci_omega is the weight of z_odo (1 = odometry only).
   - "absolute": 6.3 literally: CI of a = own EKF pose with b = x_j (+) zeta, EKF
     pose and pose covariance overwritten by x_CI, P_CI, pose-velocity cross
     covariance zeroed. ci_omega is the weight of a.
   Why the default deviates from 6.3: for two alike axles P_b = J1 P_j J1^T +
   J2 R J2^T >= P_a (P_j ~ P_a), so P_CI(w)^-1 = w P_a^-1 + (1 - w) P_b^-1 <= P_a^-1
   and det is minimal at w* = 1: the absolute form never uses the RPS and the
   relative error drifts as in OD (tests/components/test_fusion_core.py shows
   both). In relative coordinates the odometry's relative pose becomes worse
   than z_RPS as the EKFs drift, so w* -> 0 and the relative error is held at the
   RPS error (docs/algorithms.md 6.3's stated goal; the CI topology is an open question there).
3. EKF update with the encoder increment of [t_{k-1}, t_k] and predict to t_k.
Outputs x_s .. omega_s and ekf_* are the EKF after step 3: with the feedback of 6.3
the EKF carries the fused pose, so x_s, y_s, phi_s equal ekf_x, ekf_y, ekf_phi; the
neighbour still never sees a result fused in the same step (Jacobi style).
Fusing the t_{k-1} neighbour pose with the t_k own pose instead would add a
v dt (2 mm at 0.2 m/s) timing bias, comparable to the RPS error.

CI is skipped (ci_omega = 1: own estimate only) when the neighbour's covariance is
not positive definite (e.g. the all-zero start values before the first exchange:
"no neighbour information"), on the first step after reset (no strains of t_{k-1}),
and always in the OD variant (cooperative = false), where rps_* are still computed
as a diagnostic.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..parameters import DEFAULT, Parameters, check_axle, check_gauge_positions, \
    parse_gauge_positions
from ..angles import wrap_angle
from ..checks import boolean, check_dt, check_results, checked_inputs, finite as _finite, \
    integer as _int, positive as _positive
from .ci import compose, covariance_intersection, invert_pose, kalman_share, \
    relative_pose, sym3_is_pd, Pose, Sym3
from .ekf import OdometryEKF
from .rps import RelativePositionSensor

NEIGHBOUR_INPUTS = ("n_x", "n_y", "n_phi", "n_P11", "n_P12", "n_P13", "n_P22", "n_P23", "n_P33")
OUTPUT_NAMES = ("x_s", "y_s", "phi_s", "v_s", "omega_s", "ekf_x", "ekf_y", "ekf_phi",
                "ekf_P11", "ekf_P12", "ekf_P13", "ekf_P22", "ekf_P23", "ekf_P33",
                "rps_x", "rps_y", "rps_phi", "ci_omega")


def _default_axle_pose(p: Parameters, axle: int) -> tuple[float, float, float]:
    """Axle pose of the straight frame at the task's start posture of R (4.4, psi = 0)."""
    t, L = p.task, p.geometry.frame_length
    sgn = 1.0 if axle == 1 else -1.0
    return (t.x0 + sgn * 0.5 * L * math.cos(t.phi0), t.y0 + sgn * 0.5 * L * math.sin(t.phi0),
            t.phi0)


class SensorFusion:
    """Tier S of one axle: EKF + RPS + CI (cooperative) or EKF only (OD).

    Constructor keywords are the FMU parameter names of docs/interfaces.md, plus
    `bias_seed` (non-zero: per-trial odometry biases of 2.4 drawn from
    numpy.random.default_rng(bias_seed) in the order left radius factor, right
    radius factor ~ U(1 -+ wheel_radius_bias), half-axle factor ~ U(1 -+ half_axle_bias))
    `strain_fit_degree` (n_p of 6.2) and `ci_form` ("relative" | "absolute", module
    docstring). The effective odometry values are the
    attributes odometry_wheel_radius_left/right and odometry_half_axle_length.
    Missing keywords default from components.parameters.DEFAULT; x0, y0, phi0
    default to this axle's pose with the frame straight at the task's start of R.
    """

    def __init__(self, *, axle: int = 1, cooperative: bool = True,
                 wheel_radius: float | None = None, half_axle_length: float | None = None,
                 encoder_cpr: int | None = None, frame_length: float | None = None,
                 frame_thickness: float | None = None,
                 gauge_positions: str | Sequence[float] | None = None,
                 x0: float | None = None, y0: float | None = None, phi0: float | None = None,
                 bias_seed: int = 0, strain_fit_degree: int | None = None,
                 ci_form: str | None = None, parameters: Parameters | None = None) -> None:
        p = parameters if parameters is not None else DEFAULT
        sens = p.sensing
        self.axle = check_axle(axle)
        self.cooperative = boolean("cooperative", cooperative)
        self.wheel_radius = _positive("wheel_radius", p.geometry.wheel_radius
                                      if wheel_radius is None else wheel_radius)
        self.half_axle_length = _positive("half_axle_length", p.geometry.half_axle_length
                                          if half_axle_length is None else half_axle_length)
        self.encoder_cpr = _int("encoder_cpr", sens.encoder_cpr if encoder_cpr is None
                                else encoder_cpr, 1)
        self.frame_length = _positive("frame_length", p.geometry.frame_length
                                      if frame_length is None else frame_length)
        self.frame_thickness = _positive("frame_thickness", p.frame.thickness
                                         if frame_thickness is None else frame_thickness)
        gp = sens.gauge_positions if gauge_positions is None else gauge_positions
        try:
            self.gauge_positions = (parse_gauge_positions(gp) if isinstance(gp, str)
                                    else check_gauge_positions(tuple(gp)))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"parameter gauge_positions: {exc}") from None
        self.bias_seed = _int("bias_seed", bias_seed, 0)
        degree = sens.strain_fit_degree if strain_fit_degree is None else strain_fit_degree
        d0 = _default_axle_pose(p, self.axle)
        self.x0 = _finite("x0", d0[0] if x0 is None else x0)
        self.y0 = _finite("y0", d0[1] if y0 is None else y0)
        self.phi0 = _finite("phi0", d0[2] if phi0 is None else phi0)

        fl = fr = fd = 1.0
        if self.bias_seed != 0:
            rng = np.random.default_rng(self.bias_seed)
            w, h = sens.wheel_radius_bias, sens.half_axle_bias
            fl = float(rng.uniform(1.0 - w, 1.0 + w))
            fr = float(rng.uniform(1.0 - w, 1.0 + w))
            fd = float(rng.uniform(1.0 - h, 1.0 + h))
        self.odometry_wheel_radius_left = self.wheel_radius * fl
        self.odometry_wheel_radius_right = self.wheel_radius * fr
        self.odometry_half_axle_length = self.half_axle_length * fd

        self.rps = RelativePositionSensor(self.frame_length, self.frame_thickness,
                                          self.gauge_positions, degree, sens.strain_noise)
        self.rps_model_variance = tuple(s * s for s in sens.rps_model_sigma)
        self.ci_tolerance = _positive("ci_tolerance", sens.ci_tolerance)
        self.ci_form = sens.ci_form if ci_form is None else ci_form
        if self.ci_form not in ("relative", "absolute"):
            raise ValueError(f"parameter ci_form must be 'relative' or 'absolute', "
                             f"got {self.ci_form!r}")
        self._ekf_kwargs = dict(sigma_a=sens.sigma_a, sigma_alpha=sens.sigma_alpha,
                                k_s=sens.k_s, k_phi=sens.k_phi, k_sphi=sens.k_sphi,
                                sigma_enc=sens.sigma_enc,
                                initial_variance=sens.ekf_initial_variance,
                                q_floor=sens.ekf_q_floor)
        self.strain_names = tuple(f"strain{j + 1}" for j in range(len(self.gauge_positions)))
        self.input_names = ("theta_left", "theta_right") + self.strain_names + NEIGHBOUR_INPUTS
        self.output_names = OUTPUT_NAMES
        self.ekf = OdometryEKF(self.odometry_wheel_radius_left, self.odometry_wheel_radius_right,
                               self.odometry_half_axle_length, self.encoder_cpr,
                               **self._ekf_kwargs)
        self.reset(self.x0, self.y0, self.phi0)

    @classmethod
    def from_parameters(cls, p: Parameters, **overrides: Any) -> "SensorFusion":
        """Core from a Parameters set; overrides are constructor keywords."""
        return cls(parameters=p, **overrides)

    def reset(self, x0: float | None = None, y0: float | None = None,
              phi0: float | None = None) -> None:
        """Back to the state right after construction (optionally another start pose).

        The per-trial odometry biases are kept (they belong to the instance's seed).
        """
        x0 = self.x0 if x0 is None else _finite("x0", x0)
        y0 = self.y0 if y0 is None else _finite("y0", y0)
        phi0 = self.phi0 if phi0 is None else _finite("phi0", phi0)
        self.x0, self.y0, self.phi0 = x0, y0, phi0
        self.ekf.reset(x0, y0, phi0)
        self._inputs = {name: 0.0 for name in self.input_names}
        self._rps_prev: tuple[tuple[float, float, float], tuple[float, ...]] | None = None
        self._k = 0
        rx, ry, rp, _ = self.rps.measure([0.0] * len(self.strain_names))
        self._out = self._make_outputs((rx, ry, rp), 1.0)

    def _make_outputs(self, rps: tuple[float, float, float], omega: float) -> dict[str, float]:
        x, y, phi, v, w = self.ekf.state
        P = self.ekf.pose_covariance
        phi = wrap_angle(phi)
        return {"x_s": x, "y_s": y, "phi_s": phi, "v_s": v, "omega_s": w,
                "ekf_x": x, "ekf_y": y, "ekf_phi": phi,
                "ekf_P11": P[0], "ekf_P12": P[1], "ekf_P13": P[2],
                "ekf_P22": P[3], "ekf_P23": P[4], "ekf_P33": P[5],
                "rps_x": rps[0], "rps_y": rps[1], "rps_phi": wrap_angle(rps[2]),
                "ci_omega": omega}

    def outputs(self) -> dict[str, float]:
        return dict(self._out)

    @property
    def time_steps(self) -> int:
        return self._k

    def get_state(self) -> dict[str, Any]:
        """Picklable snapshot; set_state(get_state()) continues bit-identically."""
        return {"type": "SensorFusion", "ekf": self.ekf.get_state(), "inputs": dict(self._inputs),
                "rps_prev": self._rps_prev, "k": self._k, "out": dict(self._out),
                "pose0": (self.x0, self.y0, self.phi0)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        try:
            if state["type"] != "SensorFusion" or set(state["inputs"]) != set(self.input_names):
                raise KeyError("type")
            ekf_state, inputs = state["ekf"], dict(state["inputs"])
            rps_prev, k, out = state["rps_prev"], int(state["k"]), dict(state["out"])
            pose0 = tuple(state["pose0"])
            self.ekf.set_state(ekf_state)
        except (KeyError, TypeError, ValueError):
            raise ValueError("state is not a SensorFusion.get_state() snapshot of this "
                             "configuration") from None
        self._inputs, self._rps_prev, self._k, self._out = inputs, rps_prev, k, out
        self.x0, self.y0, self.phi0 = pose0

    def step(self, dt: float, inputs: Mapping[str, float] | None = None) -> dict[str, float]:
        """Advance one sample (module docstring for the order). Raises ValueError
        naming the input for a non-finite or unknown input (state unchanged), or
        for a non-positive/non-finite dt."""
        dt = check_dt(dt)
        cur = self._inputs
        if inputs:
            for name, value in inputs.items():
                # Fast path: a finite float of a known name (x - x is nan for nan/inf);
                # all valid: taken over below without copying the whole mapping.
                if value.__class__ is not float or value - value != 0.0 or name not in cur:
                    cur = checked_inputs("SensorFusion", self._inputs, inputs)
                    break
            else:
                cur = self._inputs.copy()
                cur.update(inputs)
        # Everything the step changes, so that a refused step (NonFiniteError, or a CI
        # matrix that is not positive definite) leaves the state as it was.
        saved = (self._inputs, self._rps_prev, self.ekf.get_state())
        self._inputs = cur
        try:
            rx, ry, rp, rcov = self.rps.measure([cur[n] for n in self.strain_names])
            omega = 1.0
            if self.cooperative and self._rps_prev is not None:
                Pn = (cur["n_P11"], cur["n_P12"], cur["n_P13"], cur["n_P22"], cur["n_P23"],
                      cur["n_P33"])
                if sym3_is_pd(Pn):
                    omega = self._fuse(cur, Pn)
            self._rps_prev = ((rx, ry, rp), rcov)
            self.ekf.step(dt, cur["theta_left"], cur["theta_right"])
            out = self._make_outputs((rx, ry, rp), omega)
            check_results(out)
            self.ekf.check_finite()
        except ValueError:
            self._inputs, self._rps_prev = saved[0], saved[1]
            self.ekf.set_state(saved[2])
            raise
        self._k += 1
        self._out = out
        return dict(out)

    def _fuse(self, cur: Mapping[str, float], Pn: tuple[float, ...]) -> float:
        """Tier 2 at the previous sample time (module docstring); returns omega*."""
        assert self._rps_prev is not None
        z, scov = self._rps_prev
        return self._fuse_segment(z, scov, self.axle == 1, (cur["n_x"], cur["n_y"], cur["n_phi"]),
                                  Pn)

    def _segment_measurement(self, z: Sequence[float], scov: Sequence[float],
                             own_is_front: bool) -> tuple[Pose, Sym3]:
        """zeta, the pose of this axle's neighbour at the other end of the segment in
        this axle's frame, and its covariance R_zeta = strain covariance + R_model
        (6.3): z_RPS when this axle is the segment's front end, (-)z_RPS otherwise."""
        mv = self.rps_model_variance
        R = (scov[0] + mv[0], scov[1], scov[2], scov[3] + mv[1], scov[4], scov[5] + mv[2])
        if own_is_front:
            return (z[0], z[1], z[2]), R
        return invert_pose(z, R)  # type: ignore[arg-type]

    def _fuse_segment(self, z: Sequence[float], scov: Sequence[float], own_is_front: bool,
                      xj: tuple[float, float, float], Pn: tuple[float, ...]) -> float:
        """Tier 2 with the neighbour at the other end of one segment: z, scov its
        z_RPS of t_{k-1} (pose of the segment's front axle in its rear axle's frame)
        and strain covariance, this axle the segment's front end when
        ``own_is_front``, xj, Pn the neighbour's estimate. Moves the EKF pose (and,
        in the absolute form, its covariance); returns omega*."""
        zeta, Rz = self._segment_measurement(z, scov, own_is_front)
        st = self.ekf.state
        a = (st[0], st[1], st[2])
        Pa = self.ekf.pose_covariance
        if not sym3_is_pd(Pa):
            return 1.0
        if self.ci_form == "absolute":
            b, Pb = compose(xj, Pn, zeta, Rz)  # type: ignore[arg-type]
            x_ci, P_ci, omega = covariance_intersection(a, Pa, b, Pb, self.ci_tolerance)
            self.ekf.set_pose(x_ci, P_ci)
            return omega
        z_odo, P_odo = relative_pose(xj, Pn, a, Pa)  # type: ignore[arg-type]
        z_ci, P_zci, omega = covariance_intersection(z_odo, P_odo, zeta, Rz,  # type: ignore[arg-type]
                                                     self.ci_tolerance)
        b, Pb = compose(xj, Pn, z_ci, P_zci)  # type: ignore[arg-type]
        self.ekf.set_pose(kalman_share(a, Pa, b, Pb))
        return omega
