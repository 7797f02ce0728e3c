"""The native controllers K, D, S built as FMI 3.0 co-simulation FMUs
(`cfmmr build --fmi 3`, <Name>.fmi3.fmu; fmus/native/fmi3/framework.c).

Independent references: the FMI 2.0 native FMU of the same type (same C core,
same contract, a separately written FMI layer) driven through FMPy's FMU2Slave
with the same random input sequence, compared bit for bit; fmpy.validation for
the FMI 3.0 rules; the FMI 2.0 run of Table I test 1 for `cfmmr run`.
"""
from __future__ import annotations

import ctypes
import math
import re
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3LogMessageCallback
from fmpy.validation import validate_fmu
from fmu_harness import EXPECTED_UNITS, H, STATUS_ERROR, Instance, call_status
from external import missing
from test_dynamic_controller import DynamicControllerCase
from test_kinematic_controller import KinematicControllerCase
from test_sensor_fusion import SensorFusionCase
from test_naxle_fmus import (DynamicControllerNaxleCase, KinematicController3AxlesCase,
                             SensorFusionNaxleCase)

from cfmmr.fmus.cmd_build import ensure_built
from cfmmr.fmus.contract import spec as contract_spec

ROOT = Path(__file__).resolve().parents[2]
CASES = {c.NAME: c for c in (KinematicControllerCase, DynamicControllerCase, SensorFusionCase,
                              DynamicControllerNaxleCase, SensorFusionNaxleCase, KinematicController3AxlesCase)}
NAMES = list(CASES)
N = 60
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def bits(x: Any) -> Any:
    """A value as its exact bits (so NaN == NaN and -0.0 != 0.0)."""
    return struct.pack("<d", x) if isinstance(x, float) else x


def random_inputs(name: str, seed: int) -> Callable[[int], dict[str, Any]]:
    """The type's conformance input sequence with a seeded random perturbation of
    every Real input (a few per cent): the same sequence for both FMI versions."""
    case, rng = CASES[name], np.random.default_rng(seed)
    real = {v.name for v in contract_spec(name).by_causality("input") if v.type == "Real"}
    table = []
    for k in range(N + 1):
        row = dict(case.inputs(k))
        for key in row:
            if key in real:
                row[key] = float(row[key]) * (1.0 + 0.05 * rng.standard_normal()) + 0.01 * rng.standard_normal()
        table.append(row)
    return lambda k: table[k]


class Instance3:
    """One FMI 3.0 instance through FMPy's FMU3Slave, with its log."""

    def __init__(self, unzip_dir: str, name: str = "inst3", **instantiate: Any) -> None:
        md = read_model_description(unzip_dir)
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        self.messages: list[tuple[int, str]] = []
        self.slave = FMU3Slave(guid=md.guid, unzipDirectory=unzip_dir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(logMessage=self._log, **instantiate)

    def _log(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self.messages.append((status, message.decode(errors="replace")))

    def set(self, values: dict[str, Any]) -> None:
        for name, value in values.items():
            setter = {"Float64": self.slave.setFloat64, "Int32": self.slave.setInt32,
                      "Boolean": self.slave.setBoolean, "String": self.slave.setString}[self.types[name]]
            setter([self.vr[name]], [value])

    def get(self, names: list[str]) -> dict[str, Any]:
        out = {}
        for name in names:
            getter = {"Float64": self.slave.getFloat64, "Int32": self.slave.getInt32,
                      "Boolean": self.slave.getBoolean, "String": self.slave.getString}[self.types[name]]
            v = getter([self.vr[name]])[0]
            out[name] = v.decode() if isinstance(v, bytes) else v
        return out

    def init(self, params: dict[str, Any], t0: float = 0.0) -> None:
        self.set(params)
        self.slave.enterInitializationMode(startTime=t0)
        self.slave.exitInitializationMode()

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s >= STATUS_ERROR]

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def run(inst: Any, inputs: Callable[[int], dict[str, Any]], n: int, k0: int = 0, fmi3: bool = False
        ) -> list[dict[str, Any]]:
    """Set inputs(k), step from k H, read every output; n steps from step k0."""
    rows = []
    for k in range(k0, k0 + n):
        inst.set(inputs(k))
        if fmi3:
            event, terminate, early, last = inst.slave.doStep(k * H, H)
            assert (event, terminate, early) == (False, False, False)
            assert last == k * H + H
        else:
            inst.slave.doStep(k * H, H)
        rows.append({name: bits(v) for name, v in inst.get(inst.outputs).items()})
    return rows


@pytest.fixture(scope="module")
def fmi3_fmus(fmu_out: Path) -> dict[str, Path]:
    return ensure_built(fmu_out, NAMES, fmi=3)


@pytest.fixture(scope="module")
def unzipped(fmi3_fmus: dict[str, Path], built_fmu, tmp_path_factory: pytest.TempPathFactory
             ) -> dict[tuple[str, int], str]:
    out = {}
    for name in NAMES:
        out[(name, 3)] = extract(str(fmi3_fmus[name]), unzipdir=str(tmp_path_factory.mktemp(name + "3")))
        out[(name, 2)] = extract(str(built_fmu(name)), unzipdir=str(tmp_path_factory.mktemp(name + "2")))
    return out


# ------------------------------------------------------------------ the files


def test_build_writes_fmi3_files_beside_the_fmi2_ones(fmi3_fmus: dict[str, Path], built_fmu) -> None:
    assert sorted(fmi3_fmus) == sorted(NAMES)   # --fmi 3 builds the three controllers
    for name, path in fmi3_fmus.items():
        assert path.name == f"{name}.fmi3.fmu"
        assert path.parent == built_fmu(name).parent
        with zipfile.ZipFile(path) as z:
            files = set(z.namelist())
            assert f"binaries/x86_64-linux/{name}.so" in files
            assert z.read(f"binaries/x86_64-linux/{name}.so")[:4] == b"\x7fELF"
            assert "sources/buildDescription.xml" in files and "sources/framework.c" in files
            if f"binaries/x86_64-windows/{name}.dll" in files:   # where mingw-w64 is installed
                assert z.read(f"binaries/x86_64-windows/{name}.dll")[:2] == b"MZ"
            assert b"fmi3DoStep" in z.read("sources/framework.c")


def test_fmi3_refused_where_there_is_no_fmi3_build(fmu_out: Path) -> None:
    with pytest.raises(ValueError, match="FMI 2.0 only"):
        ensure_built(fmu_out, ["CfmmrPlant"], fmi=3)
    with pytest.raises(ValueError, match="FMI 2.0 only"):
        ensure_built(fmu_out, ["KinematicController"], backend="python", fmi=3)


def test_cli_build_fmi3(fmu_out: Path, fmi3_fmus: dict[str, Path]) -> None:
    """`cfmmr build --fmi 3 NAME` names the .fmi3.fmu (up to date here: no rebuild);
    the plant with --fmi 3 is invalid input (exit 2) with the reason."""
    cfmmr = str(Path(sys.executable).parent / "cfmmr")
    res = subprocess.run([cfmmr, "build", "--fmi", "3", "--out", str(fmu_out), "KinematicController"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"KinematicController: {fmi3_fmus['KinematicController']}"
    res = subprocess.run([cfmmr, "build", "--fmi", "3", "--out", str(fmu_out), "CfmmrPlant"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "CfmmrPlant" in res.stderr and "FMI 2.0 only" in res.stderr


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problems(name: str, fmi3_fmus: dict[str, Path]) -> None:
    assert validate_fmu(str(fmi3_fmus[name])) == []
    # the command line a user runs (`fmpy validate`, fmpy.cli)
    res = subprocess.run([sys.executable, "-c", "import sys; from fmpy.cli import main; sys.exit(main())",
                          "validate", str(fmi3_fmus[name])], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "No problems found" in res.stdout, res.stdout + res.stderr


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_the_fmi2_one_in_fmi3_terms(name: str, unzipped) -> None:
    md2 = read_model_description(unzipped[(name, 2)])
    md3 = read_model_description(unzipped[(name, 3)])
    assert md3.fmiVersion == "3.0" and md3.coSimulation is not None and md3.modelExchange is None
    assert md3.coSimulation.modelIdentifier == name
    by2 = {v.name: v for v in md2.modelVariables}
    by3 = {v.name: v for v in md3.modelVariables}
    (time,) = [v for v in md3.modelVariables if v.causality == "independent"]
    assert time.name == "time" and time.type == "Float64"
    assert time.valueReference == len(md2.modelVariables)   # after the model's own
    assert set(by3) - {"time"} == set(by2)
    for n, v2 in by2.items():
        v3 = by3[n]
        assert v3.type == FMI3_TYPE[v2.type], n
        assert (v3.valueReference, v3.causality, v3.variability) == \
               (v2.valueReference, v2.causality, v2.variability), n
        assert (v3.start, v3.min, v3.max) == (v2.start, v2.min, v2.max), n
        assert v3.unit == v2.unit, n
    exps = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
    units3 = {u.name: {e: getattr(u.baseUnit, e) for e in exps if getattr(u.baseUnit, e)}
              for u in md3.unitDefinitions}
    assert units3 == {u: EXPECTED_UNITS[u] for u in units3}   # SI exponents written out by hand
    assert set(units3) == {u.name for u in md2.unitDefinitions}


# ---------------------------------------------- the same numbers as FMI 2.0


@pytest.mark.parametrize("name", NAMES)
def test_fmu3slave_equals_the_fmi2_fmu_bit_for_bit(name: str, unzipped, built_fmu) -> None:
    params, inputs = CASES[name].PARAMS, random_inputs(name, seed=11)
    i2 = Instance(built_fmu(name), unzipped[(name, 2)], "i2")
    i3 = Instance3(unzipped[(name, 3)], "i3")
    i2.init(params)
    i3.init(params)
    before2 = {k: bits(v) for k, v in i2.get(i2.outputs).items()}
    assert {k: bits(v) for k, v in i3.get(i3.outputs).items()} == before2
    rows3 = run(i3, inputs, N, fmi3=True)
    assert rows3 == run(i2, inputs, N)
    assert i3.slave.getFloat64([i3.vr["time"]]) == [N * H]
    assert len({tuple(r.values()) for r in rows3}) > 1   # the outputs do move
    i2.free()
    i3.free()


@pytest.mark.parametrize("name", NAMES)
def test_simulate_fmu_equals_the_fmi2_fmu_bit_for_bit(name: str, fmi3_fmus, built_fmu) -> None:
    inputs = random_inputs(name, seed=23)
    types = {v.name: v.type for v in contract_spec(name).by_causality("input")}
    names = list(inputs(0))
    dtype = [("time", np.float64)] + [(n, {"Real": np.float64, "Integer": np.int32,
                                           "Boolean": np.bool_}[types[n]]) for n in names]
    table = np.array([(k * H, *(inputs(k)[n] for n in names)) for k in range(N + 1)], dtype=dtype)
    kw = dict(fmi_type="CoSimulation", start_time=0.0, stop_time=N * H, output_interval=H,
              start_values=dict(CASES[name].PARAMS), input=table)
    r2 = simulate_fmu(str(built_fmu(name)), **kw)
    r3 = simulate_fmu(str(fmi3_fmus[name]), **kw)
    assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == N + 1
    for col in r2.dtype.names:
        assert r3[col].tobytes() == r2[col].tobytes(), col


# ---------------------------------------------------------------- FMU state


@pytest.mark.parametrize("name", NAMES)
def test_state_get_step_set_step_is_bit_identical(name: str, unzipped) -> None:
    inputs = random_inputs(name, seed=5)
    inst = Instance3(unzipped[(name, 3)])
    inst.init(CASES[name].PARAMS)
    run(inst, inputs, 20, fmi3=True)
    state = inst.slave.getFMUState()
    first = run(inst, inputs, 20, k0=20, fmi3=True)
    inst.slave.setFMUState(state)
    assert run(inst, inputs, 20, k0=20, fmi3=True) == first
    inst.slave.freeFMUState(state)
    inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_serialized_state_restores_in_a_new_instance(name: str, unzipped) -> None:
    inputs = random_inputs(name, seed=7)
    src = Instance3(unzipped[(name, 3)], "src")
    src.init(CASES[name].PARAMS)
    run(src, inputs, 15, fmi3=True)
    state = src.slave.getFMUState()
    blob = src.slave.serializeFMUState(state)
    src.slave.freeFMUState(state)
    first = run(src, inputs, 15, k0=15, fmi3=True)
    src.free()
    dst = Instance3(unzipped[(name, 3)], "dst")
    restored = dst.slave.deserializeFMUState(blob)
    dst.slave.setFMUState(restored)
    dst.slave.freeFMUState(restored)
    assert run(dst, inputs, 15, k0=15, fmi3=True) == first
    dst.free()


def test_crafted_state_blobs_are_refused(unzipped) -> None:
    inst = Instance3(unzipped[("DynamicController", 3)])
    inst.init(CASES["DynamicController"].PARAMS)
    state = inst.slave.getFMUState()
    blob = bytearray(inst.slave.serializeFMUState(state))
    inst.slave.freeFMUState(state)
    other = Instance3(unzipped[("KinematicController", 3)], "k")
    other.init(CASES["KinematicController"].PARAMS)
    kstate = other.slave.getFMUState()
    kblob = other.slave.serializeFMUState(kstate)
    other.slave.freeFMUState(kstate)
    other.free()
    flipped = bytearray(blob)
    flipped[-8] ^= 0xFF                     # payload changed: checksum mismatch
    no_magic = bytearray(blob)
    no_magic[0:8] = b"PICKLE\0\0"
    cases = [(bytes(flipped), "checksum"), (bytes(no_magic), "not a native cfmmr FMU state"),
             (bytes(blob[:-1]), "bytes"), (kblob, "FMU state")]
    for data, text in cases:
        inst.messages.clear()
        assert call_status(inst.slave.deserializeFMUState, data) == STATUS_ERROR, text
        assert any("fmi3DeserializeFMUState" in m and text in m for m in inst.errors()), (text, inst.errors())
    inst.free()


# ---------------------------------------------------------------- bad calls


def test_non_finite_input_is_an_error_naming_it_and_the_step_is_not_taken(unzipped) -> None:
    inst = Instance3(unzipped[("KinematicController", 3)])
    inst.init(CASES["KinematicController"].PARAMS)
    inst.set(KinematicControllerCase.inputs(0))
    inst.slave.doStep(0.0, H)
    inst.set({"x_d": math.nan})
    out = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean()]
    last = fmi3Float64()
    status = inst.slave.dll.fmi3DoStep(
        ctypes.c_void_p(inst.slave.component), fmi3Float64(H), fmi3Float64(H), fmi3Boolean(True),
        *[ctypes.byref(b) for b in out], ctypes.byref(last))
    assert status == STATUS_ERROR
    assert any("fmi3DoStep: input x_d is nan" in m and "step not taken" in m for m in inst.errors())
    assert last.value == H and [b.value for b in out] == [False, False, False]
    assert inst.slave.getFloat64([inst.vr["time"]]) == [H]   # still at H
    inst.set({"x_d": 0.1})
    inst.slave.doStep(H, H)                                   # and goes on from there
    inst.free()


def test_calls_out_of_sequence_are_errors_naming_the_call_and_phase(unzipped) -> None:
    inst = Instance3(unzipped[("SensorFusion", 3)])
    assert call_status(inst.slave.doStep, 0.0, H) == STATUS_ERROR
    assert any("fmi3DoStep called in the instantiated phase" in m for m in inst.errors())
    assert call_status(inst.slave.getFloat64, [inst.vr[inst.outputs[0]]]) == STATUS_ERROR
    assert any("outputs can be read from fmi3EnterInitializationMode on" in m for m in inst.errors())
    assert call_status(inst.slave.exitInitializationMode) == STATUS_ERROR
    assert any("fmi3ExitInitializationMode called in the instantiated phase" in m for m in inst.errors())
    inst.init(CASES["SensorFusion"].PARAMS)
    assert call_status(inst.slave.enterEventMode) == STATUS_ERROR
    assert any("fmi3EnterEventMode: hasEventMode is false" in m for m in inst.errors())
    assert call_status(inst.slave.doStep, 5 * H, H) == STATUS_ERROR
    assert any("fmi3DoStep at t=0.05" in m and "but the FMU is at t=0 (steps must be contiguous" in m
               for m in inst.errors()), inst.errors()
    assert call_status(inst.slave.setInt32, [inst.vr["axle"]], [2]) == STATUS_ERROR
    assert any("parameter axle is fixed" in m for m in inst.errors())
    assert call_status(inst.slave.setFloat64, [inst.vr[inst.outputs[0]]], [1.0]) == STATUS_ERROR
    assert any(f"{inst.outputs[0]} is an output and cannot be set" in m for m in inst.errors())
    assert call_status(inst.slave.getInt32, [inst.vr[inst.outputs[0]]]) == STATUS_ERROR
    assert any(f"{inst.outputs[0]} is Float64, not Int32" in m for m in inst.errors())
    assert call_status(inst.slave.getFloat64, [10_000]) == STATUS_ERROR
    assert any("value reference 10000 out of range" in m for m in inst.errors())
    assert call_status(inst.slave.getFloat32, [0]) == STATUS_ERROR
    assert any("has no Float32 variables" in m for m in inst.errors())
    inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_bad_parameters_fail_initialization_naming_them(name: str, unzipped) -> None:
    for param, value, text in CASES[name].BAD_PARAMS:
        inst = Instance3(unzipped[(name, 3)])
        inst.set({param: value})
        inst.slave.enterInitializationMode()
        assert call_status(inst.slave.exitInitializationMode) == STATUS_ERROR, param
        assert any("fmi3ExitInitializationMode" in m and text in m for m in inst.errors()), inst.errors()
        inst.free()


def test_model_exchange_and_event_mode_are_refused_with_a_message(unzipped) -> None:
    d = unzipped[("KinematicController", 3)]
    msgs: list[str] = []
    md = read_model_description(d)
    slave = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="KinematicController",
                      instanceName="me")
    cb = fmi3LogMessageCallback(lambda env, status, cat, msg: msgs.append(msg.decode()))
    assert not slave.fmi3InstantiateModelExchange(b"me", md.guid.encode(), b"", False, False, None, cb)
    assert any("fmi3InstantiateModelExchange: KinematicController supports co-simulation only" in m
               for m in msgs)
    slave.freeLibrary()
    with pytest.raises(Exception, match="Failed to instantiate"):
        Instance3(d, "ev", eventModeUsed=True)


def test_a_wrong_instantiation_token_is_refused_naming_both(unzipped) -> None:
    d = unzipped[("KinematicController", 3)]
    md = read_model_description(d)
    msgs: list[str] = []
    slave = FMU3Slave(guid="{not-the-token}", unzipDirectory=d, modelIdentifier="KinematicController",
                      instanceName="tok")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(logMessage=lambda env, status, cat, msg: msgs.append(msg.decode()))
    assert any("instantiationToken {not-the-token} does not match" in m and md.guid in m for m in msgs)
    slave.freeLibrary()


# ------------------------------------------------------------ cfmmr run


def test_table1_test1_with_fmi3_controllers_equals_the_fmi2_run(fmu_out: Path, fmi3_fmus, built_fmu,
                                                                tmp_path: Path) -> None:
    """`cfmmr run` (the orchestrator's FMI 3.0 import for K, D1, D2, S1, S2) over
    the 60 s of Table I test 1 gives the FMI 2.0 run's recorded columns to 1e-12."""
    from cfmmr.orchestrator.recorder import read_timeseries

    scenario = tmp_path / "test1_fmi3.toml"
    lines = [f'extends = "{ROOT / "scenarios" / "table1" / "test1.toml"}"']
    for inst, fmu in [("K", "KinematicController"), ("D1", "DynamicController"), ("D2", "DynamicController"),
                      ("S1", "SensorFusion"), ("S2", "SensorFusion")]:
        lines += [f"[instances.{inst}]", f'fmu = "{fmu}.fmi3"']
    scenario.write_text("\n".join(lines) + "\n")
    cfmmr = str(Path(sys.executable).parent / "cfmmr")
    runs = {}
    for label, path in [("fmi2", ROOT / "scenarios" / "table1" / "test1.toml"), ("fmi3", scenario)]:
        out = tmp_path / label
        res = subprocess.run([cfmmr, "run", str(path), "--fmu-dir", str(fmu_out), "--out", str(out), "-q"],
                             capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert res.returncode == 0, res.stderr[-2000:]
        runs[label] = read_timeseries(out)
    run_json = (tmp_path / "fmi3" / "run.json").read_text()
    assert "KinematicController.fmi3.fmu" in run_json and "SensorFusion.fmi3.fmu" in run_json
    a, b = runs["fmi2"], runs["fmi3"]
    assert set(a) == set(b) and len(a) > 20
    assert a["time"][-1] == pytest.approx(60.0) and len(a["time"]) == len(b["time"])
    for col in a:
        if a[col].dtype.kind == "f":
            assert np.max(np.abs(a[col] - b[col]), initial=0.0) <= 1e-12, col
        else:
            assert np.array_equal(a[col], b[col]), col


@pytest.mark.parametrize("name", ["SensorFusion"])
def test_binary_built_from_the_fmus_own_sources_with_fmi3_headers_only(name: str, fmi3_fmus, built_fmu,
                                                                       tmp_path: Path) -> None:
    """sources/ (the files buildDescription.xml lists) build the binary with the FMI 3.0
    headers alone; the rebuilt FMU gives the shipped one's numbers bit for bit."""
    from cfmmr.fmus.native import fmi_headers

    headers = tmp_path / "fmi3_headers"
    headers.mkdir()
    for h in fmi_headers().glob("fmi3*.h"):
        (headers / h.name).write_bytes(h.read_bytes())
    d = Path(extract(str(fmi3_fmus[name]), unzipdir=str(tmp_path / "x")))
    listed = sorted(re.findall(r'<SourceFile name="([^"]+)"',
                               (d / "sources" / "buildDescription.xml").read_text()))
    assert listed == sorted(p.name for p in (d / "sources").glob("*.c"))
    lib = d / "binaries" / "x86_64-linux" / f"{name}.so"
    lib.unlink()
    subprocess.run(["cc", "-std=c99", "-shared", "-fPIC", "-O2", f"-I{headers}", f"-I{d / 'sources'}",
                    *[str(d / "sources" / n) for n in listed], "-o", str(lib), "-lm"],
                   check=True, capture_output=True, text=True)
    mine = Instance3(str(d), "rebuilt")
    shipped = Instance3(extract(str(fmi3_fmus[name]), unzipdir=str(tmp_path / "y")), "shipped")
    inputs = random_inputs(name, seed=3)
    for inst in (mine, shipped):
        inst.init(CASES[name].PARAMS)
    assert run(mine, inputs, 20, fmi3=True) == run(shipped, inputs, 20, fmi3=True)
    mine.free()
    shipped.free()


# ------------------------------------------------ C hosts (no Python), win64


def _host_session(cmd: list[str], out_file: Path, env: dict[str, str] | None = None) -> list[list[float]]:
    with open(out_file, "wb") as out:   # wine's helpers inherit the streams: a file, not a pipe
        res = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.DEVNULL,
                             timeout=300, env=env)
    lines = out_file.read_text().replace("\r\n", "\n").split("\n")
    assert res.returncode == 0 and "status 0" in lines, lines[-3:]
    return [[float(x) for x in line.split()[1:]] for line in lines if line and line[0].isdigit()]


def _host_args(unzip: str, name: str) -> tuple[list[str], list[str], dict[str, float]]:
    md = read_model_description(unzip)
    outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
    held = {k: float(v) for k, v in CASES[name].inputs(0).items()
            if next(x for x in md.modelVariables if x.name == k).type == "Float64"}
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [",".join(str(v.valueReference) for v in outs)] + [f"{vr[k]}={v!r}" for k, v in held.items()]
    return args, [v.name for v in outs], held


@pytest.fixture(scope="module")
def hosts3(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from cfmmr.fmus.native import fmi_headers

    d = tmp_path_factory.mktemp("host3")
    src = str(Path(__file__).with_name("host3.c"))
    subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Werror", f"-I{fmi_headers()}", "-o", str(d / "host3"),
                    src, "-ldl"], check=True, capture_output=True, text=True)
    out = {"linux": d / "host3"}
    if shutil.which("x86_64-w64-mingw32-gcc"):
        subprocess.run(["x86_64-w64-mingw32-gcc", "-std=c99", "-O1", "-Wall", "-Werror", f"-I{fmi_headers()}",
                        "-o", str(d / "host3.exe"), src, "-static"], check=True, capture_output=True, text=True)
        out["win64"] = d / "host3.exe"
    return out


def test_c_host_without_python_and_win64_dll_under_wine(unzipped, hosts3, request: pytest.FixtureRequest,
                                                         tmp_path: Path) -> None:
    """K's FMI 3.0 binary in a C host (no Python): equal bit for bit to FMU3Slave
    with the same held inputs; the x86_64-windows DLL in the win64 build of the same
    host under wine: equal to 1e-9 (msvcrt's libm is not glibc's)."""
    name, n = "KinematicController", 30
    unzip = unzipped[(name, 3)]
    token = read_model_description(unzip).guid
    args, outs, held = _host_args(unzip, name)
    linux = _host_session([str(hosts3["linux"]), str(Path(unzip) / "binaries" / "x86_64-linux" / f"{name}.so"),
                           token, str(n), repr(H), *args], tmp_path / "linux.txt")
    inst = Instance3(unzip)
    inst.init({})
    inst.set(held)
    ref = []
    for k in range(n):
        inst.slave.doStep(k * H, H)
        ref.append(list(inst.get(outs).values()))
    inst.free()
    assert [[bits(x) for x in row] for row in linux] == [[bits(x) for x in row] for row in ref]
    dll = Path(unzip) / "binaries" / "x86_64-windows" / f"{name}.dll"
    if "win64" not in hosts3:
        missing("x86_64-w64-mingw32-gcc not installed: no win64 host to run the x86_64-windows binary")
    if not dll.is_file():
        missing(f"the FMU has no {dll.name}: mingw-w64 was not installed when it was built")
    # The module's prefix is booted (wineboot --init) before any program runs in it.
    # A program that is the first to run in a fresh prefix makes wine create the
    # prefix on the fly, and once in CI that first program did not start (wine's
    # exit 53: its loader could not open the program; no output).
    path, env = request.getfixturevalue("wine")
    win = _host_session([path, str(hosts3["win64"]), str(dll), token, str(n), repr(H), *args],
                        tmp_path / "win64.txt", env)
    assert len(win) == n
    np.testing.assert_allclose(np.array(win), np.array(ref), rtol=1e-9, atol=1e-12)
