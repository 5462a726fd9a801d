"""Scanner models of the 3D simulation, read from TOML: the presets and a user's own file.

The presets live in ``scanners.toml`` beside this module (each figure with its source); a
user's file has the same layout. :func:`load_scanner` takes a preset name or a path.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal

from .._errors import InvalidConfigError

__all__ = ["PRESETS_FILE", "ScannerModel", "load_scanner", "preset_names"]

#: The presets shipped with the package.
PRESETS_FILE = "scanners.toml"


@dataclass(frozen=True, kw_only=True)
class ScannerModel:
    """A laser scanner and its mount (keys and units: ``scanners.toml``).

    Raises
    ------
    InvalidConfigError
        A value out of its range, named in the message.
    """

    name: str
    kind: Literal["rotating", "profile"]
    channels: int
    fov_min_deg: float
    fov_max_deg: float
    rotation_hz: float
    pulse_rate_hz: float
    range_min_m: float
    range_max_m: float
    noise_m: float
    mount_height_m: float
    tilt_deg: float

    def __post_init__(self) -> None:
        checks = (
            (
                self.kind in ("rotating", "profile"),
                f"kind must be 'rotating' or 'profile', got {self.kind!r}",
            ),
            (self.channels >= 1, f"channels must be >= 1, got {self.channels}"),
            (
                self.kind == "rotating" or self.channels == 1,
                f"a profile scanner has channels = 1, got {self.channels}",
            ),
            (self.pulse_rate_hz > 0, f"pulse_rate_hz must be > 0, got {self.pulse_rate_hz}"),
            (self.rotation_hz > 0, f"rotation_hz must be > 0, got {self.rotation_hz}"),
            (self.range_min_m >= 0, f"range_min_m must be >= 0, got {self.range_min_m}"),
            (
                self.range_max_m > self.range_min_m,
                f"range_max_m ({self.range_max_m}) must be larger than range_min_m "
                f"({self.range_min_m})",
            ),
            (self.noise_m >= 0, f"noise_m must be >= 0, got {self.noise_m}"),
            (self.mount_height_m > 0, f"mount_height_m must be > 0, got {self.mount_height_m}"),
            (
                self.fov_min_deg <= self.fov_max_deg,
                f"fov_min_deg ({self.fov_min_deg}) must not exceed fov_max_deg "
                f"({self.fov_max_deg})",
            ),
            (-90 < self.tilt_deg < 90, f"tilt_deg must be in (-90, 90), got {self.tilt_deg}"),
        )
        failed = [message for ok, message in checks if not ok]
        if failed:
            raise InvalidConfigError(f"scanner {self.name!r}: {failed[0]}")

    def with_mount_height(self, height: float | None) -> ScannerModel:
        """The same scanner on another mount (``None``: unchanged)."""
        return self if height is None else dataclasses.replace(self, mount_height_m=height)


_FIELDS = [f.name for f in dataclasses.fields(ScannerModel) if f.name != "name"]


def _read(text: str, where: str) -> dict[str, dict[str, object]]:
    try:
        tables = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidConfigError(f"{where} is not valid TOML: {exc}") from None
    return {k: v for k, v in tables.items() if isinstance(v, dict)}


def _presets() -> dict[str, dict[str, object]]:
    text = resources.files(__package__).joinpath(PRESETS_FILE).read_text(encoding="utf-8")
    return _read(text, PRESETS_FILE)


def preset_names() -> list[str]:
    """Names of the shipped presets."""
    return sorted(_presets())


def load_scanner(name_or_path: str | Path) -> ScannerModel:
    """A preset by name, or the only (or named ``FILE.toml:NAME``) scanner of a TOML file.

    Raises
    ------
    InvalidConfigError
        An unknown preset, an unreadable file, invalid TOML, a missing key or a value out of its
        range: one line naming it and the fix.
    """
    text = str(name_or_path)
    if not text.endswith(".toml") and ".toml:" not in text:
        presets = _presets()
        if text not in presets:
            raise InvalidConfigError(
                f"unknown scanner {text!r}; choose one of {', '.join(sorted(presets))} "
                "or give a FILE.toml"
            )
        return _model(text, presets[text], PRESETS_FILE)
    path, _, wanted = text.partition(".toml:")
    path = path if text.endswith(".toml") and not wanted else path + ".toml"
    try:
        tables = _read(Path(path).read_text(encoding="utf-8"), path)
    except OSError as exc:
        raise InvalidConfigError(f"cannot read scanner file {path}: {exc.strerror}") from None
    if not tables:
        raise InvalidConfigError(
            f"{path} holds no [scanner] table; see {PRESETS_FILE} for the layout"
        )
    if not wanted:
        if len(tables) > 1:
            raise InvalidConfigError(
                f"{path} holds {len(tables)} scanners ({', '.join(tables)}); "
                f"pick one as {path}:NAME"
            )
        wanted = next(iter(tables))
    if wanted not in tables:
        raise InvalidConfigError(f"{path} holds no scanner {wanted!r} ({', '.join(tables)})")
    return _model(wanted, tables[wanted], path)


def _model(name: str, table: dict[str, object], where: str) -> ScannerModel:
    missing = [key for key in _FIELDS if key not in table]
    unknown = [key for key in table if key not in _FIELDS]
    if missing or unknown:
        problem = (
            f"misses {', '.join(missing)}" if missing else f"has unknown keys {', '.join(unknown)}"
        )
        raise InvalidConfigError(f"scanner {name!r} in {where} {problem}; see {PRESETS_FILE}")
    try:
        return ScannerModel(name=name, **table)  # type: ignore[arg-type]
    except TypeError as exc:
        raise InvalidConfigError(f"scanner {name!r} in {where}: {exc}") from None
