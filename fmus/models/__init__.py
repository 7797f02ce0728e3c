"""One folder per FMU type, each with a declarative `description.py` (SPEC: the
variables of docs/interfaces.md plus the ones this project adds, and the core
class). Nothing here is shipped inside the FMUs: the builder serializes SPEC."""
