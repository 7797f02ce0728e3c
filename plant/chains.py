"""The plant of N axles as one class per N, CfmmrPlant_2axles .. CfmmrPlant_8axles: the
cores of the generated plant FMUs (fmus/models/cfmmr_plant/description.py
plant_spec), whose slave builds its core from the FMU's parameters alone, so the
axle count lives in the class. Each is plant.CfmmrPlant with n_axles fixed.
"""
from __future__ import annotations

from typing import Any

from ..components.kinematic.arc import MAX_AXLES, check_axle_count
from .cfmmr_plant import CfmmrPlant


def chain_class(n_axles: int) -> type[CfmmrPlant]:
    """CfmmrPlant_<N>axles: CfmmrPlant(..., n_axles=N) under its FMU's name."""
    n = check_axle_count(n_axles)

    def __init__(self: CfmmrPlant, **kwargs: Any) -> None:
        if "n_axles" in kwargs:
            raise ValueError(f"CfmmrPlant_{n}axles has {n} axles; n_axles is not a parameter of it")
        CfmmrPlant.__init__(self, n_axles=n, **kwargs)

    name = f"CfmmrPlant_{n}axles"
    return type(name, (CfmmrPlant,), {"__init__": __init__, "__doc__": f"CfmmrPlant of {n} axles.",
                                      "__module__": __name__, "__qualname__": name})


for _n in range(2, MAX_AXLES + 1):
    globals()[f"CfmmrPlant_{_n}axles"] = chain_class(_n)
del _n
