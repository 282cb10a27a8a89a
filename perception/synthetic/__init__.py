"""Synthetic demonstrations with ground truth: the paper's simulated dataset grown into a task
library. ``simulate(task, seed, rate, noise)`` gives the noise-free motion, what a tracker would
record of it, the scene and its true surfaces; ``features.truth`` labels the noise-free motion.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory
from tacit.perception.synthetic.motion import MotionBuilder, Segment, from_script
from tacit.perception.synthetic.noise import LEVELS, NoiseModel, noise_model, observe
from tacit.perception.synthetic.scene import Scene, table, write_ply
from tacit.perception.synthetic.tasks import RELEVANT, TABLE_TASKS, TASKS

__all__ = [
    "LEVELS",
    "RELEVANT",
    "TABLE_TASKS",
    "TASKS",
    "MotionBuilder",
    "NoiseModel",
    "Scene",
    "Segment",
    "SyntheticDemo",
    "from_script",
    "load_script",
    "moved",
    "simulate",
    "write_ply",
]


@dataclass(frozen=True, eq=False)
class SyntheticDemo:
    """clean: dense noise-free object2world motion; demo: the tracker's view of it at ``rate``;
    segments: the primitives' spans; scene: planes and clutter; scene_points: (M, 3) cloud."""

    task: str
    seed: int
    rate: float
    noise: str
    clean: Trajectory
    demo: Trajectory
    segments: tuple[Segment, ...]
    scene: Scene
    scene_points: np.ndarray
    obstacles: tuple[dict, ...] = ()  # the true obstacles, tacit.scene entries (scene.json)

    @property
    def surfaces(self) -> list[dict]:
        return self.scene.surfaces()


def load_script(path: str | Path) -> dict:
    """A primitive script from a JSON or YAML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(f"cannot read script ({err.strerror})", str(path)) from err
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            import yaml

            return yaml.safe_load(text)
        return json.loads(text)
    except Exception as err:  # noqa: BLE001 - both parsers' errors become InputError
        raise InputError(f"not a valid script file ({err})", str(path)) from err


def simulate(
    task: str | dict,
    seed: int = 0,
    rate: float = 60.0,
    noise: str = "default",
) -> SyntheticDemo:
    """A demonstration of a built-in task (by name) or of a primitive script (a dict)."""
    rng = np.random.default_rng(seed)
    if isinstance(task, dict):
        builder, scene, name = from_script(task), Scene([table()]), "script"
    elif task in TASKS:
        (builder, scene), name = TASKS[task](rng), task
    else:
        raise InputError(f"unknown task '{task}': expected one of {', '.join(TASKS)}", "TASK")
    clean = builder.build(source=f"synthetic:{name}")
    demo = observe(clean, rate, noise_model(noise), rng)
    demo = Trajectory(demo.t, demo.position, demo.quat, source=f"synthetic:{name}:{noise}")
    points = scene.point_cloud(rng, sigma=0.0 if noise == "none" else 0.002)
    return SyntheticDemo(
        name, seed, rate, noise, clean, demo, tuple(builder.segments), scene, points,
        tuple(scene.obstacles()),
    )  # fmt: skip


def moved(sim: SyntheticDemo, world2frame: np.ndarray) -> SyntheticDemo:
    """The same demonstration recorded in another frame: every pose, the scene's points and its
    true planes moved by the rigid transform ``world2frame`` (4, 4) (the default world's pose in
    that frame, as a demonstration recorded in another robot's base frame is). The rotation
    must keep z up (a turn about z): the world frame of every stage is z up."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from tacit.perception.synthetic.scene import PlaneTruth

    transform = np.asarray(world2frame, float)
    rot, shift = transform[:3, :3], transform[:3, 3]
    tilt = float(np.degrees(np.arccos(np.clip(rot[2, 2], -1.0, 1.0))))
    if tilt > 1e-6:
        raise InputError(
            f"the rotation must be about z (the world stays z up), got a tilt of {tilt:.3g} deg",
            "--move",
        )
    turn = Rotation.from_matrix(rot)

    def move(traj: Trajectory) -> Trajectory:
        quat = traj.quat.copy()
        seen = np.all(np.isfinite(quat), axis=1)  # gaps stay gaps
        quat[seen] = (turn * Rotation.from_quat(quat[seen])).as_quat()
        return replace(traj, position=traj.position @ rot.T + shift, quat=quat)

    planes = [
        PlaneTruth(p.id, rot @ p.point + shift, rot @ p.normal, p.axes @ rot.T, p.half, p.density)
        for p in sim.scene.planes
    ]
    # the clutter is already in the points; the moved scene keeps the true planes only
    return replace(
        sim,
        clean=move(sim.clean),
        demo=move(sim.demo),
        scene=Scene(planes),
        scene_points=sim.scene_points @ rot.T + shift,
        obstacles=tuple(_moved_obstacle(o, transform) for o in sim.obstacles),
    )


def _moved_obstacle(entry: dict, transform: np.ndarray) -> dict:
    """A ``tacit.scene`` box entry moved by ``transform`` (4, 4)."""
    from scipy.spatial.transform import Rotation

    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(entry["pose"][3:]).as_matrix()
    pose[:3, 3] = entry["pose"][:3]
    pose = transform @ pose
    quat = Rotation.from_matrix(pose[:3, :3]).as_quat()
    return {**entry, "pose": [*map(float, pose[:3, 3]), *map(float, quat)]}
