"""Ground surfaces of the plant: carpet, sand, sand_rock (docs/plant-pybullet.md 1, 3.2).

Friction lives on the ground; the wheels have mu = 1 and no rolling friction, so
PyBullet's combination rules (lateral: product; rolling: r_a mu_b + r_b mu_a) give
exactly the terrain's values at the contact (pitfall 7).

Rocks are ONE static concave triangle mesh of domes, not hundreds of bodies
(pitfall 4: separate bodies cost 80-100 us per step, the mesh nothing measurable).
Their dusty surface has the sand's friction as the wheels meet it (`rock_friction`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ._pybullet import pb

from ..components.parameters import TERRAINS, Terrain

# Dome tessellation: enough facets that a wheel rolls over a rock, not an edge.
_DOME_SEGMENTS = 10
_DOME_RINGS = 4


def terrain_by_name(name: str) -> Terrain:
    """The Terrain of TERRAINS named `name`; ValueError naming it otherwise."""
    if not isinstance(name, str) or name not in TERRAINS:
        raise ValueError(f"terrain must be one of {sorted(TERRAINS)}, got {name!r}")
    return TERRAINS[name]


@dataclass(frozen=True)
class Rock:
    """A rock as a dome: centre on the ground (x, y), radius r, height h <= r."""

    x: float
    y: float
    radius: float
    height: float


def generate_rocks(terrain: Terrain, rng: np.random.Generator,
                   keepout: list[tuple[float, float]], keepout_radius: float) -> list[Rock]:
    """Scatter terrain.rocks domes uniformly over the square |x|, |y| <= rock_area.

    Rocks are half to fully exposed (height U(0.5, 1) r): a 1-2 cm step under a
    6 cm wheel, a real strike the wheel has to climb. Positions closer than
    keepout_radius + r to any keepout point (the initial wheel contacts) are
    redrawn, so the robot never spawns inside a rock.
    """
    rocks: list[Rock] = []
    lo, hi = terrain.rock_radius
    area = terrain.rock_area
    while len(rocks) < terrain.rocks:
        x, y = rng.uniform(-area, area, 2)
        radius = rng.uniform(lo, hi)
        height = radius * rng.uniform(0.5, 1.0)
        if any(math.hypot(x - kx, y - ky) < keepout_radius + radius for kx, ky in keepout):
            continue
        rocks.append(Rock(float(x), float(y), float(radius), float(height)))
    return rocks


def rock_mesh(rocks: list[Rock]) -> tuple[list[list[float]], list[int]]:
    """Vertices and triangle indices of all domes (an ellipsoid cap per rock)."""
    vertices: list[list[float]] = []
    indices: list[int] = []
    for rock in rocks:
        base = len(vertices)
        vertices.append([rock.x, rock.y, rock.height])          # apex
        for ring in range(1, _DOME_RINGS + 1):
            polar = 0.5 * math.pi * ring / _DOME_RINGS
            rr, zz = rock.radius * math.sin(polar), rock.height * math.cos(polar)
            # The lowest ring sits slightly below the ground so no gap shows at the rim.
            if ring == _DOME_RINGS:
                zz = -0.002
            for k in range(_DOME_SEGMENTS):
                az = 2.0 * math.pi * k / _DOME_SEGMENTS
                vertices.append([rock.x + rr * math.cos(az), rock.y + rr * math.sin(az), zz])
        for k in range(_DOME_SEGMENTS):
            k1 = (k + 1) % _DOME_SEGMENTS
            indices.extend([base, base + 1 + k, base + 1 + k1])
        for ring in range(1, _DOME_RINGS):
            top, bottom = base + 1 + (ring - 1) * _DOME_SEGMENTS, base + 1 + ring * _DOME_SEGMENTS
            for k in range(_DOME_SEGMENTS):
                k1 = (k + 1) % _DOME_SEGMENTS
                indices.extend([top + k, bottom + k, bottom + k1, top + k, bottom + k1, top + k1])
    return vertices, indices


def generate_heightfield(terrain: Terrain, rng: np.random.Generator,
                         keepout: list[tuple[float, float]], keepout_radius: float
                         ) -> tuple[np.ndarray, float]:
    """Band-limited random bumps over |x|, |y| <= rock_area, peak +-roughness about
    their mean, lifted so the lowest point is the plane (z = 0).

    White noise low-passed (Gaussian, nothing shorter than roughness_wavelength),
    then faded to the plane within keepout_radius of the keepout points (the robot
    spawns on flat ground) and over the outer 0.3 m (no step at the border).
    Returns (heights[j, i] at x_i, y_j; cell size [m]).
    """
    cell = terrain.roughness_wavelength / 6.0
    n = int(math.ceil(2.0 * terrain.rock_area / cell)) + 1
    noise = rng.standard_normal((n, n))
    k = np.fft.fftfreq(n, d=cell)
    k2 = k[None, :] ** 2 + k[:, None] ** 2
    spectrum = np.fft.fft2(noise) * np.exp(-2.0 * k2 * terrain.roughness_wavelength ** 2)
    h = np.real(np.fft.ifft2(spectrum))
    h -= h.mean()
    h *= terrain.roughness / np.max(np.abs(h))
    h -= h.min()
    coords = (np.arange(n) - (n - 1) / 2.0) * cell
    xx, yy = np.meshgrid(coords, coords)          # xx[j, i] = x_i
    edge = terrain.rock_area - np.maximum(np.abs(xx), np.abs(yy))
    fade = np.clip(edge / 0.3, 0.0, 1.0) ** 2
    for kx, ky in keepout:
        r = np.hypot(xx - kx, yy - ky) / keepout_radius
        fade *= np.clip(r - 1.0, 0.0, 1.0) ** 2
    return h * fade, cell


def rock_friction(terrain: Terrain, soil_friction_angle: float | None) -> float:
    """Coulomb mu of the rocks: the sand's friction as the wheels meet it.

    Under the soil law (plant/soil.py) that is tan phi of the sand's shear strength
    c + p tan phi (a rock's contact is a point, so the cohesion c, which acts over an
    area, adds nothing); under PyBullet's rigid contact, the terrain's mu. A rock
    keeping the rigid sand's mu under the soil law would grip less than the loose sand
    around it (0.45 against tan 31.1 deg = 0.60 on sand_rock), and a driven wheel on
    a rock would spin where it climbs on the sand (docs/results.md, "What the rocks do").
    """
    return terrain.mu if soil_friction_angle is None else math.tan(soil_friction_angle)


def rock_body(client: int, rocks: list[Rock], mu: float) -> int:
    """The static mesh of `rocks` in `client`, hard (no rolling resistance) with
    friction mu and no restitution."""
    vertices, indices = rock_mesh(rocks)
    shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=vertices, indices=indices,
                                    flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)
    if shape < 0:
        raise RuntimeError("PyBullet refused the rock mesh")
    body = pb.createMultiBody(0.0, shape, physicsClientId=client)
    _set_surface(client, body, mu, 0.0)
    return body


def _set_surface(client: int, body: int, mu: float, rolling: float,
                 stiffness: float = 0.0, damping: float = 0.0) -> None:
    kwargs = {}
    if stiffness > 0:
        kwargs = {"contactStiffness": stiffness, "contactDamping": damping}
    pb.changeDynamics(body, -1, lateralFriction=mu, rollingFriction=rolling,
                      spinningFriction=0.0, restitution=0.0, physicsClientId=client, **kwargs)


@dataclass
class Ground:
    """The bodies of a built terrain and what they were built from."""

    plane: int
    rock_body: int | None = None
    rocks: tuple[Rock, ...] = ()
    field_body: int | None = None
    heights: np.ndarray | None = None     # heights[j, i] at x_i, y_j [m]
    cell: float = 0.0                     # heightfield cell size [m]


def build_terrain(client: int, terrain: Terrain, rng: np.random.Generator,
                  keepout: list[tuple[float, float]], keepout_radius: float,
                  soil_friction_angle: float | None = None) -> Ground:
    """Create the ground (heightfield, rocks) of `terrain` in `client`; the rocks'
    friction is `rock_friction` of the soil's friction angle (None: rigid contact)."""
    plane_shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
    plane = pb.createMultiBody(0.0, plane_shape, physicsClientId=client)
    ground = Ground(plane)
    if terrain.roughness > 0:
        # The bumps sit on the plane (their lowest point at z = 0); beyond the square
        # the plane is the ground.
        heights, cell = generate_heightfield(terrain, rng, keepout, keepout_radius)
        n = heights.shape[0]
        shape = pb.createCollisionShape(pb.GEOM_HEIGHTFIELD, meshScale=[cell, cell, 1.0],
                                        heightfieldData=heights.ravel().tolist(),
                                        numHeightfieldRows=n, numHeightfieldColumns=n,
                                        physicsClientId=client)
        # PyBullet centres a heightfield on the mid-height of its data.
        field = pb.createMultiBody(0.0, shape, basePosition=[0.0, 0.0, 0.5 * (heights.max() + heights.min())],
                                   physicsClientId=client)
        _set_surface(client, field, terrain.mu, terrain.rolling_friction,
                     terrain.contact_stiffness, terrain.contact_damping)
        ground.field_body, ground.heights, ground.cell = field, heights, cell
    _set_surface(client, plane, terrain.mu, terrain.rolling_friction,
                 terrain.contact_stiffness, terrain.contact_damping)
    if terrain.rocks <= 0:
        return ground
    rocks = generate_rocks(terrain, rng, keepout, keepout_radius)
    # Rock is hard (rigid contact, no sinkage, so no rolling resistance); its dusty
    # surface keeps the sand's friction.
    body = rock_body(client, rocks, rock_friction(terrain, soil_friction_angle))
    ground.rock_body, ground.rocks = body, tuple(rocks)
    return ground
