"""Scanner models as data: the shipped presets, a user's TOML, and the errors that name the fix."""

from __future__ import annotations

from pathlib import Path

import pytest

from osm_kls import InvalidConfigError
from osm_kls.simulate.scanners import load_scanner, preset_names

USER = """
[robot]
kind = "profile"
channels = 1
fov_min_deg = -180.0
fov_max_deg = 180.0
rotation_hz = 50.0
pulse_rate_hz = 100000.0
range_min_m = 0.2
range_max_m = 30.0
noise_m = 0.01
mount_height_m = 0.5
tilt_deg = 10.0
"""


def test_the_presets_are_the_vlp16_class_and_a_profile_scanner():
    assert preset_names() == ["profile", "vlp16"]
    vlp = load_scanner("vlp16")
    assert (vlp.kind, vlp.channels, vlp.fov_min_deg, vlp.fov_max_deg) == ("rotating", 16, -15, 15)
    assert (vlp.rotation_hz, vlp.pulse_rate_hz, vlp.mount_height_m) == (10, 300_000, 1.8)
    assert load_scanner("profile").kind == "profile"


def test_a_users_toml_loads_by_path_and_by_name_and_takes_another_mount(tmp_path: Path):
    path = tmp_path / "mine.toml"
    path.write_text(USER)
    robot = load_scanner(path)
    assert (robot.name, robot.mount_height_m, robot.tilt_deg) == ("robot", 0.5, 10.0)
    assert load_scanner(f"{path}:robot") == robot
    assert robot.with_mount_height(1.2).mount_height_m == 1.2


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("range_max_m = 30.0", "range_max_m"),
        ("pulse_rate_hz = 100000.0", "pulse_rate_hz must be > 0"),
        ("noise_m = 0.01", "noise_m must be >= 0"),
        ("tilt_deg = 10.0", "misses tilt_deg"),
    ],
)
def test_a_bad_value_or_a_missing_key_is_named(tmp_path: Path, change: str, message: str):
    key = change.split(" = ", maxsplit=1)[0]
    replacement = "" if "misses" in message else f"{key} = -1.0"
    path = tmp_path / "bad.toml"
    path.write_text(USER.replace(change, replacement))
    with pytest.raises(InvalidConfigError, match=message):
        load_scanner(path)
