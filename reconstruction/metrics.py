"""The independent checker: judge any joint trajectory (optimised, cloned, ...) against a spec.

Nothing here comes from the optimiser: the object's poses are recomputed from the joint
trajectory by the robot's Pinocchio forward kinematics (``Robot.object_placements``:
``object2world = base2world * ee2base(q) * object2ee``), velocities by the judge's finite
differences of those poses on the trajectory's own time axis
(``features.constraints.base.velocity``: ``numpy.gradient``, second order, any spacing), and
every constraint is measured by its kind's own judge (``Constraint.judge``, one module per kind
in ``features.constraints``) the same way for every method. The optimiser's rows aim inside
exactly these measures. Times are spec times: seconds from the start of the demonstration.

Per constraint (``id``, ``kind``, ``t_start``, ``t_end``, ``samples``, ``held``): ``measures``,
every figure that decides ``held``, each ``{name, what, value, tolerance, unit, held}``; the
constraint is held when all are. ``error``, ``unit`` and ``tolerance`` are its main (first)
measure's, and every measure's value also appears under its ``name`` with the kind's further
figures:

===================  ==========================================================================
kind                 measures (tolerance) and figures
===================  ==========================================================================
waypoint             ``waypoint_error`` [m] max distance to ``position`` (``tolerance``);
                     ``orientation_error`` [rad] max angle to ``orientation`` (when given)
surface_contact      ``surface_distance_error`` [m] max ``|height - offset|`` (2 mm);
                     ``path_error`` [m] max in-plane distance to the path at the same time (1 cm)
speed_limit          ``speed_limit_excess`` [m/s] ``max(speed - max_speed, 0)`` (5 % of
                     ``max_speed``); ``peak_speed``
constant_speed       ``constant_speed_error`` [1] max ``|speed - speed| / speed``; ``mean_speed``
direction            ``direction_error`` [rad] max angle of the velocity to ``direction`` while
                     moving (none moving: 0); ``moving_fraction``
orientation_hold     ``max_angle`` [rad] max angle to ``orientation`` (``tolerance``);
                     ``orientation_error``: its excess over the tolerance (0 when held)
axis_hold            ``max_angle`` [rad] max angle of ``R axis`` to ``direction``
                     (``tolerance``); ``tilt_error``: its excess (0 when held)
angular_velocity     ``rate_error`` [1] relative; ``axis_error`` [rad] of the turning samples
shaking              ``frequency_error`` [1] (20 %), ``amplitude_error`` [1] (30 %) of the motion
                     along ``axis``; measured ``frequency`` [Hz] and ``amplitude`` [m]
===================  ==========================================================================

Defaults of the tolerances: :class:`MetricsConfig` (``features.constraints.JudgeConfig``, read
from ``core.defaults``). Whole-trajectory figures: joint-limit and velocity-limit violations (max
excess and the number of samples that violate), ``effort`` (:func:`effort_figures`: peak
joint effort per joint as a share of its URDF limit; a sample over a limit is a violation like a
velocity one), jerk (RMS of the third derivative of ``q``),
peak joint acceleration, the object's path length, duration, start and goal errors, the solve
time given by the caller, ``held``/``total``/``all_held`` and ``missed`` (the ids not held).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from tacit.core.errors import InputError
from tacit.core.fileio import write_json
from tacit.features.constraints.anchor import Anchor
from tacit.features.constraints.base import (
    Constraint,
    JudgeConfig,
    ObjectMotion,
    Verdict,
    inside,
)
from tacit.features.constraints.shaking import shaking_figures
from tacit.features.spec import TaskSpec
from tacit.reconstruction.methods import Replay

if TYPE_CHECKING:
    import pinocchio as pin

    from tacit.robots.registry import Robot

__all__ = [
    "Checker",
    "MetricsConfig",
    "ObjectMotion",
    "comparison_table",
    "constraint_entry",
    "method_names",
    "metrics_document",
    "object_motion",
    "pose7",
    "shaking_figures",
    "write_metrics",
]

# The tolerances that decide ``held`` are the judge's, shared with the optimiser's rows.
MetricsConfig = JudgeConfig


def pose7(placement: pin.SE3) -> list[float]:
    """``[x, y, z, qx, qy, qz, qw]`` of a placement (metres, unit quaternion scalar last)."""
    import pinocchio as pin

    return [float(v) for v in pin.SE3ToXYZQUAT(placement)]


def object_motion(robot: Robot, t: np.ndarray, q: np.ndarray) -> ObjectMotion:
    """The held object's motion along joint positions ``q`` (N, nq) at times ``t`` (N,) [s], by
    the robot's Pinocchio forward kinematics and the judge's differences."""
    return ObjectMotion.from_poses(np.asarray(t, float), robot.object_placements(q))


def _finite(value: Any) -> Any:
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else None
    return value


def _derivative(t: np.ndarray, values: np.ndarray, order: int) -> np.ndarray:
    out = values
    for _ in range(order):
        out = np.gradient(out, t, axis=0, edge_order=2 if len(t) > 2 else 1)
    return out


def constraint_entry(c: Constraint, verdict: Verdict, samples: int, slack: float) -> dict:
    """A constraint's ``metrics.json`` entry from its verdict (see the module docstring)."""
    main = verdict.measures[0]
    out: dict[str, Any] = {
        "id": c.id,
        "kind": c.kind,
        "t_start": c.t_start,
        "t_end": c.t_end,
        "samples": int(samples),
        "held": bool(verdict.held(slack)),
        "error": _finite(main.value),
        "unit": main.unit,
        "tolerance": float(main.tolerance),
        "measures": [
            {
                "name": m.name,
                "what": m.what,
                "value": _finite(m.value),
                "tolerance": float(m.tolerance),
                "unit": m.unit,
                "held": bool(m.held(slack)),
            }
            for m in verdict.measures
        ],
    }
    for m in verdict.measures:
        out[m.name] = _finite(m.value)
    out.update({k: _finite(v) for k, v in verdict.figures.items()})
    return out


class Checker:
    """Judges joint trajectories of one robot against one spec; every method the same way."""

    def __init__(
        self,
        robot: Robot,
        spec: TaskSpec | Mapping[str, Any],
        config: MetricsConfig | None = None,
        payload: float = 0.0,
    ):
        self.robot = robot
        self.spec = spec if isinstance(spec, TaskSpec) else TaskSpec.from_dict(spec)
        self.config = config or MetricsConfig()
        self.payload = float(payload)  # [kg] at the object frame, for the efforts

    def evaluate(self, t: np.ndarray, q: np.ndarray, solve_time: float | None = None) -> dict:
        """The metrics of one method (a ``metrics.json`` entry): ``t`` (N,) [s], ``q`` (N, nq)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape != (len(t), self.robot.nq) or len(t) < 2:
            raise InputError(
                f"expected a joint trajectory of at least 2 samples, q of shape "
                f"({len(t)}, {self.robot.nq}); got {q.shape}",
                "joint trajectory",
            )
        if np.any(np.diff(t) <= 0):
            raise InputError("expected strictly increasing times", "joint trajectory")
        motion = object_motion(self.robot, t, q)
        constraints = [self.judge(c, motion) for c in self.spec.constraints]
        joints = self._joint_figures(t, q)
        joints["effort"] = effort_figures(self.robot, t, q, self.payload, self.config.slack)
        held = sum(c["held"] for c in constraints)
        start = Anchor("start", self.spec.start.position, self.spec.start.orientation)
        goal = Anchor("goal", self.spec.goal.position, self.spec.goal.orientation)
        return {
            "duration": float(t[-1] - t[0]),
            "samples": len(t),
            "rate": float((len(t) - 1) / (t[-1] - t[0])),
            "solve_time": _finite(None if solve_time is None else float(solve_time)),
            "path_length": float(np.linalg.norm(np.diff(motion.position, axis=0), axis=1).sum()),
            **joints,
            "start": start.errors(motion),
            "goal": goal.errors(motion),
            "constraints": constraints,
            "held": int(held),
            "total": len(constraints),
            "missed": [c["id"] for c in constraints if not c["held"]],
            "all_held": bool(
                held == len(constraints)
                and joints["joint_limits"]["violations"] == 0
                and joints["velocity_limits"]["violations"] == 0
                and joints["effort"]["violations"] == 0
            ),
        }

    def judge(self, constraint: Constraint, motion: ObjectMotion) -> dict:
        """The ``metrics.json`` entry of one constraint over its interval (its kind's judge on
        the samples :func:`features.constraints.base.inside` selects)."""
        mask = inside(motion.t, constraint.t_start, constraint.t_end)
        verdict = constraint.judge(motion, mask, self.config)
        return constraint_entry(constraint, verdict, int(mask.sum()), self.config.slack)

    def _joint_figures(self, t: np.ndarray, q: np.ndarray) -> dict:
        robot, slack = self.robot, self.config.slack
        excess = np.maximum(np.maximum(robot.lower - q, q - robot.upper), 0.0)
        qd = _derivative(t, q, 1)
        qd_excess = np.maximum(np.abs(qd) - robot.velocity_limit, 0.0)
        qdd = _derivative(t, q, 2)
        jerk = _derivative(t, q, 3)
        return {
            "joint_limits": {
                "max_violation": float(excess.max()),  # [rad]
                "violations": int(np.any(excess > slack, axis=1).sum()),  # samples
            },
            "velocity_limits": {
                "max_violation": float(qd_excess.max()),  # [rad/s]
                "violations": int(np.any(qd_excess > slack, axis=1).sum()),
                "peak_ratio": float(np.max(np.abs(qd) / robot.velocity_limit)),  # [1]
            },
            "max_joint_acceleration": float(np.abs(qdd).max()),  # [rad/s^2]
            "jerk": float(np.sqrt(np.mean(jerk**2))),  # [rad/s^3] RMS over samples and joints
        }


EFFORT_RATE = 100.0  # [Hz] at least: the rate the efforts are judged at along the spline


def effort_figures(
    robot: Robot, t: np.ndarray, q: np.ndarray, payload: float = 0.0, slack: float = 1e-6
) -> dict:
    """Peak ``|effort|`` per joint as a share of its URDF limit (``peak_share``: joint name ->
    share, None for a joint without a limit; ``max_share`` over them), and ``violations``, the
    samples where a joint exceeds its limit. The efforts are ``pinocchio.rnea`` with the
    payload [kg] at the object frame along the one interpolation through the samples
    (``reconstruction.interpolation.KnotSpline``, as ``tacit export`` sends them) at
    :data:`EFFORT_RATE` or the replay's own rate, whichever is higher."""
    from tacit.reconstruction.export import effort_limits, efforts
    from tacit.reconstruction.interpolation import KnotSpline

    spline = KnotSpline.through(t, q)
    own = (len(t) - 1) / max(float(t[-1] - t[0]), 1e-9)
    s = spline.sample(max(EFFORT_RATE, own))
    share = np.abs(efforts(robot, s.q, s.qd, s.qdd, payload)) / effort_limits(robot)
    peak = share.max(axis=0)
    known = np.isfinite(effort_limits(robot))
    return {
        "peak_share": {
            n: float(p) if k else None
            for n, p, k in zip(robot.joint_names, peak, known, strict=True)
        },
        "max_share": float(peak[known].max()) if known.any() else None,  # [1]
        "violations": int(np.any(share > 1.0 + slack, axis=1).sum()),  # samples
        "samples": len(s.t),
        "payload": float(payload),  # [kg]
    }


def metrics_document(
    robot: Robot,
    spec: TaskSpec | Mapping[str, Any],
    methods: Mapping[str, Replay | tuple[np.ndarray, np.ndarray, float | None]],
    config: MetricsConfig | None = None,
    payload: float = 0.0,
) -> dict:
    """The ``metrics.json`` document (docs/formats.md, "metrics.json").

    ``methods`` maps a method name (``"optimized"``, ``"cloned"``, any other baseline) to its
    ``reconstruction.methods.Replay`` or ``(t (N,) [s], q (N, nq) [rad], solve_time [s] or
    None)``; each becomes one entry, in that order.
    Top level: ``robot`` (registered name or URDF path), ``ee_frame``, ``grasp`` (object pose in
    the ee frame) and ``base`` (robot base in the world) as ``[x, y, z, qx, qy, qz, qw]``,
    ``joint_names``, ``methods`` (the names, in order), then one entry per method.
    """
    checker = Checker(robot, spec, config, payload)
    doc: dict[str, Any] = {
        # a registered name, or the URDF's path, so that other tools can load the same robot
        "robot": robot.source or robot.name,
        "ee_frame": robot.ee_frame,
        "grasp": pose7(robot.grasp),
        "base": pose7(robot.base),
        "joint_names": robot.joint_names,
        "payload": float(payload),  # [kg] at the object frame (tacit export reads it)
        "methods": list(methods),
    }
    for name, value in methods.items():
        replay = Replay.of(value)
        doc[name] = checker.evaluate(replay.t, replay.q, replay.solve_time)
    return doc


def write_metrics(path: str | os.PathLike, document: dict) -> None:
    """Write ``metrics.json`` atomically."""
    write_json(path, document)


def method_names(document: dict) -> list[str]:
    """The methods of a metrics document, in order (``methods``, else every entry that has
    ``constraints``)."""
    names = document.get("methods")
    if names is None:
        names = [k for k, v in document.items() if isinstance(v, dict) and "constraints" in v]
    return [n for n in names if isinstance(document.get(n), dict)]


def _number(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4g}"


def _effort_cell(entry: dict) -> str:
    """The comparison table's effort cell: the largest share of a limit, and the violations."""
    effort = entry.get("effort") or {}
    if effort.get("max_share") is None:
        return "n/a"
    over = effort.get("violations", 0)
    return f"{effort['max_share']:.2f}" + (f" ({over} over)" if over else "")


def comparison_table(document: dict, methods: tuple[str, ...] | None = None) -> str:
    """A plain-text table: one row per measure of every constraint (the measure, its unit and
    its tolerance, then its value and held/MISSED per method), then whole-trajectory figures.

    The value is always the measure itself in its unit (an error, a distance, an angle, an
    excess over a limit: see ``metrics`` module docstring), the tolerance beside it decides
    held; a constraint is held when every one of its rows is. ``methods``: which and in which
    order (default all of the document's)."""
    present = [m for m in (methods or method_names(document)) if m in document]
    if not present:
        return "(no method in the metrics)"
    rows = [["constraint", "kind", "measure", "unit", "tolerance", *present]]

    def measures(entry: dict) -> list[dict]:
        if entry.get("measures"):
            return entry["measures"]
        return [{"what": "error", "value": entry.get("error"), "unit": entry.get("unit", ""),
                 "tolerance": entry.get("tolerance"), "held": entry["held"]}]  # fmt: skip

    for i, ref in enumerate(document[present[0]]["constraints"]):
        per_method = [measures(document[m]["constraints"][i]) for m in present]
        for j, measure in enumerate(per_method[0]):
            tol = measure.get("tolerance")
            cells = [
                f"{_number(ms[j]['value'])} {'held' if ms[j]['held'] else 'MISSED'}"
                for ms in per_method
            ]
            first = j == 0
            rows.append(
                [ref["id"] if first else "", ref["kind"] if first else "", measure["what"],
                 measure["unit"], "" if tol is None else f"{tol:.4g}", *cells]
            )  # fmt: skip
    summary = [
        ("constraints held", lambda d: f"{d['held']}/{d['total']}"),
        ("joint-limit violations", lambda d: str(d["joint_limits"]["violations"])),
        ("velocity-limit violations", lambda d: str(d["velocity_limits"]["violations"])),
        ("peak effort [share of limit]", _effort_cell),
        ("jerk [rad/s^3]", lambda d: f"{d['jerk']:.4g}"),
        ("path length [m]", lambda d: f"{d['path_length']:.4g}"),
        ("duration [s]", lambda d: f"{d['duration']:.4g}"),
        (
            "solve time [s]",
            lambda d: "n/a" if d["solve_time"] is None else f"{d['solve_time']:.3g}",
        ),
    ]
    if any(document[m].get("collisions") for m in present):
        summary += [
            ("samples in collision", lambda d: _collision_cell(d, "samples")),
            ("min clearance [m]", lambda d: _collision_cell(d, "min_clearance")),
        ]
    for label, fmt in summary:
        rows.append([label, "", "", "", ""] + [fmt(document[m]) for m in present])
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def _collision_cell(entry: dict, what: str) -> str:
    """A method's collision figure for the table: the samples in collision (of how many, and
    the deepest pair) or the minimum clearance [m]."""
    c = entry.get("collisions")
    if not c:
        return "n/a"
    if what == "min_clearance":
        return _number(c["min_clearance"])
    if not c["samples"]:
        return f"0/{c['of']}"
    w = c["worst"]
    return f"{c['samples']}/{c['of']} {w['link']}:{w['obstacle']}"
