"""KinematicController_<N>axles on its C core (components/c/cfmmr_naxle_kinematic.h).

The core's Params embed the two-axle ones (`params.k.<name>`) beside `n_axles`,
which the mapping file sets from the build's CF_N_AXLES (never from an FMU
state's parameters); axle j's inputs and outputs are
element j - 1 of the core's `axle[]` arrays (sized CFMMR_MAX_AXLES = 8).
"""
from __future__ import annotations

from functools import lru_cache

from ...cgen import NativeMapping, c_name
from .naxle_description import spec_for


def _member(name: str, region: str) -> str:
    if name.startswith("axle"):
        axle, field = name.split(".", 1)
        return f"{region}.axle[{int(axle[4:]) - 1}].{field}"
    return f"{region}.{c_name(name)}"


@lru_cache(maxsize=None)
def mapping_for(n_axles: int) -> NativeMapping:
    spec = spec_for(n_axles)
    fields = {v.name: f"params.k.{c_name(v.key)}" for v in spec.by_causality("parameter")}
    fields.update({v.name: _member(v.name, "inputs") for v in spec.by_causality("input")})
    fields.update({v.name: _member(v.name, "state.out") for v in spec.by_causality("output")})
    return NativeMapping(core="naxle_kinematic", model_source="kinematic_controller_naxle.c", fields=fields,
                         defines={"CF_N_AXLES": n_axles})
