"""The file-to-file steps that the verbs and ``tacit batch`` share, so that both write the same
bytes for the same inputs: one demonstration detected into its features file, and a placement
flag (``--base``, ``--grasp``) and the numbers of a flag read."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tacit.core.errors import InputError


@dataclass(frozen=True)
class Detection:
    """What :func:`detect_demo` found and wrote."""

    features: list  # [Feature] sorted, with ids
    signals: Any  # features.detectors.signals.Signals the detectors read
    surfaces: list  # the scene's surfaces (empty without a scene)
    document: dict  # the features file as written
    gaps: Any  # (M, 2) [s] the demo's tracking gaps (Trajectory.gaps)
    notes: tuple[str, ...] = ()  # what the reader noticed (a unit override, a stated rate)


def detect_demo(
    demo: str | os.PathLike,
    out: str | os.PathLike,
    scene: str | os.PathLike | None = None,
    config: Any = None,
    rate: float | None = None,
    tool_offset: tuple[float, float, float] | None = None,
    reader: Any = None,
    note: Callable[[str], None] | None = None,
    infer_surfaces: bool = False,
) -> Detection:
    """The work of ``tacit detect`` on one demonstration, without printing.

    Reads ``demo`` with ``reader`` (``perception.readers.ReadOptions``, the demo-source flags;
    default: as the file says) and the point cloud or surfaces.json ``scene``, detects every kind
    with ``config`` (a ``DetectionConfig``, default the contract's) at ``rate`` [Hz] (default the
    demo's own), and writes the features file ``out`` atomically (its ``demo`` field relative to
    ``out``). ``note(text)`` hears the reader's notes as they come. ``tacit batch`` calls this
    too, so both write the same bytes for the same inputs. ``infer_surfaces``: also propose the
    planes the object slides on as surfaces (``features.detect.surfaces_for``). Every surface is
    turned to face the demonstration.
    """
    from tacit.api import detect_with_signals
    from tacit.perception.readers import ReadOptions, read_recording

    reader = reader or ReadOptions()
    out = Path(out)
    recording = read_recording(demo, reader)
    traj, notes = recording.trajectory, list(recording.notes)
    for text in notes if note is not None else ():
        note(text)
    recorded = reader.to_parameters()
    if recording.t_origin is not None:  # clock-time labels are shifted by it (evaluate, tune)
        recorded["time_origin"] = recording.t_origin
    found, signals, surfaces = detect_with_signals(
        traj,
        scene,
        config,
        rate,
        tool_offset,
        infer_surfaces,
        reader=recorded,
        demo_ref=os.path.relpath(Path(demo).resolve(), out.resolve().parent),
    )
    document = found.save(out)
    features = list(found.features)
    for text in surface_notes(document):
        notes.append(text)
        if note is not None:
            note(text)
    return Detection(features, signals, surfaces, document, traj.gaps(), tuple(notes))


def surface_notes(document: dict, max_tilt: float = 45.0) -> list[str]:
    """One line when every surface the demo touches (a ``surface_proximity`` feature's, or one
    inferred from the motion) faces away from z by more than ``max_tilt`` [deg]: the recording
    is probably in a frame whose up axis is another (a y-up Motive export), see ``--up``."""
    import numpy as np

    used = {f.get("surface") for f in document["features"] if f["kind"] == "surface_proximity"}
    touched = [
        s for s in document.get("surfaces", []) if s["id"] in used or s.get("inferred", False)
    ]
    if not touched:
        return []
    normals = np.array([s["normal"] for s in touched], dtype=float)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    if np.any(np.abs(normals[:, 2]) >= np.cos(np.radians(max_tilt))):
        return []
    k = int(np.argmax(np.abs(normals[0])))
    axis = ("-" if normals[0, k] < 0 else "") + "xyz"[k]
    ids = ", ".join(s["id"] for s in touched)
    return [
        f"the surfaces the demo touches ({ids}) face {axis}, none faces z (tacit's up): if the "
        f"recording's up axis is {axis}, read it with --up {axis}"
    ]


def parse_placement(text: str | None, word: str, flag: str):
    """``None``, the keyword ``word`` (``auto``, ``ee``), or a pose ``x,y,z,qx,qy,qz,qw`` as a
    ``pinocchio.SE3``; anything else is an ``InputError`` naming ``flag``."""
    if text is None:
        return None
    if text.strip().lower() == word:
        return word
    import pinocchio as pin

    return pin.SE3(pose(text, flag, word))


def floats(text: str, count: int, flag: str) -> tuple[float, ...]:
    """``"x,y,z"`` -> ``count`` finite floats; anything else is an InputError naming the flag."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError as err:
        raise InputError(f"expected {count} comma-separated numbers, got {text!r}", flag) from err
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise InputError(f"expected {count} comma-separated finite numbers, got {text!r}", flag)
    return values


def pose(text: str, flag: str, alternative: str = "") -> np.ndarray:
    """``"x,y,z,qx,qy,qz,qw"`` -> a homogeneous matrix (4, 4) (metres, scalar-last unit
    quaternion, normalised as ``core.pose.check_pose7`` does); anything else is an InputError
    naming the flag (and the ``alternative`` keyword it also takes)."""
    from scipy.spatial.transform import Rotation

    from tacit.core.pose import check_pose7

    expected = "x,y,z,qx,qy,qz,qw" + (f" or {alternative}" if alternative else "")
    try:
        values = floats(text, 7, flag)
    except InputError as err:
        raise InputError(f"expected {expected}, got {text!r}", flag) from err
    position, quat = check_pose7(values, flag)
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(quat).as_matrix()
    matrix[:3, 3] = position
    return matrix
