"""What FMI 2.0 fixes about the stop time and the FMU state calls, on the native
FMUs through FMPy, with the messages (test_sanitizers.py asserts the statuses of
the same calls, FMI 2.0 and 3.0, from a C host under the sanitizers):
- a doStep that would end after a defined stopTime is fmi2Error naming both times;
  steps that reach it through accumulated round-off are not;
- fmi2FreeFMUstate with a null state is ignored (fmi2OK);
- a blob of the wrong length is refused with a message giving its own length.
"""
from __future__ import annotations

import pytest
from fmpy import extract
from fmpy.fmi2 import fmi2FMUstate

from cfmmr.fmus.contract import NATIVE_NAMES, NAXLE_NAMES, kinematic_name
from fmu_harness import STATUS_ERROR, Instance, call_status

H = 0.01
#: the two-axle FMUs and the N-axle ones (K for three axles stands for every N)
NAMES = NATIVE_NAMES + NAXLE_NAMES + (kinematic_name(3),)


@pytest.mark.parametrize("name", NAMES)
def test_a_step_past_the_stop_time_is_an_error(name: str, built_fmu, tmp_path) -> None:
    fmu = built_fmu(name)
    inst = Instance(fmu, extract(str(fmu), unzipdir=str(tmp_path / "x")))
    inst.slave.setupExperiment(startTime=0.0, stopTime=1.0)
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    t = 0.0
    for _ in range(100):          # t accumulated by addition: 1.0000000000000007 at the end
        inst.slave.doStep(t, H)
        t += H
    assert t != 1.0 and abs(t - 1.0) < 1e-12
    assert inst.errors() == []
    assert call_status(inst.slave.doStep, t, H) == STATUS_ERROR
    assert any("after the stop time 1" in m for m in inst.errors()), inst.messages
    inst.free()


def test_no_stop_time_means_no_limit(built_fmu, tmp_path) -> None:
    fmu = built_fmu("KinematicController")
    inst = Instance(fmu, extract(str(fmu), unzipdir=str(tmp_path / "x")))
    # stopTime 1.0 given but stopTimeDefined false: the value is not a limit
    inst.slave.fmi2SetupExperiment(inst.slave.component, False, 0.0, 0.0, False, 1.0)
    inst.slave.enterInitializationMode()
    inst.slave.exitInitializationMode()
    inst.slave.doStep(0.0, 2.0)
    assert inst.errors() == []
    inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_free_of_a_null_state_is_ignored_and_wrong_lengths_are_named(name: str, built_fmu, tmp_path) -> None:
    fmu = built_fmu(name)
    inst = Instance(fmu, extract(str(fmu), unzipdir=str(tmp_path / "x")))
    inst.init({})
    assert call_status(inst.slave.freeFMUstate, fmi2FMUstate()) == 0
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    inst.slave.freeFMUstate(state)
    for n in (len(blob) - 1, len(blob) + 8, len(blob) // 2):
        del inst.messages[:]
        assert call_status(inst.slave.deSerializeFMUstate, (blob + bytes(8))[:n]) == STATUS_ERROR
        assert any(f"FMU state of {n} bytes" in m for m in inst.errors()), (n, inst.messages)
    assert inst.errors() and all(str(len(blob)) in m for m in inst.errors())   # and this FMU's own
    inst.free()
