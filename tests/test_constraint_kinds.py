"""One judge semantics: every kind's optimiser rows and its judge agree on the same motion.

For each kind, object motions inside its tolerance, on its edge (a hair inside) and outside are
built in closed form on knots at 20 Hz; the kind's rows, evaluated at the judge's own
tolerances (every aim 1, ``knots.rows_hold``), and the kind's judge (what ``metrics.json``
reports) must give the same verdict. Rows evaluated at the optimiser's aims must imply the
judge's ``held``. Shaking's frequency is the one figure no smooth row can express: there the rows
are a sufficient condition, stricter than the judge, and the test says so.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacit.features.constraints import (
    AngularVelocity,
    AxisHold,
    ConstantSpeed,
    Direction,
    JudgeConfig,
    ObjectMotion,
    OrientationHold,
    Shaking,
    SpeedLimit,
    SurfaceContact,
    Waypoint,
)
from tacit.features.constraints.base import inside
from tacit.features.constraints.knots import rows_hold
from tacit.features.constraints.surface_contact import Plane
from tacit.reconstruction.problem import OptimizerOptions

T = np.linspace(0.0, 4.0, 81)  # [s] knots at 20 Hz
P0 = np.array([0.45, 0.0, 0.25])  # [m]
EDGE = 1.0 - 1e-6  # a hair inside the tolerance
JUDGE = JudgeConfig()
AIMS = OptimizerOptions()


def poses(position: np.ndarray, rotation: Rotation | None = None) -> np.ndarray:
    """object2world (K, 4, 4) from positions (K, 3) and rotations (default: identity)."""
    out = np.tile(np.eye(4), (len(position), 1, 1))
    out[:, :3, 3] = position
    if rotation is not None:
        out[:, :3, :3] = rotation.as_matrix()
    return out


def still(offset=(0.0, 0.0, 0.0), rotvec=(0.0, 0.0, 0.0)) -> np.ndarray:
    rotation = Rotation.from_rotvec(np.tile(rotvec, (len(T), 1)))
    return poses(np.tile(P0 + np.asarray(offset), (len(T), 1)), rotation)


def line(velocity) -> np.ndarray:
    """Constant velocity (3,) [m/s] through P0 at t = 2 s."""
    return poses(P0 + np.outer(T - 2.0, velocity))


def spin(omega) -> np.ndarray:
    """Constant world angular velocity (3,) [rad/s]: R(t) = exp((t - 2) [omega])."""
    rotation = Rotation.from_rotvec(np.outer(T - 2.0, omega))
    return poses(np.tile(P0, (len(T), 1)), rotation)


def verdicts(c, motion: np.ndarray, extra=None, t: np.ndarray = T) -> tuple[bool, bool, bool]:
    """(judge held, rows hold at the judge's tolerances, rows hold at the optimiser's aims) on
    the motion (K, 4, 4) at knots ``t`` (K,) (default the 20 Hz ``T``)."""
    mask = inside(t, c.t_start, c.t_end)
    held = c.judge(ObjectMotion.from_poses(t, motion), mask, JUDGE).held(JUDGE.slack)
    return (
        held,
        rows_hold(c, t, motion, AIMS, JUDGE, extra, at_tolerance=True),
        rows_hold(c, t, motion, AIMS, JUDGE, extra, at_tolerance=False),
    )


def tilt(angle: float) -> np.ndarray:
    """A unit direction in the x-y plane ``angle`` [rad] off +x."""
    return np.array([math.cos(angle), math.sin(angle), 0.0])


WAYPOINT = Waypoint(
    id="w", t_start=1.0, t_end=3.0, position=tuple(P0), tolerance=0.01,
    orientation=(0.0, 0.0, 0.0, 1.0), orientation_tolerance=0.1,
)  # fmt: skip
SURFACE = SurfaceContact(
    id="s", t_start=1.0, t_end=3.0, plane=Plane((0.0, 0.0, 1.0), (0.0, 0.0, 0.2)),
    offset=0.05, path=tuple((t, P0[0] + 0.1 * (t - 2.0), P0[1], P0[2]) for t in (1.0, 2.0, 3.0)),
)  # fmt: skip
LIMIT = SpeedLimit(id="v", t_start=1.0, t_end=3.0, max_speed=0.1)
STEADY = ConstantSpeed(id="c", t_start=1.0, t_end=3.0, speed=0.1, tolerance=0.15)
ALONG = Direction(id="d", t_start=1.0, t_end=3.0, direction=(1.0, 0.0, 0.0))
UPRIGHT = OrientationHold(id="o", t_start=1.0, t_end=3.0, orientation=(0, 0, 0, 1), tolerance=0.1)
TURN = AngularVelocity(id="a", t_start=1.0, t_end=3.0, axis=(0.0, 0.0, 1.0), rate=0.5)
CUP = AxisHold(id="h", t_start=1.0, t_end=3.0, axis=(0.0, 0.0, 1.0), direction=(0, 0, 1),
              tolerance=0.25)  # fmt: skip
# a slanted object axis held along a slanted world direction: R0 maps the one onto the other
SLANT_R0 = Rotation.from_rotvec((0.3, -0.5, 0.2))
SLANT = AxisHold(id="h", t_start=1.0, t_end=3.0, axis=tuple(np.array([1.0, 2.0, 2.0]) / 3.0),
                 direction=tuple(SLANT_R0.apply(np.array([1.0, 2.0, 2.0]) / 3.0)),
                 tolerance=0.25)  # fmt: skip
TEN = math.radians(10.0)  # the judge's default direction tolerance
AXIS = math.radians(15.0)  # and angular-velocity axis tolerance


def turned(tilt: float, spin_rate: float = 0.0, spin_axis=(0.0, 0.0, 1.0), r0=None) -> np.ndarray:
    """Moving along x at 0.05 m/s, turning at ``spin_rate`` [rad/s] about the object's own
    ``spin_axis`` and tilted by ``tilt`` [rad] about a world axis perpendicular to the held
    direction: ``R(t) = tilt * r0 * spin(t)``; ``r0`` (default identity) places the object."""
    r0 = r0 or Rotation.identity()
    axis = r0.apply(spin_axis)
    across = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    tilted = Rotation.from_rotvec(tilt * across / np.linalg.norm(across))
    rotation = (
        tilted * r0 * Rotation.from_rotvec(np.outer(T - 2.0, spin_rate * np.asarray(spin_axis)))
    )
    return poses(P0 + np.outer(T - 2.0, (0.05, 0.0, 0.0)), rotation)


def _shift(offset) -> np.ndarray:
    out = np.zeros((len(T), 4, 4))
    out[:, :3, 3] = offset
    return out


def slide(offset) -> np.ndarray:
    """Along the surface-contact path (0.1 m/s along x through P0), moved by ``offset``."""
    return line((0.1, 0.0, 0.0)) + _shift(offset)


CASES = {
    "waypoint inside": (WAYPOINT, still((0.005, 0, 0), (0.05, 0, 0)), True),
    "waypoint on the edge": (WAYPOINT, still((0.01 * EDGE, 0, 0), (0.1 * EDGE, 0, 0)), True),
    "waypoint position outside": (WAYPOINT, still((0.012, 0, 0)), False),
    "waypoint orientation outside": (WAYPOINT, still((0, 0, 0), (0, 0.12, 0)), False),
    "surface inside": (SURFACE, slide((0, 0.005, 0.001)), True),
    "surface on the edge": (SURFACE, slide((0, 0.01 * EDGE, 0.002 * EDGE)), True),
    "surface distance outside": (SURFACE, slide((0, 0, 0.0025)), False),
    "surface path outside": (SURFACE, slide((0, 0.012, 0)), False),  # held needs the path too
    "speed limit inside": (LIMIT, line((0.09, 0, 0)), True),
    "speed limit on the edge": (LIMIT, line((0.105 * EDGE, 0, 0)), True),  # 5 % over: held
    "speed limit outside": (LIMIT, line((0.11, 0, 0)), False),
    "constant speed inside": (STEADY, line((0, 0.11, 0)), True),
    "constant speed on the edge": (STEADY, line((0, 0.115 * EDGE, 0)), True),
    "constant speed below": (STEADY, line((0, 0.08, 0)), False),
    "constant speed above": (STEADY, line((0, 0.12, 0)), False),
    "direction inside": (ALONG, line(0.05 * tilt(0.5 * TEN)), True),
    "direction on the edge": (ALONG, line(0.05 * tilt(TEN * EDGE)), True),
    "direction outside": (ALONG, line(0.05 * tilt(1.2 * TEN)), False),
    "direction backwards": (ALONG, line((-0.05, 0, 0)), False),
    "direction at rest": (ALONG, still(), True),  # a direction at rest is not judged: held
    "orientation inside": (UPRIGHT, still(rotvec=(0.05, 0, 0)), True),
    "orientation on the edge": (UPRIGHT, still(rotvec=(0, 0.1 * EDGE, 0)), True),
    "orientation outside": (UPRIGHT, still(rotvec=(0.12, 0, 0)), False),
    "angular velocity inside": (
        TURN,
        spin(0.55 * np.array([math.sin(0.1), 0, math.cos(0.1)])),
        True,
    ),
    "angular velocity rate on the edge": (TURN, spin((0, 0, 0.6 * EDGE)), True),
    "angular velocity axis on the edge": (
        TURN,
        spin(
            0.5
            / math.cos(AXIS * EDGE)
            * np.array([math.sin(AXIS * EDGE), 0, math.cos(AXIS * EDGE)])
        ),
        True,
    ),
    "angular velocity rate outside": (TURN, spin((0, 0, 0.62)), False),
    "angular velocity axis outside": (
        TURN,
        spin(0.5 / math.cos(0.3) * np.array([math.sin(0.3), 0, math.cos(0.3)])),
        False,
    ),  # fmt: skip
    "angular velocity backwards": (TURN, spin((0, 0, -0.5)), False),
    "axis hold inside, turning about the axis": (CUP, turned(0.15, spin_rate=3.0), True),
    "axis hold on the edge": (CUP, turned(0.25 * EDGE, spin_rate=1.0), True),
    "axis hold outside": (CUP, turned(0.28), False),
    "axis hold upside down": (CUP, turned(math.pi), False),
    "axis hold slanted inside": (SLANT, turned(0.2, 2.0, SLANT.axis, SLANT_R0), True),
    "axis hold slanted on the edge": (SLANT, turned(0.25 * EDGE, 0.5, SLANT.axis, SLANT_R0), True),
    "axis hold slanted outside": (SLANT, turned(0.27, 0.5, SLANT.axis, SLANT_R0), False),
}


@pytest.mark.parametrize("name", list(CASES))
def test_rows_and_judge_agree(name):
    c, motion, expected = CASES[name]
    held, rows_at_tolerance, rows_at_aims = verdicts(c, motion)
    assert held == expected, f"{name}: the judge says held={held}"
    assert rows_at_tolerance == held, f"{name}: rows at the tolerance {rows_at_tolerance}"
    assert not rows_at_aims or held, f"{name}: rows at the aims hold, the judge does not"


# Non-uniform knots (a refined layout's): a subset of T, 20 Hz over [0.8, 2.15] s, 10 Hz to
# 3.35 s, 5 Hz elsewhere, so the intervals [1, 3] s are non-uniform inside. Every case's motion is
# a line, a rest or a constant spin, whose differences are exact on any spacing: the expected
# verdicts stay, and the rows (``numpy.gradient`` weights and rotation logs on the knot times)
# must still agree with the judge.
NON_UNIFORM = np.array(
    sorted({*range(0, 16, 4), *range(16, 44), *range(44, 68, 2), *range(68, 81, 4), 80})
)


@pytest.mark.parametrize("name", list(CASES))
def test_rows_and_judge_agree_on_non_uniform_knots(name):
    c, motion, expected = CASES[name]
    t = T[NON_UNIFORM]
    assert len(np.unique(np.round(np.diff(t[inside(t, c.t_start, c.t_end)]), 9))) > 1
    held, rows_at_tolerance, rows_at_aims = verdicts(c, motion[NON_UNIFORM], t=t)
    assert held == expected, f"{name}: the judge says held={held}"
    assert rows_at_tolerance == held, f"{name}: rows at the tolerance {rows_at_tolerance}"
    assert not rows_at_aims or held, f"{name}: rows at the aims hold, the judge does not"


def test_the_aims_are_inside_the_tolerances():
    """A motion at the optimiser's aims is held; one a little beyond them fails the rows only."""
    held, _, at_aims = verdicts(WAYPOINT, still((0.0069, 0, 0)))
    assert held and at_aims
    held, _, at_aims = verdicts(WAYPOINT, still((0.0075, 0, 0)))
    assert held and not at_aims
    held, _, at_aims = verdicts(LIMIT, line((0.0899, 0, 0)))  # 90 % of the limit
    assert held and at_aims
    held, _, at_aims = verdicts(STEADY, line((0, 0.1034, 0)))  # 70 % of the 5 % band
    assert held and at_aims


def test_direction_rows_aimed_inside_hold_for_every_moving_speed():
    """The smoothing of the direction cone is chosen so that a knot that satisfies the aimed row
    and moves (speed >= v_rest) is within the tolerance: the slowest moving knots are the
    hardest."""
    from tacit.features.constraints.direction import cone_smoothing

    for tol in (math.radians(2.0), math.radians(10.0), math.radians(30.0)):
        aimed = AIMS.margin * tol
        eps = cone_smoothing(tol, aimed, JUDGE.v_rest)
        for speed in (JUDGE.v_rest, 2 * JUDGE.v_rest, 1.0):
            # the widest angle the row allows at this speed: |v_perp| from the row's equality
            angles = np.linspace(0.0, 2 * tol, 20001)
            v_par, v_perp = speed * np.cos(angles), speed * np.sin(angles)
            row = np.sqrt(v_perp**2 + eps**2) - eps - math.tan(aimed) * v_par
            widest = angles[row <= 0].max()
            assert widest <= tol + 1e-4, (math.degrees(tol), speed, math.degrees(widest))


SHAKE = Shaking(id="k", t_start=1.0, t_end=3.0, frequency=2.0, amplitude=0.02, axis=(0, 0, 1))
SHORT = Shaking(id="k", t_start=1.0, t_end=2.0, frequency=2.0, amplitude=0.02, axis=(0, 0, 1))


def shake(frequency: float, scale: float, like: Shaking = SHAKE) -> tuple[np.ndarray, np.ndarray]:
    """The faded sinusoid the rows follow over ``like``'s interval, at ``frequency`` and
    ``scale`` times the amplitude, and the extra variables that fit it (the line along the axis:
    offset and slope, the phase pair, and the judge's least-squares line along the axis: the
    knots are the judge's uniform grid)."""
    c = Shaking(id="k", t_start=like.t_start, t_end=like.t_end, frequency=frequency,
                amplitude=0.02, axis=(0, 0, 1))  # fmt: skip
    mask = inside(T, c.t_start, c.t_end)
    position = np.tile(P0, (len(T), 1))
    position[mask, 2] += scale * 0.02 * c.basis(T[mask])[0]
    extra = np.r_[P0[2], 0.0, scale * 0.02, 0.0]
    if not like.implies_amplitude(T[mask], AIMS, JUDGE):  # the judge's line is a variable too
        extra = np.r_[extra, np.polyfit(T[mask] - T[mask][0], position[mask, 2], 1)[::-1]]
    return poses(position), extra


def judged_amplitude(c: Shaking, motion: np.ndarray) -> float:
    mask = inside(T, c.t_start, c.t_end)
    return c.judge(ObjectMotion.from_poses(T, motion), mask, JUDGE).figures["amplitude"]


def test_a_long_shake_needs_only_the_tracking_rows():
    """Over two periods or more the faded sinusoid's rows keep the judge's amplitude inside its
    aim by themselves (Shaking.implies_amplitude); a short shake gets the judge's own figure."""
    assert SHAKE.implies_amplitude(T[inside(T, 1.0, 3.0)], AIMS, JUDGE)
    assert not SHORT.implies_amplitude(T[inside(T, 1.0, 2.0)], AIMS, JUDGE)
    for scale in (1.0, 1.05, 1.1):  # what the rows allow: held by the judge
        motion, extra = shake(2.0, scale)
        held, rows_at_tolerance, rows_at_aims = verdicts(SHAKE, motion, extra)
        assert rows_at_aims and rows_at_tolerance and held, scale
    motion, extra = shake(2.0, 0.69 / (judged_amplitude(SHAKE, shake(2.0, 1.0)[0]) / 0.02))
    assert verdicts(SHAKE, motion, extra)[:2] == (False, False)  # too small: both miss it


def test_a_short_shake_has_the_judges_amplitude_as_rows():
    unit = judged_amplitude(SHORT, shake(2.0, 1.0, SHORT)[0]) / 0.02  # the fades shrink it
    assert unit < 0.9
    for scale, expected in ((1.0, True), (1.3 * EDGE / unit, True), (1.32 / unit, False),
                            (0.7 / EDGE / unit, True), (0.68 / unit, False)):  # fmt: skip
        motion, extra = shake(2.0, scale, SHORT)
        held, rows_at_tolerance, rows_at_aims = verdicts(SHORT, motion, extra)
        assert held == expected and rows_at_tolerance == held, (scale, held, rows_at_tolerance)
        assert not rows_at_aims or held


def test_shaking_frequency_rows_are_a_sufficient_condition():
    # at the spec's frequency both hold; at 1.5 times it both miss
    assert verdicts(SHAKE, *shake(2.0, 1.0))[:2] == (True, True)
    motion, extra = shake(3.0, 1.0)
    assert verdicts(SHAKE, motion, extra)[:2] == (False, False)
    # 10 % off: the judge holds it (20 % band), the rows (a sinusoid at exactly 2 Hz) do not
    motion, extra = shake(2.2, 1.0)
    held, rows_at_tolerance, _ = verdicts(SHAKE, motion, extra)
    assert held and not rows_at_tolerance


def test_shaking_rows_measure_only_the_motion_along_the_axis():
    """The judge measures the motion along the axis, less a line in time: a shake carried 5 cm
    across the axis, wobbling 5 mm sideways at its own frequency and drifting along the axis at
    1 cm/s is held by the judge, and by the rows too (at the tolerances and at the aims); the
    same shake across the axis is missed by both."""
    for c in (SHAKE, SHORT):
        mask = inside(T, c.t_start, c.t_end)
        wave = 0.02 * c.basis(T[mask])[0]
        carried = np.tile(P0, (len(T), 1))
        carried[:, 0] += 0.05 * np.clip((T - 1.0) / 2.0, 0.0, 1.0)  # [m] across the axis
        carried[mask, 1] += 0.005 * np.cos(2.0 * np.pi * c.frequency * T[mask])
        carried[:, 2] += 0.01 * (T - 2.0)  # [m] along it, a line
        shaken = carried.copy()
        shaken[mask, 2] += wave
        assert verdicts(c, poses(shaken)) == (True, True, True), c.t_end
        across = carried.copy()
        across[mask, 0] += wave
        assert verdicts(c, poses(across))[:2] == (False, False), c.t_end


def test_a_short_shake_on_non_uniform_knots_has_rows_that_agree_with_the_judge():
    """The judge's amplitude rows resample onto the judge's own grid (the median spacing) from
    any knots: on knots 40 Hz over the first half of the shake and 20 Hz over the second, the
    rows at the tolerance and the judge agree on the edges of the amplitude band."""
    t = np.r_[np.arange(0.0, 1.5, 0.025), np.arange(1.5, 4.0 + 1e-9, 0.05)]
    mask = inside(t, SHORT.t_start, SHORT.t_end)
    assert not SHORT.implies_amplitude(t[mask], AIMS, JUDGE)  # the exact rows
    wave = SHORT.basis(t[mask])[0]

    def motion(scale: float) -> tuple[np.ndarray, np.ndarray]:
        position = np.tile(P0, (len(t), 1))
        position[mask, 2] += scale * 0.02 * wave
        line = np.polyfit(_grid(t[mask]) - t[mask][0], _on_grid(t[mask], position[mask, 2]), 1)
        return poses(position), np.r_[P0[2], 0.0, scale * 0.02, 0.0, line[::-1]]

    unit = (
        SHORT.judge(ObjectMotion.from_poses(t, motion(1.0)[0]), mask, JUDGE).figures["amplitude"]
        / 0.02
    )
    for scale, expected in ((1.0, True), (1.3 * EDGE / unit, True), (1.32 / unit, False),
                            (0.7 / EDGE / unit, True), (0.68 / unit, False)):  # fmt: skip
        pose, extra = motion(scale)
        held, rows_at_tolerance, rows_at_aims = verdicts(SHORT, pose, extra, t=t)
        assert held == expected and rows_at_tolerance == held, (scale, held, rows_at_tolerance)
        assert not rows_at_aims or held


def _grid(t: np.ndarray) -> np.ndarray:
    """The judge's uniform resampling grid of samples at ``t`` (its median spacing)."""
    dt = float(np.median(np.diff(t)))
    return np.arange(t[0], t[-1] + 0.5 * dt, dt)


def _on_grid(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.interp(_grid(t), t, x)
