"""Feature definitions' parameters: one typed config per detector, defaults from docs/formats.md.

Every threshold is a default and a parameter; the contract's defaults come from
``core.defaults`` (the one table the optimiser, the judge and the command-line help read too).
``DetectionConfig.load(path)`` reads a TOML or YAML file whose top-level tables are the detector
names below (e.g. ``[speed_below] threshold = 0.05``); ``with_overrides`` applies command-line
flags. The same dataclasses define the
ground truth (``features.truth``) and parameterise the detectors, so both share one definition.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from tacit.core import defaults
from tacit.core.errors import InputError
from tacit.core.fileio import parse_yaml


@dataclass(frozen=True)
class MotionConfig:
    v_rest: float = defaults.V_REST  # [m/s] below this linear speed the object is not moving


@dataclass(frozen=True)
class IntermediaryPointConfig:
    min_dwell: float = defaults.MIN_DWELL  # [s] shortest halt that counts
    min_separation: float = defaults.MIN_SEPARATION  # [m] halts closer than this, adjacent, are one


@dataclass(frozen=True)
class SurfaceProximityConfig:
    d_max: float = defaults.D_MAX  # [m] largest distance above the plane
    behind: float = 0.005  # [m] tolerated distance behind the plane (sensor noise)
    margin: float = 0.02  # [m] margin around the surface extent
    min_duration: float = 0.5  # [s]
    # surfaces inferred from the motion (``tacit detect --infer-surfaces``; the contract is
    # silent): the object slides within this of one plane (or 3 smoothed-noise sigmas) ...
    infer_distance: float = 0.003  # [m]
    infer_spread: float = 0.01  # [m] ... over stretches spanning this (rms) in both directions


@dataclass(frozen=True)
class SpeedBelowConfig:
    threshold: float = defaults.SPEED_BELOW  # [m/s]
    min_duration: float = 1.0  # [s]


@dataclass(frozen=True)
class ConstantSpeedConfig:
    tolerance: float = defaults.CONSTANT_SPEED_TOLERANCE  # [1] relative band around the mean
    min_duration: float = 1.5  # [s]


@dataclass(frozen=True)
class ConstantAngularVelocityConfig:
    axis_tolerance: float = defaults.AXIS_TOLERANCE  # [rad] angle to the mean axis
    rate_tolerance: float = defaults.RATE_TOLERANCE  # [1] relative band around the mean rate
    min_rate: float = defaults.MIN_RATE  # [rad/s] smallest mean rate
    min_duration: float = 1.5  # [s]


@dataclass(frozen=True)
class AccelerationConfig:
    min_acceleration: float = 0.1  # [m/s^2] smallest mean rate of speed change
    min_duration: float = 0.3  # [s]


@dataclass(frozen=True)
class ConstantDirectionConfig:
    tolerance: float = defaults.DIRECTION_TOLERANCE  # [rad] angle to the mean direction
    min_duration: float = 0.6  # [s]


@dataclass(frozen=True)
class ShakingConfig:
    reversal_angle: float = math.radians(120.0)  # [rad] a turn sharper than this is a reversal
    min_reversals: int = 4  # [1]
    min_frequency: float = defaults.SHAKE_MIN_FREQUENCY  # [Hz]
    max_frequency: float = defaults.SHAKE_MAX_FREQUENCY  # [Hz]
    min_amplitude: float = defaults.SHAKE_MIN_AMPLITUDE  # [m]
    min_duration: float = 1.0  # [s]


@dataclass(frozen=True)
class OrientationHoldConfig:
    tolerance: float = defaults.ORIENTATION_TOLERANCE  # [rad] angle to the mean orientation
    min_duration: float = 2.0  # [s]
    min_travel: float = 0.05  # [m] the object must travel at least this far meanwhile


@dataclass(frozen=True)
class AxisHoldConfig:
    tolerance: float = math.radians(15.0)  # [rad] cone about the interval's mean direction
    min_duration: float = 2.0  # [s]
    min_travel: float = 0.05  # [m] the object must travel at least this far meanwhile
    # world "up" [unit vector, world frame]: where the orientation is held so that every axis
    # stays in the cone, the held axis reported is the one pointing up ("keep it upright");
    # (0, 0, 0): no preference, always the axis that varies least. The contract's world is z up.
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class TruthConfig:
    optional_margin: float = 0.15  # [1] truth within 15 % of a threshold is optional


@dataclass(frozen=True)
class DetectionConfig:
    """All detector parameters. Field names are the config-file table names."""

    motion: MotionConfig = field(default_factory=MotionConfig)
    intermediary_point: IntermediaryPointConfig = field(default_factory=IntermediaryPointConfig)
    surface_proximity: SurfaceProximityConfig = field(default_factory=SurfaceProximityConfig)
    speed_below: SpeedBelowConfig = field(default_factory=SpeedBelowConfig)
    constant_speed: ConstantSpeedConfig = field(default_factory=ConstantSpeedConfig)
    constant_angular_velocity: ConstantAngularVelocityConfig = field(
        default_factory=ConstantAngularVelocityConfig
    )
    acceleration: AccelerationConfig = field(default_factory=AccelerationConfig)
    constant_direction: ConstantDirectionConfig = field(default_factory=ConstantDirectionConfig)
    shaking: ShakingConfig = field(default_factory=ShakingConfig)
    orientation_hold: OrientationHoldConfig = field(default_factory=OrientationHoldConfig)
    axis_hold: AxisHoldConfig = field(default_factory=AxisHoldConfig)
    truth: TruthConfig = field(default_factory=TruthConfig)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "config") -> DetectionConfig:
        """Build from nested tables; unknown tables or keys and wrong types are ``InputError``."""
        if not isinstance(data, dict):
            raise InputError("expected a table of detector settings", where)
        base = cls()
        updates = {}
        known = {f.name: f for f in fields(cls)}
        for name, table in data.items():
            if name not in known:
                raise InputError(
                    f"unknown section '{name}': expected one of {', '.join(known)}", where
                )
            section = getattr(base, name)
            if not isinstance(table, dict):
                raise InputError(f"section '{name}': expected a table of settings", where)
            sub = {f.name: f for f in fields(section)}
            values = {}
            for key, value in table.items():
                if key not in sub:
                    raise InputError(
                        f"'{name}.{key}' is not a setting: expected one of {', '.join(sub)}",
                        where,
                    )
                default = getattr(section, key)
                if isinstance(default, tuple):  # a vector setting (axis_hold.up)
                    values[key] = _vector(value, len(default), f"{name}.{key}", where)
                    continue
                integer = isinstance(default, int)
                ok = isinstance(value, int if integer else int | float)
                if isinstance(value, bool) or not ok or not math.isfinite(value) or value < 0:
                    want = "integer" if integer else "number"
                    raise InputError(
                        f"'{name}.{key}': expected a non-negative {want}, got {value!r}", where
                    )
                values[key] = type(default)(value)
            updates[name] = replace(section, **values)
        return replace(base, **updates)

    @classmethod
    def load(cls, path: str | os.PathLike) -> DetectionConfig:
        """Read a TOML (``.toml``) or YAML (``.yaml``/``.yml``) config file."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise InputError(f"cannot read config ({err.strerror})", str(path)) from err
        if path.suffix.lower() in (".yaml", ".yml"):
            data = parse_yaml(text, str(path)) or {}
        else:
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError as err:
                raise InputError(f"not a valid config file ({err})", str(path)) from err
        return cls.from_dict(data, str(path))

    def with_overrides(self, **overrides: float | None) -> DetectionConfig:
        """Apply ``section__key=value`` overrides (None values are ignored)."""
        data: dict[str, dict[str, Any]] = {}
        for key, value in overrides.items():
            if value is None:
                continue
            section, name = key.split("__", 1)
            data.setdefault(section, {})[name] = value
        if not data:
            return self
        merged = self.to_dict()
        for section, table in data.items():
            merged[section].update(table)
        return DetectionConfig.from_dict(merged, "command line")


def _vector(value: Any, n: int, name: str, where: str) -> tuple[float, ...]:
    """A setting of ``n`` finite numbers (any sign), e.g. ``up = [0, 0, 1]``."""
    ok = isinstance(value, list | tuple) and len(value) == n
    ok = ok and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
    )
    if not ok:
        raise InputError(f"'{name}': expected a list of {n} numbers, got {value!r}", where)
    return tuple(float(v) for v in value)
