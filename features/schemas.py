"""JSON Schema validation of the features file and the task spec (docs/formats.md).

The schemas ship in the package (``features/schemas/*.schema.json``, draft 2020-12).
``validate_features`` and ``validate_spec`` raise ``InputError`` naming the file and the JSON path
of the FIRST offence in document order, and what was expected there, e.g.::

    spec.json: $.constraints[2].tolerance: expected number, got "abc"

A misspelt key is reported as that unknown key, with the allowed key it resembles::

    spec.json: $.constraints[0].positon: unknown field for kind 'waypoint': did you mean
    'position'? expected one of id, kind, ...

After the schema, a few checks that a schema cannot express: finite numbers, unique ids,
``t_start <= t_end``, a feature's ``parent`` naming a phase of the same file, spec times within
``[0, duration]``, non-zero vectors and quaternions of sensible norm, and each constraint kind's
own checks (``Constraint.validate``: a surface-contact path increasing in time inside its
interval).
"""

from __future__ import annotations

import json
import math
import re
from functools import cache
from importlib import resources
from typing import Any

from tacit.core.errors import InputError
from tacit.core.pose import check_quaternion
from tacit.features.checks import TIME_SLACK, check_nonzero, show_value

SCHEMA_FILES = {"features": "features.schema.json", "spec": "spec.schema.json"}


@cache
def load_schema(name: str) -> dict[str, Any]:
    """The schema ``name`` (``"features"`` or ``"spec"``) as a dict.

    The spec's is composed from the constraint kinds' fragments (``features.constraints``), the
    features file's from the feature kinds' (``features.kinds``); the shipped
    ``*.schema.json`` files are those compositions, written out (a test checks they agree)."""
    if name == "spec":
        from tacit.features.constraints import spec_schema

        return spec_schema()
    from tacit.features.kinds import features_schema

    return features_schema()


def shipped_schema(name: str) -> dict[str, Any]:
    """The schema file ``features/schemas/<name>.schema.json`` as shipped in the package."""
    folder = resources.files("tacit.features").joinpath("schemas")
    text = folder.joinpath(SCHEMA_FILES[name]).read_text("utf-8")
    return json.loads(text)


@cache
def _validator(name: str):
    from jsonschema import Draft202012Validator

    # the schemas ship with the package and tests check them against the metaschema
    # (tests/test_schemas.py); checking them again in every process costs 0.1 s per command
    return Draft202012Validator(load_schema(name))


def validate_features(doc: Any, where: str = "features") -> None:
    """Check a features document (docs/formats.md); ``InputError`` at the first offence."""
    _validate("features", doc, where)
    _features_consistent(doc, where)


def check_features(doc: Any, where: str = "features") -> None:
    """The check of a features document that tacit writes itself: what a reader relies on,
    in a fraction of the time the full schema validation takes.

    The top-level fields, every feature's common fields and the fields its kind requires (read
    off the features schema, composed from the kinds, so that a new kind is checked here too),
    their JSON types, finite numbers, then the checks beyond the schema of
    ``validate_features``. Reading a file (``read_features``) and the tests validate against the
    full schema."""
    _check_finite(doc, "$", where)
    rules = _feature_rules()
    if not isinstance(doc, dict):
        raise InputError("expected a JSON object", where)
    for key in rules["top"]:
        if key not in doc:
            raise InputError(f"missing field {key!r}", f"{where}: $")
    if doc["format"] != rules["format"] or doc["version"] != rules["version"]:
        raise InputError(
            f"expected format {rules['format']!r} version {rules['version']}", f"{where}: $"
        )
    if not isinstance(doc["features"], list) or not isinstance(doc.get("surfaces", []), list):
        raise InputError("expected lists of features and surfaces", f"{where}: $")
    for i, feature in enumerate(doc["features"]):
        path = f"{where}: $.features[{i}]"
        if not isinstance(feature, dict):
            raise InputError("expected an object", path)
        kind = feature.get("kind")
        if kind not in rules["kinds"]:
            raise InputError(f"unknown kind {kind!r}", f"{path}.kind")
        for key in rules["feature"] + rules["kinds"][kind]:
            if key not in feature:
                raise InputError(f"missing field {key!r} for kind {kind!r}", path)
        _check_types(feature, path)
    for i, surface in enumerate(doc.get("surfaces", [])):
        path = f"{where}: $.surfaces[{i}]"
        if not isinstance(surface, dict) or any(k not in surface for k in rules["surface"]):
            raise InputError(f"expected an object with {', '.join(rules['surface'])}", path)
    _features_consistent(doc, where)


def _check_types(feature: dict, path: str) -> None:
    """The JSON types of a feature's common fields."""
    number = (int, float)
    if not isinstance(feature["id"], str) or not feature["id"]:
        raise InputError(f"expected a non-empty string, got {feature['id']!r}", f"{path}.id")
    for key in ("t_start", "t_end", "score"):
        value = feature.get(key, 0.0)
        if isinstance(value, bool) or not isinstance(value, number):
            raise InputError(f"expected number, got {show_value(value)}", f"{path}.{key}")
    if feature["approved"] not in (True, False, None):
        raise InputError(f"expected true, false or null, got {feature['approved']!r}", path)


@cache
def _feature_rules() -> dict[str, Any]:
    """What ``check_features`` checks, read once from the features schema: the required
    top-level, feature and surface fields, and each kind's required fields."""
    schema = load_schema("features")
    feature = schema["$defs"]["feature"]
    kinds: dict[str, list[str]] = {kind: [] for kind in feature["properties"]["kind"]["enum"]}
    for rule in feature.get("allOf", []):
        const = rule.get("if", {}).get("properties", {}).get("kind", {}).get("const")
        if const in kinds:
            kinds[const] += list(rule.get("then", {}).get("required", []))
    return {
        "top": list(schema["required"]),
        "format": schema["properties"]["format"]["const"],
        "version": schema["properties"]["version"]["const"],
        "feature": list(feature["required"]),
        "kinds": kinds,
        "surface": list(schema["$defs"]["surface"]["required"]),
    }


def _features_consistent(doc: dict, where: str) -> None:
    """The checks of a features document beyond the schema (ids, intervals, vectors)."""
    seen: dict[str, int] = {}
    for i, feature in enumerate(doc["features"]):
        path = f"$.features[{i}]"
        _check_id(feature["id"], seen, i, f"{path}.id", "$.features", where)
        _check_interval(feature, path, where)
        for key in ("direction", "axis"):
            if key in feature:
                check_nonzero(feature[key], f"{path}.{key}", where)
        if "orientation" in feature:
            _check_quaternion(feature["orientation"], f"{path}.orientation", where)
    for i, surface in enumerate(doc.get("surfaces", [])):
        check_nonzero(surface["normal"], f"$.surfaces[{i}].normal", where)
    _check_parents(doc["features"], where)


def validate_spec(doc: Any, where: str = "spec") -> None:
    """Check a task spec (docs/formats.md); ``InputError`` at the first offence."""
    from tacit.features.constraints import KINDS as kinds

    _validate("spec", doc, where)
    duration = doc["duration"]
    for name in ("start", "goal"):
        _check_quaternion(doc[name]["orientation"], f"$.{name}.orientation", where)
    seen: dict[str, int] = {}
    for i, c in enumerate(doc["constraints"]):
        path = f"$.constraints[{i}]"
        _check_id(c["id"], seen, i, f"{path}.id", "$.constraints", where)
        _check_interval(c, path, where)
        if c["t_end"] > duration + TIME_SLACK:
            raise InputError(
                f"expected a time within the duration ({duration:g} s), got {c['t_end']!r}",
                f"{where}: {path}.t_end",
            )
        for key in ("direction", "axis"):
            if key in c:
                check_nonzero(c[key], f"{path}.{key}", where)
        if "orientation" in c:
            _check_quaternion(c["orientation"], f"{path}.orientation", where)
        kinds[c["kind"]].validate(c, path, where)  # the kind's own checks


# ----- schema errors -----------------------------------------------------------------------
def _validate(name: str, doc: Any, where: str) -> None:
    _check_finite(doc, "$", where)
    errors = list(_validator(name).iter_errors(doc))
    if not errors:
        return
    # a misspelt key ("positon") is an unknown key that looks like an allowed one: it comes
    # first, before the "missing position" it also causes
    misspelt = [err for err in errors if _misspelt(err)]
    # an object whose kind-specific part fails also reports its valid fields as "unevaluated":
    # those reports are only trusted when nothing else is wrong
    first = min(
        misspelt or errors,
        key=lambda err: (err.validator == "unevaluatedProperties", _document_order(doc, err)),
    )
    path, message = _describe(first)
    raise InputError(message, f"{where}: {path}")


def _document_order(doc: Any, err) -> tuple:
    """Sort key: positions of the error's path in the document (keys in file order)."""
    key: list[int] = []
    node = doc
    for part in err.absolute_path:
        if isinstance(node, dict):
            keys = list(node)
            key.append(keys.index(part) if part in keys else len(keys))
        else:
            key.append(int(part))
        node = node[part]
    extra = _extra_names(err)
    if err.validator == "required" and isinstance(node, dict):
        key.append(len(node))  # a missing field comes after the fields that are there
    elif extra and isinstance(node, dict):
        key.append(min(list(node).index(n) for n in extra if n in node))
    # the deepest offence inside one place first; then the schema's own order
    return (*key, -len(err.absolute_schema_path))


def _json_path(parts) -> str:
    out = "$"
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        elif re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", str(part)):
            out += f".{part}"
        else:
            out += f"[{json.dumps(part)}]"
    return out


_TYPE_WORDS = {
    "number": "number",
    "integer": "integer",
    "string": "string",
    "boolean": "boolean (true/false)",
    "null": "null",
    "array": "list",
    "object": "object",
}


def _extra_names(err) -> list[str]:
    if err.validator not in ("additionalProperties", "unevaluatedProperties"):
        return []
    return re.findall(r"'([^']*)'", err.message.split("(", 1)[-1])


def _allowed_keys(err) -> list[str]:
    """Keys the failing object schema allows (for constraints: those of its kind)."""
    schema, instance = err.schema, err.instance
    keys = list(schema.get("properties", {}))
    for sub in schema.get("allOf", []):
        cond = sub.get("if", {}).get("properties", {}).get("kind", {})
        if isinstance(instance, dict) and cond.get("const") == instance.get("kind"):
            keys += list(sub.get("then", {}).get("properties", {}))
    return keys


def _unknown_names(err) -> list[str]:
    """The keys an additional/unevaluated-properties error names that its schema does not allow
    (an unevaluated report also lists allowed keys when the kind's part failed)."""
    keys = _allowed_keys(err)
    return [n for n in _extra_names(err) if n not in keys]


def _suggestion(name: str, allowed: list[str]) -> str | None:
    """The allowed key ``name`` is probably a misspelling of, or None."""
    import difflib

    close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.75)
    return close[0] if close else None


def _misspelt(err) -> bool:
    if err.validator == "required":
        return _misspelling_of_missing(err) is not None
    return any(_suggestion(n, _allowed_keys(err)) for n in _unknown_names(err))


def _misspelling_of_missing(err) -> str | None:
    """For a missing required field: a key of the object that looks like it (the features
    file allows extra keys, so "positon" there is no error by itself), or None."""
    missing = re.match(r"'([^']*)'", err.message)
    if not missing or not isinstance(err.instance, dict):
        return None
    known = set(err.schema.get("properties", {}))
    extra = [k for k in err.instance if k not in known and isinstance(k, str)]
    for key in extra:
        if _suggestion(key, [missing.group(1)]):
            return key
    return None


def _describe(err) -> tuple[str, str]:
    """(JSON path, message) for one ``jsonschema`` error, in the user's terms."""
    parts = list(err.absolute_path)
    value, schema, kind = err.instance, err.schema, err.validator
    got = show_value(value)
    if kind == "type":
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        return _json_path(
            parts
        ), f"expected {' or '.join(_TYPE_WORDS[t] for t in types)}, got {got}"
    if kind == "required":
        missing = re.match(r"'([^']*)'", err.message)
        name = missing.group(1) if missing else err.message
        what = f" (needed by kind {value['kind']!r})" if isinstance(value.get("kind"), str) else ""
        typo = _misspelling_of_missing(err)
        if typo is not None:
            kind = value.get("kind")
            needs = f"kind {kind!r} requires" if isinstance(kind, str) else "required:"
            return (
                _json_path([*parts, typo]),
                f"unknown field: did you mean {name!r}? ({needs} {name!r})",
            )
        return _json_path([*parts, name]), f"missing required field{what}"
    if kind in ("additionalProperties", "unevaluatedProperties"):
        keys = _allowed_keys(err)
        names = _unknown_names(err) or _extra_names(err)
        # the misspelt one first: it explains the missing field
        names.sort(key=lambda n: _suggestion(n, keys) is None)
        allowed = ", ".join(keys)
        what = f" for kind {value['kind']!r}" if isinstance(value.get("kind"), str) else ""
        guess = _suggestion(names[0], keys) if names else None
        hint = f"did you mean {guess!r}? " if guess else ""
        return (
            _json_path([*parts, names[0]] if names else parts),
            f"unknown field{what}: {hint}expected one of {allowed}",
        )
    if kind == "const":
        return _json_path(parts), f"expected {show_value(err.validator_value)}, got {got}"
    if kind == "enum":
        options = ", ".join(show_value(v) for v in err.validator_value)
        return _json_path(parts), f"expected one of {options}, got {got}"
    if kind in ("minItems", "maxItems"):
        lo, hi = schema.get("minItems"), schema.get("maxItems")
        want = (
            f"exactly {lo}"
            if lo == hi
            else (f"at least {lo}" if kind == "minItems" else f"at most {hi}")
        )
        item = "numbers" if schema.get("items", {}).get("type") == "number" else "items"
        return _json_path(parts), f"expected {want} {item}, got {len(value)}"
    if kind == "minimum":
        return _json_path(parts), f"expected a number >= {err.validator_value}, got {got}"
    if kind == "exclusiveMinimum":
        return _json_path(parts), f"expected a number > {err.validator_value}, got {got}"
    if kind == "minLength":
        return _json_path(parts), f"expected a non-empty string, got {got}"
    return _json_path(parts), err.message


# ----- checks beyond the schema -----------------------------------------------------------
def _check_finite(node: Any, path: str, where: str) -> None:
    """NaN and infinity are not JSON; Python's reader lets them through, so refuse them here."""
    if isinstance(node, float) and not math.isfinite(node):
        raise InputError(f"expected a finite number, got {node!r}", f"{where}: {path}")
    if isinstance(node, dict):
        for key, value in node.items():
            _check_finite(value, _json_path_join(path, key), where)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            _check_finite(value, f"{path}[{i}]", where)


def _json_path_join(path: str, key: str) -> str:
    return path + _json_path([key])[1:]


def _check_id(value: str, seen: dict[str, int], i: int, path: str, array: str, where: str):
    if value in seen:
        raise InputError(
            f"duplicate id {value!r} (also at {array}[{seen[value]}]): ids must be unique",
            f"{where}: {path}",
        )
    seen[value] = i


def _check_interval(item: dict, path: str, where: str) -> None:
    if item["t_end"] < item["t_start"] - TIME_SLACK:
        raise InputError(
            f"expected a time >= t_start ({item['t_start']!r}), got {item['t_end']!r}",
            f"{where}: {path}.t_end",
        )


def _check_parents(features: list[dict], where: str) -> None:
    """A ``parent`` names a phase of the same file: an existing feature without a parent."""
    top = {f["id"]: f.get("parent") for f in features}
    for i, feature in enumerate(features):
        parent = feature.get("parent")
        if parent is None:
            continue
        path = f"{where}: $.features[{i}].parent"
        if parent not in top:
            raise InputError(f"expected the id of a feature in this file, got {parent!r}", path)
        if top[parent] is not None:
            raise InputError(
                f"expected a phase (a feature without a parent), got {parent!r}, itself a detail "
                f"of {top[parent]!r}",
                path,
            )


def _check_quaternion(quat: list[float], path: str, where: str) -> None:
    check_quaternion(quat, f"{where}: {path}")
