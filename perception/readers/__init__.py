"""Demonstrations from the recordings labs make: one module per format behind one protocol.

``read_demo(path, options)`` is the one entry point every verb uses (detect, approve, compile,
reconstruct, convert, batch): it picks the reader whose ``sniff`` accepts the file (first match
in ``READERS``; delimited text is the fallback), refuses options that reader does not use,
reads the samples and applies the common rules of ``perception.readers.base.finish`` (times in
seconds, validation as in docs/formats.md, length units and the 10 m span check).

Formats (``docs/formats.md`` lists the columns, flags and an example of each):
``rosbag`` ROS 1 bags and ROS 2 bag folders (sqlite3, mcap); ``hdf5`` robomimic and other HDF5
files; ``npz`` tacit's own arrays; ``motive`` OptiTrack Motive CSV exports; ``text`` the
demonstration CSV and other delimited text.
"""

from __future__ import annotations

import os
from pathlib import Path

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.perception.readers import hdf5, motive, npz, rosbag, text
from tacit.perception.readers.base import (
    FLAGS,
    UNIVERSAL,
    Reader,
    ReadOptions,
    Recording,
    finish,
    finish_units,
    parse_columns,
)

READERS: tuple[Reader, ...] = (rosbag.READER, hdf5.READER, npz.READER, motive.READER, text.READER)

__all__ = [
    "FLAGS",
    "READERS",
    "ReadOptions",
    "Reader",
    "Recording",
    "parse_columns",
    "read_demo",
    "read_recording",
    "reader_for",
]


def reader_for(path: str | os.PathLike) -> Reader:
    """The reader of ``path``; a missing path or a folder no reader takes is an InputError."""
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", str(path))
    for reader in READERS:
        if reader.sniff(path):
            return reader
    raise InputError(
        "expected a recording (a CSV or other delimited text, a ROS 1 .bag, a ROS 2 bag folder, "
        "HDF5, .npz or a Motive CSV export), got a folder",
        str(path),
    )


def read_recording(path: str | os.PathLike, options: ReadOptions | None = None) -> Recording:
    """The demonstration in ``path`` with what the reader noticed (notes, time origin, units)."""
    path = Path(path)
    options = options or ReadOptions()
    reader = reader_for(path)
    for name in options.given():
        if name not in reader.options and name not in UNIVERSAL:
            raise InputError(f"does not apply to {reader.name} ({path})", FLAGS[name])
    result = reader.read(path, options)
    if isinstance(result, Trajectory):
        return finish_units(result, None, "", options, reader.name, [])
    return finish(result, options, str(path), reader.name)


def read_demo(
    path: str | os.PathLike, options: ReadOptions | None = None, notes: list | None = None
) -> Trajectory:
    """The demonstration in ``path`` (any supported recording) as a ``Trajectory``; the
    reader's notes (a unit override, a stated rate) are appended to ``notes`` when given."""
    recording = read_recording(path, options)
    if notes is not None:
        notes.extend(recording.notes)
    return recording.trajectory
