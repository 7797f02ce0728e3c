"""KinematicController_Naxle (FMI 3.0): one K for every N, with the structural
parameter n_axles (UInt64, set in configuration mode) and the per-axle variables as
arrays of that dimension (docs/fmus.md). Independent reference: the FMI 2.0 FMU
KinematicController_<N>axles of the same N (the same C core, scalars, through the
FMI 2.0 layer) on the same seeded inputs, bit for bit, for N = 2 .. 8 (that FMU
equals the Python core, tests/fmus/test_naxle_fmus.py); fmpy.validation for the
FMI 3.0 rules; the refusals the standard asks for, with their messages."""
from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from cfmmr.fmus.cmd_build import ensure_built
from cfmmr.fmus.contract import kinematic_name
from fmu_harness import H, STATUS_ERROR, Instance, call_status

NAME = "KinematicController_Naxle"
AXLE_IN = ("v_s", "omega_s", "phi_s")
AXLE_OUT = ("x_r", "y_r", "phi_r", "v_r", "omega_r", "v_r_dot", "omega_r_dot")
R_OUT = ("x_r", "y_r", "phi_r", "v_r", "omega_r", "psi", "e", "theta", "alpha")
N_STEPS = 60


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


class Arrays:
    """One instance of the FMI 3.0 FMU through FMU3Slave, with its log."""

    def __init__(self, unzip: str, n_axles: int | None, name: str = "k") -> None:
        md = read_model_description(unzip)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.slave = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=NAME, instanceName=name)
        self.slave.instantiate(logMessage=lambda env, status, cat, msg: self.messages.append(
            (status, msg.decode(errors="replace"))))
        self.n = 3
        if n_axles is not None:
            self.slave.enterConfigurationMode()
            self.slave.setUInt64([self.vr["n_axles"]], [n_axles])
            self.slave.exitConfigurationMode()
            self.n = n_axles

    def init(self, params: dict[str, Any]) -> None:
        for k, v in params.items():
            if isinstance(v, bool):
                self.slave.setBoolean([self.vr[k]], [v])
            else:
                self.slave.setFloat64([self.vr[k]], [v])
        self.slave.enterInitializationMode(startTime=0.0)
        self.slave.exitInitializationMode()

    def set(self, row: dict[str, float]) -> None:
        scalars = [k for k in row if not k.startswith("axle")]
        self.slave.setFloat64([self.vr[k] for k in scalars], [row[k] for k in scalars])
        for q in AXLE_IN:
            self.slave.setFloat64([self.vr[f"axle.{q}"]], [row[f"axle{j}.{q}"] for j in range(1, self.n + 1)])

    def get(self) -> dict[str, float]:
        out = dict(zip(R_OUT, self.slave.getFloat64([self.vr[k] for k in R_OUT])))
        for q in AXLE_OUT:
            for j, x in enumerate(self.slave.getFloat64([self.vr[f"axle.{q}"]], nValues=self.n), 1):
                out[f"axle{j}.{q}"] = x
        return out

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s >= STATUS_ERROR]

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


@pytest.fixture(scope="module")
def fmus(fmu_out) -> dict[str, Any]:
    return ensure_built(fmu_out, [f"{NAME}.fmi3", *[kinematic_name(n) for n in range(2, 9)]])


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory) -> dict[str, str]:
    return {ref: extract(str(path), unzipdir=str(tmp_path_factory.mktemp(ref))) for ref, path in fmus.items()}


def test_fmpy_validate_reports_no_problems(fmu_out, unzipped) -> None:
    assert validate_fmu(str(fmu_out / f"{NAME}.fmi3.fmu")) == []
    md = read_model_description(unzipped[f"{NAME}.fmi3"])
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["n_axles"].causality == "structuralParameter" and by_name["n_axles"].type == "UInt64"
    for q in AXLE_IN + AXLE_OUT:
        v = by_name[f"axle.{q}"]
        assert v.dimensions[0].valueReference == by_name["n_axles"].valueReference, q
    assert not [n for n in by_name if "[" in n]   # the elements are no variables of their own


@pytest.mark.parametrize("n", range(2, 9))
def test_each_n_equals_the_fmi2_fmu_for_n_axles_bit_for_bit(n: int, fmus, unzipped) -> None:
    rng = np.random.default_rng([2026, 3, n])
    names = ["x_d", "y_d", "phi_d", "v_d", "kappa_d", *[f"axle{j}.{q}" for j in range(1, n + 1) for q in AXLE_IN]]
    for seq in range(2):
        params = {"k1": float(rng.uniform(0.1, 0.4)), "x0": float(rng.uniform(-1.5, 1.5)),
                  "y0": float(rng.uniform(-1.5, 1.5)), "phi0": float(rng.uniform(-3, 3)),
                  "velocity_feedback": seq == 1, "exact_eq12": seq == 1}
        walk = np.cumsum(rng.normal(0.0, 0.01, (N_STEPS, len(names))), axis=0) + rng.normal(0.0, 0.3, len(names))
        rows = [dict(zip(names, map(float, r))) for r in walk]
        a = Arrays(unzipped[f"{NAME}.fmi3"], n)
        ref = Instance(fmus[kinematic_name(n)], unzipped[kinematic_name(n)], "k2")
        a.init(params)
        ref.init(params)
        for k in range(-1, N_STEPS):
            if k >= 0:
                a.set(rows[k])
                ref.set(rows[k])
                event, terminate, early, last = a.slave.doStep(k * H, H)
                assert (event, terminate, early, last) == (False, False, False, k * H + H)
                ref.slave.doStep(k * H, H)
            got, want = a.get(), ref.get(list(a.get()))
            assert {x: bits(y) for x, y in got.items()} == {x: bits(y) for x, y in want.items()}, (n, seq, k)
        assert a.errors() == [] and ref.errors() == []
        a.free()
        ref.free()


def test_the_structural_parameter_and_the_arrays_refuse_what_the_standard_refuses(unzipped) -> None:
    a = Arrays(unzipped[f"{NAME}.fmi3"], None)
    vr = a.vr
    assert a.slave.getUInt64([vr["n_axles"]]) == [3]                  # the start value
    assert call_status(a.slave.setUInt64, [vr["n_axles"]], [4]) == STATUS_ERROR
    assert any("n_axles is a structural parameter: set it in configuration mode" in m for m in a.errors())
    a.slave.enterConfigurationMode()
    for bad in (1, 9):
        assert call_status(a.slave.setUInt64, [vr["n_axles"]], [bad]) == STATUS_ERROR
        assert any(f"n_axles = {bad} is outside its declared range [2, 8]" in m for m in a.errors())
    assert call_status(a.slave.setFloat64, [vr["k1"]], [0.2]) == STATUS_ERROR
    assert any("in configuration mode only the structural parameter n_axles can be set" in m for m in a.errors())
    assert call_status(a.slave.enterInitializationMode) == STATUS_ERROR
    a.slave.setUInt64([vr["n_axles"]], [5])
    a.slave.exitConfigurationMode()
    a.n = 5
    assert a.slave.getUInt64([vr["n_axles"]]) == [5]
    assert call_status(a.slave.setInt32, [vr["n_axles"]], [6]) == STATUS_ERROR
    assert any("n_axles is UInt64, not Int32" in m for m in a.errors())
    # an array moves n_axles values: 5 here, never 3 or 8
    assert call_status(a.slave.setFloat64, [vr["axle.v_s"]], [0.1] * 3) == STATUS_ERROR
    assert any("3 values for 1 value references, whose variables have 5 elements (arrays of n_axles = 5)" in m
               for m in a.errors())
    a.slave.setFloat64([vr["axle.v_s"], vr["x_d"]], [0.1, 0.2, 0.3, 0.4, 0.5, 0.7])
    assert a.slave.getFloat64([vr["x_d"], vr["axle.v_s"]], nValues=6) == [0.7, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert call_status(a.slave.getFloat64, [vr["axle.v_s"] + 1]) == STATUS_ERROR   # element 2: no vr of its own
    assert any(f"value reference {vr['axle.v_s'] + 1} is not a variable of {NAME}" in m for m in a.errors())
    a.slave.enterInitializationMode(startTime=0.0)
    a.slave.exitInitializationMode()
    # state: get, step, set, step again gives the same bits; a serialized state restores elsewhere
    row = {"x_d": 0.3, "y_d": 0.1, "phi_d": 0.2, "v_d": 0.0, "kappa_d": 0.0,
           **{f"axle{j}.{q}": 0.01 * j for j in range(1, 6) for q in AXLE_IN}}
    a.set(row)
    state = a.slave.getFMUState()
    a.slave.doStep(0.0, H)
    first = a.get()
    a.slave.setFMUState(state)
    a.slave.doStep(0.0, H)
    assert {k: bits(v) for k, v in a.get().items()} == {k: bits(v) for k, v in first.items()}
    blob = a.slave.serializeFMUState(state)
    b = Arrays(unzipped[f"{NAME}.fmi3"], None, "b")
    b.slave.setFMUState(b.slave.deserializeFMUState(blob))
    b.n = 5
    b.slave.doStep(0.0, H)
    assert {k: bits(v) for k, v in b.get().items()} == {k: bits(v) for k, v in first.items()}
    assert b.errors() == []
    a.slave.freeFMUState(state)
    a.free()
    b.free()


# Hostile calls on the array layer, run in a Python whose FMU binary is the one
# rebuilt from the FMU's sources with ASan + UBSan (sanitized_build.SANITIZE).
HOSTILE = r'''
import sys
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi1 import FMICallException
d = sys.argv[1]
md = read_model_description(d)
vr = {v.name: v.valueReference for v in md.modelVariables}
outs = [vr["axle." + q] for q in ("x_r", "y_r", "phi_r", "v_r", "omega_r", "v_r_dot", "omega_r_dot")]
def st(f, *a):
    try:
        f(*a)
        return 0
    except FMICallException as e:
        return e.status
refused = 0
for n in range(2, 9):
    s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="KinematicController_Naxle", instanceName="a")
    s.instantiate()
    s.enterConfigurationMode(); s.setUInt64([vr["n_axles"]], [n]); s.exitConfigurationMode()
    for k in range(20):
        refused += st(s.setFloat64, [vr["axle.v_s"]], [0.1] * k) != 0
        refused += st(s.getFloat64, [vr["axle.x_r"], vr["axle.phi_s"]], k) != 0
        refused += st(s.getFloat64, [vr["axle.v_s"] + (k % 8)]) != 0
        refused += st(s.getFloat64, [10_000 + k]) != 0
        refused += st(s.setUInt64, [vr["n_axles"]], [k]) != 0
        refused += st(s.getUInt64, [k]) != 0
        refused += st(s.setInt32, [vr["n_axles"]], [k]) != 0
    s.enterInitializationMode(startTime=0.0); s.exitInitializationMode()
    for k in range(50):
        s.setFloat64([vr["axle.v_s"], vr["axle.omega_s"], vr["axle.phi_s"], vr["x_d"]], [0.1 * k] * (3 * n) + [0.5])
        s.doStep(k * 0.01, 0.01)
        assert len(s.getFloat64(outs, nValues=7 * n)) == 7 * n
    state = s.getFMUState()
    blob = bytes(s.serializeFMUState(state))
    for i in range(0, len(blob), 97):
        b2 = bytearray(blob); b2[i] ^= 0xFF
        refused += st(lambda: s.setFMUState(s.deserializeFMUState(bytes(b2)))) != 0
    s.setFMUState(state); s.freeFMUState(state)
    s.reset(); refused += st(s.getFloat64, [vr["axle.x_r"]], 3) != 0
    s.enterConfigurationMode(); s.reset(); refused += st(s.exitConfigurationMode) != 0
    s.terminate(); s.freeInstance()
print("done", refused)
'''


def test_array_layer_under_asan_and_ubsan_finds_no_report(fmus, unzipped, tmp_path) -> None:
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from external import missing
    from sanitized_build import SANITIZER_ENV, build_library, sanitizer_problem

    problem = sanitizer_problem(tmp_path)
    if problem:
        missing(problem)
    unzip = Path(shutil.copytree(unzipped[f"{NAME}.fmi3"], tmp_path / "fmu"))
    lib = unzip / "binaries" / "x86_64-linux" / f"{NAME}.so"
    build_library(unzip, lib)
    runtimes = [subprocess.run(["cc", f"-print-file-name={r}"], capture_output=True, text=True).stdout.strip()
                for r in ("libasan.so", "libubsan.so")]
    # leak detection off: the Python host's own allocations would be reported
    env = {**SANITIZER_ENV, "ASAN_OPTIONS": SANITIZER_ENV["ASAN_OPTIONS"].replace("detect_leaks=1", "detect_leaks=0"),
           "LD_PRELOAD": ":".join(runtimes), "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, "-c", HOSTILE, str(unzip)], capture_output=True, text=True, timeout=600,
                         env=env)
    reports = [line for line in res.stderr.splitlines() if "Sanitizer" in line or "runtime error" in line]
    assert res.returncode == 0 and not reports, (res.returncode, res.stderr[-4000:])
    refused = int(res.stdout.split()[-1])
    assert refused > 7 * 100   # the hostile calls were made and refused, not skipped
