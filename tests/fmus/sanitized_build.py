"""The native FMUs and the hostile C host (host_hostile.c) built with
AddressSanitizer + UndefinedBehaviorSanitizer, and one run of the host: shared by
tests/fmus/test_sanitizers.py and bench/fuzz_native_fmus.py.

An FMU's library is compiled from its own sources/ (the files its build
description declares), as a user of the FMU would build it, with SANITIZE added.
"""
from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path
from types import ModuleType

from fmpy import read_model_description

from cfmmr.fmus.native import fmi_headers

HERE = Path(__file__).parent
SANITIZE = ["-g", "-O1", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
#: the sanitizers stop the process at their first report, with this exit code
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:halt_on_error=1:exitcode=86",
                 "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1:exitcode=86"}
#: the FMU whose states each FMU is handed as foreign ones
OTHER = {"KinematicController": "SensorFusion", "DynamicController": "KinematicController",
         "SensorFusion": "KinematicController", "DynamicController_Naxle": "DynamicController",
         "SensorFusion_Naxle": "SensorFusion", "KinematicController_3axles": "KinematicController"}


def gauge_cases() -> ModuleType:
    """tests/components/gauge_positions_cases.py (the parsers' shared table)."""
    spec = importlib.util.spec_from_file_location("gauge_positions_cases",
                                                  HERE.parent / "components" / "gauge_positions_cases.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def sanitizer_problem(tmp: Path) -> str | None:
    """None if cc builds and runs a program with SANITIZE, else why not."""
    src = tmp / "probe.c"
    src.write_text("int main(void) { return 0; }\n")
    res = subprocess.run(["cc", *SANITIZE, str(src), "-o", str(tmp / "probe")], capture_output=True, text=True)
    if res.returncode == 0:
        res = subprocess.run([str(tmp / "probe")], capture_output=True, text=True, timeout=60)
    if res.returncode != 0:
        return f"cc cannot build or run -fsanitize=address,undefined programs: {res.stderr[-300:]}"
    return None


def declared_sources(unzip: Path) -> list[Path]:
    """The C files the FMU's build description lists (FMI 3.0: sources/buildDescription.xml,
    FMI 2.0: the modelDescription's SourceFiles)."""
    build = unzip / "sources" / "buildDescription.xml"
    if build.is_file():
        names = re.findall(r'<SourceFile name="([^"]+)"', build.read_text())
    else:
        names = read_model_description(str(unzip)).buildConfigurations[0].sourceFileSets[0].sourceFiles
    if not names:
        raise ValueError(f"{unzip}: no source files declared")
    return [unzip / "sources" / n for n in names]


def build_library(unzip: Path, out: Path) -> Path:
    subprocess.run(["cc", "-std=c99", "-shared", "-fPIC", *SANITIZE, f"-I{fmi_headers()}", f"-I{unzip / 'sources'}",
                    *map(str, declared_sources(unzip)), "-o", str(out), "-lm"],
                   check=True, capture_output=True, text=True)
    return out


def build_host(fmi: int, out: Path) -> Path:
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", *SANITIZE, f"-DHOST_FMI={fmi}",
                    f"-I{fmi_headers()}", str(HERE / "host_hostile.c"), "-o", str(out), "-ldl", "-lm"],
                   check=True, capture_output=True, text=True)
    return out


def write_strings(path: Path) -> Path:
    """Every String value the host tries (and the fuzzer's seeds), hexadecimal: the
    gauge_positions table, each String parameter's documented values, text that
    is not ASCII and bytes that are not UTF-8."""
    cases = gauge_cases()
    values = [*cases.ACCEPTED, *cases.REFUSED, "fast", "elastica", "relative", "absolute", "\u00e9\u00e8", "x" * 255]
    path.write_text("".join(v.encode()[:255].hex() + "\n" for v in values) + "fffe80\n")
    return path


def layout(unzip: Path) -> tuple[str, str]:
    """(the host's layout argument, the guid / instantiation token)."""
    md = read_model_description(str(unzip))
    groups: dict[str, list[int]] = {"R": [], "I": [], "B": [], "S": [], "U": []}
    kinds = {"Real": "R", "Float64": "R", "Integer": "I", "Int32": "I", "Boolean": "B", "String": "S"}
    time_vr = None
    for v in md.modelVariables:
        if v.causality == "independent":
            time_vr = v.valueReference
        elif v.causality == "parameter":
            groups[kinds[v.type]].append(v.valueReference)
        elif v.causality == "input":
            groups["U"].append(v.valueReference)
    text = ";".join(f"{k}:{','.join(map(str, vrs))}" for k, vrs in groups.items() if vrs)
    if time_vr is not None:
        text += f";T:{time_vr}"
    return text, md.guid


def run_host(host: Path, lib: Path, unzip: Path, other_lib: Path, other_unzip: Path, strings: Path,
             *mode: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """One run of the host; .reports holds the sanitizer lines of its stderr."""
    text, guid = layout(unzip)
    res = subprocess.run([str(host), str(lib), guid, str(other_lib), layout(other_unzip)[1], text, str(strings),
                          *mode], capture_output=True, text=True, timeout=timeout,
                         env={"PATH": "/usr/bin:/bin", **SANITIZER_ENV})
    res.reports = [line for line in res.stderr.splitlines() if "Sanitizer" in line or "runtime error" in line]
    return res
