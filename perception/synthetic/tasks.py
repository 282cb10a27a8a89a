"""Built-in demonstration tasks in the default world (robot base at the origin, table z = 0).

The object frame is its tag's frame: upright objects carry the tag on top, z up. Each task varies
with the seed (start and goal within +-2 cm, durations and speeds within +-10 %) but keeps its
skills: see ``TASKS`` for what each one demonstrates.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.perception.synthetic.motion import MotionBuilder
from tacit.perception.synthetic.scene import Scene, board, leaning_board, table, tilted_table

UPRIGHT = (0.0, 0.0, 0.0, 1.0)
BOXES = [
    (np.array([0.25, 0.38, 0.05]), np.array([0.08, 0.08, 0.10])),
    (np.array([0.78, -0.40, 0.04]), np.array([0.10, 0.06, 0.08])),
]


def _rv(x: float = 0.0, y: float = 0.0, z: float = 0.0, degrees: bool = True) -> np.ndarray:
    """Quaternion of a rotation vector (deg by default)."""
    v = np.radians([x, y, z]) if degrees else np.array([x, y, z])
    return Rotation.from_rotvec(v).as_quat()


class _Vary:
    """Seeded small variations of a task's numbers."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def p(self, xyz, spread: float = 0.02) -> np.ndarray:
        return np.asarray(xyz, float) + self.rng.uniform(-spread, spread, 3) * [1, 1, 0.5]

    def s(self, value: float, spread: float = 0.10) -> float:
        return float(value * self.rng.uniform(1 - spread, 1 + spread))


def checkout_scan(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Pick an item up, hold it still mid-air at the scanner, put it down on the other side."""
    v = _Vary(rng)
    m = MotionBuilder(v.p([0.35, -0.25, 0.05]), UPRIGHT)
    m.dwell(v.s(1.2))
    m.reach(v.p([0.50, 0.0, 0.22]), v.s(1.6), orientation=_rv(x=40))
    m.dwell(v.s(2.2))
    m.reach(v.p([0.62, 0.25, 0.05]), v.s(1.6), orientation=UPRIGHT)
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


def carry_glass(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Orientation is free before filling, then upright: pause at the tap, slow steady carry."""
    v = _Vary(rng)
    m = MotionBuilder(v.p([0.35, -0.25, 0.10]), _rv(y=30))
    m.dwell(v.s(1.2))
    m.reach(v.p([0.42, -0.15, 0.25]), v.s(1.6), orientation=UPRIGHT)
    m.dwell(v.s(3.0))
    m.line(v.p([0.62, 0.20, 0.25]), speed=v.s(0.06), ramp=0.5)
    m.reach(v.p([0.62, 0.20, 0.10]), v.s(2.0))
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


def carry_over_box(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """A cup carried upright from one place on the table to another, over a box standing
    between them (15 cm high): the arm must lift it over, not sweep through."""
    v = _Vary(rng)
    m = MotionBuilder(v.p([0.45, -0.25, 0.05]), UPRIGHT)
    m.dwell(v.s(1.2))
    m.reach(v.p([0.48, -0.10, 0.28]), v.s(1.6))
    m.reach(v.p([0.48, 0.10, 0.28]), v.s(1.6))
    m.reach(v.p([0.45, 0.25, 0.05]), v.s(1.6))
    m.dwell(v.s(1.2))
    block = ("box-between", np.array([0.48, 0.0, 0.075]), np.array([0.16, 0.08, 0.15]))
    return m, Scene([table()], BOXES, blocks=[block])


def carry_under_shelf(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """A cup slid low along the table under a shelf (its underside 28 cm up): the arm must keep
    its elbow and wrist clear of the shelf while the cup passes beneath it."""
    v = _Vary(rng)
    m = MotionBuilder(v.p([0.50, -0.25, 0.06]), UPRIGHT)
    m.dwell(v.s(1.2))
    m.line(v.p([0.50, 0.25, 0.06]), speed=v.s(0.08), ramp=0.5)
    m.dwell(v.s(1.2))
    block = ("shelf", np.array([0.62, 0.0, 0.30]), np.array([0.20, 0.60, 0.04]))
    return m, Scene([table()], BOXES, blocks=[block])


def wipe_table(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """A sponge (tag 1.5 cm above the table) wiped in constant-speed circles, then a stroke."""
    v = _Vary(rng)
    z = 0.015
    m = MotionBuilder(v.p([0.40, -0.22, 0.15]), UPRIGHT)
    m.dwell(v.s(1.2))
    start = v.p([0.50, -0.06, z], 0.01)
    start[2] = z
    m.reach(start, v.s(1.6))
    m.circle(start + [0.0, 0.08, 0.0], speed=v.s(0.12), turns=2.0)
    m.line(start + [0.10, 0.20, 0.0], speed=v.s(0.16))
    m.reach(v.p([0.62, 0.22, 0.15]), v.s(1.5))
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


def write_board(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Straight strokes on a vertical board (x = 0.75, facing the robot), lifting in between."""
    v = _Vary(rng)
    pen = _rv(y=-90)  # object z along world -x: tag faces away from the board
    xb = 0.75 - 0.012  # reference point 12 mm in front of the board
    y0, y1 = -0.15 + rng.uniform(-0.02, 0.02), 0.12 + rng.uniform(-0.02, 0.02)
    m = MotionBuilder(v.p([0.45, -0.15, 0.20]), pen)
    m.dwell(v.s(1.2))
    for k, z in enumerate((0.36, 0.28, 0.20)):
        m.reach([xb - 0.06, y0, z], v.s(1.0 if k else 1.6))
        m.reach([xb, y0, z], v.s(0.6))
        m.line([xb, y1, z], speed=v.s(0.08))
        m.reach([xb - 0.06, y1, z], v.s(0.6))
    m.reach(v.p([0.50, 0.0, 0.20]), v.s(1.6))
    m.dwell(v.s(1.2))
    return m, Scene([table(), board()], BOXES)


def wipe_tilted(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Wipe a table that is not level in the robot's frame (tilted 5-50 deg about any horizontal
    axis): circles and a stroke in its plane, the sponge 1.5 cm above it."""
    v = _Vary(rng)
    tilt, azimuth = np.radians(rng.uniform(5.0, 50.0)), rng.uniform(0.0, 2.0 * np.pi)
    centre = np.array([0.5, 0.0, 0.1])
    plane, rot = tilted_table(tilt, azimuth, centre)
    n, (a, b) = plane.normal, plane.axes
    sponge = Rotation.from_matrix(rot).as_quat()  # the sponge's z along the table's normal

    def on(u: float, w: float, lift: float = 0.015) -> np.ndarray:
        return centre + u * a + w * b + lift * n

    u0, w0 = rng.uniform(-0.06, 0.0), rng.uniform(-0.1, -0.05)
    m = MotionBuilder(on(u0 - 0.1, w0, 0.15), sponge)
    m.dwell(v.s(1.2))
    m.reach(on(u0, w0), v.s(1.6))
    m.circle(on(u0, w0 + 0.07), speed=v.s(0.12), turns=2.0, normal=n)
    m.line(on(u0 + 0.1, w0 + 0.18), speed=v.s(0.14))
    m.reach(on(u0 + 0.15, w0 + 0.18, 0.15), v.s(1.5))
    m.dwell(v.s(1.2))
    # clutter stands on the level table top (through ``centre``) and tilts with it
    boxes = [
        (centre + [-0.2, 0.2, 0.05], np.array([0.08, 0.08, 0.10])),
        (centre + [0.2, -0.22, 0.04], np.array([0.10, 0.06, 0.08])),
    ]
    return m, Scene([plane], boxes, box_rotation=rot, box_pivot=centre)


def write_easel(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Straight strokes on a board leaning at 50-90 deg from horizontal (90: a wall), turned
    up to 30 deg about the vertical, the pen 12 mm in front of it, lifting in between."""
    v = _Vary(rng)
    lean = np.radians(rng.uniform(50.0, 90.0))
    azimuth = np.radians(rng.uniform(-30.0, 30.0))
    plane = leaning_board(lean, azimuth)
    n, (h, w) = plane.normal, plane.axes
    up = w if w[2] >= 0 else -w  # up the board
    # the pen: its z along the normal (the tag faces away from the board), x up the board
    pen = Rotation.from_matrix(np.column_stack([up, np.cross(n, up), n])).as_quat()

    def on(u: float, z: float, lift: float = 0.012) -> np.ndarray:
        return plane.point + u * h + z * up + lift * n

    u0, u1 = -0.15 + rng.uniform(-0.02, 0.02), 0.12 + rng.uniform(-0.02, 0.02)
    m = MotionBuilder(on(u0, 0.0, 0.25), pen)
    m.dwell(v.s(1.2))
    for k, z in enumerate((0.14, 0.06, -0.02)):
        m.reach(on(u0, z, 0.07), v.s(1.0 if k else 1.6))
        m.reach(on(u0, z), v.s(0.6))
        m.line(on(u1, z), speed=v.s(0.08))
        m.reach(on(u1, z, 0.07), v.s(0.6))
    m.reach(on(0.0, 0.0, 0.25), v.s(1.6))
    m.dwell(v.s(1.2))
    return m, Scene([table(), plane], BOXES)


def pour(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Tilt a bottle over a glass at a constant rate, hold while pouring, tilt back."""
    v = _Vary(rng)
    home = v.p([0.35, 0.20, 0.05])
    rate = v.s(0.6)
    m = MotionBuilder(home, UPRIGHT)
    m.dwell(v.s(1.2))
    m.reach(v.p([0.50, 0.0, 0.25]), v.s(1.8))
    m.rotate([1, 0, 0], rate, v.s(2.6))
    m.dwell(v.s(1.5))
    m.rotate([-1, 0, 0], rate, v.s(2.6))
    m.reach(home, v.s(1.8), orientation=UPRIGHT)
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


def shake_bottle(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Shake a bottle up and down at about 3 Hz by 3 cm, between two reaches."""
    v = _Vary(rng)
    m = MotionBuilder(v.p([0.40, -0.20, 0.05]), UPRIGHT)
    m.dwell(v.s(1.2))
    m.reach(v.p([0.50, 0.0, 0.25]), v.s(1.5))
    m.dwell(0.4)
    m.shake([0, 0, 1], frequency=v.s(3.0), amplitude=v.s(0.03), duration=v.s(3.0))
    m.dwell(0.4)
    m.reach(v.p([0.40, 0.20, 0.05]), v.s(1.5))
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


def turn_knob(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Turn a knob on a panel about its axis (world x) at a steady rate, in place."""
    v = _Vary(rng)
    grip = _rv(y=-90)
    m = MotionBuilder(v.p([0.40, -0.10, 0.12]), grip)
    m.dwell(v.s(1.2))
    m.reach(v.p([0.62, 0.05, 0.30]), v.s(1.6))
    m.rotate([-1, 0, 0], v.s(0.8), v.s(3.0))
    m.dwell(0.5)
    m.reach(v.p([0.45, 0.15, 0.15]), v.s(1.6))
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


def open_door(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Pull a door handle around a vertical hinge: constant angular velocity and speed."""
    v = _Vary(rng)
    hinge = np.array([0.70, -0.30, 0.30])
    m = MotionBuilder(v.p([0.35, -0.05, 0.10]), UPRIGHT)
    m.dwell(v.s(1.2))
    m.reach(hinge + [-0.30, 0.0, 0.0], v.s(1.6))
    m.dwell(0.4)
    m.rotate([0, 0, -1], v.s(0.4), v.s(3.2), center=hinge)
    m.dwell(0.4)
    m.reach(v.p([0.45, 0.15, 0.15]), v.s(1.6))
    m.dwell(v.s(1.2))
    return m, Scene([table()], BOXES)


_LO, _HI = np.array([0.32, -0.28, 0.08]), np.array([0.68, 0.28, 0.45])


def mixed(rng: np.random.Generator) -> tuple[MotionBuilder, Scene]:
    """Three to five skills composed at random, each from where the last one ended."""
    m = MotionBuilder(rng.uniform(_LO, _HI), UPRIGHT)
    m.dwell(rng.uniform(1.0, 1.5))
    skills = ["pause", "slow_line", "fast_line", "accelerate", "shake", "rotate", "wipe"]
    for name in rng.choice(skills, size=int(rng.integers(3, 6)), replace=False):
        _mixed_skill(m, str(name), rng)
    m.reach(rng.uniform(_LO, _HI), rng.uniform(1.4, 2.0))
    m.dwell(rng.uniform(1.0, 1.5))
    return m, Scene([table()], BOXES)


def _line_target(m: MotionBuilder, rng, length: float) -> np.ndarray:
    """A point about ``length`` away in a random direction, kept inside the workspace."""
    for _ in range(20):
        d = rng.normal(size=3)
        d[2] *= 0.4
        target = m.position + length * d / np.linalg.norm(d)
        if np.all(target >= _LO) and np.all(target <= _HI):
            return target
    return np.clip(m.position + length * (0.5 * (_LO + _HI) - m.position), _LO, _HI)


def _mixed_skill(m: MotionBuilder, name: str, rng: np.random.Generator) -> None:
    m.reach(rng.uniform(_LO, _HI), rng.uniform(1.3, 2.0))
    if name == "pause":
        m.dwell(rng.uniform(1.6, 3.0))
    elif name == "slow_line":
        m.line(_line_target(m, rng, rng.uniform(0.15, 0.25)), speed=rng.uniform(0.04, 0.075))
    elif name == "fast_line":
        m.line(_line_target(m, rng, rng.uniform(0.3, 0.4)), speed=rng.uniform(0.14, 0.2))
    elif name == "accelerate":
        d = _line_target(m, rng, 0.2) - m.position
        m.accelerate(d, acceleration=rng.uniform(0.15, 0.3), duration=rng.uniform(0.6, 0.9))
    elif name == "shake":
        axis = [0, 0, 1] if rng.random() < 0.5 else [0, 1, 0]
        m.shake(axis, rng.uniform(2.2, 5.0), rng.uniform(0.012, 0.035), rng.uniform(1.8, 3.0))
    elif name == "rotate":
        axis = rng.normal(size=3)
        m.rotate(axis, rng.uniform(0.35, 0.9), rng.uniform(2.2, 3.0))
    elif name == "wipe":
        start = np.array([rng.uniform(0.42, 0.55), rng.uniform(-0.15, 0.05), 0.015])
        m.reach(start, rng.uniform(1.3, 1.8))
        m.circle(start + [0.0, 0.07, 0.0], speed=rng.uniform(0.11, 0.15), turns=1.5)
        m.reach(start + [0.0, 0.0, 0.12], rng.uniform(1.0, 1.4))
    m.dwell(rng.uniform(0.3, 0.6))


TASKS: dict[str, Callable[[np.random.Generator], tuple[MotionBuilder, Scene]]] = {
    "checkout_scan": checkout_scan,
    "carry_glass": carry_glass,
    "wipe_table": wipe_table,
    "write_board": write_board,
    "wipe_tilted": wipe_tilted,
    "write_easel": write_easel,
    "pour": pour,
    "shake_bottle": shake_bottle,
    "turn_knob": turn_knob,
    "open_door": open_door,
    "mixed": mixed,
    "carry_over_box": carry_over_box,
    "carry_under_shelf": carry_under_shelf,
}

TABLE_TASKS = ("checkout_scan", "carry_glass", "wipe_table", "pour", "shake_bottle")

# the kinds a demonstrator would approve for each task: what makes the task succeed (the rest,
# such as the accelerations of every reach, is how this person happened to move)
RELEVANT: dict[str, tuple[str, ...]] = {
    "checkout_scan": ("intermediary_point", "orientation_hold"),  # the barcode to the scanner
    # the full glass is carried upright: its axis, not its whole orientation (the hand may turn
    # it about its axis; the axis hold is what a person means by "don't spill it")
    "carry_glass": ("intermediary_point", "speed_below", "constant_speed", "axis_hold"),
    "wipe_table": ("surface_proximity", "constant_speed"),
    "write_board": ("surface_proximity", "constant_speed"),
    "wipe_tilted": ("surface_proximity", "constant_speed"),
    "write_easel": ("surface_proximity", "constant_speed"),
    "pour": ("intermediary_point", "constant_angular_velocity"),
    "shake_bottle": ("shaking", "orientation_hold"),  # shaken upright, cap up
    "turn_knob": ("intermediary_point", "constant_angular_velocity"),
    "open_door": ("constant_angular_velocity", "constant_speed"),
    "mixed": ("intermediary_point", "speed_below", "surface_proximity", "shaking"),
    "carry_over_box": ("intermediary_point", "axis_hold"),
    "carry_under_shelf": ("constant_speed", "axis_hold"),
}
