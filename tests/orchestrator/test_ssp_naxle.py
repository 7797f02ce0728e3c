"""The N-axle scenario through SSP: builtin:naxle/posture with axles = 3 (and on libcosim).

The generated scenario ([[for]] blocks: D1..D3, S1..S3, the segments' gauges,
the one-step-old EKF exchange) is exported as an SSP package, read back and run
with our master; the run must equal the TOML run bit for bit (every recorded
signal and the Table I summary, E included), since both give the master the
same instances, parameters, connections and delays. The package's size is
checked against the closed form of docs/naxle.md section 9: 2 N + 2 components
(K, plant, D1..DN, S1..SN) and 16 N + 34 (N - 1) connections.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
import pytest

from cfmmr.orchestrator.recorder import read_timeseries
from test_ssp_cfmmr import assert_libcosim_series_equal

N = 3
STOP = 1.0  # s: 100 control steps, long enough for the frame wrench and the EKF exchange to act


@pytest.fixture(scope="module")
def posture3(tmp_path_factory):
    from cfmmr.orchestrator.scenario import load_scenario
    from cfmmr.orchestrator.ssp import export_ssp

    sc = load_scenario("builtin:naxle/posture", overrides=[f"axles={N}"], stop_time=STOP, build=True)
    return sc, export_ssp(sc, tmp_path_factory.mktemp("ssp") / "posture3.ssp")


def test_package_holds_the_generated_instances_and_connections(posture3):
    sc, ssp = posture3
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        names = set(z.namelist())
    assert ssd.count("<ssd:Component ") == 2 * N + 2
    assert ssd.count("<ssd:Connection ") == 16 * N + 34 * (N - 1)
    assert {f"resources/{f}.fmu" for f in (f"CfmmrPlant_{N}axles", f"KinematicController_{N}axles",
                                           "DynamicController_Naxle", "SensorFusion_Naxle")} <= names


def test_ssp_run_equals_the_toml_run_bit_for_bit(posture3, tmp_path):
    from cfmmr.orchestrator.runner import run
    from cfmmr.orchestrator.ssp import read_ssp

    sc, ssp = posture3
    back = read_ssp(ssp)
    assert back.connections == sc.connections and list(back.instances) == list(sc.instances)
    assert sum(c.delay for c in back.connections) == 2 * 9 * (N - 1)
    direct = run(sc, out_dir=tmp_path / "toml", quiet=True)
    via = run(back, out_dir=tmp_path / "ssp", quiet=True)
    assert direct.status == via.status == "ok"
    a, b = read_timeseries(direct.out_dir), read_timeseries(via.out_dir)
    assert list(a) == list(b) and len(a["time"]) == round(STOP * 100) + 1
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert via.summary["E"] == direct.summary["E"] and np.isfinite(via.summary["E"])
    assert via.summary == direct.summary


def test_cli_export_then_run(posture3, tmp_path):
    """The commands of docs/naxle.md: export-ssp --set axles=3, then run the .ssp."""
    _, direct_ssp = posture3
    ssp = tmp_path / "x.ssp"
    cli = [sys.executable, "-m", "cfmmr"]
    subprocess.run(cli + ["export-ssp", "builtin:naxle/posture", "--set", f"axles={N}", "-o", str(ssp)],
                   check=True, capture_output=True, text=True, timeout=600)
    done = subprocess.run(cli + ["run", str(ssp), "--stop-time", "0.2", "--out", str(tmp_path / "run"), "-q"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    ts = read_timeseries(tmp_path / "run")
    assert len(ts["time"]) == 21 and f"plant.axle{N}.x" in ts


def test_libcosim_runs_the_package_as_our_jacobi_bit_for_bit(posture3, tmp_path):
    """libcosim's fixed-step algorithm is Jacobi (tests/orchestrator/test_ssp.py): the
    generated N-axle package on libcosim equals our master in Jacobi mode."""
    from cfmmr.orchestrator.runner import run
    from cfmmr.orchestrator.ssp import read_ssp

    _, ssp = posture3
    back = read_ssp(ssp, stop_time=0.5)
    ours = run(back, out_dir=tmp_path / "ours", quiet=True, algorithm="jacobi")
    lc = run(back, out_dir=tmp_path / "lc", quiet=True, engine="libcosim")
    assert ours.status == lc.status == "ok"
    a, b = read_timeseries(ours.out_dir), read_timeseries(lc.out_dir)
    assert list(a) == list(b) and len(a["time"]) == 51
    assert_libcosim_series_equal(a, b)
    assert lc.summary == ours.summary
