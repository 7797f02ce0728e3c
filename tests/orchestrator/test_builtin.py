"""`builtin:<name>`: one rule for scenarios and gateway files (package data of
cfmmr.scenarios and cfmmr.hil.examples), usable from any folder; and loading a
scenario builds no FMU unless its caller passes the builder
(orchestrator/scenario/builtin.py, project.py)."""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from external import missing

from cfmmr.orchestrator import cli
from cfmmr.orchestrator.scenario import PROJECT_FMUS, ScenarioError, builtin, load_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_builtin_names_are_the_toml_files_of_the_data_packages():
    scenarios = builtin.names()
    assert {"default", "cfmmr_base", "examples/curve", "examples/actuator_lag",
            "examples/sweep_torque_limit"} <= set(scenarios)
    assert [f"table1/test{n}" for n in range(1, 8)] == [n for n in scenarios if n.startswith("table1/test")]
    assert [n for n in scenarios if n.startswith("hil/")] == \
        sorted(f"hil/{p.stem}" for p in (ROOT / "hil" / "examples").glob("*.toml"))
    assert sorted(p.relative_to(ROOT / "scenarios").with_suffix("").as_posix()
                  for p in (ROOT / "scenarios").rglob("*.toml")) == [n for n in scenarios if not n.startswith("hil/")]
    assert builtin.resolve("builtin:hil/odrive_virtual") == ROOT / "hil" / "examples" / "odrive_virtual.toml"
    assert builtin.label_of(ROOT / "hil" / "examples" / "odrive_virtual.toml") == "builtin:hil/odrive_virtual"
    assert builtin.resolve("rig.toml") == Path("rig.toml")      # a path stays a path


@pytest.mark.parametrize("name", ["../pyproject", "/etc/passwd", "table1/../../pyproject", ""])
def test_a_builtin_name_cannot_leave_its_package(name):
    assert builtin.path(name) is None
    with pytest.raises(FileNotFoundError, match="unknown built-in file"):
        builtin.resolve(f"builtin:{name}")


def test_an_unknown_builtin_names_the_nearest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("x.toml").write_text('extends = "builtin:table1/tset3"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario("x.toml", validate=False)
    assert [str(p) for p in info.value.errors] == [
        "x.toml:1: extends: unknown built-in scenario 'builtin:table1/tset3' (hint: did you mean 'table1/test3'?)"]


def test_a_builtin_extending_a_relative_file_is_labelled_as_builtin(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                 # not the checkout: labels cannot be relative paths
    s = load_scenario("builtin:table1/test3", validate=False)
    assert s.files == ["builtin:cfmmr_base", "builtin:table1/base", "builtin:table1/test3"]
    assert s.name == "test3"
    assert s.locate("instances.D1.parameters.robust").file == "builtin:table1/test3"


def test_loading_builds_nothing_unless_the_caller_asks(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fmu_dir = tmp_path / "fmus"
    fmu_dir.mkdir()
    with pytest.raises(ScenarioError) as info:
        load_scenario("builtin:default", fmu_dir=fmu_dir)
    assert {p.message for p in info.value.errors} == {
        f"FMU {n!r} is not built: {fmu_dir / (n + '.fmu')} not found" for n in PROJECT_FMUS}
    assert list(fmu_dir.iterdir()) == []        # no side effect
    calls = []

    def builder(names, folder):
        calls.append((list(names), folder))
        raise RuntimeError("no compiler")

    with pytest.raises(ScenarioError) as info:
        load_scenario("builtin:default", fmu_dir=fmu_dir, build=builder)
    assert calls == [(sorted(PROJECT_FMUS), fmu_dir)]          # once, with every missing FMU
    assert info.value.errors[0].message.endswith("not found; building CfmmrPlant, DynamicController, "
                                                 "KinematicController, SensorFusion failed: RuntimeError: "
                                                 "no compiler")


def test_existing_project_fmus_are_handed_to_the_builder_so_stale_ones_are_rebuilt(tmp_path, monkeypatch):
    # A project FMU built before its sources changed must not run silently: the
    # builder gets every project FMU the scenario uses, present or not (it skips the
    # up-to-date ones by fingerprint, fmus.cmd_build.ensure_built).
    monkeypatch.chdir(tmp_path)
    fmu_dir = tmp_path / "fmus"
    fmu_dir.mkdir()
    for n in PROJECT_FMUS:
        (fmu_dir / f"{n}.fmu").write_bytes(b"stale")
    calls = []

    def builder(names, folder):
        calls.append(list(names))
        raise RuntimeError("no compiler")

    with pytest.raises(ScenarioError) as info:      # the stale files are no valid FMUs
        load_scenario("builtin:default", fmu_dir=fmu_dir, build=builder)
    assert calls == [sorted(PROJECT_FMUS)]
    warnings = [p.message for p in info.value.problems if p.severity == "warning"]
    assert sum("could not be brought up to date" in w and "no compiler" in w for w in warnings) == 4


def test_run_a_builtin_table1_test_from_an_empty_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("CFMMR_FMU_DIR", raising=False)
    assert cli.main(["run", "builtin:table1/test3", "--stop-time", "0.2", "--out", "r", "-q"]) == 0
    run = json.loads((tmp_path / "r" / "run.json").read_text())
    assert run["status"] == "ok"
    assert run["scenario"]["files"] == ["builtin:cfmmr_base", "builtin:table1/base", "builtin:table1/test3"]
    # `cfmmr run` asked for the build, into the per-user cache: nothing but the results here
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]
    from cfmmr.fmus.cache import default_fmu_dir

    assert {f"{n}.fmu" for n in PROJECT_FMUS} <= {p.name for p in default_fmu_dir().glob("*.fmu")}


def test_campaign_table1_from_an_empty_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = cli.main(["campaign", "table1", "--tests", "1", "--trials", "1", "--stop-time", "0.2",
                     "--workers", "1", "--out", "c", "-q"])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "c" / "table1.md").is_file()
    trial = json.loads((tmp_path / "c" / "test1-trial1" / "run.json").read_text())
    assert trial["status"] == "ok" and trial["scenario"]["name"] == "test1"


def test_hil_check_with_a_builtin_gateway_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = cli.main(["hil", "builtin:default", "--gateway", "builtin:hil/odrive_virtual", "--check"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert out.startswith("builtin:hil/odrive_virtual: ok")
    assert cli.main(["hil", "builtin:default", "--gateway", "builtin:hil/odrive_virtal", "--check"]) == 2
    assert "unknown built-in file 'builtin:hil/odrive_virtal' (did you mean 'hil/odrive_virtual'?)" in \
        capsys.readouterr().err


def test_a_wheel_ships_every_builtin_file(tmp_path):
    """The built-in names are package data: a wheel built from the checkout's files
    holds exactly the .toml files that builtin.names() lists."""
    from tests.checkout import copy_checkout

    src = copy_checkout(tmp_path / "src")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q", "-w", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    if done.returncode and "No matching distribution" in done.stdout + done.stderr:
        missing("pip cannot get setuptools/wheel for the build here (no PyPI or pip cache)")
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("cfmmr-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        shipped = sorted(n for n in zf.namelist() if n.endswith(".toml") and n.startswith(
            ("cfmmr/scenarios/", "cfmmr/hil/examples/")))
    expected = sorted(("cfmmr/hil/examples/" + n[len("hil/"):] if n.startswith("hil/") else "cfmmr/scenarios/" + n)
                      + ".toml" for n in builtin.names())
    assert shipped == expected
