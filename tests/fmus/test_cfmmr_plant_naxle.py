"""The generated plant FMUs CfmmrPlant_<N>axles (fmus/models/cfmmr_plant plant_spec): a
subset of the conformance checks for N = 3 (validation, the variables, behaviour
equal to the core plant.CfmmrPlant(n_axles=N), determinism, independent instances,
state) and 10 s on every terrain without blowing up for N = 3 and 5; CfmmrPlant_2axles
equal to CfmmrPlant. The full suite runs on CfmmrPlant (test_cfmmr_plant.py)."""
from __future__ import annotations

import math

import pytest
from fmpy import extract
from fmpy.validation import validate_fmu

from cfmmr.components.parameters import DEFAULT, TERRAINS
from cfmmr.fmus.contract import is_generated, spec as contract_spec
from cfmmr.fmus.models.cfmmr_plant.description import SPEC, plant_fmu_name, plant_spec
from cfmmr.plant import CfmmrPlant
from fmu_harness import H, Instance, assert_rows_equal, run_core, run_fmu

N_ROWS = 40


def drive(n_axles: int):
    """Forward drive with a slow left-right difference on every axle (the chain bends)."""
    def inputs(k: int) -> dict[str, float]:
        d = 0.05 * math.sin(0.05 * k)
        return {f"axle{j}.tau_{s}": 0.2 + (d if s == "right" else -d) * (1.0 + 0.1 * j)
                for j in range(1, n_axles + 1) for s in ("left", "right")}
    return inputs


@pytest.fixture(scope="module")
def built(built_fmu):
    return lambda n: built_fmu(plant_fmu_name(n))


def test_the_family_is_named_per_axle_count_and_checked():
    assert [plant_fmu_name(n) for n in (2, 8)] == ["CfmmrPlant_2axles", "CfmmrPlant_8axles"]
    assert is_generated("CfmmrPlant_5axles") and not is_generated("CfmmrPlant_9axles")
    assert contract_spec("CfmmrPlant_4axles") == plant_spec(4)
    for bad in (1, 9, 2.0, True):
        with pytest.raises(ValueError, match="n_axles"):
            plant_spec(bad)


@pytest.mark.parametrize("n", [3, 5])
def test_variables_are_the_two_axle_parameters_and_per_axle_and_per_frame_signals(n):
    spec = plant_spec(n)
    names = [v.name for v in spec.variables]
    assert spec.by_causality("parameter") == SPEC.by_causality("parameter")
    assert [v.name for v in spec.by_causality("input")] == [
        f"axle{j}.tau_{s}" for j in range(1, n + 1) for s in ("left", "right")]
    for j in range(1, n + 1):
        for q in ("theta_left", "theta_right", "x", "y", "phi", "psi", "slip_left", "slip_right"):
            assert f"axle{j}.{q}" in names
    assert [x for x in names if ".strain" in x] == [f"seg{k}.strain{i}" for k in range(1, n)
                                                    for i in range(1, 6)]
    for x in ("x_R", "y_R", "phi_R", "off_tracking", "collision", "gamma", "frame_twist",
              "rock_contacts", "rock_strike_steps"):
        assert x in names
    assert len(names) == len(SPEC.by_causality("parameter")) + 2 * n + 8 * n + 5 * (n - 1) + 9


def test_validates_with_zero_problems(built):
    assert validate_fmu(str(built(3))) == []


def test_behaviour_equals_the_core_and_is_deterministic(built, tmp_path):
    fmu = built(3)
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "u"))
    params = {"seed": 4, "terrain": "sand"}
    reference = run_core(plant_spec(3), params, drive(3), N_ROWS)
    with CfmmrPlant(n_axles=3, seed=4, terrain="sand") as direct:
        first = direct.step(H, drive(3)(0))
    assert first["seg2.strain3"] == reference[1]["seg2.strain3"]
    for _ in range(2):      # the same rows twice: deterministic
        inst = Instance(fmu, unzip)
        inst.init(params)
        assert_rows_equal(run_fmu(inst, drive(3), N_ROWS), reference[1:], tol=0.0)
        inst.free()


def test_two_instances_are_independent_and_state_restores(built, tmp_path):
    fmu = built(3)
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "u"))
    pa, pb_ = {"seed": 1}, {"seed": 2, "terrain": "sand_rock"}
    ref_a = run_core(plant_spec(3), pa, drive(3), 20)
    ref_b = run_core(plant_spec(3), pb_, drive(3), 20)
    a, b = Instance(fmu, unzip, "a"), Instance(fmu, unzip, "b")
    a.init(pa)
    b.init(pb_)
    rows_a, rows_b = [], []
    for k in range(20):       # interleaved
        rows_a += run_fmu(a, drive(3), 1, k0=k, t0=k * H)
        rows_b += run_fmu(b, drive(3), 1, k0=k, t0=k * H)
        if k == 9:
            state = a.slave.getFMUstate()
    assert_rows_equal(rows_a, ref_a[1:], tol=0.0)
    assert_rows_equal(rows_b, ref_b[1:], tol=0.0)
    a.slave.setFMUstate(state)
    assert_rows_equal(run_fmu(a, drive(3), 10, k0=10, t0=10 * H), ref_a[11:], tol=0.0)
    a.free()
    b.free()


def test_two_axle_member_equals_cfmmr_plant(built, built_fmu, tmp_path):
    two = Instance(built(2), extract(str(built(2)), unzipdir=str(tmp_path / "a")))
    base = Instance(built_fmu("CfmmrPlant"), extract(str(built_fmu("CfmmrPlant")), unzipdir=str(tmp_path / "b")))
    for inst in (two, base):
        inst.init({"seed": 3})
    rows_two, rows_base = run_fmu(two, drive(2), 20), run_fmu(base, drive(2), 20)
    for r2, rb in zip(rows_two, rows_base):
        # the same values, bit for bit, under the family's names (seg1.strain<i>)
        renamed = {("seg1." + k if k.startswith("strain") else k): v for k, v in rb.items()}
        assert r2 == renamed
    two.free()
    base.free()


@pytest.mark.parametrize("n", [3, 5])
@pytest.mark.parametrize("terrain", TERRAINS)
def test_ten_seconds_on_every_terrain_stay_bounded(built, tmp_path, n, terrain):
    fmu = built(n)
    inst = Instance(fmu, extract(str(fmu), unzipdir=str(tmp_path / "u")))
    inst.init({"terrain": terrain, "seed": 7})
    k = 0
    for k in range(1000):
        inst.set(drive(n)(k))
        inst.slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    out = inst.get(inst.outputs)
    inst.free()
    assert not inst.errors()
    assert all(math.isfinite(v) for v in out.values() if not isinstance(v, bool))
    # Bounded: 10 s at <= 0.2 N.m per wheel move R by less than the gearmotor's
    # no-load speed allows (12.6 rad/s x r_w = 0.8 m/s, 8 m), every axle stays on the
    # ground near its spacing L along the chain (no module thrown away), no collision.
    assert math.hypot(out["x_R"] - DEFAULT.task.x0, out["y_R"] - DEFAULT.task.y0) < 8.0
    for j in range(1, n):
        gap = math.hypot(out[f"axle{j}.x"] - out[f"axle{j + 1}.x"], out[f"axle{j}.y"] - out[f"axle{j + 1}.y"])
        assert 0.35 < gap < 0.451, (j, gap)
    assert not out["collision"]
