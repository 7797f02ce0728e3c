"""The builder and the native shim, on a tiny model of this test's own and on the
real FMUs: idempotent and reproducible builds, rebuild on a source change, the CLI,
the shim's binary interface, and how a non-Python host finds (or fails to find)
Python."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest
import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cfmmr.fmus.cmd_build import build_fmu, ensure_built
from cfmmr.fmus.python_fmu import recorded_fingerprint
from cfmmr.fmus.runtime.spec import ModelSpec, Variable
from fmu_harness import parse_host_outputs, run_c_host
from external import missing, need

TINY_CORE = '''
class Accumulator:
    """y(t + dt) = y(t) + gain * u(t) * dt, y(0) = y0 (sampled data)."""

    def __init__(self, *, gain=1.0, y0=0.0):
        if not gain > 0:
            raise ValueError(f"parameter gain must be > 0, got {gain!r}")
        self.gain, self.y0 = gain, y0
        self.reset()

    def reset(self):
        self.y = self.y0

    def outputs(self):
        return {"y": self.y}

    def step(self, dt, inputs):
        u = inputs["u"]
        if u != u:
            raise ValueError(f"input u is {u!r}")
        self.y += self.gain * u * dt
        return self.outputs()

    def get_state(self):
        return self.y

    def set_state(self, s):
        self.y = s
'''


@pytest.fixture
def tiny(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[ModelSpec, Path]:
    pkg = f"cfmmr_tiny_{os.getpid()}_{tmp_path.name[-6:]}"
    root = tmp_path / "src"
    (root / pkg).mkdir(parents=True)
    (root / pkg / "__init__.py").write_text(TINY_CORE)
    # Cores and shipped packages are sub-packages of cfmmr (the builder vendors them
    # under the build's own package name): make this one cfmmr.<pkg> for the test.
    import cfmmr

    monkeypatch.setattr(cfmmr, "__path__", [*cfmmr.__path__, str(root)])
    spec = ModelSpec(
        name="TinyAccumulator", description="test model", core=f"{pkg}:Accumulator", packages=(pkg,),
        variables=(Variable("gain", "parameter", "Real", "gain", unit="1/s", start=2.0),
                   Variable("y0", "parameter", "Real", "initial value", unit="m", start=0.5),
                   Variable("u", "input", "Real", "rate input", unit="m", start=0.0),
                   Variable("y", "output", "Real", "integral", unit="m")))
    return spec, root / pkg / "__init__.py"


def test_tiny_model_builds_validates_and_integrates(tiny: tuple[ModelSpec, Path], tmp_path: Path) -> None:
    spec, _ = tiny
    fmu = build_fmu(spec, tmp_path / "out")
    assert validate_fmu(str(fmu)) == []
    res = simulate_fmu(str(fmu), stop_time=1.0, step_size=0.01, start_values={"gain": 3.0},
                       input=None, output=["y"])
    # u = 0 (start value): y stays at y0; then a constant u = 2 integrates exactly.
    assert res["y"][-1] == 0.5
    import numpy as np
    sig = np.array([(0.0, 2.0), (1.0, 2.0)], dtype=[("time", float), ("u", float)])
    res = simulate_fmu(str(fmu), stop_time=1.0, step_size=0.01, start_values={"gain": 3.0},
                       input=sig, output=["y"])
    assert res["y"][-1] == pytest.approx(0.5 + 3.0 * 2.0 * 1.0, abs=1e-12)


def test_build_is_idempotent_reproducible_and_tracks_sources(tiny: tuple[ModelSpec, Path],
                                                            tmp_path: Path) -> None:
    spec, source = tiny
    fmu = build_fmu(spec, tmp_path / "a")
    mtime, data = fmu.stat().st_mtime_ns, fmu.read_bytes()
    assert build_fmu(spec, tmp_path / "a") == fmu and fmu.stat().st_mtime_ns == mtime  # not rewritten
    assert build_fmu(spec, tmp_path / "b").read_bytes() == data                       # reproducible
    guid = read_model_description(str(fmu)).guid
    source.write_text(source.read_text() + "\n# changed\n")
    build_fmu(spec, tmp_path / "a")
    assert fmu.read_bytes() != data
    assert read_model_description(str(fmu)).guid != guid
    with zipfile.ZipFile(fmu) as z:
        package = json.loads(z.read("resources/cfmmr_build.json"))["package"]
        assert "# changed" in z.read(f"resources/{package}/{spec.packages[0]}/__init__.py").decode()


def test_ensure_built_defaults_to_the_user_cache_and_skips_up_to_date(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from cfmmr.fmus.cache import build_key

    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    monkeypatch.delenv("CFMMR_FMU_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    first = ensure_built(names=["KinematicController"])
    assert first == {"KinematicController": tmp_path / "xdg" / "cfmmr" / "fmus" / build_key()
                     / "KinematicController.fmu"}
    assert list((tmp_path / "work").iterdir()) == []          # nothing in the working folder
    fp = recorded_fingerprint(first["KinematicController"])
    mtime = first["KinematicController"].stat().st_mtime_ns
    assert ensure_built(names=["KinematicController"]) == first
    assert first["KinematicController"].stat().st_mtime_ns == mtime
    assert recorded_fingerprint(first["KinematicController"]) == fp
    with pytest.raises(ValueError, match="unknown FMU type 'Nope'"):
        ensure_built(names=["Nope"])


def test_orchestrator_builds_a_missing_project_fmu_on_first_use(tmp_path: Path) -> None:
    """The orchestrator builds the project's FMUs on first use if missing. Loading a
    scenario that names KinematicController with an empty FMU folder builds the FMU
    there (the caller passes scenario.project.build_project_fmus) and the scenario resolves against it: the
    output pattern K.* expands from the built FMU's modelDescription. With build=False
    the same load is refused and the folder stays empty, so the FMU is there because
    the load built it. Only the FMU the scenario names is built."""
    from cfmmr.orchestrator.scenario import build_project_fmus, load_scenario
    from cfmmr.orchestrator.problems import ScenarioError

    toml = tmp_path / "one_k.toml"
    toml.write_text('name = "one_k"\nstep_size = 0.01\nstop_time = 0.1\noutputs = ["K.*"]\n\n'
                    '[instances.K]\nfmu = "KinematicController"\n')
    fmu_dir = tmp_path / "fmus"
    fmu_dir.mkdir()
    with pytest.raises(ScenarioError, match="'KinematicController' is not built"):
        load_scenario(toml, fmu_dir=fmu_dir, build=False)
    assert list(fmu_dir.iterdir()) == []
    scenario = load_scenario(toml, fmu_dir=fmu_dir, build=build_project_fmus)
    fmu = fmu_dir / "KinematicController.fmu"
    assert [p.name for p in fmu_dir.glob("*.fmu")] == [fmu.name]
    assert scenario.instances["K"].fmu == fmu
    assert validate_fmu(str(fmu)) == []
    assert read_model_description(str(fmu)).coSimulation.needsExecutionTool is False  # native by default
    assert {"K.x_r", "K.y_r", "K.phi_r", "K.psi", "K.axle2.omega_r_dot"} <= set(scenario.outputs)


def test_cli_build(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cfmmr.orchestrator.cli import main

    assert main(["build", "--out", str(tmp_path), "DynamicController"]) == 0
    assert (tmp_path / "DynamicController.fmu").exists()
    assert "DynamicController:" in capsys.readouterr().out
    assert main(["build", "--out", str(tmp_path), "Nope"]) == 2
    capsys.readouterr()
    (tmp_path / "afile").write_text("x")
    assert main(["build", "--out", str(tmp_path / "afile")]) == 2
    assert f"--out {tmp_path / 'afile'} is a file, not a folder" in capsys.readouterr().err


def test_shim_needs_no_libpython_and_exports_fmi2(built_fmu) -> None:
    need("readelf", "binutils: the shim's dynamic section")
    need("nm", "binutils: the shim's symbols")
    fmu = built_fmu("KinematicController", "python")
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        so = z.read("binaries/linux64/KinematicController.so")
    assert "resources/cfmmr_native/libpythonfmu-export.so" in names
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"cfmmr_shim_probe_{os.getpid()}.so"
    path.write_bytes(so)
    try:
        dyn = subprocess.run(["readelf", "-d", str(path)], capture_output=True, text=True).stdout
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(path)], capture_output=True,
                                   text=True).stdout
        exported = subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True,
                                  text=True).stdout
    finally:
        path.unlink()
    assert "libpython" not in dyn
    assert " Py" not in undefined and "_Py" not in undefined
    for fn in ("fmi2Instantiate", "fmi2DoStep", "fmi2GetFMUstate", "fmi2SerializeFMUstate"):
        assert f" T {fn}\n" in exported


def test_c_host_with_cfmmr_fmu_python_override(built_fmu, c_host: Path, tmp_path: Path) -> None:
    from cfmmr.fmus.contract import spec as contract_spec

    spec = contract_spec("KinematicController")
    fmu = built_fmu(spec.name, "python")
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    guid = read_model_description(str(fmu)).guid
    res = run_c_host(c_host, unzip, spec, guid, 5, 0.01, ["x_r"], env={"CFMMR_FMU_PYTHON": sys.executable})
    assert res.returncode == 0, res.stdout + res.stderr
    assert spec.value_reference("x_r") in parse_host_outputs(res.stdout)


def test_c_host_reports_a_missing_dependency(built_fmu, c_host: Path, tmp_path: Path) -> None:
    """A Python without numpy (a fresh venv of the base interpreter, no site
    packages) cannot run SensorFusion: fmi2Instantiate returns NULL with the import
    error in the log."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        missing("this Python has no shared libpython, which the shim loads")
    bare = tmp_path / "bare"
    venv.EnvBuilder(with_pip=False, clear=True, system_site_packages=False).create(bare)
    base = str(bare / "bin" / "python")
    has_numpy = subprocess.run([base, "-c", "import numpy"], capture_output=True, timeout=60).returncode == 0
    assert not has_numpy, "a venv without site packages imports numpy"
    from cfmmr.fmus.contract import spec as contract_spec

    spec = contract_spec("SensorFusion")
    fmu = built_fmu(spec.name, "python")
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    res = run_c_host(c_host, unzip, spec, read_model_description(str(fmu)).guid, 5, 0.01, [],
                     env={"CFMMR_FMU_PYTHON": base})
    assert res.returncode == 3, res.stdout
    assert "cannot instantiate: No module named 'numpy'" in res.stdout


def test_two_builds_coexist_in_one_process(tiny: tuple[ModelSpec, Path], tmp_path: Path) -> None:
    """Two builds of one model from different sources, and the installed package, in
    one Python process: each FMU runs the code it carries (FMUs used to put
    components/ and fmus/ on sys.path under those names, so the second FMU ran the
    first one's modules, or failed once the first one's extract folder was gone)."""
    spec, source = tiny
    first = build_fmu(spec, tmp_path / "first")
    source.write_text(source.read_text().replace("self.y += self.gain * u * dt",
                                                 "self.y += 2.0 * self.gain * u * dt"))
    second = build_fmu(spec, tmp_path / "second")
    sig = np.array([(0.0, 1.0), (1.0, 1.0)], dtype=[("time", float), ("u", float)])

    def final_y(fmu: Path) -> float:
        # simulate_fmu extracts to a temporary folder and removes it afterwards
        return float(simulate_fmu(str(fmu), stop_time=1.0, step_size=0.01, input=sig, output=["y"])["y"][-1])

    # y(1) = y0 + gain * u * 1 = 0.5 + 2 * 1 (first build); twice the rate in the second
    assert final_y(first) == pytest.approx(2.5, abs=1e-12)
    assert final_y(second) == pytest.approx(4.5, abs=1e-12)
    assert final_y(first) == pytest.approx(2.5, abs=1e-12)
    carried = {m.split(".")[0] for m in sys.modules if m.startswith("cfmmr_")}
    assert len({m for m in carried if not m.startswith("cfmmr_tiny")}) >= 2  # one package per build
    import cfmmr.components

    assert Path(cfmmr.components.__file__).parent.name == "components"  # the installed one, untouched


def test_real_fmus_one_after_the_other_in_one_process(tmp_path: Path) -> None:
    """simulate_fmu(K) then simulate_fmu(D) in one process (D used to fail with
    "No module named 'components.dynamic'" once K's extract folder was gone)."""
    built = ensure_built(tmp_path, ["KinematicController", "DynamicController"], backend="python")
    k = simulate_fmu(str(built["KinematicController"]), stop_time=0.1, step_size=0.01, output=["x_r"])
    d = simulate_fmu(str(built["DynamicController"]), stop_time=0.1, step_size=0.01, output=["tau_left"])
    assert len(k) == len(d) == 11
    assert np.isfinite(d["tau_left"]).all() and np.isfinite(k["x_r"]).all()


def _needs_execution_tool(fmu: Path) -> str:
    return read_model_description(str(fmu)).coSimulation.needsExecutionTool


def test_default_backend_is_native_and_a_scenario_can_select_python(tmp_path: Path) -> None:
    """The orchestrator's default FMU set builds native K (no Python needed); a
    scenario naming "KinematicController.python" gets the Python-backed build,
    written next to it as KinematicController.python.fmu."""
    from cfmmr.orchestrator.scenario import load_scenario
    from cfmmr.orchestrator.scenario.project import build_project_fmus

    toml = tmp_path / "two_k.toml"
    toml.write_text('name = "two_k"\nstep_size = 0.01\nstop_time = 0.1\noutputs = ["K.x_r", "KP.x_r"]\n\n'
                    '[instances.K]\nfmu = "KinematicController"\n\n'
                    '[instances.KP]\nfmu = "KinematicController.python"\n')
    fmu_dir = tmp_path / "fmus"
    scenario = load_scenario(toml, fmu_dir=fmu_dir, build=build_project_fmus)   # loading alone never builds
    native, python = scenario.instances["K"].fmu, scenario.instances["KP"].fmu
    assert (native.name, python.name) == ("KinematicController.fmu", "KinematicController.python.fmu")
    assert _needs_execution_tool(native) is False and _needs_execution_tool(python) is True
    with zipfile.ZipFile(native) as z:
        assert not any(n.endswith(".py") for n in z.namelist())


def test_cli_build_backend_python(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cfmmr.orchestrator.cli import main

    assert main(["build", "--out", str(tmp_path), "--backend", "python", "SensorFusion", "CfmmrPlant"]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.fmu")) == ["CfmmrPlant.fmu", "SensorFusion.python.fmu"]
    assert _needs_execution_tool(tmp_path / "SensorFusion.python.fmu") is True
    assert main(["build", "--out", str(tmp_path), "--backend", "native", "CfmmrPlant"]) == 0  # always python
    with pytest.raises(SystemExit) as exit_:
        main(["build", "--out", str(tmp_path), "--backend", "rust"])
    assert exit_.value.code == 2
    assert "invalid choice: 'rust'" in capsys.readouterr().err


def test_native_build_is_reproducible_and_skips_when_up_to_date(tmp_path: Path) -> None:
    """Two native builds from the same inputs are byte-identical (both platforms'
    binaries included); a second ensure_built in the same folder does not rewrite."""
    a = ensure_built(tmp_path / "a", ["DynamicController"])["DynamicController"]
    b = ensure_built(tmp_path / "b", ["DynamicController"])["DynamicController"]
    assert a.read_bytes() == b.read_bytes()
    mtime = a.stat().st_mtime_ns
    assert ensure_built(tmp_path / "a", ["DynamicController"])["DynamicController"].stat().st_mtime_ns == mtime
    with zipfile.ZipFile(a) as z:
        build = json.loads(z.read("resources/cfmmr_build.json"))
        header = z.read("sources/model_variables.h").decode()
    assert build["backend"] == "native" and "linux64" in build["platforms"]
    assert read_model_description(str(a)).guid in header   # the GUID is compiled in
