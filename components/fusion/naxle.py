"""Tier S of one axle of an N-axle chain: an RPS per adjacent segment,
covariance intersection with the neighbour of an end axle, an inner axle anchored
on its rear neighbour (docs/naxle.md 7).

NaxleSensorFusion is SensorFusion (sensor_fusion.py: EKF 6.1, RPS 6.2, CI 6.3)
for an axle with a role (components/roles.py). Every segment carries the same
gauges (stations, fit degree, noise), so one RelativePositionSensor serves both
segments of an inner axle. Per step, in SensorFusion's order:

1. z_RPS of each adjacent segment from its strains (the pose of the segment's
   front axle in its rear axle's frame, as the two-axle rps_*);
2. cooperative, at t_{k-1}:
   - an end axle (front or rear role): tier 2 with its one neighbour, exactly
     SensorFusion's fusion (zeta = z_RPS for the front axle, (-)z_RPS for the
     rear one); in the default relative form the EKF covariance is kept, so the
     correction is its Kalman share of the relative error; CI is skipped while
     the neighbour's covariance is not positive definite;
   - an inner axle: its pose is anchored on a neighbour, x_j = x_{j+1} (+)
     z_RPS(rear segment), the rear neighbour's EKF pose composed with this
     axle's pose in its frame (the front neighbour's, x_{j-1} (+) (-)z_RPS(front
     segment), while the rear one has no information; neither: odometry alone).
     Its pose covariance becomes that of the composed pose, J_1 P_n J_1^T +
     J_2 R_zeta J_2^T (first order, ci.compose; R_zeta as in the two-axle fusion),
     so that what goes to the neighbours includes the anchor's uncertainty and
     grows along the chain; the odometry predicts to t_k, and ci_omega of the
     anchoring side is 0 (the RPS only); ci_form does not apply.
     Why: an inner module is dragged sideways by its two segments whenever the
     chain's bend changes (the arc puts it off its neighbours' chord, docs/naxle.md
     2-3), which the unicycle odometry cannot see, so its EKF covariance says
     nothing about its error and CI (which weighs by covariances, never by the
     disagreement) kept trusting it; on sand that sank the whole chain
     (docs/results.md, "N = 3 on sand"). The anchoring is the limit of the
     two-axle fusion with each neighbour, front then rear, as the own pose
     covariance grows without bound: each fusion then ends on x_n (+) zeta, the
     rear one last. The rear rather than a mean of both: the rear module carries
     the battery packs, so its wheels slip least (docs/results.md gives the
     numbers of both). Reporting the EKF's own covariance instead made the end
     axles' fusions over-trust a pose three relative poses deep (N = 4: E_s
     27 cm, docs/results.md "N axles").
3. the EKF update and predict.

For the front role (rear neighbour only) this is SensorFusion(axle=1) with its
neighbour and strains renamed, for the rear role SensorFusion(axle=2)
(tests/components/test_fusion_naxle.py).

Inputs: theta_left, theta_right, the front segment's front_strain1..g and the
rear segment's rear_strain1..g, then the front neighbour's EKF estimate
front_x, front_y, front_phi, front_P11 .. front_P33 and the rear neighbour's
rear_x .. rear_P33 (each only where the role has that neighbour). Outputs:
SensorFusion's x_s .. ekf_P33, then per neighbour side <side>_rps_x,
<side>_rps_y, <side>_rps_phi and <side>_ci_omega.
"""
from __future__ import annotations

from typing import Any, Mapping

from ..checks import check_dt, check_results, checked_inputs
from ..angles import wrap_angle
from ..parameters import DEFAULT, Parameters
from ..roles import check_role, neighbour_sides, two_axle_index
from .ci import Pose, Sym3, compose, sym3_is_pd
from .sensor_fusion import NEIGHBOUR_INPUTS, SensorFusion

__all__ = ["NaxleSensorFusion", "EKF_OUTPUTS", "SEGMENT_OUTPUTS"]

#: the outputs about this axle's own estimate (SensorFusion's first 14)
EKF_OUTPUTS: tuple[str, ...] = ("x_s", "y_s", "phi_s", "v_s", "omega_s", "ekf_x", "ekf_y",
                                "ekf_phi", "ekf_P11", "ekf_P12", "ekf_P13", "ekf_P22",
                                "ekf_P23", "ekf_P33")
#: per neighbour side: that segment's z_RPS and the CI weight with that neighbour
SEGMENT_OUTPUTS: tuple[str, ...] = ("rps_x", "rps_y", "rps_phi", "ci_omega")
_NEIGHBOUR = tuple(name[len("n_"):] for name in NEIGHBOUR_INPUTS)     # x, y, phi, P11 ..


class NaxleSensorFusion(SensorFusion):
    """Tier S for one axle of an N-axle chain (module docstring).

    ``role``: "front", "inner" or "rear". Every other keyword is SensorFusion's
    except ``axle``, which the role replaces. x0, y0, phi0 default as for the
    two-axle axle 1 (front role) and axle 2 (rear role), and to R's start posture
    for the inner role (the middle axle of an odd chain); a host that builds a
    chain passes every axle's start pose.
    """

    def __init__(self, *, role: str = "front", x0: float | None = None,
                 y0: float | None = None, phi0: float | None = None,
                 parameters: Parameters | None = None, **kwargs: Any) -> None:
        if "axle" in kwargs:
            raise ValueError("NaxleSensorFusion takes role, not axle")
        self.role = check_role(role)
        self.sides = neighbour_sides(self.role)
        if self.role == "inner":
            t = (parameters if parameters is not None else DEFAULT).task
            x0 = t.x0 if x0 is None else x0
            y0 = t.y0 if y0 is None else y0
            phi0 = t.phi0 if phi0 is None else phi0
        super().__init__(axle=two_axle_index(self.role), x0=x0, y0=y0, phi0=phi0,
                         parameters=parameters, **kwargs)

    def reset(self, x0: float | None = None, y0: float | None = None,
              phi0: float | None = None) -> None:
        g = len(self.gauge_positions)
        self.segment_strain_names = {side: tuple(f"{side}_strain{j + 1}" for j in range(g))
                                     for side in self.sides}
        self.neighbour_names = {side: tuple(f"{side}_{q}" for q in _NEIGHBOUR)
                                for side in self.sides}
        self.input_names = (("theta_left", "theta_right")
                            + sum((self.segment_strain_names[s] for s in self.sides), ())
                            + sum((self.neighbour_names[s] for s in self.sides), ()))
        self.output_names = EKF_OUTPUTS + tuple(f"{side}_{q}" for side in self.sides
                                                for q in SEGMENT_OUTPUTS)
        super().reset(x0, y0, phi0)
        zero = self.rps.measure([0.0] * g)[:3]
        self._out = self._segment_outputs({side: zero for side in self.sides},
                                          dict.fromkeys(self.sides, 1.0))

    def _segment_outputs(self, rps: Mapping[str, tuple[float, float, float]],
                         omega: Mapping[str, float]) -> dict[str, float]:
        base = self._make_outputs(rps[self.sides[0]], 1.0)
        out = {name: base[name] for name in EKF_OUTPUTS}
        for side in self.sides:
            z = rps[side]
            out[f"{side}_rps_x"], out[f"{side}_rps_y"] = z[0], z[1]
            out[f"{side}_rps_phi"] = wrap_angle(z[2])
            out[f"{side}_ci_omega"] = omega[side]
        return out

    def get_state(self) -> dict[str, Any]:
        state = super().get_state()
        state["type"] = "NaxleSensorFusion"
        return state

    def set_state(self, state: Mapping[str, Any]) -> None:
        if not isinstance(state, Mapping) or state.get("type") != "NaxleSensorFusion":
            raise ValueError("state is not a NaxleSensorFusion.get_state() snapshot")
        super().set_state({**state, "type": "SensorFusion"})

    def _anchor_side(self, cur: Mapping[str, float]) -> str | None:
        """The neighbour an inner axle's pose is anchored on (module docstring): the
        rear one, else the front one, whichever has a positive definite covariance."""
        for side in ("rear", "front"):
            if sym3_is_pd(tuple(cur[n] for n in self.neighbour_names[side][3:])):
                return side
        return None

    def _anchored_pose(self, side: str, cur: Mapping[str, float]) -> tuple[Pose, Sym3]:
        """x_n (+) zeta at t_{k-1} and its covariance: the neighbour's EKF pose composed
        with this axle's pose in the neighbour's frame (the rear segment's z_RPS or the
        inverse of the front segment's), P = J_1 P_n J_1^T + J_2 R_zeta J_2^T
        (first order; docs/naxle.md 7)."""
        assert self._rps_prev is not None
        z, scov = self._rps_prev[side]
        zeta, Rz = self._segment_measurement(z, scov, side == "rear")
        names = self.neighbour_names[side]
        return compose((cur[names[0]], cur[names[1]], cur[names[2]]),
                       tuple(cur[n] for n in names[3:]), zeta, Rz)  # type: ignore[arg-type]

    def step(self, dt: float, inputs: Mapping[str, float] | None = None) -> dict[str, float]:
        """Advance one sample (module docstring). Raises ValueError naming the input
        for a non-finite or unknown input (state unchanged), or for a bad dt."""
        dt = check_dt(dt)
        cur = checked_inputs("NaxleSensorFusion", self._inputs, inputs) if inputs \
            else self._inputs
        saved = (self._inputs, self._rps_prev, self.ekf.get_state())
        self._inputs = cur
        try:
            meas = {side: self.rps.measure([cur[n] for n in self.segment_strain_names[side]])
                    for side in self.sides}
            omega = dict.fromkeys(self.sides, 1.0)
            if self.cooperative and self._rps_prev is not None and self.role == "inner":
                side = self._anchor_side(cur)
                if side is not None:
                    self.ekf.set_pose(*self._anchored_pose(side, cur))
                    omega[side] = 0.0
            elif self.cooperative and self._rps_prev is not None:
                for side in self.sides:
                    names = self.neighbour_names[side]
                    Pn = tuple(cur[n] for n in names[3:])
                    if sym3_is_pd(Pn):
                        z, scov = self._rps_prev[side]
                        omega[side] = self._fuse_segment(
                            z, scov, side == "rear", (cur[names[0]], cur[names[1]], cur[names[2]]),
                            Pn)
            self._rps_prev = {side: (m[:3], m[3]) for side, m in meas.items()}
            self.ekf.step(dt, cur["theta_left"], cur["theta_right"])
            out = self._segment_outputs({side: m[:3] for side, m in meas.items()}, omega)
            check_results(out)
            self.ekf.check_finite()
        except ValueError:
            self._inputs, self._rps_prev = saved[0], saved[1]
            self.ekf.set_state(saved[2])
            raise
        self._k += 1
        self._out = out
        return dict(out)
