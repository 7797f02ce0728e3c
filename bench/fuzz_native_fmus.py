"""The seeded mutation fuzzer of the native FMUs at scale: host_hostile.c's fuzz
mode (mutated serialized states into DeSerializeFMUstate, then SetFMUstate and
steps; mutated String parameters, then initialization and steps), each FMU
rebuilt from its own sources/ with AddressSanitizer + UndefinedBehaviorSanitizer,
FMI 2.0 and 3.0. The suite runs 10^4 cases per FMU and version
(tests/fmus/test_sanitizers.py); this runs --cases (default 10^6) each.

Run: .venv/bin/python bench/fuzz_native_fmus.py [--cases 1000000] [--seed 1] [NAME ...]
Prints per FMU and FMI version: cases, String cases, accepted states, seconds,
sanitizer reports (the host stops at the first one: crashes = runs that did not
end with "done"). Exit status 1 if any run crashed or reported.
"""
from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fmus"))

from cfmmr.fmus.cmd_build import ensure_built  # noqa: E402
from cfmmr.fmus.contract import NATIVE_NAMES  # noqa: E402
from sanitized_build import (OTHER, build_host, build_library, run_host, sanitizer_problem,  # noqa: E402
                             write_strings)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1_000_000, help="cases per FMU and FMI version")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("names", nargs="*", default=list(NATIVE_NAMES))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        problem = sanitizer_problem(tmp)
        if problem:
            print(problem)
            return 2
        strings = write_strings(tmp / "strings.hex")
        libs = {}
        for fmi in (2, 3):
            fmus = ensure_built(tmp / "fmus", NATIVE_NAMES, fmi=fmi)
            for name in NATIVE_NAMES:
                unzip = Path(extract(str(fmus[name]), unzipdir=str(tmp / f"{name}{fmi}")))
                libs[(name, fmi)] = build_library(unzip, tmp / f"{name}{fmi}.so"), unzip
        failed = 0
        total = 0
        print("| FMU | FMI | cases | String cases | states accepted | s | crashes |")
        print("|---|---|---|---|---|---|---|")
        for fmi in (2, 3):
            host = build_host(fmi, tmp / f"host{fmi}")
            for name in args.names:
                t0 = time.perf_counter()
                res = run_host(host, *libs[(name, fmi)], *libs[(OTHER[name], fmi)], strings, "fuzz",
                               str(args.seed), str(args.cases), timeout=24 * 3600)
                seconds = time.perf_counter() - t0
                m = re.search(r"^fuzz cases (\d+) strings (\d+) states_accepted (\d+)$", res.stdout, re.M)
                crashed = res.returncode != 0 or bool(res.reports) or not res.stdout.rstrip().endswith("done")
                failed += crashed
                cases, n_strings, accepted = m.groups() if m else ("?", "?", "?")
                total += int(cases) if m else 0
                print(f"| {name} | {fmi}.0 | {cases} | {n_strings} | {accepted} | {seconds:.1f} | {int(crashed)} |",
                      flush=True)
                if crashed:
                    print(res.stderr[-4000:])
        print(f"total cases {total}, crashes {failed}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
