"""SensorFusion_Naxle on its C core (components/c/cfmmr_naxle_fusion.h).

The core's Params embed the two-axle ones (`params.s.<name>`), beside `role`,
which the mapping file parses; `<side>_strainJ` is element J-1 of the core's
`<side>_strain` array; the constants are the two-axle FMU's (native.py), under
`s.`; CF_N_STRAIN_INPUTS is the number of strain inputs per side.
"""
from __future__ import annotations

from ...cgen import NativeMapping, c_name
from .naxle_description import SPEC, _N_GAUGES
from .native import NATIVE as TWO_AXLE

_fields = {v.name: f"params.s.{c_name(v.key)}" for v in SPEC.by_causality("parameter") if v.type != "String"}
_fields.update({f"{side}_strain{j + 1}": f"inputs.{side}_strain[{j}]"
                for side in ("front", "rear") for j in range(_N_GAUGES)})
NATIVE = NativeMapping(
    core="naxle_fusion",
    model_source="sensor_fusion_naxle.c",
    fields=_fields,
    defines={"CF_N_STRAIN_INPUTS": _N_GAUGES},
    constants={f"s.{path}": value for path, value in TWO_AXLE.constants.items()},
)
