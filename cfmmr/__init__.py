"""cfmmr: FMI co-simulation components for the two-axle Compliant Framed wheeled
Modular Mobile Robot (CFMMR) of Zhu, Kim, Merrell & Minor.

One import package over the project's top-level folders (pyproject.toml maps them):

- cfmmr.components:   pure algorithm cores K, D, S, the frame model, the parameter set
- cfmmr.fmus:         the FMU contract, wrappers and builder
- cfmmr.plant:        the PyBullet plant
- cfmmr.orchestrator: scenarios, master algorithm, results, campaigns, CLI
- cfmmr.hil:          CAN gateway, drive profiles, safety chain, emulated drives
- cfmmr.scenarios:    the packaged scenario files (``builtin:table1/test3``)
- cfmmr.extras:       the optional extras ([dask], [libcosim], [plot]) and the one check of each

Code inside the package imports its siblings relatively, so that an FMU can carry
it under a name of its own (see cfmmr.fmus.python_fmu) without meeting another copy.
"""
from __future__ import annotations

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("cfmmr")
except _metadata.PackageNotFoundError:  # a copy carried inside an FMU
    __version__ = "0+unknown"
