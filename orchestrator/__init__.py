"""Scenario files, system graph, fixed-step master over any FMI 2.0 CS FMU,
results, metrics of the paper's Table I, plots, SSP import/export, campaigns
and the `cfmmr` command line."""
