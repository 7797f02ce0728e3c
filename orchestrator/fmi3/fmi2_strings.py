"""FMI 2.0 String inputs and outputs on the master's bus, so that a String
connects across versions (FMI 3.0 String <-> FMI 2.0 String) and is recorded.

`orchestrator.fmi2_slave.FmuSlave.bind` moves numbers only; `FmuSlaveStrings`
(chosen by `orchestrator.open_slave.open_slave` for FMI 2.0 FMUs that have String inputs
or outputs) binds the numeric variables through it unchanged and moves the
String ones as interned tokens (`orchestrator.fmi3.opaque`) with
fmi2SetString / fmi2GetString.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from ..fmi2_slave import FmuSlave
from .opaque import VALUES


class FmuSlaveStrings(FmuSlave):
    """An FMI 2.0 co-simulation FMU whose String variables can be connected and recorded."""

    def bind(self, inputs: Sequence[str], in_buf: np.ndarray,
             outputs: Sequence[str], out_buf: np.ndarray) -> tuple[Callable[[], None], Callable[[], None]]:
        def split(names: Sequence[str]) -> tuple[list[int], list[int]]:
            strings = [i for i, n in enumerate(names) if self._var(n).type == "String"]
            return [i for i in range(len(names)) if i not in set(strings)], strings

        num_in, str_in = split(inputs)
        num_out, str_out = split(outputs)
        if not str_in and not str_out:
            return super().bind(inputs, in_buf, outputs, out_buf)
        nin_buf, nout_buf = np.zeros(len(num_in)), np.zeros(len(num_out))
        push_n, pull_n = super().bind([inputs[i] for i in num_in], nin_buf, [outputs[i] for i in num_out], nout_buf)
        ix_in, ix_out = np.array(num_in, dtype=np.intp), np.array(num_out, dtype=np.intp)
        in_names = [(inputs[i], i) for i in str_in]
        out_names = [outputs[i] for i in str_out]

        def push() -> None:
            if num_in:
                np.take(in_buf, ix_in, out=nin_buf)
                push_n()
            self.set({n: VALUES.value(float(in_buf[i]), False) for n, i in in_names})

        def pull() -> None:
            if num_out:
                pull_n()
                out_buf[ix_out] = nout_buf
            if out_names:
                for i, v in zip(str_out, self.get(out_names)):
                    out_buf[i] = VALUES.token(v)

        return push, pull
