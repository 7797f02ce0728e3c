"""The version-neutral modelDescription view (orchestrator/model_view.py): the same
questions answered for an FMI 2.0 and an FMI 3.0 modelDescription, against the
values written in the XML by hand (tests/orchestrator/data/fake_md.py, the Types3
model of tests/orchestrator/fmu_sources_fmi3/cfmu3.py)."""
from __future__ import annotations

import platform
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "fmu_sources_fmi3"))
sys.path.insert(0, str(HERE / "data"))
import cfmu3  # noqa: E402
import fake_md  # noqa: E402

from cfmmr.orchestrator.master_rules import MasterError  # noqa: E402
from cfmmr.orchestrator.model_view import ModelView, expand_arrays, view_of  # noqa: E402
from cfmmr.orchestrator.scenario import Connection, InstanceSpec, Scenario  # noqa: E402

ROW_MAJOR_2x3 = ["[1,1]", "[1,2]", "[1,3]", "[2,1]", "[2,2]", "[2,3]"]


@pytest.fixture(scope="module")
def types3(tmp_path_factory) -> ModelView:
    from fmpy import read_model_description

    xml = tmp_path_factory.mktemp("types3") / "modelDescription.xml"
    xml.write_text(cfmu3.model_description("Types3"), encoding="utf-8")
    return view_of(read_model_description(str(xml)))


@pytest.fixture(scope="module")
def gain(tmp_path_factory) -> ModelView:
    return view_of(fake_md.read(tmp_path_factory.mktemp("gain"), "Gain", fake_md.GAIN, fake_md.GAIN_DEPS))


def test_fmi2_variables_keep_their_type_name_and_get_a_kind(gain):
    assert not gain.is_fmi3 and gain.fmi_version == "2.0"
    assert set(gain.variables) == {"u", "y", "k"}
    k = gain.variables["k"]
    assert (k.type, k.kind, k.causality, k.value_reference, k.min, k.max, k.start) == \
        ("Real", "float", "parameter", 2, "0", "10", "1.0")
    assert gain.variables["u"].unit == "m" and gain.variables["u"].shape == ()
    assert gain.feedthrough == {"y": {"u"}}


def test_fmi3_arrays_are_expanded_row_major_and_one_based(types3):
    assert types3.is_fmi3
    ya = types3.variables["ya"]
    assert (ya.type, ya.kind, ya.shape, ya.value_reference) == ("Float64", "float", (2, 3), 70)
    elements = [n for n in types3.variables if n.startswith("ya[")]
    assert elements == [f"ya{i}" for i in ROW_MAJOR_2x3]
    assert [types3.variables[n].offset for n in elements] == list(range(6))
    assert types3.variables["ya[2,1]"].shape == () and types3.variables["ya[2,1]"].value_reference == 70
    assert types3.variables["ua[1,3]"].start == 0.0          # "0 0 0 0 0 0", element 3
    assert types3.lookup("ya[ 2, 3]").name == "ya[2,3]" and types3.lookup("ya[3,1]") is None
    assert [types3.variables[f"yb[{i}]"].kind for i in range(1, 5)] == ["int"] * 4


def test_fmi3_types_are_normalised_onto_kinds(types3):
    kinds = {t: types3.variables[f"u_{t}"].kind for t in cfmu3.TYPES}
    assert kinds["Float32"] == kinds["Float64"] == "float"
    assert {kinds[t] for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")} == {"int"}
    assert kinds["Boolean"] == "bool" and kinds["Enumeration"] == "enum"
    assert types3.variables["u_Enumeration"].items == (("off", 1), ("slow", 2), ("fast", 3))
    assert types3.variables["u_String"].kind == "string" and types3.variables["u_Binary"].kind == "binary"


def test_fmi3_feedthrough_per_output_and_per_element(types3):
    ft = types3.feedthrough
    ua = {"ua"} | {f"ua{i}" for i in ROW_MAJOR_2x3}
    assert ft["ea"] == ua and ft["ea[2,3]"] == ua
    assert ft["ya"] == set() and ft["ya[1,1]"] == set()
    assert ft["e_Float64"] == {"u_Float64"} and ft["y_Float64"] == set()   # scalars: no element names


@pytest.mark.skipif(not (sys.platform.startswith("linux") and platform.machine() == "x86_64"),
                    reason="the folder names checked are the Linux x86_64 ones")
def test_platform_binary_folder_by_fmi_version(gain, types3):
    assert gain.platform_binary == "binaries/linux64/Gain.so"
    assert types3.platform_binary == "binaries/x86_64-linux/Types3.so"


def _view_of_xml(tmp_path: Path, name: str) -> ModelView:
    from fmpy import read_model_description

    xml = tmp_path / f"{name}.xml"
    xml.write_text(cfmu3.model_description(name), encoding="utf-8")
    return view_of(read_model_description(str(xml)))


def test_co_simulation_capabilities_and_refusals(tmp_path, types3):
    lag = _view_of_xml(tmp_path, "Lag3")      # declares all three capabilities
    assert lag.co_simulation and lag.can_get_set_state and lag.can_serialize_state and lag.early_return_allowed
    assert not (types3.can_get_set_state or types3.can_serialize_state or types3.early_return_allowed)
    assert lag.interface_problems("Lag3.fmu") == [] and lag.clocks == [] and lag.clocked == []
    me = _view_of_xml(tmp_path, "MEOnly")
    assert not me.co_simulation and me.other_interfaces == ["Model Exchange"]
    assert "(Model Exchange only)" in me.interface_problems("MEOnly.fmu")[0][0]
    clocked = _view_of_xml(tmp_path, "Clocked")
    assert clocked.clocks == ["tick"] and clocked.clocked == ["u"]
    assert "Clock variable(s) tick; clocked variable(s) u" in clocked.interface_problems("Clocked.fmu")[0][0]


def _scenario(connections, outputs=None) -> Scenario:
    instances = {n: InstanceSpec(n, Path(f"{n}.fmu")) for n in ("A", "B")}
    return Scenario(name="t", source="<test>", step_size=0.1, stop_time=1.0, instances=instances,
                    connections=connections, outputs=outputs)


def test_expand_arrays_turns_array_connections_and_outputs_into_elements(types3):
    slaves = {"A": SimpleNamespace(model_description=types3.model_description),
              "B": SimpleNamespace(model_description=types3.model_description)}
    scenario = _scenario([Connection("A", "ya", "B", "ua"), Connection("A", "y_Float64", "B", "u_Float64")],
                         outputs=["A.yb", "A.y_Int8"])
    out = expand_arrays(scenario, slaves)
    assert [(c.src_var, c.dst_var) for c in out.connections] == \
        [(f"ya{i}", f"ua{i}") for i in ROW_MAJOR_2x3] + [("y_Float64", "u_Float64")]
    assert out.outputs == ["A.yb[1]", "A.yb[2]", "A.yb[3]", "A.yb[4]", "A.y_Int8"]
    assert scenario.connections[0].src_var == "ya"                # the loaded scenario is left as written
    plain = _scenario([Connection("A", "y_Float64", "B", "u_Float64")])
    assert expand_arrays(plain, slaves) is plain
    with pytest.raises(MasterError, match=r"array size mismatch \(A.ya is \[2,3\], B.uc is \[3\]\)"):
        expand_arrays(_scenario([Connection("A", "ya", "B", "uc")]), slaves)
