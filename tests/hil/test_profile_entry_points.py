"""A site-specific drive profile lives in a package of its own: the test writes a tiny
wheel (a profile module and a `cfmmr.drive_profile` entry point, plus one entry point
that is broken), pip-installs it into a folder of its own (offline: --no-index
--no-deps), and a fresh Python with that folder on its path selects the profile in a
gateway file and drives it on a virtual CAN bus through the gateway. cfmmr's source
is not touched; its own profiles come from its entry points just the same."""
from __future__ import annotations

import base64
import hashlib
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DIST, VERSION = "cfmmr-site-tiny", "0.1"

PROFILE = '''
"""A drive of this site: torque float32 [device units] at 0x120 + node, position
float32 [rad] at 0x1A0 + node, no heartbeat."""
import struct
from dataclasses import dataclass

import can

from cfmmr.hil.profiles.base import DriveProfile


@dataclass(frozen=True)
class SiteTinySettings:
    scale: float = 1.0             # device torque units per motor N.m


class SiteTinyProfile(DriveProfile):
    profile = "sitetiny"
    section = "sitetiny"
    Settings = SiteTinySettings
    node_ids = range(1, 16)
    has_heartbeat = False

    @classmethod
    def can_ids(cls, axis, cfg=None, report=None, path=()):
        return {0x120 + axis.node_id, 0x1A0 + axis.node_id}

    def __init__(self, axis, cfg, tx, shared):
        super().__init__(axis, cfg, tx, shared)
        self.settings = axis.settings_as(SiteTinySettings)
        self.msg = can.Message(arbitration_id=0x120 + axis.node_id, data=bytearray(4), is_extended_id=False)

    def rx_ids(self):
        return {0x1A0 + self.axis.node_id}

    def on_frame(self, msg, now):
        (q,) = struct.unpack("<f", bytes(msg.data[:4]))
        self.accept_feedback(q, 0.0, (q,), now)

    def startup_begin(self, now, verify):
        pass

    def startup_step(self, now):
        self.write(0.0, now)
        return self.state.fb_count > 0

    def write(self, tau_motor, now):
        struct.pack_into("<f", self.msg.data, 0, tau_motor * self.settings.scale)
        self.tx(self.msg)

    def estop(self, now):
        self.write(0.0, now)

    def disarm(self, now):
        self.write(0.0, now)

    def drive_fault(self, now):
        return None
'''

ENTRY_POINTS = """[cfmmr.drive_profile]
sitetiny = site_tiny.profile:SiteTinyProfile
sitebroken = site_tiny.missing:SiteBrokenProfile
"""

GATEWAY = """
[gateway]
period_s = 0.01

[bus.main]
interface = "virtual"
channel = "CHANNEL"

[[axis]]
name = "wheel_fl"
profile = "PROFILE"
node_id = 3
gear_ratio = 2.0
torque_limit_nm = 1.0
torque_slew_nm_per_s = 1000.0
sitetiny.scale = 4.0
"""

# Runs in a fresh interpreter that finds the installed package on PYTHONPATH.
DRIVE = r'''
import json, sys
from pathlib import Path
from cfmmr.hil.config import GatewayConfigError, load_gateway_config
from cfmmr.hil.profiles.base import installed_profiles
from tests.hil.conftest import drive_one_setpoint

folder, channel = Path(sys.argv[1]), sys.argv[2]
out = {"installed": {n: ep.dist.name for n, ep in installed_profiles().items()}}
mode, out["q"], out["frames"], out["applied"] = drive_one_setpoint(
    load_gateway_config(folder / "gw_sitetiny.toml"), channel, 0x1A3, q=0.5, tau_wheel=0.2)
out["mode"] = mode.name
for name in ("nosuchdrive", "sitebroken"):
    try:
        load_gateway_config(folder / f"gw_{name}.toml")
        out[name] = None
    except GatewayConfigError as exc:
        out[name] = [str(p) for p in exc.problems if p.severity == "error"]
print(json.dumps(out))
'''


def _record_line(arc: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{arc},sha256={digest},{len(data)}"


def write_wheel(folder: Path) -> Path:
    """A pure-Python wheel as the packaging spec lays it out (no build backend needed)."""
    info = f"{DIST.replace('-', '_')}-{VERSION}.dist-info"
    files = {
        "site_tiny/__init__.py": b'"""A site-specific drive profile for cfmmr (a test package)."""\n',
        "site_tiny/profile.py": textwrap.dedent(PROFILE).encode(),
        f"{info}/METADATA": f"Metadata-Version: 2.1\nName: {DIST}\nVersion: {VERSION}\n".encode(),
        f"{info}/WHEEL": b"Wheel-Version: 1.0\nGenerator: tests\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        f"{info}/entry_points.txt": ENTRY_POINTS.encode(),
    }
    record = [_record_line(arc, data) for arc, data in files.items()] + [f"{info}/RECORD,,"]
    files[f"{info}/RECORD"] = ("\n".join(record) + "\n").encode()
    wheel = folder / f"{DIST.replace('-', '_')}-{VERSION}-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        for arc, data in files.items():
            z.writestr(arc, data)
    return wheel


def test_an_installed_profile_package_is_driven_through_the_gateway(tmp_path):
    wheel = write_wheel(tmp_path)
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-index", "--no-deps",
                    "--disable-pip-version-check", "--target", str(site), str(wheel)], check=True)
    assert (site / "site_tiny" / "profile.py").is_file()
    channel = f"sitetiny-{os.getpid()}-{id(tmp_path)}"
    for name in ("sitetiny", "nosuchdrive", "sitebroken"):
        text = GATEWAY.replace("CHANNEL", channel).replace("PROFILE", name)
        if name != "sitetiny":
            text = text.replace("sitetiny.scale = 4.0\n", "")
        (tmp_path / f"gw_{name}.toml").write_text(text)
    # the installed package and this checkout (for tests.hil.conftest) on the path
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", DRIVE, str(tmp_path), channel],
                          capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)

    # cfmmr's own profiles are entry points of its distribution, beside the site's
    assert out["installed"] == {"cia402": "cfmmr", "dbc": "cfmmr", "odrive_cansimple": "cfmmr",
                                "sitebroken": DIST, "sitetiny": DIST}
    # started against the "device" (it answers every cycle with 0.5 rad), then one setpoint:
    # wheel 0.2 N.m -> motor 0.1 N.m (gear 2) -> device units x 4 (sitetiny.scale) = 0.4
    assert out["mode"] == "ACTIVE" and out["q"] == 0.5
    assert [cid for cid, _ in out["frames"]] == [0x123]
    assert abs(out["frames"][0][1] - 0.4) < 1e-7 and abs(out["applied"] - 0.2) < 1e-12

    # an unknown name lists what is installed; a broken entry point names its package
    (unknown,) = out["nosuchdrive"]
    assert "axis[0].profile: unknown profile 'nosuchdrive'" in unknown
    assert "installed: cia402, dbc, odrive_cansimple, sitebroken, sitetiny" in unknown
    (broken,) = out["sitebroken"]
    assert "axis[0].profile: drive profile 'sitebroken'" in broken
    assert f"'site_tiny.missing:SiteBrokenProfile' of package {DIST} {VERSION}" in broken
    assert "ModuleNotFoundError" in broken and "fix or uninstall that package" in broken
