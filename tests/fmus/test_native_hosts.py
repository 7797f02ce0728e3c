"""The native FMUs in hosts without Python (docs/using-fmus.md): a Linux C host,
the same host cross-compiled with mingw-w64 and run under wine on the win64
binary, a binary rebuilt from the FMU's own sources/ (linux64 binary removed
first), and FMPy's simulate_fmu in a fresh virtual environment that holds only
fmpy and what simulate_fmu imports (no cfmmr, scipy, filterpy, pybullet,
pythonfmu). libcosim and FMPy in this process are in fmu_harness.Conformance.

The C host (host_checks.c) runs one scripted session per FMU and reports the
status of each call under test with the messages logged for it; every check is
asserted here with its status and message. Reference numbers come from the
Python core driven directly (fmu_harness.run_core), an independent
implementation of the same equations.

mingw-w64, wine and cmake are external tools: outside CI a missing one skips
the test with the reason; under CI=true it is a failure (.ci/run installs them).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import venv
from pathlib import Path
from typing import Any

import pytest
from fmpy import extract, read_model_description

from cfmmr.fmus.contract import NATIVE_NAMES, NAXLE_NAMES, kinematic_name, spec as contract_spec
from cfmmr.fmus.native import fmi_headers
from external import IN_CI, missing, need
from fmu_harness import parse_host_outputs, run_c_host, run_core

HERE = Path(__file__).parent
H = 0.01
STEPS = 20


# Per FMU type: parameters, constant inputs, the input made NaN, a bad parameter.
CASES: dict[str, dict[str, Any]] = {
    "KinematicController": {"params": {"k1": 0.3, "x0": -1.0, "y0": -0.8},
                            "inputs": {"x_d": 0.2, "y_d": 0.1, "phi_d": 0.3, "v_d": 0.05, "kappa_d": 0.5},
                            "nan": "kappa_d", "bad": ("frame_length", -0.45)},
    "DynamicController": {"params": {"K1": 25.0}, "iparams": {"axle": 1},
                          "inputs": {"x_r": 0.05, "v_r": 0.2, "omega_r": 0.1, "x_s": 0.0, "x_n": -0.4499},
                          "nan": "v_s", "ibad": ("axle", 3)},
    "SensorFusion": {"params": {"x0": -1.1, "y0": -1.3}, "iparams": {"axle": 1},
                     "inputs": {"theta_left": 0.3, "theta_right": 0.31, "strain3": 2e-4, "n_x": -1.55,
                                "n_y": -1.3, "n_P11": 1e-4, "n_P22": 1e-4, "n_P33": 1e-3},
                     "nan": "n_phi", "bad": ("frame_thickness", -1.0)},
}
# The N-axle FMUs at their start values (role front: the rear neighbour is read).
CASES.update({
    "DynamicController_Naxle": {"params": {"K1": 25.0},
                                "inputs": {"x_r": 0.05, "v_r": 0.2, "omega_r": 0.1, "x_s": 0.0, "rear_x": -0.4499},
                                "nan": "v_s", "bad": ("tau_max", -1.0)},
    "SensorFusion_Naxle": {"params": {"x0": -1.1, "y0": -1.3},
                           "inputs": {"theta_left": 0.3, "theta_right": 0.31, "rear_strain3": 2e-4, "rear_x": -1.55,
                                      "rear_y": -1.3, "rear_P11": 1e-4, "rear_P22": 1e-4, "rear_P33": 1e-3},
                           "nan": "rear_phi", "bad": ("frame_thickness", -1.0)},
    kinematic_name(3): {**CASES["KinematicController"],
                        "inputs": {**CASES["KinematicController"]["inputs"], "axle3.v_s": 0.1}},
})
#: the two-axle FMUs and the N-axle ones (K for three axles stands for every N)
HOSTED = NATIVE_NAMES + NAXLE_NAMES + (kinematic_name(3),)

# check label -> (expected status, text the messages of that check must contain)
EXPECTED = {
    "wrong_guid": (3, "does not match"),
    "step_before_init": (3, "fmi2DoStep called in the instantiated phase"),
    "output_before_init": (3, "outputs can be read from fmi2EnterInitializationMode on"),
    "bad_parameter": (3, "parameter {bad}"),
    "output_is_not_settable": (3, "is an output and cannot be set"),
    "fixed_parameter_after_init": (3, "is fixed"),
    "zero_step": (3, "communication step size must be finite and > 0"),
    "negative_step": (3, "communication step size must be finite and > 0"),
    "wrong_time": (3, "steps must be contiguous"),
    "nan_input": (3, "input {nan} is nan"),
    "nan_step_not_taken": (0, ""),
    "state_bit_identical": (0, ""),
    "serialized_state_restores": (0, ""),
    "blob_bad_magic": (3, "not a native cfmmr FMU state"),
    "blob_truncated": (3, "bytes"),
    "blob_corrupt": (3, "checksum mismatch"),
    "blob_intact": (0, ""),
}


def host_args(name: str) -> tuple[list[str], list[str]]:
    spec, case = contract_spec(name), CASES[name]
    vr = spec.value_reference
    outputs = [v.name for v in spec.by_causality("output") if v.type == "Real"][:8]
    args = [f"in{vr(n)}={x!r}" for n, x in case["inputs"].items()]
    args += [f"par{vr(n)}={x!r}" for n, x in case["params"].items()]
    args += [f"ipar{vr(n)}={x}" for n, x in case.get("iparams", {}).items()]
    args += [f"out{vr(n)}" for n in outputs] + [f"nan{vr(case['nan'])}"]
    if "bad" in case:
        args.append(f"bad{vr(case['bad'][0])}={case['bad'][1]!r}")
    if "ibad" in case:
        args.append(f"ibad{vr(case['ibad'][0])}={case['ibad'][1]}")
    return args, outputs


def parse_checks(stdout: str) -> dict[str, tuple[int, list[str]]]:
    """{label: (status, messages logged since the previous check)}."""
    checks, pending = {}, []
    for line in stdout.splitlines():
        if line.startswith("msg "):
            pending.append(line[6:])
        elif line.startswith("check "):
            _, label, status = line.split()
            checks[label] = (int(status), pending)
            pending = []
    return checks


def assert_session(name: str, stdout: str, returncode: int, tol: float) -> None:
    assert returncode == 0 and "done" in stdout, stdout
    case = CASES[name]
    bad = (case.get("bad") or case["ibad"])[0]
    checks = parse_checks(stdout)
    assert set(checks) == set(EXPECTED), stdout
    for label, (status, text) in EXPECTED.items():
        got, messages = checks[label]
        assert got == status, (label, got, messages)
        if text:
            text = text.format(bad=bad, nan=case["nan"])
            assert any(text in m for m in messages), (label, text, messages)
    # the outputs after the scripted run equal the Python core on the same sequence:
    # STEPS steps, then 5 more after the state round trip (the failed calls took none)
    spec = contract_spec(name)
    _, outputs = host_args(name)
    params = {**case["params"], **case.get("iparams", {})}
    ref = run_core(spec, params, lambda k: case["inputs"], STEPS + 5)[-1]
    got = parse_host_outputs(stdout)
    for n in outputs:
        want = ref[n]
        assert abs(got[spec.value_reference(n)] - want) <= tol * max(1.0, abs(want)), (n, got, want)


@pytest.fixture(scope="module")
def linux_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    exe = tmp_path_factory.mktemp("host_checks") / "host_checks"
    subprocess.run(["cc", "-std=c99", "-O1", "-Wall", "-Werror", f"-I{fmi_headers()}", "-o", str(exe),
                    str(HERE / "host_checks.c"), "-ldl"], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def win64_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cc = need("x86_64-w64-mingw32-gcc", "cross-compiles the win64 host")
    exe = tmp_path_factory.mktemp("host_checks_win64") / "host_checks.exe"
    subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", f"-I{fmi_headers()}", "-o", str(exe),
                    str(HERE / "host_checks.c"), "-static"], check=True, capture_output=True, text=True)
    return exe


@pytest.mark.parametrize("name", HOSTED)
def test_linux_c_host_session(name: str, built_fmu, linux_host: Path, tmp_path: Path) -> None:
    fmu = built_fmu(name)
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    args, _ = host_args(name)
    res = subprocess.run([str(linux_host), unzip, name, read_model_description(str(fmu)).guid, str(STEPS),
                          *args], capture_output=True, text=True, timeout=60, env={"PATH": "/usr/bin:/bin"})
    assert_session(name, res.stdout, res.returncode, 1e-12)


@pytest.mark.parametrize("name", HOSTED)
def test_win64_c_host_under_wine(name: str, built_fmu, win64_host: Path, wine, tmp_path: Path) -> None:
    """The win64 DLL through a win64 host: the same script and checks. The DLL's
    math library (msvcrt/mingw-w64) is not glibc's, so the numbers are compared to
    the Python core to 1e-9, not bit for bit."""
    wine_path, env = wine
    fmu = built_fmu(name)
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    assert (Path(unzip) / "binaries" / "win64" / f"{name}.dll").is_file()
    args, _ = host_args(name)
    log = tmp_path / "stdout.txt"
    with open(log, "wb") as out:
        res = subprocess.run([wine_path, str(win64_host), unzip, name, read_model_description(str(fmu)).guid,
                              str(STEPS), *args], stdin=subprocess.DEVNULL, stdout=out,
                             stderr=subprocess.DEVNULL, timeout=300, env=env)
    assert_session(name, log.read_text().replace("\r\n", "\n"), res.returncode, 1e-9)


# SensorFusion through fmpy's cmake path (what a user of FMPy runs); K and D with
# the plain compiler command docs/using-fmus.md gives (cmake costs ~15 s a build).
@pytest.mark.parametrize("name,tool", [("SensorFusion", "fmpy"), ("KinematicController", "cc"),
                                       ("DynamicController", "cc")])
def test_binary_built_from_the_fmus_own_sources(name: str, tool: str, built_fmu, c_host: Path,
                                               tmp_path: Path) -> None:
    """A binary built from sources/ alone (the files <SourceFiles> declares), after
    removing the shipped linux64 binary, gives the shipped one's numbers in the C
    host of tests/fmus (host.c)."""
    fmu = built_fmu(name)
    spec = contract_spec(name)
    md = read_model_description(str(fmu))
    outputs = [v.name for v in spec.by_causality("output") if v.type == "Real"][:6]
    shipped = extract(str(fmu), unzipdir=str(tmp_path / "shipped"))
    rebuilt = extract(str(fmu), unzipdir=str(tmp_path / "rebuilt"))
    binary = Path(rebuilt) / "binaries" / "linux64" / f"{name}.so"
    binary.unlink()
    declared = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    if tool == "fmpy":
        need("cmake", "fmpy.build.build_platform_binary runs it")
        from fmpy.build import build_platform_binary

        # the cores' math needs libm on Linux; fmpy's CMakeLists does not link it, so
        # the host adds it at the end of the link line (docs/using-fmus.md says so)
        (tmp_path / "cmake").mkdir()
        build_platform_binary(rebuilt, build_dir=tmp_path / "cmake",
                              cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
    else:
        src = Path(rebuilt) / "sources"
        subprocess.run(["cc", "-shared", "-fPIC", "-O2", f"-I{fmi_headers()}", f"-I{src}",
                        *[str(src / f) for f in declared], "-o", str(binary), "-lm"], check=True)
    assert binary.is_file()
    runs = [run_c_host(c_host, d, spec, md.guid, 50, H, outputs) for d in (shipped, rebuilt)]
    for res in runs:
        assert res.returncode == 0, res.stdout + res.stderr
    a, b = (parse_host_outputs(r.stdout) for r in runs)
    assert a == b and len(a) == len(outputs)


@pytest.fixture(scope="session")
def fmpy_only_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with fmpy and only what simulate_fmu imports (attrs, lxml,
    numpy), installed with --no-deps from pip's cache or PyPI. The venv has no
    pip of its own (ensurepip costs ~20 s): this environment's pip installs into
    it (pip --python), without compiling .pyc files."""
    root = tmp_path_factory.mktemp("fmpy_only") / "venv"
    venv.EnvBuilder(with_pip=False, clear=True).create(root)
    py = root / "bin" / "python"
    res = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-compile",
                          "--no-deps", "--disable-pip-version-check", "fmpy", "attrs", "lxml", "numpy"],
                         capture_output=True, text=True, timeout=600)
    if res.returncode != 0:
        missing(f"cannot install fmpy into a fresh venv (no PyPI or pip cache?): {res.stderr[-500:]}")
    return py


SIMULATE = r'''
import importlib.util, json, sys
from fmpy import simulate_fmu
absent = [m for m in ("cfmmr", "scipy", "filterpy", "pybullet", "pythonfmu") if importlib.util.find_spec(m)]
assert not absent, absent
result = {}
for fmu, names in json.loads(sys.argv[1]).items():
    res = simulate_fmu(fmu, stop_time=0.3, step_size=0.01, output=names)
    result[fmu] = {n: float(res[n][-1]) for n in names}
result["python modules"] = sorted(m for m in sys.modules if m.split(".")[0] in ("cfmmr", "pythonfmu"))
print(json.dumps(result))
'''


def test_simulate_fmu_in_a_venv_with_only_fmpy(built_fmu, fmpy_only_venv: Path, tmp_path: Path) -> None:
    """All three native FMUs in one interpreter of that venv (one start-up); each
    run's last outputs equal the Python core's after 30 steps from the start values."""
    import json

    wanted = {}
    for name in NATIVE_NAMES:
        fmu = tmp_path / f"{name}.fmu"
        shutil.copy(built_fmu(name), fmu)
        spec = contract_spec(name)
        wanted[str(fmu)] = [v.name for v in spec.by_causality("output") if v.type == "Real"][:5]
    res = subprocess.run([str(fmpy_only_venv), "-c", SIMULATE, json.dumps(wanted)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path,
                         env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert res.returncode == 0, res.stdout + res.stderr
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert got.pop("python modules") == []
    for name in NATIVE_NAMES:
        spec = contract_spec(name)
        ref = run_core(spec, {}, lambda k: {}, 30)[-1]   # simulate_fmu: start values, 30 steps
        for n, value in got[str(tmp_path / f"{name}.fmu")].items():
            assert abs(value - ref[n]) <= 1e-12 * max(1.0, abs(ref[n])), (name, n, value, ref[n])
