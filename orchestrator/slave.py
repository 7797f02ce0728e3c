"""The small interface the master steps: `Slave`, its errors and `VariableInfo`.

`Slave` plays the role python-can's ``BusABC`` plays for CAN: the master only
talks to this interface, so an FMU (orchestrator/fmu_slave.py: `FmuSlaveBase`,
with the FMI 2.0 `FmuSlave` in orchestrator/fmi2_slave.py and the FMI 3.0
`Fmi3Slave` in orchestrator/fmi3/slave.py), the HIL gateway or a test double
is stepped the same way; orchestrator/open_slave.py picks the class for an FMU.
The calling sequence follows FMI 2.0 section 4.2.4:
instantiate -> setup(start) -> enter_initialization -> (set/get) ->
exit_initialization -> { set / do_step / get } -> terminate -> free.

Template methods with defaults, as ``BusABC.recv()`` over ``_recv_internal()``:

- `step_function()`: the fastest callable for do_step (default: the bound
  `do_step`); an FMU slave returns a closure over the raw C doStep.
- `bind()`: the master hands over fixed lists of inputs/outputs and float64
  buffers once and gets back (push, pull), zero-argument callables that move
  the values; the default goes through the name-based `set`/`get`, an FMU
  slave moves them with one C get/set call per type on pre-bound arrays.
- `close()`: terminate and free, once (a second call does nothing), like
  ``BusABC.shutdown()``.
- `reset()`: back to the state after `instantiate()` (parameters applied), for
  reusing an instance; refused (`SlaveError`) by a slave that cannot.

End of simulation by an FMU (FMI 2.0 sec. 4.2.3): when fmi2DoStep returns
fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) is true, the FMU has
ended the simulation at fmi2LastSuccessfulTime; `do_step` then raises
`SlaveTerminated` (a `SlaveError`, so a caller unaware of it still stops)
and the master ends the run normally there. A Discard without Terminated
stays a failure.
"""
from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

Value = bool | int | float | str


class SlaveError(RuntimeError):
    """An instance failed: fmi2Discard/Error/Fatal from a call, or a bad output.

    Carries the instance name, the simulation time of the failure and the
    message (which names the FMI call or the variable).
    """

    def __init__(self, instance: str, time: float | None, message: str):
        self.instance = instance
        self.time = time
        self.message = message
        where = f" at t = {time:.9g} s" if time is not None else ""
        super().__init__(f"instance {instance}{where}: {message}")


class SlaveTerminated(SlaveError):
    """fmi2DoStep returned fmi2Discard with fmi2Terminated = true: the FMU ended the
    simulation at `last_successful_time` (None if the FMU did not say)."""

    def __init__(self, instance: str, time: float | None, last_successful_time: float | None, message: str):
        self.last_successful_time = last_successful_time
        super().__init__(instance, time, message)


@dataclass(frozen=True)
class VariableInfo:
    """One scalar variable of a slave (FMI 2.0 ScalarVariable subset)."""

    name: str
    causality: str  # parameter | calculatedParameter | input | output | local | independent
    type: str  # Real | Integer | Boolean | String | Enumeration
    value_reference: int
    start: Value | None = None
    variability: str | None = None


class Slave(ABC):
    """What the master needs from one co-simulation instance."""

    name: str
    variables: dict[str, VariableInfo]
    #: output name -> inputs it depends on within a step (FMI ModelStructure
    #: ``dependencies``). An output missing from the mapping depends on all inputs.
    feedthrough: dict[str, set[str]]

    @abstractmethod
    def instantiate(self) -> None: ...

    @abstractmethod
    def setup(self, start_time: float, stop_time: float | None = None) -> None: ...

    @abstractmethod
    def enter_initialization(self) -> None: ...

    @abstractmethod
    def exit_initialization(self) -> None: ...

    @abstractmethod
    def set(self, values: Mapping[str, Value]) -> None: ...

    @abstractmethod
    def get(self, names: Sequence[str]) -> list: ...

    @abstractmethod
    def do_step(self, t: float, h: float) -> None:
        """Advance from t to t + h; raise `SlaveError` if the step is not complete."""

    @abstractmethod
    def terminate(self) -> None: ...

    @abstractmethod
    def free(self) -> None: ...

    def close(self) -> None:
        """Terminate (if it was instantiated) and free; a second call does nothing.

        `terminate` failing still frees the instance, then the error is raised."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        try:
            self.terminate()
        finally:
            self.free()

    def reset(self) -> None:
        """Back to the state right after `instantiate()`, parameters applied.

        The default refuses: a slave that can be reused overrides this."""
        raise SlaveError(self.name, None, f"{type(self).__name__} cannot be reset")

    def step_function(self) -> Callable[[float, float], None]:
        """The fastest callable for `do_step` (t, h); the master calls it every step."""
        return self.do_step

    def depends(self, output: str) -> set[str]:
        """Inputs `output` depends on within a step (all inputs if undeclared)."""
        deps = self.feedthrough.get(output)
        if deps is None:
            return {v.name for v in self.variables.values() if v.causality == "input"}
        return deps

    def bind(self, inputs: Sequence[str], in_buf: np.ndarray,
             outputs: Sequence[str], out_buf: np.ndarray) -> tuple[Callable[[], None], Callable[[], None]]:
        """Return (push, pull): push writes in_buf to `inputs`, pull reads `outputs` into out_buf.

        Buffers are float64; Integer/Boolean values travel as exact floats.
        """
        in_names = list(inputs)
        out_names = list(outputs)
        types = {n: self.variables[n].type for n in in_names}

        def push() -> None:
            vals = in_buf.tolist()
            self.set({n: (v if types[n] == "Real" else (bool(v) if types[n] == "Boolean" else int(v)))
                      for n, v in zip(in_names, vals)})

        def pull() -> None:
            if out_names:
                out_buf[:] = [float(v) for v in self.get(out_names)]

        return push, pull


def sha256(path: Path) -> str:
    """The SHA-256 of a file's content, hex (names FMUs in run.json and keys extraction)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
