"""Plants behind the emulated drives.

* :class:`WheelPlant`: four free wheels ("no ground", bench-like), per wheel
  J dw/dt = tau - b w (docs/hil-can.md 9.1), integrated exactly over each step
  (torque held): fast and closed-form, for fault tests and benchmarks.
* :class:`CfmmrPlantAdapter`: the project's PyBullet plant (``plant.CfmmrPlant``,
  core API of docs/core-api.md) -- the same model the co-simulation uses, so the
  SIL <-> HIL-sim equivalence test compares like with like. Its number of axles
  is the highest ``axle<j>`` the ports name (two for the four-wheel gateway files,
  N for a scenario of N axles: the N-module plant of docs/plant.md, "N modules").

Both expose ``axes``, ``torque`` (wheel-side N.m per axis, written by the drives),
``theta`` / ``omega`` (wheel rad, rad/s) and ``extra`` (e.g. strain outputs).
"""
from __future__ import annotations

import math
import re
from typing import Any, Mapping, Sequence

from ...components.parameters import DEFAULT
from ..config import WHEELS

# Axis name -> the plant's contract names (docs/interfaces.md; axle 1 = front, left = +y).
WHEEL_PORTS: dict[str, tuple[str, str]] = {
    "wheel_fl": ("axle1.tau_left", "axle1.theta_left"),
    "wheel_fr": ("axle1.tau_right", "axle1.theta_right"),
    "wheel_rl": ("axle2.tau_left", "axle2.theta_left"),
    "wheel_rr": ("axle2.tau_right", "axle2.theta_right"),
}


_AXLE = re.compile(r"axle(\d+)\.")


def axle_count(ports: Mapping[str, tuple[str | None, str | None]]) -> int:
    """The plant's number of axles for ``ports`` (axis -> (tau input, theta output)):
    the highest ``axle<j>`` they name, at least two (``CfmmrPlant``'s smallest)."""
    found = [int(m.group(1)) for pair in ports.values() for name in pair if name
             for m in [_AXLE.match(name)] if m]
    return max([2, *found])


class WheelPlant:
    def __init__(self, axes: Sequence[str] = WHEELS, *, inertia: float = DEFAULT.inertia.J_w,
                 damping: float = 2e-3, encoder_cpr: int | None = None):
        if inertia <= 0 or damping < 0:
            raise ValueError(f"WheelPlant needs inertia > 0 and damping >= 0, got {inertia}, {damping}")
        self.axes = list(axes)
        self.J, self.b = inertia, damping
        self.cpr = encoder_cpr
        self.torque = {a: 0.0 for a in self.axes}
        self._theta = {a: 0.0 for a in self.axes}
        self.omega = {a: 0.0 for a in self.axes}
        self.theta = dict(self._theta)
        self.extra: dict[str, float] = {}
        self.time = 0.0

    def step(self, dt: float) -> None:
        for a in self.axes:
            tau, w0 = self.torque[a], self.omega[a]
            if self.b > 0:
                # Exact solution with tau held: w -> tau/b with time constant J/b.
                w_inf = tau / self.b
                k = self.b / self.J
                e = math.exp(-k * dt)
                w1 = w_inf + (w0 - w_inf) * e
                dq = w_inf * dt + (w0 - w_inf) * (1.0 - e) / k
            else:
                w1 = w0 + tau / self.J * dt
                dq = w0 * dt + 0.5 * tau / self.J * dt * dt
            self.omega[a] = w1
            self._theta[a] += dq
            q = self._theta[a]
            if self.cpr:
                q = math.floor(q * self.cpr / (2 * math.pi)) * 2 * math.pi / self.cpr
            self.theta[a] = q
        self.time += dt


class CfmmrPlantAdapter:
    """``plant.CfmmrPlant`` stepped by the drives; ``ports`` maps axis -> (tau input, theta output).
    Without a ``core``, the plant is built from ``parameters`` with ``n_axles`` =
    :func:`axle_count` of the ports unless the parameters give it."""

    def __init__(self, core: Any = None, *, ports: Mapping[str, tuple[str, str]] = WHEEL_PORTS, **parameters: Any):
        if core is None:
            from ...plant import CfmmrPlant
            n = axle_count(ports)
            if n != 2:      # two axles: the constructor's default, the four-wheel rig's plant as it always was
                parameters.setdefault("n_axles", n)
            core = CfmmrPlant(**parameters)
        self.core = core
        self.ports = dict(ports)
        self.axes = list(self.ports)
        self.torque = {a: 0.0 for a in self.axes}
        out = core.outputs()
        self.theta = {a: float(out[self.ports[a][1]]) for a in self.axes}
        self.omega = {a: 0.0 for a in self.axes}
        self.extra: dict[str, float] = dict(out)
        self._inputs = {self.ports[a][0]: 0.0 for a in self.axes}
        self.time = 0.0

    def step(self, dt: float) -> None:
        for a in self.axes:
            self._inputs[self.ports[a][0]] = self.torque[a]
        out = self.core.step(dt, self._inputs)
        for a in self.axes:
            q = float(out[self.ports[a][1]])
            self.omega[a] = (q - self.theta[a]) / dt
            self.theta[a] = q
        self.extra = out
        self.time += dt
