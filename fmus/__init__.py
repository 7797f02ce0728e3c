"""FMI 2.0 co-simulation FMUs of the cores and the plant.

- fmus.contract: the interface contract (docs/interfaces.md) in code, one
  declarative description per FMU type in fmus/models/<type>/description.py;
- fmus.modeldescription: the conformant modelDescription.xml written from it;
- fmus.runtime: what runs inside an FMU (the spec format and the one generic
  pythonfmu slave that maps variables onto a core of docs/core-api.md);
- fmus.native + fmus/native/cfmmr_shim.c: the FMU's binary, a shim that starts
  the build interpreter in hosts without Python and forwards to pythonfmu;
- fmus.build (`cfmmr build`, ensure_built) / fmus.builder: assembling the FMUs.

Using the FMUs in other tools: docs/using-fmus.md.
"""
