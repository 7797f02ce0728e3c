"""Other co-simulation engines that run our scenarios and write the same results folder.

- `orchestrator.engines.libcosim`: libcosim (Open Simulation Platform) through
  libcosimpy, from the scenario exported as SSP 1.0 (orchestrator.ssp).
"""
