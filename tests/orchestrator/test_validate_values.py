"""validate refuses what the FMUs and the run refuse, statically, at the file
and line: declared min/max and Enumeration items, the FMI Integer
range, the step count and its
bound, the decimations' least common multiple, invalid modelDescriptions and
missing binaries; and the CFMMR checks that need no declaration (terrain,
gauge positions, whole physics steps). `cfmmr validate` and `cfmmr run` exit 2
with the same problems, every one of them at once."""
from __future__ import annotations

import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from cfmmr.orchestrator import cli
from cfmmr.orchestrator.scenario import PROJECT_FMUS, ScenarioError, load_scenario
from cfmmr.orchestrator.validate import MAX_STEPS

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
import fake_md  # noqa: E402


@pytest.fixture()
def work(tmp_path, monkeypatch):
    fake_md.ranged(tmp_path / "fmus")
    fake_md.zoo(tmp_path / "fmus")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write(name: str, text: str) -> str:
    Path(name).write_text(textwrap.dedent(text).lstrip(), encoding="utf-8")
    return name


def errors_of(source: str, **kw) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, **kw)
    return [str(p) for p in info.value.errors]


RANGED = """
    step_size = 0.01
    stop_time = 1.0
    [instances.R]
    fmu = "fmus/Ranged.fmu"
    [instances.R.parameters]
"""


def test_declared_ranges_enumeration_items_and_int32_are_checked_all_at_once(work):
    write("values.toml", RANGED + """
        axle = 3
        length = -0.45
        mode = 4
        count = 4294967296
        u = 0.5
        text_in = "x"
    """)
    assert errors_of("values.toml") == [
        "values.toml:7: instances.R.parameters.axle: R.axle: value 3 is outside the declared range [1, 2] "
        "(hint: see `cfmmr info` for the variable's min and max)",
        "values.toml:8: instances.R.parameters.length: R.length: value -0.45 is outside the declared range "
        "[0.1, 2] (hint: see `cfmmr info` for the variable's min and max)",
        "values.toml:9: instances.R.parameters.mode: R.mode: 4 is not an item of Mode (hint: one of 1 (off), "
        "2 (on), 3 (auto))",
        "values.toml:10: instances.R.parameters.count: R.count: 4294967296 does not fit in an FMI Integer "
        "(32 bits, -2147483648 to 2147483647) (hint: an FMU would receive a wrapped value; use a smaller number)",
    ]
    # the bounds themselves are valid values
    write("values.toml", RANGED + "axle = 2\nlength = 0.1\nmode = 3\ncount = -2147483648\nu = 0.5\ntext_in = \"x\"\n")
    s = load_scenario("values.toml")
    assert s.instances["R"].parameters == {"axle": 2, "length": 0.1, "mode": 3, "count": -2**31, "u": 0.5,
                                         "text_in": "x"}


def test_an_integer_from_an_expression_outside_int32_is_refused_not_wrapped(work):
    write("big.toml", "let = { big = { expr = \"2 ** 32\" } }\n" + textwrap.dedent(RANGED).lstrip()
          + 'count = { expr = "big" }\nu = 0.5\ntext_in = "x"\n')
    assert errors_of("big.toml") == [
        "big.toml:7: instances.R.parameters.count: R.count: 4294967296 does not fit in an FMI Integer (32 bits, "
        "-2147483648 to 2147483647) (hint: an FMU would receive a wrapped value; use a smaller number)"]


@pytest.mark.parametrize("seed", ["2 ** 31", "-2 ** 31 - 1"])
def test_a_seed_outside_int32_is_refused_at_its_own_line_once(work, seed):
    """The seed feeds FMI Integer parameters; it is reported where it is set, not at
    each parameter line (often in a base file) that uses it."""
    write("seed.toml", RANGED.replace("stop_time = 1.0", f"stop_time = 1.0\nseed = {{ expr = \"{seed}\" }}")
          + 'count = { expr = "seed" }\nu = 0.5\ntext_in = "x"\n')
    value = eval(seed)                       # the Python integer the expression means
    assert errors_of("seed.toml") == [
        f"seed.toml:3: seed: seed {value} does not fit in an FMI Integer (32 bits, -2147483648 to 2147483647) "
        "(hint: use a smaller number)"]
    # the bounds themselves are seeds
    write("seed.toml", RANGED.replace("stop_time = 1.0", "stop_time = 1.0\nseed = 2147483647")
          + 'count = { expr = "seed" }\nu = 0.5\ntext_in = "x"\n')
    assert load_scenario("seed.toml").seed == 2**31 - 1


def test_string_outputs_and_connections_validate_and_patterns_select_them(work):
    """The run connects and records String variables (as tokens into a table of the
    distinct values, orchestrator/fmi3/opaque.py), so validate accepts them too."""
    write("strings.toml", 'outputs = ["R.y", "R.text"]\n' + textwrap.dedent(RANGED).lstrip() + textwrap.dedent("""
        u = 0.5
        [instances.Q]
        fmu = "fmus/Ranged.fmu"
        parameters = { u = 0.5 }
        [[connections]]
        from = "R.text"
        to = "Q.text_in"
    """))
    assert load_scenario("strings.toml").outputs == ["R.y", "R.text"]
    write("patterns.toml", 'outputs = ["R.*", "Q"]\n' + textwrap.dedent(RANGED).lstrip() + 'u = 0.5\ntext_in = "x"\n'
          '[instances.Q]\nfmu = "fmus/Ranged.fmu"\nparameters = { u = 0.5, text_in = "y" }\n')
    assert load_scenario("patterns.toml").outputs == ["R.y", "R.text", "Q.y", "Q.text"]


def test_validate_and_run_agree_on_a_recorded_string(tmp_path, monkeypatch, capsys):
    """A String output of an FMI 2.0 FMU (Echo2: s_out = s_in + "!") passes validate and
    is recorded by run, value for value."""
    sys.path.insert(0, str(Path(__file__).resolve().parent / "fmu_sources_fmi3"))
    import cfmu3
    from cfmmr.orchestrator.recorder import read_timeseries

    echo = cfmu3.fmus()["Echo2"]
    toml = cfmu3.write_toml(tmp_path / "echo.toml", {"E": (echo, {"s_in": "abc", "n_in": 4})}, [],
                            stop_time=0.05, outputs=["E.s_out", "E.n_out"])
    monkeypatch.chdir(tmp_path)
    assert cli.main(["validate", str(toml), "--no-build"]) == 0
    assert cli.main(["run", str(toml), "--out", "out", "-q"]) == 0
    cols = read_timeseries(tmp_path / "out")
    assert list(cols["E.s_out"]) == ["abc!"] * 6 and list(cols["E.n_out"]) == [5] * 6


def test_a_stop_time_of_1e9_is_refused_with_the_number_of_steps(work, capsys):
    write("long.toml", RANGED.replace("stop_time = 1.0", "stop_time = 1e9") + 'u = 0.5\ntext_in = "x"\n')
    assert cli.main(["validate", "long.toml", "--no-build"]) == 2
    out, err = capsys.readouterr()
    assert out.splitlines() == [
        f"long.toml:2: stop_time: stop_time 1e+09 s at step_size 0.01 s is 1e+11 steps (1e+11 samples of each "
        f"recorded variable); at most {MAX_STEPS:.0e} per run (hint: lower stop_time or raise step_size)"]
    assert "MemoryError" not in out + err and "internal error" not in err
    assert cli.main(["run", "long.toml", "--out", "runs/long"]) == 2          # run agrees, before allocating
    err = capsys.readouterr().err.splitlines()
    assert err[0] == out.splitlines()[0] and not Path("runs/long").exists()


def test_a_stop_time_that_is_not_whole_steps_is_refused_as_the_master_would(work):
    write("steps.toml", RANGED.replace("stop_time = 1.0", "stop_time = 1.005") + "u = 0.5\n")
    (error,) = errors_of("steps.toml")
    assert error.startswith("steps.toml:2: stop_time: stop_time - start_time = 1.005 is not a multiple of "
                            "step_size = 0.01 (100.49999999999999 steps)")


def test_a_huge_least_common_multiple_of_decimations_names_the_instances(work):
    body = "".join(f'[instances.{n}]\nfmu = "fmus/Ranged.fmu"\ndecimation = {d}\nparameters = {{ u = 0.5 }}\n'
                   for n, d in (("A", 997), ("B", 991), ("C", 983)))
    write("lcm.toml", "step_size = 0.01\nstop_time = 10000.0\n" + body)
    assert errors_of("lcm.toml") == [
        f"lcm.toml:13: instances.C.decimation: the decimations' least common multiple is {997 * 991 * 983} base "
        "steps, above the master's limit of 100000 (decimations A = 997, B = 991, C = 983) (hint: use "
        "decimations with common factors (e.g. 2, 4, 10), whose least common multiple is small)"]


def test_an_invalid_model_description_names_the_instance_and_the_file(work, capsys):
    xml = fake_md.md_xml("Ranged", fake_md.RANGED, fake_md.RANGED_DEPS, enumerations=fake_md.MODES)
    xml = xml.replace('<Unit name="m"><BaseUnit m="1"/></Unit>', '<Unit name="s"/>')  # "m" used, not defined
    with zipfile.ZipFile("fmus/Undefined.fmu", "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.writestr("binaries/linux64/Ranged.so", b"")
    write("bad_md.toml", RANGED.replace("Ranged.fmu", "Undefined.fmu") + "u = 0.5\n")
    assert cli.main(["validate", "bad_md.toml", "--no-build"]) == 2
    out, err = capsys.readouterr()
    (line,) = out.splitlines()
    assert line == ('bad_md.toml:4: instances.R.fmu: instance R: invalid modelDescription.xml in '
                    'fmus/Undefined.fmu: The unit "m" of variable "length" (line 12) is not defined.; The unit "m" '
                    'of variable "u" (line 16) is not defined.; The unit "m" of variable "y" (line 18) is not '
                    'defined. (hint: the FMU does not conform to FMI 2.0; fix its exporter)')
    assert "internal error" not in err and "Traceback" not in err


def test_an_fmu_without_a_binary_for_this_platform_is_refused_with_its_other_problems(work):
    """The missing binary hides nothing: the same report has the line's range error."""
    fake_md.ranged(work / "fmus" / "win", platforms=("win64",))
    write("win.toml", RANGED.replace("fmus/Ranged.fmu", "fmus/win/Ranged.fmu") + "u = 0.5\naxle = 3\n")
    assert errors_of("win.toml") == [
        "win.toml:4: instances.R.fmu: instance R: fmus/win/Ranged.fmu has no binary for this platform "
        "(binaries/linux64/Ranged.so missing; it has binaries for win64) (hint: the FMU must be exported for "
        "this platform)",
        "win.toml:7: instances.R.parameters.axle: R.axle: value 3 is outside the declared range [1, 2] "
        "(hint: see `cfmmr info` for the variable's min and max)"]


# --------------------------------------------------------------------------- #
# The CFMMR FMUs: checks that need no declaration (orchestrator/validate_cfmmr.py)
# --------------------------------------------------------------------------- #

@pytest.fixture(scope="module")
def contract_mds(tmp_path_factory):
    """The modelDescriptions the project's FMUs are built with (no build needed)."""
    from fmpy import read_model_description

    from cfmmr.fmus.contract import spec
    from cfmmr.fmus.modeldescription import model_description

    out = tmp_path_factory.mktemp("contract")
    mds = {}
    for name in PROJECT_FMUS:
        xml = out / f"{name}.xml"
        xml.write_bytes(model_description(spec(name), "{00000000-0000-0000-0000-000000000000}", "test"))
        mds[name] = read_model_description(str(xml), validate=True)
    return mds


def test_cfmmr_values_the_fmus_refuse_are_refused_at_their_lines(tmp_path, monkeypatch, contract_mds):
    monkeypatch.chdir(tmp_path)
    write("rig.toml", """
        extends = "builtin:default"
        [instances.plant.parameters]
        terrain = "sandd"
        contact = "sol"
        pile_compliance = "onn"
        gauge_positions = "0,0.25,0.5,0.75,1.2"
        physics_rate = 150.0
        [instances.S2.parameters]
        gauge_positions = "0,0.5,0.25"
        [instances.D1.parameters]
        frame_length = 0.0
    """)
    Path("axle.toml").write_text('extends = "builtin:default"\n[instances.D2.parameters]\naxle = 3\n')
    (error,) = errors_of("axle.toml", model_descriptions=contract_mds)
    # refused by the declared range [1, 2] when the FMU declares it, else by the core's own check
    assert error.startswith("axle.toml:3: instances.D2.parameters.axle: D2.") and " 3 " in error + " "
    assert errors_of("rig.toml", model_descriptions=contract_mds) == [
        "rig.toml:3: instances.plant.parameters.terrain: plant.terrain: unknown terrain 'sandd' "
        "(hint: did you mean 'sand'? known: carpet, rough, sand, sand_rock)",
        "rig.toml:4: instances.plant.parameters.contact: plant.contact: unknown contact model 'sol' "
        "(hint: did you mean 'soil'? known: auto, pybullet, soil)",
        "rig.toml:5: instances.plant.parameters.pile_compliance: plant.pile_compliance: unknown pile "
        "compliance mode 'onn' (hint: did you mean 'on'? known: auto, off, on)",
        "rig.toml:6: instances.plant.parameters.gauge_positions: plant.gauge_positions must be arc fractions in "
        "[0, 1], got (0.0, 0.25, 0.5, 0.75, 1.2) (hint: the gauges sit on the frame: e.g. \"0,0.25,0.5,0.75,1\" "
        "(fractions of L))",
        "rig.toml:7: instances.plant.parameters.physics_rate: plant: communication step 0.01 s is 1.5 physics "
        "steps of 1/physics_rate = 1/150 s; the plant steps whole physics steps only (hint: make step_size * "
        "decimation (and stop_time - start_time) a multiple of 1/physics_rate)",
        "rig.toml:9: instances.S2.parameters.gauge_positions: S2.gauge_positions must be strictly increasing, "
        "got (0.0, 0.5, 0.25) (hint: the gauges sit on the frame: e.g. \"0,0.25,0.5,0.75,1\" (fractions of L))",
        "rig.toml:11: instances.D1.parameters.frame_length: D1.frame_length must be > 0, got 0.0 "
        "(hint: a length of the robot [m])",
    ]


@pytest.mark.parametrize("stations", ["0,0.5,1", "0,0.1,0.2,0.3,0.4,0.5,0.6,0.7"])
def test_gauge_stations_must_match_the_strain_variables_at_their_line(tmp_path, monkeypatch, contract_mds,
                                                                       stations):
    """S reads strain1..strain5 and the plant writes them: three stations would leave
    strain4 and strain5 unread, eight would read strains no variable carries."""
    monkeypatch.chdir(tmp_path)
    write("g.toml", f"""
        extends = "builtin:default"
        [instances.S1.parameters]
        gauge_positions = "{stations}"
        [instances.plant.parameters]
        gauge_positions = "{stations}"
    """)
    n = stations.count(",") + 1
    assert errors_of("g.toml", model_descriptions=contract_mds) == [
        f"g.toml:{line}: instances.{inst}.parameters.gauge_positions: {inst}.gauge_positions: {n} stations, but "
        "the FMU has 5 strain variables (strain1..strain5) (hint: give one station per strain variable, 5 in all)"
        for line, inst in ((3, "S1"), (5, "plant"))]


def test_the_chain_fmus_get_the_checks_of_their_family_at_their_lines(tmp_path, monkeypatch, capsys):
    """CfmmrPlant_3axles and KinematicController_3axles (generated per axle count) are
    checked as CfmmrPlant and KinematicController are; the chain plant's strain
    variables are per frame (seg1.strain1..)."""
    monkeypatch.chdir(tmp_path)
    write("chain.toml", """
        extends = "builtin:naxle/posture"
        axles = 3
        [instances.plant.parameters]
        terrain = "mud"
        contact = "sol"
        pile_compliance = "of"
        gauge_positions = "0,0.5,1"
        [instances.K.parameters]
        frame_length = 0.0
    """)
    # through the command, which builds the chain's FMUs first
    assert cli.main(["validate", "chain.toml"]) == 2
    captured = capsys.readouterr()
    assert [line for line in (captured.out + captured.err).splitlines() if line.startswith("chain.toml:")] == [
        "chain.toml:4: instances.plant.parameters.terrain: plant.terrain: unknown terrain 'mud' "
        "(hint: known: carpet, rough, sand, sand_rock)",
        "chain.toml:5: instances.plant.parameters.contact: plant.contact: unknown contact model 'sol' "
        "(hint: did you mean 'soil'? known: auto, pybullet, soil)",
        "chain.toml:6: instances.plant.parameters.pile_compliance: plant.pile_compliance: unknown pile "
        "compliance mode 'of' (hint: did you mean 'off'? known: auto, off, on)",
        "chain.toml:7: instances.plant.parameters.gauge_positions: plant.gauge_positions: 3 stations, but the "
        "FMU has 5 strain variables (seg1.strain1..seg1.strain5) (hint: give one station per strain variable, "
        "5 in all)",
        "chain.toml:9: instances.K.parameters.frame_length: K.frame_length must be > 0, got 0.0 "
        "(hint: a length of the robot [m])",
        "chain.toml: invalid: 5 error(s), 0 warning(s)",
    ]


def test_both_soil_moduli_without_a_soil_are_refused_each_at_its_line(tmp_path, monkeypatch, contract_mds):
    monkeypatch.chdir(tmp_path)
    write("k.toml", """
        extends = "builtin:default"
        [instances.plant.parameters]
        shear_deformation_modulus = 0.002
        lateral_shear_deformation_modulus = 0.005
    """)
    assert errors_of("k.toml", model_descriptions=contract_mds) == [
        f"k.toml:{line}: instances.plant.parameters.{name}: plant.{name} "
        "is a soil's; terrain 'carpet' with contact 'auto' has none (hint: set contact = \"soil\" and "
        "terrain one of sand, sand_rock, or drop it)"
        for line, name in ((3, "shear_deformation_modulus"), (4, "lateral_shear_deformation_modulus"))]
    write("ok.toml", """
        extends = "builtin:default"
        [instances.plant.parameters]
        terrain = "sand"
        contact = "soil"
        shear_deformation_modulus = 0.002
        lateral_shear_deformation_modulus = 0.005
    """)
    scenario = load_scenario("ok.toml", model_descriptions=contract_mds)      # no ScenarioError
    assert scenario.instances["plant"].parameters["shear_deformation_modulus"] == 0.002
    assert scenario.instances["plant"].parameters["lateral_shear_deformation_modulus"] == 0.005


def test_a_plant_decimation_or_a_short_last_step_off_the_physics_grid_is_refused(tmp_path, monkeypatch,
                                                                                 contract_mds):
    monkeypatch.chdir(tmp_path)
    # h = 0.0005 s: one plant step of 0.5 physics steps (1/1000 s)
    write("fine.toml", 'extends = "builtin:default"\nstep_size = 0.0005\nstop_time = 0.01\n')
    (error,) = errors_of("fine.toml", model_descriptions=contract_mds)
    assert error.startswith("fine.toml:2: step_size: plant: communication step 0.0005 s is 0.5 physics steps")
    # decimation 4 at h = 0.0005: 2 physics steps; 12 ticks, no shortened last step
    write("dec.toml", 'extends = "builtin:default"\nstep_size = 0.0005\nstop_time = 0.006\n'
          "[instances.plant]\ndecimation = 4\n")
    assert load_scenario("dec.toml", model_descriptions=contract_mds).instances["plant"].decimation == 4
    write("dec.toml", 'extends = "builtin:default"\nstep_size = 0.0005\nstop_time = 0.0045\n'
          "[instances.plant]\ndecimation = 4\n")
    (error,) = errors_of("dec.toml", model_descriptions=contract_mds)
    assert error.startswith("dec.toml:5: instances.plant.decimation: plant: communication step 0.0005 s (the "
                            "last, shortened step) is 0.5 physics steps")
