"""FMI 2.0 co-simulation wrappers of the cores and the plant, the interface
contract (docs/interfaces.md) declared once in code, and the FMU builder that
emits conformant modelDescription files and a host-independent native binary."""
