"""The native FMUs under AddressSanitizer + UndefinedBehaviorSanitizer, driven by a
hostile C host (host_hostile.c), FMI 2.0 and FMI 3.0.

Each FMU's binary is rebuilt from its own sources/ (the files its build
description declares) with -fsanitize=address,undefined -fno-sanitize-recover=all,
and so is the host, which loads it and another FMU (for foreign states). The host
runs the fixed campaign (every single-byte corruption of a serialized state,
every payload byte changed with the checksum recomputed, index-like values in
every int32 of the payload with each phase and initialized flag, truncated and
oversized blobs, another FMU's states, NaN / +-Inf / +-1e308 / denormals in every
parameter and input, every case of the gauge_positions table in every String
parameter, instance names of 2,047 and 5,000 characters, two interleaved
instances, reset, free, the stop time) and a seeded mutation fuzzer over
DeSerializeFMUstate and the String parameters (FUZZ_CASES per FMU and FMI
version; bench/fuzz_native_fmus.py runs 10^6). The sanitizers abort on their
first report, so a pass means zero reports; the outcomes the standard fixes
(refused blobs, stop time, FreeFMUstate(NULL), ...) are asserted per check.

A compiler without sanitizer support skips the module outside CI and fails it
under CI=true.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from fmpy import extract

from cfmmr.fmus.cmd_build import ensure_built
from cfmmr.fmus.contract import NATIVE_NAMES, NAXLE_NAMES, kinematic_name, spec as contract_spec
from external import missing
from sanitized_build import OTHER, build_host, build_library, run_host, sanitizer_problem, write_strings

FUZZ_CASES = 10_000
#: the two-axle FMUs and the N-axle ones (K for three axles stands for every N)
SANITIZED = NATIVE_NAMES + NAXLE_NAMES + (kinematic_name(3),)
FUZZ_SEED = 20261223


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory, fmu_out: Path):
    """build(name, fmi) -> (sanitized library, unzipped FMU); build.host[fmi]; build.strings."""
    tmp = tmp_path_factory.mktemp("sanitized")
    problem = sanitizer_problem(tmp)
    if problem:
        missing(problem)                       # .ci/run's compiler has them
    fmus = {2: ensure_built(fmu_out, SANITIZED), 3: ensure_built(fmu_out, SANITIZED, fmi=3)}
    libs: dict[tuple[str, int], tuple[Path, Path]] = {}

    def get(name: str, fmi: int) -> tuple[Path, Path]:
        if (name, fmi) not in libs:
            unzip = Path(extract(str(fmus[fmi][name]), unzipdir=str(tmp / f"{name}{fmi}")))
            libs[(name, fmi)] = build_library(unzip, tmp / f"{name}{fmi}.so"), unzip
        return libs[(name, fmi)]

    get.host = {fmi: build_host(fmi, tmp / f"host_hostile{fmi}") for fmi in (2, 3)}
    get.strings = write_strings(tmp / "strings.hex")
    return get


def _has_strings(name: str) -> bool:
    return any(v.type == "String" for v in contract_spec(name).by_causality("parameter"))


def run(build, name: str, fmi: int, *mode: str) -> str:
    res = run_host(build.host[fmi], *build(name, fmi), *build(OTHER[name], fmi), build.strings, *mode)
    assert res.returncode == 0 and not res.reports, (res.returncode, res.stdout[-2000:], res.stderr[-6000:])
    assert res.stdout.rstrip().endswith("done"), res.stdout[-2000:]
    return res.stdout


def expected_status(label: str) -> int:
    """0 (OK) or 3 (Error): what the standard (or the FMU's documented checks) fixes."""
    refused = ("truncated_", "oversized_", "header_claims_larger", "foreign_", "payload_changed_without_checksum",
               "string_of_256_characters", "string_null", "step_past_stop_time")
    return 3 if label.startswith(refused) else 0


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", SANITIZED)
def test_hostile_host_finds_no_sanitizer_report(build, name: str, fmi: int) -> None:
    out = run(build, name, fmi, "hostile")
    checks = dict(re.findall(r"^check (\S+) (-?\d+)$", out, re.M))
    counts = {k: int(v) for k, v in re.findall(r"^count (\S+) (\d+)$", out, re.M)}
    must = {"baseline", "intact_blob", "resealed_intact_blob", "payload_changed_without_checksum",
            "stepping_state", "initial_state", "stepping_state_without_initialization_refused",
            "truncated_0", "truncated_87", "truncated_88", "truncated_by_one", "oversized_by_one",
            "oversized_double", "header_claims_larger", "foreign_get_into", "foreign_set", "foreign_size",
            "foreign_serialize", "foreign_free", "foreign_deserialize", "long_name_2047", "long_name_2047_logged",
            "long_name_5000", "long_name_5000_logged", "interleaved_steps", "state_of_a_into_b", "reset_a",
            "restart_a", "state_into_reset_a", "free_null_pointer", "free_null_state", "steps_up_to_stop_time",
            "step_past_stop_time"}
    if _has_strings(name):   # the FMUs with String parameters
        must |= {"set_string_own_pointer", "set_string_own_pointer_unchanged", "string_of_255_characters",
                 "string_of_256_characters", "string_null"}
    assert must <= set(checks), sorted(must - set(checks))
    wrong = {label: int(s) for label, s in checks.items() if int(s) != expected_status(label)}
    assert not wrong, wrong
    # the campaign reached the cores: corrupted states that pass the checks were
    # set and stepped, and the logger cut the long names (messages stay short)
    assert counts["stepping_state_resealed_accepted"] > 0 and counts["crafted_field_cases"] > 1000
    assert counts["hostile_value_runs"] > 100
    assert 0 < counts["longest_message"] < 2048


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", SANITIZED)
def test_seeded_mutation_fuzzer_finds_no_sanitizer_report(build, name: str, fmi: int) -> None:
    out = run(build, name, fmi, "fuzz", str(FUZZ_SEED), str(FUZZ_CASES))
    m = re.search(r"^fuzz cases (\d+) strings (\d+) states_accepted (\d+)$", out, re.M)
    assert m, out
    cases, strings, accepted = map(int, m.groups())
    assert cases == FUZZ_CASES
    # both outcomes occur: the fuzzer reaches SetFMUstate and the steps after it
    assert 0 < accepted < cases - strings
    assert (strings > 0) == _has_strings(name)
