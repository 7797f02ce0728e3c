"""DynamicController_Naxle on its C core (components/c/cfmmr_naxle_dynamic.h).

The core's Params embed the two-axle ones (`params.d.<name>`), beside `role`,
which the mapping file parses from its String slot; m_hat = I_hat = 0 resolve to
the role's module (the defines), as components/roles.py two_axle_index says.
"""
from __future__ import annotations

from ....components.parameters import DEFAULT as P
from ...cgen import NativeMapping, c_name
from .naxle_description import SPEC

NATIVE = NativeMapping(
    core="naxle_dynamic",
    model_source="dynamic_controller_naxle.c",
    fields={v.name: f"params.d.{c_name(v.key)}" for v in SPEC.by_causality("parameter")
            if v.type != "String"},
    defines={"CF_AXLE1_MASS": P.inertia.axle_mass(1), "CF_AXLE2_MASS": P.inertia.axle_mass(2),
             "CF_AXLE1_INERTIA": P.inertia.axle_inertia(1), "CF_AXLE2_INERTIA": P.inertia.axle_inertia(2)},
)
