"""How a constraint is drawn, in neutral terms the viewer and the plots render."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tacit.features.constraints.base.protocol import RGB, Vec3


# ----- drawing -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sphere:
    """A sphere: ``centre`` (3,) [m] in the world, ``radius`` [m]; ``group`` names the set it
    is shown in (the viewer's ``task/<group>/<id>``)."""

    centre: Vec3
    radius: float
    group: str = "markers"


@dataclass(frozen=True)
class PlaneDrawing:
    """A bounded plane: unit ``normal``, a ``point`` on it, optional in-plane ``axes`` and
    ``extent`` ([[u_min, u_max], [v_min, v_max]] [m] from ``point``); without an extent the
    plane is drawn around ``points`` (M, 3) [m] (what lies on it)."""

    normal: Vec3
    point: Vec3
    axes: tuple[Vec3, Vec3] | None = None
    extent: tuple[tuple[float, float], tuple[float, float]] | None = None
    points: tuple[Vec3, ...] = ()
    group: str = "surfaces"


@dataclass(frozen=True)
class Cone:
    """The directions an object axis may point in: a cone of half-angle ``half_angle`` [rad]
    about the unit world ``direction``, drawn with its apex on the path at time ``t`` [s],
    ``length`` [m] along its axis, with an arrow along ``direction``."""

    direction: Vec3
    half_angle: float
    t: float
    length: float = 0.08
    group: str = "cones"


@dataclass(frozen=True)
class SpeedLine:
    """A speed [m/s] over the interval in the speed plot: a ``limit`` (dashed) or a ``target``
    (dotted)."""

    speed: float
    style: str = "limit"


@dataclass(frozen=True)
class Drawing:
    """How one constraint is drawn, whatever draws it (meshcat scene, matplotlib plots): its
    ``colour`` (RGB in [0, 1]) and ``label`` (its kind), the stretch of the path over
    ``t_start``..``t_end`` [s], and the kind's spheres, planes, cones and speed lines."""

    id: str
    label: str
    color: RGB
    t_start: float
    t_end: float
    spheres: tuple[Sphere, ...] = ()
    planes: tuple[PlaneDrawing, ...] = ()
    cones: tuple[Cone, ...] = ()
    speed_lines: tuple[SpeedLine, ...] = ()
