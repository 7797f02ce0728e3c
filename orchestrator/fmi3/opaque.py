"""String and Binary values on the master's float64 bus, as interned tokens.

The bus (orchestrator/master.py) holds one float64 per scalar. A String or
Binary value is published as a token: the index of the value in a
process-wide table where every distinct value is stored once (`VALUES`), an
integer, exact as a float64 and never NaN (so the master's finiteness check
stays valid). A consumer (an FMI 3.0 or FMI 2.0 input) turns the token back
into the value; the recorder keeps tokens and `decode_columns` turns them into
the values when the results are written. Token 0 is the empty value (``""`` /
``b""``), so a slot never written decodes to the FMI default start value.

The table grows by one entry per distinct value seen, so a signal that takes a
new value at every step costs one entry per step (as many as the recorder's
rows); interning keeps repeated values free.
"""
from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np

#: types carried as tokens
OPAQUE_TYPES = ("String", "Binary")


class Interner:
    """Distinct values <-> integer tokens (0 = the empty value)."""

    def __init__(self) -> None:
        self._values: list[str | bytes | None] = [None]
        self._tokens: dict[str | bytes, int] = {}

    def token(self, value: str | bytes) -> float:
        if not value:
            return 0.0
        t = self._tokens.get(value)
        if t is None:
            t = self._tokens[value] = len(self._values)
            self._values.append(value)
        return float(t)

    def value(self, token: float, binary: bool) -> str | bytes:
        if token != token or token < 0 or token >= len(self._values) or token != int(token):
            raise ValueError(f"{token!r} is not a {'Binary' if binary else 'String'} token")
        v = self._values[int(token)]
        if v is None:
            return b"" if binary else ""
        if isinstance(v, bytes) != binary:
            raise ValueError(f"token {int(token)} holds a {'Binary' if isinstance(v, bytes) else 'String'} value")
        return v


VALUES = Interner()


def text_of(value: str | bytes) -> str:
    """How a value appears in the time series: a String as is, a Binary as lowercase hex."""
    return value.hex() if isinstance(value, bytes) else value


def decode_columns(columns: Mapping[str, np.ndarray], types: Mapping[str, str]) -> dict[str, np.ndarray]:
    """The recorded columns with String/Binary tokens replaced by their values
    (object arrays of str; Binary as hex text); other columns unchanged."""
    out = dict(columns)
    for name, t in types.items():
        if t in OPAQUE_TYPES and name in out:
            binary = t == "Binary"
            out[name] = np.array([text_of(VALUES.value(float(x), binary)) for x in np.asarray(out[name]).tolist()],
                                 dtype=object)
    return out


def opaque_columns(columns: Sequence[str], type_of) -> dict[str, str]:
    """{column: "String" | "Binary"} for the recorded columns of those types."""
    out = {}
    for c in columns:
        t = type_of(c)
        if t in OPAQUE_TYPES:
            out[c] = t
    return out


def text_decoder(slaves: Mapping[str, Any]) -> Callable[[str, np.ndarray], list[str]]:
    """decode(column, tokens) -> texts for the results file's String/Binary columns
    (recorder.ParquetSink writes a chunk at a time); `slaves` by instance name."""
    def decode(column: str, tokens: np.ndarray) -> list[str]:
        inst, _, var = column.partition(".")
        v = slaves[inst].variables[var]
        binary = v.type == "Binary"
        assert v.type in OPAQUE_TYPES
        return [text_of(VALUES.value(float(x), binary)) for x in tokens.tolist()]
    return decode
