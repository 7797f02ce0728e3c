"""The decimal conversion of the String parameter gauge_positions
(components/c/cfmmr_decimal.c, in place of the C library's strtod) against
Python's float(), bit for bit:

- the conversion itself, through the C cores' library (ctypes), on texts over
  the whole range of doubles: exact ties between neighbouring doubles and the
  decimals one unit off them in the last digit, subnormals and their ties, the
  largest double and past it, underflow to 0, numbers of 1023 characters, the
  sizes the big integers are built for, random digit strings with random
  exponents;
- through the FMUs: a C host (host_parse.c) sets gauge_positions (a String of at
  most 255 characters) on both S FMUs (the linux64 .so, and the win64 DLL under
  wine), initializes them and serializes their state, which must hold float() of
  every station.

The oracle is float() of the text (correctly rounded, ties to even), which the
Python twin (components.parameters.parse_gauge_positions) uses too. mingw-w64's
own strtod, which the win64 DLLs linked before, rounds the subnormal ties
(2^j - 1/2) * 2^-1074 (j = 1 .. 50; SUBNORMAL_TIES, of 758 characters and more,
so no FMU can be given one) to 2^-1022.
"""
from __future__ import annotations

import ctypes
import math
import random
import struct
import subprocess
from decimal import Decimal, localcontext
from pathlib import Path
from typing import Callable

import pytest
from fmpy import extract, read_model_description

from cfmmr.components.native import NativeCores
from cfmmr.fmus.native import fmi_headers
from external import need

HERE = Path(__file__).parent
MAX_CHARS = 1023                      # CFMMR_DECIMAL_MAX
S_FMUS = ("SensorFusion", "SensorFusion_Naxle")


def _exact(x: float | Decimal) -> str:
    """The exact decimal of a double (or of a Decimal), in exponent form."""
    with localcontext() as ctx:
        ctx.prec = 1200
        return format(Decimal(x), "e")


def _midpoint(x: float) -> Decimal:
    """The exact tie between the double x >= 0 and the next one up."""
    with localcontext() as ctx:
        ctx.prec = 1200
        return (Decimal(x) + Decimal(math.nextafter(x, math.inf))) / 2


def _around(d: Decimal) -> list[str]:
    """d, and d one unit up and down in its last digit, in exponent form."""
    with localcontext() as ctx:
        ctx.prec = len(d.as_tuple().digits)
        return [format(t, "e") for t in (d, d.next_plus(), d.next_minus())]


def _subnormal(units: Decimal) -> Decimal:
    """units * 2^-1074 (the smallest subnormal), exactly."""
    with localcontext() as ctx:
        ctx.prec = 1200
        return units * Decimal(2) ** -1074


SUBNORMAL_TIES = [_exact(_subnormal(Decimal(2 ** j) - Decimal("0.5"))) for j in range(0, 53)]


def _random_double(rng: random.Random) -> float:
    while True:
        x = struct.unpack("<d", struct.pack("<Q", rng.getrandbits(63)))[0]
        if math.isfinite(x):
            return x


def _digits(rng: random.Random, n: int) -> str:
    return "".join(rng.choice("0123456789") for _ in range(n))


def conversion_texts(seed: int) -> list[str]:
    """Texts of the grammar over the whole range of doubles (the module docstring)."""
    rng = random.Random(seed)
    doubles = [5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308, 1.0, 0.1,
               1 / 3, 2.0 ** 53, 2.0 ** 53 + 2]
    doubles += [rng.uniform(0.0, 1.0) for _ in range(150)] + [2.0 ** rng.randint(-1074, 1023) for _ in range(100)]
    doubles += [abs(_random_double(rng)) for _ in range(300)]
    texts = []
    for x in doubles:
        texts += [repr(x), _exact(x)]
        if x < 1.7976931348623157e308:
            texts += _around(_midpoint(x))
            mant, exp = _exact(_midpoint(x)).split("e")
            if len(mant) > 20:                      # the tie cut short, and with a far tail
                k = rng.randint(17, min(len(mant), 900))
                texts += [mant[:k] + "e" + exp, mant[:k] + "0" * rng.randint(0, 50) + "1e" + exp]
    for k in [0, 1, 2, 3, 2 ** 52 - 1, 2 ** 51] + [rng.randrange(2 ** 52) for _ in range(100)]:
        texts += _around(_subnormal(Decimal(k) + Decimal("0.5")))
    texts += SUBNORMAL_TIES
    for _ in range(1500):                           # random digits, random exponents and shapes
        digits = _digits(rng, rng.choice([1, 2, 15, 16, 17, 18, 19, 25, 40, 100, 300, 800]))
        e = rng.randint(-360, 330)
        point = rng.randint(0, len(digits))
        shape = rng.randrange(3)
        if shape == 0:
            text = f"{digits}{rng.choice('eE')}{e:+d}"
        elif shape == 1:
            text = f"{digits[:point]}.{digits[point:]}e{e}"
        else:
            text = "0." + "0" * rng.randint(0, 40) + digits + (f"e{e}" if rng.random() < 0.5 else "")
        texts.append(rng.choice(["", "+", "-"]) + text)
    texts += ["0", "-0", "+0", ".5", "5.", "0.", "00000.5", "0001", "1e-400", "1e400", "-1e400", "1E+0",
              "0e999999999999999999", "1e-999999999999999999", "1e999999999999999999", "0.0000e-00001",
              "2.4703282292062327e-324", "2.4703282292062328e-324", "1.7976931348623158e308",
              "1.7976931348623159e308", "0." + "1" * 1021, "1" * 1023, "9" * 1023, "0." + "9" * 1021,
              "0." + "0" * 1020 + "1", "0." + "0" * 322 + "9" * 699, "0." + "0" * 323 + "9" * 698,
              "." + "0" * 700 + "1e+350", "9" * 1013 + "e+10", "9" * 309, "9" * 310, "1" + "0" * 308]
    # the largest big integers: 1017 digits at the smallest and the largest exponents they allow
    texts += ["9" * 1017 + "e-1340", "1" * 1017 + "e-1340", "1" * 1016 + "e-1339", "9" * 1017 + "e-1338",
              "9" * 1017 + "e-711", "9" * 1017 + "e-707", "1" * 1017 + "e-708", "9" * 1017 + "e-706"]
    texts += [_exact(_midpoint(1.7976931348623157e308 / 2))[:MAX_CHARS]]
    texts = [t for t in texts if len(t) <= MAX_CHARS]
    assert len(texts) > 5000
    return texts


def _bits(x: float) -> str:
    return struct.pack("<d", x).hex()


@pytest.fixture(scope="module")
def native(tmp_path_factory: pytest.TempPathFactory) -> NativeCores:
    from cfmmr.components.native import compile_library, compiler, load
    from external import missing

    if compiler() is None:
        missing("no C compiler (cc, gcc or clang) on PATH: the native cores cannot be built")
    return load(compile_library(tmp_path_factory.mktemp("native_cores")))


@pytest.mark.parametrize("seed", [1, 2])
def test_conversion_is_float_of_the_text(native: NativeCores, seed: int) -> None:
    f = native.dll.cfmmr_decimal_to_double
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_char_p, ctypes.c_size_t]
    wrong = [(t[:60], len(t), _bits(f(t.encode(), len(t))), _bits(float(t)))
             for t in conversion_texts(seed) if _bits(f(t.encode(), len(t))) != _bits(float(t))]
    assert wrong == []


def test_a_subnormal_tie_rounds_to_even() -> None:
    """The oracle itself, by hand: 1.5 * 2^-1074 lies halfway between 1 and 2
    units of 2^-1074 and goes to the even one, 2 units; 0.5 units goes to 0."""
    assert float(SUBNORMAL_TIES[1]) == 2 * 5e-324
    assert float(SUBNORMAL_TIES[0]) == 0.0


# ------------------------------------------------------------------ through the FMUs

N_LINES = 200
STRING_MAX = 255        # the longest String value an FMU takes (CF_STRING_CAP - 1, fmus/native/model.h)


def _stations(rng: random.Random) -> list[str]:
    """Station texts in [0, 1] of every shape the grammar has."""
    out = ["0", "-0", "1", "1.", "1e0", "0.5E+0", "+.25", "00.75", "2.5e-1", "1e-400", "4.9e-324"]
    for _ in range(400):
        x = rng.uniform(0.0, 1.0) * 10.0 ** -rng.choice([0, 0, 1, 5, 300, 310])
        out += [repr(x), _exact(x), *_around(_midpoint(x)), "0." + _digits(rng, rng.choice([3, 17, 20, 40]))]
    return [t for t in out if len(t) <= 60]


def fmu_lines(seed: int, n_stations: int) -> list[tuple[str, tuple[float, ...]]]:
    """N_LINES gauge_positions texts of n strictly increasing stations (the
    texts in increasing order, blanks around and between them) that fit a String
    variable, and float() of each station."""
    rng = random.Random(seed)
    pool = _stations(rng)
    lines = []
    while len(lines) < N_LINES:
        picked = {float(t): t for t in rng.sample(pool, n_stations)}
        fields = [rng.choice(["", " ", "\t"]) + picked[v] + rng.choice(["", " "]) for v in sorted(picked)]
        line = ",".join(fields) + rng.choice(["", ","])
        if len(picked) == n_stations and len(line) <= STRING_MAX:
            lines.append((line, tuple(sorted(picked))))
    return lines


@pytest.fixture(scope="module")
def hosts(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """hosts(platform) -> host_parse for linux64 (cc) or win64 (mingw-w64), built once."""
    out, built = tmp_path_factory.mktemp("host_parse"), {}
    flags = ["-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers()}", str(HERE / "host_parse.c")]

    def get(platform: str) -> Path:
        if platform not in built:
            if platform == "win64":
                cc, exe, libs = need("x86_64-w64-mingw32-gcc", "cross-compiles the win64 host"), \
                    out / "host_parse.exe", ["-static"]
            else:
                cc, exe, libs = "cc", out / "host_parse", ["-ldl"]
            subprocess.run([cc, *flags, "-o", str(exe), *libs], check=True, capture_output=True)
            built[platform] = exe
        return built[platform]

    return get


def _run_host(platform: str, host: Path, unzip: str, name: str, lines: list[str], tmp_path: Path,
              wine: tuple[str, dict[str, str]] | None) -> list[str]:
    md = read_model_description(unzip)
    vr = next(v.valueReference for v in md.modelVariables if v.name == "gauge_positions")
    stdin, stdout = tmp_path / "lines.txt", tmp_path / "states.txt"
    stdin.write_text("".join(line + "\n" for line in lines))
    cmd = [str(host), unzip, name, md.guid, str(vr)]
    if platform == "win64":
        assert wine is not None
        cmd = [wine[0], *cmd]
    # wine's helpers inherit the streams: files, not pipes
    with open(stdin, "rb") as fin, open(stdout, "wb") as fout:
        res = subprocess.run(cmd, stdin=fin, stdout=fout, stderr=subprocess.DEVNULL, timeout=600,
                             env=wine[1] if platform == "win64" and wine else None)
    out = stdout.read_text().replace("\r\n", "\n").splitlines()
    assert res.returncode == 0, out[-3:]
    return out


@pytest.mark.parametrize("platform", ["linux64", "win64"])
@pytest.mark.parametrize("name", S_FMUS)
def test_fmu_holds_float_of_every_station(name: str, platform: str, built_fmu, hosts, request,
                                          tmp_path: Path) -> None:
    wine = request.getfixturevalue("wine") if platform == "win64" else None
    fmu = built_fmu(name)
    unzip = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    assert (Path(unzip) / "binaries" / platform).is_dir()
    default = next(v.start for v in read_model_description(unzip).modelVariables if v.name == "gauge_positions")
    lines = fmu_lines(2026, len(default.split(",")))    # one station per strain input, as the default
    assert sum(len(t) > 200 for t, _ in lines) > 20      # long ones among them
    out = _run_host(platform, hosts(platform), unzip, name, [t for t, _ in lines], tmp_path, wine)
    assert len(out) == len(lines)
    missed = []
    for (text, values), got in zip(lines, out):
        kind, _, state = got.partition(" ")
        if kind != "state" or struct.pack(f"<{len(values)}d", *values) not in bytes.fromhex(state):
            missed.append((text[:80], values, got[:40]))
    assert missed == []
