"""ctypes binding of the C99 cores (components/c): build, load, call.

The C cores are the native twins of the Python cores (components/c/README.md);
this module compiles them into a shared library with the system C compiler and
mirrors their structs as ctypes Structures generated from the headers, so that
the structs are declared once (in C). Used by the differential conformance
tests (tests/components/test_native_*.py) and bench/bench_components.py.

    lib = load(compile_library(tmp_dir))
    p = lib.KinematicParams(k1=0.2, ...)
    s = lib.KinematicState()
    lib.check(lib.cfmmr_kinematic_init(byref(s), byref(p), lib.err, len(lib.err)))
"""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = ["SOURCE_DIR", "SOURCES", "HEADERS", "NAXLE_TIERS", "NativeError", "compiler",
           "compile_library", "load", "NativeCores", "params_from_core", "naxle_params_from_core",
           "columns", "contract_name", "parse_headers"]

SOURCE_DIR = Path(__file__).with_name("c")
SOURCES = ("cfmmr_common.c", "cfmmr_decimal.c", "cfmmr_frame.c", "cfmmr_kinematic.c", "cfmmr_dynamic.c",
           "cfmmr_fusion.c", "cfmmr_naxle_kinematic.c", "cfmmr_naxle_dynamic.c",
           "cfmmr_naxle_fusion.c")
HEADERS = ("cfmmr_common.h", "cfmmr_frame.h", "cfmmr_kinematic.h", "cfmmr_dynamic.h",
           "cfmmr_fusion.h", "cfmmr_naxle.h", "cfmmr_naxle_kinematic.h", "cfmmr_naxle_dynamic.h",
           "cfmmr_naxle_fusion.h")
#: the N-axle cores (cfmmr_naxle_<tier>.h): their tiers and struct prefixes
NAXLE_TIERS = {"kinematic": "NaxleKinematic", "dynamic": "NaxleDynamic", "fusion": "NaxleFusion"}
# -ffp-contract=off: no fused multiply-add, so that the C cores round like the Python
# cores (one rounding per operation; components/c/README.md).
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-ffp-contract=off")


class NativeError(ValueError):
    """A C core returned an error code; the message is the core's."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def compiler() -> str | None:
    """The C compiler to use (cc, gcc or clang on PATH), or None."""
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def compile_library(out_dir: Path, cc: str | None = None) -> Path:
    """Compile the C cores into out_dir/libcfmmr_cores.so; returns its path."""
    cc = cc or compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc, gcc or clang) on PATH")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / ("cfmmr_cores.dll" if sys.platform == "win32" else "libcfmmr_cores.so")
    cmd = [cc, *CFLAGS, "-shared", "-fPIC", "-o", str(lib),
           *(str(SOURCE_DIR / s) for s in SOURCES), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or done.stderr.strip():
        raise RuntimeError(f"compiling the C cores failed or warned:\n{' '.join(cmd)}\n"
                           f"{done.stderr}")
    return lib


# ------------------------------------------------------------------ header parsing

_TYPEDEF = re.compile(r"typedef\s+struct\s*\{(.*?)\}\s*(\w+)\s*;", re.S)
_DEFINE = re.compile(r"^#define\s+(CFMMR_\w+)\s+(\S+)", re.M)
_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_SCALARS = {"double": ctypes.c_double, "int": ctypes.c_int}


def parse_headers() -> tuple[dict[str, int], list[tuple[str, list[tuple[str, str, tuple]]]]]:
    """(#define constants, [(struct name, [(field, C type, array dims)])]) of the
    headers, in declaration order: the one description of the structs, for the
    ctypes mirrors here and for generated mappings (e.g. FMI value references ->
    struct fields, contract names by contract_name())."""
    defines: dict[str, int] = {}
    structs: list[tuple[str, list[tuple[str, str, tuple]]]] = []
    for h in HEADERS:
        text = (SOURCE_DIR / h).read_text()
        for name, value in _DEFINE.findall(text):
            try:
                defines[name] = int(value)
            except ValueError:
                pass
        for body, name in _TYPEDEF.findall(_COMMENT.sub("", text)):
            fields = []
            for decl in body.split(";"):
                decl = decl.strip()
                if not decl:
                    continue
                ctype, rest = decl.split(None, 1)
                for item in rest.split(","):
                    item = item.strip()
                    fname = re.match(r"\w+", item).group(0)
                    dims = tuple(eval(d, {"__builtins__": {}}, defines)    # noqa: S307
                                 for d in re.findall(r"\[([^\]]+)\]", item))
                    fields.append((fname, ctype, dims))
            structs.append((name, fields))
    return defines, structs


class NativeCores:
    """The loaded library: Structures named after the C types without the Cfmmr
    prefix (KinematicParams, FusionState, ...), the functions, and helpers."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.dll = ctypes.CDLL(str(path))
        self.defines, structs = parse_headers()
        self.types: dict[str, type] = {}
        for cname, fields in structs:
            cfields = []
            for fname, ctype, dims in fields:
                t: Any = _SCALARS.get(ctype) or self.types[ctype[len("Cfmmr"):]]
                for d in reversed(dims):
                    t = t * d
                cfields.append((fname, t))
            short = cname[len("Cfmmr"):]
            self.types[short] = type(short, (ctypes.Structure,), {"_fields_": cfields})
            setattr(self, short, self.types[short])
        self.err = ctypes.create_string_buffer(512)
        P = ctypes.POINTER
        c_int, c_double, c_char_p, c_size_t = ctypes.c_int, ctypes.c_double, ctypes.c_char_p, \
            ctypes.c_size_t
        for tier in ("kinematic", "dynamic", "fusion"):
            T = tier.capitalize()
            S, Pr, I, O = (P(self.types[T + k]) for k in ("State", "Params", "Inputs", "Outputs"))
            f = getattr(self.dll, f"cfmmr_{tier}_init")
            f.argtypes, f.restype = [S, Pr, c_char_p, c_size_t], c_int
            f = getattr(self.dll, f"cfmmr_{tier}_step")
            f.argtypes, f.restype = [S, Pr, I, c_double, O, c_char_p, c_size_t], c_int
            f = getattr(self.dll, f"cfmmr_{tier}_outputs")
            f.argtypes, f.restype = [S, O], None
        for tier, T in NAXLE_TIERS.items():
            out = self.types["DynamicOutputs" if tier == "dynamic" else T + "Outputs"]
            S, Pr, I, O = (P(t) for t in (self.types[T + "State"], self.types[T + "Params"],
                                          self.types[T + "Inputs"], out))
            f = getattr(self.dll, f"cfmmr_naxle_{tier}_init")
            f.argtypes, f.restype = [S, Pr, c_char_p, c_size_t], c_int
            f = getattr(self.dll, f"cfmmr_naxle_{tier}_step")
            f.argtypes, f.restype = [S, Pr, I, c_double, O, c_char_p, c_size_t], c_int
            f = getattr(self.dll, f"cfmmr_naxle_{tier}_outputs")
            f.argtypes, f.restype = [S, O], None
        f = self.dll.cfmmr_naxle_kinematic_evaluate
        f.argtypes = [P(self.NaxleKinematicState), P(self.NaxleKinematicParams),
                      P(self.NaxleKinematicInputs), P(self.NaxleKinematicOutputs), c_char_p,
                      c_size_t]
        f.restype = c_int
        f = self.dll.cfmmr_naxle_axle_offsets
        f.argtypes, f.restype = [c_double, c_int, c_double, P(c_double)], None
        f = self.dll.cfmmr_kinematic_evaluate
        f.argtypes = [P(self.KinematicState), P(self.KinematicParams), P(self.KinematicInputs),
                      P(self.KinematicOutputs), c_char_p, c_size_t]
        f.restype = c_int
        self.dll.cfmmr_wrap_angle.argtypes, self.dll.cfmmr_wrap_angle.restype = [c_double], c_double
        f = self.dll.cfmmr_fusion_bias_factors
        f.argtypes = [ctypes.c_uint, c_double, c_double, P(c_double), P(c_double), P(c_double)]
        f.restype = None
        f = self.dll.cfmmr_fusion_parse_gauge_positions
        f.argtypes, f.restype = [c_char_p, P(self.FusionParams), c_char_p, c_size_t], c_int
        f = self.dll.cfmmr_frame_fast_wrench_p
        f.argtypes = [c_double] * 6 + [P(c_double)] * 3
        f.restype = None

    def call(self, name: str, *args: Any) -> None:
        """Call cfmmr_<name>(*args, err, nerr); NativeError with the core's message on failure."""
        code = getattr(self.dll, f"cfmmr_{name}")(*args, self.err, len(self.err))
        if code != 0:
            raise NativeError(code, self.err.value.decode())

    @staticmethod
    def as_dict(struct: ctypes.Structure) -> dict[str, Any]:
        """Scalar fields of a Structure by name."""
        return {name: getattr(struct, name) for name, _ in struct._fields_}


def contract_name(field: str) -> str:
    """C struct field -> contract variable name (axle1_v_s -> axle1.v_s)."""
    for axle in ("axle1_", "axle2_"):
        if field.startswith(axle):
            return axle[:-1] + "." + field[len(axle):]
    return field


def columns(struct: type) -> list[str]:
    """Contract names of the doubles of an Inputs/Outputs struct, in memory order: an
    array of doubles is numbered from 1 (strain[j] -> strain{j+1}, front_strain[j]
    -> front_strain{j+1}), an array of structs too (axle[j].v_s -> axle{j+1}.v_s).
    One float64 array row is one struct."""
    names = []
    for field, ctype in struct._fields_:
        if issubclass(ctype, ctypes.Array):
            inner = ctype._type_
            if issubclass(inner, ctypes.Structure):
                names += [f"{field}{j + 1}.{sub}" for j in range(ctype._length_)
                          for sub in columns(inner)]
            elif inner is ctypes.c_double:
                names += [f"{field}{j + 1}" for j in range(ctype._length_)]
            else:
                raise TypeError(f"{struct.__name__}.{field} is not an array of doubles")
        else:
            if ctype is not ctypes.c_double:
                raise TypeError(f"{struct.__name__}.{field} is not a double")
            names.append(contract_name(field))
    return names


def params_from_core(lib: NativeCores, core: Any, parameters: Any = None) -> ctypes.Structure:
    """The C Params struct of a constructed Python core (KinematicController,
    DynamicController or SensorFusion): the same resolved values. `parameters` is
    the Parameters set the SensorFusion core was built from (default DEFAULT)."""
    from .dynamic import DynamicController
    from .fusion import SensorFusion
    from .kinematic import KinematicController
    from .parameters import DEFAULT
    if isinstance(core, KinematicController):
        p = lib.KinematicParams()
        for name, _ in p._fields_:
            setattr(p, name, getattr(core, name))
        return p
    if isinstance(core, DynamicController):
        p = lib.DynamicParams()
        for name, _ in p._fields_:
            if name == "frame_model":
                p.frame_model = lib.defines["CFMMR_FRAME_MODEL_" + core.frame_model.upper()]
            else:
                setattr(p, name, getattr(core, name))
        return p
    if isinstance(core, SensorFusion):
        sens = (parameters or DEFAULT).sensing
        p = lib.FusionParams()
        for name in ("axle", "cooperative", "wheel_radius", "half_axle_length", "encoder_cpr",
                     "frame_length", "frame_thickness", "x0", "y0", "phi0", "bias_seed"):
            setattr(p, name, getattr(core, name))
        p.n_gauges = len(core.gauge_positions)
        for j, u in enumerate(core.gauge_positions):
            p.gauge_positions[j] = u
        p.strain_fit_degree = core.rps.fit_degree
        p.ci_form = lib.defines["CFMMR_CI_" + core.ci_form.upper()]
        for name in ("sigma_a", "sigma_alpha", "k_s", "k_phi", "k_sphi", "sigma_enc",
                     "strain_noise", "wheel_radius_bias", "half_axle_bias", "ekf_q_floor",
                     "ci_tolerance"):
            setattr(p, name, getattr(sens, name))
        for j, v in enumerate(sens.rps_model_sigma):
            p.rps_model_sigma[j] = v
        for j, v in enumerate(sens.ekf_initial_variance):
            p.ekf_initial_variance[j] = v
        return p
    raise TypeError(f"not a core: {core!r}")


def naxle_params_from_core(lib: NativeCores, core: Any, parameters: Any = None) -> ctypes.Structure:
    """The C Params struct of the N-axle twin (cfmmr_naxle_<tier>.h) of a constructed Python
    core: KinematicController (any n_axles), NaxleDynamicController or
    NaxleSensorFusion; the embedded two-axle Params as params_from_core gives them."""
    from .dynamic_naxle import NaxleDynamicController
    from .fusion.naxle import NaxleSensorFusion
    from .kinematic import KinematicController
    if isinstance(core, KinematicController):
        return lib.NaxleKinematicParams(k=params_from_core(lib, core), n_axles=core.n_axles,
                                        start_straight=int(core.start_straight),
                                        inner_heading_max=core.inner_heading_max)
    role = lib.defines.get("CFMMR_ROLE_" + str(getattr(core, "role", "")).upper())
    if isinstance(core, NaxleDynamicController):
        return lib.NaxleDynamicParams(role=role, d=params_from_core(lib, core))
    if isinstance(core, NaxleSensorFusion):
        return lib.NaxleFusionParams(role=role, s=params_from_core(lib, core, parameters))
    raise TypeError(f"not an N-axle core: {core!r}")


def load(path: Path) -> NativeCores:
    """Load a library built by compile_library."""
    return NativeCores(path)
