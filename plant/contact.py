"""Wheel-terrain contact of the plant: the soil or creep law of plant/soil.py applied
at every physics step as forces and torques on the wheels, normal force included
(docs/plant-pybullet.md pitfall 8: PyBullet's contact is Coulomb stick/slip). The
wheels do not collide with the ground plane in PyBullet at all (their collision
pair with it is filtered out); they still collide with the rocks, so a wheel on a
rock has PyBullet's rigid contact.

Per wheel and physics step, from one getLinkStates call:

* sinkage z = r - z_c (the wheel is a sphere of radius r, centre height z_c over the
  plane z = 0) and its rate; contact length l = sqrt(2 r z - z^2);
* normal load W: on a soil, Bekker's rigid-wheel pressure-sinkage inverted at the
  static-equivalent sinkage z / k_s (Lyasko's slip-sinkage k_s = (1 + i)/(1 - i/2),
  i = 2 |j_x| / l the longitudinal slip of the shear state, at most 1), W = (z /
  k_s)^(1/e) / g (z0 = (g W)^e is the formula of plant/soil.py), on carpet a pile
  spring k_n z; plus a damper -c_n dz/dt, never pulling (W >= 0);
* kinematics in the wheel's heading frame: centre velocity (v_x, v_y), absolute spin
  rate omega about the axle, slip velocity w = (r omega - v_x, -v_y);
* the shear-displacement state j = (j_x, j_y), the mean shear displacement of the
  soil under the patch: dj/dt = w - (2 V_t / l) j, V_t = max(|r omega|, |v_x|) (the
  soil's transport through the patch, rim or ground, whichever is faster: the
  braking convention of docs/plant.md). A steady slip S gives j = S l / 2, the mean of
  Janosi-Hanamoto's j(x) = S x; at rest j integrates the slip velocity, so a held
  force does not creep (no speed floor). Reset when the wheel lifts off;
* shear force F(|j|) along j from the load W: the closed form at the slip 2 |j| / l,
  at most c A + W tan phi (soil) or mu W (carpet), W at most the robot's weight (a
  hard landing gives a damper spike of tens of N for a step, which must not become
  a traction impulse); compaction/rolling resistance R of the rut against v_x (its
  direction regularised below |v_x| = v0 = 1 cm/s).

Why the normal force is ours and not PyBullet's: without the wheels' ground
contacts PyBullet's step costs 14-16 us instead of 53-83 (bench/RESULTS.md, "Plant:
wheel-terrain contact"), and the sinkage becomes geometric instead of a
number computed beside a rigid contact.

Time stepping. The law is stiff (j is a spring of stiffness (c A + W tan phi) / K,
about 10^4 N/m), beyond the explicit limit at h = 1 ms. So the force is taken at the
end of the step: with the law's secant c = F(|j|) / |j| and h beta = 2 h V_t / l,
the state now j_n = (j_{n-1} + h w_n) / (1 + h beta) (the measured slip velocity of
the last step), and F = c j_{n+1}, j_{n+1} = (j_n + h w_{n+1}) / (1 + h beta),
w_{n+1} = w_n + h (a - k F), where k = r^2 / J_w + 1 / m_eff (longitudinal) or
1 / m_eff (lateral) is the slip velocity's response to a contact force and a the
slip acceleration from everything else (motor torque, frame, inertia), measured over
the last step: h a = w_n - w_{n-1} + h k F_{n-1}. Hence
F = c (j_n + h (2 w_n - w_{n-1} + h k F_{n-1})) / (1 + h beta + h^2 k c): exact in a
steady slip and at rest, stable for any stiffness as long as k is at least half the
true response (k uses the lightest module's effective mass at a wheel, an
over-estimate). The normal spring and damper are explicit (evaluated at the start of
the step); at the static load, with m a quarter of the robot, h^2 k / m is about
0.01 and h c / m about 0.2, far inside the explicit limits (60 s of driving on every
terrain stays bounded: tests/plant/test_plant_errors_and_stability.py).
"""
from __future__ import annotations

import math
from array import array

from ._pybullet import pb
from .soil import BekkerSoil, CreepSurface, WheelSoil

try:        # the law in C (plant/_contact.c, built by setup.py); same bits as below
    from . import _contact as _native
except ImportError:         # no compiler at install: the Python law, slower
    _native = None

# Speed below which the rolling/compaction resistance's direction is regularised
# (R v_x / max(|v_x|, v0)) [m/s]; the shear has no floor (the shear state).
SLIP_SPEED_FLOOR = 0.01
# Damping ratio of the normal contact at the static load: soil and carpet pile are
# plastic, a wheel dropped on them does not bounce.
NORMAL_DAMPING_RATIO = 1.0
_WORLD = pb.WORLD_FRAME
_STANDARD_GRAVITY = 9.81


class WheelTerrainContact:
    """Applies the contact law of `surface` to the wheels of one plant: two per axle,
    axle by axle in the order of axle_links (front first; -1 is the base)."""

    def __init__(self, client: int, body: int, ground: int, surface: BekkerSoil | CreepSurface,
                 wheel_links: list[int], axle_links: tuple[int, ...], radius: float, width: float,
                 spin_inertia: float, effective_mass: float, timestep: float, robot_mass: float,
                 slip_speed_floor: float = SLIP_SPEED_FLOOR, slip_sinkage: bool = True) -> None:
        self.client, self.body, self.ground = client, body, ground
        self.surface = surface
        self.wheel_links = list(wheel_links)
        self.axle_links = tuple(axle_links)     # (front axle link, ..., rear = base -1)
        if len(self.wheel_links) != 2 * len(self.axle_links) or not 1 <= len(self.axle_links) <= 8:
            raise ValueError(f"{len(self.wheel_links)} wheel links for {len(self.axle_links)} axles: "
                             "two wheels per axle, 1 to 8 axles")
        self.n_wheels = len(self.wheel_links)
        self.radius, self.width = radius, width
        self.v0 = slip_speed_floor
        self.slip_sinkage = bool(slip_sinkage)
        self.h = timestep
        # The traction's load bound: the robot's weight (at standard gravity, so that
        # a calibration plant with gravity 0 still has one).
        self.max_load = robot_mass * _STANDARD_GRAVITY
        self.k_x = radius * radius / spin_inertia + 1.0 / effective_mass
        self.k_y = 1.0 / effective_mass
        self._wheel_soil = WheelSoil.of(surface, radius, width) if isinstance(surface, BekkerSoil) else None
        # Normal damper: critical for one wheel's share of the robot (a quarter for
        # two axles) on the spring linearised at that static load.
        static_load, share = self.max_load / self.n_wheels, robot_mass / self.n_wheels
        if self._wheel_soil is not None:
            ws = self._wheel_soil
            stiffness = static_load / (ws.exponent * (ws.load_gain * static_load) ** ws.exponent)
        else:
            stiffness = surface.normal_stiffness
        self.normal_damping = 2.0 * NORMAL_DAMPING_RATIO * math.sqrt(stiffness * share)
        # rho = K / K_y: the lateral shear displacement's weight against the
        # longitudinal one (1: one modulus in every direction; carpet: 1)
        self.lateral_ratio = (surface.K / surface.K_y if isinstance(surface, BekkerSoil)
                              and surface.K_y is not None else 1.0)
        self.native = _native is not None
        self._params = self._native_params()
        for link in self.wheel_links:
            pb.setCollisionFilterPair(body, ground, link, -1, 0, physicsClientId=client)
        # A multibody resting on forces alone must never be put to sleep by Bullet.
        pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          physicsClientId=client)
        self.reset()

    def _native_params(self) -> array:
        """The law's constants in the order of plant/_contact.c's enum param."""
        ws, surf = self._wheel_soil, self.surface
        if ws is not None:
            soil = (0.0, ws.load_gain, 1.0 / ws.exponent, ws.n1, ws.resistance_gain,
                    ws.tan_phi, surf.c * ws.width, 1.0 / surf.K, 0.0, 0.0, 0.0, 0.0)
        else:
            soil = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, surf.mu, surf.slip_stiffness,
                    surf.rolling_resistance, surf.normal_stiffness)
        values = (soil[0], self.radius, self.v0, self.h * self.k_x, self.h * self.k_y,
                  self.normal_damping, self.max_load) + soil[1:] + (
                  self.h, 1.0 if self.slip_sinkage else 0.0, self.lateral_ratio)
        return array("d", values)

    def reset(self) -> None:
        # Per wheel: the shear displacement state (j_x, j_y) and the backward-Euler
        # history u_{n-1}, w_y,{n-1}, F_x,{n-1}, F_y,{n-1}.
        self._history = array("d", bytes(6 * self.n_wheels * 8))
        # Last step per wheel: (W, z0, s, s_y, drawbar pull, lateral force, resisting torque).
        self._last = array("d", bytes(7 * self.n_wheels * 8))

    @property
    def last(self) -> list[tuple[float, ...]]:
        """Per wheel (W, z0, s, s_y, drawbar pull, lateral force, resisting torque)."""
        return [tuple(self._last[7 * k:7 * k + 7]) for k in range(self.n_wheels)]

    def get_state(self) -> tuple:
        return (tuple(self._history), tuple(self._last))

    def set_state(self, state: tuple) -> None:
        history, last = state
        self._history, self._last = array("d", history), array("d", last)

    def native_plan(self) -> tuple:
        """What plant/_contact.c steps needs to apply this law at every physics step
        (as `apply` does): (wheel_links, axle_links, params, history, last)."""
        return (self.wheel_links, tuple(self.axle_links), self._params, self._history, self._last)

    def apply(self, external: dict[int, tuple[float, float, float]]) -> tuple[float, ...]:
        """Apply this step's ground forces (plus the held external axle torques) and
        return the wheels' resisting torques T [N.m] (the caller subtracts them
        from the motor torques, so they act about the wheel spin axes)."""
        c, body = self.client, self.body
        # Positional PyBullet arguments: keyword parsing is a measurable share of
        # these per-physics-step calls. getLinkStates(body, links, computeLinkVelocity,
        # computeForwardKinematics, physicsClientId).
        states = pb.getLinkStates(body, self.wheel_links, 1, 1, c)
        if self.native:
            out = _native.apply(states, self._params, self._history, self._last)
        else:
            out = self._apply_python(states)
        # applyExternalForce(body, link, force, position, flags, physicsClientId),
        # applyExternalTorque(body, link, torque, flags, physicsClientId); axle by
        # axle, front first.
        i = 0
        for link in self.axle_links:
            t = out[i + 6:i + 9]
            if external:
                extra = external.get(link)
                if extra is not None:
                    t = (t[0] + extra[0], t[1] + extra[1], t[2] + extra[2])
            pb.applyExternalForce(body, link, out[i:i + 3], out[i + 3:i + 6], _WORLD, c)
            pb.applyExternalTorque(body, link, t, _WORLD, c)
            i += 9
        return out[i:]

    def _apply_python(self, states: list) -> tuple[float, ...]:
        """The law in Python, the reference of plant/_contact.c (same operations in the
        same order, so the same bits): per axle force, centre and torque, then the
        wheels' resisting torques."""
        sqrt, exp, tanh = math.sqrt, math.exp, math.tanh
        r, v0, h = self.radius, self.v0, self.h
        hk_x, hk_y = self.h * self.k_x, self.h * self.k_y
        ws = self._wheel_soil
        surf = self.surface
        slip_sinkage = self.slip_sinkage
        if ws is not None:
            load_gain, exponent, n1 = ws.load_gain, ws.exponent, ws.n1
            inv_exponent = 1.0 / exponent
            resistance_gain, tan_phi, cohesion_width = ws.resistance_gain, ws.tan_phi, surf.c * ws.width
            inv_K = 1.0 / surf.K
        else:
            mu, c_s, c_rr = surf.mu, surf.slip_stiffness, surf.rolling_resistance
            k_n = surf.normal_stiffness
        two_r = 2.0 * r
        c_n = self.normal_damping
        hist, last = self._history, self._last
        w_max = self.max_load
        rho = self.lateral_ratio
        n_wheels = self.n_wheels
        torques = [0.0] * n_wheels
        # Per axle: sum of the wheel forces, their left-right difference (times the
        # half lever) and the torque sums, accumulated wheel by wheel.
        acc = [[0.0] * 9 for _ in range(n_wheels // 2)]
        for k in range(n_wheels):
            st = states[k]
            qx, qy, qz, qw = st[1]
            # The wheel's spin axis (its body y axis) and the horizontal heading frame.
            ax, ay, az = 2.0 * (qx * qy - qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qx * qw)
            norm = sqrt(ax * ax + ay * ay)
            yx, yy = ax / norm, ay / norm
            a = acc[k >> 1]
            lin = st[6]
            i = 6 * k
            z = r - st[0][2]                   # sinkage below the plane z = 0
            if z <= 0.0:                       # lift-off: the soil under the wheel relaxes
                hist[i:i + 6] = array("d", (0.0,) * 6)
                last[7 * k:7 * k + 7] = array("d", (0.0,) * 7)
                continue
            if z > r:
                z = r
            length = sqrt(two_r * z - z * z)   # contact length of the geometric sinkage
            jx, jy = hist[i], hist[i + 1]
            # Longitudinal slip of the shear state (steady state: j_x = s l / 2).
            S_eq = 2.0 * (jx if jx > 0.0 else -jx) / length
            if S_eq > 1.0:
                S_eq = 1.0
            if ws is not None:
                # Slip-sinkage (Lyasko): the wheel sinks k_s = (1 + i) / (1 - i / 2)
                # times its static sinkage, so the load of a sinkage z is the static
                # one of z / k_s.
                zs = z * (1.0 - 0.5 * S_eq) / (1.0 + S_eq) if slip_sinkage else z
                N = zs ** inv_exponent / load_gain - c_n * lin[2]
            else:
                N = k_n * z - c_n * lin[2]
            if N <= 0.0:
                hist[i:i + 6] = array("d", (0.0,) * 6)
                last[7 * k:7 * k + 7] = array("d", (0.0, z, 0.0, 0.0, 0.0, 0.0, 0.0))
                continue
            W = N if N < w_max else w_max
            ang = st[7]
            vx = lin[0] * yy - lin[1] * yx          # heading x = (yy, -yx)
            vy = lin[0] * yx + lin[1] * yy
            rw = r * (ang[0] * ax + ang[1] * ay + ang[2] * az)
            u = rw - vx                              # slip velocity (longitudinal)
            wy = -vy                                 # and lateral
            # Transport speed of the soil through the patch: the faster of rim and
            # ground (docs/plant.md, braking convention); no floor, at rest the
            # shear state is a pure integral of the slip velocity.
            Vt = rw if rw > 0.0 else -rw
            avx = vx if vx > 0.0 else -vx
            if avx > Vt:
                Vt = avx
            hb = h * 2.0 * Vt / length               # h beta: relaxation over the patch
            # The shear state now, from the slip velocity of the last step
            # (backward Euler of dj/dt = w - beta j).
            jx = (jx + h * u) / (1.0 + hb)
            jy = (jy + h * wy) / (1.0 + hb)
            # The shear of the scaled displacement (j_x, rho j_y), along it: the lateral
            # stiffness is rho times the longitudinal (rho = 1, carpet's: |j|, exactly).
            rjy = rho * jy
            J = sqrt(jx * jx + rjy * rjy)
            if ws is not None:
                cap = cohesion_width * length + W * tan_phi        # H_max = c A + W tan phi
                resist = resistance_gain * z ** n1          # the rut of the slip-sinkage
                x = 2.0 * J * inv_K                                # S l / K of the state
                if x < 1e-6:
                    secant = cap * inv_K                            # dH/dj at j = 0
                else:
                    secant = cap * (1.0 - (1.0 - exp(-x)) / x) / J
            else:
                cap = mu * W
                resist = c_rr * W
                y = 2.0 * c_s * J / (mu * length)
                secant = 2.0 * c_s * W / length * (tanh(y) / y if y > 1e-6 else 1.0)
            # Force at the end of the step (backward Euler on j and the slip velocity,
            # plant/contact.py docstring): F = c j_{n+1}.
            den = 1.0 + hb + h * hk_x * secant
            fx = secant * (jx + h * (2.0 * u - hist[i + 2] + hk_x * hist[i + 4])) / den
            lateral = secant * rho
            den = 1.0 + hb + h * hk_y * lateral
            fy = lateral * (jy + h * (2.0 * wy - hist[i + 3] + hk_y * hist[i + 5])) / den
            mag2 = fx * fx + fy * fy
            if mag2 > cap * cap:
                scale = cap / sqrt(mag2)
                fx *= scale
                fy *= scale
            hist[i:i + 6] = array("d", (jx, jy, u, wy, fx, fy))
            pull = fx - resist * vx / (avx if avx > v0 else v0)
            T = r * fx
            torques[k] = T
            s_eq = 2.0 * jx / length
            sy_eq = 2.0 * jy / length
            last[7 * k:7 * k + 7] = array("d", (W, z, s_eq, sy_eq, pull, fy, T))
            # World force at the wheel centre; roll torque of the lateral shear about
            # the centre (it acts at the contact, r below); -T about the spin axis.
            fwx, fwy = pull * yy + fy * yx, -pull * yx + fy * yy
            sign = 1.0 if k & 1 == 0 else -1.0
            a[0] += fwx
            a[1] += fwy
            a[7] += N
            a[2] += sign * fwx
            a[3] += sign * fwy
            a[8] += sign * N
            rf = r * fy
            a[4] += rf * yy - T * ax
            a[5] += -rf * yx - T * ay
            a[6] += -T * az

        # One force and one torque per axle: the wheel-centre forces moved to the axle
        # centre C; their lever arms +-(p_L - p_R) / 2 give the torque. The -T about
        # the spin axis cancels the reaction the axle would get from the resisting
        # torque being applied through the wheel joint.
        out: list[float] = []
        for axle in range(n_wheels // 2):
            pl, pr = states[2 * axle][0], states[2 * axle + 1][0]
            a = acc[axle]
            lx, ly, lz = 0.5 * (pl[0] - pr[0]), 0.5 * (pl[1] - pr[1]), 0.5 * (pl[2] - pr[2])
            dfx, dfy, dfz = a[2], a[3], a[8]
            out += (a[0], a[1], a[7], 0.5 * (pl[0] + pr[0]), 0.5 * (pl[1] + pr[1]), 0.5 * (pl[2] + pr[2]),
                    a[4] + ly * dfz - lz * dfy, a[5] + lz * dfx - lx * dfz, a[6] + lx * dfy - ly * dfx)
        return tuple(out + torques)
