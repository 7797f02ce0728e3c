"""URDF generator of the CFMMR multibody (docs/plant-pybullet.md 1-2, pitfalls 1-3).

Tree: rear axle (base, C2) -> 2 wheels, and the compliant frame as N rigid segments
with bending joints (z) at the N + 1 nodes and an optional torsion joint (x) at
s = L/2, ending in the front axle (C1) -> 2 wheels. The ground contacts close the
loop, so the tree itself has none. A chain of n_axles modules repeats it from the
rear: axle n (base) -> frame n - 1 -> axle n - 1 -> ... -> frame 1 -> axle 1, frame
k joining axle k + 1 (its rear clamp) to axle k (its front clamp); for two axles
the text is the two-axle tree's, name for name.

Stiffness of the inscribed-chord lumped frame (docs/plant-pybullet.md 2): k = EI / dL at the
inner nodes and 2 EI / dL at the two clamps, so the series compliance is exactly
L / EI (end rotation M L / EI under a pure moment M, docs/algorithms.md 2.2); torsion
k = GJ / L. The springs are applied by the plant, not by the URDF (link and joint
damping are 0 here).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..components.parameters import Parameters
from ..components.roles import role_of_axle, two_axle_index
from .model import PlantModel

# A massless link would make PyBullet drop the joint; this one only separates a
# bending and a torsion joint at the same node and carries no physical inertia.
_TINY_MASS = 1e-4
_TINY_INERTIA = 1e-9


@dataclass(frozen=True)
class FrameJoint:
    """One elastic frame joint: its URDF name, kind, arc position and stiffness."""

    name: str
    kind: str          # "bend" (about z) or "twist" (about x)
    s: float           # arc position from the rear clamp [m]
    stiffness: float   # [N.m/rad]


@dataclass(frozen=True)
class RobotLayout:
    """What the plant needs to know about the generated tree."""

    urdf: str
    frame_joints: tuple[FrameJoint, ...]      # every frame's, frame 1 first, each rear -> front
    wheel_joints: tuple[str, ...]             # axle1 left, axle1 right, axle2 left, ... (front first)
    front_axle_link: str
    wheel_links: tuple[str, ...]
    segment_length: float                     # dL = L / N [m]
    # per frame k = 1 .. n_axles - 1, its joints rear -> front; the axle links
    # axle1 .. axle(n-1) (the rear axle is the base)
    frames: tuple[tuple[FrameJoint, ...], ...] = ()
    axle_links: tuple[str, ...] = ()


def _inertia(ixx: float, iyy: float, izz: float) -> str:
    return (f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" '
            f'izz="{izz!r}"/>')


def wheel_inertia(p: Parameters) -> tuple[float, float]:
    """(spin, diametral) inertia of a wheel [kg.m^2].

    The spin inertia is J_w (it includes the reflected gearmotor rotor, pitfall 9).
    The diametral inertia is the solid disc's, raised to J_w / 2 if needed so the
    tensor keeps the triangle inequality (pitfall 2: PyBullet silently zeroes it).
    """
    m, r, w = p.inertia.wheel_mass, p.geometry.wheel_radius, p.geometry.wheel_width
    diametral = max(m * (3.0 * r * r + w * w) / 12.0, p.inertia.J_w / 2.0)
    return p.inertia.J_w, diametral


def axle_body_inertia(p: Parameters, axle: int) -> tuple[float, float, float, float]:
    """(mass, Ixx, Iyy, Izz) of axle i's body without its wheels, about C_i.

    The module's yaw inertia about C_i is I_i (parameters.Inertia) including the two
    wheels; the body gets the remainder. Its tensor is a box tensor scaled uniformly
    to that yaw value, so it satisfies the triangle inequality (pitfall 2).
    """
    g = p.geometry
    mass = p.inertia.axle_mass(axle) - 2.0 * p.inertia.wheel_mass
    _, wheel_diam = wheel_inertia(p)
    izz = p.inertia.axle_inertia(axle) - 2.0 * (p.inertia.wheel_mass * g.half_axle_length ** 2
                                                + wheel_diam)
    if mass <= 0 or izz <= 0:
        raise ValueError(f"axle {axle}: mass {mass!r} kg / yaw inertia {izz!r} kg.m^2 left for the "
                         "body after the wheels is not positive; check Inertia.m/I/wheel_mass")
    lx, ly, lz = g.body_length, body_width(p), g.body_height
    box = (ly * ly + lz * lz, lx * lx + lz * lz, lx * lx + ly * ly)
    scale = izz / box[2]
    return mass, box[0] * scale, box[1] * scale, izz


def body_width(p: Parameters) -> float:
    """Axle body width along y: it ends one wheel width inside the wheel centres."""
    return 2.0 * (p.geometry.half_axle_length - p.geometry.wheel_width)


def frame_joints(p: Parameters, model: PlantModel) -> tuple[FrameJoint, ...]:
    """The elastic joints, ordered rear -> front (docs/plant-pybullet.md 2)."""
    n = model.n_segments
    length = p.geometry.frame_length
    dl = length / n
    ei, gj = p.frame.EI, p.frame.GJ
    joints = []
    for j in range(n + 1):
        k = 2.0 * ei / dl if j in (0, n) else ei / dl
        joints.append(FrameJoint(f"bend{j}", "bend", j * dl, k))
    if model.torsion == "center":
        twist = FrameJoint("twist", "twist", length / 2.0, gj / length)
        # After the bending joint of the same node, if there is one (N even).
        index = next(i for i, fj in enumerate(joints) if fj.s > twist.s - 1e-12 * length)
        if abs(joints[index].s - twist.s) <= 1e-12 * length:
            index += 1
        joints.insert(index, twist)
    return tuple(joints)


def build_urdf(p: Parameters, model: PlantModel, n_axles: int = 2) -> RobotLayout:
    """Generate the URDF text, one element per line (pitfall 3), of n_axles modules
    (axle j's body takes the two-axle module its role maps to, components/roles.py)."""
    g, fr = p.geometry, p.frame
    r_w, d = g.wheel_radius, g.half_axle_length
    # Axle body box centre relative to C_i, which sits at wheel-axis height.
    body_z = g.ground_clearance + g.body_height / 2.0 - r_w
    width = body_width(p)
    lines = ['<?xml version="1.0"?>', '<robot name="cfmmr">']

    def axle_link(name: str, axle: int) -> None:
        mass, ixx, iyy, izz = axle_body_inertia(p, two_axle_index(role_of_axle(axle, n_axles)))
        box = f'<box size="{g.body_length!r} {width!r} {g.body_height!r}"/>'
        lines.extend([
            f'<link name="{name}">',
            '<inertial>',
            '<origin xyz="0 0 0" rpy="0 0 0"/>',
            f'<mass value="{mass!r}"/>',
            _inertia(ixx, iyy, izz),
            '</inertial>',
            '<visual>',
            f'<origin xyz="0 0 {body_z!r}" rpy="0 0 0"/>',
            f'<geometry>{box}</geometry>',
            '</visual>',
            '<collision>',
            f'<origin xyz="0 0 {body_z!r}" rpy="0 0 0"/>',
            f'<geometry>{box}</geometry>',
            '</collision>',
            '</link>',
        ])

    spin, diam = wheel_inertia(p)

    def wheel(axle_name: str, side: str, y: float) -> tuple[str, str]:
        link, joint = f"{axle_name}_wheel_{side}", f"{axle_name}_{side}"
        lines.extend([
            f'<link name="{link}">',
            '<inertial>',
            '<origin xyz="0 0 0" rpy="0 0 0"/>',
            f'<mass value="{p.inertia.wheel_mass!r}"/>',
            _inertia(diam, spin, diam),
            '</inertial>',
            '<visual>',
            '<origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>',
            f'<geometry><cylinder radius="{r_w!r}" length="{g.wheel_width!r}"/></geometry>',
            '</visual>',
            '<collision>',
            '<origin xyz="0 0 0" rpy="0 0 0"/>',
            # Sphere, not cylinder: 2.5-3x cheaper and slip-free rolling (pitfall 12).
            f'<geometry><sphere radius="{r_w!r}"/></geometry>',
            '</collision>',
            '</link>',
            f'<joint name="{joint}" type="continuous">',
            f'<parent link="{axle_name}"/>',
            f'<child link="{link}"/>',
            f'<origin xyz="0 {y!r} 0" rpy="0 0 0"/>',
            # +y spin rolls the wheel towards +x: positive torque drives forward.
            '<axis xyz="0 1 0"/>',
            '<dynamics damping="0" friction="0"/>',
            '</joint>',
        ])
        return joint, link

    axle_link(f"axle{n_axles}", n_axles)
    wheels = {n_axles: [wheel(f"axle{n_axles}", "left", d), wheel(f"axle{n_axles}", "right", -d)]}

    joints = frame_joints(p, model)
    n = model.n_segments
    dl = g.frame_length / n
    seg_mass_per_m = fr.density * fr.height * fr.thickness
    frames: dict[int, tuple[FrameJoint, ...]] = {}
    for frame in range(n_axles - 1, 0, -1):
        # Frame k's joints and links carry a "frame<k>_" prefix beyond two axles
        # (two axles keep their names: bend0, seg_bend0, ...).
        prefix = "" if n_axles == 2 else f"frame{frame}_"
        named = tuple(FrameJoint(prefix + fj.name, fj.kind, fj.s, fj.stiffness) for fj in joints)
        frames[frame] = named
        parent, parent_s = f"axle{frame + 1}", 0.0
        for index, fj in enumerate(named):
            last = index == len(named) - 1
            next_s = None if last else named[index + 1].s
            if last:
                child = f"axle{frame}"
            else:
                child = f"seg_{fj.name}"
            lines.extend([
                f'<joint name="{fj.name}" type="continuous">',
                f'<parent link="{parent}"/>',
                f'<child link="{child}"/>',
                f'<origin xyz="{fj.s - parent_s!r} 0 0" rpy="0 0 0"/>',
                '<axis xyz="0 0 1"/>' if fj.kind == "bend" else '<axis xyz="1 0 0"/>',
                '<dynamics damping="0" friction="0"/>',
                '</joint>',
            ])
            if last:
                axle_link(f"axle{frame}", frame)
            else:
                span = next_s - fj.s
                if span <= 1e-12 * g.frame_length:
                    mass, ixx, iyy, izz, cx = _TINY_MASS, _TINY_INERTIA, _TINY_INERTIA, _TINY_INERTIA, 0.0
                else:
                    # Strip piece of length span: b vertical, t horizontal (docs/plant-pybullet.md 2).
                    mass = seg_mass_per_m * span
                    s2 = model.inertia_scale
                    ixx = s2 * mass * (fr.height ** 2 + fr.thickness ** 2) / 12.0
                    iyy = s2 * mass * (span ** 2 + fr.height ** 2) / 12.0
                    izz = s2 * mass * (span ** 2 + fr.thickness ** 2) / 12.0
                    cx = span / 2.0
                lines.extend([
                    f'<link name="{child}">',
                    '<inertial>',
                    f'<origin xyz="{cx!r} 0 0" rpy="0 0 0"/>',
                    f'<mass value="{mass!r}"/>',
                    _inertia(ixx, iyy, izz),
                    '</inertial>',
                    '</link>',
                ])
            parent, parent_s = child, fj.s
        wheels[frame] = [wheel(f"axle{frame}", "left", d), wheel(f"axle{frame}", "right", -d)]
    lines.append('</robot>')
    ordered = tuple(frames[k] for k in range(1, n_axles))
    return RobotLayout(
        urdf="\n".join(lines) + "\n",
        frame_joints=tuple(fj for frame in ordered for fj in frame),
        wheel_joints=tuple(w[0] for j in range(1, n_axles + 1) for w in wheels[j]),
        front_axle_link="axle1",
        wheel_links=tuple(w[1] for j in range(1, n_axles + 1) for w in wheels[j]),
        segment_length=dl,
        frames=ordered,
        axle_links=tuple(f"axle{j}" for j in range(1, n_axles)),
    )
