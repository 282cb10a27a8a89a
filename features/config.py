"""Feature definitions' parameters: one section per feature kind, found by registration.

Every threshold is a default and a parameter; the contract's defaults come from
``core.defaults`` (the one table the optimiser, the judge and the command-line help read too).
Each feature kind owns its settings: a frozen dataclass in its module of ``features/kinds/``
(``FeatureKind.SETTINGS``), under the table ``FeatureKind.SECTION`` (default the kind's name;
kinds read off one segmentation share one). The two sections no single kind owns live here:
``motion`` (``v_rest``, which every kind reads) and ``truth`` (labelling only).
:class:`DetectionConfig` holds one settings object per section (:func:`sections`: ``motion``,
the kinds' in ``ORDER``, ``truth``).

``DetectionConfig.load(path)`` reads a TOML or YAML file whose top-level tables are the section
names (e.g. ``[speed_below] threshold = 0.05``); ``with_overrides`` applies command-line flags.
The same settings define the ground truth (``features.truth``) and parameterise the detectors,
so both share one definition.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import FrozenInstanceError, asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from tacit.core import defaults
from tacit.core.errors import InputError
from tacit.core.fileio import parse_yaml


@dataclass(frozen=True)
class MotionConfig:
    v_rest: float = defaults.V_REST  # [m/s] below this linear speed the object is not moving


@dataclass(frozen=True)
class TruthConfig:
    optional_margin: float = 0.15  # [1] truth within 15 % of a threshold is optional


def sections() -> dict[str, type]:
    """Section name -> its settings dataclass, in the config file's order: ``motion``, every
    registered feature kind's (``FeatureKind.SECTION``, in ``ORDER``; kinds that share a
    section share its class), then ``truth``."""
    from tacit.features.kind import registry

    out: dict[str, type] = {"motion": MotionConfig}
    for kind in registry().values():
        if kind.SETTINGS is None:
            continue
        known = out.setdefault(kind.section, kind.SETTINGS)
        if known is not kind.SETTINGS:
            raise TypeError(
                f"feature kind {kind.kind!r} gives section {kind.section!r} the settings "
                f"{kind.SETTINGS.__name__}, another kind {known.__name__}"
            )
    out["truth"] = TruthConfig
    return out


class DetectionConfig:
    """All detector parameters: one frozen settings dataclass per section (:func:`sections`),
    an attribute each (``config.speed_below.threshold``). Attribute names are the config-file
    table names. Immutable, as its sections are: :meth:`replace` gives a changed copy."""

    def __init__(self, **given: Any) -> None:
        known = sections()
        for name in given:
            if name not in known:
                raise TypeError(f"DetectionConfig has no section {name!r}")
        self.__dict__.update({n: given[n] if n in given else cls() for n, cls in known.items()})

    def __setattr__(self, name: str, value: Any) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return vars(self) == vars(other)

    def __hash__(self) -> int:
        return hash(tuple(vars(self).items()))

    def __repr__(self) -> str:
        inside = ", ".join(f"{name}={value!r}" for name, value in vars(self).items())
        return f"{type(self).__qualname__}({inside})"

    def replace(self, **changes: Any) -> DetectionConfig:
        """A copy with the sections ``changes`` (name -> settings object) in place."""
        return DetectionConfig(**{**vars(self), **changes})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: asdict(value) for name, value in vars(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "config") -> DetectionConfig:
        """Build from nested tables; unknown tables or keys and wrong types are ``InputError``."""
        if not isinstance(data, dict):
            raise InputError("expected a table of detector settings", where)
        base = cls()
        updates = {}
        known = sections()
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
        return base.replace(**updates)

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
