"""FMI 2.0 co-simulation FMUs of the cores and the plant.

- fmus.contract: the interface contract (docs/interfaces.md) in code, one
  declarative description per FMU type in fmus/models/<type>/description.py;
- fmus.modeldescription: the conformant modelDescription.xml written from it;
- fmus.cmd_build (`cfmmr build`, ensure_built): the two backends (BACKENDS):
  - native (default for K, D, S): fmus/native/fmi2 (the one generic FMI 2.0 CS
    framework in C), fmus/native/models (per model, the calls into its C core of
    components/c), fmus.cgen (the C variable table generated from the contract),
    fmus.toolchain (gcc for linux64, mingw-w64 for win64), fmus.native_fmu;
  - python: fmus.runtime (the spec format, the one generic pythonfmu slave that
    maps variables onto a core of docs/core-api.md, the state format
    state_codec), fmus.native + fmus/native/cfmmr_shim.c (a shim that starts the
    build interpreter in hosts without Python), fmus.python_fmu.

Using the FMUs in other tools: docs/using-fmus.md.
"""
