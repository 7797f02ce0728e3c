"""Geometric wheel collision detection (replaces PyBullet self-collision).

The latched `collision` output means: a wheel of one axle touches the other axle or
its wheels (docs/interfaces.md). The wheels collide as spheres of radius r_w (their
collision shape, docs/plant-pybullet.md pitfall 12), an axle body as its box. So a
collision is, in signed distances (negative = penetration):

* same-side wheels (front left / rear left, front right / rear right): gap below the
  metrics' margin (docs/algorithms.md 8: centres closer than 2 r_w + 1 cm);
* the cross pairs of wheels, and a wheel against the other axle's box: gap < 0.

A chain of N > 2 modules (plant/cfmmr_plant.py n_axles) applies that test to every
pair of neighbours and, to modules that are not neighbours, `touches`: any wheel of
one touching a wheel or the box of the other (gap < 0), or the two boxes
overlapping (separating-axis test).

tests/plant/test_plant_collision.py checks these distances against PyBullet's
getClosestPoints on forced poses; tests/plant/test_plant_chain.py checks touches on
hand-built configurations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .sensors import rotate

Vec = tuple[float, float, float]
Quat = tuple[float, float, float, float]

# Added to CollisionGeometry.clear_distance: far over the float rounding of gaps()
# (see there), and far below any approach worth resolving.
_CLEAR_SLACK = 1e-6


@dataclass(frozen=True)
class CollisionGeometry:
    """Wheel sphere radius, the axle boxes' half extents and centre height above C_i."""

    wheel_radius: float
    half_extents: Vec
    box_z: float
    same_side_margin: float

    def sphere_box_gap(self, centre: Vec, axle_pos: Vec, axle_quat: Quat) -> float:
        """Signed distance from a wheel sphere to an axle box (negative = overlap)."""
        x, y, z, w = axle_quat
        bx, by, bz = rotate(axle_quat, (0.0, 0.0, self.box_z))
        d = (centre[0] - axle_pos[0] - bx, centre[1] - axle_pos[1] - by, centre[2] - axle_pos[2] - bz)
        lx, ly, lz = rotate((-x, -y, -z, w), d)          # into the box frame
        hx, hy, hz = self.half_extents
        qx, qy, qz = abs(lx) - hx, abs(ly) - hy, abs(lz) - hz
        outside = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
        inside = min(max(qx, qy, qz), 0.0)
        return outside + inside - self.wheel_radius

    def gaps(self, centres: list[Vec], axle1: tuple[Vec, Quat], axle2: tuple[Vec, Quat]
             ) -> tuple[float, float, float]:
        """(same-side wheel gap, cross wheel gap, wheel-to-other-axle gap), each the
        minimum over its pairs. centres: axle1 left, axle1 right, axle2 left, axle2 right."""
        two_r = 2.0 * self.wheel_radius
        same = min(math.dist(centres[0], centres[2]), math.dist(centres[1], centres[3])) - two_r
        cross = min(math.dist(centres[0], centres[3]), math.dist(centres[1], centres[2])) - two_r
        body = min(self.sphere_box_gap(centres[0], *axle2), self.sphere_box_gap(centres[1], *axle2),
                   self.sphere_box_gap(centres[2], *axle1), self.sphere_box_gap(centres[3], *axle1))
        return same, cross, body

    def clear_distance(self, wheel_offset: float) -> float:
        """Distance [m] between the axle origins C1, C2 beyond which collides() is
        False for wheel centres at wheel_offset (the half axle length d) from their
        own axle's origin: the plant skips the test per step when |C1 - C2| exceeds it.

        Proof. (1) Wheel pairs: |c_a - c_b| >= D - 2 d (triangle inequality), so the
        same-side gap >= D - 2 d - 2 r_w >= margin and the cross gap >= 0 when
        D >= 2 d + 2 r_w + max(margin, 0). (2) Boxes: the box of axle j is centred
        at C_j + R (0, 0, box_z), |box_z| from C_j (R a rotation), and its points lie
        within |h| (the half-extent vector's length) of that centre; a wheel centre c
        of the other axle has |c - C_j| >= D - d, so it is at least
        D - d - |box_z| - |h| from every box point and sphere_box_gap (distance to
        the box minus r_w) >= D - d - (r_w + |box_z| + |h|) > 0 when
        D > d + r_w + |box_z| + |h|. The larger of the two, plus _CLEAR_SLACK.
        Floats: the computed gaps depart from these real-number bounds only by
        rounding (a few dozen operations; on coordinates below 1e6 m each errs by
        < 1e-10 m) and by the norm error delta = | |q|^2 - 1 | of PyBullet's
        quaternions (~1e-15), which scales the rotated offsets by 1 +- 2 delta: for
        delta < 1e-9 together far below the 1e-6 m slack. Checked against gaps() on
        random and grazing poses: tests/plant/test_plant_measure_fast.py.
        """
        hx, hy, hz = self.half_extents
        wheels = 2.0 * wheel_offset + 2.0 * self.wheel_radius + max(self.same_side_margin, 0.0)
        box = wheel_offset + self.wheel_radius + abs(self.box_z) + math.sqrt(hx * hx + hy * hy + hz * hz)
        return max(wheels, box) + _CLEAR_SLACK

    def apart_distance(self, wheel_offset: float) -> float:
        """Distance [m] between two axle origins beyond which touches() is False:
        clear_distance's bounds without the same-side margin, and two boxes, each
        within |box_z| + |h| of its axle origin, cannot overlap beyond twice that."""
        hx, hy, hz = self.half_extents
        reach = abs(self.box_z) + math.sqrt(hx * hx + hy * hy + hz * hz)
        wheels = 2.0 * wheel_offset + 2.0 * self.wheel_radius
        box = wheel_offset + self.wheel_radius + reach
        return max(wheels, box, 2.0 * reach) + _CLEAR_SLACK

    def boxes_overlap(self, axle_a: tuple[Vec, Quat], axle_b: tuple[Vec, Quat]) -> bool:
        """Whether the boxes of two axles overlap (touching counts): the
        separating-axis test of two oriented boxes, 15 candidate axes (3 faces of
        each, 9 edge-edge cross products)."""
        h = self.half_extents
        boxes = []
        for pos, quat in (axle_a, axle_b):
            bx, by, bz = rotate(quat, (0.0, 0.0, self.box_z))
            axes = (rotate(quat, (1.0, 0.0, 0.0)), rotate(quat, (0.0, 1.0, 0.0)), rotate(quat, (0.0, 0.0, 1.0)))
            boxes.append(((pos[0] + bx, pos[1] + by, pos[2] + bz), axes))
        (ca, ua), (cb, ub) = boxes
        t = (cb[0] - ca[0], cb[1] - ca[1], cb[2] - ca[2])

        def dot(u: Vec, v: Vec) -> float:
            return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

        candidates = list(ua) + list(ub)
        for u in ua:
            for v in ub:
                cross = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
                if dot(cross, cross) > 1e-12:        # parallel edges: covered by the face axes
                    candidates.append(cross)
        for axis in candidates:
            ra = sum(hk * abs(dot(u, axis)) for hk, u in zip(h, ua))
            rb = sum(hk * abs(dot(u, axis)) for hk, u in zip(h, ub))
            if abs(dot(t, axis)) > ra + rb:
                return False
        return True

    def touches(self, centres_a: list[Vec], axle_a: tuple[Vec, Quat], centres_b: list[Vec],
                axle_b: tuple[Vec, Quat]) -> bool:
        """Whether two modules that are not neighbours touch: a wheel sphere of one
        on a wheel sphere or the box of the other, or the boxes overlapping.
        centres_*: the module's left and right wheel centres."""
        two_r = 2.0 * self.wheel_radius
        if any(math.dist(ca, cb) < two_r for ca in centres_a for cb in centres_b):
            return True
        if any(self.sphere_box_gap(ca, *axle_b) < 0.0 for ca in centres_a) \
                or any(self.sphere_box_gap(cb, *axle_a) < 0.0 for cb in centres_b):
            return True
        return self.boxes_overlap(axle_a, axle_b)

    def collides(self, centres: list[Vec], axle1: tuple[Vec, Quat], axle2: tuple[Vec, Quat]) -> bool:
        same, cross, body = self.gaps(centres, axle1, axle2)
        return same < self.same_side_margin or cross < 0.0 or body < 0.0
