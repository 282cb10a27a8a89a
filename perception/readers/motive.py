"""OptiTrack Motive CSV exports (format versions 1.2x).

Layout, as Motive writes it: line 1 holds ``key,value`` pairs (``Format Version``, ``Take
Name``, ``Export Frame Rate``, ``Rotation Type``, ``Length Units``, ``Coordinate Space``, ...),
then a blank line, then header rows: the asset type per column (``Rigid Body``, ``Rigid Body
Marker``, ``Marker``, ``Bone``), its name, its ID, (a ``Parent`` row in newer versions), the
field (``Rotation``, ``Position``, ``Mean Marker Error``), and the axis row ``Frame,Time
(Seconds),X,Y,Z,W,X,Y,Z,...``. The first header cells are empty or say ``Type``/``Name``/``ID``.
Data rows follow; an occluded frame has empty cells (a gap).

Read here: one rigid body (``--rigid-body NAME``; a file of several needs it), its
``Rotation`` X, Y, Z, W (scalar last) and ``Position`` X, Y, Z, the ``Time (Seconds)`` column
(else ``Export Frame Rate``), and ``Length Units`` (Meters, Centimeters, Millimeters: Motive's
own default is millimetres). Euler rotation types (XYZ, ZYX, ...) are refused: Motive's Euler
conventions are not stated in the file; export with Rotation Type Quaternion. Motive's global
frame is y-up unless the export chose another axis convention: tacit takes the positions as
they are (see docs/formats.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.table import read_table, read_text_file, split_line
from tacit.perception.readers.base import ReadOptions, Samples

LENGTH_UNITS = {"meters": "m", "centimeters": "cm", "millimeters": "mm"}
TIME_COLUMN = "time (seconds)"


class MotiveReader:
    name = "Motive CSV export"
    options = frozenset({"rigid_body", "rate", "units"})

    def sniff(self, path: Path) -> bool:
        if not path.is_file():
            return False
        with open(path, "rb") as handle:
            head = handle.read(64)
        return head.removeprefix(b"\xef\xbb\xbf").startswith(b"Format Version")

    def read(self, path: Path, options: ReadOptions) -> Samples:
        text = read_text_file(path, "Motive CSV")
        lines = text.replace("\r\n", "\n").split("\n")
        meta = _metadata(split_line(lines[0], ","))
        axis_row = next((k for k, line in enumerate(lines[:40]) if line.startswith("Frame,")), None)
        if axis_row is None:
            raise InputError(
                "no 'Frame,Time (Seconds),...' header row in the first 40 lines: the export "
                "needs its header information",
                f"{path}:1",
            )
        header = [split_line(line, ",") for line in lines[1:axis_row] if line.strip(" ,")]
        if len(header) < 3:
            raise InputError(
                "expected the Type, Name, ID and field header rows above the 'Frame' row",
                f"{path}:{axis_row + 1}",
            )
        types = _labelled(header, "Type", 0)
        names = _labelled(header, "Name", 1)
        fields = header[-1]
        axes = split_line(lines[axis_row], ",")
        body, first_line = _columns(types, names, fields, axes, path, axis_row)
        return _samples(path, text, meta, body, first_line, axes, options)


def _metadata(cells: list[str]) -> dict[str, str]:
    return {cells[k].strip(): cells[k + 1].strip() for k in range(0, len(cells) - 1, 2)}


def _labelled(rows: list[list[str]], label: str, fallback: int) -> list[str]:
    """The header row whose first or second cell is ``label``, else row ``fallback``."""
    for row in rows:
        if label in (c.strip() for c in row[:2]):
            return row
    return rows[fallback]


def _columns(types, names, fields, axes, path, axis_row):
    """Per rigid body: {name: {"Rotation X": column, ...}} and the data's first line."""
    bodies: dict[str, dict[str, int]] = {}
    for k, axis in enumerate(axes):
        kind = types[k].strip() if k < len(types) else ""
        if kind != "Rigid Body":
            continue
        name = names[k].strip() if k < len(names) else ""
        field = fields[k].strip() if k < len(fields) else ""
        if field in ("Rotation", "Position"):
            bodies.setdefault(name, {})[f"{field} {axis.strip()}"] = k
    return bodies, axis_row + 2


def _samples(path, text, meta, bodies, first_line, axes, options: ReadOptions) -> Samples:
    where = str(path)
    rotation = meta.get("Rotation Type", "Quaternion")
    if rotation != "Quaternion":
        raise InputError(
            f"Rotation Type {rotation} (Euler angles): Motive's Euler conventions are not "
            "stated in the file; export again with Rotation Type Quaternion",
            f"{path}:1",
        )
    if not bodies:
        raise InputError(
            "no rigid body in the export (only markers or bones): export with Rigid Bodies on",
            where,
        )
    if options.rigid_body is not None:
        if options.rigid_body not in bodies:
            raise InputError(
                f"no rigid body {options.rigid_body!r}; the export has {', '.join(bodies)}",
                "--rigid-body",
            )
        name = options.rigid_body
    elif len(bodies) > 1:
        raise InputError(
            f"{len(bodies)} rigid bodies: {', '.join(bodies)}; choose one with --rigid-body",
            where,
        )
    else:
        name = next(iter(bodies))
    columns = bodies[name]
    keys = [f"Position {a}" for a in "XYZ"] + [f"Rotation {a}" for a in "XYZW"]
    missing = [k for k in keys if k not in columns]
    if missing:
        raise InputError(
            f"rigid body {name!r} lacks the column(s) {', '.join(missing)}",
            f"{path}:{first_line - 1}",
        )
    time_index = next((k for k, a in enumerate(axes) if a.strip().lower() == TIME_COLUMN), None)
    indices = ([time_index] if time_index is not None else []) + [columns[k] for k in keys]
    labels = (["Time (Seconds)"] if time_index is not None else []) + [f"{name} {k}" for k in keys]
    table = read_table(path, delimiter=",", header=False, skip_lines=first_line - 1, text=text)
    data, lines = table.numbers(indices, labels)
    if not len(data):
        raise InputError("fewer than 2 valid frames (no data rows)", where)
    t = data[:, 0] if time_index is not None else None
    pose = data[:, 1:] if time_index is not None else data
    rate = _float(meta.get("Export Frame Rate"))
    units_name = meta.get("Length Units", "").strip().lower()
    units = LENGTH_UNITS.get(units_name)
    if units_name and units is None:
        raise InputError(
            f"Length Units {meta['Length Units']!r}: expected Meters, Centimeters or Millimeters",
            f"{path}:1",
        )
    notes = []
    if options.up is None:  # Motive's header does not say which axis is up
        notes.append(
            "Motive exports are y-up by default and the file does not say: if this one is, "
            "give --up y (tacit's world is z up)"
        )
    return Samples(
        notes=notes,
        t=t,
        position=pose[:, :3],
        quat=pose[:, 3:],
        locate=lambda k: f"{path}:{lines[k]}",
        time_unit="s",
        units=units,
        units_from=f"Length Units {meta.get('Length Units')}" if units else "",
        rate=rate,
        rate_from="Export Frame Rate" if rate else "",
        t_label="column 'Time (Seconds)'",
        quat_label=f"columns '{name} Rotation X,Y,Z,W'",
        description=f"rigid body {name} ({meta.get('Take Name', 'take')}, "
        f"{meta.get('Coordinate Space', 'Global')} space)",
    )


def _float(text: str | None) -> float | None:
    try:
        value = float(text) if text else None
    except ValueError:
        return None
    return value if value and np.isfinite(value) and value > 0 else None


READER = MotiveReader()
