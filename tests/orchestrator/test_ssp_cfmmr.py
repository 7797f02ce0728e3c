"""Test 1 of the paper (builtin:default, first 8 s) through SSP on both engines.

Our master in Jacobi mode and libcosim must agree bit for bit (same algorithm,
same communication points and step sizes, see test_ssp.py). Our Gauss-Seidel
differs from them by the coupling delay (one step of loop delay against three),
which on this closed loop is not a small perturbation, so no band is claimed for
the closed-loop signals: the test checks what must be identical whatever the
coupling (K's open-loop reference, the initial state, the first torques) and
that the coupling does change the trajectory (x_R differs by more than 1 mm
within the 8 s). The GS-vs-Jacobi band is checked on the small FMUs in
test_ssp.py, where it has a closed form.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cfmmr.orchestrator.recorder import read_timeseries


def assert_libcosim_series_equal(ours: dict, lc: dict) -> None:
    """Every recorded signal of a libcosim run equals ours bit for bit; the one exception
    is the Boolean plant.collision at t0, which libcosim cannot observe (nan there)."""
    for name in ours:
        if name == "plant.collision":
            np.testing.assert_array_equal(ours[name][1:], lc[name][1:])
            assert math.isnan(lc[name][0])
            continue
        np.testing.assert_array_equal(ours[name], lc[name], err_msg=name)


@pytest.fixture(scope="module")
def test1_ssp(tmp_path_factory):
    from cfmmr.orchestrator.scenario import load_scenario
    from cfmmr.orchestrator.ssp import export_ssp

    sc = load_scenario("builtin:default", stop_time=8.0, build=True)
    return sc, export_ssp(sc, tmp_path_factory.mktemp("ssp") / "test1.ssp")


def test_test1_ours_jacobi_equals_libcosim_bit_for_bit(test1_ssp, tmp_path):
    from cfmmr.orchestrator.runner import run
    from cfmmr.orchestrator.ssp import read_ssp

    sc, ssp = test1_ssp
    back = read_ssp(ssp)
    assert back.connections == sc.connections and list(back.instances) == list(sc.instances)
    ours = run(back, out_dir=tmp_path / "ours", quiet=True, algorithm="jacobi")
    lc = run(back, out_dir=tmp_path / "lc", quiet=True, engine="libcosim")
    assert ours.status == lc.status == "ok"
    a, b = read_timeseries(ours.out_dir), read_timeseries(lc.out_dir)
    assert list(a) == list(b) and len(a["time"]) == 801
    assert_libcosim_series_equal(a, b)
    # the unobservable t0 collision flag is unknown, not a collision: one verdict on both engines
    assert ours.summary["collision"] is False and lc.summary["collision"] is False
    assert lc.summary == ours.summary


def test_test1_gauss_seidel_against_libcosim(test1_ssp, tmp_path):
    """K has no connected inputs in test 1 (ideal variant): its reference trajectory
    is open loop, so it cannot depend on the coupling and must be identical on
    both engines and both algorithms. The closed-loop signals do depend on it:
    Gauss-Seidel applies D's torques over the step they were computed for and
    feeds S the sensors at t_k+1 (1 step of loop delay), Jacobi/libcosim delays
    the plant and S by one more step each (3 steps); they start equal and separate."""
    from cfmmr.orchestrator.runner import run

    sc, ssp = test1_ssp
    gs = read_timeseries(run(sc, out_dir=tmp_path / "gs", quiet=True).out_dir)
    lc = read_timeseries(run(sc, out_dir=tmp_path / "lc", quiet=True, engine="libcosim").out_dir)
    k_cols = [c for c in gs if c.startswith("K.")]
    assert len(k_cols) >= 7
    for name in k_cols:
        np.testing.assert_array_equal(gs[name], lc[name], err_msg=name)
    for name in ("plant.x_R", "plant.y_R", "plant.phi_R"):
        assert gs[name][0] == lc[name][0]  # same initial state
    # the torques of the first step are computed from the same initial estimates
    for name in ("D1.tau_left", "D1.tau_right", "D2.tau_left", "D2.tau_right"):
        assert gs[name][1] == lc[name][1], name
    assert np.abs(gs["plant.x_R"] - lc["plant.x_R"]).max() > 1e-3  # and the coupling does matter
