"""CfmmrPlant: the PyBullet plant of the compliant-framed robot, two axles or a chain
of up to eight (n_axles; docs/plant.md, "N modules").

Contract: docs/interfaces.md (CfmmrPlant); API shape: docs/core-api.md. Modelling
choices and their measured reasons: docs/plant-pybullet.md.
One DIRECT physics client per instance, every call passes its
physicsClientId, so instances never affect each other.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import replace
from operator import itemgetter
from typing import Any, Callable, Mapping

import numpy as np
from ._pybullet import pb

from ..components.kinematic.arc import arc_positions, check_axle_count
from ..components.parameters import DEFAULT, Parameters, check_gauge_positions, parse_gauge_positions
from .collision import CollisionGeometry
from .contact import NORMAL_DAMPING_RATIO, WheelTerrainContact
from . import physics_clients, pybullet_capi, state as plant_state
from .gauge_errors import GaugeChain, GaugeErrors
from .model import PlantModel, uses_pile_compliance, uses_soil_law
from .motor import POLOLU_37D_50_7V2 as GEARMOTOR, joint_torques as _joint_torques_py

try:        # the per-physics-step torques and loop in C (plant/_contact.c); same bits as Python
    from ._contact import joint_torques, steps as _native_steps
except ImportError:         # no compiler at install
    joint_torques, _native_steps = _joint_torques_py, None
try:        # the same loop and the sensing's reads through PyBullet's C API (plant/pybullet_capi.py)
    from ._contact import measure_capi as _capi_measure, steps_capi as _capi_steps
except ImportError:         # no compiler at install, or a platform without it
    _capi_measure = _capi_steps = None
from .sensors import TWO_PI, StrainGauges, axle_motion, axle_vectors, pair_pose_values, wrap
from .soil import CARPET, CARPET_ROLLING_RADIUS_DEFICIT, TERRAIN_SURFACES, BekkerSoil, DiameterSinkage
from .terrain import build_terrain, terrain_by_name
from .urdf import RobotLayout, body_width, build_urdf

INPUTS = ("axle1.tau_left", "axle1.tau_right", "axle2.tau_left", "axle2.tau_right")
_WHEEL_OUT = ("axle1.theta_left", "axle1.theta_right", "axle2.theta_left", "axle2.theta_right")
_POSE_OUT = ("axle1.x", "axle1.y", "axle1.phi", "axle2.x", "axle2.y", "axle2.phi",
             "x_R", "y_R", "phi_R", "off_tracking")
_SLIP_OUT = ("axle1.slip_left", "axle1.slip_right", "axle2.slip_left", "axle2.slip_right")
# The pybullet functions of a physics step, in the order of plant/_contact.c steps.
_PB_CALLS = (pb.getJointStates, pb.setJointMotorControlArray, pb.stepSimulation, pb.getLinkStates,
             pb.applyExternalForce, pb.applyExternalTorque)
_PAIR_DIAG = ("gamma", "axle1.psi", "axle2.psi", "frame_twist", "rock_contacts", "rock_strike_steps")
# Outputs of the contract (docs/interfaces.md, with the default 5 gauges) and the
# extra diagnostics this plant adds; collision is a bool, everything else a float.
OUTPUTS = (_WHEEL_OUT + ("strain1", "strain2", "strain3", "strain4", "strain5") + _POSE_OUT
           + ("collision",))
DIAGNOSTICS = _SLIP_OUT + _PAIR_DIAG
_floor = math.floor      # one global load per encoder in _measure, not two
# Geometric collision margin of docs/algorithms.md 8: same-side wheel centres < 2 r_w + 1 cm.
_COLLISION_MARGIN = 0.01
_STATE_VERSION = 3
_PI = math.pi
# Height [m] the robot is moved to while a kept world drops its cached contacts
# (_build): far beyond Bullet's contact breaking threshold of any point.
_AWAY = 1.0e4


def input_names(n_axles: int = 2) -> tuple[str, ...]:
    """The torque inputs of n_axles axles: axle{j}.tau_left, axle{j}.tau_right, j = 1 .. N."""
    return tuple(f"axle{j}.tau_{s}" for j in range(1, check_axle_count(n_axles) + 1) for s in ("left", "right"))


def strain_names(n_axles: int, n_gauges: int) -> tuple[str, ...]:
    """strain1 .. strain<n> for two axles; seg{k}.strain{i} per frame k = 1 .. N - 1 beyond."""
    if n_axles == 2:
        return tuple(f"strain{i + 1}" for i in range(n_gauges))
    return tuple(f"seg{k}.strain{i + 1}" for k in range(1, n_axles) for i in range(n_gauges))


def _chain_keys(n_axles: int, strains: tuple[str, ...]) -> tuple[str, ...]:
    """The outputs and diagnostics of a chain of n_axles > 2, in _measure_chain's order."""
    axles = range(1, n_axles + 1)
    return (tuple(f"axle{j}.theta_{s}" for j in axles for s in ("left", "right")) + strains
            + tuple(f"axle{j}.{q}" for j in axles for q in ("x", "y", "phi"))
            + ("x_R", "y_R", "phi_R", "off_tracking")
            + tuple(f"axle{j}.slip_{s}" for j in axles for s in ("left", "right"))
            + ("collision", "gamma") + tuple(f"axle{j}.psi" for j in axles)
            + ("frame_twist", "rock_contacts", "rock_strike_steps"))


def _wheel_centres(axles: tuple, d: float) -> list[tuple[float, float, float]]:
    """Wheel centres (axle1 left, right, axle2 left, right) from the axle poses."""
    centres = []
    for pos, quat in axles:
        for rx, ry, rz in axle_vectors(quat, d)[1:]:
            centres.append((pos[0] + rx, pos[1] + ry, pos[2] + rz))
    return centres


def _picker(indices: list[int]) -> Callable[[tuple], tuple]:
    """seq -> tuple(seq[i] for i in indices), in C (itemgetter of one index returns
    the bare item and of none cannot be built, a slice covers both)."""
    if len(indices) >= 2:
        return itemgetter(*indices)
    return itemgetter(slice(indices[0], indices[0] + 1) if indices else slice(0, 0))


def _check_real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


class CfmmrPlant:
    """Two axles, four torque-driven wheels and an N-segment compliant frame in PyBullet.

    Inputs (held over a step): axle1.tau_left, axle1.tau_right, axle2.tau_left,
    axle2.tau_right [N.m], positive drives the robot forward; left = +y of the axle.
    Outputs (docs/interfaces.md): quantized encoder angles, strain1..strainN at the
    gauge stations, ground truth of C1, C2, R, off_tracking and the latched
    collision flag; diagnostics: gamma, axle1.psi, axle2.psi (psi_i = phi_i - phi_R),
    axle{1,2}.slip_{left,right} (longitudinal slip ratio (r_w w - v)/max(|r_w w|,|v|)),
    frame_twist [rad], rock_contacts (robot-rock contact points now) and
    rock_strike_steps (control steps so far with rock contact).
    The wheels meet sand through the contact law of plant/soil.py, applied at every
    physics step by plant/contact.py, and carpet through PyBullet's rigid contact
    (model.contact = "auto"; "soil" or "pybullet" for every terrain, docs/plant.md),
    which from three axles on has the pile's normal compliance (model.pile_compliance);
    each wheel's torque is clamped to the gearmotor's line (plant/motor.py), and the
    strains carry the gauge chain's errors (plant/gauge_errors.py). `collision` is
    detected from the geometry (plant/collision.py).
    No direct feedthrough: the outputs of step() depend on inputs of earlier steps
    and of this step only through the physics.

    n_axles = N in 3..8 builds a chain (docs/plant.md, "N modules"): axles 1 (front)
    .. N (rear), frame k joining axle k + 1 to axle k, each frame the two-axle one
    with its 5 gauges; inputs axle{j}.tau_{left,right} (input_names), outputs per
    axle j the encoders, pose, slips and psi_j, per frame k seg{k}.strain1..,
    R = (C_1 + C_N) / 2 with phi_R the circular mean of phi_1 and phi_N (the arc's
    chord heading), gamma the heading of C_N -> C_1, and collision also between
    modules that are not neighbours. n_axles = 2 is the two-axle plant, bit for bit.
    """

    #: the physics steps of `step` in C (plant/_contact.c steps) when it is built; the
    #: Python loop (`_steps_python`, the reference) otherwise or when this is False
    native_loop: bool = True
    #: that C loop and the sensing's state reads through PyBullet's C API
    #: (plant/_contact.c steps_capi, measure_capi) where plant/pybullet_capi.py verified
    #: it for this body; through pybullet's Python functions when this is False
    c_api: bool = True

    def __init__(self, terrain: str = "carpet", seed: int = 0,
                 x0: float = DEFAULT.task.x0, y0: float = DEFAULT.task.y0,
                 phi0: float = DEFAULT.task.phi0,
                 physics_rate: float = DEFAULT.rates.physics_rate,
                 strain_noise: float = DEFAULT.sensing.strain_noise,
                 encoder_cpr: int = DEFAULT.sensing.encoder_cpr,
                 n_segments: int | None = None,
                 gauge_positions: str | tuple[float, ...] = DEFAULT.sensing.gauge_positions,
                 control_rate: float = DEFAULT.rates.control_rate,
                 model: PlantModel | None = None,
                 parameters: Parameters = DEFAULT,
                 contact: str | None = None,
                 pile_compliance: str | None = None,
                 shear_deformation_modulus: float | None = None,
                 lateral_shear_deformation_modulus: float | None = None,
                 strain_gain_error: float = GaugeErrors.gain,
                 strain_offset: float = GaugeErrors.offset,
                 strain_drift: float = GaugeErrors.drift,
                 frame_thickness_error: float = GaugeErrors.frame,
                 carpet_rolling_radius_deficit: float = CARPET_ROLLING_RADIUS_DEFICIT,
                 n_axles: int = 2,
                 pressure_sinkage: DiameterSinkage | None = None) -> None:
        self._client = -1
        self.n_axles = check_axle_count(n_axles)
        self.input_names = input_names(self.n_axles)
        # the FMU's `contact` and `pile_compliance` parameters: PlantModel's fields
        given = {k: v for k, v in (("contact", contact), ("pile_compliance", pile_compliance)) if v is not None}
        if given:
            model = replace(model or PlantModel(), **given)
        self.terrain = terrain_by_name(terrain)
        self.seed = self._check_seed(seed)
        self.x0, self.y0, self.phi0 = (_check_real("x0", x0), _check_real("y0", y0),
                                       _check_real("phi0", phi0))
        self.physics_rate = _check_real("physics_rate", physics_rate)
        self.control_rate = _check_real("control_rate", control_rate)
        if self.physics_rate <= 0 or self.control_rate <= 0:
            raise ValueError(f"physics_rate {physics_rate!r} Hz and control_rate {control_rate!r} Hz "
                             "must be positive")
        ratio = self.physics_rate / self.control_rate
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f"physics_rate must be an integer multiple of the control rate "
                             f"{self.control_rate!r} Hz, got {physics_rate!r} Hz")
        self.strain_noise = _check_real("strain_noise", strain_noise)
        if self.strain_noise < 0:
            raise ValueError(f"strain_noise must be non-negative, got {strain_noise!r}")
        # The strain-gauge chain's errors (plant/gauge_errors.py; 0 switches one off).
        self.gauge_errors = GaugeErrors(gain=strain_gain_error, offset=strain_offset, drift=strain_drift,
                                        frame=frame_thickness_error)
        if isinstance(encoder_cpr, bool) or not isinstance(encoder_cpr, int) or encoder_cpr < 1:
            raise ValueError(f"encoder_cpr must be a positive integer, got {encoder_cpr!r}")
        self.encoder_cpr = encoder_cpr
        deficit = _check_real("carpet_rolling_radius_deficit", carpet_rolling_radius_deficit)
        if not 0.0 <= deficit < 0.5 * DEFAULT.geometry.wheel_radius:
            raise ValueError(f"carpet_rolling_radius_deficit must be in [0, r_w / 2), got {deficit!r}")
        self.carpet_rolling_radius_deficit = deficit
        self.gauge_positions = (parse_gauge_positions(gauge_positions) if isinstance(gauge_positions, str)
                                else check_gauge_positions(tuple(gauge_positions)))
        model = model or PlantModel()
        if n_segments is not None:
            model = replace(model, n_segments=n_segments)
        self.model = model
        self.parameters = parameters
        self.layout: RobotLayout = build_urdf(parameters, model, self.n_axles)
        g = parameters.geometry
        self._r_w, self._d = g.wheel_radius, g.half_axle_length
        # The wheel-terrain law (None: PyBullet's rigid Coulomb contact).
        self.surface = (TERRAIN_SURFACES[self.terrain.name] if uses_soil_law(model.contact, self.terrain.name)
                        else None)
        # A user's own sand: Janosi-Hanamoto's K instead of the published one; a lateral
        # K_y of its own (plant/soil.py BekkerSoil.K_y; none: the soil's).
        for name, field, value in (("shear_deformation_modulus", "K", shear_deformation_modulus),
                                   ("lateral_shear_deformation_modulus", "K_y", lateral_shear_deformation_modulus)):
            if value is None:
                continue
            k = _check_real(name, value)
            if k <= 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
            if not isinstance(self.surface, BekkerSoil):
                raise ValueError(f"{name} is a soil's (terrain sand or sand_rock with contact = soil); "
                                 f"terrain {self.terrain.name!r} with contact {model.contact!r} has none")
            self.surface = replace(self.surface, **{field: k})
        if pressure_sinkage is not None:
            # A diameter-dependent pressure-sinkage law instead of Bekker's (plant/soil.py).
            if not isinstance(pressure_sinkage, DiameterSinkage) or not isinstance(self.surface, BekkerSoil):
                raise ValueError(f"pressure_sinkage must be a soil.DiameterSinkage, for a soil (terrain sand "
                                 f"or sand_rock with contact = soil); got {pressure_sinkage!r} on terrain "
                                 f"{self.terrain.name!r} with contact {model.contact!r}")
            self.surface = replace(self.surface, sinkage=pressure_sinkage)
        self._geometry = CollisionGeometry(
            g.wheel_radius, (g.body_length / 2.0, body_width(parameters) / 2.0, g.body_height / 2.0),
            g.ground_clearance + g.body_height / 2.0 - g.wheel_radius, _COLLISION_MARGIN)
        self._clear_distance_sq = self._geometry.clear_distance(self._d) ** 2
        self._apart_distance_sq = self._geometry.apart_distance(self._d) ** 2
        self._gauges = StrainGauges(model.n_segments, parameters.frame.thickness,
                                    g.frame_length, self.gauge_positions)
        self._strain_names = strain_names(self.n_axles, len(self.gauge_positions))
        # The keys of _measure's dict in their order: outputs, then diagnostics.
        self._out_template: dict[str, float | bool] = dict.fromkeys(
            _WHEEL_OUT + self._strain_names + _POSE_OUT + _SLIP_OUT + ("collision",) + _PAIR_DIAG
            if self.n_axles == 2 else _chain_keys(self.n_axles, self._strain_names), 0.0)
        fd, self._urdf_path = tempfile.mkstemp(prefix="cfmmr_", suffix=".urdf")
        with os.fdopen(fd, "w") as f:
            f.write(self.layout.urdf)
        self._pd_plugin = -1
        self._world: physics_clients.World | None = None
        if model.springs == "pd_plugin":
            self._client = pb.connect(pb.DIRECT)   # a client with a plugin is never kept
            self._pd_plugin = pb.loadPlugin("pdControlPlugin", physicsClientId=self._client)
            if self._pd_plugin < 0:
                raise RuntimeError("PyBullet's pdControlPlugin is not available; use springs='python'")
        else:
            # A closed plant's client and world if one is kept (plant/physics_clients.py):
            # _build restores that world or builds from resetSimulation, as on a new client.
            self._client, self._world = physics_clients.take()
        self._build()

    @classmethod
    def from_parameters(cls, p: Parameters, **overrides: Any) -> "CfmmrPlant":
        """A plant with every default taken from the parameter set p."""
        kwargs: dict[str, Any] = dict(x0=p.task.x0, y0=p.task.y0, phi0=p.task.phi0,
                                      physics_rate=p.rates.physics_rate,
                                      control_rate=p.rates.control_rate,
                                      strain_noise=p.sensing.strain_noise,
                                      encoder_cpr=p.sensing.encoder_cpr,
                                      gauge_positions=p.sensing.gauge_positions, parameters=p)
        kwargs.update(overrides)
        return cls(**kwargs)

    @staticmethod
    def _check_seed(seed: Any) -> int:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        return int(seed)

    # ------------------------------------------------------------------ world
    def _build(self) -> None:
        """(Re)create the world exactly as at construction: same call sequence, so a
        reset plant and a fresh one are bit-identical. A world of the same
        configuration kept in the client (`_world`, plant/physics_clients.py: the
        same robot, start pose, rates and terrain, one without rocks or bumps,
        `_world_key`) is restored from its snapshot instead (pb.restoreState of the state
        saved right after it was built), which gives the same bits
        (tests/plant/test_plant_client_reuse.py); the Python-side state (noise, encoder
        phases, gauge errors, latches) is drawn anew from the seed either way."""
        c = self._client
        key = self._world_key()
        world = self._world
        if world is not None and key is not None and world.key == key:
            # restoreState leaves the contact points Bullet caches between steps (their
            # warm-start impulses): the robot is moved away from every cached point and
            # the narrowphase run once, which drops them all, so the first step finds
            # its contacts anew as in a new world
            pb.resetBasePositionAndOrientation(world.body, (0.0, 0.0, _AWAY), (0.0, 0.0, 0.0, 1.0), c)
            pb.performCollisionDetection(physicsClientId=c)
            pb.restoreState(stateId=world.state, physicsClientId=c)
            self.ground = world.ground
            self._body = world.body
            self._plane, self._rock_body = self.ground.plane, self.ground.rock_body
            self.rocks = list(self.ground.rocks)
            self._build_pose = (self.x0, self.y0, self.phi0)
            self._index_joints()
            self._configure_dynamics()
            self._init_state()
            self._init_contact_and_latches()
            return
        if world is not None:
            self._world = None
            pb.removeState(world.state, physicsClientId=c)
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=1.0 / self.physics_rate, numSubSteps=0,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        pb.setGravity(0.0, 0.0, -self.model.gravity, physicsClientId=c)
        rock_rng = self._init_state()
        n_axles = self.n_axles
        self._build_pose = (self.x0, self.y0, self.phi0)
        L = self.parameters.geometry.frame_length
        cphi, sphi = math.cos(self.phi0), math.sin(self.phi0)
        if n_axles == 2:
            c2 = (self.x0 - 0.5 * L * cphi, self.y0 - 0.5 * L * sphi)
            c1 = (self.x0 + 0.5 * L * cphi, self.y0 + 0.5 * L * sphi)
            centres = (c1, c2)
        else:
            # Axle j at sigma_j = ((N + 1)/2 - j) L from R along the heading, frame straight.
            centres = tuple((self.x0 + sg * cphi, self.y0 + sg * sphi) for sg in arc_positions(n_axles, L))
            c2 = centres[-1]          # the rear axle: the base
        keepout = [(cx + s * -self._d * sphi, cy + s * self._d * cphi)
                   for cx, cy in centres for s in (1.0, -1.0)]
        self.ground = build_terrain(c, self.terrain, rock_rng, keepout,
                                    self.model.rock_keepout + self._r_w,
                                    self.surface.phi if isinstance(self.surface, BekkerSoil) else None)
        self._plane, self._rock_body = self.ground.plane, self.ground.rock_body
        self.rocks = list(self.ground.rocks)
        flags = pb.URDF_USE_INERTIA_FROM_FILE
        if self.model.self_collision:
            flags |= pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        base_z = self._r_w + self.model.lift
        self._body = pb.loadURDF(self._urdf_path, [c2[0], c2[1], base_z],
                                 pb.getQuaternionFromEuler([0.0, 0.0, self.phi0]),
                                 useFixedBase=self.model.fixed_base, flags=flags,
                                 physicsClientId=c)
        self._index_joints()
        self._configure_dynamics()
        self._set_pile_compliance()
        if self._pd_plugin < 0 and key is not None:   # only a client without plugins is kept
            self._world = physics_clients.World(key, pb.saveState(physicsClientId=c), self.ground, self._body)
        self._init_contact_and_latches()

    def _set_pile_compliance(self) -> None:
        """Carpet under PyBullet's contact with its pile's normal compliance
        (PlantModel.pile_compliance): the ground's contact stiffness is the pile's
        k_n (plant/soil.py CARPET) and its damping the contact law's, critical for one
        wheel's share of the robot on that spring (plant/contact.py). A chain of N >= 3
        axles rests on 2N wheels, N - 2 more supports than statics needs (the frames
        are rigid in vertical bending): with the rigid contact the solver picks one of
        the loads that balance the weight, with the pile the supports' compliance
        decides them, a rigid chain on equal springs
        (tests/plant/test_pile_compliance.py)."""
        if (self.terrain.name != "carpet" or self.surface is not None
                or not uses_pile_compliance(self.model.pile_compliance, self.n_axles)):
            return
        k = CARPET.normal_stiffness
        share = self._robot_mass() / (2 * self.n_axles)
        pb.changeDynamics(self._plane, -1, contactStiffness=k,
                          contactDamping=2.0 * NORMAL_DAMPING_RATIO * math.sqrt(k * share),
                          physicsClientId=self._client)

    def _world_key(self) -> tuple | None:
        """What the PyBullet world depends on; None: a world that is not restored.

        Restored are worlds of the robot and the plane alone, without self-collision:
        there every contact pair (a link and the plane, whose bounding box is
        infinite) exists from the first step to the last, so Bullet's contact
        manifolds are the same objects in the same order as in a new world. Rocks,
        bumps (and a seed that moves them) or self-collision pairs come and go and
        reorder them: those worlds are rebuilt."""
        t = self.terrain
        if t.rocks > 0 or t.roughness > 0 or self.model.self_collision:
            return None
        return (self.layout.urdf, t, self.model, self.physics_rate, self.parameters,
                (self.x0, self.y0, self.phi0), self.n_axles)

    def _init_state(self) -> np.random.Generator:
        """The seed's random streams: the noise, the encoder phases and the gauge
        errors drawn; returns the generator of the rocks and bumps."""
        n_axles = self.n_axles
        # Streams 0-3 as for two axles; a chain's frames 2 .. N - 1 draw their gauge
        # errors from streams 4 .. N + 1 (spawn's first children do not depend on
        # how many are spawned).
        streams = np.random.SeedSequence(self.seed).spawn(4 + n_axles - 2)
        rock_rng = np.random.Generator(np.random.PCG64(streams[0]))
        self._noise_rng = np.random.Generator(np.random.PCG64(streams[1]))
        self._enc_phase = tuple(float(u) for u in np.random.Generator(np.random.PCG64(streams[2])).uniform(
            0.0, 1.0, 2 * n_axles))
        # Effective rolling radius r_e of a hard wheel pressed into the carpet's pile
        # (rigid contact only; the soil law has its own skid): odometry assumes r_w,
        # so the encoders count r_w / r_e times the turns of a wheel rolling r_w.
        r_e = self._r_w - (self.carpet_rolling_radius_deficit
                           if self.terrain.name == "carpet" and self.surface is None else 0.0)
        self._enc_counts = self.encoder_cpr * (self._r_w / r_e) if r_e != self._r_w else self.encoder_cpr
        # One gauge chain per frame: each frame is its own strip with its own gauges.
        self._chains = [GaugeChain(self.gauge_errors, len(self.gauge_positions),
                                   np.random.Generator(np.random.PCG64(streams[3 if k == 0 else 3 + k])),
                                   1.0 / self.control_rate) for k in range(n_axles - 1)]
        self._chain = self._chains[0]
        return rock_rng

    def _init_contact_and_latches(self) -> None:
        """The drive train, the contact law on the built world, the latches and the
        initial outputs."""
        c = self._client
        n_axles = self.n_axles
        # The drive train (plant/motor.py); None: the commanded torque acts unclamped.
        self._motor_line = GEARMOTOR.line() if self.model.motor == "gearmotor" else None
        self._contact = None
        if self.surface is not None:
            p = self.parameters
            # Effective mass of the lighter module at one wheel (translation plus yaw
            # about C_i): the smallest mass a wheel's contact force accelerates.
            m_eff = min(1.0 / (1.0 / p.inertia.axle_mass(i) + self._d ** 2 / p.inertia.axle_inertia(i))
                        for i in (1, 2))
            self._contact = WheelTerrainContact(
                c, self._body, self._plane, self.surface, self._wheel_links, tuple(self._axle_links),
                self._r_w, p.geometry.wheel_width, p.inertia.J_w, m_eff, 1.0 / self.physics_rate,
                robot_mass=self._robot_mass(), slip_sinkage=self.model.slip_sinkage)

        self._ticks = 0
        self._tau = [0.0] * (2 * n_axles)
        self._external: dict[int, tuple[float, float, float]] = {}
        self._collision = False
        self._rock_strike_steps = 0
        self._outputs = self._measure() if self.n_axles == 2 else self._measure_chain()

    def _robot_mass(self) -> float:
        c, body = self._client, self._body
        return sum(pb.getDynamicsInfo(body, link, physicsClientId=c)[0]
                   for link in range(-1, pb.getNumJoints(body, physicsClientId=c)))

    def _index_joints(self) -> None:
        c, body = self._client, self._body
        by_name: dict[str, int] = {}
        link_by_name: dict[str, int] = {}
        q_index: dict[int, int] = {}            # joint index -> its position (q) coordinate
        self._dof_of: dict[int, int] = {}       # joint index -> its velocity (u) coordinate
        for j in range(pb.getNumJoints(body, physicsClientId=c)):
            info = pb.getJointInfo(body, j, physicsClientId=c)
            by_name[info[1].decode()] = j
            link_by_name[info[12].decode()] = j
            q_index[j], self._dof_of[j] = info[3], info[4]
        # The status of a completed state request where the C API reads this body as
        # pybullet does; None keeps pybullet's Python functions.
        self._capi_status = pybullet_capi.verified(c, body) if _capi_steps is not None else None
        lay = self.layout
        self._wheel_idx = [by_name[n] for n in lay.wheel_joints]
        self._frame_idx = [by_name[fj.name] for fj in lay.frame_joints]
        self._bend_pos = [i for i, fj in enumerate(lay.frame_joints) if fj.kind == "bend"]
        self._twist_pos = [i for i, fj in enumerate(lay.frame_joints) if fj.kind == "twist"]
        self._k = [fj.stiffness for fj in lay.frame_joints]
        self._c = [self.model.spring_damping * k for k in self._k]
        self._front = link_by_name[lay.front_axle_link]
        # Axle j's link, j = 1 .. N (the rear axle is the base, -1).
        self._axle_links = [link_by_name[n] for n in lay.axle_links] + [-1]
        self._sensed_idx = self._wheel_idx + self._frame_idx
        self._sensed_q = [q_index[j] for j in self._sensed_idx]
        self._sensed_u = [self._dof_of[j] for j in self._sensed_idx]
        self._q_index = q_index
        # The bending and the twist angles among getJointStates(self._sensed_idx).
        n_wheels = len(self._wheel_idx)
        self._bend_of = _picker([n_wheels + i for i in self._bend_pos])
        self._twist_of = _picker([n_wheels + i for i in self._twist_pos])
        wl = [link_by_name[n] for n in lay.wheel_links]
        self._wheel_links = wl
        # Collision pairs: a wheel of one axle with the other axle or its wheels
        # (chain: any two modules; two neighbours' bodies are not a pair, as for two axles).
        modules = [{a, wl[2 * j], wl[2 * j + 1]} for j, a in enumerate(self._axle_links)]
        self._collision_pairs = set()
        for i in range(len(modules)):
            for j in range(i + 1, len(modules)):
                ai, aj = self._axle_links[i], self._axle_links[j]
                self._collision_pairs |= {(a, b) for a in modules[i] for b in modules[j]
                                          if not (j == i + 1 and a == ai and b == aj)}
        self._collision_pairs |= {(b, a) for a, b in self._collision_pairs}
        # A chain's bending angles per frame among getJointStates(self._sensed_idx).
        offset, self._frame_bends = n_wheels, []
        for frame in lay.frames:
            self._frame_bends.append(_picker([offset + i for i, fj in enumerate(frame) if fj.kind == "bend"]))
            offset += len(frame)

    def _configure_dynamics(self) -> None:
        c, body, m = self._client, self._body, self.model
        # Multibody default damping is 0.04 (pitfall 11); joint-velocity clamp: a
        # numerical guard (PlantModel.max_joint_velocity, pitfall 10).
        pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0,
                          maxJointVelocity=m.max_joint_velocity, physicsClientId=c)
        for link in range(-1, pb.getNumJoints(body, physicsClientId=c)):
            # Friction lives on the ground (pitfall 7).
            pb.changeDynamics(body, link, lateralFriction=1.0, rollingFriction=0.0,
                              spinningFriction=0.0, restitution=0.0,
                              jointDamping=0.0, physicsClientId=c)
        all_joints = list(range(pb.getNumJoints(body, physicsClientId=c)))
        # Default velocity motors would hold every joint (pitfall 5).
        pb.setJointMotorControlArray(body, all_joints, pb.VELOCITY_CONTROL,
                                     forces=[0.0] * len(all_joints), physicsClientId=c)
        if m.springs == "pd_plugin":
            n = len(self._frame_idx)
            # The plugin applies tau = kp (0 - q) + kd (0 - qdot) before every physics
            # step, i.e. the explicit spring of docs/plant-pybullet.md 1, at C++ cost.
            pb.setJointMotorControlArray(body, self._frame_idx, pb.PD_CONTROL,
                                         targetPositions=[0.0] * n, targetVelocities=[0.0] * n,
                                         positionGains=self._k, velocityGains=self._c,
                                         forces=[1e9] * n, physicsClientId=c)

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, x0: float | None = None, y0: float | None = None,
              phi0: float | None = None) -> dict[str, float | bool]:
        """Back to the state right after construction (optionally new seed / pose)."""
        seed = self.seed if seed is None else self._check_seed(seed)
        pose = tuple(getattr(self, n) if v is None else _check_real(n, v)
                     for n, v in (("x0", x0), ("y0", y0), ("phi0", phi0)))
        self.seed = seed
        self.x0, self.y0, self.phi0 = pose
        self._build()
        return self.outputs()

    def outputs(self) -> dict[str, float | bool]:
        """Current outputs (right after construction/reset: the initial values)."""
        return dict(self._outputs)

    @property
    def time(self) -> float:
        """Simulated time [s], from the integer physics-step count."""
        return self._ticks / self.physics_rate

    def set_axle_torque(self, axle: int, torque: tuple[float, float, float]) -> None:
        """Hold an external torque (world frame) [N.m] on axle i's body at every
        physics step: a disturbance / calibration hook, not part of the FMU contract."""
        if isinstance(axle, bool) or axle not in range(1, self.n_axles + 1):
            raise ValueError(f"axle must be one of 1 .. {self.n_axles}, got {axle!r}")
        vec = tuple(_check_real(f"torque[{k}]", v) for k, v in enumerate(torque))
        if len(vec) != 3:
            raise ValueError(f"torque must have 3 components, got {torque!r}")
        link = self._axle_links[int(axle) - 1]
        if any(vec):
            self._external[link] = vec
        else:
            self._external.pop(link, None)

    def _substeps(self, dt: float) -> int:
        dt = _check_real("dt", dt)
        n = dt * self.physics_rate
        if dt <= 0 or round(n) < 1 or abs(n - round(n)) > 1e-6:
            raise ValueError(f"dt = {dt!r} s is not an integer number of physics steps at "
                             f"physics_rate = {self.physics_rate!r} Hz")
        return int(round(n))

    def step(self, dt: float, inputs: Mapping[str, float]) -> dict[str, float | bool]:
        """Advance by dt with the wheel torques held; return the outputs at t + dt."""
        n = self._substeps(dt)
        tau = list(self._tau)
        names = self.input_names
        for name, value in inputs.items():
            try:
                k = names.index(name)
            except ValueError:
                raise ValueError(f"unknown input {name!r}; inputs are {names}") from None
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"input {name} is {value!r}")
            tau[k] = float(value)
        self._tau = tau
        contact = self._contact
        # the contact law's Python reference (contact.native False) keeps the Python loop
        if _native_steps is not None and self.native_loop and (contact is None or contact.native):
            sensed, controlled, k, damp = self._step_joints()
            plan = None if contact is None else contact.native_plan()
            if self._capi_status is not None and self.c_api:
                dof, qi = self._dof_of, self._q_index
                _capi_steps(n, self._client, self._body, [qi[j] for j in sensed], [dof[j] for j in sensed],
                            [dof[j] for j in controlled], pb.TORQUE_CONTROL, pb.WORLD_FRAME, tau, k, damp,
                            self._motor_line, plan, self._external, self._capi_status)
            else:
                _native_steps(n, _PB_CALLS, self._body, self._client, sensed, controlled, pb.TORQUE_CONTROL,
                              pb.WORLD_FRAME, tau, k, damp, self._motor_line, plan, self._external)
        else:
            self._steps_python(n, tau)
        self._ticks += n
        self._outputs = self._measure() if self.n_axles == 2 else self._measure_chain()
        return dict(self._outputs)

    def _step_joints(self) -> tuple[list[int], list[int], tuple, tuple]:
        """(sensed, controlled, stiffness, damping) of a physics step: one
        getJointStates of the wheels' rates (for the motor line) and the frame joints
        (for the springs from Python); TORQUE_CONTROL of the wheels and those frame
        joints, set at every step since stepSimulation clears it (pitfall 5)."""
        wheels, frame = self._wheel_idx, self._frame_idx
        python_springs = self.model.springs == "python"
        sensed = (wheels if self._motor_line is not None else []) + (frame if python_springs else [])
        controlled = wheels + frame if python_springs else wheels
        k, damp = (self._k, self._c) if python_springs else ((), ())
        return sensed, controlled, k, damp

    def _steps_python(self, n: int, tau: list[float]) -> None:
        """n physics steps with the wheel torques tau held: the reference of
        plant/_contact.c steps, which runs the same calls with the same values
        (tests/plant/test_plant_native_loop.py)."""
        c, body = self._client, self._body
        sensed, controlled, k, damp = self._step_joints()
        external = list(self._external.items())
        contact = self._contact
        line = self._motor_line
        states = ()
        forces_of = joint_torques
        for _ in range(n):
            if sensed:
                states = pb.getJointStates(body, sensed, c)
            if contact is not None:
                # The ground's forces (and the held external torques, in the same call).
                resisting = contact.apply(self._external)
            else:
                resisting = None
                for link, torque in external:
                    pb.applyExternalTorque(body, link, torque, pb.WORLD_FRAME, physicsClientId=c)
            # The geared motors' torque-speed line and current limit (plant/motor.py)
            # less the ground's resisting torques, then the frame springs.
            forces = forces_of(states, tau, resisting, k, damp, line)
            pb.setJointMotorControlArray(body, controlled, pb.TORQUE_CONTROL, forces=forces,
                                         physicsClientId=c)
            pb.stepSimulation(c)

    # ------------------------------------------------------------------ sensing
    def _measure(self) -> dict[str, float | bool]:
        """The outputs now, once per control step.

        The operations and their order are those of the sensor models in
        plant/sensors.py (yaw_of, pair_pose_values, rotate, StrainGauges), of the encoder
        quantisation (tests/plant/plant_helpers.py encoder_angle) and
        of plant/collision.py, so every output keeps its bits; tests/plant/
        test_plant_measure_fast.py holds the plain version as its oracle. The speed
        comes from inlining them (axle_motion), computing each wheel offset once for
        the slip and the collision test, positional PyBullet arguments and skipping the collision test while the axles
        are provably apart.
        """
        c, body, d, r_w = self._client, self._body, self._d, self._r_w
        # Positional arguments, keyword parsing is a measurable share of each call:
        # (body, physicsClientId); getLinkState(body, link, computeLinkVelocity,
        # computeForwardKinematics, physicsClientId).
        if self._capi_status is not None and self.c_api:
            # the same numbers from one state request (plant/_contact.c measure_capi)
            p2, q2, v2, w2, ((p1, q1, v1, w1),), q, qdot = _capi_measure(
                c, body, (self._front,), self._sensed_q, self._sensed_u, self._capi_status)
        else:
            p2, q2 = pb.getBasePositionAndOrientation(body, c)
            v2, w2 = pb.getBaseVelocity(body, c)
            _, _, _, _, p1, q1, v1, w1 = pb.getLinkState(body, self._front, 1, 1, c)
            columns = zip(*pb.getJointStates(body, self._sensed_idx, c))
            q, qdot = next(columns), next(columns)       # joint positions, rates
        phi1, slip1l, slip1r, left1, right1 = axle_motion(q1, d, v1, w1, r_w, qdot[0], qdot[1])
        phi2, slip2l, slip2r, left2, right2 = axle_motion(q2, d, v2, w2, r_w, qdot[2], qdot[3])
        x_R, y_R, phi_R, gamma, off_tracking, psi1, psi2 = pair_pose_values(
            p1[0], p1[1], phi1, p2[0], p2[1], phi2)

        # A copy of the key template: every store below replaces a value, the dict is
        # never resized, and the key order is the contract's.
        out = self._out_template.copy()
        # encoder_angle, inlined: TWO_PI / cpr * floor(theta cpr / TWO_PI + phase).
        # Counts per radian of wheel turn, times the encoder scale r_w / r_e of the
        # effective rolling radius (1 where none is modelled: the same bits).
        cpr, phase = self._enc_counts, self._enc_phase
        pitch = TWO_PI / self.encoder_cpr
        out["axle1.theta_left"] = pitch * _floor(q[0] * cpr / TWO_PI + phase[0])
        out["axle1.theta_right"] = pitch * _floor(q[1] * cpr / TWO_PI + phase[1])
        out["axle2.theta_left"] = pitch * _floor(q[2] * cpr / TWO_PI + phase[2])
        out["axle2.theta_right"] = pitch * _floor(q[3] * cpr / TWO_PI + phase[3])
        names = self._strain_names
        if self.strain_noise > 0:
            strains = self._gauges.noisy_strains(self._bend_of(q), self.strain_noise,
                                                 self._noise_rng.standard_normal(len(names)).tolist())
        else:
            strains = self._gauges.strains(self._bend_of(q))
        if self._chain.active:
            strains = self._chain.apply(strains)
        out.update(zip(names, strains))
        out["axle1.x"] = p1[0]
        out["axle1.y"] = p1[1]
        out["axle1.phi"] = phi1
        out["axle2.x"] = p2[0]
        out["axle2.y"] = p2[1]
        out["axle2.phi"] = phi2
        out["x_R"] = x_R
        out["y_R"] = y_R
        out["phi_R"] = phi_R
        out["off_tracking"] = off_tracking
        out["axle1.slip_left"] = slip1l
        out["axle1.slip_right"] = slip1r
        out["axle2.slip_left"] = slip2l
        out["axle2.slip_right"] = slip2r

        if not self._collision:
            dx, dy, dz = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
            # Beyond clear_distance collides() is provably False (its proof); a nan
            # fails the comparison and takes the full test.
            if not dx * dx + dy * dy + dz * dz > self._clear_distance_sq:
                centres = [(p[0] + rx, p[1] + ry, p[2] + rz)
                           for p, (rx, ry, rz) in ((p1, left1), (p1, right1), (p2, left2), (p2, right2))]
                if self._geometry.collides(centres, (p1, q1), (p2, q2)):
                    self._collision = True
            if not self._collision and self.model.self_collision:
                self._collision = self._self_contact()
        rock_contacts = self._rock_contacts()
        out["collision"] = self._collision
        out["gamma"] = gamma
        out["axle1.psi"] = psi1
        out["axle2.psi"] = psi2
        out["frame_twist"] = sum(self._twist_of(q))
        out["rock_contacts"] = float(rock_contacts)
        out["rock_strike_steps"] = float(self._rock_strike_steps)
        return out

    def _measure_chain(self) -> dict[str, float | bool]:
        """The outputs now of a chain of N > 2 axles: the two-axle _measure's sensor
        models per axle and per frame, in loops, R and gamma from the end axles C_1
        and C_N, and the collision test of every pair of modules (neighbours: the
        two-axle test; others: any touch, plant/collision.py touches)."""
        c, body, d, r_w = self._client, self._body, self._d, self._r_w
        n = self.n_axles
        links = self._axle_links[:-1]
        if self._capi_status is not None and self.c_api:
            # the same numbers from one state request (plant/_contact.c measure_capi)
            p_n, q_n, v_n, w_n, poses, q, qdot = _capi_measure(c, body, links, self._sensed_q, self._sensed_u,
                                                               self._capi_status)
        else:
            poses = [(ls[4], ls[5], ls[6], ls[7]) for ls in pb.getLinkStates(body, links, 1, 1, c)]
            p_n, q_n = pb.getBasePositionAndOrientation(body, c)
            v_n, w_n = pb.getBaseVelocity(body, c)
            columns = zip(*pb.getJointStates(body, self._sensed_idx, c))
            q, qdot = next(columns), next(columns)       # joint positions, rates
        poses.append((p_n, q_n, v_n, w_n))
        motion = [axle_motion(qa, d, va, wa, r_w, qdot[2 * j], qdot[2 * j + 1])
                  for j, (pa, qa, va, wa) in enumerate(poses)]
        p1, pn = poses[0][0], poses[-1][0]
        x_R, y_R, phi_R, gamma, off_tracking, _, _ = pair_pose_values(
            p1[0], p1[1], motion[0][0], pn[0], pn[1], motion[-1][0])

        out = self._out_template.copy()
        cpr, phase = self._enc_counts, self._enc_phase
        pitch = TWO_PI / self.encoder_cpr
        for j in range(n):
            for side, k in (("left", 2 * j), ("right", 2 * j + 1)):
                out[f"axle{j + 1}.theta_{side}"] = pitch * _floor(q[k] * cpr / TWO_PI + phase[k])
        n_gauges = len(self.gauge_positions)
        noise = (self._noise_rng.standard_normal((n - 1) * n_gauges).tolist() if self.strain_noise > 0
                 else None)
        strains: list[float] = []
        for k, (bends, chain) in enumerate(zip(self._frame_bends, self._chains)):
            if noise is not None:
                frame = self._gauges.noisy_strains(bends(q), self.strain_noise,
                                                   noise[k * n_gauges:(k + 1) * n_gauges])
            else:
                frame = self._gauges.strains(bends(q))
            strains += chain.apply(frame) if chain.active else frame
        out.update(zip(self._strain_names, strains))
        for j, ((pa, _, _, _), (phi, slip_l, slip_r, _, _)) in enumerate(zip(poses, motion)):
            a = f"axle{j + 1}."
            out[a + "x"], out[a + "y"], out[a + "phi"] = pa[0], pa[1], phi
            out[a + "slip_left"], out[a + "slip_right"] = slip_l, slip_r
            psi = phi - phi_R
            out[a + "psi"] = psi if -_PI < psi <= _PI else wrap(psi)
        out["x_R"], out["y_R"], out["phi_R"], out["off_tracking"] = x_R, y_R, phi_R, off_tracking

        if not self._collision:
            self._collision = self._chain_collides(poses, motion)
            if not self._collision and self.model.self_collision:
                self._collision = self._self_contact()
        rock_contacts = self._rock_contacts()
        out["collision"] = self._collision
        out["gamma"] = gamma
        out["frame_twist"] = sum(self._twist_of(q))
        out["rock_contacts"] = float(rock_contacts)
        out["rock_strike_steps"] = float(self._rock_strike_steps)
        return out

    def _self_contact(self) -> bool:
        """Whether PyBullet's contact query finds a collision pair touching (self_collision)."""
        pairs = self._collision_pairs
        # (bodyA, bodyB, linkIndexA, linkIndexB, physicsClientId); -2: any link.
        return any((cp[3], cp[4]) in pairs
                   for cp in pb.getContactPoints(self._body, self._body, -2, -2, self._client))

    def _rock_contacts(self) -> int:
        """Robot-rock contact points now; counts the control step as a rock strike."""
        if self._rock_body is None:
            return 0
        rock_contacts = len(pb.getContactPoints(self._body, self._rock_body, -2, -2, self._client))
        if rock_contacts:
            self._rock_strike_steps += 1
        return rock_contacts

    def _chain_collides(self, poses: list, motion: list) -> bool:
        """Whether any two modules of the chain touch now: neighbours by the two-axle
        test (plant/collision.py collides), the others by touches; pairs whose axle
        origins are provably apart are skipped (clear_distance, apart_distance)."""
        geometry = self._geometry
        centres = [[(pa[0] + rx, pa[1] + ry, pa[2] + rz) for rx, ry, rz in (m[3], m[4])]
                   for (pa, _, _, _), m in zip(poses, motion)]
        n = len(poses)
        for i in range(n - 1):
            pi, qi = poses[i][0], poses[i][1]
            for j in range(i + 1, n):
                pj, qj = poses[j][0], poses[j][1]
                dx, dy, dz = pi[0] - pj[0], pi[1] - pj[1], pi[2] - pj[2]
                dist_sq = dx * dx + dy * dy + dz * dz
                if j == i + 1:
                    if not dist_sq > self._clear_distance_sq and geometry.collides(
                            centres[i] + centres[j], (pi, qi), (pj, qj)):
                        return True
                elif not dist_sq > self._apart_distance_sq and geometry.touches(
                        centres[i], (pi, qi), centres[j], (pj, qj)):
                    return True
        return False

    def wheel_gaps(self) -> tuple[float, float, float]:
        """Signed distances [m] of the collision geometry now (plant/collision.py):
        same-side wheels, cross wheels, a wheel to the other axle's box (of axles 1
        and 2, in a chain too)."""
        c, body = self._client, self._body
        if self.n_axles == 2:
            p2, q2 = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        else:
            p2, q2 = pb.getLinkState(body, self._axle_links[1], computeForwardKinematics=1,
                                     physicsClientId=c)[4:6]
        ls = pb.getLinkState(body, self._front, computeForwardKinematics=1, physicsClientId=c)
        axles = ((ls[4], ls[5]), (p2, q2))
        return self._geometry.gaps(_wheel_centres(axles, self._d), *axles)

    def wheel_contacts(self) -> list[dict[str, float]]:
        """The contact law's state of the last physics step per wheel (axle1 left,
        axle1 right, axle2 left, axle2 right): load W [N], sinkage z0 [m], slip s and
        s_y, drawbar pull and lateral force on the wheel [N], resisting torque [N.m].
        Empty when the terrain uses PyBullet's rigid contact."""
        if self._contact is None:
            return []
        keys = ("load", "sinkage", "slip", "slip_y", "drawbar_pull", "lateral_force", "torque")
        return [dict(zip(keys, w)) for w in self._contact.last]

    # ------------------------------------------------------------------ state
    def _config_key(self) -> tuple:
        # Rocks and bumps follow from the seed and the spawn pose they keep clear of.
        key = (self.terrain.name, self.seed, self.model, self.physics_rate, self.parameters,
               self._build_pose, self.surface, self.gauge_errors, self.carpet_rolling_radius_deficit)
        return key if self.n_axles == 2 else key + (self.n_axles,)

    def get_state(self) -> bytes:
        """Snapshot as plain data (plant/state.py, no pickle): the Bullet world
        (saveBullet bytes) plus the Python-side state (noise RNG, encoder phases,
        held inputs, latches, tick count)."""
        fd, path = tempfile.mkstemp(prefix="cfmmr_state_", suffix=".bullet")
        os.close(fd)
        try:
            pb.saveBullet(path, physicsClientId=self._client)
            with open(path, "rb") as f:
                world = f.read()
        finally:
            os.unlink(path)
        contact = None if self._contact is None else [list(part) for part in self._contact.get_state()]
        return plant_state.encode(_STATE_VERSION, {
            "config": repr(self._config_key()),
            "rng": self._noise_rng.bit_generator.state, "enc_phase": list(self._enc_phase),
            "ticks": self._ticks, "tau": list(self._tau),
            "external": [[link, list(vec)] for link, vec in self._external.items()],
            "collision": self._collision, "rock_strike_steps": self._rock_strike_steps,
            "x0": [self.x0, self.y0, self.phi0], "outputs": dict(self._outputs),
            "contact": contact, "gauge_chain": self._chain.get_state(),
            **({} if self.n_axles == 2 else {"gauge_chains": [ch.get_state() for ch in self._chains]}),
        }, world)

    def set_state(self, state: bytes) -> None:
        """Restore a snapshot of get_state(); stepping then continues bit-identically."""
        s, world = plant_state.decode(state, _STATE_VERSION)
        if s.get("config") != repr(self._config_key()):
            raise ValueError(f"state was taken from another plant configuration (terrain, seed, model, "
                             f"rates, start pose): {str(s.get('config'))[:120]}; this one is "
                             f"{repr(self._config_key())[:120]}")
        fd, path = tempfile.mkstemp(prefix="cfmmr_state_", suffix=".bullet")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(world)
            pb.restoreState(fileName=path, physicsClientId=self._client)
        finally:
            os.unlink(path)
        self._noise_rng.bit_generator.state = s["rng"]
        self._enc_phase = tuple(float(u) for u in s["enc_phase"])
        self._ticks = int(s["ticks"])
        self._tau = list(s["tau"])
        self._external = {int(link): tuple(vec) for link, vec in s["external"]}
        self._collision = bool(s["collision"])
        self._rock_strike_steps = int(s["rock_strike_steps"])
        self.x0, self.y0, self.phi0 = s["x0"]
        self._outputs = dict(s["outputs"])
        if self._contact is not None:
            self._contact.set_state(s["contact"])
        self._chain.set_state(s["gauge_chain"])
        for chain, chain_state in zip(self._chains[1:], s.get("gauge_chains", [])[1:]):
            chain.set_state(chain_state)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Hand the physics client and its world back for the next plant of this
        process (plant/physics_clients.py; one with a plugin is disconnected) and
        remove the generated URDF (idempotent)."""
        if self._client >= 0:
            client, self._client = self._client, -1
            if self._pd_plugin < 0:
                world, self._world = self._world, None
                physics_clients.give_back(client, world)
            else:
                try:
                    pb.disconnect(physicsClientId=client)
                except pb.error:
                    pass
        path = getattr(self, "_urdf_path", None)
        if path and os.path.exists(path):
            os.unlink(path)

    def __enter__(self) -> "CfmmrPlant":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
