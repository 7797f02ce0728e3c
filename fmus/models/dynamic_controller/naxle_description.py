"""DynamicController_Naxle FMU (tier D of one axle of an N-axle chain, 2 <= N <= 8).

Contract: docs/interfaces.md, DynamicController_Naxle; docs/naxle.md 6. Core:
components.dynamic_naxle.NaxleDynamicController. The two-axle DynamicController's
variables (description.py) with `role` (front, inner, rear) in place of `axle` and
the pose of each neighbour (front_x, front_y, front_phi; rear_x, rear_y,
rear_phi) in place of x_n, y_n, phi_n. Every input is declared for every role; a
side without a neighbour (front for the front role, rear for the rear role) is not
read. Sampled-data, as the two-axle FMU: no direct feedthrough.
"""
from __future__ import annotations

from dataclasses import replace

from ....components.roles import ROLES
from .._declare import inp, param
from ...runtime.spec import ModelSpec
from .description import SPEC as TWO_AXLE

_SIDE = {"front": "the front neighbour's (axle j - 1; not read by the front role)",
         "rear": "the rear neighbour's (axle j + 1; not read by the rear role)"}
_ROLE_DEFAULT = "the role's module from the parameter set (front: axle 1's, inner: axle 1's, rear: axle 2's)"


def _neighbours() -> list:
    return [inp(f"{side}_{q}", unit, f"{_SIDE[side]} estimated {what} (for F_K)")
            for side in ("front", "rear")
            for q, unit, what in (("x", "m", "position x"), ("y", "m", "position y"), ("phi", "rad", "heading"))]


def _own(v):
    """A two-axle variable as the N-axle FMU declares it."""
    if v.name == "m_hat":
        return replace(v, description=f"NR nominal axle mass; 0 = {_ROLE_DEFAULT}")
    if v.name == "I_hat":
        return replace(v, description=f"NR nominal yaw inertia; 0 = {_ROLE_DEFAULT}")
    if v.name == "F_K_norm":
        return replace(v, description="Euclidean norm of the wrench (F_X, F_Y, M_z) of every segment joined "
                                      "to this axle, summed at C_j (docs/naxle.md 6), mixed units")
    if v.name == "frame_length":
        return replace(v, description="arc length L of one frame segment for F_K")
    return v


_PARAMS = [_own(v) for v in TWO_AXLE.by_causality("parameter") if v.name != "axle"]
_INPUTS = [v for v in TWO_AXLE.by_causality("input") if v.name not in ("x_n", "y_n", "phi_n")]

SPEC = ModelSpec(
    name="DynamicController_Naxle",
    description="Tier D of one axle of an N-axle CFMMR chain (docs/naxle.md 6): the robust dynamic "
                "controller of Zhu et al. (eqs. 13-20) with the frame wrench of its one or two segments",
    core="components.dynamic_naxle:NaxleDynamicController",
    step_size=TWO_AXLE.step_size,
    variables=(
        param("role", "String", "front", "",
              "place of this axle in the chain, one of: front (axle 1), inner (axles 2..N-1), rear (axle N)",
              allowed=ROLES),
        *_PARAMS,
        *_INPUTS,
        *_neighbours(),
        *map(_own, TWO_AXLE.by_causality("output")),
    ),
)
