"""FMI 3.0 co-simulation FMUs beside FMI 2.0 ones (importing them; exporting: fmus).

- `types`: the FMI 3.0 types, how they travel on the master's float64 bus, and
  the lossless connection rules (also across FMI versions);
- `validation`: the FMI 3.0 value and connection rules `cfmmr validate` and
  `Fmi3Slave` apply (types' ranges, enumeration items, arrays);
- `slave`: `Fmi3Slave`, the `orchestrator.slave.Slave` over fmpy's FMU3Slave;
- `opaque`: String and Binary values as tokens on the master's bus;
- the slave factory (FMI 2.0 or 3.0 slave by fmiVersion) is `orchestrator.open_slave`.

The modelDescription of either version (array elements as ``name[i,j]``
variables, feedthrough, interface checks) is read through
`orchestrator.model_view`. What is supported and refused, and why: docs/fmi3.md.
"""
