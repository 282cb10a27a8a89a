"""Ground truth by definition: every kind (docs/formats.md) labelled on the noise-free motion.

The labeller reads the definitions literally on the dense, exact motion of the generator (no
noise, no tracker): velocities by central differences at 200 Hz, no smoothing. "Maximal
interval" for the band criteria (constant speed, direction, angular velocity, orientation hold)
is found longest first: the longest interval on which the criterion holds is taken, then the
time before and after it is searched the same way. On the generator's motions (plateaus joined
by ramps) this is the plateau plus the parts of its ramps that lie inside the band.

Movements are the stretches between rests (the start's, the goal's, each halt, each pause below
``v_rest`` of at least ``min_dwell``). Every kind is labelled by its definition alone; the
labels are then nested as detect nests its features (``features.nesting``).

Truth whose duration or magnitude lies within ``truth.optional_margin`` (15 %) of a threshold is
marked ``optional``. Shaking is labelled over each ``shake`` primitive whose frequency, amplitude,
reversal count and duration meet the definition (its reversals are exact there and nowhere else:
every other primitive moves in one direction between rests).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from tacit.core.trajectory import Trajectory
from tacit.features.config import DetectionConfig
from tacit.features.detectors import common
from tacit.features.detectors.axis_hold import mean_axes
from tacit.features.detectors.band import longest_intervals
from tacit.features.feature import FORMAT, VERSION
from tacit.features.kind import Run, run_order
from tacit.features.nesting import nest_dicts

LABEL_RATE = 25.0  # [Hz] decimation for the greedy band searches


def inclusive_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a boolean array, as *inclusive* index pairs ``(start, end)``
    (``features.detectors.common.runs`` gives the same runs half open, ``[start, stop)``)."""
    start, stop = common.runs(mask)
    return list(zip(start.tolist(), (stop - 1).tolist(), strict=True))


class Exact:
    """Exact kinematics of a dense noise-free trajectory."""

    def __init__(self, traj: Trajectory):
        self.t = traj.t
        self.position = traj.position
        self.quat = traj.quat
        self.velocity = np.gradient(traj.position, traj.t, axis=0)
        self.speed = np.linalg.norm(self.velocity, axis=-1)
        rot = traj.rotation
        dt = np.diff(traj.t)
        w = (rot[1:] * rot[:-1].inv()).as_rotvec() / dt[:, None]
        self.omega = np.vstack([w[:1], 0.5 * (w[1:] + w[:-1]), w[-1:]])
        self.dspeed = np.gradient(self.speed, traj.t)


def label(
    clean: Trajectory,
    surfaces: Sequence[dict] = (),
    segments: Sequence = (),
    config: DetectionConfig | None = None,
) -> list[dict]:
    """Ground-truth features (dicts in the features-file format, ``approved: true``)."""
    cfg = config or DetectionConfig()
    run = Run(signals=Exact(clean), config=cfg, surfaces=surfaces, segments=segments)
    for kind in run_order():  # every kind's rule (features.kinds), those another reads first
        run.found[kind.kind] = kind.truth(run)
    found = [f for labels in run.found.values() for f in labels]
    counts: dict[str, int] = {}
    out = []
    for f in sorted(found, key=lambda f: (f["t_start"], f["kind"])):
        k = counts.get(f["kind"], 0) + 1  # ids as features.io.assign_ids: <kind>-<k>, k from 1
        counts[f["kind"]] = k
        out.append({"id": f"{f['kind']}-{k}", **f, "approved": True, "score": 1.0})
    nest_dicts(out)  # phases and details as detect nests them
    return out


def labels_document(
    labels: Sequence[dict],
    surfaces: Sequence[dict],
    config: DetectionConfig | None = None,
    demo: str = "demo.csv",
) -> dict:
    """A ground-truth labels file (the features format, docs/formats.md) around ``labels``."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "demo": demo,
        "parameters": (config or DetectionConfig()).to_dict(),
        "surfaces": list(surfaces),
        "features": list(labels),
    }


def _feature(kind: str, t0: float, t1: float, optional: bool, **fields) -> dict:
    return {
        "kind": kind,
        "t_start": round(float(t0), 4),
        "t_end": round(float(t1), 4),
        "optional": bool(optional),
        **fields,
    }


def decimated(run: Run) -> Exact:
    """The run's exact motion decimated to ``LABEL_RATE`` (once per run) for the band searches."""
    return run.shared("decimated", lambda: decimate(run.signals))


def decimate(ex: Exact) -> Exact:
    step = max(1, int(round(1.0 / (LABEL_RATE * np.median(np.diff(ex.t))))))
    dec = object.__new__(Exact)
    for name in ("t", "position", "quat", "velocity", "speed", "omega", "dspeed"):
        setattr(dec, name, getattr(ex, name)[::step])
    return dec


def intermediary_points(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    ip, v_rest, margin = cfg.intermediary_point, cfg.motion.v_rest, cfg.truth.optional_margin
    # pieces shorter than a quarter of min_dwell (a shake's reversals) neither count nor merge
    piece = ip.min_dwell / 4.0
    halts = [
        (a, b)
        for a, b in inclusive_runs(ex.speed < v_rest)
        if a > 0 and b < len(ex.t) - 1 and ex.t[b] - ex.t[a] >= piece
    ]
    merged: list[list[int]] = []
    for a, b in halts:
        if merged:
            pa, pb = merged[-1]
            prev = ex.position[pa : pb + 1].mean(axis=0)
            here = ex.position[a : b + 1].mean(axis=0)
            close = np.linalg.norm(prev - here) < ip.min_separation
            if close and ex.t[a] - ex.t[pb] < ip.min_dwell:
                merged[-1][1] = b
                continue
        merged.append([a, b])
    out = []
    for a, b in merged:
        dur = ex.t[b] - ex.t[a]
        if dur < ip.min_dwell * (1 - margin):
            continue
        optional = dur < ip.min_dwell * (1 + margin)
        pos = ex.position[a : b + 1].mean(axis=0)
        out.append(
            _feature(
                "intermediary_point", ex.t[a], ex.t[b], optional, position=pos.round(5).tolist()
            )
        )
    return out


def movement(ex: Exact, halts: Sequence[dict], cfg: DetectionConfig) -> list[dict]:
    """Movements between rests: the start's and the goal's, the halts, and the pauses below
    ``v_rest`` of at least ``min_dwell``. A movement bounded by a pause within the optional
    margin of ``min_dwell`` (or split by one just shorter) is optional: a detector may read that
    pause either way."""
    min_dwell, margin = cfg.intermediary_point.min_dwell, cfg.truth.optional_margin
    n = len(ex.t)
    rest = np.zeros(n, bool)
    near = np.zeros(n, bool)  # pauses whose length is within the margin of min_dwell
    for a, b in inclusive_runs(ex.speed < cfg.motion.v_rest):
        dur = ex.t[b] - ex.t[a]
        if a == 0 or b == n - 1 or dur >= min_dwell:
            rest[a : b + 1] = True
        if 0 < a and b < n - 1 and abs(dur - min_dwell) < margin * min_dwell:
            near[max(a - 1, 0) : b + 2] = True
    for h in halts:
        rest |= (ex.t >= h["t_start"]) & (ex.t <= h["t_end"])
    ip = cfg.intermediary_point
    out = []
    for a, b in inclusive_runs(~rest):
        shift = float(np.linalg.norm(ex.position[b] - ex.position[a]))
        if b <= a or (shift < ip.min_separation and ex.t[b] - ex.t[a] < min_dwell):
            continue  # a tremor between two rests is not a movement (as detect)
        lo, hi = max(a - 1, 0), min(b + 2, n)
        optional = bool(near[lo:hi].any())
        out.append(_feature("movement", ex.t[a], ex.t[b], optional))
    return out


def surface_proximity(ex: Exact, surfaces: Sequence[dict], cfg: DetectionConfig) -> list[dict]:
    sp, margin = cfg.surface_proximity, cfg.truth.optional_margin
    out = []
    for s in surfaces:
        normal, point = np.asarray(s["normal"], float), np.asarray(s["point"], float)
        axes, extent = np.asarray(s["axes"], float), np.asarray(s["extent"], float)
        rel = ex.position - point
        dist = rel @ normal
        uv = rel @ axes.T
        inside = np.all((uv >= extent[:, 0] - sp.margin) & (uv <= extent[:, 1] + sp.margin), axis=1)
        near = inside & (dist >= -sp.behind) & (dist <= sp.d_max)
        for a, b in inclusive_runs(near):
            dur = ex.t[b] - ex.t[a]
            if dur < sp.min_duration * (1 - margin):
                continue
            mean = float(dist[a : b + 1].mean())
            optional = dur < sp.min_duration * (1 + margin) or mean > sp.d_max * (1 - margin)
            out.append(
                _feature(
                    "surface_proximity",
                    ex.t[a],
                    ex.t[b],
                    optional,
                    surface=s["id"],
                    distance=round(mean, 5),
                )
            )
    return out


def speed_below(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    sb, v_rest, margin = cfg.speed_below, cfg.motion.v_rest, cfg.truth.optional_margin
    out = []
    for a, b in inclusive_runs((ex.speed >= v_rest) & (ex.speed < sb.threshold)):
        dur = ex.t[b] - ex.t[a]
        if dur < sb.min_duration * (1 - margin):
            continue
        vmax = float(ex.speed[a : b + 1].max())
        optional = dur < sb.min_duration * (1 + margin) or vmax > sb.threshold * (1 - margin)
        out.append(
            _feature(
                "speed_below",
                ex.t[a],
                ex.t[b],
                optional,
                threshold=sb.threshold,
                max_speed=round(vmax, 5),
            )
        )
    return out


def acceleration(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    ac, margin = cfg.acceleration, cfg.truth.optional_margin
    out = []
    eps = 1e-3  # [m/s^2] a plateau's numerical ripple is not a rise
    for kind, mask in (("accelerating", ex.dspeed > eps), ("decelerating", ex.dspeed < -eps)):
        for a, b in inclusive_runs(mask):
            dur = ex.t[b] - ex.t[a]
            if dur <= 0:
                continue
            rate = (ex.speed[b] - ex.speed[a]) / dur
            if dur < ac.min_duration * (1 - margin) or abs(rate) < ac.min_acceleration * (
                1 - margin
            ):
                continue
            optional = dur < ac.min_duration * (1 + margin)
            optional |= abs(rate) < ac.min_acceleration * (1 + margin)
            out.append(_feature(kind, ex.t[a], ex.t[b], optional, acceleration=round(rate, 5)))
    return out


def shaking(segments: Sequence, cfg: DetectionConfig) -> list[dict]:
    sh, margin = cfg.shaking, cfg.truth.optional_margin
    out = []
    for seg in segments:
        if seg.kind != "shake":
            continue
        f, amp = seg.params["frequency"], seg.params["amplitude"]
        dur = seg.t_end - seg.t_start
        reversals = int(math.floor(2.0 * f * dur))
        if not (sh.min_frequency * (1 - margin) <= f <= sh.max_frequency * (1 + margin)):
            continue
        if amp < sh.min_amplitude * (1 - margin) or dur < sh.min_duration * (1 - margin):
            continue
        if reversals < sh.min_reversals:
            continue
        optional = (
            f < sh.min_frequency * (1 + margin)
            or f > sh.max_frequency * (1 - margin)
            or amp < sh.min_amplitude * (1 + margin)
            or dur < sh.min_duration * (1 + margin)
            or reversals < sh.min_reversals * (1 + margin)
        )
        out.append(
            _feature(
                "shaking",
                seg.t_start,
                seg.t_end,
                optional,
                frequency=round(f, 4),
                amplitude=round(amp, 5),
                axis=list(seg.params["axis"]),
            )
        )
    return out


def _band_features(ex, kind, min_duration, ok, can_start, describe, cfg) -> list[dict]:
    margin = cfg.truth.optional_margin
    dt = float(np.median(np.diff(ex.t)))
    min_len = max(2, int(math.ceil(min_duration * (1 - margin) / dt)) + 1)
    out = []
    for a, b in longest_intervals(len(ex.t), ok, min_len, can_start):
        dur = ex.t[b] - ex.t[a]
        fields, optional = describe(a, b)
        if fields is None:
            continue
        optional |= dur < min_duration * (1 + margin)
        out.append(_feature(kind, ex.t[a], ex.t[b], optional, **fields))
    return out


def constant_speed(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    tol, v_rest, margin = cfg.constant_speed.tolerance, cfg.motion.v_rest, cfg.truth.optional_margin
    moving = ex.speed >= v_rest

    def ok(i, j):
        s = ex.speed[i : j + 1]
        m = s.mean()
        return bool(
            moving[i : j + 1].all() and s.max() <= (1 + tol) * m and s.min() >= (1 - tol) * m
        )

    def describe(a, b):
        m = float(ex.speed[a : b + 1].mean())
        return {"speed": round(m, 5)}, m < v_rest * (1 + margin)

    return _band_features(
        ex, "constant_speed", cfg.constant_speed.min_duration, ok, moving, describe, cfg
    )


def _angles_to_mean(unit: np.ndarray) -> np.ndarray:
    mean = unit.sum(axis=0)
    n = np.linalg.norm(mean)
    if n < 1e-12:
        return np.full(len(unit), math.pi)
    return np.arccos(np.clip(unit @ (mean / n), -1.0, 1.0))


def constant_direction(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    tol, v_rest = cfg.constant_direction.tolerance, cfg.motion.v_rest
    moving = ex.speed >= v_rest
    unit = ex.velocity / np.maximum(ex.speed, 1e-12)[:, None]

    def ok(i, j):
        return bool(moving[i : j + 1].all() and _angles_to_mean(unit[i : j + 1]).max() <= tol)

    def describe(a, b):
        d = unit[a : b + 1].sum(axis=0)
        return {"direction": (d / np.linalg.norm(d)).round(5).tolist()}, False

    return _band_features(
        ex, "constant_direction", cfg.constant_direction.min_duration, ok, moving, describe, cfg
    )


def constant_angular_velocity(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    c, margin = cfg.constant_angular_velocity, cfg.truth.optional_margin
    rate = np.linalg.norm(ex.omega, axis=-1)
    turning = rate >= c.min_rate * (1 - margin) * (1 - c.rate_tolerance)
    unit = ex.omega / np.maximum(rate, 1e-12)[:, None]

    def ok(i, j):
        r = rate[i : j + 1]
        m = r.mean()
        if m <= 0 or not turning[i : j + 1].all():
            return False
        band = r.max() <= (1 + c.rate_tolerance) * m and r.min() >= (1 - c.rate_tolerance) * m
        w = ex.omega[i : j + 1].mean(axis=0)
        axis = w / max(np.linalg.norm(w), 1e-12)
        return bool(
            band and np.arccos(np.clip(unit[i : j + 1] @ axis, -1, 1)).max() <= c.axis_tolerance
        )

    def describe(a, b):
        m = float(rate[a : b + 1].mean())
        if m < c.min_rate * (1 - margin):
            return None, False
        w = ex.omega[a : b + 1].mean(axis=0)
        axis = (w / np.linalg.norm(w)).round(5).tolist()
        return {"axis": axis, "rate": round(m, 5)}, m < c.min_rate * (1 + margin)

    return _band_features(
        ex, "constant_angular_velocity", c.min_duration, ok, turning, describe, cfg
    )


def orientation_hold(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    oh, margin = cfg.orientation_hold, cfg.truth.optional_margin
    quat = ex.quat * np.sign(ex.quat @ ex.quat[0])[:, None]
    step = np.linalg.norm(np.diff(ex.position, axis=0), axis=1)
    travel = np.concatenate([[0.0], np.cumsum(step)])

    def mean_quat(i, j):
        q = quat[i : j + 1]
        q = q * np.sign(q @ q[0])[:, None]
        m = q.sum(axis=0)
        return m / np.linalg.norm(m), q

    def ok(i, j):
        m, q = mean_quat(i, j)
        return bool(2.0 * np.arccos(np.clip(np.abs(q @ m), 0, 1)).max() <= oh.tolerance)

    def describe(a, b):
        dist = travel[b] - travel[a]
        if dist < oh.min_travel * (1 - margin):
            return None, False
        m, _ = mean_quat(a, b)
        m = Rotation.from_quat(m).as_quat(canonical=True)
        fields = {"orientation": m.round(6).tolist(), "tolerance": oh.tolerance}
        return fields, dist < oh.min_travel * (1 + margin)

    return _band_features(
        ex, "orientation_hold", oh.min_duration, ok, np.ones(len(ex.t), bool), describe, cfg
    )


def axis_hold(ex: Exact, cfg: DetectionConfig) -> list[dict]:
    """Axis holds by the definition of ``features.detectors.axis_hold``: the upright axis first
    (when ``up`` is set), then the axis that varies least where no upright hold was labelled;
    maximal intervals longest first, travel of the exact positions."""
    ah, margin = cfg.axis_hold, cfg.truth.optional_margin
    rot = Rotation.from_quat(ex.quat).as_matrix()
    step = np.linalg.norm(np.diff(ex.position, axis=0), axis=1)
    travel = np.concatenate([[0.0], np.cumsum(step)])
    csum = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(rot, axis=0)])
    cos_tol = math.cos(ah.tolerance)
    up = np.asarray(ah.up, float)
    passes = [up / np.linalg.norm(up), None] if np.linalg.norm(up) > 0 else [None]
    free = np.ones(len(ex.t), bool)
    out: list[dict] = []
    for prefer in passes:
        taken = np.concatenate([[0], np.cumsum(~free)])

        def axis_of(i: int, j: int, prefer=prefer):
            axis, direction = mean_axes(((csum[j + 1] - csum[i]) / (j + 1 - i))[None], prefer)
            return axis[0], direction[0]

        def ok(i: int, j: int, axis_of=axis_of, taken=taken) -> bool:
            if taken[j + 1] != taken[i]:
                return False
            axis, direction = axis_of(i, j)
            return bool(np.all(rot[i : j + 1] @ axis @ direction >= cos_tol - 1e-12))

        def describe(a: int, b: int, axis_of=axis_of, prefer=prefer):
            dist = travel[b] - travel[a]
            if dist < ah.min_travel * (1 - margin):
                return None, False
            axis, direction = axis_of(a, b)
            fields = {
                "axis": axis.round(6).tolist(),
                "direction": direction.round(6).tolist(),
                "tolerance": ah.tolerance,
                "upright": prefer is not None,
            }
            return fields, dist < ah.min_travel * (1 + margin)

        labelled = _band_features(ex, "axis_hold", ah.min_duration, ok, free, describe, cfg)
        for f in labelled:
            free &= ~((ex.t >= f["t_start"]) & (ex.t <= f["t_end"]))
        out += labelled
    return out
