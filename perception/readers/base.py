"""What every reader shares: the options, the raw samples a reader returns, and the rules that
turn them into a ``Trajectory`` (times, units, validation), each computed here once.

A reader only knows its format: it returns ``Samples`` (times in the unit the source uses,
positions in the source's length unit, scalar-last quaternions) and says what the source states
about units and clocks. ``finish`` then applies, in this order:

1. times: ``--sample-rate`` (``options.rate``) replaces them by ``k / rate``; a source without
   times uses the rate it states (robomimic's control frequency, Motive's frame rate) or needs
   ``--sample-rate``; ``--time-unit`` (or the source's unit) converts them to seconds; times
   from an absolute clock (ROS stamps, ``epoch``) start at 0 at the first sample;
2. the rules of docs/formats.md (``core.trajectory.from_samples``): finite, strictly
   increasing times, quaternion norms in [0.5, 2], gaps dropped (one note: how many and the
   first), at least 2 poses;
3. length units: ``--units`` (``options.units``), else the unit the source states (Motive's
   "Length Units", an HDF5 ``units`` attribute, metres for ROS by REP 103), else metres; without
   ``--units``, a demo whose positions then span more than ``MAX_SPAN`` (10 m) is refused: it is
   almost certainly in millimetres (or its file states the wrong unit).
4. the up axis: ``--up`` (``options.up``: ``x y z -x -y -z``) names the recording's up axis;
   every pose is turned (the smallest rotation, half a turn about x for ``-z``) so that it
   becomes z, tacit's up;
5. plausibility notes, one line each: positions spanning less than ``MIN_SPAN`` (5 mm, a demo
   in metres read as millimetres), a sample rate above ``MAX_RATE`` (10 kHz, seconds read as
   milliseconds) or below ``MIN_RATE`` (1 Hz, milliseconds read as seconds);
6. clock times: a demo whose first time is at least ``CLOCK_MIN`` (1e8 s, more than three
   years: no recording lasts that long, UNIX seconds of any date after 1973 do) is read from
   t = 0 at its first pose, whatever its reader; ``Recording.t_origin`` is the clock time of
   that 0, and one note says it. A float64 holds UNIX seconds to 0.24 us only, so the
   shifted times are rounded to the microsecond (the digits below are float noise; integer
   clocks such as ROS nanoseconds are shifted exactly, before their conversion to seconds).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from tacit.core.errors import InputError
from tacit.core.trajectory import Trajectory, from_samples

LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}  # [m] per unit
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}  # [s] per unit; and "epoch"
QUAT_ORDERS = ("xyzw", "wxyz")
MAX_SPAN = 10.0  # [m] positions spanning more than this without a stated unit are refused
MIN_SPAN = 0.005  # [m] a demo spanning less than this gets a note (a unit read wrong?)
MAX_RATE, MIN_RATE = 1e4, 1.0  # [Hz] a median rate outside gets a note (a time unit wrong?)
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
CLOCK_MIN = 1e8  # [s] a first time at least this large is a clock time (UNIX seconds)
CLOCK_DIGITS = 6  # shifted float clock times are kept to the microsecond

# ReadOptions field -> its command-line flag (tacit/commands/_args.py adds them)
FLAGS = {
    "columns": "--columns",
    "rate": "--sample-rate",
    "time_unit": "--time-unit",
    "quat_order": "--quat-order",
    "units": "--units",
    "topic": "--topic",
    "frame": "--frame",
    "demo_key": "--demo-key",
    "rigid_body": "--rigid-body",
    "up": "--up",
}
UNIVERSAL = frozenset({"up"})  # applied in the shared finishing step: every reader takes them


@dataclass(frozen=True)
class ReadOptions:
    """How to read a recording; every field defaults to "as the source says".

    columns: ``((key, source), ...)``: contract fields (``t x y z qx qy qz qw``, ``r11``..
    ``r33``; for HDF5 also ``position quat rotation pose``) mapped to a column name, a 1-based
    column number or an HDF5 dataset path. rate: [Hz] sample rate replacing the times.
    time_unit: ``s ms us ns epoch``. quat_order: ``xyzw`` or ``wxyz`` where the source does
    not name the components. units: ``m cm mm`` for positions. topic: ROS topic; frame: the
    child frame of a tf message; demo_key: the HDF5 demo group (robomimic ``demo_3``);
    rigid_body: the Motive rigid body name. up: the recording's up axis (``x y z -x -y -z``),
    turned to z.
    """

    columns: tuple[tuple[str, str], ...] = ()
    rate: float | None = None
    time_unit: str | None = None
    quat_order: str | None = None
    units: str | None = None
    topic: str | None = None
    frame: str | None = None
    demo_key: str | None = None
    rigid_body: str | None = None
    up: str | None = None

    def __post_init__(self) -> None:
        check_choice(self.up, UP_AXES, "--up")
        check_choice(self.time_unit, (*TIME_UNITS, "epoch"), "--time-unit")
        check_choice(self.quat_order, QUAT_ORDERS, "--quat-order")
        check_choice(self.units, tuple(LENGTH_UNITS), "--units")
        if self.rate is not None and not (math.isfinite(self.rate) and self.rate > 0):
            raise InputError(f"expected a positive rate in Hz, got {self.rate!r}", "--sample-rate")

    def given(self) -> list[str]:
        """The fields that are set (not the default)."""
        return [f.name for f in fields(self) if getattr(self, f.name) not in (None, ())]

    def column(self, key: str) -> str | None:
        """The source ``--columns`` maps ``key`` to, if any."""
        return dict(self.columns).get(key)

    def to_parameters(self) -> dict[str, Any]:
        """The set fields as JSON (``columns`` as ``"t=stamp,x=px"``), for a features file's
        ``parameters.reader``; ``from_parameters`` reads them back."""
        out: dict[str, Any] = {}
        for name in self.given():
            value = getattr(self, name)
            out[name] = format_columns(value) if name == "columns" else value
        return out

    @classmethod
    def from_parameters(cls, data: Any, where: str) -> ReadOptions:
        """Options recorded by ``to_parameters``; anything else is an ``InputError`` at
        ``where`` (a JSON path)."""
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise InputError("expected an object of reader options", where)
        known = {f.name for f in fields(cls)}
        values: dict[str, Any] = {}
        for key, value in data.items():
            if key == "time_origin":  # what the demo's t = 0 was on its clock: a record
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise InputError(f"expected a number, got {value!r}", f"{where}.{key}")
                continue
            if key not in known:
                raise InputError(f"unknown reader option {key!r}", f"{where}.{key}")
            if key == "columns":
                values[key] = parse_columns(str(value), f"{where}.columns")
            elif key == "rate":
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise InputError(f"expected a number, got {value!r}", f"{where}.rate")
                values[key] = float(value)
            elif isinstance(value, str):
                values[key] = value
            else:
                raise InputError(f"expected a string, got {value!r}", f"{where}.{key}")
        try:
            return cls(**values)
        except InputError as err:
            raise InputError(err.reason, where) from err


def check_choice(value: str | None, choices: tuple[str, ...], flag: str) -> None:
    if value is not None and value not in choices:
        raise InputError(f"expected one of {', '.join(choices)}, got {value!r}", flag)


def parse_columns(text: str, flag: str = "--columns") -> tuple[tuple[str, str], ...]:
    """``"t=stamp,x=px"`` -> ``(("t", "stamp"), ("x", "px"))``."""
    out = []
    for item in text.split(","):
        key, sep, source = item.partition("=")
        key, source = key.strip(), source.strip()
        if not sep or not key or not source:
            raise InputError(f"expected KEY=COLUMN pairs such as t=stamp,x=px, got {item!r}", flag)
        if key in dict(out):
            raise InputError(f"key {key!r} given twice", flag)
        out.append((key, source))
    return tuple(out)


def format_columns(columns: tuple[tuple[str, str], ...]) -> str:
    return ",".join(f"{key}={source}" for key, source in columns)


@dataclass
class Samples:
    """What a reader found, before the common rules of ``finish``.

    t: (N,) times in ``time_unit`` (int64 for integer clocks), None when the source has none.
    position: (N, 3) in the source's length unit; quat: (N, 4) scalar last, not normalised;
    a row with a NaN is a gap. locate(k): names sample k for messages (``"demo.csv:12"``,
    ``"run.bag: /pose message 7"``). units: the length unit the source states (``m cm mm``)
    and ``units_from`` where it says so; None: not stated. absolute: times come from an
    absolute clock (shifted to start at 0). rate: [Hz] the sample rate the source states, for
    sources without times. labels: how the source names the time and quaternion fields.
    """

    t: np.ndarray | None
    position: np.ndarray
    quat: np.ndarray
    locate: Callable[[int], str]
    time_unit: str = "s"
    units: str | None = None
    units_from: str = ""
    absolute: bool = False
    rate: float | None = None
    rate_from: str = ""
    t_label: str = "column 't'"
    quat_label: str = "columns 'qx,qy,qz,qw'"
    notes: list[str] = field(default_factory=list)
    description: str = ""  # what was read, for a summary ("/pose (PoseStamped, frame world)")


@dataclass(frozen=True)
class Recording:
    """A demonstration as read: the trajectory, notes for the user, and where its times and
    units came from. t_origin: the absolute time [s] of ``t = 0`` when times were shifted."""

    trajectory: Trajectory
    reader: str
    notes: tuple[str, ...] = ()
    t_origin: float | None = None
    units: str = "m"
    description: str = ""


class Reader(Protocol):
    """One recording format. ``options``: the ``ReadOptions`` fields it understands (others
    are refused naming their flag); ``sniff``: does ``path`` look like this format."""

    name: str
    options: frozenset[str]

    def sniff(self, path: Path) -> bool: ...

    def read(self, path: Path, options: ReadOptions) -> Samples | Trajectory:
        """The samples; a ``Trajectory`` when the format validates itself (contract CSV, npz,
        whose positions are then in the file's unit)."""
        ...


def finish(samples: Samples, options: ReadOptions, source: str, reader: str) -> Recording:
    """Times in seconds, validation, length units and the span check (module docstring)."""
    notes = list(samples.notes)
    n = len(samples.position)
    t_origin = None
    if options.rate is not None:
        if samples.t is not None:
            notes.append(f"--sample-rate {options.rate:g} Hz replaces the recording's times")
        t = np.arange(n) / options.rate
    elif samples.t is None:
        if samples.rate is None:
            raise InputError(
                "the recording has no times: give its rate with --sample-rate HZ", source
            )
        t = np.arange(n) / samples.rate
        notes.append(f"no times in the recording: {samples.rate:g} Hz ({samples.rate_from})")
    else:
        unit = options.time_unit or samples.time_unit
        t, t_origin = to_seconds(samples.t, unit, samples.absolute)
    pose = np.empty((n, 7))
    pose[:, :3], pose[:, 3:] = samples.position, samples.quat
    traj = from_samples(t, pose, source, samples.locate, samples.t_label, samples.quat_label, notes)
    recording = finish_units(
        traj, samples.units, samples.units_from, options, reader, notes, t_origin
    )
    return replace(recording, description=samples.description)


def finish_units(
    traj: Trajectory,
    units: str | None,
    units_from: str,
    options: ReadOptions,
    reader: str,
    notes: list[str],
    t_origin: float | None = None,
) -> Recording:
    """Step 3 of ``finish`` on a validated trajectory whose positions are in ``units`` (the
    unit the source states, None: not stated)."""
    scale, name = _length_scale(units, units_from, options, notes)
    if scale is not None and scale != 1.0:
        traj = replace(traj, position=traj.position * scale)
    if options.units is None:
        span = float(np.max(np.ptp(traj.position, axis=0)))
        if span > MAX_SPAN:
            stated = f" ({units_from} says {units})" if units is not None else ""
            raise InputError(
                f"positions span {span:.4g} m{stated}, more than {MAX_SPAN:g} m: give their unit "
                "with --units mm (or --units cm; --units m if they really are metres)",
                traj.source,
            )
    if options.up is not None and options.up != "z":
        traj = turn_up(traj, options.up)
    notes.extend(plausibility_notes(traj))
    traj, t_origin = _from_clock(traj, t_origin, notes)
    return Recording(traj, reader, tuple(notes), t_origin, name)


def up_rotation(axis: str):
    """The rotation (scipy ``Rotation``) taking the recording's ``axis`` (``x``..``-z``) to z."""
    from scipy.spatial.transform import Rotation

    turns = {
        "z": [0.0, 0.0, 0.0],
        "-z": [180.0, 0.0, 0.0],
        "y": [90.0, 0.0, 0.0],
        "-y": [-90.0, 0.0, 0.0],
        "x": [0.0, -90.0, 0.0],
        "-x": [0.0, 90.0, 0.0],
    }
    return Rotation.from_rotvec(np.radians(turns[axis]))


def turn_up(traj: Trajectory, axis: str) -> Trajectory:
    """Every pose of ``traj`` turned so that the recording's ``axis`` is z (step 4)."""
    from tacit.core.pose import make_continuous

    rot = up_rotation(axis)
    quat = (rot * traj.rotation).as_quat()
    return replace(traj, position=rot.apply(traj.position), quat=make_continuous(quat))


def plausibility_notes(traj: Trajectory) -> list[str]:
    """Step 5 of ``finish``: a span or a rate no real demonstration has, one line each."""
    notes = []
    span = float(np.max(np.ptp(traj.position, axis=0))) if len(traj) else 0.0
    if span < MIN_SPAN:
        notes.append(
            f"positions span only {span * 1e3:.3g} mm: is their unit right? (--units mm on a "
            "file in metres shrinks it a thousandfold)"
        )
    step = float(np.median(np.diff(traj.t))) if len(traj) > 1 else 0.0
    if step > 0.0 and not (MIN_RATE <= 1.0 / step <= MAX_RATE):
        notes.append(
            f"sampled at {1.0 / step:.4g} Hz (median step {step:.3g} s), outside "
            f"{MIN_RATE:g} Hz .. {MAX_RATE:g} Hz: is the time unit right? (--time-unit s|ms|us|ns)"
        )
    return notes


def _from_clock(
    traj: Trajectory, t_origin: float | None, notes: list[str]
) -> tuple[Trajectory, float | None]:
    """Step 4 of ``finish``: clock times start at 0; the note giving the clock time of 0."""
    if t_origin is None and len(traj) and float(traj.t[0]) >= CLOCK_MIN:
        t_origin = float(traj.t[0])
        t = traj.t - traj.t[0]
        rounded = np.round(t, CLOCK_DIGITS)
        traj = replace(traj, t=rounded if np.all(np.diff(rounded) > 0.0) else t)
    if t_origin is not None:
        notes.append(origin_note(t_origin))
    return traj, t_origin


def origin_note(t_origin: float) -> str:
    """``t = 0 is ... clock time ...`` with the UTC date when the clock is UNIX time."""
    text = f"clock times: t = 0 is the first pose, at {t_origin:.6f} s of the recording's clock"
    if t_origin >= CLOCK_MIN:
        import datetime

        when = datetime.datetime.fromtimestamp(t_origin, tz=datetime.UTC)
        text += f" ({when.strftime('%Y-%m-%d %H:%M:%S.%f')} UTC as UNIX time)"
    return text


def _length_scale(
    units: str | None, units_from: str, options: ReadOptions, notes: list[str]
) -> tuple[float | None, str]:
    """[m] per source unit, and the unit's name; None when nothing states the unit."""
    if options.units is not None:
        if units is not None and units != options.units:
            notes.append(
                f"--units {options.units} overrides the recording's unit {units} ({units_from})"
            )
        return LENGTH_UNITS[options.units], options.units
    if units is not None:
        return LENGTH_UNITS[units], units
    return None, "m"


def to_seconds(t: np.ndarray, unit: str, absolute: bool) -> tuple[np.ndarray, float | None]:
    """Times (N,) [s] from ``unit`` (``epoch``: UNIX time in s, ms, us or ns, told apart by
    magnitude); absolute clocks start at 0, and the absolute time of that 0 [s] is returned."""
    t = np.asarray(t)
    finite = np.flatnonzero(np.isfinite(t)) if t.dtype.kind == "f" else np.arange(len(t))
    if unit == "epoch":
        absolute = True
        first = abs(float(t[finite[0]])) if len(finite) else 0.0
        unit = "s" if first < 1e11 else "ms" if first < 1e14 else "us" if first < 1e17 else "ns"
    scale = TIME_UNITS[unit]
    if not absolute or not len(finite):
        return np.asarray(t, dtype=float) * scale, None
    t0 = t[finite[0]]
    # subtract before scaling: integer nanoseconds keep their precision
    shifted = (t - t0).astype(float) * scale
    return shifted, float(t0) * scale


def reorder_quat(quat: np.ndarray, order: str) -> np.ndarray:
    """(N, 4) quaternions in ``order`` (``xyzw`` or ``wxyz``) -> scalar last."""
    quat = np.asarray(quat, dtype=float)
    return quat[:, [1, 2, 3, 0]] if order == "wxyz" else quat


def matrices_to_quat(
    matrices: np.ndarray, locate: Callable[[int], str], label: str, tolerance: float = 0.05
) -> np.ndarray:
    """(N, 3, 3) rotation matrices -> (N, 4) scalar-last quaternions; NaN rows stay NaN.

    A matrix further than ``tolerance`` from a rotation (``|R^T R - I|``, or a reflection) is
    an ``InputError`` at ``locate(k)``: a 3x4 pose read in the wrong order, or not a rotation.
    """
    from scipy.spatial.transform import Rotation

    m = np.asarray(matrices, dtype=float).reshape(-1, 3, 3)
    out = np.full((len(m), 4), np.nan)
    ok = np.all(np.isfinite(m), axis=(1, 2))
    r = m[ok]
    err = np.linalg.norm(np.einsum("nji,njk->nik", r, r) - np.eye(3), axis=(1, 2))
    bad = (err > tolerance) | (np.linalg.det(r) <= 0)
    if bad.any():
        k = int(np.flatnonzero(ok)[np.flatnonzero(bad)[0]])
        raise InputError(f"{label}: expected a rotation matrix (orthonormal, det +1)", locate(k))
    out[ok] = Rotation.from_matrix(r).as_quat()
    return out
