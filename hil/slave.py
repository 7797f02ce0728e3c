"""The gateway as an orchestrator ``Slave``: it takes the replaced instance's
place (``Master(scenario, slaves={"plant": GatewaySlave(...)})``).

Variables:
* inputs: the plant torque inputs the scenario connects (``axle1.tau_left`` ...),
  bound to the axes by their ``torque_port`` (``D1.tau_left`` -> its connection);
* outputs: the encoder angles bound by ``position_port`` (``axle1.theta_left`` ...)
  = the last valid decoded feedback, held when invalid (never zeroed);
  ``strain1..N`` (``seg<k>.strain1..N`` on an N-axle plant): from ``[[signal]]`` entries when ``gateway.strain = "signals"``,
  otherwise held at their start values (the scenario still runs; S then sees a
  straight frame -- documented in docs/hardware.md);
* diagnostics: ``<axis>.tau_applied``, ``<axis>.saturated``, ``<axis>.valid``,
  ``<axis>.age``, ``gw_mode``;
* emulation only: ``ground_truth`` outputs (x_R, ... of the emulated plant) so a
  run against emulated drives can be scored like a co-simulation.

Step semantics: the loop calls ``gateway.poll()`` before ``master.step()``; in
``do_step`` the torques set for this tick go through the safety chain and onto
the bus. Outputs do not depend on inputs within a step (no feedthrough): the
feedback is what arrived before the tick (one-cycle transport delay).
"""
from __future__ import annotations

import math
import re
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..orchestrator.slave import Slave, SlaveError, VariableInfo

from .config import GatewayConfig, GatewayConfigError, PortBinding
from .gateway import Gateway
from ..orchestrator.problems import Problem


#: the plant's strain outputs: strain<i> (two axles), seg<k>.strain<i> (N axles)
_STRAIN = re.compile(r"(seg\d+\.)?strain\d+$")


class GatewaySlave(Slave):
    def __init__(self, gateway: Gateway, scenario: Any, bindings: Sequence[PortBinding],
                 ground_truth: Callable[[], Mapping[str, float]] | None = None,
                 start_values: Mapping[str, float] | None = None):
        cfg: GatewayConfig = gateway.cfg
        self.name = cfg.replaces
        self.gateway = gateway
        self._truth = ground_truth
        starts = dict(start_values or {})
        vr = 0
        self.variables: dict[str, VariableInfo] = {}
        self._in_axis: dict[str, int] = {}
        self._out_src: dict[str, Callable[[], float]] = {}

        def add(name: str, causality: str, typ: str, start: Any, src: Callable[[], float] | None = None) -> None:
            nonlocal vr
            self.variables[name] = VariableInfo(name, causality, typ, vr, start)
            vr += 1
            if src is not None:
                self._out_src[name] = src

        for b in bindings:
            i = gateway.axis_index(b.axis)
            if b.torque_input:
                add(b.torque_input, "input", "Real", 0.0)
                self._in_axis[b.torque_input] = i
            if b.position_output:
                p = gateway.profiles[i]
                add(b.position_output, "output", "Real", float(starts.get(b.position_output, 0.0)),
                    self._theta_source(p, float(starts.get(b.position_output, 0.0))))
        connected = {c.src_var for c in scenario.connections if c.src == self.name}
        missing = []
        for var in sorted(connected - set(self.variables)):
            if _STRAIN.match(var):
                start = float(starts.get(var, 0.0))
                if cfg.strain == "signals":
                    add(var, "output", "Real", start, lambda v=var, s=start: gateway.strain_value(v, s))
                else:
                    add(var, "output", "Real", start, lambda s=start: s)
            elif ground_truth is not None:
                add(var, "output", "Real", float(starts.get(var, 0.0)), lambda v=var: float(ground_truth()[v]))
            else:
                missing.append(var)
        if missing:
            raise GatewayConfigError([Problem(
                "error", f"the scenario connects {self.name}.{v}, which the gateway cannot provide", cfg.source,
                None, "axis", "map it with an axis' position_port or drop the connection") for v in missing])
        for b in bindings:
            i = gateway.axis_index(b.axis)
            add(f"{b.axis}.tau_applied", "output", "Real", 0.0, lambda i=i: gateway.tau_applied[i])
            add(f"{b.axis}.saturated", "output", "Boolean", False, lambda i=i: float(gateway.saturated[i]))
            add(f"{b.axis}.valid", "output", "Boolean", False, lambda i=i: float(gateway.valid[i]))
            add(f"{b.axis}.age", "output", "Real", 0.0,
                lambda i=i: gateway.age[i] if math.isfinite(gateway.age[i]) else -1.0)
        add("gw_mode", "output", "Integer", 0, lambda: float(gateway.mode))
        if ground_truth is not None:
            for var in ground_truth():
                if var not in self.variables and not _STRAIN.match(var):
                    add(var, "output", "Real", 0.0, lambda v=var: float(ground_truth()[v]))
        self.feedthrough = {n: set() for n, v in self.variables.items() if v.causality == "output"}
        self._time = 0.0

    @staticmethod
    def _theta_source(p: Any, start: float) -> Callable[[], float]:
        def src() -> float:
            q = p.state.q
            return q if math.isfinite(q) else start
        return src

    # -- Slave -----------------------------------------------------------------------
    def instantiate(self) -> None:
        pass

    def setup(self, start_time: float, stop_time: float | None = None) -> None:
        self._time = start_time

    def enter_initialization(self) -> None:
        pass

    def exit_initialization(self) -> None:
        pass

    def set(self, values: Mapping[str, Any]) -> None:
        for name, v in values.items():
            i = self._in_axis.get(name)
            if i is None:
                raise SlaveError(self.name, self._time, f"{name!r} is not a gateway input")
            self.gateway.tau_cmd[i] = float(v)

    def get(self, names: Sequence[str]) -> list:
        try:
            return [self._out_src[n]() for n in names]
        except KeyError as e:
            raise SlaveError(self.name, self._time, f"{e.args[0]!r} is not a gateway output") from None

    def bind(self, inputs: Sequence[str], in_buf: np.ndarray, outputs: Sequence[str], out_buf: np.ndarray):
        idx = [self._in_axis[n] for n in inputs]
        srcs = [self._out_src[n] for n in outputs]
        cmd = self.gateway.tau_cmd
        pairs = list(enumerate(idx))
        outs = list(enumerate(srcs))

        def push() -> None:
            for k, i in pairs:
                cmd[i] = float(in_buf[k])

        def pull() -> None:
            for k, s in outs:
                out_buf[k] = s()

        return push, pull

    def do_step(self, t: float, h: float) -> None:
        self._time = t
        self.gateway.write()

    def terminate(self) -> None:
        pass

    def free(self) -> None:
        pass
