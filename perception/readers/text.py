"""Delimited text: the demonstration CSV and the logs labs write.

The contract CSV (``t,x,y,z,qx,qy,qz,qw``, docs/formats.md) is read by
``core.trajectory.read_csv`` with its own messages. Anything else goes through the same table
parser with:

- the delimiter taken from the header line (comma, tab, semicolon, else whitespace); lines
  starting with ``#`` are comments;
- column names matched to the contract fields after lower-casing and dropping spaces, ``_ - .
  ( ) [ ] /`` (``ALIASES``): ``time``, ``timestamp``, ``stamp``, ``pos_x``, ``position.x``,
  ``tx``, ``quat_w``, ``orientation.w``, the ``rostopic echo -p`` names
  (``field.header.stamp``, ``field.pose.position.x``, ...), and so on; a unit suffix on the
  time (``time_ms``, ``timestamp_ns``) or position (``x_mm``) names is used;
- ``--columns t=stamp,x=px,...`` for anything else (a name, or a column number from 1);
- a rotation matrix in 9 columns ``r11 .. r33`` (row-major; ``r00 .. r22`` too) instead of a
  quaternion;
- quaternion columns named by position (``q0..q3``) need ``--quat-order``;
- a comment line just above the data with one name per column is the header (TUM's
  ``# timestamp tx ty tz qx qy qz qw``);
- no header: 8 columns are TUM's ``t x y z qx qy qz qw``, 7 are ``x y z qx qy qz qw`` and 12
  are KITTI's row-major 3x4 ``[R|t]`` (both without times: ``--sample-rate``); other layouts
  need ``--columns`` with column numbers.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.table import Table, is_number, read_table, read_text_file, split_line
from tacit.core.trajectory import COLUMNS, Trajectory, read_csv_columns
from tacit.perception.readers.base import (
    LENGTH_UNITS,
    ReadOptions,
    Samples,
    matrices_to_quat,
    reorder_quat,
)

POSITION_KEYS = ("x", "y", "z")
QUAT_KEYS = ("qx", "qy", "qz", "qw")
MATRIX_KEYS = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
KEYS = ("t", *POSITION_KEYS, *QUAT_KEYS, *MATRIX_KEYS)


def normalise(name: str) -> str:
    """``"Pos_X (mm)"`` -> ``"posxmm"``: the form names are matched in."""
    return re.sub(r"[\s_\-.()\[\]/]", "", name.strip().lower())


def _time_aliases() -> dict[str, tuple[str, bool]]:
    """normalised name -> (unit, absolute clock)."""
    out: dict[str, tuple[str, bool]] = {}
    for base in ("t", "time", "timestamp", "stamp", "ts", "sec", "secs", "seconds"):
        out[base] = ("s", False)
    for base in ("t", "time", "timestamp", "stamp"):
        for unit, spellings in {
            "s": ("s", "sec", "seconds"),
            "ms": ("ms", "msec", "milliseconds"),
            "us": ("us", "usec", "microseconds"),
            "ns": ("ns", "nsec", "nanoseconds"),
        }.items():
            for spelling in spellings:
                out[base + spelling] = (unit, False)
    for name in ("unixtime", "epoch", "epochtime", "unixtimestamp"):
        out[name] = ("epoch", True)
    # rostopic echo -p: receive time and header stamp, integer nanoseconds since the epoch
    out["%time"] = ("ns", True)
    out["fieldheaderstamp"] = ("ns", True)
    return out


TIME_ALIASES = _time_aliases()
# preference when several time columns are present: the header stamp over the receive time
TIME_PREFERENCE = ("fieldheaderstamp",)

_POSITION_PREFIXES = (
    "",
    "p",
    "pos",
    "position",
    "t",
    "trans",
    "translation",
    "poseposition",
    "fieldposeposition",
    "fieldposeposeposition",
    "fieldtransformtranslation",
    "transformtranslation",
)
_QUAT_PREFIXES = (
    "q",
    "quat",
    "quaternion",
    "orientation",
    "ori",
    "poseorientation",
    "fieldposeorientation",
    "fieldposeposeorientation",
    "fieldtransformrotation",
    "transformrotation",
)


def _position_aliases() -> dict[str, tuple[str, str | None]]:
    """normalised name -> (key, length unit stated by a suffix such as ``_mm``, or None)."""
    out: dict[str, tuple[str, str | None]] = {}
    for prefix in _POSITION_PREFIXES:
        for axis in POSITION_KEYS:
            for name in (prefix + axis, axis + prefix):  # pos_x and x_pos
                out.setdefault(name, (axis, None))
                for unit in LENGTH_UNITS:
                    out.setdefault(name + unit, (axis, unit))
    return out


POSITION_ALIASES = _position_aliases()
QUAT_ALIASES = {prefix + c: "q" + c for prefix in _QUAT_PREFIXES for c in "xyzw"}
# quaternion columns named by position: which is w is a convention, not a name
QUAT_POSITIONAL = tuple(
    tuple(f"{prefix}{k}" for k in range(start, start + 4))
    for prefix in ("q", "quat", "quaternion", "orientation")
    for start in (0, 1)
)


def _matrix_aliases() -> dict[str, str]:
    out = {}
    for prefix in ("r", "rot", "rotation", "m"):
        for i in range(3):
            for j in range(3):
                out[f"{prefix}{i + 1}{j + 1}"] = f"r{i + 1}{j + 1}"
    return out


MATRIX_ALIASES = _matrix_aliases()
MATRIX_ALIASES_0 = {  # r00 .. r22: 0-based indices
    f"{prefix}{i}{j}": f"r{i + 1}{j + 1}"
    for prefix in ("r", "rot", "rotation")
    for i in range(3)
    for j in range(3)
}

HEADERLESS = {
    8: ("t", "x", "y", "z", "qx", "qy", "qz", "qw"),  # TUM RGB-D
    7: ("x", "y", "z", "qx", "qy", "qz", "qw"),
    12: ("r11", "r12", "r13", "x", "r21", "r22", "r23", "y", "r31", "r32", "r33", "z"),  # KITTI
}


class TextReader:
    """Delimited text (module docstring)."""

    name = "delimited text"
    options = frozenset({"columns", "rate", "time_unit", "quat_order", "units"})

    def sniff(self, path: Path) -> bool:
        return path.is_file()

    def read(self, path: Path, options: ReadOptions) -> Samples | Trajectory:
        """Samples (a plain contract CSV through ``read_csv_columns``)."""
        text = read_text_file(path)
        table = read_table(path, header=None, comment="#", text=text)
        if (
            table.names is not None
            and table.delimiter == ","
            and not options.given()
            and all(c in [n.strip() for n in table.names] for c in COLUMNS)
        ):
            data, locate = read_csv_columns(path, text)
            return Samples(data[:, 0], data[:, 1:4], data[:, 4:], locate)
        if table.names is None and table.body.strip() == "":
            raise InputError("empty file: expected a header row t,x,y,z,qx,qy,qz,qw", f"{path}:1")
        if table.names is None:
            table = replace(table, names=_commented_header(text, table))
        mapping, info = _resolve(table, options)
        return _samples(table, mapping, info, options)


def _commented_header(text: str, table: Table) -> list[str] | None:
    """The names of a header written as a comment just above the data (TUM's ``# timestamp tx
    ty tz qx qy qz qw``), when it has one name per column; else None."""
    if table.first_line < 2:
        return None
    line = text.split("\n", table.first_line - 1)[table.first_line - 2].strip()
    if not line.startswith("#"):
        return None
    names = split_line(line[1:], table.delimiter)
    if len(names) != table.width or any(is_number(n) or not n for n in names):
        return None
    return names


def _resolve(table: Table, options: ReadOptions) -> tuple[dict[str, int], dict]:
    """Contract key -> 0-based column index, and what the names said (units, clocks)."""
    path = table.path
    info: dict = {"time_unit": "s", "absolute": False, "units": None, "named_quat": False}
    mapping: dict[str, int] = {}
    names = table.names
    for key, source in options.columns:
        if key not in KEYS:
            raise InputError(
                f"unknown key {key!r}: expected t, x, y, z, qx, qy, qz, qw or r11..r33",
                "--columns",
            )
        mapping[key] = _column_index(source, names, table, key)
    if names is None:
        width = table.width
        if not mapping:
            layout = HEADERLESS.get(width)
            if layout is None:
                raise InputError(
                    f"no header and {width} columns: name them by number, e.g. --columns "
                    "t=1,x=2,y=3,z=4,qx=5,qy=6,qz=7,qw=8 (see docs/formats.md)",
                    f"{path}:{table.first_line}",
                )
            mapping = {key: k for k, key in enumerate(layout)}
        return _complete(mapping, info, path, names)
    normalised = [normalise(n) for n in names]
    taken = set(mapping.values())

    def find(aliases) -> list[tuple[int, object]]:
        return [
            (k, aliases[n]) for k, n in enumerate(normalised) if n in aliases and k not in taken
        ]

    if "t" not in mapping:
        hits = find(TIME_ALIASES)
        preferred = [h for h in hits if normalised[h[0]] in TIME_PREFERENCE]
        if preferred or hits:
            k, (unit, absolute) = (preferred or hits)[0]
            mapping["t"] = k
            info["time_unit"], info["absolute"] = unit, absolute
    units = set()
    for k, (key, unit) in find(POSITION_ALIASES):
        if key not in mapping:
            mapping[key] = k
            units.add(unit)
    if len(units) == 1 and None not in units:
        info["units"] = units.pop()
        info["units_from"] = "column names " + ",".join(names[mapping[a]] for a in POSITION_KEYS)
    for k, key in find(QUAT_ALIASES):
        if key not in mapping:
            mapping[key] = k
            info["named_quat"] = True
    if not any(q in mapping for q in QUAT_KEYS):
        for group in QUAT_POSITIONAL:
            if all(n in normalised for n in group):
                if options.quat_order is None:
                    raise InputError(
                        f"columns {','.join(names[normalised.index(n)] for n in group)} do not "
                        "say which component is w: give --quat-order xyzw or wxyz",
                        f"{path}:1",
                    )
                order = options.quat_order
                for n, c in zip(group, order, strict=True):
                    mapping["q" + c] = normalised.index(n)
                info["positional_quat"] = True
                break
    if not any(q in mapping for q in QUAT_KEYS):
        aliases = MATRIX_ALIASES_0 if "r00" in normalised else MATRIX_ALIASES
        for k, key in find(aliases):
            mapping.setdefault(key, k)
    return _complete(mapping, info, path, names)


def _column_index(source: str, names: list[str] | None, table: Table, key: str) -> int:
    if source.isdigit():
        k = int(source) - 1
        width = table.width
        if not 0 <= k < width:
            raise InputError(f"{key}={source}: column numbers count from 1 to {width}", "--columns")
        return k
    if names is None:
        raise InputError(
            f"{key}={source}: the file has no header, name its columns by number (from 1)",
            "--columns",
        )
    stripped = [n.strip() for n in names]
    if source not in stripped:
        raise InputError(
            f"{key}={source}: no such column in {table.path} (it has {', '.join(stripped)})",
            "--columns",
        )
    return stripped.index(source)


def _complete(mapping: dict, info: dict, path: Path, names) -> tuple[dict[str, int], dict]:
    """Check that a full pose is mapped: position and a quaternion or a rotation matrix."""
    where = f"{path}:1"
    missing = [k for k in POSITION_KEYS if k not in mapping]
    has_quat = [k for k in QUAT_KEYS if k in mapping]
    has_matrix = [k for k in MATRIX_KEYS if k in mapping]
    if has_matrix and not has_quat:
        missing += [k for k in MATRIX_KEYS if k not in mapping]
    else:
        missing += [k for k in QUAT_KEYS if k not in mapping]
    if "t" not in mapping:
        info["no_time"] = True
    if missing:
        header = "header must contain t,x,y,z,qx,qy,qz,qw" if names is not None else "no header"
        raise InputError(
            f"missing column(s) {','.join(missing)}: {header} (common spellings are recognised, "
            f"see docs/formats.md; name others with --columns {missing[0]}=NAME)",
            where,
        )
    return mapping, info


def _samples(table: Table, mapping: dict[str, int], info: dict, options: ReadOptions) -> Samples:
    path = table.path
    names = table.names
    use_matrix = "qx" not in mapping
    keys = ["t"] if "t" in mapping else []
    keys += list(POSITION_KEYS) + (list(MATRIX_KEYS) if use_matrix else list(QUAT_KEYS))

    def label(key: str) -> str:
        return names[mapping[key]].strip() if names is not None else f"column {mapping[key] + 1}"

    data, lines = table.numbers([mapping[k] for k in keys], [label(k) for k in keys])
    if not len(data):
        raise InputError("fewer than 2 valid frames (no data rows)", str(path))
    col = {k: data[:, j] for j, k in enumerate(keys)}
    first = 1 if "t" in mapping else 0  # keys: [t], x, y, z, then the orientation columns

    def locate(k: int) -> str:
        return f"{path}:{lines[k]}"

    position = data[:, first : first + 3]
    quat_names = ",".join(label(k) for k in (MATRIX_KEYS if use_matrix else QUAT_KEYS))
    if use_matrix:
        m = np.stack([col[k] for k in MATRIX_KEYS], axis=-1).reshape(-1, 3, 3)
        quat = matrices_to_quat(m, locate, f"columns '{quat_names}'")
    else:
        quat = data[:, first + 3 : first + 7]
        if options.quat_order is not None and not info.get("positional_quat"):
            if info["named_quat"] or options.column("qx"):
                raise InputError(
                    "the quaternion columns are named (qx..qw): --quat-order is only for "
                    "columns named by position (q0..q3), headerless files and HDF5 arrays",
                    "--quat-order",
                )
            # headerless: the four columns in file order are the quaternion in that order
            quat = reorder_quat(quat, options.quat_order)
    time_unit = options.time_unit or info["time_unit"]
    return Samples(
        t=col.get("t"),
        position=position,
        quat=quat,
        locate=locate,
        time_unit=time_unit,
        units=info["units"],
        units_from=info.get("units_from", ""),
        absolute=info["absolute"] and options.time_unit is None,
        t_label=f"column '{label('t')}'" if "t" in mapping else "column 't'",
        quat_label=f"columns '{quat_names}'",
    )


READER = TextReader()
