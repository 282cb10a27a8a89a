"""HDF5 files through ``h5py``: robomimic datasets found on their own, others by dataset path.

robomimic (and robosuite) layout: ``data/demo_N/obs/robot0_eef_pos`` (N, 3) [m] and
``robot0_eef_quat`` (N, 4), scalar last as robosuite stores it; no times, the rate is the
environment's ``control_freq`` in the JSON attribute ``data.attrs["env_args"]``
(``env_kwargs``). A file of several demos needs ``--demo-key demo_N``.

Other files: datasets named ``t``/``time``/``timestamp``, ``position``/``pos`` (N, 3),
``quat``/``quaternion``/``orientation`` (N, 4), ``rotation`` (N, 3, 3) or ``pose`` (N, 7:
``x y z`` + quaternion) at the root (or in the ``--demo-key`` group) are found on their own;
``--columns t=PATH,position=PATH,quat=PATH`` names any others (keys ``t position quat rotation
pose`` and ``x y z qx qy qz qw`` for 1-D datasets). ``PATH[i]`` and ``PATH[a:b]`` take
components along the last axis (``position=obs/object[0:3]``). Paths are relative to the
``--demo-key`` group when it is given, else to the root. Quaternion arrays are ``xyzw`` unless
``--quat-order wxyz``. A ``units`` attribute on the position (``m``, ``cm``, ``mm``) or time
(``s``, ``ms``, ``us``, ``ns``) dataset is used.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.perception.readers.base import (
    TIME_UNITS,
    ReadOptions,
    Samples,
    matrices_to_quat,
    reorder_quat,
)

SUFFIXES = (".h5", ".hdf5", ".hdf", ".he5")
MAGIC = b"\x89HDF\r\n\x1a\n"
ROBOMIMIC_POS = "obs/robot0_eef_pos"
ROBOMIMIC_QUAT = "obs/robot0_eef_quat"
ARRAY_KEYS = ("t", "position", "quat", "rotation", "pose")
SCALAR_KEYS = ("x", "y", "z", "qx", "qy", "qz", "qw")
AUTO_NAMES = {
    "t": ("t", "time", "times", "timestamp", "timestamps", "stamp", "stamps"),
    "position": ("position", "positions", "pos", "translation", "xyz"),
    "quat": ("quat", "quaternion", "quaternions", "orientation", "orientations"),
    "rotation": ("rotation", "rotations", "rotation_matrix", "rot"),
    "pose": ("pose", "poses"),
}
UNIT_NAMES = {
    "m": "m",
    "meter": "m",
    "meters": "m",
    "metre": "m",
    "metres": "m",
    "cm": "cm",
    "centimeters": "cm",
    "centimetres": "cm",
    "mm": "mm",
    "millimeters": "mm",
    "millimetres": "mm",
}


class Hdf5Reader:
    name = "HDF5"
    options = frozenset({"columns", "rate", "time_unit", "quat_order", "units", "demo_key"})

    def sniff(self, path: Path) -> bool:
        if not path.is_file():
            return False
        if path.suffix.lower() in SUFFIXES:
            return True
        with open(path, "rb") as handle:
            return handle.read(8) == MAGIC

    def read(self, path: Path, options: ReadOptions) -> Samples:
        import h5py

        where = str(path)
        try:
            handle = h5py.File(path, "r")
        except OSError as err:
            raise InputError(f"not a readable HDF5 file ({_reason(err)})", where) from err
        try:
            with handle:
                return _read(handle, options, where)
        except (OSError, RuntimeError, KeyError) as err:
            raise InputError(f"not a readable HDF5 file ({_reason(err)})", where) from err


def _reason(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _read(f, options: ReadOptions, where: str) -> Samples:
    group, group_name = f, ""
    robomimic = _robomimic_demos(f)
    if options.demo_key is not None:
        group_name = _demo_group(f, options.demo_key, robomimic, where)
        group = f[group_name]
    elif robomimic and not options.columns:
        if len(robomimic) > 1:
            raise InputError(
                f"{len(robomimic)} demos in data/ ({robomimic[0]} ... {robomimic[-1]}): choose "
                f"one with --demo-key {robomimic[0]}",
                where,
            )
        group_name = f"data/{robomimic[0]}"
        group = f[group_name]
    notes: list[str] = []
    rate, rate_from = None, ""
    if not options.columns and group_name.startswith("data/") and ROBOMIMIC_POS in group:
        arrays = {"position": ROBOMIMIC_POS, "quat": ROBOMIMIC_QUAT}
        rate = _control_freq(f)
        rate_from = "robomimic env_args control_freq" if rate else ""
        units, units_from = "m", "robomimic (MuJoCo, metres)"
        description = f"{group_name} (robomimic robot0_eef_pos, robot0_eef_quat)"
    else:
        arrays = dict(options.columns) if options.columns else _auto(group, group_name, where)
        units, units_from = None, ""
        description = ", ".join(f"{k}={v}" for k, v in arrays.items())
    for key in arrays:
        if key not in ARRAY_KEYS + SCALAR_KEYS:
            raise InputError(
                f"unknown key {key!r}: expected {', '.join(ARRAY_KEYS + SCALAR_KEYS)}",
                "--columns",
            )
    data = {key: _dataset(group, source, group_name, where) for key, source in arrays.items()}
    n = {key: len(value[0]) for key, value in data.items()}
    if len(set(n.values())) > 1:
        raise InputError(
            "datasets differ in length: " + ", ".join(f"{arrays[k]} {n[k]}" for k in n), where
        )
    count = next(iter(n.values()))
    first = next(iter(arrays.values()))

    def locate(k: int) -> str:
        return f"{where}: {_join(group_name, first)}[{k}]"

    position, quat, quat_label = _pose(data, arrays, count, locate, options, where)
    if units is None and "position" in data:
        units, units_from = data["position"][1], f"units attribute of {arrays['position']}"
    t, time_unit = None, "s"
    if "t" in data:
        t, time_unit = data["t"][0].reshape(count, -1)[:, 0], data["t"][2] or "s"
    return Samples(
        t=t,
        position=position,
        quat=quat,
        locate=locate,
        time_unit=options.time_unit or time_unit,
        units=units,
        units_from=units_from,
        rate=rate,
        rate_from=rate_from,
        t_label=f"dataset {arrays.get('t', 't')}",
        quat_label=quat_label,
        notes=notes,
        description=description,
    )


def _robomimic_demos(f) -> list[str]:
    """The demo groups of a robomimic file (``data/demo_N`` with end-effector poses), in
    numeric order; empty when the file is not one."""
    import h5py

    data = f.get("data")
    if not isinstance(data, h5py.Group):
        return []
    names = [k for k in data if isinstance(data[k], h5py.Group) and ROBOMIMIC_POS in data[k]]
    return sorted(names, key=_natural)


def _natural(name: str) -> list:
    """``demo_2`` before ``demo_10``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def _demo_group(f, key: str, robomimic: list[str], where: str) -> str:
    import h5py

    candidates = [key.strip("/"), f"data/{key.strip('/')}", f"data/demo_{key}"]
    for name in candidates:
        if isinstance(f.get(name), h5py.Group):
            return name
    listing = f"{robomimic[0]} ... {robomimic[-1]}" if robomimic else ", ".join(list(f)[:10])
    raise InputError(f"no group {key!r} in the file (it has {listing})", "--demo-key")


def _control_freq(f) -> float | None:
    """robosuite's control frequency [Hz] from robomimic's ``env_args`` JSON, if stated."""
    raw = f["data"].attrs.get("env_args")
    if raw is None:
        return None
    try:
        env = json.loads(raw if isinstance(raw, str) else bytes(raw).decode())
        value = float(env["env_kwargs"]["control_freq"])
    except (ValueError, KeyError, TypeError):
        return None
    return value if value > 0 else None


def _auto(group, group_name: str, where: str) -> dict[str, str]:
    """Datasets of the group named as in ``AUTO_NAMES`` (case-insensitive)."""
    import h5py

    names = {k.lower(): k for k in group if isinstance(group[k], h5py.Dataset)}
    found = {}
    for key, spellings in AUTO_NAMES.items():
        for s in spellings:
            if s in names:
                found[key] = names[s]
                break
    has_pose = "pose" in found or ("position" in found and ("quat" in found or "rotation" in found))
    if not has_pose:
        listing = []
        group.visititems(
            lambda name, obj: (
                listing.append(f"{name} {obj.shape}")
                if isinstance(obj, h5py.Dataset) and len(listing) < 8
                else None
            )
        )
        raise InputError(
            "no robomimic layout (data/demo_N/obs/robot0_eef_pos) and no datasets named t, "
            "position, quat: name them with --columns t=PATH,position=PATH,quat=PATH "
            f"(datasets: {'; '.join(listing) or 'none'})",
            where,
        )
    if "pose" in found and "position" in found:
        del found["pose"]
    if "quat" in found:
        found.pop("rotation", None)
    return found


_SLICE = re.compile(r"^(?P<path>.+?)\[(?P<a>-?\d+)(?::(?P<b>-?\d+))?\]$")


def _join(group_name: str, source: str) -> str:
    return source if source.startswith("/") or not group_name else f"{group_name}/{source}"


def _dataset(group, source: str, group_name: str, where: str):
    """(array (N, ...) float, length unit attribute or None, time unit attribute or None)."""
    import h5py

    match = _SLICE.match(source)
    path = match["path"] if match else source
    node = group.file[path] if path.startswith("/") else group.get(path)
    if not isinstance(node, h5py.Dataset):
        raise InputError(f"no dataset {_join(group_name, path)} in the file", where)
    try:
        values = np.asarray(node[()], dtype=float)
    except (TypeError, ValueError) as err:
        raise InputError(
            f"dataset {_join(group_name, path)}: expected numbers ({_reason(err)})", where
        ) from err
    if values.ndim == 0:
        raise InputError(f"dataset {_join(group_name, path)}: expected an array", where)
    if match:
        a = int(match["a"])
        b = int(match["b"]) if match["b"] is not None else None
        values = values[..., a:b] if b is not None else values[..., a : a + 1 or None]
    unit = node.attrs.get("units", node.attrs.get("unit"))
    unit = unit.decode() if isinstance(unit, bytes) else unit
    unit = str(unit).strip().lower() if unit is not None else None
    return values, UNIT_NAMES.get(unit or ""), unit if unit in TIME_UNITS else None


def _pose(data: dict, arrays: dict, n: int, locate, options: ReadOptions, where: str):
    """Positions (N, 3) and scalar-last quaternions (N, 4) from the mapped datasets."""

    def shaped(key: str, width: int) -> np.ndarray:
        values = data[key][0].reshape(n, -1)
        if values.shape[1] != width:
            raise InputError(
                f"dataset {arrays[key]} ({key}): expected {width} values per sample, got "
                f"{values.shape[1]}",
                where,
            )
        return values

    order = options.quat_order or "xyzw"
    if "pose" in data:
        pose = shaped("pose", 7)
        return pose[:, :3], reorder_quat(pose[:, 3:], order), f"dataset {arrays['pose']}"
    if "position" in data:
        position = shaped("position", 3)
    elif all(k in data for k in ("x", "y", "z")):
        position = np.column_stack([shaped(k, 1) for k in ("x", "y", "z")])
    else:
        raise InputError("no positions: map position=PATH (or x, y, z) with --columns", where)
    if "quat" in data:
        return position, reorder_quat(shaped("quat", 4), order), f"dataset {arrays['quat']}"
    if all(k in data for k in ("qx", "qy", "qz", "qw")):
        quat = np.column_stack([shaped(k, 1) for k in ("qx", "qy", "qz", "qw")])
        return position, quat, "datasets " + ",".join(arrays[k] for k in ("qx", "qy", "qz", "qw"))
    if "rotation" in data:
        label = f"dataset {arrays['rotation']}"
        matrices = shaped("rotation", 9).reshape(n, 3, 3)
        return position, matrices_to_quat(matrices, locate, label), label
    raise InputError("no orientations: map quat=PATH or rotation=PATH with --columns", where)


READER = Hdf5Reader()
