"""NumPy ``.npz``: arrays ``t`` (N,) [s], ``position`` (N, 3), ``quat`` (N, 4) scalar last and
optionally ``valid`` (N,), as ``Trajectory.write`` saves them (``core.trajectory``)."""

from __future__ import annotations

from pathlib import Path

from tacit.core.trajectory import Trajectory
from tacit.perception.readers.base import ReadOptions


class NpzReader:
    name = "NumPy .npz"
    options = frozenset({"units"})

    def sniff(self, path: Path) -> bool:
        return path.suffix.lower() == ".npz"

    def read(self, path: Path, options: ReadOptions) -> Trajectory:
        """A validated trajectory (positions in the file's unit; ``finish_units`` scales)."""
        return Trajectory.read(path)


READER = NpzReader()
