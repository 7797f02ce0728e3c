"""Shared fixtures: a clean CAN environment (no can.rc, no CAN_* variables, HOME in
a temporary folder, hil-can.md 11 'test hygiene') and gateway configurations on a
unique ``virtual`` channel per test."""
from __future__ import annotations

import itertools
import os
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "hil" / "examples"
_counter = itertools.count()


@pytest.fixture(autouse=True)
def clean_can_env(monkeypatch, tmp_path):
    import can
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    for key in list(os.environ):
        if key.startswith("CAN_"):
            monkeypatch.delenv(key)
    saved = dict(can.rc)
    can.rc.clear()
    yield
    can.rc.clear()
    can.rc.update(saved)


def config_text(profile: str = "odrive", replace: dict[str, str] | None = None, channel: str | None = None) -> str:
    name = {"odrive": "odrive_virtual.toml", "cia402": "cia402_virtual.toml"}[profile]
    text = (EXAMPLES / name).read_text()
    channel = channel or f"test-{os.getpid()}-{next(_counter)}"
    text = text.replace('channel = "cfmmr-hil"', f'channel = "{channel}"')
    for old, new in (replace or {}).items():
        if old not in text:
            raise AssertionError(f"{old!r} not in {name}")
        text = text.replace(old, new, 1)
    return text


@pytest.fixture
def make_cfg(tmp_path):
    from hil.config import load_gateway_config

    def make(profile: str = "odrive", replace: dict[str, str] | None = None, **kw):
        path = tmp_path / f"gw-{next(_counter)}.toml"
        path.write_text(config_text(profile, replace, **kw))
        return load_gateway_config(path)
    return make


@pytest.fixture
def harness(make_cfg):
    """harness(profile, replace=..., **Harness kwargs) -> a started lockstep Harness (closed after)."""
    from hil.emulator.harness import Harness
    from hil.emulator.plant import WheelPlant

    made = []

    def make(profile: str = "odrive", replace: dict[str, str] | None = None, start: bool = True, **kw):
        cfg = make_cfg(profile, replace)
        h = Harness(cfg, kw.pop("plant", None) or WheelPlant(), faulty=kw.pop("faulty", True), **kw)
        made.append(h)
        if start:
            h.start()
        return h
    yield make
    for h in made:
        h.close()
