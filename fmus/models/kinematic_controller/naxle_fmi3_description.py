"""KinematicController_Naxle FMU (tier K for N axles under FMI 3.0: one FMU for every N).

Contract: docs/interfaces.md, KinematicController_Naxle; docs/fmus.md. Core:
components.kinematic.KinematicController(n_axles=N). The variables of
KinematicController_<N>axles (naxle_description.py) with the per-axle ones as FMI
3.0 arrays whose dimension is the structural parameter `n_axles` (2 .. 8, set in
configuration mode): inputs axle.v_s, axle.omega_s, axle.phi_s and outputs axle.x_r
.. axle.omega_r_dot, element j being axle j. FMI 3.0 only (FMI 2.0 has no arrays).

In the contract each array is declared as its MAX_AXLES elements, `<name>[1]` ..
`<name>[8]`, consecutive value references (extra["arrays"]); the modelDescription
(fmus.modeldescription3) shows one array variable per name, with the first
element's value reference and a Dimension of n_axles, and the FMI 3.0 layer
(fmus/native/fmi3/framework.c, CF_ARRAYS) reads and writes its first n_axles
elements.
"""
from __future__ import annotations

from ....components.kinematic.arc import MAX_AXLES
from .._declare import inp, out, param
from ...runtime.spec import ModelSpec
from .naxle_description import spec_for

_N = spec_for(MAX_AXLES)
AXLE_INPUT_TEXT = {"v_s": ("m/s", "sensed linear velocity of each axle from its S (FB variant: axles 1 and N)"),
                   "omega_s": ("rad/s", "sensed angular velocity of each axle from its S (FB variant only)"),
                   "phi_s": ("rad", "sensed heading of each axle from its S (FB variant only)")}
AXLE_OUTPUT_TEXT = {"x_r": ("m", "reference position x of each axle on the arc (docs/naxle.md 2)"),
                    "y_r": ("m", "reference position y of each axle on the arc"),
                    "phi_r": ("rad", "reference heading of each axle, wrapped"),
                    "v_r": ("m/s", "reference linear velocity of each axle (N-axle eq. 12, docs/naxle.md 3)"),
                    "omega_r": ("rad/s", "reference angular velocity of each axle (N-axle eq. 12)"),
                    "v_r_dot": ("m/s2", "reference linear acceleration of each axle (backward difference)"),
                    "omega_r_dot": ("rad/s2", "reference angular acceleration of each axle (backward difference)")}


def _array(make, base: str, unit: str, text: str) -> list:
    return [make(f"{base}[{j}]", unit, f"{text}; element j is axle j = 1 .. n_axles (front to rear)")
            for j in range(1, MAX_AXLES + 1)]


SPEC = ModelSpec(
    name="KinematicController_Naxle",
    description="Tier K for N axles, 2 <= N <= 8, under FMI 3.0: the path-manifold kinematic controller of "
                "Zhu et al. (eqs. 10-12) with the frame on one constant-curvature arc (docs/naxle.md); the "
                "per-axle variables are arrays of the structural parameter n_axles",
    core="components.kinematic:KinematicController",
    step_size=_N.step_size,
    variables=(
        param("n_axles", "Integer", 3, "", "number of axles N (structural parameter: the arrays' dimension; "
              "set in configuration mode)", min=2, max=MAX_AXLES),
        *_N.by_causality("parameter"),
        *[v for v in _N.by_causality("input") if not v.name.startswith("axle")],
        *[v for q, (unit, text) in AXLE_INPUT_TEXT.items() for v in _array(inp, f"axle.{q}", unit, text)],
        *[v for v in _N.by_causality("output") if not v.name.startswith("axle")],
        *[v for q, (unit, text) in AXLE_OUTPUT_TEXT.items() for v in _array(out, f"axle.{q}", unit, text)],
    ),
    extra={"arrays": {f"axle.{q}": MAX_AXLES for q in (*AXLE_INPUT_TEXT, *AXLE_OUTPUT_TEXT)},
           "structural": "n_axles"},
)
