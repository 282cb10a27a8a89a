"""The task spec: the latent task representation that ``compile`` writes and ``reconstruct`` reads.

Format (docs/formats.md, JSON Schema ``features/schemas/spec.schema.json``)::

    {"format": "tacit.spec", "version": 1, "duration": s,
     "start": {"position": [x, y, z], "orientation": [qx, qy, qz, qw]}, "goal": {...},
     "constraints": [{"id", "kind", "t_start", "t_end", "source", <the kind's fields>}, ...]}

World frame, z up; metres, seconds, radians; quaternions unit, scalar last. Times are seconds
from the start of the demonstration, ``0 <= t_start <= t_end <= duration``; ``source`` lists the
feature ids a constraint came from. Each constraint kind is one module of
``features.constraints`` (its frozen dataclass, schema fragment, compile rules, optimiser rows,
judge and drawing); ``KINDS`` maps the kind name to the class. Vectors are tuples of floats so
that a spec is immutable and hashable. The kinds' fields are in each module's docstring and in
docs/formats.md (Task spec).

Optional fields that are ``None`` are left out of the file. ``save_spec`` then ``load_spec`` then
``save_spec`` writes the same bytes (JSON, or YAML for ``.yaml``/``.yml``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacit.core.errors import InputError
from tacit.core.fileio import atomic_open, read_json, read_yaml
from tacit.features.constraints import (
    KINDS,
    AngularVelocity,
    AxisHold,
    ConstantSpeed,
    Constraint,
    Direction,
    OrientationHold,
    Plane,
    Shaking,
    SpeedLimit,
    SurfaceContact,
    Waypoint,
)
from tacit.features.constraints.base import Quat, Vec3, floats, unit_floats
from tacit.features.schemas import validate_spec

__all__ = [
    "FORMAT",
    "KINDS",
    "VERSION",
    "AngularVelocity",
    "AxisHold",
    "ConstantSpeed",
    "Constraint",
    "Direction",
    "OrientationHold",
    "Plane",
    "Shaking",
    "SpecPose",
    "SpeedLimit",
    "SurfaceContact",
    "TaskSpec",
    "Waypoint",
    "load_spec",
    "save_spec",
]

FORMAT = "tacit.spec"
VERSION = 1


# ----- poses -------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpecPose:
    """An object2world pose: ``position`` (3) [m], ``orientation`` (qx, qy, qz, qw)."""

    position: Vec3
    orientation: Quat

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", floats(self.position))
        object.__setattr__(self, "orientation", unit_floats(self.orientation))

    @classmethod
    def from_dict(cls, data: dict) -> SpecPose:
        return cls(data["position"], data["orientation"])

    def to_dict(self) -> dict:
        return {"position": list(self.position), "orientation": list(self.orientation)}


# ----- the spec ----------------------------------------------------------------------------
@dataclass(frozen=True)
class TaskSpec:
    """``duration`` [s], ``start``/``goal`` poses and the constraints, in file order."""

    duration: float
    start: SpecPose
    goal: SpecPose
    constraints: tuple[Constraint, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", float(self.duration))
        object.__setattr__(self, "constraints", tuple(self.constraints))

    def of_kind(self, kind: str | type[Constraint]) -> list[Constraint]:
        """The constraints of one kind (name or class), in file order."""
        name = kind if isinstance(kind, str) else kind.kind
        if name not in KINDS:
            raise KeyError(f"unknown constraint kind {name!r}")
        return [c for c in self.constraints if c.kind == name]

    def by_id(self, cid: str) -> Constraint:
        for c in self.constraints:
            if c.id == cid:
                return c
        raise KeyError(cid)

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "duration": self.duration,
            "start": self.start.to_dict(),
            "goal": self.goal.to_dict(),
            "constraints": [c.to_dict() for c in self.constraints],
        }

    @classmethod
    def from_dict(cls, doc: Any, where: str = "spec") -> TaskSpec:
        """Validate ``doc`` against the schema (``InputError`` with its JSON path), then build."""
        validate_spec(doc, where)
        return cls(
            duration=float(doc["duration"]),
            start=SpecPose.from_dict(doc["start"]),
            goal=SpecPose.from_dict(doc["goal"]),
            constraints=tuple(Constraint.from_dict(c) for c in doc["constraints"]),
        )


# ----- files -------------------------------------------------------------------------------
def _is_yaml(path: Path) -> bool:
    return path.suffix.lower() in (".yaml", ".yml")


def load_spec(path: str | os.PathLike) -> TaskSpec:
    """Read and validate a spec file: YAML for ``.yaml``/``.yml``, JSON otherwise."""
    path = Path(path)
    if _is_yaml(path):
        doc = read_yaml(path)
    else:
        doc = read_json(path)
    return TaskSpec.from_dict(doc, str(path))


def save_spec(spec: TaskSpec, path: str | os.PathLike) -> None:
    """Validate and write ``spec`` atomically: YAML for ``.yaml``/``.yml``, JSON otherwise."""
    path = Path(path)
    doc = spec.to_dict()
    validate_spec(doc, str(path))
    text = dump_yaml(doc) if _is_yaml(path) else dump_json(doc)
    with atomic_open(path, "w", encoding="utf-8") as handle:
        handle.write(text)


def dump_json(doc: Any) -> str:
    """Indented JSON with lists of numbers on one line (paths stay one sample per line)."""
    return _json_lines(doc, 0) + "\n"


def _json_lines(node: Any, depth: int) -> str:
    pad, inner = "  " * depth, "  " * (depth + 1)
    if isinstance(node, dict):
        if not node:
            return "{}"
        items = [f"{inner}{json.dumps(k)}: {_json_lines(v, depth + 1)}" for k, v in node.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(node, list):
        if all(isinstance(v, int | float | str | bool) or v is None for v in node):
            return "[" + ", ".join(json.dumps(v) for v in node) + "]"
        items = [inner + _json_lines(v, depth + 1) for v in node]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(node, allow_nan=False)


def _yaml_dumper():
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    def float_repr(dumper, value: float):
        # repr round-trips exactly; YAML 1.1 wants a dot in the mantissa and a signed exponent
        text = repr(value)
        if "e" in text:
            mantissa, exponent = text.split("e")
            if "." not in mantissa:
                mantissa += ".0"
            if exponent[0] not in "+-":
                exponent = "+" + exponent
            text = f"{mantissa}e{exponent}"
        elif "." not in text:
            text += ".0"
        return dumper.represent_scalar("tag:yaml.org,2002:float", text)

    def list_repr(dumper, value: list):
        flow = all(isinstance(v, int | float | str) and not isinstance(v, bool) for v in value)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flow)

    Dumper.add_representer(float, float_repr)
    Dumper.add_representer(list, list_repr)
    return Dumper


def dump_yaml(doc: Any) -> str:
    """Block-style YAML, keys in document order, lists of numbers or ids in flow style."""
    import yaml

    return yaml.dump(
        doc, Dumper=_yaml_dumper(), sort_keys=False, default_flow_style=False, width=100
    )


# ----- drawing -------------------------------------------------------------------------------
def drawable(
    spec: TaskSpec | dict | str | os.PathLike | None,
) -> tuple[list[Constraint], dict[str, tuple[float, float, float]]]:
    """The constraints of a spec and its start/goal positions, for what draws them (viewer,
    plots): a ``TaskSpec`` or a spec file as it is (validated), a dict as far as it goes (a
    hand-made ``{"constraints": [...]}`` is drawn too; missing ids and times default to the
    list index and 0). A constraint of an unknown kind is an ``InputError``."""
    if spec is None:
        return [], {}
    if isinstance(spec, str | os.PathLike):
        spec = load_spec(spec)
    if isinstance(spec, TaskSpec):
        ends = {"start": spec.start.position, "goal": spec.goal.position}
        return list(spec.constraints), ends
    from dataclasses import fields

    out = []
    for i, c in enumerate(spec.get("constraints", [])):
        cls = KINDS.get(str(c.get("kind")))
        if cls is None:
            known = ", ".join(KINDS)
            raise InputError(
                f"unknown constraint kind {c.get('kind')!r}: expected one of {known}",
                f"$.constraints[{i}]",
            )
        names = {f.name for f in fields(cls)}
        values = {"id": str(c.get("id", i)), "t_start": 0.0, "t_end": 0.0}
        values.update({k: v for k, v in c.items() if k in names})
        out.append(cls(**values))
    ends = {
        key: tuple(float(v) for v in spec[key]["position"])
        for key in ("start", "goal")
        if isinstance(spec.get(key), dict) and "position" in spec[key]
    }
    return out, ends
