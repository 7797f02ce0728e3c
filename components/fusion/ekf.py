"""Tier 1 of the sensing: the per-axle odometry EKF (algorithms.md 6.1).

State X = [x, y, phi, v, omega]. Built on filterpy's ExtendedKalmanFilter:
predict_x is overridden with the unicycle step f(X) of 6.1 (midpoint heading),
F is the Jacobian of 6.1 refreshed in place each step, Q the process noise of
6.1 and the encoder-rate update uses filterpy's update() with the linear h, H of
6.1. filterpy's predict + update cost ~20 us per step (measured, bench/bench_fusion.py),
inside the ~80 us tier-S budget, so filterpy keeps the whole covariance algebra
(including its Joseph-form update).

Generalisation of 6.1: the odometry may hold a different radius per wheel (the
per-wheel bias of 2.4), so h(X) = [(v - d w)/r_L, (v + d w)/r_R] and
H = [[0,0,0,1/r_L,-d/r_L],[0,0,0,1/r_R,d/r_R]]; with r_L = r_R = r_w this is 6.1.

Encoders are absolute quantised angles (not wrapped); z = (theta - theta_prev)/dt.
The first step after reset differences against the contract's start value 0.0
(the plant's encoders start at 0 when the robot starts at rest).

Timing: a step that reads encoder samples taken at t_k returns the estimate of the
pose at t_k (update with the increment of [t_{k-1}, t_k], then predict; see step()).
The reported covariance is the predicted one at t_k.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class _UnicycleEKF(ExtendedKalmanFilter):
    """filterpy EKF whose state prediction is the unicycle step of 6.1."""

    dt: float = 0.0

    def predict_x(self, u: object = 0) -> None:
        x = self.x
        phi = float(x[2, 0])
        v = float(x[3, 0])
        w = float(x[4, 0])
        a = phi + 0.5 * w * self.dt
        x[0, 0] += v * self.dt * math.cos(a)
        x[1, 0] += v * self.dt * math.sin(a)
        x[2, 0] = _wrap(phi + w * self.dt)


class OdometryEKF:
    """5-state EKF of one axle: predict with f, F, Q; update with encoder rates."""

    def __init__(self, wheel_radius_left: float, wheel_radius_right: float,
                 half_axle_length: float, encoder_cpr: int, *, sigma_a: float,
                 sigma_alpha: float, k_s: float, k_phi: float, k_sphi: float,
                 sigma_enc: float, initial_variance: Sequence[float],
                 q_floor: float) -> None:
        self.r_left = float(wheel_radius_left)
        self.r_right = float(wheel_radius_right)
        self.d = float(half_axle_length)
        self.encoder_cpr = int(encoder_cpr)
        self.sigma_a = float(sigma_a)
        self.sigma_alpha = float(sigma_alpha)
        self.k_s = float(k_s)
        self.k_phi = float(k_phi)
        self.k_sphi = float(k_sphi)
        self.sigma_enc = float(sigma_enc)
        self.initial_variance = tuple(float(v) for v in initial_variance)
        self.q_floor = float(q_floor)
        H = np.zeros((2, 5))
        H[0, 3], H[0, 4] = 1.0 / self.r_left, -self.d / self.r_left
        H[1, 3], H[1, 4] = 1.0 / self.r_right, self.d / self.r_right
        self._H = H
        self.filter = _UnicycleEKF(dim_x=5, dim_z=2)
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x0: float, y0: float, phi0: float) -> None:
        """At rest at the given pose with P0 of 6.1; previous encoder readings 0."""
        f = self.filter
        f.x = np.array([[x0], [y0], [_wrap(phi0)], [0.0], [0.0]])
        f.P = np.diag(self.initial_variance)
        f.F = np.eye(5)
        f.Q = np.zeros((5, 5))
        f.R = np.eye(2)
        self.theta_prev = (0.0, 0.0)

    def _HJ(self, x: np.ndarray) -> np.ndarray:
        return self._H

    def _Hx(self, x: np.ndarray) -> np.ndarray:
        return self._H @ x

    def step(self, dt: float, theta_left: float, theta_right: float) -> None:
        """Update with z = delta theta / dt, then predict over dt (6.1; order below).

        Before the step the state is the pose at t_{k-1} with the velocity of the
        interval [t_{k-1}, t_k]; the encoder increment over that interval measures
        exactly that velocity (z_k = h(X_{k-1})), so the update comes first and the
        predict then carries the pose to t_k with the corrected velocity. The other
        order (predict, then update) integrates the pose with the velocity of the
        previous interval and trails the truth by one increment, v dt (2 mm at
        0.2 m/s), because the velocity innovation barely reaches the pose through
        the small pose-velocity covariance.
        """
        f = self.filter
        # sigma_enc >= quantisation noise of a difference of two quantised angles.
        sig = max(self.sigma_enc, (2.0 * math.pi / self.encoder_cpr) / (math.sqrt(6.0) * dt))
        R = f.R
        R[0, 0] = R[1, 1] = sig * sig
        tl0, tr0 = self.theta_prev
        z = np.array([[(theta_left - tl0) / dt], [(theta_right - tr0) / dt]])
        f.update(z, self._HJ, self._Hx)
        self.theta_prev = (theta_left, theta_right)
        x = f.x
        phi, v, w = float(x[2, 0]), float(x[3, 0]), float(x[4, 0])
        a = phi + 0.5 * w * dt
        c, s = math.cos(a), math.sin(a)
        F = f.F                       # Jacobian at the posterior, filled in place
        F[0, 2] = -v * dt * s
        F[0, 3] = dt * c
        F[0, 4] = -v * dt * dt * s / 2.0
        F[1, 2] = v * dt * c
        F[1, 3] = dt * s
        F[1, 4] = v * dt * dt * c / 2.0
        F[2, 4] = dt
        Q = f.Q
        Q[0, 0] = Q[1, 1] = (self.k_s * abs(v) * dt) ** 2 + self.q_floor
        Q[2, 2] = ((self.k_phi * abs(w) * dt) ** 2 + (self.k_sphi * abs(v) * dt) ** 2
                   + self.q_floor)
        Q[3, 3] = (self.sigma_a * dt) ** 2
        Q[4, 4] = (self.sigma_alpha * dt) ** 2
        f.dt = dt
        f.predict()

    @property
    def state(self) -> tuple[float, float, float, float, float]:
        x = self.filter.x[:, 0].tolist()
        return x[0], x[1], x[2], x[3], x[4]

    @property
    def pose_covariance(self) -> tuple[float, float, float, float, float, float]:
        P = self.filter.P
        return (float(P[0, 0]), float(P[0, 1]), float(P[0, 2]), float(P[1, 1]),
                float(P[1, 2]), float(P[2, 2]))

    def set_pose(self, pose: Sequence[float], cov: Sequence[float] | None = None) -> None:
        """CI feedback (6.3): overwrite pose and pose covariance, zero the
        pose-velocity cross covariance. cov None: move the pose only."""
        f = self.filter
        f.x[0, 0], f.x[1, 0], f.x[2, 0] = pose[0], pose[1], _wrap(pose[2])
        if cov is None:
            return
        P = f.P
        P[0:3, 3:5] = 0.0
        P[3:5, 0:3] = 0.0
        a, b, c, d, e, g = cov
        P[0, 0], P[0, 1], P[0, 2] = a, b, c
        P[1, 0], P[1, 1], P[1, 2] = b, d, e
        P[2, 0], P[2, 1], P[2, 2] = c, e, g
