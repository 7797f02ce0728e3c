"""SSP export/import carries FMI 3.0 components (orchestrator/ssp.py, its types and
array elements from orchestrator/model_view.py): the run from the exported package
equals the run from the TOML, column by column."""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent / "fmu_sources_fmi3"))
sys.path.insert(0, str(Path(__file__).resolve().parent / "fmu_sources"))
import cfmu  # noqa: E402
import cfmu3  # noqa: E402

from cfmmr.orchestrator.cli import main  # noqa: E402
from cfmmr.orchestrator.recorder import read_timeseries  # noqa: E402


def test_export_and_run_an_ssp_with_fmi3_components(tmp_path):
    f3, f2 = cfmu3.fmus(), cfmu.fmus()
    toml = cfmu3.write_toml(tmp_path / "sys.toml", {
        "S": (f3["Types3"], {"u_Binary": "c0ffee00", "u_String": 'a "quoted", text'}),
        "R": (f3["Types3"], {"u_Int8": -5, "u_UInt64": 2**53 - 7, "ub[2]": 123, "u_Float32": 0.1,
                             "u_Enumeration": 3}),
        "L": (f3["Lag3"], {"T": 0.25, "terminate_time": 0.15}),
        "G": (f2["Gain"], {"k": 2.0}),
    }, ["S.ya -> R.ua", "S.y_UInt16 -> R.u_Int32", "L.y -> G.u", "G.y -> L.u"], stop_time=0.3,
        outputs=["S.e_Binary", "S.e_String", "R.ea", "R.eb", "R.e_Int8", "R.e_UInt64", "R.e_Int32", "R.e_Float32", "R.e_Enumeration",
                 "L.y", "G.y"])
    ssp = tmp_path / "sys.ssp"
    assert main(["export-ssp", str(toml), "-o", str(ssp)]) == 0
    with zipfile.ZipFile(ssp) as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
        ssv = ET.fromstring(z.read("resources/R.ssv"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.iterfind(".//ssd:Connection", ns)}
    assert ("S", "ya", "R", "ua") in conns and ("L", "y", "G", "u") in conns
    # SSP 1.0 types: every integer width is an Integer, the element parameter keeps its name
    params = {p.get("name"): (p[0].tag.split("}")[1], p[0].get("value")) for p in ssv.iterfind(".//ssv:Parameter", ns)}
    assert params["u_Int8"] == ("Integer", "-5") and params["u_UInt64"] == ("Integer", str(2**53 - 7))
    assert params["ub[2]"] == ("Integer", "123") and params["u_Float32"] == ("Real", "0.1")

    assert main(["run", str(toml), "--out", str(tmp_path / "a"), "-q"]) == 0
    assert main(["run", str(ssp), "--out", str(tmp_path / "b"), "-q"]) == 0
    a = read_timeseries(tmp_path / "a")
    b = read_timeseries(tmp_path / "b")
    assert list(a) == list(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    # the values made it through: constants, widened connection, array, terminateSimulation at 0.15
    assert a["time"][-1] == 0.15
    assert set(a["S.e_Binary"]) == {"c0ffee00"} and set(a["S.e_String"]) == {'a "quoted", text'}
    assert set(a["R.e_Int8"]) == {-5.0} and set(a["R.e_UInt64"]) == {float(2**53 - 7)}
    assert list(a["R.eb[2]"]) == [123.0] * 16 and set(a["R.e_Float32"]) == {float(np.float32(0.1))}
    assert list(a["R.e_Int32"]) == [65535.0 - k for k in range(16)]
    assert list(a["R.ea[2,3]"]) == [5.0 + 0.25 * k for k in range(16)]
