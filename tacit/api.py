"""tacit's Python API: the pipeline a notebook calls, the same steps the command line runs.

```
import tacit
demo = tacit.read_demo("run.bag", topic="/cup")          # any convert source, the same options
features = tacit.detect(demo, scene="scene.ply")          # FeatureSet
approved = features.approve(kinds=["intermediary_point", "axis_hold"])   # also ids=, reject=
spec = tacit.compile_spec(approved, demo)
result = tacit.reconstruct(spec, demo=demo, robot="panda")
result.held, result.metrics                               # bool; what metrics.json holds
result.save("out/")                                       # the files reconstruct writes
```

Each function imports its stage when called, so ``import tacit`` stays as quick as
``tacit --help``. Defaults are the command line's; what a reader or the compiler notes (a unit
override, a feature left out) goes to ``notes`` when a list is given, else one line each on
stderr, as the commands print them. Bad input raises ``tacit.InputError`` (what the command line
reports with exit code 2).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pinocchio as pin

    from tacit.core.trajectory import Trajectory
    from tacit.features.config import DetectionConfig
    from tacit.features.detectors.signals import Signals
    from tacit.features.io import FeatureSet
    from tacit.features.spec import TaskSpec
    from tacit.reconstruction.reconstruct import Reconstruction, ReconstructionConfig

PathLike = str | os.PathLike
_CLI_DEFAULT = object()  # baselines: cloned with a demonstration, none without one


def _notes_to(notes: list[str] | None, verb: str) -> Callable[[str], None]:
    if notes is not None:
        return notes.append
    return lambda text: sys.stderr.write(f"tacit {verb}: note: {text}\n")


def read_demo(source: PathLike, notes: list[str] | None = None, **options: Any) -> Trajectory:
    """The demonstration in ``source`` (delimited text, ``.npz``, ROS 1/2 bag, HDF5 incl.
    robomimic, OptiTrack Motive CSV) as object2world poses.

    ``options`` are the reader options of ``tacit convert``, by their field names:
    ``columns`` (``"t=stamp,x=px"`` or pairs), ``rate`` [Hz], ``time_unit`` (``s ms us ns
    epoch``), ``quat_order`` (``xyzw``/``wxyz``), ``units`` (``m cm mm``), ``topic``,
    ``frame``, ``demo_key``, ``rigid_body``, ``up`` (``x y z -x -y -z``: turned to z)."""
    from tacit.perception.readers import ReadOptions
    from tacit.perception.readers import read_demo as read
    from tacit.perception.readers.base import parse_columns

    if isinstance(options.get("columns"), str):
        options["columns"] = parse_columns(options["columns"], "columns")
    try:
        reader = ReadOptions(**options)
    except TypeError as err:
        from tacit.core.errors import InputError

        raise InputError(str(err).replace("__init__() ", ""), "read_demo") from err
    found: list[str] = []
    traj = read(source, reader, found)
    note = _notes_to(notes, "read")
    for text in found:
        note(text)
    return traj


def _trajectory(demo: Trajectory | PathLike, notes: list[str] | None) -> Trajectory:
    from tacit.core.trajectory import Trajectory

    return demo if isinstance(demo, Trajectory) else read_demo(demo, notes)


def detect(
    demo: Trajectory | PathLike,
    scene: PathLike | Sequence[Any] | None = None,
    config: DetectionConfig | PathLike | None = None,
    rate: float | None = None,
    tool_offset: Sequence[float] | None = None,
    infer_surfaces: bool = False,
    notes: list[str] | None = None,
) -> FeatureSet:
    """Every feature kind of a demonstration, as ``tacit detect`` finds them: a ``FeatureSet``
    whose features are all undecided (``approved`` None).

    ``demo``: a ``Trajectory`` or any source :func:`read_demo` takes. ``scene``: a point cloud
    (PLY/PCD/XYZ), a ``surfaces.json`` or ``features.json``, or surfaces already loaded.
    ``config``: a ``DetectionConfig`` or its TOML/YAML file (default the documented settings).
    ``rate`` [Hz]: resampling rate (default the demo's own). ``tool_offset``: the reference
    point in the object frame [m]. ``infer_surfaces``: also propose the planes the object slides
    on. A demo read here from a file is recorded in the features (``demo``, and the clock time
    of its t = 0 as ``parameters.reader.time_origin`` when its times were clock times), so that
    ``compile_spec`` and ``evaluate`` find it as the command line's files do."""
    from tacit.core.trajectory import Trajectory

    reader: dict[str, Any] = {}
    demo_ref = None
    if not isinstance(demo, Trajectory):
        from tacit.perception.readers import read_recording

        recording = read_recording(demo)
        note = _notes_to(notes, "detect")
        for text in recording.notes:
            note(text)
        if recording.t_origin is not None:
            reader["time_origin"] = recording.t_origin
        demo, demo_ref = recording.trajectory, str(Path(demo).resolve())
    return detect_with_signals(
        demo, scene, config, rate, tool_offset, infer_surfaces, reader, demo_ref, notes
    )[0]


def detect_with_signals(
    demo: Trajectory | PathLike,
    scene: PathLike | Sequence[Any] | None = None,
    config: DetectionConfig | PathLike | None = None,
    rate: float | None = None,
    tool_offset: Sequence[float] | None = None,
    infer_surfaces: bool = False,
    reader: dict[str, Any] | None = None,
    demo_ref: str | None = None,
    notes: list[str] | None = None,
) -> tuple[FeatureSet, Signals, list[Any]]:
    """:func:`detect`, and the prepared signals and surfaces it read (for plots and
    summaries). ``reader``: the reader options the demo was read with
    (``ReadOptions.to_parameters``), recorded as ``parameters.reader``; ``demo_ref``: the
    features file's ``demo`` field."""
    from threadpoolctl import threadpool_limits

    from tacit.features.config import DetectionConfig
    from tacit.features.detect import detect_signals, parameters, surfaces_for
    from tacit.features.detectors.signals import prepare
    from tacit.features.io import FeatureSet, surface_to_dict

    if config is None:
        config = DetectionConfig()
    elif not isinstance(config, DetectionConfig):
        config = DetectionConfig.load(config)
    traj = _trajectory(demo, notes)
    if tool_offset is not None:
        tool_offset = tuple(float(v) for v in tool_offset)
        traj = traj.with_tool_offset(tool_offset)
    # the scene's planes and the detection multiply small matrices (a few columns, windows of
    # at most a second): threaded BLAS only adds the cost of waking and spinning its threads
    with threadpool_limits(limits=1, user_api="blas"):
        surfaces = _surfaces(scene)
        signals = prepare(traj, config, rate)
        surfaces = surfaces_for(signals, surfaces, config, infer_surfaces)  # facing the demo
        found = detect_signals(signals, surfaces, config)
    params = parameters(config, signals)
    if tool_offset is not None:
        params["tool_offset"] = tool_offset
    if reader:  # how to read the demo again (approve, compile): the same reader options
        params["reader"] = reader
    features = FeatureSet(
        features=tuple(found),
        demo=demo_ref,
        parameters=params,
        surfaces=tuple(surface_to_dict(s) for s in surfaces),
    )
    return features, signals, surfaces


def _surfaces(scene: PathLike | Sequence[Any] | None) -> list[Any]:
    if scene is None:
        return []
    if isinstance(scene, str | os.PathLike):
        from tacit.perception.surfaces import load_scene

        return load_scene(scene)
    return list(scene)


def compile_spec(
    features: FeatureSet | PathLike,
    demo: Trajectory | PathLike,
    waypoint_tolerance: float | None = None,
    path_rate: float | None = None,
    notes: list[str] | None = None,
) -> TaskSpec:
    """The task spec of the approved features over the demonstration, as ``tacit compile``
    writes it (validated; contradictions raise ``InputError`` naming both features).

    ``features``: a ``FeatureSet`` or a features file. ``demo``: the demonstration they were
    detected on (a ``Trajectory`` or a source). ``waypoint_tolerance`` [m] and ``path_rate``
    [Hz]: the compiler's settings (default 0.01 m, 10 Hz)."""
    from dataclasses import replace

    from tacit.features.compile import CompileConfig, compile_features
    from tacit.features.io import FeatureSet, read_features

    if not isinstance(features, FeatureSet):
        features = read_features(features)
    traj = _trajectory(demo, notes)
    offset = (features.parameters or {}).get("tool_offset")
    if offset is not None:  # detect moved the reference point on load: the spec follows it
        traj = traj.with_tool_offset(offset)
    config = CompileConfig()
    for name, value in (("waypoint_tolerance", waypoint_tolerance), ("path_rate", path_rate)):
        if value is not None:
            config = replace(config, **{name: float(value)})
    spec, left_out = compile_features(features.to_dict(), traj, config)
    note = _notes_to(notes, "compile")
    for text in left_out:
        note(text)
    return spec


def reconstruct(
    spec: TaskSpec | PathLike,
    demo: Trajectory | PathLike | None = None,
    robot: str = "panda",
    base: None | str | pin.SE3 | Sequence[float] = None,
    grasp: None | str | pin.SE3 | Sequence[float] = None,
    scene: PathLike | Sequence[Any] | None = None,
    baselines: Iterable[str] | str | None | object = _CLI_DEFAULT,
    config: ReconstructionConfig | None = None,
    ee_frame: str | None = None,
    progress: bool = True,
) -> Reconstruction:
    """The task replayed on a simulated arm by the trajectory optimiser, beside its baselines,
    and judged: what ``tacit reconstruct`` computes, written only by ``.save(folder)``.

    ``spec``: a ``TaskSpec`` or a spec file. ``demo``: the demonstration (cloned, and the
    optimiser's weak pull where nothing was approved). ``robot``: a registered arm or a URDF
    path. ``base``: None (the world origin), ``"auto"`` (chosen for the task) or base2world as
    a ``pinocchio.SE3`` or ``[x, y, z, qx, qy, qz, qw]``. ``grasp``: None (a top grasp),
    ``"ee"`` (the demo is the end effector's own pose) or object2ee like ``base``. ``scene``: a
    point cloud, surfaces or ``tacit.scene`` file, or a list of them (the surfaces drawn and
    stood on; the obstacles kept clear of and judged, docs/formats.md "Collisions").
    ``baselines``: names of ``cloned``, ``dmp``, ``keyframes`` (or ``"all"``, ``"none"``); by
    default cloned with a demo, none without. ``config``: every other setting
    (``ReconstructionConfig``).

    The result has ``.held`` (every approved constraint held by the independent check),
    ``.metrics`` (the ``metrics.json`` document), ``.table()``, ``.missed()``, ``.replays()``
    (every method's joint trajectory) and ``.save(folder)``."""
    from dataclasses import replace

    from tacit.features.spec import TaskSpec, load_spec
    from tacit.reconstruction.reconstruct import ReconstructionConfig, reconstruct_spec

    if not isinstance(spec, TaskSpec):
        spec = load_spec(spec)
    traj = None if demo is None else _trajectory(demo, None)
    config = config or ReconstructionConfig()
    if baselines is not _CLI_DEFAULT:
        from tacit.reconstruction.baselines import check_inputs, parse_baselines

        if baselines is None:
            names: tuple[str, ...] = ()
        elif isinstance(baselines, str):
            names = parse_baselines(baselines)
        else:
            names = parse_baselines(",".join(baselines) or "none")
        check_inputs(names, traj is not None)
        config = replace(config, baselines=names)
    if not progress:
        config = replace(config, show_progress=False)
    surfaces, world = None, None
    if scene is not None:
        positions = None if traj is None else traj.position[traj.valid]
        surfaces, world = _scene_world(scene, positions)
    return reconstruct_spec(
        spec,
        robot,
        traj,
        config,
        surfaces=surfaces,
        ee_frame=ee_frame,
        base=_placement(base, "auto", "base"),
        grasp=_placement(grasp, "ee", "grasp"),
        world=world,
    )


def _scene_world(scene: Any, positions) -> tuple[list | None, Any]:
    """Surfaces (dicts) and obstacles of a scene file, of several (a list of paths), or of
    surfaces given as they are (no obstacles but their slabs)."""
    from tacit.features.io import surface_to_dict
    from tacit.perception.world import World, slab

    paths = [scene] if isinstance(scene, str | os.PathLike) else list(scene)
    if paths and not all(isinstance(p, str | os.PathLike) for p in paths):
        found = _scene_surfaces(scene, positions)
        return [surface_to_dict(s) for s in found], World(tuple(slab(s) for s in found))
    return load_scenes(paths, positions)


def load_scenes(paths: Sequence[str | os.PathLike], positions):
    """Surfaces (``surfaces.json`` entries) and obstacles (a ``World``) of every ``--scene``."""
    from tacit.features.io import surface_to_dict
    from tacit.perception.obstacles import scene_obstacles
    from tacit.perception.world import World

    surfaces, world = [], World()
    for path in paths:
        obstacles, found = scene_obstacles(path, demo=positions)
        surfaces += [surface_to_dict(s) for s in found]
        world = world.with_obstacles(obstacles)
    return surfaces or None, world


def _scene_surfaces(scene: PathLike | Sequence[Any], positions) -> list[Any]:
    if isinstance(scene, str | os.PathLike):
        from tacit.perception.surfaces import load_scene

        return load_scene(scene, demo=positions)
    return list(scene)


def _placement(value: Any, word: str, name: str) -> Any:
    """None, the keyword ``word``, a ``pinocchio.SE3``, or 7 numbers ``x y z qx qy qz qw``."""
    if value is None or isinstance(value, str) and value.strip().lower() == word:
        return None if value is None else word
    import pinocchio as pin

    if isinstance(value, pin.SE3):
        return value
    from scipy.spatial.transform import Rotation

    from tacit.core.errors import InputError
    from tacit.core.pose import check_pose7

    if isinstance(value, str):
        raise InputError(f"expected {word!r} or 7 numbers x,y,z,qx,qy,qz,qw, got {value!r}", name)
    position, quat = check_pose7(value, name)
    return pin.SE3(Rotation.from_quat(quat).as_matrix(), position)


__all__ = ["compile_spec", "detect", "detect_with_signals", "read_demo", "reconstruct"]
