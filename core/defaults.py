"""The contract's default numbers (docs/formats.md), in one table.

The detectors (``features.config.DetectionConfig``), the compiler, the optimiser
(``reconstruction.problem.OptimizerOptions``), the judge (``features.constraints.JudgeConfig``,
``reconstruction.metrics.MetricsConfig``) and the command-line help all read these; a default
changes here or nowhere. Units in the comments.
"""

from __future__ import annotations

import math

# --- motion -------------------------------------------------------------------------------------
V_REST = 0.02  # [m/s] below this linear speed the object is not moving (no direction)
W_REST = 0.05  # [rad/s] below this angular speed a rotation has no axis

# --- feature definitions (docs/formats.md) -------------------------------------------------
MIN_DWELL = 1.0  # [s] shortest halt that is an intermediary point
MIN_SEPARATION = 0.05  # [m] halts closer than this and adjacent in time are one
D_MAX = 0.03  # [m] largest distance above a surface for surface proximity
SPEED_BELOW = 0.1  # [m/s] the speed_below threshold
CONSTANT_SPEED_TOLERANCE = 0.15  # [1] relative band of a constant speed
AXIS_TOLERANCE = math.radians(15.0)  # [rad] angular-velocity axis to its mean
RATE_TOLERANCE = 0.20  # [1] relative band of an angular rate
MIN_RATE = 0.2  # [rad/s] smallest mean rate of a constant angular velocity
DIRECTION_TOLERANCE = math.radians(10.0)  # [rad] velocity direction to its mean
ORIENTATION_TOLERANCE = math.radians(5.0)  # [rad] orientation to its mean (orientation hold)
AXIS_HOLD_TOLERANCE = math.radians(15.0)  # [rad] a held object axis to its mean direction
SHAKE_MIN_FREQUENCY = 1.5  # [Hz]
SHAKE_MAX_FREQUENCY = 8.0  # [Hz]
SHAKE_MIN_AMPLITUDE = 0.005  # [m]

# --- the spec and its judge (docs/formats.md) ---------------------------------------
WAYPOINT_TOLERANCE = 0.01  # [m] how close to a waypoint counts as there
SURFACE_TOLERANCE = 0.002  # [m] distance to a contact plane minus the offset
PATH_TOLERANCE = 0.01  # [m] in-plane distance to a recorded contact path
SPEED_LIMIT_TOLERANCE = 0.05  # [1] a speed limit is held up to (1 + this) * max_speed
FREQUENCY_TOLERANCE = 0.20  # [1] relative shaking frequency error
AMPLITUDE_TOLERANCE = 0.30  # [1] relative shaking amplitude error

# --- reconstruction -----------------------------------------------------------------------------
KNOT_RATE = 20.0  # [Hz] knots of the optimised replay (docs/formats.md: at least 20 Hz)
