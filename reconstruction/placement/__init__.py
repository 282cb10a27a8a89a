"""Where the robot stands: a base given by the user, or one chosen for the task (``--base auto``).

A demonstration recorded elsewhere (another robot's base frame, a motion-capture room) is not in
the default world, where the base is at the origin and the task in front of it. ``--base
x,y,z,qx,qy,qz,qw`` places the base (base2world) by hand; ``--base auto`` chooses it:

Rule (``PlacementConfig``; docs/formats.md, "Base placement")
-------------------------------------------------------------
- **Upright**: the base's z axis is the world's; its position and its yaw about z are chosen.
- **Standing on the lowest support surface known**: a plane of the spec (a surface contact's)
  or of the scene (``--scene``) whose normal is within ``support_tilt`` of the world z, that
  lies below the demonstration (its lowest point at most ``support_slack`` above it), the
  lowest of those at the task; the base's origin on that plane (its height follows a tilted
  plane), never lower than the plane lies under the task (``Support.floor``). Without one:
  level with the demonstration's lowest point (the object rests on or passes over whatever it
  touches there), or lower where the arm, holding the task as the IK trial does, reaches below
  that level (the table the demonstration was on lay under the hand that held the object too:
  a hand held level at a glass resting on the table has its wrist below the glass's middle).
- **The whole task reachable with margin**: every place the task holds the object to (start,
  goal, waypoints, surface paths; ``Constraint.demands``) within ``reach_margin`` of the arm's
  reach from its shoulder (``robots.reach``), and so is the replay at every knot.
- **Clear of the demonstrated path**: the base's vertical axis at least ``clearance`` from every
  demonstrated point (and every place), horizontally.

How
---
1. Whether any base can serve: the smallest ball about a shoulder that stands by the rule and
   holds every place (a small convex problem, SLSQP). Larger than the margin allows: no base
   can, and the constraint whose places widen it most (leaving it out shrinks the ball the most)
   is named (``InputError``, exit 2).
2. A cheap search: a grid of base positions about the task, each standing by the rule and
   facing the task's centre; those that reach every place with margin and stand clear are
   ranked by how near the comfortable middle of the reach (``comfort``) the task lies; the best
   ``candidates``, at least ``spacing`` apart (:func:`_spread`), are tried by IK
   (:func:`_trial`) along the task's keys (:func:`keys_of`: every place, and the demonstrated
   path between them at ``trial_rate``), holding what the spec holds there (the pose; under an
   axis hold the position and the axis, the rotation the spec leaves free turned toward
   :func:`attitude_reference`), from up to ``branches`` start configurations (the clearest of
   the world at the first key first). The trial is judged as the optimiser will judge its warm
   start (``clearance``): the arm's collision spheres along the path against the plane the
   candidate stands on and the scene's obstacles, with the collision rows' margins and
   exemptions, and every place reached within the share of its tolerance the optimiser aims at
   (``OptimizerOptions.margin``; a place reached only at the edge, a joint pressed on its
   limit, is one the optimiser cannot reach inside either). The first candidate that follows
   every key (1 cm, 5 deg) without a joint jumping faster than its velocity limit between keys,
   clear of the world and inside the aim at every place, is the base; without one, the best
   by that order (the shallowest in the world). On a guessed level (no surface known) a trial
   that passes through the plane is tried again from the base lowered by that depth
   (``lower_rounds``). The trial's configurations seed the warm start
   (:meth:`BasePlan.joint_path`).
3. With ``optimise`` (off by default), the base's x, y, z and yaw are decision variables of the
   same NLP (:class:`BaseVariables`): the reach and clearance rows at every knot, the support
   plane as an equality row, started at the guess. Off by default: the solves take longer and
   the base drifts to the edge of the reach margin, away from the comfortable middle the
   search chose it in (docs/guide/reconstruction.md has the benchmark's figures).

The NLP side is :class:`BaseVariables`, which ``reconstruction.problem.build_problem`` asks for
the base placement's symbols: parameters for a fixed base (one compiled solver for every base),
decision variables and their rows for a chosen one.

Modules: ``plan`` (the settings and what the search decided), ``supports`` (the places, the
path and the plane the base stands on), ``attitude`` (the keys the IK trial follows and their
attitude references, Wahba's problem), ``trial`` (the IK trial along the keys, by
``robots.ik.HoldIK``), ``clearance`` (the trial's path against the world, by the arm's
spheres), ``search`` (steps 1 and 2), ``variables`` (step 3, the NLP side).
"""

from tacit.reconstruction.placement.attitude import attitude_reference, keys_of
from tacit.reconstruction.placement.plan import (
    AUTO,
    EE,
    BasePlan,
    PlacementConfig,
    Support,
    base_pose,
)
from tacit.reconstruction.placement.search import plan_base
from tacit.reconstruction.placement.supports import Places, places_of, support_of
from tacit.reconstruction.placement.variables import BaseVariables

__all__ = [
    "AUTO",
    "EE",
    "BasePlan",
    "BaseVariables",
    "PlacementConfig",
    "Places",
    "Support",
    "attitude_reference",
    "base_pose",
    "keys_of",
    "places_of",
    "plan_base",
    "support_of",
]
