"""Shared conformance harness for the four FMU types (one short test module each).

`Conformance` holds every check common to both backends (fmus.cmd_build.BACKENDS);
`NativeChecks` and `PythonChecks` add what only one backend promises. A test
module subclasses Conformance with the FMU name, the backend, the core's
parameters for the comparison runs, an input sequence and the bad parameters it
must reject, once per backend the type has (K, D, S: native and python; the
plant: python). The FMUs are built once per session (conftest.py).

Independent references: the FMU is compared with its core (docs/core-api.md)
driven directly with the same parameters and inputs, the modelDescription with
the contract declared in fmus/models (and with FMI 2.0's rules via
fmpy.validation), the unit definitions with SI base-unit exponents written out
here by hand.
"""
from __future__ import annotations

import ctypes
import gc
import importlib
import json
import math
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, ClassVar

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cfmmr.fmus.contract import spec as contract_spec
from cfmmr.fmus.runtime.spec import ModelSpec
from external import IN_CI, need

H = 0.01
N_STEPS = 100
STATUS_ERROR = 3

# SI base-unit exponents of every unit an FMU may declare, written out by hand
# (kg, m, s, rad), independent of fmus.contract.UNITS.
EXPECTED_UNITS = {
    "1": {}, "m": {"m": 1}, "m2": {"m": 2}, "rad": {"rad": 1}, "rad2": {"rad": 2},
    "m.rad": {"m": 1, "rad": 1}, "s": {"s": 1}, "Hz": {"s": -1}, "1/s": {"s": -1},
    "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2}, "1/m": {"m": -1}, "1/m2": {"m": -2},
    "N": {"kg": 1, "m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m2": {"kg": 1, "m": 3, "s": -2}, "N.s/m": {"kg": 1, "s": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2}, "N/m": {"kg": 1, "s": -2},
}


# --------------------------------------------------------------------------- FMPy


_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = (ctypes.c_size_t, ctypes.c_size_t)
_libc.free.argtypes = (ctypes.c_void_p,)


@dataclass
class Instance:
    """One FMU instance in this process through FMPy's FMU2Slave, with its log."""

    fmu: Path
    unzip_dir: str
    name: str = "inst"
    messages: list[tuple[int, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        md = read_model_description(str(self.fmu))
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]

        def log(env: Any, inst: bytes, status: int, cat: bytes, msg: bytes) -> None:
            self.messages.append((status, msg.decode(errors="replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self._cb = cb  # keep the ctypes callbacks alive
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip_dir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        self.slave.instantiate(loggingOn=False, callbacks=cb)

    def set(self, values: dict[str, Any]) -> None:
        for name, value in values.items():
            t = self.types[name]
            setter = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                      "Boolean": self.slave.setBoolean, "String": self.slave.setString}[t]
            setter([self.vr[name]], [value])

    def get(self, names: list[str]) -> dict[str, Any]:
        out = {}
        for name in names:
            t = self.types[name]
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "Boolean": self.slave.getBoolean, "String": self.slave.getString}[t]
            v = getter([self.vr[name]])[0]
            out[name] = v.decode() if isinstance(v, bytes) else v
        return out

    def init(self, params: dict[str, Any], t0: float = 0.0) -> None:
        self.slave.setupExperiment(startTime=t0)
        self.set(params)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s >= STATUS_ERROR]

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()  # FMPy also unloads the library here


def call_status(fn: Callable[..., Any], *args: Any) -> int:
    """FMI status of an FMPy call (FMPy raises for status > warning)."""
    try:
        fn(*args)
    except FMICallException as exc:
        return exc.status
    return 0


# --------------------------------------------------------------------------- cores


def core_class(spec: ModelSpec) -> type:
    module, _, cls = spec.core.partition(":")
    return getattr(importlib.import_module(f"cfmmr.{module}"), cls)


def core_kwargs(spec: ModelSpec, params: dict[str, Any]) -> dict[str, Any]:
    """The constructor keywords docs/core-api.md says the FMU's parameters map to."""
    kw = {}
    for v in spec.by_causality("parameter"):
        value = params.get(v.name, v.start)
        if v.omit_if is not None and value == v.omit_if:
            continue
        kw[v.key] = value
    kw.update(spec.extra.get("core_kwargs", {}))   # e.g. K's n_axles, fixed per FMU
    return kw


def run_core(spec: ModelSpec, params: dict[str, Any], inputs: Callable[[int], dict[str, float]],
             n: int = N_STEPS, h: float = H) -> list[dict[str, Any]]:
    core = core_class(spec)(**core_kwargs(spec, params))
    keys = {v.name: v.key for v in spec.variables}
    current = {v.key: v.start for v in spec.by_causality("input")}
    # An N-axle core with a role (docs/naxle.md 6-7) has only the sides where it
    # has a neighbour; the FMU declares both, does not read the other side's inputs
    # and holds its outputs at 0.
    sided = getattr(core, "role", None) is not None
    read = set(core.input_names) if sided else set(current)
    rows = [core.outputs()]
    for k in range(n):
        current.update({keys[name]: value for name, value in inputs(k).items()})
        rows.append(core.step(h, {key: x for key, x in current.items() if key in read}))
    close = getattr(core, "close", None)
    if close:
        close()
    return [{v.name: row[v.key] if v.key in row or not sided else 0.0 for v in spec.by_causality("output")}
            for row in rows]


def run_fmu(inst: Instance, inputs: Callable[[int], dict[str, float]], n: int = N_STEPS,
            h: float = H, t0: float = 0.0, k0: int = 0) -> list[dict[str, Any]]:
    rows = []
    for k in range(k0, k0 + n):
        inst.set(inputs(k))
        inst.slave.doStep(currentCommunicationPoint=t0 + (k - k0) * h, communicationStepSize=h)
        rows.append(inst.get(inst.outputs))
    return rows


def assert_rows_equal(a: list[dict[str, Any]], b: list[dict[str, Any]], tol: float = 1e-12) -> None:
    assert len(a) == len(b)
    for k, (ra, rb) in enumerate(zip(a, b)):
        for name, va in ra.items():
            vb = rb[name]
            if isinstance(va, bool) or isinstance(vb, bool):
                assert bool(va) == bool(vb), f"step {k}: {name} {va} != {vb}"
            else:
                assert abs(va - vb) <= tol * max(1.0, abs(vb)), f"step {k}: {name} {va!r} != {vb!r}"


# --------------------------------------------------------------------------- C host


def run_c_host(host: Path, unzip_dir: str, spec: ModelSpec, guid: str, n: int, h: float,
               outputs: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    args = [str(host), unzip_dir, spec.name, guid, str(n), repr(h)]
    args += [f"o{spec.value_reference(o)}" for o in outputs]
    base = {"PATH": "/usr/bin:/bin"}  # no LD_PRELOAD, no PYTHON*, no venv on PATH
    return subprocess.run(args, capture_output=True, text=True, timeout=120, env={**base, **(env or {})},
                          cwd="/")


def parse_host_outputs(stdout: str) -> dict[int, float]:
    return {int(m.group(1)): float(m.group(2)) for m in re.finditer(r"^out (\d+) (\S+)$", stdout, re.M)}


# --------------------------------------------------------------------------- suite


class Conformance:
    """Every conformance check of one FMU type; subclasses set the class attributes."""

    NAME: ClassVar[str]
    # Parameters for the FMU-vs-core comparisons (the rest stay at their start values).
    PARAMS: ClassVar[dict[str, Any]] = {}
    # Parameters of a second instance, for the independence check.
    OTHER_PARAMS: ClassVar[dict[str, Any]] = {}
    # (parameter, bad value, text the error message must contain)
    BAD_PARAMS: ClassVar[list[tuple[str, Any, str]]] = []
    N: ClassVar[int] = N_STEPS
    # fmus.cmd_build.BACKENDS: which build of the type this class checks.
    BACKEND: ClassVar[str] = "native"
    # A mild step size the FMU must reject (None: all positive steps are valid).
    BAD_STEP: ClassVar[float | None] = None

    @staticmethod
    def inputs(k: int) -> dict[str, float]:
        raise NotImplementedError

    # ---- fixtures -----------------------------------------------------------

    @pytest.fixture(scope="class")
    @classmethod
    def spec(cls) -> ModelSpec:
        return contract_spec(cls.NAME)

    @pytest.fixture(scope="class")
    @classmethod
    def fmu(cls, built_fmu: Callable[..., Path]) -> Path:
        return built_fmu(cls.NAME, cls.BACKEND)

    @pytest.fixture(scope="class")
    @classmethod
    def unzip(cls, fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
        return extract(str(fmu), unzipdir=str(tmp_path_factory.mktemp(cls.NAME)))

    @pytest.fixture(scope="class")
    @classmethod
    def reference(cls, spec: ModelSpec) -> list[dict[str, Any]]:
        """The core driven directly: outputs after construction, then after each step."""
        return run_core(spec, cls.PARAMS, cls.inputs, cls.N)

    def new(self, fmu: Path, unzip: str, name: str = "inst") -> Instance:
        return Instance(fmu, unzip, name)

    # ---- model description ----------------------------------------------------

    def test_validates_with_zero_problems(self, fmu: Path) -> None:
        assert validate_fmu(str(fmu)) == []

    def test_model_description_equals_contract(self, fmu: Path, spec: ModelSpec) -> None:
        md = read_model_description(str(fmu))
        from cfmmr.fmus.cmd_build import BACKENDS

        assert md.coSimulation.modelIdentifier == self.NAME
        assert Path(fmu).name == BACKENDS[self.BACKEND].file_name(self.NAME)
        got = [(v.name, v.causality, v.variability, v.type, v.unit or "", v.description)
               for v in md.modelVariables]
        want = [(v.name, v.causality, v.variability, v.type, v.unit, v.description) for v in spec.variables]
        assert got == want
        for v, mv in zip(spec.variables, md.modelVariables):
            assert mv.valueReference == spec.value_reference(v.name)
            if v.causality == "parameter":
                assert mv.variability == ("tunable" if v.tunable else "fixed")
            if v.type != "Real":
                assert mv.variability in ("fixed", "tunable", "discrete")
            parse = int if v.type == "Integer" else float
            assert (None if mv.min is None else parse(mv.min)) == v.min, v.name
            assert (None if mv.max is None else parse(mv.max)) == v.max, v.name
            if v.allowed:
                assert all(a in v.description for a in v.allowed), v.name   # the set is documented
            if v.start is not None:
                start = mv.start
                parsed = {"Real": float, "Integer": int, "String": str,
                          "Boolean": lambda s: s == "true"}[v.type](start)
                assert parsed == v.start, v.name

    def test_contract_variables_are_all_present(self, spec: ModelSpec) -> None:
        """Nothing of docs/interfaces.md renamed or dropped: the contract rows are declared."""
        contract = [v.name for v in spec.variables if v.contract]
        assert contract == [n for n in CONTRACT_NAMES[self.NAME]]

    def test_contract_types_and_units_as_in_interfaces_md(self, fmu: Path) -> None:
        md = read_model_description(str(fmu))
        by_name = {v.name: v for v in md.modelVariables}
        for name, unit in CONTRACT_UNITS[self.NAME].items():
            assert (by_name[name].unit or "") == unit, name
        for name in CONTRACT_NAMES[self.NAME]:
            assert by_name[name].type == CONTRACT_TYPES.get((self.NAME, name), "Real"), name

    def test_units_and_structure(self, fmu: Path, spec: ModelSpec) -> None:
        with zipfile.ZipFile(fmu) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        units = {u.get("name"): {k: int(e) for k, e in u.find("BaseUnit").attrib.items()}
                 for u in root.iter("Unit")}
        used = {v.unit for v in spec.variables if v.unit}
        assert set(units) == used
        for name, exps in units.items():
            assert exps == EXPECTED_UNITS[name], name
        index = {v.name: i + 1 for i, v in enumerate(spec.variables)}
        outputs = [v for v in spec.variables if v.causality == "output"]
        got = [(int(u.get("index")), u.get("dependencies")) for u in root.find("ModelStructure/Outputs")]
        assert got == [(index[v.name], " ".join(str(index[d]) for d in sorted(v.depends_on, key=index.get)))
                       for v in outputs]
        iu = [int(u.get("index")) for u in root.find("ModelStructure/InitialUnknowns")]
        assert iu == [index[v.name] for v in outputs]
        cs = root.find("CoSimulation").attrib
        assert cs["canGetAndSetFMUstate"] == "true" and cs["canSerializeFMUstate"] == "true"
        assert cs["canHandleVariableCommunicationStepSize"] == ("true" if spec.variable_step else "false")
        assert all(sv.get("description") for sv in root.iter("ScalarVariable"))

    # ---- behaviour ------------------------------------------------------------

    def test_behaviour_equals_core(self, fmu: Path, unzip: str, spec: ModelSpec,
                                   reference: list[dict[str, Any]]) -> None:
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        assert_rows_equal([inst.get(inst.outputs)], reference[:1])
        assert_rows_equal(run_fmu(inst, self.inputs, self.N), reference[1:])
        assert inst.errors() == []
        inst.free()

    def test_inputs_held_by_the_shim_reach_reads_and_states(self, fmu: Path, unzip: str) -> None:
        """An input set but not yet stepped reads back, and is part of an FMU state."""
        a, b = self.new(fmu, unzip, "a"), self.new(fmu, unzip, "b")
        for inst in (a, b):
            inst.init(self.PARAMS)
            run_fmu(inst, self.inputs, 3)
        u, other = self.inputs(3), self.inputs(40)
        a.set(u)
        assert a.get(list(u)) == u
        state = a.slave.getFMUstate()
        a.set(other)
        a.slave.setFMUstate(state)
        a.slave.freeFMUstate(state)
        a.slave.doStep(3 * H, H)
        b.set(u)
        b.slave.doStep(3 * H, H)
        assert a.get(a.outputs) == b.get(b.outputs)
        a.free()
        b.free()

    def test_declared_dependencies_match_behaviour(self, fmu: Path, unzip: str, spec: ModelSpec) -> None:
        """Every output's ModelStructure dependencies against behaviour: at
        one communication point, after a step, each input is set to a new value and
        all outputs are read. An output must change for at least one of the inputs
        it declares (a declaration must not be empty words) and must not change for
        any input it does not declare."""
        index = {v.name: v for v in spec.variables}
        inputs = [v.name for v in spec.by_causality("input") if v.type == "Real"]
        for name in inputs:
            inst = self.new(fmu, unzip)
            inst.init(self.PARAMS)
            run_fmu(inst, self.inputs, 3)
            before = inst.get(inst.outputs)
            inst.set({name: self.inputs(3).get(name, 0.0) + 0.37})
            after = inst.get(inst.outputs)
            for out in inst.outputs:
                declared = name in index[out].depends_on
                if not declared:
                    assert after[out] == before[out], f"{out} changed with {name}, not declared"
            inst.free()
        for out in spec.by_causality("output"):
            if out.depends_on:
                changed = []
                for name in out.depends_on:
                    inst = self.new(fmu, unzip)
                    inst.init(self.PARAMS)
                    run_fmu(inst, self.inputs, 3)
                    before = inst.get([out.name])
                    inst.set({name: self.inputs(3).get(name, 0.0) + 0.37})
                    changed.append(inst.get([out.name]) != before)
                    inst.free()
                assert any(changed), f"{out.name} declares {out.depends_on} but none changes it"

    # ---- lifecycle ------------------------------------------------------------

    def test_reset_then_run_again(self, fmu: Path, unzip: str, reference: list[dict[str, Any]]) -> None:
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 10)
        inst.slave.reset()
        inst.init(self.PARAMS)
        assert_rows_equal(run_fmu(inst, self.inputs, 20), reference[1:21])
        inst.free()

    def test_two_instances_are_independent(self, fmu: Path, unzip: str, spec: ModelSpec,
                                           reference: list[dict[str, Any]]) -> None:
        other_ref = run_core(spec, self.OTHER_PARAMS, self.inputs_other, 30)
        a, b = self.new(fmu, unzip, "a"), self.new(fmu, unzip, "b")
        a.init(self.PARAMS)
        b.init(self.OTHER_PARAMS)
        rows_a, rows_b = [], []
        for k in range(30):  # interleaved
            rows_a += run_fmu(a, self.inputs, 1, k0=k, t0=k * H)
            rows_b += run_fmu(b, self.inputs_other, 1, k0=k, t0=k * H)
        assert_rows_equal(rows_a, reference[1:31])
        assert_rows_equal(rows_b, other_ref[1:31])
        a.free()
        b.free()

    def inputs_other(self, k: int) -> dict[str, float]:
        return self.inputs(k + 5)

    # ---- FMU state ------------------------------------------------------------

    def test_get_set_state_continues_bit_identically(self, fmu: Path, unzip: str) -> None:
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 20)
        state = inst.slave.getFMUstate()
        first = run_fmu(inst, self.inputs, 20, t0=20 * H, k0=20)
        inst.slave.setFMUstate(state)
        again = run_fmu(inst, self.inputs, 20, t0=20 * H, k0=20)
        assert again == first  # bit-identical, not just close
        inst.slave.freeFMUstate(state)
        inst.free()

    def test_serialized_state_restores_into_a_fresh_instance(self, fmu: Path, unzip: str) -> None:
        inst = self.new(fmu, unzip, "src")
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 15)
        state = inst.slave.getFMUstate()
        blob = inst.slave.serializeFMUstate(state)
        inst.slave.freeFMUstate(state)
        first = run_fmu(inst, self.inputs, 15, t0=15 * H, k0=15)
        inst.free()
        fresh = self.new(fmu, unzip, "dst")
        restored = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(restored)
        fresh.slave.freeFMUstate(restored)
        assert run_fmu(fresh, self.inputs, 15, t0=15 * H, k0=15) == first
        fresh.free()

    # ---- bad use ----------------------------------------------------------------

    def test_do_step_before_initialization_is_an_error(self, fmu: Path, unzip: str) -> None:
        inst = self.new(fmu, unzip)
        assert call_status(inst.slave.doStep, 0.0, H) == STATUS_ERROR
        assert any("fmi2DoStep" in m and "phase" in m for m in inst.errors())
        inst.init(self.PARAMS)  # still usable
        run_fmu(inst, self.inputs, 1)
        inst.free()

    def test_outputs_before_initialization_are_an_error(self, fmu: Path, unzip: str, spec: ModelSpec) -> None:
        inst = self.new(fmu, unzip)
        out = next(v.name for v in spec.by_causality("output") if v.type == "Real")
        assert call_status(inst.slave.getReal, [inst.vr[out]]) == STATUS_ERROR
        assert any("fmi2EnterInitializationMode" in m for m in inst.errors())
        inst.free()

    @pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
    def test_non_finite_input_is_an_error_naming_it(self, fmu: Path, unzip: str, spec: ModelSpec,
                                                    bad: float) -> None:
        name = spec.by_causality("input")[-1].name
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 2)
        before = inst.get(inst.outputs)
        inst.set({name: bad})
        assert call_status(inst.slave.doStep, 2 * H, H) == STATUS_ERROR
        assert any(name in m for m in inst.errors()), inst.messages
        assert inst.get(inst.outputs) == before  # the step did not happen
        inst.free()

    def test_bad_parameters_fail_initialization_naming_them(self, fmu: Path, unzip: str) -> None:
        assert self.BAD_PARAMS
        for name, value, text in self.BAD_PARAMS:
            inst = self.new(fmu, unzip)
            inst.slave.setupExperiment(startTime=0.0)
            inst.set({name: value})
            inst.slave.enterInitializationMode()
            assert call_status(inst.slave.exitInitializationMode) == STATUS_ERROR, name
            assert any(text in m for m in inst.errors()), (name, inst.messages)
            inst.slave.freeInstance()

    def test_bad_step_size_is_rejected(self, fmu: Path, unzip: str, spec: ModelSpec) -> None:
        """BAD_STEP is refused with a message; an FMU without one declares
        canHandleVariableCommunicationStepSize and takes an odd step (10.5 ms)."""
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        if self.BAD_STEP is None:
            assert spec.variable_step
            assert call_status(inst.slave.doStep, 0.0, 0.0105) == 0 and inst.errors() == []
        else:
            assert call_status(inst.slave.doStep, 0.0, self.BAD_STEP) == STATUS_ERROR
            assert any("integer multiple" in m for m in inst.errors()), inst.messages
        inst.free()

    def test_bad_calls_are_errors_naming_what_is_wrong(self, fmu: Path, unzip: str, spec: ModelSpec) -> None:
        """Each refused call: status fmi2Error and a message with the name, with
        logging off; the instance is still usable afterwards."""
        out = next(v.name for v in spec.by_causality("output") if v.type == "Real")
        inp = spec.by_causality("input")[0].name
        par = next(v.name for v in spec.by_causality("parameter") if v.type == "Real")
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 2)
        cases = [
            (lambda: inst.slave.doStep(2 * H, 0.0), "communication step size"),
            (lambda: inst.slave.doStep(2 * H, -H), "communication step size"),
            (lambda: inst.slave.doStep(2 * H, math.nan), "communication step size"),
            (lambda: inst.slave.doStep(7 * H, H), "contiguous"),
            (lambda: inst.slave.setReal([inst.vr[out]], [1.0]), f"{out} is an output"),
            (lambda: inst.slave.setReal([inst.vr[par]], [1.0]), f"parameter {par} is fixed"),
            (lambda: inst.slave.getReal([len(spec.variables) + 5]), "out of range"),
            (lambda: inst.slave.getInteger([inst.vr[inp]]), f"{inp} is Real, not Integer"),
        ]
        for call, text in cases:
            del inst.messages[:]
            assert call_status(call) == STATUS_ERROR, text
            assert any(text in m for m in inst.errors()), (text, inst.messages)
        del inst.messages[:]
        rows = run_fmu(inst, self.inputs, 1, t0=2 * H, k0=2)   # still usable
        assert len(rows) == 1 and inst.errors() == []
        inst.free()

    def test_declared_ranges_are_enforced(self, fmu: Path, unzip: str, spec: ModelSpec) -> None:
        """Every min/max/allowed of the modelDescription is checked at initialization:
        a value just outside is fmi2Error naming the parameter."""
        checked = 0
        for v in spec.by_causality("parameter"):
            outside = []
            if v.min is not None:
                outside.append(v.min - 1 if v.type == "Integer" else v.min - 1e-3 * max(1.0, abs(v.min)))
            if v.max is not None:
                outside.append(v.max + 1 if v.type == "Integer" else v.max + 1e-3 * max(1.0, abs(v.max)))
            if v.allowed:
                outside.append("not_a_" + v.allowed[0])
            for value in outside:
                inst = self.new(fmu, unzip)
                inst.slave.setupExperiment(startTime=0.0)
                inst.set({**self.PARAMS, v.name: value})
                inst.slave.enterInitializationMode()
                assert call_status(inst.slave.exitInitializationMode) == STATUS_ERROR, (v.name, value)
                assert any(v.name in m for m in inst.errors()), (v.name, inst.messages)
                inst.slave.freeInstance()
                checked += 1
        assert checked == sum((v.min is not None) + (v.max is not None) + bool(v.allowed)
                              for v in spec.by_causality("parameter"))

    def test_foreign_state_blobs_are_refused_unexecuted(self, fmu: Path, unzip: str, tmp_path: Path,
                                                        built_fmu: Callable[..., Path]) -> None:
        """A crafted pickle that would create a file, random bytes, a truncated state
        and the state of another FMU type: fmi2DeSerializeFMUstate or fmi2SetFMUstate
        returns fmi2Error with a message, the file is never created, and the instance
        still restores its own state."""
        import pickle

        marker = tmp_path / "pwned"

        class Exploit:
            def __reduce__(self):
                return (open, (str(marker), "w"))

        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 3)
        own = inst.slave.serializeFMUstate(inst.slave.getFMUstate())
        other_name = "SensorFusion" if self.NAME != "SensorFusion" else "KinematicController"
        other_fmu = built_fmu(other_name, self.BACKEND)
        other = Instance(other_fmu, extract(str(other_fmu)), "other")
        other.init({})
        foreign = other.slave.serializeFMUstate(other.slave.getFMUstate())
        other.free()
        blobs = {"pickle": pickle.dumps(Exploit()), "random": bytes(range(256)) * 4,
                 "truncated": own[: len(own) // 2], "other FMU": foreign}
        for label, blob in blobs.items():
            del inst.messages[:]
            status = call_status(lambda: inst.slave.setFMUstate(inst.slave.deSerializeFMUstate(blob)))
            assert status == STATUS_ERROR, label
            assert inst.errors(), label
            assert not marker.exists(), label
        inst.slave.setFMUstate(inst.slave.deSerializeFMUstate(own))
        assert run_fmu(inst, self.inputs, 2, t0=3 * H, k0=3)
        assert not marker.exists()
        inst.free()

    # ---- other hosts ------------------------------------------------------------

    def test_runs_in_simulate_fmu(self, fmu: Path, spec: ModelSpec,
                                  reference: list[dict[str, Any]]) -> None:
        """FMPy's own co-simulation loop gives the core's numbers (to 1e-12, as run_fmu).

        simulate_fmu is what a user calls first and it drives the FMU differently
        from run_fmu: it validates and extracts its own copy, sets the parameters in
        two passes (before and in initialization mode), applies the inputs from a
        table before each doStep and steps by t_(k+1) - t_k, which is H only to
        within rounding. The inputs are tabulated on the communication grid
        t_k = k H, where FMPy's linear interpolation returns the table value exactly
        (weight 1 on that row), so the core driven with the same inputs(k) is the
        reference. The step-size rounding (~1e-16 relative in h) is the only difference:
        it moves the outputs that are finite differences over a step (e.g. K's
        axle2.omega_r_dot) by up to ~1e-13 relative, measured, so 1e-12 still holds.
        """
        n = 20
        types = {v.name: v.type for v in spec.by_causality("input")}
        names = list(self.inputs(0))
        dtype = [("time", np.float64)] + [(name, {"Real": np.float64, "Integer": np.int32,
                                                  "Boolean": np.bool_}[types[name]]) for name in names]
        table = np.array([(k * H, *(self.inputs(k)[name] for name in names)) for k in range(n + 1)],
                         dtype=dtype)
        res = simulate_fmu(str(fmu), fmi_type="CoSimulation", start_time=0.0, stop_time=n * H,
                           output_interval=H, start_values=dict(self.PARAMS), input=table)
        assert list(res["time"]) == [k * H for k in range(n + 1)]
        rows = [{name: res[name][k].item() for name in reference[0]} for k in range(n + 1)]
        assert_rows_equal(rows, reference[:n + 1])

    def test_runs_in_libcosim(self, fmu: Path, spec: ModelSpec) -> None:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave

        zero = run_core(spec, self.PARAMS, lambda k: {}, 20)[-1]
        ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        idx = [ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=f"i{j}")) for j in (0, 1)]
        for j in idx:
            for name, value in self.PARAMS.items():
                vr, t = spec.value_reference(name), type(value)
                setter = {float: ex.real_initial_value, int: ex.integer_initial_value,
                          bool: ex.boolean_initial_value, str: ex.string_initial_value}[t]
                setter(j, vr, value)
        assert ex.step(20)
        reals = [v.name for v in spec.by_causality("output") if v.type == "Real"]
        vrs = [spec.value_reference(n) for n in reals]
        for j in idx:
            got = dict(zip(reals, obs.last_real_values(j, vrs)))
            assert_rows_equal([got], [{n: zero[n] for n in reals}], tol=1e-9)

    def test_runs_in_a_c_host_without_python(self, fmu: Path, unzip: str, spec: ModelSpec,
                                             c_host: Path) -> None:
        guid = read_model_description(str(fmu)).guid
        reals = [v.name for v in spec.by_causality("output") if v.type == "Real"][:6]
        res = run_c_host(c_host, unzip, spec, guid, 100, H, reals)
        assert res.returncode == 0, res.stdout + res.stderr
        zero = run_core(spec, {}, lambda k: {}, 100)[-1]
        got = parse_host_outputs(res.stdout)
        assert got == {spec.value_reference(n): zero[n] for n in reals}

class NativeChecks:
    """What only the native backend promises (docs/using-fmus.md): self-contained, both
    platforms, sources declared, small."""

    def test_needs_nothing_but_itself(self, fmu: Path) -> None:
        from cfmmr.fmus.toolchain import WIN64

        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            root = ET.fromstring(z.read("modelDescription.xml"))
        cs = root.find("CoSimulation")
        assert cs.get("needsExecutionTool") == "false"
        assert f"binaries/linux64/{self.NAME}.so" in names
        if WIN64.available() or IN_CI:
            assert f"binaries/win64/{self.NAME}.dll" in names
        declared = [f.get("name") for f in cs.findall("SourceFiles/File")]
        assert declared and all(f"sources/{n}" in names for n in declared)
        assert {n for n in names if n.startswith("sources/") and n.endswith(".c")} == \
            {f"sources/{n}" for n in declared}
        assert not any(n.endswith(".py") for n in names)

    def test_is_at_most_100_kb(self, fmu: Path) -> None:
        assert fmu.stat().st_size <= 100 * 1024

    def test_linux_binary_needs_only_libc_and_libm(self, fmu: Path, unzip: str) -> None:
        need("readelf", "binutils: the binary's dynamic section")
        so = Path(unzip) / "binaries" / "linux64" / f"{self.NAME}.so"
        dyn = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
        needed = set(re.findall(r"Shared library: \[([^\]]+)\]", dyn))
        assert needed <= {"libc.so.6", "libm.so.6"}, needed


class PythonChecks:
    """What only the Python backend (pythonfmu + the shim) has."""

    def test_behaviour_equals_core_without_the_fast_path(self, fmu: Path, unzip: str,
                                                         reference: list[dict[str, Any]],
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
        """The same through pythonfmu's own data path (the shim's fast path off)."""
        monkeypatch.setenv("CFMMR_FMU_NO_FAST", "1")
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        assert_rows_equal(run_fmu(inst, self.inputs, 30), reference[1:31])
        inst.free()

    def test_terminate_and_free_leave_no_core_behind(self, fmu: Path, unzip: str, spec: ModelSpec) -> None:
        cls = core_class(spec)
        gc.collect()
        # type(o), not isinstance: some live objects (canopen's _UninitializedNetwork)
        # raise from __getattribute__("__class__")
        before = sum(type(o) is cls for o in gc.get_objects())
        inst = self.new(fmu, unzip)
        inst.init(self.PARAMS)
        run_fmu(inst, self.inputs, 2)
        inst.free()
        gc.collect()
        assert sum(type(o) is cls for o in gc.get_objects()) == before

    def test_c_host_reports_a_missing_interpreter(self, fmu: Path, unzip: str, spec: ModelSpec,
                                                  c_host: Path) -> None:
        guid = read_model_description(str(fmu)).guid
        res = run_c_host(c_host, unzip, spec, guid, 1, H, [], env={"CFMMR_FMU_PYTHON": "/nonexistent"})
        assert res.returncode == 3
        assert "CFMMR_FMU_PYTHON=/nonexistent is not an executable Python interpreter" in res.stdout

    def test_c_host_runs_the_code_shipped_in_the_fmu(self, fmu: Path, unzip: str, spec: ModelSpec,
                                                      c_host: Path) -> None:
        guid = read_model_description(str(fmu)).guid
        res = run_c_host(c_host, unzip, spec, guid, 1, H, [])
        assert res.returncode == 0, res.stdout + res.stderr
        package = json.loads((Path(unzip) / "resources" / "cfmmr_build.json").read_text())["package"]
        assert package.startswith("cfmmr_") and package != "cfmmr"
        assert f"(runtime {Path(unzip).resolve()}/resources/{package}/fmus/runtime)" in res.stdout



# Contract rows of docs/interfaces.md, written out (independent of fmus/models).
_AXLE_K = ["x_r", "y_r", "phi_r", "v_r", "omega_r", "v_r_dot", "omega_r_dot"]
CONTRACT_NAMES: dict[str, list[str]] = {
    "KinematicController": [
        "k1", "k2", "r_m", "epsilon", "frame_length", "v_max", "psi_max", "x0", "y0", "phi0",
        "velocity_feedback", "x_d", "y_d", "phi_d", "v_d", "kappa_d",
        "axle1.v_s", "axle1.omega_s", "axle1.phi_s", "axle2.v_s", "axle2.omega_s", "axle2.phi_s",
        "x_r", "y_r", "phi_r", "v_r", "omega_r", "psi", "e", "theta", "alpha",
        *[f"axle1.{n}" for n in _AXLE_K], *[f"axle2.{n}" for n in _AXLE_K]],
    "DynamicController": [
        "axle", "robust", "K1", "K2", "k_X", "k_Y", "k_phi", "wheel_radius", "half_axle_length",
        "tau_max", "EI", "frame_length", *_AXLE_K, "x_s", "y_s", "phi_s", "v_s", "omega_s",
        "x_n", "y_n", "phi_n", "tau_left", "tau_right", "e_X", "e_Y", "e_phi", "F_K_norm"],
    "SensorFusion": [
        "axle", "cooperative", "wheel_radius", "half_axle_length", "encoder_cpr", "frame_length",
        "frame_thickness", "gauge_positions", "x0", "y0", "phi0", "theta_left", "theta_right",
        *[f"strain{j}" for j in range(1, 6)], "n_x", "n_y", "n_phi",
        "n_P11", "n_P12", "n_P13", "n_P22", "n_P23", "n_P33",
        "x_s", "y_s", "phi_s", "v_s", "omega_s", "ekf_x", "ekf_y", "ekf_phi",
        "ekf_P11", "ekf_P12", "ekf_P13", "ekf_P22", "ekf_P23", "ekf_P33",
        "rps_x", "rps_y", "rps_phi", "ci_omega"],
    "CfmmrPlant": [
        "terrain", "seed", "x0", "y0", "phi0", "physics_rate", "strain_noise", "encoder_cpr",
        "axle1.tau_left", "axle1.tau_right", "axle2.tau_left", "axle2.tau_right",
        "axle1.theta_left", "axle1.theta_right", "axle2.theta_left", "axle2.theta_right",
        *[f"strain{j}" for j in range(1, 6)],
        "axle1.x", "axle1.y", "axle1.phi", "axle2.x", "axle2.y", "axle2.phi",
        "x_R", "y_R", "phi_R", "off_tracking", "collision"],
}
# The N-axle FMUs (docs/interfaces.md, docs/naxle.md 5-7): role in place of axle,
# each neighbour's side in place of n_* / x_n .. phi_n, axle1 .. axleN for K.
_POSE = ["x", "y", "phi"]
_COV = ["P11", "P12", "P13", "P22", "P23", "P33"]
CONTRACT_NAMES.update({
    "DynamicController_Naxle": [
        "role", "robust", "K1", "K2", "k_X", "k_Y", "k_phi", "wheel_radius", "half_axle_length",
        "tau_max", "EI", "frame_length", *_AXLE_K, "x_s", "y_s", "phi_s", "v_s", "omega_s",
        *[f"{side}_{q}" for side in ("front", "rear") for q in _POSE],
        "tau_left", "tau_right", "e_X", "e_Y", "e_phi", "F_K_norm"],
    "SensorFusion_Naxle": [
        "role", "cooperative", "wheel_radius", "half_axle_length", "encoder_cpr", "frame_length",
        "frame_thickness", "gauge_positions", "x0", "y0", "phi0", "theta_left", "theta_right",
        *[f"{side}_strain{j}" for side in ("front", "rear") for j in range(1, 6)],
        *[f"{side}_{q}" for side in ("front", "rear") for q in _POSE + _COV],
        "x_s", "y_s", "phi_s", "v_s", "omega_s", "ekf_x", "ekf_y", "ekf_phi",
        "ekf_P11", "ekf_P12", "ekf_P13", "ekf_P22", "ekf_P23", "ekf_P33",
        *[f"{side}_{q}" for side in ("front", "rear") for q in ("rps_x", "rps_y", "rps_phi", "ci_omega")]],
    "KinematicController_3axles": [
        "k1", "k2", "r_m", "epsilon", "frame_length", "v_max", "psi_max", "x0", "y0", "phi0",
        "velocity_feedback", "x_d", "y_d", "phi_d", "v_d", "kappa_d",
        *[f"axle{j}.{q}" for j in (1, 2, 3) for q in ("v_s", "omega_s", "phi_s")],
        "x_r", "y_r", "phi_r", "v_r", "omega_r", "psi", "e", "theta", "alpha",
        *[f"axle{j}.{n}" for j in (1, 2, 3) for n in _AXLE_K]],
})


def _units(spec: str) -> dict[str, str]:
    """'a b:m c:rad' -> {a: m, b: m, c: rad}: names take the unit that follows them."""
    out, pending = {}, []
    for tok in spec.split():
        name, _, unit = tok.partition(":")
        pending.append(name)
        if unit:
            out.update(dict.fromkeys(pending, unit))
            pending = []
    return out


_K_AXLE = "x_r y_r:m phi_r:rad v_r:m/s omega_r:rad/s v_r_dot:m/s2 omega_r_dot:rad/s2"
# The units docs/interfaces.md states explicitly (rows with an empty unit cell are left out).
CONTRACT_UNITS: dict[str, dict[str, str]] = {
    "KinematicController": _units(
        "k1:m/s k2:rad/s r_m:m epsilon:1 frame_length:m v_max:m/s psi_max:rad x0 y0:m phi0:rad "
        "x_d y_d:m phi_d:rad v_d:m/s kappa_d:1/m axle1.v_s:m/s axle1.omega_s:rad/s axle1.phi_s:rad "
        "axle2.v_s:m/s axle2.omega_s:rad/s axle2.phi_s:rad x_r y_r:m phi_r:rad v_r:m/s omega_r:rad/s "
        "psi:rad e:m theta alpha:rad "
        + " ".join(f"axle{i}." + tok for i in (1, 2) for tok in _K_AXLE.split())),
    "DynamicController": _units("wheel_radius half_axle_length:m tau_max:N.m EI:N.m2 frame_length:m "
                                "x_n y_n:m phi_n:rad tau_left tau_right:N.m"),
    "SensorFusion": _units("wheel_radius half_axle_length frame_length frame_thickness x0 y0:m phi0:rad "
                           "theta_left theta_right:rad strain1 strain2 strain3 strain4 strain5:1 "
                           "n_x n_y:m n_phi:rad rps_x rps_y:m rps_phi:rad ci_omega:1"),
    "CfmmrPlant": _units("x0 y0:m phi0:rad physics_rate:Hz strain_noise:1 axle1.tau_left axle1.tau_right "
                         "axle2.tau_left axle2.tau_right:N.m axle1.theta_left axle1.theta_right "
                         "axle2.theta_left axle2.theta_right:rad strain1 strain2 strain3 strain4 strain5:1 "
                         "axle1.x axle1.y:m axle1.phi:rad axle2.x axle2.y:m axle2.phi:rad x_R y_R:m "
                         "phi_R:rad off_tracking:rad"),
}
_SIDES_S = " ".join(f"{side}_strain{j}" for side in ("front", "rear") for j in range(1, 6))
CONTRACT_UNITS.update({
    "DynamicController_Naxle": _units("wheel_radius half_axle_length:m tau_max:N.m EI:N.m2 frame_length:m "
                                      "front_x front_y:m front_phi:rad rear_x rear_y:m rear_phi:rad "
                                      "tau_left tau_right:N.m"),
    "SensorFusion_Naxle": _units("wheel_radius half_axle_length frame_length frame_thickness x0 y0:m phi0:rad "
                                 f"theta_left theta_right:rad {_SIDES_S}:1 front_x front_y:m front_phi:rad "
                                 "front_P11 front_P12:m2 front_P13:m.rad front_P22:m2 front_P23:m.rad "
                                 "front_P33:rad2 rear_x rear_y:m rear_phi:rad front_rps_x front_rps_y:m "
                                 "front_rps_phi:rad front_ci_omega:1 rear_rps_x rear_rps_y:m rear_rps_phi:rad "
                                 "rear_ci_omega:1"),
    "KinematicController_3axles": _units(
        "k1:m/s k2:rad/s r_m:m epsilon:1 frame_length:m v_max:m/s psi_max:rad x0 y0:m phi0:rad "
        "x_d y_d:m phi_d:rad v_d:m/s kappa_d:1/m "
        + " ".join(f"axle{j}.v_s:m/s axle{j}.omega_s:rad/s axle{j}.phi_s:rad" for j in (1, 2, 3))
        + " x_r y_r:m phi_r:rad v_r:m/s omega_r:rad/s psi:rad e:m theta alpha:rad "
        + " ".join(f"axle{i}." + tok for i in (1, 2, 3) for tok in _K_AXLE.split())),
})
CONTRACT_TYPES: dict[tuple[str, str], str] = {
    ("KinematicController_3axles", "velocity_feedback"): "Boolean",
    ("DynamicController_Naxle", "role"): "String", ("DynamicController_Naxle", "robust"): "Boolean",
    ("SensorFusion_Naxle", "role"): "String", ("SensorFusion_Naxle", "cooperative"): "Boolean",
    ("SensorFusion_Naxle", "encoder_cpr"): "Integer", ("SensorFusion_Naxle", "gauge_positions"): "String",
    ("KinematicController", "velocity_feedback"): "Boolean",
    ("DynamicController", "axle"): "Integer", ("DynamicController", "robust"): "Boolean",
    ("SensorFusion", "axle"): "Integer", ("SensorFusion", "cooperative"): "Boolean",
    ("SensorFusion", "encoder_cpr"): "Integer", ("SensorFusion", "gauge_positions"): "String",
    ("CfmmrPlant", "terrain"): "String", ("CfmmrPlant", "seed"): "Integer",
    ("CfmmrPlant", "encoder_cpr"): "Integer", ("CfmmrPlant", "collision"): "Boolean",
}
