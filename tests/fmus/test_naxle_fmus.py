"""Conformance of the N-axle FMUs (docs/fmus.md): DynamicController_Naxle,
SensorFusion_Naxle and KinematicController_<N>axles, with fmu_harness.Conformance
(every check of the two-axle FMUs: fmpy validate, the contract, behaviour equal to
the Python core, states, bad calls, simulate_fmu, libcosim, a C host) and
NativeChecks; then differential runs of the FMUs through FMPy against the Python
cores driven directly: K_N against KinematicController(n_axles=N) for N = 2 .. 8,
D and S in every role of a chain of N = 2 .. 8 against NaxleDynamicController and
NaxleSensorFusion, on seeded random sequences. D is bit for bit (its C twin is,
docs/naxle.md 8); S and K to the C twins' bar, 1e-9 relative / 1e-12 absolute.
A side without a neighbour is not read by the FMU (its inputs here are garbage
on purpose) and its outputs stay 0."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from fmpy import extract

from cfmmr.components.dynamic_naxle import NaxleDynamicController
from cfmmr.components.fusion.naxle import NaxleSensorFusion
from cfmmr.components.fusion.sensor_fusion import _default_axle_pose
from cfmmr.components.kinematic import KinematicController
from cfmmr.components.parameters import DEFAULT
from cfmmr.components.roles import role_of_axle
from cfmmr.fmus.contract import kinematic_name, spec as contract_spec
from fmu_harness import H, Conformance, Instance, NativeChecks

_C1 = _default_axle_pose(DEFAULT, 1)
L = DEFAULT.geometry.frame_length


# ------------------------------------------------------------------ conformance


def _d_inputs(k: int, lead: float) -> dict[str, float]:
    """An inner axle lagging its reference, its neighbours about a segment ahead
    and behind, nearly in line (as tests/fmus/test_dynamic_controller.py's axle)."""
    t = 0.01 * k
    x_s = 0.19 * t + lead
    return {"x_r": 0.2 * t + 0.03 + lead, "y_r": 0.02, "phi_r": 0.05 + 0.1 * t, "v_r": 0.2, "omega_r": 0.1,
            "v_r_dot": 0.01 * math.cos(t), "omega_r_dot": 0.0,
            "x_s": x_s, "y_s": 0.0002 * k, "phi_s": 0.01 * math.sin(3 * t), "v_s": 0.18, "omega_s": 0.05,
            "front_x": x_s + 0.4499, "front_y": 0.0003 * k, "front_phi": 0.005,
            "rear_x": x_s - 0.4498, "rear_y": -0.0001 * k, "rear_phi": -0.004}


class DynamicControllerNaxleCase(Conformance):
    NAME = "DynamicController_Naxle"
    PARAMS = {"role": "inner", "K1": 25.0}
    OTHER_PARAMS = {"role": "inner", "robust": False}
    BAD_PARAMS = [("role", "middle", "role"), ("frame_model", "spline", "frame_model"),
                  ("tau_max", -1.0, "tau_max")]

    @staticmethod
    def inputs(k: int) -> dict[str, float]:
        return _d_inputs(k, 0.0)

    def inputs_other(self, k: int) -> dict[str, float]:
        return _d_inputs(k + 5, 0.45)


def _s_inputs(k: int, shift: float) -> dict[str, float]:
    """Wheels turning (a gentle left turn), both segments bent into smooth arcs,
    both neighbours' estimates with positive definite covariances."""
    t = 0.01 * k
    bend = 3e-4 * math.sin(0.5 * t)
    row = {"theta_left": 3.0 * t, "theta_right": 3.1 * t}
    for side, sign in (("front", 1.0), ("rear", -1.0)):
        row.update({f"{side}_strain{j}": bend * (1.0 + 0.1 * sign * (j - 3)) for j in range(1, 6)})
        row.update({f"{side}_x": _C1[0] + sign * L + shift + 0.19 * t, f"{side}_y": _C1[1] + 0.001 * k,
                    f"{side}_phi": _C1[2] + 0.02 * t, f"{side}_P11": 1e-4 + 1e-6 * k, f"{side}_P12": 1e-6,
                    f"{side}_P13": 0.0, f"{side}_P22": 2e-4, f"{side}_P23": 1e-6, f"{side}_P33": 1e-3})
    return row


class SensorFusionNaxleCase(Conformance):
    NAME = "SensorFusion_Naxle"
    PARAMS = {"role": "inner", "x0": _C1[0], "y0": _C1[1], "phi0": _C1[2]}
    OTHER_PARAMS = {"role": "inner", "x0": _C1[0] - L, "y0": _C1[1], "phi0": _C1[2], "bias_seed": 7}
    BAD_PARAMS = [("role", "lone", "role"), ("encoder_cpr", 0, "encoder_cpr"),
                  ("gauge_positions", "0,0.5,1", "one station per strain input"),
                  ("ci_form", "joint", "ci_form")]

    @staticmethod
    def inputs(k: int) -> dict[str, float]:
        return _s_inputs(k, 0.0)


    def inputs_other(self, k: int) -> dict[str, float]:
        return _s_inputs(k, -L)


def _k_inputs(k: int) -> dict[str, float]:
    """A desired frame on a circle and sensed velocities of three axles (read by FB)."""
    t = 0.01 * k
    row = {"x_d": 0.4 * math.cos(0.5 * t), "y_d": 0.4 * math.sin(0.5 * t),
           "phi_d": 0.5 * t + 0.5 * math.pi, "v_d": 0.2, "kappa_d": 2.5}
    for j in (1, 2, 3):
        row.update({f"axle{j}.v_s": 0.15 + 0.01 * j * math.sin(t), f"axle{j}.omega_s": 0.1 + 0.01 * j,
                    f"axle{j}.phi_s": 0.3 - 0.05 * j + 0.1 * t})
    return row


class KinematicController3AxlesCase(Conformance):
    NAME = kinematic_name(3)
    PARAMS = {"k1": 0.25, "x0": -1.0, "y0": -0.8, "phi0": 0.3}
    OTHER_PARAMS = {"velocity_feedback": True, "x0": 0.5}
    BAD_PARAMS = [("frame_length", -0.45, "frame_length"), ("psi_max", 2.0, "psi_max"),
                  ("k2", math.nan, "k2")]
    inputs = staticmethod(_k_inputs)


class TestDynamicControllerNaxle(NativeChecks, DynamicControllerNaxleCase):
    """The native FMU (the only build of the N-axle types)."""


class TestSensorFusionNaxle(NativeChecks, SensorFusionNaxleCase):
    """The native FMU (the only build of the N-axle types); at most 100 KB as the
    others (NativeChecks), with the two-axle S core and the N-axle one."""


class TestKinematicController3Axles(NativeChecks, KinematicController3AxlesCase):
    """The native FMU for three axles (the differential runs below cover N = 2 .. 8)."""


# ------------------------------------------------------------------ differential

N_SEQUENCES = 3
N_STEPS = 80


def _close(got: float, want: float) -> bool:
    return abs(got - want) <= max(1e-9 * abs(want), 1e-12)


def _compare(name: str, params: dict[str, Any], core: Any, inputs: list[dict[str, float]], fmu, unzip: str,
             exact: bool, label: str) -> int:
    """Run the FMU and the core on the same inputs; every output equal (bit for bit
    with exact), the FMU's outputs the core does not have (a side without a
    neighbour) 0. Returns the number of values compared."""
    inst = Instance(fmu, unzip, label)
    inst.init(params)
    read = set(core.input_names)
    compared = 0
    for k in range(-1, len(inputs)):
        if k >= 0:
            inst.set(inputs[k])
            inst.slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            want = core.step(H, {n: x for n, x in inputs[k].items() if n in read})
        else:
            want = core.outputs()
        got = inst.get(inst.outputs)
        for out, g in got.items():
            w = want.get(out, 0.0)
            assert (g == w) if exact else _close(g, w), (label, k, out, g, w)
            compared += 1
    assert inst.errors() == [], inst.errors()
    inst.free()
    return compared


def _walk(names: list[str], rng: np.random.Generator, n: int, scale: float = 0.01) -> list[dict[str, float]]:
    walk = np.cumsum(rng.normal(0.0, scale, (n, len(names))), axis=0) + rng.normal(0.0, 0.3, len(names))
    return [dict(zip(names, map(float, row))) for row in walk]


@pytest.fixture(scope="module")
def unzipped(built_fmu, tmp_path_factory):
    cache: dict[str, tuple[Any, str]] = {}

    def get(name: str):
        if name not in cache:
            fmu = built_fmu(name)
            cache[name] = fmu, extract(str(fmu), unzipdir=str(tmp_path_factory.mktemp(name)))
        return cache[name]

    return get


@pytest.mark.parametrize("n", range(2, 9))
def test_k_fmu_for_n_axles_equals_the_python_core(n: int, unzipped) -> None:
    name = kinematic_name(n)
    fmu, unzip = unzipped(name)
    names = [v.name for v in contract_spec(name).by_causality("input")]
    rng = np.random.default_rng([2026, 22, n])
    compared = 0
    for seq in range(N_SEQUENCES):
        params = {"k1": float(rng.uniform(0.1, 0.4)), "x0": float(rng.uniform(-1.5, 1.5)),
                  "y0": float(rng.uniform(-1.5, 1.5)), "phi0": float(rng.uniform(-3, 3)),
                  "velocity_feedback": seq % 2 == 1, "exact_eq12": seq == 2}
        inputs = _walk(names, rng, N_STEPS)
        for row in inputs:
            row["kappa_d"] *= 3.0      # bends up to the clip of Psi
        core = KinematicController(n_axles=n, **params)
        compared += _compare(name, params, core, inputs, fmu, unzip, False, f"N={n} seq {seq}")
    assert compared == N_SEQUENCES * (N_STEPS + 1) * (9 + 7 * n)


@pytest.mark.parametrize("n", range(2, 9))
def test_d_fmu_in_every_role_of_an_n_axle_chain_is_the_python_core_bit_for_bit(n: int, unzipped) -> None:
    fmu, unzip = unzipped("DynamicController_Naxle")
    names = [v.name for v in contract_spec("DynamicController_Naxle").by_causality("input")]
    rng = np.random.default_rng([2026, 23, n])
    for j in sorted({1, 2, n}):   # the front, an inner (where N > 2) and the rear axle
        role = role_of_axle(j, n)
        params = {"role": role, "robust": bool(rng.integers(2)), "xi_clip": bool(rng.integers(2)),
                  "tau_max": float(rng.uniform(0.2, 1.0))}
        inputs = _walk(names, rng, N_STEPS)
        for row in inputs:       # the neighbours about one segment ahead and behind
            for side, sign in (("front", 1.0), ("rear", -1.0)):
                row[f"{side}_x"] = row["x_s"] + sign * (L - 1e-4) * math.cos(row[f"{side}_phi"])
                row[f"{side}_y"] = row["y_s"] + sign * (L - 1e-4) * math.sin(row[f"{side}_phi"])
        core = NaxleDynamicController(**params)
        _compare("DynamicController_Naxle", params, core, inputs, fmu, unzip, True, f"N={n} axle {j} {role}")


@pytest.mark.parametrize("n", range(2, 9))
def test_s_fmu_in_every_role_of_an_n_axle_chain_equals_the_python_core(n: int, unzipped) -> None:
    fmu, unzip = unzipped("SensorFusion_Naxle")
    names = [v.name for v in contract_spec("SensorFusion_Naxle").by_causality("input")]
    rng = np.random.default_rng([2026, 24, n])
    for j in sorted({1, 2, n}):
        role = role_of_axle(j, n)
        x0 = (_C1[0] - (j - 1) * L, _C1[1], _C1[2])          # axle j of a straight chain
        params = {"role": role, "x0": x0[0], "y0": x0[1], "phi0": x0[2],
                  "cooperative": bool(rng.integers(2)) or j == 2,
                  "ci_form": str(rng.choice(["relative", "absolute"])), "bias_seed": int(rng.integers(0, 3))}
        inputs = _walk(names, rng, N_STEPS)
        for k, row in enumerate(inputs):   # encoders advance, microstrain, PD covariances
            row["theta_left"], row["theta_right"] = 3.0 * k * H + row["theta_left"], 3.1 * k * H
            for side, sign in (("front", 1.0), ("rear", -1.0)):
                for g in range(1, 6):
                    row[f"{side}_strain{g}"] *= 1e-3
                row[f"{side}_x"] = x0[0] + sign * L + 0.01 * row[f"{side}_x"]
                row[f"{side}_y"] = x0[1] + 0.01 * row[f"{side}_y"]
                row[f"{side}_phi"] = x0[2] + 0.01 * row[f"{side}_phi"]
                for c in ("P11", "P22", "P33"):
                    row[f"{side}_{c}"] = 1e-4 + abs(row[f"{side}_{c}"]) * 1e-3
                for c in ("P12", "P13", "P23"):
                    row[f"{side}_{c}"] *= 1e-6
        core = NaxleSensorFusion(**params)
        _compare("SensorFusion_Naxle", params, core, inputs, fmu, unzip, False, f"N={n} axle {j} {role}")


# ------------------------------------------------------------------ build


def test_cli_build_axles_builds_the_family_and_refuses_a_count_outside_2_to_8(fmu_out, tmp_path) -> None:
    """`cfmmr build --axles N`: K for N axles, D and S with a role (the plant where the
    installation has it, else a line saying so); N = 1 or 9 is invalid input (exit 2)
    naming the range; the FMUs of two N sit side by side in one folder (the build
    folder and each FMU's fingerprint key on N: K_3 stays up to date when K_4 is built)."""
    import subprocess
    import sys
    from pathlib import Path

    from fmpy import read_model_description

    from cfmmr.fmus.contract import has_naxle_plant, plant_name

    cfmmr = str(Path(sys.executable).parent / "cfmmr")
    for bad in ("1", "9"):
        res = subprocess.run([cfmmr, "build", "--axles", bad, "--out", str(tmp_path)], capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 2 and f"--axles must be from 2 to 8, got {bad}" in res.stderr, res.stderr
    assert not list(tmp_path.iterdir())
    stamps = {}
    for n in (3, 4, 3):
        res = subprocess.run([cfmmr, "build", "--axles", str(n), "--out", str(fmu_out)], capture_output=True,
                             text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        built = dict(line.split(": ", 1) for line in res.stdout.splitlines())
        assert {kinematic_name(n), "DynamicController_Naxle", "SensorFusion_Naxle"} <= set(built)
        assert (plant_name(n) in built) == has_naxle_plant()
        if not has_naxle_plant():
            assert f"{plant_name(n)} not built" in res.stderr
        k = Path(built[kinematic_name(n)])
        assert k.name == f"{kinematic_name(n)}.fmu"
        md = read_model_description(str(k))
        assert [v.name for v in md.modelVariables if v.name.endswith(".x_r")] == \
            [f"axle{j}.x_r" for j in range(1, n + 1)]
        stamps.setdefault(n, []).append((k.stat().st_mtime_ns, md.guid))
    assert stamps[3][0] == stamps[3][1]              # not rebuilt
    assert stamps[3][0][1] != stamps[4][0][1]        # another FMU, another GUID


def test_the_n_axle_types_are_project_references_native_only() -> None:
    """What a scenario may name (fmus.cmd_build.is_project_ref) and what it may not."""
    from cfmmr.fmus.cmd_build import is_project_ref, parse_ref

    for ref in ("KinematicController_2axles", "KinematicController_8axles.fmi3", "DynamicController_Naxle",
                "SensorFusion_Naxle.fmi3", "CfmmrPlant_3axles", "KinematicController", "CfmmrPlant"):
        assert is_project_ref(ref), ref
    for ref in ("KinematicController_1axles", "KinematicController_9axles", "DynamicController_Naxle.python",
                "SensorFusion_3axles", "KinematicController_axles"):
        assert not is_project_ref(ref), ref
    with pytest.raises(ValueError, match="native FMUs only"):
        parse_ref("SensorFusion_Naxle.python")
    assert parse_ref("DynamicController_Naxle", backend="python")[1].name == "native"
    with pytest.raises(ValueError, match="N = 2 .. 8"):
        contract_spec("KinematicController_9axles")
