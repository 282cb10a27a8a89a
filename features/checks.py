"""Small checks of a JSON document's values shared by the schemas' consistency checks
(``features.schemas``) and the constraint kinds' own (``features.constraints``), and the
JSON Schema definitions the features file and the task spec share."""

from __future__ import annotations

import json
import math
from typing import Any

from tacit.core.errors import InputError

TIME_SLACK = 1e-6  # [s] rounding slack when comparing times

# JSON Schema $defs both documents use (the features file and the task spec)
SCHEMA_DEFS: dict[str, Any] = {
    "nonnegative": {"type": "number", "minimum": 0},
    "positive": {"type": "number", "exclusiveMinimum": 0},
    "vector3": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "quaternion": {
        "type": "array",
        "items": {"type": "number"},
        "minItems": 4,
        "maxItems": 4,
        "description": "unit quaternion (qx, qy, qz, qw)",
    },
}


def show_value(value: Any) -> str:
    """A short rendering of a JSON value for messages."""
    text = json.dumps(value)
    if len(text) <= 40:
        return text
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    return text[:37] + "..."


def norm(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values))


def check_nonzero(vector: list[float], path: str, where: str) -> None:
    if norm(vector) < 1e-9:
        raise InputError(
            f"expected a non-zero direction, got {show_value(vector)}", f"{where}: {path}"
        )
